//! CNN person detectors behind the [`Detector`] trait.
//!
//! - [`anchors`], [`preprocess`], [`postprocess`]: the Object Detection
//!   API's SSD pipeline around the network (anchor generator, TF1 bilinear
//!   resize, box decoding, score conversion, per-class NMS), pure Rust and
//!   always built.
//! - [`config`]: `[detector.ssdlite]`, every constant of that pipeline.
//! - [`models`]: where model files live and `skyfollow models fetch`.
//! - `ssdlite` (feature `ssdlite` or `onnxruntime`): the detector; its
//!   network run by an [`engine`] (tract with `ssdlite`, onnxruntime with
//!   `onnxruntime`).
//! - [`bench`]: per-frame latency of detectors (`skyfollow bench detect`);
//!   [`quality`]: recall, precision and IoU against ground-truth boxes by
//!   distance (`skyfollow bench detect --world W`).
//! - [`testing`]: where model-backed tests find the model and photographs.
//!
//! Callers need no `cfg`: [`load_ssdlite`] exists in every build and says
//! how to rebuild when the feature is off.

pub mod anchors;
pub mod bench;
pub mod config;
pub mod engine;
pub mod models;
pub mod postprocess;
pub mod preprocess;
pub mod quality;
#[cfg(any(feature = "ssdlite", feature = "onnxruntime"))]
pub mod ssdlite;
pub mod testing;
pub mod zoom;

use std::path::{Path, PathBuf};

pub use config::SsdliteConfig;
use skyfollow_task::detector::Detector;
#[cfg(any(feature = "ssdlite", feature = "onnxruntime"))]
pub use ssdlite::SsdliteDetector;

/// Whether this build has the `ssdlite` detector (with either engine's
/// cargo feature).
pub const SSDLITE_AVAILABLE: bool = cfg!(any(feature = "ssdlite", feature = "onnxruntime"));

/// Why a detector could not be made.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error(
        "the ssdlite detector is not in this build of skyfollow; rebuild with `--features ssdlite` \
         (for example `cargo build --release -p skyfollow --features ssdlite`)"
    )]
    FeatureDisabled,
    #[error(transparent)]
    Model(#[from] models::ModelError),
    #[error("invalid [detector.ssdlite] configuration: {0}")]
    Config(String),
    #[error("could not load the model {}: {message}", .path.display())]
    Graph { path: PathBuf, message: String },
    #[error(
        "no {}: the onnxruntime engine runs the model converted to ONNX; convert it once with \
         scripts/ssdlite-onnx.sh (after `skyfollow models fetch ssdlite`), or name the file with \
         [detector.ssdlite] model",
        .0.display()
    )]
    NotConverted(PathBuf),
}

/// The `ssdlite` detector for `config`: the model file is `config.model`, or
/// `ssdlite/frozen_inference_graph.pb` (with `engine = "onnxruntime"`:
/// `ssdlite/ssdlite.onnx`) in the models directory
/// (`models_dir`, else `$SKYFOLLOW_MODELS`, else the per-user cache, see
/// [`models::models_dir`]). Errors
/// name the fix: the fetch command for a missing model, the cargo feature
/// for a build without it.
pub fn load_ssdlite(
    config: &SsdliteConfig,
    models_dir: Option<&Path>,
) -> Result<Box<dyn Detector + Send>, LoadError> {
    config.validate().map_err(LoadError::Config)?;
    if !SSDLITE_AVAILABLE {
        return Err(LoadError::FeatureDisabled);
    }
    let engine = config.engine;
    if !engine.available() {
        return Err(LoadError::Config(format!(
            "engine = {:?} is not in this build; rebuild with `--features {}`, or choose an \
             engine it has",
            engine.config_name(),
            engine.feature()
        )));
    }
    let path = match (engine, &config.model) {
        (engine::EngineKind::Onnxruntime, None) => {
            let p =
                models::model_path(&models::SSDLITE, models_dir).with_file_name(engine.file_name());
            if !p.is_file() {
                return Err(LoadError::NotConverted(p));
            }
            p
        }
        _ => models::require(&models::SSDLITE, config.model.as_deref(), models_dir)?,
    };
    load_from(&path, config)
}

#[cfg(any(feature = "ssdlite", feature = "onnxruntime"))]
fn load_from(path: &Path, config: &SsdliteConfig) -> Result<Box<dyn Detector + Send>, LoadError> {
    Ok(Box::new(SsdliteDetector::load(path, config)?))
}

#[cfg(not(any(feature = "ssdlite", feature = "onnxruntime")))]
fn load_from(_path: &Path, _config: &SsdliteConfig) -> Result<Box<dyn Detector + Send>, LoadError> {
    Err(LoadError::FeatureDisabled)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(config: &SsdliteConfig, dir: Option<&Path>) -> String {
        match load_ssdlite(config, dir) {
            Ok(_) => panic!("loading must fail here"),
            Err(e) => e.to_string(),
        }
    }

    #[cfg(not(feature = "ssdlite"))]
    #[test]
    fn without_the_feature_the_error_says_how_to_rebuild() {
        let err = message(&SsdliteConfig::default(), None);
        assert!(err.contains("--features ssdlite"), "{err}");
    }

    #[cfg(feature = "ssdlite")]
    #[test]
    fn a_missing_model_names_the_fetch_command() {
        let dir = tempfile::tempdir().unwrap();
        let err = message(&SsdliteConfig::default(), Some(dir.path()));
        assert!(err.contains("skyfollow models fetch ssdlite"), "{err}");
    }

    #[test]
    fn a_bad_configuration_is_reported_before_anything_loads() {
        let config = SsdliteConfig {
            iou_threshold: -1.0,
            ..Default::default()
        };
        let err = message(&config, None);
        assert!(err.contains("bad value for `iou_threshold`: -1"), "{err}");
    }
}
