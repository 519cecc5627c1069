//! A policy file (`eval --policy FILE.safetensors`) through what eval does
//! with it: read the observation shape from its metadata
//! (`Policy::shape_of`), load the network for that shape
//! (`Policy::from_bytes`) and compute Q-values of one observation.
//!
//! Two input forms (first byte even / odd):
//! - even: the rest is the file as it is;
//! - odd: the rest is a safetensors header (JSON); the harness adds the
//!   8-byte length in front and zeros for the tensor data it claims (up to
//!   8 MiB), so that small inputs reach the whole loader. A real policy is
//!   600 kB: too large a seed to mutate well.
#![no_main]

use libfuzzer_sys::fuzz_target;
use skyfollow_agent::Policy;

/// Most tensor data the harness synthesises for a header.
const MAX_DATA: usize = 8 << 20;

fn file_from_header(header: &[u8]) -> Vec<u8> {
    // The end of the last tensor's `data_offsets`.
    let end = serde_json::from_slice::<serde_json::Value>(header)
        .ok()
        .and_then(|v| {
            v.as_object()?
                .values()
                .filter_map(|t| t.get("data_offsets")?.get(1)?.as_u64())
                .max()
        })
        .unwrap_or(0)
        .min(MAX_DATA as u64) as usize;
    let mut file = (header.len() as u64).to_le_bytes().to_vec();
    file.extend_from_slice(header);
    file.resize(file.len() + end, 0);
    file
}

/// Writes the seeds (`FUZZ_WRITE_SEEDS=DIR`, which scripts/fuzz.sh sets before each run): a
/// real policy of a tiny agent (1x36x36 observations, 3 actions) as its
/// header alone (odd first byte) and cut to its header and 1 kB of data
/// (even first byte).
fn write_seeds(dir: &std::path::Path) {
    use skyfollow_agent::{Agent, AgentConfig, ObsShape};
    let shape = ObsShape {
        frames: 1,
        height: 36,
        width: 36,
    };
    let agent = Agent::new(AgentConfig::default(), shape, 3, 100, 1).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("tiny.safetensors");
    agent.save_weights(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let header = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    std::fs::create_dir_all(dir).unwrap();
    let mut seed = vec![1u8];
    seed.extend_from_slice(&bytes[8..8 + header]);
    std::fs::write(dir.join("tiny-header"), seed).unwrap();
    let mut seed = vec![0u8];
    seed.extend_from_slice(&bytes[..8 + header + 1024]);
    std::fs::write(dir.join("tiny-cut"), seed).unwrap();
}

fuzz_target!(|data: &[u8]| {
    static SEEDS: std::sync::Once = std::sync::Once::new();
    SEEDS.call_once(|| {
        if let Some(dir) = std::env::var_os("FUZZ_WRITE_SEEDS") {
            write_seeds(std::path::Path::new(&dir));
        }
    });
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let synthesised;
    let file = if mode % 2 == 0 {
        rest
    } else {
        synthesised = file_from_header(rest);
        &synthesised
    };
    let Ok((shape, n_actions)) = Policy::shape_of(file, "fuzz.safetensors") else {
        return;
    };
    let Ok(policy) = Policy::from_bytes(file, "fuzz.safetensors", shape, n_actions) else {
        return;
    };
    let obs = vec![128u8; shape.len()];
    let q = policy
        .q_values(&obs)
        .expect("the observation has the policy's shape");
    assert_eq!(q.len(), n_actions);
});
