//! The embedded simulator with AirSim's semantics on top: a pause flag and a
//! clock, motions held for their duration, poses relative to the vehicle's
//! start, monotonic nanosecond time stamps, detection filters.

use glam::Vec3;
use skyfollow_sim::{EmbeddedSim, Frame, ImageType, Pose, SimError, Simulator, VelocityCommand};

/// The person's name as a scene object (AirSim's people are `Person_N`).
pub const PERSON_NAME: &str = "Person_1";
/// The vehicle's name, as in AirSim's default settings.
pub const VEHICLE_NAME: &str = "SimpleFlight";

/// Gain of the feedback controllers (absolute yaw, altitude hold), 1/s.
const GAIN: f32 = 2.0;
/// Largest yaw rate the absolute-yaw controller commands, rad/s.
const MAX_YAW_RATE: f32 = 1.5;
/// Largest vertical speed of altitude hold and landing, m/s.
const MAX_VERTICAL: f32 = 1.0;

/// How the yaw is steered during a motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Yaw {
    /// rad/s.
    Rate(f32),
    /// Absolute yaw to reach, rad.
    To(f32),
}

/// What the vertical axis does during a motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Vertical {
    /// m/s, NED.
    Speed(f32),
    /// Hold this NED z (world frame), m.
    HoldZ(f32),
}

/// A command in AirSim terms, held for a duration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Motion {
    /// Forward speed, m/s (the embedded drone has no lateral axis).
    pub forward: f32,
    pub vertical: Vertical,
    pub yaw: Yaw,
    /// Hold time left, s.
    pub remaining: f64,
    /// Ends early once the drone is within 1 cm of this z (landing).
    pub until_z: Option<f32>,
    /// This is `land`: reaching `until_z` counts as landed.
    pub landing: bool,
}

impl Motion {
    /// Straight up or down to world NED `z`, within `timeout` seconds
    /// (`takeoff` and `land`; `landing` marks the latter).
    pub(crate) fn to_altitude(z: f32, timeout: f64, landing: bool) -> Self {
        Motion {
            forward: 0.0,
            vertical: Vertical::HoldZ(z),
            yaw: Yaw::Rate(0.0),
            remaining: timeout,
            until_z: Some(z),
            landing,
        }
    }

    /// Whether the command can be handed to the simulator once for the whole
    /// chunk (no feedback): this keeps lock-step stepping bit-identical to
    /// the in-process backend.
    fn open_loop(&self) -> Option<VelocityCommand> {
        match (self.vertical, self.yaw, self.until_z) {
            (Vertical::Speed(v), Yaw::Rate(r), None) => Some(VelocityCommand {
                forward: self.forward,
                vertical: v,
                yaw_rate: r,
            }),
            _ => None,
        }
    }
}

pub(crate) struct ServedWorld {
    pub sim: EmbeddedSim,
    /// The seed `reset` repeats.
    pub seed: u64,
    pub paused: bool,
    pub api_control: bool,
    pub armed: bool,
    /// The drone's world position at reset: vehicle poses are relative to it.
    pub origin: Vec3,
    motion: Option<Motion>,
    /// Counts motions; a pending `*Async` reply waits for its number to end.
    motion_seq: u64,
    /// Nanoseconds of simulated time in the episodes before this one.
    epoch_ns: u64,
    pub filters: super::detect::Filters,
    /// The drone came down with `land` (it hovers just above the start
    /// point: the embedded drone lands only at reset).
    pub touched_down: bool,
    /// Answer skyfollow's extension methods (off: behave like a real AirSim).
    pub extensions: bool,
    /// The flight controller riding on the vehicle (`serve --mavlink`).
    pub autopilot: Option<Box<dyn Autopilot>>,
}

/// A flight controller riding on the served vehicle (`skyfollow serve
/// --mavlink`, crates/mavlink). It is ticked before every physics step, in
/// simulated time, as a SITL autopilot runs on its simulator's clock: a
/// paused world's autopilot is paused too, and a lock-step client that sends
/// a MAVLink packet before `simContinueForTime` has it read in the first
/// tick, so such runs stay deterministic.
pub trait Autopilot: Send {
    /// Before a physics step of `dt` seconds: read what arrived, send what is
    /// due, and return the command to hold through the step, or `None` to
    /// leave the vehicle to the AirSim API's moves (a disarmed vehicle).
    fn tick(&mut self, vehicle: &VehicleView<'_>, dt: f64) -> Option<VelocityCommand>;
    /// After a tick that gave a command: `Some(z)` to fly the step in the
    /// embedded simulator's own takeoff climb (kinematic, at
    /// `sim.takeoff_speed`, the climb of `eval` and of AirSim's `takeoff`)
    /// towards world NED `z` instead of the command.
    fn climb(&self, _vehicle: &VehicleView<'_>) -> Option<f32> {
        None
    }
    /// The world was reset (AirSim's `reset`, `skyfollowReset`): the vehicle
    /// stands on the floor at its start point again.
    fn reset(&mut self, vehicle: &VehicleView<'_>);
}

/// What an [`Autopilot`] sees of the served world: the simulator (read
/// only) and the vehicle's start point, the origin of its local frame.
pub struct VehicleView<'a> {
    /// The embedded simulator.
    pub sim: &'a EmbeddedSim,
    /// The drone's world position at reset.
    pub origin: Vec3,
}

impl ServedWorld {
    pub fn new(sim: EmbeddedSim, seed: u64) -> Result<Self, SimError> {
        let mut w = ServedWorld {
            sim,
            seed,
            paused: false,
            api_control: false,
            armed: false,
            origin: Vec3::ZERO,
            motion: None,
            motion_seq: 0,
            epoch_ns: 0,
            filters: Default::default(),
            extensions: true,
            touched_down: false,
            autopilot: None,
        };
        w.reset(seed)?;
        Ok(w)
    }

