//! `model = "ll-vvp"`: lifting-line blades, a viscous vortex-particle wake and the rotor's
//! inertial and gyroscopic loads (paper §2.3–2.5, §2.7).
//!
//! One structural step from t_k to t_k + dt is `substeps` propeller sub-steps of h = dt/substeps
//! (paper §2.7: half the structural step by default). Each sub-step at τ:
//! 1. blade positions at the azimuth ψ(τ) = Ω·(τ − t0); the hub moves with its velocity;
//! 2. the air velocity at the blades: free stream + particles + the aero lattice and wake
//!    (as particles) + the bound vortices of the blades;
//! 3. section loads and Γ = ½·c·V·c_l (eq. 2);
//! 4. shedding (eq. 12) as the lines of the newest wake sheet between the blade and its
//!    previous position carried by the air: shed vorticity (Γ_old − Γ_new) along the old line,
//!    trailing vorticity (Γ_{j−1} − Γ_j) from each lifting-line node to its old position along
//!    the helix the node swept (`HelicalArc`), each line cut into pieces of length
//!    ≤ σ/overlap so that σ/h ≥ overlap (eq. 9), α = Γ·Δl;
//! 5. convection (eq. 11) and stretching (eq. 10, classical (α·∇)u) by explicit Euler, viscous
//!    diffusion by core spreading σ² ← σ² + 2νh;
//!    optionally (`relaxation` > 0) a relaxation of α towards the particles' own vorticity;
//! 6. particles beyond the cut-off are removed; blown-up particles stop the run.
//!
//! Viscous scheme: core spreading, because at the propeller's Reynolds numbers
//! (ν = 1.46e-5 m²/s) and wake residence times (≈ 0.1 s) σ grows by 0.02 %, so diffusion is
//! immaterial and core spreading costs O(N) where particle strength exchange needs another
//! neighbour sum per sub-step; its known inconsistency at large times (no remeshing) does not
//! arise over such short residence times.
//!
//! The hub loads returned for the step are the aerodynamic loads averaged over its sub-steps
//! plus the inertial loads at t_k.

use crate::blade::geometry::BladeGeometry;
use crate::blade::polar::Polar;
use crate::blade::section::{section_loads, SectionLoads};
use crate::config::{defaults, Spin};
use crate::error::{config_err, PropellerError};
use crate::files::CaseFiles;
use crate::hub_loads::HubResult;
use crate::inertia::{inertial_loads, RotorMasses};
use crate::kinematics::{HubMotion, Mount, NodeMotion, Reference, V3};
use crate::rotor::{BladePose, Rotor};
use crate::vpm::direct::{induced_direct_about, induced_direct_soa};
use crate::vpm::kernel::SoaSources;
use crate::vpm::particles::Particles;
use crate::vpm::segments::Segments;
use crate::vpm::tree::Tree;
use crate::vpm::Induced;
use schemas::v1;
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
    /// Relaxation factor f of every particle's strength towards the vorticity of the particles'
    /// own field at it, per sub-step (Pedrizzetti's, as FLOWVPM and DUST's divergence filter
    /// apply it): α ← (1 − f)·α + f·|α|·ω/|ω|, ω = ∇ × u of the propellers' particles only (the
    /// lattice's and the blades' vorticity is another body's: relaxing towards it would turn a
    /// particle passing the wing spanwise). 0 (the default) turns it off; FLOWUnsteady's default
    /// is 0.3. With f > 0 the particles' field and the rest are summed apart (two trees).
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

/// What changes during a run, per rotor.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct RotorState {
    /// Bound circulation of each blade's segments at the last sub-step.
    pub gamma: Vec<Vec<f64>>,
    /// The lifting-line nodes' previous positions, carried by the air; empty before the first sub-step.
    pub old_line: Vec<Vec<[f64; 3]>>,
    /// Section loads of the last sub-step, blade-major (for drivers).
    #[serde(skip)]
    pub sections: Vec<SectionLoads>,
}

/// The whole run state (bit-exact through JSON).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct LlVvpState {
    pub particles: Particles,
    pub rotors: Vec<RotorState>,
    pub warned_re: Vec<bool>,
    pub warned_alpha: Vec<bool>,
    pub warned_overlap: bool,
    /// How long the rotors ran before t0 during a trim, s: the azimuth is Ω·(τ − t0 + this).
    #[serde(default)]
    pub clock_offset: f64,
}

/// The ll-vvp model.
#[derive(Debug, Clone)]
pub struct LlVvp {
    pub cfg: LlVvpConfig,
    pub rotors: Vec<Rotor>,
    reference: Reference,
    rho: f64,
    pub freestream: V3,
    t0: f64,
    pub state: LlVvpState,
}

/// Diagnostics of one step.
#[derive(Debug, Clone, Default)]
pub struct StepDiagnostics {
    pub particles: usize,
    pub shed: usize,
    pub removed: usize,
    pub min_overlap: f64,
    /// Largest particle strength |α| over the step's sub-steps, m³/s: how close the wake is to
    /// `max_strength` (a blow-up shows as its growth over the steps before).
    pub max_alpha: f64,
}

/// The path of a trailing vortex line over one sub-step: from a lifting-line node `from` (now)
/// back to where the air has carried the node of the sub-step before (`to`), as the helix the
/// node swept, not its chord. Cylindrical coordinates about the hub axis (axial x, radius r,
/// azimuth) are interpolated linearly, so the arc keeps the radius and the azimuth the blade turned
/// through; the chord would enclose only sin Δψ/Δψ of the swept sector, and the wake would carry
/// that fraction of the blade's thrust as impulse (6.5 % less at Δψ = 36°, the X-HALE sub-step).
struct HelicalArc {
    hub: V3,
    axis: V3,
    x: [f64; 2],
    r: [f64; 2],
    /// Unit radial direction at `from` and the one a quarter turn ahead about `axis`.
    e: [V3; 2],
    /// Azimuth from `from` to `to` about `axis`, rad, in (−π, π].
    phi: f64,
}

