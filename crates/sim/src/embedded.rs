//! [`EmbeddedSim`]: the embedded backend. A world, a walking person, a
//! velocity-controlled drone and a ray-cast camera, stepped at a fixed
//! physics rate; deterministic (same world, config, seed and commands give
//! bit-identical frames).

use crate::api::*;
use crate::camera::raycast::{Geom, SimdPath};
use crate::camera::{Camera, SceneItem, Tone};
use crate::config::SimConfig;
use crate::drone::{Drone, FlightModel};
use crate::figure::{Figure, FigureStyle};
use crate::geometry::{Shape, Sphere};
use crate::person::{self, Part, Person};
use crate::world::generate::generate_world;
use crate::world::{World, WorldSource, WorldsConfig};
use glam::{Vec2, Vec3};
use parry3d::math::Pose as PPose;
use parry3d::shape::SharedShape;
use std::sync::Arc;

/// A named thing in the scene with its segmentation id and pose (what
/// AirSim's `simListSceneObjects` / `simGetObjectPose` report).
#[derive(Clone, Debug, PartialEq)]
pub struct SceneObject {
    pub name: String,
    pub segmentation_id: u8,
    pub pose: Pose,
}

/// The embedded simulator backend.
pub struct EmbeddedSim {
    /// Shared with each frame's [`Truth`].
    world: Arc<World>,
    /// Generated worlds: where `reset(seed)` draws the episode's world from.
    source: Option<WorldsConfig>,
    /// The world seed of the world in place (generated worlds only).
    world_seed: Option<u64>,
    config: SimConfig,
    model: FlightModel,
    camera: Camera,
    /// Renders Scene and Segmentation when they are asked for at a size of
    /// their own ([`EmbeddedSim::set_image_size`]); none: `camera` does.
    image_camera: Option<Camera>,
    /// Floor, ceiling and boxes, then the person's parts (refreshed per capture).
    items: Vec<SceneItem>,
    static_items: usize,
    /// All static boxes as one parry compound (its BVH serves large worlds).
    compound: SharedShape,
    drone: Drone,
    person: Person,
    /// The person's horizontal velocity, smoothed over about 0.1 s.
    person_velocity: Vec2,
    landed: bool,
    command: VelocityCommand,
    collision: CollisionState,
    /// Physics steps since reset.
    steps: u64,
    /// Simulated time requested but not yet stepped (less than one step).
    debt: f64,
    /// Distance the drone may still move before the world or the person can
    /// touch it (conservative advancement: skips contact queries).
    world_margin: f32,
    person_margin: f32,
    /// How the person is drawn in the images (`sim.figure` unless set).
    figure_style: FigureStyle,
}

impl EmbeddedSim {
    /// A simulator for `world` with `config`; starts as after `reset(0)`.
    pub fn new(world: World, config: SimConfig) -> SimResult<EmbeddedSim> {
        config.validate().map_err(SimError::Backend)?;
        let spec = CameraSpec {
            width: config.width,
            height: config.height,
            fov_h: config.fov_deg.to_radians(),
        };
        let (items, static_items, compound) = static_scene(&world);
        let person = Person::new(&world, 0);
        let mut sim = EmbeddedSim {
            model: FlightModel::from_config(&config),
            camera: Camera::new(spec, config.max_range),
            image_camera: None,
            items,
            static_items,
            compound,
            drone: Drone::default(),
            person,
            person_velocity: Vec2::ZERO,
            landed: true,
            command: VelocityCommand::default(),
            collision: CollisionState::default(),
            steps: 0,
            debt: 0.0,
            world_margin: 0.0,
            person_margin: 0.0,
            figure_style: config.figure,
            world: Arc::new(world),
            source: None,
            world_seed: None,
            config,
        };
        sim.reset(0)?;
        Ok(sim)
    }

    /// A simulator whose worlds come from `source`: a generated source
    /// builds the world of each episode's seed at `reset`.
    pub fn from_source(source: WorldSource, config: SimConfig) -> SimResult<EmbeddedSim> {
        match source {
            WorldSource::Fixed(w) => EmbeddedSim::new(*w, config),
            WorldSource::Generated(worlds) => {
                let seed = worlds.world_seed(0);
                let w = generate_world(seed, &worlds.generator)
                    .map_err(|e| SimError::World(e.to_string()))?;
                let mut sim = EmbeddedSim::new(w, config)?;
                sim.source = Some(*worlds);
                sim.world_seed = Some(seed);
                Ok(sim)
            }
        }
    }

