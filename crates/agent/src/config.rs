//! Agent hyper-parameters as data: the `[agent]` section of a run config.
//!
//! Every field has a documented default; unknown keys are rejected so that a
//! typo in a config file is an error, not a silently ignored setting.

use serde::{Deserialize, Serialize};

/// Hyper-parameters of the D3QN learner, its replay buffer and its exploration.
///
/// Defaults follow CleanRL's Atari DQN where Xie et al. are silent, scaled to
/// a laptop-sized run (smaller buffer, earlier start).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AgentConfig {
    /// Adam learning rate. Default `1e-4` (Xie et al.).
    pub learning_rate: f64,
    /// Adam first-moment decay. Default `0.9`.
    pub adam_beta1: f64,
    /// Adam second-moment decay. Default `0.999`.
    pub adam_beta2: f64,
    /// Adam denominator epsilon. Default `1e-8` (PyTorch's default).
    pub adam_eps: f64,
    /// Discount factor. Default `0.99`.
    pub gamma: f64,
    /// Transitions per gradient update. Default `32`.
    pub batch_size: usize,
    /// Replay capacity in frames (each step stores one frame; an episode start
    /// stores one more). Default `50_000` (Xie et al.).
    pub buffer_size: usize,
    /// Environment steps before the first update (the buffer fills with
    /// exploratory data first). Default `5_000`.
    pub learning_starts: u64,
    /// One gradient update every this many environment steps. Default `4`.
    pub train_frequency: u64,
    /// How the target network follows the online network. Default: hard copy every 1,000 steps.
    pub target_update: TargetUpdate,
    /// Clip the global gradient L2 norm to this value; `0` disables. Default `10.0`.
    pub max_grad_norm: f64,
    /// Huber (smooth-L1) loss threshold between the quadratic and linear parts. Default `1.0`.
    pub huber_delta: f64,
    /// Weight of the TD loss. Default `1`. `0` with a teacher labelling
    /// every step (`train.teacher_labels = "every-step"`) trains by the
    /// imitation term alone: DAgger's supervised student, whose Q-values
    /// become action scores ranked as the teacher ranks them.
    pub td_weight: f64,
    /// Weight of the imitation term on transitions a teacher labelled
    /// (`train.teacher`): DQfD's large-margin loss (Hester et al. 2018),
    /// `max_a [Q(s,a) + margin * (a != a_E)] - Q(s, a_E)`, averaged over the
    /// batch like the TD loss, so the teacher's action `a_E` ends up the
    /// greedy one by at least the margin. `0` (default) turns it off; DQfD uses 1.
    pub imitation_weight: f64,
    /// The margin of the imitation term. Default `0.8` (DQfD).
    pub imitation_margin: f64,
    /// Dense labels, for a teacher that scores every action (the planner's
    /// costs, lower better): the margin of action `a` becomes
    /// `imitation_margin * min(1, (cost_a - cost_label) / imitation_cost_scale)`,
    /// so an action nearly as good as the teacher's is not pushed below it
    /// and a clearly worse one gets the full margin (a cost-sensitive
    /// margin, as Learning by Cheating labels every branch). In the
    /// teacher's cost units; `0` (default) keeps DQfD's constant margin.
    pub imitation_cost_scale: f64,
    /// Soft targets instead of the margin: at `T > 0` the imitation term is
    /// the cross-entropy `-sum_a t_a log softmax(Q(s))_a` to the target
    /// `t = softmax(-m / T)` of the margins `m` above (`m_label = 0`), so
    /// near-equal actions share the target and every action gets a
    /// gradient, not only the teacher's and the worst violator. In the
    /// margins' units (`imitation_margin` is the largest). `0` (default):
    /// DQfD's margin term.
    pub imitation_temperature: f64,
    /// Left-right mirror augmentation: each sampled transition is, with
    /// this probability, learned as its mirror image (every frame of s and
    /// s' flipped left-right, its action and labels swapped with their
    /// mirror twins: the same forward and vertical speed, the opposite yaw
    /// rate). Twice the situations from the same flights, and a follower
    /// with no left or right habit of the worlds it was taught in. Needs an
    /// action table where every action has its twin ([`crate::Agent::set_action_mirror`]).
    /// `0` (default) is off.
    pub mirror_probability: f64,
    /// Polyak average of the online weights, the policy the agent saves
    /// and the trainer evaluates (Izmailov et al.'s weight averaging, as an
    /// exponential moving average): after each update `avg <- avg + tau *
    /// (online - avg)`, so it spans about `1 / tau` updates. The imitation
    /// students' validation curves swing by 0.1 from one evaluation to the
    /// next (docs/results.md); the average is steadier than the last
    /// weights. Acting in training episodes stays with the online network.
    /// `0` (default) is off: policy files carry the online weights.
    pub average_tau: f64,
    /// Exploration strategy and its parameters. Default: linear epsilon decay.
    pub exploration: ExplorationConfig,
    /// Save the replay buffer with each checkpoint, so that resume is exact
    /// (costs about `buffer_size * H * W` bytes on disk). Default `false`.
    pub save_replay: bool,
    /// Which learner runs the update. Default `auto` (the fused learner).
    /// Read as `conv` too: the key's name before the `fast` learner was
    /// retired, which older runs' `config.toml` still carry.
    #[serde(alias = "conv")]
    pub learner: LearnerChoice,
    /// Arithmetic of the fused learner's products: `bf16` (default: forward
    /// and backward operands rounded to bf16 on AMX tiles, f32 accumulation;
    /// Adam and the master weights stay f32; about 2x the f32 update, with
    /// the same learning results over 16 quickstart seeds, docs/status.md;
    /// plain f32 on a CPU without AMX-BF16), or `f32` (the exact path, the
    /// one the tests hold to candle). Same seed, same numbers on one machine
    /// either way.
    pub precision: Precision,
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            learning_rate: 1e-4,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            gamma: 0.99,
            batch_size: 32,
            buffer_size: 50_000,
            learning_starts: 5_000,
            train_frequency: 4,
            target_update: TargetUpdate::default(),
            max_grad_norm: 10.0,
            huber_delta: 1.0,
            td_weight: 1.0,
            imitation_weight: 0.0,
            imitation_margin: 0.8,
            imitation_cost_scale: 0.0,
            imitation_temperature: 0.0,
            mirror_probability: 0.0,
            average_tau: 0.0,
            exploration: ExplorationConfig::default(),
            save_replay: false,
            learner: LearnerChoice::Auto,
            precision: Precision::Bf16,
        }
    }
}

