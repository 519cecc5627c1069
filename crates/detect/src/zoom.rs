//! A second look at the image's centre, magnified (and a third at the image
//! shrunk, for people too close): the followed person is
//! kept near the centre, and from about 4 m on is smaller than SSD's
//! smallest anchors (0.2 of the input side), where SSDLite rarely finds
//! them (docs/detectors.md, "The threshold, and the centre magnified"). The
//! detector runs on the whole image, on [`crop`] and on [`padded`];
//! [`merge`] and [`unpad`] map the boxes back (with the shrunk look,
//! [`drop_parts`] then drops those lying inside a larger one), and
//! non-maximum suppression keeps the best of overlapping ones.

use skyfollow_sim::Image;
use skyfollow_task::detector::Detection;

/// `1/zoom` of each side of `image` round `centre` (normalised; moved in
/// as far as the crop needs to stay inside the image), and its window
/// `[x0, y0, x1, y1]` normalised to the image.
pub fn crop(image: &Image<u8>, zoom: f32, centre: [f32; 2]) -> (Image<u8>, [f32; 4]) {
    let (w, h, c) = (image.width, image.height, image.channels);
    let cw = ((w as f32 / zoom).round() as usize).clamp(1, w.max(1));
    let ch = ((h as f32 / zoom).round() as usize).clamp(1, h.max(1));
    let start = |side: usize, part: usize, at: f32| {
        ((at * side as f32 - part as f32 / 2.0).floor().max(0.0) as usize).min(side - part)
    };
    let (x0, y0) = (start(w, cw, centre[0]), start(h, ch, centre[1]));
    let mut data = Vec::with_capacity(cw * ch * c);
    for y in y0..y0 + ch {
        let row = (y * w + x0) * c;
        data.extend_from_slice(&image.data[row..row + cw * c]);
    }
    let crop = Image {
        width: cw,
        height: ch,
        channels: c,
        data,
    };
    (crop, window([x0, y0], [cw, ch], [w, h]))
}

/// The window `[x0, y0, x1, y1]` of a `size` rectangle at `at` (pixels) in
/// an `outer` one, normalised to the outer.
fn window(at: [usize; 2], size: [usize; 2], outer: [usize; 2]) -> [f32; 4] {
    let f = |i: usize, d: usize| (at[i] + d) as f32 / outer[i] as f32;
    [f(0, 0), f(1, 0), f(0, size[0]), f(1, size[1])]
}

/// `image` in the middle of a mid-grey canvas `shrink` times its size (a
/// close person made as small as the sizes the detector finds best), and
/// the image's window `[x0, y0, x1, y1]` normalised to the canvas.
pub fn padded(image: &Image<u8>, shrink: f32) -> (Image<u8>, [f32; 4]) {
    let (w, h, c) = (image.width, image.height, image.channels);
    let pw = ((w as f32 * shrink).round() as usize).max(w);
    let ph = ((h as f32 * shrink).round() as usize).max(h);
    let (x0, y0) = ((pw - w) / 2, (ph - h) / 2);
    let mut data = vec![128u8; pw * ph * c];
    for y in 0..h {
        let to = ((y0 + y) * pw + x0) * c;
        data[to..to + w * c].copy_from_slice(&image.data[y * w * c..(y + 1) * w * c]);
    }
    let canvas = Image {
        width: pw,
        height: ph,
        channels: c,
        data,
    };
    (canvas, window([x0, y0], [w, h], [pw, ph]))
}

/// The canvas's boxes (normalised to the canvas, the image at `window` in
/// it) mapped into the image and clipped to it; a box left with no area
/// is dropped.
pub fn unpad(boxes: Vec<Detection>, window: [f32; 4]) -> Vec<Detection> {
    let (sx, sy) = (window[2] - window[0], window[3] - window[1]);
    boxes
        .into_iter()
        .filter_map(|d| {
            let b = d.bbox;
            let bbox = [
                ((b[0] - window[0]) / sx).clamp(0.0, 1.0),
                ((b[1] - window[1]) / sy).clamp(0.0, 1.0),
                ((b[2] - window[0]) / sx).clamp(0.0, 1.0),
                ((b[3] - window[1]) / sy).clamp(0.0, 1.0),
            ];
            (bbox[2] > bbox[0] && bbox[3] > bbox[1]).then_some(Detection { bbox, ..d })
        })
        .collect()
}

/// Of a box's area: a box with this much of it inside another, at least
/// as large, of the same class, is a part of the person that one boxes.
const INSIDE: f32 = 0.7;

