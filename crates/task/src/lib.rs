//! The follow task: turns any [`skyfollow_sim::Simulator`] into a
//! Gymnasium-style environment, and evaluates policies on it
//! (docs/design.md, "The task" and "Measuring a follower").
//!
//! ```text
//! Simulator ──Frame──▶ Detector ──Detection──▶ FollowEnv ──Observation──▶ Policy
//!     ▲                                         (reward, termination)       │
//!     └──────────── VelocityCommand ◀── action table ◀──────────────────────┘
//! ```
//!
//! No deep-learning dependency and no knowledge of the backend: the agent is
//! just another [`policy::Policy`].

pub mod config;
pub mod detector;
pub mod env;
pub mod eval;
pub mod observation;
pub mod policy;
pub mod reward;
pub mod seen;
pub mod sighting;

pub use config::{ActionSpec, ConfigError, ObservationConfig, RewardConfig, TaskConfig};
pub use detector::{DetectError, Detection, Detector, GroundTruthConfig, GroundTruthDetector};
pub use env::{episode_seed, EnvError, FollowEnv, Step, StepInfo};
pub use eval::{evaluate, EpisodeEnd, EpisodeStats, EvalSummary};
pub use observation::{Observation, ObservationSpace, StateEncoder};
pub use policy::{
    Airframe, Guard, GuardConfig, PlannerConfig, PlannerPolicy, Policy, RandomPolicy, ServoConfig,
    ServoPolicy, UnknownSpace,
};
