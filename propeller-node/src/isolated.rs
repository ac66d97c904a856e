//! The isolated-propeller driver: one propeller on a fixed hub in a uniform stream, stepped
//! until its wake is developed, for C_T, C_P and η versus J, the sectional loads, the
//! momentum-theory check and the convergence study.

use crate::error::{config_err, PropellerError};
use crate::files::CaseFiles;
use crate::kinematics::{node_motions, Reference, V3};
use crate::ll_vvp::{LlVvp, LlVvpConfig};
use crate::table::Table1;
use crate::vpm::particles::Particles;
use schemas::v1;
use serde::{Deserialize, Serialize};

/// `[isolated]`: settings of the driver.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct IsolatedSettings {
    /// Air density, kg/m³.
    #[serde(default = "rho")]
    pub air_density: f64,
    /// Advance ratios J = V/(nD) to run.
    pub advance_ratios: Vec<f64>,
    /// Simulated revolutions per J, and the last revolutions averaged.
    #[serde(default = "revs")]
    pub revolutions: f64,
    #[serde(default = "avg")]
    pub average_revolutions: f64,
    /// Structural steps per revolution (each split into the model's `substeps`).
    #[serde(default = "spr")]
    pub steps_per_revolution: u32,
    /// CSV with J, CT, CP to print beside the results.
    #[serde(default)]
    pub reference_file: Option<String>,
    /// J of the convergence study.
    #[serde(default = "conv_j")]
    pub convergence_j: f64,
}
fn rho() -> f64 {
    1.225
}
fn revs() -> f64 {
    6.0
}
fn avg() -> f64 {
    2.0
}
fn spr() -> u32 {
    10
}
fn conv_j() -> f64 {
    0.45
}

/// One section's loads at the end of a run.
#[derive(Debug, Clone, Serialize)]
pub struct SectionOut {
    pub r: f64,
    pub chord: f64,
    pub alpha_deg: f64,
    pub re: f64,
    pub cl: f64,
    pub cd: f64,
    pub gamma: f64,
    pub speed: f64,
}

/// Result at one J.
#[derive(Debug, Clone, Serialize)]
pub struct PointOut {
    pub j: f64,
    pub speed: f64,
    pub thrust: f64,
    pub torque: f64,
    pub ct: f64,
    pub cp: f64,
    pub eta: f64,
    pub ct_ref: Option<f64>,
    pub cp_ref: Option<f64>,
    pub particles: usize,
    /// Disc-averaged axial induced velocity, m/s.
    pub induced_velocity: f64,
    /// 2ρA·w(V + w) with the disc-averaged w (diagnostic: sensitive to the near wake).
    pub disc_momentum_thrust: f64,
    /// Momentum flux ρ∫(V + w)w dA through a plane 3R downstream.
    pub momentum_thrust: f64,
    pub min_sigma_over_h: f64,
    pub sections: Vec<SectionOut>,
    pub warnings: Vec<String>,
}

/// A parsed isolated case.
#[derive(Debug, Clone)]
pub struct IsolatedCase {
    pub settings: IsolatedSettings,
    pub model: LlVvpConfig,
    pub files: CaseFiles,
}

#[derive(Deserialize)]
struct CaseFile {
    isolated: IsolatedSettings,
    nodes: Nodes,
}
#[derive(Deserialize)]
struct Nodes {
    propeller: NodeTable,
}
#[derive(Deserialize)]
struct NodeTable {
    model: String,
    config: toml::Value,
}

fn collect_files(v: &toml::Value, out: &mut Vec<String>) {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                if let (true, toml::Value::String(s)) = (k.ends_with("_file"), x) {
                    out.push(s.clone());
                } else {
                    collect_files(x, out);
                }
            }
        }
        toml::Value::Array(a) => a.iter().for_each(|x| collect_files(x, out)),
        _ => {}
    }
}

impl IsolatedCase {
    /// Read a case file and the files it names (relative to it).
    pub fn read(path: &std::path::Path) -> Result<IsolatedCase, PropellerError> {
        let text = std::fs::read_to_string(path).map_err(|e| PropellerError::File {
            path: path.display().to_string(),
            msg: e.to_string(),
        })?;
        let case: CaseFile = toml::from_str(&text).map_err(|e| PropellerError::File {
            path: path.display().to_string(),
            msg: e.to_string(),
        })?;
        if case.nodes.propeller.model != "ll-vvp" {
            return Err(config_err("the isolated driver runs `model = \"ll-vvp\"`"));
        }
        let mut names = Vec::new();
        collect_files(&case.nodes.propeller.config, &mut names);
        if let Some(r) = &case.isolated.reference_file {
            names.push(r.clone());
        }
        let dir = path.parent().unwrap_or(std::path::Path::new("."));
        let mut files = CaseFiles::default();
        for n in names {
            let content = std::fs::read(dir.join(&n)).map_err(|e| PropellerError::File {
                path: dir.join(&n).display().to_string(),
                msg: e.to_string(),
            })?;
            files.insert(n, content);
        }
        let model: LlVvpConfig = case
            .nodes
            .propeller
            .config
            .try_into()
            .map_err(|e: toml::de::Error| config_err(e.to_string()))?;
        Ok(IsolatedCase {
            settings: case.isolated,
            model,
            files,
        })
    }
}

