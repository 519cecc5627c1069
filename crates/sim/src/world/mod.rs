//! Worlds: the static geometry, materials, the person's looks and route,
//! loaded from TOML data files (`worlds/*.toml` at the repository root).
//!
//! A world is addressed by the name of a built-in (`simple`, `hallway`,
//! `tiny`, embedded in the binary so it runs from any directory) or by the
//! path of a file. Loading validates every value and reports the file, the
//! key and what was expected.

pub mod file;
pub mod generate;
mod source;

use crate::geometry::{BoxShape, Capsule, Shape};
pub use file::WorldFile;
use file::{BoxFile, StairFile};
pub use generate::{generate, GenerateError, GeneratorConfig};
use glam::{Vec2, Vec3};
pub use source::{WorldSource, WorldsConfig, GENERATED};
use std::collections::BTreeMap;
use std::path::Path;

/// The built-in worlds: name and file text.
pub const BUILTIN: &[(&str, &str)] = &[
    ("simple", include_str!("../../../../worlds/simple.toml")),
    ("hallway", include_str!("../../../../worlds/hallway.toml")),
    ("tiny", include_str!("../../../../worlds/tiny.toml")),
];

/// Why a world could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("world `{0}` is neither a built-in world ({1}) nor a readable file: {2}")]
    NotFound(String, String, String),
    #[error("world file `{file}`: {detail}")]
    Parse { file: String, detail: String },
    #[error("world file `{file}`: key `{key}`: expected {expected}")]
    Invalid {
        file: String,
        key: String,
        expected: String,
    },
    #[error(transparent)]
    Generate(#[from] GenerateError),
}

/// A named colour.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    pub color: [u8; 3],
    /// Checkerboard square side, metres; 0 = plain.
    pub checker: f32,
}

/// A named thing in the world with its own segmentation id.
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    pub name: String,
    pub segmentation_id: u8,
    pub material: usize,
    /// Centre of the object's bounding box, NED.
    pub center: Vec3,
}

/// One static box and the object it belongs to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldBox {
    pub shape: BoxShape,
    /// Index into [`World::objects`].
    pub object: usize,
    /// Stair steps and platforms: the person walks on them.
    pub walkable: bool,
}

/// How the person goes through the waypoints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RouteMode {
    /// After the last waypoint, back to the first.
    Loop,
    /// At each end, turn back.
    PingPong,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Route {
    pub mode: RouteMode,
    /// `[x, y]` on the floor plan.
    pub waypoints: Vec<Vec2>,
}

/// The person's looks and walking behaviour (see `worlds/*.toml`).
#[derive(Clone, Debug, PartialEq)]
pub struct PersonSpec {
    pub segmentation_id: u8,
    pub speed: [f32; 2],
    pub pause_probability: f32,
    pub pause_duration: [f32; 2],
    pub detour: f32,
    /// Radians per second.
    pub turn_rate: f32,
    pub shirt: [u8; 3],
    pub trousers: [u8; 3],
    pub skin: [u8; 3],
}

/// Directional light for the Scene image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Unit direction the light travels, NED.
    pub direction: Vec3,
    pub ambient: f32,
}

/// The largest room side, metres. Everything in a world lies inside its
/// room, so this bounds every extent: what the top-down map rasterises
/// (4 px/m at least: 4,000 px a side), what the route check sweeps, and the
/// f32 precision of positions (about 0.1 mm at 1 km).
pub const MAX_ROOM_SIZE: f32 = 1000.0;

/// Half-width of the person's body seen from above, metres: what the route
/// must keep clear of walls besides the detour.
pub const PERSON_RADIUS: f32 = 0.3;

/// A validated world, in NED metres: floor at `z = 0`, ceiling at
/// `z = -size.z`, the room's interior spanning `[0, size.x] x [0, size.y]`.
#[derive(Clone, Debug, PartialEq)]
pub struct World {
    pub name: String,
    pub description: String,
    /// Where it came from: `builtin:NAME` or the file's path.
    pub source: String,
    /// Room length (x), width (y), height, metres.
    pub size: Vec3,
    pub materials: Vec<Material>,
    /// Floor, ceiling, walls, then the file's boxes and stairs in order.
    pub objects: Vec<Object>,
    pub boxes: Vec<WorldBox>,
    /// Index of the floor and ceiling in `objects`.
    pub floor: usize,
    pub ceiling: usize,
    pub person: PersonSpec,
    pub route: Route,
    pub light: Light,
}

