//! Detection quality against ground-truth boxes, by distance band, for
//! `skyfollow bench detect --world W`: recall, precision and mean IoU of a
//! detector's `person` boxes on frames whose person box is known exactly
//! (the simulator's segmentation image).
//!
//! Matching follows PASCAL VOC: a frame's detections, best score first, each
//! match the frame's one ground-truth box if their IoU is at least
//! [`Tally::min_iou`] (0.5) and the box is not matched yet; every other
//! detection is a false positive.

use serde::Serialize;
use skyfollow_task::detector::{iou, Detection};

/// What one frame showed and what the detector found in it.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameTruth {
    /// Horizontal distance from the drone to the person, metres.
    pub distance: f32,
    /// The person's ground-truth box, when the person counts as visible.
    pub truth: Option<[f32; 4]>,
}

/// One distance band's counts and rates. Rates are `None` where they have
/// no denominator (no person in the band, no detection in the band).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct BandScore {
    /// `"<4m"`, `"4-8m"`, `">=8m"`, or `"all"`, `"within 8m"`.
    pub band: String,
    pub frames: usize,
    /// Frames with a visible person (ground truth).
    pub persons: usize,
    pub true_positives: usize,
    pub false_positives: usize,
    /// `true_positives / persons`.
    pub recall: Option<f64>,
    /// `true_positives / (true_positives + false_positives)`.
    pub precision: Option<f64>,
    /// Mean IoU of the matched boxes.
    pub mean_iou: Option<f64>,
    /// Mean of each visible person's best IoU with any detection (0 when
    /// none): localisation and recall in one number.
    pub mean_best_iou: Option<f64>,
    /// Root mean square of the matched boxes' edge errors, each as a
    /// fraction of the ground-truth box's width (x edges) or height (y
    /// edges): the `jitter` of a ground-truth noise model that mimics the
    /// detector (bias included, so it errs on the noisy side).
    pub jitter: Option<f64>,
    /// Frames without a visible person.
    pub empty_frames: usize,
    /// Of those, the ones with at least one (false) box: the
    /// `false_positive_prob` of a mimicking noise model.
    pub false_positive_rate: Option<f64>,
    #[serde(skip)]
    iou_sum: f64,
    #[serde(skip)]
    best_iou_sum: f64,
    #[serde(skip)]
    edge_sq_sum: f64,
    #[serde(skip)]
    empty_with_box: usize,
}

impl BandScore {
    /// An empty score named `band`.
    pub fn new(band: String) -> Self {
        Self {
            band,
            ..Default::default()
        }
    }

    /// Counts one frame.
    pub fn add(&mut self, m: &FrameMatch) {
        self.frames += 1;
        self.persons += m.person as usize;
        self.true_positives += m.iou.is_some() as usize;
        self.false_positives += m.false_positives;
        self.iou_sum += m.iou.unwrap_or(0.0) as f64;
        self.best_iou_sum += m.best_iou as f64;
        self.edge_sq_sum += m
            .edge_errors
            .iter()
            .map(|e| (*e as f64).powi(2))
            .sum::<f64>();
        if !m.person {
            self.empty_frames += 1;
            self.empty_with_box += (m.false_positives > 0) as usize;
        }
        self.rates();
    }

    /// Adds `other`'s frames to these (a band's cells into the band).
    pub fn merge(&mut self, other: &BandScore) {
        self.frames += other.frames;
        self.persons += other.persons;
        self.true_positives += other.true_positives;
        self.false_positives += other.false_positives;
        self.iou_sum += other.iou_sum;
        self.best_iou_sum += other.best_iou_sum;
        self.edge_sq_sum += other.edge_sq_sum;
        self.empty_frames += other.empty_frames;
        self.empty_with_box += other.empty_with_box;
        self.rates();
    }

    /// Frames without a visible person that had a (false) box.
    pub fn empty_with_box(&self) -> usize {
        self.empty_with_box
    }

    /// Wilson's 95% interval of the recall.
    pub fn recall_wilson95(&self) -> Option<(f64, f64)> {
        wilson(self.true_positives, self.persons)
    }

    fn rates(&mut self) {
        let ratio = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
        self.recall = ratio(self.true_positives, self.persons);
        self.precision = ratio(
            self.true_positives,
            self.true_positives + self.false_positives,
        );
        self.mean_iou =
            (self.true_positives > 0).then(|| self.iou_sum / self.true_positives as f64);
        self.mean_best_iou = (self.persons > 0).then(|| self.best_iou_sum / self.persons as f64);
        self.jitter = (self.true_positives > 0)
            .then(|| (self.edge_sq_sum / (4 * self.true_positives) as f64).sqrt());
        self.false_positive_rate = ratio(self.empty_with_box, self.empty_frames);
    }
}

