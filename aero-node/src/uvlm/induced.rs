//! Induced velocities: regularised Biot–Savart segments, vortex rings, and the external field
//! the propeller node ships (Gaussian vortex particles and blade bound segments).

use crate::error::{AeroError, Result};
use nalgebra::Vector3;
use rayon::prelude::*;
use schemas::v1;
use std::sync::Arc;

const FOUR_PI: f64 = 4.0 * std::f64::consts::PI;

/// Biot–Savart factor of a straight vortex segment of unit circulation, from r1 = p − a and
/// r2 = p − b (Katz & Plotkin, *Low-Speed Aerodynamics*, eq. 10.115, with the regularisation
/// |r1×r2|² → |r1×r2|² + (δ·|r0|)² so the velocity vanishes smoothly on the segment's line
/// instead of diverging):
///   v = (r1 × r2)·K,  K = r0·(r1/|r1| − r2/|r2|) / (4π·(|r1 × r2|² + δ²|r0|²)),
/// r0 = b − a = r1 − r2, δ the core radius; written K = (r0·r1·|r2| − r0·r2·|r1|)/(4π·den·|r1|·|r2|)
/// (one division). Returns (r1 × r2, K). Branch-free so that loops over many segments
/// vectorise: K = 0 on a degenerate segment or at its end points (a tiny absolute floor).
#[inline(always)]
fn segment_kernel(r1: [f64; 3], r2: [f64; 3], core_sq: f64) -> ([f64; 3], f64) {
    let n1 = (r1[0] * r1[0] + r1[1] * r1[1] + r1[2] * r1[2]).sqrt();
    let n2 = (r2[0] * r2[0] + r2[1] * r2[1] + r2[2] * r2[2]).sqrt();
    segment_kernel_with_norms(r1, n1, r2, n2, core_sq)
}

/// [`segment_kernel`] with the distances n1 = |r1|, n2 = |r2| given (shared by the segments
/// meeting at a vertex).
#[inline(always)]
pub fn segment_kernel_with_norms(
    r1: [f64; 3],
    n1: f64,
    r2: [f64; 3],
    n2: f64,
    core_sq: f64,
) -> ([f64; 3], f64) {
    let r0 = [r1[0] - r2[0], r1[1] - r2[1], r1[2] - r2[2]];
    let c = [
        r1[1] * r2[2] - r1[2] * r2[1],
        r1[2] * r2[0] - r1[0] * r2[2],
        r1[0] * r2[1] - r1[1] * r2[0],
    ];
    let l0sq = r0[0] * r0[0] + r0[1] * r0[1] + r0[2] * r0[2];
    let den = c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + core_sq * l0sq;
    let d1 = r0[0] * r1[0] + r0[1] * r1[1] + r0[2] * r1[2];
    let d2 = r0[0] * r2[0] + r0[1] * r2[1] + r0[2] * r2[2];
    let k = (d1 * n2 - d2 * n1) / (FOUR_PI * den * (n1 * n2));
    let bad = (den <= 1e-24 * l0sq.max(1e-300)) | (n1 < 1e-14) | (n2 < 1e-14) | (l0sq == 0.0);
    (c, if bad { 0.0 } else { k })
}

/// Velocity induced at `p` by a straight vortex segment from `a` to `b` of unit circulation
/// (regularised Biot–Savart, see [`segment_kernel`]). Reversing the segment negates the
/// result exactly.
#[inline]
pub fn segment_velocity(
    p: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    core: f64,
) -> Vector3<f64> {
    let r1 = [p.x - a.x, p.y - a.y, p.z - a.z];
    let r2 = [p.x - b.x, p.y - b.y, p.z - b.z];
    let (c, k) = segment_kernel(r1, r2, core * core);
    Vector3::new(c[0] * k, c[1] * k, c[2] * k)
}

