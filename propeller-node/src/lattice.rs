//! aero-node's lifting-surface vorticity (`LiftingSurfaceVorticity`) as source particles.
//!
//! Ring (i, j) of a surface (i chordwise, outer; j spanwise) has corners v(i,j), v(i,j+1),
//! v(i+1,j+1), v(i+1,j) and its circulation Γ_ij runs in that order. Shared edges are merged:
//! the spanwise edge v(i,j)→v(i,j+1) carries Γ_ij − Γ_(i−1)j and the chordwise edge
//! v(i,j)→v(i+1,j) carries Γ_i(j−1) − Γ_ij. Each edge becomes particles α = Γ·Δl, so that the
//! lattice's velocity and gradient on the wake come from the same (tree) sum as the particles'.
//!
//! The particles of an edge have the core s = max(core_radius of the surface, `lattice_core`
//! of the ll-vvp config, by default the propeller particles' σ) and are spaced h ≤
//! [`SPACING`]·s along it. A line of Gaussian blobs
//! (σ the standard deviation) spaced h is a Gaussian vortex column whose vorticity varies
//! along the line by the relative amplitude 2·exp(−2π²s²/h²) (its first Fourier harmonic; a
//! blob integrated along a line is the 2-D Gaussian of the same s): 3.1e-4 at h = 1.5·s, and the
//! velocity's ripple decays away from the line as exp(−2πr/h) on top of it (the test below
//! checks a straight edge against the 2-D Gaussian vortex). Before 2026-12-21 an edge was cut
//! into pieces no longer than σ with the core shrunk to the piece (h = s, cores between σ/2
//! and σ by the edge's length: a by-product of the cut, not a choice): twice the particles of
//! the full X-HALE model's 2.6 cm wake rows for a ripple of 5e-9. What the two rules do to a
//! coupled run is in docs/xhale-study/README.md (the cores move the tip by 1.5 %, the
//! spacing by under 1e-3 of that).

use crate::error::PropellerError;
use crate::vpm::particles::Particles;
use schemas::component::check_finite;
use schemas::v1;

/// Largest spacing of an edge's particles, in cores (see the module doc).
pub const SPACING: f64 = 1.5;

/// The particles of a grid's edges, of core `core` (the surface's, at least the particles').
fn grid_edges(rows: usize, cols: usize, v: &[f64], g: &[f64], core: f64, out: &mut Particles) {
    let vx = |i: usize, j: usize| {
        let k = 3 * (i * (cols + 1) + j);
        [v[k], v[k + 1], v[k + 2]]
    };
    let gam = |i: isize, j: isize| {
        if i < 0 || j < 0 || i as usize >= rows || j as usize >= cols {
            0.0
        } else {
            g[i as usize * cols + j as usize]
        }
    };
    let mut edge = |a: [f64; 3], b: [f64; 3], gm: f64| {
        if gm == 0.0 {
            return;
        }
        let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if len == 0.0 {
            return;
        }
        let n = ((len / (SPACING * core)).ceil() as usize).clamp(1, 1000);
        for q in 0..n {
            let t = (q as f64 + 0.5) / n as f64;
            out.push(
                [a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2]],
                [
                    gm * d[0] / n as f64,
                    gm * d[1] / n as f64,
                    gm * d[2] / n as f64,
                ],
                core,
                u32::MAX,
            );
        }
    };
    for i in 0..=rows {
        for j in 0..cols {
            let (ii, jj) = (i as isize, j as isize);
            edge(vx(i, j), vx(i, j + 1), gam(ii, jj) - gam(ii - 1, jj));
        }
    }
    for i in 0..rows {
        for j in 0..=cols {
            let (ii, jj) = (i as isize, j as isize);
            edge(vx(i, j), vx(i + 1, j), gam(ii, jj - 1) - gam(ii, jj));
        }
    }
}

