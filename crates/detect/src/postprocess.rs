//! What the Object Detection API's SSD post-processor does after the network,
//! written in Rust because that part of the frozen graph (TensorArray and
//! loop ops) does not load in tract: box decoding against the anchors, score
//! conversion, class filtering, a score threshold and per-class non-maximum
//! suppression.

use skyfollow_task::detector::{iou, Detection};

use crate::anchors::{self, Anchor};
use crate::config::{ScoreConverter, SsdliteConfig};

/// Decodes one box encoding `(ty, tx, th, tw)` against its anchor, as the
/// Object Detection API's `FasterRcnnBoxCoder` does, and returns
/// `[x_min, y_min, x_max, y_max]` in normalised image coordinates (not
/// clipped). `scale_factors` divide `(ty, tx, th, tw)` first.
pub fn decode_box(encoding: [f32; 4], anchor: &Anchor, scale_factors: [f32; 4]) -> [f32; 4] {
    // exp(89) overflows f32; the Object Detection API bounds the exponent at 80.
    const UPPER_BOUND: f32 = 80.0;
    let [ty, tx, th, tw] = encoding;
    let ty = ty / scale_factors[0];
    let tx = tx / scale_factors[1];
    let th = th / scale_factors[2];
    let tw = tw / scale_factors[3];
    let w = tw.min(UPPER_BOUND).exp() * anchor.w;
    let h = th.min(UPPER_BOUND).exp() * anchor.h;
    let cy = ty * anchor.h + anchor.cy;
    let cx = tx * anchor.w + anchor.cx;
    [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0]
}

/// The logistic function, the score converter of the SSDLite pipelines.
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Greedy non-maximum suppression: keeps the best box, drops every box whose
/// IoU with a kept box is above `iou_threshold`, and repeats, up to
/// `max_detections` boxes. Boxes of different classes never suppress each
/// other. The result is sorted best first; equal scores keep their input
/// order, so the output is deterministic.
pub fn non_max_suppression(
    mut candidates: Vec<Detection>,
    iou_threshold: f32,
    max_detections: usize,
) -> Vec<Detection> {
    candidates.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut kept: Vec<Detection> = Vec::new();
    for candidate in candidates {
        if kept.len() >= max_detections {
            break;
        }
        let suppressed = kept
            .iter()
            .any(|k| k.class == candidate.class && iou(&k.bbox, &candidate.bbox) > iou_threshold);
        if !suppressed {
            kept.push(candidate);
        }
    }
    kept
}

/// Why a post-processor could not be built or run.
#[derive(Debug, thiserror::Error)]
pub enum PostprocessError {
    #[error("invalid [detector.ssdlite] configuration: {0}")]
    Config(String),
    #[error("the network gave {got} values for {what}, expected {expected} ({anchors} anchors)")]
    Shape {
        what: &'static str,
        got: usize,
        expected: usize,
        anchors: usize,
    },
}

/// Turns the raw network outputs into [`Detection`]s.
#[derive(Clone, Debug)]
pub struct Postprocessor {
    anchors: Vec<Anchor>,
    /// Number of logits per anchor (background included).
    num_logits: usize,
    /// `(logit index, label)` of every class reported.
    classes: Vec<(usize, String)>,
    converter: ScoreConverter,
    scale_factors: [f32; 4],
    score_threshold: f32,
    iou_threshold: f32,
    max_detections: usize,
}

impl Postprocessor {
    /// The post-processor for `config`, with the anchors its generator makes.
    pub fn new(config: &SsdliteConfig) -> Result<Self, PostprocessError> {
        config
            .anchors
            .validate()
            .map_err(PostprocessError::Config)?;
        Self::with_anchors(anchors::generate(&config.anchors), config)
    }

    /// The post-processor for `config` with given anchors (for tests and for
    /// models whose anchors come from elsewhere).
    pub fn with_anchors(
        anchors: Vec<Anchor>,
        config: &SsdliteConfig,
    ) -> Result<Self, PostprocessError> {
        config.validate().map_err(PostprocessError::Config)?;
        // `validate` has checked that every class is a label; logit 0 is the
        // background class.
        let classes = config
            .classes
            .iter()
            .filter_map(|c| {
                config
                    .labels
                    .iter()
                    .position(|l| l == c)
                    .map(|i| (i + 1, c.clone()))
            })
            .collect();
        Ok(Self {
            anchors,
            num_logits: config.labels.len() + 1,
            classes,
            converter: config.score_converter,
            scale_factors: config.box_scale_factors,
            score_threshold: config.score_threshold,
            iou_threshold: config.iou_threshold,
            max_detections: config.max_detections,
        })
    }