/// Straight vortex segments in structure-of-arrays form, for evaluating all of them at many
/// points with a tight loop (no allocation, vectorisable).
#[derive(Debug, Clone, Default)]
pub struct SegmentArrays {
    pub ax: Vec<f64>,
    pub ay: Vec<f64>,
    pub az: Vec<f64>,
    pub bx: Vec<f64>,
    pub by: Vec<f64>,
    pub bz: Vec<f64>,
}

impl SegmentArrays {
    /// Append the segment a → b.
    pub fn push(&mut self, a: &Vector3<f64>, b: &Vector3<f64>) {
        self.ax.push(a.x);
        self.ay.push(a.y);
        self.az.push(a.z);
        self.bx.push(b.x);
        self.by.push(b.y);
        self.bz.push(b.z);
    }

    /// Number of segments.
    pub fn len(&self) -> usize {
        self.ax.len()
    }

    /// True without segments.
    pub fn is_empty(&self) -> bool {
        self.ax.is_empty()
    }

    simd_dispatch! {
        /// Σ_k Γ_k·v_k(p) over segments s0..s1 with circulations `gamma[k]`: the kernels in
        /// vectorisable chunks, then summed in index order (reproducible).
        pub fn sum_velocity = SegmentArrays => sum_velocity_gen(
            &self,
            p: &Vector3<f64>,
            core: f64,
            s0: usize,
            s1: usize,
            gamma: &[f64]
        ) -> Vector3<f64>
    }

    #[inline(always)]
    fn sum_velocity_gen(
        &self,
        p: &Vector3<f64>,
        core: f64,
        s0: usize,
        s1: usize,
        gamma: &[f64],
    ) -> Vector3<f64> {
        const CHUNK: usize = 32;
        let core_sq = core * core;
        let mut v = [0.0; 3];
        let mut start = s0;
        while start < s1 {
            let end = (start + CHUNK).min(s1);
            let len = end - start;
            let mut u = [[0.0; CHUNK]; 3];
            let (ax, ay, az) = (
                &self.ax[start..end],
                &self.ay[start..end],
                &self.az[start..end],
            );
            let (bx, by, bz) = (
                &self.bx[start..end],
                &self.by[start..end],
                &self.bz[start..end],
            );
            let g = &gamma[start..end];
            for k in 0..len {
                let r1 = [p.x - ax[k], p.y - ay[k], p.z - az[k]];
                let r2 = [p.x - bx[k], p.y - by[k], p.z - bz[k]];
                let (c, f) = segment_kernel(r1, r2, core_sq);
                let fg = f * g[k];
                u[0][k] = c[0] * fg;
                u[1][k] = c[1] * fg;
                u[2][k] = c[2] * fg;
            }
            for ((a, b), c) in u[0][..len].iter().zip(&u[1][..len]).zip(&u[2][..len]) {
                v[0] += a;
                v[1] += b;
                v[2] += c;
            }
            start = end;
        }
        Vector3::new(v[0], v[1], v[2])
    }
}

/// Velocity induced at `p` by a vortex ring of unit circulation with corners `c[0..4]`
/// (circulation positive in the order 0 → 1 → 2 → 3 → 0).
#[inline]
pub fn ring_velocity(p: &Vector3<f64>, c: &[Vector3<f64>; 4], core: f64) -> Vector3<f64> {
    segment_velocity(p, &c[0], &c[1], core)
        + segment_velocity(p, &c[1], &c[2], core)
        + segment_velocity(p, &c[2], &c[3], core)
        + segment_velocity(p, &c[3], &c[0], core)
}

/// Coefficients of the exponent's polynomial in t, highest power first (Numerical Recipes §6.2).
const ERFC_POLY: [f64; 9] = [
    0.170_872_77,
    -0.822_152_23,
    1.488_515_87,
    -1.135_203_98,
    0.278_868_07,
    -0.186_288_06,
    0.096_784_18,
    0.374_091_96,
    1.000_023_68,
];

