//! The simulator's behaviour over time: reset and takeoff, collisions, the
//! person's walk, determinism.

use glam::Vec3;
use parry3d::math::Pose as PPose;
use parry3d::shape::SharedShape;
use skyfollow_sim::geometry::Shape;
use skyfollow_sim::*;

fn sim(world: &str) -> EmbeddedSim {
    EmbeddedSim::load(
        world,
        SimConfig {
            width: 32,
            height: 32,
            ..SimConfig::default()
        },
    )
    .unwrap()
}

#[test]
fn reset_lands_behind_the_person_and_takeoff_climbs_without_collision() {
    for world in ["simple", "hallway", "tiny"] {
        let mut s = sim(world);
        for seed in 0..25 {
            s.reset(seed).unwrap();
            let d = s.drone_state().pose;
            let p = s.person_pose();
            assert!(s.landed());
            assert!(
                (d.position.z + s.config().drone_radius).abs() < 1e-6,
                "on the floor"
            );
            let to = (p.position - d.position).truncate();
            assert!(
                to.length() > 1.0 && to.length() <= 10f32.sqrt() + 0.01,
                "{world}/{seed}: {} m",
                to.length()
            );
            let facing = Vec3::new(d.yaw.cos(), d.yaw.sin(), 0.0)
                .truncate()
                .dot(to.normalize());
            assert!(
                facing > 0.999,
                "{world}/{seed}: faces the person ({facing})"
            );
            s.takeoff().unwrap();
            assert!(
                !s.collision().has_collided,
                "{world}/{seed}: {:?}",
                s.collision()
            );
            assert!((s.drone_state().pose.position.z + 1.5).abs() < 1e-5);
            assert!(s.time() > 1.0, "takeoff takes time");
        }
    }
}

#[test]
fn flying_forward_into_a_wall_sets_collision_and_stops() {
    let mut s = sim("hallway");
    s.reset(1).unwrap();
    s.takeoff().unwrap();
    // Face the corridor's side wall (y = 3, east) and fly at it.
    let mut pose = s.drone_state().pose;
    pose.position = Vec3::new(5.0, 1.5, -1.5);
    pose.yaw = std::f32::consts::FRAC_PI_2;
    s.set_drone_pose(pose);
    let fwd = VelocityCommand {
        forward: 2.0,
        vertical: 0.0,
        yaw_rate: 0.0,
    };
    let mut steps = 0;
    while !s.capture(&[]).unwrap().collision.has_collided {
        s.apply(fwd, 0.25).unwrap();
        steps += 1;
        assert!(steps < 40, "no collision after 10 s");
    }
    let c = s.collision();
    assert_eq!(
        c.object_id,
        s.world().object_by_id(3).unwrap().segmentation_id
    );
    assert_eq!(s.world().object_by_id(c.object_id).unwrap().name, "walls");
    let y = s.drone_state().pose.position.y;
    // The sphere (0.25 m) touches the wall at y = 3, detected within one
    // physics step (2 cm at 2 m/s).
    assert!(
        (3.0 - 0.25 - 1e-4..3.0 - 0.25 + 0.021).contains(&y),
        "stopped at y = {y}"
    );
    s.apply(fwd, 1.0).unwrap();
    assert_eq!(s.drone_state().pose.position.y, y, "stays stopped");
    assert_eq!(s.drone_state().velocity, Vec3::ZERO);
    // Flying straight along the corridor, clear of everything, does not collide.
    s.reset(1).unwrap();
    s.takeoff().unwrap();
    s.set_drone_pose(Pose {
        position: Vec3::new(3.0, 1.5, -2.0),
        ..Pose::default()
    });
    s.apply(
        VelocityCommand {
            forward: 0.0,
            vertical: 0.0,
            yaw_rate: 0.0,
        },
        1.0,
    )
    .unwrap();
    assert!(!s.collision().has_collided);
}

#[test]
fn flying_into_the_floor_and_the_person_collide() {
    let mut s = sim("tiny");
    s.reset(2).unwrap();
    s.takeoff().unwrap();
    s.apply(
        VelocityCommand {
            forward: 0.0,
            vertical: 1.0,
            yaw_rate: 0.0,
        },
        3.0,
    )
    .unwrap();
    assert_eq!(
        s.collision().object_id,
        s.world().objects[s.world().floor].segmentation_id
    );

    s.reset(2).unwrap();
    s.takeoff().unwrap();
    let p = s.person_pose().position;
    s.set_drone_pose(Pose {
        position: Vec3::new(p.x, p.y, -1.2),
        ..Pose::default()
    });
    s.apply(VelocityCommand::default(), 0.01).unwrap();
    assert!(s.collision().has_collided);
    assert_eq!(s.collision().object_id, s.person_id());
}

#[test]
fn the_person_never_walks_through_walls() {
    for world in ["simple", "hallway"] {
        let w = World::load(world).unwrap();
        let solid: Vec<_> = w
            .boxes
            .iter()
            .filter(|b| !b.walkable)
            .map(|b| Shape::Box(b.shape).to_parry())
            .collect();
        let walls = SharedShape::compound(solid);
        for seed in 0..3 {
            let mut p = person::Person::new(&w, seed);
            let dt = 0.01;
            for step in 0..(300.0 / dt) as usize {
                p.step(&w, dt);
                if step % 3 != 0 {
                    continue;
                }
                for (part, _) in p.body() {
                    let (pose, shape) = part.to_parry();
                    let d = parry3d::query::distance(
                        &pose,
                        shape.as_ref(),
                        &PPose::IDENTITY,
                        walls.as_ref(),
                    )
                    .unwrap()
                    .distance;
                    assert!(
                        d > 0.0,
                        "{world} seed {seed} t={:.2}: body part touches a wall at {:?}",
                        step as f32 * dt,
                        p.xy
                    );
                }
                assert!(p.xy.x > 0.0 && p.xy.y > 0.0 && p.xy.x < w.size.x && p.xy.y < w.size.y);
            }
        }
    }
}

