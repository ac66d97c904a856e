//! Standalone drivers of the strain-based model (`structure-node static | modal | dynamic`):
//! a case's `[nodes.structure.config]`, `[environment].gravity` and `[run]` (`t_end`, `dt`),
//! plus the driver loads of `[nodes.structure.config.strain].loads`.

use std::io::Write;
use std::path::Path;

use nalgebra::Vector3;
use serde::Serialize;

use super::kinematics::Kinematics;
use super::loads::{Loads, NodalLoad};
use super::modal::Mode;
use super::system::StrainSystem;
use crate::case::StructureCase;
use crate::config::BeamModel;
use crate::wire;

/// Why a driver failed (file, model or solver), with the case path in the message.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct DriverError {
    pub path: String,
    pub message: String,
}

fn err(path: &str, message: impl ToString) -> DriverError {
    DriverError {
        path: path.into(),
        message: message.to_string(),
    }
}

/// The strain system of a case, its beam model and its driver loads (gravity included).
pub fn load_case(path: &Path) -> Result<(StrainSystem, BeamModel, Loads), DriverError> {
    let p = path.display().to_string();
    let case = StructureCase::load(path).map_err(|e| err(&p, e))?;
    let (sys, model) = StrainSystem::from_config(&case.config).map_err(|e| err(&p, e))?;
    let g = case.gravity;
    let mut loads = Loads {
        gravity: Vector3::new(g[0], g[1], g[2]),
        ..Default::default()
    };
    for (i, l) in sys.settings.loads.iter().enumerate() {
        if l.node >= sys.beam.node_count() {
            return Err(err(
                &p,
                format!(
                    "[strain].loads[{i}] acts at node {} but the beam has nodes 0..{}",
                    l.node,
                    sys.beam.node_count() - 1
                ),
            ));
        }
        loads.nodal.push(NodalLoad {
            node: l.node,
            force: Vector3::from(l.force),
            moment: Vector3::from(l.moment),
            frame: l.frame,
            kind: l.kind,
        });
    }
    loads.validate(&sys.beam).map_err(|e| err(&p, e))?;
    Ok((sys, model, loads))
}

/// `[run]` of a case: (t_end, dt) when given.
pub fn run_times(path: &Path) -> Result<(Option<f64>, Option<f64>), DriverError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| err(&p, e))?;
    let v: toml::Value = toml::from_str(&text).map_err(|e| err(&p, e))?;
    let run = v.get("run");
    let get = |k: &str| {
        run.and_then(|r| r.get(k))
            .and_then(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)))
    };
    Ok((get("t_end"), get("dt")))
}

#[derive(Serialize)]
struct NodeReport {
    name: String,
    position: [f64; 3],
    displacement: [f64; 3],
    orientation: [f64; 4],
}

#[derive(Serialize)]
struct StaticReport {
    model: &'static str,
    newton_iterations: usize,
    load_steps: usize,
    relative_residual: f64,
    strain_energy_j: f64,
    /// Strains per element [ε_x, κ_x, κ_y, κ_z].
    strain: Vec<[f64; 4]>,
    nodes: Vec<NodeReport>,
}

