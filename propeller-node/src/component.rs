//! The bus face of the propeller models: [`Factory`] builds a [`Component`] from a configure
//! request (`model = "thrust-only"` or `"ll-vvp"`).

use crate::error::PropellerError;
use crate::files::CaseFiles;
use crate::hub_loads::{hub_loads, nodal_loads, HubResult};
use crate::kinematics::{node_motions, NodeMotion, Reference, V3};
use crate::lattice::lattice_particles;
use crate::ll_vvp::{LlVvp, LlVvpConfig, LlVvpState};
use crate::thrust_only::{ThrustOnly, ThrustOnlyConfig, ThrustOnlyState};
use crate::vpm::particles::Particles;
use schemas::component::{check_finite, Component, ComponentError, ComponentFactory, StepOutput};
use schemas::v1;

/// Builds the propeller models (role "propeller").
pub struct Factory;

/// Model names.
pub const THRUST_ONLY: &str = "thrust-only";
pub const LL_VVP: &str = "ll-vvp";

impl ComponentFactory for Factory {
    fn role(&self) -> &'static str {
        "propeller"
    }

    fn models(&self) -> Vec<&'static str> {
        vec![THRUST_ONLY, LL_VVP]
    }

    fn configure(&self, req: &v1::ConfigureRequest) -> Result<Box<dyn Component>, ComponentError> {
        let env = Environment::from_request(req)?;
        let files = CaseFiles::from_request(req);
        match req.model.as_str() {
            THRUST_ONLY => {
                let cfg: ThrustOnlyConfig = toml::from_str(&req.config_toml).map_err(|e| {
                    ComponentError::Invalid(format!("propeller config (thrust-only): {e}"))
                })?;
                let model = ThrustOnly::new(&cfg, &files, env.reference, env.rho, env.freestream)?;
                Ok(Box::new(ThrustOnlyComponent {
                    model,
                    t0: req.t0,
                    initial: env.initial,
                }))
            }
            LL_VVP => {
                let cfg: LlVvpConfig = toml::from_str(&req.config_toml).map_err(|e| {
                    ComponentError::Invalid(format!("propeller config (ll-vvp): {e}"))
                })?;
                let model =
                    LlVvp::new(&cfg, &files, env.reference, env.rho, env.freestream, req.t0)?;
                Ok(Box::new(LlVvpComponent {
                    model,
                    t0: req.t0,
                    initial: env.initial,
                    trim_loads: Vec::new(),
                }))
            }
            other => Err(ComponentError::Invalid(format!(
                "propeller-node has no model `{other}` (it runs: {THRUST_ONLY}, {LL_VVP})"
            ))),
        }
    }
}

/// What every model takes from the configure request.
struct Environment {
    reference: Reference,
    /// Motion of the nodes in the structure's initial outputs.
    initial: Vec<NodeMotion>,
    rho: f64,
    freestream: V3,
}

impl Environment {
    fn from_request(req: &v1::ConfigureRequest) -> Result<Environment, ComponentError> {
        check_finite("freestream", &req.freestream)?;
        let freestream = match req.freestream.len() {
            0 => V3::zeros(),
            3 => V3::new(req.freestream[0], req.freestream[1], req.freestream[2]),
            n => {
                return Err(ComponentError::Invalid(format!(
                    "freestream has {n} numbers, expected 3"
                )))
            }
        };
        if !(req.air_density.is_finite() && req.air_density > 0.0) {
            return Err(ComponentError::Invalid(format!(
                "air_density = {} must be positive",
                req.air_density
            )));
        }
        if !req.t0.is_finite() || !req.dt.is_finite() {
            return Err(ComponentError::Invalid("t0 and dt must be finite".into()));
        }
        let bs = req
            .initial_inputs
            .as_ref()
            .and_then(|x| x.beam_state.as_ref())
            .ok_or_else(|| {
                ComponentError::Invalid(
                    "initial_inputs.beam_state is missing: the propeller needs the structure's initial outputs"
                        .into(),
                )
            })?;
        let reference = Reference::from_beam_state(bs)?;
        let initial = node_motions(bs)?;
        Ok(Environment {
            reference,
            initial,
            rho: req.air_density,
            freestream,
        })
    }
}

