//! The emulated vehicle's documented PX4 rules, driven over MAVLink by
//! skyfollow's own link (pymavlink and MAVSDK check it independently in
//! tests/mavlink/).

use skyfollow_airsim::{AirSimClient, AirSimConfig, Server, ServerHandle};
use skyfollow_mavlink::link::Telemetry;
use skyfollow_mavlink::wire::{msg, px4, velocity_yaw_rate_mask};
use skyfollow_mavlink::{wire, Flavour, FlightClock, Link, Vehicle, VehicleParams, VehicleStatus};
use skyfollow_sim::{EmbeddedSim, SimConfig};
use std::net::UdpSocket;
use std::sync::{Arc, Mutex};

use msg::{MavCmd, MavMessage, MavResult};

struct Bench {
    /// Where the vehicle listens (for raw bytes).
    vehicle_addr: std::net::SocketAddr,
    /// The link's own socket, for raw bytes the vehicle accepts (its socket
    /// is connected to this one).
    raw: UdpSocket,
    server: ServerHandle,
    status: Arc<Mutex<VehicleStatus>>,
    link: Link,
    world: AirSimClient,
}

// BODY_NED is PX4's offboard frame (MAVLink deprecates it for BODY_FRD).
#[allow(deprecated)]
const BODY_NED: msg::MavFrame = msg::MavFrame::MAV_FRAME_BODY_NED;

fn bench() -> Bench {
    let fly_socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let vehicle_socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let vehicle_addr = vehicle_socket.local_addr().unwrap();
    vehicle_socket
        .connect(fly_socket.local_addr().unwrap())
        .unwrap();
    let vehicle = Vehicle::new(
        wire::open_udp(vehicle_socket, false).unwrap(),
        VehicleParams {
            log: false,
            // The tiny corridor is 3 m high.
            takeoff_altitude_m: 1.5,
            ..VehicleParams::new(Flavour::Px4)
        },
    );
    let status = vehicle.status();
    let sim = EmbeddedSim::load("tiny", SimConfig::default()).unwrap();
    let server = Server::bind(sim, 1, "127.0.0.1:0")
        .unwrap()
        .start_paused(true)
        .with_autopilot(Box::new(vehicle))
        .spawn();
    let raw = fly_socket.try_clone().unwrap();
    let link = Link::start(
        wire::open_udp(fly_socket, true).unwrap(),
        (1, 191),
        (1, 1),
        FlightClock::real(),
    );
    let world = AirSimClient::connect(AirSimConfig::at(&server.local_addr().to_string())).unwrap();
    let mut b = Bench {
        vehicle_addr,
        raw,
        server,
        status,
        link,
        world,
    };
    // `udpin` answers whoever sent last: hear the vehicle before talking.
    b.run(0.1, false);
    b.telemetry_when(|t| t.heartbeat_at.is_some());
    b
}

impl Bench {
    /// Advances the world `s` seconds in 50 ms slices, sending a zero
    /// velocity setpoint before each slice when `stream`.
    fn run(&mut self, s: f64, stream: bool) {
        let slices = (s / 0.05).round() as usize;
        for _ in 0..slices {
            if stream {
                self.link
                    .send(&MavMessage::SET_POSITION_TARGET_LOCAL_NED(
                        msg::SET_POSITION_TARGET_LOCAL_NED_DATA {
                            target_system: 1,
                            target_component: 1,
                            coordinate_frame: BODY_NED,
                            type_mask: velocity_yaw_rate_mask(),
                            ..Default::default()
                        },
                    ))
                    .unwrap();
            }
            self.world.sim_continue_for_time(0.05).unwrap();
        }
    }

    /// Sends `command` (again every half second, as `fly` does) and
    /// advances the world until its ACK arrives.
    fn command(&mut self, command: MavCmd, p: [f32; 7], stream: bool) -> MavResult {
        for i in 0..100 {
            if i % 10 == 0 {
                self.link.send_command(command, p, i / 10).unwrap();
            }
            self.run(0.05, stream);
            // The reader thread may take a moment after the tick.
            for _ in 0..20 {
                if let Some(r) = self.link.take_ack(command) {
                    return r;
                }
                std::thread::sleep(std::time::Duration::from_millis(2));
            }
        }
        panic!("no ACK for {command:?}");
    }

    fn status(&self) -> VehicleStatus {
        self.status.lock().unwrap().clone()
    }