/// The whole image's boxes and the crop's (normalised to the crop, its
/// `window` in the image), as one list: a crop box within `EDGE` of an
/// edge the crop cuts through the image is dropped (it is cut there; the
/// whole image's look sees that person), and so is one lying mostly
/// inside a box of the whole image (a part of a person found whole: the
/// magnified torso); the others are mapped into the image. The caller
/// suppresses overlaps.
pub fn merge(mut whole: Vec<Detection>, crop: Vec<Detection>, window: [f32; 4]) -> Vec<Detection> {
    /// Of the crop's side.
    const EDGE: f32 = 0.02;
    let (sx, sy) = (window[2] - window[0], window[3] - window[1]);
    let found = whole.len();
    // Which of the crop's edges (x0, y0, x1, y1) lie inside the image.
    let inner = [
        window[0] > 0.0,
        window[1] > 0.0,
        window[2] < 1.0,
        window[3] < 1.0,
    ];
    for d in crop {
        let b = d.bbox;
        let cut = [
            b[0] <= EDGE,
            b[1] <= EDGE,
            b[2] >= 1.0 - EDGE,
            b[3] >= 1.0 - EDGE,
        ];
        if (0..4).any(|i| inner[i] && cut[i]) {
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

/// The boxes of all looks at one image, with the shrunk look's, and the
/// parts dropped: a box lying mostly inside a box at least as large, of
/// the same class, is a part of a person found whole (the upper body
/// beside the whole figure), which non-maximum suppression keeps when
/// their overlap is small against the larger box.
pub fn drop_parts(mut boxes: Vec<Detection>) -> Vec<Detection> {
    let area = |b: &[f32; 4]| (b[2] - b[0]) * (b[3] - b[1]);
    // Largest first (stable: equal boxes keep their order).
    boxes.sort_by(|a, b| area(&b.bbox).total_cmp(&area(&a.bbox)));
    let mut kept: Vec<Detection> = Vec::with_capacity(boxes.len());
    for d in boxes {
        let part = kept
            .iter()
            .any(|k| k.class == d.class && overlap(&k.bbox, &d.bbox) >= INSIDE * area(&d.bbox));
        if !part {
            kept.push(d);
        }
    }
    kept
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

    /// A `w` x `h` RGB image whose bytes count up, so that a pixel's
    /// bytes say where it came from.
    fn ramp(w: usize, h: usize) -> Image<u8> {
        Image {
            width: w,
            height: h,
            channels: 3,
            data: (0..w * h * 3).map(|i| i as u8).collect(),
        }
    }

    #[test]
    fn the_crop_is_the_centre_and_its_window_says_where() {
        let (w, h) = (10, 8);
        let image = ramp(w, h);
        let (crop, window) = crop(&image, 2.0, [0.5, 0.5]);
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
        let (same, all) = super::crop(&image, 1.0, [0.5, 0.5]);
        assert_eq!((&same.data, all), (&image.data, [0.0, 0.0, 1.0, 1.0]));
        // Moved down: its bottom stops at the image's.
        let (low, window) = super::crop(&image, 2.0, [0.5, 0.9]);
        assert_eq!((low.width, low.height), (5, 4));
        assert_eq!(window, [0.2, 0.5, 0.7, 1.0]);
        let first = (4 * w + 2) * 3;
        assert_eq!(&low.data[..3], &image.data[first..first + 3]);
    }

    #[test]
    fn the_padded_canvas_holds_the_image_in_its_middle_and_boxes_map_back() {
        let (w, h) = (4, 2);
        let image = ramp(w, h);
        let (canvas, window) = padded(&image, 2.0);
        assert_eq!((canvas.width, canvas.height), (8, 4));
        assert_eq!(window, [0.25, 0.25, 0.75, 0.75]);
        assert_eq!(&canvas.data[..3], &[128, 128, 128]);
        // The image's first pixel is the canvas's (2, 1).
        let first = (8 + 2) * 3;
        assert_eq!(&canvas.data[first..first + 3 * w], &image.data[..3 * w]);
        let boxes = vec![
            // The image's left half.
            person(0.9, [0.25, 0.25, 0.5, 0.75]),
            // Reaching into the padding: clipped.
            person(0.8, [0.6, 0.1, 0.9, 0.5]),
            // All padding: dropped.
            person(0.7, [0.0, 0.0, 0.2, 0.2]),
        ];
        let got = unpad(boxes, window);
        assert_eq!(got.len(), 2, "{got:?}");
        assert_eq!(got[0].bbox, [0.0, 0.0, 0.5, 1.0]);
        let want = [0.7, 0.0, 1.0, 0.5];
        assert!(
            got[1]
                .bbox
                .iter()
                .zip(want)
                .all(|(a, b)| (a - b).abs() < 1e-6),
            "{got:?}"
        );
    }

    #[test]
    fn a_part_inside_a_whole_figure_goes_even_where_suppression_keeps_it() {
        let whole = person(0.5, [0.4, 0.2, 0.5, 0.8]);
        // The upper body, scored higher: IoU 0.42 with the figure.
        let upper = person(0.8, [0.4, 0.2, 0.5, 0.45]);
        // Another person beside them, half overlapping: kept.
        let beside = person(0.4, [0.47, 0.3, 0.57, 0.9]);
        let boxes = vec![upper.clone(), whole.clone(), beside.clone()];
        assert_eq!(non_max_suppression(boxes.clone(), 0.6, 100).len(), 3);
        let got = non_max_suppression(drop_parts(boxes), 0.6, 100);
        assert_eq!(got, vec![whole, beside]);
    }

    #[test]
    fn a_crop_edge_on_the_image_edge_does_not_cut() {
        // The crop's bottom is the image's: a box reaching it is kept;
        // one reaching its top (inside the image) is dropped.
        let window = [0.25, 0.5, 0.75, 1.0];
        let crop = vec![
            person(0.9, [0.4, 0.2, 0.6, 0.995]),
            person(0.8, [0.1, 0.005, 0.2, 0.5]),
        ];
        let got = merge(Vec::new(), crop, window);
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].score, 0.9);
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
