//! The beam definition of a case, shared by every structural model
//! (`linear-modal`, `strain-based`), and the resolved [`BeamModel`] built from it.
//!
//! # Node numbering
//!
//! Node 0 is the clamped root. Members are listed in order; each starts at the root
//! (`parent` absent) or at the *end node of an earlier member* (`parent = "name"`) and adds its
//! own `elements` new nodes, numbered consecutively from its root end to its tip end. Element
//! `e` of a member joins two consecutive nodes of that member (two-node elements, numbered in
//! the same order as the members). For X-HALE this reproduces the node numbers of
//! `shared/reference/xhale/nodes.csv` when each three-node element there becomes two two-node
//! elements here.
//!
//! # Frames
//!
//! All positions are in the body frame (x aft, y starboard, z up), metres.
//!
//! The *section frame* B of a member (SHARPy's material frame,
//! ref: shared/reference/xhale.md §1) is, in body components:
//! - x_B = unit(end − start), along the member from its first to its last node;
//! - z_B⁰ = unit(h − (h·x_B)·x_B), where h is `frame_z` if given, else body +z, or body +y when
//!   the member is within ~8° of vertical (|x_B·ẑ| > 0.99);
//! - y_B⁰ = z_B⁰ × x_B;
//! - then the structural twist τ = `twist_deg` turns the section about x_B (right-handed):
//!   y_B = cos τ·y_B⁰ + sin τ·z_B⁰, z_B = −sin τ·y_B⁰ + cos τ·z_B⁰.
//!
//! With the defaults a right wing along +y gets y_B forward (−x), z_B up; a left wing along −y
//! gets y_B aft (+x), z_B up; a boom along +x gets B = body axes — as in SHARPy.
//!
//! A frame is stored as the rotation matrix C = [x_B y_B z_B] whose *columns* are the local
//! axes in body components, so v_body = C·v_local. Every element of a member, and every node a
//! member creates, carries that member's frame; node 0 carries the frame of the first member.
//! The node frame is what `BeamState.undeformed_orientation` reports (as a quaternion of C).
//!
//! Section stiffness, distributed mass (CG offset, inertia) are given in B. Lumped masses are
//! given in the body frame (offset and inertia tensor), as in `xhale/pod_masses_A.csv`.

use nalgebra::{Matrix3, Matrix4, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Why a beam definition was refused. Each variant names the member, set or mass at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The TOML text does not parse into the structure config.
    #[error("structure config: {0}")]
    Parse(String),
    /// The beam has no members.
    #[error("the beam has no members")]
    NoMembers,
    /// Two members, sections or mass sets share a name.
    #[error("duplicate {kind} name '{name}'")]
    DuplicateName { kind: &'static str, name: String },
    /// A member names a parent that no member has.
    #[error("member '{member}': unknown parent member '{parent}'")]
    UnknownParent { member: String, parent: String },
    /// A member's parent is listed after it (or is itself): the member is disconnected from the root.
    #[error(
        "member '{member}' is disconnected: its parent '{parent}' is not listed before it \
         (members must start at the root or at the end of an earlier member)"
    )]
    ParentNotBefore { member: String, parent: String },
    /// A member names a section that is not defined.
    #[error("member '{member}': unknown section '{section}'")]
    UnknownSection { member: String, section: String },
    /// A member names a mass set that is not defined.
    #[error("member '{member}': unknown mass set '{mass}'")]
    UnknownMass { member: String, mass: String },
    /// A member has no elements.
    #[error("member '{member}' has zero elements (needs at least 1)")]
    ZeroElements { member: String },
    /// A member's ends coincide (or are not finite).
    #[error("member '{member}' has zero or non-finite length")]
    ZeroLength { member: String },
    /// `start` was given on a member with a parent and does not match the parent's end.
    #[error(
        "member '{member}': start {start:?} differs from its parent's end {parent_end:?} \
         (only root members take a start)"
    )]
    StartMismatch {
        member: String,
        start: [f64; 3],
        parent_end: [f64; 3],
    },
    /// Two root members start at different points (there is one clamped root node).
    #[error(
        "member '{member}': start {start:?} differs from the root node {root:?} \
         (all root members start at node 0)"
    )]
    RootMismatch {
        member: String,
        start: [f64; 3],
        root: [f64; 3],
    },
    /// The `frame_z` hint is parallel to the member or zero.
    #[error("member '{member}': frame_z {hint:?} is zero or parallel to the member axis")]
    BadFrameHint { member: String, hint: [f64; 3] },
    /// A section stiffness is zero, negative or not finite.
    #[error("section '{section}': {field} = {value} (must be positive and finite)")]
    BadStiffness {
        section: String,
        field: &'static str,
        value: f64,
    },
    /// The 4×4 section stiffness (with its couplings) is not positive definite.
    #[error(
        "section '{section}': the 4×4 stiffness [EA, GJ, EI_oop, EI_ip] with couplings is not \
         positive definite (couplings too large)"
    )]
    StiffnessNotPositiveDefinite { section: String },
    /// A distributed-mass value is negative or not finite.
    #[error("mass set '{mass}': {field} = {value} (must be finite and non-negative)")]
    BadMass {
        mass: String,
        field: &'static str,
        value: f64,
    },
    /// A lumped mass sits at a node the beam does not have.
    #[error("lumped mass #{index}{label}: node {node} does not exist (the beam has nodes 0..{node_count})")]
    LumpedMassNode {
        index: usize,
        label: String,
        node: usize,
        node_count: usize,
    },
    /// A lumped-mass value is bad (zero/negative mass, non-finite offset or inertia).
    #[error("lumped mass #{index}{label}: {what}")]
    BadLumpedMass {
        index: usize,
        label: String,
        what: String,
    },
    /// The model has no mass at all.
    #[error("the beam has no mass (all distributed masses and lumped masses are zero)")]
    NoMass,
    /// A setting is out of range.
    #[error("{0}")]
    Invalid(String),
}

