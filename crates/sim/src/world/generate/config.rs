//! [`GeneratorConfig`]: the ranges the world generator draws from. Its
//! `Default` is the one place the defaults live (`configs/defaults.toml`'s
//! `[worlds.generator]` repeats them for the reader; a test keeps the two
//! equal). Ranges are `[min, max]`, inclusive.

use super::GenerateError;
use crate::person::HEIGHT as PERSON_HEIGHT;
use crate::world::PERSON_RADIUS;
use serde::{Deserialize, Serialize};

/// The layouts the generator knows, as written in `layouts`.
pub const LAYOUTS: &[&str] = &[
    "room",
    "office",
    "corridor",
    "l-corridor",
    "u-corridor",
    "s-corridor",
    "ring",
];

/// Headroom the drone needs above the person's head, metres: the smallest
/// room has space for a 1.75 m person and a drone flying just over them.
pub const HEADROOM: f32 = 0.45;

/// The world generator's ranges (TOML table `[worlds.generator]` of a run
/// config, or a file of its own for `skyfollow worlds generate --generator`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeneratorConfig {
    /// Layouts drawn from, uniformly: `room` (open room, loop or ping-pong
    /// route), `office` (staggered partitions, the route snakes through
    /// their gaps), `corridor` (straight), `l-corridor`, `u-corridor`,
    /// `s-corridor` (corridors with bends, ping-pong routes) and `ring` (a
    /// corridor around a block, loop route).
    pub layouts: Vec<String>,
    /// Rooms and offices: length, width and height ranges, metres.
    pub room_length: [f32; 2],
    pub room_width: [f32; 2],
    pub room_height: [f32; 2],
    /// Corridors: free width, length of the long legs, height, metres.
    pub corridor_width: [f32; 2],
    pub corridor_length: [f32; 2],
    pub corridor_height: [f32; 2],
    /// Thickness of the wall blocks between a U, S or ring corridor's legs,
    /// metres.
    pub inner_wall: [f32; 2],
    /// Thickness of the outer walls, metres.
    pub wall_thickness: [f32; 2],
    /// Counts per world (each placement that finds no free spot is skipped):
    /// free-standing partitions in rooms, staggered partitions in offices
    /// (fewer if the room is too short), pillars, desks, low furniture
    /// (cabinets, benches), wall protrusions, overhead beams.
    pub partitions: [u32; 2],
    pub office_partitions: [u32; 2],
    pub pillars: [u32; 2],
    pub desks: [u32; 2],
    pub low_furniture: [u32; 2],
    pub protrusions: [u32; 2],
    pub beams: [u32; 2],
    /// Probability that a world has a stair on its route (up, a platform,
    /// down), and the stair's steps, rise, run and platform ranges.
    pub stair_probability: f32,
    pub stair_steps: [u32; 2],
    pub stair_rise: [f32; 2],
    pub stair_run: [f32; 2],
    pub stair_platform: [f32; 2],
    /// Probability that an open room's route is a loop (else ping-pong, which
    /// turns back at both ends); and the waypoint count of ping-pong routes
    /// in open rooms.
    pub loop_probability: f32,
    pub waypoints: [u32; 2],
    /// Free space kept between the person's swept path (its radius plus the
    /// detour) and any obstacle, metres: room for the drone beside them.
    pub clearance_margin: f32,
    /// The person: each world draws its own walking-speed range (m/s) from
    /// `person_speed`, a pause probability and a detour (m) from theirs.
    pub person_speed: [f32; 2],
    pub pause_probability: [f32; 2],
    pub detour: [f32; 2],
    /// Probability of a checkered floor, and the checker square's side (m).
    pub checker_probability: f32,
    pub checker: [f32; 2],
    /// The light: ambient fraction, and the angle of the light's direction
    /// below the horizon (90: straight down), degrees; its azimuth is drawn
    /// uniformly.
    pub light_ambient: [f32; 2],
    pub light_elevation_deg: [f32; 2],
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        Self {
            layouts: LAYOUTS.iter().map(|s| s.to_string()).collect(),
            room_length: [10.0, 26.0],
            room_width: [7.0, 16.0],
            room_height: [2.8, 5.0],
            corridor_width: [2.4, 4.0],
            corridor_length: [14.0, 34.0],
            corridor_height: [2.6, 3.6],
            inner_wall: [0.3, 2.5],
            wall_thickness: [0.2, 0.4],
            partitions: [0, 3],
            office_partitions: [2, 4],
            pillars: [0, 5],
            desks: [0, 6],
            low_furniture: [0, 5],
            protrusions: [1, 6],
            beams: [0, 2],
            stair_probability: 0.35,
            stair_steps: [2, 5],
            stair_rise: [0.12, 0.18],
            stair_run: [0.28, 0.4],
            stair_platform: [1.0, 3.0],
            loop_probability: 0.5,
            waypoints: [2, 5],
            clearance_margin: 0.3,
            person_speed: [0.8, 1.6],
            pause_probability: [0.0, 0.25],
            detour: [0.0, 0.3],
            checker_probability: 0.7,
            checker: [0.5, 1.5],
            light_ambient: [0.3, 0.6],
            light_elevation_deg: [35.0, 90.0],
        }
    }
}

/// Largest count of any one kind of obstacle: keeps every world within the
/// 255 segmentation ids with room for the walls, stairs and the person (200).
pub const MAX_COUNT: u32 = 16;

fn bad(key: &str, expected: impl Into<String>, got: impl std::fmt::Debug) -> GenerateError {
    GenerateError::Config {
        key: key.to_string(),
        expected: expected.into(),
        got: format!("{got:?}"),
    }
}

