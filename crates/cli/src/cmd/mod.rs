//! Subcommands, one module each.
pub mod bench;
pub mod bench_airsim;
pub mod preview;
pub mod serve;
