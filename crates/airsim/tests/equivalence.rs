//! A full episode of the follow task over the AirSim client against
//! `skyfollow serve` gives the same observations, rewards and ends as the
//! in-process embedded backend for the same seed.
//!
//! Lock-step makes this exact for what the agent sees (observations,
//! rewards, detections, termination) and for time; poses differ by float
//! rounding only (they travel as quaternions and relative to the start
//! point), within 1e-4 m / rad.

use skyfollow_airsim::{AirSimConfig, AirSimDetector, AirSimSim, Server};
use skyfollow_sim::{EmbeddedSim, SimConfig, Simulator};
use skyfollow_task::policy::ServoConfig;
use skyfollow_task::{
    FollowEnv, GroundTruthConfig, GroundTruthDetector, Policy, ServoPolicy, Step, TaskConfig,
};

const WORLD: &str = "tiny";

fn task() -> TaskConfig {
    TaskConfig {
        max_steps: 80,
        ..TaskConfig::default()
    }
}

fn servo<S: Simulator, D: skyfollow_task::Detector>(env: &FollowEnv<S, D>) -> ServoPolicy {
    let commands = (0..env.action_count())
        .map(|a| env.command(a).unwrap())
        .collect();
    ServoPolicy::new(
        ServoConfig::default(),
        commands,
        env.config().observation.d_max,
    )
}

/// Runs one servo episode; returns every step (the reset as step 0 with
/// reward 0) and the frames' times.
fn episode<S: Simulator, D: skyfollow_task::Detector>(
    mut env: FollowEnv<S, D>,
    seed: u64,
) -> Vec<(Step, f64)> {
    let mut policy = servo(&env);
    let (obs, info) = env.reset(seed).unwrap();
    policy.reset(seed);
    let mut out = vec![(
        Step {
            obs,
            reward: 0.0,
            terminated: false,
            truncated: false,
            info,
        },
        env.last_frame().time,
    )];
    loop {
        let last = &out.last().unwrap().0;
        let action = policy.act(&last.obs, &last.info);
        let step = env.step(action).unwrap();
        let done = step.terminated || step.truncated;
        out.push((step, env.last_frame().time));
        if done {
            return out;
        }
    }
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= 1e-4
}

#[test]
fn an_episode_over_rpc_equals_the_in_process_episode() {
    for seed in [11, 12] {
        same_episode(seed);
    }
}

fn same_episode(seed: u64) {
    let local = {
        let sim = EmbeddedSim::load(WORLD, SimConfig::default()).unwrap();
        let det = GroundTruthDetector::new(GroundTruthConfig::default()).unwrap();
        episode(FollowEnv::new(sim, det, task()).unwrap(), seed)
    };
    // The server starts from another seed: the client's reset(seed) decides.
    let served = EmbeddedSim::load(WORLD, SimConfig::default()).unwrap();
    let server = Server::bind(served, 999, "127.0.0.1:0").unwrap().spawn();
    let cfg = AirSimConfig {
        call_timeout_s: 20.0,
        ..AirSimConfig::at(&server.local_addr().to_string())
    };
    let remote = {
        let sim = AirSimSim::connect(&cfg).unwrap();
        assert!(sim.is_skyfollow_server());
        assert_eq!(sim.person_name(), None, "the person is found at reset");
        let det = GroundTruthDetector::new(GroundTruthConfig::default()).unwrap();
        episode(FollowEnv::new(sim, det, task()).unwrap(), seed)
    };
    assert_eq!(local.len(), remote.len(), "episode lengths");
    let mut detected = 0;
    for (i, ((a, ta), (b, tb))) in local.iter().zip(&remote).enumerate() {
        assert_eq!(a.obs, b.obs, "observation at step {i}");
        assert_eq!(a.reward.to_bits(), b.reward.to_bits(), "reward at step {i}");
        assert_eq!(
            (a.terminated, a.truncated),
            (b.terminated, b.truncated),
            "end at step {i}"
        );
        assert_eq!(a.info.detection, b.info.detection, "detection at step {i}");
        assert_eq!(a.info.command, b.info.command, "command at step {i}");
        assert_eq!(ta, tb, "time at step {i}");
        let (pa, pb) = (a.info.drone, b.info.drone);
        assert!(
            (pa.position - pb.position).length() <= 1e-4,
            "drone at step {i}: {pa:?} vs {pb:?}"
        );
        assert!(
            close(pa.yaw, pb.yaw),
            "yaw at step {i}: {} vs {}",
            pa.yaw,
            pb.yaw
        );
        let (qa, qb) = (a.info.person.unwrap(), b.info.person.unwrap());
        assert!(
            (qa.position - qb.position).length() <= 1e-4,
            "person at step {i}"
        );
        detected += a.info.detection.is_some() as usize;
    }
    assert!(
        detected >= 5,
        "the episode must exercise detection ({detected} steps with the person)"
    );
}