fn range(key: &str, r: [f32; 2], lo: f32, hi: f32) -> Result<(), GenerateError> {
    if r.iter().all(|v| v.is_finite() && *v >= lo && *v <= hi) && r[0] <= r[1] {
        Ok(())
    } else {
        Err(bad(
            key,
            format!("[min, max] with {lo} <= min <= max <= {hi}"),
            r,
        ))
    }
}

fn count(key: &str, r: [u32; 2], lo: u32, hi: u32) -> Result<(), GenerateError> {
    if r[0] >= lo && r[0] <= r[1] && r[1] <= hi {
        Ok(())
    } else {
        Err(bad(
            key,
            format!("[min, max] counts with {lo} <= min <= max <= {hi}"),
            r,
        ))
    }
}

fn probability(key: &str, p: f32) -> Result<(), GenerateError> {
    if p.is_finite() && (0.0..=1.0).contains(&p) {
        Ok(())
    } else {
        Err(bad(key, "a probability from 0 to 1", p))
    }
}

impl GeneratorConfig {
    /// The clearance every route keeps from obstacles at the largest detour:
    /// what the narrowest corridor must fit on each side of its centre line.
    pub fn max_clearance(&self) -> f32 {
        PERSON_RADIUS + self.detour[1] + self.clearance_margin
    }

    /// Checks every range, then that the smallest room and corridor still
    /// fit the person's route and the drone. Errors name the key.
    pub fn validate(&self) -> Result<(), GenerateError> {
        if self.layouts.is_empty() {
            return Err(bad(
                "layouts",
                format!("at least one of {}", LAYOUTS.join(", ")),
                &self.layouts,
            ));
        }
        for (i, l) in self.layouts.iter().enumerate() {
            if !LAYOUTS.contains(&l.as_str()) {
                return Err(bad(
                    &format!("layouts[{i}]"),
                    format!("one of {}", LAYOUTS.join(", ")),
                    l,
                ));
            }
        }
        for (key, r, lo, hi) in [
            ("room_length", self.room_length, 0.0, 100.0),
            ("room_width", self.room_width, 0.0, 100.0),
            ("room_height", self.room_height, 0.0, 20.0),
            ("corridor_width", self.corridor_width, 0.0, 20.0),
            ("corridor_length", self.corridor_length, 0.0, 100.0),
            ("corridor_height", self.corridor_height, 0.0, 20.0),
            ("inner_wall", self.inner_wall, 0.05, 10.0),
            ("wall_thickness", self.wall_thickness, 0.05, 2.0),
            ("stair_rise", self.stair_rise, 0.03, 0.3),
            ("stair_run", self.stair_run, 0.15, 1.0),
            ("stair_platform", self.stair_platform, 0.3, 10.0),
            ("person_speed", self.person_speed, 0.1, 5.0),
            ("pause_probability", self.pause_probability, 0.0, 1.0),
            ("detour", self.detour, 0.0, 1.0),
            ("checker", self.checker, 0.05, 10.0),
            ("light_ambient", self.light_ambient, 0.0, 1.0),
            ("light_elevation_deg", self.light_elevation_deg, 5.0, 90.0),
        ] {
            range(key, r, lo, hi)?;
        }
        for (key, r, lo) in [
            ("partitions", self.partitions, 0),
            ("office_partitions", self.office_partitions, 1),
            ("pillars", self.pillars, 0),
            ("desks", self.desks, 0),
            ("low_furniture", self.low_furniture, 0),
            ("protrusions", self.protrusions, 0),
            ("beams", self.beams, 0),
            ("stair_steps", self.stair_steps, 1),
        ] {
            count(key, r, lo, MAX_COUNT)?;
        }
        count("waypoints", self.waypoints, 2, MAX_COUNT)?;
        for (key, p) in [
            ("stair_probability", self.stair_probability),
            ("loop_probability", self.loop_probability),
            ("checker_probability", self.checker_probability),
        ] {
            probability(key, p)?;
        }
        if !(self.clearance_margin.is_finite() && (0.05..=2.0).contains(&self.clearance_margin)) {
            return Err(bad(
                "clearance_margin",
                "metres from 0.05 to 2 (a positive margin keeps every generated route valid)",
                self.clearance_margin,
            ));
        }

        // The impossible rooms: sizes the route or the drone cannot fit.
        let c = self.max_clearance();
        let why = format!(
            "(person radius {PERSON_RADIUS} + largest detour {} + clearance_margin {} = {c:.2} m each side)",
            self.detour[1], self.clearance_margin
        );
        let need_height = PERSON_HEIGHT + HEADROOM;
        let height_why =
            format!("the person ({PERSON_HEIGHT} m) and the drone above them need that");
        for (key, r, need, reason) in [
            (
                "corridor_width",
                self.corridor_width,
                2.0 * c + 0.2,
                format!("the person's route needs that {why}"),
            ),
            (
                "room_width",
                self.room_width,
                (4.0 * c + 1.2).max(5.0),
                format!("a loop route around an obstacle needs that {why}"),
            ),
            (
                "room_length",
                self.room_length,
                (4.0 * c + 2.8).max(8.0),
                format!("an office's bays need that {why}"),
            ),
            (
                "corridor_length",
                self.corridor_length,
                8.0,
                "a ping-pong leg the drone can follow needs that".to_string(),
            ),
            (
                "room_height",
                self.room_height,
                need_height,
                height_why.clone(),
            ),
            (
                "corridor_height",
                self.corridor_height,
                need_height,
                height_why,
            ),
        ] {
            if r[0] < need {
                return Err(bad(
                    key,
                    format!("a smallest size of at least {need:.2} m, {reason}"),
                    r,
                ));
            }
        }
        Ok(())
    }
}
