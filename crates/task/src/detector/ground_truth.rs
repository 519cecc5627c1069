//! `ground-truth`: the person's box read off the segmentation image.
//!
//! Fast and exact, the default for training in the embedded worlds (whose
//! person is not photo-real). A person hidden behind a wall has no pixels and
//! so is not seen; one with fewer than `min_pixels` visible pixels is not
//! seen either. An optional noise model (misses, box jitter, false positives)
//! makes the detector behave more like a CNN for robustness experiments.

use super::{DetectError, Detection, Detector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr_normal::standard_normal;
use serde::{Deserialize, Serialize};
use skyfollow_sim::{Frame, ImageType};

/// `[detector.ground_truth]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundTruthConfig {
    /// Fewest visible person pixels for the person to count as seen.
    pub min_pixels: usize,
    pub noise: NoiseConfig,
}

impl Default for GroundTruthConfig {
    fn default() -> Self {
        Self {
            min_pixels: 6,
            noise: NoiseConfig::default(),
        }
    }
}

/// `[detector.ground_truth.noise]`: all off (0) by default.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// Probability that a visible person is missed on a frame.
    pub miss_prob: f32,
    /// Standard deviation of each box edge's jitter, as a fraction of the
    /// box's width (x edges) or height (y edges).
    pub jitter: f32,
    /// Probability of reporting a spurious box (when the person is not seen).
    pub false_positive_prob: f32,
}

/// Reads the person's tight box from the segmentation image.
pub struct GroundTruthDetector {
    cfg: GroundTruthConfig,
    rng: ChaCha8Rng,
}

impl GroundTruthDetector {
    pub fn new(cfg: GroundTruthConfig) -> Result<Self, DetectError> {
        let n = &cfg.noise;
        for (key, p) in [
            ("miss_prob", n.miss_prob),
            ("false_positive_prob", n.false_positive_prob),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(DetectError::Other(format!(
                    "bad value for `detector.ground_truth.noise.{key}`: {p}: expected a probability in [0, 1]"
                )));
            }
        }
        if !(n.jitter.is_finite() && n.jitter >= 0.0) {
            return Err(DetectError::Other(format!(
                "bad value for `detector.ground_truth.noise.jitter`: {}: expected a fraction >= 0",
                n.jitter
            )));
        }
        Ok(Self {
            cfg,
            rng: ChaCha8Rng::seed_from_u64(0),
        })
    }

    /// The tight box of the person's pixels and how many there are.
    fn person_box(frame: &Frame) -> Result<Option<([f32; 4], usize)>, DetectError> {
        let seg = frame
            .segmentation
            .as_ref()
            .ok_or(DetectError::MissingImage(ImageType::Segmentation))?;
        let Some(id) = frame.person_id else {
            return Ok(None);
        };
        let (w, h) = (seg.width, seg.height);
        let (mut x0, mut y0, mut x1, mut y1, mut n) = (usize::MAX, usize::MAX, 0, 0, 0usize);
        for y in 0..h {
            let row = &seg.data[y * w * seg.channels..(y + 1) * w * seg.channels];
            for x in 0..w {
                if row[x * seg.channels] == id {
                    n += 1;
                    x0 = x0.min(x);
                    x1 = x1.max(x);
                    y0 = y0.min(y);
                    y1 = y1.max(y);
                }
            }
        }
        if n == 0 {
            return Ok(None);
        }
        let bbox = [
            x0 as f32 / w as f32,
            y0 as f32 / h as f32,
            (x1 + 1) as f32 / w as f32,
            (y1 + 1) as f32 / h as f32,
        ];
        Ok(Some((bbox, n)))
    }
}

impl Detector for GroundTruthDetector {
    fn name(&self) -> &str {
        "ground-truth"
    }
    fn required_images(&self) -> &[ImageType] {
        &[ImageType::Segmentation]
    }
    fn reset(&mut self, seed: u64) {
        // A stream of its own, so noise does not shift the simulator's draws.
        self.rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6465_7465_6374_6f72);
    }
    fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>, DetectError> {
        let noise = &self.cfg.noise;
        let seen = Self::person_box(frame)?.filter(|&(_, n)| n >= self.cfg.min_pixels);
        let mut out = Vec::new();
        match seen {
            Some((mut b, _)) => {
                if noise.miss_prob > 0.0 && self.rng.gen::<f32>() < noise.miss_prob {
                    return Ok(out);
                }
                if noise.jitter > 0.0 {
                    let (bw, bh) = (b[2] - b[0], b[3] - b[1]);
                    for (i, scale) in [bw, bh, bw, bh].into_iter().enumerate() {
                        b[i] += noise.jitter * scale * standard_normal(&mut self.rng);
                    }
                    b = clamp_box(b);
                }
                out.push(Detection {
                    class: "person".into(),
                    score: 1.0,
                    bbox: b,
                });
            }
            None => {
                if noise.false_positive_prob > 0.0
                    && self.rng.gen::<f32>() < noise.false_positive_prob
                {
                    let (cx, cy): (f32, f32) = (self.rng.gen(), self.rng.gen());
                    let (hw, hh): (f32, f32) = (
                        self.rng.gen_range(0.02..0.1),
                        self.rng.gen_range(0.05..0.25),
                    );
                    let b = clamp_box([cx - hw, cy - hh, cx + hw, cy + hh]);
                    out.push(Detection {
                        class: "person".into(),
                        score: 0.5,
                        bbox: b,
                    });
                }
            }
        }
        Ok(out)
    }
}

