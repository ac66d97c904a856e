//! `model = "linear-modal"`: the linear beam integrated in its first `modes` modal coordinates.
//!
//! With u = Φ·q (Φ mass-normalised) and C = β·K, each mode obeys
//! q̈_i + 2ζ_i·ω_i·q̇_i + ω_i²·q_i = φ_iᵀ·F(t), ζ_i = β·ω_i/2.
//! Over a step the load is held (zero-order hold: the loads of step k, computed from q_k, act
//! over [t_k, t_k+1]) and each mode is advanced exactly: x_{k+1} = e^{A·dt}·x_k + A⁻¹(e^{A·dt} − I)·b·f_i,
//! with x = [q, q̇], A = [[0, 1], [−ω², −2ζω]], b = [0, 1] — unconditionally stable, no
//! period error, for under-, critically and over-damped modes alike.
//!
//! Loads: bus `NodalLoads` (body or node-local frame; dead and follower treated alike — the
//! linear model does not rotate loads), plus gravity as dead loads F_g = M·a_g.
//! Outputs: positions x0 + u, orientations exp(θ̃)·C0 (θ the small rotation vector, body frame),
//! velocities, accelerations, angular velocities θ̇ and accelerations θ̈.

use super::assembly::LinearBeam;
use crate::config::{BeamModel, Settling, StructureConfig};
use crate::wire::{self, NodalLoad};
use nalgebra::{UnitQuaternion, Vector3};
use schemas::component::{Component, ComponentError, StepOutput};
use schemas::v1;
use serde::{Deserialize, Serialize};

/// Model name on the wire.
pub const MODEL: &str = "linear-modal";

/// Exact one-step transition of a damped oscillator with a held force:
/// [q, q̇]_{k+1} = Φ·[q, q̇]_k + Γ·f.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// e^{A·dt}.
    pub phi: [[f64; 2]; 2],
    /// A⁻¹(e^{A·dt} − I)·b.
    pub gamma: [f64; 2],
}

impl Transition {
    /// Transition over `dt` of q̈ + 2ζω·q̇ + ω²·q = f (ω > 0, ζ ≥ 0).
    ///
    /// e^{A t} = c(t)·I + g(t)·(A − s·I), s = −ζω, r² = ω²(ζ² − 1), where
    /// e^{st}·cosh(rt) and e^{st}·sinh(rt)/r are evaluated without overflow or cancellation
    /// (underdamped: cos/sin of ω_d·t; overdamped: the two real exponentials).
    pub fn new(omega: f64, zeta: f64, dt: f64) -> Self {
        let s = -zeta * omega;
        let r2 = omega * omega * (zeta * zeta - 1.0);
        let (c, g) = if (r2 * dt * dt).abs() < 1e-8 {
            let e = (s * dt).exp();
            (
                e * (1.0 + 0.5 * r2 * dt * dt),
                e * dt * (1.0 + r2 * dt * dt / 6.0),
            )
        } else if r2 < 0.0 {
            let wd = (-r2).sqrt();
            let e = (s * dt).exp();
            (e * (wd * dt).cos(), e * (wd * dt).sin() / wd)
        } else {
            let r = r2.sqrt();
            // s + r = −ω/(ζ + √(ζ² − 1)) (no cancellation), s − r = −ζω − r.
            let slow = -omega / (zeta + (zeta * zeta - 1.0).sqrt());
            let fast = s - r;
            let (ea, eb) = ((slow * dt).exp(), (fast * dt).exp());
            (0.5 * (ea + eb), 0.5 * (ea - eb) / r)
        };
        // A − sI = [[−s, 1], [−ω², −2ζω − s]]
        let w2 = omega * omega;
        let phi = [[c - s * g, g], [-w2 * g, c + (-2.0 * zeta * omega - s) * g]];
        // Γ = A⁻¹·[Φ01, Φ11 − 1], A⁻¹ = [[−2ζ/ω, −1/ω²], [1, 0]]
        let gamma = [
            -2.0 * zeta / omega * phi[0][1] - (phi[1][1] - 1.0) / w2,
            phi[0][1],
        ];
        Transition { phi, gamma }
    }
}

/// Modal coordinates at one instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModalState {
    /// Next step to take (the state is at t0 + next_step·dt).
    pub next_step: u64,
    /// Modal displacements q.
    pub q: Vec<f64>,
    /// Modal velocities q̇.
    pub qd: Vec<f64>,
    /// Modal accelerations q̈.
    pub qdd: Vec<f64>,
}

