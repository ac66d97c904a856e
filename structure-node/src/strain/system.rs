//! The assembled strain-based system (beam, K_FF, damping, solver settings) and its
//! nonlinear static solution K_FF·ε = R_F(ε) by Newton's method with load stepping
//! (ref: shared/reference/strain-beam.md "Equations of motion").

use nalgebra::{DMatrix, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use super::dense::{norm, Lu};
use super::inertia::MassPoints;
use super::kinematics::{point_motion, Kinematics, Pose};
use super::loads::{LoadFrame, LoadKind, Loads};
use super::model::StrainBeam;
use super::StrainError;
use crate::config::{BeamModel, Settling, StructureConfig};

fn default_load_steps() -> usize {
    10
}
fn default_max_iterations() -> usize {
    50
}
fn default_tolerance() -> f64 {
    1e-10
}
/// Newmark γ = ½ + α with α = 0.02 and β = ¼·(1 + α)²: the average-acceleration rule with a
/// little numerical dissipation. The undissipated rule (α = 0) lets step-excited stiff local
/// modes (ω·dt ≫ 1, e.g. the torsion of X-HALE's loaded tip element, ω·dt ≈ 44 at dt = 0.01 s)
/// ring at the Nyquist frequency with no decay; through the geometric nonlinearity their
/// accelerations (|ε̈| ~ 1e7) feed energy back and wreck the Newton iterations. α = 0.02 damps
/// them by 3.8 % per step while the damping ratio it adds to a mode is about α·ω·dt/2
/// (4e-3 at 6.6 Hz, dt = 0.01 s); it leaves the rule's period error (−Ω²/12) unchanged.
fn default_gamma() -> f64 {
    0.52
}
fn default_beta() -> f64 {
    0.25 * 1.02 * 1.02
}
fn default_dynamic_iterations() -> usize {
    30
}
fn default_dynamic_tolerance() -> f64 {
    1e-9
}

/// Settings of the `strain-based` model (`[nodes.structure.config.strain]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrainSettings {
    /// Load steps of the nonlinear static solution (each may be halved up to 8 times if Newton
    /// fails). Default 10.
    #[serde(default = "default_load_steps")]
    pub load_steps: usize,
    /// Newton iterations allowed per static load step. Default 50.
    #[serde(default = "default_max_iterations")]
    pub max_iterations: usize,
    /// Relative residual tolerance of the static Newton iterations. Default 1e-10.
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Newmark γ (½ with β = ¼: average acceleration, no numerical damping; ½ + α with
    /// β = ¼(1 + α)² damps the high frequencies). Default 0.52.
    #[serde(default = "default_gamma")]
    pub newmark_gamma: f64,
    /// Newmark β. Default 0.2601 (= ¼·1.02²).
    #[serde(default = "default_beta")]
    pub newmark_beta: f64,
    /// Newton iterations allowed per dynamic step. Default 30.
    #[serde(default = "default_dynamic_iterations")]
    pub dynamic_max_iterations: usize,
    /// Relative strain-increment tolerance of the dynamic Newton iterations. Default 1e-9.
    #[serde(default = "default_dynamic_tolerance")]
    pub dynamic_tolerance: f64,
    /// Start the bus run from the static equilibrium under gravity instead of the undeformed,
    /// resting beam. Default false.
    #[serde(default)]
    pub initial_static: bool,
    /// Nodal loads applied by the standalone drivers (`static`, `modal --about static`, and
    /// `dynamic` as a step at t = 0), on top of gravity. Not used on the bus, where loads arrive
    /// as inputs. Default none.
    #[serde(default)]
    pub loads: Vec<DriverLoad>,
}

/// A nodal load of the standalone drivers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverLoad {
    /// Node index.
    pub node: usize,
    /// Force, N. Default zero.
    #[serde(default)]
    pub force: [f64; 3],
    /// Moment about the node, N·m. Default zero.
    #[serde(default)]
    pub moment: [f64; 3],
    /// "body" (default) or "local".
    #[serde(default = "default_frame")]
    pub frame: LoadFrame,
    /// "dead" (default) or "follower".
    #[serde(default = "default_kind")]
    pub kind: LoadKind,
}

fn default_frame() -> LoadFrame {
    LoadFrame::Body
}
fn default_kind() -> LoadKind {
    LoadKind::Dead
}

impl Default for StrainSettings {
    fn default() -> Self {
        StrainSettings {
            load_steps: default_load_steps(),
            max_iterations: default_max_iterations(),
            tolerance: default_tolerance(),
            newmark_gamma: default_gamma(),
            newmark_beta: default_beta(),
            dynamic_max_iterations: default_dynamic_iterations(),
            dynamic_tolerance: default_dynamic_tolerance(),
            initial_static: false,
            loads: Vec::new(),
        }
    }
}