/// Default number of retained modes.
fn default_modes() -> usize {
    10
}

/// Settings of a structural model (`[nodes.structure.config]` of a case).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StructureConfig {
    /// The beam: members, sections, mass sets, lumped masses.
    pub beam: BeamConfig,
    /// Stiffness-proportional damping coefficient β, s: C = β·K (modal ζ_i = β·ω_i/2).
    /// The seed paper uses 0.005 s. Default 0 (undamped).
    #[serde(default)]
    pub damping_beta: f64,
    /// Heavier damping over the first part of a run, so that a coupled run settles into its
    /// equilibrium before a perturbation. Default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settling: Option<Settling>,
    /// Number of modes kept by modal solutions (`linear-modal` integration, `modal` driver). Default 10.
    #[serde(default = "default_modes")]
    pub modes: usize,
    /// Settings of the linear finite-element model (`linear-modal`, and the `modal` driver).
    #[serde(default)]
    pub linear: LinearSettings,
    /// Settings of the `strain-based` model, parsed by that model (`crate::strain`); ignored by
    /// `linear-modal`. Kept as a raw table here so this file need not know them.
    #[serde(default)]
    pub strain: toml::Table,
}

impl StructureConfig {
    /// Parse the TOML text of a `[nodes.structure.config]` table.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))
    }

    /// Check the settings that are not part of the beam.
    pub fn validate_settings(&self) -> Result<(), ConfigError> {
        if !(self.damping_beta.is_finite() && self.damping_beta >= 0.0) {
            return Err(ConfigError::Invalid(format!(
                "damping_beta = {} (must be finite and non-negative, s)",
                self.damping_beta
            )));
        }
        if self.modes == 0 {
            return Err(ConfigError::Invalid("modes = 0 (needs at least 1)".into()));
        }
        if let Some(s) = &self.settling {
            if !(s.until.is_finite() && s.until >= 0.0) {
                return Err(ConfigError::Invalid(format!(
                    "settling.until = {} (must be finite and non-negative, s)",
                    s.until
                )));
            }
            if !(s.damping_beta.is_finite() && s.damping_beta >= 0.0) {
                return Err(ConfigError::Invalid(format!(
                    "settling.damping_beta = {} (must be finite and non-negative, s)",
                    s.damping_beta
                )));
            }
        }
        Ok(())
    }
}

/// A settling phase: the steps that end at or before `until` (simulation time, s) are damped
/// with `damping_beta` (s, stiffness-proportional as the model's own) instead of the model's
/// β. It is dynamic relaxation: a coupled run starts from a trim that leaves some load out
/// (the slipstream's on the wing), and its lightly damped wing would otherwise still be
/// oscillating when the perturbation comes. With β the first aeroelastic mode ω₁ decays at
/// ζ₁·ω₁ = β·ω₁²/2 and the overdamped modes at about 1/β; the two rates are equal at
/// β = √2/ω₁.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settling {
    /// End of the phase, s of simulation time.
    pub until: f64,
    /// Stiffness-proportional damping coefficient during the phase, s.
    pub damping_beta: f64,
}

