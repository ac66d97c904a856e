//! The beam as the strain-based model sees it: constant-strain elements in a tree from the
//! clamped root, their section stiffness and inertia, and the lumped masses, all resolved from
//! the shared [`BeamModel`] (`crate::config`).

use nalgebra::{DMatrix, Matrix3, Matrix4, Vector3};

use super::StrainError;
use crate::config::BeamModel;

/// Distributed inertia per unit length in the element's section frame B
/// (ref: shared/reference/xhale.md §4): M = [[m·I, −m·ξ̃], [m·ξ̃, J]], J about the reference line.
#[derive(Debug, Clone, PartialEq)]
pub struct SectionMass {
    /// Mass per length, kg/m.
    pub m: f64,
    /// CG offset ξ from the reference line, section frame, m.
    pub cg: Vector3<f64>,
    /// Rotational block J about the reference line, section frame, kg·m²/m.
    pub inertia: Matrix3<f64>,
}

/// One constant-strain element.
#[derive(Debug, Clone, PartialEq)]
pub struct StrainElement {
    /// Element whose end node is this element's start node (`None`: starts at the clamped root).
    pub parent: Option<usize>,
    /// Start node (the end node is `index + 1`).
    pub start_node: usize,
    /// Undeformed length Δs, m.
    pub length: f64,
    /// Rotation from the parent's end frame to this element's start frame (the kink: sweep,
    /// dihedral, twist), constant: W_start = W_parent,end · kink. For a root element it is its
    /// undeformed frame itself.
    pub kink: Matrix3<f64>,
    /// Section stiffness [EA, GJ, EI_oop, EI_ip] with couplings, section frame.
    pub stiffness: Matrix4<f64>,
    /// Distributed inertia.
    pub mass: SectionMass,
}

/// A rigid mass attached to a node, in the node's local frame.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeMass {
    /// Node index (≥ 1; masses at the clamped root do not move and are dropped).
    pub node: usize,
    /// Mass, kg.
    pub mass: f64,
    /// CG offset from the node, node frame, m.
    pub offset: Vector3<f64>,
    /// Inertia about the node (J_cg + m·r̃ᵀr̃), node frame, kg·m².
    pub inertia: Matrix3<f64>,
}

/// The strain-based beam: elements in tree order (a parent before its children).
#[derive(Debug, Clone, PartialEq)]
pub struct StrainBeam {
    /// Position of the clamped root node, body frame.
    pub root_position: Vector3<f64>,
    /// Frame of the root node (first member's), body components.
    pub root_frame: Matrix3<f64>,
    pub elements: Vec<StrainElement>,
    /// Rigid masses at nodes.
    pub node_masses: Vec<NodeMass>,
    /// Children of each element.
    pub children: Vec<Vec<usize>>,
    /// Ancestors of each element, from the root towards it (not including itself).
    pub ancestors: Vec<Vec<usize>>,
}

/// r̃ with r̃·v = r × v.
pub fn skew(r: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0)
}

impl StrainBeam {
    /// Resolve from the shared beam definition. Element e of `model` ends at node e+1.
    pub fn from_beam_model(model: &BeamModel) -> Result<Self, StrainError> {
        let mut elements = Vec::with_capacity(model.elements.len());
        for (e, el) in model.elements.iter().enumerate() {
            let [start, end] = el.nodes;
            if end != e + 1 {
                return Err(StrainError::Model(format!(
                    "element {e} ends at node {end}, expected node {} (nodes must be numbered \
                     in element order)",
                    e + 1
                )));
            }
            let parent = if start == 0 { None } else { Some(start - 1) };
            if let Some(p) = parent {
                if p >= e {
                    return Err(StrainError::Model(format!(
                        "element {e} starts at node {start}, which is not created by an earlier element"
                    )));
                }
            }
            let kink = match parent {
                None => el.frame,
                Some(p) => model.elements[p].frame.transpose() * el.frame,
            };
            let section = model.sections.get(el.section).ok_or_else(|| {
                StrainError::Model(format!("element {e}: section index {} missing", el.section))
            })?;
            let mass = model.masses.get(el.mass).ok_or_else(|| {
                StrainError::Model(format!("element {e}: mass set index {} missing", el.mass))
            })?;
            let stiffness = section.stiffness_matrix();
            if stiffness.iter().any(|v| !v.is_finite()) || stiffness.cholesky().is_none() {
                return Err(StrainError::Model(format!(
                    "element {e} (member '{}'): section '{}' stiffness is not positive definite",
                    model.members[el.member].name, section.name
                )));
            }
            elements.push(StrainElement {
                parent,
                start_node: start,
                length: el.length,
                kink,
                stiffness,
                mass: SectionMass {
                    m: mass.m,
                    cg: Vector3::new(mass.cg[0], mass.cg[1], mass.cg[2]),
                    inertia: mass.inertia_matrix(),
                },
            });
        }
        let mut node_masses = Vec::new();
        for lm in &model.lumped_masses {
            if lm.node == 0 {
                continue;
            }
            let c0 = model.node_frames.get(lm.node).ok_or_else(|| {
                StrainError::Model(format!(
                    "lumped mass at node {} but the beam has {} nodes",
                    lm.node,
                    model.node_count()
                ))
            })?;
            let r_body = Vector3::new(lm.offset[0], lm.offset[1], lm.offset[2]);
            let j_body = lm.inertia_matrix() + skew(&r_body).transpose() * skew(&r_body) * lm.mass;
            node_masses.push(NodeMass {
                node: lm.node,
                mass: lm.mass,
                offset: c0.transpose() * r_body,
                inertia: c0.transpose() * j_body * c0,
            });
        }
        Self::new(model.nodes[0], model.node_frames[0], elements, node_masses)
    }

