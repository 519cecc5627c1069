//! The double-DQN learner: online and target networks, Huber loss, Adam.

use crate::adam::Adam;
use crate::fused::{FusedLearner, NetLayout, Prec, UpdateParams};
use crate::qnet::{ObsShape, QNetwork, PARAM_NAMES};
use crate::replay::{Batch, NO_LABEL};
use crate::{AgentConfig, AgentError, LearnerChoice, TargetUpdate};
use candle_core::{DType, Device, Tensor};
use rand_chacha::ChaCha8Rng;

/// The learner that runs: [`LearnerChoice`] with `auto` resolved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LearnerKind {
    /// candle's graph (the reference).
    Candle,
    /// The fused CPU learner ([`crate::fused`]), no graph at all.
    Fused,
}

impl LearnerKind {
    /// `auto` is the fused learner.
    pub fn resolve(choice: LearnerChoice) -> Self {
        match choice {
            LearnerChoice::Candle => LearnerKind::Candle,
            LearnerChoice::Auto | LearnerChoice::Fused => LearnerKind::Fused,
        }
    }

    /// The name reported by benchmarks.
    pub fn name(self) -> &'static str {
        match self {
            LearnerKind::Candle => "candle",
            LearnerKind::Fused => "fused",
        }
    }
}

/// What one gradient update measured.
#[derive(Clone, Debug, PartialEq)]
pub struct UpdateStats {
    /// Mean loss over the batch (before the step): Huber TD plus, with
    /// `agent.imitation_weight`, the imitation term.
    pub loss: f32,
    /// Mean `Q_online(s, a)` of the batch's actions.
    pub mean_q: f32,
    /// Per-sample TD errors `y - Q_online(s, a)` (VDBE's input).
    pub td_errors: Vec<f32>,
    /// Global gradient L2 norm before clipping.
    pub grad_norm: f32,
}

/// Double-DQN targets: `y = r + gamma * (1 - terminated) * Q_target(s', argmax_a Q_online(s', a))`.
///
/// `q_next_online` and `q_next_target` are `[B, n_actions]` row-major.
/// Truncated transitions bootstrap like any non-terminal one.
pub fn double_dqn_targets(
    rewards: &[f32],
    terminated: &[f32],
    gamma: f32,
    q_next_online: &[f32],
    q_next_target: &[f32],
    n_actions: usize,
) -> Vec<f32> {
    rewards
        .iter()
        .zip(terminated)
        .enumerate()
        .map(|(i, (r, d))| {
            let row = &q_next_online[i * n_actions..(i + 1) * n_actions];
            let a = crate::explore::argmax(row);
            r + gamma * (1.0 - d) * q_next_target[i * n_actions + a]
        })
        .collect()
}

/// DQfD's large-margin imitation term of one sample: `q` its Q-values,
/// `label` the teacher's action, `margins` the margin of each action (a
/// dense label, see [`crate::replay::Batch::margins`]) or `None` for
/// `margin` on every other action. Returns the term's value
/// `max_a [q_a + m_a] - q_label` (`m_label = 0`) and the maximising action
/// `a*`; its gradient is `+1` at `a*` and `-1` at `label` (zero when they are
/// the same action, where the value is zero too).
pub fn margin_term(q: &[f32], label: usize, margins: Option<&[f32]>, margin: f32) -> (f32, usize) {
    let m = |a: usize| match margins {
        _ if a == label => 0.0,
        Some(row) => row[a],
        None => margin,
    };
    let lifted = |a: usize| q[a] + m(a);
    let a_star = (0..q.len())
        .max_by(|&x, &y| lifted(x).total_cmp(&lifted(y)).then(y.cmp(&x)))
        .unwrap_or(label);
    (lifted(a_star) - q[label], a_star)
}

/// How the imitation term scores a sample ([`crate::AgentConfig`]'s
/// `imitation_margin` and `imitation_temperature`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Imitation {
    /// The margin on every other action when a sample has no margins row.
    pub margin: f32,
    /// `0`: DQfD's margin term ([`margin_term`]); `T > 0`: cross-entropy to
    /// the soft target `softmax(-m / T)` ([`soft_term`]).
    pub temperature: f32,
}

