//! Learning curves over seeds: smoothing, a common step grid, the mean and a
//! bootstrap 95% confidence band, and the comparison table's numbers.
//!
//! A run's curve is one [`Metric`] of its episodes (the return, or the
//! follow rate) against the global step at which each episode ended, smoothed by a trailing moving average over `window`
//! episodes. To average runs whose episodes end at different steps, each
//! smoothed curve is sampled on a common grid of steps (the value of the last
//! episode that ended at or before the grid step). The band at each grid step
//! is the 2.5–97.5 percentile range of the mean over seeds resampled with
//! replacement (`resamples` times, from a fixed seed).

use crate::metrics::EpisodeRow;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// What a curve plots, per training episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Metric {
    /// The episode's return.
    Return,
    /// Detected steps over the episode budget (the headline measure).
    FollowRate,
}

impl Metric {
    /// The metric of each episode.
    pub fn values(self, rows: &[EpisodeRow]) -> Vec<f64> {
        rows.iter()
            .map(|r| match self {
                Metric::Return => r.episode_return,
                Metric::FollowRate => r.follow_rate,
            })
            .collect()
    }
}

/// Trailing moving average over `window` episodes (shorter at the start).
pub fn smooth(values: &[f64], window: usize) -> Vec<f64> {
    let w = window.max(1);
    let mut out = Vec::with_capacity(values.len());
    let mut sum = 0.0;
    for (i, &v) in values.iter().enumerate() {
        sum += v;
        if i >= w {
            sum -= values[i - w];
        }
        out.push(sum / (i + 1).min(w) as f64);
    }
    out
}

/// A run's smoothed metric sampled at `grid` steps (NaN before its first episode ends).
pub fn on_grid(rows: &[EpisodeRow], metric: Metric, window: usize, grid: &[u64]) -> Vec<f64> {
    let s = smooth(&metric.values(rows), window);
    let mut out = Vec::with_capacity(grid.len());
    let mut j = 0;
    for &g in grid {
        while j < rows.len() && rows[j].step <= g {
            j += 1;
        }
        out.push(if j == 0 { f64::NAN } else { s[j - 1] });
    }
    out
}

/// `points` evenly spaced steps from `total / points` to `total`.
pub fn grid(total: u64, points: usize) -> Vec<u64> {
    let n = points.max(1) as u64;
    (1..=n).map(|i| total * i / n).collect()
}

/// Mean over seeds and its bootstrap band at one grid step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Band {
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
}