/// `structure-node static CASE --json OUT`: nonlinear static equilibrium under gravity and the
/// driver loads. Returns the strains.
pub fn run_static(path: &Path, json: Option<&Path>) -> Result<Vec<f64>, DriverError> {
    let p = path.display().to_string();
    let (sys, model, loads) = load_case(path)?;
    let sol = sys.solve_static(&loads, None).map_err(|e| err(&p, e))?;
    let poses = Kinematics::node_poses(&sys.beam, &sol.strain);
    println!(
        "{p}: static equilibrium (strain-based) in {} Newton iterations over {} load steps, relative residual {:.2e}",
        sol.iterations, sol.load_steps, sol.residual
    );
    println!(
        "{:>5} {:>24} {:>11} {:>11} {:>11}",
        "node", "name", "dx (m)", "dy (m)", "dz (m)"
    );
    let mut nodes = Vec::with_capacity(poses.len());
    for (i, pose) in poses.iter().enumerate() {
        let d = pose.position - model.nodes[i];
        let free_end = !model.parent.contains(&Some(i));
        if free_end {
            println!(
                "{i:>5} {:>24} {:>11.5} {:>11.5} {:>11.5}",
                model.node_names[i], d.x, d.y, d.z
            );
        }
        nodes.push(NodeReport {
            name: model.node_names[i].clone(),
            position: pose.position.into(),
            displacement: d.into(),
            orientation: wire::quaternion_of(&pose.frame),
        });
    }
    if let Some(out) = json {
        let report = StaticReport {
            model: super::component::MODEL,
            newton_iterations: sol.iterations,
            load_steps: sol.load_steps,
            relative_residual: sol.residual,
            strain_energy_j: sys.beam.strain_energy(&sol.strain),
            strain: sol
                .strain
                .chunks(4)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect(),
            nodes,
        };
        write_json(out, &report)?;
    }
    Ok(sol.strain)
}

fn write_json<T: Serialize>(out: &Path, value: &T) -> Result<(), DriverError> {
    let o = out.display().to_string();
    let text = serde_json::to_string_pretty(value).map_err(|e| err(&o, e))?;
    std::fs::write(out, text).map_err(|e| err(&o, format!("cannot write: {e}")))
}

#[derive(Serialize)]
struct ModeJson {
    frequency_hz: f64,
    omega_rad_s: f64,
    #[serde(rename = "type")]
    mode_type: &'static str,
    /// Strain-energy fractions [extension, torsion, out-of-plane, in-plane].
    energy: [f64; 4],
    /// Mass-normalised nodal displacements and rotations, body frame.
    displacement: Vec<[f64; 3]>,
    rotation: Vec<[f64; 3]>,
}

#[derive(Serialize)]
struct ModalJson {
    model: &'static str,
    about: &'static str,
    normalisation: &'static str,
    modes: Vec<ModeJson>,
}

/// Dominant strain energy of a mode: "extension", "torsion", "bending" (out-of-plane) or "in-plane".
pub fn mode_type(m: &Mode) -> &'static str {
    let names = ["extension", "torsion", "bending", "in-plane"];
    let i = (0..4)
        .max_by(|&a, &b| m.energy_fraction[a].total_cmp(&m.energy_fraction[b]))
        .unwrap_or(2);
    names[i]
}

/// `structure-node modal CASE [--about static]` for the strain-based model.
pub fn run_modal(
    path: &Path,
    about_static: bool,
    count: Option<usize>,
    json: Option<&Path>,
) -> Result<(), DriverError> {
    let p = path.display().to_string();
    let (sys, _, loads) = load_case(path)?;
    let count = count.unwrap_or(10);
    let (eps, about, tangent_loads) = if about_static {
        let sol = sys.solve_static(&loads, None).map_err(|e| err(&p, e))?;
        (sol.strain, "static equilibrium", Some(&loads))
    } else {
        (vec![0.0; sys.dof()], "undeformed", None)
    };
    let modes = sys
        .modes(&eps, tangent_loads, count)
        .map_err(|e| err(&p, e))?;
    println!(
        "{p}: {} modes (strain-based, clamped, about the {about} state)",
        modes.len()
    );
    println!("{:>4} {:>12} {:>12}  type", "mode", "f (Hz)", "ω (rad/s)");
    for (i, m) in modes.iter().enumerate() {
        println!(
            "{:>4} {:>12.5} {:>12.5}  {}",
            i + 1,
            m.frequency_hz,
            m.omega,
            mode_type(m)
        );
    }
    if let Some(out) = json {
        let report = ModalJson {
            model: super::component::MODEL,
            about,
            normalisation: "mass (phi^T M phi = 1)",
            modes: modes
                .iter()
                .map(|m| ModeJson {
                    frequency_hz: m.frequency_hz,
                    omega_rad_s: m.omega,
                    mode_type: mode_type(m),
                    energy: m.energy_fraction,
                    displacement: m.displacement.iter().map(|v| (*v).into()).collect(),
                    rotation: m.rotation.iter().map(|v| (*v).into()).collect(),
                })
                .collect(),
        };
        write_json(out, &report)?;
    }
    Ok(())
}

