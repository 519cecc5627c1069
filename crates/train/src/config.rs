//! The run configuration: one TOML file with a section per part of the loop.
//!
//! `configs/defaults.toml` is the one place every default is written down
//! with its meaning (`skyfollow config --print-defaults` prints it); the
//! structs below declare the same defaults, and a test keeps the two equal.
//! Unknown keys are errors that name the key.

use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub use skyfollow_agent::AgentConfig;
pub use skyfollow_airsim::AirSimConfig;
pub use skyfollow_detect::SsdliteConfig;
pub use skyfollow_mavlink::FlyConfig;
pub use skyfollow_sim::world::{GeneratorConfig, WorldsConfig};
pub use skyfollow_sim::SimConfig;
use skyfollow_task::policy::{GuardConfig, PlannerConfig, ServoConfig};
pub use skyfollow_task::{GroundTruthConfig, TaskConfig};

/// The documented defaults, shipped in the binary.
pub const DEFAULTS_TOML: &str = include_str!("../../../configs/defaults.toml");

/// A whole run: world, seed, and every part's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// World name (`simple`, `hallway`, `tiny`), path to a world file, or
    /// `generated` (a generated world per episode, drawn from `[worlds]`).
    pub world: String,
    /// Seed of the run: network init, replay sampling, exploration, episodes.
    pub seed: u64,
    /// The generated worlds of `world = "generated"`.
    pub worlds: WorldsConfig,
    pub sim: SimConfig,
    pub task: TaskConfig,
    pub detector: DetectorConfig,
    pub agent: AgentConfig,
    pub train: TrainConfig,
    pub servo: ServoConfig,
    /// The privileged planner (`--policy planner`, `train.teacher = "planner"`).
    pub planner: PlannerConfig,
    /// The safety layer round trained followers (`[guard]`, off by default).
    pub guard: GuardConfig,
    /// The AirSim backend's settings (`--backend airsim`).
    pub airsim: AirSimConfig,
    /// `skyfollow fly`'s settings: autopilot, setpoint stream, clamps,
    /// fence and failsafes (crates/mavlink, docs/flying.md).
    pub fly: FlyConfig,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            world: "simple".into(),
            seed: 0,
            worlds: WorldsConfig::default(),
            sim: SimConfig::default(),
            task: TaskConfig::default(),
            detector: DetectorConfig::default(),
            agent: AgentConfig::default(),
            train: TrainConfig::default(),
            servo: ServoConfig::default(),
            planner: PlannerConfig::default(),
            guard: GuardConfig::default(),
            airsim: AirSimConfig::default(),
            fly: FlyConfig::default(),
        }
    }
}

/// `[detector]`: which detector finds the person, and its settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    /// `ground-truth` (segmentation image; the default for the embedded
    /// worlds), `ssdlite` (CNN on the scene image; build with `--features
    /// ssdlite`), or `airsim-detections` (AirSim's own, AirSim backend only).
    pub kind: String,
    /// Width in pixels of the images the detector reads (Scene for
    /// `ssdlite`, Segmentation for `ground-truth`), rendered by the embedded
    /// simulator apart from the depth camera (`[sim] width`), so the
    /// observation's size does not limit what the detector sees. 0: the
    /// detector's own (see [`DetectorConfig::image_size`]).
    pub image_width: usize,
    /// Height in pixels; 0: from the width at the camera's aspect ratio.
    pub image_height: usize,
    pub ground_truth: GroundTruthConfig,
    pub ssdlite: SsdliteConfig,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            kind: "ground-truth".into(),
            image_width: 0,
            image_height: 0,
            ground_truth: GroundTruthConfig::default(),
            ssdlite: SsdliteConfig::default(),
        }
    }
}

/// The detectors `detector.kind` names.
pub const DETECTORS: [&str; 3] = ["ground-truth", "ssdlite", "airsim-detections"];

