//! `guard`: a safety layer round a learned follower, from what a drone has
//! itself: its depth images, its odometry (the pose in `info.drone`, which
//! `fly` reads from the autopilot) and its own flight model. No simulator
//! truth.
//!
//! Every step the newest depth frame of the observation is integrated into
//! a [`SeenMap`] (the person's box left out), so the space the camera saw
//! and no longer sees (behind and beside the drone) is remembered. Each
//! action is then flown through [`Drone::step`] for one control period and
//! braked with the table's hover for `brake_steps` more; an action whose
//! flight passes within `margin` of something seen (or, with `unknown =
//! "blocked"`, of space never seen), or of the person placed from their box
//! and walking at the drone at `person_speed` (remembered for
//! `person_memory` seconds once the boxes stop), is unsafe. The follower's action is
//! kept when it is safe; otherwise the guard takes the safe action the
//! follower scores best ([`Policy::action_costs`]: a trained follower's
//! negated Q-values), and with none safe the one that stays passable
//! longest. With `search_after`, a follower that lost the person for that
//! long is turned the way they went (the fastest-turning safe action)
//! until a box comes back. This is the follower's reflex, as an autopilot's collision
//! prevention limits velocity setpoints by its range sensors (PX4's
//! `CP_DIST`, with `CP_GO_NO_DATA` the choice `unknown` makes).

use super::{hover, Policy};
use crate::config::{check_all, ConfigError};
use crate::env::StepInfo;
use crate::observation::Observation;
pub use crate::seen::SeenMap;
use crate::seen::{FrameGeometry, FrameRays, PERSON_HEIGHT};
use crate::sighting::place;
use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};
use skyfollow_sim::drone::{wrap_angle, Drone, FlightModel};
use skyfollow_sim::VelocityCommand;
use std::ops::Range;

/// The person's radius (m) for clearance.
const PERSON_RADIUS: f32 = 0.3;

/// How the guard treats space the drone has never seen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum UnknownSpace {
    /// Flyable (only what was seen blocks).
    Free,
    /// Not flyable: the drone backs only into space it has seen.
    Blocked,
}

/// The guard's settings (`[guard]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GuardConfig {
    /// Wrap trained followers (`*.safetensors`) in the guard (eval, record,
    /// fly), and in training the student's steps and the evaluations.
    pub enabled: bool,
    /// Space never seen: "free" or "blocked".
    pub unknown: UnknownSpace,
    /// Clearance (metres beyond the drone's radius) a flight must keep.
    pub margin: f32,
    /// Control periods of braking (the hover command) after the action.
    pub brake_steps: usize,
    /// The velocity from the odometry corrected by the flight model (the
    /// last period flown again with the command held), instead of the
    /// odometry's mean velocity over the period, half a period late.
    pub model_velocity: bool,
    /// Flight-model steps per control period.
    pub substeps: usize,
    /// Map cell size, metres.
    pub resolution: f32,
    /// Side of the map's square window round the episode's start, metres.
    pub side: f32,
    /// Depth (m) integrated into the map; farther returns mark space free
    /// up to here.
    pub range: f32,
    /// Every this many rays of a frame (row-major) mark the space they
    /// passed: neighbours cross the same cells, and the walk is the guard's
    /// main cost (100 validation episodes at 42x42: 27 s with 5, 87 s with
    /// 1, 17 s without the guard, at the same follow rate).
    pub carve_stride: usize,
    /// The person, placed from their box (bearing, and distance from its
    /// height), is kept clear of too, as if they turned and walked at the
    /// drone at this speed (m/s) after a quarter of a second; a negative
    /// value leaves the person out.
    pub person_speed: f32,
    /// Seconds the person is remembered where their box last placed them
    /// once the boxes stop (a detector's miss, or the person out of view),
    /// walking at the drone at `person_speed` from when they were last
    /// seen; 0 forgets them with the box.
    pub person_memory: f32,
    /// Seconds without a box after which the guard searches: it turns the
    /// way the person was last seen (kept until a box comes back), with
    /// the fastest-turning safe action of the table, instead of the
    /// follower's; 0 leaves the follower alone. A follower that lost the
    /// person facing a wall hovers there (docs/results.md).
    pub search_after: f32,
}

