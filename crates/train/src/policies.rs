//! Policies by name: `random`, `servo`, `planner`, or a trained
//! `*.safetensors` file.

use crate::config::RunConfig;
use anyhow::Context;
use skyfollow_agent::ObsShape;
use skyfollow_sim::{Simulator, VelocityCommand};
use skyfollow_task::{
    ActionSpec, Detector, FollowEnv, Observation, PlannerPolicy, Policy, RandomPolicy, ServoPolicy,
    StepInfo,
};
use std::path::Path;

/// A trained D3QN acting greedily.
pub struct AgentPolicy {
    name: String,
    policy: skyfollow_agent::Policy,
}

impl AgentPolicy {
    /// Loads a policy file, checking it fits the Env's observation and actions.
    pub fn load<S: Simulator, D: Detector>(
        path: &Path,
        env: &FollowEnv<S, D>,
    ) -> anyhow::Result<Self> {
        let [frames, height, width] = env.observation_space().shape;
        let shape = ObsShape {
            frames,
            height,
            width,
        };
        let policy = skyfollow_agent::Policy::load(path, shape, env.action_count())
            .with_context(|| format!("cannot load policy {}", path.display()))?;
        Ok(Self {
            name: path.display().to_string(),
            policy,
        })
    }
}

impl Policy for AgentPolicy {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn act(&mut self, obs: &Observation, _info: &StepInfo) -> usize {
        // The shape was checked when the file was loaded.
        self.policy
            .act(&obs.data)
            .expect("observation shape checked at load")
    }
}

/// The observation shape a policy file was trained on, read from its
/// metadata; `None` for `random` and `servo`, which fit any shape.
pub fn policy_obs_shape(spec: &str) -> anyhow::Result<Option<ObsShape>> {
    if !spec.ends_with(".safetensors") {
        return Ok(None);
    }
    let path = Path::new(spec);
    let (shape, _) = skyfollow_agent::Policy::file_shape(path)
        .with_context(|| format!("cannot load policy {}", path.display()))?;
    Ok(Some(shape))
}

/// The policy-file metadata key holding the action table it was trained
/// with (JSON: a list of `{forward, vertical, yaw_rate_deg}`).
pub const ACTIONS_KEY: &str = "actions";

/// The action table a policy file was trained with, from its metadata;
/// `None` for `random`, `servo` and files written before it was recorded.
pub fn policy_actions(spec: &str) -> anyhow::Result<Option<Vec<ActionSpec>>> {
    if !spec.ends_with(".safetensors") {
        return Ok(None);
    }
    let path = Path::new(spec);
    let Some(json) = skyfollow_agent::Policy::file_metadata(path, ACTIONS_KEY)
        .with_context(|| format!("cannot load policy {}", path.display()))?
    else {
        return Ok(None);
    };
    let actions: Vec<ActionSpec> = serde_json::from_str(&json).with_context(|| {
        format!(
            "{}: metadata `{ACTIONS_KEY}` is not an action table",
            path.display()
        )
    })?;
    Ok(Some(actions))
}

/// Makes `cfg` render and encode observations of `shape` (the camera at the
/// observation's resolution, as the shipped configs train), so that a policy
/// file runs without the config it was trained with.
pub fn fit_observation(cfg: &mut RunConfig, shape: ObsShape) {
    cfg.task.observation.stack = shape.frames;
    cfg.task.observation.height = shape.height;
    cfg.task.observation.width = shape.width;
    cfg.sim.height = shape.height;
    cfg.sim.width = shape.width;
}

/// `random`, `servo`, `planner` (privileged: it reads the simulator's
/// truth, so only the embedded backend has it), or a path to a
/// `.safetensors` policy, for any Env (the in-process one, or `fly`'s over
/// MAVLink).
pub fn build_policy<S: Simulator, D: Detector>(
    spec: &str,
    cfg: &RunConfig,
    env: &FollowEnv<S, D>,
) -> anyhow::Result<Box<dyn Policy>> {
    let commands = || {
        (0..env.action_count())
            .filter_map(|a| env.command(a))
            .collect()
    };
    match spec {
        "random" => Ok(Box::new(RandomPolicy::new(env.action_count()))),
        "servo" => {
            let commands: Vec<VelocityCommand> = commands();
            // Without a climb in place the pass-under servo would quietly
            // be the plain one, which crashes where it was asked to pass.
            if cfg.servo.pass_under && !commands.iter().any(|c| c.forward == 0.0 && c.vertical < 0.0)
            {
                anyhow::bail!(
                    "bad value for `servo.pass_under`: true needs an action that climbs in place \
                     (forward = 0, vertical < 0), and the table's {} actions have none; \
                     expected the 17-action table (`--config configs/actions-17.toml`) or \
                     `servo.pass_under = false`",
                    commands.len()
                );
            }
            Ok(Box::new(ServoPolicy::new(
                cfg.servo.clone(),
                commands,
                cfg.task.observation.d_max,
            )))
        }
        "planner" => {
            if !env.sim().has_truth() {
                anyhow::bail!(
                    "policy `planner` is privileged: it plans with the simulator's world and \
                     state, which only the embedded backend gives (not --backend airsim)"
                );
            }
            let camera = env.sim().camera();
            Ok(Box::new(PlannerPolicy::new(
                cfg.planner.clone(),
                commands(),
                cfg.task.control_period,
                camera.fov_h,
                (camera.width, camera.height),
            )))
        }
        path if path.ends_with(".safetensors") => {
            Ok(Box::new(AgentPolicy::load(Path::new(path), env)?))
        }
        other => anyhow::bail!(
            "unknown policy {other:?}: expected `random`, `servo`, `planner` or a path to a .safetensors file"
        ),
    }
}
