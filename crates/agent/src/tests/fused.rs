//! The fused CPU learner against candle's graph (the reference).

use super::learner::{batch_for, learner_for};
use super::shape;
use crate::learner::LearnerKind;
use crate::qnet::ObsShape;
use crate::replay::Batch;
use crate::{AgentConfig, Learner, Net};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// `||a - b|| / ||b||` (0 when both are 0).
/// The exact path (the default is bf16, which falls back to f32 only
/// without AMX): every comparison with candle runs in f32.
static EXACT: std::sync::LazyLock<AgentConfig> = std::sync::LazyLock::new(|| AgentConfig {
    precision: crate::Precision::F32,
    ..AgentConfig::default()
});

fn rel(a: &[f32], b: &[f32]) -> f64 {
    assert_eq!(a.len(), b.len());
    let d: f64 = a.iter().zip(b).map(|(x, y)| ((x - y) as f64).powi(2)).sum();
    let n: f64 = b.iter().map(|y| (*y as f64).powi(2)).sum();
    if n == 0.0 {
        d.sqrt()
    } else {
        (d / n).sqrt()
    }
}

/// Every element within `tol` of the tensor's largest magnitude, and the
/// tensor within `tol` in relative L2 norm.
fn assert_close(a: &[f32], b: &[f32], tol: f32, what: &str) {
    let scale = b.iter().fold(0f32, |m, x| m.max(x.abs())).max(1e-12);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * scale,
            "{what}[{i}]: fused {x} vs candle {y} (scale {scale})"
        );
    }
    let r = rel(a, b);
    assert!(r <= tol as f64, "{what}: relative error {r}");
}

/// candle's loss, `Q(s, a)`, targets and gradients on `batch`.
fn candle_grads(l: &Learner, b: &Batch) -> (f32, Vec<f32>, Vec<f32>, Vec<Vec<f32>>) {
    let (loss, q_sa, y) = l.loss(b).unwrap();
    let g = loss.backward().unwrap();
    let grads = l
        .candle()
        .unwrap()
        .online
        .vars()
        .iter()
        .map(|v| crate::learner::host(g.get(v).unwrap()).unwrap())
        .collect();
    (
        loss.to_scalar::<f32>().unwrap(),
        crate::learner::host(&q_sa).unwrap(),
        y,
        grads,
    )
}

/// Loss, `Q(s, a)`, targets and all fourteen parameter gradients of the
/// fused learner agree with candle's to 1e-4 on a fixed batch.
fn check_gradients(shape: ObsShape, n_actions: usize, b: usize, seed: u64) {
    check_gradients_with(&EXACT, shape, n_actions, b, seed, &[], &[]);
}

/// [`check_gradients`] under `cfg`, with the batch's `labels` and dense
/// `margins` (`[b, n_actions]` or empty).
fn check_gradients_with(
    cfg: &AgentConfig,
    shape: ObsShape,
    n_actions: usize,
    b: usize,
    seed: u64,
    labels: &[u32],
    margins: &[f32],
) {
    let cfg = cfg.clone();
    let c = learner_for(&cfg, shape, n_actions, LearnerKind::Candle, seed);
    let mut f = learner_for(&cfg, shape, n_actions, LearnerKind::Fused, seed);
    assert_eq!(
        c.params(Net::Online).unwrap(),
        f.params(Net::Online).unwrap(),
        "same seed, same initial weights"
    );
    let batch = batch_for(
        shape,
        n_actions,
        b,
        &mut ChaCha8Rng::seed_from_u64(seed + 1),
        3,
        4,
    );
    let batch = Batch {
        labels: labels.to_vec(),
        margins: margins.to_vec(),
        ..batch
    };
    let (loss_c, q_c, y_c, g_c) = candle_grads(&c, &batch);
    let hp = f.update_params();
    let fl = f.fused_mut().unwrap();
    let (loss_f, q_f, y_f) = fl.gradients(&batch, &hp).unwrap();
    let g_f = fl.grad_vectors();
    let what = format!("{shape:?} b={b}");
    assert!(
        (loss_f - loss_c).abs() <= 1e-4 * loss_c.abs().max(1e-3),
        "{what}: loss {loss_f} vs {loss_c}"
    );
    assert_close(&q_f, &q_c, 1e-4, &format!("{what} q_sa"));
    assert_close(&y_f, &y_c, 1e-4, &format!("{what} y"));
    for (i, (gf, gc)) in g_f.iter().zip(&g_c).enumerate() {
        let name = crate::qnet::PARAM_NAMES[i];
        assert_close(gf, gc, 1e-4, &format!("{what} grad {name}"));
    }
}

