//! The Gaussian regularised Biot–Savart kernel of order 2 (paper eqs. 6–8).
//!
//! Core convention: σ is the standard deviation of the Gaussian vorticity blob,
//! ζ_σ(r) = (2πσ²)^(−3/2)·exp(−r²/(2σ²)) (as FLOWVPM's `gaussianerf`), so the 1/e radius of the
//! vorticity is a = √2·σ (`shared/reference/benchmarks.md` §8, "Kernel-width convention").
//!
//! The velocity a particle (x_p, α_p, σ) induces at x is (eq. 6 with the regularised K_σ)
//!   u = q(ρ)/(4π r³) · α_p × r,   r = x − x_p, ρ = r/σ,
//!   q(ρ) = erf(ρ/√2) − √(2/π)·ρ·exp(−ρ²/2)  (the regularised incomplete gamma P(3/2, ρ²/2)),
//! and its gradient ∂u_i/∂x_l = g·ε_ijl·α_j + (g′/r)·(α × r)_i·r_l, g = q/(4π r³).
//!
//! Evaluation from one exponential e = exp(−ρ²/2) (no erf call):
//! - ρ ≥ ½: 1 − q = e·[X(ρ) + √(2/π)·ρ] with X(ρ) = exp(ρ²/2)·erfc(ρ/√2) (the scaled
//!   complementary error function), X from a Chebyshev fit of degree 14 in s = (ρ − 4)/(ρ + 4)
//!   over ρ ∈ [½, 8.5] (fitted for this code: |e·ΔX| < 4e-15, i.e. q to 1e-13 relative);
//! - ρ < ½: the positive series of P(3/2, z), z = ρ²/2:
//!   q/ρ³ = e·S(z), S(z) = (2π)^(−½)·Σₙ zⁿ/∏ₖ₌₀ⁿ(k + 3/2), and (q/ρ³)′/ρ = e·(S′ − S)(z), whose
//!   coefficients are all negative (no cancellation as ρ → 0);
//! - ρ > 8.5: q = 1, q′ = 0 (1 − q < 2e-15); in single precision from ρ > 7
//!   (`Real::RHO_CUT`).
//!
//! [`p2p_induced`] sums many sources at once: sources in structure-of-arrays form ([`SoaSources`]),
//! eight at a time (sixteen in f32, [`LANES_F32`]: 512 bits of each quantity either way) in a
//! block whose lane loops are branch-free (the block's near/series case is chosen once per
//! block, at compile time in [`factors_in`]) so that the compiler vectorises them, compiled for
//! AVX-512F, for AVX2 + FMA and for the baseline target and selected at run time
//! (`is_x86_feature_detected!`). A block's sums are eleven lane accumulators: ∂u_z/∂z is taken
//! from the trace, zero pair by pair (ε_iji = 0 and (α × r)·r = 0), so that the accumulators
//! and the block's values spill less (the far-field block: 18 % fewer instructions, callgrind;
//! one AVX-512 register per accumulator, two AVX2 ones). [`p2p_leaf_f32`] is the same sum in
//! single precision for the tree's near field, positions relative to a target group's centre.

use std::f64::consts::PI;

const FRAC_SQRT_2_PI: f64 = 0.797_884_560_802_865_4; // √(2/π)
const INV_4PI: f64 = 1.0 / (4.0 * PI);
/// Beyond ρ = 8.5 the kernel is the singular one (q = 1 to 2e-15).
pub const RHO_FAR: f64 = 8.5;
const RHO_SERIES: f64 = 0.5;
/// Lanes per block of sources in double precision: 512 bits of each quantity per block (one
/// AVX-512 register, two AVX2 ones).
pub const LANES: usize = 8;
/// Lanes per block of the single-precision near field, 512 bits as [`LANES`]. With eight the
/// AVX-512 build used 256-bit registers only; sixteen took the X-HALE wake's tree sum
/// (benches/xhale_step.rs) from 80–93 to 41–58 ms and the five-propeller step from 150–167 to
/// 93–121 ms (four alternated runs on this Zen 4, whose 512-bit operations issue as one
/// instruction; 32 lanes: 136–137 ms against 97–118). The AVX2 build pays for it (forced on the
/// same machine: step 136, 174, 225 against 127, 176, 167 ms with eight lanes, its eleven
/// accumulators now two registers each); the same lanes on every instruction set keep the
/// sums' order, and so their bits, the same on AVX-512 and AVX2 machines, which replaying a
/// recording on another host relies on.
pub const LANES_F32: usize = 16;

/// Chebyshev coefficients c₀…c₁₄ of X(ρ) = exp(ρ²/2)·erfc(ρ/√2) in t ∈ [−1, 1], where
/// s = (ρ − 4)/(ρ + 4) ∈ [−7/9, 0.36] maps affinely onto t (interpolation at 15 Chebyshev nodes).
const X_CHEB: [f64; 15] = [
    0.333_077_074_880_780_75,
    -0.293_624_538_364_119_4,
    0.061_817_964_500_260_14,
    -0.009_625_160_847_644_783,
    0.001_035_210_218_582_408_9,
    -5.956_658_120_330_378_5e-5,
    -1.363_529_931_674_989_3e-6,
    4.779_262_093_338_824e-7,
    -8.381_698_364_997_21e-9,
    -3.809_855_845_619_362_6e-9,
    1.139_815_501_242_461_9e-10,
    3.754_706_915_752_119e-11,
    -6.628_401_531_353_726e-13,
    -4.283_129_406_701_391_5e-13,
    -8.089_825_106_101_973e-15,
];
const S_LO: f64 = -7.0 / 9.0;
const S_HI: f64 = 0.36;

