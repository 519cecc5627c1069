//! D3QN agent: dueling Q-network, double-DQN learner, u8 replay buffer and
//! pluggable exploration. The only crate of skyfollow that depends on candle.
//!
//! The training loop talks to [`Agent`]; evaluation loads a [`Policy`].

pub mod adam;
pub mod agent;
pub mod bench;
pub mod config;
pub mod conv;
mod cpu;
pub mod ensemble;
pub mod explore;
pub mod fused;
pub mod io;
pub mod learner;
pub mod qnet;
pub mod replay;
pub mod roofline;
pub mod simd;

pub use agent::{Agent, Policy, PolicyTensors};
pub use config::{AgentConfig, ExplorationConfig, LearnerChoice, Precision, TargetUpdate};
pub use explore::{Choice, Exploration, QSource};
pub use io::AgentError;
pub use learner::{Learner, LearnerKind, Net, UpdateStats};
pub use qnet::{ObsShape, QNetwork};
pub use replay::{Batch, ReplayBuffer};

#[cfg(test)]
mod tests;
