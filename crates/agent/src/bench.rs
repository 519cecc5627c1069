//! `skyfollow bench train`: D3QN update throughput and acting latency.
//!
//! Measures exactly what `bench/pytorch_d3qn.py` measures, so the two JSON
//! objects compare one to one: one update = online forward on s and s',
//! target forward on s', double-DQN target, Huber loss on the chosen actions,
//! backward, gradient clip and Adam, on a batch already sampled; and the
//! latency of a batch-1 greedy action from a u8 observation. Replay sampling
//! (with the u8 to f32 conversion) is timed separately.

use crate::qnet::ObsShape;
use crate::{Agent, AgentConfig, AgentError, LearnerChoice, LearnerKind, Precision};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::time::Instant;

/// What to measure.
#[derive(Clone, Debug)]
pub struct TrainBenchOptions {
    pub batch: usize,
    pub frames: usize,
    pub height: usize,
    pub width: usize,
    pub n_actions: usize,
    /// Timed updates (after `warmup` untimed ones).
    pub steps: usize,
    pub warmup: usize,
    /// Worker threads (rayon pool); `None` = all cores.
    pub threads: Option<usize>,
    pub learner: LearnerChoice,
    pub precision: Precision,
    pub seed: u64,
}

impl Default for TrainBenchOptions {
    fn default() -> Self {
        Self {
            batch: 32,
            frames: 4,
            height: 84,
            width: 84,
            n_actions: 8,
            steps: 20,
            warmup: 3,
            threads: None,
            learner: LearnerChoice::Auto,
            precision: Precision::F32,
            seed: 0,
        }
    }
}

/// The benchmark's result (the JSON keys shared with the PyTorch script).
#[derive(Clone, Debug, Serialize)]
pub struct TrainBenchReport {
    pub framework: &'static str,
    /// The learner that ran (`candle`, `fused` or `fused-bf16-amx`); the key
    /// is `conv`, as in the PyTorch script's JSON.
    pub conv: &'static str,
    pub batch: usize,
    pub frames: usize,
    pub height: usize,
    pub width: usize,
    pub n_actions: usize,
    pub threads: usize,
    pub steps: usize,
    pub updates_per_sec: f64,
    pub ms_per_update: f64,
    /// Median batch-1 greedy action latency (u8 observation in, action out).
    pub act_latency_us: f64,
    /// Replay sampling of one batch including the u8 to f32 conversion.
    pub ms_per_sample: f64,
    pub replay_bytes_per_transition: usize,
    /// FLOP of one update ([`crate::roofline::update_flops`]).
    pub flop_per_update: u64,
    /// `flop_per_update * updates_per_sec`, in GFLOP/s.
    pub gflops: f64,
    /// The peak of the path the learner ran, on `threads` cores.
    pub peak: crate::roofline::Peak,
    /// `gflops / peak.gflops`.
    pub peak_share: f64,
}

/// Runs the benchmark on synthetic frames.
pub fn bench_train(opts: &TrainBenchOptions) -> Result<TrainBenchReport, AgentError> {
    if opts.steps == 0 {
        return Err(AgentError::Config(
            "bench steps = 0: expected at least 1".into(),
        ));
    }
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = opts.threads {
        if t == 0 {
            return Err(AgentError::Config(
                "bench threads = 0: expected at least 1".into(),
            ));
        }
        pool = pool.num_threads(t);
    }
    let pool = pool
        .build()
        .map_err(|e| AgentError::Config(format!("thread pool: {e}")))?;
    pool.install(|| run(opts, pool.current_num_threads()))
}

fn run(opts: &TrainBenchOptions, threads: usize) -> Result<TrainBenchReport, AgentError> {
    let shape = ObsShape {
        frames: opts.frames,
        height: opts.height,
        width: opts.width,
    };
    let cfg = AgentConfig {
        batch_size: opts.batch,
        buffer_size: 4096,
        learner: opts.learner,
        precision: opts.precision,
        ..AgentConfig::default()
    };
    let mut agent = Agent::new(cfg, shape, opts.n_actions, 1_000_000, opts.seed)?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut frame = vec![0u8; shape.frame_len()];
    for i in 0..2048 {
        rng.fill(&mut frame[..]);
        if i % 200 == 0 {
            agent.observe_reset(&frame)?;
        } else {
            let a = rng.gen_range(0..opts.n_actions);
            agent.observe_step(a, rng.gen_range(-1.0..1.0), &frame, i % 200 == 199, false)?;
        }
    }
    let mut sample_rng = ChaCha8Rng::seed_from_u64(opts.seed + 1);
    let mut batch = crate::Batch::default();
    let t0 = Instant::now();
    for _ in 0..opts.steps {
        agent
            .replay
            .sample_into(opts.batch, &mut sample_rng, &mut batch)?;
    }
    let ms_per_sample = t0.elapsed().as_secs_f64() * 1e3 / opts.steps as f64;
    for _ in 0..opts.warmup {
        agent.learner.update(&batch)?;
    }
    let t0 = Instant::now();
    for _ in 0..opts.steps {
        agent.learner.update(&batch)?;
    }
    let secs = t0.elapsed().as_secs_f64();
    let mut obs = vec![0u8; shape.len()];
    rng.fill(&mut obs[..]);
    for _ in 0..10 {
        agent.act_greedy(&obs)?;
    }
    let mut lat: Vec<f64> = (0..200)
        .map(|_| {
            let t = Instant::now();
            let a = agent.act_greedy(&obs);
            let dt = t.elapsed().as_secs_f64() * 1e6;
            a.map(|_| dt)
        })
        .collect::<Result<_, _>>()?;
    lat.sort_by(f64::total_cmp);
    let updates_per_sec = opts.steps as f64 / secs;
    let flop_per_update = crate::roofline::update_flops(shape, opts.n_actions, opts.batch);
    let gflops = flop_per_update as f64 * updates_per_sec / 1e9;
    let peak = crate::roofline::peak(agent.learner().backend_name(), threads);
    Ok(TrainBenchReport {
        framework: if agent.learner_kind() == LearnerKind::Fused {
            "skyfollow-fused"
        } else {
            "skyfollow-candle"
        },
        conv: agent.learner().backend_name(),
        batch: opts.batch,
        frames: opts.frames,
        height: opts.height,
        width: opts.width,
        n_actions: opts.n_actions,
        threads,
        steps: opts.steps,
        updates_per_sec,
        ms_per_update: secs * 1e3 / opts.steps as f64,
        act_latency_us: lat[lat.len() / 2],
        ms_per_sample,
        replay_bytes_per_transition: agent.replay().bytes_per_transition(),
        flop_per_update,
        gflops,
        peak_share: gflops / peak.gflops,
        peak,
    })
}
