//! The wake's particles over one sub-step (paper §2.4): convection (eq. 11) and stretching
//! (eq. 10, classical (α·∇)u) by explicit Euler, viscous diffusion by core spreading
//! σ² ← σ² + 2νh, optionally the relaxation of the strengths towards the particles' own
//! vorticity; then the cut-off and the blow-up check.

use super::{LlVvp, StepDiagnostics};
use crate::error::PropellerError;
use crate::kinematics::V3;
use crate::rotor::BladePose;
use crate::vpm::kernel::SoaSources;
use crate::vpm::particles::Particles;

impl LlVvp {
    /// Moves every particle of `all` over h with the air, stretches and spreads it, in one sum
    /// per sub-step over the sources as they are after shedding: the particles with the new
    /// sheet, the `lattice` (fixed over the step) and the blades' `bound` vortices of the final
    /// Γ; with `relaxation` > 0 the particles' own field is summed apart for the relaxation.
    pub(super) fn convect(
        &self,
        all: &mut Particles,
        lattice: &Particles,
        bound: &Particles,
        h: f64,
    ) {
        let f_relax = self.cfg.relaxation;
        let (ind, own) = if f_relax > 0.0 {
            let own = self.field(&all.x, &SoaSources::new(all.sources()));
            let rest = SoaSources::concat(&[lattice.sources(), bound.sources()]);
            let mut ind = self.field(&all.x, &rest);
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

/// Pedrizzetti's relaxation of a strength `alpha` towards the vorticity ω = ∇ × u of the
/// velocity gradient `grad` (grad[i][l] = ∂u_i/∂x_l) by the factor `f`: the direction turns
/// towards ω, the magnitude |α| is kept as the weight of the new direction. Where ω vanishes
/// (a lone particle) α is left alone.
fn relaxed(alpha: [f64; 3], grad: &[[f64; 3]; 3], f: f64) -> [f64; 3] {
    let w = [
        grad[2][1] - grad[1][2],
        grad[0][2] - grad[2][0],
        grad[1][0] - grad[0][1],
    ];
    let nw = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    if nw.is_nan() || nw <= 0.0 {
        return alpha;
    }
    let na = (alpha[0] * alpha[0] + alpha[1] * alpha[1] + alpha[2] * alpha[2]).sqrt();
    let k = f * na / nw;
    [
        (1.0 - f) * alpha[0] + k * w[0],
        (1.0 - f) * alpha[1] + k * w[1],
        (1.0 - f) * alpha[2] + k * w[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pedrizzetti's relaxation on a vortex ring of particles (radius R, N particles, spacing
    /// 2πR/N = σ/2, α tangent): by the ring's mirror symmetry through any particle and the axis,
    /// the other particles' vorticity at a particle is exactly tangent, so the relaxation leaves a
    /// tangent α unchanged (to round-off) and turns a tilted one back: from an angle θ off the
    /// tangent, (1 − f)·â + f·ω̂ makes tan θ' = (1 − f)·sin θ / ((1 − f)·cos θ + f), 14.03° from
    /// θ = 20° at f = 0.3, with |α| kept to first order. A sign slip in the curl would turn it
    /// away (θ' > θ) and a missing weight |α| would scale the strength by |ω|.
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
        // Tangent: unchanged.
        let sig = vec![sigma; n];
        let src = crate::vpm::Sources {
            x: &x,
            alpha: &alpha,
            sigma: &sig,
        };
        let ind = induced_direct(&x[..1], src);
        let a = relaxed(alpha[0], &ind[0].grad, f);
        for c in 0..3 {
            assert!(
                (a[c] - alpha[0][c]).abs() < 1e-12 * gamma * ds,
                "{a:?} against {:?}",
                alpha[0]
            );
        }
        // Particle 0 tilted by 20° out of the ring's plane (its own strength does not enter the
        // vorticity at itself: the self term is zero).
        let th = 20f64.to_radians();
        let t = tangent(0);
        let tilted = [
            gamma * ds * th.cos() * t[0],
            gamma * ds * th.cos() * t[1],
            gamma * ds * th.sin(),
        ];
        alpha[0] = tilted;
        let src = crate::vpm::Sources {
            x: &x,
            alpha: &alpha,
            sigma: &sig,
        };
        let ind = induced_direct(&x[..1], src);
        let a = relaxed(tilted, &ind[0].grad, f);
        let along = a[0] * t[0] + a[1] * t[1];
        let angle = a[2].atan2(along).to_degrees();
        let exact = ((1.0 - f) * th.sin())
            .atan2((1.0 - f) * th.cos() + f)
            .to_degrees();
        assert!((exact - 14.03).abs() < 0.01, "{exact}");
        assert!(
            (angle - exact).abs() < 1e-9,
            "θ' = {angle}° against {exact}°"
        );
        let na = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        // |(1 − f)·â + f·t̂| = √((1 − f)² + f² + 2f(1 − f)·cos θ): 0.9964 of |α| at 20°.
        let mag = ((1.0 - f).powi(2) + f * f + 2.0 * f * (1.0 - f) * th.cos()).sqrt();
        assert!(
            (na / (gamma * ds) - mag).abs() < 1e-12,
            "|α'|/|α| = {}",
            na / (gamma * ds)
        );
    }
}
