//! Episode statistics and policy evaluation.
//!
//! [`EpisodeStats`] is filled step by step from [`StepInfo`]; the trainer
//! uses it for `metrics.csv`, [`evaluate`] for `skyfollow eval`.

use crate::detector::Detector;
use crate::env::{EnvError, FollowEnv, StepInfo};
use crate::policy::Policy;
use serde::Serialize;
use skyfollow_sim::Simulator;

/// One episode's numbers.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EpisodeStats {
    pub seed: u64,
    pub episode_return: f64,
    pub length: usize,
    pub collided: bool,
    pub truncated: bool,
    /// Steps with the person detected.
    pub tracked_steps: usize,
    centring_sum: f64,
    distance_sum: f64,
    distance_steps: usize,
}

impl EpisodeStats {
    pub fn new(seed: u64) -> Self {
        Self {
            seed,
            ..Default::default()
        }
    }
    /// Adds one step's reward and info.
    pub fn record(&mut self, reward: f32, info: &StepInfo) {
        self.episode_return += reward as f64;
        self.length += 1;
        self.collided |= info.collided;
        if let Some(l) = info.centring_error {
            self.tracked_steps += 1;
            self.centring_sum += l as f64;
            if let Some(d) = info.person_distance {
                self.distance_sum += d as f64;
                self.distance_steps += 1;
            }
        }
    }
    /// Fraction of steps with the person detected.
    pub fn tracking_rate(&self) -> f64 {
        ratio(self.tracked_steps as f64, self.length)
    }
    /// Mean `l` over steps with the person detected (NaN if never).
    pub fn mean_centring_error(&self) -> f64 {
        ratio(self.centring_sum, self.tracked_steps)
    }
    /// Mean ground-truth distance (m) over steps with the person detected.
    pub fn mean_follow_distance(&self) -> f64 {
        ratio(self.distance_sum, self.distance_steps)
    }
}

fn ratio(num: f64, den: usize) -> f64 {
    if den == 0 {
        f64::NAN
    } else {
        num / den as f64
    }
}

/// The result of `skyfollow eval`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalSummary {
    pub policy: String,
    pub episodes: usize,
    pub seed: u64,
    pub mean_return: f64,
    pub std_return: f64,
    pub mean_length: f64,
    /// Fraction of episodes that ended in a collision.
    pub collision_rate: f64,
    /// Fraction of all steps with the person detected.
    pub tracking_rate: f64,
    /// Mean centring error `l` over steps with the person detected.
    pub mean_centring_error: f64,
    /// Mean distance (m) to the person over steps with the person detected.
    pub mean_follow_distance: f64,
}

impl EvalSummary {
    pub fn from_episodes(policy: String, seed: u64, eps: &[EpisodeStats]) -> Self {
        let n = eps.len();
        let mean = |f: &dyn Fn(&EpisodeStats) -> f64| ratio(eps.iter().map(f).sum(), n);
        let mean_return = mean(&|e| e.episode_return);
        let var = mean(&|e| (e.episode_return - mean_return).powi(2));
        let steps: usize = eps.iter().map(|e| e.length).sum();
        let tracked: usize = eps.iter().map(|e| e.tracked_steps).sum();
        let dist_steps: usize = eps.iter().map(|e| e.distance_steps).sum();
        Self {
            policy,
            episodes: n,
            seed,
            mean_return,
            std_return: var.sqrt(),
            mean_length: mean(&|e| e.length as f64),
            collision_rate: mean(&|e| e.collided as u8 as f64),
            tracking_rate: ratio(tracked as f64, steps),
            mean_centring_error: ratio(eps.iter().map(|e| e.centring_sum).sum(), tracked),
            mean_follow_distance: ratio(eps.iter().map(|e| e.distance_sum).sum(), dist_steps),
        }
    }
}

/// Runs one episode of `policy` from `seed` to its end.
pub fn run_episode<S: Simulator, D: Detector, P: Policy + ?Sized>(
    env: &mut FollowEnv<S, D>,
    policy: &mut P,
    seed: u64,
    mut on_step: impl FnMut(&FollowEnv<S, D>, usize, &crate::env::Step),
) -> Result<EpisodeStats, EnvError> {
    let (mut obs, mut info) = env.reset(seed)?;
    policy.reset(seed);
    let mut stats = EpisodeStats::new(seed);
    loop {
        let action = policy.act(&obs, &info);
        let step = env.step(action)?;
        stats.record(step.reward, &step.info);
        on_step(env, action, &step);
        if step.terminated || step.truncated {
            stats.truncated = step.truncated;
            return Ok(stats);
        }
        obs = step.obs;
        info = step.info;
    }
}

/// Runs `episodes` episodes, episode `i` from seed `seed + i`, calling
/// `on_episode` after each (progress bars).
pub fn evaluate<S: Simulator, D: Detector, P: Policy + ?Sized>(
    env: &mut FollowEnv<S, D>,
    policy: &mut P,
    episodes: usize,
    seed: u64,
    mut on_episode: impl FnMut(&EpisodeStats),
) -> Result<EvalSummary, EnvError> {
    let mut all = Vec::with_capacity(episodes);
    for i in 0..episodes {
        let stats = run_episode(env, policy, seed.wrapping_add(i as u64), |_, _, _| {})?;
        on_episode(&stats);
        all.push(stats);
    }
    Ok(EvalSummary::from_episodes(policy.name(), seed, &all))
}
