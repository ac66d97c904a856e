//! `[nodes.propeller.config]` of `model = "ll-vvp"`: the settings table.

use crate::config::{defaults, Spin};
use serde::{Deserialize, Serialize};

/// `[nodes.propeller.config]` of `model = "ll-vvp"`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LlVvpConfig {
    /// Propeller sub-steps per structural step.
    #[serde(default = "defaults::substeps")]
    pub substeps: u32,
    /// Particle core σ (standard deviation of the Gaussian), m.
    #[serde(default = "defaults::core_radius")]
    pub core_radius: f64,
    /// Target σ/h of newly shed particles along the lines: ≥ 1 satisfies eq. 9; a coarse
    /// setting may go down to [`MIN_OVERLAP`] (the run warns that σ/h < 1).
    #[serde(default = "overlap")]
    pub overlap: f64,
    /// Kinematic viscosity, m²/s.
    #[serde(default = "defaults::kinematic_viscosity")]
    pub kinematic_viscosity: f64,
    /// Tree opening angle θ.
    #[serde(default = "defaults::theta")]
    pub theta: f64,
    /// Source count from which the tree replaces the direct sum.
    #[serde(default = "defaults::tree_threshold")]
    pub tree_threshold: usize,
    /// Blade lifting lines, wake and aerodynamic hub loads.
    #[serde(default = "defaults::yes")]
    pub aerodynamics: bool,
    /// Moment of the rotating blade masses (eqs. 19–21).
    #[serde(default = "defaults::yes")]
    pub gyroscopic: bool,
    /// Hub force −m_p·a (eq. 17). Turn off when the structure already carries the hub mass.
    #[serde(default = "defaults::yes")]
    pub hub_mass_loads: bool,
    /// Particles whose body x exceeds this are removed, m (paper: two radii behind the tails).
    #[serde(default)]
    pub cutoff_x: Option<f64>,
    /// Particles farther than this from their propeller's hub are removed, m.
    #[serde(default)]
    pub cutoff_radius: Option<f64>,
    /// Largest |α| before the run stops, m³/s.
    #[serde(default = "defaults::max_strength")]
    pub max_strength: f64,
    /// Core radius of the blade bound vortices, m.
    #[serde(default = "defaults::segment_core")]
    pub segment_core: f64,
    /// Core σ of the particles the aero lattice and wake become (`lattice.rs`), m: the
    /// regularisation of their velocity at the propeller's particles and blades. Default: the
    /// particles' `core_radius`. The surface's own vortex core is used where larger.
    #[serde(default)]
    pub lattice_core: Option<f64>,
    /// Relaxation factor f of every particle's strength towards the direction of the local
    /// vorticity, per sub-step: α ← (1 − f)·α + f·(α·ω̂)·ω̂ (the part across ω decays), ω = ∇ × u
    /// of the propellers' own vortex system, their particles and bound vortices (the lattice's
    /// vorticity is another body's: relaxing towards it turned particles passing the wing
    /// spanwise). A variant of Pedrizzetti's relaxation (FLOWVPM, DUST's divergence filter) that
    /// does not lengthen α (`wake.rs`). 0 (the default) turns it off; FLOWUnsteady relaxes by 0.3
    /// per step. With f > 0 the propellers' field and the lattice's are summed apart (two trees).
    #[serde(default)]
    pub relaxation: f64,
    /// The propellers.
    pub propellers: Vec<LlVvpPropeller>,
}

/// Least `overlap` accepted (particles of a line 2σ apart): sparser, a line is a row of
/// separate blobs rather than a filament.
pub const MIN_OVERLAP: f64 = 0.5;

fn overlap() -> f64 {
    1.3
}

/// One propeller of the ll-vvp model.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LlVvpPropeller {
    pub name: String,
    /// Beam node the hub is attached to.
    pub node: u32,
    /// Node → hub offset, m, undeformed body frame.
    #[serde(default = "defaults::offset")]
    pub offset: [f64; 3],
    /// Thrust direction, undeformed body frame.
    #[serde(default = "defaults::axis")]
    pub axis: [f64; 3],
    /// rev/min, > 0.
    pub rpm: f64,
    /// "cw" or "ccw", seen from behind looking along the thrust.
    #[serde(default = "defaults::spin")]
    pub spin: Spin,
    /// Diameter, m.
    pub diameter: f64,
    #[serde(default = "defaults::blades")]
    pub blades: u32,
    /// Lifting-line segments per blade.
    #[serde(default = "defaults::segments")]
    pub segments: u32,
    /// Cosine spacing of the segments (finer at root and tip).
    #[serde(default)]
    pub cosine_spacing: bool,
    /// Root cut-out, fraction of R.
    #[serde(default = "defaults::hub_fraction")]
    pub hub_fraction: f64,
    /// Collective pitch added to the twist, degrees.
    #[serde(default)]
    pub pitch_deg: f64,
    /// CSV: r_over_R, c_over_R, beta_deg.
    pub geometry_file: String,
    /// CSV: alpha_deg, cl, cd [, cm] [, re].
    pub polar_file: String,
    /// Reynolds number of a polar without an `re` column.
    #[serde(default = "defaults::reynolds")]
    pub polar_re: f64,
    /// Propeller mass m_p at the hub, kg.
    #[serde(default)]
    pub mass: f64,
    /// Polar moment of inertia of the rotor J_p, kg·m² (distributed over the segments ∝ chord·Δr).
    #[serde(default)]
    pub polar_inertia: f64,
}
