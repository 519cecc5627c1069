//! [`MavlinkFlight`]: a vehicle flown over MAVLink with its camera from a
//! camera backend, as a [`Simulator`], so the follow task's [`FollowEnv`]
//! runs on it unchanged: the policy sees the camera's frames and nothing
//! else; its commands leave as `SET_POSITION_TARGET_LOCAL_NED` setpoints.
//!
//! `reset` starts the episode on the camera backend (only `skyfollow
//! serve` resets its world; a real camera is left alone) and waits for the
//! autopilot; `takeoff` arms (with the preconditions), takes off and
//! enters OFFBOARD (PX4) or GUIDED (ArduPilot); `apply` streams the clamped
//! command for the control period; `capture` reads the camera. Every
//! failure is a [`Fault`] with its safe reaction already taken.
//!
//! [`FollowEnv`]: skyfollow_task::FollowEnv

use crate::config::{FailsafeAction, FlyConfig};
use crate::link::{FlightClock, Link};
use crate::vehicle::Flavour;
use crate::wire::{ardupilot, msg, px4, velocity_yaw_rate_mask};
use mavlink::dialects::common::MavMessage;
use msg::{MavCmd, MavFrame, MavResult};
use skyfollow_sim::{
    CameraSpec, Frame, ImageType, SimError, SimResult, Simulator, VelocityCommand,
};

/// Where the images come from.
pub trait Camera {
    /// Starts episode `seed` where the camera's world can (`skyfollow
    /// serve`); elsewhere nothing.
    fn start_episode(&mut self, seed: u64) -> SimResult<()>;
    /// The requested images (and the backend's state, for logs only).
    fn capture(&mut self, requests: &[ImageType]) -> SimResult<Frame>;
    /// The camera's spec.
    fn spec(&self) -> CameraSpec;
    /// Lock-step only: advance the shared world by `dt` simulated seconds.
    fn advance(&mut self, dt: f64) -> SimResult<()>;
}

impl Camera for skyfollow_airsim::AirSimSim {
    fn start_episode(&mut self, seed: u64) -> SimResult<()> {
        if self.is_skyfollow_server() {
            Simulator::reset(self, seed)
        } else {
            Ok(())
        }
    }
    fn capture(&mut self, requests: &[ImageType]) -> SimResult<Frame> {
        Simulator::capture(self, requests)
    }
    fn spec(&self) -> CameraSpec {
        Simulator::camera(self)
    }
    fn advance(&mut self, dt: f64) -> SimResult<()> {
        self.client()
            .sim_continue_for_time(dt)
            .map_err(|e| SimError::Backend(format!("camera backend: simContinueForTime: {e}")))
    }
}

/// Why a flight ended early, each with the safe reaction `fly` took.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Fault {
    /// No heartbeat from the autopilot in time: nothing armed, nothing sent.
    #[error("no heartbeat from the autopilot within {0} s: check the --mavlink address and that the autopilot sends to it")]
    NoHeartbeat(f64),
    /// No (fresh) position estimate: arming refused.
    #[error("no position estimate (LOCAL_POSITION_NED) from the autopilot: arming refused")]
    NoPosition,
    /// Not armed by the pilot and no `--arm`.
    #[error("the vehicle is disarmed and --arm was not given: arming refused (arm it from the ground station within fly.arm_wait_s, or pass --arm)")]
    NotArmed,
    /// The autopilot refused a command.
    #[error("the autopilot answered {command} with {result}")]
    Refused {
        /// The command.
        command: String,
        /// Its result.
        result: String,
    },
    /// A command was never acknowledged.
    #[error("no COMMAND_ACK for {0} after every attempt")]
    NoAck(String),
    /// The takeoff did not finish in time.
    #[error("the takeoff did not finish within {0} s")]
    Takeoff(f64),
    /// The heartbeat stopped in flight: streaming stopped, the autopilot's
    /// own offboard-loss failsafe takes over.
    #[error("autopilot heartbeat lost ({0:.1} s of silence): stopped streaming; the autopilot's offboard-loss failsafe takes over")]
    HeartbeatLost(f64),
    /// No fresh observation: streaming stopped, Hold commanded.
    #[error("stale policy: no fresh observation ({0}): stopped streaming, commanded Hold")]
    Stale(String),
    /// The vehicle left the fence around the arming point.
    #[error("fence breached: {distance:.1} m from the arming point (fly.fence_radius_m {radius} m): commanded {action:?}")]
    Fence {
        /// Distance from the arming point, m.
        distance: f32,
        /// The fence radius, m.
        radius: f32,
        /// The reaction.
        action: FailsafeAction,
    },
    /// The person stayed lost: the lost-target action was commanded.
    #[error("person lost for {seconds:.1} s (fly.lost_timeout_s): commanded {action:?}")]
    Lost {
        /// How long the person was lost, s.
        seconds: f64,
        /// The reaction.
        action: FailsafeAction,
    },
    /// The camera backend failed outside a capture (lock-step stepping).
    #[error("camera backend: {0}")]
    Camera(String),
    /// A MAVLink send failed (the link's socket, not a lost packet).
    #[error("MAVLink link: {0}")]
    Link(String),
}