impl StrainSettings {
    /// Parse from the raw `strain` table of a [`StructureConfig`].
    pub fn from_table(table: &toml::Table) -> Result<Self, StrainError> {
        let s: StrainSettings = toml::Value::Table(table.clone())
            .try_into()
            .map_err(|e: toml::de::Error| StrainError::Settings(format!("[strain]: {e}")))?;
        if s.load_steps == 0 || s.max_iterations == 0 || s.dynamic_max_iterations == 0 {
            return Err(StrainError::Settings(
                "[strain]: load_steps, max_iterations and dynamic_max_iterations must be ≥ 1"
                    .into(),
            ));
        }
        if !(s.tolerance > 0.0 && s.dynamic_tolerance > 0.0) {
            return Err(StrainError::Settings(
                "[strain]: tolerances must be positive".into(),
            ));
        }
        if !(s.newmark_gamma >= 0.5
            && s.newmark_beta >= 0.25 * (s.newmark_gamma + 0.5).powi(2) - 1e-12)
        {
            return Err(StrainError::Settings(format!(
                "[strain]: Newmark γ = {}, β = {} is not unconditionally stable (need γ ≥ ½, β ≥ (γ+½)²/4)",
                s.newmark_gamma, s.newmark_beta
            )));
        }
        Ok(s)
    }
}

/// The strain-based beam ready to solve.
#[derive(Debug, Clone)]
pub struct StrainSystem {
    pub beam: StrainBeam,
    /// Undeformed configuration (ε = 0).
    pub reference: Kinematics,
    /// K_FF.
    pub stiffness: DMatrix<f64>,
    /// Stiffness-proportional damping coefficient β, s: C = β·K_FF.
    pub damping_beta: f64,
    /// A heavier β over the first part of a run (see [`Settling`]).
    pub settling: Option<Settling>,
    pub settings: StrainSettings,
}

/// Result of a static solution.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticSolution {
    pub strain: Vec<f64>,
    /// Newton iterations over all load steps.
    pub iterations: usize,
    /// Load steps taken (after any halving).
    pub load_steps: usize,
    /// Final relative residual.
    pub residual: f64,
}

/// Positions, frames and their rates at every node.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeMotion {
    pub poses: Vec<Pose>,
    pub velocity: Vec<Vector3<f64>>,
    pub angular_velocity: Vec<Vector3<f64>>,
    pub acceleration: Vec<Vector3<f64>>,
    pub angular_acceleration: Vec<Vector3<f64>>,
}

impl StrainSystem {
    /// Assemble from a beam.
    pub fn new(beam: StrainBeam, damping_beta: f64, settings: StrainSettings) -> Self {
        let reference = Kinematics::evaluate(&beam, &vec![0.0; beam.dof()]);
        let stiffness = beam.stiffness_matrix();
        StrainSystem {
            beam,
            reference,
            stiffness,
            damping_beta,
            settling: None,
            settings,
        }
    }

    /// β of the step that ends at `t_end` (the settling phase's, then the model's).
    pub fn damping_at(&self, t_end: f64) -> f64 {
        Settling::beta(self.settling.as_ref(), self.damping_beta, t_end)
    }

    /// Build from a case's structure table.
    pub fn from_config(cfg: &StructureConfig) -> Result<(Self, BeamModel), StrainError> {
        cfg.validate_settings()
            .map_err(|e| StrainError::Model(e.to_string()))?;
        let model =
            BeamModel::from_config(&cfg.beam).map_err(|e| StrainError::Model(e.to_string()))?;
        let beam = StrainBeam::from_beam_model(&model)?;
        let settings = StrainSettings::from_table(&cfg.strain)?;
        let mut system = Self::new(beam, cfg.damping_beta, settings);
        system.settling = cfg.settling;
        Ok((system, model))
    }

    /// Number of generalised coordinates.
    pub fn dof(&self) -> usize {
        self.beam.dof()
    }

    /// R_F(ε)·scale.
    pub fn external_force(&self, kin: &Kinematics, loads: &Loads, scale: f64) -> Vec<f64> {
        let masses = MassPoints::new(&self.beam, kin);
        loads.generalised_force(&self.beam, kin, &self.reference, &masses, scale)
    }