impl World {
    /// Loads a built-in world by name, or a world file by path.
    pub fn load(spec: &str) -> Result<World, WorldError> {
        if let Some((name, text)) = BUILTIN.iter().find(|(n, _)| *n == spec) {
            return World::from_toml(text, &format!("builtin:{name}"));
        }
        match std::fs::read_to_string(Path::new(spec)) {
            Ok(text) => World::from_toml(&text, spec),
            Err(e) => Err(WorldError::NotFound(
                spec.to_string(),
                BUILTIN
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
                e.to_string(),
            )),
        }
    }

    /// Parses and validates a world file's text; `source` names it in errors.
    pub fn from_toml(text: &str, source: &str) -> Result<World, WorldError> {
        let file: WorldFile = toml::from_str(text).map_err(|e| WorldError::Parse {
            file: source.to_string(),
            detail: e.to_string(),
        })?;
        World::from_file(file, source)
    }

    /// Validates an already parsed (or generated) world file; `source` names
    /// it in errors.
    pub fn from_file(file: WorldFile, source: &str) -> Result<World, WorldError> {
        Builder {
            source: source.to_string(),
        }
        .build(file)
    }

    /// Height of the walkable surface (stair steps, platform, else floor)
    /// under `(x, y)`, positive metres above the floor.
    pub fn ground_height(&self, x: f32, y: f32) -> f32 {
        self.boxes
            .iter()
            .filter(|b| b.walkable && b.shape.contains_xy(x, y))
            .map(|b| -b.shape.min.z)
            .fold(0.0, f32::max)
    }

    /// The object with segmentation id `id`.
    pub fn object_by_id(&self, id: u8) -> Option<&Object> {
        self.objects.iter().find(|o| o.segmentation_id == id)
    }

    /// Whether a vertical capsule of `radius` standing on the floor at `xy`
    /// (up to `height`) touches any non-walkable box. Used to validate routes
    /// and spawn points.
    pub fn blocked(&self, a: Vec2, b: Vec2, radius: f32, height: f32) -> Option<&Object> {
        let z = -height * 0.5;
        let swept = Shape::Capsule(Capsule {
            a: a.extend(z),
            b: b.extend(z),
            radius,
        });
        let (p1, s1) = swept.to_parry();
        self.boxes.iter().filter(|wb| !wb.walkable).find_map(|wb| {
            if wb.shape.min.z > 0.0 || wb.shape.max.z < -height {
                return None;
            }
            // Extrude the footprint over the capsule's height range so the
            // test is the exact horizontal clearance.
            let mut tall = wb.shape;
            tall.min.z = z - radius - 1.0;
            tall.max.z = z + radius + 1.0;
            let (p2, s2) = Shape::Box(tall).to_parry();
            let hit = parry3d::query::intersection_test(&p1, s1.as_ref(), &p2, s2.as_ref())
                .map(|i| i.intersecting)
                .unwrap_or(true);
            hit.then(|| &self.objects[wb.object])
        })
    }
}

struct Builder {
    source: String,
}

/// The room's validated size and wall thickness, for the bounds checks.
struct Room {
    size: Vec3,
    wall: f32,
}

impl Room {
    /// The footprint's corners with the walls: `[-wall, size + wall]`.
    fn outer_min(&self) -> Vec2 {
        Vec2::splat(-self.wall)
    }
    fn outer_max(&self) -> Vec2 {
        self.size.truncate() + self.wall
    }
}

impl Builder {
    fn err(&self, key: impl Into<String>, expected: impl Into<String>) -> WorldError {
        WorldError::Invalid {
            file: self.source.clone(),
            key: key.into(),
            expected: expected.into(),
        }
    }