/// A one-node beam at the origin (the hub's attachment node 0).
pub fn single_node_beam() -> v1::BeamState {
    v1::BeamState {
        node_count: 1,
        position: vec![0.0; 3],
        orientation: vec![1.0, 0.0, 0.0, 0.0],
        velocity: vec![0.0; 3],
        acceleration: vec![0.0; 3],
        angular_velocity: vec![0.0; 3],
        angular_acceleration: vec![0.0; 3],
        frame: v1::Frame::Body as i32,
        node_name: vec![],
        parent: vec![-1],
        undeformed_position: vec![0.0; 3],
        undeformed_orientation: vec![1.0, 0.0, 0.0, 0.0],
    }
}

/// Run the first propeller of `model` at advance ratio `j`.
pub fn run_point(
    model_cfg: &LlVvpConfig,
    files: &CaseFiles,
    s: &IsolatedSettings,
    j: f64,
) -> Result<PointOut, PropellerError> {
    let bs = single_node_beam();
    let reference = Reference::from_beam_state(&bs)?;
    let nodes = node_motions(&bs)?;
    let p = model_cfg
        .propellers
        .first()
        .ok_or_else(|| config_err("no propeller"))?;
    let n = p.rpm / 60.0;
    let d = p.diameter;
    let speed = j * n * d;
    let mut cfg = model_cfg.clone();
    cfg.propellers.truncate(1);
    // Freestream: the air comes against the thrust axis.
    let axis = V3::from(p.axis).normalize();
    let mut model = LlVvp::new(&cfg, files, reference, s.air_density, -speed * axis, 0.0)?;
    let dt = 1.0 / (n * s.steps_per_revolution as f64);
    let steps = (s.revolutions * s.steps_per_revolution as f64).round() as u64;
    let avg_steps =
        ((s.average_revolutions * s.steps_per_revolution as f64).round() as u64).clamp(1, steps);
    let mut warnings = Vec::new();
    let (mut t_sum, mut q_sum) = (0.0, 0.0);
    let mut min_overlap = f64::INFINITY;
    let lattice = Particles::default();
    for k in 0..steps {
        let (hubs, diag) = model.step(k as f64 * dt, dt, k, &nodes, &lattice, &mut warnings)?;
        min_overlap = min_overlap.min(diag.min_overlap);
        if k >= steps - avg_steps {
            t_sum += hubs[0].thrust;
            q_sum += hubs[0].torque;
        }
    }
    let thrust = t_sum / avg_steps as f64;
    let torque = q_sum / avg_steps as f64;
    let ct = thrust / (s.air_density * n * n * d.powi(4));
    let cp = 2.0 * std::f64::consts::PI * torque / (s.air_density * n * n * d.powi(5));
    let rot = &model.rotors[0];
    let sections = model.state.rotors[0]
        .sections
        .iter()
        .zip(rot.stations.iter().cycle())
        .take(rot.stations.len())
        .map(|(sl, st)| SectionOut {
            r: st.r,
            chord: st.chord,
            alpha_deg: sl.alpha.to_degrees(),
            re: sl.re,
            cl: sl.coef.cl,
            cd: sl.coef.cd,
            gamma: sl.gamma,
            speed: sl.speed,
        })
        .collect();
    // Disc-averaged induced velocity: annulus r_hub..R, 24 azimuths × 12 radii, area-weighted.
    let r0 = rot.edges[0];
    let r1 = rot.edges[rot.edges.len() - 1];
    let (y0, z0) = (rot.y0, rot.z0);
    let mut pts = Vec::new();
    let mut wts = Vec::new();
    let (nr, na) = (12, 24);
    for i in 0..nr {
        let r = r0 + (i as f64 + 0.5) / nr as f64 * (r1 - r0);
        for a in 0..na {
            let th = (a as f64 + 0.25) / na as f64 * 2.0 * std::f64::consts::PI;
            let x = r * (th.cos() * y0 + th.sin() * z0);
            pts.push([x.x, x.y, x.z]);
            wts.push(r);
        }
    }
    let t_end = steps as f64 * dt;
    let u = model.induced_velocity(t_end, &nodes, &pts)?;
    let wsum: f64 = wts.iter().sum();
    let w = u
        .iter()
        .zip(&wts)
        .map(|(u, wt)| -u.dot(&axis) * wt)
        .sum::<f64>()
        / wsum;
    let area = std::f64::consts::PI * (r1 * r1 - r0 * r0);
    let disc_momentum_thrust = 2.0 * s.air_density * area * w * (speed + w);
    // Momentum flux through a plane 3R downstream (0 ≤ r ≤ 1.3R): T = ρ∫(V + w)·w dA, w the
    // axial induced velocity (actuator-disc momentum theory with the far-wake velocity; pressure
    // taken as recovered, swirl neglected).
    let (nr2, na2) = (26, 24);
    let x_plane = 3.0 * r1;
    let mut pts2 = Vec::new();
    let mut da = Vec::new();
    for i in 0..nr2 {
        let r = (i as f64 + 0.5) / nr2 as f64 * 1.3 * r1;
        for a in 0..na2 {
            let th = a as f64 / na2 as f64 * 2.0 * std::f64::consts::PI;
            let x = -x_plane * axis + r * (th.cos() * y0 + th.sin() * z0);
            pts2.push([x.x, x.y, x.z]);
            da.push(r * (1.3 * r1 / nr2 as f64) * (2.0 * std::f64::consts::PI / na2 as f64));
        }
    }
    let u2 = model.induced_velocity(t_end, &nodes, &pts2)?;
    let momentum_thrust: f64 = u2
        .iter()
        .zip(&da)
        .map(|(u, a)| {
            let w = -u.dot(&axis);
            s.air_density * (speed + w) * w * a
        })
        .sum();
    let (ct_ref, cp_ref) = match &s.reference_file {
        Some(f) => (
            Some(Table1::from_csv(files, f, &["j"], &["ct"])?.at(j)),
            Some(Table1::from_csv(files, f, &["j"], &["cp"])?.at(j)),
        ),
        None => (None, None),
    };
    Ok(PointOut {
        j,
        speed,
        thrust,
        torque,
        ct,
        cp,
        eta: if cp > 0.0 { j * ct / cp } else { 0.0 },
        ct_ref,
        cp_ref,
        particles: model.state.particles.len(),
        induced_velocity: w,
        disc_momentum_thrust,
        momentum_thrust,
        min_sigma_over_h: min_overlap,
        sections,
        warnings,
    })
}

