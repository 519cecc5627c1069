//! Arguments every command that runs the follow task shares.

use clap::Args;
use skyfollow_train::setup::Backend;
use skyfollow_train::RunConfig;
use std::path::PathBuf;

/// What flies an episode, where, from which seed and for how long: the same
/// on `record` and `export observations`.
#[derive(Args)]
pub struct EpisodeArgs {
    /// `random`, `servo`, `planner` (privileged: it reads the embedded simulator's truth), or a trained policy file (`*.safetensors`; several joined by `+` vote with their mean Q-values).
    #[arg(long)]
    pub policy: String,
    /// World, config and backend, as for `eval`.
    #[command(flatten)]
    pub task: TaskArgs,
    /// Episode seed (of the first episode, where there are several: episode
    /// i uses seed + i).
    #[arg(long, default_value_t = 1000)]
    pub seed: u64,
    /// Step limit of each episode (default: the config's `task.max_steps`).
    #[arg(long)]
    pub steps: Option<usize>,
}

impl EpisodeArgs {
    /// The config for flying the policy ([`TaskArgs::resolve_for_policy`])
    /// with `--steps` as `task.max_steps` (0 is refused).
    pub fn resolve(&self) -> anyhow::Result<RunConfig> {
        let mut cfg = self.task.resolve_for_policy(&self.policy)?;
        if let Some(n) = self.steps {
            if n == 0 {
                anyhow::bail!("--steps 0: expected at least 1 step");
            }
            cfg.task.max_steps = n;
        }
        Ok(cfg)
    }
}

/// `--config`, `--world`, `--detector`, `--backend`: the same on `train`,
/// `eval` and `record`, read into the same [`RunConfig`].
#[derive(Args, Clone, Debug)]
pub struct TaskArgs {
    /// Run config (TOML); see `skyfollow config --print-defaults`. Repeat to
    /// layer files: each one's keys replace the earlier ones' (for example
    /// `--config configs/follow.toml --config configs/actions-17.toml`).
    #[arg(long, value_name = "FILE")]
    pub config: Vec<PathBuf>,
    /// Set one config key on top of the files, e.g. `--set task.max_steps=400`
    /// (repeatable; the value is TOML).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// World name (simple, hallway, tiny), world file, or `generated` (a
    /// generated world per episode, from the config's [worlds]); overrides
    /// the config.
    #[arg(long, value_name = "NAME|PATH")]
    pub world: Option<String>,
    /// Generated worlds: play world seeds A..B (B excluded), e.g. held-out
    /// test worlds; sets `worlds.seeds`. Needs `--world generated`.
    #[arg(long, value_name = "A..B")]
    pub world_seeds: Option<String>,
    /// Person detector: ground-truth, ssdlite or airsim-detections; overrides the config.
    #[arg(long)]
    pub detector: Option<String>,
    /// Simulator backend: embedded (in process) or airsim (an AirSim server).
    #[arg(long, default_value = "embedded")]
    pub backend: String,
    /// The AirSim server for `--backend airsim` (default: `airsim.addr` of the config).
    #[arg(long, value_name = "HOST:PORT")]
    pub airsim_addr: Option<String>,
}

impl TaskArgs {
    /// The config file (or the defaults) with the command-line overrides.
    pub fn resolve(&self) -> anyhow::Result<RunConfig> {
        let mut cfg = RunConfig::layered(&self.config, &self.set)?;
        if let Some(w) = &self.world {
            cfg.world = w.clone();
        }
        if let Some(d) = &self.detector {
            cfg.detector.kind = d.clone();
        }
        if let Some(s) = &self.world_seeds {
            if cfg.world != skyfollow_sim::world::GENERATED {
                anyhow::bail!(
                    "--world-seeds {s}: needs generated worlds (--world generated), but the world is {:?}",
                    cfg.world
                );
            }
            cfg.worlds.seeds = super::worlds::parse_seed_range(s)?;
        }
        cfg.validate()?;
        Ok(cfg)
    }

    /// Whether `--config` files or `--set` name any of the dotted `keys`
    /// themselves.
    fn names(&self, keys: &[&str]) -> anyhow::Result<bool> {
        RunConfig::layers_name(&self.config, &self.set, keys)
    }

    /// [`Self::resolve`] for running `policy`: a policy file's observation
    /// shape and action table (from its metadata) replace the defaults
    /// where `--config` and `--set` leave them unset, so `eval --policy
    /// models/hallway.safetensors` works as it is, and so does `--config
    /// configs/guard.toml` beside it; an action table a config sets that
    /// differs from the file's is an error.
    pub fn resolve_for_policy(&self, policy: &str) -> anyhow::Result<RunConfig> {
        let mut cfg = self.resolve()?;
        if let Some(actions) = skyfollow_train::policies::policy_actions(policy)? {
            if actions != cfg.task.actions {
                if self.names(&["task.actions"])? {
                    anyhow::bail!(
                        "{policy} was trained with a {}-action table that differs from the \
                         config's task.actions ({} actions): leave task.actions unset to use \
                         the file's, or give the config it was trained with",
                        actions.len(),
                        cfg.task.actions.len()
                    );
                }
                eprintln!(
                    "note: the {}-action table {policy} was trained with",
                    actions.len()
                );
                cfg.task.actions = actions;
                cfg.validate()?;
            }
        }
        for key in skyfollow_train::policies::PAINTED_KEYS {
            let Some(p) = skyfollow_train::policies::policy_painted(policy, key)? else {
                continue;
            };
            let name = format!("task.observation.{key}");
            let set = cfg.task.observation.painted(key).expect("a painted key");
            if p != set {
                if self.names(&[name.as_str()])? {
                    anyhow::bail!(
                        "{policy} was trained with {name} = {p}, the config sets {set}: leave \
                         it unset to use the file's"
                    );
                }
                eprintln!("note: {name} = {p} as {policy} was trained");
                *cfg.task
                    .observation
                    .painted_mut(key)
                    .expect("a painted key") = p;
            }
        }
        let shape_keys = [
            "task.observation.stack",
            "task.observation.width",
            "task.observation.height",
            "sim.width",
            "sim.height",
        ];
        if !self.names(&shape_keys)? {
            if let Some(shape) = skyfollow_train::policies::policy_obs_shape(policy)? {
                let o = &cfg.task.observation;
                if (o.stack, o.height, o.width) != (shape.frames, shape.height, shape.width) {
                    eprintln!(
                        "note: observations {}x{}x{} (camera {}x{}) as {policy} was trained; \
                         set task.observation to choose them",
                        shape.frames, shape.height, shape.width, shape.width, shape.height
                    );
                    skyfollow_train::policies::fit_observation(&mut cfg, shape);
                    cfg.validate()?;
                }
            }
        }
        Ok(cfg)
    }

    /// The backend these arguments name (`cfg` gives the default address).
    pub fn backend(&self, cfg: &RunConfig) -> anyhow::Result<Backend> {
        match self.backend.as_str() {
            "embedded" => {
                if self.airsim_addr.is_some() {
                    anyhow::bail!("--airsim-addr needs --backend airsim");
                }
                Ok(Backend::Embedded)
            }
            "airsim" => Ok(Backend::AirSim {
                addr: self
                    .airsim_addr
                    .clone()
                    .unwrap_or_else(|| cfg.airsim.addr.clone()),
            }),
            other => anyhow::bail!("--backend {other:?}: expected `embedded` or `airsim`"),
        }
    }
}
