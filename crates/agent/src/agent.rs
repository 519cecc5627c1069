//! The facade the training loop calls: acting, storing, learning, checkpoints.

use crate::explore::{argmax, Exploration, QSource};
use crate::fused::{Actor, NetLayout};
use crate::io::{f32_tensors_from_bytes, read_metadata, save_f32_tensors, write_atomic};
use crate::learner::{Learner, LearnerKind, Net, UpdateStats};
use crate::qnet::{param_shapes, ObsShape, PARAM_NAMES};
use crate::replay::{u8_to_unit, Batch, ReplayBuffer};
use crate::{AgentConfig, AgentError, TargetUpdate};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// Metadata key values marking a skyfollow policy file.
pub(crate) const POLICY_FORMAT: &str = "skyfollow-d3qn-policy";
const CHECKPOINT_VERSION: u32 = 1;

/// A D3QN agent: networks, optimizer, replay buffer, exploration and RNGs.
pub struct Agent {
    cfg: AgentConfig,
    shape: ObsShape,
    n_actions: usize,
    total_steps: u64,
    pub(crate) learner: Learner,
    pub(crate) replay: ReplayBuffer,
    exploration: Box<dyn Exploration>,
    act_rng: ChaCha8Rng,
    sample_rng: ChaCha8Rng,
    batch: Batch,
    /// Extra metadata every policy file of this agent carries (the trainer
    /// records the action table, so a policy runs without its config).
    extra_meta: Vec<(String, String)>,
    /// Each action's mirror twin, for `mirror_probability`.
    twin: Option<Vec<u32>>,
    /// The Polyak average of the online weights (`average_tau > 0`), in
    /// [`PARAM_NAMES`] order.
    average: Option<Vec<Vec<f32>>>,
}

/// Serialisable ChaCha8 position.
#[derive(Serialize, Deserialize)]
struct RngState {
    seed: [u8; 32],
    stream: u64,
    word_pos: String,
}

impl RngState {
    fn of(r: &ChaCha8Rng) -> Self {
        Self {
            seed: r.get_seed(),
            stream: r.get_stream(),
            word_pos: r.get_word_pos().to_string(),
        }
    }
    fn restore(&self) -> Result<ChaCha8Rng, AgentError> {
        let mut r = ChaCha8Rng::from_seed(self.seed);
        r.set_stream(self.stream);
        r.set_word_pos(self.word_pos.parse().map_err(|_| {
            AgentError::Format(format!("rng word_pos {:?} is not a number", self.word_pos))
        })?);
        Ok(r)
    }
}

/// The small state file of a checkpoint.
#[derive(Serialize, Deserialize)]
struct AgentState {
    version: u32,
    obs_shape: ObsShape,
    n_actions: usize,
    total_steps: u64,
    adam_steps: u64,
    act_rng: RngState,
    sample_rng: RngState,
    exploration_name: String,
    exploration: serde_json::Value,
    has_replay: bool,
}

fn stream(seed: u64, s: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(s);
    r
}

impl Agent {
    /// A new agent on the CPU for observations of `shape`, `n_actions`
    /// actions and a run of `total_steps` steps (exploration schedules are
    /// fractions of it). Everything random flows from `seed`.
    pub fn new(
        cfg: AgentConfig,
        shape: ObsShape,
        n_actions: usize,
        total_steps: u64,
        seed: u64,
    ) -> Result<Self, AgentError> {
        cfg.validate()?;
        crate::qnet::check_network(shape, n_actions).map_err(AgentError::Config)?;
        cfg.check_replay(shape.frame_len())?;
        let kind = LearnerKind::resolve(cfg.learner);
        let learner = Learner::new(&cfg, shape, n_actions, kind, &mut stream(seed, 0))?;
        let exploration = crate::explore::from_config(&cfg.exploration, total_steps)?;
        let replay = ReplayBuffer::new(shape.frames, shape.frame_len(), cfg.buffer_size);
        let average = if cfg.average_tau > 0.0 {
            Some(learner.params(Net::Online)?)
        } else {
            None
        };
        Ok(Self {
            cfg,
            shape,
            n_actions,
            total_steps,
            learner,
            replay,
            exploration,
            act_rng: stream(seed, 1),
            sample_rng: stream(seed, 2),
            batch: Batch::default(),
            extra_meta: Vec::new(),
            twin: None,
            average,
        })
    }

