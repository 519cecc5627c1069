//! Subcommands, one module each.
pub mod bench;
pub mod bench_airsim;
pub mod bench_train;
pub mod preview;
pub mod serve;
