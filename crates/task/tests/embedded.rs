//! The follow task over the embedded simulator.

use glam::Vec3;
use skyfollow_sim::{EmbeddedSim, ImageType, Pose, SimConfig, Simulator};
use skyfollow_task::{
    Detector, FollowEnv, GroundTruthConfig, GroundTruthDetector, Policy, RandomPolicy, TaskConfig,
};

fn env(world: &str, task: TaskConfig) -> FollowEnv<EmbeddedSim, GroundTruthDetector> {
    env_with(world, task, SimConfig::default())
}

fn env_with(
    world: &str,
    task: TaskConfig,
    sim: SimConfig,
) -> FollowEnv<EmbeddedSim, GroundTruthDetector> {
    let sim = EmbeddedSim::load(world, sim).unwrap();
    FollowEnv::new(
        sim,
        GroundTruthDetector::new(GroundTruthConfig::default()).unwrap(),
        task,
    )
    .unwrap()
}

/// How each episode of `s` ended.
fn ends(s: &skyfollow_task::EvalSummary) -> Vec<skyfollow_task::EpisodeEnd> {
    s.per_episode.iter().map(|ep| ep.end).collect()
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
    let task = TaskConfig {
        max_steps: 5,
        ..TaskConfig::default()
    };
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

/// A fixed action, for evaluation tests.
struct Always(usize);
impl Policy for Always {
    fn name(&self) -> String {
        format!("always-{}", self.0)
    }
    fn act(&mut self, _: &skyfollow_task::Observation, _: &skyfollow_task::StepInfo) -> usize {
        self.0
    }
}

#[test]
fn follow_rate_counts_a_crash_as_lost_budget_and_names_what_was_hit() {
    use skyfollow_task::{evaluate, EpisodeEnd};
    // Flying straight at 2 m/s down the tiny world hits the far wall early.
    let mut e = env("tiny", TaskConfig::default());
    let s = evaluate(&mut e, &mut Always(1), 1, 5, |_| {}).unwrap();
    let ep = &s.per_episode[0];
    assert_eq!(ep.budget, 600);
    assert!(ep.length < 600 && ep.collided, "{ep:?}");
    assert_eq!(ep.follow_rate(), ep.tracked_steps as f64 / 600.0);
    assert!(ep.follow_rate() < ep.tracking_rate() || ep.tracked_steps == 0);
    assert_ne!(ep.end, EpisodeEnd::Truncated);
    assert_eq!(
        s.person_collision_rate + s.world_collision_rate,
        s.collision_rate
    );
    assert_eq!(s.follow_rate, ep.follow_rate());
}

#[test]
fn walking_into_the_person_is_a_person_collision_and_a_budget_run_truncates() {
    use skyfollow_task::{evaluate, EpisodeEnd, ServoPolicy};
    // The servo follower in the hallway: the person turns back and walks
    // into it (the article's hard case), so episodes end on the person.
    let mut e = env("hallway", TaskConfig::default());
    let commands = (0..e.action_count()).filter_map(|a| e.command(a)).collect();
    let mut servo = ServoPolicy::new(Default::default(), commands, 20.0);
    let s = evaluate(&mut e, &mut servo, 3, 1000, |_| {}).unwrap();
    assert!(
        ends(&s).contains(&EpisodeEnd::PersonCollision),
        "{:?}",
        s.per_episode
    );
    assert!(s.person_collision_rate > 0.0);
    // A short budget that nothing reaches the end of truncates.
    let task = TaskConfig {
        max_steps: 4,
        ..TaskConfig::default()
    };
    let mut e = env("hallway", task);
    let s = evaluate(&mut e, &mut Always(4), 2, 3, |_| {}).unwrap();
    assert!(ends(&s).iter().all(|&end| end == EpisodeEnd::Truncated));
    assert_eq!(s.collision_rate, 0.0);
}

#[test]
fn the_17_action_table_flies_backwards_and_the_servo_backs_away() {
    use skyfollow_task::{ActionSpec, ServoPolicy};
    let task = TaskConfig {
        actions: ActionSpec::backward_table(),
        ..TaskConfig::default()
    };
    let mut e = env("hallway", task.clone());
    let (_, info) = e.reset(3).unwrap();
    let (p0, ahead) = (info.drone.position, info.drone.forward());
    let back = task.actions.iter().position(|a| a.forward == -1.0).unwrap();
    let mut s = e.step(back).unwrap();
    for _ in 0..3 {
        s = e.step(back).unwrap();
    }
    // Along the way it faced at the start: at least 0.5 m backwards in 1 s.
    let moved = (s.info.drone.position - p0).dot(ahead);
    assert!(moved < -0.5, "moved {moved} m along its heading");
    // The servo backs away from a person who fills the image, with the
    // 17-action table, and never picks a backward action without it.
    let close = skyfollow_task::StepInfo {
        detection: Some(skyfollow_task::Detection {
            class: "person".into(),
            score: 1.0,
            bbox: [0.4, 0.05, 0.6, 0.95],
        }),
        ..Default::default()
    };
    let (obs, _) = e.reset(3).unwrap();
    let commands: Vec<_> = (0..e.action_count()).filter_map(|a| e.command(a)).collect();
    let mut servo = ServoPolicy::new(Default::default(), commands.clone(), 20.0);
    assert!(commands[servo.act(&obs, &close)].forward < 0.0);
    let mut servo = ServoPolicy::new(Default::default(), commands[..8].to_vec(), 20.0);
    assert!(commands[servo.act(&obs, &close)].forward > 0.0);
}

/// Two 600-step episodes (seeds 1000, 1001) of the pass-under servo at
/// 42x42 with the 17-action table in `world`.
fn pass_under_servo_episodes(
    world: &str,
    cfg: skyfollow_task::ServoConfig,
) -> skyfollow_task::EvalSummary {
    use skyfollow_task::{evaluate, ActionSpec, ServoConfig, ServoPolicy};
    let mut task = TaskConfig {
        actions: ActionSpec::backward_table(),
        ..TaskConfig::default()
    };
    task.observation.width = 42;
    task.observation.height = 42;
    let sim_cfg = SimConfig {
        width: 42,
        height: 42,
        ..SimConfig::default()
    };
    let mut e = env_with(world, task, sim_cfg);
    let commands = (0..e.action_count()).filter_map(|a| e.command(a)).collect();
    let cfg = ServoConfig {
        pass_under: true,
        ..cfg
    };
    let mut servo = ServoPolicy::new(cfg, commands, 20.0);
    evaluate(&mut e, &mut servo, 2, 1000, |_| {}).unwrap()
}

#[test]
fn the_pass_under_servo_lets_the_person_walk_beneath_it() {
    use skyfollow_task::EpisodeEnd;
    // The Hallway's turn-back, where the plain servo is walked into: above
    // the person's head it hovers, they pass under it, it turns round. At
    // 42x42 and 600 steps each episode holds several turn-backs.
    let s = pass_under_servo_episodes("hallway", Default::default());
    assert!(
        ends(&s).iter().all(|&end| end == EpisodeEnd::Truncated),
        "{:?}",
        s.per_episode
    );
    assert!(s.follow_rate > 0.85, "follow rate {}", s.follow_rate);
}

#[test]
fn the_pass_under_servo_with_a_floor_cap_keeps_the_person_in_view_without_a_ceiling() {
    use skyfollow_task::ServoConfig;
    // Simple has no ceiling in the camera's reach: holding `ceiling_depth`
    // the servo climbs until the person leaves the image; `floor_depth`
    // caps its height (3.5 m of range down the bottom row, about 2.5 m).
    let uncapped = pass_under_servo_episodes("simple", ServoConfig::default());
    let capped = pass_under_servo_episodes(
        "simple",
        ServoConfig {
            floor_depth: 3.5,
            ..ServoConfig::default()
        },
    );
    assert!(
        uncapped.follow_rate < 0.6,
        "uncapped {}",
        uncapped.follow_rate
    );
    assert!(capped.follow_rate > 0.85, "capped {}", capped.follow_rate);
    assert_eq!(capped.collision_rate, 0.0);
}
