//! `slipstream`: run a co-simulation case, record it, inspect the recording.

use coordinator::{case, export, info, master};

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "slipstream",
    version,
    about = "Co-simulation of flexible aircraft with propellers"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a case: start (or wait for) its nodes, step them in lockstep, record every exchange.
    Run {
        /// The case file (TOML).
        case: PathBuf,
        /// Recording to write (default: runs/<run name>.mcap).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 for nodes on other machines
        /// (default: a free port on 127.0.0.1).
        #[arg(long)]
        listen: Option<String>,
        /// Start no node: wait for every role to join (`<role>-node serve --run RUN --connect ENDPOINT`).
        #[arg(long)]
        no_spawn: bool,
        /// Run id (default: the case name and a random suffix).
        #[arg(long)]
        run_id: Option<String>,
    },
    /// Print a recording's channels, message counts, time span, nodes and models.
    Info {
        file: PathBuf,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// Write one channel's numeric fields as CSV (simulation time `t` first).
    Export {
        file: PathBuf,
        /// Topic, e.g. `structure/step/reply` (see `slipstream info`).
        #[arg(long)]
        topic: String,
        /// CSV file to write.
        #[arg(long)]
        csv: PathBuf,
    },
    /// Serve one role with the node models built into this executable
    /// (what `run` starts by default; the `<role>-node` programs do the same).
    #[command(hide = true)]
    Node {
        role: Role,
        #[command(subcommand)]
        action: NodeAction,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum Role {
    Structure,
    Aero,
    Propeller,
}

#[derive(Subcommand)]
enum NodeAction {
    /// Join a run over Zenoh.
    Serve(runtime::ServeArgs),
}

fn main() -> ExitCode {
    runtime::init_logging();
    match real_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("slipstream: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn real_main() -> Result<()> {
    match Cli::parse().command {
        Command::Run {
            case,
            out,
            listen,
            no_spawn,
            run_id,
        } => {
            let loaded = case::LoadedCase::read(&case)?;
            let out = out.unwrap_or_else(|| {
                PathBuf::from("runs").join(format!("{}.mcap", loaded.case.run.name))
            });
            let opts = master::RunOptions {
                out,
                listen,
                no_spawn,
                run_id,
                progress: true,
                node_program: None,
            };
            let s = master::run(&loaded, &opts)?;
            eprintln!(
                "slipstream: run {} finished: {} steps in {:.2} s ({:.3} ms/step), start-up {:.3} s, recording {}",
                s.run_id,
                s.steps,
                s.stepping.as_secs_f64(),
                s.stepping.as_secs_f64() * 1e3 / s.steps.max(1) as f64,
                s.startup.as_secs_f64(),
                s.out.display()
            );
            Ok(())
        }
        Command::Info { file, json } => {
            let i = info::info(&file)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&i)?);
            } else {
                info::print(&i);
            }
            Ok(())
        }
        Command::Export { file, topic, csv } => {
            let (rows, cols, note) = export::export(&file, &topic, &csv)?;
            eprintln!(
                "slipstream: wrote {rows} rows × {cols} columns to {}",
                csv.display()
            );
            if let Some(n) = note {
                eprintln!("slipstream: {n}");
            }
            Ok(())
        }
        Command::Node { role, action } => {
            let NodeAction::Serve(args) = action;
            match role {
                Role::Structure => runtime::serve(&args, &structure_node::component::Factory),
                Role::Aero => runtime::serve(&args, &aero_node::component::Factory),
                Role::Propeller => runtime::serve(&args, &propeller_node::component::Factory),
            }
        }
    }
}