impl Settling {
    /// β of the step ending at `t_end`: the settling phase's up to its end (to a nanosecond,
    /// so that a step ending at `until` by round-off still counts), `nominal` after it.
    pub fn beta(settling: Option<&Settling>, nominal: f64, t_end: f64) -> f64 {
        match settling {
            Some(s) if t_end <= s.until + 1e-9 => s.damping_beta,
            _ => nominal,
        }
    }
}

/// How the linear model builds its element mass matrices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MassMatrix {
    /// Consistent mass (the element's cubic/linear shape functions). Default.
    #[default]
    Consistent,
    /// Lumped mass: half of each element's mass and section inertia at each end node.
    Lumped,
}

/// Settings of the linear finite-element model.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearSettings {
    /// Element mass matrices: "consistent" (default) or "lumped".
    #[serde(default)]
    pub mass_matrix: MassMatrix,
}

/// The beam: a tree of straight members from a clamped root.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeamConfig {
    /// Members in order (see the module doc for node numbering).
    pub members: Vec<MemberConfig>,
    /// Section stiffness sets, referred to by name.
    pub sections: Vec<SectionConfig>,
    /// Distributed-mass sets, referred to by name.
    pub masses: Vec<MassConfig>,
    /// Concentrated masses at nodes.
    #[serde(default)]
    pub lumped_masses: Vec<LumpedMass>,
}

/// One straight member (a chain of equal two-node elements).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MemberConfig {
    /// Unique name.
    pub name: String,
    /// Member whose end node this member starts at; absent = starts at the clamped root node 0.
    #[serde(default)]
    pub parent: Option<String>,
    /// Start point, body frame, m (root members only; default [0, 0, 0]; a member with a parent
    /// starts at its parent's end).
    #[serde(default)]
    pub start: Option<[f64; 3]>,
    /// End point, body frame, m.
    pub end: [f64; 3],
    /// Number of two-node elements (equal lengths).
    pub elements: usize,
    /// Section stiffness set name.
    pub section: String,
    /// Distributed-mass set name.
    pub mass: String,
    /// Structural twist of the section frame about the member axis, degrees, right-handed about
    /// x_B (e.g. +5° on the X-HALE right wing and −5° on the left wing = leading edge up on both).
    #[serde(default)]
    pub twist_deg: f64,
    /// Hint for the section "up" axis z_B before twist, body frame (default body +z, or body +y
    /// for a near-vertical member). Only its part normal to the member counts.
    #[serde(default)]
    pub frame_z: Option<[f64; 3]>,
}

/// A section's stiffness (Su–Cesnik 4×4 order: 1 extension, 2 twist, 3 out-of-plane bending,
/// 4 in-plane bending; ref: shared/reference/xhale.md §1 and §3).
///
/// K = [[EA, k12, k13, k14], [k12, GJ, k23, k24], [k13, k23, EI_oop, k34], [k14, k24, k34, EI_ip]],
/// relating [N, M_x, M_y, M_z] (section frame B) to [ε_x, κ_x, κ_y, κ_z].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SectionConfig {
    /// Unique name.
    pub name: String,
    /// Axial stiffness EA, N.
    pub ea: f64,
    /// Torsional stiffness GJ, N·m².
    pub gj: f64,
    /// Out-of-plane (flatwise) bending stiffness EI_oop = EI about y_B, N·m².
    pub ei_oop: f64,
    /// In-plane (chordwise) bending stiffness EI_ip = EI about z_B, N·m².
    pub ei_ip: f64,
    /// Extension–twist coupling, N·m.
    #[serde(default)]
    pub k12: f64,
    /// Extension–out-of-plane bending coupling, N·m.
    #[serde(default)]
    pub k13: f64,
    /// Extension–in-plane bending coupling, N·m.
    #[serde(default)]
    pub k14: f64,
    /// Twist–out-of-plane bending coupling, N·m².
    #[serde(default)]
    pub k23: f64,
    /// Twist–in-plane bending coupling, N·m².
    #[serde(default)]
    pub k24: f64,
    /// Out-of-plane–in-plane bending coupling, N·m².
    #[serde(default)]
    pub k34: f64,
    /// Transverse shear stiffness GA (both directions), N. Carried as section data (SHARPy
    /// gives it); both current models (`linear-modal` Euler–Bernoulli, `strain-based`) are
    /// shear-rigid and do not use it.
    #[serde(default)]
    pub ga: Option<f64>,
}

