//! The fused D3QN update: both networks on flat buffers, one backward, one Adam loop.

use crate::adam::Adam;
use crate::fused::amx::PackedA;
use crate::fused::gemm::Prec;
use crate::fused::layout::NetLayout;
use crate::fused::net::{
    backward, conv1_forward, forward, forward_rest, grow, Acts, Grads, Scratch,
};
use crate::learner::{check_labels, double_dqn_targets, margins_of, Imitation, UpdateStats};
use crate::qnet::HIDDEN;
use crate::replay::Batch;
use crate::replay::NO_LABEL;
use crate::AgentError;
use std::sync::Mutex;

/// Hyper-parameters of the update (copied from the agent config).
#[derive(Clone, Copy, Debug)]
pub struct UpdateParams {
    pub gamma: f32,
    pub huber_delta: f32,
    /// The TD loss's weight ([`crate::AgentConfig::td_weight`]).
    pub td_weight: f32,
    pub max_grad_norm: f64,
    /// The imitation term's weight (0: off) and kind ([`Imitation`]).
    pub imitation_weight: f32,
    pub imitation: Imitation,
}

/// Buffers of a batch-`B` update, allocated once.
#[derive(Default)]
struct Work {
    /// Online on s (kept for the backward), online on s', target on s'.
    s: Acts,
    next_online: Acts,
    next_target: Acts,
    grads: Grads,
    scratch: [Scratch; 2],
    dq: Vec<f32>,
}

/// The batch-1 forward (acting) with its buffers, allocated on first use.
/// Always f32: acting stays exact whatever the training arithmetic, and one
/// observation is too little work to repay bf16 packing.
pub struct Actor {
    layout: NetLayout,
    work: Mutex<(Acts, [Scratch; 2])>,
}

impl Actor {
    pub fn new(l: &NetLayout) -> Self {
        Self {
            layout: NetLayout {
                prec: Prec::F32,
                ..l.clone()
            },
            work: Mutex::default(),
        }
    }

    /// Q-values of one observation (f32 in `[0, 1]`) under flat `params`.
    pub fn q_values(&self, params: &[f32], obs: &[f32]) -> Vec<f32> {
        let l = &self.layout;
        let mut w = self.work.lock().unwrap_or_else(|e| e.into_inner());
        let (acts, scratch) = &mut *w;
        forward(l, params, None, obs, 1, acts, scratch);
        acts.q[..l.n_actions].to_vec()
    }
}

/// Online and target networks with their optimizer, all on flat buffers.
pub struct FusedLearner {
    pub(crate) layout: NetLayout,
    pub(crate) online: Vec<f32>,
    pub(crate) target: Vec<f32>,
    pub(crate) adam: Adam,
    grad: Vec<f32>,
    work: Work,
    actor: Actor,
    /// bf16 path: the hidden weights of each network prepacked, and whether
    /// the target's copy is current.
    packed: [PackedA; 2],
    target_packed: bool,
}

impl FusedLearner {
    /// From initial online and target parameters ([`crate::qnet::PARAM_NAMES`] order).
    pub fn new(
        layout: NetLayout,
        online: &[Vec<f32>],
        target: &[Vec<f32>],
        adam: (f64, f64, f64, f64),
    ) -> Result<Self, AgentError> {
        let mut on = vec![0.0; layout.total];
        let mut tg = vec![0.0; layout.total];
        layout.pack(online, &mut on)?;
        layout.pack(target, &mut tg)?;
        let (lr, b1, b2, eps) = adam;
        let adam = Adam::new_flat(layout.segments.clone(), layout.total, lr, b1, b2, eps);
        Ok(Self {
            actor: Actor::new(&layout),
            grad: vec![0.0; layout.total],
            layout,
            online: on,
            target: tg,
            adam,
            work: Work::default(),
            packed: Default::default(),
            target_packed: false,
        })
    }

    /// Online Q-values of one observation.
    pub fn q_values(&self, obs: &[f32]) -> Vec<f32> {
        self.actor.q_values(&self.online, obs)
    }

    /// Target Q-values of one observation.
    pub fn target_q_values(&self, obs: &[f32]) -> Vec<f32> {
        self.actor.q_values(&self.target, obs)
    }