    /// The mirror twin of every action (`twin[a]`: the action with the same
    /// forward and vertical speed and the opposite yaw rate), which
    /// `mirror_probability` needs. Fails unless it is a permutation that is
    /// its own inverse over this agent's actions.
    pub fn set_action_mirror(&mut self, twin: Vec<u32>) -> Result<(), AgentError> {
        let ok = twin.len() == self.n_actions
            && twin
                .iter()
                .enumerate()
                .all(|(a, &t)| (t as usize) < self.n_actions && twin[t as usize] as usize == a);
        if !ok {
            return Err(AgentError::Config(format!(
                "mirror twins {twin:?}: expected a permutation of the {} actions that is its own inverse",
                self.n_actions
            )));
        }
        self.twin = Some(twin);
        Ok(())
    }

    pub fn config(&self) -> &AgentConfig {
        &self.cfg
    }
    pub fn obs_shape(&self) -> ObsShape {
        self.shape
    }
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }
    /// The learner in use.
    pub fn learner_kind(&self) -> LearnerKind {
        self.learner.kind()
    }
    pub fn learner(&self) -> &Learner {
        &self.learner
    }
    pub fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }
    /// Gradient updates done so far.
    pub fn updates(&self) -> u64 {
        self.learner.adam_steps()
    }

    fn to_unit(&self, obs: &[u8]) -> Result<Vec<f32>, AgentError> {
        if obs.len() != self.shape.len() {
            return Err(AgentError::Shape(format!(
                "observation has {} bytes, expected {} ({}x{}x{})",
                obs.len(),
                self.shape.len(),
                self.shape.frames,
                self.shape.height,
                self.shape.width
            )));
        }
        let mut v = vec![0.0; obs.len()];
        u8_to_unit(obs, &mut v);
        Ok(v)
    }

    /// Chooses the action for a stacked u8 observation `[k, H, W]` at global
    /// `step` with the exploration strategy; returns it and whether it was exploratory.
    pub fn act(&mut self, obs: &[u8], step: u64) -> Result<(usize, bool), AgentError> {
        let (c, _, _) = self.choose(obs, step)?;
        Ok((c.action, c.explored))
    }

    /// [`Self::act`], also returning the online Q-values of `obs`, computed
    /// once (the strategy's own, where it asked for them).
    pub fn act_with_q(
        &mut self,
        obs: &[u8],
        step: u64,
    ) -> Result<(usize, bool, Vec<f32>), AgentError> {
        let (c, q, x) = self.choose(obs, step)?;
        let q = match q {
            Some(q) => q,
            None => self.learner.q_values(&x)?,
        };
        Ok((c.action, c.explored, q))
    }

    /// The strategy's choice, the Q-values if it computed them, and the
    /// observation as the network takes it.
    fn choose(
        &mut self,
        obs: &[u8],
        step: u64,
    ) -> Result<(crate::explore::Choice, Option<Vec<f32>>, Vec<f32>), AgentError> {
        let x = self.to_unit(obs)?;
        let mut src = LazyQ {
            learner: &self.learner,
            obs: &x,
            q: None,
        };
        let c = self
            .exploration
            .choose(step, self.n_actions, &mut src, &mut self.act_rng)?;
        let q = src.q;
        Ok((c, q, x))
    }

    /// The greedy action (evaluation).
    pub fn act_greedy(&self, obs: &[u8]) -> Result<usize, AgentError> {
        Ok(argmax(&self.q_values(obs)?))
    }

    /// Online Q-values of a stacked u8 observation.
    pub fn q_values(&self, obs: &[u8]) -> Result<Vec<f32>, AgentError> {
        self.learner.q_values(&self.to_unit(obs)?)
    }

    /// `|Q_online(s, a) - Q_target(s, a)|` per action.
    pub fn convergence_errors(&self, obs: &[u8]) -> Result<Vec<f32>, AgentError> {
        self.learner.convergence_errors(&self.to_unit(obs)?)
    }

    /// Records the first frame (`[H, W]` u8) of an episode.
    pub fn observe_reset(&mut self, frame: &[u8]) -> Result<(), AgentError> {
        self.replay.push_reset(frame)
    }

    /// Records a step: action, reward, the newest frame after it and how the episode ended.
    pub fn observe_step(
        &mut self,
        action: usize,
        reward: f32,
        frame_after: &[u8],
        terminated: bool,
        truncated: bool,
    ) -> Result<(), AgentError> {
        if action >= self.n_actions {
            return Err(AgentError::Shape(format!(
                "action {action}: expected < {}",
                self.n_actions
            )));
        }
        self.replay
            .push_step(action as u32, reward, frame_after, terminated, truncated)
    }

    /// Labels the step just observed with the action a teacher would take in
    /// its state `s` (its own action when it flew the step). Labelled
    /// transitions feed the imitation term (`agent.imitation_weight`).
    pub fn observe_label(&mut self, action: usize) -> Result<(), AgentError> {
        if action >= self.n_actions {
            return Err(AgentError::Shape(format!(
                "label {action}: expected < {}",
                self.n_actions
            )));
        }
        self.replay.label_newest(action as u32)
    }

    /// Labels the step just observed with a teacher's cost of every action
    /// in its state `s` (lower is better; its action is the cheapest). With
    /// `agent.imitation_cost_scale > 0` the costs become per-action margins
    /// of the imitation term ([`AgentConfig::imitation_cost_scale`]); at `0`
    /// only their argmin is kept, as [`Self::observe_label`].
    pub fn observe_label_costs(&mut self, costs: &[f32]) -> Result<(), AgentError> {
        if costs.len() != self.n_actions || costs.iter().any(|c| c.is_nan()) {
            return Err(AgentError::Shape(format!(
                "label costs: {} values{}, expected {} numbers (one per action)",
                costs.len(),
                if costs.iter().any(|c| c.is_nan()) {
                    " with NaN"
                } else {
                    ""
                },
                self.n_actions
            )));
        }
        let label = crate::explore::argmin(costs);
        let scale = self.cfg.imitation_cost_scale as f32;
        let (best, margin) = (costs[label], self.cfg.imitation_margin as f32);
        if scale <= 0.0 || !best.is_finite() {
            return self.observe_label(label);
        }
        let margins: Vec<f32> = costs
            .iter()
            .map(|&c| margin * ((c - best) / scale).clamp(0.0, 1.0))
            .collect();
        self.replay.label_newest_dense(label as u32, &margins)
    }

    /// Call once per environment step (after `observe_step`): from
    /// `learning_starts` on, one update every `train_frequency` steps, and
    /// the target update rule (hard copy every N steps, or soft after each update).
    pub fn train_step(&mut self, step: u64) -> Result<Option<UpdateStats>, AgentError> {
        if step < self.cfg.learning_starts || !self.replay.can_sample() {
            return Ok(None);
        }
        let mut stats = None;
        if step.is_multiple_of(self.cfg.train_frequency) {
            self.replay
                .sample_into(self.cfg.batch_size, &mut self.sample_rng, &mut self.batch)?;
            if self.cfg.mirror_probability > 0.0 {
                let twin = self.twin.as_ref().ok_or_else(|| {
                    AgentError::Config(
                        "mirror_probability > 0 needs the actions' mirror twins (Agent::set_action_mirror)".into(),
                    )
                })?;
                let p = self.cfg.mirror_probability;
                let rows: Vec<usize> = (0..self.batch.len())
                    .filter(|_| self.sample_rng.gen_bool(p))
                    .collect();
                self.batch.mirror(&rows, twin, self.shape.width);
            }
            let s = self.learner.update(&self.batch)?;
            self.exploration.observe_td_errors(&s.td_errors);
            if let Some(avg) = &mut self.average {
                let tau = self.cfg.average_tau as f32;
                for (a, p) in avg.iter_mut().zip(self.learner.params(Net::Online)?) {
                    a.iter_mut().zip(p).for_each(|(a, p)| *a += tau * (p - *a));
                }
            }
            stats = Some(s);
        }
        if let TargetUpdate::Hard { every } = self.cfg.target_update {
            if step.is_multiple_of(every) {
                self.learner.sync_target()?;
            }
        }
        Ok(stats)
    }

    /// The exploration strategy's diagnostics over the current window.
    pub fn diagnostics(&self) -> Vec<(&'static str, f64)> {
        self.exploration.diagnostics()
    }

    /// Starts a new diagnostics window (call at each episode start).
    pub fn reset_diagnostics(&mut self) {
        self.exploration.reset_window();
    }

    /// The exploration strategy's name.
    pub fn exploration_name(&self) -> &'static str {
        self.exploration.name()
    }

    /// Adds `key = value` to the metadata of every policy file and
    /// checkpoint this agent writes. The keys the agent writes itself
    /// (`format`, `frames`, `height`, `width`, `n_actions`) cannot be replaced.
    pub fn set_policy_metadata(&mut self, key: &str, value: String) {
        self.extra_meta.retain(|(k, _)| k != key);
        self.extra_meta.push((key.to_string(), value));
    }

    fn policy_meta(&self) -> HashMap<String, String> {
        let mut meta: HashMap<String, String> = self.extra_meta.iter().cloned().collect();
        meta.extend(
            [
                ("format", POLICY_FORMAT.to_string()),
                ("frames", self.shape.frames.to_string()),
                ("height", self.shape.height.to_string()),
                ("width", self.shape.width.to_string()),
                ("n_actions", self.n_actions.to_string()),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v)),
        );
        meta
    }

    /// Saves the policy as a policy file (safetensors with the obs shape
    /// and action count in its metadata), atomically: the online network,
    /// or its average with `average_tau > 0`.
    pub fn save_weights(&self, path: &Path) -> Result<(), AgentError> {
        let tensors = match &self.average {
            Some(avg) => self.named(avg.clone())?,
            None => self.net_tensors(Net::Online)?,
        };
        save_f32_tensors(path, &tensors, self.policy_meta())
    }

    /// The averaged network as a [`Policy`] (`None` when `average_tau` is
    /// 0): what [`Self::save_weights`] writes, for evaluating it in place.
    pub fn averaged_policy(&self) -> Result<Option<Policy>, AgentError> {
        self.average
            .as_ref()
            .map(|avg| Policy::from_params(self.shape, self.n_actions, avg))
            .transpose()
    }

    /// Writes a checkpoint into `dir` (created if needed): `online.safetensors`,
    /// `target.safetensors`, `optimizer.safetensors`, `replay.safetensors`
    /// (with `save_replay`) and `agent_state.json`, each atomically; the
    /// state file is written last.
    pub fn save_checkpoint(&self, dir: &Path) -> Result<(), AgentError> {
        std::fs::create_dir_all(dir).map_err(|e| AgentError::io(dir, e))?;
        let meta = self.policy_meta();
        save_f32_tensors(
            &dir.join("online.safetensors"),
            &self.net_tensors(Net::Online)?,
            meta.clone(),
        )?;
        save_f32_tensors(
            &dir.join("target.safetensors"),
            &self.net_tensors(Net::Target)?,
            meta.clone(),
        )?;
        if let Some(avg) = &self.average {
            save_f32_tensors(
                &dir.join("average.safetensors"),
                &self.named(avg.clone())?,
                meta.clone(),
            )?;
        }
        let shapes = param_shapes(self.shape, self.n_actions)?;
        save_f32_tensors(
            &dir.join("optimizer.safetensors"),
            &self.learner.optimizer_named(&shapes),
            meta,
        )?;
        if self.cfg.save_replay {
            self.replay.save(&dir.join("replay.safetensors"))?;
        }
        let st = AgentState {
            version: CHECKPOINT_VERSION,
            obs_shape: self.shape,
            n_actions: self.n_actions,
            total_steps: self.total_steps,
            adam_steps: self.learner.adam_steps(),
            act_rng: RngState::of(&self.act_rng),
            sample_rng: RngState::of(&self.sample_rng),
            exploration_name: self.exploration.name().to_string(),
            exploration: self.exploration.state(),
            has_replay: self.cfg.save_replay,
        };
        let json = serde_json::to_vec_pretty(&st)?;
        write_atomic(&dir.join("agent_state.json"), |w| {
            Ok(std::io::Write::write_all(w, &json)?)
        })
    }

    /// Restores a checkpoint written by [`Self::save_checkpoint`] into an
    /// agent built with the same config, shape and action count. Without a
    /// saved replay buffer the buffer is left as it is (resume is then not exact).
    pub fn load_checkpoint(&mut self, dir: &Path) -> Result<(), AgentError> {
        self.load_checkpoint_from(dir, |p| std::fs::read(p).map_err(|e| AgentError::io(p, e)))
    }

    /// [`Self::load_checkpoint`] with the files' bytes from `read` (given
    /// each file's path under `dir`), so that damaged checkpoints can be fed
    /// from memory (the checkpoint fuzz target). On error the agent may be
    /// partly restored: build a fresh one before trying again.
    pub fn load_checkpoint_from(
        &mut self,
        dir: &Path,
        mut read: impl FnMut(&Path) -> Result<Vec<u8>, AgentError>,
    ) -> Result<(), AgentError> {
        let p = dir.join("agent_state.json");
        let bytes = read(&p)?;
        let st: AgentState = serde_json::from_slice(&bytes)
            .map_err(|e| AgentError::Format(format!("{}: {e}", p.display())))?;
        if st.version != CHECKPOINT_VERSION {
            return Err(AgentError::Format(format!(
                "{}: checkpoint version {}, expected {CHECKPOINT_VERSION}",
                p.display(),
                st.version
            )));
        }
        if st.obs_shape != self.shape || st.n_actions != self.n_actions {
            return Err(AgentError::Format(format!(
                "{}: checkpoint is for obs {:?} with {} actions, this agent has {:?} with {}",
                p.display(),
                st.obs_shape,
                st.n_actions,
                self.shape,
                self.n_actions
            )));
        }
        if st.exploration_name != self.exploration.name() {
            return Err(AgentError::Format(format!(
                "{}: checkpoint explores with {:?}, the config says {:?}",
                p.display(),
                st.exploration_name,
                self.exploration.name()
            )));
        }
        let shapes = param_shapes(self.shape, self.n_actions)?;
        for (which, file) in [
            (Net::Online, "online.safetensors"),
            (Net::Target, "target.safetensors"),
        ] {
            let path = dir.join(file);
            let p = read_params(&read(&path)?, &path.display().to_string(), &shapes)?;
            self.learner.set_params(which, &p)?;
        }
        if self.average.is_some() {
            // A checkpoint written with averaging off starts the average
            // at its online weights.
            let path = dir.join("average.safetensors");
            self.average = Some(match read(&path) {
                Ok(b) => read_params(&b, &path.display().to_string(), &shapes)?,
                Err(AgentError::Io { source, .. })
                    if source.kind() == std::io::ErrorKind::NotFound =>
                {
                    self.learner.params(Net::Online)?
                }
                Err(e) => return Err(e),
            });
        }
        let path = dir.join("optimizer.safetensors");
        let (mut opt, _) = f32_tensors_from_bytes(&read(&path)?, &path.display().to_string())?;
        self.learner
            .restore_optimizer(st.adam_steps, |k| opt.remove(k).map(|(_, d)| d))?;
        if st.has_replay {
            let path = dir.join("replay.safetensors");
            self.replay
                .load_bytes(&read(&path)?, &path.display().to_string())?;
            if let Some(a) = self
                .replay
                .max_action()
                .filter(|&a| a as usize >= self.n_actions)
            {
                return Err(AgentError::Format(format!(
                    "{}: stored action {a}, expected below {}",
                    path.display(),
                    self.n_actions
                )));
            }
        }
        self.exploration.load_state(&st.exploration)?;
        self.act_rng = st.act_rng.restore()?;
        self.sample_rng = st.sample_rng.restore()?;
        self.total_steps = st.total_steps;
        Ok(())
    }
}

