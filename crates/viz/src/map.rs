//! The top-down map of a world: floor, walls, boxes (shaded by height),
//! stair, the person's route, the person and the drone with its camera
//! frustum, and optional trails. Drawn from above in NED: x (north) to the
//! right, y (east) down, so the picture is a right-handed view from above.
//! Recordings call [`draw_map`] once per frame with growing trails.

use crate::draw::{disc, line, polyline, rect};
use glam::{Vec2, Vec3};
use image::{Rgb, RgbImage};
use skyfollow_sim::world::RouteMode;
use skyfollow_sim::{CameraSpec, Pose, World};

/// What to draw on the map besides the world.
#[derive(Clone, Copy, Debug)]
pub struct MapView<'a> {
    pub world: &'a World,
    /// The drone's pose, drawn as a disc with a heading tick.
    pub drone: Option<Pose>,
    /// Drawn as the camera's horizontal field of view from the drone.
    pub camera: Option<CameraSpec>,
    /// Length of the drawn frustum, metres.
    pub frustum_range: f32,
    /// The person's feet pose.
    pub person: Option<Pose>,
    /// Past drone positions, oldest first.
    pub drone_trail: &'a [Vec3],
    /// Past person positions, oldest first.
    pub person_trail: &'a [Vec3],
    /// Draw the person's route (dashed).
    pub route: bool,
}

impl<'a> MapView<'a> {
    /// The bare world with its route.
    pub fn new(world: &'a World) -> Self {
        MapView {
            world,
            drone: None,
            camera: None,
            frustum_range: 4.0,
            person: None,
            drone_trail: &[],
            person_trail: &[],
            route: true,
        }
    }
}

const MARGIN: f32 = 0.6;
const FLOOR: Rgb<u8> = Rgb([235, 232, 222]);
const OUTSIDE: Rgb<u8> = Rgb([60, 60, 66]);
const ROUTE: Rgb<u8> = Rgb([230, 140, 20]);
const DRONE: Rgb<u8> = Rgb([20, 40, 200]);
const FRUSTUM: Rgb<u8> = Rgb([40, 170, 230]);
const DRONE_TRAIL: Rgb<u8> = Rgb([90, 110, 240]);
const PERSON_TRAIL: Rgb<u8> = Rgb([240, 120, 120]);

