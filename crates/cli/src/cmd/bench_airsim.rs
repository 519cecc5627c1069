//! `skyfollow bench airsim`: follow-task steps per second through the AirSim
//! backend against `skyfollow serve` on loopback (lock-step RPC), compared in
//! the same run with the in-process embedded backend on the same world.

use super::bench::{report, Timer};
use clap::Args;
use serde_json::json;
use skyfollow_airsim::{AirSimConfig, AirSimSim, Server};
use skyfollow_sim::{EmbeddedSim, ImageType, SimConfig, Simulator, VelocityCommand};
use skyfollow_task::ActionSpec;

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

/// The task's images: depth for the observation, segmentation for the
/// ground-truth detector.
const IMAGES: [ImageType; 2] = [ImageType::DepthPerspective, ImageType::Segmentation];

/// Steps/s of `sim` cycling through the article's actions; restarts the
/// episode after a collision, as training does.
fn rate(sim: &mut dyn Simulator, steps: u64, period: f32) -> anyhow::Result<f64> {
    let commands: Vec<VelocityCommand> = ActionSpec::article_table()
        .iter()
        .map(|a| VelocityCommand {
            forward: a.forward,
            vertical: a.vertical,
            yaw_rate: a.yaw_rate_deg.to_radians(),
        })
        .collect();
    let mut episode = 0;
    sim.reset(episode)?;
    sim.takeoff()?;
    let mut timer = Timer::start();
    for i in 0..steps + 20 {
        if i == 20 {
            timer = Timer::start();
        }
        sim.apply(commands[(i / 4) as usize % commands.len()], period)?;
        let frame = sim.capture(&IMAGES)?;
        if frame.collision.has_collided {
            episode += 1;
            sim.reset(episode)?;
            sim.takeoff()?;
        }
    }
    Ok(steps as f64 / timer.seconds())
}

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
    let mut local = load()?;
    let in_process = rate(&mut local, b.steps, b.period)?;
    let server = Server::bind(load()?, 0, "127.0.0.1:0")?
        .start_paused(true)
        .spawn();
    let mut remote = AirSimSim::connect(&AirSimConfig::at(&server.local_addr().to_string()))?;
    let rpc = rate(&mut remote, b.steps, b.period)?;
    drop(remote);
    server.stop();
    report(
        b.json,
        &json!({
            "bench": "airsim",
            "world": b.world,
            "steps": b.steps,
            "width": local.camera().width,
            "height": local.camera().height,
            "in_process_steps_per_s": in_process,
            "rpc_lockstep_steps_per_s": rpc,
            "rpc_overhead_ms_per_step": 1e3 * (1.0 / rpc - 1.0 / in_process),
        }),
    );
    Ok(())
}
