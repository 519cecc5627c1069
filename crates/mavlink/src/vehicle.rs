//! The embedded drone as a MAVLink vehicle (`skyfollow serve --mavlink
//! ADDR`): an **emulation of PX4's documented behaviour**, not PX4. No PX4
//! or ArduPilot SITL binary can be installed here, so `fly` and third-party
//! clients (MAVSDK, pymavlink) need something to talk to; this is it.
//!
//! It rides on the served world as an [`Autopilot`]: ticked before every
//! physics step in simulated time, it reads what arrived, answers commands
//! with `COMMAND_ACK`, sends telemetry at its rates and flies the drone.
//!
//! What is emulated (PX4 flavour; docs/flying.md has the table):
//! - `HEARTBEAT` at 1 Hz (quadrotor, autopilot PX4, PX4's `custom_mode`
//!   encoding), `LOCAL_POSITION_NED` and `ATTITUDE` at 50 Hz,
//!   `EXTENDED_SYS_STATE` at 5 Hz, `SYS_STATUS` at 1 Hz; the local frame's
//!   origin is the drone's start point (its position at reset).
//! - `MAV_CMD_COMPONENT_ARM_DISARM` (denied in the air without the force
//!   code, or when preflight checks are set to fail),
//!   `MAV_CMD_DO_SET_MODE` (OFFBOARD, AUTO.LOITER "Hold", AUTO.LAND,
//!   AUTO.TAKEOFF, POSCTL as Hold), `MAV_CMD_NAV_TAKEOFF` (to
//!   `MIS_TAKEOFF_ALT`), `MAV_CMD_NAV_LAND`, `SET_MESSAGE_INTERVAL` and
//!   `REQUEST_MESSAGE` (`AUTOPILOT_VERSION`); anything else is answered
//!   `MAV_RESULT_UNSUPPORTED`.
//! - The offboard entry rule: OFFBOARD is denied unless setpoints have
//!   streamed for `stream_min_s` (1 s) with no gap over `stream_gap_s`
//!   (0.5 s, i.e. more than 2 Hz).
//! - The offboard-loss failsafe: in OFFBOARD, no setpoint for
//!   `COM_OF_LOSS_T` (1 s) switches to Hold (what PX4 does with
//!   `COM_OBL_RC_ACT` unable to use RC).
//! - `SET_POSITION_TARGET_LOCAL_NED` in `MAV_FRAME_LOCAL_NED` or
//!   `MAV_FRAME_BODY_NED`; BODY_NED is rotated by heading only (vz stays
//!   world-down), as in PX4.
//!
//! What the embedded drone cannot do: it has no lateral axis (it flies
//! forward, vertically and in yaw), so the lateral part of a velocity is
//! dropped (logged once), and setpoints that ask for positions or
//! accelerations hold the drone where it is.
//!
//! The ArduPilot flavour (`--mavlink-autopilot ardupilot`) differs where
//! ArduCopter does: autopilot ARDUPILOTMEGA, copter mode numbers, GUIDED
//! takes setpoints without a prior stream, and a velocity older than
//! `GUID_TIMEOUT` (3 s) stops the drone but keeps GUIDED.

use crate::wire::{ardupilot, msg, px4, Conn, Sender};
use mavlink::dialects::common::MavMessage;
use mavlink::MavConnection;
use msg::{MavCmd, MavFrame, MavLandedState, MavModeFlag, MavResult, PositionTargetTypemask};
use skyfollow_airsim::{Autopilot, VehicleView};
use skyfollow_sim::VelocityCommand;
use std::sync::{Arc, Mutex};

/// Which autopilot's documented behaviour the vehicle follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flavour {
    /// PX4: OFFBOARD mode, the stream rule, `COM_OF_LOSS_T`.
    Px4,
    /// ArduCopter: GUIDED mode, `GUID_TIMEOUT`.
    ArduPilot,
}

impl Flavour {
    /// `px4` or `ardupilot`; the error names the value and the choices.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "px4" => Ok(Self::Px4),
            "ardupilot" => Ok(Self::ArduPilot),
            other => Err(format!(
                "bad autopilot {other:?}: expected `px4` or `ardupilot`"
            )),
        }
    }
}

