//! AirSim's detection API over the embedded world: per (camera, image type)
//! a radius and a list of mesh-name wildcards; `simGetDetections` returns
//! every matching object that is visible in the camera image, with its pixel
//! box taken from the segmentation render (so occlusion is exact).

use super::world::{ServedWorld, PERSON_NAME};
use crate::types::{Box2D, Box3D, DetectionInfo, GeoPoint, Pose, Quaternionr, Vector2r, Vector3r};
use glam::Vec3;
use skyfollow_sim::geometry::Shape;
use skyfollow_sim::{ImageType, SimError};
use std::collections::HashMap;

/// One camera's filter.
#[derive(Clone, Debug)]
pub(crate) struct Filter {
    /// Metres (AirSim takes centimetres).
    pub radius_m: f32,
    pub meshes: Vec<glob::Pattern>,
}

impl Default for Filter {
    fn default() -> Self {
        // AirSim's default radius is large; 200 m covers every embedded world.
        Self {
            radius_m: 200.0,
            meshes: Vec::new(),
        }
    }
}

/// Filters by `(camera name, image type)`.
pub(crate) type Filters = HashMap<(String, i64), Filter>;

/// AirSim matches mesh names with Unreal's `MatchesWildcard`: `*` and `?`,
/// case-insensitive.
pub(crate) fn wildcard(pattern: &str) -> Result<glob::Pattern, String> {
    glob::Pattern::new(pattern)
        .map_err(|e| format!("mesh name pattern {pattern:?} is not a valid wildcard: {e}"))
}

fn matches(p: &glob::Pattern, name: &str) -> bool {
    let opts = glob::MatchOptions {
        case_sensitive: false,
        require_literal_separator: false,
        require_literal_leading_dot: false,
    };
    p.matches_with(name, opts)
}

/// A scene object as the server names it.
pub(crate) struct Named {
    pub name: String,
    pub segmentation_id: u8,
    /// World frame.
    pub pose: skyfollow_sim::Pose,
}

/// The scene objects with AirSim-like names: the world's objects, the person
/// as [`PERSON_NAME`], the vehicle as [`super::world::VEHICLE_NAME`].
pub(crate) fn scene_objects(w: &ServedWorld) -> Vec<Named> {
    let person_id = w.sim.person_id();
    let mut v: Vec<Named> = w
        .sim
        .scene_objects()
        .into_iter()
        .map(|o| Named {
            name: if o.segmentation_id == person_id && o.name == "person" {
                PERSON_NAME.to_string()
            } else {
                o.name
            },
            segmentation_id: o.segmentation_id,
            pose: o.pose,
        })
        .collect();
    v.push(Named {
        name: super::world::VEHICLE_NAME.into(),
        segmentation_id: 0,
        pose: w.sim.drone_state().pose,
    });
    v
}

fn shape_bounds(s: &Shape) -> (Vec3, Vec3) {
    match s {
        Shape::Box(b) => (b.min, b.max),
        Shape::Sphere(s) => (
            s.center - Vec3::splat(s.radius),
            s.center + Vec3::splat(s.radius),
        ),
        Shape::Capsule(c) => {
            let r = Vec3::splat(c.radius);
            (c.a.min(c.b) - r, c.a.max(c.b) + r)
        }
    }
}

/// AirSim's default home point; positions map to it with a flat-earth
/// approximation.
pub(crate) fn geo_point(world: Vec3) -> GeoPoint {
    const HOME: (f64, f64, f32) = (47.641468, -122.140165, 122.0);
    let m_per_deg = 111_320.0;
    let lat = HOME.0 + world.x as f64 / m_per_deg;
    let lon = HOME.1 + world.y as f64 / (m_per_deg * HOME.0.to_radians().cos());
    GeoPoint {
        latitude: lat,
        longitude: lon,
        altitude: HOME.2 - world.z,
    }
}

/// `simGetDetections(camera, image_type)`.
pub(crate) fn detections(
    w: &mut ServedWorld,
    camera: &str,
    image_type: i64,
) -> Result<Vec<DetectionInfo>, SimError> {
    let Some(filter) = w.filters.get(&(camera.to_string(), image_type)).cloned() else {
        return Ok(Vec::new());
    };
    if filter.meshes.is_empty() {
        return Ok(Vec::new());
    }
    let wanted: Vec<Named> = scene_objects(w)
        .into_iter()
        .filter(|o| o.segmentation_id != 0 && filter.meshes.iter().any(|p| matches(p, &o.name)))
        .collect();
    if wanted.is_empty() {
        return Ok(Vec::new());
    }
    let frame = w.capture(&[ImageType::Segmentation])?;
    let seg = frame.segmentation.expect("segmentation was requested");
    let drone = frame.vehicle.pose;
    let (sy, cy) = drone.yaw.sin_cos();
    let to_camera = |p: Vec3| {
        let d = p - drone.position;
        Vec3::new(cy * d.x + sy * d.y, -sy * d.x + cy * d.y, d.z)
    };
    let mut out = Vec::new();
    for o in wanted {
        if (o.pose.position - drone.position).length() > filter.radius_m {
            continue;
        }
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for y in 0..seg.height {
            for x in 0..seg.width {
                if seg.data[y * seg.width + x] == o.segmentation_id {
                    x0 = x0.min(x);
                    y0 = y0.min(y);
                    x1 = x1.max(x + 1);
                    y1 = y1.max(y + 1);
                }
            }
        }
        if x0 == usize::MAX {
            continue;
        }
        let (lo, hi) = if o.name == PERSON_NAME {
            w.sim.person_shapes().iter().map(shape_bounds).fold(
                (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                |(a, b), (c, d)| (a.min(c), b.max(d)),
            )
        } else {
            (o.pose.position, o.pose.position)
        };
        let rel = to_camera(o.pose.position);
        out.push(DetectionInfo {
            name: o.name.clone(),
            geo_point: geo_point(o.pose.position),
            box2d: Box2D {
                min: Vector2r {
                    x_val: x0 as f32,
                    y_val: y0 as f32,
                },
                max: Vector2r {
                    x_val: x1 as f32,
                    y_val: y1 as f32,
                },
            },
            box3d: Box3D {
                min: Vector3r::from_glam(lo - drone.position),
                max: Vector3r::from_glam(hi - drone.position),
            },
            relative_pose: Pose {
                position: Vector3r::from_glam(rel),
                orientation: Quaternionr::from_euler(
                    0.0,
                    0.0,
                    super::world::wrap(o.pose.yaw - drone.yaw),
                ),
            },
        });
    }
    Ok(out)
}