/// A vehicle over MAVLink with a camera: see the module docs.
pub struct MavlinkFlight<C> {
    camera: C,
    link: Link,
    cfg: FlyConfig,
    flavour: Flavour,
    arm: bool,
    clock: FlightClock,
    /// The local position where the flight armed (fence, altitude limits).
    home: Option<[f32; 3]>,
    /// Setpoints are streaming (from takeoff to the end or a fault).
    streaming: bool,
    /// Send zero velocity instead of the policy's command (person lost).
    holding: bool,
    next_heartbeat: f64,
    fault: Option<Fault>,
    /// Time of the last fresh observation.
    observed_at: f64,
    /// Real time: when the current setpoint period ends (the periods are
    /// scheduled against the clock, so that capturing and choosing an
    /// action come out of the control period instead of lengthening it).
    due: Option<f64>,
    /// The control steps of this flight, as flown.
    timing: ControlTiming,
    log: Vec<String>,
    quiet: bool,
}

impl<C: Camera> MavlinkFlight<C> {
    /// A flight over `link` with `camera`; `arm`: skyfollow may arm the
    /// vehicle (`--arm`). `cfg` must be validated.
    pub fn new(camera: C, link: Link, cfg: FlyConfig, clock: FlightClock, arm: bool) -> Self {
        let flavour = Flavour::parse(&cfg.autopilot).unwrap_or(Flavour::Px4);
        Self {
            camera,
            link,
            cfg,
            flavour,
            arm,
            clock,
            home: None,
            streaming: false,
            holding: false,
            next_heartbeat: 0.0,
            fault: None,
            observed_at: 0.0,
            due: None,
            timing: ControlTiming::default(),
            log: Vec::new(),
            quiet: false,
        }
    }

    /// Do not print the log on stderr (tests read [`Self::log`]).
    pub fn quiet(mut self) -> Self {
        self.quiet = true;
        self
    }

    /// What happened, with flight-clock times.
    pub fn log(&self) -> &[String] {
        &self.log
    }

    /// The fault that ended the flight, if one did.
    pub fn fault(&self) -> Option<&Fault> {
        self.fault.as_ref()
    }

    /// How the control steps of this flight were flown.
    pub fn timing(&self) -> &ControlTiming {
        &self.timing
    }

    /// Logs [`Self::timing`] (the end of a flight).
    pub fn note_timing(&mut self) {
        let t = self.timing.clone();
        if t.steps > 1 {
            self.note(format!(
                "{} control steps, period mean {:.1} ms, max {:.1} ms (control period {:.0} ms), {} over 1.5 periods",
                t.steps,
                1e3 * t.sum_s / (t.steps - 1) as f64,
                1e3 * t.max_s,
                1e3 * t.period_s,
                t.late
            ));
        }
    }

    /// The flight clock's time, s.
    pub fn now(&self) -> f64 {
        self.clock.now()
    }

    /// The `[fly]` settings.
    pub fn config(&self) -> &FlyConfig {
        &self.cfg
    }

    /// The link (telemetry).
    pub fn link(&self) -> &Link {
        &self.link
    }

    /// The camera backend.
    pub fn camera_mut(&mut self) -> &mut C {
        &mut self.camera
    }

    fn note(&mut self, text: String) {
        let line = format!("t={:.2}s {text}", self.clock.now());
        if !self.quiet {
            eprintln!("fly: {line}");
        }
        self.log.push(line);
    }

