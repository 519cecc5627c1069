//! The network's tensor core behind one trait: the preprocessed image in,
//! the raw box encodings and class logits out ([`crate::config::GraphConfig`]'s
//! cut). Two engines run it: tract on the frozen TensorFlow graph (feature
//! `ssdlite`, a large build), and onnxruntime on its ONNX conversion
//! (feature `onnxruntime`: the `ort` crate loading the `libonnxruntime`
//! that the `onnxruntime` Python wheel ships, a small build;
//! `scripts/ssdlite-onnx.sh` converts the model once).

use serde::{Deserialize, Serialize};
use skyfollow_task::detector::DetectError;

#[cfg(feature = "onnxruntime")]
mod onnx;
#[cfg(feature = "ssdlite")]
mod tract;

/// Which engine runs the network (`[detector.ssdlite] engine`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EngineKind {
    /// tract on `ssdlite/frozen_inference_graph.pb` (feature `ssdlite`).
    #[default]
    Tract,
    /// onnxruntime on `ssdlite/ssdlite.onnx` beside it (feature
    /// `onnxruntime`; the library from `ORT_DYLIB_PATH`).
    Onnxruntime,
}

impl EngineKind {
    /// Whether this build has the engine.
    pub const fn available(self) -> bool {
        match self {
            Self::Tract => cfg!(feature = "ssdlite"),
            Self::Onnxruntime => cfg!(feature = "onnxruntime"),
        }
    }

    /// The engine a command without a configuration runs (`skyfollow
    /// detect`): tract when this build has it, else onnxruntime.
    pub const fn built() -> Self {
        if Self::Tract.available() {
            Self::Tract
        } else {
            Self::Onnxruntime
        }
    }

    /// Its name in `[detector.ssdlite] engine` and `--engine`.
    pub const fn config_name(self) -> &'static str {
        match self {
            Self::Tract => "tract",
            Self::Onnxruntime => "onnxruntime",
        }
    }

    /// The cargo feature that builds it.
    pub const fn feature(self) -> &'static str {
        match self {
            Self::Tract => "ssdlite",
            Self::Onnxruntime => "onnxruntime",
        }
    }

    /// The model file it reads, in the `ssdlite` models folder.
    pub const fn file_name(self) -> &'static str {
        match self {
            Self::Tract => "frozen_inference_graph.pb",
            Self::Onnxruntime => "ssdlite.onnx",
        }
    }
}

impl std::str::FromStr for EngineKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        [Self::Tract, Self::Onnxruntime]
            .into_iter()
            .find(|e| e.config_name() == s)
            .ok_or_else(|| format!("unknown engine {s:?}: expected tract or onnxruntime"))
    }
}

/// One network, loaded and ready to run.
pub trait Engine: Send {
    /// Runs the network on one `[1, height, width, 3]` image scaled to
    /// `[-1, 1]` (row-major): the box encodings and the class logits.
    fn infer(&mut self, input: &[f32]) -> Result<(Vec<f32>, Vec<f32>), DetectError>;
}

/// Loads the model at `path` for `kind`, cut as `graph` says; the error
/// message when it cannot.
#[allow(unused_variables)]
pub fn load(
    kind: EngineKind,
    path: &std::path::Path,
    graph: &crate::config::GraphConfig,
) -> Result<Box<dyn Engine>, String> {
    match kind {
        #[cfg(feature = "ssdlite")]
        EngineKind::Tract => Ok(Box::new(tract::Tract::load(path, graph)?)),
        #[cfg(feature = "onnxruntime")]
        EngineKind::Onnxruntime => Ok(Box::new(onnx::Onnx::load(path, graph)?)),
        #[allow(unreachable_patterns)]
        other => Err(format!(
            "the {other:?} engine is not in this build; rebuild with `--features {}`",
            other.feature()
        )),
    }
}
