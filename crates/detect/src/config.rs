//! The `[detector.ssdlite]` configuration: which model file, which graph
//! nodes, and every post-processing constant, so that another Object
//! Detection API SSD export can be run without code changes.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::anchors::AnchorConfig;

/// How class logits become scores.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ScoreConverter {
    /// Independent logistic per class (the SSDLite pipelines' choice).
    #[default]
    Sigmoid,
    /// Softmax over all classes, background included.
    Softmax,
}

/// The tensor-core cut of a frozen Object Detection API SSD graph: the node
/// fed with the preprocessed image and the two raw outputs. The graph's own
/// pre- and post-processing around these nodes is not run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraphConfig {
    /// Node fed with the `[1, height, width, 3]` image scaled to `[-1, 1]`.
    /// Default `"Preprocessor/sub"`.
    pub input: String,
    /// Node giving box encodings `[1, anchors, 1, 4]` as `(ty, tx, th, tw)`.
    /// Default `"concat"`.
    pub box_encodings: String,
    /// Node giving class logits `[1, anchors, labels + 1]`, background first.
    /// Default `"concat_1"`.
    pub class_logits: String,
    /// Network input width in pixels. Default 300.
    pub width: usize,
    /// Network input height in pixels. Default 300.
    pub height: usize,
}

impl Default for GraphConfig {
    fn default() -> Self {
        Self {
            input: "Preprocessor/sub".into(),
            box_encodings: "concat".into(),
            class_logits: "concat_1".into(),
            width: 300,
            height: 300,
        }
    }
}

/// Configuration of the `ssdlite` detector, mounted as `[detector.ssdlite]`.
/// Every field has a default; an empty table runs the model fetched by
/// `skyfollow models fetch ssdlite` as the Object Detection API would.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SsdliteConfig {
    /// The frozen graph (`.pb`). Default: none, meaning
    /// `ssdlite/frozen_inference_graph.pb` in the models directory
    /// (`$SKYFOLLOW_MODELS`, else the per-user cache
    /// `$XDG_CACHE_HOME/skyfollow/models` or `~/.cache/skyfollow/models`),
    /// where `skyfollow models fetch ssdlite` puts it.
    pub model: Option<PathBuf>,
    /// What runs the network: `"tract"` (default; the frozen graph, cargo
    /// feature `ssdlite`) or `"onnxruntime"` (its ONNX conversion by
    /// `scripts/ssdlite-onnx.sh`, feature `onnxruntime`, the library named
    /// by `ORT_DYLIB_PATH`): [`crate::engine`].
    pub engine: crate::engine::EngineKind,
    /// Lowest score reported. Default 0.3, not the Object Detection API's
    /// 0.5: on the simulator's frames it finds more of the person at no
    /// measured cost in false boxes (docs/detectors.md, "The threshold").
    pub score_threshold: f32,
    /// Non-maximum suppression drops a box whose IoU with a better box of
    /// the same class is above this. Default 0.6 (the SSDLite pipeline's).
    pub iou_threshold: f32,
    /// At most this many boxes per frame, best first. Default 100.
    pub max_detections: usize,
    /// Names of the model's foreground classes, in logit order after the
    /// background logit. Default `["person"]`.
    pub labels: Vec<String>,
    /// The labels reported; boxes of other classes are dropped. Default
    /// `["person"]`.
    pub classes: Vec<String>,
    /// Default `"sigmoid"`.
    pub score_converter: ScoreConverter,
    /// Divisors of `(ty, tx, th, tw)` before decoding. Default
    /// `[10, 10, 5, 5]` (the Object Detection API's Faster R-CNN box coder).
    pub box_scale_factors: [f32; 4],
    /// Also run on the central `1/zoom` of each side, magnified to the
    /// network's input, and merge the boxes ([`crate::zoom`]): the
    /// followed person is kept near the centre, and from about 4 m on is
    /// smaller than the smallest anchors. Costs a second pass. Default 2
    /// (recall on Simple's flown frames 0.82 -> 0.91, docs/detectors.md);
    /// 1 is off.
    pub zoom: f32,
    /// Where the magnified crop is centred, `[x, y]` as fractions of the
    /// image's width and height (moved in to stay inside it). Default
    /// `[0.5, 0.5]`; `[0.5, 0.6]` suits a level camera above a person's
    /// waist, which sees most of them below the centre.
    pub zoom_centre: [f32; 2],
    /// Also run on the image shrunk `shrink` times, in the middle of a
    /// mid-grey canvas, and merge the boxes: a close person (taller than
    /// about half the frame) is found less often than one a third of its
    /// height. Costs another pass. Default 1 (off): 1.5 with `zoom_centre
    /// = [0.5, 0.6]` raises the recall on 50 generated worlds' flown frames
    /// from 0.766 to 0.837, but the shipped followers follow worse on its
    /// boxes (docs/detectors.md, "A third look").
    pub shrink: f32,
    /// Graph cut; see [`GraphConfig`].
    pub graph: GraphConfig,
    /// Anchor generator; see [`AnchorConfig`].
    pub anchors: AnchorConfig,
}

