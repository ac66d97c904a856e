//! Motion of the beam nodes (from `BeamState`) and of the hubs rigidly attached to them.
//!
//! A point rigidly attached to node i moves as p(t) = x_i(t) + C_i(t)·C_i0ᵀ·(p0 − x_i0), with
//! velocity v_i + ω_i × (p − x_i) and acceleration a_i + ω̇_i × r + ω_i × (ω_i × r), r = p − x_i
//! (shared conventions, brief "Conventions shared by all nodes").

use crate::error::PropellerError;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use schemas::component::check_finite;
use schemas::v1;

/// Body-frame 3-vector.
pub type V3 = Vector3<f64>;
/// Rotation matrix (columns: local axes in body components).
pub type M3 = Matrix3<f64>;

/// Motion of one beam node, body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeMotion {
    pub x: V3,
    /// C: v_body = C·v_local.
    pub c: M3,
    pub v: V3,
    pub a: V3,
    pub w: V3,
    pub wdot: V3,
}

/// Rotation matrix of a `[w, x, y, z]` quaternion; refuses one far from unit norm.
pub fn rotation_of_quaternion(q: &[f64], what: &str) -> Result<M3, PropellerError> {
    let quat = Quaternion::new(q[0], q[1], q[2], q[3]);
    let norm = quat.norm();
    if !(norm - 1.0).abs().lt(&1e-3) {
        return Err(PropellerError::Input(format!(
            "{what}: quaternion norm {norm} is not 1"
        )));
    }
    Ok(UnitQuaternion::from_quaternion(quat)
        .to_rotation_matrix()
        .into_inner())
}

/// Quaternion `[w, x, y, z]` of a rotation matrix.
pub fn quaternion_of_rotation(c: &M3) -> [f64; 4] {
    let q = UnitQuaternion::from_matrix(c);
    [q.w, q.i, q.j, q.k]
}

fn vec_at(values: &[f64], i: usize) -> V3 {
    V3::new(values[3 * i], values[3 * i + 1], values[3 * i + 2])
}

/// Check that `values` has `3·n` entries (or is empty when `optional`) and is finite.
fn check_len(
    what: &str,
    values: &[f64],
    per: usize,
    n: usize,
    optional: bool,
) -> Result<bool, PropellerError> {
    check_finite(what, values).map_err(|e| PropellerError::Input(e.to_string()))?;
    if values.is_empty() && optional {
        return Ok(false);
    }
    if values.len() != per * n {
        return Err(PropellerError::Input(format!(
            "{what} has {} numbers, expected {} for {n} nodes",
            values.len(),
            per * n
        )));
    }
    Ok(true)
}

/// Every node's motion, parsed from a `BeamState` (empty velocity/acceleration arrays read as zero).
pub fn node_motions(bs: &v1::BeamState) -> Result<Vec<NodeMotion>, PropellerError> {
    let n = bs.node_count as usize;
    check_len("beam_state.position", &bs.position, 3, n, false)?;
    check_len("beam_state.orientation", &bs.orientation, 4, n, false)?;
    let hv = check_len("beam_state.velocity", &bs.velocity, 3, n, true)?;
    let ha = check_len("beam_state.acceleration", &bs.acceleration, 3, n, true)?;
    let hw = check_len(
        "beam_state.angular_velocity",
        &bs.angular_velocity,
        3,
        n,
        true,
    )?;
    let hwd = check_len(
        "beam_state.angular_acceleration",
        &bs.angular_acceleration,
        3,
        n,
        true,
    )?;
    check_finite("beam_state.undeformed_position", &bs.undeformed_position)
        .map_err(|e| PropellerError::Input(e.to_string()))?;
    check_finite(
        "beam_state.undeformed_orientation",
        &bs.undeformed_orientation,
    )
    .map_err(|e| PropellerError::Input(e.to_string()))?;
    let z = V3::zeros();
    (0..n)
        .map(|i| {
            Ok(NodeMotion {
                x: vec_at(&bs.position, i),
                c: rotation_of_quaternion(
                    &bs.orientation[4 * i..4 * i + 4],
                    &format!("beam_state.orientation of node {i}"),
                )?,
                v: if hv { vec_at(&bs.velocity, i) } else { z },
                a: if ha { vec_at(&bs.acceleration, i) } else { z },
                w: if hw {
                    vec_at(&bs.angular_velocity, i)
                } else {
                    z
                },
                wdot: if hwd {
                    vec_at(&bs.angular_acceleration, i)
                } else {
                    z
                },
            })
        })
        .collect()
}