#[test]
fn fused_gradients_match_candle_at_84x84() {
    // The network's own conv shapes: 8x8/4 on 84, 4x4/2 on 20, 3x3/1 on 9.
    let s = shape(4, 84, 84);
    check_gradients(s, 8, 4, 1);
}

#[test]
fn fused_gradients_match_candle_on_odd_shapes_and_batch_1() {
    // 45x39: (45-8) and (39-8) not divisible by 4, later layers odd too; 3 frames.
    let odd = shape(3, 45, 39);
    check_gradients(odd, 5, 1, 2);
    check_gradients(odd, 5, 5, 3);
    // 42x42 (the quickstart) and the smallest input, 36x36, with one action.
    let quick = shape(4, 42, 42);
    check_gradients(quick, 8, 3, 4);
    let tiny = shape(1, 36, 37);
    check_gradients(tiny, 1, 2, 5);
}

/// The imitation term (DQfD's large margin) on labelled samples, some
/// unlabelled: the fused learner's loss and gradients equal candle's.
#[test]
fn fused_imitation_term_matches_candle() {
    use crate::replay::NO_LABEL;
    let cfg = AgentConfig {
        imitation_weight: 1.5,
        imitation_margin: 0.8,
        ..EXACT.clone()
    };
    let quick = shape(4, 42, 42);
    let labels = [3, NO_LABEL, 0, 7, NO_LABEL, 5];
    check_gradients_with(&cfg, quick, 8, labels.len(), 11, &labels, &[]);
    // A label equal to the sample's action, and a batch with no label at all.
    check_gradients_with(&cfg, quick, 8, 2, 12, &[0, 1], &[]);
    check_gradients_with(&cfg, quick, 8, 2, 13, &[NO_LABEL, NO_LABEL], &[]);
}

/// Dense labels (per-action margins from a teacher's costs), with a row of
/// NaN (no margins: the constant one) and an unlabelled sample: the fused
/// learner's loss and gradients equal candle's.
#[test]
fn fused_dense_margins_match_candle() {
    use crate::replay::NO_LABEL;
    let cfg = AgentConfig {
        imitation_weight: 1.5,
        imitation_margin: 0.8,
        ..EXACT.clone()
    };
    let quick = shape(4, 42, 42);
    let labels = [2, 0, NO_LABEL, 3];
    let nan = f32::NAN;
    #[rustfmt::skip]
    let margins = [
        0.8, 0.0, 0.0, 0.3,  // two actions as good as the label's
        nan, nan, nan, nan,  // labelled without costs
        nan, nan, nan, nan,  // unlabelled
        0.1, 0.8, 0.5, 0.0,
    ];
    check_gradients_with(&cfg, quick, 4, labels.len(), 14, &labels, &margins);
    // The imitation term alone (no TD loss), and a halved TD loss.
    for td_weight in [0.0, 0.5] {
        let cfg = AgentConfig {
            td_weight,
            ..cfg.clone()
        };
        check_gradients_with(&cfg, quick, 4, labels.len(), 15, &labels, &margins);
    }
}

/// Soft targets (`imitation_temperature > 0`) on dense and constant
/// margins and an unlabelled sample, beside the TD loss: the fused
/// learner's loss and gradients equal candle's. (Alone the term gives the
/// dueling head's value stream no gradient, exactly: the cross-entropy
/// does not change when every Q moves by the same amount. Both learners
/// then hold rounding noise there, which no tolerance compares.)
#[test]
fn fused_soft_targets_match_candle() {
    use crate::replay::NO_LABEL;
    let quick = shape(4, 42, 42);
    let labels = [2, 0, NO_LABEL, 3];
    let nan = f32::NAN;
    #[rustfmt::skip]
    let margins = [
        0.8, 0.0, 0.0, 0.3,
        nan, nan, nan, nan,
        nan, nan, nan, nan,
        0.1, 0.8, 0.5, 0.0,
    ];
    for td_weight in [0.5, 1.0] {
        let cfg = AgentConfig {
            imitation_weight: 1.5,
            imitation_temperature: 0.1,
            td_weight,
            ..EXACT.clone()
        };
        check_gradients_with(&cfg, quick, 4, labels.len(), 16, &labels, &margins);
    }
}

