//! AirSim both ways.
//!
//! - [`rpc`]: msgpack-RPC framing shared by client and server.
//! - [`types`]: AirSim's structs with AirSim's field names.
//! - [`client`]: [`AirSimClient`], typed calls with the Python client's wire names.
//! - [`backend`]: [`AirSimSim`], a `skyfollow_sim::Simulator` over a client
//!   (lock-step with `simPause` / `simContinueForTime`).
//! - [`detector`]: [`AirSimDetector`], the `airsim-detections` detector.
//! - [`server`]: `skyfollow serve`, the embedded simulator behind the same API.
//! - [`palette`]: segmentation colours shared by server and backend.

pub mod backend;
pub mod client;
pub mod detector;
pub mod palette;
pub mod rpc;
pub mod server;
pub mod types;

pub use backend::{AirSimConfig, AirSimSim};
pub use client::{AirSimClient, ClientConfig};
pub use detector::AirSimDetector;
pub use server::{Server, ServerHandle};

/// skyfollow's extension: `skyfollowVersion() -> int`, answered only by
/// `skyfollow serve` (a real AirSim answers "unknown method").
pub const EXT_VERSION: &str = "skyfollowVersion";
/// skyfollow's extension: `skyfollowReset(seed)`, AirSim's `reset` for the
/// episode of `seed`.
pub const EXT_RESET: &str = "skyfollowReset";
