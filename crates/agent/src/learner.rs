//! The double-DQN learner: online and target networks, Huber loss, Adam.

use crate::adam::Adam;
use crate::conv::ConvImpl;
use crate::qnet::{ObsShape, QNetwork};
use crate::replay::Batch;
use crate::{AgentConfig, AgentError, TargetUpdate};
use candle_core::{DType, Device, Tensor};
use rand_chacha::ChaCha8Rng;

/// What one gradient update measured.
#[derive(Clone, Debug, PartialEq)]
pub struct UpdateStats {
    /// Mean Huber loss over the batch (before the step).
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

/// Online and target networks with their optimizer.
pub struct Learner {
    pub(crate) online: QNetwork,
    pub(crate) target: QNetwork,
    pub(crate) adam: Adam,
    gamma: f32,
    huber_delta: f64,
    max_grad_norm: f64,
    tau: Option<f64>,
}

impl Learner {
    /// Fresh networks (target = copy of online) initialised from `rng`.
    pub fn new(
        cfg: &AgentConfig,
        shape: ObsShape,
        n_actions: usize,
        conv: ConvImpl,
        device: &Device,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, AgentError> {
        let online = QNetwork::new(shape, n_actions, conv, device, rng)?;
        let target = QNetwork::new(shape, n_actions, conv, device, rng)?;
        target.copy_from(&online)?;
        let sizes: Vec<usize> = online.vars().iter().map(|v| v.elem_count()).collect();
        let adam = Adam::new(
            &sizes,
            cfg.learning_rate,
            cfg.adam_beta1,
            cfg.adam_beta2,
            cfg.adam_eps,
        );
        let tau = match cfg.target_update {
            TargetUpdate::Soft { tau } => Some(tau),
            TargetUpdate::Hard { .. } => None,
        };
        Ok(Self {
            online,
            target,
            adam,
            gamma: cfg.gamma as f32,
            huber_delta: cfg.huber_delta,
            max_grad_norm: cfg.max_grad_norm,
            tau,
        })
    }

    pub fn online(&self) -> &QNetwork {
        &self.online
    }
    pub fn target(&self) -> &QNetwork {
        &self.target
    }

    fn batch_tensor(&self, data: &[f32], b: usize) -> candle_core::Result<Tensor> {
        let s = self.online.shape();
        Tensor::from_slice(data, (b, s.frames, s.height, s.width), self.online.device())
    }

    /// The loss graph of `batch`: mean Huber loss (with autograd to the
    /// online parameters), `Q_online(s, a)` per sample and the targets `y`.
    pub fn loss(&self, batch: &Batch) -> Result<(Tensor, Tensor, Vec<f32>), AgentError> {
        let b = batch.len();
        let n = self.online.n_actions();
        let dev = self.online.device().clone();
        let next = self.batch_tensor(&batch.next_obs, b)?;
        let q_next_online = host(&self.online.forward(&next)?)?;
        let q_next_target = host(&self.target.forward(&next)?)?;
        let y = double_dqn_targets(
            &batch.rewards,
            &batch.terminated,
            self.gamma,
            &q_next_online,
            &q_next_target,
            n,
        );
        let obs = self.batch_tensor(&batch.obs, b)?;
        let q = self.online.forward(&obs)?;
        let actions = Tensor::from_slice(&batch.actions, (b, 1), &dev)?;
        let q_sa = q.gather(&actions, 1)?.squeeze(1)?;
        let y_t = Tensor::from_slice(&y, b, &dev)?;
        let loss = huber(&(&q_sa - &y_t)?, self.huber_delta)?.mean_all()?;
        Ok((loss, q_sa, y))
    }

    /// One gradient step on `batch`; then, with soft target updates, moves the
    /// target towards the online network.
    pub fn update(&mut self, batch: &Batch) -> Result<UpdateStats, AgentError> {
        let b = batch.len();
        let (loss, q_sa, y) = self.loss(batch)?;
        let grads = loss.backward()?;
        let grad_norm = self
            .adam
            .step(self.online.vars(), &grads, self.max_grad_norm)?;
        if let Some(tau) = self.tau {
            self.target.soft_update_from(&self.online, tau)?;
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
    pub fn sync_target(&self) -> Result<(), AgentError> {
        Ok(self.target.copy_from(&self.online)?)
    }

    /// `|Q_online(s, a) - Q_target(s, a)|` per action for one observation (f32 in `[0, 1]`).
    pub fn convergence_errors(&self, obs: &[f32]) -> Result<Vec<f32>, AgentError> {
        let a = self.online.q_values(obs)?;
        let b = self.target.q_values(obs)?;
        Ok(a.iter().zip(&b).map(|(x, y)| (x - y).abs()).collect())
    }
}