    /// Load stiffness ∂R_F/∂ε by central differences (step 1e-7 per strain).
    pub fn load_stiffness(&self, eps: &[f64], loads: &Loads, scale: f64) -> DMatrix<f64> {
        let n = eps.len();
        let mut d = DMatrix::zeros(n, n);
        if loads.is_empty() || scale == 0.0 {
            return d;
        }
        let h = 1e-7;
        let mut e = eps.to_vec();
        for j in 0..n {
            e[j] = eps[j] + h;
            let rp = self.external_force(&Kinematics::evaluate(&self.beam, &e), loads, scale);
            e[j] = eps[j] - h;
            let rm = self.external_force(&Kinematics::evaluate(&self.beam, &e), loads, scale);
            e[j] = eps[j];
            for i in 0..n {
                d[(i, j)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        d
    }

    /// Static residual r = K_FF·ε − scale·R_F(ε) and its scale ‖K_FF·ε‖ + ‖scale·R_F‖.
    fn static_residual(&self, eps: &[f64], loads: &Loads, scale: f64) -> (Vec<f64>, f64) {
        let kin = Kinematics::evaluate(&self.beam, eps);
        let r_ext = self.external_force(&kin, loads, scale);
        let k_eps = self.beam.stiffness_times(eps);
        let r: Vec<f64> = k_eps.iter().zip(&r_ext).map(|(a, b)| a - b).collect();
        (r, norm(&k_eps) + norm(&r_ext))
    }

    /// Nonlinear static equilibrium K_FF·ε = R_F(ε) by Newton iterations with the full
    /// tangent K_FF − ∂R_F/∂ε, applying the loads in `load_steps` equal increments (halved on
    /// failure, up to 8 times).
    pub fn solve_static(
        &self,
        loads: &Loads,
        initial: Option<&[f64]>,
    ) -> Result<StaticSolution, StrainError> {
        loads.validate(&self.beam)?;
        let n = self.dof();
        let mut eps = initial.map_or_else(|| vec![0.0; n], |v| v.to_vec());
        let s = &self.settings;
        let mut lambda = 0.0;
        // From an initial guess near the answer (a trim iteration) the full load is tried at
        // once; from the undeformed beam the load is ramped. Either halves on failure.
        let mut dl = if initial.is_some() {
            1.0
        } else {
            1.0 / s.load_steps as f64
        };
        let mut halvings = 0;
        let mut total_iter = 0;
        let mut steps = 0;
        let mut last_res = 0.0;
        while lambda < 1.0 {
            let mut target = (lambda + dl).min(1.0);
            if 1.0 - target < 1e-9 {
                target = 1.0;
            }
            let mut trial = eps.clone();
            let mut converged = false;
            let mut res = f64::INFINITY;
            for _ in 0..s.max_iterations {
                total_iter += 1;
                let (r, scale) = self.static_residual(&trial, loads, target);
                res = if scale > 0.0 { norm(&r) / scale } else { 0.0 };
                if !res.is_finite() {
                    break;
                }
                if res <= s.tolerance {
                    converged = true;
                    break;
                }
                let tangent = &self.stiffness - self.load_stiffness(&trial, loads, target);
                let lu = Lu::new(&tangent, "static tangent")?;
                let dx = lu.solve(&r, "static tangent")?;
                for (t, d) in trial.iter_mut().zip(&dx) {
                    *t -= d;
                }
            }
            if converged {
                eps = trial;
                lambda = target;
                steps += 1;
                last_res = res;
            } else {
                halvings += 1;
                if halvings > 8 {
                    return Err(StrainError::StaticNotConverged {
                        load_factor: target,
                        iterations: s.max_iterations,
                        residual: res,
                    });
                }
                dl *= 0.5;
            }
        }
        Ok(StaticSolution {
            strain: eps,
            iterations: total_iter,
            load_steps: steps,
            residual: last_res,
        })
    }

    /// Node poses, velocities and accelerations for strains, strain rates and strain accelerations.
    pub fn node_motion(&self, eps: &[f64], rate: &[f64], acc: &[f64]) -> NodeMotion {
        let kin = Kinematics::evaluate(&self.beam, eps);
        let (tw, _) = kin.twists(&self.beam, rate);
        let (mut at, _) = kin.twists(&self.beam, acc);
        let (bias, _) = super::dynamics::bias_accelerations(&self.beam, eps, rate);
        for (a, b) in at.iter_mut().zip(&bias) {
            *a += b;
        }
        let n = kin.nodes.len();
        let mut velocity = Vec::with_capacity(n);
        let mut angular_velocity = Vec::with_capacity(n);
        let mut acceleration = Vec::with_capacity(n);
        let mut angular_acceleration = Vec::with_capacity(n);
        for (i, pose) in kin.nodes.iter().enumerate() {
            let (v, w) = point_motion(&tw[i], &pose.position);
            let a6: &Vector6<f64> = &at[i];
            let alpha = Vector3::new(a6[0], a6[1], a6[2]);
            let a = Vector3::new(a6[3], a6[4], a6[5]) + alpha.cross(&pose.position) + w.cross(&v);
            velocity.push(v);
            angular_velocity.push(w);
            acceleration.push(a);
            angular_acceleration.push(alpha);
        }
        NodeMotion {
            poses: kin.nodes,
            velocity,
            angular_velocity,
            acceleration,
            angular_acceleration,
        }
    }
}