const N_SERIES: usize = 11;
/// Series coefficients aₙ = (2π)^(−½)/∏ₖ₌₀ⁿ(k + 3/2) of S(z).
const SERIES_A: [f64; N_SERIES] = series_a();
/// Coefficients (n+1)·aₙ₊₁ − aₙ of S′ − S.
const SERIES_B: [f64; N_SERIES] = series_b();

const fn series_a() -> [f64; N_SERIES] {
    let mut a = [0.0; N_SERIES];
    let mut p = 1.0;
    let mut n = 0;
    while n < N_SERIES {
        p *= n as f64 + 1.5;
        a[n] = 0.398_942_280_401_432_7 / p; // (2π)^(−½)
        n += 1;
    }
    a
}

const fn series_b() -> [f64; N_SERIES] {
    let a = series_a();
    let mut b = [0.0; N_SERIES];
    let mut n = 0;
    while n < N_SERIES {
        let next = if n + 1 < N_SERIES {
            (n + 1) as f64 * a[n + 1]
        } else {
            // a₁₁·11 from a₁₀/(11 + 3/2).
            (n + 1) as f64 * a[n] / (n as f64 + 2.5)
        };
        b[n] = next - a[n];
        n += 1;
    }
    b
}

/// a·b + c, fused when `F` (the caller runs with FMA enabled), else two roundings.
#[inline(always)]
pub(crate) fn fma<const F: bool>(a: f64, b: f64, c: f64) -> f64 {
    if F {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// The floating-point type a vectorised sum runs in: f64 everywhere, f32 for the tree's near
/// field (positions relative to a target group's centre, see [`p2p_leaf_f32`]). The f64 path is the
/// same operations as written for f64 alone.
pub(crate) trait Real:
    Copy
    + PartialOrd
    + Default
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
    + std::iter::Sum
{
    /// A constant (or an f64 value) in this type.
    fn c(v: f64) -> Self;
    fn to_f64(self) -> f64;
    fn sqrt(self) -> Self;
    fn clamp(self, lo: Self, hi: Self) -> Self;
    /// a·b + c, fused when `F`.
    fn fma<const F: bool>(a: Self, b: Self, c: Self) -> Self;
    /// exp(x) for x ≤ 0, branch-free.
    fn exp_neg<const F: bool>(x: Self) -> Self;
    /// Terms of [`X_CHEB`] summed: those above this type's rounding.
    const CHEB_TERMS: usize;
    /// Terms of the small-ρ series ([`SERIES_A`], [`SERIES_B`]) summed.
    const SERIES_TERMS: usize;
    /// ρ beyond which q = 1 and q′ = 0 are taken (the singular kernel): where 1 − q and q′
    /// fall below this type's rounding.
    const RHO_CUT: f64;
}

impl Real for f64 {
    const CHEB_TERMS: usize = X_CHEB.len();
    const SERIES_TERMS: usize = N_SERIES;
    const RHO_CUT: f64 = RHO_FAR;
    #[inline(always)]
    fn c(v: f64) -> f64 {
        v
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> f64 {
        f64::clamp(self, lo, hi)
    }
    #[inline(always)]
    fn fma<const F: bool>(a: f64, b: f64, c: f64) -> f64 {
        fma::<F>(a, b, c)
    }
    #[inline(always)]
    fn exp_neg<const F: bool>(x: f64) -> f64 {
        exp_neg::<F>(x)
    }
}

impl Real for f32 {
    // The left-out tails are below f32's rounding (2⁻²⁴ ≈ 6e-8 relative): Σ|c₉…c₁₄| = 4e-9
    // against X ≥ 0.09 on ρ ≤ 8.5; a₆·z⁶ < 1e-10 against S ≥ 0.26 for z = ρ²/2 < 1/8.
    const CHEB_TERMS: usize = 9;
    const SERIES_TERMS: usize = 6;
    // At ρ = 7: 1 − q = 1.3e-10 and the Gaussian's part of q′ 2e-9 of the singular one, far
    // below f32's 6e-8 (8.5 is f64's cut: 1.4e-15). The X-HALE wake sum: 0.766e9 instructions
    // against 0.805e9 with 8.5 (6.5: 0.755e9, but its q′ term is 5e-8, at f32's rounding).
    const RHO_CUT: f64 = 7.0;
    #[inline(always)]
    fn c(v: f64) -> f32 {
        v as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn sqrt(self) -> f32 {
        f32::sqrt(self)
    }
    #[inline(always)]
    fn clamp(self, lo: f32, hi: f32) -> f32 {
        f32::clamp(self, lo, hi)
    }
    #[inline(always)]
    fn fma<const F: bool>(a: f32, b: f32, c: f32) -> f32 {
        if F {
            a.mul_add(b, c)
        } else {
            a * b + c
        }
    }
    /// x = n·ln2 + r, |r| ≤ ln2/2, e^r by its Taylor polynomial of degree 7 (truncation
    /// < 8e-9 relative, below f32's rounding), 2ⁿ from the exponent bits; x clamped at −87 (2⁻¹²⁶).
    #[inline(always)]
    fn exp_neg<const F: bool>(x: f32) -> f32 {
        const MAGIC: f32 = 12_582_912.0; // 1.5·2²³
        const LN2_HI: f32 = 0.693_145_75;
        const LN2_LO: f32 = 1.428_606_8e-6;
        let x = x.max(-87.0);
        let k = x * std::f32::consts::LOG2_E + MAGIC;
        let n = k - MAGIC;
        let r = Self::fma::<F>(-n, LN2_LO, Self::fma::<F>(-n, LN2_HI, x));
        let mut p = INV_FACT[7] as f32;
        let mut j = 7;
        while j >= 1 {
            p = Self::fma::<F>(p, r, INV_FACT[j - 1] as f32);
            j -= 1;
        }
        let ni = (k.to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32);
        let scale = f32::from_bits(((ni + 127) as u32) << 23);
        p * scale
    }
}

/// 1/k! for k = 0…12.
const INV_FACT: [f64; 13] = inv_fact();

const fn inv_fact() -> [f64; 13] {
    let mut o = [0.0; 13];
    let mut f = 1.0;
    let mut k = 0;
    while k < 13 {
        if k > 0 {
            f *= k as f64;
        }
        o[k] = 1.0 / f;
        k += 1;
    }
    o
}

/// exp(x) for x ∈ [−700, 0]: x = n·ln2 + r, |r| ≤ ln2/2, e^r by its Taylor polynomial of
/// degree 12 (truncation < 2e-16 relative), 2ⁿ from the exponent bits. Branch-free.
#[inline(always)]
fn exp_neg<const F: bool>(x: f64) -> f64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5·2⁵², rounds to the nearest integer
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let x = x.max(-700.0);
    let k = x * std::f64::consts::LOG2_E + MAGIC;
    let n = k - MAGIC;
    let r = fma::<F>(-n, LN2_LO, fma::<F>(-n, LN2_HI, x));
    let mut p = INV_FACT[12];
    let mut j = 12;
    while j >= 1 {
        p = fma::<F>(p, r, INV_FACT[j - 1]);
        j -= 1;
    }
    let ni = (k.to_bits() as i64).wrapping_sub(MAGIC.to_bits() as i64);
    let scale = f64::from_bits(((ni + 1023) as u64) << 52);
    p * scale
}

/// X(ρ) = exp(ρ²/2)·erfc(ρ/√2) for ρ ∈ [½, 8.5] (Clenshaw sum of the Chebyshev fit).
#[inline(always)]
fn erfcx_scaled<R: Real, const F: bool>(rho: R) -> R {
    let s = (rho - R::c(4.0)) / (rho + R::c(4.0));
    let t = (R::c(2.0) * s - R::c(S_LO + S_HI)) * R::c(1.0 / (S_HI - S_LO));
    let t2 = R::c(2.0) * t;
    let mut b1 = R::c(0.0);
    let mut b2 = R::c(0.0);
    let mut k = R::CHEB_TERMS - 1;
    while k >= 1 {
        let b0 = R::fma::<F>(t2, b1, R::c(X_CHEB[k]) - b2);
        b2 = b1;
        b1 = b0;
        k -= 1;
    }
    R::fma::<F>(t, b1, R::c(X_CHEB[0]) - b2)
}

/// The kernel factors of one interaction from r² and 1/σ: (g, g′/r) with g = q/(4π r³), so that
/// u = g·α × r and ∂_l u_i = g·ε_ijl·α_j + (g′/r)·(α × r)_i·r_l. Zero at r = 0 (no self term).
/// `near` = some lane of the block is within 8.5σ, `series` = some lane within σ/2: the
/// branches are taken per block, the lanes blend by selection.
#[inline(always)]
fn factors<R: Real, const F: bool>(r2: R, is: R, near: bool, series: bool) -> (R, R) {
    match (near, series) {
        (false, _) => factors_in::<R, F, false, false>(r2, is),
        (true, false) => factors_in::<R, F, true, false>(r2, is),
        (true, true) => factors_in::<R, F, true, true>(r2, is),
    }
}

/// [`factors`] with the block's branches fixed at compile time, so that a loop over lanes has
/// no control flow and compiles to vector instructions.
#[inline(always)]
fn factors_in<R: Real, const F: bool, const NEAR: bool, const SERIES: bool>(
    r2: R,
    is: R,
) -> (R, R) {
    let r = r2.sqrt();
    let inv_r = R::c(1.0) / r;
    let inv_r2 = inv_r * inv_r;
    let inv_r3 = inv_r * inv_r2;
    if !NEAR {
        let g = R::c(INV_4PI) * inv_r3;
        return (g, R::c(-3.0) * g * inv_r2);
    }
    let is2 = is * is;
    let rho2 = r2 * is2;
    let rho = r * is;
    let z = R::c(0.5) * rho2;
    let e = R::exp_neg::<F>(-z);
    let is3 = is2 * is;
    // ρ ≥ ½: 1 − q = e·(X + √(2/π)ρ).
    let xr = erfcx_scaled::<R, F>(rho.clamp(R::c(RHO_SERIES), R::c(RHO_FAR)));
    let tail = e * R::fma::<F>(R::c(FRAC_SQRT_2_PI), rho, xr);
    let far = rho2 > R::c(R::RHO_CUT * R::RHO_CUT);
    let q = if far { R::c(1.0) } else { R::c(1.0) - tail };
    let ef = if far { R::c(0.0) } else { e };
    let mut g = R::c(INV_4PI) * q * inv_r3;
    let mut gp =
        R::c(INV_4PI) * inv_r2 * (R::c(FRAC_SQRT_2_PI) * ef * is3 - R::c(3.0) * q * inv_r3);
    if SERIES {
        let mut s = R::c(SERIES_A[R::SERIES_TERMS - 1]);
        let mut d = R::c(SERIES_B[R::SERIES_TERMS - 1]);
        let mut k = R::SERIES_TERMS - 1;
        while k >= 1 {
            s = R::fma::<F>(s, z, R::c(SERIES_A[k - 1]));
            d = R::fma::<F>(d, z, R::c(SERIES_B[k - 1]));
            k -= 1;
        }
        let small = rho2 < R::c(RHO_SERIES * RHO_SERIES);
        let gs = R::c(INV_4PI) * is3 * e * s;
        let gps = R::c(INV_4PI) * is3 * is2 * e * d;
        g = if small { gs } else { g };
        gp = if small { gps } else { gp };
    }
    let zero = r2 == R::c(0.0);
    (
        if zero { R::c(0.0) } else { g },
        if zero { R::c(0.0) } else { gp },
    )
}

/// The Gaussian's q(ρ) = erf(ρ/√2) − √(2/π)·ρ·e^(−ρ²/2) and q′(ρ) = √(2/π)·ρ²·e^(−ρ²/2).
pub fn q_gaussian(rho: f64) -> (f64, f64) {
    let rho2 = rho * rho;
    if rho > RHO_FAR {
        return (1.0, 0.0);
    }
    let e = exp_neg::<false>(-0.5 * rho2);
    let dq = FRAC_SQRT_2_PI * rho2 * e;
    if rho < RHO_SERIES {
        let z = 0.5 * rho2;
        let s = SERIES_A.iter().rev().fold(0.0, |acc, c| acc * z + c);
        (rho2 * rho * e * s, dq)
    } else {
        let xr = erfcx_scaled::<f64, false>(rho);
        (1.0 - e * (xr + FRAC_SQRT_2_PI * rho), dq)
    }
}

/// Velocity and gradient induced at `x` by one particle; accumulates into `u` and `grad`.
#[inline]
pub fn particle_induced(
    x: &[f64; 3],
    xp: &[f64; 3],
    alpha: &[f64; 3],
    sigma: f64,
    u: &mut [f64; 3],
    grad: &mut [[f64; 3]; 3],
) {
    let r = [x[0] - xp[0], x[1] - xp[1], x[2] - xp[2]];
    let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    if r2 == 0.0 {
        // The self term: zero velocity, and a gradient whose stretching (α·∇)u vanishes.
        return;
    }
    let is = 1.0 / sigma;
    let near = r2 * is * is <= RHO_FAR * RHO_FAR;
    let series = r2 * is * is < RHO_SERIES * RHO_SERIES;
    let (g, gp_over_r) = factors::<f64, false>(r2, is, near, series);
    let axr = [
        alpha[1] * r[2] - alpha[2] * r[1],
        alpha[2] * r[0] - alpha[0] * r[2],
        alpha[0] * r[1] - alpha[1] * r[0],
    ];
    for i in 0..3 {
        u[i] += g * axr[i];
        for l in 0..3 {
            grad[i][l] += gp_over_r * axr[i] * r[l];
        }
    }
    // g·ε_ijl·α_j: the matrix of (α × ·) with a minus sign: ∂/∂x_l of (α × r)_i = ε_ijl α_j.
    grad[0][1] += -g * alpha[2];
    grad[0][2] += g * alpha[1];
    grad[1][0] += g * alpha[2];
    grad[1][2] += -g * alpha[0];
    grad[2][0] += -g * alpha[1];
    grad[2][1] += g * alpha[0];
}

/// Velocity only (for targets that need no gradient).
#[inline]
pub fn particle_velocity(
    x: &[f64; 3],
    xp: &[f64; 3],
    alpha: &[f64; 3],
    sigma: f64,
    u: &mut [f64; 3],
) {
    let r = [x[0] - xp[0], x[1] - xp[1], x[2] - xp[2]];
    let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    if r2 == 0.0 {
        return;
    }
    let rr = r2.sqrt();
    let (q, _) = q_gaussian(rr / sigma);
    let g = q / (4.0 * PI * r2 * rr);
    u[0] += g * (alpha[1] * r[2] - alpha[2] * r[1]);
    u[1] += g * (alpha[2] * r[0] - alpha[0] * r[2]);
    u[2] += g * (alpha[0] * r[1] - alpha[1] * r[0]);
}

/// Sources in structure-of-arrays form with 1/σ, for the vectorised sums.
#[derive(Debug, Clone, Default)]
pub struct Soa<R> {
    pub x: Vec<R>,
    pub y: Vec<R>,
    pub z: Vec<R>,
    pub ax: Vec<R>,
    pub ay: Vec<R>,
    pub az: Vec<R>,
    /// 1/σ.
    pub is: Vec<R>,
}

/// The sources in double precision, absolute positions.
pub type SoaSources = Soa<f64>;

impl SoaSources {
    pub fn new(src: super::Sources<'_>) -> SoaSources {
        Self::gather(src, (0..src.x.len()).collect::<Vec<_>>().as_slice())
    }
    /// The sources `idx` of `src`, in that order.
    pub fn gather(src: super::Sources<'_>, idx: &[usize]) -> SoaSources {
        let mut s = SoaSources::with_capacity(idx.len());
        for &i in idx {
            s.x.push(src.x[i][0]);
            s.y.push(src.x[i][1]);
            s.z.push(src.x[i][2]);
            s.ax.push(src.alpha[i][0]);
            s.ay.push(src.alpha[i][1]);
            s.az.push(src.alpha[i][2]);
            s.is.push(1.0 / src.sigma[i]);
        }
        s
    }
    /// The sources of every part, in order.
    pub fn concat(parts: &[super::Sources<'_>]) -> SoaSources {
        let mut s = SoaSources::default();
        for p in parts {
            let o = SoaSources::new(*p);
            s.x.extend_from_slice(&o.x);
            s.y.extend_from_slice(&o.y);
            s.z.extend_from_slice(&o.z);
            s.ax.extend_from_slice(&o.ax);
            s.ay.extend_from_slice(&o.ay);
            s.az.extend_from_slice(&o.az);
            s.is.extend_from_slice(&o.is);
        }
        s
    }
    /// The sources `idx`, in that order.
    pub fn permute(&self, idx: &[usize]) -> SoaSources {
        let pick = |v: &Vec<f64>| idx.iter().map(|&i| v[i]).collect::<Vec<f64>>();
        SoaSources {
            x: pick(&self.x),
            y: pick(&self.y),
            z: pick(&self.z),
            ax: pick(&self.ax),
            ay: pick(&self.ay),
            az: pick(&self.az),
            is: pick(&self.is),
        }
    }
    /// Positions as points.
    pub fn points(&self) -> Vec<[f64; 3]> {
        (0..self.len())
            .map(|i| [self.x[i], self.y[i], self.z[i]])
            .collect()
    }
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// One block of `L` sources: positions, strengths, 1/σ.
struct Block<R, const L: usize> {
    x: [R; L],
    y: [R; L],
    z: [R; L],
    ax: [R; L],
    ay: [R; L],
    az: [R; L],
    is: [R; L],
}

/// Lane accumulators of u (3) and ∇u (9).
type Acc<R, const L: usize> = [[R; L]; 11];

#[inline(always)]
fn block_sum<R: Real, const F: bool, const L: usize>(
    t: &[R; 3],
    b: &Block<R, L>,
    acc: &mut Acc<R, L>,
) {
    let mut dx = [R::c(0.0); L];
    let mut dy = [R::c(0.0); L];
    let mut dz = [R::c(0.0); L];
    let mut r2 = [R::c(0.0); L];
    // Which cases the block holds, as OR-ed lane comparisons: a running minimum (f64::min,
    // with its NaN rule) compiled to a scalar chain, 10 % of the X-HALE bench's CPU time.
    let (mut near, mut series) = (false, false);
    for l in 0..L {
        dx[l] = t[0] - b.x[l];
        dy[l] = t[1] - b.y[l];
        dz[l] = t[2] - b.z[l];
        r2[l] = R::fma::<F>(dx[l], dx[l], R::fma::<F>(dy[l], dy[l], dz[l] * dz[l]));
        let rho2 = r2[l] * b.is[l] * b.is[l];
        near |= rho2 <= R::c(R::RHO_CUT * R::RHO_CUT);
        series |= rho2 < R::c(RHO_SERIES * RHO_SERIES);
    }
    #[cfg(feature = "stats")]
    {
        let mut within = [0u64; 4];
        for l in 0..L {
            let rho2 = (r2[l] * b.is[l] * b.is[l]).to_f64();
            for (w, r) in within.iter_mut().zip(crate::stats::RHO_BINS) {
                *w += (rho2 <= r * r) as u64;
            }
        }
        crate::stats::block(near, within);
    }
    // The kernel factors lane by lane, one branch-free loop per case of the block (kept in
    // two rows, not pairs, so that the lanes stay in vector registers).
    let mut g = [R::c(0.0); L];
    let mut gp = [R::c(0.0); L];
    match (near, series) {
        (false, _) => lane_factors::<R, F, false, false, L>(&r2, &b.is, &mut g, &mut gp),
        (true, false) => lane_factors::<R, F, true, false, L>(&r2, &b.is, &mut g, &mut gp),
        (true, true) => lane_factors::<R, F, true, true, L>(&r2, &b.is, &mut g, &mut gp),
    }
    for l in 0..L {
        let (g, gp) = (g[l], gp[l]);
        let (ax, ay, az) = (b.ax[l], b.ay[l], b.az[l]);
        let (rx, ry, rz) = (dx[l], dy[l], dz[l]);
        let c0 = ay * rz - az * ry;
        let c1 = az * rx - ax * rz;
        let c2 = ax * ry - ay * rx;
        acc[0][l] = R::fma::<F>(g, c0, acc[0][l]);
        acc[1][l] = R::fma::<F>(g, c1, acc[1][l]);
        acc[2][l] = R::fma::<F>(g, c2, acc[2][l]);
        let (p0, p1, p2) = (gp * c0, gp * c1, gp * c2);
        acc[3][l] = R::fma::<F>(p0, rx, acc[3][l]);
        acc[4][l] = R::fma::<F>(p0, ry, R::fma::<F>(-g, az, acc[4][l]));
        acc[5][l] = R::fma::<F>(p0, rz, R::fma::<F>(g, ay, acc[5][l]));
        acc[6][l] = R::fma::<F>(p1, rx, R::fma::<F>(g, az, acc[6][l]));
        acc[7][l] = R::fma::<F>(p1, ry, acc[7][l]);
        acc[8][l] = R::fma::<F>(p1, rz, R::fma::<F>(-g, ax, acc[8][l]));
        acc[9][l] = R::fma::<F>(p2, rx, R::fma::<F>(-g, ay, acc[9][l]));
        acc[10][l] = R::fma::<F>(p2, ry, R::fma::<F>(g, ax, acc[10][l]));
    }
}

/// [`factors_in`] of every lane of a block, one branch-free loop.
#[inline(always)]
fn lane_factors<R: Real, const F: bool, const NEAR: bool, const SERIES: bool, const L: usize>(
    r2: &[R; L],
    is: &[R; L],
    g: &mut [R; L],
    gp: &mut [R; L],
) {
    for l in 0..L {
        (g[l], gp[l]) = factors_in::<R, F, NEAR, SERIES>(r2[l], is[l]);
    }
}

/// Σ over sources `range` at every target, added to `out` (lanes reduced in a fixed order).
/// Positions of `s` are relative to `origin` (zero for absolute ones); each target is moved
/// by −origin in f64 before it is rounded to `R`.
#[inline(always)]
fn p2p_gen<R: Real, const F: bool, const L: usize>(
    targets: &[[f64; 3]],
    origin: &[f64; 3],
    s: &Soa<R>,
    range: std::ops::Range<usize>,
    out: &mut [super::Induced],
) {
    let (a, e) = (range.start, range.end);
    let full = (e - a) / L;
    fn whole<R, const L: usize>(v: &[R], a: usize, n: usize) -> &[[R; L]] {
        v[a..a + n * L].as_chunks::<L>().0
    }
    let (wx, wy, wz) = (
        whole::<R, L>(&s.x, a, full),
        whole::<R, L>(&s.y, a, full),
        whole::<R, L>(&s.z, a, full),
    );
    let (wax, way) = (whole::<R, L>(&s.ax, a, full), whole::<R, L>(&s.ay, a, full));
    let (waz, wis) = (whole::<R, L>(&s.az, a, full), whole::<R, L>(&s.is, a, full));
    for (t, o) in targets.iter().zip(out.iter_mut()) {
        let t = [
            R::c(t[0] - origin[0]),
            R::c(t[1] - origin[1]),
            R::c(t[2] - origin[2]),
        ];
        let mut acc: Acc<R, L> = [[R::c(0.0); L]; 11];
        // Zipped slice iterators over whole blocks: one index, no bounds checks in the loop.
        let blocks = wx
            .iter()
            .zip(wy)
            .zip(wz)
            .zip(wax)
            .zip(way)
            .zip(waz)
            .zip(wis);
        for ((((((x, y), z), ax), ay), az), is) in blocks {
            let b = Block {
                x: *x,
                y: *y,
                z: *z,
                ax: *ax,
                ay: *ay,
                az: *az,
                is: *is,
            };
            block_sum::<R, F, L>(&t, &b, &mut acc);
        }
        let j = a + full * L;
        if j < e {
            // The tail, padded with strength-free sources far away.
            let mut b = Block {
                x: [t[0] + R::c(1e6); L],
                y: [t[1]; L],
                z: [t[2]; L],
                ax: [R::c(0.0); L],
                ay: [R::c(0.0); L],
                az: [R::c(0.0); L],
                is: [R::c(1.0); L],
            };
            for l in 0..e - j {
                b.x[l] = s.x[j + l];
                b.y[l] = s.y[j + l];
                b.z[l] = s.z[j + l];
                b.ax[l] = s.ax[j + l];
                b.ay[l] = s.ay[j + l];
                b.az[l] = s.az[j + l];
                b.is[l] = s.is[j + l];
            }
            block_sum::<R, F, L>(&t, &b, &mut acc);
        }
        let mut sum = [0.0; 12];
        for (k, lanes) in acc.iter().enumerate() {
            sum[k] = lanes.iter().copied().sum::<R>().to_f64();
        }
        // ∂u_z/∂z from the trace: each pair's gradient is trace-free (ε_iji = 0, (α × r)·r = 0).
        sum[11] = -(sum[3] + sum[7]);
        for i in 0..3 {
            o.u[i] += sum[i];
            for l in 0..3 {
                o.grad[i][l] += sum[3 + 3 * i + l];
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn p2p_avx512<R: Real, const L: usize>(
    t: &[[f64; 3]],
    c: &[f64; 3],
    s: &Soa<R>,
    r: std::ops::Range<usize>,
    o: &mut [super::Induced],
) {
    p2p_gen::<R, true, L>(t, c, s, r, o)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn p2p_avx2<R: Real, const L: usize>(
    t: &[[f64; 3]],
    c: &[f64; 3],
    s: &Soa<R>,
    r: std::ops::Range<usize>,
    o: &mut [super::Induced],
) {
    p2p_gen::<R, true, L>(t, c, s, r, o)
}

/// [`p2p_gen`] compiled for the best instruction set of this CPU, chosen at run time.
fn p2p_dispatch<R: Real, const L: usize>(
    targets: &[[f64; 3]],
    origin: &[f64; 3],
    s: &Soa<R>,
    range: std::ops::Range<usize>,
    out: &mut [super::Induced],
) {
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the features the function is compiled for.
            return unsafe { p2p_avx512::<R, L>(targets, origin, s, range, out) };
        }
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            // SAFETY: as above.
            return unsafe { p2p_avx2::<R, L>(targets, origin, s, range, out) };
        }
    }
    #[cfg(target_arch = "aarch64")]
    {
        // FMA is part of the aarch64 base ISA.
        return p2p_gen::<R, true, L>(targets, origin, s, range, out);
    }
    #[allow(unreachable_code)]
    p2p_gen::<R, false, L>(targets, origin, s, range, out)
}

/// [`p2p_induced`] in single precision for the sources `range` of `s`, whose positions are
/// relative to `centre` (a target group's: its targets and near sources lie within some tens
/// of centimetres of it, so f32 keeps their separations to ~3e-8 m, 1e-6 of a 2 cm core);
/// the lanes' sums are added in f64. Twice the lanes per vector instruction of the f64 sum;
/// its error (~1e-6 relative on a group's sum, tested against the f64 sum) is far below the
/// tree's expansion error.
pub fn p2p_leaf_f32(
    targets: &[[f64; 3]],
    centre: &[f64; 3],
    s: &Soa<f32>,
    range: std::ops::Range<usize>,
    out: &mut [super::Induced],
) {
    p2p_dispatch::<f32, LANES_F32>(targets, centre, s, range, out)
}

impl<R> Soa<R> {
    /// An empty set with room for `n` sources.
    pub fn with_capacity(n: usize) -> Soa<R> {
        Soa {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            z: Vec::with_capacity(n),
            ax: Vec::with_capacity(n),
            ay: Vec::with_capacity(n),
            az: Vec::with_capacity(n),
            is: Vec::with_capacity(n),
        }
    }
}

impl Soa<f32> {
    /// The sources `range` of `s` in single precision, positions relative to `centre`, appended.
    pub fn push_relative(
        &mut self,
        s: &SoaSources,
        range: std::ops::Range<usize>,
        centre: &[f64; 3],
    ) {
        let moved = [(&s.x, centre[0]), (&s.y, centre[1]), (&s.z, centre[2])];
        for (dst, (src, c)) in [&mut self.x, &mut self.y, &mut self.z]
            .into_iter()
            .zip(moved)
        {
            dst.extend(src[range.clone()].iter().map(|&v| (v - c) as f32));
        }
        let rest = [
            (&mut self.ax, &s.ax),
            (&mut self.ay, &s.ay),
            (&mut self.az, &s.az),
            (&mut self.is, &s.is),
        ];
        for (dst, src) in rest {
            dst.extend(src[range.clone()].iter().map(|&v| v as f32));
        }
    }
}

/// The instruction set the vectorised sums run with on this machine.
pub fn simd_level() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("fma") {
            return "avx512f+fma";
        }
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            return "avx2+fma";
        }
    }
    #[cfg(target_arch = "aarch64")]
    {
        return "neon+fma";
    }
    #[allow(unreachable_code)]
    "baseline"
}

/// Velocity and gradient at every target from the sources `range` of `s`, added to `out`
/// (`out.len() == targets.len()`).
pub fn p2p_induced(
    targets: &[[f64; 3]],
    s: &SoaSources,
    range: std::ops::Range<usize>,
    out: &mut [super::Induced],
) {
    p2p_dispatch::<f64, LANES>(targets, &[0.0; 3], s, range, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// q(ρ) against erf values (the one- and two-σ probabilities of the normal law,
    /// erf(1/√2) = 0.682 689 492 137 085 9, erf(√2) = 0.954 499 736 103 641 6, and
    /// erf(3/√2) = 0.997 300 203 936 739 8, Abramowitz & Stegun table 26.1): 1e-13.
    #[test]
    fn q_matches_normal_law_probabilities() {
        for (rho, erf) in [
            (1.0, 0.682_689_492_137_085_9),
            (2.0, 0.954_499_736_103_641_6),
            (3.0, 0.997_300_203_936_739_8),
        ] {
            let (q, dq) = q_gaussian(rho);
            let e = (-0.5f64 * rho * rho).exp();
            let exact = erf - FRAC_SQRT_2_PI * rho * e;
            assert!((q - exact).abs() < 1e-13, "ρ = {rho}: {q} vs {exact}");
            assert!((dq - FRAC_SQRT_2_PI * rho * rho * e).abs() < 1e-15);
        }
        // Series (below) and fit (above) across ρ = ½ against q(½) = 0.030 859 595 783 726 66
        // (erf(½/√2) − √(2/π)·½·e^(−1/8), double-precision erf), moved by q′·δ: rel. 1e-13 (the fit's bound).
        let q_half = 0.030_859_595_783_726_66;
        let d = 1e-9;
        for rho in [0.5 - d, 0.5 + d] {
            let (q, dq) = q_gaussian(rho);
            let exact = q_half + dq * (rho - 0.5);
            assert!((q / exact - 1.0).abs() < 1e-13, "ρ = {rho}: {q} vs {exact}");
        }
        // Small ρ: q → √(2/π)ρ³/3·(1 − 3ρ²/10) (series of P(3/2, ρ²/2)), rel. 1e-12.
        let rho = 1e-3;
        let (q, _) = q_gaussian(rho);
        let lead = FRAC_SQRT_2_PI * rho.powi(3) / 3.0 * (1.0 - 0.3 * rho * rho);
        assert!((q / lead - 1.0).abs() < 1e-12, "{q} {lead}");
    }

    /// The branch-free exponential matches std's to 2 ulp-level (rel. 4e-16) over [−40, 0].
    #[test]
    fn exp_matches_std() {
        for i in 0..=4000 {
            let x = -40.0 * i as f64 / 4000.0;
            let (a, b) = (exp_neg::<false>(x), x.exp());
            assert!((a / b - 1.0).abs() < 4e-16, "x = {x}: {a} vs {b}");
        }
    }

    /// The analytic gradient matches central differences of the velocity (rel. 1e-6).
    #[test]
    fn gradient_matches_finite_differences() {
        let xp = [0.1, -0.2, 0.05];
        let al = [0.3, -0.7, 0.2];
        let s = 0.05;
        for x in [
            [0.13, -0.17, 0.09],
            [0.5, 0.1, -0.3],
            [0.1001, -0.2, 0.0502],
            [0.11, -0.19, 0.06],
        ] {
            let mut u = [0.0; 3];
            let mut g = [[0.0; 3]; 3];
            particle_induced(&x, &xp, &al, s, &mut u, &mut g);
            let h = 1e-6;
            for l in 0..3 {
                let mut xa = x;
                let mut xb = x;
                xa[l] += h;
                xb[l] -= h;
                let mut ua = [0.0; 3];
                let mut ub = [0.0; 3];
                particle_velocity(&xa, &xp, &al, s, &mut ua);
                particle_velocity(&xb, &xp, &al, s, &mut ub);
                for i in 0..3 {
                    let fd = (ua[i] - ub[i]) / (2.0 * h);
                    let scale = g.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
                    assert!(
                        (fd - g[i][l]).abs() < 1e-5 * scale,
                        "x={x:?} i={i} l={l}: {fd} vs {}",
                        g[i][l]
                    );
                }
            }
        }
    }

    /// The vectorised block sum equals the one-particle kernel summed (rel. 1e-13), with a
    /// self term, near (series), mid and far (ρ > 8.5) sources and a tail block.
    #[test]
    fn block_sum_matches_scalar_kernel() {
        let mut x = Vec::new();
        let mut a = Vec::new();
        let mut s = Vec::new();
        for k in 0..21 {
            let f = k as f64;
            x.push([0.01 * f * f, -0.003 * f, 0.002 * (f - 7.0)]);
            a.push([0.3 - 0.01 * f, 0.1 * (f * 0.7).sin(), 0.2]);
            s.push(0.02 + 0.001 * f);
        }
        let src = super::super::Sources {
            x: &x,
            alpha: &a,
            sigma: &s,
        };
        let soa = SoaSources::new(src);
        let targets = [x[3], [0.05, 0.0, 0.0], [3.0, 1.0, -1.0]];
        let mut out = vec![super::super::Induced::default(); 3];
        p2p_induced(&targets, &soa, 0..x.len(), &mut out);
        for (t, o) in targets.iter().zip(&out) {
            let mut u = [0.0; 3];
            let mut g = [[0.0; 3]; 3];
            for p in 0..x.len() {
                particle_induced(t, &x[p], &a[p], s[p], &mut u, &mut g);
            }
            let su = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let sg = g.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            for i in 0..3 {
                assert!((o.u[i] - u[i]).abs() <= 1e-13 * su, "{:?} {:?}", o.u, u);
                for (og, gg) in o.grad[i].iter().zip(&g[i]) {
                    assert!((og - gg).abs() <= 1e-13 * sg);
                }
            }
        }
    }

    /// The single-precision leaf sum equals the f64 sum to f32 rounding: positions metres from
    /// the origin but centimetres from the leaf centre, cores 0.0195–0.03 (X-HALE), targets at a
    /// source (self term), within σ/2 (series), among the sources and beyond 8.5σ, 37 sources
    /// (a tail block). Bound: 1e-5 of the largest component (f32 ε = 6e-8, a few tens of
    /// roundings per interaction); the exp of f32 to 1e-6 over [−36, 0] (the near range ρ ≤ 8.5).
    #[test]
    fn leaf_f32_sum_matches_f64() {
        let c = [1.3, -2.1, 0.4];
        let mut x = Vec::new();
        let mut a = Vec::new();
        let mut s = Vec::new();
        for k in 0..37 {
            let f = k as f64;
            x.push([
                c[0] + 0.03 * (f * 0.9).sin(),
                c[1] + 0.04 * (f * 0.37).cos(),
                c[2] + 0.02 * (f * 1.7).sin(),
            ]);
            a.push([1e-4 * (0.3 - 0.01 * f), 1e-4 * (f * 0.7).sin(), 2e-5]);
            s.push(0.0195 + 0.0003 * f);
        }
        let src = super::super::Sources {
            x: &x,
            alpha: &a,
            sigma: &s,
        };
        let soa = SoaSources::new(src);
        let mut soa32 = Soa::<f32>::default();
        soa32.push_relative(&soa, 0..x.len(), &c);
        let targets = [
            x[5],
            [x[9][0] + 0.004, x[9][1], x[9][2] - 0.003],
            [c[0] + 0.01, c[1] - 0.02, c[2]],
            [c[0] + 0.3, c[1] + 0.1, c[2] - 0.2],
        ];
        let mut o64 = vec![super::super::Induced::default(); targets.len()];
        let mut o32 = o64.clone();
        p2p_induced(&targets, &soa, 0..x.len(), &mut o64);
        p2p_leaf_f32(&targets, &c, &soa32, 0..x.len(), &mut o32);
        for (d, f) in o64.iter().zip(&o32) {
            let su = d.u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let sg = d.grad.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            for i in 0..3 {
                assert!((d.u[i] - f.u[i]).abs() <= 1e-5 * su, "{:?} {:?}", d.u, f.u);
                for l in 0..3 {
                    assert!(
                        (d.grad[i][l] - f.grad[i][l]).abs() <= 1e-5 * sg,
                        "{:?} {:?}",
                        d.grad,
                        f.grad
                    );
                }
            }
        }
        for i in 0..=360 {
            let x = (-36.0 * i as f64 / 360.0) as f32;
            let e = <f32 as Real>::exp_neg::<false>(x) as f64;
            let exact = (x as f64).exp();
            assert!(
                (e / exact - 1.0).abs() < 1e-6,
                "exp({x}) = {e}, not {exact}"
            );
        }
    }

    /// Far from the core the kernel is the singular Biot–Savart law (paper eq. 7), rel. 1e-9.
    #[test]
    fn far_field_is_biot_savart() {
        let mut u = [0.0; 3];
        particle_velocity(&[0.0, 0.0, 1.0], &[0.0; 3], &[1.0, 0.0, 0.0], 0.01, &mut u);
        // α × r / (4π r³) = x̂ × ẑ /(4π) = −ŷ/(4π).
        assert!((u[1] + 1.0 / (4.0 * PI)).abs() < 1e-9 && u[0].abs() < 1e-15 && u[2].abs() < 1e-15);
    }
}
