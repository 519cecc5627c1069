//! The `ssdlite` detector: SSDLite-MobileNetV2, run with tract or
//! onnxruntime ([`crate::engine`]).
//!
//! The frozen graph is cut to its tensor core ([`GraphConfig`]): the engine
//! is fed the preprocessed image at the graph's `Preprocessor/sub` node and
//! returns the raw box encodings and class logits; resizing, anchors,
//! decoding and NMS are this crate's Rust ([`crate::preprocess`],
//! [`crate::postprocess`]), because the graph's own post-processor uses
//! TensorArray/loop ops that tract does not load.
//!
//! [`GraphConfig`]: crate::config::GraphConfig

use std::path::Path;

use skyfollow_sim::{Frame, Image, ImageType};
use skyfollow_task::detector::{DetectError, Detection, Detector};

use crate::config::SsdliteConfig;
use crate::engine::Engine;
use crate::postprocess::Postprocessor;
use crate::preprocess::preprocess_into;
use crate::LoadError;

/// The SSDLite-MobileNetV2 person detector.
pub struct SsdliteDetector {
    engine: Box<dyn Engine>,
    post: Postprocessor,
    width: usize,
    height: usize,
    /// [`SsdliteConfig::zoom`].
    zoom: f32,
    /// [`SsdliteConfig::zoom_centre`].
    zoom_centre: [f32; 2],
    /// [`SsdliteConfig::shrink`].
    shrink: f32,
    /// Reused input buffer, so a frame allocates only the engine's tensors.
    input: Vec<f32>,
}

impl SsdliteDetector {
    /// Loads and optimises the graph at `path` with `config`'s cut and
    /// post-processing. Fails when the graph's outputs do not have one row
    /// per anchor of `config.anchors`.
    pub fn load(path: &Path, config: &SsdliteConfig) -> Result<Self, LoadError> {
        config.validate().map_err(LoadError::Config)?;
        let post = Postprocessor::new(config).map_err(|e| LoadError::Config(e.to_string()))?;
        let g = &config.graph;
        let engine =
            crate::engine::load(config.engine, path, g).map_err(|message| LoadError::Graph {
                path: path.to_path_buf(),
                message,
            })?;
        let mut detector = Self {
            engine,
            post,
            width: g.width,
            height: g.height,
            zoom: config.zoom,
            zoom_centre: config.zoom_centre,
            shrink: config.shrink,
            input: Vec::new(),
        };
        // One run on a grey frame checks the output shapes against the
        // anchors now, rather than on the first real frame.
        let grey = Image {
            width: 1,
            height: 1,
            channels: 3,
            data: vec![128; 3],
        };
        detector.detect_image(&grey).map_err(|e| LoadError::Graph {
            path: path.to_path_buf(),
            message: format!("does not fit the [detector.ssdlite] configuration: {e}"),
        })?;
        Ok(detector)
    }

    /// Detections in an RGB(A) image of any size, boxes normalised to it
    /// (and in its magnified centre, with `zoom`; and in it shrunk on a
    /// grey canvas, with `shrink`).
    pub fn detect_image(&mut self, image: &Image<u8>) -> Result<Vec<Detection>, DetectError> {
        let mut found = self.run(image)?;
        if self.zoom <= 1.0 && self.shrink <= 1.0 {
            return Ok(found);
        }
        if self.zoom > 1.0 {
            let (crop, window) = crate::zoom::crop(image, self.zoom, self.zoom_centre);
            let centre = self.run(&crop)?;
            found = crate::zoom::merge(found, centre, window);
        }
        if self.shrink > 1.0 {
            let (canvas, window) = crate::zoom::padded(image, self.shrink);
            let small = self.run(&canvas)?;
            found.extend(crate::zoom::unpad(small, window));
            found = crate::zoom::drop_parts(found);
        }
        Ok(self.post.suppress(found))
    }

    /// One pass of the network and the post-processing over `image`.
    fn run(&mut self, image: &Image<u8>) -> Result<Vec<Detection>, DetectError> {
        preprocess_into(image, self.width, self.height, &mut self.input)
            .map_err(DetectError::Other)?;
        let (encodings, logits) = self.engine.infer(&self.input)?;
        self.post
            .run(&encodings, &logits)
            .map_err(|e| DetectError::Other(e.to_string()))
    }
}

impl Detector for SsdliteDetector {
    fn name(&self) -> &str {
        "ssdlite"
    }
    fn required_images(&self) -> &[ImageType] {
        &[ImageType::Scene]
    }
    fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>, DetectError> {
        let scene = frame
            .scene
            .as_ref()
            .ok_or(DetectError::MissingImage(ImageType::Scene))?;
        self.detect_image(scene)
    }
}
