//! The SSD anchor generator of the TensorFlow Object Detection API
//! (`create_ssd_anchors` + `MultipleGridAnchorGenerator`), which a frozen
//! SSD graph needs beside it: the graph's box encodings are offsets relative
//! to these anchors, and the anchors are not among the graph's outputs.
//!
//! Conventions, as in the Object Detection API:
//! - feature maps are given finest first; layer `i` of `n` has scale
//!   `min_scale + (max_scale - min_scale) * i / (n - 1)`, and a scale of 1.0
//!   follows the last layer (only used for the interpolated anchor);
//! - an aspect ratio `a` is width over height: `h = s / sqrt(a)`,
//!   `w = s * sqrt(a)`;
//! - on an `g x g` map the stride is `1/g` and the first centre is at half a
//!   stride, so centres lie in `(0, 1)` in normalised image coordinates;
//! - the order is layer, then row, then column, then box spec (fastest).

use serde::{Deserialize, Serialize};

/// One anchor box, centre and size in normalised image coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Anchor {
    pub cy: f32,
    pub cx: f32,
    pub h: f32,
    pub w: f32,
}

/// Parameters of the anchor generator. The defaults are those of the Object
/// Detection API's `ssdlite_mobilenet_v2_coco` pipeline at 300x300, which the
/// `ssdlite` model was trained with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnchorConfig {
    /// Side of each (square) feature map the box predictor runs on, finest
    /// first. Default `[19, 10, 5, 3, 2, 1]` (MobileNetV2 at 300x300).
    pub feature_maps: Vec<usize>,
    /// Scale of the finest layer's anchors. Default 0.2.
    pub min_scale: f32,
    /// Scale of the coarsest layer's anchors. Default 0.95.
    pub max_scale: f32,
    /// Aspect ratios (width / height) placed at each grid point. Default
    /// `[1.0, 2.0, 0.5, 3.0, 0.3333]`, in the pipeline config's order (the
    /// order fixes which output row belongs to which anchor).
    pub aspect_ratios: Vec<f32>,
    /// Aspect ratio of the extra anchor whose scale is the geometric mean of
    /// this layer's and the next layer's; 0 leaves it out. Default 1.0.
    pub interpolated_scale_aspect_ratio: f32,
    /// Use only 3 fixed boxes (scale 0.1 ratio 1, and the layer scale at
    /// ratios 2 and 0.5) on the finest layer. Default true.
    pub reduce_boxes_in_lowest_layer: bool,
}

impl Default for AnchorConfig {
    fn default() -> Self {
        Self {
            feature_maps: vec![19, 10, 5, 3, 2, 1],
            min_scale: 0.2,
            max_scale: 0.95,
            aspect_ratios: vec![1.0, 2.0, 0.5, 3.0, 0.3333],
            interpolated_scale_aspect_ratio: 1.0,
            reduce_boxes_in_lowest_layer: true,
        }
    }
}

impl AnchorConfig {
    /// Checks the values a user can get wrong, naming the bad one.
    // `!(x > 0.0)` on purpose: NaN fails it, as it must.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn validate(&self) -> Result<(), String> {
        if self.feature_maps.is_empty() || self.feature_maps.contains(&0) {
            return Err(format!(
                "bad value for `anchors.feature_maps`: {:?}: expected a non-empty list of positive sizes",
                self.feature_maps
            ));
        }
        if !(self.min_scale > 0.0 && self.max_scale >= self.min_scale) {
            return Err(format!(
                "bad value for `anchors.min_scale`/`anchors.max_scale`: {}/{}: expected 0 < min_scale <= max_scale",
                self.min_scale, self.max_scale
            ));
        }
        if self.aspect_ratios.is_empty() || self.aspect_ratios.iter().any(|a| !(*a > 0.0)) {
            return Err(format!(
                "bad value for `anchors.aspect_ratios`: {:?}: expected a non-empty list of positive ratios",
                self.aspect_ratios
            ));
        }
        if !(self.interpolated_scale_aspect_ratio >= 0.0) {
            return Err(format!(
                "bad value for `anchors.interpolated_scale_aspect_ratio`: {}: expected >= 0 (0 disables it)",
                self.interpolated_scale_aspect_ratio
            ));
        }
        Ok(())
    }

    /// The (scale, aspect ratio) pairs placed at each grid point of every
    /// layer.
    pub fn box_specs(&self) -> Vec<Vec<(f32, f32)>> {
        let n = self.feature_maps.len();
        let mut scales: Vec<f64> = (0..n)
            .map(|i| {
                let t = if n > 1 {
                    i as f64 / (n - 1) as f64
                } else {
                    0.0
                };
                self.min_scale as f64 + (self.max_scale as f64 - self.min_scale as f64) * t
            })
            .collect();
        scales.push(1.0);
        (0..n)
            .map(|layer| {
                let (scale, next) = (scales[layer], scales[layer + 1]);
                if layer == 0 && self.reduce_boxes_in_lowest_layer {
                    vec![(0.1, 1.0), (scale as f32, 2.0), (scale as f32, 0.5)]
                } else {
                    let mut specs: Vec<(f32, f32)> = self
                        .aspect_ratios
                        .iter()
                        .map(|&a| (scale as f32, a))
                        .collect();
                    if self.interpolated_scale_aspect_ratio > 0.0 {
                        specs.push((
                            (scale * next).sqrt() as f32,
                            self.interpolated_scale_aspect_ratio,
                        ));
                    }
                    specs
                }
            })
            .collect()
    }

    /// How many anchors [`generate`] makes: the number of rows the box
    /// predictor must output.
    pub fn num_anchors(&self) -> usize {
        self.box_specs()
            .iter()
            .zip(&self.feature_maps)
            .map(|(specs, g)| specs.len() * g * g)
            .sum()
    }
}