/// The emulated vehicle's parameters, named after the autopilot's where it
/// has one.
#[derive(Clone, Debug)]
pub struct VehicleParams {
    /// Which autopilot to emulate.
    pub flavour: Flavour,
    /// MAVLink system id (1, as SITL).
    pub system_id: u8,
    /// Setpoint silence that ends offboard (PX4 `COM_OF_LOSS_T`, 1 s) or
    /// stops a guided velocity (ArduPilot `GUID_TIMEOUT`, 3 s), seconds.
    pub setpoint_timeout_s: f64,
    /// How long setpoints must have streamed before OFFBOARD is accepted, s.
    pub stream_min_s: f64,
    /// The largest gap a stream may have and still count (0.5 s: > 2 Hz).
    pub stream_gap_s: f64,
    /// Takeoff altitude above the start point, m (PX4 `MIS_TAKEOFF_ALT`;
    /// `serve` sets it to the world's start altitude less the drone's radius,
    /// the height the drone rests at there, so it hovers at eval's altitude).
    pub takeoff_altitude_m: f32,
    /// Climb speed of takeoff, m/s (PX4 `MPC_TKO_SPEED` 1.5), where the
    /// world does not climb itself: `skyfollow serve` takes off with its
    /// simulator's own climb, at `sim.takeoff_speed` ([`Autopilot::climb`]).
    pub takeoff_speed: f32,
    /// Descent speed of landing, m/s (PX4 `MPC_LAND_SPEED` 0.7).
    pub land_speed: f32,
    /// Disarm this long after touching down, s (PX4 `COM_DISARM_LAND` 2).
    pub disarm_after_land_s: f64,
    /// Rate of `LOCAL_POSITION_NED` and `ATTITUDE`, Hz.
    pub telemetry_hz: f64,
    /// Fail the preflight checks: arming is denied (fault injection).
    pub deny_arming: bool,
    /// Log events on stderr.
    pub log: bool,
}

impl VehicleParams {
    /// PX4's or ArduPilot's defaults.
    pub fn new(flavour: Flavour) -> Self {
        Self {
            flavour,
            system_id: 1,
            setpoint_timeout_s: match flavour {
                Flavour::Px4 => 1.0,
                Flavour::ArduPilot => 3.0,
            },
            stream_min_s: 1.0,
            stream_gap_s: 0.5,
            takeoff_altitude_m: 2.5,
            takeoff_speed: 1.5,
            land_speed: 0.7,
            disarm_after_land_s: 2.0,
            telemetry_hz: 50.0,
            deny_arming: false,
            log: true,
        }
    }
}

/// The vehicle's flight mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    /// Hold position (PX4 AUTO.LOITER, ArduPilot LOITER).
    Hold {
        /// The local NED z held, m.
        z: f32,
    },
    /// Climbing.
    Takeoff {
        /// The local NED z to reach, m.
        z: f32,
    },
    /// Descending.
    Land {
        /// Boot time of the touchdown, once it happened.
        touched: Option<f64>,
    },
    /// Following setpoints (PX4 OFFBOARD).
    Offboard,
    /// Following setpoints (ArduPilot GUIDED).
    Guided,
}

impl Mode {
    /// The mode's name, as a ground station shows it.
    pub fn name(&self) -> &'static str {
        match self {
            Mode::Hold { .. } => "HOLD",
            Mode::Takeoff { .. } => "TAKEOFF",
            Mode::Land { .. } => "LAND",
            Mode::Offboard => "OFFBOARD",
            Mode::Guided => "GUIDED",
        }
    }
}

/// What the vehicle reports about itself, for `serve`'s log and for tests.
#[derive(Clone, Debug, Default)]
pub struct VehicleStatus {
    /// Armed.
    pub armed: bool,
    /// Current mode's name.
    pub mode: String,
    /// Setpoints received since the start.
    pub setpoints: u64,
    /// Boot time (s) of the last setpoint.
    pub last_setpoint_s: f64,
    /// Boot time, s.
    pub time_s: f64,
    /// Height above the start point, m.
    pub altitude_m: f32,
    /// Horizontal speed, m/s.
    pub speed_m_s: f32,
    /// The log of events (arming, modes, denials, failsafes), with times.
    pub events: Vec<String>,
}

