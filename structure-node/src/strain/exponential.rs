//! The exact exponential of a constant-strain element and its strain derivatives
//! (ref: shared/reference/strain-beam.md "Kinematics" and "Jacobians").
//!
//! Along an element ∂h/∂s = K(ε)·h, with h = [p; w_x; w_y; w_z] stacked as the rows of a 4×3
//! matrix and
//!
//! ```text
//!         [ 0   1+ε_x    0      0   ]
//! K(ε) =  [ 0     0     κ_z   −κ_y  ]
//!         [ 0   −κ_z     0     κ_x  ]
//!         [ 0    κ_y   −κ_x     0   ]
//! ```
//!
//! Because K⁴ = −λ²·K² (λ² = κ_x² + κ_y² + κ_z²), e^{K s} = I + s·K + b(s)·K² + a(s)·K³ with
//! b = (1 − cos λs)/λ² and a = s/λ² − sin(λs)/λ³ (Su & Cesnik 2011).

use nalgebra::{Matrix4, Matrix4x3};

/// Below this value of (λs)² the power series of a, b and their λ²-derivatives are used
/// (they converge fast there, and the closed forms lose digits to cancellation).
const SERIES_LIMIT: f64 = 0.25;

/// Strain matrix K(ε) for ε = [ε_x, κ_x, κ_y, κ_z].
pub fn strain_matrix(e: &[f64; 4]) -> Matrix4<f64> {
    let (ex, kx, ky, kz) = (e[0], e[1], e[2], e[3]);
    #[rustfmt::skip]
    let k = Matrix4::new(
        0.0, 1.0 + ex, 0.0, 0.0,
        0.0, 0.0, kz, -ky,
        0.0, -kz, 0.0, kx,
        0.0, ky, -kx, 0.0,
    );
    k
}

/// ∂K/∂ε_i (constant matrices). ∂K/∂κ_z keeps its −1 at (3,2) (1-based): the consistent
/// derivative (ref: shared/reference/strain-beam.md "Pitfall").
pub fn strain_matrix_derivative(i: usize) -> Matrix4<f64> {
    let mut d = Matrix4::zeros();
    match i {
        0 => d[(0, 1)] = 1.0,
        1 => {
            d[(2, 3)] = 1.0;
            d[(3, 2)] = -1.0;
        }
        2 => {
            d[(3, 1)] = 1.0;
            d[(1, 3)] = -1.0;
        }
        _ => {
            d[(1, 2)] = 1.0;
            d[(2, 1)] = -1.0;
        }
    }
    d
}

/// Coefficients b(s), a(s) and their derivatives with respect to u = λ².
struct Coefficients {
    b: f64,
    a: f64,
    db_du: f64,
    da_du: f64,
}

fn coefficients(u: f64, s: f64) -> Coefficients {
    let x2 = u * s * s;
    if x2 < SERIES_LIMIT {
        // b = Σ_{m≥1} (−u)^{m−1}·s^{2m}/(2m)!,  a = Σ_{m≥1} (−u)^{m−1}·s^{2m+1}/(2m+1)!,
        // d(−u)^{m−1}/du = −(m−1)·(−u)^{m−2}.
        let s2 = s * s;
        let (mut b, mut a, mut db, mut da) = (0.0, 0.0, 0.0, 0.0);
        let mut sb = s2 / 2.0; // s^{2m}/(2m)!
        let mut sa = s2 * s / 6.0; // s^{2m+1}/(2m+1)!
        let mut pu = 1.0; // (−u)^{m−1}
        let mut pu_prev = 0.0; // (−u)^{m−2}
        for m in 1..=12 {
            let mf = m as f64;
            b += pu * sb;
            a += pu * sa;
            db -= (mf - 1.0) * pu_prev * sb;
            da -= (mf - 1.0) * pu_prev * sa;
            pu_prev = pu;
            pu *= -u;
            sb *= s2 / ((2.0 * mf + 1.0) * (2.0 * mf + 2.0));
            sa *= s2 / ((2.0 * mf + 2.0) * (2.0 * mf + 3.0));
        }
        Coefficients {
            b,
            a,
            db_du: db,
            da_du: da,
        }
    } else {
        let lam = u.sqrt();
        let x = lam * s;
        let (sx, cx) = x.sin_cos();
        let b = (1.0 - cx) / u;
        let a = s / u - sx / (u * lam);
        // db/du = [x·sin x/2 − (1 − cos x)]/u², da/du = −s/u² − s·cos x/(2u²) + 3 sin x/(2u^{5/2}).
        let db_du = (0.5 * x * sx - (1.0 - cx)) / (u * u);
        let da_du = -s / (u * u) - s * cx / (2.0 * u * u) + 1.5 * sx / (u * u * lam);
        Coefficients { b, a, db_du, da_du }
    }
}

