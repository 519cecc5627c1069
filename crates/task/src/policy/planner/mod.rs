//! `planner`: a **privileged** teacher. It reads the simulator's truth (the
//! world's boxes, the drone's state, the person's current position and
//! velocity: [`skyfollow_sim::Truth`]), never the camera and never the
//! person's route, and plans over the follower's own action table with the
//! simulator's flight model, replanning every control step (receding
//! horizon, as the sampling planner of Loquercio et al. 2021 that a
//! depth-only student is distilled from).
//!
//! A candidate is a first action held for `first_steps` control periods,
//! then a second held to the horizon (`|A|^2` candidates, 289 with the
//! 17-action table); the `beam` best of them half-way (after
//! `first_steps + second_steps`) also try every third action from there,
//! so that "back off, turn, then go round the corner" is a plan. Each is flown through [`Drone::step`] and scored:
//! - a collision with the world or the person (clearance under `margin`):
//!   `collision_cost`, and every later step counts as lost;
//! - the person out of the camera's field of view (`w_view`), or in view
//!   but off-centre (`w_bearing`), or hidden behind a box (`w_occlusion`,
//!   sight lines from the camera to their chest and head);
//! - the horizontal distance to a standoff of `standoff` +- `tolerance`
//!   metres (`w_distance`), and standing in the person's way (`w_front`);
//! - a person nearer than `personal_space` (`w_personal`), and a plan that
//!   a person turning back toward the drone would walk into
//!   (`w_turn_back`: the turn-back the prediction below does not foresee);
//! - clearance under `soft_clearance` (`w_clearance`) and height outside
//!   `[min_height, max_height]` (`w_height`);
//! - a terminal cost-to-go: the *walked* distance from the plan's end to
//!   the person over the floor plan ([`field`]), beyond the standoff
//!   (`w_goal`), so that a dead end or a turn-back is solved by backing
//!   off along the corridor, not by waiting against the wall;
//! - a change of command (`w_smooth`);
//! - flying where the camera does not look (`w_blind`: the horizontal
//!   speed outside the field of view), which a student with one forward
//!   camera cannot see to imitate; or, finer, flying into space the
//!   drone's own frames never showed (`w_unseen`: a [`SeenMap`] integrated
//!   from the observation, as the guard's and `task.observation.scan`'s),
//!   which a student with the scan rows can tell.
//!
//! The person's future is a constant-velocity prediction (stopped at the
//! first wall it would walk into). Each action's cost is the best of its
//! continuations: [`PlannerPolicy::costs`] gives all of them, the dense
//! labels a student can be distilled from. Deterministic: no random draw.

mod field;
mod scene;

use super::{hover, Policy};
use crate::config::{check_all, ConfigError};
use crate::env::StepInfo;
use crate::observation::Observation;
use crate::seen::{FrameGeometry, Memory, SeenMap};
use field::Field;
use glam::{Vec2, Vec3};
use scene::{line_of_sight, Grid, Scene, Solid};
use serde::{Deserialize, Serialize};
use skyfollow_sim::drone::{wrap_angle, Drone};
use skyfollow_sim::{Truth, VelocityCommand, World};
use std::sync::Arc;

