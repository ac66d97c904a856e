//! Dense linear solves and the symmetric generalised eigenproblem, through faer.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use nalgebra::{DMatrix, DVector};

use super::StrainError;

fn to_faer(a: &DMatrix<f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
}

/// An LU factorisation (partial pivoting) kept for repeated solves.
pub struct Lu {
    lu: faer::linalg::solvers::PartialPivLu<f64>,
    n: usize,
}

impl Lu {
    /// Factor A; refuses a non-finite matrix.
    pub fn new(a: &DMatrix<f64>, what: &str) -> Result<Self, StrainError> {
        if a.iter().any(|v| !v.is_finite()) {
            return Err(StrainError::Singular(format!(
                "{what}: the matrix has non-finite entries"
            )));
        }
        Ok(Lu {
            lu: to_faer(a).partial_piv_lu(),
            n: a.nrows(),
        })
    }

    /// Solve A·x = b; a non-finite result means A was singular.
    pub fn solve(&self, b: &[f64], what: &str) -> Result<Vec<f64>, StrainError> {
        let rhs = Mat::from_fn(self.n, 1, |i, _| b[i]);
        let x = self.lu.solve(&rhs);
        let out: Vec<f64> = (0..self.n).map(|i| x[(i, 0)]).collect();
        if out.iter().any(|v| !v.is_finite()) {
            return Err(StrainError::Singular(format!(
                "{what}: the matrix is singular"
            )));
        }
        Ok(out)
    }
}

/// Solve K·φ = λ·M·φ for symmetric K and symmetric positive semi-definite M, lowest λ
/// first, φ M-orthonormal. Massless or rigid parts (M nearly singular, K huge) make the usual
/// M = LLᵀ reduction lose the low modes to round-off, so the problem is solved inverted: with
/// K + σ·M = L·Lᵀ (σ = 0 unless K is indefinite), A = L⁻¹·M·L⁻ᵀ has eigenvalues
/// μ = 1/(λ + σ), the largest for the lowest modes; φ = L⁻ᵀ·ψ.
pub fn generalised_symmetric_eigen(
    k: &DMatrix<f64>,
    m: &DMatrix<f64>,
) -> Result<(Vec<f64>, DMatrix<f64>), StrainError> {
    let n = k.nrows();
    let ks = (k + k.transpose()) * 0.5;
    let ms = (m + m.transpose()) * 0.5;
    let mscale = ms.diagonal().amax().max(1e-300);
    let kscale = ks.diagonal().amax().max(1e-300);
    let mut sigma = 0.0;
    let mut chol = None;
    for attempt in 0..40 {
        if let Some(c) = nalgebra::Cholesky::new(&ks + &ms * sigma) {
            chol = Some(c);
            break;
        }
        sigma = if attempt == 0 {
            1e-8 * kscale / mscale
        } else {
            sigma * 10.0
        };
    }
    let chol = chol.ok_or_else(|| {
        StrainError::Singular("stiffness cannot be shifted to positive definite".into())
    })?;
    let l = chol.l();
    let linv_m = l
        .solve_lower_triangular(&ms)
        .ok_or_else(|| StrainError::Singular("stiffness factor is singular".into()))?;
    let a_t = l
        .solve_lower_triangular(&linv_m.transpose())
        .ok_or_else(|| StrainError::Singular("stiffness factor is singular".into()))?;
    let a = (&a_t + a_t.transpose()) * 0.5;
    let evd = to_faer(&a)
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| StrainError::Singular(format!("eigen solver failed: {e:?}")))?;
    let s = evd.S();
    let u = evd.U();
    let mu_max = (0..n).map(|i| s[i]).fold(0.0_f64, f64::max);
    let mut values = Vec::with_capacity(n);
    let mut psi = DMatrix::zeros(n, n);
    // Descending μ = ascending λ; modes with μ ≤ 1e-14·μ_max carry no mass (λ = ∞): dropped.
    let mut count = 0;
    for i in (0..n).rev() {
        let mu = s[i];
        if mu.is_nan() || mu <= 1e-14 * mu_max {
            break;
        }
        values.push(1.0 / mu - sigma);
        for r in 0..n {
            psi[(r, count)] = u[(r, i)];
        }
        count += 1;
    }
    let psi = psi.columns(0, count).into_owned();
    let mut phi = l
        .transpose()
        .solve_upper_triangular(&psi)
        .ok_or_else(|| StrainError::Singular("stiffness factor is singular".into()))?;
    for j in 0..count {
        let c = phi.column(j).into_owned();
        let norm2 = (c.transpose() * &ms * &c)[(0, 0)];
        if norm2 > 0.0 {
            phi.column_mut(j).scale_mut(1.0 / norm2.sqrt());
        }
    }
    Ok((values, phi))
}

/// Euclidean norm.
pub fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Convert to a column vector.
pub fn col(v: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(v)
}

/// Cholesky factorisation L·Lᵀ (faer) of a symmetric positive definite matrix: the
/// generalised mass and the dynamic tangent M_FF/(β_N·h²) + (1 + γ_N·β/(β_N·h))·K_FF.
pub struct Cholesky {
    llt: faer::linalg::solvers::Llt<f64>,
    n: usize,
}

impl Cholesky {
    /// Factor H (its lower triangle is read); refuses a matrix that is not positive definite.
    pub fn new(h: &DMatrix<f64>, what: &str) -> Result<Self, StrainError> {
        if h.iter().any(|v| !v.is_finite()) {
            return Err(StrainError::Singular(format!(
                "{what}: the matrix has non-finite entries"
            )));
        }
        let llt = to_faer(h)
            .llt(Side::Lower)
            .map_err(|e| StrainError::Singular(format!("{what}: not positive definite ({e:?})")))?;
        Ok(Cholesky { llt, n: h.nrows() })
    }

    /// Solve H·x = b.
    pub fn solve(&self, b: &[f64]) -> Vec<f64> {
        let rhs = Mat::from_fn(self.n, 1, |i, _| b[i]);
        let x = self.llt.solve(&rhs);
        (0..self.n).map(|i| x[(i, 0)]).collect()
    }
}
