//! `model = "null"`: a component for any role that does no physics work and
//! answers with outputs of the right shape. It measures the coupling overhead
//! (the bus, the coordinator, the recording) on its own, and lets the protocol be
//! tested without a model.
//!
//! Config: `nodes = N` (beam node count, default 17), `hubs = H` (default 1),
//! `fail_at_step = K` (answer step K with an error: fault tests), `sleep_at_step = K`
//! with `sleep_s = S` (stall: timeout tests), `exit_at_step = K` (die: fault tests),
//! `panic_at_step = K` (a bug in a model: fault tests), `nan_at_step = K` (emit a NaN load:
//! refusal tests), `step_sleep_s = S` (every step),
//! `mismatch_nodes = N` (claim a wrong mesh size), `reads = ["beam_state", "vorticity"]`
//! (declare these inputs instead of the role's own: a propeller that reads the lattice, as
//! `ll-vvp` does, which Gauss–Seidel must step after the aero node).

use schemas::component::{Component, ComponentError, StepOutput};
use schemas::v1;
use serde::Deserialize;

/// Unknown keys are ignored on purpose: the null model stands in for any model of its
/// role (e.g. in a node replay swap), taking its mesh size from the structure.
#[derive(Debug, Clone, Deserialize)]
struct NullConfig {
    #[serde(default = "default_nodes")]
    nodes: u32,
    #[serde(default = "default_hubs")]
    hubs: u32,
    fail_at_step: Option<u64>,
    sleep_at_step: Option<u64>,
    #[serde(default)]
    sleep_s: f64,
    exit_at_step: Option<u64>,
    panic_at_step: Option<u64>,
    nan_at_step: Option<u64>,
    /// Sleep this long in every step, s (keeps a run going for fault tests).
    #[serde(default)]
    step_sleep_s: f64,
    /// Claim this many beam nodes whatever the structure has (interface-mismatch tests).
    mismatch_nodes: Option<u32>,
    /// Declare these inputs instead of the role's own (unit-less, unshaped but `beam_state`).
    reads: Option<Vec<String>>,
}

fn default_nodes() -> u32 {
    17
}
fn default_hubs() -> u32 {
    1
}

/// The null model of one role.
pub struct NullComponent {
    role: String,
    cfg: NullConfig,
    steps_taken: u64,
}

impl NullComponent {
    pub fn configure(role: &str, req: &v1::ConfigureRequest) -> Result<Self, ComponentError> {
        let cfg: NullConfig = toml::from_str(&req.config_toml)
            .map_err(|e| ComponentError::Invalid(format!("[nodes.{role}.config]: {e}")))?;
        let mut cfg = cfg;
        // Size the interface against the structure when it is known.
        if let Some(b) = req
            .initial_inputs
            .as_ref()
            .and_then(|i| i.beam_state.as_ref())
        {
            cfg.nodes = b.node_count;
        }
        if let Some(n) = cfg.mismatch_nodes {
            cfg.nodes = n;
        }
        Ok(NullComponent {
            role: role.into(),
            cfg,
            steps_taken: 0,
        })
    }

    fn outputs(&self, step: u64) -> v1::Exchange {
        let n = self.cfg.nodes as usize;
        let mut ex = v1::Exchange::default();
        // Topology and undeformed geometry go in the initial outputs only, as the real models do.
        let initial = step == u64::MAX;
        match self.role.as_str() {
            "structure" => {
                let position: Vec<f64> = (0..n).flat_map(|i| [0.0, i as f64, 0.0]).collect();
                let orientation: Vec<f64> = (0..n).flat_map(|_| [1.0, 0.0, 0.0, 0.0]).collect();
                let zeros = vec![0.0; 3 * n];
                let when_initial = |v: &Vec<f64>| if initial { v.clone() } else { Vec::new() };
                ex.beam_state = Some(v1::BeamState {
                    node_count: n as u32,
                    parent: if initial {
                        (0..n as i32).map(|i| i - 1).collect()
                    } else {
                        Vec::new()
                    },
                    undeformed_position: when_initial(&position),
                    undeformed_orientation: when_initial(&orientation),
                    position,
                    orientation,
                    velocity: zeros.clone(),
                    acceleration: zeros.clone(),
                    angular_velocity: zeros.clone(),
                    angular_acceleration: zeros,
                    frame: v1::Frame::Body as i32,
                    node_name: Vec::new(),
                });
            }
            "aero" => {
                let mut force = vec![0.0; 3 * n];
                if self.cfg.nan_at_step == Some(step) && n > 0 {
                    force[3 * (n - 1) + 2] = f64::NAN;
                }
                ex.loads.push(v1::NodalLoads {
                    source: "aero".into(),
                    frame: v1::Frame::Body as i32,
                    kind: v1::LoadKind::Dead as i32,
                    node: (0..n as u32).collect(),
                    force,
                    moment: vec![0.0; 3 * n],
                });
                ex.vorticity = Some(v1::LiftingSurfaceVorticity::default());
            }
            _ => {
                let hubs = (0..self.cfg.hubs)
                    .map(|h| v1::Hub {
                        name: format!("hub{h}"),
                        node: h.min(self.cfg.nodes.saturating_sub(1)),
                        force: vec![0.0; 3],
                        moment: vec![0.0; 3],
                        ..Default::default()
                    })
                    .collect();
                ex.hub_loads = Some(v1::HubLoads {
                    frame: v1::Frame::Body as i32,
                    hubs,
                });
                ex.particles = Some(v1::ParticleField::default());
            }
        }
        ex
    }
}