impl DetectorConfig {
    /// The size the embedded simulator renders the detector's images at,
    /// for a `camera_width x camera_height` depth camera: `image_width x
    /// image_height`, a side left 0 following the camera's aspect ratio;
    /// with both 0, `ssdlite` gets its network input's width
    /// (`ssdlite.graph.width`, 300) and the others the camera's size.
    pub fn image_size(&self, camera_width: usize, camera_height: usize) -> (usize, usize) {
        let aspect = camera_width as f64 / camera_height as f64;
        let from_width = |w: usize| (w, ((w as f64 / aspect).round() as usize).max(1));
        match (self.image_width, self.image_height) {
            (0, 0) if self.kind == "ssdlite" => from_width(self.ssdlite.graph.width),
            (0, 0) => (camera_width, camera_height),
            (0, h) => (((h as f64 * aspect).round() as usize).max(1), h),
            (w, 0) => from_width(w),
            (w, h) => (w, h),
        }
    }

    /// Checks the values serde cannot, for a `[sim]` camera of
    /// `camera_width x camera_height`.
    pub fn validate(&self, camera_width: usize, camera_height: usize) -> anyhow::Result<()> {
        if !DETECTORS.contains(&self.kind.as_str()) {
            bail!(
                "bad value for `detector.kind`: {:?}: expected one of {}",
                self.kind,
                DETECTORS.join(", ")
            );
        }
        let (w, h) = self.image_size(camera_width, camera_height);
        skyfollow_sim::check_image_size(w, h, camera_width, camera_height).map_err(|e| {
            anyhow::anyhow!(
                "bad value for `detector.image_width` x `detector.image_height` ({} x {}): {e}",
                self.image_width,
                self.image_height
            )
        })?;
        self.ssdlite
            .validate()
            .map_err(|e| anyhow::anyhow!("[detector.ssdlite] {e}"))?;
        Ok(())
    }
}

/// `[train]`: the run's length, checkpoints and evaluations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Environment steps of the whole run (exploration schedules scale to it).
    pub total_steps: u64,
    /// Write a checkpoint every this many steps (and at the end or on Ctrl-C).
    pub checkpoint_every: u64,
    /// Checkpoints kept on disk (the newest ones).
    pub keep_checkpoints: usize,
    /// Greedy evaluation every this many steps (0: only at the end); the best
    /// by follow rate (ties by mean return) is saved as `best.safetensors`.
    pub eval_every: u64,
    /// Episodes per evaluation.
    pub eval_episodes: usize,
    /// Seed of the first evaluation episode (episode `i` uses `eval_seed + i`),
    /// kept apart from the training episodes' seeds.
    pub eval_seed: u64,
    /// Write loss/Q scalars to TensorBoard every this many updates.
    pub log_every_updates: u64,
    /// Demonstrations, off when empty: `servo` (with the `[servo]` settings)
    /// or `planner` (the privileged planner, `[planner]`) flies some early episodes instead of the agent. Their transitions go
    /// to the replay buffer like the agent's own, so off-policy Q-learning
    /// learns from a behaviour exploration rarely finds (the pass-under servo
    /// in the Hallway); metrics.csv marks those episodes `teacher`.
    pub teacher: String,
    /// The first `teacher_fraction * total_steps` steps are where episodes
    /// may be the teacher's.
    pub teacher_fraction: f64,
    /// Probability that an episode starting in that window is the
    /// teacher's, drawn from the episode's seed (a resumed run draws the same).
    pub teacher_probability: f64,
    /// Which steps carry the teacher's action as a label for the imitation
    /// term (`agent.imitation_weight`): `flown` (default: the steps the
    /// teacher flew, DQfD's demonstrations) or `every-step` (also the
    /// agent's own steps in the teacher's window, labelled with what the
    /// teacher would have done there, as DAgger does).
    pub teacher_labels: String,
    /// The teacher steps in where the agent is about to do much worse than
    /// it would (an intervention, as HG-DAgger's expert takes the controls):
    /// on an agent-flown step whose action the teacher scores more than this
    /// above its own best (`Policy::action_costs`: the planner), the
    /// teacher's action is flown instead. The episode then goes on past the
    /// agent's mistake, into the states after it (a turn-back survived),
    /// which a crash would have ended unlabelled. In the teacher's cost
    /// units (the planner's collision costs about 1000, its usual gaps
    /// between actions under 1); `0` (default) is off.
    pub takeover_cost: f64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            total_steps: 200_000,
            checkpoint_every: 10_000,
            keep_checkpoints: 2,
            eval_every: 20_000,
            eval_episodes: 5,
            eval_seed: 1_000_000,
            log_every_updates: 100,
            teacher: String::new(),
            teacher_fraction: 0.3,
            teacher_probability: 0.5,
            teacher_labels: "flown".into(),
            takeover_cost: 0.0,
        }
    }
}

