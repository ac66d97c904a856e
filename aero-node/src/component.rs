//! The aero node on the bus: [`Factory`] builds a [`schemas::component::Component`] for the
//! models `"strip"` and `"uvlm"` from a configure request.
//!
//! Inputs each step: `beam_state` (required) and `particles` (propeller wake, used by `uvlm`).
//! Outputs: `loads` (one `NodalLoads`, source "aero", body frame, dead, one entry per beam node,
//! moments about the nodes) and `vorticity` (the lattice and wake; empty surfaces for `strip`).

use crate::beam::{BeamGeometry, BeamMotion};
use crate::config::AeroConfig;
use crate::error::{AeroError, Result};
use crate::strip::StripModel;
use crate::uvlm::{ExternalInduction, UvlmModel};
use nalgebra::Vector3;
use schemas::component::{check_finite, Component, ComponentError, ComponentFactory, StepOutput};
use schemas::v1;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Builds the aero node's models (role "aero").
pub struct Factory;

/// Models this program runs.
pub const MODELS: [&str; 2] = ["strip", "uvlm"];

impl ComponentFactory for Factory {
    fn role(&self) -> &'static str {
        "aero"
    }

    fn models(&self) -> Vec<&'static str> {
        MODELS.to_vec()
    }

    fn configure(
        &self,
        req: &v1::ConfigureRequest,
    ) -> std::result::Result<Box<dyn Component>, ComponentError> {
        Ok(Box::new(AeroComponent::configure(req)?))
    }
}

/// A file map built from the configure request's shipped files.
pub fn file_map(files: &[v1::CaseFile]) -> HashMap<String, Vec<u8>> {
    files
        .iter()
        .map(|f| (f.path.clone(), f.content.clone()))
        .collect()
}

/// Look a referenced file up in a file map, as UTF-8 text.
pub fn lookup_text(files: &HashMap<String, Vec<u8>>, path: &str) -> Result<String> {
    let bytes = files
        .get(path)
        .ok_or_else(|| AeroError::MissingFile(path.to_string()))?;
    String::from_utf8(bytes.clone())
        .map_err(|_| AeroError::Config(format!("file `{path}` is not UTF-8 text")))
}

enum Model {
    Strip(StripModel),
    Uvlm(Box<UvlmModel>),
}

/// State that changes from step to step (and is saved / restored).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
struct MutableState {
    /// Surfaces that have already warned about a clamped polar.
    warned: Vec<bool>,
    /// The last step taken (None before the first).
    last_step: Option<u64>,
    /// The UVLM's own state (wake, circulations), JSON.
    uvlm: Option<serde_json::Value>,
}

/// What [`AeroComponent::evaluate`] is asked for.
#[derive(Clone, Copy)]
enum Evaluation {
    /// The outputs at t0 (configure).
    Initial,
    /// A trim iteration: steady loads on the given geometry.
    Trim(u64),
    /// Step k of length dt.
    Step(u64, f64),
}

/// The aero node's component.
pub struct AeroComponent {
    model_name: &'static str,
    model: Model,
    t0: f64,
    n_nodes: usize,
    initial_motion: BeamMotion,
    surface_names: Vec<String>,
    state: MutableState,
    /// Set-up warnings, passed on with the first trim iteration or step.
    setup_warnings: Vec<String>,
}

impl AeroComponent {
    /// Configure from a request: parse the config, resolve the surfaces on the initial beam.
    pub fn configure(req: &v1::ConfigureRequest) -> Result<Self> {
        let cfg = AeroConfig::from_toml(&req.config_toml)?;
        let bs = req
            .initial_inputs
            .as_ref()
            .and_then(|e| e.beam_state.as_ref())
            .ok_or_else(|| {
                AeroError::BeamState(
                    "configure request carries no initial beam_state (the structure's initial outputs)"
                        .into(),
                )
            })?;
        let geometry = BeamGeometry::from_wire(bs)?;
        let initial_motion = BeamMotion::from_wire(bs, None)?;
        let fs = &req.freestream;
        if fs.len() != 3 {
            return Err(AeroError::Config(format!(
                "configure request freestream has {} numbers, expected 3",
                fs.len()
            )));
        }
        check_finite("freestream", fs).map_err(|e| AeroError::Config(e.to_string()))?;
        if !(req.air_density.is_finite() && req.air_density >= 0.0) {
            return Err(AeroError::Config(format!(
                "air_density is {} (must be finite and ≥ 0)",
                req.air_density
            )));
        }
        let freestream = Vector3::new(fs[0], fs[1], fs[2]);
        let files = file_map(&req.files);
        let text = |p: &str| lookup_text(&files, p);
        let n_nodes = geometry.position.len();
        let (model_name, mut model, uvlm_state) = match req.model.as_str() {
            "strip" => (
                "strip",
                Model::Strip(StripModel::new(
                    &cfg,
                    geometry,
                    freestream,
                    req.air_density,
                    &text,
                )?),
                None,
            ),
            "uvlm" => {
                if !(req.dt > 0.0 && req.dt.is_finite()) {
                    return Err(AeroError::Config(format!(
                        "the uvlm model needs a positive time step, got dt = {}",
                        req.dt
                    )));
                }
                let m = UvlmModel::new(&cfg, geometry, freestream, req.air_density, req.dt, &text)?;
                for w in &m.warnings {
                    tracing::warn!("{w}");
                }
                let st = m.save_json()?;
                ("uvlm", Model::Uvlm(Box::new(m)), Some(st))
            }
            other => {
                return Err(AeroError::Config(format!(
                    "aero-node has no model `{other}` (models: {})",
                    MODELS.join(", ")
                )))
            }
        };
        let setup_warnings = match &mut model {
            Model::Uvlm(m) => std::mem::take(&mut m.warnings),
            Model::Strip(_) => vec![],
        };
        Ok(AeroComponent {
            model_name,
            model,
            t0: req.t0,
            n_nodes,
            initial_motion,
            setup_warnings,
            surface_names: cfg.surfaces.iter().map(|s| s.name.clone()).collect(),
            state: MutableState {
                warned: vec![false; cfg.surfaces.len()],
                last_step: None,
                uvlm: uvlm_state,
            },
        })
    }