/// The planner's horizon and cost weights (`[planner]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// Control periods looked ahead (8 x 0.25 s = 2 s).
    pub horizon_steps: usize,
    /// Control periods the first action is held before the second.
    pub first_steps: usize,
    /// Control periods the second action is held before a third, in the
    /// `beam` most promising plans (the rest hold it to the horizon).
    pub second_steps: usize,
    /// How many two-action plans (best by their cost half-way) also try
    /// every third action; 0: two actions only.
    pub beam: usize,
    /// Flight-model steps per control period (the simulator uses its
    /// physics rate; 5 keeps a plan within centimetres of it).
    pub substeps: usize,
    /// Per-step discount of the costs along the plan.
    pub discount: f32,
    /// Wanted horizontal distance to the person, metres.
    pub standoff: f32,
    /// No distance cost within this many metres of the standoff.
    pub tolerance: f32,
    /// Clearance (metres beyond the drone's radius) under which a plan counts
    /// as a collision.
    pub margin: f32,
    /// Clearance (metres beyond the radius) under which a soft cost grows.
    pub soft_clearance: f32,
    /// Heights (metres above the floor) outside which a soft cost grows.
    pub min_height: f32,
    pub max_height: f32,
    /// The cost of a collision (then every later step is lost too).
    pub collision_cost: f32,
    /// Per step with the person outside the field of view.
    pub w_view: f32,
    /// Per step, times the squared off-centre angle (as a fraction of the
    /// half field of view).
    pub w_bearing: f32,
    /// Per step with a box between the camera and the person.
    pub w_occlusion: f32,
    /// Per step, times the squared distance error beyond the tolerance (m,
    /// at most 2).
    pub w_distance: f32,
    /// Per step in front of a walking person (along their velocity).
    pub w_front: f32,
    /// Per step, times the squared clearance shortfall (fraction of
    /// `soft_clearance`).
    pub w_clearance: f32,
    /// Per step, times the squared height error (m).
    pub w_height: f32,
    /// At the plan's end, per metre still to walk to a viewpoint of the
    /// person (the standoff ring, in sight).
    pub w_goal: f32,
    /// Per step, times the squared shortfall of the clearance to the
    /// person's body under `personal_space` (fraction of it).
    pub w_personal: f32,
    /// Clearance to the person's body (m, beyond the radii) under which
    /// `w_personal` grows.
    pub personal_space: f32,
    /// Once per plan that a person turning back toward the drone (at
    /// `turn_back_speed`, after a quarter of a second) would walk into:
    /// the turn-back a constant-velocity prediction does not foresee.
    pub w_turn_back: f32,
    /// The speed (m/s) of that turn-back.
    pub turn_back_speed: f32,
    /// How far ahead (s) the turn-back is feared.
    pub turn_back_horizon: f32,
    /// Times the squared command change (forward /2 m/s, vertical /1 m/s,
    /// yaw rate /60 deg/s).
    pub w_smooth: f32,
    /// Per step, per m/s of horizontal speed, scaled by how far outside
    /// the camera's horizontal field of view the motion points (0 inside
    /// it, 1 straight backwards). `0` (default) leaves the teacher free to
    /// back into space its student cannot see; the distillation recipe
    /// (`configs/planner.toml`) sets it.
    pub w_blind: f32,
    /// Per step with the drone's body in space its own depth frames have
    /// never shown as free (the student's view, not the world's truth);
    /// `0` (default) keeps no such map.
    pub w_unseen: f32,
    /// Floor-plan cell size for the walked distance, metres.
    pub grid_resolution: f32,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            horizon_steps: 8,
            first_steps: 1,
            second_steps: 3,
            beam: 24,
            substeps: 5,
            discount: 0.95,
            standoff: 2.25,
            tolerance: 0.5,
            margin: 0.1,
            soft_clearance: 0.8,
            min_height: 1.0,
            max_height: 2.6,
            collision_cost: 1000.0,
            w_view: 4.0,
            w_bearing: 1.0,
            w_occlusion: 3.0,
            w_distance: 1.0,
            w_front: 1.0,
            w_clearance: 1.0,
            w_height: 0.3,
            w_goal: 1.0,
            w_personal: 2.0,
            personal_space: 1.2,
            w_turn_back: 5.0,
            turn_back_speed: 1.3,
            turn_back_horizon: 1.0,
            w_smooth: 0.05,
            w_blind: 0.0,
            w_unseen: 0.0,
            grid_resolution: 0.25,
        }
    }
}

