//! Natural modes of the clamped linear beam: the generalised symmetric eigenproblem
//! K·φ = ω²·M·φ, and a classification of each mode by where its strain energy lies.
//!
//! Solved through the Cholesky factor of the (positive definite) clamped stiffness,
//! K = L·Lᵀ: with φ = L⁻ᵀ·y the problem becomes the standard symmetric one
//! (L⁻¹·M·L⁻ᵀ)·y = μ·y, μ = 1/ω². The lowest frequencies are the largest μ, which a symmetric
//! eigensolver gets to full relative accuracy; M may be singular (massless DOFs give μ = 0,
//! infinite frequency, and are dropped).

use super::assembly::{element_dofs, LinearBeam, LinearError, FREE0};
use super::element::{strain_energy_parts, transformation, Vec12};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Mat, Par, Side};
use serde::Serialize;

/// What dominates a mode's strain energy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModeType {
    /// Out-of-plane (flatwise) bending, EI_oop.
    Bending,
    /// Torsion, GJ.
    Torsion,
    /// In-plane (chordwise) bending, EI_ip.
    InPlane,
    /// Extension, EA.
    Extension,
}

impl ModeType {
    /// Label used in reports: "bending", "torsion", "in-plane", "extension".
    pub fn label(self) -> &'static str {
        match self {
            ModeType::Bending => "bending",
            ModeType::Torsion => "torsion",
            ModeType::InPlane => "in-plane",
            ModeType::Extension => "extension",
        }
    }
}

/// One natural mode.
#[derive(Debug, Clone)]
pub struct Mode {
    /// Circular frequency ω, rad/s.
    pub omega: f64,
    /// Shape over all 6n DOFs (root zero), mass-normalised: φᵀ·M·φ = 1.
    pub shape: Vec<f64>,
    /// Fractions of the strain energy in [extension, torsion, out-of-plane, in-plane].
    pub energy: [f64; 4],
}

impl Mode {
    /// Frequency, Hz.
    pub fn frequency_hz(&self) -> f64 {
        self.omega / (2.0 * std::f64::consts::PI)
    }

    /// The strain-energy component that dominates.
    pub fn mode_type(&self) -> ModeType {
        let types = [
            ModeType::Extension,
            ModeType::Torsion,
            ModeType::Bending,
            ModeType::InPlane,
        ];
        let mut best = 0;
        for i in 1..4 {
            if self.energy[i] > self.energy[best] {
                best = i;
            }
        }
        types[best]
    }

    /// Nodal displacement of node `i`, body frame.
    pub fn displacement(&self, i: usize) -> [f64; 3] {
        [
            self.shape[6 * i],
            self.shape[6 * i + 1],
            self.shape[6 * i + 2],
        ]
    }

    /// Nodal rotation of node `i`, body frame.
    pub fn rotation(&self, i: usize) -> [f64; 3] {
        [
            self.shape[6 * i + 3],
            self.shape[6 * i + 4],
            self.shape[6 * i + 5],
        ]
    }
}

impl LinearBeam {
    /// The `count` lowest natural modes, ascending in frequency.
    pub fn modes(&self, count: usize) -> Result<Vec<Mode>, LinearError> {
        let nf = self.free_count();
        let l = self.k_llt.L();
        // A = L⁻¹·M_ff·L⁻ᵀ = L⁻¹·(L⁻¹·M_ff)ᵀ (M symmetric).
        let mut x = self.m_free();
        solve_lower_triangular_in_place(l, x.as_mut(), Par::Seq);
        let mut a = x.transpose().to_owned();
        solve_lower_triangular_in_place(l, a.as_mut(), Par::Seq);
        let a = Mat::<f64>::from_fn(nf, nf, |i, j| 0.5 * (a[(i, j)] + a[(j, i)]));
        let evd = a
            .self_adjoint_eigen(Side::Lower)
            .map_err(|e| LinearError::Eigen(format!("{e:?}")))?;
        let s = evd.S().column_vector();
        let u = evd.U();
        let mu_max = (0..nf).map(|i| s[i]).fold(0.0, f64::max);
        let available = (0..nf).filter(|&i| s[i] > 1e-12 * mu_max).count();
        if count > available {
            return Err(LinearError::TooFewModes {
                asked: count,
                available,
            });
        }
        let mut modes = Vec::with_capacity(count);
        for k in 0..count {
            let idx = nf - 1 - k; // eigenvalues ascend: the largest μ is the lowest ω
            let mu = s[idx];
            let mut y = Mat::<f64>::from_fn(nf, 1, |i, _| u[(i, idx)]);
            solve_upper_triangular_in_place(l.transpose(), y.as_mut(), Par::Seq);
            // φ = L⁻ᵀ·y has φᵀKφ = 1 and φᵀMφ = μ: scale by 1/√μ for unit modal mass.
            let scale = 1.0 / mu.sqrt();
            let mut shape = vec![0.0; self.dof_count()];
            for i in 0..nf {
                shape[FREE0 + i] = y[(i, 0)] * scale;
            }
            // Deterministic sign: the largest component is positive.
            let big = shape
                .iter()
                .copied()
                .fold(0.0f64, |b, v| if v.abs() > b.abs() { v } else { b });
            if big < 0.0 {
                shape.iter_mut().for_each(|v| *v = -*v);
            }
            let energy = self.energy_fractions(&shape);
            modes.push(Mode {
                omega: 1.0 / mu.sqrt(),
                shape,
                energy,
            });
        }
        Ok(modes)
    }

    /// Strain energy of a displacement field split by component, as fractions
    /// [extension, torsion, out-of-plane, in-plane] (couplings left out of the split).
    pub fn energy_fractions(&self, u: &[f64]) -> [f64; 4] {
        let mut e = [0.0; 4];
        for el in &self.model.elements {
            let dofs = element_dofs(el.nodes);
            let qg = Vec12::from_fn(|i, _| u[dofs[i]]);
            let ql = transformation(&el.frame) * qg;
            let ks = self.model.sections[el.section].stiffness_matrix();
            let parts = strain_energy_parts(&ks, el.length, &ql);
            for i in 0..4 {
                e[i] += parts[i];
            }
        }
        let total: f64 = e.iter().sum();
        if total > 0.0 {
            e.iter_mut().for_each(|v| *v /= total);
        }
        e
    }
}
