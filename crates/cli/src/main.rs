//! The `skyfollow` command line. One module per subcommand under `cmd/`.

use clap::{Parser, Subcommand};

mod cmd;

#[derive(Parser)]
#[command(
    name = "skyfollow",
    version,
    about = "Train camera-only drones to follow a person without crashing."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// One picture of a world: the drone's depth, scene and segmentation
    /// images above a top-down map.
    Preview(cmd::preview::PreviewArgs),
    /// Benchmarks, each printing one JSON object with `--json`.
    #[command(subcommand)]
    Bench(cmd::bench::BenchCommand),
    /// Serve an embedded world over AirSim's RPC API (for AirSim clients).
    Serve(cmd::serve::ServeArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Preview(a) => cmd::preview::run(a),
        Command::Bench(c) => cmd::bench::run(c),
        Command::Serve(a) => cmd::serve::run(a),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