/// What `save_state` writes (JSON; bit-exact thanks to serde_json's float_roundtrip).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Saved {
    model: String,
    node_count: usize,
    modes: usize,
    current: ModalState,
    previous: Option<ModalState>,
}

/// The linear-modal structural component.
pub struct LinearModal {
    model: BeamModel,
    /// ω_i, rad/s.
    omega: Vec<f64>,
    /// β, s: ζ_i = β·ω_i/2.
    damping_beta: f64,
    /// A heavier β over the first part of a run.
    settling: Option<Settling>,
    /// Mass-normalised shapes over 6n DOFs.
    shapes: Vec<Vec<f64>>,
    /// Modal gravity loads φ_iᵀ·F_g.
    gravity: Vec<f64>,
    /// Undeformed orientations.
    q0: Vec<UnitQuaternion<f64>>,
    state: ModalState,
    /// State before the last step (to redo it on a repeated step request).
    previous: Option<ModalState>,
    /// Transitions for the last dt and β used.
    cache: Option<((f64, f64), Vec<Transition>)>,
}

impl LinearModal {
    /// Build from a structure config, with gravity (body frame, m/s²).
    pub fn new(cfg: &StructureConfig, gravity: [f64; 3]) -> Result<Self, ComponentError> {
        cfg.validate_settings()
            .map_err(|e| ComponentError::Invalid(e.to_string()))?;
        if gravity.iter().any(|g| !g.is_finite()) {
            return Err(ComponentError::Invalid(format!(
                "gravity {gravity:?} is not finite"
            )));
        }
        let model = BeamModel::from_config(&cfg.beam)
            .map_err(|e| ComponentError::Invalid(e.to_string()))?;
        let beam = LinearBeam::new(model, cfg.linear)
            .map_err(|e| ComponentError::Invalid(e.to_string()))?;
        let modes = beam
            .modes(cfg.modes)
            .map_err(|e| ComponentError::Invalid(e.to_string()))?;
        let fg = beam.gravity_load(gravity);
        let gravity_modal = modes
            .iter()
            .map(|m| dot_free(&m.shape, &fg))
            .collect::<Vec<_>>();
        let omega: Vec<f64> = modes.iter().map(|m| m.omega).collect();
        let shapes = modes.into_iter().map(|m| m.shape).collect();
        let model = beam.model;
        let q0 = model
            .node_frames
            .iter()
            .map(|c| {
                UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
                    *c,
                ))
            })
            .collect();
        let nm = cfg.modes;
        Ok(LinearModal {
            model,
            omega,
            damping_beta: cfg.damping_beta,
            settling: cfg.settling,
            shapes,
            gravity: gravity_modal,
            q0,
            state: ModalState {
                next_step: 0,
                q: vec![0.0; nm],
                qd: vec![0.0; nm],
                qdd: vec![0.0; nm],
            },
            previous: None,
            cache: None,
        })
    }

    /// The resolved beam.
    pub fn model(&self) -> &BeamModel {
        &self.model
    }

    /// Modal circular frequencies ω_i, rad/s.
    pub fn omegas(&self) -> &[f64] {
        &self.omega
    }

    /// Current modal state.
    pub fn state(&self) -> &ModalState {
        &self.state
    }

    /// Modal load f_i = φ_iᵀ·(F_bus + F_g).
    fn modal_loads(&self, loads: &[NodalLoad]) -> Vec<f64> {
        let f = wire::loads_to_body(loads, &self.model.node_frames);
        self.shapes
            .iter()
            .zip(&self.gravity)
            .map(|(s, g)| dot_free(s, &f) + g)
            .collect()
    }

    /// Advance the state by `dt` to `t_end` under the given loads (held over the step).
    pub fn advance(
        &mut self,
        t_end: f64,
        dt: f64,
        loads: &[NodalLoad],
    ) -> Result<(), ComponentError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ComponentError::Invalid(format!(
                "dt = {dt} (must be positive and finite)"
            )));
        }
        let f = self.modal_loads(loads);
        let beta = Settling::beta(self.settling.as_ref(), self.damping_beta, t_end);
        let fresh = !matches!(&self.cache, Some((key, _)) if *key == (dt, beta));
        if fresh {
            let tr = self
                .omega
                .iter()
                .map(|&w| Transition::new(w, 0.5 * beta * w, dt))
                .collect();
            self.cache = Some(((dt, beta), tr));
        }
        let Some((_, tr)) = &self.cache else {
            return Err(ComponentError::Failed("transition cache missing".into()));
        };
        let s = &mut self.state;
        for i in 0..self.omega.len() {
            let t = &tr[i];
            let (q, qd) = (s.q[i], s.qd[i]);
            let qn = t.phi[0][0] * q + t.phi[0][1] * qd + t.gamma[0] * f[i];
            let qdn = t.phi[1][0] * q + t.phi[1][1] * qd + t.gamma[1] * f[i];
            let w = self.omega[i];
            s.q[i] = qn;
            s.qd[i] = qdn;
            s.qdd[i] = f[i] - beta * w * w * qdn - w * w * qn;
        }
        s.next_step += 1;
        if s.q
            .iter()
            .chain(&s.qd)
            .chain(&s.qdd)
            .any(|v| !v.is_finite())
        {
            return Err(ComponentError::Failed(
                "non-finite modal state after the step".into(),
            ));
        }
        Ok(())
    }

    /// Physical DOFs (6n) of a modal vector.
    fn physical(&self, modal: &[f64]) -> Vec<f64> {
        let mut u = vec![0.0; 6 * self.model.node_count()];
        for (shape, &a) in self.shapes.iter().zip(modal) {
            for (ui, si) in u.iter_mut().zip(shape) {
                *ui += si * a;
            }
        }
        u
    }

    /// Nodal displacements and rotations (6n, body frame) of the current state.
    pub fn displacements(&self) -> Vec<f64> {
        self.physical(&self.state.q)
    }

    /// The beam state of the current modal state (reference data not filled).
    pub fn beam_state(&self) -> v1::BeamState {
        let n = self.model.node_count();
        let u = self.physical(&self.state.q);
        let v = self.physical(&self.state.qd);
        let a = self.physical(&self.state.qdd);
        let split = |x: &[f64], off: usize| -> Vec<f64> {
            (0..n)
                .flat_map(|i| [x[6 * i + off], x[6 * i + off + 1], x[6 * i + off + 2]])
                .collect()
        };
        let mut position = Vec::with_capacity(3 * n);
        let mut orientation = Vec::with_capacity(4 * n);
        for i in 0..n {
            let p = self.model.nodes[i];
            position.extend([p.x + u[6 * i], p.y + u[6 * i + 1], p.z + u[6 * i + 2]]);
            let th = Vector3::new(u[6 * i + 3], u[6 * i + 4], u[6 * i + 5]);
            let q = UnitQuaternion::from_scaled_axis(th) * self.q0[i];
            orientation.extend(wire::quaternion_wire(&q));
        }
        v1::BeamState {
            node_count: n as u32,
            position,
            orientation,
            velocity: split(&v, 0),
            acceleration: split(&a, 0),
            angular_velocity: split(&v, 3),
            angular_acceleration: split(&a, 3),
            frame: v1::Frame::Body as i32,
            ..Default::default()
        }
    }

    fn exchange(&self, bs: v1::BeamState) -> v1::Exchange {
        v1::Exchange {
            beam_state: Some(bs),
            ..Default::default()
        }
    }

    fn saved(&self) -> Saved {
        Saved {
            model: MODEL.into(),
            node_count: self.model.node_count(),
            modes: self.omega.len(),
            current: self.state.clone(),
            previous: self.previous.clone(),
        }
    }
}