fn variable(name: &str, shape: Vec<u32>, unit: &str, description: &str) -> v1::Variable {
    v1::Variable {
        name: name.into(),
        shape,
        frame: v1::Frame::Body as i32,
        unit: unit.into(),
        description: description.into(),
    }
}

fn describe(
    model: &str,
    nodes: usize,
    props: usize,
    load_entries: usize,
    particles: u32,
    reads_vorticity: bool,
) -> v1::NodeDescription {
    let mut inputs = vec![variable(
        "beam_state",
        vec![nodes as u32],
        "m",
        "motion of the beam nodes the hubs are attached to",
    )];
    if reads_vorticity {
        inputs.push(variable(
            "vorticity",
            vec![],
            "m^2/s",
            "aero-node's lattice and wake (induced velocity on particles and blades)",
        ));
    }
    v1::NodeDescription {
        role: "propeller".into(),
        model: model.into(),
        version: env!("CARGO_PKG_VERSION").into(),
        protocol_version: schemas::PROTOCOL_VERSION,
        capabilities: Some(v1::Capabilities {
            can_save_state: true,
            variable_step: true,
            deterministic: true,
            can_trim: true,
        }),
        inputs,
        outputs: vec![
            variable(
                "hub_loads",
                vec![props as u32],
                "N, N*m",
                "force and moment of each propeller about its attachment node",
            ),
            variable(
                "loads",
                vec![load_entries as u32, 3],
                "N, N*m",
                "one NodalLoads, source \"propeller\", dead, body frame",
            ),
            variable(
                "particles",
                vec![particles, 3],
                "m^3/s",
                "vortex particles of the propeller wakes and the blades' bound vortices",
            ),
        ],
        host: String::new(),
        pid: std::process::id(),
        models: vec![THRUST_ONLY.into(), LL_VVP.into()],
    }
}

fn exchange(hubs: &[HubResult], particles: v1::ParticleField) -> v1::Exchange {
    v1::Exchange {
        beam_state: None,
        loads: vec![nodal_loads(hubs)],
        vorticity: None,
        particles: Some(particles),
        hub_loads: Some(hub_loads(hubs)),
    }
}

/// Check outputs for NaN before they leave the node.
fn check_outputs(x: &v1::Exchange) -> Result<(), ComponentError> {
    for l in &x.loads {
        check_finite("loads.force", &l.force).map_err(fail)?;
        check_finite("loads.moment", &l.moment).map_err(fail)?;
    }
    if let Some(p) = &x.particles {
        check_finite("particles.position", &p.position).map_err(fail)?;
        check_finite("particles.strength", &p.strength).map_err(fail)?;
    }
    Ok(())
}

fn fail(e: ComponentError) -> ComponentError {
    ComponentError::Failed(format!("output {e}"))
}

fn step_beam_state(req: &v1::StepRequest) -> Result<&v1::BeamState, ComponentError> {
    if !req.t.is_finite() || !req.dt.is_finite() || req.dt < 0.0 {
        return Err(ComponentError::Invalid(format!(
            "step {}: t = {} and dt = {} must be finite, dt ≥ 0",
            req.step, req.t, req.dt
        )));
    }
    req.inputs
        .as_ref()
        .and_then(|x| x.beam_state.as_ref())
        .ok_or_else(|| {
            ComponentError::Invalid(format!("step {}: inputs.beam_state is missing", req.step))
        })
}

/// An empty particle field (thrust-only has no wake).
pub fn empty_particles() -> v1::ParticleField {
    v1::ParticleField {
        frame: v1::Frame::Body as i32,
        count: 0,
        position: vec![],
        strength: vec![],
        sigma: vec![],
        blades: Some(v1::VortexSegments::default()),
    }
}

/// `thrust-only` on the bus.
pub struct ThrustOnlyComponent {
    pub model: ThrustOnly,
    t0: f64,
    initial: Vec<NodeMotion>,
}

impl Component for ThrustOnlyComponent {
    fn description(&self) -> v1::NodeDescription {
        let n = self.model.reference().node_count();
        let k = self.model.propeller_count();
        describe(THRUST_ONLY, n, k, self.model.loaded_nodes().len(), 0, false)
    }

    fn initial_outputs(&mut self) -> Result<v1::Exchange, ComponentError> {
        let mut warnings = Vec::new();
        let hubs = self.model.evaluate(self.t0, &self.initial, &mut warnings)?;
        for w in &warnings {
            tracing::warn!("{w}");
        }
        let x = exchange(&hubs, empty_particles());
        check_outputs(&x)?;
        Ok(x)
    }

