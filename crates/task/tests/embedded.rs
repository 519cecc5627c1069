//! The follow task over the embedded simulator.

use glam::Vec3;
use skyfollow_sim::{EmbeddedSim, ImageType, Pose, SimConfig, Simulator};
use skyfollow_task::{
    Detector, FollowEnv, GroundTruthConfig, GroundTruthDetector, Policy, RandomPolicy, TaskConfig,
};

fn env(world: &str, task: TaskConfig) -> FollowEnv<EmbeddedSim, GroundTruthDetector> {
    let sim = EmbeddedSim::load(world, SimConfig::default()).unwrap();
    FollowEnv::new(
        sim,
        GroundTruthDetector::new(GroundTruthConfig::default()).unwrap(),
        task,
    )
    .unwrap()
}

#[test]
fn flying_into_a_wall_terminates_with_minus_ten() {
    let mut e = env("tiny", TaskConfig::default());
    e.reset(1).unwrap();
    // Turn to face the side wall (yaw +90 deg = east), then fly at it.
    let mut last = None;
    for _ in 0..6 {
        let s = e.step(5).unwrap(); // 0.25 m/s, +60 deg/s
        assert!(!s.terminated);
    }
    for _ in 0..40 {
        let s = e.step(1).unwrap(); // 2 m/s straight
        if s.terminated {
            last = Some(s);
            break;
        }
    }
    let s = last.expect("flying at a wall 1.5 m away must collide within 10 s");
    assert_eq!(s.reward, -10.0);
    assert!(s.terminated && !s.truncated && s.info.collided);
    assert!(matches!(
        e.step(0),
        Err(skyfollow_task::EnvError::EpisodeOver)
    ));
}

#[test]
fn step_limit_truncates_not_terminates() {
    let mut task = TaskConfig::default();
    task.max_steps = 5;
    let mut e = env("hallway", task);
    e.reset(3).unwrap();
    for i in 1..=5 {
        let s = e.step(4).unwrap(); // slow turn: no collision in 5 steps
        assert!(!s.terminated, "step {i} collided");
        assert_eq!(s.truncated, i == 5, "step {i}");
    }
}

#[test]
fn same_seed_same_episode() {
    let run = || {
        let mut e = env("simple", TaskConfig::default());
        let mut p = RandomPolicy::new(e.action_count());
        let (mut obs, mut info) = e.reset(11).unwrap();
        p.reset(11);
        let mut trace = Vec::new();
        for _ in 0..60 {
            let a = p.act(&obs, &info);
            let s = e.step(a).unwrap();
            trace.push((
                a,
                s.reward.to_bits(),
                s.obs.data.clone(),
                s.info.drone.position.to_array().map(f32::to_bits),
            ));
            if s.terminated || s.truncated {
                break;
            }
            obs = s.obs;
            info = s.info;
        }
        trace
    };
    assert_eq!(run(), run());
}

#[test]
fn reset_sees_the_person_and_does_not_leak_the_last_episode() {
    let mut e = env("hallway", TaskConfig::default());
    let (obs, info) = e.reset(5).unwrap();
    assert!(
        info.detected(),
        "the drone starts behind the person, facing them"
    );
    assert!(info.person_distance.unwrap() > 1.0);
    // all stacked frames equal at reset
    for i in 1..obs.stack {
        assert_eq!(obs.frame(i), obs.frame(0));
    }
    for _ in 0..10 {
        e.step(1).unwrap();
    }
    let (obs2, _) = e.reset(6).unwrap();
    for i in 1..obs2.stack {
        assert_eq!(obs2.frame(i), obs2.frame(0));
    }
    // the box region of the observation is white
    let d = info.detection.unwrap();
    let (w, h) = (obs.width as f32, obs.height as f32);
    let (cx, cy) = d.centre();
    assert_eq!(
        obs.latest()[(cy * h) as usize * obs.width + (cx * w) as usize],
        255
    );
}

/// Finds a moment when the person walks along the middle wall's south side.
fn person_beside_middle_wall(sim: &mut EmbeddedSim) -> Pose {
    for _ in 0..4000 {
        let p = sim.person_pose();
        if (8.0..16.0).contains(&p.position.x) && (p.position.y - 7.0).abs() > 1.5 {
            return p;
        }
        sim.step_physics(0.1);
    }
    panic!("the person never walked beside the middle wall");
}

#[test]
fn a_person_behind_the_middle_wall_is_not_detected() {
    let mut sim = EmbeddedSim::load("simple", SimConfig::default()).unwrap();
    sim.reset(2).unwrap();
    let p = person_beside_middle_wall(&mut sim);
    let mut det = GroundTruthDetector::new(GroundTruthConfig::default()).unwrap();
    let mut seen_from = |x: f32, y: f32| {
        let from = Vec3::new(x, y, p.position.z - 1.2);
        let to = p.position - from;
        sim.set_drone_pose(Pose {
            position: from,
            yaw: to.y.atan2(to.x),
            ..Default::default()
        });
        let f = sim.capture(&[ImageType::Segmentation]).unwrap();
        !det.detect(&f).unwrap().is_empty()
    };
    // Same side of the wall, 3 m behind: seen (so the test can fail for the right reason).
    assert!(seen_from(p.position.x - 3.0, p.position.y));
    // Mirrored across the 3 m-high middle wall: hidden.
    assert!(!seen_from(p.position.x - 1.0, 14.0 - p.position.y));
}