impl Default for GuardConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            unknown: UnknownSpace::Free,
            margin: 0.05,
            brake_steps: 2,
            model_velocity: false,
            substeps: 5,
            resolution: 0.1,
            side: 64.0,
            range: 8.0,
            carve_stride: 5,
            person_speed: 0.5,
            person_memory: 0.0,
            search_after: 0.0,
        }
    }
}

impl GuardConfig {
    /// Checks every key, naming it.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_all(
            "guard",
            &[
                ("margin", self.margin),
                ("person_memory", self.person_memory),
                ("search_after", self.search_after),
            ],
            |v| v.is_finite() && v >= 0.0,
            "a finite number >= 0",
        )?;
        let positive = skyfollow_sim::keyed!(self: resolution, side, range);
        check_all(
            "guard",
            &positive,
            |v| v.is_finite() && v > 0.0,
            "a number > 0",
        )?;
        check_all(
            "guard",
            &[
                ("substeps", self.substeps as f32),
                ("carve_stride", self.carve_stride as f32),
            ],
            |v| v >= 1.0,
            "at least 1",
        )
    }
}

/// What the guard needs to know of the drone and its camera.
#[derive(Clone, Debug)]
pub struct Airframe {
    pub flight: FlightModel,
    /// Collision radius, metres.
    pub radius: f32,
    /// Seconds per control step.
    pub control_period: f32,
    /// The camera's horizontal field of view, radians.
    pub fov_h: f32,
    /// Depth (m) of a frame's 1.0 (`task.observation.d_max`).
    pub d_max: f32,
    /// The frames' rows that hold depth (`proprio`, `target` and `scan`
    /// paint the others: `ObservationConfig::depth_rows`).
    pub depth_rows: Range<usize>,
}

/// A policy behind the guard.
pub struct Guard<P> {
    inner: P,
    cfg: GuardConfig,
    commands: Vec<VelocityCommand>,
    hover: usize,
    airframe: Airframe,
    map: SeenMap,
    /// The last step's index and the drone's estimated state then, for
    /// the velocity estimate.
    last: Option<(usize, Drone)>,
    /// The step the person was last placed from a box, and where.
    seen: Option<(usize, Vec2)>,
    /// The way a search turns (+1 right, -1 left), fixed when it starts.
    search: Option<f32>,
    overrides: u64,
    /// The frames' rays (scratch).
    rays: FrameRays,
}

impl<P: Policy> Guard<P> {
    pub fn new(
        inner: P,
        cfg: GuardConfig,
        commands: Vec<VelocityCommand>,
        airframe: Airframe,
    ) -> Self {
        Self {
            inner,
            map: SeenMap::new(cfg.resolution, cfg.side),
            hover: hover(&commands),
            cfg,
            commands,
            airframe,
            last: None,
            seen: None,
            search: None,
            overrides: 0,
            rays: FrameRays::default(),
        }
    }

    /// The follower behind the guard.
    pub fn inner_mut(&mut self) -> &mut P {
        &mut self.inner
    }

    /// Steps on which the guard replaced the follower's action.
    pub fn overrides(&self) -> u64 {
        self.overrides
    }

    /// How the guard reads `obs`'s frames.
    fn geometry(&self, obs: &Observation) -> FrameGeometry {
        FrameGeometry {
            width: obs.width,
            height: obs.height,
            fov_h: self.airframe.fov_h,
            d_max: self.airframe.d_max,
            rows: self.airframe.depth_rows.clone(),
            range: self.cfg.range,
            carve_stride: self.cfg.carve_stride,
        }
    }

