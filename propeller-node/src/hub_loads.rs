//! The loads one propeller puts on its attachment node, and their wire forms (`Hub`, `NodalLoads`).

use crate::kinematics::V3;
use schemas::v1;

/// Loads of one propeller at one instant, body frame, about the attachment node.
#[derive(Debug, Clone, PartialEq)]
pub struct HubResult {
    pub name: String,
    pub node: usize,
    /// Aerodynamic force and moment about the node.
    pub aero_force: V3,
    pub aero_moment: V3,
    /// Inertial (hub mass) and gyroscopic (rotating blades) force and moment about the node.
    pub inertial_force: V3,
    pub inertial_moment: V3,
    /// Hub-frame components of the aerodynamic loads (x along thrust): thrust, torque
    /// (aerodynamic torque absorbed by the rotor, > 0 when driven), side and normal forces,
    /// pitch and yaw moments about the hub centre.
    pub thrust: f64,
    pub torque: f64,
    pub side_force: f64,
    pub normal_force: f64,
    pub pitch_moment: f64,
    pub yaw_moment: f64,
    pub rpm: f64,
    pub azimuth: f64,
    pub advance_ratio: f64,
}

impl HubResult {
    pub fn force(&self) -> V3 {
        self.aero_force + self.inertial_force
    }
    pub fn moment(&self) -> V3 {
        self.aero_moment + self.inertial_moment
    }

    /// The wire form.
    pub fn to_wire(&self) -> v1::Hub {
        let f = self.force();
        let m = self.moment();
        v1::Hub {
            name: self.name.clone(),
            node: self.node as u32,
            force: f.as_slice().to_vec(),
            moment: m.as_slice().to_vec(),
            thrust: self.thrust,
            torque: self.torque,
            side_force: self.side_force,
            normal_force: self.normal_force,
            pitch_moment: self.pitch_moment,
            yaw_moment: self.yaw_moment,
            aero_force: self.aero_force.as_slice().to_vec(),
            aero_moment: self.aero_moment.as_slice().to_vec(),
            inertial_force: self.inertial_force.as_slice().to_vec(),
            inertial_moment: self.inertial_moment.as_slice().to_vec(),
            rpm: self.rpm,
            azimuth: self.azimuth,
            advance_ratio: self.advance_ratio,
        }
    }
}

/// `HubLoads` message of all propellers.
pub fn hub_loads(hubs: &[HubResult]) -> v1::HubLoads {
    v1::HubLoads {
        frame: v1::Frame::Body as i32,
        hubs: hubs.iter().map(HubResult::to_wire).collect(),
    }
}

/// One `NodalLoads` (source "propeller", body frame, dead) with the total of each node's hubs,
/// nodes in order of first appearance. The follower nature of thrust is already resolved: the
/// forces are written along the hub axis of this instant.
pub fn nodal_loads(hubs: &[HubResult]) -> v1::NodalLoads {
    let mut nodes: Vec<usize> = Vec::new();
    let mut force: Vec<V3> = Vec::new();
    let mut moment: Vec<V3> = Vec::new();
    for h in hubs {
        let k = match nodes.iter().position(|&n| n == h.node) {
            Some(k) => k,
            None => {
                nodes.push(h.node);
                force.push(V3::zeros());
                moment.push(V3::zeros());
                nodes.len() - 1
            }
        };
        force[k] += h.force();
        moment[k] += h.moment();
    }
    v1::NodalLoads {
        source: "propeller".into(),
        frame: v1::Frame::Body as i32,
        kind: v1::LoadKind::Dead as i32,
        node: nodes.iter().map(|&n| n as u32).collect(),
        force: force.iter().flat_map(|f| [f.x, f.y, f.z]).collect(),
        moment: moment.iter().flat_map(|m| [m.x, m.y, m.z]).collect(),
    }
}
