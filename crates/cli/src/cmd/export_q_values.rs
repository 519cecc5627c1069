//! `skyfollow export q-values`: skyfollow's own Q-values of given
//! observations, the reference that an exported model's runtime is held to
//! (`tests/onnx/check.py`), with the batch-1 latency of computing them.

use super::export::{output_path, read_policy};
use anyhow::{bail, Context};
use clap::Args;
use serde_json::json;
use skyfollow_export::npy;
use skyfollow_train::policies::{Ensemble, QValues};
use std::path::PathBuf;
use std::time::Instant;

/// Options of `skyfollow export q-values`.
#[derive(Args)]
pub struct QValuesArgs {
    /// A trained policy file (`*.safetensors`).
    #[arg(long)]
    pub policy: PathBuf,
    /// Observations: a .npy array of uint8, shape [N, frames, height, width]
    /// as the policy was trained (what `export observations` writes).
    #[arg(long)]
    pub obs: PathBuf,
    /// The Q-values to write: float32 .npy, shape [N, actions].
    #[arg(long)]
    pub out: PathBuf,
    /// Print one JSON object (otherwise one line).
    #[arg(long)]
    pub json: bool,
}

/// Computes the policy's Q-values of each observation, one at a time as
/// `Policy::act` does (batch 1, u8 in), timing each call.
pub fn run(a: QValuesArgs) -> anyhow::Result<()> {
    let bytes = read_policy(&a.policy)?;
    let out = output_path(&a.out, "npy")?;
    let origin = a.policy.display().to_string();
    let (shape, n_actions) = skyfollow_agent::Policy::shape_of(&bytes[..], &origin)?;
    // A packed ensemble's Q-values are its members' mean, as `eval` flies it.
    let policy = Ensemble::new(skyfollow_agent::Policy::members_from_bytes(
        &bytes, &origin, shape, n_actions,
    )?);
    let obs_origin = a.obs.display().to_string();
    let raw =
        std::fs::read(&a.obs).with_context(|| format!("--obs {obs_origin}: cannot read it"))?;
    let obs = npy::decode(&raw, &format!("--obs {obs_origin}"))?;
    let want = [shape.frames, shape.height, shape.width];
    if obs.dtype != npy::Dtype::U8
        || obs.shape.len() != 4
        || obs.shape[1..] != want
        || obs.shape[0] == 0
    {
        bail!(
            "--obs {obs_origin}: {:?} array of shape {:?}: expected uint8 of shape [N, {}, {}, {}] \
             with N >= 1 (the observations {} was trained on)",
            obs.dtype,
            obs.shape,
            want[0],
            want[1],
            want[2],
            a.policy.display()
        );
    }
    let mut q = Vec::with_capacity(obs.shape[0] * n_actions);
    let mut micros = Vec::with_capacity(obs.shape[0]);
    for o in obs.data.chunks_exact(shape.len()) {
        let t = Instant::now();
        let row = policy.q_values(o);
        micros.push(t.elapsed().as_secs_f64() * 1e6);
        q.extend(row);
    }
    npy::write(out, &npy::encode_f32(&[obs.shape[0], n_actions], &q))
        .with_context(|| format!("cannot write {}", out.display()))?;
    // The first calls allocate the forward's buffers: leave them out.
    let mut timed = micros[micros.len().min(10)..].to_vec();
    if timed.is_empty() {
        timed = micros;
    }
    timed.sort_by(f64::total_cmp);
    let at = |p: f64| timed[((timed.len() - 1) as f64 * p).round() as usize];
    let report = json!({
        "policy": origin,
        "observations": obs.shape[0],
        "n_actions": n_actions,
        "act_latency_us": at(0.5),
        "act_latency_us_p90": at(0.9),
        "threads": rayon::current_num_threads(),
        // A dev build's forward keeps its debug assertions and overflow
        // checks: its latency is above the release build's.
        "build": if cfg!(debug_assertions) { "dev" } else { "release" },
        "out": out.display().to_string(),
    });
    if a.json {
        println!("{report}");
    } else {
        println!(
            "{}: Q-values of {} observations; batch-1 latency median {:.0} us, p90 {:.0} us ({} threads)",
            out.display(),
            obs.shape[0],
            at(0.5),
            at(0.9),
            rayon::current_num_threads()
        );
    }
    Ok(())
}