/// e^{K(ε)·s}.
pub fn element_exp(e: &[f64; 4], s: f64) -> Matrix4<f64> {
    let k = strain_matrix(e);
    let u = e[1] * e[1] + e[2] * e[2] + e[3] * e[3];
    let c = coefficients(u, s);
    let k2 = k * k;
    let k3 = k2 * k;
    Matrix4::identity() + k * s + k2 * c.b + k3 * c.a
}

/// e^{K(ε)·s} and its four derivatives ∂/∂ε_i (ref: shared/reference/strain-beam.md
/// "Jacobians": ∂b/∂κ_i = 2κ_i·db/dλ², ∂a/∂κ_i = 2κ_i·da/dλ²).
pub fn element_exp_derivatives(e: &[f64; 4], s: f64) -> (Matrix4<f64>, [Matrix4<f64>; 4]) {
    let k = strain_matrix(e);
    let u = e[1] * e[1] + e[2] * e[2] + e[3] * e[3];
    let c = coefficients(u, s);
    let k2 = k * k;
    let k3 = k2 * k;
    let exp = Matrix4::identity() + k * s + k2 * c.b + k3 * c.a;
    let mut d = [Matrix4::zeros(); 4];
    for (i, di) in d.iter_mut().enumerate() {
        let ki = strain_matrix_derivative(i);
        let (bi, ai) = if i == 0 {
            (0.0, 0.0)
        } else {
            (2.0 * e[i] * c.db_du, 2.0 * e[i] * c.da_du)
        };
        *di = ki * s
            + k2 * bi
            + (ki * k + k * ki) * c.b
            + k3 * ai
            + (ki * k2 + k * ki * k + k2 * ki) * c.a;
    }
    (exp, d)
}

/// ∂K/∂ε_i·X for a 4×3 X, without forming ∂K/∂ε_i (it has one or two unit entries).
fn apply_dk(i: usize, x: &Matrix4x3<f64>) -> Matrix4x3<f64> {
    let mut y = Matrix4x3::zeros();
    let (to, from, neg_to, neg_from) = match i {
        0 => {
            y.row_mut(0).copy_from(&x.row(1));
            return y;
        }
        1 => (2, 3, 3, 2),
        2 => (3, 1, 1, 3),
        _ => (1, 2, 2, 1),
    };
    y.row_mut(to).copy_from(&x.row(from));
    y.row_mut(neg_to).copy_from(&(-x.row(neg_from)));
    y
}

