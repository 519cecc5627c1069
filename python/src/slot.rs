//! One env as the bindings drive it: the Rust env, its episode seeds, and
//! next-step autoreset. The single env and every sub-env of the vector env
//! are a [`Slot`], so both step through exactly the same code.

use crate::config::RustEnv;
use skyfollow_task::episode_seed;
use skyfollow_task::{EnvError, StepInfo};

/// What one `reset` or `step` reports besides the observation, flat, so the
/// vector env can write it into batched arrays and the single env into a dict.
#[derive(Clone, Copy, Debug, Default)]
pub struct Row {
    pub reward: f32,
    pub terminated: bool,
    pub truncated: bool,
    pub detected: bool,
    pub collision: bool,
    /// `[x_min, y_min, x_max, y_max]`, normalised; zeros when not detected.
    pub bbox: [f32; 4],
    pub centring_error: f32,
    /// Metres; NaN when unknown (never, for the embedded simulator).
    pub person_distance: f32,
    pub step: u64,
    /// The seed this episode was reset with (for replaying it).
    pub episode_seed: u64,
}

/// Episode seeds after the last seeded reset: that seed, then the trainer's
/// sequence `episode_seed(seed, 1)`, `episode_seed(seed, 2)`, ... rather
/// than `seed + 1, seed + 2`, which would make the episodes of vector
/// sub-env k (seeded `s + k`) repeat those of sub-env k + 1.
#[derive(Clone, Copy, Debug, Default)]
struct Seeds {
    base: u64,
    episode: u64,
    current: u64,
}

impl Seeds {
    fn next(&mut self, seed: Option<u64>) -> u64 {
        self.current = match seed {
            Some(s) => {
                self.base = s;
                self.episode = 0;
                s
            }
            None => {
                self.episode += 1;
                episode_seed(self.base, self.episode)
            }
        };
        self.current
    }
}

pub struct Slot {
    pub env: RustEnv,
    seeds: Seeds,
    /// The episode has ended (or never started): the next vector step resets.
    pub needs_reset: bool,
    started: bool,
}

impl Slot {
    pub fn new(env: RustEnv) -> Self {
        Self {
            env,
            seeds: Seeds::default(),
            needs_reset: true,
            started: false,
        }
    }

    /// Whether any reset has run: before one, an unseeded reset has no
    /// sequence to continue (the Python side draws a seed then).
    pub fn started(&self) -> bool {
        self.started
    }

    /// Resets with `seed` (or the next seed of the sequence) into `obs`.
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [u8]) -> Result<Row, EnvError> {
        let s = self.seeds.next(seed);
        let (o, info) = self.env.reset(s)?;
        obs.copy_from_slice(&o.data);
        self.needs_reset = false;
        self.started = true;
        Ok(self.row(&info, 0.0, false, false))
    }

    /// One step into `obs`; the episode's end arms the next-step autoreset.
    pub fn step(&mut self, action: usize, obs: &mut [u8]) -> Result<Row, EnvError> {
        let s = self.env.step(action)?;
        obs.copy_from_slice(&s.obs.data);
        self.needs_reset = s.terminated || s.truncated;
        Ok(self.row(&s.info, s.reward, s.terminated, s.truncated))
    }

    /// Gymnasium's next-step autoreset: a finished sub-env ignores its action
    /// and resets (reward 0, not terminated, not truncated).
    pub fn step_or_reset(&mut self, action: usize, obs: &mut [u8]) -> Result<Row, EnvError> {
        if self.needs_reset {
            self.reset(None, obs)
        } else {
            self.step(action, obs)
        }
    }

    fn row(&self, info: &StepInfo, reward: f32, terminated: bool, truncated: bool) -> Row {
        Row {
            reward,
            terminated,
            truncated,
            detected: info.detected(),
            collision: info.collided,
            bbox: info.detection.as_ref().map_or([0.0; 4], |d| d.bbox),
            centring_error: info.centring_error.unwrap_or(f32::NAN),
            person_distance: info.person_distance.unwrap_or(f32::NAN),
            step: info.step as u64,
            episode_seed: self.seeds.current,
        }
    }
}