    fn step(&mut self, req: &v1::StepRequest) -> Result<StepOutput, ComponentError> {
        let bs = step_beam_state(req)?;
        let nodes = node_motions(bs).map_err(|e| at_step(e, req.step))?;
        let mut warnings = Vec::new();
        let hubs = self
            .model
            .evaluate(req.t, &nodes, &mut warnings)
            .map_err(|e| at_step(e, req.step))?;
        let outputs = exchange(&hubs, empty_particles());
        check_outputs(&outputs)?;
        let metrics = hubs
            .iter()
            .map(|h| (format!("{}.thrust", h.name), h.thrust))
            .collect();
        Ok(StepOutput {
            outputs,
            metrics,
            warnings,
        })
    }

    /// The table's thrust and torque are steady: a trim iteration is a step at t0.
    fn trim(&mut self, req: &v1::StepRequest) -> Result<StepOutput, ComponentError> {
        self.step(req)
    }

    fn save_state(&self) -> Result<Vec<u8>, ComponentError> {
        serde_json::to_vec(&self.model.state)
            .map_err(|e| ComponentError::Failed(format!("saving the thrust-only state: {e}")))
    }

    fn restore_state(&mut self, data: &[u8]) -> Result<(), ComponentError> {
        let s: ThrustOnlyState = serde_json::from_slice(data)
            .map_err(|e| ComponentError::Invalid(format!("thrust-only state: {e}")))?;
        let k = self.model.propeller_count();
        if s.ct_clamp_warned.len() != k || s.cp_clamp_warned.len() != k {
            return Err(ComponentError::Invalid(format!(
                "thrust-only state is for {} propellers, this case has {k}",
                s.ct_clamp_warned.len()
            )));
        }
        self.model.state = s;
        Ok(())
    }
}

fn at_step(e: PropellerError, step: u64) -> ComponentError {
    at(e, "step", step)
}

/// A model error in the context "`what` k: …" (a step or a trim iteration).
fn at(e: PropellerError, what: &str, k: u64) -> ComponentError {
    let c: ComponentError = e.into();
    match c {
        ComponentError::Invalid(m) => ComponentError::Invalid(format!("{what} {k}: {m}")),
        ComponentError::Failed(m) => ComponentError::Failed(format!("{what} {k}: {m}")),
        ComponentError::Discard(m) => ComponentError::Discard(format!("{what} {k}: {m}")),
    }
}

/// `ll-vvp` on the bus.
pub struct LlVvpComponent {
    pub model: LlVvp,
    t0: f64,
    initial: Vec<NodeMotion>,
    /// Hub loads of every trim iteration so far (the trim answers their mean over the last
    /// revolution). Only used before step 0, so not part of the saved state.
    trim_loads: Vec<Vec<HubResult>>,
}

/// Weights of the last steps (oldest first) whose weighted mean is the mean over the last
/// `steps_per_rev` = revolution/dt steps: the whole steps 1 each and the one before them its
/// fraction of a step, so that the window is one revolution long also when a revolution is not
/// a whole number of steps (7000 RPM at dt 0.0017 s: 5.04 steps; a window of 6 whole steps,
/// 1.19 revolutions, let the blade-passing ripple move the trim's loads by a different amount
/// at every iteration). With fewer than a revolution of steps, all of them, equally.
fn revolution_weights(steps_per_rev: f64, available: usize) -> Vec<f64> {
    let whole = (steps_per_rev + 1e-9).floor().max(1.0) as usize;
    let frac = steps_per_rev - whole as f64;
    if available <= whole {
        return vec![1.0; available];
    }
    let mut w = vec![1.0; whole];
    if frac > 1e-9 {
        w.insert(0, frac);
    }
    w
}