    /// Integrates the newest frame, seen from the camera at `eye`, heading
    /// `yaw`; the person's box left out.
    fn integrate(&mut self, obs: &Observation, info: &StepInfo, eye: Vec3, yaw: f32) {
        let geometry = self.geometry(obs);
        let bbox = info.detection.as_ref().map(|d| &d.bbox);
        self.rays
            .integrate(&mut self.map, &geometry, obs.latest(), bbox, eye, yaw);
    }

    /// Where the person stands (world xy), from this step's box seen from
    /// `eye` at heading `yaw` ([`place`]).
    fn person_at(&self, obs: &Observation, info: &StepInfo, eye: Vec3, yaw: f32) -> Option<Vec2> {
        let d = info.detection.as_ref()?;
        Some(place(&d.bbox, &self.geometry(obs), eye, yaw))
    }

    /// The drone's velocity and yaw rate now, from the odometry of the last
    /// step (`before`, at step `step`) and this one. The odometry's
    /// difference is the mean velocity over the period, half a period late
    /// while the drone speeds up or brakes; with `model_velocity` the last
    /// period is flown again through the flight model with the command
    /// that was held (`info.command`), and the difference between where
    /// the model and the odometry put the drone corrects the model's end
    /// velocity (the error left shrinks every step: to a quarter of it at
    /// the shipped lag).
    fn velocity_now(&self, before: Drone, info: &StepInfo, step: usize) -> (Vec3, f32) {
        let (p, yaw) = (info.drone.position, info.drone.yaw);
        let dt = (info.step - step) as f32 * self.airframe.control_period;
        if !self.cfg.model_velocity {
            return (
                (p - before.position) / dt,
                wrap_angle(yaw - before.yaw) / dt,
            );
        }
        let mut model = before;
        let n = self.cfg.substeps * (info.step - step);
        for _ in 0..n {
            model.step(&info.command, &self.airframe.flight, dt / n as f32);
        }
        (
            model.velocity + (p - model.position) / dt,
            model.yaw_rate + wrap_angle(yaw - model.yaw) / dt,
        )
    }

    /// The person to keep clear of now: placed from this step's box, else
    /// remembered for `person_memory` seconds; with the seconds since they
    /// were seen.
    fn person(
        &mut self,
        obs: &Observation,
        info: &StepInfo,
        eye: Vec3,
        yaw: f32,
    ) -> Option<(Vec2, f32)> {
        if let Some(q) = self.person_at(obs, info, eye, yaw) {
            self.seen = Some((info.step, q));
            return Some((q, 0.0));
        }
        let (step, q) = self.seen?;
        let age = info.step.saturating_sub(step) as f32 * self.airframe.control_period;
        (age <= self.cfg.person_memory).then_some((q, age))
    }

