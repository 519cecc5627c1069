//! Policies by name: `random`, `servo`, `planner`, a trained
//! `*.safetensors` file, or several joined by `+` (an ensemble).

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

/// The networks of a policy file (one, or a packed ensemble's members),
/// checked to fit the Env's observation and actions.
fn load_networks<S: Simulator, D: Detector>(
    path: &Path,
    env: &FollowEnv<S, D>,
) -> anyhow::Result<Vec<skyfollow_agent::Policy>> {
    let [frames, height, width] = env.observation_space().shape;
    let shape = ObsShape {
        frames,
        height,
        width,
    };
    skyfollow_agent::Policy::load_members(path, shape, env.action_count())
        .with_context(|| format!("cannot load policy {}", path.display()))
}

/// Networks acting as one: the mean of their Q-values (`a+b+...` on the
/// command line, or a file `skyfollow pack` wrote). Students of different
/// seeds err in different places (their validation curves swing by 0.1
/// from one checkpoint to the next), and the mean is steadier than any one
/// of them.
pub struct Ensemble(Vec<skyfollow_agent::Policy>);

impl Ensemble {
    /// The ensemble of `members` (one member is that network alone: its
    /// Q-values divided by 1, unchanged).
    pub fn new(members: Vec<skyfollow_agent::Policy>) -> Self {
        assert!(!members.is_empty(), "an ensemble needs a member");
        Self(members)
    }
}

impl QValues for Ensemble {
    fn q_values(&self, obs: &[u8]) -> Vec<f32> {
        let mut sum = QValues::q_values(&self.0[0], obs);
        for member in &self.0[1..] {
            for (s, q) in sum.iter_mut().zip(QValues::q_values(member, obs)) {
                *s += q;
            }
        }
        let n = self.0.len() as f32;
        sum.iter_mut().for_each(|s| *s /= n);
        sum
    }
}

/// The files of a policy spec: one `*.safetensors` path, or several
/// joined by `+` (an [`Ensemble`]); `None` for a named policy.
pub fn policy_files(spec: &str) -> Option<Vec<&str>> {
    let files: Vec<&str> = spec.split('+').collect();
    files
        .iter()
        .all(|f| f.ends_with(".safetensors"))
        .then_some(files)
}

/// The one value every file of `spec` holds, read by `read`; an error
/// naming the first file that differs.
fn agreed<T: PartialEq>(
    spec: &str,
    what: &str,
    read: impl Fn(&Path) -> anyhow::Result<T>,
) -> anyhow::Result<Option<T>> {
    let Some(files) = policy_files(spec) else {
        return Ok(None);
    };
    let first = read(Path::new(files[0]))?;
    for f in &files[1..] {
        if read(Path::new(f))? != first {
            anyhow::bail!(
                "ensemble {spec}: {f} was trained with another {what} than {}; expected \
                 members trained alike",
                files[0]
            );
        }
    }
    Ok(Some(first))
}

/// The observation shape a policy file (or every file of an ensemble) was
/// trained on, read from its metadata; `None` for `random` and `servo`,
/// which fit any shape.
pub fn policy_obs_shape(spec: &str) -> anyhow::Result<Option<ObsShape>> {
    agreed(spec, "observation shape", |path| {
        let (shape, _) = skyfollow_agent::Policy::file_shape(path)
            .with_context(|| format!("cannot load policy {}", path.display()))?;
        Ok(shape)
    })
}

/// The policy-file metadata key holding the action table it was trained
/// with (JSON: a list of `{forward, vertical, yaw_rate_deg}`).
pub const ACTIONS_KEY: &str = "actions";

/// The action table a policy file was trained with, from its metadata;
/// `None` for `random`, `servo` and files written before it was recorded.
pub fn policy_actions(spec: &str) -> anyhow::Result<Option<Vec<ActionSpec>>> {
    let actions = agreed(spec, "action table", |path| {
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
    })?;
    Ok(actions.flatten())
}

/// The policy-file metadata keys saying its frames were painted with the
/// drone's own state (`task.observation.proprio`), its remembered
/// surroundings (`task.observation.scan`) or the person's last sighting
/// (`task.observation.target`); "true", or absent for not.
pub const PAINTED_KEYS: [&str; 3] = ["proprio", "scan", "target"];