/// Deep-merges `top` into `base`: tables merge key by key, anything else
/// (numbers, strings, arrays) replaces.
fn merge(base: &mut toml::Table, top: toml::Table) {
    for (k, v) in top {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(t)) => merge(b, t),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Writes each float that is an `f32` (most config keys) as the `f32`'s
/// shortest decimal, `0.3` rather than serde's widening to
/// `0.30000001192092896`; reading it back gives the same `f32`, so a run's
/// config.toml resumes it exactly. (An `f64` key is left alone unless its
/// value is exactly an `f32`'s, which only a key written as such a widening
/// can be.)
fn shortest_f32s(v: &mut toml::Value) {
    match v {
        toml::Value::Float(f) => {
            let narrow = *f as f32;
            if narrow.is_finite() && narrow as f64 == *f {
                *f = narrow
                    .to_string()
                    .parse()
                    .expect("an f32's decimal is a float");
            }
        }
        toml::Value::Array(a) => a.iter_mut().for_each(shortest_f32s),
        toml::Value::Table(t) => t.iter_mut().for_each(|(_, x)| shortest_f32s(x)),
        _ => {}
    }
}

impl RunConfig {
    /// Parses a TOML run config; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> anyhow::Result<Self> {
        let cfg: RunConfig = toml::from_str(text).map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
        cfg.validate().with_context(|| origin.to_string())?;
        Ok(cfg)
    }

    /// Layers run configs and `KEY=VALUE` overrides: each file's keys
    /// replace the same keys of the files before it (tables merge, arrays
    /// such as `task.actions` are replaced whole), then each override sets
    /// one dotted key (`task.reward.lost_penalty=1.0`; the value is TOML, a
    /// bare word is a string). Unknown keys are errors that name them.
    pub fn layered(files: &[std::path::PathBuf], overrides: &[String]) -> anyhow::Result<Self> {
        let (merged, origin) = Self::layered_table(files, overrides)?;
        let cfg: RunConfig = toml::Value::Table(merged)
            .try_into()
            .map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
        cfg.validate().with_context(|| origin.clone())?;
        Ok(cfg)
    }

    /// Whether the layers of [`Self::layered`] name any of the dotted
    /// `keys` (e.g. `task.actions`) themselves, rather than leaving them
    /// to the defaults.
    pub fn layers_name(
        files: &[std::path::PathBuf],
        overrides: &[String],
        keys: &[&str],
    ) -> anyhow::Result<bool> {
        let (merged, _) = Self::layered_table(files, overrides)?;
        let named = |key: &str| {
            let mut table = &merged;
            let parts: Vec<&str> = key.split('.').collect();
            for part in &parts[..parts.len() - 1] {
                match table.get(*part).and_then(|v| v.as_table()) {
                    Some(t) => table = t,
                    None => return false,
                }
            }
            table.contains_key(parts[parts.len() - 1])
        };
        Ok(keys.iter().any(|k| named(k)))
    }

    /// The layers of [`Self::layered`] merged into one table, and their names.
    fn layered_table(
        files: &[std::path::PathBuf],
        overrides: &[String],
    ) -> anyhow::Result<(toml::Table, String)> {
        let mut merged = toml::Table::new();
        let mut origin = Vec::new();
        for path in files {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read config {}", path.display()))?;
            let table: toml::Table =
                toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            merge(&mut merged, table);
            origin.push(path.display().to_string());
        }
        for o in overrides {
            let (key, value) = o.split_once('=').ok_or_else(|| {
                anyhow::anyhow!("--set {o:?}: expected KEY=VALUE, e.g. task.max_steps=400")
            })?;
            let key = key.trim();
            let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(value.trim().to_string()));
            let mut table = &mut merged;
            let parts: Vec<&str> = key.split('.').collect();
            for part in &parts[..parts.len() - 1] {
                let entry = table
                    .entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                table = entry
                    .as_table_mut()
                    .ok_or_else(|| anyhow::anyhow!("--set {key}: `{part}` is not a table"))?;
            }
            table.insert(parts[parts.len() - 1].to_string(), value);
            origin.push(format!("--set {key}"));
        }
        let origin = if origin.is_empty() {
            "the defaults".to_string()
        } else {
            origin.join(" + ")
        };
        Ok((merged, origin))
    }

    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read config {}", path.display()))?;
        Self::from_toml(&text, &path.display().to_string())
    }

    pub fn to_toml(&self) -> String {
        let mut tree = toml::Value::try_from(self).expect("a RunConfig always serialises");
        shortest_f32s(&mut tree);
        toml::to_string_pretty(&tree).expect("a RunConfig always serialises")
    }

    /// Checks the values serde cannot.
    pub fn validate(&self) -> anyhow::Result<()> {
        self.sim.validate().map_err(anyhow::Error::msg)?;
        self.task.validate()?;
        self.worlds.validate()?;
        self.agent.validate()?;
        self.servo.validate()?;
        self.planner.validate()?;
        self.guard.validate()?;
        let o = &self.task.observation;
        self.agent.check_replay(o.width * o.height)?;
        let t = &self.train;
        if t.total_steps == 0 {
            bail!("bad value for `train.total_steps`: 0: expected a positive number of steps");
        }
        if t.checkpoint_every == 0 {
            bail!("bad value for `train.checkpoint_every`: 0: expected a positive number of steps");
        }
        if t.keep_checkpoints == 0 {
            bail!("bad value for `train.keep_checkpoints`: 0: expected at least 1");
        }
        if t.log_every_updates == 0 {
            bail!("bad value for `train.log_every_updates`: 0: expected at least 1");
        }
        if !["", "servo", "planner"].contains(&t.teacher.as_str()) {
            bail!(
                "bad value for `train.teacher`: {:?}: expected \"\" (off), \"servo\" or \"planner\"",
                t.teacher
            );
        }
        if !["flown", "every-step"].contains(&t.teacher_labels.as_str()) {
            bail!(
                "bad value for `train.teacher_labels`: {:?}: expected \"flown\" or \"every-step\"",
                t.teacher_labels
            );
        }
        for (k, v) in [
            ("teacher_fraction", t.teacher_fraction),
            ("teacher_probability", t.teacher_probability),
        ] {
            if !(0.0..=1.0).contains(&v) {
                bail!("bad value for `train.{k}`: {v}: expected a fraction from 0 to 1");
            }
        }
        if !(t.takeover_cost >= 0.0 && t.takeover_cost.is_finite()) {
            bail!(
                "bad value for `train.takeover_cost`: {}: expected 0 (off) or a positive number",
                t.takeover_cost
            );
        }
        self.airsim.validate().map_err(anyhow::Error::msg)?;
        self.fly.validate().map_err(anyhow::Error::msg)?;
        self.detector.validate(self.sim.width, self.sim.height)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The whole error (with its context chain) for a config that must be
    /// refused.
    fn refused(text: &str) -> String {
        format!("{:#}", RunConfig::from_toml(text, "x.toml").unwrap_err())
    }

    #[test]
    fn documented_defaults_equal_the_code_defaults() {
        let parsed = RunConfig::from_toml(DEFAULTS_TOML, "configs/defaults.toml").unwrap();
        assert_eq!(parsed, RunConfig::default());
        // Every key is written down, not only those whose value would differ.
        fn keys(prefix: &str, v: &toml::Value, out: &mut Vec<String>) {
            if let toml::Value::Table(t) = v {
                for (k, v) in t {
                    let key = format!("{prefix}{k}");
                    keys(&format!("{key}."), v, out);
                    out.push(key);
                }
            }
        }
        let (mut code, mut file) = (Vec::new(), Vec::new());
        keys(
            "",
            &toml::Value::try_from(RunConfig::default()).unwrap(),
            &mut code,
        );
        keys(
            "",
            &DEFAULTS_TOML.parse::<toml::Value>().unwrap(),
            &mut file,
        );
        let missing: Vec<&String> = code.iter().filter(|k| !file.contains(k)).collect();
        assert!(
            missing.is_empty(),
            "keys not in configs/defaults.toml: {missing:?}"
        );
    }

    #[test]
    fn every_shipped_config_parses() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                RunConfig::load(&p).unwrap_or_else(|e| panic!("{}: {e:#}", p.display()));
            }
        }
    }

    /// `compare`, `plot` and `train --resume` read a run directory's
    /// config.toml: every committed result must stay readable when keys are
    /// renamed or retired.
    #[test]
    fn every_committed_run_config_loads() {
        fn walk(dir: &Path, found: &mut Vec<std::path::PathBuf>) {
            for e in std::fs::read_dir(dir).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    walk(&p, found);
                } else if p.file_name().is_some_and(|n| n == "config.toml") {
                    found.push(p);
                }
            }
        }
        let mut found = Vec::new();
        walk(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/results"),
            &mut found,
        );
        assert!(found.len() > 50, "only {} run configs found", found.len());
        for p in found {
            RunConfig::load(&p).unwrap_or_else(|e| panic!("{}: {e:#}", p.display()));
        }
    }

    #[test]
    fn the_retired_pass_over_loads_when_off_and_is_refused_when_on() {
        assert!(RunConfig::from_toml("[servo]\npass_over = false\n", "x.toml").is_ok());
        let e = RunConfig::from_toml("[servo]\npass_over = true\n", "x.toml").unwrap_err();
        assert!(format!("{e:#}").contains("pass_under"), "{e:#}");
    }

    #[test]
    fn a_run_config_writes_f32s_short_and_reads_back_equal() {
        let mut cfg = RunConfig::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../configs/general.toml"
        )))
        .unwrap();
        cfg.agent.learning_rate = 0.000_25;
        let text = cfg.to_toml();
        assert!(text.contains("velocity_lag = 0.2\n"), "{text}");
        assert!(text.contains("learning_rate = 0.00025\n"), "{text}");
        // No f32 widened to f64's 17 digits (0.30000001192092896) anywhere.
        let longest_digits = text
            .split(|c: char| !c.is_ascii_digit())
            .map(str::len)
            .max();
        assert!(longest_digits < Some(12), "{text}");
        assert_eq!(RunConfig::from_toml(&text, "config.toml").unwrap(), cfg);
    }

    #[test]
    fn bad_servo_values_are_named() {
        for (toml, key, value) in [
            ("floor_depth = -1.0", "servo.floor_depth", "-1"),
            ("near_box_height = 1.5", "servo.near_box_height", "1.5"),
            ("yaw_gain = nan", "servo.yaw_gain", "NaN"),
        ] {
            let e = RunConfig::from_toml(&format!("[servo]\n{toml}\n"), "x.toml").unwrap_err();
            let e = format!("{e:#}");
            assert!(e.contains(&format!("`{key}`: {value}: expected")), "{e}");
        }
    }

    #[test]
    fn the_learner_key_reads_its_old_name_and_refuses_the_retired_fast() {
        use skyfollow_agent::LearnerChoice;
        let load = |t: &str| RunConfig::from_toml(t, "x.toml").map(|c| c.agent.learner);
        // Older run directories' config.toml say `conv`.
        assert_eq!(
            load("[agent]\nconv = \"auto\"\n").unwrap(),
            LearnerChoice::Auto
        );
        assert_eq!(
            load("[agent]\nconv = \"candle\"\n").unwrap(),
            LearnerChoice::Candle
        );
        assert_eq!(
            load("[agent]\nlearner = \"fused\"\n").unwrap(),
            LearnerChoice::Fused
        );
        for key in ["conv", "learner"] {
            let e = format!(
                "{:#}",
                load(&format!("[agent]\n{key} = \"fast\"\n")).unwrap_err()
            );
            assert!(
                e.contains("agent.learner")
                    && e.contains("\"fast\"")
                    && e.contains("retired")
                    && e.contains("auto, candle, fused"),
                "{e}"
            );
        }
        let e = format!("{:#}", load("[agent]\nlearner = \"gpu\"\n").unwrap_err());
        assert!(
            e.contains("bad value for `agent.learner`: \"gpu\"")
                && e.contains("auto, candle, fused"),
            "{e}"
        );
        // The resolved config names the key by its new name.
        assert!(RunConfig::default()
            .to_toml()
            .contains("learner = \"auto\""));
    }

    #[test]
    fn every_section_refuses_a_value_in_one_pattern() {
        // "bad value for `KEY`: VALUE: expected ...", whichever crate checks.
        for (text, key, value) in [
            ("[sim]\nphysics_hz = 0.0\n", "sim.physics_hz", "0"),
            (
                "[task]\ncontrol_period = -1.0\n",
                "task.control_period",
                "-1",
            ),
            ("[task]\nmax_steps = 0\n", "task.max_steps", "0"),
            ("[worlds]\nseeds = [5, 2]\n", "worlds.seeds", "[5, 2]"),
            ("[agent]\ngamma = 1.5\n", "agent.gamma", "1.5"),
            (
                "[agent.exploration]\nstrategy = \"x\"\n",
                "agent.exploration.strategy",
                "\"x\"",
            ),
            ("[train]\ntotal_steps = 0\n", "train.total_steps", "0"),
            (
                "[airsim]\nconnect_attempts = 0\n",
                "airsim.connect_attempts",
                "0",
            ),
            (
                "[airsim]\ndetection_radius_m = -2.0\n",
                "airsim.detection_radius_m",
                "-2",
            ),
            ("[detector]\nkind = \"yolo\"\n", "detector.kind", "\"yolo\""),
            ("[fly]\nfence_radius_m = -1.0\n", "fly.fence_radius_m", "-1"),
            (
                "[fly]\nlost_action = \"rtl\"\n",
                "fly.lost_action",
                "\"rtl\"",
            ),
        ] {
            let e = refused(text);
            let want = format!("bad value for `{key}`: {value}: expected ");
            assert!(e.contains(&want), "{text:?}: {e}");
        }
    }

    #[test]
    fn unknown_key_is_named() {
        let e = refused("[task]\nmax_stepz = 3\n");
        assert!(e.contains("max_stepz") && e.contains("x.toml"), "{e}");
    }

    #[test]
    fn unknown_action_field_and_non_finite_action_are_named() {
        let e = refused(
            "[[task.actions]]\nforward = 1.0\nvertical = 0.0\nyaw_rate_deg = 0.0\nroll = 1.0\n",
        );
        assert!(e.contains("roll"), "{e}");
        let e = refused("[[task.actions]]\nforward = -1.0\nvertical = nan\nyaw_rate_deg = 0.0\n");
        assert!(e.contains("task.actions[0].vertical"), "{e}");
    }

    #[test]
    fn the_17_action_config_is_the_backward_table() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
        let cfg = RunConfig::load(&dir.join("actions-17.toml")).unwrap();
        assert_eq!(
            cfg.task.actions,
            skyfollow_task::ActionSpec::backward_table()
        );
        assert_eq!(cfg.task.actions.len(), 17);
        assert_eq!(
            cfg.task.actions.iter().filter(|a| a.is_backward()).count(),
            6
        );
        assert_eq!(
            &cfg.task.actions[..8],
            &skyfollow_task::ActionSpec::article_table()[..]
        );
    }

    #[test]
    fn layers_merge_tables_replace_arrays_and_overrides_win() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.toml");
        let b = dir.path().join("b.toml");
        std::fs::write(
            &a,
            "world = \"hallway\"\n[task]\nmax_steps = 400\n[task.reward]\nlost_penalty = 2.0\n",
        )
        .unwrap();
        std::fs::write(&b, "[task.reward]\ndistance_weight = 0.5\n[[task.actions]]\nforward = 0.0\nvertical = 0.0\nyaw_rate_deg = 0.0\n").unwrap();
        let cfg = RunConfig::layered(
            &[a.clone(), b],
            &["task.max_steps=300".into(), "seed=9".into()],
        )
        .unwrap();
        assert_eq!(cfg.world, "hallway");
        assert_eq!(cfg.task.max_steps, 300);
        assert_eq!(cfg.seed, 9);
        assert_eq!(cfg.task.reward.lost_penalty, 2.0);
        assert_eq!(cfg.task.reward.distance_weight, 0.5);
        assert_eq!(cfg.task.actions.len(), 1);
        assert_eq!(RunConfig::layered(&[], &[]).unwrap(), RunConfig::default());
        let e = format!(
            "{:#}",
            RunConfig::layered(std::slice::from_ref(&a), &["task.max_stepz=3".into()]).unwrap_err()
        );
        assert!(
            e.contains("max_stepz") && e.contains("--set task.max_stepz"),
            "{e}"
        );
        let e = format!(
            "{:#}",
            RunConfig::layered(std::slice::from_ref(&a), &["task.max_steps".into()]).unwrap_err()
        );
        assert!(e.contains("KEY=VALUE"), "{e}");
        let e = format!(
            "{:#}",
            RunConfig::layered(&[a], &["world.x=1".into()]).unwrap_err()
        );
        assert!(e.contains("`world` is not a table"), "{e}");
    }

    /// `refused(text)` names every one of `parts` (the key, the value or
    /// the limit).
    fn names(text: &str, parts: &[&str]) {
        let e = refused(text);
        assert!(parts.iter().all(|p| e.contains(p)), "{text:?}: {e}");
    }

    #[test]
    fn refused_values_name_their_key() {
        names("[task]\nmax_steps = -5\n", &["max_steps"]);
        names("[task]\nmax_steps = 0\n", &["task.max_steps"]);
        names(
            "[worlds.generator]\ncorridor_width = [-1.0, 3.0]\n",
            &["worlds.generator.corridor_width"],
        );
        names("[worlds]\nseeds = [5, 2]\n", &["worlds.seeds"]);
        names("[detector]\nkind = \"yolo\"\n", &["detector.kind", "yolo"]);
    }

    #[test]
    fn sizes_past_what_the_program_can_afford_are_named_with_their_limit() {
        // `skyfollow eval` aborted allocating 180 GB for this (issue 18).
        for (text, parts) in [
            (
                "[sim]\nwidth = 42\nheight = 4294967296\n",
                ["sim.height", "4096"],
            ),
            (
                "[task.observation]\nwidth = 42\nheight = 4294967296\n",
                ["task.observation.height", "4096"],
            ),
            (
                "[task.observation]\nstack = 1000\n",
                ["task.observation.stack", "16"],
            ),
            (
                "[agent]\nbuffer_size = 100000000000\n",
                ["agent.buffer_size", "16 GiB"],
            ),
            (
                "[agent]\nbatch_size = 1000000\n",
                ["agent.batch_size", "4096"],
            ),
        ] {
            names(text, &parts);
        }
    }
}
