//! `structure-node`: standalone drivers of the model, and `serve` to join a run over Zenoh.

use anyhow::Context;
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use structure_node::case::{ModalReport, StructureCase};

#[derive(Parser)]
#[command(name = "structure-node", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Join a co-simulation run over Zenoh.
    Serve(runtime::ServeArgs),
    /// Natural modes of the clamped, undeformed structure of a case.
    Modal {
        /// Case file (reads `[nodes.structure]`).
        case: PathBuf,
        /// Write the modes (frequencies, types, shapes) as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Number of modes (default: the config's `modes`).
        #[arg(long)]
        modes: Option<usize>,
        /// Model to compute the modes with (default: the case's model). `linear-modal` uses the
        /// linear finite-element beam of the same beam data.
        #[arg(long)]
        model: Option<String>,
        /// Linearise about this state: `undeformed` (default) or `static` (the nonlinear static
        /// equilibrium under gravity and the driver loads; strain-based model only).
        #[arg(long, default_value = "undeformed")]
        about: String,
    },
    /// Nonlinear static equilibrium (strain-based model) under the case's gravity and the
    /// driver loads of `[nodes.structure.config.strain].loads`.
    Static {
        /// Case file (reads `[nodes.structure]` and `[environment].gravity`).
        case: PathBuf,
        /// Write strains, node positions, displacements and orientations as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Nonlinear dynamics (strain-based model) from rest, undeformed, with gravity and the
    /// driver loads applied as a step at t = 0. Writes JSON lines (time, Newton iterations,
    /// energies, free-end positions), one per step.
    Dynamic {
        /// Case file (reads `[nodes.structure]`, `[environment].gravity` and `[run]`).
        case: PathBuf,
        /// Output file: a Slipstream MCAP recording if it ends in `.mcap`, else JSON lines.
        #[arg(long)]
        out: PathBuf,
        /// End time, s (default `[run].t_end`).
        #[arg(long)]
        t_end: Option<f64>,
        /// Time step, s (default `[run].dt`).
        #[arg(long)]
        dt: Option<f64>,
    },
}

fn modal(
    case_path: &Path,
    json: Option<&Path>,
    modes: Option<usize>,
    model: Option<&str>,
    about: &str,
) -> anyhow::Result<()> {
    let case = StructureCase::load(case_path)?;
    let model = model.unwrap_or(&case.model);
    let about_static = match about {
        "undeformed" => false,
        "static" => true,
        other => anyhow::bail!("--about {other}: use `undeformed` or `static`"),
    };
    if model == structure_node::strain::component::MODEL {
        let count = Some(modes.unwrap_or(case.config.modes));
        structure_node::strain::driver::run_modal(case_path, about_static, count, json)?;
        return Ok(());
    }
    if about_static {
        anyhow::bail!(
            "--about static needs the strain-based model (the linear model has no deformed state)"
        );
    }
    let count = modes.unwrap_or(case.config.modes);
    let path = case_path.display().to_string();
    let modes = match model {
        "linear-modal" => {
            let beam = case.linear_beam(&path)?;
            beam.modes(count)
                .with_context(|| format!("{path}: modal analysis"))?
        }
        other => anyhow::bail!("{path}: unknown structure model '{other}'"),
    };
    let nodes = case
        .linear_beam(&path)
        .map(|b| b.model.node_count())
        .unwrap_or(0);
    println!(
        "{path}: {} modes ({model}, clamped, undeformed)",
        modes.len()
    );
    println!("{:>4} {:>12} {:>12}  type", "mode", "f (Hz)", "ω (rad/s)");
    for (i, m) in modes.iter().enumerate() {
        println!(
            "{:>4} {:>12.5} {:>12.5}  {}",
            i + 1,
            m.frequency_hz(),
            m.omega,
            m.mode_type().label()
        );
    }
    if let Some(out) = json {
        let report = ModalReport::new(model, nodes, &modes);
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(out, text).with_context(|| format!("cannot write {}", out.display()))?;
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Serve(args) => runtime::serve(&args, &structure_node::component::Factory),
        Command::Modal {
            case,
            json,
            modes,
            model,
            about,
        } => modal(&case, json.as_deref(), modes, model.as_deref(), &about),
        Command::Static { case, json } => {
            structure_node::strain::driver::run_static(&case, json.as_deref())?;
            Ok(())
        }
        Command::Dynamic {
            case,
            out,
            t_end,
            dt,
        } => Ok(structure_node::strain::driver::run_dynamic(
            &case, &out, t_end, dt,
        )?),
    }
}
