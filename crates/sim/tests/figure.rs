//! The drawn person (crates/sim/src/figure.rs): one figure in depth,
//! segmentation and Scene; a deterministic gait that stands when the
//! person pauses; human proportions.

use glam::Vec3;
use skyfollow_sim::figure::{FigureStyle, Prim};
use skyfollow_sim::{EmbeddedSim, ImageType, Pose, SimConfig, Simulator};

fn sim(world: &str, size: usize) -> EmbeddedSim {
    EmbeddedSim::load(
        world,
        SimConfig {
            width: size,
            height: size,
            figure: FigureStyle::Full,
            ..SimConfig::default()
        },
    )
    .unwrap()
}

/// Puts the drone `dist` metres from the person at `bearing` (radians from
/// the person's facing), 1.5 m up, looking at them.
fn look_at_person(s: &mut EmbeddedSim, dist: f32, bearing: f32) {
    let p = s.person_pose();
    let dir = glam::Vec2::from_angle(p.yaw + bearing);
    let xy = p.position.truncate() + dir * dist;
    let to = p.position.truncate() - xy;
    s.set_drone_pose(Pose {
        position: xy.extend(-1.5),
        yaw: to.y.atan2(to.x),
        ..Pose::default()
    });
}

#[test]
fn segmentation_and_depth_are_the_figure() {
    for (world, seed, dist, bearing) in [
        ("simple", 1000u64, 2.0f32, 0.0f32),
        ("simple", 1001, 5.0, 1.6),
        ("hallway", 1002, 3.0, 3.1),
        ("hallway", 1003, 1.2, 0.7),
    ] {
        let mut s = sim(world, 84);
        s.reset(seed).unwrap();
        s.step_physics(3.0);
        look_at_person(&mut s, dist, bearing);
        let f = s
            .capture(&[ImageType::Segmentation, ImageType::DepthPerspective])
            .unwrap();
        let (seg, depth) = (f.segmentation.unwrap(), f.depth_perspective.unwrap());
        let id = f.person_id.unwrap();
        let fig = s.person_figure();
        let v = f.vehicle.pose;
        let cam = skyfollow_sim::camera::raycast::Rays::new(84, 84, s.camera().focal_px());
        let mut person = 0;
        for j in 0..84 {
            for i in 0..84 {
                let d = cam.world_dir(v.yaw, i, j);
                let hit = fig.hit(v.position, d, f32::INFINITY, |_| true);
                let t = depth.at(i, j, 0);
                if seg.at(i, j, 0) == id {
                    person += 1;
                    let (ht, _, _) = hit.unwrap_or_else(|| {
                        panic!("{world}/{seed} ({i},{j}): person pixel off the figure")
                    });
                    assert!((ht - t).abs() < 1e-4, "depth {t} against figure {ht}");
                } else if let Some((ht, _, _)) = hit {
                    // The figure is hidden there by something nearer.
                    assert!(
                        ht >= t - 1e-4,
                        "{world}/{seed} ({i},{j}): figure at {ht} under {t}"
                    );
                }
            }
        }
        assert!(person > 20, "{world}/{seed}: {person} person pixels");
    }
}

#[test]
fn scene_shows_the_figure_where_segmentation_does() {
    let mut s = sim("simple", 96);
    s.reset(1004).unwrap();
    s.step_physics(2.0);
    look_at_person(&mut s, 2.5, 0.3);
    let f = s
        .capture(&[ImageType::Segmentation, ImageType::Scene])
        .unwrap();
    let mut plain = sim("simple", 96);
    plain.reset(1004).unwrap();
    plain.step_physics(2.0);
    look_at_person(&mut plain, 2.5, 0.3);
    // Without the person (capsules far below the floor are not possible),
    // compare against the capsule figure: pixels the new figure covers
    // and the old does not must change colour.
    plain.set_figure_style(FigureStyle::Capsules);
    let g = plain
        .capture(&[ImageType::Segmentation, ImageType::Scene])
        .unwrap();
    let (seg, scene, seg0, scene0) = (
        f.segmentation.unwrap(),
        f.scene.unwrap(),
        g.segmentation.unwrap(),
        g.scene.unwrap(),
    );
    let id = f.person_id.unwrap();
    let mut changed = 0;
    let mut only_new = 0;
    for j in 0..96 {
        for i in 0..96 {
            if seg.at(i, j, 0) == id && seg0.at(i, j, 0) != id {
                only_new += 1;
                let (a, b) = (
                    [0, 1, 2].map(|c| scene.at(i, j, c) as i32),
                    [0, 1, 2].map(|c| scene0.at(i, j, c) as i32),
                );
                if (0..3).map(|c| (a[c] - b[c]).abs()).sum::<i32>() > 6 {
                    changed += 1;
                }
            }
        }
    }
    assert!(only_new > 10, "{only_new}");
    assert!(
        changed * 10 >= only_new * 8,
        "{changed} of {only_new} new person pixels changed colour"
    );
}