/// Target-network update rule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "kebab-case")]
pub enum TargetUpdate {
    /// Copy the online weights into the target every `every` environment steps
    /// (CleanRL: 1,000).
    Hard { every: u64 },
    /// After each update, `target <- tau * online + (1 - tau) * target`
    /// (Xie et al.: `tau = 0.001`).
    Soft { tau: f64 },
}

impl Default for TargetUpdate {
    fn default() -> Self {
        TargetUpdate::Hard { every: 1_000 }
    }
}

/// The learner that runs the update (`agent.learner`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LearnerChoice {
    /// `fused`.
    Auto,
    /// candle's graph and `conv2d`: the reference the tests hold `fused` to.
    Candle,
    /// The fused CPU learner: the whole update on flat buffers, no graph
    /// (the fastest).
    Fused,
}

impl LearnerChoice {
    /// The accepted values, as configs spell them.
    pub const NAMES: [&'static str; 3] = ["auto", "candle", "fused"];
}

/// By hand rather than derived, so that the retired `fast` learner gets an
/// error saying so instead of serde's bare "unknown variant".
impl<'de> Deserialize<'de> for LearnerChoice {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        let expected = LearnerChoice::NAMES.join(", ");
        match s.as_str() {
            "auto" => Ok(LearnerChoice::Auto),
            "candle" => Ok(LearnerChoice::Candle),
            "fused" => Ok(LearnerChoice::Fused),
            "fast" => Err(serde::de::Error::custom(format!(
                "bad value for `agent.learner` (formerly `agent.conv`): \"fast\": the fast learner was retired; expected one of {expected}"
            ))),
            _ => Err(serde::de::Error::custom(format!(
                "bad value for `agent.learner`: {s:?}: expected one of {expected}"
            ))),
        }
    }
}

/// Arithmetic of the fused learner's matrix products.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Precision {
    /// f32 throughout (exact path).
    F32,
    /// The network's products (forward and backward) with bf16 operands on
    /// AMX tiles and f32 accumulation; element-wise work, Adam and the master
    /// weights stay f32. About 2x the f32 update where the CPU has AMX-BF16.
    Bf16,
}

