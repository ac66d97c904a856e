//! `structure-node`: standalone drivers of the model, and `serve` to join a run over Zenoh.

use anyhow::Context;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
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
    },
}

fn modal(
    case_path: &PathBuf,
    json: Option<&PathBuf>,
    modes: Option<usize>,
    model: Option<&str>,
) -> anyhow::Result<()> {
    let case = StructureCase::load(case_path)?;
    let model = model.unwrap_or(&case.model);
    let count = modes.unwrap_or(case.config.modes);
    let path = case_path.display().to_string();
    let modes = match model {
        "linear-modal" => {
            let beam = case.linear_beam(&path)?;
            beam.modes(count).with_context(|| format!("{path}: modal analysis"))?
        }
        "strain-based" => anyhow::bail!(
            "{path}: model strain-based is not built yet; run with --model linear-modal for the linear FE modes of the same beam"
        ),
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
        } => modal(&case, json.as_ref(), modes, model.as_deref()),
    }
}
