//! `metrics.csv`: one row per training episode.
//!
//! Rows hold no wall-clock values, so a resumed run writes exactly the file an
//! uninterrupted one does. On resume the file is cut back to the length the
//! checkpoint recorded, so no row is lost or written twice.

use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{self, Seek};
use std::path::Path;

/// One episode of a training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    /// Global environment step at the episode's end.
    pub step: u64,
    pub episode: u64,
    pub seed: u64,
    #[serde(rename = "return")]
    #[serde(serialize_with = "seven_digits")]
    pub episode_return: f64,
    pub length: usize,
    pub collided: u8,
    /// How the episode ended: `person-collision`, `world-collision` or
    /// `truncated` (empty in logs written before it existed).
    #[serde(default)]
    pub end: String,
    /// Detected steps over the episode budget (NaN in older logs).
    #[serde(default = "nan")]
    #[serde(serialize_with = "seven_digits")]
    pub follow_rate: f64,
    #[serde(serialize_with = "seven_digits")]
    pub tracking_rate: f64,
    #[serde(serialize_with = "seven_digits")]
    pub mean_centring_error: f64,
    #[serde(serialize_with = "seven_digits")]
    pub mean_follow_distance: f64,
    /// Exploration diagnostics (NaN where a strategy has no such value).
    #[serde(serialize_with = "seven_digits")]
    pub epsilon: f64,
    #[serde(serialize_with = "seven_digits")]
    pub explore_fraction: f64,
    #[serde(serialize_with = "seven_digits")]
    pub convergence_error: f64,
    /// Mean training loss over the episode's updates (NaN before learning starts).
    #[serde(serialize_with = "seven_digits")]
    pub loss: f64,
    /// The episode was flown by `train.teacher`, not the agent (false in
    /// logs written before it existed). Learning curves leave these out.
    #[serde(default)]
    pub teacher: bool,
}

fn nan() -> f64 {
    f64::NAN
}

/// A float column written to 7 significant digits: far finer than any
/// table drawn from it, and about half the bytes of the shortest exact
/// form (the committed results' `metrics.csv` files are most of the
/// repository).
fn seven_digits<S: serde::Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(format!("{v:.6e}").parse().unwrap_or(*v))
}

/// Appends rows to a CSV log (`metrics.csv`, `evals.csv`) that a checkpoint
/// can cut back to.
pub struct CsvLog {
    out: csv::Writer<File>,
}

impl CsvLog {
    /// Creates the file with its header.
    pub fn create(path: &Path, header: &[&str]) -> io::Result<Self> {
        let file = File::create(path)?;
        let mut out = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(file);
        out.write_record(header)?;
        Ok(Self { out })
    }

    /// Reopens for appending after cutting the file to `len` bytes.
    pub fn reopen(path: &Path, len: u64) -> io::Result<Self> {
        let mut file = OpenOptions::new().write(true).open(path)?;
        file.set_len(len)?;
        file.seek(io::SeekFrom::End(0))?;
        Ok(Self {
            out: csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(file),
        })
    }

    pub fn write<T: Serialize>(&mut self, row: &T) -> io::Result<()> {
        self.out.serialize(row).map_err(io::Error::other)
    }

    /// Flushes to disk and returns the file's length.
    pub fn flush(&mut self) -> io::Result<u64> {
        self.out.flush()?;
        let f = self.out.get_ref();
        f.sync_data()?;
        f.metadata().map(|m| m.len())
    }
}

/// The columns of `metrics.csv`, in [`EpisodeRow`]'s order.
pub const METRICS_HEADER: [&str; 16] = [
    "step",
    "episode",
    "seed",
    "return",
    "length",
    "collided",
    "end",
    "follow_rate",
    "tracking_rate",
    "mean_centring_error",
    "mean_follow_distance",
    "epsilon",
    "explore_fraction",
    "convergence_error",
    "loss",
    "teacher",
];

/// Reads a run's `metrics.csv`.
pub fn read_metrics(path: &Path) -> anyhow::Result<Vec<EpisodeRow>> {
    let mut r = csv::Reader::from_path(path)
        .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
    r.deserialize()
        .map(|row| row.map_err(|e| anyhow::anyhow!("{}: {e}", path.display())))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: u64) -> EpisodeRow {
        EpisodeRow {
            step,
            episode: step / 10,
            seed: 3,
            episode_return: 1.25,
            length: 10,
            collided: 1,
            end: "world-collision".into(),
            follow_rate: 0.25,
            tracking_rate: 0.5,
            mean_centring_error: f64::NAN,
            mean_follow_distance: 2.0,
            epsilon: 0.1,
            explore_fraction: 0.2,
            convergence_error: f64::NAN,
            loss: 0.01,
            teacher: false,
        }
    }

    #[test]
    fn rows_round_trip_and_reopen_drops_rows_after_the_cut() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("metrics.csv");
        let mut w = CsvLog::create(&p, &METRICS_HEADER).unwrap();
        w.write(&row(10)).unwrap();
        let cut = w.flush().unwrap();
        w.write(&row(20)).unwrap();
        w.flush().unwrap();
        drop(w);
        let mut w = CsvLog::reopen(&p, cut).unwrap();
        w.write(&row(30)).unwrap();
        w.flush().unwrap();
        let rows = read_metrics(&p).unwrap();
        assert_eq!(
            rows.iter().map(|r| r.step).collect::<Vec<_>>(),
            vec![10, 30]
        );
        assert!(rows[0].mean_centring_error.is_nan());
        assert_eq!(rows[0].mean_follow_distance, 2.0);
    }
}