#[test]
fn airsim_detections_find_the_person_like_ground_truth() {
    let seed = 5;
    let served = EmbeddedSim::load(WORLD, SimConfig::default()).unwrap();
    let server = Server::bind(served, seed, "127.0.0.1:0").unwrap().spawn();
    let cfg = AirSimConfig::at(&server.local_addr().to_string());
    let sim = AirSimSim::connect(&cfg).unwrap();
    let det = AirSimDetector::connect(&cfg).unwrap();
    let short = TaskConfig {
        max_steps: 20,
        ..task()
    };
    let steps = episode(FollowEnv::new(sim, det, short.clone()).unwrap(), seed);
    let local = {
        let sim = EmbeddedSim::load(WORLD, SimConfig::default()).unwrap();
        let det = GroundTruthDetector::new(GroundTruthConfig {
            min_pixels: 1,
            ..Default::default()
        })
        .unwrap();
        episode(FollowEnv::new(sim, det, short).unwrap(), seed)
    };
    // The boxes come from the same segmentation render: same pixels.
    let mut both = 0;
    for ((a, _), (b, _)) in local.iter().zip(&steps) {
        if let (Some(da), Some(db)) = (&a.info.detection, &b.info.detection) {
            both += 1;
            for k in 0..4 {
                assert!((da.bbox[k] - db.bbox[k]).abs() < 1e-6, "{da:?} vs {db:?}");
            }
        }
    }
    assert!(both > 5, "{both} steps where both saw the person");
}

#[test]
fn the_backend_works_with_a_plain_airsim_server() {
    // No skyfollow extensions: reset has no seed, takeoff runs unpaused,
    // continue-for-time is followed by polling simIsPaused, and the
    // collision flag is read by time stamp.
    let served = EmbeddedSim::load(WORLD, SimConfig::default()).unwrap();
    let server = Server::bind(served, 3, "127.0.0.1:0")
        .unwrap()
        .without_extensions()
        .spawn();
    let mut sim = AirSimSim::connect(&AirSimConfig::at(&server.local_addr().to_string())).unwrap();
    assert!(!sim.is_skyfollow_server());
    for episode in 0..2 {
        sim.reset(episode).unwrap();
        assert_eq!(sim.person_name(), Some("Person_1"));
        sim.takeoff().unwrap();
        let f0 = sim
            .capture(&[skyfollow_sim::ImageType::DepthPerspective])
            .unwrap();
        assert!(
            f0.vehicle.pose.position.z < -1.0,
            "took off: {:?}",
            f0.vehicle.pose
        );
        assert!(
            !f0.collision.has_collided,
            "episode {episode} starts without a collision"
        );
        assert_eq!(f0.depth_perspective.as_ref().unwrap().data.len(), 84 * 84);
        let turn = skyfollow_sim::VelocityCommand {
            yaw_rate: std::f32::consts::FRAC_PI_2,
            ..Default::default()
        };
        sim.apply(turn, 1.0).unwrap();
        sim.apply(Default::default(), 0.5).unwrap();
        let mut hit = false;
        for _ in 0..20 {
            sim.apply(
                skyfollow_sim::VelocityCommand {
                    forward: 2.0,
                    ..Default::default()
                },
                0.25,
            )
            .unwrap();
            if sim.capture(&[]).unwrap().collision.has_collided {
                hit = true;
                break;
            }
        }
        assert!(
            hit,
            "flew into the corridor's side wall in episode {episode}"
        );
    }
}