/// Draws the map at `px_per_m` pixels per metre.
pub fn draw_map(view: &MapView, px_per_m: f32) -> RgbImage {
    let w = view.world;
    let s = px_per_m;
    let width = ((w.size.x + 2.0 * MARGIN) * s).ceil() as u32;
    let height = ((w.size.y + 2.0 * MARGIN) * s).ceil() as u32;
    let px = |p: Vec2| ((p.x + MARGIN) * s, (p.y + MARGIN) * s);
    let mut img = RgbImage::from_pixel(width, height, OUTSIDE);
    rect(&mut img, px(Vec2::ZERO), px(w.size.truncate()), FLOOR);

    // Lowest boxes first so taller ones stay visible on top; darker = lower
    // (stair steps read as a ramp).
    let mut boxes: Vec<_> = w.boxes.iter().collect();
    boxes.sort_by(|a, b| b.shape.min.z.total_cmp(&a.shape.min.z));
    for b in boxes {
        let m = &w.materials[w.objects[b.object].material];
        let top = (-b.shape.min.z / w.size.z).clamp(0.0, 1.0);
        let k = if b.walkable {
            0.55 + 0.45 * top
        } else {
            0.75 + 0.25 * top
        };
        let c = Rgb(m.color.map(|v| (v as f32 * k) as u8));
        rect(
            &mut img,
            px(b.shape.min.truncate()),
            px(b.shape.max.truncate()),
            c,
        );
        if b.walkable {
            // Step edges.
            let (lo, hi) = (px(b.shape.min.truncate()), px(b.shape.max.truncate()));
            let edge = Rgb(m.color.map(|v| (v as f32 * 0.4) as u8));
            line(&mut img, lo, (hi.0, lo.1), 1.0, edge);
            line(&mut img, (lo.0, hi.1), hi, 1.0, edge);
            line(&mut img, lo, (lo.0, hi.1), 1.0, edge);
            line(&mut img, (hi.0, lo.1), hi, 1.0, edge);
        }
    }

    if view.route {
        let mut pts: Vec<(f32, f32)> = w.route.waypoints.iter().map(|p| px(*p)).collect();
        if w.route.mode == RouteMode::Loop {
            pts.push(pts[0]);
        }
        polyline(&mut img, &pts, (0.06 * s).max(1.5), ROUTE, Some(0.4 * s));
        for p in &w.route.waypoints {
            disc(&mut img, px(*p), (0.1 * s).max(2.0), ROUTE);
        }
    }
    let trail = |img: &mut RgbImage, t: &[Vec3], c| {
        let pts: Vec<(f32, f32)> = t.iter().map(|p| px(p.truncate())).collect();
        polyline(img, &pts, (0.05 * s).max(1.5), c, None);
    };
    // A body seen from above at `c`: a ring (radius in metres, colour), a
    // 0.25 m disc of `fill`, and a heading line (length in metres, colour).
    let marker = |img: &mut RgbImage,
                  c: Vec2,
                  yaw: f32,
                  (ring, ring_colour): (f32, Rgb<u8>),
                  fill: Rgb<u8>,
                  (len, arrow): (f32, Rgb<u8>)| {
        disc(img, px(c), ring * s, ring_colour);
        disc(img, px(c), 0.25 * s, fill);
        let tip = px(c + Vec2::from_angle(yaw) * len);
        line(img, px(c), tip, (0.08 * s).max(2.0), arrow);
    };
    trail(&mut img, view.person_trail, PERSON_TRAIL);
    trail(&mut img, view.drone_trail, DRONE_TRAIL);

    if let Some(p) = view.person {
        let c = p.position.truncate();
        let shirt = Rgb(w.person.shirt);
        let dark = Rgb([30, 30, 30]);
        marker(&mut img, c, p.yaw, (0.32, dark), shirt, (0.5, dark));
    }
    if let Some(d) = view.drone {
        let c = d.position.truncate();
        if let Some(cam) = view.camera {
            let r = view.frustum_range;
            let a = Vec2::from_angle(d.yaw - cam.fov_h / 2.0) * r;
            let b = Vec2::from_angle(d.yaw + cam.fov_h / 2.0) * r;
            let t = (0.04 * s).max(1.5);
            line(&mut img, px(c), px(c + a), t, FRUSTUM);
            line(&mut img, px(c), px(c + b), t, FRUSTUM);
            line(&mut img, px(c + a), px(c + b), t, FRUSTUM);
        }
        let white = Rgb([255, 255, 255]);
        marker(&mut img, c, d.yaw, (0.3, white), DRONE, (0.55, DRONE));
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_shows_walls_person_and_drone_where_they_are() {
        let w = World::load("tiny").unwrap();
        let person = Pose {
            position: Vec3::new(3.0, 1.5, 0.0),
            ..Pose::default()
        };
        let drone = Pose {
            position: Vec3::new(9.0, 1.5, -1.5),
            ..Pose::default()
        };
        let view = MapView {
            person: Some(person),
            drone: Some(drone),
            ..MapView::new(&w)
        };
        let s = 20.0;
        let img = draw_map(&view, s);
        let at =
            |x: f32, y: f32| *img.get_pixel(((x + MARGIN) * s) as u32, ((y + MARGIN) * s) as u32);
        assert_eq!(at(3.0, 1.65), Rgb(w.person.shirt));
        assert_eq!(at(8.9, 1.65), DRONE);
        assert_eq!(at(5.0, 0.8), FLOOR);
        assert_ne!(at(7.0, 0.1), FLOOR, "the protrusion");
        assert_ne!(at(5.0, -0.1), FLOOR, "the wall");
    }
}
