//! `skyfollow export observations`: the observations a policy sees when it
//! flies episodes, as a uint8 .npy array `[N, frames, height, width]`:
//! realistic inputs for checking an exported model (`tests/onnx/`).

use super::common::EpisodeArgs;
use super::export::output_path;
use anyhow::Context;
use clap::Args;
use skyfollow_export::npy;
use skyfollow_task::eval::run_episode;
use skyfollow_train::policies::build_policy;
use skyfollow_train::setup::build_env;
use std::path::PathBuf;

/// Options of `skyfollow export observations`.
#[derive(Args)]
pub struct ObservationsArgs {
    /// The policy that flies (a policy file's observation shape and actions
    /// set the task's), the world and the episodes' seed and length.
    #[command(flatten)]
    pub episode: EpisodeArgs,
    /// Episodes to fly.
    #[arg(long, default_value_t = 1)]
    pub episodes: usize,
    /// The .npy file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Flies the episodes and writes the observation after every step.
pub fn run(a: ObservationsArgs) -> anyhow::Result<()> {
    if a.episodes == 0 {
        anyhow::bail!("--episodes 0: expected at least 1 episode");
    }
    let out = output_path(&a.out, "npy")?;
    let e = &a.episode;
    let cfg = e.resolve()?;
    let backend = e.task.backend(&cfg)?;
    let mut env = build_env(&cfg, &backend)?;
    let mut policy = build_policy(&e.policy, &cfg, &env)?;
    let mut data = Vec::new();
    let mut steps = 0;
    for i in 0..a.episodes {
        let seed = e.seed.wrapping_add(i as u64);
        run_episode(&mut env, policy.as_mut(), seed, |_, _, step| {
            data.extend_from_slice(&step.obs.data);
            steps += 1;
        })
        .with_context(|| format!("episode with seed {seed}"))?;
    }
    let [k, h, w] = env.observation_space().shape;
    npy::write(out, &npy::encode_u8(&[steps, k, h, w], &data))
        .with_context(|| format!("cannot write {}", out.display()))?;
    println!(
        "{}: {steps} observations {k}x{h}x{w} (uint8) from {} episode(s) of {} flown by {} (seeds from {})",
        out.display(),
        a.episodes,
        cfg.world,
        e.policy,
        e.seed
    );
    Ok(())
}
