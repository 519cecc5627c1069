//! Errors and atomic file writes.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Everything the agent can fail on, with the offending value named.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// A bad configuration value.
    #[error("invalid agent config: {0}")]
    Config(String),
    /// Data of the wrong size (an observation, a frame, an action).
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// A file that is not what it should be (checkpoint, policy, replay).
    #[error("bad file: {0}")]
    Format(String),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// candle's error without the backtrace candle attaches when
    /// `RUST_BACKTRACE` is set: a user-facing message, not a debugging dump.
    #[error(transparent)]
    Candle(candle_core::Error),
    #[error("safetensors: {0}")]
    SafeTensors(#[from] safetensors::SafeTensorError),
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
}

impl AgentError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        AgentError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Writes a file atomically: into `path.tmp` first, flushed, then renamed
/// over `path`, so an interrupted write never leaves a truncated file.
pub fn write_atomic(
    path: &Path,
    f: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> Result<(), AgentError>,
) -> Result<(), AgentError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let file = std::fs::File::create(&tmp).map_err(|e| AgentError::io(&tmp, e))?;
    let mut w = std::io::BufWriter::new(file);
    f(&mut w)?;
    w.flush().map_err(|e| AgentError::io(&tmp, e))?;
    w.get_ref()
        .sync_all()
        .map_err(|e| AgentError::io(&tmp, e))?;
    drop(w);
    std::fs::rename(&tmp, path).map_err(|e| AgentError::io(path, e))
}

impl From<candle_core::Error> for AgentError {
    fn from(e: candle_core::Error) -> Self {
        AgentError::Candle(without_backtrace(e))
    }
}

/// `e` with candle's `WithBacktrace` wrappers removed (they sit outermost or
/// under context wrappers, whose messages are kept).
pub fn without_backtrace(e: candle_core::Error) -> candle_core::Error {
    use candle_core::Error as E;
    match e {
        E::WithBacktrace { inner, .. } => without_backtrace(*inner),
        E::Context { inner, context } => E::Context {
            inner: Box::new(without_backtrace(*inner)),
            context,
        },
        E::WithPath { inner, path } => E::WithPath {
            inner: Box::new(without_backtrace(*inner)),
            path,
        },
        other => other,
    }
}

impl From<std::io::Error> for AgentError {
    fn from(e: std::io::Error) -> Self {
        AgentError::Io {
            path: PathBuf::new(),
            source: e,
        }
    }
}

/// Named f32 tensors as `(name, shape, data)`.
pub type NamedF32 = Vec<(String, Vec<usize>, Vec<f32>)>;

/// Writes f32 tensors and string metadata to a safetensors file, atomically.
pub fn save_f32_tensors(
    path: &Path,
    tensors: &NamedF32,
    meta: std::collections::HashMap<String, String>,
) -> Result<(), AgentError> {
    let bytes: Vec<Vec<u8>> = tensors
        .iter()
        .map(|(_, _, d)| d.iter().flat_map(|x| x.to_le_bytes()).collect())
        .collect();
    let views = tensors
        .iter()
        .zip(bytes.iter())
        .map(|((n, s, _), b)| {
            Ok((
                n.clone(),
                safetensors::tensor::TensorView::new(safetensors::Dtype::F32, s.clone(), b)?,
            ))
        })
        .collect::<Result<Vec<_>, AgentError>>()?;
    let out = deterministic_header(safetensors::serialize(views, Some(meta))?);
    write_atomic(path, |w| Ok(w.write_all(&out)?))
}

