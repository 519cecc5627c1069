//! `skyfollow bench airsim`: follow-task steps per second (depth and
//! segmentation per step, ground-truth detector) through the AirSim
//! backend against `skyfollow serve` on loopback (lock-step RPC), compared in
//! the same run with the in-process embedded backend on the same world.

use super::bench::{report, Timer};
use clap::Args;
use serde_json::json;
use skyfollow_airsim::{AirSimConfig, AirSimSim, Server};
use skyfollow_sim::{EmbeddedSim, SimConfig, Simulator};
use skyfollow_task::{FollowEnv, GroundTruthConfig, GroundTruthDetector, TaskConfig};

/// Options of `skyfollow bench airsim`.
#[derive(Args)]
pub struct AirsimBench {
    /// A built-in world or a world file.
    #[arg(long, default_value = "hallway")]
    pub world: String,
    /// Measured steps per backend (after 20 warm-up steps).
    #[arg(long, default_value_t = 1_000)]
    pub steps: u64,
    /// Control period: how long each command is held, seconds.
    #[arg(long, default_value_t = 0.25)]
    pub period: f32,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Follow-task steps/s on `sim` (ground-truth detector, default task),
/// cycling through the actions; a new episode after each end, as training.
fn rate<S: Simulator>(sim: S, steps: u64, period: f32) -> anyhow::Result<f64> {
    let task = TaskConfig {
        control_period: period,
        ..TaskConfig::default()
    };
    let det = GroundTruthDetector::new(GroundTruthConfig::default())?;
    let mut env = FollowEnv::new(sim, det, task)?;
    let mut episode = 0;
    env.reset(episode)?;
    let mut timer = Timer::start();
    for i in 0..steps + 20 {
        if i == 20 {
            timer = Timer::start();
        }
        let step = env.step((i / 4) as usize % env.action_count())?;
        if step.terminated || step.truncated {
            episode += 1;
            env.reset(episode)?;
        }
    }
    Ok(steps as f64 / timer.seconds())
}

/// Times the in-process backend, then the AirSim backend against the same
/// world served paused on an ephemeral loopback port; reports both steps/s
/// and the RPC overhead per step.
pub fn run(b: AirsimBench) -> anyhow::Result<()> {
    if b.steps == 0 {
        anyhow::bail!("--steps 0: expected at least 1 measured step");
    }
    if !(b.period.is_finite() && b.period > 0.0) {
        anyhow::bail!(
            "--period {}: expected a positive number of seconds",
            b.period
        );
    }
    let load = || EmbeddedSim::load(&b.world, SimConfig::default());
    let local = load()?;
    let camera = local.camera();
    let in_process = rate(local, b.steps, b.period)?;
    let server = Server::bind(load()?, 0, "127.0.0.1:0")?
        .start_paused(true)
        .spawn();
    let remote = AirSimSim::connect(&AirSimConfig::at(&server.local_addr().to_string()))?;
    let rpc = rate(remote, b.steps, b.period)?;
    server.stop();
    report(
        b.json,
        &json!({
            "bench": "airsim",
            "world": b.world,
            "steps": b.steps,
            "width": camera.width,
            "height": camera.height,
            "in_process_steps_per_s": in_process,
            "rpc_lockstep_steps_per_s": rpc,
            "rpc_overhead_ms_per_step": 1e3 * (1.0 / rpc - 1.0 / in_process),
        }),
    );
    Ok(())
}
