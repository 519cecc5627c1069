//! Per-frame latency of detectors, for `skyfollow bench detect`.

use std::time::Instant;

use serde::Serialize;
use skyfollow_sim::{Frame, Image};
use skyfollow_task::detector::{DetectError, Detector};

/// Latency of one detector over repeated frames, in milliseconds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DetectorTiming {
    pub detector: String,
    /// Frames timed (after the warm-up frames, which are not).
    pub frames: usize,
    pub mean_ms: f64,
    pub median_ms: f64,
    pub p95_ms: f64,
    pub min_ms: f64,
    pub max_ms: f64,
    /// `1000 / mean_ms`.
    pub frames_per_s: f64,
    /// Boxes found in the last frame, so a reader sees the work was real.
    pub detections: usize,
}

/// Runs `detector` on `frame` `warmup` times untimed, then `frames` times
/// timed one by one. `frames` must be at least 1.
pub fn time_detector(
    detector: &mut dyn Detector,
    frame: &Frame,
    warmup: usize,
    frames: usize,
) -> Result<DetectorTiming, DetectError> {
    if frames == 0 {
        return Err(DetectError::Other(
            "frames = 0: expected at least one timed frame".into(),
        ));
    }
    for _ in 0..warmup {
        detector.detect(frame)?;
    }
    let mut times = Vec::with_capacity(frames);
    let mut detections = 0;
    for _ in 0..frames {
        let start = Instant::now();
        detections = detector.detect(frame)?.len();
        times.push(start.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    let mean = times.iter().sum::<f64>() / frames as f64;
    let quantile = |q: f64| times[((frames - 1) as f64 * q).round() as usize];
    Ok(DetectorTiming {
        detector: detector.name().to_string(),
        frames,
        mean_ms: mean,
        median_ms: quantile(0.5),
        p95_ms: quantile(0.95),
        min_ms: times[0],
        max_ms: times[frames - 1],
        frames_per_s: 1e3 / mean,
        detections,
    })
}

/// A deterministic `width x height` RGB test card (colour gradients and a
/// dark figure-sized bar), for benchmarks that have no real picture: CNN
/// latency does not depend on what the picture shows.
pub fn test_card(width: usize, height: usize) -> Image<u8> {
    let mut img = Image::new(width, height, 3);
    for y in 0..height {
        for x in 0..width {
            let bar = (x * 5 / width.max(1)) == 2 && y * 4 > height;
            let rgb = if bar {
                [40, 40, 60]
            } else {
                [
                    (255 * x / width.max(1)) as u8,
                    (255 * y / height.max(1)) as u8,
                    128,
                ]
            };
            img.data[(y * width + x) * 3..(y * width + x) * 3 + 3].copy_from_slice(&rgb);
        }
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;
    use skyfollow_sim::ImageType;
    use skyfollow_task::detector::Detection;

    /// Counts its calls and returns one whole-frame box per scene channel.
    struct Counting(usize);
    impl Detector for Counting {
        fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>, DetectError> {
            self.0 += 1;
            let scene = frame
                .scene
                .as_ref()
                .ok_or(DetectError::MissingImage(ImageType::Scene))?;
            Ok(vec![
                Detection {
                    class: "person".into(),
                    score: 1.0,
                    bbox: [0.0, 0.0, 1.0, 1.0]
                };
                scene.channels
            ])
        }
        fn name(&self) -> &str {
            "counting"
        }
        fn required_images(&self) -> &[ImageType] {
            &[ImageType::Scene]
        }
    }

    #[test]
    fn timing_runs_warmup_and_timed_frames_and_orders_its_statistics() {
        let frame = Frame {
            scene: Some(test_card(16, 8)),
            ..Default::default()
        };
        let mut d = Counting(0);
        let t = time_detector(&mut d, &frame, 2, 5).unwrap();
        assert_eq!(d.0, 7, "2 warm-up + 5 timed calls");
        assert_eq!(
            (t.detector.as_str(), t.frames, t.detections),
            ("counting", 5, 3)
        );
        assert!(t.min_ms <= t.median_ms && t.median_ms <= t.p95_ms && t.p95_ms <= t.max_ms);
        assert!(t.min_ms <= t.mean_ms && t.mean_ms <= t.max_ms);
    }

    #[test]
    fn timing_reports_detector_errors_and_zero_frames() {
        let mut d = Counting(0);
        let no_scene = Frame::default();
        assert!(matches!(
            time_detector(&mut d, &no_scene, 0, 1),
            Err(DetectError::MissingImage(ImageType::Scene))
        ));
        let frame = Frame {
            scene: Some(test_card(4, 4)),
            ..Default::default()
        };
        assert!(time_detector(&mut d, &frame, 0, 0)
            .unwrap_err()
            .to_string()
            .contains("frames = 0"));
    }

    #[test]
    fn test_card_is_deterministic_and_sized() {
        let a = test_card(40, 30);
        assert_eq!(a, test_card(40, 30));
        assert_eq!(a.data.len(), 40 * 30 * 3);
        assert_eq!(
            &a.data[(20 * 40 + 17) * 3..(20 * 40 + 17) * 3 + 3],
            &[40, 40, 60]
        );
    }
}
