//! Unit tests of the agent crate (behaviour the training loop relies on).

mod agent;
mod conv;
mod explore;
pub(crate) mod fused;
mod learner;
mod replay;

use crate::qnet::ObsShape;

/// Small observation shape so tests run in milliseconds.
pub(crate) const SMALL: ObsShape = shape(2, 36, 36);

/// The observation shape `frames x height x width`.
pub(crate) const fn shape(frames: usize, height: usize, width: usize) -> ObsShape {
    ObsShape {
        frames,
        height,
        width,
    }
}

/// The error's text of `r`, which must be an error.
pub(crate) fn err_text<T, E: std::fmt::Display>(r: Result<T, E>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}