/// Lazily evaluates the networks for the exploration strategy.
struct LazyQ<'a> {
    learner: &'a Learner,
    obs: &'a [f32],
    /// The Q-values once computed.
    q: Option<Vec<f32>>,
}

impl QSource for LazyQ<'_> {
    fn q_values(&mut self) -> Result<Vec<f32>, AgentError> {
        if self.q.is_none() {
            self.q = Some(self.learner.q_values(self.obs)?);
        }
        Ok(self.q.clone().unwrap_or_default())
    }
    fn convergence_errors(&mut self) -> Result<Vec<f32>, AgentError> {
        self.learner.convergence_errors(self.obs)
    }
}

impl Agent {
    /// A network's parameters as named tensors for a safetensors file.
    fn net_tensors(&self, which: Net) -> Result<crate::io::NamedF32, AgentError> {
        self.named(self.learner.params(which)?)
    }

    /// Parameters in [`PARAM_NAMES`] order as named tensors.
    fn named(&self, params: Vec<Vec<f32>>) -> Result<crate::io::NamedF32, AgentError> {
        let shapes = param_shapes(self.shape, self.n_actions)?;
        Ok(PARAM_NAMES
            .iter()
            .zip(shapes)
            .zip(params)
            .map(|((n, s), d)| (n.to_string(), s, d))
            .collect())
    }
}