impl HelicalArc {
    fn new(hub: V3, axis: V3, from: V3, to: V3) -> HelicalArc {
        let split = |p: V3| {
            let v = p - hub;
            let x = v.dot(&axis);
            (x, v - x * axis)
        };
        let (x0, v0) = split(from);
        let (x1, v1) = split(to);
        let r0 = v0.norm();
        let e0 = if r0 > 0.0 { v0 / r0 } else { V3::zeros() };
        let e1 = axis.cross(&e0);
        let phi = if r0 > 0.0 && v1.norm() > 0.0 {
            v1.dot(&e1).atan2(v1.dot(&e0))
        } else {
            0.0
        };
        HelicalArc {
            hub,
            axis,
            x: [x0, x1],
            r: [r0, v1.norm()],
            e: [e0, e1],
            phi,
        }
    }

    /// The point at fraction s ∈ [0, 1] of the way from `from` to `to`.
    fn at(&self, s: f64) -> V3 {
        let x = self.x[0] + s * (self.x[1] - self.x[0]);
        let r = self.r[0] + s * (self.r[1] - self.r[0]);
        let (sn, cs) = (s * self.phi).sin_cos();
        self.hub + x * self.axis + r * (cs * self.e[0] + sn * self.e[1])
    }

    /// Length of the arc (as the 16-piece polygon: within 1e-4 for |φ| ≤ π/2).
    fn length(&self) -> f64 {
        (0..16)
            .map(|q| (self.at((q + 1) as f64 / 16.0) - self.at(q as f64 / 16.0)).norm())
            .sum()
    }
}

/// Pedrizzetti's relaxation of a strength `alpha` towards the vorticity ω = ∇ × u of the
/// velocity gradient `grad` (grad[i][l] = ∂u_i/∂x_l) by the factor `f`: the direction turns
/// towards ω, the magnitude |α| is kept as the weight of the new direction. Where ω vanishes
/// (a lone particle) α is left alone.
fn relaxed(alpha: [f64; 3], grad: &[[f64; 3]; 3], f: f64) -> [f64; 3] {
    let w = [
        grad[2][1] - grad[1][2],
        grad[0][2] - grad[2][0],
        grad[1][0] - grad[0][1],
    ];
    let nw = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    if !(nw > 0.0) {
        return alpha;
    }
    let na = (alpha[0] * alpha[0] + alpha[1] * alpha[1] + alpha[2] * alpha[2]).sqrt();
    let k = f * na / nw;
    [
        (1.0 - f) * alpha[0] + k * w[0],
        (1.0 - f) * alpha[1] + k * w[1],
        (1.0 - f) * alpha[2] + k * w[2],
    ]
}

fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

