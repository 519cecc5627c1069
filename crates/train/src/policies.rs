//! Policies by name: `random`, `servo`, `planner`, or a trained
//! `*.safetensors` file.

use crate::config::RunConfig;
use anyhow::Context;
use skyfollow_agent::ObsShape;
use skyfollow_sim::drone::FlightModel;
use skyfollow_sim::{Simulator, VelocityCommand};
use skyfollow_task::{
    ActionSpec, Airframe, Detector, FollowEnv, Guard, Observation, PlannerPolicy, Policy,
    RandomPolicy, ServoPolicy, StepInfo,
};
use std::path::Path;

/// A Q-network: whatever gives the Q-values of a stacked u8 observation
/// (a loaded policy file, or the agent in training).
pub trait QValues {
    fn q_values(&self, obs: &[u8]) -> Vec<f32>;
}

impl QValues for skyfollow_agent::Policy {
    fn q_values(&self, obs: &[u8]) -> Vec<f32> {
        // The shape was checked when the file was loaded.
        skyfollow_agent::Policy::q_values(self, obs).expect("observation shape checked at load")
    }
}

impl QValues for &skyfollow_agent::Agent {
    fn q_values(&self, obs: &[u8]) -> Vec<f32> {
        skyfollow_agent::Agent::q_values(self, obs)
            .expect("the Env's observations fit the agent it was built for")
    }
}

/// A D3QN acting greedily; its negated Q-values are its action costs, for
/// a [`Guard`] choosing among the safe actions.
pub struct Greedy<Q> {
    name: String,
    net: Q,
    costs: Vec<f32>,
}

impl<Q: QValues> Greedy<Q> {
    pub fn new(name: impl Into<String>, net: Q) -> Self {
        Self {
            name: name.into(),
            net,
            costs: Vec::new(),
        }
    }
}

impl<Q: QValues> Policy for Greedy<Q> {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn act(&mut self, obs: &Observation, _info: &StepInfo) -> usize {
        let q = self.net.q_values(&obs.data);
        self.costs.clear();
        self.costs.extend(q.iter().map(|v| -v));
        skyfollow_agent::explore::argmax(&q)
    }
    fn action_costs(&self) -> Option<&[f32]> {
        Some(&self.costs)
    }
}

/// A trained D3QN policy file acting greedily.
pub type AgentPolicy = Greedy<skyfollow_agent::Policy>;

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
        Ok(Self::new(path.display().to_string(), policy))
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

/// The Env's action table as velocity commands.
pub fn commands<S: Simulator, D: Detector>(env: &FollowEnv<S, D>) -> Vec<VelocityCommand> {
    (0..env.action_count())
        .filter_map(|a| env.command(a))
        .collect()
}

/// `inner` behind the [`Guard`] when `guard.enabled`, else `inner`.
pub fn guarded<'a, S: Simulator, D: Detector>(
    inner: Box<dyn Policy + 'a>,
    cfg: &RunConfig,
    env: &FollowEnv<S, D>,
) -> Box<dyn Policy + 'a> {
    if !cfg.guard.enabled {
        return inner;
    }
    let guard = Guard::new(inner, cfg.guard.clone(), commands(env), airframe(cfg, env));
    Box::new(guard)
}

/// The drone and camera facts a [`Guard`] flies with.
pub fn airframe<S: Simulator, D: Detector>(cfg: &RunConfig, env: &FollowEnv<S, D>) -> Airframe {
    Airframe {
        flight: FlightModel::from_config(&cfg.sim),
        radius: cfg.sim.drone_radius,
        control_period: cfg.task.control_period,
        fov_h: env.sim().camera().fov_h,
        d_max: cfg.task.observation.d_max,
    }
}

/// `random`, `servo`, `planner` (privileged: it reads the simulator's
/// truth, so only the embedded backend has it), or a path to a
/// `.safetensors` policy (behind the [`Guard`] when `guard.enabled`), for
/// any Env (the in-process one, or `fly`'s over
/// MAVLink).
pub fn build_policy<S: Simulator, D: Detector>(
    spec: &str,
    cfg: &RunConfig,
    env: &FollowEnv<S, D>,
) -> anyhow::Result<Box<dyn Policy>> {
    let commands = || commands(env);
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
            let agent = AgentPolicy::load(Path::new(path), env)?;
            Ok(guarded(Box::new(agent), cfg, env))
        }
        other => anyhow::bail!(
            "unknown policy {other:?}: expected `random`, `servo`, `planner` or a path to a .safetensors file"
        ),
    }
}