/// φᵀ·F over the free DOFs (root DOFs of φ are zero anyway).
fn dot_free(shape: &[f64], f: &[f64]) -> f64 {
    shape.iter().zip(f).map(|(a, b)| a * b).sum()
}

impl Component for LinearModal {
    fn description(&self) -> v1::NodeDescription {
        let n = self.model.node_count() as u32;
        let var = |name: &str, shape: Vec<u32>, unit: &str, description: &str| v1::Variable {
            name: name.into(),
            shape,
            frame: v1::Frame::Body as i32,
            unit: unit.into(),
            description: description.into(),
        };
        v1::NodeDescription {
            role: "structure".into(),
            model: MODEL.into(),
            version: env!("CARGO_PKG_VERSION").into(),
            protocol_version: schemas::PROTOCOL_VERSION,
            capabilities: Some(v1::Capabilities {
                can_save_state: true,
                variable_step: true,
                deterministic: true,
                can_trim: true,
            }),
            inputs: vec![var(
                "loads",
                vec![],
                "N, N*m",
                "NodalLoads from any source: [k,3] forces (N) and moments about the nodes (N*m), \
                 body or node-local frame, dead or follower (treated alike by this linear model); \
                 loads at the clamped root node 0 go to the reaction",
            )],
            outputs: vec![
                var(
                    "beam_state",
                    vec![n, 3],
                    "m",
                    "node positions [n,3] m, velocities m/s, accelerations m/s^2, angular velocities \
                     rad/s and accelerations rad/s^2, body frame",
                ),
                var(
                    "beam_state",
                    vec![n, 4],
                    "1",
                    "node orientations [n,4]: unit quaternion [w,x,y,z] of C = [x_B y_B z_B] \
                     (columns: local axes in body components)",
                ),
            ],
            host: String::new(),
            pid: std::process::id(),
            models: crate::component::MODELS.iter().map(|s| s.to_string()).collect(),
        }
    }

