//! The Rust side of the bit-for-bit test (tests/test_reference.py): one
//! episode of the follow task built straight from the crates, as
//! `skyfollow train` builds it (crates/train/src/setup.rs), not through the
//! bindings, with a fixed action rule, printed one JSON line per step.
//!
//! `cargo run --release --example reference -- WORLD SEED STEPS`
//! Action at step t: `(7 t + 3) mod n`. Floats are printed as their bits.

use sha2::{Digest, Sha256};
use skyfollow_sim::{EmbeddedSim, SimConfig};
use skyfollow_task::{FollowEnv, GroundTruthConfig, GroundTruthDetector, StepInfo, TaskConfig};

fn line(t: usize, obs: &[u8], reward: f32, terminated: bool, truncated: bool, info: &StepInfo) {
    let sha: String = Sha256::digest(obs)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let bbox = info.detection.as_ref().map_or("null".to_string(), |d| {
        format!("{:?}", d.bbox.map(f32::to_bits))
    });
    println!(
        "{{\"t\": {t}, \"obs_sha256\": \"{sha}\", \"reward_bits\": {}, \"terminated\": {terminated}, \
         \"truncated\": {truncated}, \"detected\": {}, \"collision\": {}, \"box_bits\": {bbox}}}",
        reward.to_bits(),
        info.detected(),
        info.collided,
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [world, seed, steps] = &args[..] else {
        eprintln!("usage: reference WORLD SEED STEPS");
        std::process::exit(2);
    };
    let (seed, steps): (u64, usize) = (seed.parse().expect("SEED"), steps.parse().expect("STEPS"));
    let sim = EmbeddedSim::load(world, SimConfig::default()).expect("world");
    let detector = GroundTruthDetector::new(GroundTruthConfig::default()).expect("detector");
    let mut env = FollowEnv::new(sim, detector, TaskConfig::default()).expect("env");
    let n = env.action_count();
    let (obs, info) = env.reset(seed).expect("reset");
    line(0, &obs.data, 0.0, false, false, &info);
    for t in 0..steps {
        let s = env.step((7 * t + 3) % n).expect("step");
        line(
            t + 1,
            &s.obs.data,
            s.reward,
            s.terminated,
            s.truncated,
            &s.info,
        );
        if s.terminated || s.truncated {
            break;
        }
    }
}
