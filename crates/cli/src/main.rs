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
    /// Benchmarks, each printing one JSON object with `--json`.
    #[command(subcommand)]
    Bench(cmd::bench::BenchCommand),
    /// Find people in PNG/JPEG pictures and draw the boxes.
    Detect(cmd::detect::DetectArgs),
    /// Fetch and list model files (the only command that downloads).
    #[command(subcommand)]
    Models(cmd::models::ModelsCommand),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Bench(c) => cmd::bench::run(c),
        Command::Detect(a) => cmd::detect::run(a),
        Command::Models(c) => cmd::models::run(c),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
