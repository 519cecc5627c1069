//! MAVLink both ways, for leaving the simulator.
//!
//! - `skyfollow fly` ([`flight`], [`run`], [`link`], [`config`]): the
//!   follower as a companion-computer program. The policy acts on camera
//!   frames only (a [`flight::Camera`]: an AirSim server, real or
//!   `skyfollow serve`); its commands leave as velocity + yaw-rate
//!   setpoints to a PX4 (OFFBOARD) or ArduPilot (GUIDED) autopilot, with
//!   the failsafes of `[fly]`.
//! - `skyfollow serve --mavlink` ([`vehicle`]): the embedded drone as a
//!   MAVLink vehicle, an emulation of PX4's documented behaviour riding on
//!   the served world, so that `fly`, MAVSDK and pymavlink have a vehicle
//!   to talk to where no SITL can be installed.
//! - [`proxy`]: a loopback UDP proxy that drops, delays and cuts packets,
//!   for the fault tests.
//! - [`wire`]: connection strings, numbered sends, mode numbers, masks.
//!
//! docs/flying.md is the user's page: wiring, autopilot parameters,
//! failsafes, and what the emulation does and does not do.

#![warn(missing_docs)]

pub mod config;
pub mod flight;
pub mod link;
pub mod proxy;
pub mod run;
pub mod vehicle;
pub mod wire;

pub use config::{FailsafeAction, FlyConfig};
pub use flight::{Camera, ControlTiming, Fault, MavlinkFlight};
pub use link::{FlightClock, Link};
pub use run::{fly_episode, FlightEnd, FlightOutcome};
pub use vehicle::{Flavour, Vehicle, VehicleParams, VehicleStatus};
