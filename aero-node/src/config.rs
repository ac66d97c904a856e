//! The aero node's case table `[nodes.aero.config]`, shared by the `strip` and `uvlm` models.
//!
//! Every default lives in this file. Per-node quantities (`chord`, `elastic_axis`, `twist_deg`)
//! take either one number for the whole surface or a list with one value per node of the surface.

use crate::error::{AeroError, Result};
use serde::{Deserialize, Serialize};

/// The whole `[nodes.aero.config]` table.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AeroConfig {
    /// Lifting surfaces, each attached to a chain of beam nodes.
    pub surfaces: Vec<SurfaceConfig>,
    /// Settings of the vortex-lattice model (ignored by `strip`).
    #[serde(default)]
    pub uvlm: UvlmSettings,
    /// Optional prescribed gust added to the free stream (both models).
    #[serde(default)]
    pub gust: Option<GustConfig>,
}

/// One lifting surface.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SurfaceConfig {
    /// Name, used in warnings and in the vorticity output.
    pub name: String,
    /// Beam nodes the surface is attached to, in order along the span (at least two).
    pub nodes: Vec<usize>,
    /// Chord, m: one value or one per node.
    pub chord: PerNode,
    /// Elastic-axis position as a fraction of the chord from the leading edge (0 = LE, 1 = TE).
    #[serde(default = "default_elastic_axis")]
    pub elastic_axis: PerNode,
    /// Section twist, degrees, nose-up positive, about the local span axis.
    #[serde(default = "default_zero")]
    pub twist_deg: PerNode,
    /// Section polar, CSV `alpha_deg,cl,cd,cm` (shipped by the coordinator).
    #[serde(default)]
    pub polar_file: Option<String>,
    /// How c_l is taken from a polar file: `linear` (c_lα and α0 fitted to the polar) or `table`.
    #[serde(default)]
    pub lift: LiftModel,
    /// Inline lift-curve slope, 1/rad (without a polar file; default 2π).
    #[serde(default)]
    pub cl_alpha: Option<f64>,
    /// Inline zero-lift angle, degrees (default 0).
    #[serde(default)]
    pub alpha0_deg: Option<f64>,
    /// Inline profile drag coefficient (default 0).
    #[serde(default)]
    pub cd0: Option<f64>,
    /// Inline moment coefficient about the quarter chord (default 0).
    #[serde(default)]
    pub cm0: Option<f64>,
    /// Camber line, CSV `x_c,z_c` (fractions of chord), for the UVLM lattice. Flat when absent.
    #[serde(default)]
    pub camber_file: Option<String>,
    /// UVLM: chordwise panel count.
    #[serde(default = "default_chordwise_panels")]
    pub chordwise_panels: usize,
    /// UVLM: spanwise panels per beam element (between two consecutive nodes of `nodes`).
    #[serde(default = "default_spanwise_panels")]
    pub spanwise_panels: usize,
}

/// How the lift coefficient is read from a polar file.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum LiftModel {
    /// c_l = c_lα·(α − α0), c_lα and α0 fitted to the polar's attached-flow range.
    #[default]
    Linear,
    /// c_l interpolated in the table (stall included).
    Table,
}

/// A per-node quantity: one value for the surface or one per node.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum PerNode {
    Uniform(f64),
    Nodes(Vec<f64>),
}

impl PerNode {
    /// Values at the `n` nodes of a surface; `what` names the key in errors.
    pub fn resolve(&self, n: usize, surface: &str, what: &str) -> Result<Vec<f64>> {
        let v = match self {
            PerNode::Uniform(x) => vec![*x; n],
            PerNode::Nodes(v) if v.len() == n => v.clone(),
            PerNode::Nodes(v) => {
                return Err(AeroError::Config(format!(
                    "surface `{surface}`: `{what}` has {} values but the surface has {n} nodes",
                    v.len()
                )))
            }
        };
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(AeroError::Config(format!(
                "surface `{surface}`: `{what}` value {i} is not finite"
            )));
        }
        Ok(v)
    }
}