/// All anchors, in the order of the box predictor's output rows.
pub fn generate(config: &AnchorConfig) -> Vec<Anchor> {
    let mut anchors = Vec::with_capacity(config.num_anchors());
    for (specs, &g) in config.box_specs().iter().zip(&config.feature_maps) {
        let stride = 1.0 / g as f32;
        for row in 0..g {
            let cy = row as f32 * stride + 0.5 * stride;
            for col in 0..g {
                let cx = col as f32 * stride + 0.5 * stride;
                for &(scale, ratio) in specs {
                    let r = ratio.sqrt();
                    anchors.push(Anchor {
                        cy,
                        cx,
                        h: scale / r,
                        w: scale * r,
                    });
                }
            }
        }
    }
    anchors
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_gives_the_1917_anchors_of_ssdlite_300() {
        let config = AnchorConfig::default();
        assert_eq!(config.num_anchors(), 1917);
        assert_eq!(generate(&config).len(), 1917);
        // 3 boxes per cell on 19x19, 6 on every coarser map.
        let per_cell: Vec<usize> = config.box_specs().iter().map(Vec::len).collect();
        assert_eq!(per_cell, vec![3, 6, 6, 6, 6, 6]);
    }

    /// Reference values computed once by an independent float64 Python
    /// transcription of the Object Detection API's `create_ssd_anchors` and
    /// `tile_anchors`, as `(index, [cy, cx, h, w])`.
    #[test]
    // The reference values keep the digits Python printed.
    #[allow(clippy::excessive_precision)]
    fn anchors_match_independently_computed_values() {
        let reference: [(usize, [f32; 4]); 11] = [
            (0, [0.0263158, 0.0263158, 0.1000000, 0.1000000]),
            (1, [0.0263158, 0.0263158, 0.1414214, 0.2828427]),
            (2, [0.0263158, 0.0263158, 0.2828427, 0.1414214]),
            (3, [0.0263158, 0.0789474, 0.1000000, 0.1000000]),
            (1082, [0.9736842, 0.9736842, 0.2828427, 0.1414214]),
            (1083, [0.0500000, 0.0500000, 0.3500000, 0.3500000]),
            (1088, [0.0500000, 0.0500000, 0.4183300, 0.4183300]),
            (1089, [0.0500000, 0.1500000, 0.3500000, 0.3500000]),
            (1700, [0.1000000, 0.5000000, 0.5700877, 0.5700877]),
            (1910, [0.7500000, 0.7500000, 0.8717798, 0.8717798]),
            (1916, [0.5000000, 0.5000000, 0.9746794, 0.9746794]),
        ];
        let anchors = generate(&AnchorConfig::default());
        for (i, [cy, cx, h, w]) in reference {
            let a = anchors[i];
            for (got, want, what) in [
                (a.cy, cy, "cy"),
                (a.cx, cx, "cx"),
                (a.h, h, "h"),
                (a.w, w, "w"),
            ] {
                assert!(
                    (got - want).abs() < 1e-6,
                    "anchor {i} {what}: got {got}, want {want}"
                );
            }
        }
    }

    #[test]
    fn without_reduction_the_lowest_layer_gets_all_ratios() {
        let config = AnchorConfig {
            reduce_boxes_in_lowest_layer: false,
            ..Default::default()
        };
        assert_eq!(config.num_anchors(), 19 * 19 * 6 + 1917 - 1083);
        let config = AnchorConfig {
            interpolated_scale_aspect_ratio: 0.0,
            ..Default::default()
        };
        assert_eq!(config.num_anchors(), 1083 + (100 + 25 + 9 + 4 + 1) * 5);
    }

    #[test]
    fn validate_names_the_bad_value() {
        let bad = AnchorConfig {
            feature_maps: vec![19, 0],
            ..Default::default()
        };
        assert!(bad.validate().unwrap_err().contains("feature_maps"));
        let bad = AnchorConfig {
            min_scale: 0.9,
            max_scale: 0.2,
            ..Default::default()
        };
        assert!(bad.validate().unwrap_err().contains("min_scale"));
        assert!(AnchorConfig::default().validate().is_ok());
    }
}
