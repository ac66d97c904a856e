//! One propeller of the `ll-vvp` model: its mount, blades, polar and the pose of its blades.

use crate::blade::geometry::Station;
use crate::blade::polar::Polar;
use crate::inertia::RotorMasses;
use crate::kinematics::{HubMotion, Mount, V3};

/// A configured rotor (everything that does not change during a run).
#[derive(Debug, Clone)]
pub struct Rotor {
    pub name: String,
    pub mount: Mount,
    /// Hub-frame axes in the undeformed body frame: x along the thrust, z the body z made
    /// normal to x (body x if the axis is vertical), y = z × x.
    pub y0: V3,
    pub z0: V3,
    pub blades: usize,
    pub stations: Vec<Station>,
    /// Radii of the segment ends (lifting-line nodes), root to tip.
    pub edges: Vec<f64>,
    pub polar: Polar,
    /// Rotor speed Ω, rad/s (> 0), and sense s = ±1 (Ω vector = s·Ω·x_h).
    pub omega: f64,
    pub spin: f64,
    pub diameter: f64,
    pub hub_mass: f64,
    pub masses: Option<RotorMasses>,
}

/// Pose of a rotor's blades at one instant.
#[derive(Debug, Clone)]
pub struct BladePose {
    pub x_h: V3,
    pub y_h: V3,
    pub z_h: V3,
    /// Radial unit vector of each blade.
    pub e_r: Vec<V3>,
    /// Hub centre.
    pub hub: V3,
}

impl Rotor {
    /// Hub-frame axes for a thrust axis.
    pub fn hub_axes(axis: &V3) -> (V3, V3) {
        let mut z = V3::z() - axis.dot(&V3::z()) * axis;
        if z.norm() < 1e-6 {
            z = V3::x() - axis.dot(&V3::x()) * axis;
        }
        let z = z.normalize();
        (z.cross(axis), z)
    }

    /// Azimuth of blade 0 at time t (rad, from t0), about s·x_h from y_h.
    pub fn azimuth(&self, t: f64, t0: f64) -> f64 {
        (self.omega * (t - t0)).rem_euclid(2.0 * std::f64::consts::PI)
    }

    /// The blades' pose at azimuth ψ with hub motion `hm` and the hub displaced by `shift`.
    pub fn pose(&self, hm: &HubMotion, psi: f64, shift: &V3) -> BladePose {
        let x_h = hm.axis;
        let y_h = hm.rotation * self.y0;
        let z_h = hm.rotation * self.z0;
        let e_r = (0..self.blades)
            .map(|b| {
                let th = psi + 2.0 * std::f64::consts::PI * b as f64 / self.blades as f64;
                th.cos() * y_h + self.spin * th.sin() * z_h
            })
            .collect();
        BladePose {
            x_h,
            y_h,
            z_h,
            e_r,
            hub: hm.position + shift,
        }
    }

    /// Velocity of a blade point at radius r along e_r: v_hub + ω_node × (p − x_node) + Ω × (r e_r).
    pub fn point_velocity(&self, hm: &HubMotion, pose: &BladePose, p: &V3, r: f64, b: usize) -> V3 {
        let rel = p - hm.node_position;
        hm.velocity - hm.omega.cross(&hm.arm)
            + hm.omega.cross(&rel)
            + self.spin * self.omega * r * pose.x_h.cross(&pose.e_r[b])
    }
}
