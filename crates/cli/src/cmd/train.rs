//! `skyfollow train`: a training run, or `--resume` of one.

use super::common::TaskArgs;
use super::eval::comparison_table;
use clap::Args;
use skyfollow_task::evaluate;
use skyfollow_train::policies::build_policy;
use skyfollow_train::setup::build_eval_env;
use skyfollow_train::{resume, start, TrainOptions};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Options of `skyfollow train`: a new run from a config and overrides,
/// or `--resume` of an existing one.
#[derive(Args)]
pub struct TrainArgs {
    /// World, config and backend of the run.
    #[command(flatten)]
    pub task: TaskArgs,
    /// Exploration strategy: epsilon, adaptive-epsilon or convergence; overrides the config.
    #[arg(long)]
    pub explore: Option<String>,
    /// Total environment steps; overrides `train.total_steps`. With
    /// `--resume`, the run goes on to this many steps (written to its config.toml).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Run seed; overrides `seed`.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Where the run is written (default: runs/<world>-<explore>-s<seed>).
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Continue the run in this directory from its last checkpoint.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["config", "world", "world_seeds", "explore", "seed", "run_dir"])]
    pub resume: Option<PathBuf>,
    /// Stop with a checkpoint at this step (resume later with --resume).
    #[arg(long, hide = true)]
    pub stop_at: Option<u64>,
}

/// Trains (or resumes) with a handler of Ctrl-C, SIGTERM and SIGHUP that
/// stops at the next step with a checkpoint; a finished
/// run's final evaluation is printed beside its teacher (if it has one), the
/// plain `servo` and `random` on the same episodes.
pub fn run(a: TrainArgs) -> anyhow::Result<()> {
    let interrupt = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupt.clone();
        // A second signal kills the process as usual.
        let _ = ctrlc::set_handler(move || {
            if flag.swap(true, Ordering::Relaxed) {
                std::process::exit(130);
            }
        });
    }
    let opts = |backend| TrainOptions {
        stop_at: a.stop_at,
        progress: true,
        interrupt: Some(&interrupt),
        backend,
    };
    let outcome = match &a.resume {
        Some(dir) => {
            if let Some(s) = a.steps {
                skyfollow_train::extend(dir, s)?;
            }
            let cfg = skyfollow_train::RunConfig::load(&dir.join("config.toml"))?;
            resume(dir, opts(a.task.backend(&cfg)?))?
        }
        None => {
            let mut cfg = a.task.resolve()?;
            if let Some(e) = &a.explore {
                cfg.agent.exploration.strategy = e.clone();
            }
            if let Some(s) = a.steps {
                cfg.train.total_steps = s;
            }
            if let Some(s) = a.seed {
                cfg.seed = s;
            }
            cfg.validate()?;
            let dir = a.run_dir.clone().unwrap_or_else(|| {
                let world = std::path::Path::new(&cfg.world)
                    .file_stem()
                    .map_or("world".into(), |s| s.to_string_lossy().into_owned());
                PathBuf::from(format!(
                    "runs/{world}-{}-s{}",
                    cfg.agent.exploration.strategy, cfg.seed
                ))
            });
            eprintln!(
                "training in {} ({} steps)",
                dir.display(),
                cfg.train.total_steps
            );
            let backend = a.task.backend(&cfg)?;
            start(&dir, cfg, opts(backend))?
        }
    };
    if outcome.finished {
        println!(
            "run {} finished: {} steps, {} episodes",
            outcome.run_dir.display(),
            outcome.steps,
            outcome.episodes
        );
        if let Some(s) = &outcome.final_eval {
            let cfg = skyfollow_train::RunConfig::load(&outcome.run_dir.join("config.toml"))?;
            let backend = a.task.backend(&cfg)?;
            println!(
                "\nfinal greedy evaluation of {} against the baselines, on the same {} episodes (seeds {}..):\n",
                outcome.run_dir.join("final.safetensors").display(),
                cfg.train.eval_episodes,
                cfg.train.eval_seed
            );
            // The baselines: the run's teacher (as configured: a DAgger
            // run's student is measured against what taught it), the plain
            // servo and random.
            let mut plain = cfg.clone();
            plain.servo.pass_under = false;
            let mut baselines = Vec::new();
            if !cfg.train.teacher.is_empty() {
                baselines.push((format!("teacher ({})", cfg.train.teacher), &cfg));
            }
            baselines.push(("servo".to_string(), &plain));
            baselines.push(("random".to_string(), &plain));
            let mut rows = vec![s.clone()];
            for (label, c) in baselines {
                let name = match label.strip_prefix("teacher") {
                    Some(_) => c.train.teacher.as_str(),
                    None => label.as_str(),
                };
                let mut env = build_eval_env(c, &backend)?;
                let mut p = build_policy(name, c, &env)?;
                let mut row = evaluate(
                    &mut env,
                    &mut p,
                    c.train.eval_episodes,
                    c.train.eval_seed,
                    |_| {},
                )?;
                row.policy = label;
                rows.push(row);
            }
            println!("{}", comparison_table(&cfg.world, &rows));
        }
    } else {
        println!(
            "run {} stopped at step {} with a checkpoint: continue with `skyfollow train --resume {}`",
            outcome.run_dir.display(),
            outcome.steps,
            outcome.run_dir.display()
        );
    }
    Ok(())
}
