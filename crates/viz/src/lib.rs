//! Visualisation: previews, maps, recordings, plots.
//!
//! - [`image_io`]: PNG/JPEG files to and from the simulator's [`skyfollow_sim::Image`].
//! - [`annotate`]: detection boxes and labels drawn into an image.

pub mod annotate;
pub mod image_io;
