//! Policies: anything that maps what the agent sees to an action index.
//!
//! The baselines live here (`random`, `servo`), and the privileged
//! `planner` teacher; a trained D3QN agent is
//! wrapped as a `Policy` by the training crate.

mod guard;
mod planner;
mod random;
mod servo;

pub use guard::{Airframe, Guard, GuardConfig, SeenMap, UnknownSpace};
pub use planner::{PlannerConfig, PlannerPolicy};
pub use random::RandomPolicy;
pub use servo::{ServoConfig, ServoPolicy};

use crate::env::StepInfo;
use crate::observation::Observation;
use skyfollow_sim::VelocityCommand;

/// Picks actions. `info` carries only what the agent could see itself (the
/// detection); policies must not read its ground-truth fields.
pub trait Policy {
    fn name(&self) -> String;
    /// Called at each episode start with the episode's seed.
    fn reset(&mut self, _seed: u64) {}
    fn act(&mut self, obs: &Observation, info: &StepInfo) -> usize;
    /// Each action's cost at the last [`Self::act`] (lower is better; the
    /// action taken is the cheapest), for a teacher that scores them all:
    /// dense labels for the student. `None` (default) for a policy that
    /// only picks one.
    fn action_costs(&self) -> Option<&[f32]> {
        None
    }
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
    fn action_costs(&self) -> Option<&[f32]> {
        (**self).action_costs()
    }
}

/// The action nearest to standing still.
pub(crate) fn hover(commands: &[VelocityCommand]) -> usize {
    let size = |c: &VelocityCommand| c.forward.abs() + c.vertical.abs() + c.yaw_rate.abs();
    commands
        .iter()
        .enumerate()
        .min_by(|a, b| size(a.1).total_cmp(&size(b.1)))
        .map(|(i, _)| i)
        .unwrap_or(0)
}
