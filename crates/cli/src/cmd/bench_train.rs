//! `skyfollow bench train`: D3QN updates/s and batch-1 action latency.

use clap::Args;

/// Options of `skyfollow bench train`: the batch, observation shape and
/// learner to time.
#[derive(Args)]
pub struct TrainArgs {
    /// Transitions per update.
    #[arg(long, default_value_t = 32)]
    batch: usize,
    /// Observation width in pixels.
    #[arg(long, default_value_t = 84)]
    width: usize,
    /// Observation height in pixels.
    #[arg(long, default_value_t = 84)]
    height: usize,
    /// Stacked frames per observation.
    #[arg(long, default_value_t = 4)]
    frames: usize,
    /// Timed updates.
    #[arg(long, default_value_t = 20)]
    steps: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Learner: auto (fused), candle (the reference) or fused. `--conv` is
    /// the old name.
    #[arg(long, alias = "conv", default_value = "auto", value_parser = parse_learner)]
    learner: skyfollow_agent::LearnerChoice,
    /// Arithmetic of the fused learner's products: f32 or bf16 (AMX).
    #[arg(long, default_value = "bf16", value_parser = parse_precision)]
    precision: skyfollow_agent::Precision,
    /// Print one JSON object (otherwise a short summary).
    #[arg(long)]
    json: bool,
}

fn parse_learner(s: &str) -> Result<skyfollow_agent::LearnerChoice, String> {
    serde_json::from_value(serde_json::Value::String(s.to_string()))
        .map_err(|_| format!("{s:?}: expected auto, candle or fused"))
}

fn parse_precision(s: &str) -> Result<skyfollow_agent::Precision, String> {
    serde_json::from_value(serde_json::Value::String(s.to_string()))
        .map_err(|_| format!("{s:?}: expected f32 or bf16"))
}

/// Times the D3QN update and batch-1 action selection and reports them.
pub fn run(a: TrainArgs) -> anyhow::Result<()> {
    let opts = skyfollow_agent::bench::TrainBenchOptions {
        batch: a.batch,
        frames: a.frames,
        height: a.height,
        width: a.width,
        steps: a.steps,
        threads: a.threads,
        learner: a.learner,
        precision: a.precision,
        ..Default::default()
    };
    let r = skyfollow_agent::bench::bench_train(&opts)?;
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "{} ({} learner, {} threads): {:.1} updates/s ({:.1} ms/update), act {:.0} us, replay {} B/transition",
            r.framework, r.conv, r.threads, r.updates_per_sec, r.ms_per_update, r.act_latency_us, r.replay_bytes_per_transition
        );
        println!(
            "roofline: {:.2} GFLOP/update, {:.1} GFLOP/s = {:.0}% of the {} peak ({:.0} GFLOP/s: {} FLOP/cycle x {:.2} GHz ({}) x {} cores)",
            r.flop_per_update as f64 / 1e9,
            r.gflops,
            100.0 * r.peak_share,
            r.peak.path,
            r.peak.gflops,
            r.peak.flop_per_cycle,
            r.peak.clock_ghz,
            r.peak.clock_source,
            r.threads
        );
    }
    Ok(())
}
