//! Inertial and gyroscopic hub loads (paper §2.5, eqs. 13–21).
//!
//! The body frame is the co-simulation's reference and is taken as inertial (ᴵω^B = 0), the
//! propeller frame turns with the attachment node (ᴮω^P = ω_node) and the blades with the
//! rotor, ᴾω^b = Ω = s·Ω·x_h.
//!
//! Hub force (eq. 17 with the hub mass concentrated): F_hub = −m_p·a_hub,
//! a_hub = a_node + ω̇×r + ω×(ω×r), r = hub − node.
//! Rotating blade masses (eq. 19): M_rot = −Σ_k Σ_i m_k p_ik × p̈_ik, with
//! ṗ = W × p and p̈ = Ẇ × p + W × (W × p), W = ω_node + Ω (eqs. 20–21). Here Ẇ = ω̇_node +
//! ω_node × Ω: the rotor's spin vector turns with the node. Eq. 21 as printed keeps only ω̇_node;
//! without ω_node × Ω a rotor yawing at rate ω gives half the gyroscopic moment J_p·Ω·ω
//! (its 2·ᴵω^B × ṗ term carries the other half when the rotation is the body's own).
//! Moment about the node (eq. 18): M = r × F_hub + M_rot.

use crate::kinematics::{HubMotion, V3};

/// Point masses of the rotating blades: one per lifting-line segment and blade.
#[derive(Debug, Clone, PartialEq)]
pub struct RotorMasses {
    /// Radius and mass of each segment's point mass (the same on every blade).
    pub r: Vec<f64>,
    pub m: Vec<f64>,
    pub blades: usize,
}

impl RotorMasses {
    /// Masses ∝ chord·Δr, scaled so that Σ_blades Σ_k m_k r_k² = J_p.
    pub fn from_polar_inertia(r: &[f64], weight: &[f64], blades: usize, jp: f64) -> RotorMasses {
        let s: f64 = r.iter().zip(weight).map(|(r, w)| w * r * r).sum::<f64>() * blades as f64;
        let scale = if s > 0.0 { jp / s } else { 0.0 };
        RotorMasses {
            r: r.to_vec(),
            m: weight.iter().map(|w| w * scale).collect(),
            blades,
        }
    }

    /// Polar moment of inertia Σ m r².
    pub fn polar_inertia(&self) -> f64 {
        self.r
            .iter()
            .zip(&self.m)
            .map(|(r, m)| m * r * r)
            .sum::<f64>()
            * self.blades as f64
    }
}

/// Inertial force on the node and moment about the node, body frame.
///
/// `e_r[b]` is the radial unit vector of blade b, `spin` = Ω (rad/s, signed, body frame).
pub fn inertial_loads(
    hm: &HubMotion,
    hub_mass: f64,
    masses: Option<&RotorMasses>,
    e_r: &[V3],
    spin: &V3,
) -> (V3, V3) {
    let f_hub = -hub_mass * hm.acceleration;
    let mut m = hm.arm.cross(&f_hub);
    if let Some(rm) = masses {
        let w = hm.omega + spin;
        let wdot = hm.omega_dot + hm.omega.cross(spin);
        for er in e_r {
            for (r, mk) in rm.r.iter().zip(&rm.m) {
                let p = *r * er;
                let pdd = wdot.cross(&p) + w.cross(&w.cross(&p));
                m -= *mk * p.cross(&pdd);
            }
        }
    }
    (f_hub, m)
}
