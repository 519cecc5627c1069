//! AirSim both ways.
//!
//! - [`rpc`]: msgpack-RPC framing shared by client and server.
//! - [`types`]: AirSim's structs with AirSim's field names.
//! - [`client`]: [`AirSimClient`], typed calls with the Python client's wire names.
//! - [`backend`]: [`AirSimSim`], a `skyfollow_sim::Simulator` over a client
//!   (lock-step with `simPause` / `simContinueForTime`).
//! - [`detector`]: [`AirSimDetector`], the `airsim-detections` detector.
//! - [`server`]: `skyfollow serve`, the embedded simulator behind the same API
//!   (its module docs say how simulated time runs).
//! - [`palette`]: segmentation colours shared by server and backend.
//!
//! Using a server as the backend of `train` / `eval` / `record`:
//!
//! ```no_run
//! use skyfollow_airsim::{AirSimConfig, AirSimDetector, AirSimSim};
//! // `--backend airsim --airsim-addr 127.0.0.1:41451`, or an `[airsim]` table.
//! let cfg = AirSimConfig::at("127.0.0.1:41451");
//! let sim = AirSimSim::connect(&cfg)?; // a skyfollow_sim::Simulator
//! // `--detector airsim-detections`:
//! let detector = AirSimDetector::connect(&cfg)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The world, its `[sim]` settings and the camera size are the server's
//! (`skyfollow serve --world W --width N --height N`); the backend learns the
//! camera from the server at connect.

#![warn(missing_docs)]

pub mod backend;
pub mod client;
pub mod config;
pub mod detector;
pub mod palette;
pub mod rpc;
pub mod server;
pub mod types;

pub use backend::AirSimSim;
pub use client::AirSimClient;
pub use config::AirSimConfig;
pub use detector::AirSimDetector;
pub use server::{Autopilot, Server, ServerHandle, VehicleView};

/// skyfollow's extension: `skyfollowVersion() -> int`, answered only by
/// `skyfollow serve` (a real AirSim answers "unknown method").
pub const EXT_VERSION: &str = "skyfollowVersion";
/// skyfollow's extension: `skyfollowReset(seed)`, AirSim's `reset` for the
/// episode of `seed`.
pub const EXT_RESET: &str = "skyfollowReset";