impl Imitation {
    /// One sample's term: its value, and its gradient in `q` added into
    /// `grad` times `scale`. Both learners call this, so the fused one's
    /// loss and gradients stay candle's.
    pub fn term(
        &self,
        q: &[f32],
        label: usize,
        margins: Option<&[f32]>,
        scale: f32,
        grad: &mut [f32],
    ) -> f32 {
        if self.temperature > 0.0 {
            return soft_term(
                q,
                label,
                margins,
                self.margin,
                self.temperature,
                scale,
                grad,
            );
        }
        let (j, a_star) = margin_term(q, label, margins, self.margin);
        grad[a_star] += scale;
        grad[label] -= scale;
        j
    }
}

/// The soft-target imitation term of one sample: the cross-entropy
/// `logsumexp(q) - sum_a t_a q_a` of `softmax(q)` to `t = softmax(-m / T)`
/// (`m` as in [`margin_term`], `m_label = 0`). Adds its gradient
/// `softmax(q) - t`, times `scale`, into `grad`; returns its value.
pub fn soft_term(
    q: &[f32],
    label: usize,
    margins: Option<&[f32]>,
    margin: f32,
    temperature: f32,
    scale: f32,
    grad: &mut [f32],
) -> f32 {
    let m = |a: usize| match margins {
        _ if a == label => 0.0,
        Some(row) => row[a],
        None => margin,
    };
    let q_max = q.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let z: f32 = q.iter().map(|&x| (x - q_max).exp()).sum();
    let t_sum: f32 = (0..q.len()).map(|a| (-m(a) / temperature).exp()).sum();
    let mut j = q_max + z.ln();
    for (a, g) in grad.iter_mut().enumerate() {
        let t = (-m(a) / temperature).exp() / t_sum;
        j -= t * q[a];
        *g += scale * ((q[a] - q_max).exp() / z - t);
    }
    j
}

/// Sample `i`'s row of per-action margins in `batch`, if it has one.
pub(crate) fn margins_of(batch: &Batch, i: usize, n_actions: usize) -> Option<&[f32]> {
    let row = batch.margins.get(i * n_actions..(i + 1) * n_actions)?;
    (!row[0].is_nan()).then_some(row)
}

/// Checks a batch's labels: none, or one per sample, each an action or
/// [`crate::replay::NO_LABEL`].
pub(crate) fn check_labels(batch: &Batch, n_actions: usize) -> Result<(), AgentError> {
    let b = batch.len();
    if !batch.labels.is_empty() && batch.labels.len() != b {
        return Err(AgentError::Shape(format!(
            "batch of {b} with {} labels, expected {b} or none",
            batch.labels.len()
        )));
    }
    if !batch.margins.is_empty() && batch.margins.len() != b * n_actions {
        return Err(AgentError::Shape(format!(
            "batch of {b} with {} margins, expected {} ({b} x {n_actions} actions) or none",
            batch.margins.len(),
            b * n_actions
        )));
    }
    match batch
        .labels
        .iter()
        .find(|&&l| l != NO_LABEL && l as usize >= n_actions)
    {
        Some(l) => Err(AgentError::Shape(format!(
            "label {l}: expected < {n_actions}"
        ))),
        None => Ok(()),
    }
}

/// Huber loss per element: `0.5 d^2` for `|d| <= delta`, `delta (|d| - delta/2)` beyond.
pub fn huber(d: &Tensor, delta: f64) -> candle_core::Result<Tensor> {
    let a = d.abs()?;
    let c = a.minimum(delta)?;
    (c.sqr()? * 0.5)? + ((a - &c)? * delta)?
}

/// All values of a tensor, row-major, on the host (no gradient).
pub fn host(t: &Tensor) -> candle_core::Result<Vec<f32>> {
    t.detach().flatten_all()?.to_vec1::<f32>()
}

