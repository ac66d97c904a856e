//! Beam node kinematics as received on the bus.
//!
//! A node's orientation is the unit quaternion `[w, x, y, z]` of the matrix C whose columns are
//! the node's local axes in body components. A point attached rigidly to node i moves as
//! p(t) = x_i(t) + R_i(t)·(p0 − x_i0) with R_i = C_i(t)·C_i0ᵀ, and its velocity is
//! v_i + ω_i × (p − x_i) (shared convention of all Slipstream nodes).

use crate::error::{AeroError, Result};
use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3};
use schemas::v1;

/// Kinematic state of every beam node at one instant, body frame.
#[derive(Debug, Clone, PartialEq)]
pub struct BeamMotion {
    pub position: Vec<Vector3<f64>>,
    pub orientation: Vec<UnitQuaternion<f64>>,
    pub velocity: Vec<Vector3<f64>>,
    pub angular_velocity: Vec<Vector3<f64>>,
}

/// The undeformed beam: reference positions and orientations.
#[derive(Debug, Clone, PartialEq)]
pub struct BeamGeometry {
    pub position: Vec<Vector3<f64>>,
    pub orientation: Vec<UnitQuaternion<f64>>,
}

/// Where a beam state came from, for error messages ("step 12", "initial inputs").
pub fn context(step: Option<u64>) -> String {
    match step {
        Some(k) => format!("step {k}"),
        None => "initial inputs".to_string(),
    }
}

fn vec3s(what: &str, v: &[f64], n: usize, ctx: &str, optional: bool) -> Result<Vec<Vector3<f64>>> {
    if v.is_empty() && optional {
        return Ok(vec![Vector3::zeros(); n]);
    }
    if v.len() != 3 * n {
        return Err(AeroError::BeamState(format!(
            "{ctx}: beam_state.{what} has {} numbers, expected 3·{n}",
            v.len()
        )));
    }
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let s = &v[3 * i..3 * i + 3];
        if let Some(j) = s.iter().position(|x| !x.is_finite()) {
            return Err(AeroError::BeamState(format!(
                "{ctx}: beam_state.{what} of node {i} is non-finite (component {j} = {})",
                s[j]
            )));
        }
        out.push(Vector3::new(s[0], s[1], s[2]));
    }
    Ok(out)
}

fn quats(what: &str, v: &[f64], n: usize, ctx: &str) -> Result<Vec<UnitQuaternion<f64>>> {
    if v.len() != 4 * n {
        return Err(AeroError::BeamState(format!(
            "{ctx}: beam_state.{what} has {} numbers, expected 4·{n}",
            v.len()
        )));
    }
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let s = &v[4 * i..4 * i + 4];
        if let Some(j) = s.iter().position(|x| !x.is_finite()) {
            return Err(AeroError::BeamState(format!(
                "{ctx}: beam_state.{what} of node {i} is non-finite (component {j} = {})",
                s[j]
            )));
        }
        let q = Quaternion::new(s[0], s[1], s[2], s[3]);
        let norm = q.norm();
        if norm <= 1e-12 {
            return Err(AeroError::BeamState(format!(
                "{ctx}: beam_state.{what} of node {i} is a zero quaternion"
            )));
        }
        out.push(UnitQuaternion::from_quaternion(q));
    }
    Ok(out)
}

impl BeamMotion {
    /// Read a beam state, refusing missing or non-finite values with the step and the node.
    pub fn from_wire(bs: &v1::BeamState, step: Option<u64>) -> Result<Self> {
        let ctx = context(step);
        let n = bs.node_count as usize;
        let n = if n == 0 { bs.position.len() / 3 } else { n };
        if n == 0 {
            return Err(AeroError::BeamState(format!(
                "{ctx}: beam_state has no nodes"
            )));
        }
        Ok(BeamMotion {
            position: vec3s("position", &bs.position, n, &ctx, false)?,
            orientation: quats("orientation", &bs.orientation, n, &ctx)?,
            velocity: vec3s("velocity", &bs.velocity, n, &ctx, true)?,
            angular_velocity: vec3s("angular_velocity", &bs.angular_velocity, n, &ctx, true)?,
        })
    }

    /// Number of beam nodes.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// True when there are no nodes.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// The motion of the undeformed beam at rest.
    pub fn at_rest(g: &BeamGeometry) -> Self {
        let n = g.position.len();
        BeamMotion {
            position: g.position.clone(),
            orientation: g.orientation.clone(),
            velocity: vec![Vector3::zeros(); n],
            angular_velocity: vec![Vector3::zeros(); n],
        }
    }
}