#[derive(Serialize)]
struct DynamicLine<'a> {
    t: f64,
    newton_iterations: usize,
    kinetic_energy_j: f64,
    strain_energy_j: f64,
    /// Positions of the free-end nodes (tips), body frame.
    tips: &'a [(usize, [f64; 3])],
}

/// `structure-node dynamic CASE --out FILE`: nonlinear dynamics from rest, undeformed, under
/// gravity and the driver loads applied as a step at t0 = 0; one JSON object per step (time,
/// Newton iterations, energies, tip positions) in FILE (JSON lines).
pub fn run_dynamic(
    path: &Path,
    out: &Path,
    t_end: Option<f64>,
    dt: Option<f64>,
) -> Result<(), DriverError> {
    let p = path.display().to_string();
    let (sys, model, loads) = load_case(path)?;
    let (case_t_end, case_dt) = run_times(path)?;
    let t_end = t_end
        .or(case_t_end)
        .ok_or_else(|| err(&p, "no t_end: give --t-end or [run].t_end"))?;
    let dt = dt
        .or(case_dt)
        .ok_or_else(|| err(&p, "no dt: give --dt or [run].dt"))?;
    if !(dt > 0.0 && t_end > 0.0 && dt.is_finite() && t_end.is_finite()) {
        return Err(err(
            &p,
            format!("t_end = {t_end}, dt = {dt} must be positive"),
        ));
    }
    let steps = (t_end / dt).round() as u64;
    let n = sys.dof();
    let mut state = sys
        .initial_state(0.0, vec![0.0; n], vec![0.0; n], &loads)
        .map_err(|e| err(&p, e))?;
    let tips: Vec<usize> = (1..model.node_count())
        .filter(|&i| !model.parent.contains(&Some(i)))
        .collect();
    let o = out.display().to_string();
    if out.extension().is_some_and(|e| e == "mcap") {
        return dynamic_to_mcap(path, out, &sys, &model, &loads, state, steps, dt);
    }
    let file = std::fs::File::create(out).map_err(|e| err(&o, format!("cannot create: {e}")))?;
    let mut w = std::io::BufWriter::new(file);
    let started = std::time::Instant::now();
    let mut total_iter = 0;
    for k in 1..=steps {
        let (next, rep) = sys
            .step(&state, &loads, dt)
            .map_err(|e| err(&p, format!("step {k}: {e}")))?;
        state = next;
        state.time = k as f64 * dt;
        total_iter += rep.iterations;
        let poses = Kinematics::node_poses(&sys.beam, &state.strain);
        let tip_pos: Vec<(usize, [f64; 3])> = tips
            .iter()
            .map(|&i| (i, poses[i].position.into()))
            .collect();
        let (kin_e, strain_e) = sys.energy(&state.strain, &state.rate);
        let line = DynamicLine {
            t: state.time,
            newton_iterations: rep.iterations,
            kinetic_energy_j: kin_e,
            strain_energy_j: strain_e,
            tips: &tip_pos,
        };
        let text = serde_json::to_string(&line).map_err(|e| err(&o, e))?;
        writeln!(w, "{text}").map_err(|e| err(&o, e))?;
    }
    w.flush().map_err(|e| err(&o, e))?;
    println!(
        "{p}: {steps} steps of {dt} s (strain-based, Newmark) in {:.2} s wall, {total_iter} Newton iterations; history in {o} (JSON lines)",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Beam state of the strain model's current configuration (positions and orientations; the
/// driver does not recover velocities).
fn beam_state(sys: &StrainSystem, model: &BeamModel, strain: &[f64]) -> schemas::v1::BeamState {
    let poses = Kinematics::node_poses(&sys.beam, strain);
    schemas::v1::BeamState {
        node_count: model.node_count() as u32,
        position: poses
            .iter()
            .flat_map(|p| [p.position.x, p.position.y, p.position.z])
            .collect(),
        orientation: poses
            .iter()
            .flat_map(|p| wire::quaternion_of(&p.frame))
            .collect(),
        frame: schemas::v1::Frame::Body as i32,
        ..Default::default()
    }
}

/// `structure-node dynamic CASE --out FILE.mcap`: the history as a Slipstream recording, read by
/// `slipstream info` and `slipstream export`: the configure reply (initial state, topology,
/// undeformed geometry) and one `structure/step/reply` per step (state at t_{k+1}, logged at t_k, as
/// in a coupled run), with the Newton iterations and energies as diagnostics.
#[allow(clippy::too_many_arguments)]
fn dynamic_to_mcap(
    path: &Path,
    out: &Path,
    sys: &StrainSystem,
    model: &BeamModel,
    loads: &Loads,
    mut state: super::dynamics::DynamicState,
    steps: u64,
    dt: f64,
) -> Result<(), DriverError> {
    use schemas::v1;
    let p = path.display().to_string();
    let o = out.display().to_string();
    let case_text = std::fs::read_to_string(path).map_err(|e| err(&p, e))?;
    let mut rec = recordings::Recorder::create(out).map_err(|e| err(&o, e))?;
    let mut meta = std::collections::BTreeMap::new();
    meta.insert("run_id".to_string(), "structure-node-dynamic".to_string());
    meta.insert("case".to_string(), case_text);
    meta.insert("case_path".to_string(), p.clone());
    meta.insert(
        "protocol_version".to_string(),
        schemas::PROTOCOL_VERSION.to_string(),
    );
    meta.insert(
        "node.structure.model".to_string(),
        "strain-based".to_string(),
    );
    meta.insert(
        "node.structure.version".to_string(),
        env!("CARGO_PKG_VERSION").to_string(),
    );
    meta.insert("dt".to_string(), format!("{dt:e}"));
    meta.insert("steps".to_string(), steps.to_string());
    rec.metadata(recordings::RUN_METADATA, meta)
        .map_err(|e| err(&o, e))?;
    let mut initial = beam_state(sys, model, &state.strain);
    wire::fill_reference(model, &mut initial);
    let configure = v1::ConfigureReply {
        status: v1::Status::Ok as i32,
        outputs: Some(v1::Exchange {
            beam_state: Some(initial),
            ..Default::default()
        }),
        ..Default::default()
    };
    rec.write("structure/configure/reply", 0.0, &configure)
        .map_err(|e| err(&o, e))?;
    let started = std::time::Instant::now();
    for k in 1..=steps {
        let (next, report) = sys
            .step(&state, loads, dt)
            .map_err(|e| err(&p, format!("step {k}: {e}")))?;
        state = next;
        state.time = k as f64 * dt;
        let (kinetic, strain_energy) = sys.energy(&state.strain, &state.rate);
        let reply = v1::StepReply {
            status: v1::Status::Ok as i32,
            run_id: "structure-node-dynamic".into(),
            step: k - 1,
            outputs: Some(v1::Exchange {
                beam_state: Some(beam_state(sys, model, &state.strain)),
                ..Default::default()
            }),
            diagnostics: Some(v1::Diagnostics {
                wall_time_s: 0.0,
                metrics: [
                    ("newton_iterations".to_string(), report.iterations as f64),
                    ("kinetic_energy_j".to_string(), kinetic),
                    ("strain_energy_j".to_string(), strain_energy),
                ]
                .into_iter()
                .collect(),
                warnings: Vec::new(),
            }),
            ..Default::default()
        };
        rec.write("structure/step/reply", (k - 1) as f64 * dt, &reply)
            .map_err(|e| err(&o, e))?;
    }
    rec.finish().map_err(|e| err(&o, e))?;
    println!(
        "{p}: {steps} steps of {dt} s (strain-based, Newmark) in {:.2} s wall; recording {o}",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