    /// Loads a world by name or path (or `generated`, with the default
    /// `[worlds]`) and builds a simulator with `config`.
    pub fn load(world: &str, config: SimConfig) -> SimResult<EmbeddedSim> {
        let source = WorldSource::from_spec(world, &WorldsConfig::default())
            .map_err(|e| SimError::World(e.to_string()))?;
        EmbeddedSim::from_source(source, config)
    }

    /// The world seed of the current world, for generated worlds.
    pub fn world_seed(&self) -> Option<u64> {
        self.world_seed
    }

    /// Puts `world` in place of the current one (the next `reset` places the
    /// person and the drone in it).
    fn set_world(&mut self, world: World) {
        let (items, static_items, compound) = static_scene(&world);
        self.items = items;
        self.static_items = static_items;
        self.compound = compound;
        self.person = Person::new(&world, 0);
        self.world = Arc::new(world);
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Simulated seconds since reset.
    pub fn time(&self) -> f64 {
        self.steps as f64 / self.config.physics_hz as f64
    }

    pub fn drone_state(&self) -> VehicleState {
        self.drone.state()
    }

    /// Whether the drone stands on the floor (after reset, before takeoff).
    pub fn landed(&self) -> bool {
        self.landed
    }

    pub fn collision(&self) -> CollisionState {
        self.collision
    }

    /// The person's feet position and heading.
    pub fn person_pose(&self) -> Pose {
        self.person.pose()
    }

    pub fn person_id(&self) -> u8 {
        self.world.person.segmentation_id
    }

    /// The person's body solids, NED: what collisions test against (the
    /// images draw [`EmbeddedSim::person_figure`], which reaches up to 0.28 m outside
    /// them at the swinging feet and hands).
    pub fn person_shapes(&self) -> [Shape; 6] {
        self.person.body().map(|(s, _)| s)
    }

    /// How the person is drawn in depth, segmentation and Scene images.
    pub fn figure_style(&self) -> FigureStyle {
        self.figure_style
    }

    /// Draws the person as `style` from the next capture on (the ladder of
    /// docs/detectors.md; [`FigureStyle::Capsules`] is the figure before
    /// issue 27). Dynamics and collisions do not depend on it.
    pub fn set_figure_style(&mut self, style: FigureStyle) {
        self.figure_style = style;
    }

    /// The figure the camera draws now, with the world's colours.
    pub fn person_figure(&self) -> Figure {
        let spec = &self.world.person;
        let mut f = self.person.figure(self.figure_style);
        f.palette = [
            spec.skin,
            spec.shirt,
            spec.trousers,
            person::HAIR,
            person::SHOES,
        ];
        f
    }

    /// The walking person (its gait phase and amplitude, for tests and tools).
    pub fn person(&self) -> &Person {
        &self.person
    }

    /// Moves the drone (teleport: velocity and yaw rate zeroed; only
    /// position and yaw are used). The drone counts as flying afterwards.
    pub fn set_drone_pose(&mut self, pose: Pose) {
        self.drone.position = pose.position;
        self.drone.yaw = pose.yaw;
        self.drone.stop();
        self.landed = false;
        self.world_margin = 0.0;
        self.person_margin = 0.0;
    }

    /// The command held from now on by [`EmbeddedSim::step_physics`].
    pub fn set_command(&mut self, command: VelocityCommand) {
        self.command = command;
    }

    pub fn command(&self) -> VelocityCommand {
        self.command
    }

    /// The SIMD path of the camera's ray caster.
    pub fn simd_path(&self) -> SimdPath {
        self.camera.path()
    }

    /// Forces the ray caster's SIMD path (benchmarks compare them).
    pub fn set_simd_path(&mut self, path: SimdPath) {
        self.camera.set_path(path);
        if let Some(c) = &mut self.image_camera {
            c.set_path(path);
        }
    }

    /// Renders the Scene and Segmentation images at `width x height` from
    /// now on, through a second camera at the same pose and horizontal field
    /// of view, while the depth images keep `[sim] width x height`: a
    /// detector can see the person in more pixels than the agent's depth
    /// observation needs (AirSim sets each image type's size in its
    /// settings). The size must keep the camera's aspect ratio (up to a
    /// pixel's rounding), so that a box normalised in one image covers the
    /// same view in the other. `None`, or the camera's own size: one camera
    /// renders every image, as before.
    pub fn set_image_size(&mut self, size: Option<(usize, usize)>) -> SimResult<()> {
        let spec = self.camera.spec;
        self.image_camera = match size {
            None => None,
            Some((w, h)) if (w, h) == (spec.width, spec.height) => None,
            Some((w, h)) => {
                check_image_size(w, h, spec.width, spec.height).map_err(SimError::Backend)?;
                let mut camera = Camera::new(
                    CameraSpec {
                        width: w,
                        height: h,
                        fov_h: spec.fov_h,
                    },
                    self.config.max_range,
                );
                camera.set_path(self.camera.path());
                Some(camera)
            }
        };
        Ok(())
    }

    /// The size Scene and Segmentation images are rendered at.
    pub fn image_size(&self) -> (usize, usize) {
        let spec = self.image_camera.as_ref().unwrap_or(&self.camera).spec;
        (spec.width, spec.height)
    }

    /// Named objects with ids and poses: the static objects, then `person`.
    pub fn scene_objects(&self) -> Vec<SceneObject> {
        let mut v: Vec<SceneObject> = self
            .world
            .objects
            .iter()
            .map(|o| SceneObject {
                name: o.name.clone(),
                segmentation_id: o.segmentation_id,
                pose: Pose {
                    position: o.center,
                    ..Pose::default()
                },
            })
            .collect();
        v.push(SceneObject {
            name: "person".into(),
            segmentation_id: self.person_id(),
            pose: self.person.pose(),
        });
        v
    }

    /// Advances time by `duration` seconds holding the current command
    /// (whole physics steps; a remainder carries over to the next call).
    pub fn step_physics(&mut self, duration: f64) {
        let dt = 1.0 / self.config.physics_hz as f64;
        self.debt += duration.max(0.0);
        while self.debt >= dt * (1.0 - 1e-6) {
            self.debt -= dt;
            self.substep(dt as f32);
        }
        if self.debt < 0.0 {
            self.debt = 0.0;
        }
    }

    /// Advances `duration` seconds (whole physics steps, as
    /// [`Self::step_physics`]) in the takeoff's kinematic climb towards world
    /// NED `target_z`: the steps `takeoff` takes, straight up at
    /// `takeoff_speed`, ending at rest at the target; once there (or after a
    /// collision) the drone holds still. `skyfollow serve --mavlink`'s
    /// vehicle takes off with it, so that it hovers where `eval` starts.
    pub fn climb_physics(&mut self, duration: f64, target_z: f32) {
        let dt = 1.0 / self.config.physics_hz as f64;
        self.command = VelocityCommand::default();
        self.debt += duration.max(0.0);
        while self.debt >= dt * (1.0 - 1e-6) {
            self.debt -= dt;
            if self.climbing(target_z) {
                self.climb_step(target_z);
                if !self.climbing(target_z) {
                    self.landed = false;
                    self.drone.velocity = Vec3::ZERO;
                }
            } else {
                self.substep(dt as f32);
            }
        }
        if self.debt < 0.0 {
            self.debt = 0.0;
        }
    }

    /// Whether the takeoff's climb to `target_z` goes on.
    fn climbing(&self, target_z: f32) -> bool {
        self.drone.position.z > target_z && !self.collision.has_collided
    }

    /// One physics step of the takeoff's kinematic climb.
    fn climb_step(&mut self, target_z: f32) {
        let dt = 1.0 / self.config.physics_hz;
        let climb = self.config.takeoff_speed * dt;
        // A kinematic climb: straight up at the takeoff speed.
        self.drone.position.z = (self.drone.position.z - climb).max(target_z);
        self.drone.velocity = Vec3::new(0.0, 0.0, -self.config.takeoff_speed);
        self.world_margin -= climb;
        self.person_margin -= climb;
        self.person_margin -= self.step_person(dt);
        self.steps += 1;
        // The floor is where it starts from: it does not count.
        self.landed = self.drone.position.z > -self.config.drone_radius - 0.02;
        self.check_world();
        self.check_person();
    }

    fn substep(&mut self, dt: f32) {
        let person_moved = self.step_person(dt);
        self.steps += 1;
        if self.collision.has_collided {
            return;
        }
        if self.landed {
            if self.command.vertical >= 0.0 {
                // On the floor, only a climb command lifts off.
                self.person_margin -= person_moved;
                self.check_person();
                return;
            }
            self.landed = false;
        }
        let from = self.drone.position;
        self.drone.step(&self.command, &self.model, dt);
        let moved = (self.drone.position - from).length();
        self.world_margin -= moved;
        self.person_margin -= moved + person_moved;
        self.check_world();
        self.check_person();
    }

    /// Walks the person for `dt`; returns an upper bound on how far any point
    /// of its body moved (used to skip contact queries safely).
    fn step_person(&mut self, dt: f32) -> f32 {
        let (xy, ground) = (self.person.xy, self.person.ground);
        self.person.step(&self.world, dt);
        // Smoothed over about 0.1 s: the step that reaches a waypoint does not
        // move the feet, and should not read as a stop.
        let v = (self.person.xy - xy) / dt;
        self.person_velocity += (v - self.person_velocity) * (dt / 0.1).min(1.0);
        (self.person.xy - xy).length()
            + (self.person.ground - ground).abs()
            + self.person.limb_speed_bound(&self.world) * dt
    }

    fn hit(&mut self, object_id: u8) {
        if !self.collision.has_collided {
            self.collision = CollisionState {
                has_collided: true,
                time: self.time(),
                object_id,
            };
        }
        self.drone.stop();
    }

    fn drone_ball(&self) -> (PPose, SharedShape) {
        Shape::Sphere(Sphere {
            center: self.drone.position,
            radius: self.config.drone_radius,
        })
        .to_parry()
    }

    fn check_world(&mut self) {
        if self.world_margin > 0.0 {
            return;
        }
        let r = self.config.drone_radius;
        let z = self.drone.position.z;
        let floor = if self.landed { f32::INFINITY } else { -z - r };
        let ceiling = z + self.world.size.z - r;
        let (bp, ball) = self.drone_ball();
        let boxes =
            parry3d::query::distance(&bp, ball.as_ref(), &PPose::IDENTITY, self.compound.as_ref())
                .map(|d| d.distance)
                .unwrap_or(0.0);
        let margin = floor.min(ceiling).min(boxes);
        if margin > 0.0 {
            self.world_margin = margin;
            return;
        }
        let id = if floor <= 0.0 {
            self.world.objects[self.world.floor].segmentation_id
        } else if ceiling <= 0.0 {
            self.world.objects[self.world.ceiling].segmentation_id
        } else {
            self.world
                .boxes
                .iter()
                .find(|b| {
                    let (p, s) = Shape::Box(b.shape).to_parry();
                    parry3d::query::intersection_test(&bp, ball.as_ref(), &p, s.as_ref())
                        .map(|i| i.intersecting)
                        .unwrap_or(false)
                })
                .map(|b| self.world.objects[b.object].segmentation_id)
                .unwrap_or(0)
        };
        self.hit(id);
    }

    fn check_person(&mut self) {
        if self.person_margin > 0.0 {
            return;
        }
        let (bp, ball) = self.drone_ball();
        let margin = self
            .person
            .body()
            .iter()
            .map(|(s, _)| {
                let (p, shape) = s.to_parry();
                parry3d::query::distance(&bp, ball.as_ref(), &p, shape.as_ref())
                    .map(|d| d.distance)
                    .unwrap_or(0.0)
            })
            .fold(f32::INFINITY, f32::min);
        if margin > 0.0 {
            self.person_margin = margin;
        } else {
            self.hit(self.world.person.segmentation_id);
        }
    }

    /// Where the drone starts for the person at `p`: behind them, on clear
    /// floor, with room to climb to the start altitude.
    fn spawn_point(&self, p: &Person) -> Option<Vec2> {
        let back = -Vec2::from_angle(p.yaw);
        let side = back.perp();
        let r = self.config.drone_radius + 0.1;
        let climb = self.config.start_altitude + self.config.drone_radius + 0.2;
        let mut d = self.config.spawn_distance;
        while d >= 1.0 {
            for lateral in [0.0, 0.5, -0.5, 1.0, -1.0] {
                let xy = p.xy + back * d + side * lateral;
                let inside = xy.x > r
                    && xy.y > r
                    && xy.x < self.world.size.x - r
                    && xy.y < self.world.size.y - r;
                if inside
                    && self.world.ground_height(xy.x, xy.y) == 0.0
                    && self.world.blocked(xy, xy, r, climb).is_none()
                    && self.world.boxes.iter().filter(|b| b.walkable).all(|b| {
                        // Keep clear of the stair too.
                        let grown = crate::geometry::BoxShape {
                            min: b.shape.min - Vec3::splat(r),
                            max: b.shape.max + Vec3::splat(r),
                        };
                        !grown.contains_xy(xy.x, xy.y)
                    })
                {
                    return Some(xy);
                }
            }
            d -= 0.5;
        }
        None
    }

    fn refresh_person_items(&mut self) {
        self.items.truncate(self.static_items);
        let spec = &self.world.person;
        let color = |part: Part| match part {
            Part::Skin => spec.skin,
            Part::Shirt => spec.shirt,
            Part::Trousers => spec.trousers,
            Part::Hair => person::HAIR,
            Part::Shoes => person::SHOES,
        };
        for ((shape, part), tone) in self.person.body().into_iter().zip(self.person.tones()) {
            self.items.push(SceneItem {
                geom: Geom::Solid(shape),
                seg: spec.segmentation_id,
                color: color(part),
                checker: 0.0,
                tone: tone.map(|t| Tone {
                    point: t.point,
                    normal: t.normal,
                    color: color(t.part),
                }),
            });
        }
    }

    /// Everything the camera sees right now, with segmentation ids and
    /// colours (static world, then the person's parts).
    pub fn scene_items(&mut self) -> &[SceneItem] {
        self.refresh_person_items();
        &self.items
    }
}

/// Checks that a `width x height` image keeps the aspect ratio of a
/// `camera_width x camera_height` camera, up to rounding one side to whole
/// pixels.
pub fn check_image_size(
    width: usize,
    height: usize,
    camera_width: usize,
    camera_height: usize,
) -> Result<(), String> {
    if width == 0
        || height == 0
        || width > crate::config::MAX_IMAGE_SIDE
        || height > crate::config::MAX_IMAGE_SIDE
    {
        return Err(format!(
            "image size {width}x{height}: expected 1 to {} pixels a side",
            crate::config::MAX_IMAGE_SIDE
        ));
    }
    let (w, h) = (width as f64, height as f64);
    let aspect = camera_width as f64 / camera_height as f64;
    // Either side within a pixel of what the other side and the aspect give.
    if (h - w / aspect).abs() > 1.0 && (w - h * aspect).abs() > 1.0 {
        return Err(format!(
            "image size {width}x{height} does not keep the camera's aspect ratio \
             ({camera_width}x{camera_height}): a detector's box would not cover the same \
             view in the depth image; use for example {width}x{}",
            (w / aspect).round().max(1.0)
        ));
    }
    Ok(())
}

/// The camera's static items (floor, ceiling, boxes) and the boxes as one
/// parry compound (its BVH serves large worlds).
fn static_scene(world: &World) -> (Vec<SceneItem>, usize, SharedShape) {
    let mut items = Vec::new();
    let mat = |o: usize| &world.materials[world.objects[o].material];
    for (o, z) in [(world.floor, 0.0), (world.ceiling, -world.size.z)] {
        let m = mat(o);
        items.push(SceneItem {
            geom: Geom::Plane { z },
            seg: world.objects[o].segmentation_id,
            color: m.color,
            checker: m.checker,
            tone: None,
        });
    }
    for b in &world.boxes {
        let m = mat(b.object);
        items.push(SceneItem {
            geom: Geom::Solid(Shape::Box(b.shape)),
            seg: world.objects[b.object].segmentation_id,
            color: m.color,
            checker: m.checker,
            tone: None,
        });
    }
    let static_items = items.len();
    let compound = SharedShape::compound(
        world
            .boxes
            .iter()
            .map(|b| Shape::Box(b.shape).to_parry())
            .collect(),
    );
    (items, static_items, compound)
}

impl Simulator for EmbeddedSim {
    fn reset(&mut self, seed: u64) -> SimResult<()> {
        if let Some(worlds) = &self.source {
            let ws = worlds.world_seed(seed);
            if self.world_seed != Some(ws) {
                let world = generate_world(ws, &worlds.generator)
                    .map_err(|e| SimError::World(e.to_string()))?;
                self.set_world(world);
                self.world_seed = Some(ws);
            }
        }
        // A person start with a clear spawn point behind it; seeds whose
        // first draw has none move on deterministically.
        for attempt in 0..64u64 {
            let person = Person::new(
                &self.world,
                seed.wrapping_add(attempt.wrapping_mul(0x9e37_79b9_7f4a_7c15)),
            );
            if let Some(xy) = self.spawn_point(&person) {
                let to = person.xy - xy;
                self.drone = Drone {
                    position: xy.extend(-self.config.drone_radius),
                    velocity: Vec3::ZERO,
                    yaw: to.y.atan2(to.x),
                    yaw_rate: 0.0,
                };
                self.person = person;
                self.person_velocity = Vec2::ZERO;
                self.landed = true;
                self.command = VelocityCommand::default();
                self.collision = CollisionState::default();
                self.steps = 0;
                self.debt = 0.0;
                self.world_margin = 0.0;
                self.person_margin = 0.0;
                return Ok(());
            }
        }
        Err(SimError::World(format!(
            "world `{}`: found no clear floor behind the person to place the drone (spawn_distance {} m)",
            self.world.source, self.config.spawn_distance
        )))
    }