impl BeamGeometry {
    /// The undeformed geometry of a configure request's beam state; falls back to the current
    /// positions and orientations when the undeformed ones are absent.
    pub fn from_wire(bs: &v1::BeamState) -> Result<Self> {
        let ctx = "initial inputs (undeformed geometry)";
        let n = if bs.node_count > 0 {
            bs.node_count as usize
        } else {
            bs.position.len() / 3
        };
        if n == 0 {
            return Err(AeroError::BeamState(format!(
                "{ctx}: beam_state has no nodes"
            )));
        }
        let (p, q) = if bs.undeformed_position.is_empty() {
            (&bs.position, &bs.orientation)
        } else {
            (&bs.undeformed_position, &bs.undeformed_orientation)
        };
        let q_name = if bs.undeformed_position.is_empty() {
            "orientation"
        } else {
            "undeformed_orientation"
        };
        Ok(BeamGeometry {
            position: vec3s("undeformed_position", p, n, ctx, false)?,
            orientation: quats(q_name, q, n, ctx)?,
        })
    }

    /// A straight geometry from positions only (identity orientations), for drivers and tests.
    pub fn from_points(points: &[Vector3<f64>]) -> Self {
        BeamGeometry {
            position: points.to_vec(),
            orientation: vec![UnitQuaternion::identity(); points.len()],
        }
    }

    /// Write as a wire beam state at rest (drivers and tests).
    pub fn to_wire(&self) -> v1::BeamState {
        let m = BeamMotion::at_rest(self);
        let mut bs = m.to_wire();
        bs.undeformed_position = bs.position.clone();
        bs.undeformed_orientation = bs.orientation.clone();
        bs
    }
}

impl BeamMotion {
    /// Write as a wire beam state (body frame).
    pub fn to_wire(&self) -> v1::BeamState {
        let flat3 = |v: &[Vector3<f64>]| v.iter().flat_map(|x| [x.x, x.y, x.z]).collect();
        v1::BeamState {
            node_count: self.len() as u32,
            position: flat3(&self.position),
            orientation: self
                .orientation
                .iter()
                .flat_map(|q| [q.w, q.i, q.j, q.k])
                .collect(),
            velocity: flat3(&self.velocity),
            acceleration: vec![0.0; 3 * self.len()],
            angular_velocity: flat3(&self.angular_velocity),
            angular_acceleration: vec![0.0; 3 * self.len()],
            frame: v1::Frame::Body as i32,
            ..Default::default()
        }
    }
}

/// Rigid motion of a material section between two nodes (or at one node): the reference point
/// x, the rotation R from the undeformed to the current state, the velocity v of x and the
/// angular velocity ω, body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionMotion {
    /// Undeformed position of the reference point.
    pub x0: Vector3<f64>,
    pub x: Vector3<f64>,
    pub rotation: Rotation3<f64>,
    pub v: Vector3<f64>,
    pub omega: Vector3<f64>,
}

impl SectionMotion {
    /// Motion of node i itself.
    pub fn node(g: &BeamGeometry, m: &BeamMotion, i: usize) -> Self {
        let r = m.orientation[i] * g.orientation[i].inverse();
        SectionMotion {
            x0: g.position[i],
            x: m.position[i],
            rotation: r.to_rotation_matrix(),
            v: m.velocity[i],
            omega: m.angular_velocity[i],
        }
    }

    /// Motion of the section at fraction `w` ∈ [0, 1] from node a to node b: positions,
    /// velocities and angular velocities interpolated linearly, the rotation by normalised
    /// quaternion interpolation (nlerp) of the two nodes' rotations R = C·C0ᵀ.
    pub fn between(g: &BeamGeometry, m: &BeamMotion, a: usize, b: usize, w: f64) -> Self {
        let ra = m.orientation[a] * g.orientation[a].inverse();
        let rb = m.orientation[b] * g.orientation[b].inverse();
        let qa = ra.into_inner();
        let mut qb = rb.into_inner();
        if qa.dot(&qb) < 0.0 {
            qb = -qb;
        }
        let q = UnitQuaternion::from_quaternion(qa * (1.0 - w) + qb * w);
        SectionMotion {
            x0: g.position[a] * (1.0 - w) + g.position[b] * w,
            x: m.position[a] * (1.0 - w) + m.position[b] * w,
            rotation: q.to_rotation_matrix(),
            v: m.velocity[a] * (1.0 - w) + m.velocity[b] * w,
            omega: m.angular_velocity[a] * (1.0 - w) + m.angular_velocity[b] * w,
        }
    }

    /// Current position of a point attached to the section, given its undeformed position.
    pub fn point(&self, p0: &Vector3<f64>) -> Vector3<f64> {
        self.x + self.rotation * (p0 - self.x0)
    }

    /// Current direction of a vector attached to the section.
    pub fn direction(&self, d0: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * d0
    }

    /// Velocity of a point at current position p attached to the section, v + ω × (p − x).
    pub fn point_velocity(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.v + self.omega.cross(&(p - self.x))
    }
}