impl PlannerConfig {
    /// Checks every key, naming it: weights and distances finite and >= 0,
    /// at least one step ahead, a discount in (0, 1].
    pub fn validate(&self) -> Result<(), ConfigError> {
        let at_least_0 = skyfollow_sim::keyed!(self: standoff, tolerance, margin, soft_clearance,
            min_height, max_height, collision_cost, w_view, w_bearing, w_occlusion, w_distance,
            w_front, w_clearance, w_height, w_goal, w_personal, personal_space, w_turn_back,
            turn_back_speed, turn_back_horizon, w_smooth, w_blind, w_unseen);
        let ok = |v: f32| v.is_finite() && v >= 0.0;
        check_all("planner", &at_least_0, ok, "a finite number >= 0")?;
        let positive = skyfollow_sim::keyed!(self: grid_resolution, discount);
        check_all(
            "planner",
            &positive,
            |v| v > 0.0 && v.is_finite(),
            "a number > 0",
        )?;
        check_all(
            "planner",
            &[("discount", self.discount)],
            |v| v <= 1.0,
            "at most 1",
        )?;
        let steps = [
            ("horizon_steps", self.horizon_steps as f32),
            ("first_steps", self.first_steps as f32),
            ("substeps", self.substeps as f32),
        ];
        check_all("planner", &steps, |v| v >= 1.0, "at least 1")?;
        check_all(
            "planner",
            &[("first_steps", self.first_steps as f32)],
            |v| v <= self.horizon_steps as f32,
            "at most horizon_steps",
        )
    }
}

/// The world-dependent parts, rebuilt when the world changes.
struct WorldCache {
    world: Arc<World>,
    scene: Scene,
    /// Where the drone fits (at some flying height).
    grid: Grid,
    /// What hides the person (solids at chest height).
    opaque: Grid,
}

pub struct PlannerPolicy {
    cfg: PlannerConfig,
    commands: Vec<VelocityCommand>,
    control_period: f32,
    half_fov_h: f32,
    half_fov_v: f32,
    cache: Option<WorldCache>,
    field: Field,
    near: Vec<Solid>,
    sources: Vec<(usize, f32)>,
    prefixes: Vec<Prefix>,
    costs: Vec<f32>,
    last: Option<usize>,
    /// What the drone has seen this episode (with `w_unseen`).
    seen: Option<Seen>,
}

/// The planner's copy of the drone's own map ([`PlannerPolicy::with_seen`]).
struct Seen {
    memory: Memory,
    fresh: bool,
}

impl PlannerPolicy {
    /// A planner over `commands` held `control_period` seconds each, for a
    /// camera of horizontal field of view `fov_h` (radians) and
    /// `width x height` pixels.
    pub fn new(
        cfg: PlannerConfig,
        commands: Vec<VelocityCommand>,
        control_period: f32,
        fov_h: f32,
        (width, height): (usize, usize),
    ) -> Self {
        let half_fov_h = fov_h / 2.0;
        let half_fov_v = (half_fov_h.tan() * height as f32 / width.max(1) as f32).atan();
        Self {
            cfg,
            costs: vec![0.0; commands.len()],
            commands,
            control_period,
            half_fov_h,
            half_fov_v,
            cache: None,
            field: Field::default(),
            near: Vec::new(),
            sources: Vec::new(),
            prefixes: Vec::new(),
            last: None,
            seen: None,
        }
    }

    /// Keeps the map of what the drone has seen, integrated from each
    /// observation's newest frame laid out as `geometry` says, for
    /// `w_unseen` (with `w_unseen = 0` no map is kept).
    pub fn with_seen(mut self, geometry: FrameGeometry) -> Self {
        if self.cfg.w_unseen > 0.0 {
            self.seen = Some(Seen {
                memory: Memory::new(geometry),
                fresh: true,
            });
        }
        self
    }

    /// Integrates the observation's newest frame (odometry pose) into the
    /// map of what the drone has seen.
    fn see(&mut self, obs: &Observation, info: &StepInfo, radius: f32) {
        let Some(s) = &mut self.seen else { return };
        let (eye, yaw) = (info.drone.position, info.drone.yaw);
        let m = &mut s.memory;
        if std::mem::take(&mut s.fresh) {
            m.map.reset(eye.truncate());
        }
        m.geometry.width = obs.width;
        m.geometry.height = obs.height;
        let bbox = info.detection.as_ref().map(|d| &d.bbox);
        m.see(obs.latest(), bbox, eye, yaw, radius);
    }

    /// Each action's cost at the last [`Policy::act`] (the best plan that
    /// starts with it): the planner's dense labels. Lower is better.
    pub fn costs(&self) -> &[f32] {
        &self.costs
    }