impl Default for SsdliteConfig {
    fn default() -> Self {
        Self {
            model: None,
            engine: crate::engine::EngineKind::Tract,
            score_threshold: 0.3,
            iou_threshold: 0.6,
            max_detections: 100,
            labels: vec!["person".into()],
            classes: vec!["person".into()],
            score_converter: ScoreConverter::Sigmoid,
            box_scale_factors: [10.0, 10.0, 5.0, 5.0],
            zoom: 2.0,
            zoom_centre: [0.5, 0.5],
            shrink: 1.0,
            graph: GraphConfig::default(),
            anchors: AnchorConfig::default(),
        }
    }
}

impl SsdliteConfig {
    /// Checks the values a user can get wrong, naming the bad one and what
    /// was expected.
    // `!(x > 0.0)` on purpose: NaN fails it, as it must.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn validate(&self) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.score_threshold) {
            return Err(format!(
                "bad value for `score_threshold`: {}: expected a value in [0, 1]",
                self.score_threshold
            ));
        }
        if !(0.0..=1.0).contains(&self.iou_threshold) {
            return Err(format!(
                "bad value for `iou_threshold`: {}: expected a value in [0, 1]",
                self.iou_threshold
            ));
        }
        if self.max_detections == 0 {
            return Err("bad value for `max_detections`: 0: expected at least 1".into());
        }
        if self.labels.is_empty() {
            return Err("bad value for `labels`: []: expected the model's class names".into());
        }
        if let Some(c) = self.classes.iter().find(|c| !self.labels.contains(c)) {
            return Err(format!(
                "bad value for `classes`: {c:?}: expected one of the model's labels {:?}",
                self.labels
            ));
        }
        if self.box_scale_factors.iter().any(|f| !(*f > 0.0)) {
            return Err(format!(
                "bad value for `box_scale_factors`: {:?}: expected four positive numbers",
                self.box_scale_factors
            ));
        }
        if !(self.zoom >= 1.0 && self.zoom <= 8.0) {
            return Err(format!(
                "bad value for `zoom`: {}: expected a number from 1 (off) to 8",
                self.zoom
            ));
        }
        if !(self.shrink >= 1.0 && self.shrink <= 8.0) {
            return Err(format!(
                "bad value for `shrink`: {}: expected a number from 1 (off) to 8",
                self.shrink
            ));
        }
        if !self.zoom_centre.iter().all(|c| (0.0..=1.0).contains(c)) {
            return Err(format!(
                "bad value for `zoom_centre`: {:?}: expected [x, y], each in [0, 1]",
                self.zoom_centre
            ));
        }
        if self.graph.width == 0 || self.graph.height == 0 {
            return Err(format!(
                "bad value for `graph.width`/`graph.height`: {}x{}: expected positive sizes",
                self.graph.width, self.graph.height
            ));
        }
        self.anchors.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The config that the TOML table `text` gives.
    fn parse(text: &str) -> SsdliteConfig {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn empty_table_gives_the_documented_defaults() {
        let config = parse("");
        assert_eq!(config, SsdliteConfig::default());
        assert_eq!(config.graph.input, "Preprocessor/sub");
        assert_eq!(config.box_scale_factors, [10.0, 10.0, 5.0, 5.0]);
        assert!(config.validate().is_ok());
    }

    #[test]
    fn partial_tables_override_only_what_they_name() {
        let config = parse(
            "score_threshold = 0.3\nscore_converter = \"softmax\"\n[anchors]\nmin_scale = 0.1\n",
        );
        assert_eq!(config.score_threshold, 0.3);
        assert_eq!(config.score_converter, ScoreConverter::Softmax);
        assert_eq!(config.anchors.min_scale, 0.1);
        assert_eq!(config.anchors.max_scale, 0.95);
    }

    #[test]
    fn unknown_keys_and_bad_values_are_rejected_with_their_names() {
        let err = toml::from_str::<SsdliteConfig>("score_treshold = 0.3")
            .unwrap_err()
            .to_string();
        assert!(err.contains("score_treshold"), "{err}");
        let bad = SsdliteConfig {
            score_threshold: 1.5,
            ..Default::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .contains("bad value for `score_threshold`: 1.5"));
        let bad = SsdliteConfig {
            classes: vec!["cat".into()],
            ..Default::default()
        };
        assert!(bad.validate().unwrap_err().contains("\"cat\""));
        let bad = SsdliteConfig {
            shrink: 0.5,
            ..Default::default()
        };
        assert!(bad.validate().unwrap_err().contains("`shrink`: 0.5"));
        let bad = SsdliteConfig {
            zoom_centre: [0.5, 1.2],
            ..Default::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .contains("`zoom_centre`: [0.5, 1.2]"));
    }

    /// The `[detector.ssdlite]` example in docs/detectors.md spells out the
    /// defaults; it must parse and agree with them.
    #[test]
    fn the_documented_example_is_the_default() {
        let doc = include_str!("../../../docs/detectors.md");
        let start = doc.find("```toml\n").expect("a toml block") + 8;
        let end = start + doc[start..].find("```").unwrap();
        let value: toml::Value = toml::from_str(&doc[start..end]).unwrap();
        let config: SsdliteConfig = value["detector"]["ssdlite"].clone().try_into().unwrap();
        assert_eq!(config, SsdliteConfig::default());
    }
}