/// The parameters in a network file's bytes, in [`PARAM_NAMES`] order,
/// checking every name and shape against `shapes`; `origin` names the file.
fn read_params(
    bytes: &[u8],
    origin: &str,
    shapes: &[Vec<usize>],
) -> Result<Vec<Vec<f32>>, AgentError> {
    let (mut t, _) = f32_tensors_from_bytes(bytes, origin)?;
    take_params(&mut t, "", origin, shapes)
}

/// The tensors `{prefix}{name}` of `t` for every name of [`PARAM_NAMES`],
/// in that order, checking each shape against `shapes`.
pub(crate) fn take_params(
    t: &mut std::collections::HashMap<String, (Vec<usize>, Vec<f32>)>,
    prefix: &str,
    origin: &str,
    shapes: &[Vec<usize>],
) -> Result<Vec<Vec<f32>>, AgentError> {
    let err = |m: String| AgentError::Format(format!("{origin}: {m}"));
    PARAM_NAMES
        .iter()
        .zip(shapes)
        .map(|(n, want)| {
            let n = format!("{prefix}{n}");
            let (s, d) = t
                .remove(&n)
                .ok_or_else(|| err(format!("tensor {n:?} missing")))?;
            if &s != want {
                return Err(err(format!(
                    "tensor {n:?} has shape {s:?}, expected {want:?}"
                )));
            }
            Ok(d)
        })
        .collect()
}