/// Which of the two networks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Net {
    Online,
    Target,
}

/// candle's graph: the reference.
pub struct CandleNets {
    pub online: QNetwork,
    pub target: QNetwork,
    pub(crate) adam: Adam,
}

enum Backend {
    Candle(Box<CandleNets>),
    Fused(Box<FusedLearner>),
}

/// Online and target networks with their optimizer, on candle's graph or the
/// fused CPU learner ([`crate::fused`]).
pub struct Learner {
    backend: Backend,
    kind: LearnerKind,
    gamma: f32,
    huber_delta: f64,
    td_weight: f64,
    max_grad_norm: f64,
    imitation_weight: f64,
    imitation: Imitation,
    tau: Option<f64>,
}

impl Learner {
    /// Fresh networks (target = copy of online) on the CPU, initialised
    /// from `rng`. The same seed gives the same initial weights whatever
    /// `kind` is: both draw them through candle's [`QNetwork`].
    pub fn new(
        cfg: &AgentConfig,
        shape: ObsShape,
        n_actions: usize,
        kind: LearnerKind,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, AgentError> {
        let online = QNetwork::new(shape, n_actions, &Device::Cpu, rng)?;
        let target = QNetwork::new(shape, n_actions, &Device::Cpu, rng)?;
        target.copy_from(&online)?;
        let backend = if kind == LearnerKind::Fused {
            let p = online.host_params()?;
            let mut layout = NetLayout::new(shape, n_actions)?;
            if cfg.precision == crate::Precision::Bf16 && crate::fused::amx::available() {
                layout.prec = Prec::Bf16Amx;
            }
            let hp = (
                cfg.learning_rate,
                cfg.adam_beta1,
                cfg.adam_beta2,
                cfg.adam_eps,
            );
            Backend::Fused(Box::new(FusedLearner::new(layout, &p, &p, hp)?))
        } else {
            let sizes: Vec<usize> = online.vars().iter().map(|v| v.elem_count()).collect();
            let adam = Adam::new(
                &sizes,
                cfg.learning_rate,
                cfg.adam_beta1,
                cfg.adam_beta2,
                cfg.adam_eps,
            );
            Backend::Candle(Box::new(CandleNets {
                online,
                target,
                adam,
            }))
        };
        let tau = match cfg.target_update {
            TargetUpdate::Soft { tau } => Some(tau),
            TargetUpdate::Hard { .. } => None,
        };
        Ok(Self {
            backend,
            kind,
            gamma: cfg.gamma as f32,
            huber_delta: cfg.huber_delta,
            td_weight: cfg.td_weight,
            max_grad_norm: cfg.max_grad_norm,
            imitation_weight: cfg.imitation_weight,
            imitation: Imitation {
                margin: cfg.imitation_margin as f32,
                temperature: cfg.imitation_temperature as f32,
            },
            tau,
        })
    }

    /// The learner in use.
    pub fn kind(&self) -> LearnerKind {
        self.kind
    }

    /// The name benchmarks report: the implementation and, for the fused
    /// learner, the arithmetic actually used.
    pub fn backend_name(&self) -> &'static str {
        match &self.backend {
            Backend::Fused(f) if f.layout.prec == Prec::Bf16Amx => "fused-bf16-amx",
            _ => self.kind.name(),
        }
    }

    /// candle's networks, unless the fused learner runs.
    pub fn candle(&self) -> Option<&CandleNets> {
        match &self.backend {
            Backend::Candle(c) => Some(c),
            Backend::Fused(_) => None,
        }
    }

    /// The fused learner, if it runs.
    pub fn fused(&self) -> Option<&FusedLearner> {
        match &self.backend {
            Backend::Fused(f) => Some(f),
            Backend::Candle(_) => None,
        }
    }

    #[cfg(test)]
    pub(crate) fn fused_mut(&mut self) -> Option<&mut FusedLearner> {
        match &mut self.backend {
            Backend::Fused(f) => Some(f),
            Backend::Candle(_) => None,
        }
    }