/// Complementary error function, rational Chebyshev approximation with fractional error
/// below 1.2e-7 everywhere (Press et al., *Numerical Recipes*, §6.2 `erfcc`).
pub fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    // Horner's rule, innermost term first: the same operations in the same order as the
    // nested form c₀ + t·(c₁ + t·(…)).
    let p = ERFC_POLY[1..]
        .iter()
        .fold(ERFC_POLY[0], |acc, c| c + t * acc);
    let ans = t * (-z * z - 1.26551223 + t * p).exp();
    if x >= 0.0 {
        ans
    } else {
        2.0 - ans
    }
}

/// Gaussian smoothing of a vortex particle's Biot–Savart kernel,
/// g(ρ) = erf(ρ/√2) − √(2/π)·ρ·e^(−ρ²/2), ρ = |r|/σ (Winckelmans & Leonard 1993).
#[inline]
pub fn gaussian_g(rho: f64) -> f64 {
    if rho > 8.0 {
        return 1.0;
    }
    1.0 - erfc(rho / std::f64::consts::SQRT_2)
        - (2.0 / std::f64::consts::PI).sqrt() * rho * (-0.5 * rho * rho).exp()
}

/// Velocity induced at `p` by a Gaussian vortex particle at `x` of vector strength α (m³/s)
/// and core σ: u = g(|r|/σ)/(4π|r|³) · α × r, r = p − x.
#[inline]
pub fn particle_velocity(
    p: &Vector3<f64>,
    x: &Vector3<f64>,
    alpha: &Vector3<f64>,
    sigma: f64,
) -> Vector3<f64> {
    let r = p - x;
    let d = r.norm();
    if d < 1e-14 || sigma <= 0.0 {
        return Vector3::zeros();
    }
    let g = gaussian_g(d / sigma);
    alpha.cross(&r) * (g / (FOUR_PI * d * d * d))
}

/// Gaussian vortex particles in structure-of-arrays form, so that the velocity they induce at a
/// point is a loop the compiler vectorises.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParticleArrays {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub ax: Vec<f64>,
    pub ay: Vec<f64>,
    pub az: Vec<f64>,
    pub sigma: Vec<f64>,
}

/// Beyond ρ = |r|/σ = 8 the Gaussian's g(ρ) is 1 to double precision ([`gaussian_g`]).
const RHO_FAR_SQ: f64 = 64.0;

/// Independent partial sums per lane (the compiler does not reassociate floating-point sums,
/// so the lanes are written out for it).
const LANES: usize = 8;

impl ParticleArrays {
    pub fn push(&mut self, x: &Vector3<f64>, alpha: &Vector3<f64>, sigma: f64) {
        self.x.push(x.x);
        self.y.push(x.y);
        self.z.push(x.z);
        self.ax.push(alpha.x);
        self.ay.push(alpha.y);
        self.az.push(alpha.z);
        self.sigma.push(sigma);
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The sum of [`particle_velocity`] over the particles at `p`: every particle's singular
    /// velocity α × r/(4π|r|³) in a vectorised pass, then, for those within 8σ of `p`, the
    /// Gaussian core's correction (g(ρ) − 1) times it.
    pub fn velocity(&self, p: &Vector3<f64>) -> Vector3<f64> {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("fma") {
                // SAFETY: the CPU has the features the function is compiled for.
                return unsafe { particles_avx512(self, p) };
            }
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                // SAFETY: as above.
                return unsafe { particles_avx2(self, p) };
            }
        }
        particles_gen(self, p)
    }
}

/// Lanes `j0..j0 + LANES` of the singular sum, added to `acc`; true if one is within 8σ.
#[inline(always)]
fn particles_lanes(
    s: &ParticleArrays,
    j0: usize,
    p: &Vector3<f64>,
    acc: &mut [[f64; LANES]; 3],
) -> bool {
    let lane = |v: &Vec<f64>| -> [f64; LANES] { v[j0..j0 + LANES].try_into().unwrap() };
    let (x, y, z) = (lane(&s.x), lane(&s.y), lane(&s.z));
    let (ax, ay, az, sg) = (lane(&s.ax), lane(&s.ay), lane(&s.az), lane(&s.sigma));
    let mut close = false;
    for l in 0..LANES {
        let (rx, ry, rz) = (p.x - x[l], p.y - y[l], p.z - z[l]);
        let d2 = rx * rx + ry * ry + rz * rz;
        let k = if d2 > 1e-28 {
            1.0 / (FOUR_PI * d2 * d2.sqrt())
        } else {
            0.0
        };
        acc[0][l] += (ay[l] * rz - az[l] * ry) * k;
        acc[1][l] += (az[l] * rx - ax[l] * rz) * k;
        acc[2][l] += (ax[l] * ry - ay[l] * rx) * k;
        close |= d2 < RHO_FAR_SQ * sg[l] * sg[l];
    }
    close
}