/// Wilson score interval (95 %) of `k` successes in `n`; `None` when `n` is 0.
pub fn wilson(k: usize, n: usize) -> Option<(f64, f64)> {
    if n == 0 {
        return None;
    }
    let (k, n, z) = (k as f64, n as f64, 1.96f64);
    let p = k / n;
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
    Some(((c - h).max(0.0), (c + h).min(1.0)))
}

/// How one frame's detections matched its ground truth.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameMatch {
    /// The frame had a visible person.
    pub person: bool,
    /// IoU of the detection that matched it (a true positive).
    pub iou: Option<f32>,
    /// The person's best IoU with any detection (0 without one).
    pub best_iou: f32,
    pub false_positives: usize,
    /// The matched box's edge errors (`x_min`, `y_min`, `x_max`, `y_max`),
    /// each over the ground-truth box's width or height; zeros without a
    /// match.
    pub edge_errors: [f32; 4],
}

/// Matches `detections` (any order; `person` boxes only are counted) to
/// `truth` at IoU >= `min_iou`, best score first.
pub fn match_frame(truth: Option<[f32; 4]>, detections: &[Detection], min_iou: f32) -> FrameMatch {
    let mut people: Vec<&Detection> = detections.iter().filter(|d| d.class == "person").collect();
    people.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut m = FrameMatch {
        person: truth.is_some(),
        iou: None,
        best_iou: 0.0,
        false_positives: 0,
        edge_errors: [0.0; 4],
    };
    for d in people {
        let overlap = truth.map_or(0.0, |t| iou(&t, &d.bbox));
        m.best_iou = m.best_iou.max(overlap);
        if let (None, Some(t)) = (m.iou, truth.filter(|_| overlap >= min_iou)) {
            m.iou = Some(overlap);
            let size = [t[2] - t[0], t[3] - t[1]];
            for (k, e) in m.edge_errors.iter_mut().enumerate() {
                *e = (d.bbox[k] - t[k]) / size[k % 2].max(f32::EPSILON);
            }
        } else {
            m.false_positives += 1;
        }
    }
    m
}

/// Running scores over frames, per distance band and overall.
#[derive(Clone, Debug, PartialEq)]
pub struct Tally {
    /// Band edges in metres, increasing: `[4, 8]` gives `<4m`, `4-8m`, `>=8m`.
    pub edges: Vec<f32>,
    /// The IoU a detection needs to match (0.5).
    pub min_iou: f32,
    /// The distance of the `within` summary band (the 8 m).
    pub within: f32,
    bands: Vec<BandScore>,
    all: BandScore,
    near: BandScore,
}

impl Tally {
    /// Bands split at `edges` (increasing metres), matches at `min_iou`, and
    /// a summary of the frames nearer than `within` metres.
    pub fn new(edges: &[f32], min_iou: f32, within: f32) -> Self {
        let fmt = |x: f32| format!("{x}");
        let mut bands = Vec::with_capacity(edges.len() + 1);
        for i in 0..=edges.len() {
            let name = match i {
                0 if edges.is_empty() => "all".to_string(),
                0 => format!("<{}m", fmt(edges[0])),
                i if i == edges.len() => format!(">={}m", fmt(edges[i - 1])),
                i => format!("{}-{}m", fmt(edges[i - 1]), fmt(edges[i])),
            };
            bands.push(BandScore::new(name));
        }
        Self {
            edges: edges.to_vec(),
            min_iou,
            within,
            bands,
            all: BandScore::new("all".into()),
            near: BandScore::new(format!("within {}m", fmt(within))),
        }
    }

    /// Scores one frame; returns how it matched.
    pub fn add(&mut self, frame: &FrameTruth, detections: &[Detection]) -> FrameMatch {
        let m = match_frame(frame.truth, detections, self.min_iou);
        let band = self.edges.iter().filter(|&&e| frame.distance >= e).count();
        self.bands[band].add(&m);
        self.all.add(&m);
        if frame.distance < self.within {
            self.near.add(&m);
        }
        m
    }

