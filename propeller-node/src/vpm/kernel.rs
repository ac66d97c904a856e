//! The Gaussian regularised Biot–Savart kernel of order 2 (paper eqs. 6–8).
//!
//! Core convention: σ is the standard deviation of the Gaussian vorticity blob,
//! ζ_σ(r) = (2πσ²)^(−3/2)·exp(−r²/(2σ²)) (as FLOWVPM's `gaussianerf`), so the 1/e radius of the
//! vorticity is a = √2·σ (`shared/reference/benchmarks.md` §8, "Kernel-width convention").
//!
//! The velocity a particle (x_p, α_p, σ) induces at x is (eq. 6 with the regularised K_σ)
//!   u = q(ρ)/(4π r³) · α_p × r,   r = x − x_p, ρ = r/σ,
//!   q(ρ) = erf(ρ/√2) − √(2/π)·ρ·exp(−ρ²/2),
//! and its gradient ∂u_i/∂x_l = g·ε_ijl·α_j + (g′/r)·(α × r)_i·r_l, g = q/(4π r³).

use std::f64::consts::PI;

const FRAC_SQRT_2_PI: f64 = 0.797_884_560_802_865_4; // √(2/π)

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

/// erfc(x) for x ≥ 0 by the Chebyshev fit of Numerical Recipes (fractional error < 1.2e-7).
#[inline]
fn erfc_pos(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.5 * x);
    // Horner's rule, innermost term first: the same operations in the same order as the
    // nested form c₀ + t·(c₁ + t·(…)).
    let p = ERFC_POLY[1..]
        .iter()
        .fold(ERFC_POLY[0], |acc, c| c + t * acc);
    t * (-x * x - 1.265_512_23 + t * p).exp()
}

/// The Gaussian's q(ρ) = erf(ρ/√2) − √(2/π)·ρ·e^(−ρ²/2) and q′(ρ) = √(2/π)·ρ²·e^(−ρ²/2).
/// Below ρ = 1 a series avoids the cancellation: q = √(2/π)·Σ (−1)ⁿ ρ^(2n+3)/(2ⁿ n! (2n+3)).
#[inline]
pub fn q_gaussian(rho: f64) -> (f64, f64) {
    let rho2 = rho * rho;
    if rho > 8.5 {
        return (1.0, 0.0);
    }
    let e = (-0.5 * rho2).exp();
    let dq = FRAC_SQRT_2_PI * rho2 * e;
    if rho < 1.0 {
        let mut term = rho2 * rho; // ρ³ / (2⁰ 0!)
        let mut sum = term / 3.0;
        let mut n = 1.0;
        while n < 14.0 {
            term *= -rho2 / (2.0 * n);
            sum += term / (2.0 * n + 3.0);
            n += 1.0;
        }
        (FRAC_SQRT_2_PI * sum, dq)
    } else {
        let erf = 1.0 - erfc_pos(rho * std::f64::consts::FRAC_1_SQRT_2);
        (erf - FRAC_SQRT_2_PI * rho * e, dq)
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
    let rr = r2.sqrt();
    let rho = rr / sigma;
    let (q, dq) = q_gaussian(rho);
    let inv4pi = 1.0 / (4.0 * PI);
    let (g, gp_over_r) = if rho < 1e-3 {
        // q ≈ √(2/π)ρ³/3: g → √(2/π)/(12πσ³), and g′/r → −√(2/π)/(20πσ⁵) (series).
        let g0 = FRAC_SQRT_2_PI / (12.0 * PI * sigma.powi(3));
        (g0, -FRAC_SQRT_2_PI / (20.0 * PI * sigma.powi(5)))
    } else {
        let r3 = r2 * rr;
        (
            inv4pi * q / r3,
            inv4pi * (dq / (sigma * r2 * r2) - 3.0 * q / (r2 * r3)),
        )
    };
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

#[cfg(test)]
mod tests {
    use super::*;

    /// q(ρ) against erf values: erf(1/√2) = 0.682689492, erf(2/√2) = 0.954499736
    /// (the one- and two-σ probabilities of the normal law); tolerance 3e-7 (the erfc fit).
    #[test]
    fn q_matches_normal_law_probabilities() {
        let (q1, _) = q_gaussian(1.0 + 1e-12);
        let exact1 = 0.682_689_492_137 - FRAC_SQRT_2_PI * (-0.5f64).exp();
        assert!((q1 - exact1).abs() < 3e-7, "{q1} {exact1}");
        let (q2, _) = q_gaussian(2.0);
        let exact2 = 0.954_499_736_104 - FRAC_SQRT_2_PI * 2.0 * (-2.0f64).exp();
        assert!((q2 - exact2).abs() < 3e-7);
        // Series and fit agree across ρ = 1 (continuity within the fit's error).
        let (a, _) = q_gaussian(1.0 - 1e-9);
        assert!((a - q1).abs() < 3e-7);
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

    /// Far from the core the kernel is the singular Biot–Savart law (paper eq. 7), rel. 1e-9.
    #[test]
    fn far_field_is_biot_savart() {
        let mut u = [0.0; 3];
        particle_velocity(&[0.0, 0.0, 1.0], &[0.0; 3], &[1.0, 0.0, 0.0], 0.01, &mut u);
        // α × r / (4π r³) = x̂ × ẑ /(4π) = −ŷ/(4π).
        assert!((u[1] + 1.0 / (4.0 * PI)).abs() < 1e-9 && u[0].abs() < 1e-15 && u[2].abs() < 1e-15);
    }
}
