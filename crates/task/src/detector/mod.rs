//! The `Detector` seam: finds the person in a [`Frame`].
//!
//! Implementations: `ground-truth` (segmentation image, this crate),
//! `ssdlite` (a CNN on the scene image, crate `skyfollow-detect`) and
//! `airsim-detections` (AirSim's own detections, crate `skyfollow-airsim`).

use skyfollow_sim::{Frame, ImageType};

mod ground_truth;
pub use ground_truth::{GroundTruthConfig, GroundTruthDetector, NoiseConfig};

/// One detected object.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    /// Class label, `"person"` for the person.
    pub class: String,
    /// Confidence in `[0, 1]`.
    pub score: f32,
    /// `[x_min, y_min, x_max, y_max]`, normalised to `[0, 1]` of the image
    /// width and height.
    pub bbox: [f32; 4],
}

impl Detection {
    /// Box centre, normalised coordinates.
    pub fn centre(&self) -> (f32, f32) {
        (
            (self.bbox[0] + self.bbox[2]) * 0.5,
            (self.bbox[1] + self.bbox[3]) * 0.5,
        )
    }
    /// Box area, as a fraction of the image.
    pub fn area(&self) -> f32 {
        (self.bbox[2] - self.bbox[0]).max(0.0) * (self.bbox[3] - self.bbox[1]).max(0.0)
    }
    /// Intersection over union with another box.
    pub fn iou(&self, other: &Detection) -> f32 {
        iou(&self.bbox, &other.bbox)
    }
}

/// Intersection over union of two `[x_min, y_min, x_max, y_max]` boxes.
pub fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let ix = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let iy = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = ix * iy;
    let area = |r: &[f32; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    let union = area(a) + area(b) - inter;
    if union <= 0.0 {
        0.0
    } else {
        inter / union
    }
}

/// Why a detector could not run.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    #[error("the detector needs a {0:?} image, but the frame has none")]
    MissingImage(ImageType),
    #[error("{0}")]
    Other(String),
}

/// Finds people in frames.
pub trait Detector {
    /// The name it is selected by (`--detector NAME`).
    fn name(&self) -> &str;
    /// The images it needs in each frame (the task asks the backend for them).
    fn required_images(&self) -> &[ImageType];
    /// All detections in `frame`, best first. Implementations may keep state
    /// (a noise model's RNG); `reset` re-seeds it at each episode.
    fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>, DetectError>;
    /// Called at each episode start with the episode's seed.
    fn reset(&mut self, _seed: u64) {}
}

impl<D: Detector + ?Sized> Detector for Box<D> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn required_images(&self) -> &[ImageType] {
        (**self).required_images()
    }
    fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>, DetectError> {
        (**self).detect(frame)
    }
    fn reset(&mut self, seed: u64) {
        (**self).reset(seed)
    }
}