    fn initial_outputs(&mut self) -> Result<v1::Exchange, ComponentError> {
        let mut bs = self.beam_state();
        wire::fill_reference(&self.model, &mut bs);
        Ok(self.exchange(bs))
    }

    fn step(&mut self, req: &v1::StepRequest) -> Result<StepOutput, ComponentError> {
        let when = format!("step {}", req.step);
        if req.step == self.state.next_step {
            // a new step
        } else if req.step + 1 == self.state.next_step {
            // the last step again (a coupling iteration): start from the state before it
            match &self.previous {
                Some(p) => self.state = p.clone(),
                None => {
                    return Err(ComponentError::Invalid(format!(
                        "{when}: cannot repeat step {} (no earlier state kept)",
                        req.step
                    )))
                }
            }
        } else {
            return Err(ComponentError::Invalid(format!(
                "{when}: the structure is at step {} (expected step {} or a repeat of {})",
                self.state.next_step,
                self.state.next_step,
                self.state.next_step.saturating_sub(1)
            )));
        }
        let loads = wire::request_loads(req, self.model.node_count(), &when)?;
        let before = self.state.clone();
        if let Err(e) = self.advance(req.t + req.dt, req.dt, &loads) {
            self.state = before;
            return Err(match e {
                ComponentError::Invalid(m) => ComponentError::Invalid(format!("{when}: {m}")),
                ComponentError::Failed(m) => ComponentError::Failed(format!("{when}: {m}")),
                other => other,
            });
        }
        self.previous = Some(before);
        let bs = self.beam_state();
        let energy: f64 = (0..self.omega.len())
            .map(|i| {
                let (q, qd, w) = (self.state.q[i], self.state.qd[i], self.omega[i]);
                0.5 * (qd * qd + w * w * q * q)
            })
            .sum();
        let u = self.displacements();
        let max_u = (0..self.model.node_count())
            .map(|i| Vector3::new(u[6 * i], u[6 * i + 1], u[6 * i + 2]).norm())
            .fold(0.0, f64::max);
        Ok(StepOutput {
            outputs: self.exchange(bs),
            metrics: vec![
                ("modal_energy_J".into(), energy),
                ("max_displacement_m".into(), max_u),
            ],
            warnings: vec![],
        })
    }

    /// Static equilibrium under the inputs' loads and gravity: q_i = f_i/ω_i² (mass-normalised
    /// modes), at rest.
    fn trim(&mut self, req: &v1::StepRequest) -> Result<StepOutput, ComponentError> {
        let (_, loads) = wire::trim_loads(req, self.model.node_count(), self.state.next_step)?;
        let f = self.modal_loads(&loads);
        let nm = self.omega.len();
        self.state.q = f
            .iter()
            .zip(&self.omega)
            .map(|(f, w)| f / (w * w))
            .collect();
        self.state.qd = vec![0.0; nm];
        self.state.qdd = vec![0.0; nm];
        self.previous = None;
        Ok(self.exchange(self.beam_state()).into())
    }

    fn save_state(&self) -> Result<Vec<u8>, ComponentError> {
        serde_json::to_vec(&self.saved())
            .map_err(|e| ComponentError::Failed(format!("cannot serialise the modal state: {e}")))
    }

    fn restore_state(&mut self, data: &[u8]) -> Result<(), ComponentError> {
        let s: Saved = serde_json::from_slice(data)
            .map_err(|e| ComponentError::Invalid(format!("not a linear-modal state: {e}")))?;
        let nm = self.omega.len();
        let fits = |m: &ModalState| m.q.len() == nm && m.qd.len() == nm && m.qdd.len() == nm;
        if s.model != MODEL
            || s.node_count != self.model.node_count()
            || s.modes != nm
            || !fits(&s.current)
            || s.previous.as_ref().is_some_and(|p| !fits(p))
        {
            return Err(ComponentError::Invalid(format!(
                "the saved state is for model '{}' with {} nodes and {} modes; this one is '{MODEL}' with {} nodes and {nm} modes",
                s.model,
                s.node_count,
                s.modes,
                self.model.node_count()
            )));
        }
        self.state = s.current;
        self.previous = s.previous;
        Ok(())
    }
}
