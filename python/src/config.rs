//! The env's configuration: the env-relevant sections of a run config.
//!
//! A run-config TOML file (`configs/*.toml`, `skyfollow config
//! --print-defaults`) loads as it is: `world`, `[worlds]`, `[sim]`, `[task]`
//! and `[detector]` configure the env with the same keys, defaults and checks as
//! `skyfollow train`/`eval`; the trainer's sections (`seed`, `[agent]`,
//! `[train]`, `[servo]`, `[planner]`, `[guard]`, `[airsim]`, `[fly]`) are accepted in a file and ignored, so
//! the file a run was trained with gives the env it was trained on. Python
//! overrides are merged on top as a TOML tree and the whole is parsed once,
//! so a bad key is named by serde whether it came from the file or a dict.

use serde::Deserialize;
use skyfollow_sim::world::{WorldSource, WorldsConfig};
use skyfollow_sim::{EmbeddedSim, SimConfig};
use skyfollow_task::{FollowEnv, GroundTruthConfig, GroundTruthDetector, TaskConfig};

/// The follow task over the embedded simulator with the ground-truth
/// detector: the only backend an in-process env can have.
pub type RustEnv = FollowEnv<EmbeddedSim, GroundTruthDetector>;

/// Sections of a run config that configure skyfollow's trainer, not the env.
pub const TRAINER_KEYS: [&str; 8] = [
    "seed", "agent", "train", "servo", "planner", "guard", "airsim", "fly",
];

/// The env-relevant part of a run config. Defaults are the run config's.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// World name (`simple`, `hallway`, `tiny`), path to a world file, or
    /// `generated`: the generated world of each episode's seed, drawn from
    /// `[worlds]` as `skyfollow train` draws it.
    pub world: String,
    /// `[worlds]`: the world seeds and generator ranges of `generated`.
    pub worlds: WorldsConfig,
    pub sim: SimConfig,
    pub task: TaskConfig,
    pub detector: DetectorSection,
    // The trainer's sections: parsed only so that run configs load.
    seed: Option<toml::Value>,
    agent: Option<toml::Value>,
    train: Option<toml::Value>,
    servo: Option<toml::Value>,
    planner: Option<toml::Value>,
    guard: Option<toml::Value>,
    airsim: Option<toml::Value>,
    fly: Option<toml::Value>,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            world: "simple".into(),
            worlds: WorldsConfig::default(),
            sim: SimConfig::default(),
            task: TaskConfig::default(),
            detector: DetectorSection::default(),
            seed: None,
            agent: None,
            train: None,
            servo: None,
            planner: None,
            guard: None,
            airsim: None,
            fly: None,
        }
    }
}

/// `[detector]`: only the ground-truth detector runs in process, on the
/// camera's own segmentation image.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorSection {
    /// `detector.kind`: only `"ground-truth"` (the run config's default,
    /// also when absent) here.
    pub kind: Option<String>,
    /// The detector's own image size (`skyfollow train`'s
    /// `detector.image_width`/`image_height`): only 0, the camera's size,
    /// here.
    pub image_width: usize,
    pub image_height: usize,
    pub ground_truth: GroundTruthConfig,
    // `[detector.ssdlite]`: parsed only so that run configs load.
    ssdlite: Option<toml::Value>,
}

/// Deep-merges `over` into `base`: tables merge key by key, anything else
/// (numbers, strings, arrays such as `task.actions`) is replaced whole.
pub fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Parses the merged tree; `origin` names where it came from in errors.
pub fn parse(tree: toml::Table, origin: &str) -> Result<EnvConfig, String> {
    // Through text, so that serde's message quotes the offending line.
    let text = toml::to_string(&tree).map_err(|e| format!("{origin}: {e}"))?;
    let cfg: EnvConfig = toml::from_str(&text).map_err(|e| format!("{origin}: {e}"))?;
    // The message names its key (`sim.KEY`), as `skyfollow train`'s does.
    cfg.sim.validate().map_err(|e| format!("{origin}: {e}"))?;
    cfg.task.validate().map_err(|e| format!("{origin}: {e}"))?;
    if let Some(kind) = cfg
        .detector
        .kind
        .as_deref()
        .filter(|&k| k != "ground-truth")
    {
        return Err(format!(
            "{origin}: bad value for `detector.kind`: {kind:?}: the Python env runs the \
             embedded simulator in process, whose only detector is \"ground-truth\""
        ));
    }
    let d = &cfg.detector;
    if (d.image_width, d.image_height) != (0, 0) {
        return Err(format!(
            "{origin}: bad value for `detector.image_width` x `detector.image_height`: {} x {}: \
             expected 0 x 0 (the Python env's ground-truth detector reads the camera's own \
             segmentation image)",
            d.image_width, d.image_height
        ));
    }
    Ok(cfg)
}

/// The Rust env of `cfg`, built as `skyfollow train` builds it for the
/// embedded backend (crates/train/src/setup.rs).
pub fn build_env(cfg: &EnvConfig) -> Result<RustEnv, String> {
    let source = WorldSource::from_spec(&cfg.world, &cfg.worlds)
        .map_err(|e| format!("world {:?}: {e}", cfg.world))?;
    let sim = EmbeddedSim::from_source(source, cfg.sim.clone())
        .map_err(|e| format!("world {:?}: {e}", cfg.world))?;
    let detector =
        GroundTruthDetector::new(cfg.detector.ground_truth.clone()).map_err(|e| e.to_string())?;
    FollowEnv::new(sim, detector, cfg.task.clone()).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(s: &str) -> toml::Table {
        toml::from_str(s).unwrap()
    }

    #[test]
    fn run_configs_load_and_trainer_sections_are_ignored() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs");
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            let text = std::fs::read_to_string(&p).unwrap();
            parse(table(&text), &p.display().to_string()).unwrap();
        }
    }

    #[test]
    fn overrides_merge_into_tables_and_replace_leaves() {
        let mut base =
            table("world = \"hallway\"\n[task]\nmax_steps = 600\ncontrol_period = 0.5\n");
        merge(&mut base, table("[task]\nmax_steps = 7\n"));
        let cfg = parse(base, "t").unwrap();
        assert_eq!((cfg.task.max_steps, cfg.task.control_period), (7, 0.5));
        assert_eq!(cfg.world, "hallway");
    }

    #[test]
    fn bad_keys_and_values_are_named() {
        let e = parse(table("[task]\nmax_stepz = 3\n"), "t").unwrap_err();
        assert!(e.contains("max_stepz"), "{e}");
        let e = parse(table("[task]\nmax_steps = 0\n"), "t").unwrap_err();
        assert!(e.contains("task.max_steps"), "{e}");
        let e = parse(table("[detector]\nkind = \"ssdlite\"\n"), "t").unwrap_err();
        assert!(e.contains("detector.kind"), "{e}");
        let e = parse(table("[detector]\nimage_width = 64\n"), "t").unwrap_err();
        assert!(
            e.contains("detector.image_width") && e.contains("64 x 0"),
            "{e}"
        );
    }
}
