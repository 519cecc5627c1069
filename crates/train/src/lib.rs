//! Training runs: the loop that joins the follow task's Env and the D3QN
//! agent, and everything a run leaves on disk.
//!
//! - [`config`]: the run's TOML (every part's section, documented defaults);
//! - [`setup`]: backend, detector and Env from a config;
//! - [`run`]: the training loop, checkpoints and exact resume;
//! - [`metrics`], [`tensorboard`]: what a run logs;
//! - [`policies`]: `random`, `servo` or a trained policy by name.

pub mod compare;
pub mod config;
pub mod curves;
pub mod metrics;
pub mod policies;
pub mod run;
pub mod setup;
pub mod tensorboard;

pub use config::RunConfig;
pub use run::{extend, mirror_twins, resume, start, TrainOptions, TrainOutcome};