/// The Gaussian core's correction of particle `j` at `p` (zero beyond 8σ).
#[inline(always)]
fn core_correction(s: &ParticleArrays, j: usize, p: &Vector3<f64>) -> Vector3<f64> {
    let r = Vector3::new(p.x - s.x[j], p.y - s.y[j], p.z - s.z[j]);
    let d2 = r.norm_squared();
    let sg = s.sigma[j];
    if d2 >= RHO_FAR_SQ * sg * sg || d2 <= 1e-28 {
        return Vector3::zeros();
    }
    let d = d2.sqrt();
    let a = Vector3::new(s.ax[j], s.ay[j], s.az[j]);
    a.cross(&r) * ((gaussian_g(d / sg) - 1.0) / (FOUR_PI * d2 * d))
}

#[inline(always)]
fn particles_gen(s: &ParticleArrays, p: &Vector3<f64>) -> Vector3<f64> {
    let n = s.len();
    let full = n - n % LANES;
    let mut acc = [[0.0f64; LANES]; 3];
    let mut corr = Vector3::zeros();
    for j0 in (0..full).step_by(LANES) {
        if particles_lanes(s, j0, p, &mut acc) {
            for j in j0..j0 + LANES {
                corr += core_correction(s, j, p);
            }
        }
    }
    let mut u = Vector3::new(
        acc[0].iter().sum::<f64>(),
        acc[1].iter().sum::<f64>(),
        acc[2].iter().sum::<f64>(),
    );
    for j in full..n {
        u += particle_velocity(
            p,
            &Vector3::new(s.x[j], s.y[j], s.z[j]),
            &Vector3::new(s.ax[j], s.ay[j], s.az[j]),
            s.sigma[j],
        );
    }
    u + corr
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn particles_avx512(s: &ParticleArrays, p: &Vector3<f64>) -> Vector3<f64> {
    particles_gen(s, p)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn particles_avx2(s: &ParticleArrays, p: &Vector3<f64>) -> Vector3<f64> {
    particles_gen(s, p)
}

/// From this many particles [`ExternalInduction::from_wire`] builds the propeller's treecode
/// (`vpm::tree`) over them and [`ExternalInduction::velocities`] evaluates it, instead of
/// summing every particle at every point.
pub const TREE_MIN_PARTICLES: usize = 2000;
/// The tree's opening angle: the propeller node's default, relative RMS error ~5e-6 on the
/// X-HALE wake (`vpm::tree`'s module doc) and 1e-6-level on the lattice's points
/// (`tree_sum_of_the_propeller_particles_matches_the_direct_sum`).
pub const TREE_THETA: f64 = 0.4;

/// External vorticity received on the bus (propeller wake particles, blade bound segments).
#[derive(Debug, Clone, Default)]
pub struct ExternalInduction {
    pub particles: ParticleArrays,
    pub segment_start: Vec<Vector3<f64>>,
    pub segment_end: Vec<Vector3<f64>>,
    pub segment_gamma: Vec<f64>,
    pub segment_core: f64,
    /// The particles' tree, built by `from_wire` from [`TREE_MIN_PARTICLES`] on (derived data:
    /// not compared).
    tree: Option<Arc<vpm::tree::Tree>>,
}

impl PartialEq for ExternalInduction {
    fn eq(&self, o: &Self) -> bool {
        self.particles == o.particles
            && self.segment_start == o.segment_start
            && self.segment_end == o.segment_end
            && self.segment_gamma == o.segment_gamma
            && self.segment_core == o.segment_core
    }
}

fn vecs(what: &str, v: &[f64], n: usize, step: u64) -> Result<Vec<Vector3<f64>>> {
    if v.len() != 3 * n {
        return Err(AeroError::BeamState(format!(
            "step {step}: particles.{what} has {} numbers, expected 3·{n}",
            v.len()
        )));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(AeroError::BeamState(format!(
            "step {step}: particles.{what} of entry {} is non-finite",
            i / 3
        )));
    }
    Ok(v.chunks_exact(3)
        .map(|c| Vector3::new(c[0], c[1], c[2]))
        .collect())
}

impl ExternalInduction {
    /// Read the propeller's particle field, refusing mis-sized or non-finite data.
    pub fn from_wire(p: &v1::ParticleField, step: u64) -> Result<Self> {
        let n = p.position.len() / 3;
        let mut out = ExternalInduction::default();
        let position = vecs("position", &p.position, n, step)?;
        let strength = vecs("strength", &p.strength, n, step)?;
        if p.sigma.len() != n {
            return Err(AeroError::BeamState(format!(
                "step {step}: particles.sigma has {} values for {n} particles",
                p.sigma.len()
            )));
        }
        if let Some(i) = p.sigma.iter().position(|s| !s.is_finite() || *s <= 0.0) {
            return Err(AeroError::BeamState(format!(
                "step {step}: particles.sigma of particle {i} is {} (must be finite and > 0)",
                p.sigma[i]
            )));
        }
        for ((x, a), sigma) in position.iter().zip(&strength).zip(&p.sigma) {
            out.particles.push(x, a, *sigma);
        }
        if n >= TREE_MIN_PARTICLES {
            let xs: Vec<[f64; 3]> = position.iter().map(|v| [v.x, v.y, v.z]).collect();
            let alphas: Vec<[f64; 3]> = strength.iter().map(|v| [v.x, v.y, v.z]).collect();
            let src = vpm::Sources {
                x: &xs,
                alpha: &alphas,
                sigma: &p.sigma,
            };
            out.tree = Some(Arc::new(vpm::tree::Tree::build(src, TREE_THETA)));
        }
        if let Some(b) = &p.blades {
            let k = b.gamma.len();
            out.segment_start = vecs("blades.start", &b.start, k, step)?;
            out.segment_end = vecs("blades.end", &b.end, k, step)?;
            if let Some(i) = b.gamma.iter().position(|g| !g.is_finite()) {
                return Err(AeroError::BeamState(format!(
                    "step {step}: particles.blades.gamma of segment {i} is non-finite"
                )));
            }
            if !(b.core_radius.is_finite() && b.core_radius >= 0.0) {
                return Err(AeroError::BeamState(format!(
                    "step {step}: particles.blades.core_radius is {}",
                    b.core_radius
                )));
            }
            out.segment_gamma = b.gamma.clone();
            out.segment_core = b.core_radius;
        }
        Ok(out)
    }

    /// True when there is nothing to induce.
    pub fn is_empty(&self) -> bool {
        self.particles.is_empty() && self.segment_gamma.is_empty()
    }

    /// Velocity induced at `p` by every particle and blade segment (the particles summed one
    /// by one).
    pub fn velocity(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.particles.velocity(p) + self.segments_velocity(p)
    }

    /// The blade segments' velocity at `p`.
    fn segments_velocity(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        for i in 0..self.segment_gamma.len() {
            v += segment_velocity(
                p,
                &self.segment_start[i],
                &self.segment_end[i],
                self.segment_core,
            ) * self.segment_gamma[i];
        }
        v
    }

    /// [`Self::velocity`] at many points: the particles by their tree when `from_wire` built one,
    /// else summed at each point; in parallel.
    pub fn velocities(&self, points: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        match &self.tree {
            Some(tree) => {
                let targets: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
                tree.induced(&targets)
                    .par_iter()
                    .zip(points)
                    .map(|(i, p)| Vector3::from(i.u) + self.segments_velocity(p))
                    .collect()
            }
            None => points.par_iter().map(|p| self.velocity(p)).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reproducible uniform stream on [0, 1) (64-bit LCG, top 53 bits).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The propeller's particles at the lattice by the tree (`velocities`) against the direct
    /// sum of every particle at every point (`velocity`): relative RMS error below 1e-4, the
    /// fast-method requirement of the propeller issue (measured 9.7e-6; `vpm::tree` gives ~5e-6
    /// at θ = 0.4 on the X-HALE wake; at θ = 1.2 this test fails). Field: five slipstream tubes
    /// of 2000 particles (R = 0.14 m, σ = 0.0195 m, 0.6 m long through the wing's plane),
    /// strengths swirling about each tube's axis; 2000 points on the wing, many inside the tubes.
    #[test]
    fn tree_sum_of_the_propeller_particles_matches_the_direct_sum() {
        let mut rnd = uniform(99);
        let mut wire = v1::ParticleField::default();
        for k in 0..10_000 {
            let hub = (k % 5) as f64 - 2.0;
            let (th, r) = (rnd() * std::f64::consts::TAU, 0.14 * rnd().sqrt());
            let (y, z) = (hub + r * th.cos(), -0.03 + r * th.sin());
            wire.position.extend([-0.2 + 0.6 * rnd(), y, z]);
            let g = 1e-4 * (0.5 + rnd());
            wire.strength
                .extend([0.1 * g * (rnd() - 0.5), -g * th.sin(), g * th.cos()]);
            wire.sigma.push(0.0195);
        }
        wire.count = 10_000;
        let ext = ExternalInduction::from_wire(&wire, 0).unwrap();
        assert!(ext.tree.is_some());
        let points: Vec<Vector3<f64>> = (0..2000)
            .map(|_| Vector3::new(0.2 * rnd(), 6.0 * rnd() - 3.0, 0.02 * (rnd() - 0.5)))
            .collect();
        let tree = ext.velocities(&points);
        let (mut e2, mut n2) = (0.0, 0.0);
        for (p, t) in points.iter().zip(&tree) {
            let d = ext.velocity(p);
            e2 += (t - d).norm_squared();
            n2 += d.norm_squared();
        }
        let err = (e2 / n2).sqrt();
        eprintln!(
            "tree θ = {TREE_THETA} against direct at 2000 lattice points: relative RMS {err:.2e}"
        );
        assert!(err < 1e-4, "relative RMS error {err:e}");
    }

    /// The vectorised sum over particles equals the sum of the one-particle kernel (Gaussian
    /// core, paper eq. 6) to rounding, with particles well inside 8σ of the point (the core
    /// correction), one at the point (no velocity) and far ones (the singular kernel): 1e-12 of
    /// the largest term. 1003 particles, so the lanes' remainder is used too.
    #[test]
    fn vectorised_particle_sum_equals_the_kernel_sum() {
        let mut u = uniform(12345);
        let mut rnd = || u() * 2.0 - 1.0;
        let p = Vector3::new(0.1, -0.2, 0.05);
        let mut s = ParticleArrays::default();
        let (mut reference, mut largest) = (Vector3::zeros(), 0.0f64);
        for k in 0..1003 {
            let scale = if k % 5 == 0 { 0.05 } else { 1.0 };
            let x = if k == 7 {
                p
            } else {
                p + Vector3::new(rnd(), rnd(), rnd()) * scale
            };
            let a = Vector3::new(rnd(), rnd(), rnd()) * 1e-3;
            let sigma = 0.02 * (1.5 + rnd());
            s.push(&x, &a, sigma);
            let u = particle_velocity(&p, &x, &a, sigma);
            largest = largest.max(u.norm());
            reference += u;
        }
        let u = s.velocity(&p);
        assert!(
            (u - reference).norm() < 1e-12 * largest,
            "{u:?} vs {reference:?} (largest term {largest:e})"
        );
    }
}
