//! Subcommands, one module each.
pub mod bench;
pub mod serve;
pub mod preview;