#[test]
fn gait_is_deterministic_and_moves_the_limbs() {
    let run = |seed: u64| {
        let mut s = sim("hallway", 64);
        s.reset(seed).unwrap();
        let mut figures = Vec::new();
        let mut scenes = Vec::new();
        for _ in 0..8 {
            s.step_physics(0.13);
            figures.push(s.person_figure());
            scenes.push(s.capture(&[ImageType::Scene]).unwrap().scene.unwrap().data);
        }
        (figures, scenes)
    };
    let (a, sa) = run(7);
    let (b, sb) = run(7);
    assert_eq!(a, b, "same seed, same figures");
    assert_eq!(sa, sb, "same seed, same Scene images");
    // The knees move relative to the feet while walking.
    let knee = |f: &skyfollow_sim::figure::Figure| match f.parts[13].prim {
        Prim::Cone { b, .. } => b - f.feet,
        _ => unreachable!(),
    };
    let moved = a
        .windows(2)
        .map(|w| (knee(&w[1]) - knee(&w[0])).length())
        .fold(0.0f32, f32::max);
    assert!(moved > 0.03, "knee moved at most {moved} m between frames");
}

#[test]
fn figure_stands_while_the_person_pauses() {
    // Hallway people pause at the ends; find a pause and let the gait settle.
    let mut s = sim("hallway", 32);
    let mut checked = 0;
    for seed in 0..30u64 {
        if checked >= 3 {
            break;
        }
        s.reset(seed).unwrap();
        let mut paused_for = 0.0f32;
        for _ in 0..6000 {
            s.step_physics(0.01);
            if s.person().paused() {
                paused_for += 0.01;
            } else {
                paused_for = 0.0;
            }
            if paused_for > 0.8 {
                let (_, amp) = s.person().gait();
                assert!(amp < 0.05, "seed {seed}: swing {amp} while paused");
                let f = s.person_figure();
                // Both thighs hang straight down: knees under the hips.
                for k in [13, 16] {
                    let Prim::Cone { a, b, .. } = f.parts[k].prim else {
                        unreachable!()
                    };
                    let off = (b - a).truncate().length();
                    assert!(off < 0.03, "seed {seed}: thigh {k} off vertical by {off} m");
                }
                checked += 1;
                break;
            }
        }
    }
    assert!(checked >= 2, "only {checked} pauses found in 30 seeds");
}

#[test]
fn figure_has_human_proportions() {
    let mut s = sim("simple", 32);
    s.reset(3).unwrap();
    s.set_figure_style(FigureStyle::Shape);
    let f = s.person_figure();
    let top_of = |p: &Prim| {
        let (c, r) = p.bounds();
        -(c.z - r)
    };
    let feet = -f.feet.z;
    let height = f
        .parts
        .iter()
        .map(|p| top_of(&p.prim))
        .fold(f32::MIN, f32::max)
        - feet;
    assert!((height - 1.75).abs() < 0.03, "height {height}");
    let Prim::Ellipsoid { radii, .. } = f.parts[4].prim else {
        panic!("head")
    };
    let head = 2.0 * radii.z;
    assert!(
        (height / head - 7.5).abs() < 0.3,
        "{} heads tall",
        height / head
    );
    // Shoulders (outer edges of the upper arms) wider than the hips.
    let side = |k: usize| match f.parts[k].prim {
        Prim::Cone { a, ra, .. } => (a - f.feet).truncate().length() + ra,
        _ => unreachable!(),
    };
    let (shoulders, hips) = (side(6) + side(10), side(13) + side(16));
    assert!(shoulders > hips + 0.1, "shoulders {shoulders}, hips {hips}");
    // A gap between the legs at the knees and between hands and hips.
    let (Prim::Cone { b: kr, rb: r1, .. }, Prim::Cone { b: kl, rb: r2, .. }) =
        (f.parts[13].prim, f.parts[16].prim)
    else {
        unreachable!()
    };
    assert!((kr - kl).length() - r1 - r2 > 0.03, "knees touch");
    let _ = Vec3::ZERO;
}

