//! `skyfollow export ...`: a trained policy for other runtimes. `export onnx`
//! writes the ONNX model (here); `export q-values` and `export observations`
//! (their own modules) give the arrays that hold a runtime's Q-values to
//! skyfollow's own (`tests/onnx/`, docs/deploy.md).

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};

/// The subcommands of `skyfollow export`.
#[derive(Subcommand)]
pub enum ExportCommand {
    /// The policy's D3QN as an ONNX model (opset 17): input `obs`, float
    /// [N, frames, H, W] of u8 pixel values 0..255 (the graph divides by
    /// 255), output `q_values` [N, actions]; the action table, observation
    /// shape and the policy file's SHA-256 in its metadata.
    Onnx(OnnxArgs),
    /// skyfollow's own Q-values of the observations in a .npy file (the
    /// reference an exported model is checked against), and the batch-1
    /// latency of computing them.
    QValues(super::export_q_values::QValuesArgs),
    /// The observations a policy sees in episodes of the embedded
    /// simulator, as a .npy file (test inputs for an exported model).
    Observations(super::export_observations::ObservationsArgs),
}

/// Runs the chosen export.
pub fn run(c: ExportCommand) -> anyhow::Result<()> {
    match c {
        ExportCommand::Onnx(a) => onnx(a),
        ExportCommand::QValues(a) => super::export_q_values::run(a),
        ExportCommand::Observations(a) => super::export_observations::run(a),
    }
}

/// Options of `skyfollow export onnx`.
#[derive(Args)]
pub struct OnnxArgs {
    /// A trained policy file (`*.safetensors`, from `train` or `models/`).
    #[arg(long)]
    pub policy: PathBuf,
    /// The ONNX file to write (`*.onnx`); its directory must exist.
    #[arg(long)]
    pub out: PathBuf,
}

fn onnx(a: OnnxArgs) -> anyhow::Result<()> {
    let bytes = read_policy(&a.policy)?;
    let out = output_path(&a.out, "onnx")?;
    let origin = a.policy.display().to_string();
    let model = skyfollow_export::policy_to_onnx(&bytes, &origin)?;
    skyfollow_export::write_model(&model, out)
        .with_context(|| format!("cannot write {}", out.display()))?;
    let (shape, n_actions) = skyfollow_agent::Policy::shape_of(&bytes[..], &origin)?;
    let nodes = model.graph.as_ref().map_or(0, |g| g.node.len());
    println!(
        "{}: ONNX opset {} (IR {}), {nodes} nodes, input `{}` [N, {}, {}, {}] (u8 values as float), \
         output `{}` [N, {n_actions}]; from {} (sha256 {})",
        out.display(),
        skyfollow_export::onnx::OPSET,
        skyfollow_export::onnx::IR_VERSION,
        skyfollow_export::onnx::INPUT,
        shape.frames,
        shape.height,
        shape.width,
        skyfollow_export::onnx::OUTPUT,
        a.policy.display(),
        skyfollow_export::onnx::metadata(&model, skyfollow_export::onnx::keys::SOURCE_SHA256)
            .unwrap_or("?"),
    );
    Ok(())
}

/// The bytes of a policy file given as `--policy`, refusing anything that is
/// not a `.safetensors` file before reading it.
pub fn read_policy(path: &Path) -> anyhow::Result<Vec<u8>> {
    if path.extension().and_then(|e| e.to_str()) != Some("safetensors") {
        bail!(
            "--policy {}: expected a skyfollow policy file (*.safetensors, from `skyfollow train` \
             or models/)",
            path.display()
        );
    }
    if path.is_dir() {
        bail!(
            "--policy {}: is a directory, expected a policy file",
            path.display()
        );
    }
    std::fs::read(path).with_context(|| format!("--policy {}: cannot read it", path.display()))
}

/// Checks an output path: its extension is `ext` and its directory exists
/// (nothing is created, so a mistyped directory is an error, not a new tree).
pub fn output_path<'p>(path: &'p Path, ext: &str) -> anyhow::Result<&'p Path> {
    if path.extension().and_then(|e| e.to_str()) != Some(ext) {
        bail!(
            "--out {}: expected a file name ending in .{ext}",
            path.display()
        );
    }
    if path.is_dir() {
        bail!(
            "--out {}: is a directory, expected a .{ext} file",
            path.display()
        );
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        bail!(
            "--out {}: directory {} does not exist (expected an existing directory)",
            path.display(),
            dir.display()
        );
    }
    Ok(path)
}
