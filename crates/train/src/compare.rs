//! `skyfollow compare`: every (strategy, seed) pair trained, then one table.
//!
//! Each pair gets its own run directory under `OUT/runs/<strategy>-s<seed>`;
//! a finished run (it has `summary.json`) is kept, an interrupted one is
//! resumed, so re-running the same command continues where it stopped.

use crate::config::RunConfig;
use crate::curves::{
    area_under_curve, bootstrap_difference, bootstrap_mean, final_value, grid, group_curve,
    mean_std, steps_to_threshold, Curve, Metric,
};
use crate::metrics::{read_metrics, EpisodeRow};
use crate::run::{resume, start, TrainOptions};
use anyhow::Context;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// One training run of a comparison.
#[derive(Clone, Debug)]
pub struct RunSpec {
    pub strategy: String,
    pub seed: u64,
    pub dir: PathBuf,
}

/// The runs of `strategies x seeds` under `out/runs/`.
pub fn plan(out: &Path, strategies: &[String], seeds: &[u64]) -> Vec<RunSpec> {
    let mut v = Vec::new();
    for s in strategies {
        for &seed in seeds {
            v.push(RunSpec {
                strategy: s.clone(),
                seed,
                dir: out.join("runs").join(format!("{s}-s{seed}")),
            });
        }
    }
    v
}

/// Worker threads each of `jobs` concurrent runs gets by default: its share
/// of the cores, at least one. On 2 cores, two one-thread runs do about 1.6x
/// the updates of one two-thread run (docs/status.md).
pub fn threads_per_job(jobs: usize) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    (cores / jobs.max(1)).max(1)
}

/// Trains every run of `plan` (`jobs` at a time, each on its own pool of
/// `threads` worker threads), skipping finished ones and resuming
/// interrupted ones. `on_done(i, n)` reports progress.
pub fn train_all(
    base: &RunConfig,
    runs: &[RunSpec],
    jobs: usize,
    threads: usize,
    interrupt: Option<&AtomicBool>,
    on_done: &(dyn Fn(&RunSpec, usize, usize) + Sync),
) -> anyhow::Result<()> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let errors = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            scope.spawn(|| {
                let pool = match rayon::ThreadPoolBuilder::new()
                    .num_threads(threads.max(1))
                    .build()
                {
                    Ok(p) => p,
                    Err(e) => {
                        errors.lock().unwrap().push(format!("thread pool: {e}"));
                        return;
                    }
                };
                pool.install(|| loop {
                    if interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
                        return;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(r) = runs.get(i) else { return };
                    let result = train_one(base, r, interrupt);
                    match result {
                        Ok(()) => on_done(r, done.fetch_add(1, Ordering::SeqCst) + 1, runs.len()),
                        Err(e) => {
                            // Said now, not only at the end: the other runs go on.
                            let msg = format!("{}: {e:#}", r.dir.display());
                            eprintln!("run failed (the others go on): {msg}");
                            errors.lock().unwrap().push(msg);
                        }
                    }
                })
            });
        }
    });
    let errors = errors.into_inner().unwrap();
    if !errors.is_empty() {
        anyhow::bail!("{} run(s) failed:\n{}", errors.len(), errors.join("\n"));
    }
    Ok(())
}

fn train_one(base: &RunConfig, r: &RunSpec, interrupt: Option<&AtomicBool>) -> anyhow::Result<()> {
    if r.dir.join("summary.json").exists() {
        return Ok(());
    }
    let opts = TrainOptions {
        interrupt,
        ..Default::default()
    };
    if r.dir.join("checkpoints").join("latest").exists() {
        resume(&r.dir, opts)?;
    } else {
        if r.dir.exists() {
            // Started but never checkpointed: nothing to keep.
            std::fs::remove_dir_all(&r.dir)?;
        }
        let mut cfg = base.clone();
        cfg.agent.exploration.strategy = r.strategy.clone();
        cfg.seed = r.seed;
        start(&r.dir, cfg, opts)?;
    }
    Ok(())
}

/// A finished run's data.
pub struct RunData {
    pub spec: RunSpec,
    pub rows: Vec<EpisodeRow>,
    pub total_steps: u64,
    /// The final greedy evaluation (`summary.json`), NaN where missing.
    pub eval: EvalNumbers,
}