    fn positive(&self, key: &str, v: f32) -> Result<f32, WorldError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("a positive number of metres, got {v}")))
        }
    }

    fn range(&self, key: &str, r: [f32; 2], lo: f32, hi: f32) -> Result<[f32; 2], WorldError> {
        if r.iter().all(|v| v.is_finite() && *v >= lo && *v <= hi) && r[0] <= r[1] {
            Ok(r)
        } else {
            Err(self.err(
                key,
                format!("[min, max] with {lo} <= min <= max <= {hi}, got {r:?}"),
            ))
        }
    }

    fn at_most(&self, key: &str, v: f32, most: f32, what: &str) -> Result<f32, WorldError> {
        let v = self.positive(key, v)?;
        if v <= most {
            Ok(v)
        } else {
            // To the millimetre: sums of f32 metres print as 24.599998.
            let most = (most * 1000.0).round() / 1000.0;
            Err(self.err(key, format!("at most {most} m ({what}), got {v}")))
        }
    }

    /// Checks that the footprint `[lo, hi]` of `key` lies inside the room,
    /// walls included.
    fn inside(&self, key: &str, lo: Vec2, hi: Vec2, room: &Room) -> Result<(), WorldError> {
        let (min, max) = (room.outer_min(), room.outer_max());
        if lo.cmpge(min).all() && hi.cmple(max).all() {
            Ok(())
        } else {
            Err(self.err(
                key,
                format!(
                    "a footprint inside the room, walls included (x from {} to {}, y from {} to {} m), got x from {} to {}, y from {} to {}",
                    min.x, max.x, min.y, max.y, lo.x, hi.x, lo.y, hi.y
                ),
            ))
        }
    }

    fn build(self, f: WorldFile) -> Result<World, WorldError> {
        let [len, wid, hei] = f.room.size;
        let most = MAX_ROOM_SIZE;
        let size = Vec3::new(
            self.at_most("room.size[0]", len, most, "the largest room")?,
            self.at_most("room.size[1]", wid, most, "the largest room")?,
            self.at_most("room.size[2]", hei, most, "the largest room")?,
        );
        let t = self.at_most(
            "room.wall_thickness",
            f.room.wall_thickness,
            most,
            "the largest room",
        )?;
        let room = Room { size, wall: t };

        let mut materials = Vec::new();
        let mut material_index = BTreeMap::new();
        for (name, m) in &f.materials {
            if !(m.checker.is_finite() && m.checker >= 0.0) {
                return Err(self.err(
                    format!("materials.{name}.checker"),
                    "a square side >= 0 metres",
                ));
            }
            material_index.insert(name.clone(), materials.len());
            materials.push(Material {
                name: name.clone(),
                color: m.color,
                checker: m.checker,
            });
        }
        let material = |key: &str, name: &str| -> Result<usize, WorldError> {
            material_index.get(name).copied().ok_or_else(|| {
                let known: Vec<&str> = material_index.keys().map(String::as_str).collect();
                self.err(
                    key,
                    format!(
                        "the name of a material in [materials] ({}), got \"{name}\"",
                        known.join(", ")
                    ),
                )
            })
        };

        let mut objects = Vec::new();
        let mut boxes = Vec::new();
        let floor_m = material("room.floor_material", &f.room.floor_material)?;
        let ceil_m = material("room.ceiling_material", &f.room.ceiling_material)?;
        let wall_m = material("room.wall_material", &f.room.wall_material)?;
        let mid = Vec3::new(size.x / 2.0, size.y / 2.0, 0.0);
        objects.push(Object {
            name: "floor".into(),
            segmentation_id: 1,
            material: floor_m,
            center: mid,
        });
        objects.push(Object {
            name: "ceiling".into(),
            segmentation_id: 2,
            material: ceil_m,
            center: mid.with_z(-size.z),
        });
        objects.push(Object {
            name: "walls".into(),
            segmentation_id: 3,
            material: wall_m,
            center: mid.with_z(-size.z / 2.0),
        });
        let top = -size.z;
        for (min, max) in [
            (Vec3::new(-t, -t, top), Vec3::new(0.0, size.y + t, 0.0)),
            (
                Vec3::new(size.x, -t, top),
                Vec3::new(size.x + t, size.y + t, 0.0),
            ),
            (Vec3::new(0.0, -t, top), Vec3::new(size.x, 0.0, 0.0)),
            (
                Vec3::new(0.0, size.y, top),
                Vec3::new(size.x, size.y + t, 0.0),
            ),
        ] {
            boxes.push(WorldBox {
                shape: BoxShape { min, max },
                object: 2,
                walkable: false,
            });
        }

        let mut next_id = 4u16;
        let mut take_id = |explicit: Option<u8>| -> u8 {
            match explicit {
                Some(id) => id,
                None => {
                    let id = next_id.min(255) as u8;
                    next_id += 1;
                    id
                }
            }
        };
        for (i, b) in f.boxes.iter().enumerate() {
            let shape = self.box_shape(i, b, &room)?;
            let m = material(&format!("box[{i}].material"), &b.material)?;
            let id = take_id(b.id);
            boxes.push(WorldBox {
                shape,
                object: objects.len(),
                walkable: false,
            });
            objects.push(Object {
                name: b.name.clone(),
                segmentation_id: id,
                material: m,
                center: shape.center(),
            });
        }
        for (i, s) in f.stairs.iter().enumerate() {
            let m = material(&format!("stair[{i}].material"), &s.material)?;
            let parts = self.stair_boxes(i, s, &room)?;
            let obj = objects.len();
            let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
            for p in &parts {
                lo = lo.min(p.min);
                hi = hi.max(p.max);
                boxes.push(WorldBox {
                    shape: *p,
                    object: obj,
                    walkable: true,
                });
            }
            let id = take_id(s.id);
            objects.push(Object {
                name: s.name.clone(),
                segmentation_id: id,
                material: m,
                center: (lo + hi) * 0.5,
            });
        }

        let p = &f.person;
        let person = PersonSpec {
            segmentation_id: p.segmentation_id,
            speed: self.range("person.speed", p.speed, 0.1, 5.0)?,
            pause_probability: self.range(
                "person.pause_probability",
                [p.pause_probability; 2],
                0.0,
                1.0,
            )?[0],
            pause_duration: self.range("person.pause_duration", p.pause_duration, 0.0, 60.0)?,
            detour: self.range("person.detour", [p.detour; 2], 0.0, 5.0)?[0],
            turn_rate: self.range("person.turn_rate_deg", [p.turn_rate_deg; 2], 10.0, 1000.0)?[0]
                .to_radians(),
            shirt: p.shirt,
            trousers: p.trousers,
            skin: p.skin,
        };

        // Segmentation ids: unique, non-zero, not the person's.
        let mut seen = BTreeMap::new();
        if person.segmentation_id == 0 {
            return Err(self.err(
                "person.segmentation_id",
                "an id from 1 to 255 (0 means no object)",
            ));
        }
        seen.insert(person.segmentation_id, "person".to_string());
        for o in &objects {
            if o.segmentation_id == 0 {
                return Err(self.err(
                    format!("id of `{}`", o.name),
                    "an id from 1 to 255 (0 means no object)",
                ));
            }
            if let Some(other) = seen.insert(o.segmentation_id, o.name.clone()) {
                return Err(self.err(
                    format!("id of `{}`", o.name),
                    format!(
                        "a segmentation id not already used, but {} is `{other}`'s",
                        o.segmentation_id
                    ),
                ));
            }
        }

        let mode = match f.route.mode.as_str() {
            "loop" => RouteMode::Loop,
            "ping-pong" => RouteMode::PingPong,
            other => {
                return Err(self.err(
                    "route.mode",
                    format!("\"loop\" or \"ping-pong\", got \"{other}\""),
                ))
            }
        };
        if f.route.waypoints.len() < 2 {
            return Err(self.err(
                "route.waypoints",
                format!("at least 2 waypoints, got {}", f.route.waypoints.len()),
            ));
        }
        let waypoints: Vec<Vec2> = f.route.waypoints.iter().map(|w| Vec2::from(*w)).collect();

        let l = f.light.direction;
        let direction = Vec3::from(l);
        if !(direction.is_finite() && direction.length() > 1e-6) {
            return Err(self.err(
                "light.direction",
                format!("a non-zero direction, got {l:?}"),
            ));
        }
        let light = Light {
            direction: direction.normalize(),
            ambient: self.range("light.ambient", [f.light.ambient; 2], 0.0, 1.0)?[0],
        };

        let world = World {
            name: f.name,
            description: f.description,
            source: self.source.clone(),
            size,
            materials,
            objects,
            boxes,
            floor: 0,
            ceiling: 1,
            person,
            route: Route { mode, waypoints },
            light,
        };
        self.check_route(&world)?;
        Ok(world)
    }

    fn box_shape(&self, i: usize, b: &BoxFile, room: &Room) -> Result<BoxShape, WorldError> {
        let key = |k: &str| format!("box[{i}] (`{}`).{k}", b.name);
        let outer = room.outer_max() - room.outer_min();
        for (j, v) in b.size.iter().enumerate() {
            let (most, what) = match j {
                0 => (outer.x, "the room's length, walls included"),
                1 => (outer.y, "the room's width, walls included"),
                _ => (MAX_ROOM_SIZE, "the largest room"),
            };
            self.at_most(&key(&format!("size[{j}]")), *v, most, what)?;
        }
        if !(b.elevation.is_finite() && (0.0..=MAX_ROOM_SIZE).contains(&b.elevation)) {
            return Err(self.err(
                key("elevation"),
                format!(
                    "a height from 0 to {MAX_ROOM_SIZE} metres, got {}",
                    b.elevation
                ),
            ));
        }
        if !b.center.iter().all(|v| v.is_finite()) {
            return Err(self.err(key("center"), "finite [x, y] metres"));
        }
        let c = Vec2::from(b.center);
        let h = Vec2::new(b.size[0], b.size[1]) * 0.5;
        self.inside(&key("center"), c - h, c + h, room)?;
        Ok(BoxShape {
            min: (c - h).extend(-(b.elevation + b.size[2])),
            max: (c + h).extend(-b.elevation),
        })
    }

    fn stair_boxes(
        &self,
        i: usize,
        s: &StairFile,
        room: &Room,
    ) -> Result<Vec<BoxShape>, WorldError> {
        let key = |k: &str| format!("stair[{i}] (`{}`).{k}", s.name);
        let outer = room.outer_max() - room.outer_min();
        let across = outer.max_element();
        for (k, v, most, what) in [
            (
                "width",
                s.width,
                across,
                "the room's larger side, walls included",
            ),
            ("rise", s.rise, MAX_ROOM_SIZE, "the largest room"),
            (
                "run",
                s.run,
                across,
                "the room's larger side, walls included",
            ),
            (
                "platform",
                s.platform,
                across,
                "the room's larger side, walls included",
            ),
        ] {
            self.at_most(&key(k), v, most, what)?;
        }
        if !s.start.iter().all(|v| v.is_finite()) {
            return Err(self.err(key("start"), "finite [x, y] metres"));
        }
        if s.steps == 0 || s.steps > 100 {
            return Err(self.err(
                key("steps"),
                format!("a step count from 1 to 100, got {}", s.steps),
            ));
        }
        let (axis, sign) = match s.direction.as_str() {
            "+x" => (0, 1.0),
            "-x" => (0, -1.0),
            "+y" => (1, 1.0),
            "-y" => (1, -1.0),
            other => {
                return Err(self.err(
                    key("direction"),
                    format!("\"+x\", \"-x\", \"+y\" or \"-y\", got \"{other}\""),
                ))
            }
        };
        let n = s.steps as f32;
        // (start, end) along the climbing axis from the first edge, and height.
        let mut spans = Vec::new();
        for k in 0..s.steps {
            let k = k as f32;
            spans.push((k * s.run, (k + 1.0) * s.run, (k + 1.0) * s.rise));
        }
        let top_end = n * s.run + s.platform;
        spans.push((n * s.run, top_end, n * s.rise));
        for k in 0..s.steps {
            let k = k as f32;
            spans.push((
                top_end + k * s.run,
                top_end + (k + 1.0) * s.run,
                (n - k) * s.rise,
            ));
        }
        let start = Vec2::from(s.start);
        let parts: Vec<BoxShape> = spans
            .into_iter()
            .map(|(u0, u1, h)| {
                let (a, b) = (sign * u0, sign * u1);
                let (lo_u, hi_u) = (a.min(b), a.max(b));
                let half_w = s.width / 2.0;
                let (lo, hi) = if axis == 0 {
                    (
                        Vec2::new(start.x + lo_u, start.y - half_w),
                        Vec2::new(start.x + hi_u, start.y + half_w),
                    )
                } else {
                    (
                        Vec2::new(start.x - half_w, start.y + lo_u),
                        Vec2::new(start.x + half_w, start.y + hi_u),
                    )
                };
                BoxShape {
                    min: lo.extend(-h),
                    max: hi.extend(0.0),
                }
            })
            .collect();
        let lo = parts
            .iter()
            .fold(Vec2::INFINITY, |m, p| m.min(p.min.truncate()));
        let hi = parts
            .iter()
            .fold(Vec2::NEG_INFINITY, |m, p| m.max(p.max.truncate()));
        self.inside(&key("start"), lo, hi, room)?;
        Ok(parts)
    }

    /// Every route segment keeps the person's radius plus the detour clear
    /// of walls and pillars.
    fn check_route(&self, w: &World) -> Result<(), WorldError> {
        let clearance = PERSON_RADIUS + w.person.detour;
        let pts = &w.route.waypoints;
        let n = pts.len();
        let segments = match w.route.mode {
            RouteMode::Loop => n,
            RouteMode::PingPong => n - 1,
        };
        for (i, p) in pts.iter().enumerate() {
            let inside = p.cmpge(Vec2::ZERO).all() && p.cmple(w.size.truncate()).all();
            if !(p.is_finite() && inside) {
                return Err(self.err(
                    format!("route.waypoints[{i}]"),
                    format!(
                        "[x, y] metres inside the room (x from 0 to {}, y from 0 to {}), got {p}",
                        w.size.x, w.size.y
                    ),
                ));
            }
        }
        for i in 0..segments {
            let (a, b) = (pts[i], pts[(i + 1) % n]);
            if let Some(o) = w.blocked(a, b, clearance, 1.8) {
                return Err(self.err(
                    format!("route.waypoints[{i}..{}]", (i + 1) % n),
                    format!(
                        "a path keeping {clearance:.2} m (person radius {PERSON_RADIUS} + detour {}) clear of obstacles, \
                         but {a} -> {b} comes closer to `{}`",
                        w.person.detour, o.name
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_worlds_load_and_have_their_parts() {
        let simple = World::load("simple").unwrap();
        assert!(simple.objects.iter().any(|o| o.name == "middle_wall"));
        assert!(
            simple.boxes.iter().any(|b| b.walkable),
            "the stair's boxes are walkable"
        );
        assert_eq!(simple.route.mode, RouteMode::Loop);
        let hallway = World::load("hallway").unwrap();
        assert_eq!(hallway.route.mode, RouteMode::PingPong);
        assert!(hallway.size.x >= 35.0 && hallway.size.y <= 4.0);
        World::load("tiny").unwrap();
    }

    #[test]
    fn stair_heights_rise_to_platform_and_fall() {
        let w = World::load("simple").unwrap();
        // simple's stair starts at x = 8.8, y = 11, 0.35 m runs, 0.17 m rises.
        assert_eq!(w.ground_height(8.0, 11.0), 0.0);
        assert!((w.ground_height(8.9, 11.0) - 0.17).abs() < 1e-6);
        assert!((w.ground_height(9.6, 11.0) - 0.51).abs() < 1e-6);
        assert!((w.ground_height(12.0, 11.0) - 0.68).abs() < 1e-6);
        assert!((w.ground_height(15.1, 11.0) - 0.17).abs() < 1e-6);
        assert_eq!(w.ground_height(15.3, 11.0), 0.0);
    }

    /// Checks that loading `text` as `bad.toml` fails, naming every one of
    /// `words`.
    fn assert_refused(text: &str, words: &[&str]) {
        let e = World::from_toml(text, "bad.toml").unwrap_err().to_string();
        assert!(words.iter().all(|w| e.contains(w)), "{e}");
    }

    #[test]
    fn unknown_key_names_file_and_key() {
        let text = BUILTIN[2].1.replace("[room]", "[room]\nsizee = 3");
        assert_refused(&text, &["bad.toml", "sizee"]);
    }

    #[test]
    fn bad_values_name_key_and_expectation() {
        let tiny = BUILTIN[2].1;
        assert_refused(
            &tiny.replace("size = [12.0, 3.0, 3.0]", "size = [12.0, -3.0, 3.0]"),
            &["bad.toml", "room.size[1]", "positive"],
        );
        assert_refused(
            &tiny.replace("material = \"protrusion\"", "material = \"glass\""),
            &["box[0].material", "glass"],
        );
        assert_refused(
            &tiny.replace("mode = \"ping-pong\"", "mode = \"zigzag\""),
            &["route.mode", "zigzag"],
        );
        // A route through the protrusion.
        assert_refused(
            &tiny.replace("[[2.0, 1.5], [10.5, 1.5]]", "[[2.0, 0.9], [10.5, 0.9]]"),
            &["route.waypoints", "protrusion"],
        );
        assert_refused(
            &tiny.replace("[person]", "[person]\nspeed = [2.0, 1.0]"),
            &["person.speed"],
        );
    }

    #[test]
    fn missing_world_lists_builtins() {
        let e = World::load("no/such/world.toml").unwrap_err().to_string();
        assert!(
            e.contains("no/such/world.toml") && e.contains("simple, hallway, tiny"),
            "{e}"
        );
    }
}