    /// Ends the flight with `fault` (its reaction already taken); the error
    /// the Simulator calls return.
    fn fail(&mut self, fault: Fault) -> SimError {
        self.streaming = false;
        self.note(format!("FAILSAFE: {fault}"));
        let e = SimError::Backend(fault.to_string());
        self.fault = Some(fault);
        e
    }

    /// Holds position (zero velocity) instead of following, or resumes.
    pub fn set_holding(&mut self, hold: bool) {
        if hold != self.holding {
            self.note(if hold {
                "person lost: holding position".into()
            } else {
                "person seen again: following".into()
            });
            self.holding = hold;
        }
    }

    /// Lets time pass: `dt` seconds in setpoint periods, streaming and
    /// sending heartbeats as due, watching the autopilot's heartbeat.
    fn wait(&mut self, dt: f64, command: VelocityCommand) -> SimResult<()> {
        let period = 1.0 / self.cfg.setpoint_hz;
        let mut left = dt;
        while left > 1e-9 {
            if let Some(f) = &self.fault {
                return Err(SimError::Backend(f.to_string()));
            }
            let now = self.clock.now();
            if now >= self.next_heartbeat {
                self.next_heartbeat = now + 1.0;
                let _ = self.link.send_heartbeat();
            }
            if self.streaming {
                let _ = self.link.send(&self.setpoint(command));
            }
            let step = left.min(period);
            if self.clock.is_lockstep() {
                if let Err(e) = self.camera.advance(step) {
                    return Err(self.fail(Fault::Camera(e.to_string())));
                }
                self.clock.advance(step);
                self.link.sync();
            } else {
                // Until the period's end on the clock, counted from the
                // last period's end: the time the camera and the policy
                // took comes out of this period. Over a whole period late,
                // it starts from now (no catching up).
                let base = match self.due {
                    Some(d) if now - d < period => d,
                    _ => now,
                };
                let due = base + step;
                let sleep = due - self.clock.now();
                if sleep > 0.0 {
                    std::thread::sleep(std::time::Duration::from_secs_f64(sleep));
                }
                self.due = Some(due);
            }
            left -= step;
            if let Some(silence) = self.heartbeat_silence() {
                if self.streaming || self.home.is_some() {
                    return Err(self.fail(Fault::HeartbeatLost(silence)));
                }
            }
        }
        Ok(())
    }

    /// [`Self::wait`] with zero velocity (streamed only while streaming),
    /// its failure as the fault that caused it.
    fn waited(&mut self, dt: f64) -> Result<(), Fault> {
        self.wait(dt, VelocityCommand::default()).map_err(|e| {
            self.fault
                .clone()
                .unwrap_or_else(|| Fault::Camera(e.to_string()))
        })
    }

    /// Seconds since the autopilot's last heartbeat, when over the timeout.
    fn heartbeat_silence(&self) -> Option<f64> {
        let last = self.link.telemetry().heartbeat_at?;
        let silence = self.clock.now() - last;
        (silence > self.cfg.heartbeat_timeout_s).then_some(silence)
    }