/// The weighted mean of the hub loads of the last `weights.len()` steps, field by field (the
/// azimuth is the last one's).
fn mean_hub_loads(steps: &[Vec<HubResult>], weights: &[f64]) -> Vec<HubResult> {
    let Some(last) = steps.last() else {
        return Vec::new();
    };
    let steps = &steps[steps.len() - weights.len()..];
    let total: f64 = weights.iter().sum();
    let mut out = last.clone();
    for (k, h) in out.iter_mut().enumerate() {
        let avg = |f: &dyn Fn(&HubResult) -> f64| {
            steps
                .iter()
                .zip(weights)
                .map(|(s, w)| w * f(&s[k]))
                .sum::<f64>()
                / total
        };
        let avg3 = |f: &dyn Fn(&HubResult) -> V3| {
            steps
                .iter()
                .zip(weights)
                .map(|(s, w)| *w * f(&s[k]))
                .sum::<V3>()
                / total
        };
        h.aero_force = avg3(&|x| x.aero_force);
        h.aero_moment = avg3(&|x| x.aero_moment);
        h.inertial_force = avg3(&|x| x.inertial_force);
        h.inertial_moment = avg3(&|x| x.inertial_moment);
        h.thrust = avg(&|x| x.thrust);
        h.torque = avg(&|x| x.torque);
        h.side_force = avg(&|x| x.side_force);
        h.normal_force = avg(&|x| x.normal_force);
        h.pitch_moment = avg(&|x| x.pitch_moment);
        h.yaw_moment = avg(&|x| x.yaw_moment);
    }
    out
}

impl LlVvpComponent {
    /// A step, or with `trim` a trim iteration: the rotors advance by `req.dt` and return the
    /// step's hub loads and the particle field.
    fn advance(&mut self, req: &v1::StepRequest, trim: bool) -> Result<StepOutput, ComponentError> {
        let bs = step_beam_state(req)?;
        let what = if trim { "trim iteration" } else { "step" };
        let ctx = |e: PropellerError| at(e, what, req.step);
        let nodes = node_motions(bs).map_err(ctx)?;
        let lattice = self.lattice(req.inputs.as_ref()).map_err(ctx)?;
        let mut warnings = Vec::new();
        let (hubs, diag) = if trim {
            self.model
                .trim_step(req.step, req.dt, &nodes, &lattice, &mut warnings)
        } else {
            self.model
                .step(req.t, req.dt, req.step, &nodes, &lattice, &mut warnings)
        }
        .map_err(ctx)?;
        // A trim answers the mean over the last revolution of the slowest rotor, so that the
        // blade-passing ripple does not keep the trim from converging.
        let hubs = if trim {
            self.trim_loads.push(hubs);
            let rev = self
                .model
                .rotors
                .iter()
                .map(|r| 2.0 * std::f64::consts::PI / r.omega.abs())
                .fold(0.0, f64::max);
            let w = revolution_weights(rev / req.dt, self.trim_loads.len());
            mean_hub_loads(&self.trim_loads, &w)
        } else {
            hubs
        };
        let t_end = if trim { req.t } else { req.t + req.dt };
        let field = self
            .model
            .particle_field(t_end, &nodes, true)
            .map_err(ctx)?;
        let outputs = exchange(&hubs, field);
        check_outputs(&outputs)?;
        let mut metrics = vec![
            ("particles".to_string(), diag.particles as f64),
            ("particles_shed".to_string(), diag.shed as f64),
            ("particles_removed".to_string(), diag.removed as f64),
            ("lattice_particles".to_string(), lattice.len() as f64),
            ("max_alpha".to_string(), diag.max_alpha),
        ];
        if diag.min_overlap.is_finite() {
            metrics.push(("min_sigma_over_h".to_string(), diag.min_overlap));
        }
        for h in &hubs {
            metrics.push((format!("{}.thrust", h.name), h.thrust));
            metrics.push((format!("{}.torque", h.name), h.torque));
        }
        Ok(StepOutput {
            outputs,
            metrics,
            warnings,
        })
    }

    fn lattice(&self, inputs: Option<&v1::Exchange>) -> Result<Particles, PropellerError> {
        match inputs.and_then(|x| x.vorticity.as_ref()) {
            Some(v) => lattice_particles(
                v,
                self.model
                    .cfg
                    .lattice_core
                    .unwrap_or(self.model.cfg.core_radius),
            ),
            None => Ok(Particles::default()),
        }
    }
}

impl Component for LlVvpComponent {
    fn description(&self) -> v1::NodeDescription {
        let n = self.model.reference().node_count();
        describe(
            LL_VVP,
            n,
            self.model.rotors.len(),
            self.model.loaded_nodes().len(),
            self.model.state.particles.len() as u32,
            true,
        )
    }

