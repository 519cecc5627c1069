//! The world generator: `generate(seed, &config)` draws a world file (the
//! same [`WorldFile`] the loader parses, so it writes out as TOML and loads
//! back) from a seed. Layouts: open rooms with loop or ping-pong routes,
//! offices of staggered partitions, straight, L, U and S corridors, ring
//! corridors; then a stair on the route, partitions, pillars, desks, low
//! furniture, wall protrusions and overhead beams; random materials, the
//! person's speed and clothes, and the light. Every draw comes from the
//! seed (ChaCha8), so a seed is a world.
//!
//! Routes are valid by construction (every obstacle keeps the route's
//! clearance, see [`plan`]); the loader still validates each world, and a
//! world it refused would be retried from a derived seed, deterministically.

mod config;
mod layouts;
mod plan;

pub use config::{GeneratorConfig, HEADROOM, LAYOUTS, MAX_COUNT};

use super::file::{
    BoxFile, LightFile, MaterialFile, PersonFile, RoomFile, RouteFile, StairFile, WorldFile,
};
use super::{World, PERSON_RADIUS};
use glam::Vec2;
use layouts::uniform;
use plan::{Kind, Mode, Plan};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

/// Why no world came out.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    #[error("bad value for `{key}`: {got}: expected {expected}")]
    Config {
        key: String,
        expected: String,
        got: String,
    },
    #[error("world seed {seed}: the loader refused {attempts} generated worlds (a generator bug): {last}")]
    NoValidWorld {
        seed: u64,
        attempts: u32,
        last: String,
    },
}

impl GenerateError {
    /// The same error with `prefix.` before the key (a run config's
    /// `worlds.generator.`).
    pub fn in_table(self, prefix: &str) -> GenerateError {
        match self {
            GenerateError::Config { key, expected, got } => GenerateError::Config {
                key: format!("{prefix}.{key}"),
                expected,
                got,
            },
            e => e,
        }
    }
}

/// Attempts per seed before giving up (only a generator bug exhausts them).
const ATTEMPTS: u32 = 8;

/// The world of `seed`: validated by the loader, identical for the same
/// seed and config on every run.
pub fn generate(seed: u64, cfg: &GeneratorConfig) -> Result<WorldFile, GenerateError> {
    generate_both(seed, cfg).map(|(file, _)| file)
}

/// The loader's [`World`] of [`generate`]'s file (what the simulator builds
/// per episode).
pub fn generate_world(seed: u64, cfg: &GeneratorConfig) -> Result<World, GenerateError> {
    generate_both(seed, cfg).map(|(_, world)| world)
}

fn generate_both(seed: u64, cfg: &GeneratorConfig) -> Result<(WorldFile, World), GenerateError> {
    cfg.validate()?;
    let mut last = String::new();
    for attempt in 0..ATTEMPTS {
        let file = draw(seed, attempt, cfg);
        match World::from_file(file.clone(), &source_name(seed)) {
            Ok(world) => return Ok((file, world)),
            Err(e) => last = e.to_string(),
        }
    }
    Err(GenerateError::NoValidWorld {
        seed,
        attempts: ATTEMPTS,
        last,
    })
}

/// How a generated world names its source in errors and reports.
pub fn source_name(seed: u64) -> String {
    format!("generated:{seed}")
}

/// The layout (one of [`config::LAYOUTS`]) a generated world file was drawn
/// from, read back from its description; `None` for another world file.
pub fn layout_of(file: &WorldFile) -> Option<&str> {
    let rest = file.description.strip_prefix("generated world ")?;
    rest.split_once(": ")?.1.split_whitespace().next()
}

/// One attempt's world: a pure function of `(seed, attempt, cfg)`.
pub(crate) fn draw(seed: u64, attempt: u32, cfg: &GeneratorConfig) -> WorldFile {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(attempt as u64);
    let detour = uniform(&mut rng, cfg.detour);
    let clearance = PERSON_RADIUS + detour + cfg.clearance_margin;
    let layout = &cfg.layouts[rng.gen_range(0..cfg.layouts.len())];
    let plan = layouts::draw(layout, &mut rng, cfg, clearance);
    let wall_thickness = uniform(&mut rng, cfg.wall_thickness);
    let style = Style::draw(&mut rng, cfg);
    let person = style.person(&mut rng, cfg, detour);
    to_file(seed, &plan, wall_thickness, style, person)
}

