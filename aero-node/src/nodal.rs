//! Loads lumped at beam nodes, each moment about its own node, body frame.

use nalgebra::Vector3;
use schemas::v1;

/// Force and moment at every beam node (moments about the node).
#[derive(Debug, Clone, PartialEq)]
pub struct NodalLoadSet {
    pub force: Vec<Vector3<f64>>,
    pub moment: Vec<Vector3<f64>>,
}

impl NodalLoadSet {
    /// Zero loads on `n` nodes.
    pub fn zeros(n: usize) -> Self {
        NodalLoadSet {
            force: vec![Vector3::zeros(); n],
            moment: vec![Vector3::zeros(); n],
        }
    }

    /// Add a force and a moment (about the node) at node `i`.
    pub fn add(&mut self, i: usize, f: Vector3<f64>, m: Vector3<f64>) {
        self.force[i] += f;
        self.moment[i] += m;
    }

    /// Resultant force and moment about point `o`, with the nodes at `positions`:
    /// F = Σ f_i, M_o = Σ [m_i + (x_i − o) × f_i].
    pub fn resultant(
        &self,
        positions: &[Vector3<f64>],
        o: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut f = Vector3::zeros();
        let mut m = Vector3::zeros();
        for ((fi, mi), x) in self.force.iter().zip(&self.moment).zip(positions) {
            f += fi;
            m += mi + (x - o).cross(fi);
        }
        (f, m)
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.force
            .iter()
            .chain(self.moment.iter())
            .all(|v| v.iter().all(|x| x.is_finite()))
    }

    /// As the wire message: one entry per beam node, source "aero", body frame, dead loads.
    pub fn to_wire(&self) -> v1::NodalLoads {
        v1::NodalLoads {
            source: "aero".into(),
            frame: v1::Frame::Body as i32,
            kind: v1::LoadKind::Dead as i32,
            node: (0..self.force.len() as u32).collect(),
            force: self.force.iter().flat_map(|v| [v.x, v.y, v.z]).collect(),
            moment: self.moment.iter().flat_map(|v| [v.x, v.y, v.z]).collect(),
        }
    }
}
