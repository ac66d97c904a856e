//! `aero-node`: standalone drivers of the model, and `serve` to join a run over Zenoh.

use aero_node::component::{lookup_text, Factory};
use aero_node::config::AeroConfig;
use aero_node::driver::DriverCase;
use aero_node::strip::StripModel;
use aero_node::uvlm::UvlmModel;
use anyhow::Context;
use clap::{Parser, Subcommand};
use nalgebra::Vector3;
use schemas::component::ComponentFactory;
use schemas::v1;
use std::io::Write;
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "aero-node", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Join a co-simulation run over Zenoh.
    Serve(runtime::ServeArgs),
    /// Steady solution of the rigid, undeformed geometry: total and sectional c_l, c_d, c_m.
    Steady {
        /// Case file (needs [flow], [nodes.aero] and [aero_driver]).
        case: PathBuf,
        /// Write the results as JSON here (otherwise a summary is printed).
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Unsteady run with the case's prescribed rigid motion ([aero_driver] motion), through the
    /// same component the bus uses. Writes CSV: t and total force / moment about the origin.
    Unsteady {
        case: PathBuf,
        /// Output CSV file.
        #[arg(long)]
        out: PathBuf,
    },
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Serve(args) => runtime::serve(&args, &Factory),
        Command::Steady { case, json } => steady(&case, json.as_deref()),
        Command::Unsteady { case, out } => unsteady(&case, &out),
    }
}