    /// The update's hyper-parameters for the fused learner.
    pub(crate) fn update_params(&self) -> UpdateParams {
        UpdateParams {
            gamma: self.gamma,
            huber_delta: self.huber_delta as f32,
            td_weight: self.td_weight as f32,
            max_grad_norm: self.max_grad_norm,
            imitation_weight: self.imitation_weight as f32,
            imitation: self.imitation,
        }
    }

    fn adam(&self) -> &Adam {
        match &self.backend {
            Backend::Candle(c) => &c.adam,
            Backend::Fused(f) => &f.adam,
        }
    }

    /// Gradient updates done so far.
    pub fn adam_steps(&self) -> u64 {
        self.adam().steps()
    }

    /// The optimizer moments as named tensors (`m.<name>`, `v.<name>`).
    pub fn optimizer_named(&self, shapes: &[Vec<usize>]) -> crate::io::NamedF32 {
        self.adam().named(&PARAM_NAMES, shapes)
    }

    /// Restores what [`Self::optimizer_named`] saved and the step count.
    pub fn restore_optimizer(
        &mut self,
        step: u64,
        get: impl FnMut(&str) -> Option<Vec<f32>>,
    ) -> Result<(), AgentError> {
        let adam = match &mut self.backend {
            Backend::Candle(c) => &mut c.adam,
            Backend::Fused(f) => &mut f.adam,
        };
        adam.restore(step, &PARAM_NAMES, get)
    }

    /// A network's parameters on the host, in [`PARAM_NAMES`] order.
    pub fn params(&self, which: Net) -> Result<Vec<Vec<f32>>, AgentError> {
        match &self.backend {
            Backend::Candle(c) => Ok(match which {
                Net::Online => c.online.host_params()?,
                Net::Target => c.target.host_params()?,
            }),
            Backend::Fused(f) => Ok(f.layout.unpack(match which {
                Net::Online => &f.online,
                Net::Target => &f.target,
            })),
        }
    }

    /// Sets a network's parameters ([`PARAM_NAMES`] order, checked sizes).
    pub fn set_params(&mut self, which: Net, p: &[Vec<f32>]) -> Result<(), AgentError> {
        match &mut self.backend {
            Backend::Candle(c) => match which {
                Net::Online => c.online.set_host_params(p),
                Net::Target => c.target.set_host_params(p),
            },
            Backend::Fused(f) => f.set_params(which == Net::Target, p),
        }
    }

    fn batch_tensor(net: &QNetwork, data: &[f32], b: usize) -> candle_core::Result<Tensor> {
        let s = net.shape();
        Tensor::from_slice(data, (b, s.frames, s.height, s.width), net.device())
    }

