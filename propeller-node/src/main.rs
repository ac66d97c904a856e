//! `propeller-node`: standalone drivers of the model, and `serve` to join a run over Zenoh.

use anyhow::Context;
use clap::{Parser, Subcommand};
use propeller_node::isolated::{convergence, run_point, IsolatedCase};

#[derive(Parser)]
#[command(name = "propeller-node", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Join a co-simulation run over Zenoh.
    Serve(runtime::ServeArgs),
    /// One propeller in a uniform stream: C_T, C_P, η vs J and sectional loads.
    Isolated {
        /// Case file with `[isolated]` and `[nodes.propeller]` (model "ll-vvp").
        case: std::path::PathBuf,
        /// Write the results as JSON here.
        #[arg(long)]
        json: Option<std::path::PathBuf>,
        /// Also run the convergence study (time step, core, sections refined 2× and 4×).
        #[arg(long)]
        convergence: bool,
    },
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Serve(args) => runtime::serve(&args, &propeller_node::component::Factory),
        Command::Isolated {
            case,
            json,
            convergence: conv,
        } => {
            let c =
                IsolatedCase::read(&case).with_context(|| format!("reading {}", case.display()))?;
            println!(
                "{:>6} {:>7} {:>8} {:>8} {:>8} {:>8} {:>8} {:>6} {:>8} {:>8} {:>7}",
                "J", "V", "CT", "CT_ref", "CP", "CP_ref", "eta", "N", "T", "T_mom", "T/Tmom"
            );
            let mut points = Vec::new();
            for &j in &c.settings.advance_ratios {
                let p = run_point(&c.model, &c.files, &c.settings, j)
                    .with_context(|| format!("J = {j}"))?;
                println!(
                    "{:6.3} {:7.3} {:8.5} {:>8} {:8.5} {:>8} {:8.4} {:6} {:8.4} {:8.4} {:7.4}",
                    p.j,
                    p.speed,
                    p.ct,
                    p.ct_ref.map_or("-".into(), |v| format!("{v:.5}")),
                    p.cp,
                    p.cp_ref.map_or("-".into(), |v| format!("{v:.5}")),
                    p.eta,
                    p.particles,
                    p.thrust,
                    p.momentum_thrust,
                    p.thrust / p.momentum_thrust
                );
                for w in &p.warnings {
                    println!("       warning: {w}");
                }
                points.push(p);
            }
            let rows = if conv {
                let rows = convergence(&c)?;
                println!("convergence at J = {}:", c.settings.convergence_j);
                for r in &rows {
                    println!(
                        "  {:10} x{} CT {:.5} CP {:.5} N {:6} ({:.1} s)",
                        r.what, r.factor, r.ct, r.cp, r.particles, r.seconds
                    );
                }
                rows
            } else {
                vec![]
            };
            if let Some(path) = json {
                let out = serde_json::json!({ "points": points, "convergence": rows });
                std::fs::write(&path, serde_json::to_string_pretty(&out)?)
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            Ok(())
        }
    }
}