    /// The setpoint message for a body-frame command. MAVLink deprecates
    /// `MAV_FRAME_BODY_NED` for `BODY_FRD`, but PX4's offboard mode takes
    /// BODY_NED (8), rotated by heading only.
    #[allow(deprecated)]
    fn setpoint(&self, c: VelocityCommand) -> MavMessage {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(msg::SET_POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms: (self.clock.now() * 1000.0) as u32,
            target_system: self.cfg.target_system,
            target_component: self.cfg.target_component,
            // Heading-rotated, vz world-down: the follow task's body frame.
            coordinate_frame: MavFrame::MAV_FRAME_BODY_NED,
            type_mask: velocity_yaw_rate_mask(),
            vx: c.forward,
            vy: 0.0,
            vz: c.vertical,
            yaw_rate: c.yaw_rate,
            ..Default::default()
        })
    }

    /// The command as sent: zero while holding, clamped to the speed and
    /// yaw-rate limits, no climb above the ceiling or descent below the
    /// floor of the altitude band.
    pub fn shape(&self, c: VelocityCommand) -> VelocityCommand {
        if self.holding {
            return VelocityCommand::default();
        }
        let altitude = self.altitude();
        shape_command(&self.cfg, c, altitude)
    }

    /// Height above the arming point, m.
    fn altitude(&self) -> f32 {
        let t = self.link.telemetry();
        let home_z = self.home.map_or(0.0, |h| h[2]);
        home_z - t.position[2]
    }

    /// Sends `command` until acknowledged; the result or a fault.
    fn command(&mut self, command: MavCmd, p: [f32; 7]) -> Result<MavResult, Fault> {
        self.link.clear_acks(command);
        for attempt in 0..self.cfg.command_attempts {
            self.link
                .send_command(command, p, attempt.min(255) as u8)
                .map_err(Fault::Link)?;
            let deadline = self.clock.now() + self.cfg.command_timeout_s;
            while self.clock.now() < deadline {
                if let Some(r) = self.link.take_ack(command) {
                    return Ok(r);
                }
                self.waited(0.05)?;
            }
            self.note(format!(
                "no COMMAND_ACK for {command:?} (attempt {})",
                attempt + 1
            ));
        }
        Err(Fault::NoAck(format!("{command:?}")))
    }

    /// Sends `command` and insists on MAV_RESULT_ACCEPTED.
    fn command_ok(&mut self, command: MavCmd, p: [f32; 7]) -> Result<(), Fault> {
        match self.command(command, p)? {
            MavResult::MAV_RESULT_ACCEPTED => {
                self.note(format!("{command:?} accepted"));
                Ok(())
            }
            r => Err(Fault::Refused {
                command: format!("{command:?}"),
                result: format!("{r:?}"),
            }),
        }
    }

    /// DO_SET_MODE's parameters for a mode of this autopilot.
    fn mode_params(&self, mode: Wanted) -> [f32; 7] {
        let custom = msg::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32;
        let (main, sub) = match (self.flavour, mode) {
            (Flavour::Px4, Wanted::Follow) => (px4::MAIN_OFFBOARD as f32, 0.0),
            (Flavour::Px4, Wanted::Hold) => (px4::MAIN_AUTO as f32, px4::SUB_LOITER as f32),
            (Flavour::Px4, Wanted::Land) => (px4::MAIN_AUTO as f32, px4::SUB_LAND as f32),
            (Flavour::ArduPilot, Wanted::Follow) => (ardupilot::GUIDED as f32, 0.0),
            (Flavour::ArduPilot, Wanted::Hold) => (ardupilot::LOITER as f32, 0.0),
            (Flavour::ArduPilot, Wanted::Land) => (ardupilot::LAND as f32, 0.0),
        };
        [custom, main, sub, 0.0, 0.0, 0.0, 0.0]
    }

    /// Commands Hold or Land (a failsafe or the end of the flight); a
    /// refusal is logged, there is nothing safer left to send.
    pub fn command_action(&mut self, action: FailsafeAction) {
        self.streaming = false;
        let mode = match action {
            FailsafeAction::Hold => Wanted::Hold,
            FailsafeAction::Land => Wanted::Land,
        };
        let p = self.mode_params(mode);
        // A fault stops `wait`; the mode command must still go out.
        let fault = self.fault.take();
        match self.command_ok(MavCmd::MAV_CMD_DO_SET_MODE, p) {
            Ok(()) => self.note(format!("commanded {action:?}")),
            Err(e) => self.note(format!("{action:?} not confirmed: {e}")),
        }
        if self.fault.is_none() {
            self.fault = fault;
        }
    }

    /// Ends a flight normally: `finish_action`, and for Land a wait until
    /// the autopilot reports the ground (or the takeoff timeout).
    pub fn finish(&mut self) {
        let action = self.cfg.action("finish_action");
        self.command_action(action);
        if action == FailsafeAction::Land && self.fault.is_none() {
            let deadline = self.clock.now() + self.cfg.takeoff_timeout_s;
            while self.clock.now() < deadline {
                let t = self.link.telemetry().clone();
                if !t.armed
                    || t.landed_state == Some(msg::MavLandedState::MAV_LANDED_STATE_ON_GROUND)
                {
                    self.note("landed".into());
                    break;
                }
                if self.waited(0.1).is_err() {
                    break;
                }
            }
        }
        self.home = None;
    }

    /// Waits for a heartbeat and a position estimate of the autopilot
    /// newer than the call (so that a served world's reset is seen: its
    /// vehicle disarmed on the ground, not the last flight's state).
    fn await_autopilot(&mut self) -> Result<(), Fault> {
        let since = self.clock.now();
        let deadline = since + self.cfg.connect_timeout_s;
        loop {
            let (hb, pos) = {
                let t = self.link.telemetry();
                let newer = |at: Option<f64>| at.is_some_and(|a| a > since);
                (newer(t.heartbeat_at), newer(t.position_at))
            };
            if hb && pos {
                return Ok(());
            }
            if self.clock.now() >= deadline {
                return Err(if hb {
                    Fault::NoPosition
                } else {
                    Fault::NoHeartbeat(self.cfg.connect_timeout_s)
                });
            }
            self.waited(0.05)?;
        }
    }

    /// Arming with its preconditions: the autopilot's heartbeat, a fresh
    /// position estimate, and `--arm` (or the pilot arming it).
    fn arm_vehicle(&mut self) -> Result<(), Fault> {
        let now = self.clock.now();
        let t = self.link.telemetry().clone();
        if t.heartbeat_at
            .is_none_or(|h| now - h > self.cfg.heartbeat_timeout_s)
        {
            return Err(Fault::NoHeartbeat(self.cfg.heartbeat_timeout_s));
        }
        if t.position_at
            .is_none_or(|p| now - p > self.cfg.position_timeout_s)
        {
            return Err(Fault::NoPosition);
        }
        if t.armed {
            self.note("vehicle already armed".into());
            return Ok(());
        }
        if self.arm {
            return self.command_ok(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            );
        }
        self.note(format!(
            "waiting up to {} s for the pilot to arm (no --arm)",
            self.cfg.arm_wait_s
        ));
        let deadline = now + self.cfg.arm_wait_s;
        while self.clock.now() < deadline {
            if self.link.telemetry().armed {
                return Ok(());
            }
            self.waited(0.1)?;
        }
        Err(Fault::NotArmed)
    }

    /// Arm, take off, stream, enter the following mode.
    fn launch(&mut self) -> Result<(), Fault> {
        self.arm_vehicle()?;
        self.home = Some(self.link.telemetry().position);
        let airborne = self.link.telemetry().in_air();
        let mut started = self.clock.now();
        if !airborne {
            let takeoff = match self.flavour {
                // PX4: param7 is AMSL; NaN climbs to MIS_TAKEOFF_ALT.
                Flavour::Px4 => [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, f32::NAN],
                Flavour::ArduPilot => {
                    self.command_ok(
                        MavCmd::MAV_CMD_DO_SET_MODE,
                        self.mode_params(Wanted::Follow),
                    )?;
                    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self.cfg.takeoff_altitude_m]
                }
            };
            self.command_ok(MavCmd::MAV_CMD_NAV_TAKEOFF, takeoff)?;
            // Setpoints stream from here: PX4 wants them before OFFBOARD.
            self.streaming = true;
            started = self.clock.now();
            let deadline = self.clock.now() + self.cfg.takeoff_timeout_s;
            loop {
                let t = self.link.telemetry().clone();
                let done = match self.flavour {
                    // EXTENDED_SYS_STATE (5 Hz) says IN_AIR once airborne;
                    // the heartbeat's mode (1 Hz) would come later.
                    Flavour::Px4 => t.in_air(),
                    Flavour::ArduPilot => t.altitude() >= 0.95 * self.cfg.takeoff_altitude_m,
                };
                if done {
                    break;
                }
                if self.clock.now() >= deadline {
                    return Err(Fault::Takeoff(self.cfg.takeoff_timeout_s));
                }
                self.waited(0.05)?;
            }
            // Follow from a hover, as `eval` does: the climb's last
            // centimetres and its vertical speed settle first (a flight
            // that began climbing at 0.1 m/s flew 2 cm above eval's).
            while self.link.telemetry().velocity[2].abs() > SETTLED_M_S {
                if self.clock.now() >= deadline {
                    return Err(Fault::Takeoff(self.cfg.takeoff_timeout_s));
                }
                self.waited(0.05)?;
            }
            self.note(format!(
                "took off to {:.2} m",
                self.link.telemetry().altitude()
            ));
        }
        self.streaming = true;
        let warm = self.cfg.offboard_warmup_s - (self.clock.now() - started);
        if warm > 0.0 && self.flavour == Flavour::Px4 {
            self.waited(warm)?;
        }
        self.command_ok(
            MavCmd::MAV_CMD_DO_SET_MODE,
            self.mode_params(Wanted::Follow),
        )?;
        self.note(match self.flavour {
            Flavour::Px4 => "in OFFBOARD: following".into(),
            Flavour::ArduPilot => "in GUIDED: following".into(),
        });
        Ok(())
    }

    fn check_fence(&mut self) -> Result<(), Fault> {
        let Some(home) = self.home else { return Ok(()) };
        let p = self.link.telemetry().position;
        let distance = ((p[0] - home[0]).powi(2) + (p[1] - home[1]).powi(2)).sqrt();
        if distance > self.cfg.fence_radius_m {
            let action = self.cfg.action("fence_action");
            self.command_action(action);
            return Err(Fault::Fence {
                distance,
                radius: self.cfg.fence_radius_m,
                action,
            });
        }
        Ok(())
    }

    /// Ends the flight for a lost person (`fly.lost_action`).
    pub fn person_lost(&mut self, seconds: f64) -> Fault {
        let action = self.cfg.action("lost_action");
        self.command_action(action);
        let f = Fault::Lost { seconds, action };
        self.fail(f.clone());
        f
    }
}

