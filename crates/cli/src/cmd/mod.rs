//! Subcommands, one module each.
pub mod bench;
pub mod detect;
pub mod models;
