//! Records one episode of the hand-written servo follower as a GIF, plus a
//! PNG of its middle frame, to see what `skyfollow record` will produce:
//!
//! ```text
//! cargo run -p skyfollow-viz --example servo_hallway -- [OUT.gif] [STEPS] [WORLD] [SEED]
//! ```
//!
//! Defaults: `/tmp/servo_hallway.gif`, 120 steps, `hallway`, seed 3.

use skyfollow_sim::{EmbeddedSim, SimConfig, Simulator};
use skyfollow_task::policy::ServoConfig;
use skyfollow_task::{FollowEnv, GroundTruthConfig, GroundTruthDetector, ServoPolicy, TaskConfig};
use skyfollow_viz::{record_episode, render_frame, world_map, write_gif, RecordStyle};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, default: &str| args.get(i).cloned().unwrap_or_else(|| default.to_string());
    let out = PathBuf::from(arg(0, "/tmp/servo_hallway.gif"));
    let steps: usize = arg(1, "120").parse().map_err(|e| format!("STEPS: {e}"))?;
    let world = arg(2, "hallway");
    let seed: u64 = arg(3, "3").parse().map_err(|e| format!("SEED: {e}"))?;

    let task = TaskConfig {
        max_steps: steps,
        ..TaskConfig::default()
    };
    let sim = EmbeddedSim::load(&world, SimConfig::default())?;
    let camera = sim.camera();
    let detector = GroundTruthDetector::new(GroundTruthConfig::default())?;
    let mut env = FollowEnv::new(sim, detector, task.clone())?;
    let commands = (0..env.action_count())
        .filter_map(|a| env.command(a))
        .collect();
    let mut policy = ServoPolicy::new(ServoConfig::default(), commands, task.observation.d_max);
    let (records, stats) = record_episode(&mut env, &mut policy, seed)?;

    let style = RecordStyle {
        depth_max: task.observation.d_max,
        title: format!("servo · {world} · seed {seed}"),
        ..RecordStyle::default()
    };
    // About 820 px across the 40 m hallway, ~450 px across the simple world.
    let w = env.sim().world();
    let px_per_m = (820.0 / (w.size.x + 1.2))
        .min(450.0 / (w.size.y + 1.2))
        .max(4.0);
    let mut map = world_map(w, Some(camera), px_per_m);
    let mid = records.len() / 2;
    let png = out.with_extension("png");
    render_frame(&records[mid], &map(&records[..=mid]), &style)?.save(&png)?;
    let gif = write_gif(&out, &records, &style, map)?;
    println!(
        "{}: {} frames {}x{}, {:.1} kB; {}: step {}; return {:.2}, collided {}",
        gif.path.display(),
        gif.frames,
        gif.width,
        gif.height,
        gif.bytes as f64 / 1e3,
        png.display(),
        records[mid].step,
        stats.episode_return,
        stats.collided
    );
    Ok(())
}
