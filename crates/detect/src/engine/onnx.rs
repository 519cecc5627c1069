//! onnxruntime on the graph's ONNX conversion (`scripts/ssdlite-onnx.sh`),
//! through the `ort` crate, loading the library named by `ORT_DYLIB_PATH`
//! at run time: nothing of onnxruntime is compiled in.

use std::path::Path;
use std::sync::OnceLock;

use ort::environment::Environment;
use ort::session::Session;
use ort::value::TensorRef;
use skyfollow_task::detector::DetectError;

use crate::config::GraphConfig;

/// The environment variable naming the onnxruntime shared library.
pub const DYLIB_ENV: &str = "ORT_DYLIB_PATH";

pub struct Onnx {
    session: Session,
    shape: [usize; 4],
    input: String,
    outputs: [String; 2],
}

/// The process's one onnxruntime environment (onnxruntime allows one, and
/// the library is loaded once): made by the first detector, shared by the
/// rest, or the reason it could not be.
fn environment() -> Result<Environment, String> {
    static ENV: OnceLock<Result<Environment, String>> = OnceLock::new();
    ENV.get_or_init(|| {
        let lib = std::env::var_os(DYLIB_ENV)
            .filter(|v| !v.is_empty())
            .ok_or_else(|| {
                format!(
                    "the onnxruntime engine needs {DYLIB_ENV} set to the onnxruntime library (the \
                     `onnxruntime` Python wheel ships it as onnxruntime/capi/libonnxruntime.so.*)"
                )
            })?;
        let shown = Path::new(&lib).display().to_string();
        ort::init_from(&lib)
            .map_err(|e| format!("{DYLIB_ENV}={shown}: {e}"))?
            .build()
            .map_err(|e| format!("onnxruntime: {e}"))
    })
    .clone()
}

impl Onnx {
    pub fn load(path: &Path, g: &GraphConfig) -> Result<Self, String> {
        let env = environment()?;
        let err = |e: ort::Error<_>| format!("{e}");
        // One thread, as tract runs: a training or evaluation process holds
        // one core (docs/status.md).
        let session = Session::builder(&env)
            .map_err(|e| format!("{e}"))?
            .with_intra_threads(1)
            .map_err(err)?
            .with_inter_threads(1)
            .map_err(err)?
            .commit_from_file(path)
            .map_err(|e| format!("{e}"))?;
        // tf2onnx names a tensor by its node and output index.
        let find = |names: Vec<&str>, node: &str| -> Result<String, String> {
            let tensor = format!("{node}:0");
            names
                .iter()
                .find(|n| **n == node || **n == tensor)
                .map(|n| n.to_string())
                .ok_or_else(|| format!("no tensor {node:?} in the model (it has {names:?})"))
        };
        let inputs: Vec<&str> = session.inputs().iter().map(|o| o.name()).collect();
        let outputs: Vec<&str> = session.outputs().iter().map(|o| o.name()).collect();
        let input = find(inputs, &g.input)?;
        let outputs = [
            find(outputs.clone(), &g.box_encodings)?,
            find(outputs, &g.class_logits)?,
        ];
        Ok(Self {
            session,
            shape: [1, g.height, g.width, 3],
            input,
            outputs,
        })
    }
}

impl super::Engine for Onnx {
    fn infer(&mut self, input: &[f32]) -> Result<(Vec<f32>, Vec<f32>), DetectError> {
        let fail = |e: ort::Error| DetectError::Other(format!("ssdlite (onnxruntime): {e}"));
        let tensor = TensorRef::from_array_view((self.shape, input)).map_err(fail)?;
        let out = self
            .session
            .run(ort::inputs![self.input.as_str() => tensor])
            .map_err(fail)?;
        let take = |name: &str| -> Result<Vec<f32>, DetectError> {
            let (_, data) = out[name].try_extract_tensor::<f32>().map_err(fail)?;
            Ok(data.to_vec())
        };
        Ok((take(&self.outputs[0])?, take(&self.outputs[1])?))
    }
}