/// Settings of the vortex-lattice model.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct UvlmSettings {
    /// Wake length in panel rows (one row shed per step).
    #[serde(default = "default_wake_rows")]
    pub wake_rows: usize,
    /// Free-wake roll-up: convect the wake vertices with the local induced velocity too.
    #[serde(default)]
    pub free_wake: bool,
    /// Vortex-core radius of the segments, m (regularises near-singular segments).
    #[serde(default = "default_core_radius")]
    pub core_radius: f64,
    /// Include the ∂Γ/∂t (unsteady) pressure term in the loads.
    #[serde(default = "default_true")]
    pub unsteady_loads: bool,
    /// Use the velocity induced by the propeller particles and blade segments received on the bus.
    #[serde(default = "default_true")]
    pub external_induction: bool,
    /// Length of the straight trailing wake of the `steady` driver's solve, in largest chords.
    #[serde(default = "default_steady_wake_chords")]
    pub steady_wake_chords: f64,
    /// How the run starts: `steady` (converged steady solution with a frozen wake of
    /// `wake_rows` rows at t0) or `impulsive` (no wake; the motion starts one step before t0).
    #[serde(default)]
    pub start: UvlmStart,
    /// Far-field acceptance ratio θ of the wake tree code: a block of wake rings of radius r at
    /// distance d is replaced by its summed dipole when r < θ·d. 0 evaluates every ring exactly.
    #[serde(default = "default_far_field_ratio")]
    pub far_field_ratio: f64,
}

/// Start of an unsteady UVLM run.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum UvlmStart {
    #[default]
    Steady,
    Impulsive,
}

impl Default for UvlmSettings {
    fn default() -> Self {
        UvlmSettings {
            wake_rows: default_wake_rows(),
            free_wake: false,
            core_radius: default_core_radius(),
            unsteady_loads: true,
            external_induction: true,
            steady_wake_chords: default_steady_wake_chords(),
            start: UvlmStart::Steady,
            far_field_ratio: default_far_field_ratio(),
        }
    }
}

/// A prescribed gust: w(x, t) = amplitude·shape(s) along `direction`, s = U·t − (x − x0) the
/// distance the front has travelled past the point (frozen gust convected with the free stream).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GustConfig {
    /// `sharp-edged` (step) or `one-minus-cosine`.
    pub shape: GustShape,
    /// Gust velocity, m/s.
    pub amplitude: f64,
    /// Unit direction of the gust velocity in the body frame (default up, [0, 0, 1]).
    #[serde(default = "default_gust_direction")]
    pub direction: [f64; 3],
    /// Body x of the gust front at t = t0, m.
    #[serde(default)]
    pub x0: f64,
    /// Gust length for `one-minus-cosine`, m.
    #[serde(default = "default_gust_length")]
    pub length: f64,
}

/// Gust profile.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum GustShape {
    SharpEdged,
    OneMinusCosine,
}

fn default_elastic_axis() -> PerNode {
    PerNode::Uniform(0.25)
}
fn default_zero() -> PerNode {
    PerNode::Uniform(0.0)
}
fn default_chordwise_panels() -> usize {
    4
}
fn default_spanwise_panels() -> usize {
    1
}
fn default_wake_rows() -> usize {
    100
}
fn default_core_radius() -> f64 {
    1.0e-4
}
fn default_true() -> bool {
    true
}
fn default_steady_wake_chords() -> f64 {
    1000.0
}
fn default_far_field_ratio() -> f64 {
    0.0
}
fn default_gust_direction() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}
fn default_gust_length() -> f64 {
    1.0
}

/// Default inline lift slope, 2π per radian (thin aerofoil theory).
pub const DEFAULT_CL_ALPHA: f64 = 2.0 * std::f64::consts::PI;

impl AeroConfig {
    /// Parse the TOML text of `[nodes.aero.config]`.
    pub fn from_toml(text: &str) -> Result<Self> {
        let cfg: AeroConfig = toml::from_str(text).map_err(|e| AeroError::Config(e.to_string()))?;
        cfg.validate_basic()?;
        Ok(cfg)
    }