/// Source particles of every surface's lattice and wake, of core `sigma` (or the surface's own
/// core where larger).
pub fn lattice_particles(
    v: &v1::LiftingSurfaceVorticity,
    sigma: f64,
) -> Result<Particles, PropellerError> {
    let mut out = Particles::default();
    for s in &v.surfaces {
        let (r, c) = (s.rows as usize, s.cols as usize);
        let bad =
            |what: &str| PropellerError::Input(format!("vorticity surface `{}`: {what}", s.name));
        for (name, arr) in [
            ("vertex", &s.vertex),
            ("gamma", &s.gamma),
            ("wake_vertex", &s.wake_vertex),
            ("wake_gamma", &s.wake_gamma),
        ] {
            check_finite(&format!("vorticity.{}.{name}", s.name), arr)
                .map_err(|e| PropellerError::Input(e.to_string()))?;
        }
        if s.vertex.len() != 3 * (r + 1) * (c + 1) || s.gamma.len() != r * c {
            return Err(bad("vertex/gamma sizes do not match rows × cols"));
        }
        let core = s.core_radius.max(sigma);
        grid_edges(r, c, &s.vertex, &s.gamma, core, &mut out);
        let wr = s.wake_rows as usize;
        if wr > 0 {
            if s.wake_vertex.len() != 3 * (wr + 1) * (c + 1) || s.wake_gamma.len() != wr * c {
                return Err(bad(
                    "wake_vertex/wake_gamma sizes do not match wake_rows × cols",
                ));
            }
            grid_edges(wr, c, &s.wake_vertex, &s.wake_gamma, core, &mut out);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vpm::direct::velocity_direct;
    use crate::vpm::Sources;

    /// Singular Biot–Savart velocity of the straight segment a→b of circulation Γ at p.
    fn segment(p: [f64; 3], a: [f64; 3], b: [f64; 3], gamma: f64) -> [f64; 3] {
        let r1 = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
        let r2 = [p[0] - b[0], p[1] - b[1], p[2] - b[2]];
        let c = [
            r1[1] * r2[2] - r1[2] * r2[1],
            r1[2] * r2[0] - r1[0] * r2[2],
            r1[0] * r2[1] - r1[1] * r2[0],
        ];
        let n = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let (l1, l2) = (n(r1), n(r2));
        let dot = r1[0] * r2[0] + r1[1] * r2[1] + r1[2] * r2[2];
        let f = gamma / (4.0 * std::f64::consts::PI) * (l1 + l2) / (l1 * l2 * (l1 * l2 + dot));
        [f * c[0], f * c[1], f * c[2]]
    }

    /// One ring 10 m square as particles: at distances 0.5σ–4σ from the middle of one edge,
    /// above a particle, a quarter and half-way between two, the velocity is that of the
    /// 2-D Gaussian vortex column of the same core, u_θ = Γ/(2πr)·(1 − exp(−r²/2σ²)) (times the
    /// finite edge's (cos θ₁ − cos θ₂), the other three edges singular, all ≥ 5 m away), within
    /// 1e-4 relative (largest 4.2e-5, half-way between two particles at r = σ/2; the module
    /// doc's bound on the ripple of the vorticity is 3.1e-4). Particles spaced 2σ miss it by
    /// 2.0e-3 and spaced 3σ by 5.6e-2 (r = σ/2, above a particle).
    #[test]
    fn a_straight_edge_is_a_gaussian_vortex_column() {
        let (l, gamma, sigma) = (10.0, 0.7, 0.0195);
        let v = v1::LiftingSurfaceVorticity {
            surfaces: vec![v1::SurfaceVorticity {
                name: "ring".into(),
                rows: 1,
                cols: 1,
                vertex: vec![0.0, 0.0, 0.0, 0.0, l, 0.0, l, 0.0, 0.0, l, l, 0.0],
                gamma: vec![gamma],
                core_radius: 1e-4,
                ..Default::default()
            }],
            ..Default::default()
        };
        let p = lattice_particles(&v, sigma).expect("ring");
        let per_edge = (l / (SPACING * sigma)).ceil();
        assert_eq!(p.len() as f64, 4.0 * per_edge);
        assert!(p.sigma.iter().all(|&s| s == sigma));
        let h = l / per_edge;
        let corners = [[0.0, 0.0, 0.0], [0.0, l, 0.0], [l, l, 0.0], [l, 0.0, 0.0]];
        for rs in [0.5, 1.0, 2.0, 4.0] {
            for shift in [0.0, 0.25, 0.5] {
                // Above a particle of the edge v(0,0)→v(0,1) (at y = (q + ½)·h) mid-edge, or
                // between two.
                let y = ((per_edge / 2.0).floor() + 0.5 + shift) * h;
                let r = rs * sigma;
                let x = [0.0, y, r];
                let mut want = [0.0; 3];
                for k in 0..4 {
                    // The ring runs v(0,0) → v(0,1) → v(1,1) → v(1,0) → v(0,0).
                    let (a, b) = (corners[k], corners[(k + 1) % 4]);
                    let mut u = segment(x, a, b, gamma);
                    if k == 0 {
                        let core = 1.0 - (-0.5 * rs * rs).exp();
                        u = u.map(|c| c * core);
                    }
                    for c in 0..3 {
                        want[c] += u[c];
                    }
                }
                let got = velocity_direct(
                    &[x],
                    Sources {
                        x: &p.x,
                        alpha: &p.alpha,
                        sigma: &p.sigma,
                    },
                )[0];
                let norm = want.iter().map(|c| c * c).sum::<f64>().sqrt();
                let err = (0..3)
                    .map(|c| (got[c] - want[c]).powi(2))
                    .sum::<f64>()
                    .sqrt()
                    / norm;
                assert!(
                    err < 1e-4,
                    "r = {rs}σ, {shift} of the spacing along: {got:?} against {want:?} ({err:.1e})"
                );
            }
        }
    }
}
