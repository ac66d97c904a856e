//! Direct O(N·M) summation of the particle field at a set of targets (rayon over targets).

use super::kernel::{particle_induced, particle_velocity};
use super::{Induced, Sources};
use rayon::prelude::*;

/// Velocity and gradient at every target from every source (eqs. 6–8).
pub fn induced_direct(targets: &[[f64; 3]], src: Sources<'_>) -> Vec<Induced> {
    targets
        .par_iter()
        .with_min_len(16)
        .map(|x| {
            let mut out = Induced::default();
            for p in 0..src.x.len() {
                particle_induced(
                    x,
                    &src.x[p],
                    &src.alpha[p],
                    src.sigma[p],
                    &mut out.u,
                    &mut out.grad,
                );
            }
            out
        })
        .collect()
}

/// Velocity only at every target.
pub fn velocity_direct(targets: &[[f64; 3]], src: Sources<'_>) -> Vec<[f64; 3]> {
    targets
        .par_iter()
        .with_min_len(16)
        .map(|x| {
            let mut u = [0.0; 3];
            for p in 0..src.x.len() {
                particle_velocity(x, &src.x[p], &src.alpha[p], src.sigma[p], &mut u);
            }
            u
        })
        .collect()
}