    fn takeoff(&mut self) -> SimResult<()> {
        if !self.landed || self.collision.has_collided {
            return Ok(());
        }
        let target = -self.config.start_altitude;
        self.command = VelocityCommand::default();
        self.landed = false;
        while self.climbing(target) {
            self.climb_step(target);
        }
        self.landed = false;
        self.drone.velocity = Vec3::ZERO;
        Ok(())
    }

    fn apply(&mut self, command: VelocityCommand, duration: f32) -> SimResult<()> {
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(SimError::Backend(format!(
                "apply: duration must be >= 0 seconds, got {duration}"
            )));
        }
        self.set_command(command);
        self.step_physics(duration as f64);
        Ok(())
    }

    fn capture(&mut self, requests: &[ImageType]) -> SimResult<Frame> {
        let mut frame = Frame {
            time: self.time(),
            camera: Some(self.camera.spec),
            vehicle: self.drone.state(),
            collision: self.collision,
            person: Some(self.person.pose()),
            person_id: Some(self.world.person.segmentation_id),
            truth: Some(Truth {
                world: Arc::clone(&self.world),
                flight: self.model,
                drone_radius: self.config.drone_radius,
                drone: self.drone.state(),
                person_velocity: self.person_velocity,
            }),
            ..Frame::default()
        };
        if requests.is_empty() {
            return Ok(frame);
        }
        self.refresh_person_items();
        let (origin, yaw) = (self.drone.position, self.drone.yaw);
        // The analytic figure is cast over the static world per pixel; the
        // capsules (the old figure) go through the SIMD caster.
        let figure = self.figure_style.analytic().then(|| self.person_figure());
        let traced = match figure {
            Some(_) => &self.items[..self.static_items],
            None => &self.items[..],
        };
        let person_item = self.static_items as u16;
        let is_image = |r: &ImageType| matches!(r, ImageType::Scene | ImageType::Segmentation);
        let image_camera = match &mut self.image_camera {
            Some(c) if requests.iter().any(is_image) => {
                c.trace(traced, origin, yaw);
                if let Some(f) = &figure {
                    c.overlay_figure(f, person_item);
                }
                Some(&*c)
            }
            _ => None,
        };
        if image_camera.is_none() || !requests.iter().all(is_image) {
            self.camera.trace(traced, origin, yaw);
            if let Some(f) = &figure {
                self.camera.overlay_figure(f, person_item);
            }
        }
        let images = image_camera.unwrap_or(&self.camera);
        for r in requests {
            match r {
                ImageType::DepthPerspective => {
                    frame.depth_perspective = Some(self.camera.depth_perspective())
                }
                ImageType::DepthPlanar => frame.depth_planar = Some(self.camera.depth_planar()),
                ImageType::Segmentation => {
                    frame.segmentation = Some(images.segmentation(&self.items))
                }
                ImageType::Scene => {
                    frame.scene = Some(images.scene(&self.items, &self.world.light))
                }
            }
        }
        Ok(frame)
    }

    fn camera(&self) -> CameraSpec {
        self.camera.spec
    }

    fn has_truth(&self) -> bool {
        true
    }
}