impl SectionConfig {
    /// The 4×4 section stiffness matrix K (order: extension, twist, out-of-plane, in-plane).
    pub fn stiffness_matrix(&self) -> Matrix4<f64> {
        Matrix4::new(
            self.ea,
            self.k12,
            self.k13,
            self.k14, //
            self.k12,
            self.gj,
            self.k23,
            self.k24, //
            self.k13,
            self.k23,
            self.ei_oop,
            self.k34, //
            self.k14,
            self.k24,
            self.k34,
            self.ei_ip,
        )
    }

    fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field: &'static str, value: f64| ConfigError::BadStiffness {
            section: self.name.clone(),
            field,
            value,
        };
        for (field, value) in [
            ("ea", self.ea),
            ("gj", self.gj),
            ("ei_oop", self.ei_oop),
            ("ei_ip", self.ei_ip),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(bad(field, value));
            }
        }
        for (field, value) in [
            ("k12", self.k12),
            ("k13", self.k13),
            ("k14", self.k14),
            ("k23", self.k23),
            ("k24", self.k24),
            ("k34", self.k34),
        ] {
            if !value.is_finite() {
                return Err(bad(field, value));
            }
        }
        if let Some(ga) = self.ga {
            if !(ga.is_finite() && ga > 0.0) {
                return Err(bad("ga", ga));
            }
        }
        // Positive definiteness, scaled so that the diagonal is 1 (Sylvester via Cholesky).
        let k = self.stiffness_matrix();
        let d = Matrix4::from_diagonal(&k.diagonal().map(|v| 1.0 / v.sqrt()));
        if (d * k * d).cholesky().is_none() {
            return Err(ConfigError::StiffnessNotPositiveDefinite {
                section: self.name.clone(),
            });
        }
        Ok(())
    }
}

/// Distributed mass of a section, per unit length, in the section frame B
/// (ref: shared/reference/xhale.md §4, SHARPy's convention).
///
/// The 6×6 mass matrix per length is M = [[m·I, −m·ξ̃], [m·ξ̃, J]], ξ = `cg`. J is the whole
/// rotational block about the beam reference line (no parallel-axis term is added for ξ).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassConfig {
    /// Unique name.
    pub name: String,
    /// Mass per length, kg/m (zero allowed when all mass is lumped).
    pub m: f64,
    /// Rotational inertia per length about x_B (torsion), kg·m²/m.
    #[serde(default)]
    pub jxx: f64,
    /// Rotational inertia per length about y_B, kg·m²/m.
    #[serde(default)]
    pub jyy: f64,
    /// Rotational inertia per length about z_B, kg·m²/m.
    #[serde(default)]
    pub jzz: f64,
    /// Product entry J_xy of the inertia matrix (matrix entry, not −∫xy), kg·m²/m.
    #[serde(default)]
    pub jxy: f64,
    /// Product entry J_xz of the inertia matrix, kg·m²/m.
    #[serde(default)]
    pub jxz: f64,
    /// Product entry J_yz of the inertia matrix, kg·m²/m.
    #[serde(default)]
    pub jyz: f64,
    /// Centre-of-gravity offset ξ from the reference line, section frame B, m.
    #[serde(default)]
    pub cg: [f64; 3],
}

impl MassConfig {
    /// The 3×3 rotational block J (section frame B), kg·m²/m.
    pub fn inertia_matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.jxx, self.jxy, self.jxz, //
            self.jxy, self.jyy, self.jyz, //
            self.jxz, self.jyz, self.jzz,
        )
    }

    fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field: &'static str, value: f64| ConfigError::BadMass {
            mass: self.name.clone(),
            field,
            value,
        };
        for (field, value) in [
            ("m", self.m),
            ("jxx", self.jxx),
            ("jyy", self.jyy),
            ("jzz", self.jzz),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(bad(field, value));
            }
        }
        for (field, value) in [
            ("jxy", self.jxy),
            ("jxz", self.jxz),
            ("jyz", self.jyz),
            ("cg[0]", self.cg[0]),
            ("cg[1]", self.cg[1]),
            ("cg[2]", self.cg[2]),
        ] {
            if !value.is_finite() {
                return Err(bad(field, value));
            }
        }
        Ok(())
    }
}