#[test]
fn capsule_style_keeps_the_old_images() {
    let mut s = sim("simple", 48);
    s.reset(5).unwrap();
    s.takeoff().unwrap();
    s.set_figure_style(FigureStyle::Capsules);
    let f = s
        .capture(&[ImageType::Segmentation, ImageType::DepthPerspective])
        .unwrap();
    // The capsules are what the SIMD caster sees: traced by hand the same.
    let items = s.scene_items().to_vec();
    let mut cam = skyfollow_sim::camera::Camera::new(s.camera(), s.config().max_range);
    let v = f.vehicle.pose;
    cam.trace(&items, v.position, v.yaw);
    assert_eq!(
        cam.depth_perspective().data,
        f.depth_perspective.unwrap().data
    );
}

/// Writes Scene images of every style to `$FIGURE_DUMP` (PPM), to look at:
/// `FIGURE_DUMP=/tmp/fig cargo test -p skyfollow-sim --test figure -- --ignored`.
#[test]
#[ignore]
fn dump_figures() {
    let Ok(dir) = std::env::var("FIGURE_DUMP") else {
        return;
    };
    for (n, (dist, bearing)) in [
        (2.0f32, 0.0f32),
        (3.0, -std::f32::consts::FRAC_PI_2),
        (2.5, std::f32::consts::PI),
    ]
    .into_iter()
    .enumerate()
    {
        for style in FigureStyle::ALL {
            let mut s = sim("simple", 300);
            s.reset(1000).unwrap();
            s.step_physics(4.0);
            look_at_person(&mut s, dist, bearing);
            s.set_figure_style(style);
            let img = s.capture(&[ImageType::Scene]).unwrap().scene.unwrap();
            let mut out = format!("P6\n{} {}\n255\n", img.width, img.height).into_bytes();
            out.extend_from_slice(&img.data);
            std::fs::write(format!("{dir}/view{n}-{}.ppm", style.name()), out).unwrap();
        }
    }
}

/// How far the drawn figure reaches outside the collision body, metres
/// (sampled along each part's axis, six directions at its radius).
fn outside_body(p: &skyfollow_sim::person::Person, style: FigureStyle) -> f32 {
    use skyfollow_sim::geometry::Shape;
    let body = p.body();
    let dist = |q: Vec3| {
        body.iter()
            .map(|(s, _)| match *s {
                Shape::Capsule(c) => {
                    let ab = c.b - c.a;
                    let t = ((q - c.a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                    (q - (c.a + ab * t)).length() - c.radius
                }
                Shape::Sphere(s) => (q - s.center).length() - s.radius,
                Shape::Box(_) => f32::INFINITY,
            })
            .fold(f32::INFINITY, f32::min)
    };
    let f = p.figure(style);
    let mut worst = 0.0f32;
    for (n, part) in f.parts.iter().enumerate() {
        let pts: Vec<(Vec3, f32)> = match part.prim {
            Prim::Cone { a, b, ra, rb } => (0..=8)
                .map(|k| (a.lerp(b, k as f32 / 8.0), ra + (rb - ra) * k as f32 / 8.0))
                .collect(),
            Prim::Ellipsoid { c, radii, .. } => vec![(c, radii.max_element())],
        };
        for (c, r) in pts {
            for d in [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z] {
                let o = dist(c + d * r);
                if o > 0.1 && std::env::var("FIGURE_DEBUG").is_ok() {
                    eprintln!("part {n} {o}");
                }
                worst = worst.max(o);
            }
        }
    }
    worst
}

#[test]
fn figure_stays_near_the_collision_body() {
    let w = skyfollow_sim::World::load("simple").unwrap();
    let mut p = skyfollow_sim::person::Person::new(&w, 11);
    let mut worst = 0.0f32;
    for _ in 0..1000 {
        p.step(&w, 0.01);
        worst = worst.max(outside_body(&p, FigureStyle::Full));
    }
    eprintln!("figure outside the collision body by at most {worst:.3} m");
    // The swinging shins and feet (knee flexion) and the hands (elbow
    // flexion) leave the straight capsules: measured 0.275 m at most.
    assert!(worst < 0.3, "figure {worst} m outside the collision body");
}

/// `sim.figure` reads from a config and defaults to the capsules (the
/// shipped followers' figure); a bad name is refused with the choices.
#[test]
fn the_figure_is_a_config_key() {
    let cfg: SimConfig = toml::from_str("figure = \"full\"").unwrap();
    assert_eq!(cfg.figure, FigureStyle::Full);
    assert_eq!(SimConfig::default().figure, FigureStyle::Capsules);
    let err = toml::from_str::<SimConfig>("figure = \"mesh\"")
        .unwrap_err()
        .to_string();
    assert!(err.contains("mesh") && err.contains("capsules"), "{err}");
    let s = EmbeddedSim::load("simple", SimConfig::default()).unwrap();
    assert_eq!(s.figure_style(), FigureStyle::Capsules);
}