/// The control steps of a flight as flown: the time between the starts of
/// consecutive steps on the flight clock (simulated seconds in lock-step).
#[derive(Clone, Debug, Default)]
pub struct ControlTiming {
    /// Control steps begun.
    pub steps: u64,
    /// The control period asked for, s.
    pub period_s: f64,
    /// Sum of the periods between step starts, s.
    pub sum_s: f64,
    /// The longest, s.
    pub max_s: f64,
    /// Periods longer than 1.5 control periods (a step late or skipped).
    pub late: u64,
    last: Option<f64>,
}

impl ControlTiming {
    fn step(&mut self, now: f64, period: f64) {
        self.period_s = period;
        if let Some(last) = self.last {
            let d = now - last;
            self.sum_s += d;
            self.max_s = self.max_s.max(d);
            if d > 1.5 * period {
                self.late += 1;
            }
        }
        self.last = Some(now);
        self.steps += 1;
    }
}

/// The vertical speed (m/s) under which a takeoff counts as settled: the
/// following starts from a hover.
const SETTLED_M_S: f32 = 0.01;

/// The modes `fly` asks for.
#[derive(Clone, Copy)]
enum Wanted {
    Follow,
    Hold,
    Land,
}

/// The clamps of `cfg` applied to `c` at `altitude` above the arming point.
pub fn shape_command(cfg: &FlyConfig, c: VelocityCommand, altitude: f32) -> VelocityCommand {
    let finite = |x: f32| if x.is_finite() { x } else { 0.0 };
    let max_yaw = cfg.max_yaw_rate_deg_s.to_radians();
    let mut vertical = finite(c.vertical).clamp(-cfg.max_vertical_m_s, cfg.max_vertical_m_s);
    // NED: negative vertical climbs.
    if altitude >= cfg.max_altitude_m && vertical < 0.0 {
        vertical = 0.0;
    }
    if altitude <= cfg.min_altitude_m && vertical > 0.0 {
        vertical = 0.0;
    }
    VelocityCommand {
        forward: finite(c.forward).clamp(-cfg.max_speed_m_s, cfg.max_speed_m_s),
        vertical,
        yaw_rate: finite(c.yaw_rate).clamp(-max_yaw, max_yaw),
    }
}