/// A concentrated mass rigidly attached to a node (pods, motors, tip masses), body frame
/// (ref: shared/reference/xhale.md §5, `xhale/pod_masses_A.csv`).
///
/// Its 6×6 block at the node, about the node, is [[m·I, −m·r̃], [m·r̃, J_cg + m·r̃ᵀr̃]].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LumpedMass {
    /// Optional label, used in messages.
    #[serde(default)]
    pub name: Option<String>,
    /// Node index it is attached to.
    pub node: usize,
    /// Mass, kg (> 0).
    pub mass: f64,
    /// Position of its CG relative to the node, body frame (undeformed), m.
    #[serde(default)]
    pub offset: [f64; 3],
    /// Inertia tensor about its own CG, body axes, kg·m², as the matrix entries
    /// [Jxx, Jyy, Jzz, Jxy, Jxz, Jyz] (the order of `pod_masses_A.csv`).
    #[serde(default)]
    pub inertia: [f64; 6],
}

impl LumpedMass {
    /// The 3×3 inertia tensor about the mass's own CG, body axes.
    pub fn inertia_matrix(&self) -> Matrix3<f64> {
        let j = &self.inertia;
        Matrix3::new(j[0], j[3], j[4], j[3], j[1], j[5], j[4], j[5], j[2])
    }

    fn label(&self) -> String {
        match &self.name {
            Some(n) => format!(" '{n}'"),
            None => String::new(),
        }
    }
}

/// A resolved member.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    /// Name from the case.
    pub name: String,
    /// Index of the parent member, `None` for a root member.
    pub parent: Option<usize>,
    /// Node it starts at (0 for a root member, else the parent's end node).
    pub start_node: usize,
    /// Nodes it creates, root end to tip end (`elements` of them; the last is its end node).
    pub nodes: Vec<usize>,
    /// Its elements, root end to tip end.
    pub elements: Vec<usize>,
    /// Section frame C = [x_B y_B z_B] (columns in body components).
    pub frame: Matrix3<f64>,
    /// Length, m.
    pub length: f64,
    /// Section set index.
    pub section: usize,
    /// Mass set index.
    pub mass: usize,
}

/// A resolved two-node element.
#[derive(Debug, Clone, PartialEq)]
pub struct Element {
    /// Start and end node (start nearer the root).
    pub nodes: [usize; 2],
    /// Member it belongs to.
    pub member: usize,
    /// Section set index (into [`BeamModel::sections`]).
    pub section: usize,
    /// Mass set index (into [`BeamModel::masses`]).
    pub mass: usize,
    /// Length, m.
    pub length: f64,
    /// Section frame C = [x_B y_B z_B] (the member's), columns in body components.
    pub frame: Matrix3<f64>,
}

