//! Recordings of one episode as an animated GIF, like the article's
//! Figures 10 and 11: per step, the drone's first-person depth view (grey,
//! near dark) with the detected box drawn on it (and, for a detector that
//! reads the Scene image, that image with the same box), next to the top-down map
//! with the drone's and the person's trails, and the step, reward, return,
//! action and detection status printed on the frame.
//!
//! The caller keeps one [`StepRecord`] per step (small: the depth image is
//! the camera's, e.g. 84x84) and passes a map closure; [`write_gif`] renders
//! and encodes the frames one at a time, so a 600-step episode never holds
//! 600 pictures in memory. [`world_map`] is the usual closure.
//!
//! The GIF has one global palette (built from sample frames spread over the
//! episode) and stores only the rectangle of pixels that changed since the
//! previous frame, the rest transparent: the map barely changes between
//! steps, so files stay small (a few MB for 600 steps).
//!
//! The parts: [`frame`] lays out one picture (depth view, printed lines,
//! map); [`encode`] writes pictures as GIF frames; [`palette`] picks the
//! GIF's colours.

mod encode;
mod frame;
mod palette;

pub use encode::GifWriter;
pub use frame::{render_frame, world_map};

use image::RgbImage;
use skyfollow_sim::{Image, Pose, VelocityCommand};
use std::path::{Path, PathBuf};

/// What a recording keeps of one step (or of the reset, `action: None`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepRecord {
    /// Steps taken in the episode (0 at reset).
    pub step: usize,
    /// The depth-perspective image the agent saw, metres, one channel.
    pub depth: Image<f32>,
    /// The detected box, `[x_min, y_min, x_max, y_max]` normalised to the
    /// image; `None`: the person is lost.
    pub bbox: Option<[f32; 4]>,
    /// The Scene (RGB) image the detector read, when it reads one (e.g.
    /// `ssdlite`); drawn beside the depth view with the same box.
    pub scene: Option<RgbImage>,
    pub drone: Pose,
    /// The person's ground-truth pose, when the backend knows it.
    pub person: Option<Pose>,
    /// Reward of this step (0 at reset).
    pub reward: f32,
    /// Sum of rewards so far, this step's included.
    pub episode_return: f32,
    /// The action taken on this step, `None` at reset.
    pub action: Option<usize>,
    /// A short name of the action, see [`action_label`].
    pub action_label: String,
    pub collided: bool,
}

/// How frames look and how fast the GIF plays.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordStyle {
    /// Depth shown white at and beyond this distance, metres (the follow
    /// task's `d_max`, so the picture is what the agent's input shows).
    pub depth_max: f32,
    /// Integer (nearest-neighbour) upscale of the depth view: 84 px x 3 =
    /// 252 px reads well without blurring the agent's pixels.
    pub depth_scale: u32,
    /// Printed above everything, e.g. `"servo · hallway · seed 3"`; empty:
    /// no title line.
    pub title: String,
    /// GIF frame delay in hundredths of a second; 25 plays a 0.25 s control
    /// period in real time.
    pub delay_cs: u16,
}

impl Default for RecordStyle {
    fn default() -> Self {
        Self {
            depth_max: 20.0,
            depth_scale: 3,
            title: String::new(),
            delay_cs: 25,
        }
    }
}

/// Why a recording could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("nothing to record: {0}")]
    Empty(&'static str),
    #[error("step {step}: the depth image is {width}x{height} with {channels} channels; a recording needs a non-empty one-channel image")]
    BadDepth {
        step: usize,
        width: usize,
        height: usize,
        channels: usize,
    },
    #[error("record style: {0}")]
    BadStyle(String),
    #[error("frame {index} is {got:?} pixels but the recording is {expected:?} (the map must keep its size)")]
    FrameSize {
        index: usize,
        expected: (u32, u32),
        got: (u32, u32),
    },
    #[error("a {0:?} frame is too large for a GIF (65535 pixels a side at most)")]
    TooLarge((u32, u32)),
    #[error("writing {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("encoding {path}: {source}")]
    Gif {
        path: PathBuf,
        source: gif::EncodingError,
    },
}

/// What [`write_gif`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GifStats {
    pub path: PathBuf,
    pub frames: usize,
    pub width: u32,
    pub height: u32,
    /// File size.
    pub bytes: u64,
}

/// A short name for a velocity command, as printed on frames: `"fwd 2.0"`,
/// `"fwd 1.0 left 30"`, `"fwd 0.25 right 60"`, `"fwd 1.0 up"`, `"hover"`.
/// Yaw in degrees per second (positive turns right), vertical by sign (NED:
/// positive is down).
pub fn action_label(c: &VelocityCommand) -> String {
    let mut parts = Vec::new();
    if c.forward != 0.0 {
        let digits = if (c.forward * 10.0).fract().abs() > 1e-4 {
            2
        } else {
            1
        };
        parts.push(format!("fwd {:.*}", digits, c.forward));
    }
    let yaw = c.yaw_rate.to_degrees();
    if yaw.abs() >= 0.5 {
        let side = if yaw > 0.0 { "right" } else { "left" };
        parts.push(format!("{side} {:.0}", yaw.abs()));
    }
    if c.vertical != 0.0 {
        parts.push(if c.vertical < 0.0 { "up" } else { "down" }.to_string());
    }
    if parts.is_empty() {
        "hover".into()
    } else {
        parts.join(" ")
    }
}

/// Renders `records` (one episode, in order) and writes them to `path` as a
/// looping GIF. `map` gets the records up to and including the frame's
/// step and draws the map for it (same size every time).
pub fn write_gif(
    path: &Path,
    records: &[StepRecord],
    style: &RecordStyle,
    mut map: impl FnMut(&[StepRecord]) -> RgbImage,
) -> Result<GifStats, RecordError> {
    if records.is_empty() {
        return Err(RecordError::Empty("no step records"));
    }
    let mut frame = |i: usize| render_frame(&records[i], &map(&records[..=i]), style);
    // Palette samples spread over the episode, first and last included.
    let n = records.len();
    let k = n.min(8);
    let mut picks: Vec<usize> = (0..k)
        .map(|j| if k == 1 { 0 } else { j * (n - 1) / (k - 1) })
        .collect();
    picks.dedup();
    let samples = picks
        .iter()
        .map(|&i| frame(i))
        .collect::<Result<Vec<_>, _>>()?;
    let mut gif = GifWriter::create(path, &samples, style.delay_cs)?;
    drop(samples);
    for i in 0..n {
        gif.push(&frame(i)?)?;
    }
    gif.finish()
}

#[cfg(test)]
mod tests;