/// Updates on a fixed batch with a strong imitation term make each
/// labelled observation's greedy action its label, on both learners.
#[test]
fn imitation_makes_the_labels_greedy() {
    let shape = super::SMALL;
    for kind in [LearnerKind::Fused, LearnerKind::Candle] {
        let cfg = AgentConfig {
            learning_rate: 1e-3,
            imitation_weight: 5.0,
            ..EXACT.clone()
        };
        let mut l = learner_for(&cfg, shape, 4, kind, 21);
        let b = batch_for(shape, 4, 8, &mut ChaCha8Rng::seed_from_u64(22), 3, 5);
        // Labels unlike the batch's actions (action i % 4, label (i + 2) % 4).
        let labels: Vec<u32> = (0..8).map(|i| (i + 2) % 4).collect();
        let b = Batch {
            labels: labels.clone(),
            ..b
        };
        let greedy = |l: &Learner| -> Vec<u32> {
            b.obs
                .chunks(shape.len())
                .map(|o| crate::explore::argmax(&l.q_values(o).unwrap()) as u32)
                .collect()
        };
        assert_ne!(greedy(&l), labels, "{kind:?}: already greedy at init");
        for _ in 0..200 {
            l.update(&b).unwrap();
        }
        assert_eq!(greedy(&l), labels, "{kind:?}");
    }
}

#[test]
fn bad_labels_are_refused_with_the_value_named() {
    let shape = super::SMALL;
    let mut l = learner_for(&EXACT, shape, 4, LearnerKind::Fused, 1);
    let b = batch_for(shape, 4, 3, &mut ChaCha8Rng::seed_from_u64(2), 3, 5);
    let e = l
        .update(&Batch {
            labels: vec![0, 4, 1],
            ..b.clone()
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("label 4: expected < 4"), "{e}");
    let e = l
        .update(&Batch {
            labels: vec![0],
            ..b
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("3 with 1 labels"), "{e}");
}

#[test]
fn fused_updates_track_candle_updates() {
    let shape = super::SMALL;
    let cfg = AgentConfig {
        learning_rate: 1e-3,
        ..EXACT.clone()
    };
    let mut c = learner_for(&cfg, shape, 4, LearnerKind::Candle, 9);
    let mut f = learner_for(&cfg, shape, 4, LearnerKind::Fused, 9);
    let b = batch_for(shape, 4, 6, &mut ChaCha8Rng::seed_from_u64(10), 3, 4);
    for step in 0..3 {
        let sc = c.update(&b).unwrap();
        let sf = f.update(&b).unwrap();
        assert!(
            (sc.loss - sf.loss).abs() <= 1e-4 * sc.loss.abs().max(1e-3),
            "step {step}: loss {} vs {}",
            sf.loss,
            sc.loss
        );
        assert!((sc.grad_norm - sf.grad_norm).abs() <= 1e-4 * sc.grad_norm);
        assert_close(&sf.td_errors, &sc.td_errors, 1e-4, "td errors");
    }
    let (pc, pf) = (
        c.params(Net::Online).unwrap(),
        f.params(Net::Online).unwrap(),
    );
    for (i, (a, b)) in pf.iter().zip(&pc).enumerate() {
        // Adam's first steps are about lr * sign(g): a gradient near zero may
        // flip, so parameters are compared in norm.
        let r = rel(a, b);
        assert!(
            r < 1e-4,
            "{}: relative error {r}",
            crate::qnet::PARAM_NAMES[i]
        );
    }
    let obs = &b.obs[..shape.len()];
    assert_close(
        &f.q_values(obs).unwrap(),
        &c.q_values(obs).unwrap(),
        1e-4,
        "act q-values",
    );
    assert_close(
        &f.convergence_errors(obs).unwrap(),
        &c.convergence_errors(obs).unwrap(),
        1e-3,
        "convergence errors",
    );
}

#[test]
fn fused_update_is_deterministic_on_one_thread_or_two() {
    let shape = super::SMALL;
    let b = batch_for(shape, 4, 7, &mut ChaCha8Rng::seed_from_u64(3), 3, 4);
    for precision in [crate::Precision::F32, crate::Precision::Bf16] {
        let cfg = AgentConfig {
            precision,
            ..AgentConfig::default()
        };
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut l = learner_for(&cfg, shape, 4, LearnerKind::Fused, 4);
                let stats: Vec<_> = (0..3).map(|_| l.update(&b).unwrap()).collect();
                (stats, l.params(Net::Online).unwrap())
            })
        };
        let (s1, p1) = run(1);
        let (s2, p2) = run(2);
        let (s3, p3) = run(2);
        assert_eq!(
            p1, p2,
            "{precision:?}: one thread vs two, bit-identical parameters"
        );
        assert_eq!(
            p2, p3,
            "{precision:?}: two identical runs, bit-identical parameters"
        );
        assert_eq!(s1, s2);
        assert_eq!(s2, s3);
    }
}

