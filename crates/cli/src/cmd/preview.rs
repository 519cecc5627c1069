//! `skyfollow preview`: one picture of a world as the drone sees it after
//! takeoff (depth, scene, segmentation) above the top-down map.

use anyhow::{bail, Context};
use clap::Args;
use skyfollow_sim::{EmbeddedSim, ImageType, SimConfig, Simulator};
use skyfollow_viz::{preview, MapView};
use std::path::PathBuf;

/// Options of `skyfollow preview`.
#[derive(Args)]
pub struct PreviewArgs {
    /// A built-in world (simple, hallway, tiny), the path of a world file,
    /// or `generated` (the generated world episode --seed plays under the
    /// default [worlds]; `skyfollow worlds generate` writes it as a file).
    #[arg(long, default_value = "simple")]
    pub world: String,
    /// Episode seed: where the person starts, its speed and pauses.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Camera width in pixels.
    #[arg(long, default_value_t = 84)]
    pub width: usize,
    /// Camera height in pixels.
    #[arg(long, default_value_t = 84)]
    pub height: usize,
    /// Output PNG file.
    #[arg(long)]
    pub out: PathBuf,
}

/// Resets the world for the seed, takes off, renders the camera images and
/// writes them above the top-down map as one PNG.
pub fn run(a: PreviewArgs) -> anyhow::Result<()> {
    let is_png = a
        .out
        .extension()
        .map(|e| e.eq_ignore_ascii_case("png"))
        .unwrap_or(false);
    if !is_png {
        bail!(
            "--out {}: expected a file name ending in .png",
            a.out.display()
        );
    }
    let config = SimConfig {
        width: a.width,
        height: a.height,
        ..SimConfig::default()
    };
    let mut sim = EmbeddedSim::load(&a.world, config)?;
    sim.reset(a.seed)?;
    sim.takeoff()?;
    let frame = sim.capture(&[
        ImageType::DepthPerspective,
        ImageType::Scene,
        ImageType::Segmentation,
    ])?;
    let view = MapView {
        drone: Some(frame.vehicle.pose),
        camera: frame.camera,
        person: frame.person,
        ..MapView::new(sim.world())
    };
    let panel = (a.width as u32 * 3).clamp(252, 420);
    let img = preview(&frame, &view, panel);
    img.save(&a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "{}: world {} seed {} ({}x{} camera)",
        a.out.display(),
        sim.world().name,
        a.seed,
        a.width,
        a.height
    );
    Ok(())
}
