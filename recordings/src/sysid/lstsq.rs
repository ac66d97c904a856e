//! Least-squares building blocks of the subspace algorithm: pseudo-inverse, right division and the projection
//! onto the orthogonal complement of a row space (VODM 1996 §1.4, notation A/B and A/B⊥).

use faer::linalg::solvers::SolveLstsq;
use faer::{Mat, MatRef};

use super::SysidError;

/// Moore–Penrose pseudo-inverse A⁺ = V·Σ⁺·Uᵀ with the usual rank tolerance
/// σ_k > max(r, c)·ε·σ_1 (as MATLAB's `pinv`).
pub fn pinv(a: MatRef<'_, f64>) -> Result<Mat<f64>, SysidError> {
    let (r, c) = (a.nrows(), a.ncols());
    if r == 0 || c == 0 {
        return Ok(Mat::zeros(c, r));
    }
    let svd = a
        .thin_svd()
        .map_err(|_| SysidError::Numerical("SVD (pseudo-inverse)"))?;
    let s = svd.S().column_vector();
    let k = s.nrows();
    let tol = (r.max(c) as f64) * f64::EPSILON * s[0];
    let u = svd.U();
    let v = svd.V();
    let mut out = Mat::<f64>::zeros(c, r);
    for q in 0..k {
        let sq = s[q];
        if sq.is_nan() || sq <= tol {
            break;
        }
        let inv = 1.0 / sq;
        for j in 0..r {
            let uj = u[(j, q)] * inv;
            if uj == 0.0 {
                continue;
            }
            for i in 0..c {
                out[(i, j)] += v[(i, q)] * uj;
            }
        }
    }
    Ok(out)
}

/// Right division X/A: the least-squares Z of Z·A = X, i.e. Z = X·Aᵀ(A·Aᵀ)⁻¹ for A of full row rank, computed
/// with a QR factorisation of Aᵀ (MATLAB's `X/A`).
pub fn right_divide(x: MatRef<'_, f64>, a: MatRef<'_, f64>) -> Mat<f64> {
    let qr = a.transpose().qr();
    let zt = qr.solve_lstsq(x.transpose());
    zt.transpose().to_owned()
}

/// Right division X/A through the pseudo-inverse, for an A that may be rank deficient
/// (noise-free data make the past-data matrix of the oblique projection singular).
pub fn right_divide_pinv(x: MatRef<'_, f64>, a: MatRef<'_, f64>) -> Result<Mat<f64>, SysidError> {
    Ok(x * pinv(a)?)
}

/// Orthonormal basis Q (c × k) of the row space of A (r × c): the right singular vectors with
/// σ > max(r, c)·ε·σ₁, so a rank-deficient A gets a basis of its actual row space.
pub fn row_space_basis(a: MatRef<'_, f64>) -> Result<Mat<f64>, SysidError> {
    let (r, c) = (a.nrows(), a.ncols());
    if r == 0 || c == 0 {
        return Ok(Mat::zeros(c, 0));
    }
    let svd = a
        .thin_svd()
        .map_err(|_| SysidError::Numerical("SVD (row space)"))?;
    let s = svd.S().column_vector();
    let tol = (r.max(c) as f64) * f64::EPSILON * s[0];
    let k = (0..s.nrows()).filter(|&q| s[q] > tol).count();
    Ok(svd.V().get(.., 0..k).to_owned())
}

/// X·Π_{A⊥} restricted to the first columns: X − (X·Q)·Qᵀ, where Q is an orthonormal basis of the row space of
/// A (the projection of the rows of X onto the orthogonal complement of that row space).
pub fn remove_row_space(x: MatRef<'_, f64>, q: MatRef<'_, f64>) -> Mat<f64> {
    let xq = x * q;
    let mut out = x.to_owned();
    out -= &xq * q.transpose();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pseudo-inverse of a rank-1 matrix: for A = a·bᵀ, A⁺ = b·aᵀ/(|a|²|b|²) (analytic).
    #[test]
    fn pinv_rank_one() {
        let a = [1.0, 2.0, -1.0];
        let b = [3.0, 0.5];
        let m = Mat::from_fn(3, 2, |i, j| a[i] * b[j]);
        let p = pinv(m.as_ref()).unwrap();
        let na: f64 = a.iter().map(|x| x * x).sum();
        let nb: f64 = b.iter().map(|x| x * x).sum();
        for i in 0..2 {
            for j in 0..3 {
                let exact = b[i] * a[j] / (na * nb);
                assert!(
                    (p[(i, j)] - exact).abs() < 1e-14,
                    "A⁺[{i},{j}] = {} vs {exact}",
                    p[(i, j)]
                );
            }
        }
    }

    /// Right division recovers Z from X = Z·A exactly when A has full row rank (tolerance 1e-12).
    #[test]
    fn right_divide_recovers_factor() {
        let a = Mat::from_fn(2, 5, |i, j| {
            ((i + 1) * (j + 2)) as f64 + (i * j * j) as f64 * 0.3
        });
        let z = Mat::from_fn(3, 2, |i, j| (i as f64) - 2.0 * (j as f64) + 0.5);
        let x = &z * &a;
        let z2 = right_divide(x.as_ref(), a.as_ref());
        let z3 = right_divide_pinv(x.as_ref(), a.as_ref()).unwrap();
        for i in 0..3 {
            for j in 0..2 {
                assert!((z2[(i, j)] - z[(i, j)]).abs() < 1e-12);
                assert!((z3[(i, j)] - z[(i, j)]).abs() < 1e-12);
            }
        }
        // X·Π_{A⊥} is orthogonal to the rows of A: (X − X/A·A)·Aᵀ = 0.
        let q = row_space_basis(a.as_ref()).unwrap();
        let xp = remove_row_space(
            (&x + Mat::from_fn(3, 5, |i, j| (i * j) as f64)).as_ref(),
            q.as_ref(),
        );
        let r = &xp * a.transpose();
        for i in 0..3 {
            for j in 0..2 {
                assert!(r[(i, j)].abs() < 1e-11, "residual {}", r[(i, j)]);
            }
        }
    }
}