    /// Rebuilds the world's geometry when the world changed.
    fn refresh_world(&mut self, truth: &Truth) {
        let stale = self
            .cache
            .as_ref()
            .is_none_or(|c| !Arc::ptr_eq(&c.world, &truth.world));
        if stale {
            let scene = Scene::new(&truth.world);
            let grid = scene.floor_plan(
                self.cfg.grid_resolution,
                truth.drone_radius + self.cfg.margin,
                self.cfg.min_height.min(0.6),
                self.cfg.max_height,
            );
            let opaque = scene.opaque_plan(self.cfg.grid_resolution, CHEST);
            self.cache = Some(WorldCache {
                world: Arc::clone(&truth.world),
                scene,
                grid,
                opaque,
            });
        }
    }

    /// Plans from the state in `truth` and `info`; fills `self.costs`.
    fn plan(&mut self, info: &StepInfo, truth: &Truth) {
        let cfg = self.cfg.clone();
        let person = info
            .person
            .map(|p| p.position)
            .unwrap_or(info.drone.position);
        let drone = Drone {
            position: truth.drone.pose.position,
            velocity: truth.drone.velocity,
            yaw: truth.drone.pose.yaw,
            yaw_rate: truth.drone.yaw_rate,
        };
        let horizon = cfg.horizon_steps as f32 * self.control_period;
        let speed_bound = 2.5;
        let reach = horizon * speed_bound + cfg.soft_clearance + truth.drone_radius + 0.5;
        self.refresh_world(truth);
        let mut near = std::mem::take(&mut self.near);
        let mut field = std::mem::take(&mut self.field);
        let mut costs = std::mem::take(&mut self.costs);
        let cache = self.cache.as_ref().expect("refreshed above");
        cache.scene.near(drone.position, reach, &mut near);
        let velocity = truth.person_velocity;
        let stop = walk_time(&cache.grid, person.truncate(), velocity, horizon);
        // The walked distance to a viewpoint of where the person will be
        // half-way through the plan, far enough to cover the plan's reach
        // from the drone's own cell.
        let target = person.truncate() + velocity * stop.min(horizon / 2.0);
        let mut sources = std::mem::take(&mut self.sources);
        viewpoints(&cache.grid, &cache.opaque, target, &cfg, &mut sources);
        let drone_cell = cache.grid.cell(drone.position.truncate());
        field.fill(&cache.grid, &sources, drone_cell, reach + 1.0);
        self.sources = sources;
        let ctx = Context {
            cfg: &cfg,
            scene: &cache.scene,
            grid: &cache.grid,
            field: &field,
            near: &near,
            start: drone.position,
            person,
            velocity,
            stop,
            radius: truth.drone_radius,
            flight: truth.flight,
            dt: self.control_period,
            half_fov_h: self.half_fov_h,
            half_fov_v: self.half_fov_v,
            seen: self.seen.as_ref().map(|s| &s.memory.map),
        };
        let last = self.last.map(|a| self.commands[a]);
        let h = cfg.horizon_steps;
        let mid = (cfg.first_steps + cfg.second_steps).min(h);
        let mut prefixes = std::mem::take(&mut self.prefixes);
        prefixes.clear();
        for (a0, c0) in self.commands.iter().enumerate() {
            let mut first = drone;
            let mut head = Rollout::default();
            ctx.fly(&mut first, c0, 0, cfg.first_steps, &mut head);
            let change = last.map_or(0.0, |l| command_change(&l, c0));
            let mut best = f32::INFINITY;
            for (a1, c1) in self.commands.iter().enumerate() {
                let (mut d, mut r) = (first, head);
                let smooth = cfg.w_smooth * (change + 0.3 * command_change(c0, c1));
                ctx.fly(&mut d, c1, cfg.first_steps, mid, &mut r);
                if cfg.beam > 0 && mid < h {
                    let score = r.cost + ctx.terminal(&d, &r) + smooth;
                    prefixes.push(Prefix {
                        score,
                        a0,
                        a1,
                        drone: d,
                        rollout: r,
                        smooth,
                    });
                }
                ctx.fly(&mut d, c1, mid, h, &mut r);
                best = best.min(r.cost + ctx.terminal(&d, &r) + smooth);
            }
            costs[a0] = best;
        }
        // The `beam` most promising prefixes at `mid` also try every third
        // action to the horizon (turn, then go round the corner, then follow).
        prefixes.sort_by(|a, b| a.score.total_cmp(&b.score));
        for p in prefixes.iter().take(cfg.beam) {
            let c1 = self.commands[p.a1];
            for c2 in &self.commands {
                let (mut d, mut r) = (p.drone, p.rollout);
                ctx.fly(&mut d, c2, mid, h, &mut r);
                let j = r.cost
                    + ctx.terminal(&d, &r)
                    + p.smooth
                    + cfg.w_smooth * 0.3 * command_change(&c1, c2);
                costs[p.a0] = costs[p.a0].min(j);
            }
        }
        self.prefixes = prefixes;
        self.near = near;
        self.field = field;
        self.costs = costs;
    }
}