/// Colours of one world, the light and the floor's pattern.
struct Style {
    colors: BTreeMap<&'static str, [u8; 3]>,
    checker: f32,
    light: LightFile,
}

fn hsv(rng: &mut ChaCha8Rng, s: [f32; 2], v: [f32; 2]) -> [u8; 3] {
    let h = rng.gen_range(0.0f32..6.0);
    let (s, v) = (uniform(rng, s), uniform(rng, v));
    let c = v * s;
    let x = c * (1.0 - (h % 2.0 - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r, g, b].map(|k| ((k + m) * 255.0).round().clamp(0.0, 255.0) as u8)
}

/// Skin tones the person is drawn with.
const SKIN: [[u8; 3]; 6] = [
    [255, 220, 190],
    [235, 190, 155],
    [210, 160, 120],
    [175, 120, 85],
    [130, 90, 60],
    [90, 60, 40],
];

impl Style {
    fn draw(rng: &mut ChaCha8Rng, cfg: &GeneratorConfig) -> Style {
        let mut colors = BTreeMap::new();
        colors.insert("floor", hsv(rng, [0.05, 0.4], [0.3, 0.65]));
        colors.insert("wall", hsv(rng, [0.0, 0.3], [0.6, 0.92]));
        colors.insert("ceiling", hsv(rng, [0.0, 0.1], [0.8, 0.96]));
        // Every kind is drawn whether used or not, so a world's colours do
        // not shift with what it happens to contain.
        for kind in [
            Kind::Partition,
            Kind::Pillar,
            Kind::Desk,
            Kind::Furniture,
            Kind::Protrusion,
            Kind::Beam,
        ] {
            colors.insert(kind.name(), hsv(rng, [0.15, 0.7], [0.3, 0.85]));
        }
        colors.insert("stair", hsv(rng, [0.15, 0.6], [0.35, 0.8]));
        let checker = if rng.gen_bool(cfg.checker_probability as f64) {
            uniform(rng, cfg.checker)
        } else {
            0.0
        };
        let el = uniform(rng, cfg.light_elevation_deg).to_radians();
        let az = rng.gen_range(0.0f32..std::f32::consts::TAU);
        let light = LightFile {
            direction: [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()].map(round3),
            ambient: round3(uniform(rng, cfg.light_ambient)),
        };
        Style {
            colors,
            checker: round3(checker),
            light,
        }
    }

    fn person(&self, rng: &mut ChaCha8Rng, cfg: &GeneratorConfig, detour: f32) -> PersonFile {
        let mut speed = [
            uniform(rng, cfg.person_speed),
            uniform(rng, cfg.person_speed),
        ];
        speed.sort_by(f32::total_cmp);
        PersonFile {
            segmentation_id: 200,
            speed: speed.map(round3),
            pause_probability: round3(uniform(rng, cfg.pause_probability)),
            pause_duration: [0.5, round3(uniform(rng, [0.8, 2.5]))],
            detour: round3(detour),
            turn_rate_deg: round3(uniform(rng, [90.0, 150.0])),
            shirt: hsv(rng, [0.45, 1.0], [0.45, 1.0]),
            trousers: hsv(rng, [0.1, 0.6], [0.12, 0.5]),
            skin: SKIN[rng.gen_range(0..SKIN.len())],
        }
    }
}

/// Millimetres: keeps the written file short. Footprints are rounded
/// outwards-safe by the clearance margin (>= 5 cm), detours downwards.
fn round3(v: f32) -> f32 {
    (v * 1000.0).round() / 1000.0
}

fn xy(p: Vec2) -> [f32; 2] {
    [round3(p.x), round3(p.y)]
}

fn to_file(
    seed: u64,
    plan: &Plan,
    wall_thickness: f32,
    style: Style,
    person: PersonFile,
) -> WorldFile {
    let mut used = vec!["floor", "wall", "ceiling"];
    let mut counts: BTreeMap<Kind, usize> = BTreeMap::new();
    let mut boxes = Vec::new();
    for s in &plan.solids {
        let n = counts.entry(s.kind).or_default();
        *n += 1;
        let material = if s.kind == Kind::Block {
            "wall"
        } else {
            s.kind.name()
        };
        if !used.contains(&material) {
            used.push(material);
        }
        boxes.push(BoxFile {
            name: format!("{}_{n}", s.kind.name()),
            center: xy(s.rect.center()),
            size: [
                round3(s.rect.size().x),
                round3(s.rect.size().y),
                round3(s.height),
            ],
            elevation: round3(s.elevation),
            material: material.to_string(),
            id: None,
        });
    }
    let stairs: Vec<StairFile> = plan
        .stairs
        .iter()
        .enumerate()
        .map(|(i, st)| StairFile {
            name: format!("stair_{}", i + 1),
            start: xy(st.start),
            direction: format!(
                "{}{}",
                if st.sign > 0.0 { "+" } else { "-" },
                ["x", "y"][st.axis]
            ),
            width: round3(st.width),
            steps: st.steps,
            rise: round3(st.rise),
            run: round3(st.run),
            platform: round3(st.platform),
            material: "stair".into(),
            id: None,
        })
        .collect();
    if !stairs.is_empty() {
        used.push("stair");
    }
    let materials = used
        .iter()
        .map(|&m| {
            let checker = if m == "floor" { style.checker } else { 0.0 };
            (
                m.to_string(),
                MaterialFile {
                    color: style.colors[m],
                    checker,
                },
            )
        })
        .collect();
    let mode = match plan.mode {
        Mode::Loop => "loop",
        Mode::PingPong => "ping-pong",
    };
    let contents: Vec<String> = counts
        .iter()
        .filter(|(k, _)| **k != Kind::Block)
        .map(|(k, n)| {
            format!(
                "{n} {}{}",
                k.name().replace('_', " "),
                if *n > 1 { "s" } else { "" }
            )
        })
        .chain((!stairs.is_empty()).then(|| "a stair".to_string()))
        .collect();
    let size = plan.size;
    WorldFile {
        name: format!("generated-{seed}"),
        description: format!(
            "generated world {seed}: {} {:.1} x {:.1} x {:.1} m{}{}; {mode} route of {} waypoints",
            plan.layout,
            size.x,
            size.y,
            size.z,
            if contents.is_empty() { "" } else { ", " },
            contents.join(", "),
            plan.route.len()
        ),
        room: RoomFile {
            size: [round3(size.x), round3(size.y), round3(size.z)],
            wall_thickness: round3(wall_thickness),
            floor_material: "floor".into(),
            wall_material: "wall".into(),
            ceiling_material: "ceiling".into(),
        },
        materials,
        boxes,
        stairs,
        person,
        route: RouteFile {
            mode: mode.into(),
            waypoints: plan.route.iter().map(|p| xy(*p)).collect(),
        },
        light: style.light,
    }
}

/// The world file as TOML, with a comment saying where it came from.
/// Floats are written as their shortest decimal (what the file means), not
/// as the f64 expansion of an f32.
pub fn to_toml(file: &WorldFile, header: &str) -> String {
    let mut value = toml::Value::try_from(file).expect("a WorldFile always serialises");
    tidy_floats(&mut value);
    let body = toml::to_string(&value).expect("a toml::Value always serialises");
    let mut out = String::new();
    for line in header.lines() {
        out += &format!("# {line}\n");
    }
    out + "\n" + &body
}

fn tidy_floats(v: &mut toml::Value) {
    match v {
        toml::Value::Float(f) => {
            // Every float of a WorldFile is an f32: its shortest form.
            *f = (*f as f32).to_string().parse().unwrap_or(*f);
        }
        toml::Value::Array(a) => a.iter_mut().for_each(tidy_floats),
        toml::Value::Table(t) => t.iter_mut().for_each(|(_, x)| tidy_floats(x)),
        _ => {}
    }
}

#[cfg(test)]
mod tests;
