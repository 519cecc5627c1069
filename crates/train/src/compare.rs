//! `skyfollow compare`: every (strategy, seed) pair trained, then one table.
//!
//! Each pair gets its own run directory under `OUT/runs/<strategy>-s<seed>`;
//! a finished run (it has `summary.json`) is kept, an interrupted one is
//! resumed, so re-running the same command continues where it stopped.

use crate::config::RunConfig;
use crate::curves::{
    area_under_curve, final_return, grid, group_curve, mean_std, steps_to_threshold, Curve,
};
use crate::metrics::{read_metrics, EpisodeRow};
use crate::run::{resume, start, TrainOptions};
use anyhow::Context;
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

/// Trains every run of `plan` (`jobs` at a time), skipping finished ones and
/// resuming interrupted ones. `on_done(i, n)` reports progress.
pub fn train_all(
    base: &RunConfig,
    runs: &[RunSpec],
    jobs: usize,
    interrupt: Option<&AtomicBool>,
    on_done: &(dyn Fn(&RunSpec, usize, usize) + Sync),
) -> anyhow::Result<()> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let errors = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            scope.spawn(|| loop {
                if interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
                    return;
                }
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(r) = runs.get(i) else { return };
                let result = train_one(base, r, interrupt);
                match result {
                    Ok(()) => on_done(r, done.fetch_add(1, Ordering::SeqCst) + 1, runs.len()),
                    Err(e) => errors
                        .lock()
                        .unwrap()
                        .push(format!("{}: {e:#}", r.dir.display())),
                }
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
    pub eval_tracking_rate: f64,
    pub eval_collision_rate: f64,
    pub eval_return: f64,
}

/// Reads a run directory (metrics, config and final evaluation).
pub fn load_run(spec: RunSpec) -> anyhow::Result<RunData> {
    let rows = read_metrics(&spec.dir.join("metrics.csv"))?;
    let cfg = RunConfig::load(&spec.dir.join("config.toml"))?;
    let summary: serde_json::Value = std::fs::read(spec.dir.join("summary.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or(serde_json::Value::Null);
    let get = |k: &str| summary["final_eval"][k].as_f64().unwrap_or(f64::NAN);
    Ok(RunData {
        eval_tracking_rate: get("tracking_rate"),
        eval_collision_rate: get("collision_rate"),
        eval_return: get("mean_return"),
        rows,
        total_steps: cfg.train.total_steps,
        spec,
    })
}

/// One line of the comparison table: a strategy's numbers, mean and
/// standard deviation over seeds.
#[derive(Clone, Debug, Serialize)]
pub struct SummaryRow {
    pub strategy: String,
    pub seeds: usize,
    pub final_return_mean: f64,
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

/// Curves and table rows of grouped runs.
pub fn summarize(
    groups: &[(String, Vec<RunData>)],
    o: &SummaryOptions,
) -> (Vec<Curve>, Vec<SummaryRow>, f64) {
    let total = groups
        .iter()
        .flat_map(|(_, g)| g.iter().map(|r| r.total_steps))
        .max()
        .unwrap_or(1);
    let g = grid(total, o.points);
    let curves: Vec<Curve> = groups
        .iter()
        .enumerate()
        .map(|(i, (s, runs))| {
            let rows: Vec<Vec<EpisodeRow>> = runs.iter().map(|r| r.rows.clone()).collect();
            group_curve(s, &rows, o.window, &g, i as u64)
        })
        .collect();
    let finals: Vec<Vec<f64>> = groups
        .iter()
        .map(|(_, runs)| {
            runs.iter()
                .map(|r| final_return(&r.rows, r.total_steps, 0.1))
                .collect()
        })
        .collect();
    let best = finals
        .iter()
        .map(|f| mean_std(f).0)
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    let threshold = o
        .threshold
        .unwrap_or(if best.is_finite() { 0.75 * best } else { 0.0 });
    let rows = groups
        .iter()
        .zip(&finals)
        .map(|((s, runs), fin)| {
            let (final_return_mean, final_return_std) = mean_std(fin);
            let aucs: Vec<f64> = runs
                .iter()
                .map(|r| area_under_curve(&r.rows, o.window, &g))
                .collect();
            let (auc_mean, auc_std) = mean_std(&aucs);
            let reached: Vec<f64> = runs
                .iter()
                .filter_map(|r| steps_to_threshold(&r.rows, o.window, threshold))
                .map(|s| s as f64)
                .collect();
            let col =
                |f: &dyn Fn(&RunData) -> f64| mean_std(&runs.iter().map(f).collect::<Vec<_>>());
            let (eval_return_mean, eval_return_std) = col(&|r| r.eval_return);
            let (eval_tracking_rate_mean, eval_tracking_rate_std) = col(&|r| r.eval_tracking_rate);
            let (eval_collision_rate_mean, eval_collision_rate_std) =
                col(&|r| r.eval_collision_rate);
            SummaryRow {
                strategy: s.clone(),
                seeds: runs.len(),
                final_return_mean,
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
            }
        })
        .collect();
    (curves, rows, threshold)
}

/// The table as Markdown.
pub fn markdown_table(rows: &[SummaryRow], threshold: f64) -> String {
    let mut s = format!(
        "| strategy | seeds | final return (last 10%) | AUC | steps to return {threshold:.1} | eval return | eval tracking | eval collisions |\n|---|---|---|---|---|---|---|---|\n"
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
            "| {} | {} | {:.2} ± {:.2} | {:.2} ± {:.2} | {} | {:.2} ± {:.2} | {:.2} ± {:.2} | {:.2} ± {:.2} |\n",
            r.strategy,
            r.seeds,
            r.final_return_mean,
            r.final_return_std,
            r.auc_mean,
            r.auc_std,
            reach,
            r.eval_return_mean,
            r.eval_return_std,
            r.eval_tracking_rate_mean,
            r.eval_tracking_rate_std,
            r.eval_collision_rate_mean,
            r.eval_collision_rate_std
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