/// A policy file's network as named tensors, from [`Policy::tensors_of`].
#[derive(Clone, Debug)]
pub struct PolicyTensors {
    pub shape: ObsShape,
    pub n_actions: usize,
    /// Each network's `(name, shape, values)` in [`PARAM_NAMES`] order,
    /// PyTorch layout (conv `[O, C, KH, KW]`, linear `[out, in]`),
    /// row-major: one for a policy file, each member's for a packed
    /// ensemble ([`crate::ensemble`]; the policy is the mean of their Q-values).
    pub members: Vec<Vec<(&'static str, Vec<usize>, Vec<f32>)>>,
    /// Every metadata key of the file (`format`, `frames`, ..., `actions`).
    pub metadata: HashMap<String, String>,
}

/// A trained policy loaded for evaluation: one network (the online one, or
/// its average with `average_tau`; an ensemble file holds several), run by
/// the fused CPU forward (the same numbers as the agent's own `act_greedy`).
pub struct Policy {
    layout: NetLayout,
    params: Vec<f32>,
    actor: Actor,
}

impl Policy {
    /// The observation shape and action count a policy file was made for,
    /// from its metadata alone (the tensors are not read), so that `eval`
    /// and `record` can fit the task to the file; the keys are the ones
    /// [`Agent::save_weights`] writes.
    pub fn file_shape(path: &Path) -> Result<(ObsShape, usize), AgentError> {
        let f = std::fs::File::open(path).map_err(|e| AgentError::io(path, e))?;
        Self::shape_of(f, &path.display().to_string())
    }

