//! `random`: uniform over the actions, the floor any agent must beat.

use super::Policy;
use crate::env::StepInfo;
use crate::observation::Observation;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub struct RandomPolicy {
    n: usize,
    rng: ChaCha8Rng,
}

impl RandomPolicy {
    pub fn new(action_count: usize) -> Self {
        Self {
            n: action_count,
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }
}

impl Policy for RandomPolicy {
    fn name(&self) -> String {
        "random".into()
    }
    fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7261_6e64_6f6d);
    }
    fn act(&mut self, _obs: &Observation, _info: &StepInfo) -> usize {
        self.rng.gen_range(0..self.n)
    }
}
