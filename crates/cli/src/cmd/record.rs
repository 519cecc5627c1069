//! `skyfollow record`: one episode as an animated GIF (first-person depth
//! with the detected box, beside a top-down map with trails).

use super::common::EpisodeArgs;
use clap::Args;
use skyfollow_train::policies::build_policy;
use skyfollow_train::setup::build_env;
use skyfollow_viz::{record_episode, world_map, write_gif, RecordStyle};
use std::path::PathBuf;

/// Options of `skyfollow record`.
#[derive(Args)]
pub struct RecordArgs {
    /// The policy, world and episode.
    #[command(flatten)]
    pub episode: EpisodeArgs,
    /// Output GIF.
    #[arg(long)]
    pub out: PathBuf,
}

/// Flies one episode with the policy and writes it as an animated GIF.
pub fn run(a: RecordArgs) -> anyhow::Result<()> {
    let cfg = a.episode.resolve()?;
    let backend = a.episode.task.backend(&cfg)?;
    if backend != skyfollow_train::setup::Backend::Embedded {
        anyhow::bail!("record draws the embedded world's map: use --backend embedded");
    }
    let world = skyfollow_train::setup::world_source(&cfg)?.world_for(a.episode.seed)?;
    let mut env = build_env(&cfg, &backend)?;
    let camera = skyfollow_sim::Simulator::camera(env.sim());
    let mut policy = build_policy(&a.episode.policy, &cfg, &env)?;
    let (records, stats) = record_episode(&mut env, &mut policy, a.episode.seed)?;
    let style = RecordStyle {
        depth_max: cfg.task.observation.d_max,
        title: format!(
            "{} · {} · seed {}",
            policy.name().rsplit('/').next().unwrap_or(""),
            world.name,
            a.episode.seed
        ),
        ..RecordStyle::default()
    };
    let px_per_m = (820.0 / (world.size.x + 1.2))
        .min(450.0 / (world.size.y + 1.2))
        .max(4.0);
    let map = world_map(&world, Some(camera), px_per_m);
    let gif = write_gif(&a.out, &records, &style, map)?;
    println!(
        "{}: {} frames {}x{}, {:.0} kB; return {:.2}, {} steps, tracking {:.2}, {}",
        gif.path.display(),
        gif.frames,
        gif.width,
        gif.height,
        gif.bytes as f64 / 1e3,
        stats.episode_return,
        stats.length,
        stats.tracking_rate(),
        if stats.collided {
            "ended in a collision"
        } else {
            "no collision"
        }
    );
    Ok(())
}
