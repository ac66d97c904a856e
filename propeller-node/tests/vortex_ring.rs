//! Thin-core Gaussian vortex ring: self-induced speed against Saffman's formula.

use propeller_node::vpm::direct::induced_direct;
use propeller_node::vpm::Sources;

/// A ring of radius R = 1, Γ = 1, discretised as layers of particles filling a Gaussian core of
/// standard deviation σ_c (weights exp(−ρ²/2σ_c²) on a square grid of spacing h within 3σ_c),
/// each particle of core σ_p = 1.3 h: the core is Gaussian with σ² = σ_c² + σ_p². The ring's
/// speed is that of its circulation centroid Z = ∫z·ω_θ dA/Γ (ω_θ dA is materially conserved
/// in axisymmetric flow), dZ/dt = Σ u_z,i·Γ_i/Γ with Γ_i = |α_i|/(r_i·dθ).
/// Saffman (Gaussian core, σ the standard deviation): U = Γ/(4πR)·[ln(8R/σ) − 0.904539].
/// ref: shared/reference/benchmarks.md §8. Tolerance 3 % (issue 6).
#[test]
fn gaussian_ring_speed_matches_saffman() {
    let (r_ring, gamma) = (1.0f64, 1.0f64);
    let sigma_c: f64 = 0.075;
    let h: f64 = 0.05;
    let sigma_p = 1.3 * h;
    let sigma = (sigma_c * sigma_c + sigma_p * sigma_p).sqrt();
    // Cross-section points (ρ along the radius, ζ along the axis z) and weights.
    let mut cs = Vec::new();
    let m = (3.0 * sigma_c / h).ceil() as i32;
    for a in -m..=m {
        for b in -m..=m {
            let (dr, dz) = (a as f64 * h, b as f64 * h);
            let rho2 = dr * dr + dz * dz;
            if rho2 <= (3.0 * sigma_c).powi(2) {
                cs.push((dr, dz, (-rho2 / (2.0 * sigma_c * sigma_c)).exp()));
            }
        }
    }
    let wsum: f64 = cs.iter().map(|c| c.2).sum();
    let nth = (2.0 * std::f64::consts::PI * r_ring / h).ceil() as usize;
    let dth = 2.0 * std::f64::consts::PI / nth as f64;
    let (mut x, mut alpha, mut sig) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..nth {
        let th = k as f64 * dth;
        let (c, s) = (th.cos(), th.sin());
        for &(dr, dz, w) in &cs {
            let r = r_ring + dr;
            x.push([r * c, r * s, dz]);
            // Circulation share Γ·w/Σw along the azimuth, length r·dθ: α = Γ_i·r·dθ·ê_θ.
            let g = gamma * w / wsum * r * dth;
            alpha.push([-g * s, g * c, 0.0]);
            sig.push(sigma_p);
        }
    }
    // By symmetry one cross-section (azimuth 0, the first cs.len() particles) carries the average.
    let targets = &x[..cs.len()];
    let ind = induced_direct(
        targets,
        Sources {
            x: &x,
            alpha: &alpha,
            sigma: &sig,
        },
    );
    let (mut num, mut den) = (0.0, 0.0);
    for (i, u) in ind.iter().enumerate() {
        let a = alpha[i];
        let r = (x[i][0].powi(2) + x[i][1].powi(2)).sqrt();
        let wt = (a[0] * a[0] + a[1] * a[1]).sqrt() / r;
        num += wt * u.u[2];
        den += wt;
    }
    let u = num / den;
    let saffman =
        gamma / (4.0 * std::f64::consts::PI * r_ring) * ((8.0 * r_ring / sigma).ln() - 0.904539);
    println!(
        "ring: N = {}, σ = {sigma:.4}, U = {u:.6}, Saffman {saffman:.6}, error {:.2} %",
        x.len(),
        100.0 * (u / saffman - 1.0)
    );
    assert!(
        (u / saffman - 1.0).abs() < 0.03,
        "U = {u}, Saffman {saffman}"
    );
}
