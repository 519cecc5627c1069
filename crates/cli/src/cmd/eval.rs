//! `skyfollow eval`: a policy's numbers over N episodes.

use super::common::TaskArgs;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use skyfollow_task::{evaluate, EvalSummary};
use skyfollow_train::policies::build_policy;
use skyfollow_train::setup::build_env;

/// Options of `skyfollow eval`: the policies, the task they fly and the
/// episodes.
#[derive(Args)]
pub struct EvalArgs {
    /// `random`, `servo`, `planner` (privileged: it reads the embedded simulator's truth), or a trained policy file (`*.safetensors`; several joined by `+` vote with their mean Q-values); several,
    /// comma-separated, run on the same episodes and print side by side.
    #[arg(long, value_delimiter = ',', required = true)]
    pub policy: Vec<String>,
    /// World, config and backend of the episodes.
    #[command(flatten)]
    pub task: TaskArgs,
    /// Episodes to run (default 20; with --world-seeds A..B, B - A: one per world).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Seed of the first episode (episode i uses seed + i).
    #[arg(long, default_value_t = 1000)]
    pub seed: u64,
    /// Print JSON instead of a table: one object per policy, one per line.
    #[arg(long)]
    pub json: bool,
    /// Also show how each episode ended (person collision, world collision,
    /// truncated), its follow rate and return: a table, or with `--json` an
    /// `episodes` list in each policy's object.
    #[arg(long)]
    pub per_episode: bool,
    /// Also write one CSV row per episode and policy, with the world it
    /// played (its world seed for generated worlds).
    #[arg(long, value_name = "FILE")]
    pub per_world: Option<std::path::PathBuf>,
}

/// Runs every policy on the same episodes and prints their numbers (a
/// table, or JSON with `--json`).
pub fn run(a: EvalArgs) -> anyhow::Result<()> {
    if a.episodes == Some(0) {
        anyhow::bail!("--episodes 0: expected at least 1 episode");
    }
    // The first policy file sets the observation shape and action table the
    // configs leave unset.
    let shape_from = a
        .policy
        .iter()
        .find(|p| p.ends_with(".safetensors"))
        .unwrap_or(&a.policy[0]);
    let cfg = a.task.resolve_for_policy(shape_from)?;
    let backend = a.task.backend(&cfg)?;
    let [first, end] = cfg.worlds.seeds;
    let episodes = a.episodes.unwrap_or(match &a.task.world_seeds {
        Some(_) => (end - first) as usize,
        None => 20,
    });
    let mut per_world = Vec::new();
    let mut summaries = Vec::new();
    for spec in &a.policy {
        let mut env = build_env(&cfg, &backend)?;
        let mut policy = build_policy(spec, &cfg, &env)?;
        let bar = ProgressBar::new(episodes as u64);
        bar.set_style(ProgressStyle::with_template(
            "{bar:30} {pos}/{len} episodes | ETA {eta} | {msg}",
        )?);
        let summary = evaluate(&mut env, &mut policy, episodes, a.seed, |e| {
            per_world.push((spec.clone(), e.clone()));
            bar.inc(1);
            bar.set_message(format!("{spec}: last return {:.2}", e.episode_return));
        })?;
        bar.finish_and_clear();
        summaries.push(summary);
    }
    if let Some(path) = &a.per_world {
        super::worlds::write_per_world(path, &cfg, &per_world)?;
    }
    if a.json {
        for summary in &summaries {
            let mut v = serde_json::to_value(summary)?;
            v["world"] = serde_json::Value::String(cfg.world.clone());
            v["detector"] = serde_json::Value::String(cfg.detector.kind.clone());
            if a.per_episode {
                v["episodes"] = episodes_json(summary);
            }
            println!("{}", serde_json::to_string(&v)?);
        }
    } else {
        println!("{}", comparison_table(&cfg.world, &summaries));
        if a.per_episode {
            for s in &summaries {
                println!("{}", episode_table(s));
            }
        }
    }
    Ok(())
}

/// Each episode of `s` as JSON objects (seed, end, follow rate, ...).
fn episodes_json(s: &EvalSummary) -> serde_json::Value {
    s.per_episode
        .iter()
        .map(|e| {
            serde_json::json!({
                "seed": e.seed,
                "end": e.end.as_str(),
                "follow_rate": e.follow_rate(),
                "length": e.length,
                "return": e.episode_return,
                "tracked_steps": e.tracked_steps,
            })
        })
        .collect()
}

/// How each episode of `s` ended, one line per episode.
pub fn episode_table(s: &EvalSummary) -> String {
    let mut out = format!(
        "{}\n{:>12} {:>18} {:>12} {:>8} {:>10}\n",
        s.policy, "seed", "end", "follow_rate", "length", "return"
    );
    for e in &s.per_episode {
        out += &format!(
            "{:>12} {:>18} {:>12.3} {:>8} {:>10.2}\n",
            e.seed,
            e.end.as_str(),
            e.follow_rate(),
            e.length,
            e.episode_return
        );
    }
    out
}

/// A row of [`comparison_table`]: its name and how a summary shows in it.
type Row<'a> = (&'a str, &'a dyn Fn(&EvalSummary) -> String);

/// Evaluation summaries side by side, one column per policy.
pub fn comparison_table(world: &str, rows: &[EvalSummary]) -> String {
    let fields: [Row; 9] = [
        ("policy", &|s| {
            s.policy.rsplit('/').next().unwrap_or(&s.policy).to_string()
        }),
        ("follow_rate", &|s| format!("{:.3}", s.follow_rate)),
        ("mean_return", &|s| {
            format!("{:.2} ± {:.2}", s.mean_return, s.std_return)
        }),
        ("mean_length (steps)", &|s| format!("{:.1}", s.mean_length)),
        ("collisions (person/world)", &|s| {
            format!(
                "{:.2} ({:.2}/{:.2})",
                s.collision_rate, s.person_collision_rate, s.world_collision_rate
            )
        }),
        ("tracking_rate", &|s| format!("{:.3}", s.tracking_rate)),
        ("mean_centring_error", &|s| {
            format!("{:.3}", s.mean_centring_error)
        }),
        ("mean_follow_distance (m)", &|s| {
            format!("{:.2}", s.mean_follow_distance)
        }),
        ("episodes (first seed)", &|s| {
            format!("{} ({})", s.episodes, s.seed)
        }),
    ];
    let mut out = format!("world: {world}\n");
    for (name, f) in fields {
        out += &format!("{name:<26}");
        for r in rows {
            out += &format!("{:>22}", f(r));
        }
        out += "\n";
    }
    out
}
