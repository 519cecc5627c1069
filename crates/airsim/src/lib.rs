//! AirSim both ways.
//!
//! - [`rpc`]: msgpack-RPC framing shared by client and server.
//! - [`types`]: AirSim's structs with AirSim's field names.
pub mod rpc;
pub mod types;
