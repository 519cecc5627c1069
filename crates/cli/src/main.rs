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
    /// Train a D3QN follower (or continue one with --resume).
    Train(cmd::train::TrainArgs),
    /// Evaluate a policy (random, servo or a trained .safetensors) over N episodes.
    Eval(cmd::eval::EvalArgs),
    /// Record one episode as an animated GIF (depth view + top-down map).
    Record(cmd::record::RecordArgs),
    /// Learning curves and a summary table for existing runs.
    Plot(cmd::plot::PlotArgs),
    /// Train every (exploration strategy, seed) pair, then plot and tabulate them.
    Compare(cmd::plot::CompareArgs),
    /// Show the configuration's documented defaults.
    Config(cmd::config::ConfigArgs),
    /// Benchmarks, each printing one JSON object with `--json`.
    #[command(subcommand)]
    Bench(cmd::bench::BenchCommand),
    /// Fly a policy on a MAVLink autopilot (PX4 offboard, ArduPilot guided)
    /// as a companion computer, with failsafes; images from an AirSim server.
    Fly(cmd::fly::FlyArgs),
    /// Serve an embedded world over AirSim's RPC API (for AirSim clients),
    /// and with --mavlink as a MAVLink vehicle.
    Serve(cmd::serve::ServeArgs),
    /// Find people in PNG/JPEG pictures and draw the boxes.
    Detect(cmd::detect::DetectArgs),
    /// Generated worlds: write world files from the world generator.
    #[command(subcommand)]
    Worlds(cmd::worlds::WorldsCommand),
    /// Fetch and list model files (the only command that downloads).
    #[command(subcommand)]
    Models(cmd::models::ModelsCommand),
    /// A trained policy for other runtimes: `export onnx` (docs/deploy.md),
    /// and the arrays that check a runtime against skyfollow.
    #[command(subcommand)]
    Export(cmd::export::ExportCommand),
    /// Pack trained policy files into one ensemble file, flown as the mean
    /// of their Q-values.
    Pack(cmd::pack::PackArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Preview(a) => cmd::preview::run(a),
        Command::Train(a) => cmd::train::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Config(a) => cmd::config::run(a),
        Command::Record(a) => cmd::record::run(a),
        Command::Plot(a) => cmd::plot::plot(a),
        Command::Compare(a) => cmd::plot::compare(a),
        Command::Bench(c) => cmd::bench::run(c),
        Command::Fly(a) => cmd::fly::run(a),
        Command::Serve(a) => cmd::serve::run(a),
        Command::Detect(a) => cmd::detect::run(a),
        Command::Models(c) => cmd::models::run(c),
        Command::Worlds(c) => cmd::worlds::run(c),
        Command::Export(c) => cmd::export::run(c),
        Command::Pack(a) => cmd::pack::run(a),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
