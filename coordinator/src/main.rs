//! `slipstream`: run a co-simulation case, record it, inspect the recording.

use coordinator::{case, export, identify, info, master, replay, study};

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
        /// The case file (TOML); not needed with --resume.
        #[arg(required_unless_present = "resume")]
        case: Option<PathBuf>,
        /// Continue the run recorded in this file from one of its checkpoints.
        #[arg(long, conflicts_with = "case")]
        resume: Option<PathBuf>,
        /// With --resume: the latest checkpoint at or before this step.
        #[arg(long, requires = "resume")]
        from_step: Option<u64>,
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
    /// Replay a recording: on the bus (every message republished under a replay run id), or
    /// into one node (`--node ROLE`), comparing its outputs with the recorded ones.
    Replay(ReplayArgs),
    /// Print a recording's channels, message counts, time span, nodes and models.
    Info {
        file: PathBuf,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// Identify frequencies, damping and mode shapes (POD + N4SID) from a recording or a CSV file.
    Identify(identify::IdentifyArgs),
    /// Run a study: a matrix of conditions × modellings from one base case, each run recorded and
    /// identified, and a report (DIR/report.md with plots) comparing them.
    Study {
        /// The study file (TOML).
        study: PathBuf,
        #[command(flatten)]
        opts: study::StudyOptions,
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

#[derive(clap::Args)]
struct ReplayArgs {
    /// The recording.
    file: PathBuf,
    /// Node replay: drive this role's node with the recorded inputs and compare its outputs.
    #[arg(long)]
    node: Option<String>,
    /// Node replay: the program to start (default: the built-in node of the role),
    /// e.g. `--command aero-node`; `serve --run ... --connect ...` is appended.
    #[arg(long, num_args = 1.., allow_hyphen_values = false)]
    command: Option<Vec<String>>,
    /// Node replay: configure this model instead of the recorded one (a swap).
    #[arg(long)]
    model: Option<String>,
    /// Node replay: relative tolerance (default 0: bit for bit).
    #[arg(long, default_value_t = 0.0)]
    rtol: f64,
    /// Node replay: absolute tolerance (default 0: bit for bit).
    #[arg(long, default_value_t = 0.0)]
    atol: f64,
    /// Node replay: print the comparison as JSON.
    #[arg(long)]
    json: bool,
    /// Bus replay: simulation seconds per wall second (0: as fast as possible).
    #[arg(long, default_value_t = 1.0)]
    rate: f64,
    /// Bus replay: start again at the end.
    #[arg(long = "loop")]
    looping: bool,
    /// Bus replay: only topics matching this regular expression.
    #[arg(long)]
    topics: Option<String>,
    /// Bus replay: first simulation time to publish, s.
    #[arg(long)]
    start: Option<f64>,
    /// Bus replay: last simulation time to publish, s.
    #[arg(long)]
    end: Option<f64>,
    /// Bus replay: wait for Enter before each simulation time.
    #[arg(long)]
    step_by_step: bool,
    /// Bus replay: Zenoh endpoint to listen on (default tcp/127.0.0.1:7447).
    #[arg(long)]
    listen: Option<String>,
    /// Bus replay: Zenoh endpoint to connect to (repeatable).
    #[arg(long)]
    connect: Vec<String>,
    /// Bus replay: run id to publish under (default: a fresh `replay-...`).
    #[arg(long)]
    run_id: Option<String>,
    /// Bus replay: wait up to this many seconds for a subscriber before publishing.
    #[arg(long)]
    wait: Option<f64>,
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
            resume,
            from_step,
            out,
            listen,
            no_spawn,
            run_id,
        } => {
            // Ctrl-C / SIGTERM: stop at the next step boundary, end the nodes, close the recording.
            runtime::signals::install();
            let loaded = case.as_deref().map(case::LoadedCase::read).transpose()?;
            let out = match (&out, &loaded, &resume) {
                (Some(o), _, _) => o.clone(),
                (None, Some(l), _) => {
                    PathBuf::from("runs").join(format!("{}.mcap", l.case.run.name))
                }
                (None, None, Some(r)) => r.with_extension("resumed.mcap"),
                (None, None, None) => anyhow::bail!("give a case file or --resume FILE.mcap"),
            };
            if resume.as_deref() == Some(out.as_path()) {
                anyhow::bail!("--out must differ from the recording being resumed");
            }
            let opts = master::RunOptions {
                out,
                listen,
                no_spawn,
                run_id,
                progress: true,
                node_program: None,
                resume: resume.map(|recording| master::Resume {
                    recording,
                    from_step,
                }),
            };
            let s = match &loaded {
                Some(l) => master::run(l, &opts)?,
                None => master::resume(&opts)?.1,
            };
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
            runtime::signals::quiet_broken_pipe();
            let i = info::info(&file)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&i)?);
            } else {
                info::print(&i);
            }
            Ok(())
        }
        Command::Identify(args) => {
            runtime::signals::quiet_broken_pipe();
            identify::run(&args)
        }
        Command::Study { study: path, opts } => study::run(&path, &opts).map(|_| ()),
        Command::Replay(a) => match &a.node {
            Some(role) => {
                let opts = replay::NodeReplayOptions {
                    role: role.clone(),
                    command: a.command.clone(),
                    model: a.model.clone(),
                    rtol: a.rtol,
                    atol: a.atol,
                    node_program: None,
                    step_timeout: None,
                    progress: true,
                };
                let report = replay::node_replay(&a.file, &opts)?;
                if a.json {
                    println!("{}", serde_json::to_string_pretty(&report)?);
                } else {
                    replay::print_report(&report);
                }
                if !report.passed {
                    anyhow::bail!(
                        "the replayed {role} node's outputs differ from the recording beyond rtol = {:e}, atol = {:e}",
                        a.rtol,
                        a.atol
                    );
                }
                Ok(())
            }
            None => {
                let opts = replay::BusReplayOptions {
                    rate: a.rate,
                    looping: a.looping,
                    topics: a.topics.clone(),
                    start: a.start,
                    end: a.end,
                    step_by_step: a.step_by_step,
                    listen: a
                        .listen
                        .clone()
                        .unwrap_or_else(|| "tcp/127.0.0.1:7447".into()),
                    connect: a.connect.clone(),
                    run_id: a.run_id.clone(),
                    wait_for_subscriber: a.wait.map(std::time::Duration::from_secs_f64),
                };
                let s = replay::bus_replay(&a.file, &opts)?;
                eprintln!(
                    "slipstream: replayed {} messages ({:.2} MB) under slipstream/{}/ in {:.3} s",
                    s.messages,
                    s.bytes as f64 / 1e6,
                    s.run_id,
                    s.wall_s
                );
                Ok(())
            }
        },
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