/// The viewpoints of a person at `target`: free cells of `grid` within the
/// standoff ring (`standoff` +- `tolerance`, and up to 1 m past it at a
/// cost of the extra distance) with a clear sight line over `opaque`; the
/// cells round the person themselves when there is none.
fn viewpoints(
    grid: &Grid,
    opaque: &Grid,
    target: Vec2,
    cfg: &PlannerConfig,
    out: &mut Vec<(usize, f32)>,
) {
    out.clear();
    let (near, far) = (
        (cfg.standoff - cfg.tolerance).max(0.5),
        cfg.standoff + cfg.tolerance,
    );
    let reach = far + 1.0;
    let res = grid.resolution;
    let cells = |v: f32, n: usize| {
        let a = ((v - reach) / res).floor().max(0.0) as usize;
        let b = (((v + reach) / res).ceil() as usize).min(n);
        a..b
    };
    for j in cells(target.y, grid.ny) {
        for i in cells(target.x, grid.nx) {
            let c = j * grid.nx + i;
            let at = Vec2::new((i as f32 + 0.5) * res, (j as f32 + 0.5) * res);
            let r = (at - target).length();
            if !grid.free[c] || r < near || r > reach || !line_of_sight(opaque, at, target) {
                continue;
            }
            out.push((c, (r - far).max(0.0)));
        }
    }
    if out.is_empty() {
        if let Some(c) = grid.cell(target) {
            let (i, j) = ((c % grid.nx) as i64, (c / grid.nx) as i64);
            for dj in -2i64..=2 {
                for di in -2i64..=2 {
                    let (x, y) = (i + di, j + dj);
                    if x >= 0 && y >= 0 && (x as usize) < grid.nx && (y as usize) < grid.ny {
                        let d = ((di * di + dj * dj) as f32).sqrt() * res;
                        out.push((y as usize * grid.nx + x as usize, d));
                    }
                }
            }
        }
    }
}

/// How long (up to `horizon` s) the person can walk on at `velocity` before
/// the floor plan stops them.
fn walk_time(grid: &Grid, from: Vec2, velocity: Vec2, horizon: f32) -> f32 {
    let speed = velocity.length();
    if speed < 1e-3 {
        return horizon;
    }
    let step = grid.resolution * 0.5;
    let mut t = 0.0;
    while t < horizon {
        let next = t + step / speed;
        let p = from + velocity * next;
        if grid.cell(p).is_none_or(|c| !grid.free[c]) {
            return t;
        }
        t = next;
    }
    horizon
}

/// The squared, scaled difference of two commands.
fn command_change(a: &VelocityCommand, b: &VelocityCommand) -> f32 {
    let f = (a.forward - b.forward) / 2.0;
    let v = a.vertical - b.vertical;
    let y = (a.yaw_rate - b.yaw_rate) / 60f32.to_radians();
    f * f + v * v + y * y
}

/// A two-action plan flown to the middle of the horizon, to be extended
/// by a third action.
struct Prefix {
    score: f32,
    a0: usize,
    a1: usize,
    drone: Drone,
    rollout: Rollout,
    smooth: f32,
}

/// One plan's running score.
#[derive(Clone, Copy, Default)]
struct Rollout {
    cost: f32,
    collided: bool,
    /// A turn-back of the person would have hit it.
    exposed: bool,
}