#[test]
fn fused_loss_falls_on_a_fixed_batch() {
    let shape = super::SMALL;
    let cfg = AgentConfig {
        learning_rate: 1e-3,
        ..AgentConfig::default()
    };
    let mut l = learner_for(&cfg, shape, 4, LearnerKind::Fused, 7);
    let b = batch_for(shape, 4, 8, &mut ChaCha8Rng::seed_from_u64(8), 3, 5);
    assert_loss_halves(&mut l, &b, 50, "f32");
}

/// `n` updates on one batch at least halve its loss.
fn assert_loss_halves(l: &mut Learner, b: &Batch, n: usize, what: &str) {
    let first = l.update(b).unwrap().loss;
    let last = (1..n).fold(first, |_, _| l.update(b).unwrap().loss);
    assert!(last < 0.5 * first, "{what}: loss {first} -> {last}");
}

/// f32 and bf16 fused learners from the same seed, their gradients on one
/// batch of `n`: loss and Q(s, a) agree, and every parameter's gradient stays
/// within 20% of f32's (the forward's activations are within 0.4%, but the
/// gradients, sums over the batch that nearly cancel, move by up to ~13% at
/// init: biases, conv1). Returns the bf16 learner and the batch.
fn bf16_against_f32(
    cfg: &AgentConfig,
    shape: ObsShape,
    n: usize,
    seed: u64,
    batch_seed: u64,
) -> (Learner, Batch) {
    let bf_cfg = AgentConfig {
        precision: crate::Precision::Bf16,
        ..cfg.clone()
    };
    let mut a = learner_for(cfg, shape, 8, LearnerKind::Fused, seed);
    let mut b = learner_for(&bf_cfg, shape, 8, LearnerKind::Fused, seed);
    assert_eq!(b.backend_name(), "fused-bf16-amx");
    let batch = batch_for(
        shape,
        8,
        n,
        &mut ChaCha8Rng::seed_from_u64(batch_seed),
        3,
        4,
    );
    let hp = a.update_params();
    let (la, qa, _) = a.fused_mut().unwrap().gradients(&batch, &hp).unwrap();
    let (lb, qb, _) = b.fused_mut().unwrap().gradients(&batch, &hp).unwrap();
    assert!(
        (la - lb).abs() <= 2e-2 * la.abs(),
        "{shape:?}: loss {la} vs {lb}"
    );
    assert!(rel(&qb, &qa) < 1e-2, "{shape:?}: Q(s, a)");
    let (ga, gb) = (
        a.fused().unwrap().grad_vectors(),
        b.fused().unwrap().grad_vectors(),
    );
    for (i, (x, y)) in gb.iter().zip(&ga).enumerate() {
        let r = rel(x, y);
        assert!(
            r < 0.2,
            "{shape:?} batch {n}: {} bf16 vs f32 relative error {r}",
            crate::qnet::PARAM_NAMES[i]
        );
    }
    (b, batch)
}

/// Whether the AMX-BF16 tests can run here. Without AMX they are skipped,
/// unless `SKYFOLLOW_REQUIRE_AMX=1` (CI sets it where the CPU has AMX), which
/// makes a missing AMX unit a failure instead of a silent pass.
pub(crate) fn amx_here() -> bool {
    if crate::fused::amx::available() {
        return true;
    }
    assert!(
        std::env::var("SKYFOLLOW_REQUIRE_AMX").as_deref() != Ok("1"),
        "SKYFOLLOW_REQUIRE_AMX=1 but this CPU (or kernel) gives no AMX-BF16"
    );
    eprintln!("no AMX-BF16 here: skipped (set SKYFOLLOW_REQUIRE_AMX=1 to fail instead)");
    false
}

#[test]
fn bf16_gradients_stay_close_to_f32_and_its_loss_falls() {
    if !amx_here() {
        return;
    }
    let shape = shape(4, 42, 42);
    let cfg = AgentConfig {
        learning_rate: 1e-3,
        ..EXACT.clone()
    };
    let (mut b, batch) = bf16_against_f32(&cfg, shape, 16, 5, 6);
    assert_loss_halves(&mut b, &batch, 30, "bf16");
}

#[test]
fn bf16_gradients_follow_f32_at_84x84_and_batch_1() {
    if !amx_here() {
        return;
    }
    // The full-size network (conv1 chunks, every tile edge) and a batch of
    // one (one thread's half of the images is empty).
    let big = shape(4, 84, 84);
    for (shape, n) in [(big, 4), (super::SMALL, 1)] {
        bf16_against_f32(&EXACT, shape, n, 9, 2);
    }
}