fn steady(case: &std::path::Path, json: Option<&std::path::Path>) -> anyhow::Result<()> {
    let c = DriverCase::read(case).with_context(|| format!("reading case {}", case.display()))?;
    let cfg = AeroConfig::from_toml(&c.config_toml).context("[nodes.aero.config]")?;
    let files = c.files.clone();
    let text = |p: &str| lookup_text(&files, p);
    let rest = aero_node::beam::BeamMotion::at_rest(&c.geometry);
    let q = 0.5 * c.air_density * c.freestream.norm_squared();
    let d = c.freestream.normalize();
    let lift_dir = Vector3::new(-d.z, 0.0, d.x).normalize();
    let mut surfaces = vec![];
    let (force, moment, area, cref) = match c.model.as_str() {
        "uvlm" => {
            let dt = if c.dt > 0.0 { c.dt } else { 1e-3 };
            let mut m = UvlmModel::new(
                &cfg,
                c.geometry.clone(),
                c.freestream,
                c.air_density,
                dt,
                &text,
            )?;
            let r = m.steady(&rest)?;
            let (f, mo) = r.loads.resultant(&rest.position, &Vector3::zeros());
            let mut area = 0.0;
            let mut cref: f64 = 0.0;
            for (s, cols) in r.columns.iter().enumerate() {
                let a: f64 = cols.iter().map(|k| k.chord * k.width).sum();
                area += a;
                cref = cref.max(cols.iter().map(|k| k.chord).fold(0.0, f64::max));
                surfaces.push(serde_json::json!({
                    "name": m.lattices[s].name,
                    "area": a,
                    "sections": cols.iter().map(|k| serde_json::json!({
                        "point": k.point, "chord": k.chord, "width": k.width,
                        "cl": k.cl, "cd": k.cd_induced + k.cd_profile,
                        "cd_induced": k.cd_induced, "cd_profile": k.cd_profile, "cm": k.cm,
                    })).collect::<Vec<_>>(),
                }));
            }
            (f, mo, area, cref)
        }
        "strip" => {
            let m = StripModel::new(&cfg, c.geometry.clone(), c.freestream, c.air_density, &text)?;
            let r = m.evaluate(&rest, 0.0);
            let (f, mo) = r.loads.resultant(&rest.position, &Vector3::zeros());
            let mut area = 0.0;
            let mut cref: f64 = 0.0;
            for (s, secs) in r.sections.iter().enumerate() {
                let a: f64 = secs.iter().map(|k| k.chord * k.width).sum();
                area += a;
                cref = cref.max(secs.iter().map(|k| k.chord).fold(0.0, f64::max));
                surfaces.push(serde_json::json!({
                    "name": m.surfaces[s].name,
                    "area": a,
                    "sections": secs.iter().map(|k| serde_json::json!({
                        "point": [k.quarter_chord.x, k.quarter_chord.y, k.quarter_chord.z],
                        "chord": k.chord, "width": k.width, "alpha_deg": k.alpha.to_degrees(),
                        "cl": k.cl, "cd": k.cd, "cm": k.cm,
                    })).collect::<Vec<_>>(),
                }));
            }
            (f, mo, area, cref)
        }
        other => anyhow::bail!("unknown aero model `{other}` in {}", case.display()),
    };
    let cl = force.dot(&lift_dir) / (q * area);
    let cd = force.dot(&d) / (q * area);
    let cm = moment.y / (q * area * cref);
    let out = serde_json::json!({
        "case": case.display().to_string(),
        "model": c.model,
        "reference": { "area": area, "chord": cref, "dynamic_pressure": q, "moment_point": [0.0, 0.0, 0.0] },
        "total": { "force": [force.x, force.y, force.z], "moment": [moment.x, moment.y, moment.z], "CL": cl, "CD": cd, "Cm": cm },
        "surfaces": surfaces,
    });
    println!("{}: {} model, S = {area:.4} m², C_L = {cl:.5}, C_D = {cd:.6}, C_m = {cm:.5} (about the origin, c_ref = {cref} m)", case.display(), c.model);
    if let Some(p) = json {
        std::fs::write(p, serde_json::to_string_pretty(&out)?)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

fn unsteady(case: &std::path::Path, out: &std::path::Path) -> anyhow::Result<()> {
    let c = DriverCase::read(case).with_context(|| format!("reading case {}", case.display()))?;
    anyhow::ensure!(
        c.dt > 0.0 && c.steps > 0,
        "{}: [run] needs dt > 0 and steps > 0",
        case.display()
    );
    let req = v1::ConfigureRequest {
        run_id: "driver".into(),
        role: "aero".into(),
        model: c.model.clone(),
        config_toml: c.config_toml.clone(),
        files: c
            .files
            .iter()
            .map(|(p, b)| v1::CaseFile {
                path: p.clone(),
                content: b.clone(),
            })
            .collect(),
        t0: 0.0,
        dt: c.dt,
        steps: c.steps,
        gravity: vec![0.0; 3],
        freestream: vec![c.freestream.x, c.freestream.y, c.freestream.z],
        air_density: c.air_density,
        initial_inputs: Some(v1::Exchange {
            beam_state: Some(c.geometry.to_wire()),
            ..Default::default()
        }),
        lockstep: false,
    };
    let mut comp = Factory
        .configure(&req)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    comp.initial_outputs().map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(out).with_context(|| format!("creating {}", out.display()))?,
    );
    writeln!(f, "step,t,fx,fy,fz,mx,my,mz")?;
    for k in 0..c.steps {
        let t = k as f64 * c.dt;
        let m = c.driver.motion.at(&c.geometry, t);
        let r = comp
            .step(&v1::StepRequest {
                run_id: "driver".into(),
                step: k,
                t,
                dt: c.dt,
                iteration: 0,
                inputs: Some(v1::Exchange {
                    beam_state: Some(m.to_wire()),
                    ..Default::default()
                }),
            })
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        for w in &r.warnings {
            eprintln!("warning: {w}");
        }
        let l = &r.outputs.loads[0];
        let (mut fs, mut ms) = (Vector3::zeros(), Vector3::zeros());
        for i in 0..l.node.len() {
            let fi = Vector3::new(l.force[3 * i], l.force[3 * i + 1], l.force[3 * i + 2]);
            let mi = Vector3::new(l.moment[3 * i], l.moment[3 * i + 1], l.moment[3 * i + 2]);
            fs += fi;
            ms += mi + m.position[l.node[i] as usize].cross(&fi);
        }
        writeln!(
            f,
            "{k},{t},{},{},{},{},{},{}",
            fs.x, fs.y, fs.z, ms.x, ms.y, ms.z
        )?;
    }
    println!(
        "{}: {} steps written to {}",
        case.display(),
        c.steps,
        out.display()
    );
    Ok(())
}