    /// Warnings for surfaces whose polar was clamped for the first time.
    fn clamp_warnings(&mut self, clamped: &[bool], when: &str) -> Vec<String> {
        let mut out = vec![];
        for (k, &c) in clamped.iter().enumerate() {
            if c && !self.state.warned[k] {
                self.state.warned[k] = true;
                let msg = format!(
                    "{when}: surface `{}` reached an angle of attack outside its polar; coefficients are clamped to the polar's end rows (warned once per surface)",
                    self.surface_names[k]
                );
                tracing::warn!("{msg}");
                out.push(msg);
            }
        }
        out
    }

    fn exchange(&self, loads: v1::NodalLoads, vort: v1::LiftingSurfaceVorticity) -> v1::Exchange {
        v1::Exchange {
            loads: vec![loads],
            vorticity: Some(vort),
            ..Default::default()
        }
    }

    fn evaluate(
        &mut self,
        motion: &BeamMotion,
        t: f64,
        step: Evaluation,
        external: &ExternalInduction,
    ) -> Result<StepOutput> {
        let when = match step {
            Evaluation::Trim(k) => format!("trim iteration {k}"),
            Evaluation::Initial => crate::beam::context(None),
            Evaluation::Step(k, _) => crate::beam::context(Some(k)),
        };
        let (loads, vort, clamped, metrics) = match &mut self.model {
            Model::Strip(m) => {
                let r = m.evaluate(motion, t);
                let vort = v1::LiftingSurfaceVorticity {
                    frame: v1::Frame::Body as i32,
                    surfaces: vec![],
                    freestream: vec![m.freestream.x, m.freestream.y, m.freestream.z],
                };
                (r.loads, vort, r.clamped, vec![])
            }
            Model::Uvlm(m) => {
                let r = match step {
                    Evaluation::Initial => m.initial(motion, external)?,
                    Evaluation::Trim(_) => m.trim(motion, external)?,
                    Evaluation::Step(_, dt) => m.step(motion, t, dt, external)?,
                };
                (r.loads, m.vorticity(), r.clamped, r.metrics)
            }
        };
        if !loads.is_finite() {
            return Err(AeroError::Numerical(format!(
                "{when}: non-finite aerodynamic loads"
            )));
        }
        let mut warnings = self.clamp_warnings(&clamped, &when);
        if !matches!(step, Evaluation::Initial) {
            warnings.splice(0..0, std::mem::take(&mut self.setup_warnings));
        }
        if let Model::Uvlm(m) = &self.model {
            self.state.uvlm = Some(m.save_json()?);
        }
        Ok(StepOutput {
            outputs: self.exchange(loads.to_wire(), vort),
            metrics,
            warnings,
        })
    }

    /// The beam motion and the external induction of a step or trim request, checked.
    fn inputs(
        &self,
        req: &v1::StepRequest,
        what: &str,
    ) -> std::result::Result<(BeamMotion, ExternalInduction), ComponentError> {
        let bs = req
            .inputs
            .as_ref()
            .and_then(|e| e.beam_state.as_ref())
            .ok_or_else(|| {
                ComponentError::Invalid(format!("{what} {}: inputs carry no beam_state", req.step))
            })?;
        let motion = BeamMotion::from_wire(bs, Some(req.step))?;
        if motion.len() != self.n_nodes {
            return Err(ComponentError::Invalid(format!(
                "{what} {}: beam_state has {} nodes, the aero surfaces were built on {}",
                req.step,
                motion.len(),
                self.n_nodes
            )));
        }
        if !(req.t.is_finite() && req.dt.is_finite()) {
            return Err(ComponentError::Invalid(format!(
                "{what} {}: t = {} or dt = {} is not finite",
                req.step, req.t, req.dt
            )));
        }
        let external = match req.inputs.as_ref().and_then(|e| e.particles.as_ref()) {
            Some(p) => ExternalInduction::from_wire(p, req.step)?,
            None => ExternalInduction::default(),
        };
        Ok((motion, external))
    }
}