/// Whether a policy file (every file of an ensemble) was trained with the
/// `task.observation.{key}` painting (`key` one of [`PAINTED_KEYS`]);
/// `None` for named policies.
pub fn policy_painted(spec: &str, key: &str) -> anyhow::Result<Option<bool>> {
    agreed(spec, &format!("task.observation.{key}"), |path| {
        let v = skyfollow_agent::Policy::file_metadata(path, key)
            .with_context(|| format!("cannot load policy {}", path.display()))?;
        Ok(v.as_deref() == Some("true"))
    })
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
        depth_rows: cfg.task.observation.depth_rows(),
    }
}

/// `random`, `servo`, `planner` (privileged: it reads the simulator's
/// truth, so only the embedded backend has it), a path to a
/// `.safetensors` policy, or several joined by `+` (an [`Ensemble`];
/// either behind the [`Guard`] when `guard.enabled`), for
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
            if cfg.servo.pass_under
                && !commands
                    .iter()
                    .any(|c| c.forward == 0.0 && c.vertical < 0.0)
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
            let seen = skyfollow_task::seen::FrameGeometry::of(&cfg.task.observation, camera.fov_h);
            let planner = PlannerPolicy::new(
                cfg.planner.clone(),
                commands(),
                cfg.task.control_period,
                camera.fov_h,
                (camera.width, camera.height),
            )
            .with_seen(seen);
            Ok(Box::new(planner))
        }
        spec => {
            let Some(files) = policy_files(spec) else {
                anyhow::bail!(
                    "unknown policy {spec:?}: expected `random`, `servo`, `planner`, a path to a \
                     .safetensors file, or several joined by `+` (an ensemble)"
                );
            };
            let mut nets = Vec::new();
            for f in files {
                nets.extend(load_networks(Path::new(f), env)?);
            }
            let policy: Box<dyn Policy> = if nets.len() == 1 {
                Box::new(AgentPolicy::new(spec, nets.remove(0)))
            } else {
                Box::new(Greedy::new(spec, Ensemble(nets)))
            };
            Ok(guarded(policy, cfg, env))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(name: &str) -> String {
        format!(
            "{}/../../models/{name}.safetensors",
            env!("CARGO_MANIFEST_DIR")
        )
    }

    fn load(path: &str) -> skyfollow_agent::Policy {
        let (shape, n) = skyfollow_agent::Policy::file_shape(Path::new(path)).unwrap();
        skyfollow_agent::Policy::load(Path::new(path), shape, n).unwrap()
    }

    #[test]
    fn an_ensemble_scores_the_mean_of_its_members_q_values() {
        let (a, b) = (model("simple"), model("general"));
        let (shape, _) = skyfollow_agent::Policy::file_shape(Path::new(&a)).unwrap();
        let obs: Vec<u8> = (0..shape.frames * shape.height * shape.width)
            .map(|i| (i * 37 % 251) as u8)
            .collect();
        let (qa, qb) = (
            QValues::q_values(&load(&a), &obs),
            QValues::q_values(&load(&b), &obs),
        );
        assert_ne!(qa, qb);
        let both = QValues::q_values(&Ensemble(vec![load(&a), load(&b)]), &obs);
        for ((m, x), y) in both.iter().zip(&qa).zip(&qb) {
            assert!(
                (m - (x + y) / 2.0).abs() <= 1e-5 * (1.0 + m.abs()),
                "{m} {x} {y}"
            );
        }
    }

    #[test]
    fn an_ensemble_spec_names_its_files_and_checks_they_agree() {
        let spec = format!("{}+{}", model("simple"), model("hallway"));
        assert_eq!(policy_files(&spec).map(|f| f.len()), Some(2));
        assert_eq!(policy_files("servo"), None);
        assert_eq!(policy_files("a.safetensors+servo"), None);
        // The shipped followers share their shape and action table.
        assert!(policy_obs_shape(&spec).unwrap().is_some());
        assert_eq!(policy_actions(&spec).unwrap().map(|a| a.len()), Some(17));
        let missing = format!("{}+nowhere.safetensors", model("simple"));
        let err = policy_obs_shape(&missing).unwrap_err();
        assert!(
            format!("{err:#}").contains("nowhere.safetensors"),
            "{err:#}"
        );
    }
}