    /// The per-band scores, nearest first.
    pub fn bands(&self) -> &[BandScore] {
        &self.bands
    }
    /// Every frame.
    pub fn all(&self) -> &BandScore {
        &self.all
    }
    /// The frames nearer than [`Tally::within`].
    pub fn within_band(&self) -> &BandScore {
        &self.near
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_known_values() {
        // 8 of 10: [0.490, 0.943] (Wilson 1927, z = 1.96).
        let (lo, hi) = wilson(8, 10).unwrap();
        assert!(
            (lo - 0.4902).abs() < 1e-3 && (hi - 0.9433).abs() < 1e-3,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson(0, 200).unwrap();
        assert_eq!(lo, 0.0);
        assert!((hi - 0.0188).abs() < 1e-3, "{hi}");
        assert!(wilson(0, 0).is_none());
    }

    fn det(score: f32, bbox: [f32; 4]) -> Detection {
        Detection {
            class: "person".into(),
            score,
            bbox,
        }
    }

    #[test]
    fn the_best_scoring_overlap_matches_and_the_rest_are_false_positives() {
        let t = [0.4, 0.2, 0.6, 0.8];
        // A good box scored lower than a poor one: VOC takes the first that
        // overlaps by 0.5, best score first; the other is a false positive.
        let m = match_frame(
            Some(t),
            &[
                det(0.6, [0.41, 0.2, 0.6, 0.8]),
                det(0.9, [0.0, 0.0, 0.1, 0.1]),
            ],
            0.5,
        );
        assert!(m.person);
        assert!((m.iou.unwrap() - 0.95).abs() < 1e-3, "{m:?}");
        assert_eq!(m.false_positives, 1);
        // Two boxes on the person: one matches, the duplicate does not.
        let m = match_frame(Some(t), &[det(0.9, t), det(0.8, t)], 0.5);
        assert_eq!((m.iou, m.false_positives), (Some(1.0), 1));
        // A box below the IoU is a miss and a false positive.
        let m = match_frame(Some(t), &[det(0.9, [0.4, 0.2, 0.6, 0.45])], 0.5);
        assert_eq!(m.iou, None);
        assert_eq!(m.false_positives, 1);
        assert!((m.best_iou - 0.05 / 0.12).abs() < 1e-3, "{m:?}");
        // Edge errors are fractions of the true box's width or height.
        let m = match_frame(Some(t), &[det(0.9, [0.42, 0.2, 0.6, 0.86])], 0.5);
        let want = [0.1, 0.0, 0.0, 0.1];
        for (got, want) in m.edge_errors.iter().zip(want) {
            assert!((got - want).abs() < 1e-5, "{m:?}");
        }
        // No person: every box is false; other classes are ignored.
        let mut cat = det(0.9, t);
        cat.class = "cat".into();
        let m = match_frame(None, &[det(0.7, t), cat], 0.5);
        assert_eq!((m.person, m.iou, m.false_positives), (false, None, 1));
    }

    #[test]
    fn bands_split_at_their_edges_and_rates_follow_the_counts() {
        let mut tally = Tally::new(&[4.0, 8.0], 0.5, 8.0);
        let names: Vec<&str> = tally.bands().iter().map(|b| b.band.as_str()).collect();
        assert_eq!(names, ["<4m", "4-8m", ">=8m"]);
        let t = [0.4, 0.2, 0.6, 0.8];
        let seen = |d: f32| FrameTruth {
            distance: d,
            truth: Some(t),
        };
        tally.add(&seen(3.0), &[det(0.9, t)]);
        tally.add(&seen(4.0), &[]);
        tally.add(&seen(5.0), &[det(0.9, t), det(0.6, [0.0, 0.0, 0.1, 0.1])]);
        tally.add(
            &FrameTruth {
                distance: 9.0,
                truth: None,
            },
            &[],
        );
        let [near, mid, far] = tally.bands() else {
            panic!()
        };
        assert_eq!(
            (near.frames, near.recall, near.precision),
            (1, Some(1.0), Some(1.0))
        );
        assert_eq!((mid.frames, mid.persons, mid.true_positives), (2, 2, 1));
        assert_eq!((mid.recall, mid.precision), (Some(0.5), Some(0.5)));
        assert_eq!(mid.mean_iou, Some(1.0));
        assert_eq!(mid.mean_best_iou, Some(0.5));
        assert_eq!(
            (far.frames, far.persons, far.recall, far.precision),
            (1, 0, None, None)
        );
        let w = tally.within_band();
        assert_eq!(
            (w.band.as_str(), w.frames, w.true_positives),
            ("within 8m", 3, 2)
        );
        assert_eq!(w.precision, Some(2.0 / 3.0));
        assert_eq!(tally.all().frames, 4);
        // Matched boxes were exact; the one empty frame had no box.
        assert_eq!(tally.all().jitter, Some(0.0));
        assert_eq!((far.empty_frames, far.false_positive_rate), (1, Some(0.0)));
        tally.add(
            &FrameTruth {
                distance: 9.0,
                truth: None,
            },
            &[det(0.7, t)],
        );
        assert_eq!(tally.bands()[2].false_positive_rate, Some(0.5));
    }
}
