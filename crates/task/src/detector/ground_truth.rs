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
    /// A named noise model in place of `noise`: `none` (the `noise` table as
    /// written, all off by default) or `ssdlite` ([`ssdlite_noise`], the
    /// misses, jitter and false positives measured for the `ssdlite`
    /// detector on simulator frames), so that training can stay on the fast
    /// segmentation detector and still see a CNN's mistakes.
    pub noise_profile: String,
    pub noise: NoiseConfig,
}

impl Default for GroundTruthConfig {
    fn default() -> Self {
        Self {
            min_pixels: 6,
            noise_profile: "none".into(),
            noise: NoiseConfig::default(),
        }
    }
}

/// The names `detector.ground_truth.noise_profile` takes.
pub const NOISE_PROFILES: [&str; 2] = ["none", "ssdlite"];

impl GroundTruthConfig {
    /// The noise model in force: `noise`, or the named profile's. A profile
    /// together with a `noise` table that is not all off is an error, since
    /// one of them would be silently ignored.
    pub fn effective_noise(&self) -> Result<NoiseConfig, DetectError> {
        match self.noise_profile.as_str() {
            "none" => Ok(self.noise.clone()),
            "ssdlite" if self.noise == NoiseConfig::default() => Ok(ssdlite_noise()),
            "ssdlite" => Err(DetectError::Other(
                "`detector.ground_truth.noise_profile = \"ssdlite\"` sets the noise itself: \
                 drop the [detector.ground_truth.noise] values, or set noise_profile = \"none\" \
                 to use them"
                    .into(),
            )),
            other => Err(DetectError::Other(format!(
                "bad value for `detector.ground_truth.noise_profile`: {other:?}: expected one of {}",
                NOISE_PROFILES.join(", ")
            ))),
        }
    }
}

/// The `ssdlite` noise profile: SSDLite-MobileNetV2's errors on the embedded
/// worlds' Scene images of the human figure (`sim.figure = "full"`) at
/// 300x300, with the detector's defaults (score threshold 0.3, the centre
/// magnified twice), measured with `skyfollow bench detect --detector
/// ssdlite --world W --frames 200` on Simple and Hallway, 400 frames flown
/// by the servo, pooled (docs/detectors.md, "Calibrated noise"): the miss
/// rate is one minus the recall of each distance band (a box below IoU 0.5
/// counts as a miss): under 4 m 31 of 322 frames missed, at 4-8 m 12 of
/// 59, beyond 8 m 6 of 15; the jitter the matched boxes' RMS edge error
/// (0.051 to 0.062 by world and band under 8 m); no false positives (none
/// on 600 frames looking away from the person, `bench detect --placed`).
/// Before the figure (the capsules, threshold 0.5) it missed 0.82 under 4
/// m, 0.80 at 4-8 m and 0.93 beyond, with a jitter of 0.08.
pub fn ssdlite_noise() -> NoiseConfig {
    NoiseConfig {
        miss_prob: 0.4,
        miss_prob_by_distance: vec![[4.0, 0.1], [8.0, 0.2]],
        jitter: 0.055,
        false_positive_prob: 0.0,
    }
}

