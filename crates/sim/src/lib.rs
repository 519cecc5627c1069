//! The simulator side of skyfollow's loop.
//!
//! ```text
//! Simulator ──Frame──▶ Detector ──▶ FollowTask ──▶ Agent
//!     ▲                                              │
//!     └────────── VelocityCommand ◀── ActionTable ◀──┘
//! ```
//!
//! [`api`] is the backend-independent contract (the [`Simulator`] trait,
//! [`Frame`], [`VelocityCommand`]); every backend (this crate's embedded
//! simulator, the AirSim client) implements it. Everything is in AirSim's
//! conventions: NED (x north/forward, y east/right, z down), metres, seconds,
//! radians internally.

pub mod api;

pub use api::*;