/// What every candidate of one planning step shares.
struct Context<'a> {
    cfg: &'a PlannerConfig,
    scene: &'a Scene,
    grid: &'a Grid,
    field: &'a Field,
    near: &'a [Solid],
    /// The drone's position now.
    start: Vec3,
    /// The person's feet now, and their predicted walk.
    person: Vec3,
    velocity: Vec2,
    stop: f32,
    radius: f32,
    flight: skyfollow_sim::drone::FlightModel,
    dt: f32,
    half_fov_h: f32,
    half_fov_v: f32,
    /// What the drone has seen (with `w_unseen`).
    seen: Option<&'a SeenMap>,
}

/// The person's body for clearance: a vertical capsule over the feet.
const BODY_LOW: f32 = 0.2;
const BODY_HIGH: f32 = 1.55;
const BODY_RADIUS: f32 = 0.3;
/// Heights of the sight-line targets above the feet: chest and head.
const CHEST: f32 = 1.2;
const HEAD: f32 = 1.6;

impl Context<'_> {
    /// The predicted feet position at `t` seconds.
    fn person_at(&self, t: f32) -> Vec3 {
        self.person + (self.velocity * t.min(self.stop)).extend(0.0)
    }

    /// Flies `cmd` over control steps `from..to`, adding each step's cost.
    fn fly(&self, d: &mut Drone, cmd: &VelocityCommand, from: usize, to: usize, r: &mut Rollout) {
        let cfg = self.cfg;
        let sub = self.dt / cfg.substeps as f32;
        for k in from..to {
            let w = cfg.discount.powi(k as i32 + 1);
            if r.collided {
                r.cost += w * cfg.w_view;
                continue;
            }
            let t_end = (k + 1) as f32 * self.dt;
            for s in 0..cfg.substeps {
                d.step(cmd, &self.flight, sub);
                let t = k as f32 * self.dt + (s + 1) as f32 * sub;
                if self.clearance(d.position, t) < cfg.margin {
                    r.collided = true;
                    break;
                }
                if !r.exposed
                    && t <= cfg.turn_back_horizon
                    && self.turn_back_clearance(d.position, t) < cfg.margin
                {
                    r.exposed = true;
                    r.cost += w * cfg.w_turn_back;
                }
            }
            if r.collided {
                r.cost += w * (cfg.collision_cost + cfg.w_view);
                continue;
            }
            r.cost += w * self.step_cost(d, t_end, k + 1 == to || k % 2 == 1);
        }
    }

    /// The least clearance (beyond the drone's radius) to the world and to
    /// the person at `t`.
    fn clearance(&self, p: Vec3, t: f32) -> f32 {
        let world = self.scene.clearance(p, self.near);
        world.min(body_clearance(p, self.person_at(t))) - self.radius
    }

    /// The clearance to the person's body if they turned back at `t = 0.25`
    /// s and walked straight at where the drone is now, at `turn_back_speed`.
    fn turn_back_clearance(&self, p: Vec3, t: f32) -> f32 {
        let to = (self.start - self.person).truncate();
        let dir = to.normalize_or_zero();
        let walked = (self.cfg.turn_back_speed * (t - 0.25).max(0.0)).min(to.length());
        let q = self.person + (dir * walked).extend(0.0);
        body_clearance(p, q) - self.radius
    }

    /// The cost of being at `d` at time `t` (sight lines checked when
    /// `sight`).
    fn step_cost(&self, d: &Drone, t: f32, sight: bool) -> f32 {
        let cfg = self.cfg;
        let p = d.position;
        let q = self.person_at(t);
        let chest = q - Vec3::Z * CHEST;
        let to = chest - p;
        let horizontal = to.truncate().length();
        let bearing = wrap_angle(to.y.atan2(to.x) - d.yaw);
        let elevation = (-to.z).atan2(horizontal);
        let mut j = 0.0;
        let inside =
            bearing.abs() < self.half_fov_h * 0.9 && elevation.abs() < self.half_fov_v * 0.9;
        if !inside {
            j += cfg.w_view;
        } else {
            let b = bearing / self.half_fov_h;
            let e = elevation / self.half_fov_v;
            j += cfg.w_bearing * (b * b + 0.5 * e * e);
            if sight {
                let head = q - Vec3::Z * HEAD;
                if Scene::occluded(p, chest, self.near) && Scene::occluded(p, head, self.near) {
                    j += cfg.w_occlusion;
                }
            }
        }
        // Squared near the standoff, saturating 2 m beyond the tolerance: a
        // far person (round a wall) is the walked distance's business, and a
        // per-step term that kept growing would outweigh a collision.
        let off = ((horizontal - cfg.standoff).abs() - cfg.tolerance).clamp(0.0, 2.0);
        j += cfg.w_distance * off * off;
        let walking = self.velocity.length();
        if walking > 0.2 {
            let ahead = (p - q).truncate().dot(self.velocity / walking);
            if ahead > 0.0 && horizontal < cfg.standoff + 1.5 {
                j += cfg.w_front * (ahead / (cfg.standoff + 1.5)).min(1.0);
            }
        }
        let body = body_clearance(p, q) - self.radius;
        if body < cfg.personal_space {
            let s = 1.0 - body.max(0.0) / cfg.personal_space;
            j += cfg.w_personal * s * s;
        }
        let c = self.scene.clearance(p, self.near) - self.radius;
        if c < cfg.soft_clearance && cfg.soft_clearance > 0.0 {
            let s = 1.0 - c.max(0.0) / cfg.soft_clearance;
            j += cfg.w_clearance * s * s;
        }
        let h = -p.z;
        let dh = (cfg.min_height - h).max(h - cfg.max_height).max(0.0);
        j += cfg.w_height * dh * dh;
        let v = d.velocity.truncate();
        let speed = v.length();
        if cfg.w_blind > 0.0 && speed > 0.2 {
            let off = wrap_angle(v.y.atan2(v.x) - d.yaw).abs() - self.half_fov_h;
            if off > 0.0 {
                j += cfg.w_blind * speed * off / (std::f32::consts::PI - self.half_fov_h);
            }
        }
        if let Some(m) = self.seen {
            if !m.seen_free(p) {
                j += cfg.w_unseen;
            }
        }
        j
    }

    /// The cost-to-go at the plan's end: metres still to walk to a viewpoint
    /// of the person (the standoff ring, in sight).
    fn terminal(&self, d: &Drone, r: &Rollout) -> f32 {
        if r.collided {
            return 0.0;
        }
        let cfg = self.cfg;
        let w = cfg.discount.powi(cfg.horizon_steps as i32);
        // Off the free floor (hugging a wall) or out of the fill's reach:
        // twice the straight distance, worse than any walked one near by.
        let walked = self
            .field
            .at(self.grid, d.position.truncate())
            .unwrap_or_else(|| {
                let straight = (d.position - self.person_at(cfg.horizon_steps as f32 * self.dt))
                    .truncate()
                    .length();
                straight * 2.0 + 2.0
            });
        w * cfg.w_goal * walked
    }
}