impl Component for NullComponent {
    fn description(&self) -> v1::NodeDescription {
        let n = self.cfg.nodes;
        let var = |name: &str, shape: Vec<u32>, frame: v1::Frame, unit: &str| v1::Variable {
            name: name.into(),
            shape,
            frame: frame as i32,
            unit: unit.into(),
            description: String::new(),
        };
        let (inputs, outputs) = match self.role.as_str() {
            "structure" => (
                vec![var("loads", vec![], v1::Frame::Body, "N")],
                vec![var("beam_state", vec![n, 3], v1::Frame::Body, "m")],
            ),
            "aero" => (
                vec![var("beam_state", vec![n, 3], v1::Frame::Body, "m")],
                vec![var("loads", vec![n, 3], v1::Frame::Body, "N")],
            ),
            _ => (
                vec![var("beam_state", vec![n, 3], v1::Frame::Body, "m")],
                vec![var(
                    "hub_loads",
                    vec![self.cfg.hubs, 3],
                    v1::Frame::Body,
                    "N",
                )],
            ),
        };
        let inputs = match &self.cfg.reads {
            Some(names) => names
                .iter()
                .map(|name| match name.as_str() {
                    "beam_state" => var(name, vec![n, 3], v1::Frame::Body, "m"),
                    _ => var(name, vec![], v1::Frame::Body, ""),
                })
                .collect(),
            None => inputs,
        };
        v1::NodeDescription {
            role: self.role.clone(),
            model: "null".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            protocol_version: schemas::PROTOCOL_VERSION,
            capabilities: Some(v1::Capabilities {
                can_save_state: true,
                variable_step: true,
                deterministic: true,
                can_trim: false,
            }),
            inputs,
            outputs,
            ..Default::default()
        }
    }

    fn initial_outputs(&mut self) -> Result<v1::Exchange, ComponentError> {
        Ok(self.outputs(u64::MAX))
    }

    fn step(&mut self, req: &v1::StepRequest) -> Result<StepOutput, ComponentError> {
        if self.cfg.exit_at_step == Some(req.step) {
            std::process::exit(3);
        }
        if self.cfg.panic_at_step == Some(req.step) {
            panic!("null model told to panic at step {}", req.step);
        }
        if self.cfg.step_sleep_s > 0.0 {
            std::thread::sleep(std::time::Duration::from_secs_f64(self.cfg.step_sleep_s));
        }
        if self.cfg.sleep_at_step == Some(req.step) {
            std::thread::sleep(std::time::Duration::from_secs_f64(self.cfg.sleep_s));
        }
        if self.cfg.fail_at_step == Some(req.step) {
            return Err(ComponentError::Failed(format!(
                "null model told to fail at step {}",
                req.step
            )));
        }
        self.steps_taken += 1;
        Ok(self.outputs(req.step).into())
    }

    fn save_state(&self) -> Result<Vec<u8>, ComponentError> {
        Ok(self.steps_taken.to_le_bytes().to_vec())
    }

    fn restore_state(&mut self, data: &[u8]) -> Result<(), ComponentError> {
        let bytes: [u8; 8] = data
            .try_into()
            .map_err(|_| ComponentError::Invalid("null state must be 8 bytes".into()))?;
        self.steps_taken = u64::from_le_bytes(bytes);
        Ok(())
    }
}

/// A factory that offers only the null model (the runtime adds it to every factory).
pub struct NullFactory(pub &'static str);

impl schemas::component::ComponentFactory for NullFactory {
    fn role(&self) -> &'static str {
        self.0
    }
    fn models(&self) -> Vec<&'static str> {
        Vec::new()
    }
    fn configure(&self, req: &v1::ConfigureRequest) -> Result<Box<dyn Component>, ComponentError> {
        Err(ComponentError::Invalid(format!(
            "no model `{}` in this program (only `null`)",
            req.model
        )))
    }
}