/// The beam resolved from a [`BeamConfig`]: nodes, elements, topology and undeformed frames.
#[derive(Debug, Clone, PartialEq)]
pub struct BeamModel {
    /// Undeformed node positions, body frame, m.
    pub nodes: Vec<Vector3<f64>>,
    /// Undeformed node frames C (columns: local axes in body components; local x along the
    /// member that created the node).
    pub node_frames: Vec<Matrix3<f64>>,
    /// Parent node of each node, `None` for the clamped root node 0.
    pub parent: Vec<Option<usize>>,
    /// Node names: "root", then "<member>:<k>" with k = 1..=elements.
    pub node_names: Vec<String>,
    /// Member that created each node (node 0: the first member).
    pub node_member: Vec<usize>,
    /// Elements in member order.
    pub elements: Vec<Element>,
    /// Members in case order.
    pub members: Vec<Member>,
    /// Section sets (validated), indexed by [`Element::section`].
    pub sections: Vec<SectionConfig>,
    /// Mass sets (validated), indexed by [`Element::mass`].
    pub masses: Vec<MassConfig>,
    /// Lumped masses (validated: nodes exist).
    pub lumped_masses: Vec<LumpedMass>,
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// Section frame of a member (see the module doc).
pub fn section_frame(
    x_axis: &Vector3<f64>,
    frame_z: Option<[f64; 3]>,
    twist_deg: f64,
) -> Option<Matrix3<f64>> {
    let x = x_axis.try_normalize(1e-300)?;
    let hint = match frame_z {
        Some(h) => v3(h),
        None if x.z.abs() > 0.99 => Vector3::y(),
        None => Vector3::z(),
    };
    let z0 = (hint - x * hint.dot(&x)).try_normalize(1e-9 * hint.norm().max(1e-300))?;
    let y0 = z0.cross(&x);
    let t = twist_deg.to_radians();
    let (s, c) = t.sin_cos();
    let y = y0 * c + z0 * s;
    let z = -y0 * s + z0 * c;
    Some(Matrix3::from_columns(&[x, y, z]))
}

impl BeamModel {
    /// Resolve and check a beam definition.
    pub fn from_config(cfg: &BeamConfig) -> Result<Self, ConfigError> {
        if cfg.members.is_empty() {
            return Err(ConfigError::NoMembers);
        }
        let mut section_index = HashMap::new();
        for (i, s) in cfg.sections.iter().enumerate() {
            if section_index.insert(s.name.as_str(), i).is_some() {
                return Err(ConfigError::DuplicateName {
                    kind: "section",
                    name: s.name.clone(),
                });
            }
            s.validate()?;
        }
        let mut mass_index = HashMap::new();
        for (i, m) in cfg.masses.iter().enumerate() {
            if mass_index.insert(m.name.as_str(), i).is_some() {
                return Err(ConfigError::DuplicateName {
                    kind: "mass set",
                    name: m.name.clone(),
                });
            }
            m.validate()?;
        }
        let mut member_index: HashMap<&str, usize> = HashMap::new();
        for (i, m) in cfg.members.iter().enumerate() {
            if member_index.insert(m.name.as_str(), i).is_some() {
                return Err(ConfigError::DuplicateName {
                    kind: "member",
                    name: m.name.clone(),
                });
            }
        }

        let root = cfg
            .members
            .iter()
            .find(|m| m.parent.is_none())
            .and_then(|m| m.start)
            .unwrap_or([0.0; 3]);
        let mut nodes = vec![v3(root)];
        let mut node_frames = vec![Matrix3::identity()];
        let mut parent = vec![None];
        let mut node_names = vec!["root".to_string()];
        let mut node_member = vec![0];
        let mut elements = Vec::new();
        let mut members: Vec<Member> = Vec::new();

        for (mi, mc) in cfg.members.iter().enumerate() {
            let parent_member = match &mc.parent {
                None => None,
                Some(p) => match member_index.get(p.as_str()) {
                    None => {
                        return Err(ConfigError::UnknownParent {
                            member: mc.name.clone(),
                            parent: p.clone(),
                        })
                    }
                    Some(&pi) if pi >= mi => {
                        return Err(ConfigError::ParentNotBefore {
                            member: mc.name.clone(),
                            parent: p.clone(),
                        })
                    }
                    Some(&pi) => Some(pi),
                },
            };
            let section = *section_index.get(mc.section.as_str()).ok_or_else(|| {
                ConfigError::UnknownSection {
                    member: mc.name.clone(),
                    section: mc.section.clone(),
                }
            })?;
            let mass =
                *mass_index
                    .get(mc.mass.as_str())
                    .ok_or_else(|| ConfigError::UnknownMass {
                        member: mc.name.clone(),
                        mass: mc.mass.clone(),
                    })?;
            if mc.elements == 0 {
                return Err(ConfigError::ZeroElements {
                    member: mc.name.clone(),
                });
            }
            let start_node = match parent_member {
                None => 0,
                Some(pi) => members[pi].nodes[members[pi].nodes.len() - 1],
            };
            let start = nodes[start_node];
            if let Some(s) = mc.start {
                let scale = 1e-9 * (1.0 + start.norm());
                if (v3(s) - start).norm() > scale {
                    let err = if parent_member.is_none() {
                        ConfigError::RootMismatch {
                            member: mc.name.clone(),
                            start: s,
                            root: start.into(),
                        }
                    } else {
                        ConfigError::StartMismatch {
                            member: mc.name.clone(),
                            start: s,
                            parent_end: start.into(),
                        }
                    };
                    return Err(err);
                }
            }
            let end = v3(mc.end);
            let axis = end - start;
            let length = axis.norm();
            if !(length.is_finite() && length > 0.0) {
                return Err(ConfigError::ZeroLength {
                    member: mc.name.clone(),
                });
            }
            if !mc.twist_deg.is_finite() {
                return Err(ConfigError::Invalid(format!(
                    "member '{}': twist_deg is not finite",
                    mc.name
                )));
            }
            let frame = section_frame(&axis, mc.frame_z, mc.twist_deg).ok_or_else(|| {
                ConfigError::BadFrameHint {
                    member: mc.name.clone(),
                    hint: mc.frame_z.unwrap_or([0.0; 3]),
                }
            })?;
            if mi == 0 {
                node_frames[0] = frame;
            }
            let n = mc.elements;
            let le = length / n as f64;
            let mut member_nodes = Vec::with_capacity(n);
            let mut member_elems = Vec::with_capacity(n);
            let mut prev = start_node;
            for k in 1..=n {
                let id = nodes.len();
                let pos = if k == n {
                    end
                } else {
                    start + axis * (k as f64 / n as f64)
                };
                nodes.push(pos);
                node_frames.push(frame);
                parent.push(Some(prev));
                node_names.push(format!("{}:{k}", mc.name));
                node_member.push(mi);
                member_elems.push(elements.len());
                elements.push(Element {
                    nodes: [prev, id],
                    member: mi,
                    section,
                    mass,
                    length: le,
                    frame,
                });
                member_nodes.push(id);
                prev = id;
            }
            members.push(Member {
                name: mc.name.clone(),
                parent: parent_member,
                start_node,
                nodes: member_nodes,
                elements: member_elems,
                frame,
                length,
                section,
                mass,
            });
        }

        let node_count = nodes.len();
        for (index, lm) in cfg.lumped_masses.iter().enumerate() {
            if lm.node >= node_count {
                return Err(ConfigError::LumpedMassNode {
                    index,
                    label: lm.label(),
                    node: lm.node,
                    node_count,
                });
            }
            if !(lm.mass.is_finite() && lm.mass > 0.0) {
                return Err(ConfigError::BadLumpedMass {
                    index,
                    label: lm.label(),
                    what: format!("mass = {} (must be positive and finite)", lm.mass),
                });
            }
            if lm
                .offset
                .iter()
                .chain(lm.inertia.iter())
                .any(|v| !v.is_finite())
            {
                return Err(ConfigError::BadLumpedMass {
                    index,
                    label: lm.label(),
                    what: "offset or inertia is not finite".into(),
                });
            }
            if lm.inertia[0] < 0.0 || lm.inertia[1] < 0.0 || lm.inertia[2] < 0.0 {
                return Err(ConfigError::BadLumpedMass {
                    index,
                    label: lm.label(),
                    what: format!("negative principal inertia entry in {:?}", lm.inertia),
                });
            }
        }

        let model = BeamModel {
            nodes,
            node_frames,
            parent,
            node_names,
            node_member,
            elements,
            members,
            sections: cfg.sections.clone(),
            masses: cfg.masses.clone(),
            lumped_masses: cfg.lumped_masses.clone(),
        };
        if model.total_mass() <= 0.0 {
            return Err(ConfigError::NoMass);
        }
        Ok(model)
    }

