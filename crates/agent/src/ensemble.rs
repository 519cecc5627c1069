//! Several trained networks in one policy file, flown as one follower: the
//! mean of their Q-values. Students of different seeds err in different
//! worlds, and their mean follows longer than any one of them
//! (docs/results.md); packing them makes that follower one file that every
//! reader of policy files (eval, the guard, `export onnx`, the Python
//! package) takes like any other.
//!
//! The file is a safetensors file like a policy file, with
//! `format = "skyfollow-d3qn-ensemble"`, `members = N`, the shared
//! `frames`/`height`/`width`/`n_actions`/`actions`, and member `i`'s
//! tensors under `m{i}.` (`m0.conv1.weight`, ...). A reader that knows only
//! single networks refuses it by its format instead of flying one member.

use crate::agent::{take_params, POLICY_FORMAT};
use crate::io::{f32_tensors_from_bytes, read_metadata, save_f32_tensors, NamedF32};
use crate::qnet::{param_shapes, PARAM_NAMES};
use crate::{AgentError, ObsShape, Policy};
use std::collections::HashMap;
use std::path::Path;

/// The `format` metadata of a packed ensemble.
pub const ENSEMBLE_FORMAT: &str = "skyfollow-d3qn-ensemble";
/// The metadata key holding the number of members.
pub const MEMBERS_KEY: &str = "members";
/// The most members a file may hold (each is a whole network to run per step).
pub const MAX_MEMBERS: usize = 32;
/// The metadata keys every member must share and the file carries: the
/// action table, and what the frames carry painted (the drone's own state,
/// its remembered surroundings, the person's last sighting).
const SHARED_KEYS: [&str; 4] = ["actions", "proprio", "scan", "target"];

/// How many networks a policy file's metadata says it holds: 1 for a
/// policy file, `members` (2 to [`MAX_MEMBERS`]) for an ensemble; an error
/// naming the file for anything else.
pub fn member_count(meta: &HashMap<String, String>, origin: &str) -> Result<usize, AgentError> {
    let bad = |m: String| Err(AgentError::Format(format!("{origin}: {m}")));
    match meta.get("format").map(String::as_str) {
        Some(POLICY_FORMAT) => Ok(1),
        Some(ENSEMBLE_FORMAT) => {
            let n = meta
                .get(MEMBERS_KEY)
                .map(String::as_str)
                .unwrap_or("missing");
            match n.parse::<usize>() {
                Ok(k) if (2..=MAX_MEMBERS).contains(&k) => Ok(k),
                _ => bad(format!(
                    "metadata `{MEMBERS_KEY}` = {n:?}, expected a count from 2 to {MAX_MEMBERS}"
                )),
            }
        }
        other => bad(format!(
            "not a skyfollow D3QN policy (format {:?}, expected {POLICY_FORMAT:?} or \
             {ENSEMBLE_FORMAT:?})",
            other.unwrap_or("missing")
        )),
    }
}

/// Member `i`'s tensor-name prefix in a file of `n` members (`""` for a
/// single network).
pub fn prefix(n: usize, i: usize) -> String {
    if n == 1 {
        String::new()
    } else {
        format!("m{i}.")
    }
}

/// Every member's parameters in [`PARAM_NAMES`] order, PyTorch layout,
/// each name and shape checked against `shape` and `n_actions`.
pub(crate) fn read_members(
    bytes: &[u8],
    origin: &str,
    shape: ObsShape,
    n_actions: usize,
) -> Result<Vec<Vec<Vec<f32>>>, AgentError> {
    let (mut t, meta) = f32_tensors_from_bytes(bytes, origin)?;
    let n = member_count(&meta, origin)?;
    let shapes = param_shapes(shape, n_actions)?;
    (0..n)
        .map(|i| take_params(&mut t, &prefix(n, i), origin, &shapes))
        .collect()
}

impl Policy {
    /// Every network of a policy file's bytes: one for a policy file, each
    /// member for a packed ensemble (fly the mean of their Q-values). Checked
    /// as [`Policy::from_bytes`] checks a single one.
    pub fn members_from_bytes(
        bytes: &[u8],
        origin: &str,
        shape: ObsShape,
        n_actions: usize,
    ) -> Result<Vec<Policy>, AgentError> {
        Policy::check_fit(bytes, origin, shape, n_actions)?;
        read_members(bytes, origin, shape, n_actions)?
            .iter()
            .map(|p| Policy::from_params(shape, n_actions, p))
            .collect()
    }

    /// [`Self::members_from_bytes`] of the file at `path`.
    pub fn load_members(
        path: &Path,
        shape: ObsShape,
        n_actions: usize,
    ) -> Result<Vec<Policy>, AgentError> {
        let bytes = std::fs::read(path).map_err(|e| AgentError::io(path, e))?;
        Self::members_from_bytes(&bytes, &path.display().to_string(), shape, n_actions)
    }
}

/// Packs the networks of `sources` (`(bytes, name)` of policy files, or of
/// ensembles, whose members are taken one by one) into the ensemble file
/// `out`, atomically. They must share the observation shape, the action
/// count and the action table; a mismatch is an error naming both files.
/// Returns the number of members written.
pub fn pack(sources: &[(Vec<u8>, String)], out: &Path) -> Result<usize, AgentError> {
    let Some((first, first_name)) = sources.first() else {
        return Err(AgentError::Config(
            "no policy files to pack: expected at least two".into(),
        ));
    };
    let (shape, n_actions) = Policy::shape_of(&first[..], first_name)?;
    let first_meta = read_metadata(&first[..], first_name)?;
    let shared: Vec<(&str, Option<&String>)> = SHARED_KEYS
        .iter()
        .map(|&k| (k, first_meta.get(k)))
        .collect();
    let mut members = Vec::new();
    for (bytes, name) in sources {
        Policy::check_fit(bytes, name, shape, n_actions).map_err(|e| {
            AgentError::Format(format!("{e} (the first file, {first_name}, sets it)"))
        })?;
        let theirs = read_metadata(&bytes[..], name)?;
        for &(key, want) in &shared {
            if theirs.get(key) != want {
                return Err(AgentError::Format(format!(
                    "{name}: its metadata `{key}` (the action table, or the state in its frames) \
                     differs from {first_name}'s: the members of an ensemble must see and command \
                     alike"
                )));
            }
        }
        members.extend(read_members(bytes, name, shape, n_actions)?);
    }
    let n = members.len();
    if !(2..=MAX_MEMBERS).contains(&n) {
        return Err(AgentError::Config(format!(
            "{n} networks to pack: expected 2 to {MAX_MEMBERS}"
        )));
    }
    let shapes = param_shapes(shape, n_actions)?;
    let tensors: NamedF32 = members
        .into_iter()
        .enumerate()
        .flat_map(|(i, params)| {
            let shapes = &shapes;
            PARAM_NAMES
                .iter()
                .zip(shapes)
                .zip(params)
                .map(move |((name, s), d)| (format!("{}{name}", prefix(n, i)), s.clone(), d))
        })
        .collect();
    let mut meta: HashMap<String, String> = [
        ("format", ENSEMBLE_FORMAT.to_string()),
        (MEMBERS_KEY, n.to_string()),
        ("frames", shape.frames.to_string()),
        ("height", shape.height.to_string()),
        ("width", shape.width.to_string()),
        ("n_actions", n_actions.to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    for (key, v) in shared {
        if let Some(v) = v {
            meta.insert(key.into(), v.clone());
        }
    }
    save_f32_tensors(out, &tensors, meta)?;
    Ok(n)
}