    /// [`Self::file_shape`] of the policy file `r` reads (only its header is
    /// read); `origin` names it in errors.
    pub fn shape_of(r: impl std::io::Read, origin: &str) -> Result<(ObsShape, usize), AgentError> {
        let meta = read_metadata(r, origin)?;
        let get = |k: &str| meta.get(k).map(String::as_str).unwrap_or("missing");
        crate::ensemble::member_count(&meta, origin)?;
        let count = |k: &str| {
            get(k).parse::<usize>().map_err(|_| {
                AgentError::Format(format!(
                    "{origin}: metadata `{k}` = {:?}, expected a count",
                    get(k)
                ))
            })
        };
        let shape = ObsShape {
            frames: count("frames")?,
            height: count("height")?,
            width: count("width")?,
        };
        let n_actions = count("n_actions")?;
        // A network too large to build is the file's fault: say so here,
        // before a caller sizes a task or a buffer after it.
        crate::qnet::check_network(shape, n_actions)
            .map_err(|e| AgentError::Format(format!("{origin}: {e}")))?;
        Ok((shape, n_actions))
    }

    /// One metadata value of a policy file (`None` if the file lacks it),
    /// read from its header alone; for keys set with
    /// [`Agent::set_policy_metadata`].
    pub fn file_metadata(path: &Path, key: &str) -> Result<Option<String>, AgentError> {
        Self::file_shape(path)?;
        Ok(crate::io::load_metadata(path)?.remove(key))
    }

