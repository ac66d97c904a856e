//! `propeller-node`: standalone drivers of the model, and `serve` to join a run over Zenoh.

use clap::{Parser, Subcommand};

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
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Serve(args) => runtime::serve(&args, &propeller_node::component::Factory),
    }
}
