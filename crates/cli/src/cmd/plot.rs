//! `skyfollow plot` and `skyfollow compare`: learning curves over seeds.

use super::common::TaskArgs;
use clap::Args;
use skyfollow_train::compare::{
    find_runs, group, load_run, markdown_differences, markdown_table, plan, summarize, train_all,
    write_summary_csv, SummaryOptions,
};
use skyfollow_train::curves::Curve;
use skyfollow_viz::{write_curves, CurvePlot, Series};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Options of `skyfollow plot`: existing runs and how to summarise them.
#[derive(Args)]
pub struct PlotArgs {
    /// Run directories (or folders holding them), grouped by exploration strategy.
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Where curves.png / curves.svg / summary.csv go.
    #[arg(long, default_value = ".")]
    pub out: PathBuf,
    /// Moving-average window, episodes.
    #[arg(long, default_value_t = 20)]
    pub window: usize,
    /// Return that "steps to threshold" waits for (default: 75% of the best final return).
    #[arg(long)]
    pub threshold: Option<f64>,
}

/// Options of `skyfollow compare`: the strategies and seeds to train, then
/// plot as `skyfollow plot` does.
#[derive(Args)]
pub struct CompareArgs {
    /// World, config and backend of the runs.
    #[command(flatten)]
    pub task: TaskArgs,
    /// Comma-separated exploration strategies.
    #[arg(long, default_value = "epsilon,adaptive-epsilon,convergence")]
    pub explore: String,
    /// Seeds per strategy (seeds 1..=N, or from --first-seed).
    #[arg(long, default_value_t = 5)]
    pub seeds: u64,
    /// First seed: runs use seeds K..K+N-1, so a tuning sweep can use seeds
    /// the comparison never sees (for example `--first-seed 101`).
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Steps per run; overrides `train.total_steps`.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Runs trained at once.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Worker threads per run (default: the cores divided by --jobs, at least 1).
    #[arg(long)]
    pub threads_per_job: Option<usize>,
    /// Output folder (runs go under OUT/runs/).
    #[arg(long)]
    pub out: PathBuf,
    /// Moving-average window, episodes.
    #[arg(long, default_value_t = 20)]
    pub window: usize,
    /// Return that "steps to threshold" waits for (default: 75% of the best final return).
    #[arg(long)]
    pub threshold: Option<f64>,
}

/// Writes the curves and the summary table of the runs under `a.runs`.
pub fn plot(a: PlotArgs) -> anyhow::Result<()> {
    let specs = find_runs(&a.runs)?;
    if specs.is_empty() {
        anyhow::bail!("no run directories (with metrics.csv) under the given paths");
    }
    let opts = SummaryOptions {
        window: a.window,
        threshold: a.threshold,
        ..Default::default()
    };
    let table = write_outputs(&a.out, specs, &opts, None)?;
    print!("{table}");
    Ok(())
}