    /// Loads a policy file written by [`Agent::save_weights`] (or a
    /// checkpoint's `online.safetensors`). Its metadata must say it was made
    /// for observations of `shape` and `n_actions` actions; a mismatch is an
    /// error that names both.
    pub fn load(path: &Path, shape: ObsShape, n_actions: usize) -> Result<Self, AgentError> {
        let bytes = std::fs::read(path).map_err(|e| AgentError::io(path, e))?;
        Self::from_bytes(&bytes, &path.display().to_string(), shape, n_actions)
    }

    /// [`Self::load`] from a policy file's bytes; `origin` names it in
    /// errors. A packed ensemble is refused, naming
    /// [`Self::members_from_bytes`], which reads both kinds.
    pub fn from_bytes(
        bytes: &[u8],
        origin: &str,
        shape: ObsShape,
        n_actions: usize,
    ) -> Result<Self, AgentError> {
        Self::check_fit(bytes, origin, shape, n_actions)?;
        let n = crate::ensemble::member_count(&read_metadata(bytes, origin)?, origin)?;
        if n != 1 {
            return Err(AgentError::Format(format!(
                "{origin}: an ensemble of {n} networks, expected one (read it with Policy::members_from_bytes)"
            )));
        }
        // The tensors first: their sizes are checked against the file's
        // data before the packed buffer is allocated.
        let tensors = read_params(bytes, origin, &param_shapes(shape, n_actions)?)?;
        Self::from_params(shape, n_actions, &tensors)
    }

