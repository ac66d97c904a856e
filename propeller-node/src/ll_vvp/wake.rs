//! The wake's particles over one sub-step (paper §2.4): convection (eq. 11) and stretching
//! (eq. 10, classical (α·∇)u) by explicit Euler, viscous diffusion by core spreading
//! σ² ← σ² + 2νh, optionally the relaxation of the strengths towards the vorticity of the
//! propellers' own vortex system; then the cut-off and the blow-up check.

use super::{LlVvp, StepDiagnostics};
use crate::error::PropellerError;
use crate::kinematics::V3;
use crate::rotor::BladePose;
use crate::vpm::kernel::SoaSources;
use crate::vpm::particles::Particles;
use crate::vpm::tree::Tree;

impl LlVvp {
    /// Moves every particle of `all` over h with the air, stretches and spreads it, in one sum
    /// per sub-step over the sources as they are after shedding: the particles with the new
    /// sheet, the `lattice` (fixed over the step) and the blades' `bound` vortices of the final
    /// Γ; with `relaxation` > 0 the propellers' own field (particles and bound vortices) and
    /// the lattice's are summed apart, the relaxation taking the vorticity of the first, the
    /// lattice's by `lattice_tree` where the step built one (`LlVvp::lattice_tree`).
    pub(super) fn convect(
        &self,
        all: &mut Particles,
        lattice: &Particles,
        lattice_tree: Option<&Tree>,
        bound: &Particles,
        h: f64,
    ) {
        let f_relax = self.cfg.relaxation;
        let (ind, own) = if f_relax > 0.0 {
            let own = self.field(
                &all.x,
                &SoaSources::concat(&[all.sources(), bound.sources()]),
            );
            let mut ind = match lattice_tree {
                Some(tree) => tree.induced(&all.x),
                None => self.field(&all.x, &SoaSources::new(lattice.sources())),
            };
            for (a, o) in ind.iter_mut().zip(&own) {
                a.add(o);
            }
            (ind, own)
        } else {
            let src = SoaSources::concat(&[all.sources(), lattice.sources(), bound.sources()]);
            (self.field(&all.x, &src), Vec::new())
        };
        let nu2h = 2.0 * self.cfg.kinematic_viscosity * h;
        for i in 0..all.len() {
            let g = ind[i];
            let u = self.freestream + V3::from(g.u);
            let a = all.alpha[i];
            let mut da = [0.0; 3];
            for (r, row) in g.grad.iter().enumerate() {
                da[r] = row[0] * a[0] + row[1] * a[1] + row[2] * a[2];
            }
            for c in 0..3 {
                all.x[i][c] += u[c] * h;
                all.alpha[i][c] += da[c] * h;
            }
            if f_relax > 0.0 {
                all.alpha[i] = relaxed(all.alpha[i], &own[i].grad, f_relax);
            }
            all.sigma[i] = (all.sigma[i] * all.sigma[i] + nu2h).sqrt();
        }
    }

    /// Removes the particles beyond the cut-off and stops the run at a blown-up one
    /// (|α| > `max_strength`, a core or a position not finite).
    pub(super) fn cut_off(
        &self,
        all: &mut Particles,
        poses: &[BladePose],
        diag: &mut StepDiagnostics,
        step: u64,
    ) -> Result<(), PropellerError> {
        let sigma = self.cfg.core_radius;
        let before = all.len();
        let hubs: Vec<V3> = poses.iter().map(|p| p.hub).collect();
        let (cx, cr) = (self.cfg.cutoff_x, self.cfg.cutoff_radius);
        let xs = all.x.clone();
        let owners = all.owner.clone();
        all.retain(|i| {
            let x = xs[i];
            let far_x = cx.is_some_and(|c| x[0] > c);
            let far_r = cr.is_some_and(|r| (V3::from(x) - hubs[owners[i] as usize]).norm() > r);
            !(far_x || far_r)
        });
        diag.removed += before - all.len();
        for i in 0..all.len() {
            let a = all.alpha[i];
            let mag = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            diag.max_alpha = diag.max_alpha.max(mag);
            let ok = mag.is_finite()
                && mag <= self.cfg.max_strength
                && all.sigma[i].is_finite()
                && all.sigma[i] > 0.0
                && all.sigma[i] < 100.0 * sigma
                && all.x[i].iter().all(|v| v.is_finite());
            if !ok {
                return Err(PropellerError::Failed {
                    propeller: self.rotors[all.owner[i] as usize].name.clone(),
                    step,
                    msg: format!(
                        "particle {i} blew up (|α| = {mag:e} m³/s, σ = {:e} m, x = {:?}); lower the time step or raise the core",
                        all.sigma[i], all.x[i]
                    ),
                });
            }
        }
        Ok(())
    }
}