/// safetensors writes its metadata from a `HashMap`, so two saves of the
/// same tensors can differ in key order. Rewrites the header with sorted keys
/// (same length: the same characters in another order), so identical state
/// gives identical files, which exact-resume checks rely on.
pub fn deterministic_header(mut bytes: Vec<u8>) -> Vec<u8> {
    fn sorted(v: serde_json::Value) -> serde_json::Value {
        match v {
            serde_json::Value::Object(m) => {
                let b: std::collections::BTreeMap<String, serde_json::Value> =
                    m.into_iter().map(|(k, v)| (k, sorted(v))).collect();
                serde_json::to_value(b).unwrap_or(serde_json::Value::Null)
            }
            other => other,
        }
    }
    let Some(len) = bytes
        .get(..8)
        .map(|b| u64::from_le_bytes(b.try_into().unwrap()) as usize)
    else {
        return bytes;
    };
    let Some(header) = bytes.get(8..8 + len) else {
        return bytes;
    };
    let Ok(v) = serde_json::from_slice::<serde_json::Value>(header) else {
        return bytes;
    };
    let Ok(mut text) = serde_json::to_vec(&sorted(v)) else {
        return bytes;
    };
    if text.len() > len {
        return bytes;
    }
    text.resize(len, b' ');
    bytes[8..8 + len].copy_from_slice(&text);
    bytes
}

/// Reads only the metadata of a safetensors file (its header, not the tensors).
pub fn load_metadata(path: &Path) -> Result<std::collections::HashMap<String, String>, AgentError> {
    let f = std::fs::File::open(path).map_err(|e| AgentError::io(path, e))?;
    read_metadata(f, &path.display().to_string())
}

/// The metadata of the safetensors file `r` reads, consuming only its
/// header; `origin` names the file in errors.
pub fn read_metadata(
    r: impl std::io::Read,
    origin: &str,
) -> Result<std::collections::HashMap<String, String>, AgentError> {
    use std::io::Read;
    let bad = |e: String| AgentError::Format(format!("{origin}: not a safetensors file: {e}"));
    let mut r = r;
    let mut len = [0u8; 8];
    r.read_exact(&mut len).map_err(|e| bad(e.to_string()))?;
    let n = u64::from_le_bytes(len);
    // safetensors caps its header at 100 MB; refuse anything larger before allocating.
    if n > 100_000_000 {
        return Err(bad(format!("header of {n} bytes")));
    }
    let mut text = Vec::new();
    r.take(n)
        .read_to_end(&mut text)
        .map_err(|e| bad(e.to_string()))?;
    // The header is JSON: `{"__metadata__": {key: value}, tensor: {...}, ...}`.
    #[derive(serde::Deserialize)]
    struct Header {
        #[serde(rename = "__metadata__", default)]
        metadata: std::collections::HashMap<String, String>,
    }
    let h: Header = serde_json::from_slice(&text).map_err(|e| bad(e.to_string()))?;
    Ok(h.metadata)
}

/// Every f32 tensor and the metadata, as [`f32_tensors_from_bytes`] returns them.
pub type F32Tensors = (
    std::collections::HashMap<String, (Vec<usize>, Vec<f32>)>,
    std::collections::HashMap<String, String>,
);

/// Reads every f32 tensor and the metadata of a safetensors file.
pub fn load_f32_tensors(path: &Path) -> Result<F32Tensors, AgentError> {
    let bytes = std::fs::read(path).map_err(|e| AgentError::io(path, e))?;
    f32_tensors_from_bytes(&bytes, &path.display().to_string())
}

/// Every f32 tensor and the metadata of a safetensors file's bytes;
/// `origin` names the file in errors.
pub fn f32_tensors_from_bytes(bytes: &[u8], origin: &str) -> Result<F32Tensors, AgentError> {
    let bad = |e: safetensors::SafeTensorError| {
        AgentError::Format(format!("{origin}: not a safetensors file: {e}"))
    };
    let (_, header) = safetensors::SafeTensors::read_metadata(bytes).map_err(bad)?;
    let meta = header.metadata().clone().unwrap_or_default();
    let st = safetensors::SafeTensors::deserialize(bytes).map_err(bad)?;
    let mut out = std::collections::HashMap::new();
    for (name, view) in st.tensors() {
        if view.dtype() != safetensors::Dtype::F32 {
            return Err(AgentError::Format(format!(
                "{origin}: tensor {name:?} is {:?}, expected F32",
                view.dtype()
            )));
        }
        let data = view
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        out.insert(name, (view.shape().to_vec(), data));
    }
    Ok((out, meta))
}