    /// That the file's header says it was made for observations of `shape`
    /// and `n_actions` actions; a mismatch is an error that names both.
    pub(crate) fn check_fit(
        bytes: &[u8],
        origin: &str,
        shape: ObsShape,
        n_actions: usize,
    ) -> Result<(), AgentError> {
        let (file_shape, file_actions) = Self::shape_of(bytes, origin)?;
        let show = |s: ObsShape, n: usize| {
            format!("{}x{}x{} with {n} actions", s.frames, s.height, s.width)
        };
        if (file_shape, file_actions) != (shape, n_actions) {
            return Err(AgentError::Format(format!(
                "{origin}: policy was trained on observations {}, but this task has {}",
                show(file_shape, file_actions),
                show(shape, n_actions)
            )));
        }
        Ok(())
    }

    /// A policy from its parameters in [`PARAM_NAMES`] order, PyTorch
    /// layout (as [`Self::tensors_of`] gives them).
    pub fn from_params(
        shape: ObsShape,
        n_actions: usize,
        tensors: &[Vec<f32>],
    ) -> Result<Self, AgentError> {
        let layout = NetLayout::new(shape, n_actions)?;
        let mut params = vec![0.0; layout.total];
        layout.pack(tensors, &mut params)?;
        Ok(Self {
            actor: Actor::new(&layout),
            layout,
            params,
        })
    }

    /// Every tensor and the metadata of a policy file's bytes, checked as
    /// [`Self::from_bytes`] checks them (the format key, the shape and
    /// action count, each tensor's name and shape) but without building the
    /// network: for writing the same network in another format (`skyfollow
    /// export onnx`). `origin` names the file in errors.
    pub fn tensors_of(bytes: &[u8], origin: &str) -> Result<PolicyTensors, AgentError> {
        let (shape, n_actions) = Self::shape_of(bytes, origin)?;
        let shapes = param_shapes(shape, n_actions)?;
        let members = crate::ensemble::read_members(bytes, origin, shape, n_actions)?;
        let metadata = read_metadata(bytes, origin)?;
        Ok(PolicyTensors {
            shape,
            n_actions,
            members: members
                .into_iter()
                .map(|params| {
                    PARAM_NAMES
                        .iter()
                        .copied()
                        .zip(shapes.iter().cloned())
                        .zip(params)
                        .map(|((n, s), d)| (n, s, d))
                        .collect()
                })
                .collect(),
            metadata,
        })
    }

    /// The network's Q-values of a stacked u8 observation.
    pub fn q_values(&self, obs: &[u8]) -> Result<Vec<f32>, AgentError> {
        let s = self.layout.shape;
        if obs.len() != s.len() {
            return Err(AgentError::Shape(format!(
                "observation has {} bytes, expected {}",
                obs.len(),
                s.len()
            )));
        }
        let mut x = vec![0.0; obs.len()];
        u8_to_unit(obs, &mut x);
        Ok(self.actor.q_values(&self.params, &x))
    }

    /// The greedy action.
    pub fn act(&self, obs: &[u8]) -> Result<usize, AgentError> {
        Ok(argmax(&self.q_values(obs)?))
    }
}