/// A velocity setpoint as the drone can fly it.
#[derive(Clone, Copy, Debug)]
struct Setpoint {
    /// `None`: the setpoint asked for positions or accelerations: hold.
    command: Option<VelocityCommand>,
    time: f64,
}

/// The emulated vehicle.
pub struct Vehicle {
    params: VehicleParams,
    sender: Sender,
    status: Arc<Mutex<VehicleStatus>>,
    /// Seconds since boot (never reset: MAVLink's `time_boot_ms`).
    clock: f64,
    armed: bool,
    mode: Mode,
    setpoint: Option<Setpoint>,
    /// When the current unbroken setpoint stream began.
    stream_start: Option<f64>,
    next_telemetry: f64,
    next_heartbeat: f64,
    next_state: f64,
    lateral_warned: bool,
    frame_warned: bool,
}

impl Vehicle {
    /// A vehicle on `conn` (answering the sender for `udpin`, sending to the
    /// peer for `udpout`).
    pub fn new(conn: Conn, params: VehicleParams) -> Self {
        let sender = Sender::new(conn, params.system_id, 1);
        Self {
            params,
            sender,
            status: Arc::default(),
            clock: 0.0,
            armed: false,
            mode: Mode::Hold { z: 0.0 },
            setpoint: None,
            stream_start: None,
            next_telemetry: 0.0,
            next_heartbeat: 0.0,
            next_state: 0.0,
            lateral_warned: false,
            frame_warned: false,
        }
    }

    /// A handle on the vehicle's status, updated every tick.
    pub fn status(&self) -> Arc<Mutex<VehicleStatus>> {
        self.status.clone()
    }

    fn event(&mut self, text: String) {
        let line = format!("t={:.2}s {text}", self.clock);
        if self.params.log {
            eprintln!("mavlink vehicle: {line}");
        }
        self.status
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .events
            .push(line);
    }

    fn custom_mode(&self) -> u32 {
        match self.params.flavour {
            Flavour::Px4 => match self.mode {
                Mode::Hold { .. } => px4::custom_mode(px4::MAIN_AUTO, px4::SUB_LOITER),
                Mode::Takeoff { .. } => px4::custom_mode(px4::MAIN_AUTO, px4::SUB_TAKEOFF),
                Mode::Land { .. } => px4::custom_mode(px4::MAIN_AUTO, px4::SUB_LAND),
                Mode::Offboard | Mode::Guided => px4::custom_mode(px4::MAIN_OFFBOARD, 0),
            },
            Flavour::ArduPilot => match self.mode {
                Mode::Hold { .. } => ardupilot::LOITER,
                Mode::Land { .. } => ardupilot::LAND,
                Mode::Takeoff { .. } | Mode::Offboard | Mode::Guided => ardupilot::GUIDED,
            },
        }
    }

    fn send(&self, m: MavMessage) {
        // A peer that is not listening (ICMP refused) is not an error of the
        // vehicle's: the next periodic send tries again.
        let _ = self.sender.send(&m);
    }

    /// Handles everything that has arrived (bounded, so a flood cannot
    /// stall the world).
    fn receive(&mut self, v: &VehicleView<'_>) {
        for _ in 0..1000 {
            match self.sender.conn().try_recv() {
                Ok((header, m)) => self.handle(v, header.system_id, header.component_id, m),
                Err(mavlink::error::MessageReadError::Parse(_)) => continue,
                Err(mavlink::error::MessageReadError::Io(_)) => break,
            }
        }
    }

    fn for_me(&self, target_system: u8) -> bool {
        target_system == 0 || target_system == self.params.system_id
    }