    /// The anchors, in output-row order.
    pub fn anchors(&self) -> &[Anchor] {
        &self.anchors
    }

    /// Detections from `encodings` (`4` values `(ty, tx, th, tw)` per
    /// anchor) and `logits` (`labels + 1` per anchor, background first):
    /// boxes clipped to `[0, 1]`, scores at or above the threshold, after
    /// per-class NMS, best first.
    pub fn run(
        &self,
        encodings: &[f32],
        logits: &[f32],
    ) -> Result<Vec<Detection>, PostprocessError> {
        let n = self.anchors.len();
        if encodings.len() != n * 4 {
            return Err(PostprocessError::Shape {
                what: "box encodings",
                got: encodings.len(),
                expected: n * 4,
                anchors: n,
            });
        }
        if logits.len() != n * self.num_logits {
            return Err(PostprocessError::Shape {
                what: "class logits",
                got: logits.len(),
                expected: n * self.num_logits,
                anchors: n,
            });
        }
        let mut candidates = Vec::new();
        for (i, anchor) in self.anchors.iter().enumerate() {
            let row = &logits[i * self.num_logits..(i + 1) * self.num_logits];
            let softmax_sum = match self.converter {
                ScoreConverter::Softmax => {
                    let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                    Some((max, row.iter().map(|l| (l - max).exp()).sum::<f32>()))
                }
                ScoreConverter::Sigmoid => None,
            };
            for (index, label) in &self.classes {
                let score = match softmax_sum {
                    Some((max, sum)) => (row[*index] - max).exp() / sum,
                    None => sigmoid(row[*index]),
                };
                if score < self.score_threshold {
                    continue;
                }
                let e = &encodings[i * 4..i * 4 + 4];
                let b = decode_box([e[0], e[1], e[2], e[3]], anchor, self.scale_factors);
                let bbox = b.map(|v| v.clamp(0.0, 1.0));
                if bbox[2] > bbox[0] && bbox[3] > bbox[1] {
                    candidates.push(Detection {
                        class: label.clone(),
                        score,
                        bbox,
                    });
                }
            }
        }
        Ok(self.suppress(candidates))
    }

    /// [`non_max_suppression`] with this configuration's thresholds.
    pub fn suppress(&self, candidates: Vec<Detection>) -> Vec<Detection> {
        non_max_suppression(candidates, self.iou_threshold, self.max_detections)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(class: &str, score: f32, bbox: [f32; 4]) -> Detection {
        Detection {
            class: class.into(),
            score,
            bbox,
        }
    }

    fn anchor(cy: f32, cx: f32, h: f32, w: f32) -> Anchor {
        Anchor { cy, cx, h, w }
    }

    fn close(a: [f32; 4], b: [f32; 4]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5)
    }

    #[test]
    fn zero_encoding_decodes_to_the_anchor_itself() {
        let a = anchor(0.4, 0.3, 0.2, 0.1);
        let b = decode_box([0.0; 4], &a, [10.0, 10.0, 5.0, 5.0]);
        assert!(close(b, [0.25, 0.3, 0.35, 0.5]), "{b:?}");
    }

    #[test]
    fn encoding_shifts_and_scales_by_the_scale_factors() {
        let a = anchor(0.5, 0.5, 0.2, 0.4);
        // ty = 10 * 0.25 moves the centre down by a quarter of the anchor
        // height; tx = -10 * 0.5 left by half its width; th = 5 * ln 2
        // doubles the height; tw = 0 keeps the width.
        let enc = [2.5, -5.0, 5.0 * std::f32::consts::LN_2, 0.0];
        let b = decode_box(enc, &a, [10.0, 10.0, 5.0, 5.0]);
        // centre (cx, cy) = (0.5 - 0.2, 0.5 + 0.05), size (w, h) = (0.4, 0.4)
        assert!(close(b, [0.1, 0.35, 0.5, 0.75]), "{b:?}");
    }

    #[test]
    fn huge_size_encodings_stay_finite() {
        let a = anchor(0.5, 0.5, 0.1, 0.1);
        let b = decode_box([0.0, 0.0, 1e6, 1e6], &a, [1.0; 4]);
        assert!(b.iter().all(|v| v.is_finite()), "{b:?}");
    }

    #[test]
    fn nms_drops_overlapping_boxes_of_a_class_but_not_of_another() {
        let out = non_max_suppression(
            vec![
                det("person", 0.7, [0.11, 0.1, 0.51, 0.5]), // IoU ~0.95 with the best
                det("person", 0.9, [0.1, 0.1, 0.5, 0.5]),
                det("person", 0.8, [0.6, 0.6, 0.9, 0.9]), // disjoint
                det("dog", 0.6, [0.1, 0.1, 0.5, 0.5]),    // other class
            ],
            0.6,
            100,
        );
        let scores: Vec<f32> = out.iter().map(|d| d.score).collect();
        assert_eq!(scores, vec![0.9, 0.8, 0.6]);
    }