    /// The telemetry once `cond` holds: the reader thread takes a moment
    /// after the world's tick (the wait only ends a hung test).
    fn telemetry_when(&self, cond: impl Fn(&Telemetry) -> bool) -> Telemetry {
        for _ in 0..500 {
            let t = self.link.telemetry().clone();
            if cond(&t) {
                return t;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        self.link.telemetry().clone()
    }
}

const OFFBOARD: [f32; 7] = [1.0, px4::MAIN_OFFBOARD as f32, 0.0, 0.0, 0.0, 0.0, 0.0];
const ARM: [f32; 7] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
const DISARM: [f32; 7] = [0.0; 7];

#[test]
fn offboard_needs_a_setpoint_stream_first() {
    let mut b = bench();
    b.run(0.5, false);
    let r = b.command(MavCmd::MAV_CMD_DO_SET_MODE, OFFBOARD, false);
    assert_eq!(r, MavResult::MAV_RESULT_DENIED);
    // A stream too short still does not count.
    b.run(0.5, true);
    let r = b.command(MavCmd::MAV_CMD_DO_SET_MODE, OFFBOARD, true);
    assert_eq!(r, MavResult::MAV_RESULT_DENIED);
    b.run(1.0, true);
    let r = b.command(MavCmd::MAV_CMD_DO_SET_MODE, OFFBOARD, true);
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(b.status().mode, "OFFBOARD");
    // The heartbeat says so, in PX4's encoding.
    b.run(1.1, true);
    let t = b.telemetry_when(|t| px4::split(t.custom_mode) == (px4::MAIN_OFFBOARD, 0));
    assert_eq!(px4::split(t.custom_mode), (px4::MAIN_OFFBOARD, 0));
    // The stream stops: offboard is lost after COM_OF_LOSS_T, Hold follows.
    b.run(1.5, false);
    let s = b.status();
    assert_eq!(s.mode, "HOLD", "{:#?}", s.events);
    assert!(s.events.iter().any(|e| e.contains("offboard lost")));
    drop(b.server);
}

#[test]
fn arming_disarming_takeoff_and_unknown_commands_are_answered() {
    let mut b = bench();
    b.run(0.2, false);
    // Takeoff before arming is denied.
    let r = b.command(MavCmd::MAV_CMD_NAV_TAKEOFF, [f32::NAN; 7], false);
    assert_eq!(r, MavResult::MAV_RESULT_DENIED);
    assert_eq!(
        b.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM, false),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let r = b.command(MavCmd::MAV_CMD_NAV_TAKEOFF, [f32::NAN; 7], false);
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    b.run(4.0, false);
    let s = b.status();
    assert_eq!(s.mode, "HOLD", "{:#?}", s.events);
    assert!((s.altitude_m - 1.5).abs() < 0.1, "{}", s.altitude_m);
    let t = b.telemetry_when(|t| t.armed && t.in_air());
    assert!(t.armed && t.in_air(), "{t:?}");
    assert!((t.altitude() - 1.5).abs() < 0.1, "{}", t.altitude());
    // No disarming in the air without the force code.
    assert_eq!(
        b.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, DISARM, false),
        MavResult::MAV_RESULT_DENIED
    );
    assert_eq!(
        b.command(MavCmd::MAV_CMD_DO_FLIGHTTERMINATION, [1.0; 7], false),
        MavResult::MAV_RESULT_UNSUPPORTED
    );
    // Land, touch down, disarm by itself.
    assert_eq!(
        b.command(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7], false),
        MavResult::MAV_RESULT_ACCEPTED
    );
    b.run(8.0, false);
    let s = b.status();
    assert!(!s.armed, "{:#?}", s.events);
    assert!(s
        .events
        .iter()
        .any(|e| e.contains("disarmed after landing")));
}

#[test]
fn malformed_packets_are_ignored_and_the_vehicle_goes_on() {
    let mut b = bench();
    let mut frames: Vec<Vec<u8>> = vec![
        vec![],
        vec![0xFD],
        vec![0xFD, 0xFF, 0, 0, 0, 1, 1, 76, 0, 0],
        vec![0xFE, 33, 0, 255, 190, 76],
        (0..=255u8).collect(),
    ];
    // A valid COMMAND_LONG with its CRC spoilt, and cut short.
    let mut good = Vec::new();
    let arm = MavMessage::COMMAND_LONG(msg::COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        param1: 1.0,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    mavlink::write_v2_msg(&mut good, mavlink::MavHeader::default(), &arm).unwrap();
    let mut bad_crc = good.clone();
    let n = bad_crc.len();
    bad_crc[n - 1] ^= 0xFF;
    frames.push(bad_crc);
    frames.push(good[..good.len() / 2].to_vec());
    for f in &frames {
        b.raw.send_to(f, b.vehicle_addr).unwrap();
    }
    b.run(0.2, false);
    // The spoilt arm command did not arm; a good one still does (rust-mavlink
    // reads UDP as a stream: the datagram after a truncated one may be lost,
    // and the resend arrives).
    assert!(!b.status().armed);
    let r = b.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM, false);
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    assert!(b.status().armed);
}
