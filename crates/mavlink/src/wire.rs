//! The MAVLink side shared by both ends: opening connection strings, a
//! sender that numbers its packets, the mode numbers of PX4 and ArduPilot,
//! and the setpoint type mask.
//!
//! Messages are the `common` dialect of the `mavlink` crate (rust-mavlink),
//! sent as MAVLink 2; both versions are accepted on receipt (pymavlink
//! speaks MAVLink 1 unless told otherwise).

use mavlink::dialects::common::{MavMessage, PositionTargetTypemask};
use mavlink::{Connectable, MavConnection, MavHeader, UdpConfig, UdpMode};
use std::net::UdpSocket;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;

pub use mavlink::dialects::common as msg;

/// A MAVLink connection of the common dialect, shared between a reader
/// thread and senders.
pub type Conn = Arc<mavlink::Connection<MavMessage>>;

/// The connection strings `--mavlink` accepts, for error messages.
pub const ADDRESS_FORMS: &str = "udpin:HOST:PORT (listen, answer the sender), udpout:HOST:PORT, \
     tcpin:HOST:PORT, tcpout:HOST:PORT or serial:DEVICE:BAUD";

/// Opens `address` (rust-mavlink's connection strings); the error names the
/// address and the forms expected.
pub fn open(address: &str) -> Result<Conn, String> {
    let parsed = mavlink::ConnectionAddress::parse_address(address)
        .map_err(|e| format!("bad MAVLink address {address:?}: {e}: expected {ADDRESS_FORMS}"))?;
    let conn = parsed
        .connect::<MavMessage>()
        .map_err(|e| format!("cannot open MAVLink address {address:?}: {e}"))?;
    Ok(prepare(conn))
}

/// A connection over an already bound UDP socket (tests bind port 0 and
/// learn the port first). `listen`: answer whoever sent last (`udpin`);
/// otherwise the socket must be connected to its peer.
pub fn open_udp(socket: UdpSocket, listen: bool) -> Result<Conn, String> {
    let mode = if listen {
        UdpMode::Udpin
    } else {
        UdpMode::Udpout
    };
    let conn = UdpConfig::from_socket(socket, mode)
        .and_then(|c| c.connect::<MavMessage>())
        .map_err(|e| format!("cannot open MAVLink UDP socket: {e}"))?;
    Ok(prepare(conn))
}

fn prepare(mut conn: mavlink::Connection<MavMessage>) -> Conn {
    conn.set_protocol_version(mavlink::MavlinkVersion::V2);
    conn.set_allow_recv_any_version(true);
    Arc::new(conn)
}

/// Sends as one system and component, numbering packets as MAVLink wants.
pub struct Sender {
    conn: Conn,
    system_id: u8,
    component_id: u8,
    sequence: AtomicU8,
}

impl Sender {
    /// A sender on `conn` as `system_id`/`component_id`.
    pub fn new(conn: Conn, system_id: u8, component_id: u8) -> Self {
        Self {
            conn,
            system_id,
            component_id,
            sequence: AtomicU8::new(0),
        }
    }

    /// Sends `m`; an I/O error is returned, not retried (the next periodic
    /// send is the retry).
    pub fn send(&self, m: &MavMessage) -> Result<(), String> {
        let header = MavHeader {
            system_id: self.system_id as u32,
            component_id: self.component_id,
            sequence: self.sequence.fetch_add(1, Ordering::Relaxed),
        };
        self.conn
            .send(&header, m)
            .map(|_| ())
            .map_err(|e| format!("MAVLink send: {e}"))
    }

    /// The connection, for receiving.
    pub fn conn(&self) -> &Conn {
        &self.conn
    }
}

/// `SET_POSITION_TARGET_LOCAL_NED` type mask for velocity and yaw rate:
/// position, acceleration and yaw ignored (bits 0-2, 6-8, 10 set: 0x05C7).
pub fn velocity_yaw_rate_mask() -> PositionTargetTypemask {
    use PositionTargetTypemask as T;
    T::POSITION_TARGET_TYPEMASK_X_IGNORE
        | T::POSITION_TARGET_TYPEMASK_Y_IGNORE
        | T::POSITION_TARGET_TYPEMASK_Z_IGNORE
        | T::POSITION_TARGET_TYPEMASK_AX_IGNORE
        | T::POSITION_TARGET_TYPEMASK_AY_IGNORE
        | T::POSITION_TARGET_TYPEMASK_AZ_IGNORE
        | T::POSITION_TARGET_TYPEMASK_YAW_IGNORE
}

/// PX4's main modes in a heartbeat's `custom_mode` (bits 16-23) and the
/// AUTO sub modes (bits 24-31), px4_custom_mode.h.
pub mod px4 {
    /// Main mode POSCTL.
    pub const MAIN_POSCTL: u8 = 3;
    /// Main mode AUTO (with a sub mode).
    pub const MAIN_AUTO: u8 = 4;
    /// Main mode OFFBOARD.
    pub const MAIN_OFFBOARD: u8 = 6;
    /// AUTO sub mode TAKEOFF.
    pub const SUB_TAKEOFF: u8 = 2;
    /// AUTO sub mode LOITER ("Hold").
    pub const SUB_LOITER: u8 = 3;
    /// AUTO sub mode LAND.
    pub const SUB_LAND: u8 = 6;

    /// The heartbeat's `custom_mode` for a main and sub mode.
    pub fn custom_mode(main: u8, sub: u8) -> u32 {
        ((main as u32) << 16) | ((sub as u32) << 24)
    }

    /// The main and sub mode of a heartbeat's `custom_mode`.
    pub fn split(custom_mode: u32) -> (u8, u8) {
        ((custom_mode >> 16) as u8, (custom_mode >> 24) as u8)
    }
}

/// ArduCopter's flight modes (`custom_mode`, copter numbering).
pub mod ardupilot {
    /// GUIDED: the companion computer's mode.
    pub const GUIDED: u32 = 4;
    /// LOITER: hold position.
    pub const LOITER: u32 = 5;
    /// LAND.
    pub const LAND: u32 = 9;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_velocity_yaw_rate_mask_is_0x05c7() {
        assert_eq!(velocity_yaw_rate_mask().bits(), 0x05C7);
    }

    #[test]
    fn px4_modes_sit_in_bits_16_to_31() {
        assert_eq!(px4::custom_mode(px4::MAIN_OFFBOARD, 0), 6 << 16);
        assert_eq!(
            px4::split(px4::custom_mode(px4::MAIN_AUTO, px4::SUB_LOITER)),
            (4, 3)
        );
    }

    #[test]
    fn a_bad_address_names_itself_and_the_forms() {
        let e = open("udp:1.2.3.4").err().unwrap();
        assert!(
            e.contains("\"udp:1.2.3.4\"") && e.contains("udpin:HOST:PORT"),
            "{e}"
        );
    }
}