    /// With `search_after`, and no box for that long: the safe action that
    /// turns fastest the way the person was last seen (the way is chosen
    /// when the search starts: turning back and forth at a bearing that
    /// changes sign as the drone turns would find no one), the least
    /// translation first among equals; `None` to leave the follower alone.
    fn searching(
        &mut self,
        info: &StepInfo,
        eye: Vec3,
        yaw: f32,
        flights: &[(bool, usize)],
    ) -> Option<usize> {
        let since = self.seen.map_or(0, |(step, _)| step);
        let lost = info.step.saturating_sub(since) as f32 * self.airframe.control_period;
        if self.cfg.search_after <= 0.0 || lost < self.cfg.search_after {
            self.search = None;
            return None;
        }
        let way = *self.search.get_or_insert_with(|| {
            let bearing = self.seen.map_or(0.0, |(_, q)| {
                let d = q - eye.truncate();
                wrap_angle(d.y.atan2(d.x) - yaw)
            });
            if bearing < 0.0 {
                -1.0
            } else {
                1.0
            }
        });
        let c = &self.commands;
        (0..c.len())
            .filter(|&a| flights[a].0 && c[a].yaw_rate * way > 0.0)
            .min_by(|&a, &b| {
                let key = |a: usize| {
                    (
                        -c[a].yaw_rate.abs(),
                        c[a].forward.abs() + c[a].vertical.abs(),
                    )
                };
                key(a)
                    .partial_cmp(&key(b))
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
    }

    /// Flies action `a` from `start`, then brakes: how many flight-model
    /// steps stay passable, and whether all of them do. The person (where
    /// they were seen `age` seconds ago) walks at the drone at
    /// `person_speed` from a quarter of a second after they were seen.
    fn fly(&self, start: Drone, a: usize, person: Option<(Vec2, f32)>) -> (bool, usize) {
        let need_seen = self.cfg.unknown == UnknownSpace::Blocked;
        let radius = self.airframe.radius + self.cfg.margin;
        let dt = self.airframe.control_period / self.cfg.substeps as f32;
        let mut d = start;
        let mut n = 0;
        let toward = person.map(|(q, age)| {
            let to = start.position.truncate() - q;
            (q, to.normalize_or_zero(), to.length(), age)
        });
        for k in 0..=self.cfg.brake_steps {
            let cmd = self.commands[if k == 0 { a } else { self.hover }];
            for _ in 0..self.cfg.substeps {
                d.step(&cmd, &self.airframe.flight, dt);
                if !self.map.passable(d.position, radius, need_seen) {
                    return (false, n);
                }
                n += 1;
                let t = n as f32 * dt;
                if let Some((q, dir, gap, age)) = toward.filter(|_| self.cfg.person_speed >= 0.0) {
                    let walked = (self.cfg.person_speed * (age + t - 0.25).max(0.0)).min(gap);
                    let near = (d.position.truncate() - (q + dir * walked)).length();
                    if -d.position.z < PERSON_HEIGHT + radius && near < PERSON_RADIUS + radius {
                        return (false, n - 1);
                    }
                }
            }
        }
        (true, n)
    }
}

impl<P: Policy> Policy for Guard<P> {
    fn name(&self) -> String {
        format!("{}+guard", self.inner.name())
    }
    fn reset(&mut self, seed: u64) {
        self.last = None;
        self.seen = None;
        self.search = None;
        self.inner.reset(seed);
    }
    fn act(&mut self, obs: &Observation, info: &StepInfo) -> usize {
        let (p, yaw) = (info.drone.position, info.drone.yaw);
        let (velocity, yaw_rate) = match self.last {
            Some((step, before)) if info.step > step => self.velocity_now(before, info, step),
            _ => {
                self.map.reset(p.truncate());
                (Vec3::ZERO, 0.0)
            }
        };
        self.map.clear_ball(p, self.airframe.radius);
        self.integrate(obs, info, p, yaw);
        let wanted = self.inner.act(obs, info);
        let start = Drone {
            position: p,
            velocity,
            yaw,
            yaw_rate,
        };
        self.last = Some((info.step, start));
        let person = self.person(obs, info, p, yaw);
        let flights: Vec<(bool, usize)> = (0..self.commands.len())
            .map(|a| self.fly(start, a, person))
            .collect();
        if let Some(a) = self.searching(info, p, yaw, &flights) {
            if a != wanted {
                self.overrides += 1;
            }
            return a;
        }
        if flights[wanted].0 {
            return wanted;
        }
        self.overrides += 1;
        let costs = self.inner.action_costs();
        let cost = |a: usize| costs.map_or(if a == self.hover { 0.0 } else { 1.0 }, |c| c[a]);
        let any_safe = flights.iter().any(|f| f.0);
        (0..self.commands.len())
            .filter(|&a| !any_safe || flights[a].0)
            .min_by(|&a, &b| {
                flights[b]
                    .1
                    .cmp(&flights[a].1)
                    .then(cost(a).total_cmp(&cost(b)))
            })
            .unwrap_or(wanted)
    }
    fn action_costs(&self) -> Option<&[f32]> {
        self.inner.action_costs()
    }
}
