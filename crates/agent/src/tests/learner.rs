use super::SMALL;
use crate::learner::{double_dqn_targets, host, huber, Learner, LearnerKind};
use crate::qnet::{dueling_combine, ObsShape, Param};
use crate::replay::Batch;
use crate::{AgentConfig, Net, TargetUpdate};
use candle_core::{Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn dueling_combines_value_and_centred_advantage() {
    let v = Tensor::new(&[[1.0f32], [-2.0]], &Device::Cpu).unwrap();
    let a = Tensor::new(&[[1.0f32, 2.0, 3.0], [0.0, 0.0, 6.0]], &Device::Cpu).unwrap();
    let q = dueling_combine(&v, &a).unwrap().to_vec2::<f32>().unwrap();
    // Row 0: mean(A) = 2 -> 1 + (-1, 0, 1). Row 1: mean(A) = 2 -> -2 + (-2, -2, 4).
    assert_eq!(q, vec![vec![0.0, 1.0, 2.0], vec![-4.0, -4.0, 2.0]]);
}

#[test]
fn double_dqn_target_takes_argmax_online_value_target() {
    // 3 transitions, 2 actions.
    let rewards = [1.0, 0.5, -10.0];
    let terminated = [0.0, 0.0, 1.0];
    // Online prefers action 1, 0, 1; target values differ so that using the
    // target's own argmax (plain DQN) would give other numbers.
    let q_online = [0.0, 5.0, 3.0, 1.0, 0.0, 9.0];
    let q_target = [10.0, 2.0, 4.0, 8.0, 7.0, 7.0];
    let y = double_dqn_targets(&rewards, &terminated, 0.5, &q_online, &q_target, 2);
    assert_eq!(y, vec![1.0 + 0.5 * 2.0, 0.5 + 0.5 * 4.0, -10.0]);
}

#[test]
fn huber_is_quadratic_then_linear() {
    let d = Tensor::new(&[0.5f32, -2.0, 3.0], &Device::Cpu).unwrap();
    let h = huber(&d, 1.0).unwrap().to_vec1::<f32>().unwrap();
    assert_eq!(h, vec![0.125, 1.5, 2.5]);
}

fn batch(b: usize, rng: &mut ChaCha8Rng, terminal_every: usize, truncated_every: usize) -> Batch {
    batch_for(SMALL, 4, b, rng, terminal_every, truncated_every)
}

/// A random batch of `b` transitions of `shape` over `n_actions` actions.
pub(crate) fn batch_for(
    shape: ObsShape,
    n_actions: usize,
    b: usize,
    rng: &mut ChaCha8Rng,
    terminal_every: usize,
    truncated_every: usize,
) -> Batch {
    let n = shape.len();
    let frames: Vec<f32> = (0..b * n).map(|_| rng.gen_range(0.0..1.0)).collect();
    let next: Vec<f32> = (0..b * n).map(|_| rng.gen_range(0.0..1.0)).collect();
    Batch {
        obs: frames,
        next_obs: next,
        actions: (0..b).map(|i| (i % n_actions) as u32).collect(),
        rewards: (0..b).map(|i| (i as f32 * 0.37).sin()).collect(),
        terminated: (0..b)
            .map(|i| (i % terminal_every == 0) as u8 as f32)
            .collect(),
        truncated: (0..b)
            .map(|i| (i % truncated_every == 1) as u8 as f32)
            .collect(),
        labels: Vec::new(),
        margins: Vec::new(),
    }
}

fn learner(cfg: &AgentConfig, kind: LearnerKind, seed: u64) -> Learner {
    learner_for(cfg, SMALL, 4, kind, seed)
}

/// A learner for `shape` and `n_actions` on the CPU, initialised from `seed`.
pub(crate) fn learner_for(
    cfg: &AgentConfig,
    shape: ObsShape,
    n_actions: usize,
    kind: LearnerKind,
    seed: u64,
) -> Learner {
    Learner::new(
        cfg,
        shape,
        n_actions,
        kind,
        &mut ChaCha8Rng::seed_from_u64(seed),
    )
    .unwrap()
}

#[test]
fn loss_on_a_fixed_batch_falls_over_50_updates() {
    let cfg = AgentConfig {
        learning_rate: 1e-3,
        ..AgentConfig::default()
    };
    let mut l = learner(&cfg, LearnerKind::Candle, 7);
    let b = batch(8, &mut ChaCha8Rng::seed_from_u64(8), 3, 5);
    let first = l.update(&b).unwrap();
    let mut last = first.clone();
    for _ in 0..49 {
        last = l.update(&b).unwrap();
    }
    assert!(first.loss.is_finite() && first.grad_norm > 0.0);
    assert!(
        last.loss < 0.5 * first.loss,
        "loss {} -> {}",
        first.loss,
        last.loss
    );
    assert_eq!(last.td_errors.len(), 8);
}

#[test]
fn update_reports_td_errors_against_the_double_dqn_target() {
    let cfg = AgentConfig::default();
    let mut l = learner(&cfg, LearnerKind::Candle, 3);
    let b = batch(4, &mut ChaCha8Rng::seed_from_u64(4), 2, 3);
    let dev = Device::Cpu;
    let x = |d: &[f32]| {
        Tensor::from_slice(d, (4, SMALL.frames, SMALL.height, SMALL.width), &dev).unwrap()
    };
    let c = l.candle().unwrap();
    let qn = host(&c.online.forward(&x(&b.next_obs)).unwrap()).unwrap();
    let qt = host(&c.target.forward(&x(&b.next_obs)).unwrap()).unwrap();
    let q = c
        .online
        .forward(&x(&b.obs))
        .unwrap()
        .to_vec2::<f32>()
        .unwrap();
    let y = double_dqn_targets(&b.rewards, &b.terminated, cfg.gamma as f32, &qn, &qt, 4);
    let s = l.update(&b).unwrap();
    for i in 0..4 {
        let want = y[i] - q[i][b.actions[i] as usize];
        assert!(
            (s.td_errors[i] - want).abs() < 1e-5,
            "td[{i}] {} vs {want}",
            s.td_errors[i]
        );
    }
    // Truncated sample 1 bootstraps: its target differs from its reward.
    assert_eq!(b.truncated[1], 1.0);
    assert!((y[1] - b.rewards[1]).abs() > 1e-6);
    // Terminated sample 0 does not.
    assert_eq!(y[0], b.rewards[0]);
}

#[test]
fn soft_and_hard_target_updates() {
    let cfg = AgentConfig {
        target_update: TargetUpdate::Soft { tau: 0.5 },
        ..AgentConfig::default()
    };
    for kind in [LearnerKind::Candle, LearnerKind::Fused] {
        let mut l = learner(&cfg, kind, 1);
        let last = |l: &Learner, n: Net| l.params(n).unwrap()[Param::Adv2Bias.index()].clone();
        let before = last(&l, Net::Target);
        l.update(&batch(2, &mut ChaCha8Rng::seed_from_u64(2), 2, 2))
            .unwrap();
        let online = last(&l, Net::Online);
        let after = last(&l, Net::Target);
        for i in 0..4 {
            assert!((after[i] - 0.5 * (online[i] + before[i])).abs() < 1e-6);
        }
        assert_ne!(after, online);
        l.sync_target().unwrap();
        assert_eq!(last(&l, Net::Target), online, "{kind:?}");
    }
}

/// The soft-target term: its gradient is the finite difference of its
/// value, and it vanishes where softmax(q) is the target softmax(-m / T).
#[test]
fn soft_term_value_and_gradient() {
    use crate::learner::soft_term;
    let q = [0.3f32, -1.2, 0.9, 0.1];
    let margins = [0.5f32, 0.8, 0.0, 0.2];
    let (label, t) = (2, 0.25);
    let value = |q: &[f32]| soft_term(q, label, Some(&margins), 0.8, t, 1.0, &mut [0.0; 4]);
    let mut grad = [0.0f32; 4];
    let j = soft_term(&q, label, Some(&margins), 0.8, t, 2.0, &mut grad);
    assert!((j - value(&q)).abs() < 1e-6);
    for a in 0..4 {
        let (mut up, mut down) = (q, q);
        up[a] += 1e-2;
        down[a] -= 1e-2;
        let fd = (value(&up) - value(&down)) / 2e-2;
        assert!(
            (grad[a] / 2.0 - fd).abs() < 1e-3,
            "action {a}: {} vs {fd}",
            grad[a] / 2.0
        );
    }
    // Logits equal to -m / T (up to a constant): the minimum, zero gradient.
    let matched = margins.map(|m| 3.0 - m / t);
    let mut g = [0.0f32; 4];
    soft_term(&matched, label, Some(&margins), 0.8, t, 1.0, &mut g);
    assert!(g.iter().all(|g| g.abs() < 1e-6), "{g:?}");
    // No margins row: the constant margin on every other action.
    let mut g = [0.0f32; 4];
    soft_term(&[0.0; 4], 1, None, 0.8, 0.1, 1.0, &mut g);
    assert!(g[1] < 0.0 && [0, 2, 3].iter().all(|&a| g[a] > 0.0), "{g:?}");
}
