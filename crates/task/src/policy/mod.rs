//! Policies: anything that maps what the agent sees to an action index.
//!
//! The baselines live here (`random`, `servo`); a trained D3QN agent is
//! wrapped as a `Policy` by the training crate.

mod random;
mod servo;

pub use random::RandomPolicy;
pub use servo::{ServoConfig, ServoPolicy};

use crate::env::StepInfo;
use crate::observation::Observation;

/// Picks actions. `info` carries only what the agent could see itself (the
/// detection); policies must not read its ground-truth fields.
pub trait Policy {
    fn name(&self) -> String;
    /// Called at each episode start with the episode's seed.
    fn reset(&mut self, _seed: u64) {}
    fn act(&mut self, obs: &Observation, info: &StepInfo) -> usize;
}

impl<P: Policy + ?Sized> Policy for Box<P> {
    fn name(&self) -> String {
        (**self).name()
    }
    fn reset(&mut self, seed: u64) {
        (**self).reset(seed)
    }
    fn act(&mut self, obs: &Observation, info: &StepInfo) -> usize {
        (**self).act(obs, info)
    }
}
