//! Zero-order-hold discretisation of a continuous state-space model, used to build verification systems.
//!
//! exp([[A_c, B_c], [0, 0]]·Δt) = [[A_d, B_d], [0, I]] (Van Loan 1978), so A_d = e^{A_cΔt} and
//! B_d = ∫₀^Δt e^{A_c s} ds·B_c; the exponential by scaling and squaring of a Taylor series.

use faer::{Mat, MatRef};

/// Matrix exponential e^M by scaling and squaring: M/2^s with ‖M‖₁/2^s ≤ 1/2, a 20-term Taylor series
/// (truncation error below 1e-25 relative), then s squarings.
pub fn expm(m: MatRef<'_, f64>) -> Mat<f64> {
    let n = m.nrows();
    let norm1 = (0..n)
        .map(|j| (0..n).map(|i| m[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut s = 0;
    while norm1 / f64::powi(2.0, s) > 0.5 {
        s += 1;
    }
    let scaled = m * faer::Scale(1.0 / f64::powi(2.0, s));
    let mut result = Mat::<f64>::identity(n, n);
    let mut term = Mat::<f64>::identity(n, n);
    for k in 1..=20 {
        term = &term * &scaled * faer::Scale(1.0 / k as f64);
        result += &term;
    }
    for _ in 0..s {
        result = &result * &result;
    }
    result
}

/// ZOH discretisation of ẋ = A_c·x + B_c·u with sample time dt: returns (A_d, B_d).
pub fn zoh(ac: MatRef<'_, f64>, bc: MatRef<'_, f64>, dt: f64) -> (Mat<f64>, Mat<f64>) {
    let (n, m) = (ac.nrows(), bc.ncols());
    let mut aug = Mat::<f64>::zeros(n + m, n + m);
    for i in 0..n {
        for j in 0..n {
            aug[(i, j)] = ac[(i, j)] * dt;
        }
        for j in 0..m {
            aug[(i, n + j)] = bc[(i, j)] * dt;
        }
    }
    let e = expm(aug.as_ref());
    (
        e.get(0..n, 0..n).to_owned(),
        e.get(0..n, n..n + m).to_owned(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Harmonic oscillator ẍ = −ω²x: e^{A t} = [[cos ωt, sin ωt/ω], [−ω sin ωt, cos ωt]] (analytic), tolerance 1e-13.
    #[test]
    fn expm_of_oscillator() {
        let w = 7.3;
        let t = 0.9;
        let a = Mat::from_fn(2, 2, |i, j| match (i, j) {
            (0, 1) => t,
            (1, 0) => -w * w * t,
            _ => 0.0,
        });
        let e = expm(a.as_ref());
        let ex = [
            [(w * t).cos(), (w * t).sin() / w],
            [-w * (w * t).sin(), (w * t).cos()],
        ];
        for i in 0..2 {
            for j in 0..2 {
                assert!(
                    (e[(i, j)] - ex[i][j]).abs() < 1e-13 * (1.0 + ex[i][j].abs()),
                    "{i},{j}: {}",
                    e[(i, j)]
                );
            }
        }
        // ZOH of a pure integrator ẋ = u: A_d = 1, B_d = dt.
        let (ad, bd) = zoh(
            Mat::<f64>::zeros(1, 1).as_ref(),
            Mat::<f64>::identity(1, 1).as_ref(),
            0.25,
        );
        assert!((ad[(0, 0)] - 1.0).abs() < 1e-15 && (bd[(0, 0)] - 0.25).abs() < 1e-15);
    }
}
