//! Viscous vortex particles (paper §2.4): Gaussian-regularised particles, their velocity and
//! velocity gradient (eqs. 6–8), direct and tree summation, evolution (eqs. 10–11), shedding
//! (eq. 12) and straight vortex segments (blade bound vortices, the aero lattice).

pub mod direct;
pub mod kernel;
mod local;
pub mod particles;
pub mod segments;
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
