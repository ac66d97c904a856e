//! External loads on the strain-based beam and their generalised forces
//! R_F = J_pεᵀ·F + J_θεᵀ·M + (gravity) (ref: shared/reference/strain-beam.md "Equations of
//! motion"): nodal and distributed forces and moments, dead or follower, and gravity on every
//! mass point. The bus delivers `NodalLoads` in the body frame.

use nalgebra::{Matrix3, Vector3, Vector6};
use schemas::v1;

use super::inertia::MassPoints;
use super::kinematics::{spatial_wrench, Kinematics, Pose, GAUSS, NG};
use super::model::StrainBeam;
use super::StrainError;

/// How a load behaves when the beam moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoadKind {
    /// Fixed in the frame it is stated in.
    Dead,
    /// Rotates with the node (or section) it acts on.
    Follower,
}

/// Frame a load vector is stated in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoadFrame {
    /// Body frame (for a follower load: the body-frame vector at the undeformed configuration).
    Body,
    /// Local (section) frame of the node or element (undeformed for a dead load).
    Local,
}

/// A force and moment at a node, about the node.
#[derive(Debug, Clone, PartialEq)]
pub struct NodalLoad {
    pub node: usize,
    pub force: Vector3<f64>,
    pub moment: Vector3<f64>,
    pub frame: LoadFrame,
    pub kind: LoadKind,
}

/// A uniform force and moment per unit length on one element, about its reference line.
#[derive(Debug, Clone, PartialEq)]
pub struct DistributedLoad {
    pub element: usize,
    pub force: Vector3<f64>,
    pub moment: Vector3<f64>,
    pub frame: LoadFrame,
    pub kind: LoadKind,
}

/// Every external load of a solution.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Loads {
    pub nodal: Vec<NodalLoad>,
    pub distributed: Vec<DistributedLoad>,
    /// Gravity acceleration in the body frame, m/s².
    pub gravity: Vector3<f64>,
}

/// Body-frame vector of a load stated in `frame` with behaviour `kind`, on a section whose
/// current frame is C and undeformed frame C₀: dead body f; dead local C₀·f; follower local C·f;
/// follower body C·C₀ᵀ·f.
fn body_vector(
    v: &Vector3<f64>,
    frame: LoadFrame,
    kind: LoadKind,
    c: &Matrix3<f64>,
    c0: &Matrix3<f64>,
) -> Vector3<f64> {
    match (kind, frame) {
        (LoadKind::Dead, LoadFrame::Body) => *v,
        (LoadKind::Dead, LoadFrame::Local) => c0 * v,
        (LoadKind::Follower, LoadFrame::Local) => c * v,
        (LoadKind::Follower, LoadFrame::Body) => c * (c0.transpose() * v),
    }
}

impl Loads {
    /// Check indices and finiteness against the beam.
    pub fn validate(&self, beam: &StrainBeam) -> Result<(), StrainError> {
        for (i, l) in self.nodal.iter().enumerate() {
            if l.node >= beam.node_count() {
                return Err(StrainError::Load(format!(
                    "nodal load {i} at node {} but the beam has nodes 0..{}",
                    l.node,
                    beam.node_count()
                )));
            }
            if l.force
                .iter()
                .chain(l.moment.iter())
                .any(|v| !v.is_finite())
            {
                return Err(StrainError::Load(format!(
                    "nodal load {i} at node {} is not finite",
                    l.node
                )));
            }
        }
        for (i, l) in self.distributed.iter().enumerate() {
            if l.element >= beam.element_count() {
                return Err(StrainError::Load(format!(
                    "distributed load {i} on element {} but the beam has {} elements",
                    l.element,
                    beam.element_count()
                )));
            }
            if l.force
                .iter()
                .chain(l.moment.iter())
                .any(|v| !v.is_finite())
            {
                return Err(StrainError::Load(format!(
                    "distributed load {i} on element {} is not finite",
                    l.element
                )));
            }
        }
        if self.gravity.iter().any(|v| !v.is_finite()) {
            return Err(StrainError::Load("gravity is not finite".into()));
        }
        Ok(())
    }

    /// The bus's nodal loads, read and checked by [`crate::wire::read_loads`] (an unspecified
    /// kind is dead).
    pub fn push_wire(&mut self, loads: &[crate::wire::NodalLoad]) {
        for l in loads {
            self.nodal.push(NodalLoad {
                node: l.node,
                force: l.force,
                moment: l.moment,
                frame: if l.frame == v1::Frame::NodeLocal {
                    LoadFrame::Local
                } else {
                    LoadFrame::Body
                },
                kind: if l.kind == v1::LoadKind::Follower {
                    LoadKind::Follower
                } else {
                    LoadKind::Dead
                },
            });
        }
    }

    /// Spatial wrenches of the external loads scaled by `scale` (nodes, quadrature points);
    /// `reference` is the undeformed configuration and `masses` the mass points of `kin`.
    pub fn wrenches(
        &self,
        beam: &StrainBeam,
        kin: &Kinematics,
        reference: &Kinematics,
        masses: &MassPoints,
        scale: f64,
    ) -> (Vec<Vector6<f64>>, Vec<Vector6<f64>>) {
        let mut node_w = vec![Vector6::zeros(); beam.node_count()];
        let mut point_w = vec![Vector6::zeros(); kin.points.len()];
        for l in &self.nodal {
            let pose: &Pose = &kin.nodes[l.node];
            let c0 = &reference.nodes[l.node].frame;
            let f = body_vector(&l.force, l.frame, l.kind, &pose.frame, c0) * scale;
            let m = body_vector(&l.moment, l.frame, l.kind, &pose.frame, c0) * scale;
            node_w[l.node] += spatial_wrench(&pose.position, &f, &m);
        }
        for l in &self.distributed {
            let el = &beam.elements[l.element];
            for (g, (_, wg)) in GAUSS.iter().enumerate() {
                let q = NG * l.element + g;
                let pose = &kin.points[q];
                let c0 = &reference.points[q].frame;
                let w = wg * el.length * scale;
                let f = body_vector(&l.force, l.frame, l.kind, &pose.frame, c0) * w;
                let m = body_vector(&l.moment, l.frame, l.kind, &pose.frame, c0) * w;
                point_w[q] += spatial_wrench(&pose.position, &f, &m);
            }
        }
        if self.gravity != Vector3::zeros() {
            let g = self.gravity * scale;
            for (q, mp) in masses.points.iter().enumerate() {
                point_w[q] += mp.gravity_wrench(&kin.points[q].position, &g);
            }
            for (n, mp) in masses.nodes.iter().enumerate() {
                node_w[n] += mp.gravity_wrench(&kin.nodes[n].position, &g);
            }
        }
        (node_w, point_w)
    }

    /// Generalised external force R_F(ε) for the configuration `kin`.
    pub fn generalised_force(
        &self,
        beam: &StrainBeam,
        kin: &Kinematics,
        reference: &Kinematics,
        masses: &MassPoints,
        scale: f64,
    ) -> Vec<f64> {
        let (nw, pw) = self.wrenches(beam, kin, reference, masses, scale);
        kin.generalised_force(beam, &nw, &pw)
    }

    /// True when no load acts.
    pub fn is_empty(&self) -> bool {
        self.nodal.is_empty() && self.distributed.is_empty() && self.gravity == Vector3::zeros()
    }
}