impl LlVvp {
    pub fn new(
        cfg: &LlVvpConfig,
        files: &CaseFiles,
        reference: Reference,
        rho: f64,
        freestream: V3,
        t0: f64,
    ) -> Result<LlVvp, PropellerError> {
        if cfg.propellers.is_empty() {
            return Err(config_err("`propellers` is empty"));
        }
        let pos = |v: f64, what: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(config_err(format!("{what} = {v} must be positive")))
            }
        };
        pos(cfg.core_radius, "core_radius")?;
        pos(cfg.kinematic_viscosity, "kinematic_viscosity")?;
        pos(cfg.theta, "theta")?;
        pos(cfg.max_strength, "max_strength")?;
        pos(cfg.segment_core, "segment_core")?;
        if let Some(c) = cfg.lattice_core {
            pos(c, "lattice_core")?;
        }
        if !(0.0..=1.0).contains(&cfg.relaxation) {
            return Err(config_err(format!(
                "relaxation = {} must be in [0, 1]",
                cfg.relaxation
            )));
        }
        if cfg.substeps == 0 {
            return Err(config_err("substeps must be at least 1"));
        }
        if !(cfg.overlap.is_finite() && cfg.overlap >= MIN_OVERLAP) {
            return Err(config_err(format!(
                "overlap = {} must be ≥ {MIN_OVERLAP} (σ/h > 1 is paper eq. 9; below 1 only as a coarse setting, warned)",
                cfg.overlap
            )));
        }
        let mut rotors = Vec::new();
        for p in &cfg.propellers {
            let what = |s: String| config_err(format!("propeller `{}`: {s}", p.name));
            if !(p.rpm.is_finite() && p.rpm > 0.0) {
                return Err(what(format!(
                    "rpm = {} must be positive (use `spin` for the sense)",
                    p.rpm
                )));
            }
            if !(p.diameter.is_finite() && p.diameter > 0.0) {
                return Err(what(format!("diameter = {} must be positive", p.diameter)));
            }
            if p.blades == 0 || p.segments == 0 {
                return Err(what("blades and segments must be ≥ 1".into()));
            }
            if !(0.0..0.9).contains(&p.hub_fraction) {
                return Err(what(format!(
                    "hub_fraction = {} must be in [0, 0.9)",
                    p.hub_fraction
                )));
            }
            if !(p.mass >= 0.0 && p.polar_inertia >= 0.0) {
                return Err(what("mass and polar_inertia must be ≥ 0".into()));
            }
            let mount = Mount::new(&p.name, p.node, p.offset, p.axis, &reference)?;
            let (y0, z0) = Rotor::hub_axes(&mount.axis);
            let radius = 0.5 * p.diameter;
            let geom = BladeGeometry::from_csv(files, &p.geometry_file, radius)?;
            let stations = geom.stations(
                p.segments as usize,
                p.hub_fraction,
                p.cosine_spacing,
                p.pitch_deg.to_radians(),
            );
            let mut edges: Vec<f64> = stations.iter().map(|s| s.r_a).collect();
            edges.push(stations[stations.len() - 1].r_b);
            let polar = Polar::from_csv(files, &p.polar_file, p.polar_re)?;
            let masses = (p.polar_inertia > 0.0).then(|| {
                let r: Vec<f64> = stations.iter().map(|s| s.r).collect();
                let w: Vec<f64> = stations.iter().map(|s| s.chord * (s.r_b - s.r_a)).collect();
                RotorMasses::from_polar_inertia(&r, &w, p.blades as usize, p.polar_inertia)
            });
            rotors.push(Rotor {
                name: p.name.clone(),
                mount,
                y0,
                z0,
                blades: p.blades as usize,
                stations,
                edges,
                polar,
                omega: p.rpm * std::f64::consts::PI / 30.0,
                spin: p.spin.sign(),
                diameter: p.diameter,
                hub_mass: p.mass,
                masses,
            });
        }
        let k = rotors.len();
        let state = LlVvpState {
            particles: Particles::default(),
            rotors: rotors
                .iter()
                .map(|r| RotorState {
                    gamma: vec![vec![0.0; r.stations.len()]; r.blades],
                    old_line: vec![],
                    sections: vec![],
                })
                .collect(),
            warned_re: vec![false; k],
            warned_alpha: vec![false; k],
            warned_overlap: false,
            clock_offset: 0.0,
        };
        Ok(LlVvp {
            cfg: cfg.clone(),
            rotors,
            reference,
            rho,
            freestream,
            t0,
            state,
        })
    }

    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// Distinct attachment nodes in order of first appearance.
    pub fn loaded_nodes(&self) -> Vec<usize> {
        let mut v: Vec<usize> = Vec::new();
        for r in &self.rotors {
            if !v.contains(&r.mount.node) {
                v.push(r.mount.node);
            }
        }
        v
    }

    fn motions(&self, nodes: &[NodeMotion]) -> Result<Vec<HubMotion>, PropellerError> {
        if nodes.len() != self.reference.node_count() {
            return Err(PropellerError::Input(format!(
                "beam_state has {} nodes, the configured beam {}",
                nodes.len(),
                self.reference.node_count()
            )));
        }
        Ok(self
            .rotors
            .iter()
            .map(|r| r.mount.motion(nodes, &self.reference))
            .collect())
    }

    /// Bound vortices of every blade with the current Γ, at the given poses.
    fn bound_segments(&self, poses: &[BladePose]) -> Segments {
        let mut s = Segments {
            core: self.cfg.segment_core,
            ..Default::default()
        };
        for (ri, (rot, pose)) in self.rotors.iter().zip(poses).enumerate() {
            for b in 0..rot.blades {
                for (k, st) in rot.stations.iter().enumerate() {
                    let a = pose.hub + st.r_a * pose.e_r[b];
                    let e = pose.hub + st.r_b * pose.e_r[b];
                    // Bound vortex Γ·s·e_r: from root to tip when s = +1.
                    let g = self.state.rotors[ri].gamma[b][k] * rot.spin;
                    s.push([a.x, a.y, a.z], [e.x, e.y, e.z], g);
                }
            }
        }
        s
    }

    /// Induced velocity (and gradient) of `src` at `targets`: the tree (opening angle θ) from
    /// `tree_threshold` sources on, else the direct sum.
    fn field(&self, targets: &[[f64; 3]], src: &SoaSources) -> Vec<Induced> {
        if src.len() >= self.cfg.tree_threshold {
            Tree::build_soa(src.clone(), self.cfg.theta).induced(targets)
        } else {
            induced_direct_soa(targets, src)
        }
    }

    /// Hub loads at time `t` for the node motion `nodes` without advancing the wake
    /// (the initial outputs).
    pub fn loads_now(
        &self,
        t: f64,
        nodes: &[NodeMotion],
        lattice: &Particles,
    ) -> Result<Vec<HubResult>, PropellerError> {
        let mut m = self.clone();
        let hms = m.motions(nodes)?;
        let mut w = Vec::new();
        let mut scratch = StepDiagnostics::default();
        let aero = if m.cfg.aerodynamics {
            m.substep(t, t, 0.0, &hms, lattice, false, &mut w, &mut scratch, 0)?
        } else {
            vec![(V3::zeros(), V3::zeros()); m.rotors.len()]
        };
        Ok(m.assemble(t, &hms, &aero))
    }

    /// Time origin of the azimuth: t0, less the time the rotors ran during a trim.
    fn origin(&self) -> f64 {
        self.t0 - self.state.clock_offset
    }

    /// Trim iteration `k` (steady hub loads for the static trim): the rotors run one more
    /// structural step `dt` before t0 with the hubs held where `nodes` puts them, so that over
    /// the trim iterations the wake develops as it would in a run that started earlier; the
    /// loads are that step's. The last trim iteration ends at t0 with the azimuth step 0 goes
    /// on from.
    pub fn trim_step(
        &mut self,
        k: u64,
        dt: f64,
        nodes: &[NodeMotion],
        lattice: &Particles,
        warnings: &mut Vec<String>,
    ) -> Result<(Vec<HubResult>, StepDiagnostics), PropellerError> {
        self.state.clock_offset = (k + 1) as f64 * dt;
        self.step(self.t0 - dt, dt, k, nodes, lattice, warnings)
    }

    /// One structural step from `t` by `dt` with node motion `nodes` and the lattice particles.
    pub fn step(
        &mut self,
        t: f64,
        dt: f64,
        step: u64,
        nodes: &[NodeMotion],
        lattice: &Particles,
        warnings: &mut Vec<String>,
    ) -> Result<(Vec<HubResult>, StepDiagnostics), PropellerError> {
        let hms = self.motions(nodes)?;
        let mut diag = StepDiagnostics {
            min_overlap: f64::INFINITY,
            ..Default::default()
        };
        let nsub = self.cfg.substeps as usize;
        let h = dt / nsub as f64;
        let mut aero = vec![(V3::zeros(), V3::zeros()); self.rotors.len()];
        if self.cfg.aerodynamics && dt > 0.0 {
            for i in 0..nsub {
                let tau = t + i as f64 * h;
                let a = self.substep(t, tau, h, &hms, lattice, true, warnings, &mut diag, step)?;
                for (acc, x) in aero.iter_mut().zip(a) {
                    acc.0 += x.0 / nsub as f64;
                    acc.1 += x.1 / nsub as f64;
                }
            }
        } else if self.cfg.aerodynamics {
            let mut m = self.clone();
            aero = m.substep(t, t, 0.0, &hms, lattice, false, warnings, &mut diag, step)?;
        }
        diag.particles = self.state.particles.len();
        if diag.shed > 0 && diag.min_overlap < 1.0 && !self.state.warned_overlap {
            self.state.warned_overlap = true;
            warnings.push(format!("step {step}: shed particles have σ/h = {:.2} < 1 (eq. 9); the spacing along the lines is σ/overlap, across them the segment length: raise the core or add segments (warned once)", diag.min_overlap));
        }
        Ok((self.assemble(t, &hms, &aero), diag))
    }

    /// Particles along the blades' bound vortices (α = s·Γ·Δl, pieces ≤ σ/overlap) for circulations `gamma`.
    fn bound_particles(
        &self,
        poses: &[BladePose],
        gamma: &[Vec<Vec<f64>>],
        sign: f64,
    ) -> Particles {
        let sigma = self.cfg.core_radius;
        let hmax = sigma / self.cfg.overlap;
        let mut out = Particles::default();
        for (ri, (rot, pose)) in self.rotors.iter().zip(poses).enumerate() {
            for b in 0..rot.blades {
                for (k, st) in rot.stations.iter().enumerate() {
                    let g = sign * rot.spin * gamma[ri][b][k];
                    let len = st.r_b - st.r_a;
                    let n = ((len / hmax).ceil() as usize).clamp(1, 200);
                    for q in 0..n {
                        let r = st.r_a + (q as f64 + 0.5) / n as f64 * len;
                        let x = pose.hub + r * pose.e_r[b];
                        let a = g * len / n as f64 * pose.e_r[b];
                        out.push([x.x, x.y, x.z], [a.x, a.y, a.z], sigma, ri as u32);
                    }
                }
            }
        }
        out
    }

    /// The newest wake sheet between each blade's lifting line and its old line (eq. 12): shed
    /// vorticity (Γ_old − Γ) along the old line, trailing (Γ_{j−1} − Γ_j) from node to old node.
    fn sheet(
        &self,
        poses: &[BladePose],
        lines: &[Vec<Vec<[f64; 3]>>],
        old: &[Vec<Vec<[f64; 3]>>],
        gamma_old: &[Vec<Vec<f64>>],
        gamma: &[Vec<Vec<f64>>],
        min_overlap: &mut f64,
    ) -> Particles {
        let sigma = self.cfg.core_radius;
        let hmax = sigma / self.cfg.overlap;
        let mut new = Particles::default();
        // Across the sheet the trailing lines are a segment apart: σ/Δr counts too.
        for rot in &self.rotors {
            for st in &rot.stations {
                *min_overlap = min_overlap.min(sigma / (st.r_b - st.r_a));
            }
        }
        let put = |a: [f64; 3],
                   b: [f64; 3],
                   g: f64,
                   owner: u32,
                   new: &mut Particles,
                   min_overlap: &mut f64| {
            let d = sub(&b, &a);
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if len == 0.0 || g == 0.0 {
                return;
            }
            let n = ((len / hmax).ceil() as usize).clamp(1, 200);
            let hh = len / n as f64;
            *min_overlap = min_overlap.min(sigma / hh);
            for q in 0..n {
                let s = (q as f64 + 0.5) / n as f64;
                new.push(
                    [a[0] + s * d[0], a[1] + s * d[1], a[2] + s * d[2]],
                    [
                        g * d[0] / n as f64,
                        g * d[1] / n as f64,
                        g * d[2] / n as f64,
                    ],
                    sigma,
                    owner,
                );
            }
        };
        for (ri, (rot, pose)) in self.rotors.iter().zip(poses).enumerate() {
            let owner = ri as u32;
            let ns = rot.stations.len();
            let put_arc =
                |a: [f64; 3], b: [f64; 3], g: f64, new: &mut Particles, min_overlap: &mut f64| {
                    if g == 0.0 {
                        return;
                    }
                    let arc = HelicalArc::new(pose.hub, pose.x_h, V3::from(a), V3::from(b));
                    let length = arc.length();
                    if length == 0.0 {
                        return;
                    }
                    let n = ((length / hmax).ceil() as usize).clamp(1, 200);
                    for q in 0..n {
                        let (p0, p1) = (
                            arc.at(q as f64 / n as f64),
                            arc.at((q + 1) as f64 / n as f64),
                        );
                        let d = p1 - p0;
                        *min_overlap = min_overlap.min(sigma / d.norm());
                        let x = arc.at((q as f64 + 0.5) / n as f64);
                        new.push([x.x, x.y, x.z], [g * d.x, g * d.y, g * d.z], sigma, owner);
                    }
                };
            for b in 0..rot.blades {
                let g = &gamma[ri][b];
                for k in 0..ns {
                    put(
                        old[ri][b][k],
                        old[ri][b][k + 1],
                        rot.spin * (gamma_old[ri][b][k] - g[k]),
                        owner,
                        &mut new,
                        min_overlap,
                    );
                }
                for j in 0..=ns {
                    let gl = if j > 0 { g[j - 1] } else { 0.0 };
                    let gr = if j < ns { g[j] } else { 0.0 };
                    put_arc(
                        lines[ri][b][j],
                        old[ri][b][j],
                        rot.spin * (gl - gr),
                        &mut new,
                        min_overlap,
                    );
                }
            }
        }
        new
    }

    /// Section loads of every blade for the air velocities `air` at the targets (control points
    /// then nodes, per blade): forces about each hub, circulations, sections.
    #[allow(clippy::type_complexity)]
    fn blade_loads(
        &self,
        poses: &[BladePose],
        hms: &[HubMotion],
        air: &[V3],
    ) -> (Vec<(V3, V3)>, Vec<Vec<Vec<f64>>>, Vec<Vec<SectionLoads>>) {
        let mut out = Vec::new();
        let mut gammas = Vec::new();
        let mut secs = Vec::new();
        let mut k_t = 0;
        for (ri, (rot, pose)) in self.rotors.iter().zip(poses).enumerate() {
            let hm = &hms[ri];
            let (mut f, mut m) = (V3::zeros(), V3::zeros());
            let mut sections = Vec::new();
            let mut gam = Vec::new();
            for b in 0..rot.blades {
                let mut gb = Vec::new();
                for st in &rot.stations {
                    let p = pose.hub + st.r * pose.e_r[b];
                    let v_rel = air[k_t] - rot.point_velocity(hm, pose, &p, st.r, b);
                    k_t += 1;
                    let sl = section_loads(
                        &v_rel,
                        &pose.x_h,
                        &pose.e_r[b],
                        rot.spin,
                        st,
                        &rot.polar,
                        self.rho,
                        self.cfg.kinematic_viscosity,
                    );
                    let dr = st.r_b - st.r_a;
                    f += sl.force * dr;
                    m += (st.r * pose.e_r[b]).cross(&sl.force) * dr + sl.moment * dr;
                    gb.push(sl.gamma);
                    sections.push(sl);
                }
                k_t += rot.edges.len();
                gam.push(gb);
            }
            out.push((f, m));
            gammas.push(gam);
            secs.push(sections);
        }
        (out, gammas, secs)
    }

    /// Aerodynamic force and moment about the hub centre, per rotor, at τ; sheds and convects
    /// over h when `advance`.
    #[allow(clippy::too_many_arguments)]
    fn substep(
        &mut self,
        t_k: f64,
        tau: f64,
        h: f64,
        hms: &[HubMotion],
        lattice: &Particles,
        advance: bool,
        warnings: &mut Vec<String>,
        diag: &mut StepDiagnostics,
        step: u64,
    ) -> Result<Vec<(V3, V3)>, PropellerError> {
        // 1. Poses; the hub moves on with its velocity from the step's start t_k.
        let poses: Vec<BladePose> = self
            .rotors
            .iter()
            .zip(hms)
            .map(|(r, hm)| {
                r.pose(
                    hm,
                    r.azimuth(tau, self.origin()),
                    &(hm.velocity * (tau - t_k)),
                )
            })
            .collect();
        let gamma_prev: Vec<Vec<Vec<f64>>> =
            self.state.rotors.iter().map(|r| r.gamma.clone()).collect();
        // Sources at the blades: particles + lattice + the bound vortices with the previous Γ.
        let bound_prev = self.bound_particles(&poses, &gamma_prev, 1.0);
        let blade_src = SoaSources::concat(&[
            self.state.particles.sources(),
            lattice.sources(),
            bound_prev.sources(),
        ]);
        // 2. Air velocity at the control points and the lifting-line nodes.
        let mut targets: Vec<[f64; 3]> = Vec::new();
        let mut lines: Vec<Vec<Vec<[f64; 3]>>> = Vec::new();
        for (rot, pose) in self.rotors.iter().zip(&poses) {
            let mut rl = Vec::new();
            for b in 0..rot.blades {
                for st in &rot.stations {
                    let p = pose.hub + st.r * pose.e_r[b];
                    targets.push([p.x, p.y, p.z]);
                }
                let mut line = Vec::new();
                for &r in &rot.edges {
                    let p = pose.hub + r * pose.e_r[b];
                    targets.push([p.x, p.y, p.z]);
                    line.push([p.x, p.y, p.z]);
                }
                rl.push(line);
            }
            lines.push(rl);
        }
        // The few blade points (≈ 20 per blade) by the direct sum (no tree error at the blades),
        // each rotor's in single precision about its hub.
        let mut groups = Vec::with_capacity(poses.len());
        let mut k = 0;
        for (rot, pose) in self.rotors.iter().zip(&poses) {
            let n = rot.blades * (rot.stations.len() + rot.edges.len());
            groups.push((&targets[k..k + n], [pose.hub.x, pose.hub.y, pose.hub.z]));
            k += n;
        }
        let base: Vec<V3> = induced_direct_about(&groups, &blade_src)
            .iter()
            .flatten()
            .map(|i| self.freestream + V3::from(i.u))
            .collect();
        let node_air = |air: &[V3], ri: usize, b: usize, j: usize| {
            let mut k = 0;
            for (q, rot) in self.rotors.iter().enumerate() {
                let per = rot.stations.len() + rot.edges.len();
                if q == ri {
                    return air[k + b * per + rot.stations.len() + j];
                }
                k += rot.blades * per;
            }
            V3::zeros()
        };
        // The old lines: where the air has carried the previous lifting lines (or, at the first
        // sub-step, where the air at the lines was one sub-step ago) with the previous Γ (0 at first).
        let mut old = Vec::new();
        let mut gamma_old = Vec::new();
        for (ri, (rot, pose)) in self.rotors.iter().zip(&poses).enumerate() {
            let st = &self.state.rotors[ri];
            if st.old_line.is_empty() {
                old.push(
                    (0..rot.blades)
                        .map(|b| {
                            rot.edges
                                .iter()
                                .enumerate()
                                .map(|(j, &r)| {
                                    let p = V3::from(lines[ri][b][j]);
                                    let v = rot.point_velocity(&hms[ri], pose, &p, r, b);
                                    let q = p + (node_air(&base, ri, b, j) - v) * h;
                                    [q.x, q.y, q.z]
                                })
                                .collect()
                        })
                        .collect::<Vec<Vec<[f64; 3]>>>(),
                );
                gamma_old.push(vec![vec![0.0; rot.stations.len()]; rot.blades]);
            } else {
                old.push(st.old_line.clone());
                gamma_old.push(gamma_prev[ri].clone());
            }
        }
        // 3. Lifting line with the newest sheet, iterated on Γ (the sheet depends on Γ).
        let mut gamma = gamma_prev.clone();
        let mut air = base.clone();
        let mut min_overlap = diag.min_overlap;
        let iterations = if advance { 4 } else { 1 };
        let mut result = None;
        for _ in 0..iterations {
            if advance {
                let sheet = self.sheet(&poses, &lines, &old, &gamma_old, &gamma, &mut min_overlap);
                let extra = crate::vpm::direct::velocity_direct(&targets, sheet.sources());
                air = base
                    .iter()
                    .zip(&extra)
                    .map(|(a, e)| a + V3::from(*e))
                    .collect();
            }
            let (loads, g, secs) = self.blade_loads(&poses, hms, &air);
            gamma = g;
            result = Some((loads, secs));
        }
        let (out, secs) = result.unwrap_or_default();
        for (ri, (rot, ss)) in self.rotors.iter().zip(&secs).enumerate() {
            for (sl, st) in ss.iter().zip(rot.stations.iter().cycle()) {
                if sl.coef.re_clamped && !self.state.warned_re[ri] {
                    self.state.warned_re[ri] = true;
                    let (lo, hi) = rot.polar.re_range();
                    warnings.push(format!(
                        "propeller `{}`: section at r = {:.4} m runs at Re = {:.3e}, outside the polar's [{lo:.3e}, {hi:.3e}]: clamped (warned once)",
                        rot.name, st.r, sl.re
                    ));
                }
                if sl.coef.alpha_clamped && !self.state.warned_alpha[ri] {
                    self.state.warned_alpha[ri] = true;
                    warnings.push(format!(
                        "propeller `{}`: section at r = {:.4} m at α = {:.1}°, outside the polar: clamped (warned once)",
                        rot.name, st.r, sl.alpha.to_degrees()
                    ));
                }
            }
        }
        for (ri, ss) in secs.into_iter().enumerate() {
            self.state.rotors[ri].sections = ss;
            self.state.rotors[ri].gamma = gamma[ri].clone();
        }
        if !advance {
            return Ok(out);
        }
        // 4. Shedding (eq. 12): the sheet of the final Γ joins the wake.
        let sheet = self.sheet(&poses, &lines, &old, &gamma_old, &gamma, &mut min_overlap);
        diag.min_overlap = min_overlap;
        diag.shed += sheet.len();
        // 5. Convection (eq. 11) and stretching (eq. 10) of every particle, the new ones included.
        let mut all = std::mem::take(&mut self.state.particles);
        for i in 0..sheet.len() {
            all.push(sheet.x[i], sheet.alpha[i], sheet.sigma[i], sheet.owner[i]);
        }
        // One sum per sub-step over the sources as they are after shedding: the particles with
        // the new sheet, the lattice (fixed over the step) and the bound vortices of the final Γ.
        let bound_new = self.bound_particles(&poses, &gamma, 1.0);
        let f_relax = self.cfg.relaxation;
        let (ind, own) = if f_relax > 0.0 {
            let own = self.field(&all.x, &SoaSources::new(all.sources()));
            let rest = SoaSources::concat(&[lattice.sources(), bound_new.sources()]);
            let mut ind = self.field(&all.x, &rest);
            for (a, o) in ind.iter_mut().zip(&own) {
                a.add(o);
            }
            (ind, own)
        } else {
            let src = SoaSources::concat(&[all.sources(), lattice.sources(), bound_new.sources()]);
            (self.field(&all.x, &src), Vec::new())
        };
        let nu2h = 2.0 * self.cfg.kinematic_viscosity * h;
        for i in 0..all.len() {
            let g = ind[i];
            let u = self.freestream + V3::from(g.u);
            let a = all.alpha[i];
            let mut da = [0.0; 3];
            for (r, row) in g.grad.iter().enumerate() {
                da[r] = row[0] * a[0] + row[1] * a[1] + row[2] * a[2];
            }
            for c in 0..3 {
                all.x[i][c] += u[c] * h;
                all.alpha[i][c] += da[c] * h;
            }
            if f_relax > 0.0 {
                all.alpha[i] = relaxed(all.alpha[i], &own[i].grad, f_relax);
            }
            all.sigma[i] = (all.sigma[i] * all.sigma[i] + nu2h).sqrt();
        }
        // The lifting lines move with the air and become the next old lines.
        for (ri, rot) in self.rotors.iter().enumerate() {
            self.state.rotors[ri].old_line = (0..rot.blades)
                .map(|b| {
                    (0..rot.edges.len())
                        .map(|j| {
                            let p = lines[ri][b][j];
                            let u = node_air(&air, ri, b, j);
                            [p[0] + u.x * h, p[1] + u.y * h, p[2] + u.z * h]
                        })
                        .collect()
                })
                .collect();
        }
        // 6. Cut-off and blow-up check.
        let sigma = self.cfg.core_radius;
        let before = all.len();
        let hubs: Vec<V3> = poses.iter().map(|p| p.hub).collect();
        let (cx, cr) = (self.cfg.cutoff_x, self.cfg.cutoff_radius);
        let xs = all.x.clone();
        let owners = all.owner.clone();
        all.retain(|i| {
            let x = xs[i];
            let far_x = cx.is_some_and(|c| x[0] > c);
            let far_r = cr.is_some_and(|r| (V3::from(x) - hubs[owners[i] as usize]).norm() > r);
            !(far_x || far_r)
        });
        diag.removed += before - all.len();
        for i in 0..all.len() {
            let a = all.alpha[i];
            let mag = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            diag.max_alpha = diag.max_alpha.max(mag);
            let ok = mag.is_finite()
                && mag <= self.cfg.max_strength
                && all.sigma[i].is_finite()
                && all.sigma[i] > 0.0
                && all.sigma[i] < 100.0 * sigma
                && all.x[i].iter().all(|v| v.is_finite());
            if !ok {
                return Err(PropellerError::Failed {
                    propeller: self.rotors[all.owner[i] as usize].name.clone(),
                    step,
                    msg: format!(
                        "particle {i} blew up (|α| = {mag:e} m³/s, σ = {:e} m, x = {:?}); lower the time step or raise the core",
                        all.sigma[i], all.x[i]
                    ),
                });
            }
        }
        self.state.particles = all;
        Ok(out)
    }

    /// Hub results from the aerodynamic loads about each hub and the inertial loads.
    fn assemble(&self, t: f64, hms: &[HubMotion], aero: &[(V3, V3)]) -> Vec<HubResult> {
        self.rotors
            .iter()
            .zip(hms)
            .zip(aero)
            .map(|((rot, hm), (f, m_hub))| {
                let psi = rot.azimuth(t, self.origin());
                let pose = rot.pose(hm, psi, &V3::zeros());
                let spin = rot.spin * rot.omega * pose.x_h;
                let masses = if self.cfg.gyroscopic {
                    rot.masses.as_ref()
                } else {
                    None
                };
                let mass = if self.cfg.hub_mass_loads {
                    rot.hub_mass
                } else {
                    0.0
                };
                let (fi, mi) = inertial_loads(hm, mass, masses, &pose.e_r, &spin);
                let v_rel = self.freestream - hm.velocity;
                let n = rot.omega / (2.0 * std::f64::consts::PI);
                HubResult {
                    name: rot.name.clone(),
                    node: rot.mount.node,
                    aero_force: *f,
                    aero_moment: hm.arm.cross(f) + m_hub,
                    inertial_force: fi,
                    inertial_moment: mi,
                    thrust: f.dot(&pose.x_h),
                    torque: -rot.spin * m_hub.dot(&pose.x_h),
                    side_force: f.dot(&pose.y_h),
                    normal_force: f.dot(&pose.z_h),
                    pitch_moment: m_hub.dot(&pose.y_h),
                    yaw_moment: m_hub.dot(&pose.z_h),
                    rpm: rot.omega * 30.0 / std::f64::consts::PI,
                    azimuth: psi,
                    advance_ratio: -v_rel.dot(&pose.x_h) / (n * rot.diameter),
                }
            })
            .collect()
    }

    /// Velocity induced at `points` by the particles and the blades' bound vortices (no free stream).
    pub fn induced_velocity(
        &self,
        t: f64,
        nodes: &[NodeMotion],
        points: &[[f64; 3]],
    ) -> Result<Vec<V3>, PropellerError> {
        let hms = self.motions(nodes)?;
        let poses = self.poses_at(t, &hms);
        let seg = self.bound_segments(&poses);
        let ind = crate::vpm::direct::velocity_direct(points, self.state.particles.sources());
        Ok(points
            .iter()
            .zip(ind)
            .map(|(p, u)| V3::from(u) + V3::from(seg.velocity(p)))
            .collect())
    }

    /// The blades' poses at time `t` for the hub motions `hms`.
    fn poses_at(&self, t: f64, hms: &[HubMotion]) -> Vec<BladePose> {
        self.rotors
            .iter()
            .zip(hms)
            .map(|(r, hm)| r.pose(hm, r.azimuth(t, self.origin()), &V3::zeros()))
            .collect()
    }

    /// The wake the blades have trailed since the last shedding, at time `t` between sub-steps:
    /// the trailing lines from each lifting-line node to its old line with the current Γ, as the
    /// next sub-step would shed them (no shed vorticity: Γ has not changed yet). The particle
    /// field lacks this piece until then; whoever samples the field near the blades between
    /// sub-steps adds it, as the blades themselves do when they solve for Γ. Empty before the
    /// first sub-step.
    pub fn pending_sheet(&self, t: f64, nodes: &[NodeMotion]) -> Result<Particles, PropellerError> {
        let hms = self.motions(nodes)?;
        Ok(self.pending_sheet_at(&self.poses_at(t, &hms)))
    }

    /// [`Self::pending_sheet`] for the blades at `poses`.
    fn pending_sheet_at(&self, poses: &[BladePose]) -> Particles {
        if self.state.rotors.iter().any(|r| r.old_line.is_empty()) {
            return Particles::default();
        }
        let lines: Vec<Vec<Vec<[f64; 3]>>> = self
            .rotors
            .iter()
            .zip(poses)
            .map(|(rot, pose)| {
                (0..rot.blades)
                    .map(|b| {
                        rot.edges
                            .iter()
                            .map(|&r| {
                                let p = pose.hub + r * pose.e_r[b];
                                [p.x, p.y, p.z]
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect();
        let old: Vec<_> = self
            .state
            .rotors
            .iter()
            .map(|r| r.old_line.clone())
            .collect();
        let gamma: Vec<_> = self.state.rotors.iter().map(|r| r.gamma.clone()).collect();
        let mut overlap = f64::INFINITY;
        self.sheet(poses, &lines, &old, &gamma, &gamma, &mut overlap)
    }

    /// The particle field and the blades' bound vortices (wire form).
    ///
    /// With `pending`, the field also holds the piece the blades trailed since the last shedding
    /// ([`Self::pending_sheet`]), so that its vortex lines run on from the blades' bound
    /// segments without a sub-step's gap at the disc: what the coupled exchange sends. Without,
    /// the particles as the state holds them (the isolated driver's recording).
    pub fn particle_field(
        &self,
        t: f64,
        nodes: &[NodeMotion],
        pending: bool,
    ) -> Result<v1::ParticleField, PropellerError> {
        let hms = self.motions(nodes)?;
        let poses = self.poses_at(t, &hms);
        let seg = self.bound_segments(&poses);
        let sheet = if pending {
            self.pending_sheet_at(&poses)
        } else {
            Particles::default()
        };
        let parts = [&self.state.particles, &sheet];
        Ok(v1::ParticleField {
            frame: v1::Frame::Body as i32,
            count: parts.iter().map(|p| p.len()).sum::<usize>() as u32,
            position: parts
                .iter()
                .flat_map(|p| p.x.iter().flatten())
                .copied()
                .collect(),
            strength: parts
                .iter()
                .flat_map(|p| p.alpha.iter().flatten())
                .copied()
                .collect(),
            sigma: parts.iter().flat_map(|p| p.sigma.iter()).copied().collect(),
            blades: Some(v1::VortexSegments {
                start: seg.a.iter().flatten().copied().collect(),
                end: seg.b.iter().flatten().copied().collect(),
                gamma: seg.gamma.clone(),
                core_radius: seg.core,
            }),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A helix of radius r turning φ about the axis while advancing Δx has length √((r·φ)² + Δx²)
    /// and keeps its radius; the arc ends exactly at both nodes. A sign slip in the azimuth would
    /// turn the long way round (length ≈ r·(2π − φ)) or leave the end off `to`.
    #[test]
    fn helical_arc_follows_the_swept_helix() {
        let hub = V3::new(0.3, -1.0, 0.2);
        let axis = V3::new(-1.0, 0.0, 0.0);
        let (y, z) = (V3::new(0.0, 1.0, 0.0), V3::new(0.0, 0.0, 1.0));
        let (r, phi, dx) = (0.14, 0.6283, 0.0136);
        for sign in [1.0_f64, -1.0] {
            let from = hub + r * y;
            let to = hub + dx * axis + r * ((sign * phi).cos() * y + (sign * phi).sin() * z);
            let arc = HelicalArc::new(hub, axis, from, to);
            assert!((arc.at(0.0) - from).norm() < 1e-15 && (arc.at(1.0) - to).norm() < 1e-15);
            let mid = arc.at(0.5) - hub;
            let radial = mid - mid.dot(&axis) * axis;
            assert!(
                (radial.norm() - r).abs() < 1e-15,
                "radius {}",
                radial.norm()
            );
            let exact = ((r * phi).powi(2) + dx * dx).sqrt();
            assert!(
                (arc.length() / exact - 1.0).abs() < 1e-4,
                "length {} against {exact}",
                arc.length()
            );
        }
    }

    /// Pedrizzetti's relaxation on a vortex ring of particles (radius R, N particles, spacing
    /// 2πR/N = σ/2, α tangent): by the ring's mirror symmetry through any particle and the axis,
    /// the other particles' vorticity at a particle is exactly tangent, so the relaxation leaves a
    /// tangent α unchanged (to round-off) and turns a tilted one back: from an angle θ off the
    /// tangent, (1 − f)·â + f·ω̂ makes tan θ' = (1 − f)·sin θ / ((1 − f)·cos θ + f), 14.03° from
    /// θ = 20° at f = 0.3, with |α| kept to first order. A sign slip in the curl would turn it
    /// away (θ' > θ) and a missing weight |α| would scale the strength by |ω|.
    #[test]
    fn relaxation_turns_a_tilted_ring_particle_back_to_the_ring() {
        use crate::vpm::direct::induced_direct;
        let (r, n, gamma) = (0.1_f64, 64usize, 0.5_f64);
        let ds = 2.0 * std::f64::consts::PI * r / n as f64;
        let sigma = 2.0 * ds;
        let tangent = |k: usize| {
            let phi = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            [-phi.sin(), phi.cos(), 0.0]
        };
        let mut x = Vec::new();
        let mut alpha = Vec::new();
        for k in 0..n {
            let phi = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            x.push([r * phi.cos(), r * phi.sin(), 0.0]);
            let t = tangent(k);
            alpha.push([gamma * ds * t[0], gamma * ds * t[1], 0.0]);
        }
        let f = 0.3;
        // Tangent: unchanged.
        let sig = vec![sigma; n];
        let src = crate::vpm::Sources {
            x: &x,
            alpha: &alpha,
            sigma: &sig,
        };
        let ind = induced_direct(&x[..1], src);
        let a = relaxed(alpha[0], &ind[0].grad, f);
        for c in 0..3 {
            assert!(
                (a[c] - alpha[0][c]).abs() < 1e-12 * gamma * ds,
                "{a:?} against {:?}",
                alpha[0]
            );
        }
        // Particle 0 tilted by 20° out of the ring's plane (its own strength does not enter the
        // vorticity at itself: the self term is zero).
        let th = 20f64.to_radians();
        let t = tangent(0);
        let tilted = [
            gamma * ds * th.cos() * t[0],
            gamma * ds * th.cos() * t[1],
            gamma * ds * th.sin(),
        ];
        alpha[0] = tilted;
        let src = crate::vpm::Sources {
            x: &x,
            alpha: &alpha,
            sigma: &sig,
        };
        let ind = induced_direct(&x[..1], src);
        let a = relaxed(tilted, &ind[0].grad, f);
        let along = a[0] * t[0] + a[1] * t[1];
        let angle = a[2].atan2(along).to_degrees();
        let exact = ((1.0 - f) * th.sin())
            .atan2((1.0 - f) * th.cos() + f)
            .to_degrees();
        assert!((exact - 14.03).abs() < 0.01, "{exact}");
        assert!(
            (angle - exact).abs() < 1e-9,
            "θ' = {angle}° against {exact}°"
        );
        let na = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        // |(1 − f)·â + f·t̂| = √((1 − f)² + f² + 2f(1 − f)·cos θ): 0.9964 of |α| at 20°.
        let mag = ((1.0 - f).powi(2) + f * f + 2.0 * f * (1.0 - f) * th.cos()).sqrt();
        assert!(
            (na / (gamma * ds) - mag).abs() < 1e-12,
            "|α'|/|α| = {}",
            na / (gamma * ds)
        );
    }
}
