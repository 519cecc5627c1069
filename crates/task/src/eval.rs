//! Episode statistics and policy evaluation.
//!
//! [`EpisodeStats`] is filled step by step from [`StepInfo`]; the trainer
//! uses it for `metrics.csv`, [`evaluate`] for `skyfollow eval`.
//!
//! The headline number is the **follow rate**: steps with the person
//! detected over the episode *budget* (`task.max_steps`), not over the steps
//! flown. A collision forfeits the rest of the budget, so a follower that
//! keeps the person in view for 50 steps and then crashes scores 50/600, not
//! 1.0 (the per-step `tracking_rate` would reward that early crash).

use crate::detector::Detector;
use crate::env::{EnvError, FollowEnv, StepInfo};
use crate::policy::Policy;
use serde::Serialize;
use skyfollow_sim::Simulator;

/// How an episode ended.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EpisodeEnd {
    /// Not ended yet.
    #[default]
    Running,
    /// The drone hit the person.
    PersonCollision,
    /// The drone hit the world (walls, furniture, floor, ceiling).
    WorldCollision,
    /// The step budget ran out.
    Truncated,
}

impl EpisodeEnd {
    pub fn as_str(self) -> &'static str {
        match self {
            EpisodeEnd::Running => "running",
            EpisodeEnd::PersonCollision => "person-collision",
            EpisodeEnd::WorldCollision => "world-collision",
            EpisodeEnd::Truncated => "truncated",
        }
    }
}

/// One episode's numbers.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EpisodeStats {
    pub seed: u64,
    pub episode_return: f64,
    pub length: usize,
    /// The step budget the episode had (`task.max_steps`).
    pub budget: usize,
    pub collided: bool,
    pub end: EpisodeEnd,
    /// Steps with the person detected.
    pub tracked_steps: usize,
    #[serde(skip)]
    centring_sum: f64,
    #[serde(skip)]
    distance_sum: f64,
    #[serde(skip)]
    distance_steps: usize,
}

impl EpisodeStats {
    /// An empty episode of seed `seed` with a budget of `budget` steps.
    pub fn new(seed: u64, budget: usize) -> Self {
        Self {
            seed,
            budget,
            ..Default::default()
        }
    }
    /// Adds one step's reward and info; `truncated` is the step's flag.
    pub fn record(&mut self, reward: f32, info: &StepInfo, truncated: bool) {
        self.episode_return += reward as f64;
        self.length += 1;
        if info.collided && !self.collided {
            self.collided = true;
            self.end = if info.collided_with_person {
                EpisodeEnd::PersonCollision
            } else {
                EpisodeEnd::WorldCollision
            };
        } else if truncated {
            self.end = EpisodeEnd::Truncated;
        }
        if let Some(l) = info.centring_error {
            self.tracked_steps += 1;
            self.centring_sum += l as f64;
            if let Some(d) = info.person_distance {
                self.distance_sum += d as f64;
                self.distance_steps += 1;
            }
        }
    }
    /// Steps with the person detected over the budget: the headline measure.
    pub fn follow_rate(&self) -> f64 {
        ratio(self.tracked_steps as f64, self.budget)
    }
    /// Fraction of the flown steps with the person detected.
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
    /// Mean over episodes of the follow rate (detected steps / budget).
    pub follow_rate: f64,
    pub policy: String,
    pub episodes: usize,
    pub seed: u64,
    pub mean_return: f64,
    pub std_return: f64,
    pub mean_length: f64,
    /// Fraction of episodes that ended in a collision (person or world).
    pub collision_rate: f64,
    /// Fraction of episodes that ended with the drone hitting the person.
    pub person_collision_rate: f64,
    /// Fraction of episodes that ended with the drone hitting the world.
    pub world_collision_rate: f64,
    /// Fraction of all flown steps with the person detected.
    pub tracking_rate: f64,
    /// Mean centring error `l` over steps with the person detected.
    pub mean_centring_error: f64,
    /// Mean distance (m) to the person over steps with the person detected.
    pub mean_follow_distance: f64,
    /// The episodes themselves (`eval --per-episode`; not in `evals.csv`).
    #[serde(skip)]
    pub per_episode: Vec<EpisodeStats>,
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
        let ended = |end: EpisodeEnd| mean(&|e| (e.end == end) as u8 as f64);
        Self {
            follow_rate: mean(&|e| e.follow_rate()),
            policy,
            episodes: n,
            seed,
            mean_return,
            std_return: var.sqrt(),
            mean_length: mean(&|e| e.length as f64),
            collision_rate: mean(&|e| e.collided as u8 as f64),
            person_collision_rate: ended(EpisodeEnd::PersonCollision),
            world_collision_rate: ended(EpisodeEnd::WorldCollision),
            tracking_rate: ratio(tracked as f64, steps),
            mean_centring_error: ratio(eps.iter().map(|e| e.centring_sum).sum(), tracked),
            mean_follow_distance: ratio(eps.iter().map(|e| e.distance_sum).sum(), dist_steps),
            per_episode: eps.to_vec(),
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
    let mut stats = EpisodeStats::new(seed, env.config().max_steps);
    loop {
        let action = policy.act(&obs, &info);
        let step = env.step(action)?;
        stats.record(step.reward, &step.info, step.truncated);
        on_step(env, action, &step);
        if step.terminated || step.truncated {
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
