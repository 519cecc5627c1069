//! The follow task: turns any [`skyfollow_sim::Simulator`] into a
//! Gymnasium-style environment.

pub mod detector;

pub use detector::{DetectError, Detection, Detector};