/// One row of the convergence study.
#[derive(Debug, Clone, Serialize)]
pub struct ConvergenceRow {
    pub what: String,
    pub factor: u32,
    pub ct: f64,
    pub cp: f64,
    pub particles: usize,
    pub seconds: f64,
    /// Why the run failed (e.g. particles blew up), if it did.
    pub error: Option<String>,
}

/// Time step, core size and sections each refined 2× and 4× from the case's settings, at J.
pub fn convergence(case: &IsolatedCase) -> Result<Vec<ConvergenceRow>, PropellerError> {
    let mut rows = Vec::new();
    let j = case.settings.convergence_j;
    let mut run =
        |what: &str, f: u32, cfg: LlVvpConfig, s: IsolatedSettings| -> Result<(), PropellerError> {
            let t = std::time::Instant::now();
            let row = match run_point(&cfg, &case.files, &s, j) {
                Ok(p) => ConvergenceRow {
                    what: what.into(),
                    factor: f,
                    ct: p.ct,
                    cp: p.cp,
                    particles: p.particles,
                    seconds: t.elapsed().as_secs_f64(),
                    error: None,
                },
                Err(e) => ConvergenceRow {
                    what: what.into(),
                    factor: f,
                    ct: f64::NAN,
                    cp: f64::NAN,
                    particles: 0,
                    seconds: t.elapsed().as_secs_f64(),
                    error: Some(e.to_string()),
                },
            };
            eprintln!(
                "  {:10} x{} CT {:.5} CP {:.5} N {:6} ({:.1} s) {}",
                row.what,
                row.factor,
                row.ct,
                row.cp,
                row.particles,
                row.seconds,
                row.error.as_deref().unwrap_or("")
            );
            rows.push(row);
            Ok(())
        };
    run("base", 1, case.model.clone(), case.settings.clone())?;
    for f in [2u32, 4] {
        let mut s = case.settings.clone();
        s.steps_per_revolution *= f;
        run("time step", f, case.model.clone(), s)?;
        let mut c = case.model.clone();
        c.core_radius /= f as f64;
        run("core size", f, c, case.settings.clone())?;
        let mut c = case.model.clone();
        for p in &mut c.propellers {
            p.segments *= f;
        }
        run("sections", f, c, case.settings.clone())?;
    }
    Ok(rows)
}