    /// Number of nodes.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Total mass, kg: Σ m_e·L_e + Σ lumped masses.
    pub fn total_mass(&self) -> f64 {
        let distributed: f64 = self
            .elements
            .iter()
            .map(|e| self.masses[e.mass].m * e.length)
            .sum();
        distributed + self.lumped_masses.iter().map(|l| l.mass).sum::<f64>()
    }

    /// Parent of each node as on the wire (`BeamState.parent`): −1 for the root.
    pub fn parent_i32(&self) -> Vec<i32> {
        self.parent
            .iter()
            .map(|p| p.map_or(-1, |v| v as i32))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wing(extra: &str) -> String {
        format!(
            r#"
[[beam.sections]]
name = "s"
ea = 1e6
gj = 1e4
ei_oop = 2e4
ei_ip = 4e6
[[beam.masses]]
name = "m"
m = 0.75
jxx = 0.1
[[beam.members]]
name = "right"
end = [0.0, 2.0, 0.0]
elements = 2
section = "s"
mass = "m"
twist_deg = 5.0
[[beam.members]]
name = "boom"
parent = "right"
end = [1.0, 2.0, 0.0]
elements = 1
section = "s"
mass = "m"
{extra}
"#
        )
    }

    #[test]
    fn numbering_and_frames_follow_the_convention() {
        // ref: shared/reference/xhale.md §1 (right wing: x_B = +y, y_B forward, z_B up; twist +5°
        // = LE up) and xhale/members.csv row 0 (y_B = (−0.9962, 0, 0.0872)).
        let cfg = StructureConfig::from_toml_str(&wing("")).expect("parses");
        let b = BeamModel::from_config(&cfg.beam).expect("valid");
        assert_eq!(b.node_count(), 4);
        assert_eq!(b.parent, vec![None, Some(0), Some(1), Some(2)]);
        assert_eq!(b.elements[2].nodes, [2, 3]);
        assert!((b.nodes[3] - Vector3::new(1.0, 2.0, 0.0)).norm() < 1e-15);
        let c = b.node_frames[1];
        let t = 5f64.to_radians();
        assert!((c.column(0) - Vector3::y()).norm() < 1e-12);
        assert!((c.column(1) - Vector3::new(-t.cos(), 0.0, t.sin())).norm() < 1e-12);
        assert!((c.column(2) - Vector3::new(t.sin(), 0.0, t.cos())).norm() < 1e-12);
        // The boom along +x gets B = body axes.
        assert!((b.node_frames[3] - Matrix3::identity()).norm() < 1e-12);
        assert!((c.determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_definitions_name_the_culprit() {
        let parse = |s: &str| {
            StructureConfig::from_toml_str(s)
                .and_then(|c| BeamModel::from_config(&c.beam).map(|_| ()))
                .expect_err("must be refused")
                .to_string()
        };
        let base = wing("");
        let e = parse(&base.replace("parent = \"right\"", "parent = \"nowhere\""));
        assert!(e.contains("nowhere") && e.contains("boom"), "{e}");
        let e = parse(&base.replace(
            "section = \"s\"\nmass = \"m\"\n\n",
            "section = \"t\"\nmass = \"m\"\n\n",
        ));
        assert!(e.contains("'t'"), "{e}");
        let e = parse(&base.replace("elements = 1", "elements = 0"));
        assert!(e.contains("boom") && e.contains("zero elements"), "{e}");
        let e = parse(&base.replace("gj = 1e4", "gj = -1e4"));
        assert!(e.contains("gj") && e.contains("'s'"), "{e}");
        let e = parse(&base.replace("ea = 1e6", "ea = 0.0"));
        assert!(e.contains("ea"), "{e}");
        let e = parse(&base.replace("m = 0.75", "m = -0.75"));
        assert!(e.contains("mass set 'm'"), "{e}");
        let e = parse(&wing(
            "[[beam.lumped_masses]]\nname = \"pod\"\nnode = 4\nmass = 1.0\n",
        ));
        assert!(e.contains("node 4") && e.contains("pod"), "{e}");
        let e = parse(&wing("[[beam.members]]\nname = \"x\"\nparent = \"y\"\nend = [0.0, 0.0, 1.0]\nelements = 1\nsection = \"s\"\nmass = \"m\"\n[[beam.members]]\nname = \"y\"\nend = [0.0, 0.0, -1.0]\nelements = 1\nsection = \"s\"\nmass = \"m\"\n"));
        assert!(e.contains("'x'") && e.contains("disconnected"), "{e}");
        let e = parse(&base.replace("ei_ip = 4e6", "ei_ip = 4e6\nk34 = 1e6"));
        assert!(e.contains("positive definite"), "{e}");
        let e = parse(&base.replace("twist_deg = 5.0", "twist_deg = 5.0\nbogus = 1"));
        assert!(e.contains("bogus"), "{e}");
    }

    #[test]
    fn joints_roots_and_names_are_checked() {
        let parse = |s: &str| {
            StructureConfig::from_toml_str(s)
                .and_then(|c| BeamModel::from_config(&c.beam).map(|_| ()))
                .expect_err("must be refused")
                .to_string()
        };
        let base = wing("");
        // A start that is not the parent's end.
        let e = parse(&base.replace(
            "parent = \"right\"",
            "parent = \"right\"\nstart = [0.0, 1.0, 0.0]",
        ));
        assert!(e.contains("boom") && e.contains("parent's end"), "{e}");
        // A start equal to the parent's end is accepted.
        let ok = base.replace(
            "parent = \"right\"",
            "parent = \"right\"\nstart = [0.0, 2.0, 0.0]",
        );
        let cfg = StructureConfig::from_toml_str(&ok).expect("parses");
        assert!(BeamModel::from_config(&cfg.beam).is_ok());
        // Two root members at different points.
        let e = parse(&wing("[[beam.members]]\nname = \"x\"\nstart = [1.0, 0.0, 0.0]\nend = [1.0, -1.0, 0.0]\nelements = 1\nsection = \"s\"\nmass = \"m\"\n"));
        assert!(e.contains("'x'") && e.contains("root"), "{e}");
        let e = parse(&base.replace("name = \"boom\"", "name = \"right\""));
        assert!(e.contains("duplicate member name 'right'"), "{e}");
        let e = parse(&base.replace("end = [1.0, 2.0, 0.0]", "end = [0.0, 2.0, 0.0]"));
        assert!(e.contains("boom") && e.contains("length"), "{e}");
        let e = parse(&base.replace("m = 0.75", "m = 0.0"));
        assert!(e.contains("no mass"), "{e}");
        let e = parse(&base.replace("twist_deg = 5.0", "frame_z = [0.0, 3.0, 0.0]"));
        assert!(e.contains("right") && e.contains("frame_z"), "{e}");
    }
}