/// The numbers of a run's final greedy evaluation that the table uses.
#[derive(Clone, Copy, Debug)]
pub struct EvalNumbers {
    pub follow_rate: f64,
    pub mean_return: f64,
    pub tracking_rate: f64,
    pub collision_rate: f64,
    pub person_collision_rate: f64,
    pub world_collision_rate: f64,
}

/// Reads a run directory (metrics, config and final evaluation).
pub fn load_run(spec: RunSpec) -> anyhow::Result<RunData> {
    // The agent's own episodes: those a teacher flew are not its learning.
    let rows: Vec<EpisodeRow> = read_metrics(&spec.dir.join("metrics.csv"))?
        .into_iter()
        .filter(|r| !r.teacher)
        .collect();
    let cfg = RunConfig::load(&spec.dir.join("config.toml"))?;
    let summary: serde_json::Value = std::fs::read(spec.dir.join("summary.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or(serde_json::Value::Null);
    let get = |k: &str| summary["final_eval"][k].as_f64().unwrap_or(f64::NAN);
    Ok(RunData {
        eval: EvalNumbers {
            follow_rate: get("follow_rate"),
            mean_return: get("mean_return"),
            tracking_rate: get("tracking_rate"),
            collision_rate: get("collision_rate"),
            person_collision_rate: get("person_collision_rate"),
            world_collision_rate: get("world_collision_rate"),
        },
        rows,
        total_steps: cfg.train.total_steps,
        spec,
    })
}

/// One line of the comparison table: a strategy's numbers over seeds (mean,
/// standard deviation, and for the headline numbers a 95% bootstrap
/// interval of the mean).
#[derive(Clone, Debug, Serialize)]
pub struct SummaryRow {
    pub strategy: String,
    pub seeds: usize,
    /// Greedy evaluation at the end of each run: follow rate.
    pub eval_follow_rate_mean: f64,
    pub eval_follow_rate_lo: f64,
    pub eval_follow_rate_hi: f64,
    pub eval_follow_rate_std: f64,
    /// Training episodes in the last 10% of steps: follow rate.
    pub final_follow_rate_mean: f64,
    pub final_follow_rate_std: f64,
    /// Area under the follow-rate curve (its mean height over the run).
    pub follow_auc_mean: f64,
    pub follow_auc_std: f64,
    pub final_return_mean: f64,
    pub final_return_lo: f64,
    pub final_return_hi: f64,
    pub final_return_std: f64,
    pub auc_mean: f64,
    pub auc_std: f64,
    /// Mean over the seeds that reached the threshold; `reached` says how many.
    pub steps_to_threshold_mean: f64,
    pub reached: usize,
    pub eval_return_mean: f64,
    pub eval_return_std: f64,
    pub eval_tracking_rate_mean: f64,
    pub eval_tracking_rate_std: f64,
    pub eval_collision_rate_mean: f64,
    pub eval_collision_rate_std: f64,
    pub eval_person_collision_rate_mean: f64,
    pub eval_world_collision_rate_mean: f64,
}

/// How curves are smoothed and the table computed.
#[derive(Clone, Debug)]
pub struct SummaryOptions {
    /// Moving-average window, episodes.
    pub window: usize,
    /// Grid points of the curves.
    pub points: usize,
    /// Return that "steps to threshold" waits for; `None`: 75% of the best
    /// strategy's final return.
    pub threshold: Option<f64>,
}

impl Default for SummaryOptions {
    fn default() -> Self {
        Self {
            window: 20,
            points: 100,
            threshold: None,
        }
    }
}

/// Groups runs by strategy (in first-seen order).
pub fn group(runs: Vec<RunData>) -> Vec<(String, Vec<RunData>)> {
    let mut groups: Vec<(String, Vec<RunData>)> = Vec::new();
    for r in runs {
        match groups.iter_mut().find(|(s, _)| *s == r.spec.strategy) {
            Some((_, g)) => g.push(r),
            None => groups.push((r.spec.strategy.clone(), vec![r])),
        }
    }
    groups
}

/// Resamples of every bootstrap interval in the table (from fixed seeds).
const RESAMPLES: usize = 2000;

/// What [`summarize`] gives: one curve set per metric, the table, and the
/// return threshold it used.
pub struct Summary {
    pub return_curves: Vec<Curve>,
    pub follow_curves: Vec<Curve>,
    pub rows: Vec<SummaryRow>,
    pub threshold: f64,
    /// Each strategy after the first minus the first (the reference), per
    /// headline number, with a 95% bootstrap interval over seeds.
    pub differences: Vec<Difference>,
}

/// `strategy - reference` of one number, with its 95% bootstrap interval
/// (seeds resampled with replacement within each group).
#[derive(Clone, Debug, Serialize)]
pub struct Difference {
    pub strategy: String,
    pub reference: String,
    pub measure: String,
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
}

/// Curves and table rows of grouped runs.
pub fn summarize(groups: &[(String, Vec<RunData>)], o: &SummaryOptions) -> Summary {
    let total = groups
        .iter()
        .flat_map(|(_, g)| g.iter().map(|r| r.total_steps))
        .max()
        .unwrap_or(1);
    let g = grid(total, o.points);
    let curves = |metric: Metric| -> Vec<Curve> {
        groups
            .iter()
            .enumerate()
            .map(|(i, (s, runs))| {
                let rows: Vec<Vec<EpisodeRow>> = runs.iter().map(|r| r.rows.clone()).collect();
                group_curve(s, &rows, metric, o.window, &g, i as u64)
            })
            .collect()
    };
    // Per group, per seed: the numbers the table and the differences use.
    let per_seed = |f: &dyn Fn(&RunData) -> f64| -> Vec<Vec<f64>> {
        groups
            .iter()
            .map(|(_, runs)| runs.iter().map(f).collect())
            .collect()
    };
    let finals = per_seed(&|r| final_value(&r.rows, Metric::Return, r.total_steps, 0.1));
    let eval_follow = per_seed(&|r| r.eval.follow_rate);
    let best = finals
        .iter()
        .map(|f| mean_std(f).0)
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    let threshold = o
        .threshold
        .unwrap_or(if best.is_finite() { 0.75 * best } else { 0.0 });
    let band = |xs: &[f64], seed: u64| {
        bootstrap_mean(xs, RESAMPLES, 0.95, &mut ChaCha8Rng::seed_from_u64(seed))
    };
    let rows = groups
        .iter()
        .enumerate()
        .map(|(i, (s, runs))| {
            let col =
                |f: &dyn Fn(&RunData) -> f64| mean_std(&runs.iter().map(f).collect::<Vec<_>>());
            let (final_return_mean, final_return_std) = mean_std(&finals[i]);
            let fin_band = band(&finals[i], 2 * i as u64);
            let (eval_follow_rate_mean, eval_follow_rate_std) = mean_std(&eval_follow[i]);
            let follow_band = band(&eval_follow[i], 2 * i as u64 + 1);
            let (final_follow_rate_mean, final_follow_rate_std) =
                col(&|r| final_value(&r.rows, Metric::FollowRate, r.total_steps, 0.1));
            let (auc_mean, auc_std) =
                col(&|r| area_under_curve(&r.rows, Metric::Return, o.window, &g));
            let (follow_auc_mean, follow_auc_std) =
                col(&|r| area_under_curve(&r.rows, Metric::FollowRate, o.window, &g));
            let reached: Vec<f64> = runs
                .iter()
                .filter_map(|r| steps_to_threshold(&r.rows, Metric::Return, o.window, threshold))
                .map(|s| s as f64)
                .collect();
            let (eval_return_mean, eval_return_std) = col(&|r| r.eval.mean_return);
            let (eval_tracking_rate_mean, eval_tracking_rate_std) = col(&|r| r.eval.tracking_rate);
            let (eval_collision_rate_mean, eval_collision_rate_std) =
                col(&|r| r.eval.collision_rate);
            SummaryRow {
                strategy: s.clone(),
                seeds: runs.len(),
                eval_follow_rate_mean,
                eval_follow_rate_lo: follow_band.lo,
                eval_follow_rate_hi: follow_band.hi,
                eval_follow_rate_std,
                final_follow_rate_mean,
                final_follow_rate_std,
                follow_auc_mean,
                follow_auc_std,
                final_return_mean,
                final_return_lo: fin_band.lo,
                final_return_hi: fin_band.hi,
                final_return_std,
                auc_mean,
                auc_std,
                steps_to_threshold_mean: mean_std(&reached).0,
                reached: reached.len(),
                eval_return_mean,
                eval_return_std,
                eval_tracking_rate_mean,
                eval_tracking_rate_std,
                eval_collision_rate_mean,
                eval_collision_rate_std,
                eval_person_collision_rate_mean: col(&|r| r.eval.person_collision_rate).0,
                eval_world_collision_rate_mean: col(&|r| r.eval.world_collision_rate).0,
            }
        })
        .collect();
    let auc = per_seed(&|r| area_under_curve(&r.rows, Metric::Return, o.window, &g));
    let mut differences = Vec::new();
    for (measure, values) in [
        ("eval follow rate", &eval_follow),
        ("final return", &finals),
        ("AUC", &auc),
    ] {
        for i in 1..groups.len() {
            let mut rng = ChaCha8Rng::seed_from_u64(1000 + i as u64);
            let d = bootstrap_difference(&values[i], &values[0], RESAMPLES, 0.95, &mut rng);
            differences.push(Difference {
                strategy: groups[i].0.clone(),
                reference: groups[0].0.clone(),
                measure: measure.into(),
                mean: d.mean,
                lo: d.lo,
                hi: d.hi,
            });
        }
    }
    Summary {
        return_curves: curves(Metric::Return),
        follow_curves: curves(Metric::FollowRate),
        rows,
        threshold,
        differences,
    }
}

/// The table as Markdown: follow rate first, then the article's return
/// numbers, then the collision split.
pub fn markdown_table(rows: &[SummaryRow], threshold: f64) -> String {
    let mut s = format!(
        "| strategy | seeds | eval follow rate [95% CI] | final follow rate (last 10%) | final return (last 10%) [95% CI] | AUC | steps to return {threshold:.1} | eval return | eval collisions (person / world) |\n|---|---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let reach = if r.reached == 0 {
            "never".to_string()
        } else {
            format!(
                "{:.0} ({}/{} seeds)",
                r.steps_to_threshold_mean, r.reached, r.seeds
            )
        };
        s += &format!(
            "| {} | {} | {:.2} [{:.2}, {:.2}] | {:.2} ± {:.2} | {:.2} [{:.2}, {:.2}] | {:.2} ± {:.2} | {} | {:.2} ± {:.2} | {:.2} ({:.2} / {:.2}) |\n",
            r.strategy,
            r.seeds,
            r.eval_follow_rate_mean,
            r.eval_follow_rate_lo,
            r.eval_follow_rate_hi,
            r.final_follow_rate_mean,
            r.final_follow_rate_std,
            r.final_return_mean,
            r.final_return_lo,
            r.final_return_hi,
            r.auc_mean,
            r.auc_std,
            reach,
            r.eval_return_mean,
            r.eval_return_std,
            r.eval_collision_rate_mean,
            r.eval_person_collision_rate_mean,
            r.eval_world_collision_rate_mean,
        );
    }
    s
}

/// The differences against the first strategy as Markdown.
pub fn markdown_differences(diffs: &[Difference]) -> String {
    if diffs.is_empty() {
        return String::new();
    }
    let mut s = String::from("| difference | measure | mean | 95% CI |\n|---|---|---|---|\n");
    for d in diffs {
        let verdict = if d.lo > 0.0 {
            " (above 0)"
        } else if d.hi < 0.0 {
            " (below 0)"
        } else {
            " (includes 0)"
        };
        s += &format!(
            "| {} - {} | {} | {:.3} | [{:.3}, {:.3}]{verdict} |\n",
            d.strategy, d.reference, d.measure, d.mean, d.lo, d.hi
        );
    }
    s
}

/// Writes `summary.csv`.
pub fn write_summary_csv(path: &Path, rows: &[SummaryRow]) -> anyhow::Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("cannot write {}", path.display()))?;
    for r in rows {
        w.serialize(r)?;
    }
    w.flush()?;
    Ok(())
}

/// Finds run directories (those with a `metrics.csv`) under the given paths,
/// labelled by their exploration strategy.
pub fn find_runs(paths: &[PathBuf]) -> anyhow::Result<Vec<RunSpec>> {
    let mut out = Vec::new();
    for p in paths {
        if p.join("metrics.csv").exists() {
            let cfg = RunConfig::load(&p.join("config.toml"))?;
            out.push(RunSpec {
                strategy: cfg.agent.exploration.strategy.clone(),
                seed: cfg.seed,
                dir: p.clone(),
            });
        } else if p.is_dir() {
            let mut children: Vec<PathBuf> = std::fs::read_dir(p)?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .collect();
            children.sort();
            let runs: Vec<PathBuf> = children.into_iter().filter(|c| c.is_dir()).collect();
            out.extend(find_runs(&runs)?);
        } else {
            anyhow::bail!("{} is not a run directory (no metrics.csv)", p.display());
        }
    }
    Ok(out)
}
