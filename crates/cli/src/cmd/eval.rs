//! `skyfollow eval`: a policy's numbers over N episodes.

use super::common::TaskArgs;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use skyfollow_task::{evaluate, EvalSummary};
use skyfollow_train::policies::build_policy;
use skyfollow_train::setup::build_env;

#[derive(Args)]
pub struct EvalArgs {
    /// `random`, `servo`, or a trained policy file (`*.safetensors`).
    #[arg(long)]
    pub policy: String,
    #[command(flatten)]
    pub task: TaskArgs,
    /// Episodes to run.
    #[arg(long, default_value_t = 20)]
    pub episodes: usize,
    /// Seed of the first episode (episode i uses seed + i).
    #[arg(long, default_value_t = 1000)]
    pub seed: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: EvalArgs) -> anyhow::Result<()> {
    if a.episodes == 0 {
        anyhow::bail!("--episodes 0: expected at least 1 episode");
    }
    let cfg = a.task.resolve()?;
    let mut env = build_env(&cfg, &a.task.backend(&cfg)?)?;
    let mut policy = build_policy(&a.policy, &cfg, &env)?;
    let bar = ProgressBar::new(a.episodes as u64);
    bar.set_style(ProgressStyle::with_template(
        "{bar:30} {pos}/{len} episodes | ETA {eta} | {msg}",
    )?);
    let summary = evaluate(&mut env, &mut policy, a.episodes, a.seed, |e| {
        bar.inc(1);
        bar.set_message(format!("last return {:.2}", e.episode_return));
    })?;
    bar.finish_and_clear();
    if a.json {
        let mut v = serde_json::to_value(&summary)?;
        v["world"] = serde_json::Value::String(cfg.world.clone());
        v["detector"] = serde_json::Value::String(cfg.detector.kind.clone());
        println!("{}", serde_json::to_string(&v)?);
    } else {
        println!("{}", table(&cfg.world, &summary));
    }
    Ok(())
}

/// The summary as an aligned two-column table.
pub fn table(world: &str, s: &EvalSummary) -> String {
    let rows = [
        ("policy", s.policy.clone()),
        ("world", world.to_string()),
        (
            "episodes",
            format!(
                "{} (seeds {}..{})",
                s.episodes,
                s.seed,
                s.seed + s.episodes as u64
            ),
        ),
        (
            "mean_return",
            format!("{:.3} ± {:.3}", s.mean_return, s.std_return),
        ),
        ("mean_length", format!("{:.1} steps", s.mean_length)),
        ("collision_rate", format!("{:.3}", s.collision_rate)),
        ("tracking_rate", format!("{:.3}", s.tracking_rate)),
        (
            "mean_centring_error",
            format!("{:.3}", s.mean_centring_error),
        ),
        (
            "mean_follow_distance",
            format!("{:.2} m", s.mean_follow_distance),
        ),
    ];
    rows.iter()
        .map(|(k, v)| format!("{k:<22} {v}"))
        .collect::<Vec<_>>()
        .join("\n")
}
