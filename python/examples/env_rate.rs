//! Steps per second of the follow task in Rust alone (no Python), on one
//! thread: what `bench.py`'s numbers are to be held against.
//!
//! `cargo run --release --example env_rate -- [WORLD] [STEPS]`

use skyfollow_sim::{EmbeddedSim, SimConfig};
use skyfollow_task::{FollowEnv, GroundTruthConfig, GroundTruthDetector, TaskConfig};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let world = args.next().unwrap_or_else(|| "hallway".into());
    let steps: usize = args.next().map_or(20_000, |s| s.parse().expect("STEPS"));
    let sim = EmbeddedSim::load(&world, SimConfig::default()).expect("world");
    let detector = GroundTruthDetector::new(GroundTruthConfig::default()).expect("detector");
    let mut env = FollowEnv::new(sim, detector, TaskConfig::default()).expect("env");
    let n = env.action_count();
    let (mut seed, mut done) = (0, true);
    let start = Instant::now();
    for t in 0..steps {
        if done {
            env.reset(seed).expect("reset");
            seed += 1;
        }
        let s = env.step((7 * t + 3) % n).expect("step");
        done = s.terminated || s.truncated;
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{{\"world\": \"{world}\", \"steps\": {steps}, \"env_steps_per_s\": {:.0}}}",
        steps as f64 / secs
    );
}
