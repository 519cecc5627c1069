//! The camera against geometry it can be checked on: known wall distances,
//! the person's pixels, and parry3d's ray casts for every pixel.

use glam::Vec3;
use parry3d::math::Pose as PPose;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::HalfSpace;
use skyfollow_sim::camera::raycast::{Geom, SimdPath, NO_HIT};
use skyfollow_sim::camera::Camera;
use skyfollow_sim::*;

/// A big empty room; the person walks far behind the drone.
const ROOM: &str = r#"
name = "room"
[room]
size = [40.0, 40.0, 10.0]
[materials]
floor = { color = [100, 100, 100] }
wall = { color = [200, 200, 200] }
ceiling = { color = [250, 250, 250] }
[person]
[route]
mode = "ping-pong"
waypoints = [[2.0, 2.0], [2.0, 6.0]]
"#;

fn sim(world: World, width: usize, height: usize) -> EmbeddedSim {
    EmbeddedSim::new(
        world,
        SimConfig {
            width,
            height,
            ..SimConfig::default()
        },
    )
    .unwrap()
}

#[test]
fn wall_depth_is_distance_over_cosine_and_planar_is_distance() {
    let world = World::from_toml(ROOM, "room").unwrap();
    let (w, h) = (64, 48);
    let mut s = sim(world, w, h);
    let d = 3.0;
    // Facing the x = 40 wall from 3 m, 5 m above the floor.
    s.set_drone_pose(Pose {
        position: Vec3::new(40.0 - d, 20.0, -5.0),
        ..Pose::default()
    });
    let f = s
        .capture(&[ImageType::DepthPerspective, ImageType::DepthPlanar])
        .unwrap();
    let (persp, planar) = (f.depth_perspective.unwrap(), f.depth_planar.unwrap());
    let focal = s.camera().focal_px();
    let mut checked = 0;
    for j in 0..h {
        for i in 0..w {
            let u = (i as f32 + 0.5 - w as f32 / 2.0) / focal;
            let v = (j as f32 + 0.5 - h as f32 / 2.0) / focal;
            // Rays within 45 degrees (|u|, |v| < 1) meet the wall: it spans 20 m
            // to each side and 5 m up and down.
            if u.abs() < 1.0 && v.abs() < 1.0 {
                let cos = 1.0 / (1.0 + u * u + v * v).sqrt();
                let p = persp.at(i, j, 0);
                assert!(
                    (p - d / cos).abs() < 0.01,
                    "pixel ({i},{j}): {p} vs {}",
                    d / cos
                );
                assert!(
                    (planar.at(i, j, 0) - d).abs() < 0.01,
                    "planar ({i},{j}): {}",
                    planar.at(i, j, 0)
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, w * h, "at 90 degrees FOV every pixel has |u| < 1");
    // Corner rays are markedly longer than the centre ray.
    assert!(persp.at(0, 0, 0) > persp.at(w / 2, h / 2, 0) + 1.0);
}

#[test]
fn no_hit_reports_max_range() {
    let world = World::from_toml(ROOM, "room").unwrap();
    let mut s = EmbeddedSim::new(
        world,
        SimConfig {
            width: 16,
            height: 16,
            max_range: 10.0,
            ..SimConfig::default()
        },
    )
    .unwrap();
    // 20 m from the wall with a 10 m range: the middle rows see nothing.
    s.set_drone_pose(Pose {
        position: Vec3::new(20.0, 20.0, -5.0),
        ..Pose::default()
    });
    let f = s
        .capture(&[
            ImageType::DepthPerspective,
            ImageType::DepthPlanar,
            ImageType::Segmentation,
        ])
        .unwrap();
    let (i, j) = (8, 8);
    assert_eq!(f.depth_perspective.unwrap().at(i, j, 0), 10.0);
    assert_eq!(f.depth_planar.unwrap().at(i, j, 0), 10.0);
    assert_eq!(f.segmentation.unwrap().at(i, j, 0), 0);
}

#[test]
fn person_pixels_carry_the_person_id() {
    for world in ["hallway", "simple"] {
        let mut s = sim(World::load(world).unwrap(), 84, 84);
        for seed in 0..5 {
            s.reset(seed).unwrap();
            s.takeoff().unwrap();
            let f = s
                .capture(&[
                    ImageType::Segmentation,
                    ImageType::DepthPerspective,
                    ImageType::Scene,
                ])
                .unwrap();
            let id = f.person_id.unwrap();
            let seg = f.segmentation.unwrap();
            let n = seg.data.iter().filter(|&&v| v == id).count();
            assert!(n > 20, "{world} seed {seed}: only {n} person pixels");
            // The torso's centre projects onto a person pixel at about the
            // torso's distance.
            let torso = match s.person_shapes()[2] {
                geometry::Shape::Capsule(c) => (c.a + c.b) * 0.5,
                _ => unreachable!(),
            };
            let v = f.vehicle.pose;
            let rel = torso - v.position;
            let (sy, cy) = v.yaw.sin_cos();
            let (x, y, z) = (rel.x * cy + rel.y * sy, -rel.x * sy + rel.y * cy, rel.z);
            let focal = s.camera().focal_px();
            let (i, j) = (
                (focal * y / x + 42.0) as usize,
                (focal * z / x + 42.0) as usize,
            );
            assert_eq!(
                seg.at(i, j, 0),
                id,
                "{world} seed {seed}: torso pixel ({i},{j})"
            );
            let depth = f.depth_perspective.as_ref().unwrap().at(i, j, 0);
            assert!(
                depth > rel.length() - 0.3 && depth < rel.length(),
                "{depth} vs {}",
                rel.length()
            );
            // Person pixels in the Scene image wear the world's colours, not grey walls.
            let scene = f.scene.unwrap();
            let px = [scene.at(i, j, 0), scene.at(i, j, 1), scene.at(i, j, 2)];
            assert!(
                px.iter().max().unwrap() - px.iter().min().unwrap() > 30,
                "{px:?} is colourful"
            );
        }
    }
}

/// parry's answer for one ray: the nearest hit's distance over all items.
fn parry_hits(items: &[camera::SceneItem], origin: Vec3, dir: Vec3, max: f32) -> Vec<Option<f32>> {
    let ray = Ray::new(origin, dir);
    items
        .iter()
        .map(|it| match it.geom {
            Geom::Plane { z } => {
                let normal = if origin.z < z { Vec3::NEG_Z } else { Vec3::Z };
                HalfSpace::new(normal).cast_ray(
                    &PPose::from_translation(Vec3::new(0.0, 0.0, z)),
                    &ray,
                    max,
                    true,
                )
            }
            Geom::Solid(s) => {
                let (p, shape) = s.to_parry();
                shape.cast_ray(&p, &ray, max, true)
            }
        })
        .collect()
}

#[test]
fn fast_caster_matches_parry_on_every_pixel() {
    let (w, h) = (60, 44);
    for world in ["simple", "hallway"] {
        let mut s = sim(World::load(world).unwrap(), w, h);
        for seed in 0..4u64 {
            s.reset(seed).unwrap();
            s.takeoff().unwrap();
            // Turn a little each seed so different geometry is in view.
            s.apply(
                VelocityCommand {
                    forward: 0.5,
                    vertical: -0.2,
                    yaw_rate: 0.3 * seed as f32,
                },
                0.5,
            )
            .unwrap();
            let v = s.drone_state().pose;
            let items = s.scene_items().to_vec();
            let max = s.config().max_range;
            let mut reference: Option<(Vec<f32>, Vec<u16>)> = None;
            for path in SimdPath::available() {
                let mut cam = Camera::new(s.camera(), max);
                cam.set_path(path);
                cam.trace(&items, v.position, v.yaw);
                let (t, idx) = cam.hits();
                for j in 0..h {
                    for i in 0..w {
                        let k = j * w + i;
                        let dir = cam.rays().world_dir(v.yaw, i, j);
                        let hits = parry_hits(&items, v.position, dir, max);
                        let best = hits.iter().flatten().copied().fold(f32::INFINITY, f32::min);
                        if idx[k] == NO_HIT {
                            assert!(
                                best >= max - 1e-3,
                                "{world}/{seed}/{path:?} ({i},{j}): parry hits at {best}"
                            );
                            continue;
                        }
                        let mine = hits[idx[k] as usize];
                        let Some(mine) = mine else {
                            panic!(
                                "{world}/{seed}/{path:?} ({i},{j}): item {} missed by parry",
                                idx[k]
                            );
                        };
                        assert!(
                            (mine - best).abs() < 1e-3
                                && (t[k] - best).abs() < 1e-3 * best.max(1.0),
                            "{world}/{seed}/{path:?} ({i},{j}): fast {} on {} vs parry {best}",
                            t[k],
                            idx[k]
                        );
                    }
                }
                // Every SIMD path gives bit-identical images.
                let now = (t.to_vec(), idx.to_vec());
                if let Some(r) = &reference {
                    assert!(
                        r.0.iter()
                            .zip(&now.0)
                            .all(|(a, b)| a.to_bits() == b.to_bits()),
                        "{path:?} depth bits"
                    );
                    assert_eq!(r.1, now.1, "{path:?} ids");
                } else {
                    reference = Some(now);
                }
            }
        }
    }
}

/// The person's tight box in a segmentation image, normalised.
fn person_box(seg: &Image<u8>, id: u8) -> Option<[f32; 4]> {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for y in 0..seg.height {
        for x in 0..seg.width {
            if seg.at(x, y, 0) == id {
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            }
        }
    }
    (x0 != usize::MAX).then(|| {
        let (w, h) = (seg.width as f32, seg.height as f32);
        [
            x0 as f32 / w,
            y0 as f32 / h,
            (x1 + 1) as f32 / w,
            (y1 + 1) as f32 / h,
        ]
    })
}

#[test]
fn scene_and_segmentation_render_at_their_own_size_over_the_same_view() {
    let mut s = EmbeddedSim::load("simple", SimConfig::default()).unwrap();
    s.reset(3).unwrap();
    s.takeoff().unwrap();
    let all = [
        ImageType::DepthPerspective,
        ImageType::Scene,
        ImageType::Segmentation,
    ];
    let small = s.capture(&all).unwrap();
    s.set_image_size(Some((300, 300))).unwrap();
    assert_eq!(s.image_size(), (300, 300));
    let big = s.capture(&all).unwrap();
    let depth = big.depth_perspective.as_ref().unwrap();
    assert_eq!((depth.width, depth.height), (84, 84));
    assert_eq!(depth, small.depth_perspective.as_ref().unwrap());
    let scene = big.scene.as_ref().unwrap();
    assert_eq!((scene.width, scene.height, scene.channels), (300, 300, 3));
    let seg = big.segmentation.as_ref().unwrap();
    assert_eq!((seg.width, seg.height), (300, 300));
    let id = s.person_id();
    let (a, b) = (
        person_box(small.segmentation.as_ref().unwrap(), id).expect("person in view"),
        person_box(seg, id).unwrap(),
    );
    for k in 0..4 {
        assert!((a[k] - b[k]).abs() <= 1.5 / 84.0, "{a:?} vs {b:?}");
    }
    // Scene alone traces only the image camera; the same picture.
    assert_eq!(
        s.capture(&[ImageType::Scene]).unwrap().scene.unwrap(),
        *scene
    );
    // Back to one camera.
    s.set_image_size(None).unwrap();
    assert_eq!(s.capture(&all).unwrap().scene, small.scene);
}

#[test]
fn an_image_size_off_the_camera_aspect_is_refused_with_a_fix() {
    let mut s = EmbeddedSim::load("simple", SimConfig::default()).unwrap();
    let err = s.set_image_size(Some((320, 240))).unwrap_err().to_string();
    assert!(err.contains("aspect") && err.contains("320x320"), "{err}");
    assert!(s.set_image_size(Some((0, 0))).is_err());
    assert!(
        s.set_image_size(Some((301, 300))).is_ok(),
        "a pixel of rounding"
    );
    assert!(check_image_size(300, 225, 128, 96).is_ok());
}
