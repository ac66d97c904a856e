//! Gaussian-regularised vortex particles (paper §2.4): their velocity and velocity gradient
//! (eqs. 6–8), summed directly or by the treecode ([`tree`]), and straight vortex segments (blade
//! bound vortices, the aero lattice). propeller-node evolves its wake with them (stretching,
//! diffusion, shedding: `propeller_node::ll_vvp`); aero-node sums the propeller's particles at
//! its lattice with the same tree.

pub mod direct;
pub mod kernel;
mod local;
pub mod particles;
pub mod segments;
#[cfg(feature = "stats")]
pub mod stats;
pub mod tree;

/// Velocity and velocity gradient at a target: `u` and `grad[i][l] = ∂u_i/∂x_l`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Induced {
    pub u: [f64; 3],
    pub grad: [[f64; 3]; 3],
}

impl Induced {
    pub fn add(&mut self, o: &Induced) {
        for i in 0..3 {
            self.u[i] += o.u[i];
            for l in 0..3 {
                self.grad[i][l] += o.grad[i][l];
            }
        }
    }
}

/// Sources of the particle field: positions, vector strengths α = ω·vol and cores σ.
#[derive(Debug, Clone, Copy)]
pub struct Sources<'a> {
    pub x: &'a [[f64; 3]],
    pub alpha: &'a [[f64; 3]],
    pub sigma: &'a [f64],
}

/// Relative RMS error of `approx` against `exact`, over all targets: (velocity, gradient), each
/// √(Σ|approx − exact|² / Σ|exact|²) — how the tree's error against the direct sum is stated.
pub fn relative_rms(exact: &[Induced], approx: &[Induced]) -> (f64, f64) {
    let (mut eu, mut su, mut eg, mut sg) = (0.0, 0.0, 0.0, 0.0);
    for (a, b) in exact.iter().zip(approx) {
        for i in 0..3 {
            eu += (a.u[i] - b.u[i]).powi(2);
            su += a.u[i].powi(2);
            for l in 0..3 {
                eg += (a.grad[i][l] - b.grad[i][l]).powi(2);
                sg += a.grad[i][l].powi(2);
            }
        }
    }
    ((eu / su).sqrt(), (eg / sg).sqrt())
}
