//! Global stiffness and mass of the linear beam (faer dense matrices), the clamped root, gravity
//! as dead loads and the linear static solution K·u = F.
//!
//! Global degrees of freedom: 6 per node, [u_x, u_y, u_z, θ_x, θ_y, θ_z] in the body frame
//! (small displacements and small rotation vectors), node-major. Node 0 is clamped: its six
//! DOFs are removed, leaving the free DOFs 6..6n.

use super::element::{
    local_consistent_mass, local_lumped_mass, local_stiffness, rigid_mass, skew, transformation,
    Mat12,
};
use crate::config::{BeamModel, LinearSettings, MassMatrix};
use faer::{Mat, Side};
use nalgebra::Vector3;

/// Why the linear model could not be built or solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinearError {
    /// The stiffness of the clamped structure is singular (a member not tied to the root, or a
    /// mechanism).
    #[error("the clamped stiffness matrix is not positive definite ({0})")]
    StiffnessNotPositiveDefinite(String),
    /// The eigenvalue solver failed.
    #[error("eigenvalue solver failed: {0}")]
    Eigen(String),
    /// The model has fewer finite-frequency modes than asked for.
    #[error("asked for {asked} modes but the model has only {available} with mass")]
    TooFewModes { asked: usize, available: usize },
}

/// The assembled linear beam: full (root included) K and M, and the Cholesky factor of the
/// clamped K.
pub struct LinearBeam {
    /// The resolved beam.
    pub model: BeamModel,
    /// Settings used to build it.
    pub settings: LinearSettings,
    /// Full stiffness, 6n×6n, body frame.
    pub k_full: Mat<f64>,
    /// Full mass, 6n×6n, body frame.
    pub m_full: Mat<f64>,
    /// Cholesky factor L of the clamped stiffness K_ff = L·Lᵀ.
    pub(crate) k_llt: faer::linalg::solvers::Llt<f64>,
}

/// First free DOF (the root's six are clamped).
pub const FREE0: usize = 6;

impl LinearBeam {
    /// Assemble K and M from the beam model.
    pub fn new(model: BeamModel, settings: LinearSettings) -> Result<Self, LinearError> {
        let n = 6 * model.node_count();
        let mut k_full = Mat::<f64>::zeros(n, n);
        let mut m_full = Mat::<f64>::zeros(n, n);
        for el in &model.elements {
            let sec = &model.sections[el.section];
            let mas = &model.masses[el.mass];
            let ks = sec.stiffness_matrix();
            let ms = rigid_mass(mas.m, &Vector3::from(mas.cg), &mas.inertia_matrix());
            let t = transformation(&el.frame);
            let kl = local_stiffness(&ks, el.length);
            let ml = match settings.mass_matrix {
                MassMatrix::Consistent => local_consistent_mass(&ms, el.length),
                MassMatrix::Lumped => local_lumped_mass(&ms, el.length),
            };
            let kg: Mat12 = t.transpose() * kl * t;
            let mg: Mat12 = t.transpose() * ml * t;
            let dofs = element_dofs(el.nodes);
            for (a, &ga) in dofs.iter().enumerate() {
                for (b, &gb) in dofs.iter().enumerate() {
                    k_full[(ga, gb)] += kg[(a, b)];
                    m_full[(ga, gb)] += mg[(a, b)];
                }
            }
        }
        for lm in &model.lumped_masses {
            // [[m·I, −m·r̃], [m·r̃, J_cg + m·r̃ᵀr̃]] about the node, body axes
            // (ref: shared/reference/xhale.md §1, SHARPy beam.py generate_mass_matrix).
            let r = Vector3::from(lm.offset);
            let rt = skew(&r);
            let j = lm.inertia_matrix() + rt.transpose() * rt * lm.mass;
            let block = rigid_mass(lm.mass, &r, &j);
            let base = 6 * lm.node;
            for a in 0..6 {
                for b in 0..6 {
                    m_full[(base + a, base + b)] += block[(a, b)];
                }
            }
        }
        let k_ff = free_block(&k_full);
        let k_llt = k_ff.llt(Side::Lower).map_err(|e| {
            LinearError::StiffnessNotPositiveDefinite(format!(
                "{e:?}; check that every member reaches the root"
            ))
        })?;
        Ok(LinearBeam {
            model,
            settings,
            k_full,
            m_full,
            k_llt,
        })
    }

    /// Number of DOFs including the root, 6n.
    pub fn dof_count(&self) -> usize {
        self.k_full.nrows()
    }

    /// Number of free DOFs, 6(n − 1).
    pub fn free_count(&self) -> usize {
        self.dof_count() - FREE0
    }

    /// Clamped stiffness K_ff.
    pub fn k_free(&self) -> Mat<f64> {
        free_block(&self.k_full)
    }

    /// Clamped mass M_ff.
    pub fn m_free(&self) -> Mat<f64> {
        free_block(&self.m_full)
    }

    /// Gravity as dead nodal loads (all 6n DOFs, body frame): F = M·a_g with a_g the rigid
    /// translation at acceleration g on every node. Exact work-equivalent loads of the body
    /// force m·g, CG offsets and lumped masses included.
    pub fn gravity_load(&self, g: [f64; 3]) -> Vec<f64> {
        let n = self.dof_count();
        let mut a = vec![0.0; n];
        for node in 0..n / 6 {
            a[6 * node..6 * node + 3].copy_from_slice(&g);
        }
        (0..n)
            .map(|i| (0..n).map(|j| self.m_full[(i, j)] * a[j]).sum())
            .collect()
    }

    /// Linear static displacements (all 6n DOFs, root zero) under nodal loads F (6n, body
    /// frame): K_ff·u_f = F_f.
    pub fn static_solve(&self, f: &[f64]) -> Vec<f64> {
        use faer::linalg::solvers::Solve;
        let nf = self.free_count();
        let rhs = Mat::<f64>::from_fn(nf, 1, |i, _| f[FREE0 + i]);
        let u = self.k_llt.solve(&rhs);
        let mut out = vec![0.0; self.dof_count()];
        for i in 0..nf {
            out[FREE0 + i] = u[(i, 0)];
        }
        out
    }
}

/// Global DOF numbers of an element's two nodes.
pub fn element_dofs(nodes: [usize; 2]) -> [usize; 12] {
    let mut d = [0; 12];
    for (k, node) in nodes.iter().enumerate() {
        for c in 0..6 {
            d[6 * k + c] = 6 * node + c;
        }
    }
    d
}

/// The free-free block (root DOFs removed).
fn free_block(a: &Mat<f64>) -> Mat<f64> {
    let nf = a.nrows() - FREE0;
    Mat::from_fn(nf, nf, |i, j| a[(FREE0 + i, FREE0 + j)])
}