    fn initial_outputs(&mut self) -> Result<v1::Exchange, ComponentError> {
        let hubs = self
            .model
            .loads_now(self.t0, &self.initial, &Particles::default())?;
        let field = self.model.particle_field(self.t0, &self.initial, true)?;
        let x = exchange(&hubs, field);
        check_outputs(&x)?;
        Ok(x)
    }

    fn step(&mut self, req: &v1::StepRequest) -> Result<StepOutput, ComponentError> {
        self.advance(req, false)
    }

    /// Trim iteration: the rotors run one step dt before t0 with the hubs held at the trim's
    /// pose (see [`LlVvp::trim_step`]); over the iterations the wake develops, and the loads
    /// answered are the mean over the last revolution.
    fn trim(&mut self, req: &v1::StepRequest) -> Result<StepOutput, ComponentError> {
        self.advance(req, true)
    }

    fn save_state(&self) -> Result<Vec<u8>, ComponentError> {
        serde_json::to_vec(&self.model.state)
            .map_err(|e| ComponentError::Failed(format!("saving the ll-vvp state: {e}")))
    }

    fn restore_state(&mut self, data: &[u8]) -> Result<(), ComponentError> {
        let s: LlVvpState = serde_json::from_slice(data)
            .map_err(|e| ComponentError::Invalid(format!("ll-vvp state: {e}")))?;
        if s.rotors.len() != self.model.rotors.len() {
            return Err(ComponentError::Invalid(format!(
                "ll-vvp state is for {} propellers, this case has {}",
                s.rotors.len(),
                self.model.rotors.len()
            )));
        }
        self.model.state = s;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hub(thrust: f64) -> HubResult {
        HubResult {
            name: "P".into(),
            node: 0,
            aero_force: V3::new(thrust, 0.0, 0.0),
            aero_moment: V3::zeros(),
            inertial_force: V3::zeros(),
            inertial_moment: V3::zeros(),
            thrust,
            torque: 0.0,
            side_force: 0.0,
            normal_force: 0.0,
            pitch_moment: 0.0,
            yaw_moment: 0.0,
            rpm: 7000.0,
            azimuth: 0.0,
            advance_ratio: 0.0,
        }
    }

    /// The trim's mean is over one revolution also when a revolution is not a whole number of
    /// steps. A two-bladed rotor's thrust a + b·cos(2Ωt + φ), each step's load its mean over
    /// the step (as the sub-steps' mean is): at 7000 RPM and dt = 0.0017 s (5.04 steps per
    /// revolution) the weighted mean is within 0.01·b of a at every phase φ (analytically at
    /// most 0.0084·b; the six whole steps used before, 1.19 revolutions, were up to 0.124·b
    /// off, which kept the full-settings X-HALE trim at 7000 RPM from converging). At 6000 RPM
    /// and dt = 0.002 s (5 steps) the weights are the five steps', equal, and exact.
    #[test]
    fn the_trim_mean_covers_exactly_one_revolution() {
        assert_eq!(revolution_weights(5.0, 12), vec![1.0; 5]);
        assert_eq!(revolution_weights(5.042, 3), vec![1.0; 3]);
        let (a, b) = (3.0, 0.5);
        for (rpm, dt, tol) in [(7000.0, 0.0017, 0.01), (6000.0, 0.002, 1e-12)] {
            let w_rot: f64 = rpm * 2.0 * std::f64::consts::PI / 60.0;
            let n = 2.0 * std::f64::consts::PI / w_rot / dt;
            let weights = revolution_weights(n, 12);
            assert!(
                (weights.iter().sum::<f64>() - n).abs() < 1e-9,
                "{weights:?} for {n}"
            );
            let mut worst: f64 = 0.0;
            for deg in 0..360 {
                let phi = (deg as f64).to_radians();
                let steps: Vec<Vec<HubResult>> = (0..12)
                    .map(|i| {
                        let t = i as f64 * dt;
                        let s = |t: f64| (2.0 * w_rot * t + phi).sin() / (2.0 * w_rot * dt);
                        vec![hub(a + b * (s(t + dt) - s(t)))]
                    })
                    .collect();
                let m = mean_hub_loads(&steps, &weights);
                assert!((m[0].aero_force.x - m[0].thrust).abs() < 1e-12);
                worst = worst.max((m[0].thrust - a).abs());
            }
            assert!(worst < tol * b, "{rpm} RPM: off by {worst} (ripple {b})");
        }
    }
}
