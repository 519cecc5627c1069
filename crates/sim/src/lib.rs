//! The simulator side of skyfollow's loop (docs/design.md, "The loop").
//!
//! ```text
//! Simulator ──Frame──▶ Detector ──▶ FollowEnv ──▶ Agent
//!     ▲                                             │
//!     └────────── VelocityCommand ◀── action table ◀┘
//! ```
//!
//! [`api`] is the backend-independent contract (the [`Simulator`] trait,
//! [`Frame`], [`VelocityCommand`]); every backend (this crate's embedded
//! simulator, the AirSim client) implements it. Everything is in AirSim's
//! conventions: NED (x north/forward, y east/right, z down), metres, seconds,
//! radians internally.
//!
//! The embedded simulator: [`world`] (data files), [`geometry`] (shapes,
//! parry3d), [`person`], [`drone`], [`camera`] (ray caster), and
//! [`EmbeddedSim`] tying them together.

/// `keyed!(cfg: a, b)` is `[("a", cfg.a), ("b", cfg.b)]`: config fields
/// with their keys for a check's error message, each key spelled once (the
/// field's own name), so the message cannot name another key than the one
/// checked.
#[macro_export]
macro_rules! keyed {
    ($cfg:ident: $($field:ident),+ $(,)?) => {
        [$((stringify!($field), $cfg.$field)),+]
    };
}

pub mod api;
pub mod camera;
pub mod config;
pub mod drone;
mod embedded;
pub mod figure;
pub mod geometry;
pub mod person;
pub mod world;

pub use api::*;
pub use config::SimConfig;
pub use embedded::{check_image_size, EmbeddedSim, SceneObject};
pub use world::World;