/// h(s) = e^{K s}·h₀ and ∂h(s)/∂ε_i = (∂e^{K s}/∂ε_i)·h₀ for a 4×3 h₀, evaluated as products
/// with h₀ (the same expansion as [`element_exp_derivatives`], about 7× fewer operations).
pub fn propagate_with_derivatives(
    e: &[f64; 4],
    s: f64,
    h0: &Matrix4x3<f64>,
) -> (Matrix4x3<f64>, [Matrix4x3<f64>; 4]) {
    let k = strain_matrix(e);
    let u = e[1] * e[1] + e[2] * e[2] + e[3] * e[3];
    let c = coefficients(u, s);
    let kh = k * h0;
    let k2h = k * kh;
    let k3h = k * k2h;
    let h = h0 + kh * s + k2h * c.b + k3h * c.a;
    let mut d = [Matrix4x3::zeros(); 4];
    for (i, di) in d.iter_mut().enumerate() {
        let (bi, ai) = if i == 0 {
            (0.0, 0.0)
        } else {
            (2.0 * e[i] * c.db_du, 2.0 * e[i] * c.da_du)
        };
        let ki_h = apply_dk(i, h0);
        let ki_kh = apply_dk(i, &kh);
        let ki_k2h = apply_dk(i, &k2h);
        let k_ki_h = k * ki_h;
        let k_ki_kh = k * ki_kh;
        let k2_ki_h = k * k_ki_h;
        *di = ki_h * s
            + k2h * bi
            + (ki_kh + k_ki_h) * c.b
            + k3h * ai
            + (ki_k2h + k_ki_kh + k2_ki_h) * c.a;
    }
    (h, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference e^{K s} by a long Taylor series with scaling and squaring.
    fn taylor_exp(e: &[f64; 4], s: f64) -> Matrix4<f64> {
        let a = strain_matrix(e) * (s / 64.0);
        let mut term = Matrix4::identity();
        let mut sum = Matrix4::identity();
        for n in 1..40 {
            term = term * a / n as f64;
            sum += term;
        }
        for _ in 0..6 {
            sum = sum * sum;
        }
        sum
    }

    #[test]
    fn closed_form_matches_taylor_series_in_both_regimes() {
        // Analytic identity e^{Ks} = Σ (Ks)^n/n! (ref: shared/reference/strain-beam.md
        // "Kinematics"); tolerance 1e-12 relative covers round-off of 40-term series.
        for (e, s) in [
            ([1e-3, 0.3, -0.7, 0.2], 1.3),
            ([0.0, 1e-6, 2e-6, -1e-6], 0.5),
            ([0.0, 0.0, 0.0, 0.0], 2.0),
            ([2e-2, 0.2, 0.1, 0.05], 0.9),
            ([0.0, 2.0, -1.0, 3.0], 1.0),
        ] {
            let a = element_exp(&e, s);
            let b = taylor_exp(&e, s);
            assert!(
                (a - b).norm() < 1e-12 * b.norm(),
                "{e:?} {s}: {}",
                (a - b).norm()
            );
        }
    }

    #[test]
    fn propagation_matches_the_matrix_derivatives() {
        // Identity: (∂e^{Ks}/∂ε_i)·h₀ two ways; tolerance 1e-13 relative.
        let e = [1e-3, 0.3, -0.7, 0.2];
        let h0 = Matrix4x3::from_fn(|i, j| ((3 * i + j) as f64 * 0.7).sin());
        let (exp, d) = element_exp_derivatives(&e, 1.3);
        let (h, dh) = propagate_with_derivatives(&e, 1.3, &h0);
        assert!((exp * h0 - h).norm() < 1e-13 * h.norm());
        for i in 0..4 {
            assert!(
                (d[i] * h0 - dh[i]).norm() < 1e-13 * (1.0 + dh[i].norm()),
                "i={i}"
            );
        }
    }

    #[test]
    fn derivatives_match_central_differences() {
        // Check of ∂e^{Ks}/∂ε_i against central differences (strain-beam.md: "Check every
        // Jacobian against central finite differences"); step 1e-6, tolerance 1e-7.
        for (e, s) in [
            ([1e-3, 0.3, -0.7, 0.2], 1.3),
            ([0.0, 1e-4, 2e-4, -1e-4], 0.5),
            ([0.0, 0.0, 0.0, 0.0], 2.0),
            ([0.0, 0.1, 0.4, 0.2], 1.1),
        ] {
            let (_, d) = element_exp_derivatives(&e, s);
            for i in 0..4 {
                let h = 1e-6;
                let mut ep = e;
                let mut em = e;
                ep[i] += h;
                em[i] -= h;
                let fd = (element_exp(&ep, s) - element_exp(&em, s)) / (2.0 * h);
                assert!(
                    (fd - d[i]).norm() < 1e-7,
                    "{e:?} i={i}: {}",
                    (fd - d[i]).norm()
                );
            }
        }
    }
}
