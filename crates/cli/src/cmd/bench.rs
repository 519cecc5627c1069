//! `skyfollow bench ...`: benchmarks with JSON output.

use clap::Subcommand;

#[derive(Subcommand)]
pub enum BenchCommand {
    /// Per-frame latency of each detector this build can run.
    Detect(super::detect::BenchDetectArgs),
}

pub fn run(command: BenchCommand) -> anyhow::Result<()> {
    match command {
        BenchCommand::Detect(a) => super::detect::bench(a),
    }
}