/// Trains every strategy with every seed, then plots them together.
pub fn compare(a: CompareArgs) -> anyhow::Result<()> {
    let mut cfg = a.task.resolve()?;
    if let Some(s) = a.steps {
        cfg.train.total_steps = s;
    }
    cfg.validate()?;
    if a.seeds == 0 {
        anyhow::bail!("--seeds 0: expected at least 1 seed");
    }
    let strategies: Vec<String> = a
        .explore
        .split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect();
    for s in &strategies {
        let mut c = cfg.clone();
        c.agent.exploration.strategy = s.clone();
        c.validate()
            .map_err(|e| anyhow::anyhow!("--explore {s}: {e:#}"))?;
    }
    let seeds: Vec<u64> = (0..a.seeds)
        .map(|i| a.first_seed.checked_add(i))
        .collect::<Option<_>>()
        .ok_or_else(|| anyhow::anyhow!("--first-seed {}: seeds past u64::MAX", a.first_seed))?;
    let runs = plan(&a.out, &strategies, &seeds);
    let interrupt = Arc::new(AtomicBool::new(false));
    {
        let f = interrupt.clone();
        let _ = ctrlc::set_handler(move || f.store(true, std::sync::atomic::Ordering::Relaxed));
    }
    let bar = indicatif::ProgressBar::new(runs.len() as u64);
    bar.set_style(indicatif::ProgressStyle::with_template(
        "{bar:30} {pos}/{len} runs | {elapsed} | ETA {eta} | {msg}",
    )?);
    let threads = a
        .threads_per_job
        .unwrap_or_else(|| skyfollow_train::compare::threads_per_job(a.jobs));
    if threads == 0 {
        anyhow::bail!("--threads-per-job 0: expected at least 1 thread");
    }
    train_all(
        &cfg,
        &runs,
        a.jobs,
        threads,
        Some(&interrupt),
        &|r, _, _| {
            bar.inc(1);
            bar.set_message(format!("{} seed {} done", r.strategy, r.seed));
        },
    )?;
    bar.finish_and_clear();
    if interrupt.load(std::sync::atomic::Ordering::Relaxed) {
        println!("interrupted: run the same command again to continue");
        return Ok(());
    }
    let opts = SummaryOptions {
        window: a.window,
        threshold: a.threshold,
        ..Default::default()
    };
    // The program as users type it, not the path it ran from.
    let cmdline = std::iter::once("skyfollow".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    let table = write_outputs(&a.out, runs, &opts, Some((&cmdline, &cfg.world)))?;
    print!("{table}");
    Ok(())
}

/// curves.png/.svg, summary.csv and (for compare) compare.md; returns the table.
fn write_outputs(
    out: &Path,
    specs: Vec<skyfollow_train::compare::RunSpec>,
    opts: &SummaryOptions,
    command: Option<(&str, &str)>,
) -> anyhow::Result<String> {
    std::fs::create_dir_all(out)?;
    let data = specs
        .into_iter()
        .map(load_run)
        .collect::<anyhow::Result<Vec<_>>>()?;
    let groups = group(data);
    let seeds = groups.iter().map(|(_, g)| g.len()).max().unwrap_or(0);
    let summary = summarize(&groups, opts);
    let subtitle = format!(
        "{seeds} seed(s) per strategy: mean and 95% bootstrap band, moving average over {} episodes",
        opts.window
    );
    let plot = |title: &str, y_label: &str, curves: &[Curve]| CurvePlot {
        title: title.into(),
        subtitle: subtitle.clone(),
        x_label: "environment steps".into(),
        y_label: y_label.into(),
        series: curves
            .iter()
            .map(|c| Series {
                label: c.label.clone(),
                steps: c.steps.clone(),
                mean: c.bands.iter().map(|b| b.mean).collect(),
                lo: c.bands.iter().map(|b| b.lo).collect(),
                hi: c.bands.iter().map(|b| b.hi).collect(),
            })
            .collect(),
    };
    let files = write_curves(
        &plot(
            "Cumulative reward per episode",
            "episode return",
            &summary.return_curves,
        ),
        out,
        "curves",
    )?;
    let follow_files = write_curves(
        &plot(
            "Follow rate per episode (detected steps / step budget)",
            "follow rate",
            &summary.follow_curves,
        ),
        out,
        "curves-follow",
    )?;
    write_summary_csv(&out.join("summary.csv"), &summary.rows)?;
    let table = markdown_table(&summary.rows, summary.threshold);
    let diffs = markdown_differences(&summary.differences);
    if let Some((cmdline, world)) = command {
        let md = format!(
            "# Exploration comparison: {world}\n\n![learning curves](curves.png)\n\n\
             ![follow-rate curves](curves-follow.png)\n\n{table}\n\
             Eval follow rate: greedy evaluation at the end of each run, detected steps over the episode budget \
             (a collision forfeits the rest). Final return / follow rate: mean over the training episodes in the \
             last 10% of steps. AUC: mean height of the smoothed return curve over the run. [95% CI]: bootstrap \
             interval of the mean over seeds; ± is the standard deviation over seeds.\n\n\
             Each strategy minus {}, bootstrap over seeds:\n\n{diffs}\nProduced by:\n\n```sh\n{cmdline}\n```\n\nskyfollow {}\n",
            summary.rows.first().map_or("", |r| r.strategy.as_str()),
            env!("CARGO_PKG_VERSION")
        );
        std::fs::write(out.join("compare.md"), md)?;
    }
    Ok(format!(
        "{table}\n{diffs}\nwrote {}, {}, {}, {}\n",
        files.png.display(),
        files.svg.display(),
        follow_files.png.display(),
        out.join("summary.csv").display()
    ))
}