/// Relaxation of a strength `alpha` towards the direction of the vorticity ω = ∇ × u of the
/// velocity gradient `grad` (grad[i][l] = ∂u_i/∂x_l) by the factor `f`: the part of α across ω
/// decays by f, the part along it stays, α ← (1 − f)·α + f·(α·ω̂)·ω̂.
///
/// Pedrizzetti's relaxation as FLOWVPM applies it, α ← (1 − f)·α + f·|α|·ω̂, turns α instead and
/// keeps |α|; where particles of different directions overlap (the shed and trailing lines of a
/// sheet) that lengthens their sum (two crossed particles relaxed fully: √2 of it), and on the
/// isolated propeller the wake's impulse grew 4.5 % faster than the blades' lift thrust over the
/// first two revolutions (0.35 % without relaxation; tests/isolated.rs). The projection only
/// removes the components across the local vorticity, which are what the stretching amplifies
/// in a blow-up, conserves the sum of particles that share ω̂, and never flips or lengthens α.
/// Where ω vanishes (a lone particle) α is left alone.
fn relaxed(alpha: [f64; 3], grad: &[[f64; 3]; 3], f: f64) -> [f64; 3] {
    let w = [
        grad[2][1] - grad[1][2],
        grad[0][2] - grad[2][0],
        grad[1][0] - grad[0][1],
    ];
    let nw2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    if nw2.is_nan() || nw2 <= 0.0 {
        return alpha;
    }
    let k = f * (alpha[0] * w[0] + alpha[1] * w[1] + alpha[2] * w[2]) / nw2;
    [
        (1.0 - f) * alpha[0] + k * w[0],
        (1.0 - f) * alpha[1] + k * w[1],
        (1.0 - f) * alpha[2] + k * w[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The relaxation on a vortex ring of particles (radius R, N particles, spacing
    /// 2πR/N = σ/2, α tangent): by the ring's mirror symmetry through any particle and the axis,
    /// the other particles' vorticity at a particle is exactly tangent, so the relaxation leaves a
    /// tangent α unchanged (to round-off), and a reversed one too (it is along ω̂: no flip); from
    /// an angle θ off the tangent, (1 − f)·α + f·(α·t̂)·t̂ keeps the tangent part |α|·cos θ and
    /// shrinks the rest to (1 − f)·|α|·sin θ: tan θ' = (1 − f)·tan θ, 14.30° from θ = 20° at
    /// f = 0.3, |α'| = 0.9697·|α|. A wrong component in the curl would tilt ω̂ off the tangent
    /// and change the tangent α; a relaxation that turned α towards ω̂ would flip the reversed one.
    #[test]
    fn relaxation_turns_a_tilted_ring_particle_back_to_the_ring() {
        use crate::vpm::direct::induced_direct;
        let (r, n, gamma) = (0.1_f64, 64usize, 0.5_f64);
        let ds = 2.0 * std::f64::consts::PI * r / n as f64;
        let sigma = 2.0 * ds;
        let tangent = |k: usize| {
            let phi = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            [-phi.sin(), phi.cos(), 0.0]
        };
        let mut x = Vec::new();
        let mut alpha = Vec::new();
        for k in 0..n {
            let phi = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            x.push([r * phi.cos(), r * phi.sin(), 0.0]);
            let t = tangent(k);
            alpha.push([gamma * ds * t[0], gamma * ds * t[1], 0.0]);
        }
        let f = 0.3;
        let sig = vec![sigma; n];
        let field_at_0 = |alpha: &[[f64; 3]]| {
            let src = crate::vpm::Sources {
                x: &x,
                alpha,
                sigma: &sig,
            };
            induced_direct(&x[..1], src)[0]
        };
        let g = field_at_0(&alpha);
        // The premise: the other particles' vorticity at particle 0 is along its tangent t̂.
        let w = [
            g.grad[2][1] - g.grad[1][2],
            g.grad[0][2] - g.grad[2][0],
            g.grad[1][0] - g.grad[0][1],
        ];
        let t = tangent(0);
        let wn = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        let omega_sign = (w[0] * t[0] + w[1] * t[1] + w[2] * t[2]) / wn;
        assert!((omega_sign - 1.0).abs() < 1e-12, "ω̂·t̂ = {omega_sign}");
        for a0 in [alpha[0], alpha[0].map(|v| -v)] {
            let a = relaxed(a0, &g.grad, f);
            for c in 0..3 {
                assert!(
                    (a[c] - a0[c]).abs() < 1e-12 * gamma * ds,
                    "{a:?} against {a0:?}"
                );
            }
        }
        // Particle 0 tilted by 20° out of the ring's plane (its own strength does not enter the
        // vorticity at itself: the self term is zero).
        let th = 20f64.to_radians();
        let tilted = [
            gamma * ds * th.cos() * t[0],
            gamma * ds * th.cos() * t[1],
            gamma * ds * th.sin(),
        ];
        alpha[0] = tilted;
        let a = relaxed(tilted, &field_at_0(&alpha).grad, f);
        let along = a[0] * t[0] + a[1] * t[1];
        let angle = a[2].atan2(along).to_degrees();
        let exact = ((1.0 - f) * th.tan()).atan().to_degrees();
        assert!((exact - 14.30).abs() < 0.01, "{exact}");
        assert!(
            (angle - exact).abs() < 1e-9,
            "θ' = {angle}° against {exact}°"
        );
        let na = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        let mag = (th.cos().powi(2) + ((1.0 - f) * th.sin()).powi(2)).sqrt();
        assert!((mag - 0.9697).abs() < 1e-4, "{mag}");
        assert!(
            (na / (gamma * ds) - mag).abs() < 1e-12,
            "|α'|/|α| = {}",
            na / (gamma * ds)
        );
    }
}
