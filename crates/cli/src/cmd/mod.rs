//! Subcommands, one module each.
pub mod bench;