fn var(name: &str, shape: Vec<u32>, unit: &str, description: &str) -> v1::Variable {
    v1::Variable {
        name: name.into(),
        shape,
        frame: v1::Frame::Body as i32,
        unit: unit.into(),
        description: description.into(),
    }
}

fn host_name() -> String {
    std::env::var("HOSTNAME")
        .ok()
        .or_else(|| std::fs::read_to_string("/etc/hostname").ok())
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

impl Component for AeroComponent {
    fn description(&self) -> v1::NodeDescription {
        let n = self.n_nodes as u32;
        let mut inputs = vec![var(
            "beam_state",
            vec![n, 3],
            "m",
            "beam node positions, orientations, velocities, angular velocities",
        )];
        // Strip theory has no induced velocity to add the propellers' to.
        if !matches!(self.model, Model::Strip(_)) {
            inputs.push(var(
                "particles",
                vec![],
                "m^3/s",
                "propeller vortex particles and blade bound segments (external induced velocity)",
            ));
        }
        v1::NodeDescription {
            role: "aero".into(),
            model: self.model_name.into(),
            version: env!("CARGO_PKG_VERSION").into(),
            protocol_version: schemas::PROTOCOL_VERSION,
            capabilities: Some(v1::Capabilities {
                can_save_state: true,
                variable_step: matches!(self.model, Model::Strip(_)),
                deterministic: true,
                can_trim: true,
            }),
            inputs,
            outputs: vec![
                var("loads", vec![n, 3], "N", "aerodynamic forces and moments (about each node) on every beam node; source \"aero\", dead"),
                var("vorticity", vec![], "m^2/s", "lifting-surface lattice and wake vertices and ring circulations"),
            ],
            host: host_name(),
            pid: std::process::id(),
            models: MODELS.iter().map(|s| s.to_string()).collect(),
        }
    }

    fn initial_outputs(&mut self) -> std::result::Result<v1::Exchange, ComponentError> {
        let m = self.initial_motion.clone();
        let out = self.evaluate(&m, 0.0, Evaluation::Initial, &ExternalInduction::default())?;
        Ok(out.outputs)
    }

    fn step(&mut self, req: &v1::StepRequest) -> std::result::Result<StepOutput, ComponentError> {
        let (motion, external) = self.inputs(req, "step")?;
        let out = self.evaluate(
            &motion,
            req.t - self.t0,
            Evaluation::Step(req.step, req.dt),
            &external,
        )?;
        self.state.last_step = Some(req.step);
        Ok(out)
    }

    /// Steady loads on the given geometry: strip theory's quasi-steady loads, or the UVLM's
    /// steady solution with a frozen straight wake (which becomes the wake step 0 starts from).
    fn trim(&mut self, req: &v1::StepRequest) -> std::result::Result<StepOutput, ComponentError> {
        if let Some(k) = self.state.last_step {
            return Err(ComponentError::Invalid(format!(
                "trim iteration {}: the aero node has taken step {k}; trim comes before step 0",
                req.step
            )));
        }
        let (motion, external) = self.inputs(req, "trim iteration")?;
        Ok(self.evaluate(&motion, 0.0, Evaluation::Trim(req.step), &external)?)
    }

    fn save_state(&self) -> std::result::Result<Vec<u8>, ComponentError> {
        serde_json::to_vec(&self.state)
            .map_err(|e| ComponentError::Failed(format!("cannot serialise the aero state: {e}")))
    }

    fn restore_state(&mut self, data: &[u8]) -> std::result::Result<(), ComponentError> {
        let st: MutableState = serde_json::from_slice(data)
            .map_err(|e| ComponentError::Invalid(format!("cannot decode the aero state: {e}")))?;
        if st.warned.len() != self.state.warned.len() {
            return Err(ComponentError::Invalid(format!(
                "aero state has {} surfaces, this model has {}",
                st.warned.len(),
                self.state.warned.len()
            )));
        }
        if let Model::Uvlm(m) = &mut self.model {
            let v = st.uvlm.as_ref().ok_or_else(|| {
                ComponentError::Invalid("aero state has no uvlm part but the model is uvlm".into())
            })?;
            m.restore_json(v)?;
        }
        self.state = st;
        Ok(())
    }
}
