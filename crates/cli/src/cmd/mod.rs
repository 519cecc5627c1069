//! Subcommands, one module each.
pub mod bench;
pub mod bench_airsim;
pub mod bench_detect;
pub mod bench_train;
pub mod common;
pub mod config;
pub mod detect;
pub mod eval;
pub mod fly;
pub mod models;
pub mod plot;
pub mod preview;
pub mod record;
pub mod serve;
pub mod train;
pub mod worlds;