/// The mean of `samples` with a bootstrap `confidence` interval (e.g. 0.95).
pub fn bootstrap_mean(
    samples: &[f64],
    resamples: usize,
    confidence: f64,
    rng: &mut ChaCha8Rng,
) -> Band {
    let xs: Vec<f64> = samples.iter().copied().filter(|v| v.is_finite()).collect();
    let n = xs.len();
    if n == 0 {
        return Band {
            mean: f64::NAN,
            lo: f64::NAN,
            hi: f64::NAN,
        };
    }
    let mean = xs.iter().sum::<f64>() / n as f64;
    let mut means: Vec<f64> = (0..resamples.max(1))
        .map(|_| (0..n).map(|_| xs[rng.gen_range(0..n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let q = |p: f64| means[((p * (means.len() - 1) as f64).round() as usize).min(means.len() - 1)];
    let tail = (1.0 - confidence) / 2.0;
    Band {
        mean,
        lo: q(tail),
        hi: q(1.0 - tail),
    }
}

/// `mean(a) - mean(b)` with a bootstrap `confidence` interval: each group's
/// seeds resampled with replacement, independently.
pub fn bootstrap_difference(
    a: &[f64],
    b: &[f64],
    resamples: usize,
    confidence: f64,
    rng: &mut ChaCha8Rng,
) -> Band {
    let finite =
        |xs: &[f64]| -> Vec<f64> { xs.iter().copied().filter(|v| v.is_finite()).collect() };
    let (a, b) = (finite(a), finite(b));
    if a.is_empty() || b.is_empty() {
        return Band {
            mean: f64::NAN,
            lo: f64::NAN,
            hi: f64::NAN,
        };
    }
    let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
    let resample = |xs: &[f64], rng: &mut ChaCha8Rng| {
        (0..xs.len())
            .map(|_| xs[rng.gen_range(0..xs.len())])
            .sum::<f64>()
            / xs.len() as f64
    };
    let mut diffs: Vec<f64> = (0..resamples.max(1))
        .map(|_| resample(&a, rng) - resample(&b, rng))
        .collect();
    diffs.sort_by(f64::total_cmp);
    let q = |p: f64| diffs[((p * (diffs.len() - 1) as f64).round() as usize).min(diffs.len() - 1)];
    let tail = (1.0 - confidence) / 2.0;
    Band {
        mean: mean(&a) - mean(&b),
        lo: q(tail),
        hi: q(1.0 - tail),
    }
}

/// One strategy's curve: a band per grid step.
#[derive(Clone, Debug, Serialize)]
pub struct Curve {
    pub label: String,
    pub steps: Vec<u64>,
    pub bands: Vec<Band>,
}

/// The curve of a group of runs (one per seed) on a common grid.
pub fn group_curve(
    label: &str,
    runs: &[Vec<EpisodeRow>],
    metric: Metric,
    window: usize,
    grid: &[u64],
    seed: u64,
) -> Curve {
    let per_run: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| on_grid(r, metric, window, grid))
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let bands = (0..grid.len())
        .map(|i| {
            let xs: Vec<f64> = per_run.iter().map(|c| c[i]).collect();
            bootstrap_mean(&xs, 1000, 0.95, &mut rng)
        })
        .collect();
    Curve {
        label: label.to_string(),
        steps: grid.to_vec(),
        bands,
    }
}

/// Mean metric of the episodes that ended in the last `fraction` of `total` steps.
pub fn final_value(rows: &[EpisodeRow], metric: Metric, total: u64, fraction: f64) -> f64 {
    let from = (total as f64 * (1.0 - fraction)) as u64;
    let values = metric.values(rows);
    let tail: Vec<f64> = rows
        .iter()
        .zip(&values)
        .filter(|(r, _)| r.step > from)
        .map(|(_, &v)| v)
        .collect();
    if tail.is_empty() {
        values.last().copied().unwrap_or(f64::NAN)
    } else {
        tail.iter().sum::<f64>() / tail.len() as f64
    }
}

/// Area under the smoothed curve, per step (the mean height over the grid),
/// so runs of different lengths compare.
pub fn area_under_curve(rows: &[EpisodeRow], metric: Metric, window: usize, grid: &[u64]) -> f64 {
    let ys: Vec<f64> = on_grid(rows, metric, window, grid)
        .into_iter()
        .map(|v| if v.is_nan() { 0.0 } else { v })
        .collect();
    ys.iter().sum::<f64>() / ys.len().max(1) as f64
}

/// The first step at which the smoothed metric reaches `threshold`.
pub fn steps_to_threshold(
    rows: &[EpisodeRow],
    metric: Metric,
    window: usize,
    threshold: f64,
) -> Option<u64> {
    smooth(&metric.values(rows), window)
        .iter()
        .zip(rows)
        .find(|(v, _)| **v >= threshold)
        .map(|(_, r)| r.step)
}

/// Mean and sample standard deviation.
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    let xs: Vec<f64> = xs.iter().copied().filter(|v| v.is_finite()).collect();
    let n = xs.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let m = xs.iter().sum::<f64>() / n as f64;
    let var = if n > 1 {
        xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64
    } else {
        0.0
    };
    (m, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(points: &[(u64, f64)]) -> Vec<EpisodeRow> {
        points
            .iter()
            .enumerate()
            .map(|(i, &(step, ret))| EpisodeRow {
                step,
                episode: i as u64,
                seed: 0,
                episode_return: ret,
                length: 1,
                collided: 0,
                end: "truncated".into(),
                follow_rate: ret / 10.0,
                tracking_rate: 0.0,
                mean_centring_error: 0.0,
                mean_follow_distance: 0.0,
                epsilon: 0.0,
                explore_fraction: 0.0,
                convergence_error: 0.0,
                loss: 0.0,
                teacher: false,
            })
            .collect()
    }

    #[test]
    fn smoothing_is_a_trailing_mean() {
        assert_eq!(smooth(&[1.0, 3.0, 5.0, 7.0], 2), vec![1.0, 2.0, 4.0, 6.0]);
        assert_eq!(smooth(&[1.0, 3.0], 1), vec![1.0, 3.0]);
    }

    #[test]
    fn grid_sampling_holds_the_last_finished_episode() {
        let r = rows(&[(10, 1.0), (25, 3.0), (40, 5.0)]);
        assert_eq!(grid(40, 4), vec![10, 20, 30, 40]);
        let ys = on_grid(&r, Metric::Return, 1, &[5, 10, 20, 30, 40]);
        assert!(ys[0].is_nan());
        assert_eq!(&ys[1..], &[1.0, 1.0, 3.0, 5.0]);
    }

    #[test]
    fn bootstrap_band_of_constant_data_collapses() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let b = bootstrap_mean(&[2.0; 5], 500, 0.95, &mut rng);
        assert_eq!((b.mean, b.lo, b.hi), (2.0, 2.0, 2.0));
    }

    #[test]
    fn bootstrap_band_matches_the_normal_approximation() {
        // 400 samples 0..=9 repeated: mean 4.5, sd 2.872; the 95% band of the
        // mean is about 4.5 ± 1.96 * 2.872 / sqrt(400) = 4.5 ± 0.281.
        let xs: Vec<f64> = (0..400).map(|i| (i % 10) as f64).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let b = bootstrap_mean(&xs, 4000, 0.95, &mut rng);
        assert!((b.mean - 4.5).abs() < 1e-12);
        assert!((b.hi - b.mean - 0.281).abs() < 0.04, "{b:?}");
        assert!((b.mean - b.lo - 0.281).abs() < 0.04, "{b:?}");
    }

    #[test]
    fn difference_interval_excludes_zero_only_for_a_real_gap() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let a = [1.0, 1.1, 0.9, 1.05, 0.95];
        let b = [0.0, 0.1, -0.1, 0.05, -0.05];
        let d = bootstrap_difference(&a, &b, 2000, 0.95, &mut rng);
        assert!((d.mean - 1.0).abs() < 1e-12);
        assert!(d.lo > 0.8 && d.hi < 1.2, "{d:?}");
        let d = bootstrap_difference(&a, &a, 2000, 0.95, &mut rng);
        assert!(d.lo < 0.0 && d.hi > 0.0, "{d:?}");
    }

    #[test]
    fn two_seed_band_spans_the_seeds() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let b = bootstrap_mean(&[0.0, 2.0], 2000, 0.95, &mut rng);
        assert_eq!((b.mean, b.lo, b.hi), (1.0, 0.0, 2.0));
    }

    #[test]
    fn table_numbers() {
        let r = rows(&[(10, 0.0), (50, 1.0), (95, 3.0), (100, 5.0)]);
        assert_eq!(final_value(&r, Metric::Return, 100, 0.1), 4.0);
        assert_eq!(final_value(&r, Metric::FollowRate, 100, 0.1), 0.4);
        assert_eq!(steps_to_threshold(&r, Metric::Return, 1, 2.5), Some(95));
        assert_eq!(steps_to_threshold(&r, Metric::Return, 1, 9.0), None);
        assert_eq!(
            steps_to_threshold(&r, Metric::FollowRate, 1, 0.25),
            Some(95)
        );
        let (m, s) = mean_std(&[1.0, 3.0]);
        assert_eq!(m, 2.0);
        assert!((s - 2f64.sqrt()).abs() < 1e-12);
        assert!(
            (area_under_curve(&r, Metric::Return, 1, &grid(100, 4))
                - (0.0 + 1.0 + 1.0 + 5.0) / 4.0)
                .abs()
                < 1e-12
        );
    }
}
