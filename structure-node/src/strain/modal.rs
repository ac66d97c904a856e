//! Modal analysis of the strain-based beam about the undeformed state or about a deformed
//! equilibrium: (K_T − ω²·M_FF(ε*))·φ = 0 with the tangent K_T = K_FF − ∂R_F/∂ε at ε*
//! (ref: shared/reference/strain-beam.md "Equations of motion"). The load stiffness of
//! conservative loads (gravity, dead loads) is symmetric at equilibrium; it is symmetrised to
//! remove round-off and finite-difference noise (follower loads make it truly non-symmetric;
//! their antisymmetric part is dropped, which the report of a solution should mention).

use nalgebra::{DVector, Vector3};

use super::dense::generalised_symmetric_eigen;
use super::inertia::MassPoints;
use super::kinematics::{point_motion, Kinematics};
use super::loads::Loads;
use super::system::StrainSystem;
use super::StrainError;

/// One vibration mode.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// Circular frequency, rad/s (negative for a negative eigenvalue: −√|λ|, unstable).
    pub omega: f64,
    pub frequency_hz: f64,
    /// Mass-normalised strain shape φ (φᵀ·M_FF·φ = 1).
    pub strain: Vec<f64>,
    /// Nodal displacements J_pε·φ, body frame.
    pub displacement: Vec<Vector3<f64>>,
    /// Nodal small rotations J_θε·φ, body frame.
    pub rotation: Vec<Vector3<f64>>,
    /// Fraction of the modal strain energy in extension, twist, out-of-plane and in-plane bending.
    pub energy_fraction: [f64; 4],
}

impl StrainSystem {
    /// The lowest `count` modes about the strains `eps` (the undeformed state for ε = 0);
    /// `loads` adds their load stiffness (pass the loads of the equilibrium ε).
    pub fn modes(
        &self,
        eps: &[f64],
        loads: Option<&Loads>,
        count: usize,
    ) -> Result<Vec<Mode>, StrainError> {
        let kin = Kinematics::evaluate(&self.beam, eps);
        let masses = MassPoints::new(&self.beam, &kin);
        let m = masses.generalised_mass(&self.beam, &kin);
        let mut k = self.stiffness.clone();
        if let Some(l) = loads {
            l.validate(&self.beam)?;
            let kl = self.load_stiffness(eps, l, 1.0);
            k -= (&kl + kl.transpose()) * 0.5;
        }
        let (values, phi) = generalised_symmetric_eigen(&k, &m)?;
        let count = count.min(values.len());
        let mut modes = Vec::with_capacity(count);
        for (i, &lam) in values.iter().enumerate().take(count) {
            let omega = lam.signum() * lam.abs().sqrt();
            let shape: Vec<f64> = phi.column(i).iter().copied().collect();
            let (node_t, _) = kin.twists(&self.beam, &shape);
            let mut displacement = Vec::with_capacity(node_t.len());
            let mut rotation = Vec::with_capacity(node_t.len());
            for (n, t) in node_t.iter().enumerate() {
                let (v, w) = point_motion(t, &kin.nodes[n].position);
                displacement.push(v);
                rotation.push(w);
            }
            let mut energy = [0.0; 4];
            for (e, el) in self.beam.elements.iter().enumerate() {
                let x = DVector::from_column_slice(&shape[4 * e..4 * e + 4]);
                let kx = el.stiffness * nalgebra::Vector4::new(x[0], x[1], x[2], x[3]) * el.length;
                for j in 0..4 {
                    energy[j] += x[j] * kx[j];
                }
            }
            let total: f64 = energy.iter().map(|v| v.abs()).sum();
            if total > 0.0 {
                for v in energy.iter_mut() {
                    *v = v.abs() / total;
                }
            }
            modes.push(Mode {
                omega,
                frequency_hz: omega / (2.0 * std::f64::consts::PI),
                strain: shape,
                displacement,
                rotation,
                energy_fraction: energy,
            });
        }
        Ok(modes)
    }
}