/// The undeformed geometry of the beam (positions x_i0 and rotations C_i0).
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    pub x0: Vec<V3>,
    pub c0: Vec<M3>,
}

impl Reference {
    /// From the structure's initial beam state: its `undeformed_*` arrays, or its current
    /// configuration when those are empty.
    pub fn from_beam_state(bs: &v1::BeamState) -> Result<Reference, PropellerError> {
        let n = bs.node_count as usize;
        if n == 0 {
            return Err(PropellerError::Input(
                "initial_inputs.beam_state has no nodes (the propeller needs the structure's initial outputs)"
                    .into(),
            ));
        }
        let (pos, ori) =
            if bs.undeformed_position.is_empty() && bs.undeformed_orientation.is_empty() {
                (&bs.position, &bs.orientation)
            } else {
                (&bs.undeformed_position, &bs.undeformed_orientation)
            };
        check_len("beam_state.undeformed_position", pos, 3, n, false)?;
        check_len("beam_state.undeformed_orientation", ori, 4, n, false)?;
        let mut x0 = Vec::with_capacity(n);
        let mut c0 = Vec::with_capacity(n);
        for i in 0..n {
            x0.push(vec_at(pos, i));
            c0.push(rotation_of_quaternion(
                &ori[4 * i..4 * i + 4],
                &format!("beam_state.undeformed_orientation of node {i}"),
            )?);
        }
        Ok(Reference { x0, c0 })
    }

    pub fn node_count(&self) -> usize {
        self.x0.len()
    }
}

/// Where a hub is attached: node, offset node→hub and thrust axis, both in the undeformed body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mount {
    pub node: usize,
    pub offset: V3,
    /// Unit thrust direction.
    pub axis: V3,
}

impl Mount {
    /// Checks the node exists and normalises the axis; `name` names the propeller in errors.
    pub fn new(
        name: &str,
        node: u32,
        offset: [f64; 3],
        axis: [f64; 3],
        reference: &Reference,
    ) -> Result<Mount, PropellerError> {
        let node = node as usize;
        if node >= reference.node_count() {
            return Err(PropellerError::Config(format!(
                "propeller `{name}`: hub attached to node {node}, but the beam has {} nodes (0..{})",
                reference.node_count(),
                reference.node_count().saturating_sub(1)
            )));
        }
        let offset = V3::from(offset);
        let axis = V3::from(axis);
        if !offset.iter().chain(axis.iter()).all(|v| v.is_finite()) {
            return Err(PropellerError::Config(format!(
                "propeller `{name}`: offset and axis must be finite"
            )));
        }
        let norm = axis.norm();
        if norm < 1e-12 {
            return Err(PropellerError::Config(format!(
                "propeller `{name}`: axis is the zero vector"
            )));
        }
        Ok(Mount {
            node,
            offset,
            axis: axis / norm,
        })
    }

    /// The hub's pose and motion for the current node motion.
    pub fn motion(&self, nodes: &[NodeMotion], reference: &Reference) -> HubMotion {
        let nm = &nodes[self.node];
        // Rotation of the node since the undeformed state: R = C·C0ᵀ.
        let r = nm.c * reference.c0[self.node].transpose();
        let arm = r * self.offset;
        let w = nm.w;
        HubMotion {
            node_position: nm.x,
            position: nm.x + arm,
            arm,
            rotation: r,
            axis: r * self.axis,
            velocity: nm.v + w.cross(&arm),
            acceleration: nm.a + nm.wdot.cross(&arm) + w.cross(&w.cross(&arm)),
            omega: w,
            omega_dot: nm.wdot,
        }
    }
}

/// Pose and motion of a hub at one instant, body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HubMotion {
    pub node_position: V3,
    /// Hub centre p.
    pub position: V3,
    /// p − x_node.
    pub arm: V3,
    /// Rotation since the undeformed state, C·C0ᵀ.
    pub rotation: M3,
    /// Current unit thrust direction.
    pub axis: V3,
    pub velocity: V3,
    pub acceleration: V3,
    /// Angular velocity and acceleration of the attachment node.
    pub omega: V3,
    pub omega_dot: V3,
}