/// Exploration strategy, selected by `strategy` (`epsilon`, `adaptive-epsilon`
/// or `convergence`), with the parameters of all three (each uses its own).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExplorationConfig {
    /// `epsilon`, `adaptive-epsilon` or `convergence`. Default `epsilon`.
    pub strategy: String,
    /// `epsilon`: initial epsilon; `adaptive-epsilon`: epsilon before the first
    /// update. Default `1.0`.
    pub epsilon_start: f64,
    /// `epsilon`: final epsilon. Default `0.05`.
    pub epsilon_end: f64,
    /// `epsilon`: fraction of the total training steps over which epsilon
    /// decays linearly from start to end. Default `0.5`.
    pub epsilon_fraction: f64,
    /// `adaptive-epsilon` (VDBE): rate `delta` at which epsilon moves towards
    /// `f(|TD|)`. Default `0.2`.
    pub vdbe_delta: f64,
    /// `adaptive-epsilon` (VDBE): inverse sensitivity `sigma` of
    /// `f(x) = (1 - e^(-x/sigma)) / (1 + e^(-x/sigma))`. Default `1.0`.
    pub vdbe_sigma: f64,
    /// `convergence`: exploration time threshold `T'` as a fraction of the
    /// total training steps; after it the agent only exploits. Default `0.5`.
    pub convergence_fraction: f64,
    /// `convergence`: an action whose normalised convergence error is below
    /// this counts as converged. Default `0.5`.
    pub convergence_delta: f64,
    /// `convergence`: divide convergence errors by this fixed value instead of
    /// the running scale. Default: unset (running scale).
    pub convergence_scale: Option<f64>,
    /// `convergence`: momentum of the running scale (an exponential moving
    /// average of the mean convergence error). Default `0.99`.
    pub convergence_scale_momentum: f64,
}

impl Default for ExplorationConfig {
    fn default() -> Self {
        Self {
            strategy: "epsilon".to_string(),
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            epsilon_fraction: 0.5,
            vdbe_delta: 0.2,
            vdbe_sigma: 1.0,
            convergence_fraction: 0.5,
            convergence_delta: 0.5,
            convergence_scale: None,
            convergence_scale_momentum: 0.99,
        }
    }
}

/// The error for a value of `key` that cannot work: "bad value for `key`:
/// VALUE: expected WHAT", the pattern of every config check.
fn bad(key: &str, value: String, expected: &str) -> Result<(), crate::AgentError> {
    Err(crate::AgentError::Config(format!(
        "bad value for `{key}`: {value}: expected {expected}"
    )))
}

impl AgentConfig {
    /// Checks ranges, naming the bad value and what was expected.
    // `!(x > 0.0)` on purpose: NaN fails it, as it must.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn validate(&self) -> Result<(), crate::AgentError> {
        let bad = |name: &str, value: String, expected: &str| {
            bad(&format!("agent.{name}"), value, expected)
        };
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return bad(
                "learning_rate",
                self.learning_rate.to_string(),
                "a positive number",
            );
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", self.gamma.to_string(), "a number in [0, 1]");
        }
        for (n, v) in [
            ("adam_beta1", self.adam_beta1),
            ("adam_beta2", self.adam_beta2),
        ] {
            if !(0.0..1.0).contains(&v) {
                return bad(n, v.to_string(), "a number in [0, 1)");
            }
        }
        if !(self.adam_eps > 0.0) {
            return bad("adam_eps", self.adam_eps.to_string(), "a positive number");
        }
        if self.batch_size == 0 || self.batch_size > MAX_BATCH_SIZE {
            return bad(
                "batch_size",
                self.batch_size.to_string(),
                &format!("1 to {MAX_BATCH_SIZE}"),
            );
        }
        if self.buffer_size < 2 {
            return bad("buffer_size", self.buffer_size.to_string(), "at least 2");
        }
        if self.train_frequency == 0 {
            return bad("train_frequency", "0".into(), "at least 1");
        }
        match self.target_update {
            TargetUpdate::Hard { every: 0 } => {
                return bad("target_update.every", "0".into(), "at least 1")
            }
            TargetUpdate::Soft { tau } if !(tau > 0.0 && tau <= 1.0) => {
                return bad("target_update.tau", tau.to_string(), "a number in (0, 1]")
            }
            _ => {}
        }
        if !(self.max_grad_norm >= 0.0) {
            return bad(
                "max_grad_norm",
                self.max_grad_norm.to_string(),
                "0 (off) or a positive number",
            );
        }
        for (n, v) in [
            ("imitation_weight", self.imitation_weight),
            ("imitation_margin", self.imitation_margin),
            ("imitation_cost_scale", self.imitation_cost_scale),
            ("imitation_temperature", self.imitation_temperature),
            ("td_weight", self.td_weight),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(n, v.to_string(), "0 (off) or a positive number");
            }
        }
        if !(0.0..=1.0).contains(&self.average_tau) {
            return bad(
                "average_tau",
                self.average_tau.to_string(),
                "0 (off) or a number in (0, 1]",
            );
        }
        if !(0.0..=1.0).contains(&self.mirror_probability) {
            return bad(
                "mirror_probability",
                self.mirror_probability.to_string(),
                "a probability in [0, 1]",
            );
        }
        if !(self.huber_delta > 0.0) {
            return bad(
                "huber_delta",
                self.huber_delta.to_string(),
                "a positive number",
            );
        }
        self.exploration.validate()
    }
}

