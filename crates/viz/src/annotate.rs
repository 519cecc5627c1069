//! Detection boxes drawn into an image, with a `class score` label, so a
//! person can check a detector on a picture (`skyfollow detect --out-dir`)
//! or follow it in a recording. Drawn with the crate's one raster stack:
//! [`crate::draw`]'s rectangles and [`crate::text`]'s embedded font.

use crate::draw::rect;
use crate::text::{draw_text, line_height, text_width};
use image::{Rgb, RgbImage};
use skyfollow_sim::Image;
use skyfollow_task::detector::Detection;

/// Box and label-background colour: saturated green, readable on skin,
/// sky and indoor scenes alike.
pub const BOX_COLOUR: [u8; 3] = [0, 230, 64];

/// Draws each detection's box (normalised coordinates) and a `class 0.99`
/// label above it (inside when there is no room above). Line width and font
/// grow with the image so that both stay legible. `img` must have 3 or 4
/// channels; other images are left unchanged (alpha is left alone).
pub fn draw_detections(img: &mut Image<u8>, detections: &[Detection]) {
    draw_detections_in(img, detections, BOX_COLOUR)
}

/// [`draw_detections`] in `rgb` instead of [`BOX_COLOUR`] (to tell two sets
/// of boxes apart, such as ground truth and a detector's).
pub fn draw_detections_in(img: &mut Image<u8>, detections: &[Detection], rgb: [u8; 3]) {
    if img.channels < 3 || img.width == 0 || img.height == 0 {
        return;
    }
    let ch = img.channels;
    let mut picture = crate::images::scene_to_rgb(img);
    draw_on(&mut picture, detections, Rgb(rgb));
    for (p, px) in img.data.chunks_exact_mut(ch).zip(picture.pixels()) {
        p[..3].copy_from_slice(&px.0);
    }
}

/// [`draw_detections`] on an RGB picture.
fn draw_on(img: &mut RgbImage, detections: &[Detection], colour: Rgb<u8>) {
    let (w, h) = (img.width() as f32, img.height() as f32);
    let short = img.width().min(img.height());
    let thickness = (short / 150).clamp(2, 8) as f32;
    // Pixels per em: a label line about 20 pixels tall on large images, 11
    // on small ones.
    let size = if short >= 240 { 17.0 } else { 9.5 };
    for d in detections {
        let [x0, y0, x1, y1] = d.bbox;
        let left = (x0.clamp(0.0, 1.0) * w).round();
        let top = (y0.clamp(0.0, 1.0) * h).round();
        let right = (x1.clamp(0.0, 1.0) * w).round().max(left + 1.0);
        let bottom = (y1.clamp(0.0, 1.0) * h).round().max(top + 1.0);
        // The outline, `thickness` pixels inside the box.
        let t = thickness;
        rect(img, (left, top), (right, top + t), colour);
        rect(img, (left, bottom - t), (right, bottom), colour);
        rect(img, (left, top), (left + t, bottom), colour);
        rect(img, (right - t, top), (right, bottom), colour);

        let label = format!("{} {:.2}", d.class, d.score);
        let pad = 2.0;
        let label_w = text_width(&label, size) as f32 + 2.0 * pad;
        let label_h = line_height(size) as f32 + 2.0 * pad;
        let label_top = if top >= label_h { top - label_h } else { top };
        rect(
            img,
            (left, label_top),
            (left + label_w, label_top + label_h),
            colour,
        );
        draw_text(
            img,
            ((left + pad) as i32, (label_top + pad) as i32),
            size,
            Rgb([0, 0, 0]),
            &label,
        );
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    fn pixel(img: &Image<u8>, x: usize, y: usize) -> [u8; 3] {
        [img.at(x, y, 0), img.at(x, y, 1), img.at(x, y, 2)]
    }

    #[test]
    fn box_outline_is_drawn_where_the_detection_is_and_nowhere_inside() {
        let mut img = Image::<u8>::new(300, 300, 3);
        let det = Detection {
            class: "person".into(),
            score: 0.97,
            bbox: [0.2, 0.4, 0.6, 0.9],
        };
        draw_detections(&mut img, &[det]);
        // Left edge at x = 60, rows 120..270; the interior stays black.
        assert_eq!(pixel(&img, 60, 200), BOX_COLOUR);
        assert_eq!(pixel(&img, 179, 200), BOX_COLOUR, "right edge");
        assert_eq!(pixel(&img, 120, 200), [0, 0, 0], "interior");
        // The label sits above the box and has black text on the colour.
        let label_rows = 96..120;
        let label: Vec<[u8; 3]> = label_rows
            .flat_map(|y| (60..180).map(move |x| (x, y)))
            .map(|(x, y)| pixel(&img, x, y))
            .collect();
        assert!(label.contains(&BOX_COLOUR) && label.contains(&[0, 0, 0]));
        assert_eq!(pixel(&img, 250, 50), [0, 0, 0], "far away untouched");
    }

    #[test]
    fn boxes_at_the_border_and_alpha_images_are_safe() {
        let mut img = Image::<u8>::new(50, 40, 4);
        img.data
            .iter_mut()
            .skip(3)
            .step_by(4)
            .for_each(|a| *a = 200);
        let det = Detection {
            class: "person".into(),
            score: 0.5,
            bbox: [-0.5, 0.0, 1.5, 1.0],
        };
        draw_detections(&mut img, &[det]);
        assert_eq!(pixel(&img, 0, 20), BOX_COLOUR);
        assert!(
            img.data.iter().skip(3).step_by(4).all(|&a| a == 200),
            "alpha untouched"
        );
    }
}
