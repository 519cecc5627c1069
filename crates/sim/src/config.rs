//! `[sim]`: the embedded simulator's settings. Every field has a default, so
//! an empty table (or none) is valid; unknown keys are errors.

use serde::{Deserialize, Serialize};

/// The largest camera image side, pixels: a 4096x4096 depth image is 64 MiB
/// of floats, and every capture renders one or more of them.
pub const MAX_IMAGE_SIDE: usize = 4096;

/// The embedded simulator's settings (TOML table `[sim]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Physics steps per second (default 100). Commands are held and
    /// integrated at this fixed rate whatever the caller's durations.
    pub physics_hz: f32,
    /// Camera image width in pixels (default 84).
    pub width: usize,
    /// Camera image height in pixels (default 84).
    pub height: usize,
    /// Horizontal field of view, degrees (default 90, AirSim's).
    pub fov_deg: f32,
    /// Depth reported where a ray hits nothing within range, metres (default
    /// 100). Both depth images saturate at this value.
    pub max_range: f32,
    /// Altitude `takeoff()` climbs to, metres above the floor (default 1.5).
    pub start_altitude: f32,
    /// Climb speed during takeoff, m/s (default 1.0).
    pub takeoff_speed: f32,
    /// Horizontal distance from the person at which `reset` places the drone,
    /// metres (default 3.0); shortened if the spot is blocked.
    pub spawn_distance: f32,
    /// Radius of the drone's collision sphere, metres (default 0.25).
    pub drone_radius: f32,
    /// Time constant of the first-order lag from commanded to actual
    /// velocity, seconds (default 0.2).
    pub velocity_lag: f32,
    /// Time constant of the yaw-rate lag, seconds (default 0.1).
    pub yaw_rate_lag: f32,
    /// Largest horizontal acceleration, m/s^2 (default 4.0).
    pub max_horizontal_accel: f32,
    /// Largest vertical acceleration, m/s^2 (default 3.0).
    pub max_vertical_accel: f32,
    /// Largest yaw acceleration, degrees/s^2 (default 360).
    pub max_yaw_accel_deg: f32,
    /// How the person is drawn in every image (depth, segmentation, Scene),
    /// the ladder of docs/detectors.md: `capsules` (default: the figure the
    /// shipped followers were trained on, traced by the SIMD caster),
    /// `shape`, `gait`, `shading` or `full` (the human figure SSDLite finds
    /// two to four times as often; cast per pixel, about 0.8x `bench sim`'s
    /// speed at 84x84). Collisions use the capsules either way.
    pub figure: crate::figure::FigureStyle,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            physics_hz: 100.0,
            width: 84,
            height: 84,
            fov_deg: 90.0,
            max_range: 100.0,
            start_altitude: 1.5,
            takeoff_speed: 1.0,
            spawn_distance: 3.0,
            drone_radius: 0.25,
            velocity_lag: 0.2,
            yaw_rate_lag: 0.1,
            max_horizontal_accel: 4.0,
            max_vertical_accel: 3.0,
            max_yaw_accel_deg: 360.0,
            figure: crate::figure::FigureStyle::Capsules,
        }
    }
}

impl SimConfig {
    /// Checks every value; the error names the key and what was expected.
    pub fn validate(&self) -> Result<(), String> {
        let positive = crate::keyed!(self: physics_hz, fov_deg, max_range, start_altitude,
            takeoff_speed, spawn_distance, drone_radius, velocity_lag, yaw_rate_lag,
            max_horizontal_accel, max_vertical_accel, max_yaw_accel_deg);
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "bad value for `sim.{key}`: {v}: expected a positive number"
                ));
            }
        }
        if self.fov_deg >= 179.0 {
            return Err(format!(
                "bad value for `sim.fov_deg`: {}: expected a field of view below 179 degrees",
                self.fov_deg
            ));
        }
        for (key, v) in [("width", self.width), ("height", self.height)] {
            if v == 0 || v > MAX_IMAGE_SIDE {
                return Err(format!(
                    "bad value for `sim.{key}`: {v}: expected 1 to {MAX_IMAGE_SIDE} pixels"
                ));
            }
        }
        Ok(())
    }
}
