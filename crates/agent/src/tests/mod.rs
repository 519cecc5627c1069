//! Unit tests of the agent crate (behaviour the training loop relies on).

mod agent;
mod conv;
mod explore;
pub(crate) mod fused;
mod learner;
mod replay;

use crate::qnet::ObsShape;

/// Small observation shape so tests run in milliseconds.
pub(crate) const SMALL: ObsShape = ObsShape {
    frames: 2,
    height: 36,
    width: 36,
};