    /// Forward passes, loss and gradient of `batch` (into `self.grad`);
    /// returns the loss, `Q_online(s, a)` and the targets.
    pub fn gradients(
        &mut self,
        batch: &Batch,
        hp: &UpdateParams,
    ) -> Result<(f32, Vec<f32>, Vec<f32>), AgentError> {
        let l = &self.layout;
        let b = batch.len();
        let n = l.n_actions;
        let len = l.shape.len();
        if b == 0 || batch.obs.len() != b * len || batch.next_obs.len() != b * len {
            return Err(AgentError::Shape(format!(
                "batch of {b} with {} and {} observation values, expected {} each",
                batch.obs.len(),
                batch.next_obs.len(),
                b * len
            )));
        }
        if let Some(a) = batch.actions.iter().find(|a| **a as usize >= n) {
            return Err(AgentError::Shape(format!("action {a}: expected < {n}")));
        }
        check_labels(batch, n)?;
        // The bf16 path gathers with 32-bit offsets into one batch tensor.
        let per_sample = l.conv.iter().map(|g| g.c * g.plane()).max().unwrap_or(0);
        if l.prec == Prec::Bf16Amx && b.saturating_mul(per_sample) > i32::MAX as usize {
            return Err(AgentError::Shape(format!(
                "batch of {b}: the bf16 learner takes at most {} at this observation size \
                 (or set agent.precision = \"f32\")",
                i32::MAX as usize / per_sample
            )));
        }
        let w = &mut self.work;
        let bf16 = l.prec == Prec::Bf16Amx;
        if bf16 {
            let (hw, m) = (l.hidden_w(), 2 * HIDDEN);
            self.packed[0].pack(&self.online[hw.clone()], m, l.flat);
            if !self.target_packed {
                self.packed[1].pack(&self.target[hw], m, l.flat);
                self.target_packed = true;
            }
        }
        let [p_on, p_tg] = &self.packed;
        let (p_on, p_tg) = (bf16.then_some(p_on), bf16.then_some(p_tg));
        // s': conv1 columns unrolled once for both networks.
        conv1_forward(
            l,
            &[&self.online, &self.target],
            &batch.next_obs,
            b,
            &mut [&mut w.next_online, &mut w.next_target],
            &mut w.scratch,
        );
        forward_rest(l, &self.online, p_on, b, &mut w.next_online, &mut w.scratch);
        forward_rest(l, &self.target, p_tg, b, &mut w.next_target, &mut w.scratch);
        let y = double_dqn_targets(
            &batch.rewards,
            &batch.terminated,
            hp.gamma,
            &w.next_online.q[..b * n],
            &w.next_target.q[..b * n],
            n,
        );
        forward(
            l,
            &self.online,
            p_on,
            &batch.obs,
            b,
            &mut w.s,
            &mut w.scratch,
        );
        let dq = grow(&mut w.dq, b * n);
        dq.fill(0.0);
        let mut q_sa = Vec::with_capacity(b);
        let mut loss = 0.0f32;
        let delta = hp.huber_delta;
        for (i, (&a, &yi)) in batch.actions.iter().zip(&y).enumerate() {
            let q = w.s.q[i * n + a as usize];
            let d = q - yi;
            let c = d.abs().min(delta);
            loss += hp.td_weight * (0.5 * c * c + (d.abs() - c) * delta);
            dq[i * n + a as usize] = hp.td_weight * d.clamp(-delta, delta) / b as f32;
            q_sa.push(q);
        }
        if hp.imitation_weight > 0.0 {
            let scale = hp.imitation_weight / b as f32;
            for (i, &l) in batch.labels.iter().enumerate() {
                if l == NO_LABEL {
                    continue;
                }
                let q = &w.s.q[i * n..(i + 1) * n];
                let grad = &mut dq[i * n..(i + 1) * n];
                let j = hp
                    .imitation
                    .term(q, l as usize, margins_of(batch, i, n), scale, grad);
                loss += hp.imitation_weight * j;
            }
        }
        backward(
            l,
            &self.online,
            &batch.obs,
            b,
            &w.s,
            dq,
            &mut self.grad,
            &mut w.grads,
        );
        Ok((loss / b as f32, q_sa, y))
    }

    /// The gradient of the last [`Self::gradients`] call, per parameter.
    pub fn grad_vectors(&self) -> Vec<Vec<f32>> {
        self.layout.unpack(&self.grad)
    }

    /// One gradient step on `batch`, then a soft target update with `tau`.
    pub fn update(
        &mut self,
        batch: &Batch,
        hp: &UpdateParams,
        tau: Option<f64>,
    ) -> Result<UpdateStats, AgentError> {
        let (loss, q_sa, y) = self.gradients(batch, hp)?;
        let grad_norm = self
            .adam
            .step_flat(&mut self.online, &self.grad, hp.max_grad_norm);
        if let Some(tau) = tau {
            self.soft_update(tau);
        }
        let b = q_sa.len();
        Ok(UpdateStats {
            loss,
            mean_q: q_sa.iter().sum::<f32>() / b.max(1) as f32,
            td_errors: y.iter().zip(&q_sa).map(|(y, q)| y - q).collect(),
            grad_norm: grad_norm as f32,
        })
    }

    /// `target <- tau * online + (1 - tau) * target`.
    pub fn soft_update(&mut self, tau: f64) {
        self.target_packed = false;
        let (a, b) = (tau as f32, (1.0 - tau) as f32);
        for (t, o) in self.target.iter_mut().zip(&self.online) {
            *t = o * a + *t * b;
        }
    }

    /// Sets the online (or, with `target`, the target) parameters from
    /// per-parameter vectors ([`crate::qnet::PARAM_NAMES`] order).
    pub fn set_params(&mut self, target: bool, p: &[Vec<f32>]) -> Result<(), AgentError> {
        if target {
            self.target_packed = false;
            self.layout.pack(p, &mut self.target)
        } else {
            self.layout.pack(p, &mut self.online)
        }
    }

    /// Hard target update.
    pub fn sync_target(&mut self) {
        self.target_packed = false;
        self.target.copy_from_slice(&self.online);
    }
}
