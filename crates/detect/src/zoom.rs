//! A second look at the image's centre, magnified: the followed person is
//! kept near the centre, and from about 4 m on is smaller than SSD's
//! smallest anchors (0.2 of the input side), where SSDLite rarely finds
//! them (docs/detectors.md, "The threshold, and the centre magnified"). The
//! detector runs on the whole image and on [`centre_crop`]; [`merge`] maps
//! the crop's boxes back, and non-maximum suppression then keeps the best
//! of overlapping ones.

use skyfollow_sim::Image;
use skyfollow_task::detector::Detection;

/// The central `1/zoom` of each side of `image`, and its window
/// `[x0, y0, x1, y1]` normalised to the image.
pub fn centre_crop(image: &Image<u8>, zoom: f32) -> (Image<u8>, [f32; 4]) {
    let (w, h, c) = (image.width, image.height, image.channels);
    let cw = ((w as f32 / zoom).round() as usize).clamp(1, w.max(1));
    let ch = ((h as f32 / zoom).round() as usize).clamp(1, h.max(1));
    let (x0, y0) = ((w - cw) / 2, (h - ch) / 2);
    let mut data = Vec::with_capacity(cw * ch * c);
    for y in y0..y0 + ch {
        let row = (y * w + x0) * c;
        data.extend_from_slice(&image.data[row..row + cw * c]);
    }
    let window = [
        x0 as f32 / w as f32,
        y0 as f32 / h as f32,
        (x0 + cw) as f32 / w as f32,
        (y0 + ch) as f32 / h as f32,
    ];
    let crop = Image {
        width: cw,
        height: ch,
        channels: c,
        data,
    };
    (crop, window)
}

/// The whole image's boxes and the crop's (normalised to the crop, its
/// `window` in the image), as one list: a crop box within `EDGE` of the
/// crop's edge is dropped (it is cut there; the whole image's pass sees
/// that person), and so is one lying mostly inside a box of the whole
/// image (a part of a person found whole: the magnified torso); the
/// others are mapped into the image. The caller suppresses overlaps.
pub fn merge(mut whole: Vec<Detection>, crop: Vec<Detection>, window: [f32; 4]) -> Vec<Detection> {
    /// Of the crop's side.
    const EDGE: f32 = 0.02;
    /// Of the crop box's area.
    const INSIDE: f32 = 0.7;
    let (sx, sy) = (window[2] - window[0], window[3] - window[1]);
    let found = whole.len();
    for d in crop {
        let b = d.bbox;
        if b[0] <= EDGE || b[1] <= EDGE || b[2] >= 1.0 - EDGE || b[3] >= 1.0 - EDGE {
            continue;
        }
        let bbox = [
            window[0] + b[0] * sx,
            window[1] + b[1] * sy,
            window[0] + b[2] * sx,
            window[1] + b[3] * sy,
        ];
        let area = (bbox[2] - bbox[0]) * (bbox[3] - bbox[1]);
        let part_of = whole[..found]
            .iter()
            .any(|w| w.class == d.class && overlap(&w.bbox, &bbox) >= INSIDE * area);
        if !part_of {
            whole.push(Detection { bbox, ..d });
        }
    }
    whole
}

/// The area two boxes share.
fn overlap(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    w * h
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::postprocess::non_max_suppression;

    fn person(score: f32, bbox: [f32; 4]) -> Detection {
        Detection {
            class: "person".into(),
            score,
            bbox,
        }
    }

    #[test]
    fn the_crop_is_the_centre_and_its_window_says_where() {
        let (w, h) = (10, 8);
        let image = Image {
            width: w,
            height: h,
            channels: 3,
            data: (0..w * h * 3).map(|i| i as u8).collect(),
        };
        let (crop, window) = centre_crop(&image, 2.0);
        assert_eq!((crop.width, crop.height, crop.channels), (5, 4, 3));
        assert_eq!(window, [0.2, 0.25, 0.7, 0.75]);
        // Its first pixel is the image's (2, 2).
        let first = (2 * w + 2) * 3;
        assert_eq!(&crop.data[..3], &image.data[first..first + 3]);
        // The last, the image's (6, 5).
        let last = (5 * w + 6) * 3;
        assert_eq!(
            &crop.data[crop.data.len() - 3..],
            &image.data[last..last + 3]
        );
        let (same, all) = centre_crop(&image, 1.0);
        assert_eq!((same.data, all), (image.data, [0.0, 0.0, 1.0, 1.0]));
    }

    #[test]
    fn crop_boxes_map_back_cut_and_part_ones_drop_and_overlaps_keep_the_best() {
        let window = [0.25, 0.25, 0.75, 0.75];
        let whole = vec![
            person(0.4, [0.4, 0.3, 0.5, 0.7]),
            person(0.6, [0.55, 0.1, 0.95, 0.95]),
        ];
        let crop = vec![
            // The first person again, inside their whole box: dropped.
            person(0.9, [0.3, 0.1, 0.5, 0.9]),
            // The torso of the large person: dropped.
            person(0.95, [0.7, 0.3, 0.95, 0.6]),
            // Someone cut by the crop's edge: the whole image's business.
            person(0.8, [0.01, 0.2, 0.1, 0.6]),
            // Someone only the magnified view found (far: small), and a
            // second box of them, overlapping, scored lower.
            person(0.5, [0.1, 0.6, 0.2, 0.8]),
            person(0.45, [0.1, 0.62, 0.2, 0.8]),
        ];
        let got = non_max_suppression(merge(whole, crop, window), 0.6, 100);
        let scores: Vec<f32> = got.iter().map(|d| d.score).collect();
        assert_eq!(scores, [0.6, 0.5, 0.4], "{got:?}");
        assert_eq!(got[1].bbox, [0.3, 0.55, 0.35, 0.65]);
    }
}