    /// Checks that need no beam: counts, names, value ranges.
    pub fn validate_basic(&self) -> Result<()> {
        if self.surfaces.is_empty() {
            return Err(AeroError::Config("no lifting surface in `surfaces`".into()));
        }
        for s in &self.surfaces {
            if s.nodes.len() < 2 {
                return Err(AeroError::Config(format!(
                    "surface `{}`: needs at least two beam nodes, has {}",
                    s.name,
                    s.nodes.len()
                )));
            }
            if s.chordwise_panels == 0 {
                return Err(AeroError::Config(format!(
                    "surface `{}`: chordwise_panels must be at least 1 (got 0)",
                    s.name
                )));
            }
            if s.spanwise_panels == 0 {
                return Err(AeroError::Config(format!(
                    "surface `{}`: spanwise_panels must be at least 1 (got 0)",
                    s.name
                )));
            }
            if s.polar_file.is_some()
                && (s.cl_alpha.is_some()
                    || s.alpha0_deg.is_some()
                    || s.cd0.is_some()
                    || s.cm0.is_some())
            {
                return Err(AeroError::Config(format!(
                    "surface `{}`: give either `polar_file` or inline cl_alpha/alpha0_deg/cd0/cm0, not both",
                    s.name
                )));
            }
            for (k, v) in [
                ("cl_alpha", s.cl_alpha),
                ("alpha0_deg", s.alpha0_deg),
                ("cd0", s.cd0),
                ("cm0", s.cm0),
            ] {
                if let Some(x) = v {
                    if !x.is_finite() {
                        return Err(AeroError::Config(format!(
                            "surface `{}`: `{k}` is not finite",
                            s.name
                        )));
                    }
                }
            }
        }
        let u = &self.uvlm;
        if !(u.core_radius.is_finite() && u.core_radius >= 0.0) {
            return Err(AeroError::Config(
                "uvlm.core_radius must be a finite number ≥ 0".into(),
            ));
        }
        if !(u.far_field_ratio.is_finite() && (0.0..1.0).contains(&u.far_field_ratio)) {
            return Err(AeroError::Config(
                "uvlm.far_field_ratio must be in [0, 1)".into(),
            ));
        }
        if !(u.steady_wake_chords.is_finite() && u.steady_wake_chords > 0.0) {
            return Err(AeroError::Config(
                "uvlm.steady_wake_chords must be > 0".into(),
            ));
        }
        if u.wake_rows == 0 {
            return Err(AeroError::Config(
                "uvlm.wake_rows must be at least 1".into(),
            ));
        }
        if let Some(g) = &self.gust {
            let n =
                (g.direction[0].powi(2) + g.direction[1].powi(2) + g.direction[2].powi(2)).sqrt();
            if !(n > 0.0 && n.is_finite() && g.amplitude.is_finite() && g.x0.is_finite()) {
                return Err(AeroError::Config(
                    "gust: amplitude, x0 and a non-zero direction must be finite".into(),
                ));
            }
            if g.shape == GustShape::OneMinusCosine && !(g.length > 0.0 && g.length.is_finite()) {
                return Err(AeroError::Config("gust.length must be > 0".into()));
            }
        }
        Ok(())
    }
}

impl GustConfig {
    /// Gust velocity at body point `x` (m) and time since start `t` (s) for free-stream speed `u`.
    pub fn velocity(&self, p: [f64; 3], t: f64, u: f64) -> [f64; 3] {
        let n = (self.direction[0].powi(2) + self.direction[1].powi(2) + self.direction[2].powi(2))
            .sqrt();
        // Distance the front has travelled past the point.
        let s = u * t - (p[0] - self.x0);
        let shape = match self.shape {
            GustShape::SharpEdged => {
                if s >= 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            GustShape::OneMinusCosine => {
                if s >= 0.0 && s <= self.length {
                    0.5 * (1.0 - (2.0 * std::f64::consts::PI * s / self.length).cos())
                } else {
                    0.0
                }
            }
        };
        let a = self.amplitude * shape / n;
        [
            a * self.direction[0],
            a * self.direction[1],
            a * self.direction[2],
        ]
    }
}