/// The largest batch: a batch of 84x84x4 observations takes `2 * 113 kB`
/// per transition as f32, so 4096 is about 1 GiB before activations.
pub const MAX_BATCH_SIZE: usize = 4096;
/// The most memory the replay buffer may grow to: 16 GiB, two thirds of the
/// 24 GiB machines this runs on. It grows as it fills, so a buffer past
/// this would fail hours into a run rather than at the start.
pub const MAX_REPLAY_BYTES: u64 = 16 << 30;

impl AgentConfig {
    /// Checks that a full replay buffer of `frame_len`-byte frames fits
    /// [`MAX_REPLAY_BYTES`]; the error names `agent.buffer_size` and the limit.
    pub fn check_replay(&self, frame_len: usize) -> Result<(), crate::AgentError> {
        // A frame, its action (u32), reward (f32) and flags (u8).
        let per = frame_len as u64 + 9;
        let need = (self.buffer_size as u64).saturating_mul(per);
        if need > MAX_REPLAY_BYTES {
            return Err(crate::AgentError::Config(format!(
                "bad value for `agent.buffer_size`: {}: expected at most {} frames of {frame_len} bytes ({:.1} GiB full, over the limit of {} GiB)",
                self.buffer_size,
                MAX_REPLAY_BYTES / per,
                need as f64 / (1u64 << 30) as f64,
                MAX_REPLAY_BYTES >> 30
            )));
        }
        Ok(())
    }
}

impl ExplorationConfig {
    /// Checks the strategy name and the parameters it uses.
    // `!(x > 0.0)` on purpose: NaN fails it, as it must.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn validate(&self) -> Result<(), crate::AgentError> {
        let bad = |name: &str, value: String, expected: &str| {
            bad(&format!("agent.exploration.{name}"), value, expected)
        };
        if !crate::explore::STRATEGIES.contains(&self.strategy.as_str()) {
            return bad(
                "strategy",
                format!("{:?}", self.strategy),
                &format!("one of {}", crate::explore::STRATEGIES.join(", ")),
            );
        }
        for (n, v) in [
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
            ("epsilon_fraction", self.epsilon_fraction),
            ("vdbe_delta", self.vdbe_delta),
            ("convergence_fraction", self.convergence_fraction),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(n, v.to_string(), "a number in [0, 1]");
            }
        }
        if !(self.vdbe_sigma > 0.0) {
            return bad(
                "vdbe_sigma",
                self.vdbe_sigma.to_string(),
                "a positive number",
            );
        }
        if !(self.convergence_delta >= 0.0) {
            return bad(
                "convergence_delta",
                self.convergence_delta.to_string(),
                "a number >= 0",
            );
        }
        if let Some(s) = self.convergence_scale {
            if !(s > 0.0) {
                return bad("convergence_scale", s.to_string(), "a positive number");
            }
        }
        if !(0.0..1.0).contains(&self.convergence_scale_momentum) {
            return bad(
                "convergence_scale_momentum",
                self.convergence_scale_momentum.to_string(),
                "a number in [0, 1)",
            );
        }
        Ok(())
    }
}