    /// candle's loss graph of `batch`: mean Huber loss plus the imitation
    /// term of labelled samples (with autograd to the online parameters), `Q_online(s, a)` per sample and the targets `y`.
    /// Only for the candle backend (the reference).
    pub fn loss(&self, batch: &Batch) -> Result<(Tensor, Tensor, Vec<f32>), AgentError> {
        let Backend::Candle(c) = &self.backend else {
            return Err(AgentError::Config(
                "loss graph: the fused learner has none (use agent.learner = \"candle\")".into(),
            ));
        };
        let b = batch.len();
        let n = c.online.n_actions();
        check_labels(batch, n)?;
        let dev = c.online.device().clone();
        let next = Self::batch_tensor(&c.online, &batch.next_obs, b)?;
        let q_next_online = host(&c.online.forward(&next)?)?;
        let q_next_target = host(&c.target.forward(&next)?)?;
        let y = double_dqn_targets(
            &batch.rewards,
            &batch.terminated,
            self.gamma,
            &q_next_online,
            &q_next_target,
            n,
        );
        let obs = Self::batch_tensor(&c.online, &batch.obs, b)?;
        let q = c.online.forward(&obs)?;
        let actions = Tensor::from_slice(&batch.actions, (b, 1), &dev)?;
        let q_sa = q.gather(&actions, 1)?.squeeze(1)?;
        let y_t = Tensor::from_slice(&y, b, &dev)?;
        let td = huber(&(&q_sa - &y_t)?, self.huber_delta)?.mean_all()?;
        let mut loss = (td * self.td_weight)?;
        let labelled = batch.labels.iter().any(|&l| l != NO_LABEL);
        if self.imitation_weight > 0.0 && labelled {
            // The term as its first-order expansion at the current Q:
            // sum(q * coef), coef its gradient (held constant), plus the
            // constant that makes the value right. Exact for the margin
            // term (linear in Q given a*); for soft targets the value and
            // the gradient are right, which is all a step uses.
            let qh = host(&q)?;
            let scale = (self.imitation_weight / b as f64) as f32;
            let mut coef = vec![0.0f32; b * n];
            let mut constant = 0.0f32;
            for (i, &l) in batch.labels.iter().enumerate() {
                if l == NO_LABEL {
                    continue;
                }
                let row = &qh[i * n..(i + 1) * n];
                let grad = &mut coef[i * n..(i + 1) * n];
                let j = self
                    .imitation
                    .term(row, l as usize, margins_of(batch, i, n), scale, grad);
                let linear: f32 = grad.iter().zip(row).map(|(g, q)| g * q).sum();
                constant += scale * j - linear;
            }
            let coef = Tensor::from_slice(&coef, (b, n), &dev)?;
            let term = ((&q * &coef)?.sum_all()? + constant as f64)?;
            loss = (loss + term)?;
        }
        Ok((loss, q_sa, y))
    }

    /// One gradient step on `batch`; then, with soft target updates, moves the
    /// target towards the online network.
    pub fn update(&mut self, batch: &Batch) -> Result<UpdateStats, AgentError> {
        let hp = self.update_params();
        if let Backend::Fused(f) = &mut self.backend {
            return f.update(batch, &hp, self.tau);
        }
        let b = batch.len();
        let (loss, q_sa, y) = self.loss(batch)?;
        let grads = loss.backward()?;
        let Backend::Candle(c) = &mut self.backend else {
            unreachable!("fused handled above")
        };
        let grad_norm = c.adam.step(c.online.vars(), &grads, self.max_grad_norm)?;
        if let Some(tau) = self.tau {
            c.target.soft_update_from(&c.online, tau)?;
        }
        let q_sa = q_sa.to_dtype(DType::F32)?.to_vec1::<f32>()?;
        let td_errors: Vec<f32> = y.iter().zip(&q_sa).map(|(y, q)| y - q).collect();
        Ok(UpdateStats {
            loss: loss.to_scalar::<f32>()?,
            mean_q: q_sa.iter().sum::<f32>() / b.max(1) as f32,
            td_errors,
            grad_norm: grad_norm as f32,
        })
    }

    /// Hard target update: copies the online weights into the target.
    pub fn sync_target(&mut self) -> Result<(), AgentError> {
        match &mut self.backend {
            Backend::Candle(c) => Ok(c.target.copy_from(&c.online)?),
            Backend::Fused(f) => {
                f.sync_target();
                Ok(())
            }
        }
    }

    /// Online Q-values of one observation (f32 in `[0, 1]`).
    pub fn q_values(&self, obs: &[f32]) -> Result<Vec<f32>, AgentError> {
        match &self.backend {
            Backend::Candle(c) => Ok(c.online.q_values(obs)?),
            Backend::Fused(f) => Ok(f.q_values(obs)),
        }
    }

    /// `|Q_online(s, a) - Q_target(s, a)|` per action for one observation (f32 in `[0, 1]`).
    pub fn convergence_errors(&self, obs: &[f32]) -> Result<Vec<f32>, AgentError> {
        let (a, b) = match &self.backend {
            Backend::Candle(c) => (c.online.q_values(obs)?, c.target.q_values(obs)?),
            Backend::Fused(f) => (f.q_values(obs), f.target_q_values(obs)),
        };
        Ok(a.iter().zip(&b).map(|(x, y)| (x - y).abs()).collect())
    }
}