fn run(seed: u64) -> (Vec<Frame>, Vec<Pose>) {
    let mut s = sim("simple");
    s.reset(seed).unwrap();
    s.takeoff().unwrap();
    let all = [
        ImageType::Scene,
        ImageType::DepthPlanar,
        ImageType::DepthPerspective,
        ImageType::Segmentation,
    ];
    let mut frames = Vec::new();
    let mut people = Vec::new();
    for k in 0..12 {
        let cmd = VelocityCommand {
            forward: 1.0,
            vertical: -0.1,
            yaw_rate: if k % 2 == 0 { 0.4 } else { -0.3 },
        };
        s.apply(cmd, 0.25).unwrap();
        frames.push(s.capture(&all).unwrap());
        people.push(s.person_pose());
    }
    (frames, people)
}

fn bits(f: &Frame) -> Vec<u32> {
    let mut v: Vec<u32> = f
        .depth_perspective
        .as_ref()
        .unwrap()
        .data
        .iter()
        .map(|x| x.to_bits())
        .collect();
    v.extend(
        f.depth_planar
            .as_ref()
            .unwrap()
            .data
            .iter()
            .map(|x| x.to_bits()),
    );
    v.extend(f.scene.as_ref().unwrap().data.iter().map(|&x| x as u32));
    v.extend(
        f.segmentation
            .as_ref()
            .unwrap()
            .data
            .iter()
            .map(|&x| x as u32),
    );
    let p = f.vehicle.pose;
    v.extend([p.position.x, p.position.y, p.position.z, p.yaw].map(f32::to_bits));
    v
}

#[test]
fn same_seed_gives_bit_identical_frames_and_poses() {
    let (a, pa) = run(7);
    let (b, pb) = run(7);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(bits(x), bits(y));
        assert_eq!(x.time, y.time);
    }
    assert_eq!(pa, pb);
    let (c, pc) = run(8);
    assert_ne!(pa, pc, "another seed, another walk");
    assert_ne!(bits(&a[0]), bits(&c[0]));
}

#[test]
fn held_command_advances_in_slices_like_one_apply() {
    let mut a = sim("hallway");
    let mut b = sim("hallway");
    for s in [&mut a, &mut b] {
        s.reset(4).unwrap();
        s.takeoff().unwrap();
    }
    let cmd = VelocityCommand {
        forward: 1.0,
        vertical: 0.0,
        yaw_rate: 0.2,
    };
    a.apply(cmd, 1.0).unwrap();
    b.set_command(cmd);
    for _ in 0..8 {
        b.step_physics(0.125);
    }
    assert_eq!(a.drone_state(), b.drone_state());
    assert_eq!(a.person_pose(), b.person_pose());
    assert_eq!(a.time(), b.time());
}

#[test]
fn bad_config_is_an_error_not_a_panic() {
    let e = EmbeddedSim::load(
        "tiny",
        SimConfig {
            width: 0,
            ..SimConfig::default()
        },
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("sim.width"), "{e}");
    let e = EmbeddedSim::load(
        "tiny",
        SimConfig {
            physics_hz: -1.0,
            ..SimConfig::default()
        },
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("sim.physics_hz"), "{e}");
    let e = EmbeddedSim::load("nowhere", SimConfig::default())
        .err()
        .unwrap();
    assert!(e.to_string().contains("nowhere"), "{e}");
    let cfg: Result<SimConfig, _> = toml::from_str("physics_hz = 50\nwidht = 3");
    assert!(cfg.unwrap_err().to_string().contains("widht"));
}

/// Whether the drone's sphere touches anything, asked of parry directly.
fn touches(s: &EmbeddedSim) -> bool {
    let d = s.drone_state().pose.position;
    let r = s.config().drone_radius;
    if -d.z - r <= 0.0 || d.z + s.world().size.z - r <= 0.0 {
        return true;
    }
    let ball = Shape::Sphere(geometry::Sphere {
        center: d,
        radius: r,
    });
    let (bp, bs) = ball.to_parry();
    let solids = s
        .world()
        .boxes
        .iter()
        .map(|b| Shape::Box(b.shape))
        .chain(s.person_shapes());
    solids.into_iter().any(|sh| {
        let (p, shape) = sh.to_parry();
        parry3d::query::intersection_test(&bp, bs.as_ref(), &p, shape.as_ref())
            .unwrap()
            .intersecting
    })
}

#[test]
fn collisions_are_flagged_at_the_first_touching_physics_step() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut s = sim("tiny");
    let mut collisions = 0;
    for seed in 0..12 {
        s.reset(seed).unwrap();
        s.takeoff().unwrap();
        for _ in 0..120 {
            let cmd = VelocityCommand {
                forward: rng.gen_range(0.0..2.0),
                vertical: rng.gen_range(-0.6..0.6),
                yaw_rate: rng.gen_range(-1.2..1.2),
            };
            s.set_command(cmd);
            for _ in 0..25 {
                s.step_physics(0.01);
                // Flagged exactly when parry says the sphere touches something.
                assert_eq!(
                    s.collision().has_collided,
                    touches(&s),
                    "seed {seed} t={}",
                    s.time()
                );
                if s.collision().has_collided {
                    break;
                }
            }
            if s.collision().has_collided {
                collisions += 1;
                break;
            }
        }
    }
    assert!(
        collisions >= 6,
        "random flight in a short corridor crashes often: {collisions}"
    );
}
