//! `skyfollow pack`: several trained policy files into one ensemble file,
//! flown as the mean of their Q-values (`skyfollow_agent::ensemble`), so
//! that a follower made of several students is one file for `eval`,
//! `fly`, `export onnx` and the Python package.

use super::export::output_path;
use anyhow::{bail, Context};
use clap::Args;
use std::path::PathBuf;

/// Options of `skyfollow pack`.
#[derive(Args)]
pub struct PackArgs {
    /// The policy files to pack: two or more `*.safetensors` trained with
    /// the same observation shape and action table (a packed ensemble
    /// among them joins with each of its members).
    #[arg(required = true, num_args = 2.., value_name = "POLICY")]
    pub policies: Vec<PathBuf>,
    /// The ensemble file to write (`*.safetensors`).
    #[arg(long)]
    pub out: PathBuf,
}

/// Packs the files and says what was written.
pub fn run(a: PackArgs) -> anyhow::Result<()> {
    let out = output_path(&a.out, "safetensors")?;
    let mut sources = Vec::new();
    for p in &a.policies {
        if p.extension().and_then(|e| e.to_str()) != Some("safetensors") {
            bail!(
                "{}: expected a skyfollow policy file (*.safetensors, from `skyfollow train` or \
                 models/)",
                p.display()
            );
        }
        if p == out {
            bail!(
                "--out {}: is one of the files to pack; expected a new file",
                out.display()
            );
        }
        let bytes = std::fs::read(p).with_context(|| format!("{}: cannot read it", p.display()))?;
        sources.push((bytes, p.display().to_string()));
    }
    let n = skyfollow_agent::ensemble::pack(&sources, out)
        .with_context(|| format!("cannot pack into {}", out.display()))?;
    let names: Vec<String> = a.policies.iter().map(|p| p.display().to_string()).collect();
    println!(
        "{}: an ensemble of {n} networks (the mean of their Q-values) from {}",
        out.display(),
        names.join(", ")
    );
    Ok(())
}