/// `[detector.ground_truth.noise]`: all off (0) by default.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// Probability that a visible person is missed on a frame, where
    /// `miss_prob_by_distance` does not say otherwise.
    pub miss_prob: f32,
    /// Miss probability by the drone's horizontal distance to the person:
    /// `[[d1, p1], [d2, p2], ...]` with `d` increasing; a person nearer than
    /// `d1` is missed with `p1`, else nearer than `d2` with `p2`, and so on;
    /// beyond the last, or when the frame has no person pose, `miss_prob`.
    /// A CNN misses a far (small) person more often than a near one.
    pub miss_prob_by_distance: Vec<[f32; 2]>,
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
    /// The detector for `cfg`, its noise profile resolved
    /// ([`GroundTruthConfig::effective_noise`]); bad noise values are
    /// errors that name the key.
    pub fn new(mut cfg: GroundTruthConfig) -> Result<Self, DetectError> {
        cfg.noise = cfg.effective_noise()?;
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
        let mut last = 0.0f32;
        for &[d, p] in &n.miss_prob_by_distance {
            if !(d.is_finite() && d > last && (0.0..=1.0).contains(&p)) {
                return Err(DetectError::Other(format!(
                    "bad value for `detector.ground_truth.noise.miss_prob_by_distance`: \
                     [{d}, {p}]: expected [metres, probability] pairs with the metres \
                     positive and increasing and the probability in [0, 1]"
                )));
            }
            last = d;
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
                let miss = noise.miss_prob_at(frame.person_distance());
                if miss > 0.0 && self.rng.gen::<f32>() < miss {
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

impl NoiseConfig {
    /// The miss probability for a person `distance` metres away (`None`:
    /// unknown), from `miss_prob_by_distance`, else `miss_prob`.
    pub fn miss_prob_at(&self, distance: Option<f32>) -> f32 {
        distance
            .and_then(|d| {
                self.miss_prob_by_distance
                    .iter()
                    .find(|&&[edge, _]| d < edge)
            })
            .map_or(self.miss_prob, |&[_, p]| p)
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

    /// The error's text of building a detector from `config`, which must fail.
    fn refusal(config: GroundTruthConfig) -> String {
        match GroundTruthDetector::new(config) {
            Ok(_) => panic!("the detector was built"),
            Err(e) => e.to_string(),
        }
    }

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
            ..Default::default()
        };
        let mut d = GroundTruthDetector::new(GroundTruthConfig {
            min_pixels: 1,
            noise,
            ..Default::default()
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
            ..Default::default()
        };
        let run = || {
            let mut d = GroundTruthDetector::new(GroundTruthConfig {
                min_pixels: 1,
                noise: noise.clone(),
                ..Default::default()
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
        let e = refusal(GroundTruthConfig {
            min_pixels: 1,
            noise,
            ..Default::default()
        });
        assert!(e.contains("miss_prob") && e.contains("1.5"), "{e}");
    }

    #[test]
    fn misses_follow_the_distance_table_and_the_profile_fills_it() {
        let mut seen = frame_with_person(&[(2, 1), (4, 5), (3, 3)]);
        let noise = NoiseConfig {
            miss_prob: 1.0,
            miss_prob_by_distance: vec![[4.0, 0.0], [8.0, 1.0]],
            ..Default::default()
        };
        assert_eq!(noise.miss_prob_at(Some(3.9)), 0.0);
        assert_eq!(noise.miss_prob_at(Some(4.0)), 1.0);
        assert_eq!(noise.miss_prob_at(None), 1.0);
        let mut d = GroundTruthDetector::new(GroundTruthConfig {
            min_pixels: 1,
            noise,
            ..Default::default()
        })
        .unwrap();
        let at = |frame: &mut Frame, x: f32| {
            frame.person = Some(skyfollow_sim::Pose {
                position: glam::Vec3::new(x, 0.0, 0.0),
                ..Default::default()
            })
        };
        at(&mut seen, 3.0);
        assert_eq!(d.detect(&seen).unwrap().len(), 1, "never missed under 4 m");
        at(&mut seen, 5.0);
        assert!(
            d.detect(&seen).unwrap().is_empty(),
            "always missed at 4-8 m"
        );

        let profile = GroundTruthConfig {
            noise_profile: "ssdlite".into(),
            ..Default::default()
        };
        assert_eq!(profile.effective_noise().unwrap(), ssdlite_noise());
        assert!(GroundTruthDetector::new(profile.clone()).is_ok());
        let both = GroundTruthConfig {
            noise: NoiseConfig {
                jitter: 0.1,
                ..Default::default()
            },
            ..profile
        };
        let e = refusal(both);
        assert!(e.contains("noise_profile") && e.contains("drop"), "{e}");
        let e = refusal(GroundTruthConfig {
            noise_profile: "yolo".into(),
            ..Default::default()
        });
        assert!(e.contains("\"yolo\"") && e.contains("none, ssdlite"), "{e}");
        let e = refusal(GroundTruthConfig {
            noise: NoiseConfig {
                miss_prob_by_distance: vec![[8.0, 0.1], [4.0, 0.2]],
                ..Default::default()
            },
            ..Default::default()
        });
        assert!(
            e.contains("miss_prob_by_distance") && e.contains("[4, 0.2]"),
            "{e}"
        );
    }
}