impl<C: Camera> Simulator for MavlinkFlight<C> {
    fn reset(&mut self, seed: u64) -> SimResult<()> {
        self.fault = None;
        self.due = None;
        self.timing = ControlTiming::default();
        self.holding = false;
        self.streaming = false;
        self.camera.start_episode(seed)?;
        self.note(format!("episode {seed}: waiting for the autopilot"));
        self.await_autopilot().map_err(|f| self.fail(f))
    }

    fn takeoff(&mut self) -> SimResult<()> {
        match self.launch() {
            Ok(()) => {
                self.observed_at = self.clock.now();
                Ok(())
            }
            Err(f) => {
                // Whatever launch reached, stop and leave the vehicle safe:
                // in the air, hold; on the ground nothing to do.
                self.streaming = false;
                if self.link.telemetry().in_air() && !matches!(f, Fault::HeartbeatLost(_)) {
                    self.command_action(FailsafeAction::Hold);
                }
                Err(self.fail(f))
            }
        }
    }

    fn apply(&mut self, command: VelocityCommand, duration: f32) -> SimResult<()> {
        if let Some(f) = &self.fault {
            return Err(SimError::Backend(f.to_string()));
        }
        self.timing.step(self.clock.now(), duration as f64);
        let mut left = duration as f64;
        let period = 1.0 / self.cfg.setpoint_hz;
        while left > 1e-9 {
            let shaped = self.shape(command);
            let step = left.min(period);
            self.wait(step, shaped)?;
            left -= step;
            if let Err(f) = self.check_fence() {
                return Err(self.fail(f));
            }
        }
        Ok(())
    }

