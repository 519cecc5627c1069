//! AirSim RPC: client backend and server.