    #[test]
    fn nms_keeps_boxes_overlapping_at_or_below_the_threshold() {
        // Two 0.4-wide boxes overlapping by 0.2: IoU = 0.2*0.4 / (2*0.16 - 0.08) = 1/3.
        let a = det("person", 0.9, [0.0, 0.0, 0.4, 0.4]);
        let b = det("person", 0.8, [0.2, 0.0, 0.6, 0.4]);
        assert_eq!(
            non_max_suppression(vec![a.clone(), b.clone()], 0.34, 10).len(),
            2
        );
        assert_eq!(
            non_max_suppression(vec![a.clone(), b.clone()], 0.33, 10).len(),
            1
        );
        assert_eq!(
            non_max_suppression(vec![a, b], 0.34, 1).len(),
            1,
            "max_detections"
        );
    }

    fn hand_made() -> (Vec<Anchor>, SsdliteConfig) {
        let anchors = vec![
            anchor(0.5, 0.25, 0.4, 0.2),
            anchor(0.5, 0.27, 0.4, 0.2),
            anchor(0.2, 0.8, 0.2, 0.2),
        ];
        (anchors, SsdliteConfig::default())
    }

    #[test]
    fn postprocessor_thresholds_decodes_suppresses_and_clips() {
        let (anchors, config) = hand_made();
        let pp = Postprocessor::with_anchors(anchors, &config).unwrap();
        let encodings = [
            0.0, 0.0, 0.0, 0.0, // anchor 0 as is
            0.0, 0.0, 0.0, 0.0, // anchor 1: nearly the same box, lower score
            0.0, 10.0, 0.0, 0.0, // anchor 2 moved right by one width: clipped at 1
        ];
        // (background, person) logits; sigmoid(2) = 0.881, sigmoid(1) = 0.731,
        // sigmoid(-1) = 0.269 (below the default 0.5 threshold).
        let logits = [0.0, 2.0, 0.0, 1.0, 0.0, 1.5];
        let out = pp.run(&encodings, &logits).unwrap();
        assert_eq!(out.len(), 2, "{out:?}");
        assert!((out[0].score - sigmoid(2.0)).abs() < 1e-6);
        assert!(
            close(out[0].bbox, [0.15, 0.3, 0.35, 0.7]),
            "{:?}",
            out[0].bbox
        );
        assert!((out[1].score - sigmoid(1.5)).abs() < 1e-6);
        assert!(
            close(out[1].bbox, [0.9, 0.1, 1.0, 0.3]),
            "{:?}",
            out[1].bbox
        );
        assert!(out.iter().all(|d| d.class == "person"));

        let low = [0.0, -1.0, 0.0, -1.0, 0.0, -1.0];
        assert!(
            pp.run(&encodings, &low).unwrap().is_empty(),
            "all below threshold"
        );
    }

    #[test]
    fn softmax_converter_and_class_filtering() {
        let (anchors, mut config) = hand_made();
        config.labels = vec!["person".into(), "car".into()];
        config.classes = vec!["car".into()];
        config.score_converter = ScoreConverter::Softmax;
        config.score_threshold = 0.5;
        let pp = Postprocessor::with_anchors(anchors, &config).unwrap();
        let encodings = [0.0; 12];
        // anchor 0: person wins; anchor 2: car wins with softmax 0.844.
        let logits = [0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0];
        let out = pp.run(&encodings, &logits).unwrap();
        assert_eq!(out.len(), 1, "{out:?}");
        assert_eq!(out[0].class, "car");
        let e2 = 2f32.exp();
        assert!((out[0].score - e2 / (2.0 + e2)).abs() < 1e-6);
    }

    #[test]
    fn wrong_output_sizes_and_unknown_classes_are_reported() {
        let (anchors, mut config) = hand_made();
        let pp = Postprocessor::with_anchors(anchors.clone(), &config).unwrap();
        let err = pp.run(&[0.0; 8], &[0.0; 6]).unwrap_err().to_string();
        assert!(
            err.contains("gave 8") && err.contains("expected 12"),
            "{err}"
        );
        config.classes = vec!["cat".into()];
        let err = Postprocessor::with_anchors(anchors, &config)
            .unwrap_err()
            .to_string();
        assert!(err.contains("\"cat\""), "{err}");
    }
}
