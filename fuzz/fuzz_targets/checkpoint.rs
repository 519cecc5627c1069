//! A checkpoint as `train --resume` reads it: `agent_state.json`, the two
//! networks, the optimizer, the replay buffer (`Agent::load_checkpoint_from`)
//! and the trainer's `trainer.json` (`TrainerState::from_json`).
//!
//! The harness saves a real checkpoint of a tiny agent once (1x36x36
//! observations, 3 actions, an 8-frame replay buffer); each input replaces
//! one of its files: the first byte picks which (mod 6), the rest is that
//! file. Every file of a damaged checkpoint must be refused with an error
//! naming it, never a panic or an unbounded allocation.
#![no_main]

use libfuzzer_sys::fuzz_target;
use skyfollow_agent::{Agent, AgentConfig, AgentError, ObsShape};
use skyfollow_train::run::TrainerState;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const FILES: [&str; 6] = [
    "agent_state.json",
    "online.safetensors",
    "target.safetensors",
    "optimizer.safetensors",
    "replay.safetensors",
    "trainer.json",
];
const SHAPE: ObsShape = ObsShape {
    frames: 1,
    height: 36,
    width: 36,
};
const ACTIONS: usize = 3;

fn config() -> AgentConfig {
    AgentConfig {
        buffer_size: 8,
        batch_size: 2,
        learning_starts: 0,
        save_replay: true,
        ..AgentConfig::default()
    }
}

fn agent() -> Agent {
    Agent::new(config(), SHAPE, ACTIONS, 100, 7).expect("a tiny agent")
}

/// The real checkpoint's files, by name.
fn base() -> &'static HashMap<String, Vec<u8>> {
    static BASE: OnceLock<HashMap<String, Vec<u8>>> = OnceLock::new();
    BASE.get_or_init(|| {
        let dir = tempfile::tempdir().expect("a temporary directory");
        let mut a = agent();
        let frame = vec![7u8; SHAPE.frame_len()];
        a.observe_reset(&frame).unwrap();
        for i in 0..5 {
            a.observe_step(i % ACTIONS, 0.5, &frame, false, false).unwrap();
        }
        a.save_checkpoint(dir.path()).unwrap();
        let mut files: HashMap<String, Vec<u8>> = FILES[..5]
            .iter()
            .map(|f| (f.to_string(), std::fs::read(dir.path().join(f)).unwrap()))
            .collect();
        files.insert(
            "trainer.json".into(),
            br#"{"step":5,"episode":0,"episode_actions":[0,1,2,0,1],"loss_sum":0.0,"loss_count":0,"updates":0,"best_eval_return":null,"metrics_len":10,"evals_len":10,"events_file":"events.out.tfevents.1.skyfollow","events_len":10}"#.to_vec(),
        );
        if let Some(dir) = std::env::var_os("FUZZ_WRITE_SEEDS") {
            write_seeds(Path::new(&dir), &files);
        }
        files
    })
}

/// Writes one seed per file (`FUZZ_WRITE_SEEDS=DIR`, which scripts/fuzz.sh sets before each run):
/// the selector byte, then the file; the networks and the optimizer cut to
/// their header and 1 kB of data (whole, they are 0.5 to 1 MB each).
fn write_seeds(dir: &Path, files: &HashMap<String, Vec<u8>>) {
    std::fs::create_dir_all(dir).unwrap();
    for (i, name) in FILES.iter().enumerate() {
        let bytes = &files[*name];
        let keep = if name.ends_with(".safetensors") && *name != "replay.safetensors" {
            let header = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
            (8 + header + 1024).min(bytes.len())
        } else {
            bytes.len()
        };
        let mut seed = vec![i as u8];
        seed.extend_from_slice(&bytes[..keep]);
        std::fs::write(dir.join(name), seed).unwrap();
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    let replaced = FILES[which as usize % FILES.len()];
    let dir = Path::new("ckpt");
    let read = |p: &Path| -> Result<Vec<u8>, AgentError> {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if name == replaced {
            Ok(rest.to_vec())
        } else {
            base().get(name).cloned().ok_or_else(|| AgentError::Io {
                path: p.to_path_buf(),
                source: std::io::Error::from(std::io::ErrorKind::NotFound),
            })
        }
    };
    if replaced == "trainer.json" {
        let len = |name: &str| -> Option<u64> {
            (name == "events.out.tfevents.1.skyfollow" || name.ends_with(".csv")).then_some(10)
        };
        let _ =
            TrainerState::from_json(rest, &PathBuf::from("ckpt/trainer.json"), ACTIONS, 100, len);
    } else {
        let mut a = agent();
        if a.load_checkpoint_from(dir, read).is_ok() {
            // What resume does next: act, store, learn. A checkpoint that
            // loads must be one the agent can go on from.
            let frame = vec![9u8; SHAPE.frame_len()];
            let (action, _) = a.act(&frame, 6).expect("acts");
            a.observe_step(action, 0.0, &frame, false, false)
                .expect("stores");
            a.train_step(8).expect("learns");
        }
    }
});