    /// AirSim's `reset`: the episode for `seed` from its start; API control
    /// and arming must be asked for again, as in AirSim.
    pub fn reset(&mut self, seed: u64) -> Result<(), SimError> {
        self.epoch_ns = self.now_ns() + 1_000_000;
        self.sim.reset(seed)?;
        self.seed = seed;
        self.touched_down = false;
        self.origin = self.sim.drone_state().pose.position;
        self.end_motion();
        self.api_control = false;
        self.armed = false;
        if let Some(mut ap) = self.autopilot.take() {
            ap.reset(&VehicleView {
                sim: &self.sim,
                origin: self.origin,
            });
            self.autopilot = Some(ap);
        }
        Ok(())
    }

    /// Monotonic time stamp, ns: simulated time, never going back at resets.
    pub fn now_ns(&self) -> u64 {
        self.epoch_ns + (self.sim.time() * 1e9).round() as u64
    }

    /// The time stamp of simulated time `t` (seconds since reset).
    pub fn collision_ns(&self, t: f64) -> u64 {
        self.epoch_ns + (t * 1e9).round() as u64
    }

    /// Whether motion number `seq` is over (ended or replaced).
    pub fn motion_done(&self, seq: u64) -> bool {
        seq < self.motion_seq || self.motion.is_none()
    }

    /// Starts a motion, replacing the current one; returns its number.
    pub fn start_motion(&mut self, m: Motion) -> u64 {
        self.touched_down = false;
        self.motion_seq += 1;
        self.motion = Some(m);
        self.motion_seq
    }

    /// Hover: no motion, zero command.
    pub fn end_motion(&mut self) {
        self.motion = None;
        self.sim.set_command(VelocityCommand::default());
    }

    /// Advances the world by `dt` seconds: with an autopilot, in physics
    /// steps, each after a tick of it; the autopilot's command when it gives
    /// one (an AirSim move in flight then ends), the AirSim API's motion
    /// otherwise.
    pub fn advance(&mut self, dt: f64) {
        let Some(mut ap) = self.autopilot.take() else {
            return self.advance_motion(dt);
        };
        let step = 1.0 / self.sim.config().physics_hz as f64;
        let mut left = dt;
        while left > 1e-9 {
            let chunk = left.min(step);
            let view = VehicleView {
                sim: &self.sim,
                origin: self.origin,
            };
            let command = ap.tick(&view, chunk);
            let climb = command.and(ap.climb(&view));
            match command {
                Some(cmd) => {
                    if self.motion.is_some() {
                        self.end_motion();
                    }
                    match climb {
                        Some(z) => self.sim.climb_physics(chunk, z),
                        None => {
                            self.sim.set_command(cmd);
                            self.sim.step_physics(chunk);
                        }
                    }
                }
                None => self.advance_motion(chunk),
            }
            left -= chunk;
        }
        self.autopilot = Some(ap);
    }

    /// Advances the world by `dt` seconds: the current motion for as long as
    /// it lasts, then hovering.
    fn advance_motion(&mut self, dt: f64) {
        let mut left = dt;
        let step = 1.0 / self.sim.config().physics_hz as f64;
        while left > 0.0 {
            let Some(mut m) = self.motion else {
                self.sim.set_command(VelocityCommand::default());
                self.sim.step_physics(left);
                return;
            };
            let chunk;
            if let Some(cmd) = m.open_loop() {
                chunk = m.remaining.min(left);
                self.sim.set_command(cmd);
            } else {
                chunk = m.remaining.min(left).min(step);
                let cmd = self.feedback(&m);
                self.sim.set_command(cmd);
            }
            self.sim.step_physics(chunk);
            left -= chunk;
            m.remaining -= chunk;
            let reached = m
                .until_z
                .is_some_and(|z| (self.sim.drone_state().pose.position.z - z).abs() < 0.01);
            if reached && m.landing {
                self.touched_down = true;
            }
            if m.remaining <= 0.0 || reached || self.sim.collision().has_collided {
                self.end_motion();
            } else {
                self.motion = Some(m);
            }
        }
    }

    fn feedback(&self, m: &Motion) -> VelocityCommand {
        let state = self.sim.drone_state();
        let p = state.pose;
        let vertical = match m.vertical {
            Vertical::Speed(v) => v,
            Vertical::HoldZ(z) => (GAIN * (z - p.position.z)).clamp(-MAX_VERTICAL, MAX_VERTICAL),
        };
        let to_angle =
            |target: f32| (GAIN * wrap(target - p.yaw)).clamp(-MAX_YAW_RATE, MAX_YAW_RATE);
        let yaw_rate = match m.yaw {
            Yaw::Rate(r) => r,
            Yaw::To(y) => to_angle(y),
        };
        VelocityCommand {
            forward: m.forward,
            vertical,
            yaw_rate,
        }
    }

    /// The vehicle's pose in the frame of its start point.
    pub fn vehicle_pose(&self) -> Pose {
        let mut p = self.sim.drone_state().pose;
        p.position -= self.origin;
        p
    }

    /// Renders `types` (deduplicated) and reports the state.
    pub fn capture(&mut self, types: &[ImageType]) -> Result<Frame, SimError> {
        let mut unique: Vec<ImageType> = Vec::new();
        for t in types {
            if !unique.contains(t) {
                unique.push(*t);
            }
        }
        self.sim.capture(&unique)
    }

    /// Whether the drone is on the ground, in AirSim's sense.
    pub fn landed(&self) -> bool {
        self.sim.landed() || self.touched_down
    }
}

/// An angle wrapped to `(-pi, pi]`.
pub(crate) fn wrap(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f32::consts::PI {
        r - t
    } else {
        r
    }
}