    fn capture(&mut self, requests: &[ImageType]) -> SimResult<Frame> {
        let asked = self.clock.now();
        let frame = self.camera.capture(requests);
        let now = self.clock.now();
        let stale = match &frame {
            Err(e) => Some(e.to_string()),
            Ok(_) if now - asked > self.cfg.stale_after_s => Some(format!(
                "the frame took {:.2} s (fly.stale_after_s {})",
                now - asked,
                self.cfg.stale_after_s
            )),
            Ok(_) => None,
        };
        if let Some(why) = stale {
            if self.home.is_some() {
                self.command_action(FailsafeAction::Hold);
            }
            return Err(self.fail(Fault::Stale(why)));
        }
        self.observed_at = now;
        frame
    }

    fn camera(&self) -> CameraSpec {
        self.camera.spec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(forward: f32, vertical: f32, yaw_rate: f32) -> VelocityCommand {
        VelocityCommand {
            forward,
            vertical,
            yaw_rate,
        }
    }

    #[test]
    fn setpoints_are_clamped_to_speed_yaw_rate_and_the_altitude_band() {
        let cfg = FlyConfig {
            max_speed_m_s: 2.0,
            max_vertical_m_s: 0.5,
            max_yaw_rate_deg_s: 45.0,
            min_altitude_m: 1.0,
            max_altitude_m: 3.0,
            ..FlyConfig::default()
        };
        let max_yaw = 45f32.to_radians();
        // Inside the limits: unchanged.
        assert_eq!(
            shape_command(&cfg, cmd(1.0, 0.2, 0.1), 2.0),
            cmd(1.0, 0.2, 0.1)
        );
        // Over them: clamped, both signs.
        assert_eq!(
            shape_command(&cfg, cmd(5.0, 2.0, 3.0), 2.0),
            cmd(2.0, 0.5, max_yaw)
        );
        assert_eq!(
            shape_command(&cfg, cmd(-5.0, -2.0, -3.0), 2.0),
            cmd(-2.0, -0.5, -max_yaw)
        );
        // At the ceiling no climb (NED: negative is up), descending is fine.
        assert_eq!(shape_command(&cfg, cmd(1.0, -0.5, 0.0), 3.0).vertical, 0.0);
        assert_eq!(shape_command(&cfg, cmd(1.0, 0.5, 0.0), 3.0).vertical, 0.5);
        // At the floor no descent, climbing is fine.
        assert_eq!(shape_command(&cfg, cmd(1.0, 0.5, 0.0), 1.0).vertical, 0.0);
        assert_eq!(shape_command(&cfg, cmd(1.0, -0.5, 0.0), 0.5).vertical, -0.5);
        // Not-a-number never leaves.
        assert_eq!(
            shape_command(&cfg, cmd(f32::NAN, f32::INFINITY, f32::NAN), 2.0),
            cmd(0.0, 0.0, 0.0)
        );
    }

    #[test]
    fn the_default_clamps_pass_the_article_and_17_action_tables_unchanged() {
        let cfg = FlyConfig::default();
        for a in skyfollow_task::ActionSpec::backward_table() {
            let c = cmd(a.forward, a.vertical, a.yaw_rate_deg.to_radians());
            assert_eq!(shape_command(&cfg, c, 1.5), c, "{a:?}");
        }
    }
}