fn clamp_box(b: [f32; 4]) -> [f32; 4] {
    let c = |v: f32| v.clamp(0.0, 1.0);
    let (x0, x1) = (c(b[0].min(b[2])), c(b[0].max(b[2])));
    let (y0, y1) = (c(b[1].min(b[3])), c(b[1].max(b[3])));
    [x0, y0, x1, y1]
}

/// A standard normal draw by Box–Muller (the one distribution we need; not
/// worth a dependency).
mod rand_distr_normal {
    use rand::Rng;
    pub fn standard_normal<R: Rng>(rng: &mut R) -> f32 {
        let u1: f32 = rng.gen_range(f32::EPSILON..1.0);
        let u2: f32 = rng.gen();
        (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skyfollow_sim::Image;

    fn frame_with_person(pixels: &[(usize, usize)]) -> Frame {
        let mut seg = Image::new(10, 8, 1);
        for &(x, y) in pixels {
            seg.data[y * 10 + x] = 7;
        }
        seg.data[0] = 3; // another object
        Frame {
            segmentation: Some(seg),
            person_id: Some(7),
            ..Default::default()
        }
    }

    #[test]
    fn tight_box_of_person_pixels() {
        let f = frame_with_person(&[(2, 1), (4, 5), (3, 3)]);
        let mut d = GroundTruthDetector::new(GroundTruthConfig {
            min_pixels: 3,
            ..Default::default()
        })
        .unwrap();
        let det = d.detect(&f).unwrap();
        assert_eq!(det.len(), 1);
        assert_eq!(det[0].bbox, [0.2, 0.125, 0.5, 0.75]);
    }

    #[test]
    fn too_few_pixels_is_not_seen() {
        let f = frame_with_person(&[(2, 1), (4, 5)]);
        let mut d = GroundTruthDetector::new(GroundTruthConfig {
            min_pixels: 3,
            ..Default::default()
        })
        .unwrap();
        assert!(d.detect(&f).unwrap().is_empty());
    }

    #[test]
    fn missing_segmentation_is_an_error() {
        let mut d = GroundTruthDetector::new(GroundTruthConfig::default()).unwrap();
        assert!(matches!(
            d.detect(&Frame::default()),
            Err(DetectError::MissingImage(ImageType::Segmentation))
        ));
    }

    #[test]
    fn noise_rates_match_their_probabilities() {
        let seen = frame_with_person(&[(2, 1), (4, 5), (3, 3), (3, 4), (3, 2), (2, 2)]);
        let unseen = frame_with_person(&[]);
        let noise = NoiseConfig {
            miss_prob: 0.3,
            jitter: 0.1,
            false_positive_prob: 0.2,
        };
        let mut d = GroundTruthDetector::new(GroundTruthConfig {
            min_pixels: 1,
            noise,
        })
        .unwrap();
        d.reset(42);
        let n = 20_000;
        let misses = (0..n)
            .filter(|_| d.detect(&seen).unwrap().is_empty())
            .count();
        let fps = (0..n)
            .filter(|_| !d.detect(&unseen).unwrap().is_empty())
            .count();
        // 4 sigma of a binomial at n = 20000 is under 0.015
        assert!(
            (misses as f32 / n as f32 - 0.3).abs() < 0.015,
            "miss rate {misses}/{n}"
        );
        assert!(
            (fps as f32 / n as f32 - 0.2).abs() < 0.015,
            "false positive rate {fps}/{n}"
        );
        // jitter: the x_min edge's spread matches 0.1 * box width (0.3)
        let xs: Vec<f32> = (0..n)
            .filter_map(|_| d.detect(&seen).unwrap().first().map(|b| b.bbox[0]))
            .collect();
        let mean = xs.iter().sum::<f32>() / xs.len() as f32;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / xs.len() as f32).sqrt();
        assert!((sd - 0.03).abs() < 0.004, "jitter sd {sd}");
    }

    #[test]
    fn same_seed_same_noise() {
        let seen = frame_with_person(&[(2, 1), (4, 5), (3, 3)]);
        let noise = NoiseConfig {
            miss_prob: 0.5,
            jitter: 0.2,
            false_positive_prob: 0.0,
        };
        let run = || {
            let mut d = GroundTruthDetector::new(GroundTruthConfig {
                min_pixels: 1,
                noise: noise.clone(),
            })
            .unwrap();
            d.reset(9);
            (0..50)
                .map(|_| d.detect(&seen).unwrap())
                .collect::<Vec<_>>()
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn bad_probability_is_a_clear_error() {
        let noise = NoiseConfig {
            miss_prob: 1.5,
            ..Default::default()
        };
        let e = GroundTruthDetector::new(GroundTruthConfig {
            min_pixels: 1,
            noise,
        })
        .err()
        .unwrap();
        assert!(
            e.to_string().contains("miss_prob") && e.to_string().contains("1.5"),
            "{e}"
        );
    }
}
