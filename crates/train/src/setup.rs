//! Builds the loop's parts from a [`RunConfig`]: backend, detector, Env.
//!
//! The one place that knows every backend and detector, so the trainer,
//! `eval` and `record` build them the same way.

use crate::config::RunConfig;
use anyhow::{bail, Context};
use skyfollow_airsim::{AirSimConfig, AirSimDetector, AirSimSim};
use skyfollow_sim::world::WorldSource;
use skyfollow_sim::{EmbeddedSim, Simulator};
use skyfollow_task::{Detector, FollowEnv, GroundTruthDetector};

/// A backend chosen at run time.
pub type DynSim = Box<dyn Simulator + Send>;
/// A detector chosen at run time.
pub type DynDetector = Box<dyn Detector + Send>;
/// The follow task over run-time choices: what every command drives.
pub type Env = FollowEnv<DynSim, DynDetector>;

/// Which simulator backend to drive.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Backend {
    /// The embedded simulator, in process (the default).
    #[default]
    Embedded,
    /// An AirSim server (a real one, or `skyfollow serve`) at `HOST:PORT`;
    /// the world and camera are the server's.
    AirSim { addr: String },
}

/// The backend of `cfg`. The embedded simulator renders the detector's
/// images at `[detector]`'s size ([`DetectorConfig::image_size`]); AirSim
/// renders each image type at the size its settings.json gives it.
///
/// [`DetectorConfig::image_size`]: crate::config::DetectorConfig::image_size
pub fn build_sim(cfg: &RunConfig, backend: &Backend) -> anyhow::Result<DynSim> {
    match backend {
        Backend::Embedded => {
            let mut sim = EmbeddedSim::from_source(world_source(cfg)?, cfg.sim.clone())
                .with_context(|| format!("world {:?}", cfg.world))?;
            let size = cfg.detector.image_size(cfg.sim.width, cfg.sim.height);
            sim.set_image_size(Some(size))
                .context("[detector] image_width x image_height")?;
            Ok(Box::new(sim))
        }
        Backend::AirSim { addr } => {
            let d = &cfg.detector;
            if (d.image_width, d.image_height) != (0, 0) {
                bail!(
                    "bad value for `detector.image_width` x `detector.image_height`: {} x {}: \
                     expected 0 x 0 with --backend airsim (they size the embedded simulator's \
                     images; AirSim renders at the CaptureSettings of its settings.json)",
                    d.image_width,
                    d.image_height
                );
            }
            let cfg = AirSimConfig {
                addr: addr.clone(),
                ..cfg.airsim.clone()
            };
            Ok(Box::new(AirSimSim::connect(&cfg)?))
        }
    }
}

/// Where the embedded simulator of `cfg` takes its worlds from: the named
/// world, or the generated worlds of `[worlds]`.
pub fn world_source(cfg: &RunConfig) -> anyhow::Result<WorldSource> {
    WorldSource::from_spec(&cfg.world, &cfg.worlds)
        .with_context(|| format!("world {:?}", cfg.world))
}

/// The detector of `cfg`: every detector skyfollow has, whatever the
/// build; `ssdlite` in a build without its feature fails with the cargo
/// command that adds it, and without its model file with the fetch command.
pub fn build_detector(cfg: &RunConfig, backend: &Backend) -> anyhow::Result<DynDetector> {
    match cfg.detector.kind.as_str() {
        "ground-truth" => Ok(Box::new(GroundTruthDetector::new(
            cfg.detector.ground_truth.clone(),
        )?)),
        "ssdlite" => skyfollow_detect::load_ssdlite(&cfg.detector.ssdlite, None)
            .context("detector ssdlite ([detector.ssdlite])"),
        "airsim-detections" => {
            let addr = match backend {
                Backend::AirSim { addr } => addr.clone(),
                Backend::Embedded => {
                    bail!("detector airsim-detections needs the AirSim backend (--backend airsim)")
                }
            };
            Ok(Box::new(AirSimDetector::connect(&AirSimConfig {
                addr,
                ..cfg.airsim.clone()
            })?))
        }
        other => bail!(
            "unknown detector {other:?}: expected one of {}",
            crate::config::DETECTORS.join(", ")
        ),
    }
}

/// The follow-task Env of `cfg`.
pub fn build_env(cfg: &RunConfig, backend: &Backend) -> anyhow::Result<Env> {
    let sim = build_sim(cfg, backend)?;
    let detector = build_detector(cfg, backend)?;
    Ok(FollowEnv::new(sim, detector, cfg.task.clone())?)
}

/// The Env the trainer evaluates on: generated worlds come from
/// `worlds.eval_seeds` (validation worlds) instead of the training seeds.
pub fn build_eval_env(cfg: &RunConfig, backend: &Backend) -> anyhow::Result<Env> {
    let mut eval = cfg.clone();
    eval.worlds = cfg.worlds.for_evaluation();
    build_env(&eval, backend)
}
