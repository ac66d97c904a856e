//! Direct O(N·M) summation of the particle field at a set of targets: rayon over blocks of
//! targets, the vectorised kernel over all sources ([`super::kernel::p2p_induced`]). Each target's
//! sum runs in the same order whatever the thread count, so results are bit-identical run to run.

use super::kernel::{p2p_induced, p2p_leaf_f32, Soa, SoaSources};
use super::{Induced, Sources};
use rayon::prelude::*;

/// Targets per rayon task.
const TARGET_BLOCK: usize = 16;

/// Velocity and gradient at every target from every source (eqs. 6–8).
pub fn induced_direct(targets: &[[f64; 3]], src: Sources<'_>) -> Vec<Induced> {
    induced_direct_soa(targets, &SoaSources::new(src))
}

/// As [`induced_direct`] with the sources already in structure-of-arrays form.
pub fn induced_direct_soa(targets: &[[f64; 3]], soa: &SoaSources) -> Vec<Induced> {
    let mut out = vec![Induced::default(); targets.len()];
    out.par_chunks_mut(TARGET_BLOCK)
        .zip(targets.par_chunks(TARGET_BLOCK))
        .for_each(|(o, t)| p2p_induced(t, soa, 0..soa.len(), o));
    out
}

/// Targets per rayon task of [`induced_direct_about`]: its groups are a blade's few points.
const POINT_BLOCK: usize = 3;

/// As [`induced_direct_soa`] for groups of targets each near its own centre (a rotor's blade
/// points about its hub), in single precision: each group's sources relative to its centre
/// ([`p2p_leaf_f32`], the tree's near-field sum, lanes added in f64), so that the separations
/// that matter, those within some tens of centimetres, keep ~1e-8 m; within 1e-5 of the
/// largest component of the f64 sum (the kernel's test), twice the lanes per instruction.
/// Returns each group's fields in its targets' order.
pub fn induced_direct_about(
    groups: &[(&[[f64; 3]], [f64; 3])],
    soa: &SoaSources,
) -> Vec<Vec<Induced>> {
    let n = soa.len();
    let moved: Vec<Soa<f32>> = groups
        .par_iter()
        .map(|(_, c)| {
            let mut m = Soa::<f32>::with_capacity(n);
            m.push_relative(soa, 0..n, c);
            m
        })
        .collect();
    let mut out: Vec<Vec<Induced>> = groups
        .iter()
        .map(|(t, _)| vec![Induced::default(); t.len()])
        .collect();
    // (group, its targets of the task, their fields)
    type Task<'a> = (usize, &'a [[f64; 3]], &'a mut [Induced]);
    let tasks: Vec<Task<'_>> = out
        .iter_mut()
        .zip(groups)
        .enumerate()
        .flat_map(|(g, (o, (t, _)))| {
            o.chunks_mut(POINT_BLOCK)
                .zip(t.chunks(POINT_BLOCK))
                .map(move |(o, t)| (g, t, o))
        })
        .collect();
    tasks
        .into_par_iter()
        .for_each(|(g, t, o)| p2p_leaf_f32(t, &groups[g].1, &moved[g], 0..n, o));
    out
}

/// Velocity only at every target: [`induced_direct`]'s u (the vectorised sum, gradient and
/// all: a velocity-only variant of the kernel ran 15–20 % slower on this Zen 4, the factors'
/// exponential and fit are what costs).
pub fn velocity_direct(targets: &[[f64; 3]], src: Sources<'_>) -> Vec<[f64; 3]> {
    induced_direct(targets, src)
        .into_iter()
        .map(|i| i.u)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`induced_direct_about`] equals the f64 direct sum to single-precision rounding: two
    /// groups of blade-like points about centres metres apart, 300 sources spread over 4 m
    /// (cores 0.0195 m, X-HALE), some within a core of the points. Bound: 1e-5 of the largest
    /// component (the kernel's f32 leaf-sum test; f32 ε = 6e-8 over a few hundred terms).
    #[test]
    fn groups_about_centres_match_the_f64_sum() {
        let mut x = Vec::new();
        let mut a = Vec::new();
        for k in 0..300 {
            let f = k as f64;
            x.push([
                0.3 * (f * 0.61).sin(),
                -2.0 + 4.0 * f / 300.0,
                0.1 * (f * 1.3).cos(),
            ]);
            a.push([1e-4 * (f * 0.2).cos(), 2e-4 * (f * 0.9).sin(), 5e-5]);
        }
        let s = vec![0.0195; x.len()];
        let soa = SoaSources::new(Sources {
            x: &x,
            alpha: &a,
            sigma: &s,
        });
        let centres = [[0.0, -1.0, 0.0], [0.0, 1.0, -0.023]];
        let points: Vec<Vec<[f64; 3]>> = centres
            .iter()
            .map(|c| {
                (0..9)
                    .map(|j| [c[0], c[1] + 0.0155 * j as f64, c[2] + 0.001 * j as f64])
                    .collect()
            })
            .collect();
        let groups: Vec<(&[[f64; 3]], [f64; 3])> = points
            .iter()
            .zip(centres)
            .map(|(p, c)| (p.as_slice(), c))
            .collect();
        let got = induced_direct_about(&groups, &soa);
        for (p, g) in points.iter().zip(&got) {
            let want = induced_direct_soa(p, &soa);
            for (d, f) in want.iter().zip(g) {
                let su = d.u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let sg = d.grad.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
                assert!(su > 0.0);
                for i in 0..3 {
                    assert!((d.u[i] - f.u[i]).abs() <= 1e-5 * su, "{:?} {:?}", d.u, f.u);
                    for l in 0..3 {
                        assert!((d.grad[i][l] - f.grad[i][l]).abs() <= 1e-5 * sg);
                    }
                }
            }
        }
    }
}