    /// Build from elements given directly (tree order), checking the topology.
    pub fn new(
        root_position: Vector3<f64>,
        root_frame: Matrix3<f64>,
        elements: Vec<StrainElement>,
        node_masses: Vec<NodeMass>,
    ) -> Result<Self, StrainError> {
        let n = elements.len();
        if n == 0 {
            return Err(StrainError::Model("the beam has no elements".into()));
        }
        let mut children = vec![Vec::new(); n];
        let mut ancestors: Vec<Vec<usize>> = Vec::with_capacity(n);
        for (e, el) in elements.iter().enumerate() {
            if !(el.length.is_finite() && el.length > 0.0) {
                return Err(StrainError::Model(format!(
                    "element {e}: length {} must be positive",
                    el.length
                )));
            }
            match el.parent {
                None => ancestors.push(Vec::new()),
                Some(p) if p < e => {
                    children[p].push(e);
                    let mut a = ancestors[p].clone();
                    a.push(p);
                    ancestors.push(a);
                }
                Some(p) => {
                    return Err(StrainError::Model(format!(
                        "element {e}: parent element {p} does not come before it"
                    )))
                }
            }
        }
        for nm in &node_masses {
            if nm.node == 0 || nm.node > n {
                return Err(StrainError::Model(format!(
                    "lumped mass at node {}: the beam has nodes 0..={n}",
                    nm.node
                )));
            }
        }
        Ok(Self {
            root_position,
            root_frame,
            elements,
            node_masses,
            children,
            ancestors,
        })
    }

    /// Number of elements.
    pub fn element_count(&self) -> usize {
        self.elements.len()
    }

    /// Number of nodes (root + one per element).
    pub fn node_count(&self) -> usize {
        self.elements.len() + 1
    }

    /// Number of generalised coordinates (4 strains per element).
    pub fn dof(&self) -> usize {
        4 * self.elements.len()
    }

    /// Generalised stiffness K_FF = block-diag(Δs_e·K_sect,e)
    /// (ref: shared/reference/strain-beam.md "Equations of motion").
    pub fn stiffness_matrix(&self) -> DMatrix<f64> {
        let n = self.dof();
        let mut k = DMatrix::zeros(n, n);
        for (e, el) in self.elements.iter().enumerate() {
            let ke = el.stiffness * el.length;
            k.view_mut((4 * e, 4 * e), (4, 4)).copy_from(&ke);
        }
        k
    }

    /// K_FF·ε, element by element.
    pub fn stiffness_times(&self, eps: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; eps.len()];
        for (e, el) in self.elements.iter().enumerate() {
            for i in 0..4 {
                let mut s = 0.0;
                for j in 0..4 {
                    s += el.stiffness[(i, j)] * eps[4 * e + j];
                }
                out[4 * e + i] = s * el.length;
            }
        }
        out
    }

    /// Strain energy U = ½·εᵀ·K_FF·ε.
    pub fn strain_energy(&self, eps: &[f64]) -> f64 {
        let ke = self.stiffness_times(eps);
        0.5 * ke.iter().zip(eps).map(|(a, b)| a * b).sum::<f64>()
    }

    /// A straight uniform cantilever along the body axis `frame`·x̂ from the origin, for tests
    /// and benchmarks.
    pub fn uniform_cantilever(
        length: f64,
        elements: usize,
        frame: Matrix3<f64>,
        stiffness: Matrix4<f64>,
        mass: SectionMass,
    ) -> Result<Self, StrainError> {
        let le = length / elements as f64;
        let els = (0..elements)
            .map(|e| StrainElement {
                parent: if e == 0 { None } else { Some(e - 1) },
                start_node: e,
                length: le,
                kink: if e == 0 { frame } else { Matrix3::identity() },
                stiffness,
                mass: mass.clone(),
            })
            .collect();
        Self::new(Vector3::zeros(), frame, els, Vec::new())
    }
}
