//! The world file's schema: what a user writes in `worlds/*.toml`.
//!
//! Every table rejects unknown keys, so a typo is an error naming the key
//! rather than a silently ignored setting. Heights here are positive metres
//! above the floor; [`super::World`] converts them to NED. The structs also
//! serialise, so the world generator writes the format the loader reads.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WorldFile {
    /// The name the world is addressed by (`--world NAME`).
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub room: RoomFile,
    /// Named materials; objects refer to them by name.
    pub materials: BTreeMap<String, MaterialFile>,
    #[serde(default, rename = "box", skip_serializing_if = "Vec::is_empty")]
    pub boxes: Vec<BoxFile>,
    #[serde(default, rename = "stair", skip_serializing_if = "Vec::is_empty")]
    pub stairs: Vec<StairFile>,
    pub person: PersonFile,
    pub route: RouteFile,
    #[serde(default)]
    pub light: LightFile,
}

/// The enclosing room: floor at height 0, four walls, a ceiling. Its interior
/// spans `x in [0, length]`, `y in [0, width]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RoomFile {
    /// `[length (x), width (y), height]`, metres, all positive.
    pub size: [f32; 3],
    /// Thickness of the four walls, metres (default 0.3).
    #[serde(default = "default_wall_thickness")]
    pub wall_thickness: f32,
    /// Default `"floor"`.
    #[serde(default = "default_floor_material")]
    pub floor_material: String,
    /// Default `"wall"`.
    #[serde(default = "default_wall_material")]
    pub wall_material: String,
    /// Default `"ceiling"`.
    #[serde(default = "default_ceiling_material")]
    pub ceiling_material: String,
}

fn default_wall_thickness() -> f32 {
    0.3
}
fn default_floor_material() -> String {
    "floor".into()
}
fn default_wall_material() -> String {
    "wall".into()
}
fn default_ceiling_material() -> String {
    "ceiling".into()
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialFile {
    /// Base colour, RGB 0-255.
    pub color: [u8; 3],
    /// Side of a checkerboard pattern, metres (0 = plain, the default). Helps
    /// a viewer read the floor's perspective.
    #[serde(default)]
    pub checker: f32,
}

/// An axis-aligned box: a wall, a pillar, a protrusion, a cabinet.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BoxFile {
    pub name: String,
    /// Footprint centre `[x, y]`, metres.
    pub center: [f32; 2],
    /// `[x, y, height]`, metres, all positive.
    pub size: [f32; 3],
    /// Height of the box's bottom above the floor (default 0).
    #[serde(default)]
    pub elevation: f32,
    pub material: String,
    /// Segmentation id (1-255); by default the next free id in file order.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub id: Option<u8>,
}

/// A stair: `steps` steps up, a platform, `steps` steps down, along one axis.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StairFile {
    pub name: String,
    /// Centre of the first step's front edge, `[x, y]`.
    pub start: [f32; 2],
    /// The axis it climbs along: `"+x"`, `"-x"`, `"+y"` or `"-y"`.
    pub direction: String,
    /// Across the climbing axis, metres.
    pub width: f32,
    pub steps: u32,
    /// Height of one step, metres.
    pub rise: f32,
    /// Depth of one step, metres.
    pub run: f32,
    /// Length of the top platform, metres.
    pub platform: f32,
    pub material: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub id: Option<u8>,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PersonFile {
    /// Segmentation id of every body part (default 200).
    #[serde(default = "default_person_id")]
    pub segmentation_id: u8,
    /// Walking speed range `[min, max]`, m/s; each episode draws one (default
    /// `[1.0, 1.4]`).
    #[serde(default = "default_speed")]
    pub speed: [f32; 2],
    /// Probability of pausing at each waypoint (default 0.15).
    #[serde(default = "default_pause_probability")]
    pub pause_probability: f32,
    /// Pause length range, seconds (default `[0.5, 2.0]`).
    #[serde(default = "default_pause_duration")]
    pub pause_duration: [f32; 2],
    /// Largest sideways offset of a waypoint per lap, metres (default 0.3).
    /// The loader checks the route keeps this much clearance from walls.
    #[serde(default = "default_detour")]
    pub detour: f32,
    /// Largest turn rate, degrees per second (default 120).
    #[serde(default = "default_turn_rate")]
    pub turn_rate_deg: f32,
    /// Clothes and skin colours, RGB.
    #[serde(default = "default_shirt")]
    pub shirt: [u8; 3],
    #[serde(default = "default_trousers")]
    pub trousers: [u8; 3],
    #[serde(default = "default_skin")]
    pub skin: [u8; 3],
}

fn default_person_id() -> u8 {
    200
}
fn default_speed() -> [f32; 2] {
    [1.0, 1.4]
}
fn default_pause_probability() -> f32 {
    0.15
}
fn default_pause_duration() -> [f32; 2] {
    [0.5, 2.0]
}
fn default_detour() -> f32 {
    0.3
}
fn default_turn_rate() -> f32 {
    120.0
}
fn default_shirt() -> [u8; 3] {
    [210, 40, 40]
}
fn default_trousers() -> [u8; 3] {
    [40, 60, 150]
}
fn default_skin() -> [u8; 3] {
    [225, 185, 150]
}

#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RouteFile {
    /// `"loop"` (back to the first waypoint) or `"ping-pong"` (turn back at
    /// each end).
    pub mode: String,
    /// `[x, y]` waypoints, at least two.
    pub waypoints: Vec<[f32; 2]>,
}

/// Directional light for the Scene image.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LightFile {
    /// Direction the light travels, NED (default `[0.3, 0.5, 1.0]`: down and
    /// slightly to the south-east).
    #[serde(default = "default_light_direction")]
    pub direction: [f32; 3],
    /// Fraction of the colour lit without the light (default 0.45).
    #[serde(default = "default_ambient")]
    pub ambient: f32,
}

impl Default for LightFile {
    fn default() -> Self {
        Self {
            direction: default_light_direction(),
            ambient: default_ambient(),
        }
    }
}

fn default_light_direction() -> [f32; 3] {
    [0.3, 0.5, 1.0]
}
fn default_ambient() -> f32 {
    0.45
}