    fn handle(&mut self, v: &VehicleView<'_>, sys: u32, comp: u8, m: MavMessage) {
        match m {
            MavMessage::COMMAND_LONG(c) if self.for_me(c.target_system) => {
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ];
                self.answer(v, (sys, comp), c.command, p);
            }
            MavMessage::COMMAND_INT(c) if self.for_me(c.target_system) => {
                // The same commands in COMMAND_INT's shape (x, y as integers).
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ];
                self.answer(v, (sys, comp), c.command, p);
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) if self.for_me(s.target_system) => {
                self.setpoint_in(v, &s)
            }
            _ => {}
        }
    }

    /// Runs a command and acknowledges it to its sender.
    fn answer(&mut self, v: &VehicleView<'_>, from: (u32, u8), command: MavCmd, p: [f32; 7]) {
        let result = self.command(v, command, p);
        self.send(MavMessage::COMMAND_ACK(msg::COMMAND_ACK_DATA {
            command,
            result,
            target_system: from.0 as u8,
            target_component: from.1,
            ..Default::default()
        }));
    }

    // BODY_NED is what PX4 documents for offboard (MAVLink deprecates it).
    #[allow(deprecated)]
    fn setpoint_in(&mut self, v: &VehicleView<'_>, s: &msg::SET_POSITION_TARGET_LOCAL_NED_DATA) {
        let yaw = v.sim.drone_state().pose.yaw;
        let (forward, lateral) = match s.coordinate_frame {
            MavFrame::MAV_FRAME_BODY_NED => (s.vx, s.vy),
            MavFrame::MAV_FRAME_LOCAL_NED => {
                let (sy, cy) = yaw.sin_cos();
                (s.vx * cy + s.vy * sy, -s.vx * sy + s.vy * cy)
            }
            other => {
                if !self.frame_warned {
                    self.frame_warned = true;
                    self.event(format!(
                        "setpoint ignored: frame {other:?} (the emulation takes MAV_FRAME_LOCAL_NED and MAV_FRAME_BODY_NED)"
                    ));
                }
                return;
            }
        };
        use PositionTargetTypemask as T;
        let mask = s.type_mask;
        let velocity = T::POSITION_TARGET_TYPEMASK_VX_IGNORE
            | T::POSITION_TARGET_TYPEMASK_VY_IGNORE
            | T::POSITION_TARGET_TYPEMASK_VZ_IGNORE;
        let others = T::POSITION_TARGET_TYPEMASK_X_IGNORE
            | T::POSITION_TARGET_TYPEMASK_Y_IGNORE
            | T::POSITION_TARGET_TYPEMASK_Z_IGNORE
            | T::POSITION_TARGET_TYPEMASK_AX_IGNORE
            | T::POSITION_TARGET_TYPEMASK_AY_IGNORE
            | T::POSITION_TARGET_TYPEMASK_AZ_IGNORE;
        let finite = [s.vx, s.vy, s.vz, s.yaw_rate].iter().all(|x| x.is_finite());
        let command = (mask.contains(others) && !mask.intersects(velocity) && finite).then(|| {
            VelocityCommand {
                forward,
                vertical: s.vz,
                yaw_rate: if mask.contains(T::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE) {
                    0.0
                } else {
                    s.yaw_rate
                },
            }
        });
        if command.is_some() && lateral.abs() > 1e-3 && !self.lateral_warned {
            self.lateral_warned = true;
            self.event(format!(
                "lateral velocity {lateral:.2} m/s dropped: the embedded drone has no lateral axis"
            ));
        }
        let now = self.clock;
        let gap = self.setpoint.map_or(f64::INFINITY, |p| now - p.time);
        if gap > self.params.stream_gap_s {
            self.stream_start = Some(now);
        }
        self.setpoint = Some(Setpoint { command, time: now });
        let mut st = self.status.lock().unwrap_or_else(|p| p.into_inner());
        st.setpoints += 1;
        st.last_setpoint_s = now;
    }

    /// Whether setpoints have streamed long enough for OFFBOARD.
    fn streaming(&self) -> bool {
        let fresh = self
            .setpoint
            .is_some_and(|s| self.clock - s.time <= self.params.stream_gap_s);
        fresh
            && self
                .stream_start
                .is_some_and(|t| self.clock - t >= self.params.stream_min_s)
    }

    fn local_z(v: &VehicleView<'_>) -> f32 {
        v.sim.drone_state().pose.position.z - v.origin.z
    }

    fn on_ground(&self, v: &VehicleView<'_>) -> bool {
        v.sim.landed() || matches!(self.mode, Mode::Land { touched: Some(_) })
    }

    fn set_mode(&mut self, mode: Mode) {
        if std::mem::discriminant(&mode) != std::mem::discriminant(&self.mode) {
            self.event(format!("mode {} -> {}", self.mode.name(), mode.name()));
        }
        self.mode = mode;
    }

    // REQUEST_AUTOPILOT_CAPABILITIES is deprecated; older clients still send it.
    #[allow(deprecated)]
    fn command(&mut self, v: &VehicleView<'_>, cmd: MavCmd, p: [f32; 7]) -> MavResult {
        use MavResult::*;
        let z = Self::local_z(v);
        match cmd {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                if p[0] == 1.0 {
                    if self.armed {
                        return MAV_RESULT_ACCEPTED;
                    }
                    if self.params.deny_arming {
                        self.event("arming denied: preflight checks failed".into());
                        return MAV_RESULT_DENIED;
                    }
                    if v.sim.collision().has_collided {
                        self.event("arming denied: the vehicle has crashed".into());
                        return MAV_RESULT_DENIED;
                    }
                    self.armed = true;
                    if !matches!(self.mode, Mode::Offboard | Mode::Guided) {
                        self.mode = Mode::Hold { z };
                    }
                    self.event("armed".into());
                    MAV_RESULT_ACCEPTED
                } else if p[0] == 0.0 {
                    if !self.on_ground(v) && p[1] != 21196.0 {
                        self.event("disarm denied: in the air (force with param2 21196)".into());
                        return MAV_RESULT_DENIED;
                    }
                    self.disarm("disarmed by command");
                    MAV_RESULT_ACCEPTED
                } else {
                    MAV_RESULT_DENIED
                }
            }
            MavCmd::MAV_CMD_DO_SET_MODE => self.set_mode_command(v, p),
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                if !self.armed || !self.on_ground(v) && self.params.flavour == Flavour::Px4 {
                    self.event("takeoff denied: not armed on the ground".into());
                    return MAV_RESULT_DENIED;
                }
                let alt = match self.params.flavour {
                    // PX4 reads param7 as AMSL; the emulation has no global
                    // position, so it climbs to MIS_TAKEOFF_ALT.
                    Flavour::Px4 => self.params.takeoff_altitude_m,
                    Flavour::ArduPilot => {
                        if self.mode != Mode::Guided {
                            self.event("takeoff denied: not in GUIDED".into());
                            return MAV_RESULT_DENIED;
                        }
                        if p[6].is_finite() && p[6] > 0.0 {
                            p[6]
                        } else {
                            self.params.takeoff_altitude_m
                        }
                    }
                };
                self.set_mode(Mode::Takeoff { z: -alt });
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_NAV_LAND => {
                self.set_mode(Mode::Land { touched: None });
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => MAV_RESULT_ACCEPTED,
            MavCmd::MAV_CMD_REQUEST_MESSAGE if p[0] == 148.0 => {
                self.send_version();
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                self.send_version();
                MAV_RESULT_ACCEPTED
            }
            _ => MAV_RESULT_UNSUPPORTED,
        }
    }

    fn set_mode_command(&mut self, v: &VehicleView<'_>, p: [f32; 7]) -> MavResult {
        use MavResult::*;
        let z = Self::local_z(v);
        if (p[0] as u32) & 1 == 0 {
            self.event(format!(
                "mode denied: base mode {} has no custom mode flag",
                p[0]
            ));
            return MAV_RESULT_DENIED;
        }
        let wanted = match self.params.flavour {
            Flavour::Px4 => match (p[1] as u8, p[2] as u8) {
                (px4::MAIN_OFFBOARD, _) => Some(Mode::Offboard),
                (px4::MAIN_POSCTL, _) | (px4::MAIN_AUTO, px4::SUB_LOITER) => Some(Mode::Hold { z }),
                (px4::MAIN_AUTO, px4::SUB_LAND) => Some(Mode::Land { touched: None }),
                (px4::MAIN_AUTO, px4::SUB_TAKEOFF) if self.armed && self.on_ground(v) => {
                    Some(Mode::Takeoff {
                        z: -self.params.takeoff_altitude_m,
                    })
                }
                _ => None,
            },
            Flavour::ArduPilot => match p[1] as u32 {
                ardupilot::GUIDED => Some(Mode::Guided),
                ardupilot::LOITER => Some(Mode::Hold { z }),
                ardupilot::LAND => Some(Mode::Land { touched: None }),
                _ => None,
            },
        };
        let Some(wanted) = wanted else {
            self.event(format!(
                "mode denied: custom mode {} / {} is not emulated",
                p[1], p[2]
            ));
            return MAV_RESULT_DENIED;
        };
        if wanted == Mode::Offboard && !self.streaming() {
            self.event(format!(
                "OFFBOARD denied: setpoints must stream for {} s at more than {} Hz first",
                self.params.stream_min_s,
                1.0 / self.params.stream_gap_s
            ));
            return MAV_RESULT_DENIED;
        }
        if self.mode == wanted && matches!(wanted, Mode::Offboard | Mode::Guided) {
            return MAV_RESULT_ACCEPTED;
        }
        self.set_mode(wanted);
        MAV_RESULT_ACCEPTED
    }

    fn disarm(&mut self, why: &str) {
        if self.armed {
            self.armed = false;
            self.event(why.to_string());
        }
    }

    /// The failsafes and the ends of automatic modes.
    fn supervise(&mut self, v: &VehicleView<'_>) {
        let z = Self::local_z(v);
        let silence = self.setpoint.map_or(f64::INFINITY, |s| self.clock - s.time);
        match self.mode {
            Mode::Offboard if silence > self.params.setpoint_timeout_s => {
                self.event(format!(
                    "offboard lost: no setpoint for {:.2} s (COM_OF_LOSS_T {} s): failsafe Hold (the emulation's COM_OBL_RC_ACT)",
                    silence.min(1e6),
                    self.params.setpoint_timeout_s
                ));
                self.set_mode(Mode::Hold { z });
            }
            // The climb (the embedded simulator's, see `climb`) ends at
            // the target, in world z as the climb compares; from above it,
            // Hold brings the drone down.
            Mode::Takeoff { z: target }
                if v.sim.drone_state().pose.position.z <= v.origin.z + target =>
            {
                match self.params.flavour {
                    Flavour::Px4 => self.set_mode(Mode::Hold { z: target }),
                    Flavour::ArduPilot => {
                        self.setpoint = None;
                        self.set_mode(Mode::Guided)
                    }
                }
            }
            Mode::Land { touched: None } => {
                let p = v.sim.drone_state().pose.position;
                let ground = -v.sim.world().ground_height(p.x, p.y);
                if ground - p.z < v.sim.config().drone_radius + 0.05 || v.sim.landed() {
                    self.event("touched down".into());
                    self.mode = Mode::Land {
                        touched: Some(self.clock),
                    };
                }
            }
            Mode::Land { touched: Some(t) }
                if self.armed && self.clock - t >= self.params.disarm_after_land_s =>
            {
                self.disarm("disarmed after landing (COM_DISARM_LAND)")
            }
            _ => {}
        }
    }

    /// The command the drone holds through the next physics step.
    fn fly(&mut self, v: &VehicleView<'_>) -> VelocityCommand {
        let z = Self::local_z(v);
        let hold = |target: f32| VelocityCommand {
            forward: 0.0,
            vertical: (2.0 * (target - z)).clamp(-1.0, 1.0),
            yaw_rate: 0.0,
        };
        let fresh = |s: &Setpoint| self.clock - s.time <= self.params.setpoint_timeout_s;
        match self.mode {
            _ if v.sim.landed() && !matches!(self.mode, Mode::Takeoff { .. }) => {
                // On the floor only a climb lifts off.
                match (self.mode, self.setpoint) {
                    (Mode::Offboard | Mode::Guided, Some(s)) if fresh(&s) => {
                        s.command.unwrap_or_default()
                    }
                    _ => VelocityCommand::default(),
                }
            }
            Mode::Hold { z: target } => hold(target),
            Mode::Takeoff { z: target } => VelocityCommand {
                forward: 0.0,
                vertical: (2.0 * (target - z))
                    .clamp(-self.params.takeoff_speed, self.params.takeoff_speed),
                yaw_rate: 0.0,
            },
            Mode::Land { touched: None } => VelocityCommand {
                forward: 0.0,
                vertical: self.params.land_speed,
                yaw_rate: 0.0,
            },
            Mode::Land { touched: Some(_) } => VelocityCommand::default(),
            Mode::Offboard | Mode::Guided => match self.setpoint {
                Some(s) if fresh(&s) => s.command.unwrap_or_else(|| hold(z)),
                _ => hold(z),
            },
        }
    }

    fn send_version(&self) {
        self.send(MavMessage::AUTOPILOT_VERSION(msg::AUTOPILOT_VERSION_DATA {
            capabilities: msg::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | msg::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | msg::MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
            ..Default::default()
        }));
    }

    fn telemetry(&mut self, v: &VehicleView<'_>) {
        let state = v.sim.drone_state();
        let p = state.pose.position - v.origin;
        let time_boot_ms = (self.clock * 1000.0) as u32;
        if self.clock >= self.next_telemetry {
            self.next_telemetry = self.clock + 1.0 / self.params.telemetry_hz;
            self.send(MavMessage::LOCAL_POSITION_NED(
                msg::LOCAL_POSITION_NED_DATA {
                    time_boot_ms,
                    x: p.x,
                    y: p.y,
                    z: p.z,
                    vx: state.velocity.x,
                    vy: state.velocity.y,
                    vz: state.velocity.z,
                },
            ));
            self.send(MavMessage::ATTITUDE(msg::ATTITUDE_DATA {
                time_boot_ms,
                roll: state.pose.roll,
                pitch: state.pose.pitch,
                yaw: state.pose.yaw,
                rollspeed: 0.0,
                pitchspeed: 0.0,
                yawspeed: state.yaw_rate,
            }));
        }
        if self.clock >= self.next_state {
            self.next_state = self.clock + 0.2;
            let landed_state = match self.mode {
                _ if self.on_ground(v) && !matches!(self.mode, Mode::Takeoff { .. }) => {
                    MavLandedState::MAV_LANDED_STATE_ON_GROUND
                }
                Mode::Takeoff { .. } => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
                Mode::Land { .. } => MavLandedState::MAV_LANDED_STATE_LANDING,
                _ => MavLandedState::MAV_LANDED_STATE_IN_AIR,
            };
            self.send(MavMessage::EXTENDED_SYS_STATE(
                msg::EXTENDED_SYS_STATE_DATA {
                    vtol_state: msg::MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                    landed_state,
                },
            ));
        }
        if self.clock >= self.next_heartbeat {
            self.next_heartbeat = self.clock + 1.0;
            let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
            if self.armed {
                base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
            }
            self.send(MavMessage::HEARTBEAT(msg::HEARTBEAT_DATA {
                custom_mode: self.custom_mode(),
                mavtype: msg::MavType::MAV_TYPE_QUADROTOR,
                autopilot: match self.params.flavour {
                    Flavour::Px4 => msg::MavAutopilot::MAV_AUTOPILOT_PX4,
                    Flavour::ArduPilot => msg::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                },
                base_mode,
                system_status: if self.armed {
                    msg::MavState::MAV_STATE_ACTIVE
                } else {
                    msg::MavState::MAV_STATE_STANDBY
                },
                mavlink_version: 3,
            }));
            self.send(MavMessage::SYS_STATUS(msg::SYS_STATUS_DATA {
                battery_remaining: -1,
                ..Default::default()
            }));
        }
        let mut st = self.status.lock().unwrap_or_else(|p| p.into_inner());
        st.armed = self.armed;
        st.mode = self.mode.name().to_string();
        st.time_s = self.clock;
        st.altitude_m = -p.z;
        st.speed_m_s = state.velocity.truncate().length();
    }
}

impl Autopilot for Vehicle {
    fn climb(&self, v: &VehicleView<'_>) -> Option<f32> {
        match self.mode {
            Mode::Takeoff { z } if self.armed => Some(v.origin.z + z),
            _ => None,
        }
    }

    fn tick(&mut self, v: &VehicleView<'_>, dt: f64) -> Option<VelocityCommand> {
        self.receive(v);
        self.supervise(v);
        self.telemetry(v);
        let command = self.armed.then(|| self.fly(v));
        self.clock += dt;
        command
    }

    fn reset(&mut self, v: &VehicleView<'_>) {
        // A new episode: the vehicle stands at its start point, disarmed;
        // the boot clock goes on (time_boot_ms never goes back).
        if self.armed || self.clock > 0.0 {
            self.event("world reset: on the ground, disarmed".into());
        }
        self.armed = false;
        self.mode = Mode::Hold {
            z: Self::local_z(v),
        };
        self.setpoint = None;
        self.stream_start = None;
        // Announce the new state at the first tick (heartbeat included), so
        // that a client never acts on the state before the reset.
        self.next_heartbeat = self.clock;
        self.next_state = self.clock;
        self.next_telemetry = self.clock;
    }
}