/// The distance from `p` to the body of a person standing at `feet`.
fn body_clearance(p: Vec3, feet: Vec3) -> f32 {
    let up = |h: f32| feet - Vec3::Z * h;
    segment_distance(p, up(BODY_LOW), up(BODY_HIGH)) - BODY_RADIUS
}

/// Distance from `p` to the segment `a -> b`.
fn segment_distance(p: Vec3, a: Vec3, b: Vec3) -> f32 {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.length_squared().max(1e-12)).clamp(0.0, 1.0);
    (a + ab * t - p).length()
}

impl Policy for PlannerPolicy {
    fn name(&self) -> String {
        "planner".into()
    }
    fn reset(&mut self, _seed: u64) {
        self.last = None;
        if let Some(s) = &mut self.seen {
            s.fresh = true;
        }
    }
    /// Reads `info.truth` (privileged). Without it (a backend that knows no
    /// truth: the planner is refused there when built) it hovers.
    fn act(&mut self, obs: &Observation, info: &StepInfo) -> usize {
        let Some(truth) = info.truth.clone() else {
            return hover(&self.commands);
        };
        self.see(obs, info, truth.drone_radius);
        self.plan(info, &truth);
        let a = self
            .costs
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, _)| i)
            .unwrap_or(0);
        self.last = Some(a);
        a
    }
    fn action_costs(&self) -> Option<&[f32]> {
        Some(&self.costs)
    }
}
