//! Detection boxes drawn into an image, with a `class score` label, so a
//! person can check a detector on a picture (`skyfollow detect --out-dir`)
//! or follow it in a recording. Drawing and the bitmap font come from
//! `embedded-graphics`.

use embedded_graphics::mono_font::ascii::{FONT_10X20, FONT_6X10};
use embedded_graphics::mono_font::MonoTextStyle;
use embedded_graphics::pixelcolor::Rgb888;
use embedded_graphics::prelude::*;
use embedded_graphics::primitives::{
    PrimitiveStyle, PrimitiveStyleBuilder, Rectangle, StrokeAlignment,
};
use embedded_graphics::text::{Baseline, Text};
use skyfollow_sim::Image;
use skyfollow_task::detector::Detection;

/// Box and label-background colour: saturated green, readable on skin,
/// sky and indoor scenes alike.
pub const BOX_COLOUR: [u8; 3] = [0, 230, 64];

/// An RGB(A) [`Image`] as an `embedded-graphics` canvas; pixels outside the
/// image are dropped, alpha is left alone.
struct Canvas<'a>(&'a mut Image<u8>);

impl OriginDimensions for Canvas<'_> {
    fn size(&self) -> Size {
        Size::new(self.0.width as u32, self.0.height as u32)
    }
}

impl DrawTarget for Canvas<'_> {
    type Color = Rgb888;
    type Error = core::convert::Infallible;

    fn draw_iter<I: IntoIterator<Item = Pixel<Rgb888>>>(
        &mut self,
        pixels: I,
    ) -> Result<(), Self::Error> {
        let (w, h, ch) = (self.0.width, self.0.height, self.0.channels);
        for Pixel(p, c) in pixels {
            if p.x >= 0 && p.y >= 0 && (p.x as usize) < w && (p.y as usize) < h {
                let i = (p.y as usize * w + p.x as usize) * ch;
                self.0.data[i..i + 3].copy_from_slice(&[c.r(), c.g(), c.b()]);
            }
        }
        Ok(())
    }
}

/// Draws each detection's box (normalised coordinates) and a `class 0.99`
/// label above it (inside when there is no room above). Line width and font
/// grow with the image so that both stay legible. `img` must have 3 or 4
/// channels; other images are left unchanged.
pub fn draw_detections(img: &mut Image<u8>, detections: &[Detection]) {
    draw_detections_in(img, detections, BOX_COLOUR)
}

/// [`draw_detections`] in `rgb` instead of [`BOX_COLOUR`] (to tell two sets
/// of boxes apart, such as ground truth and a detector's).
pub fn draw_detections_in(img: &mut Image<u8>, detections: &[Detection], rgb: [u8; 3]) {
    if img.channels < 3 || img.width == 0 || img.height == 0 {
        return;
    }
    let (w, h) = (img.width as f32, img.height as f32);
    let short = img.width.min(img.height);
    let thickness = (short / 150).clamp(2, 8) as u32;
    let font = if short >= 240 {
        &FONT_10X20
    } else {
        &FONT_6X10
    };
    let colour = Rgb888::new(rgb[0], rgb[1], rgb[2]);
    let mut canvas = Canvas(img);
    for d in detections {
        let [x0, y0, x1, y1] = d.bbox;
        let left = (x0.clamp(0.0, 1.0) * w).round() as i32;
        let top = (y0.clamp(0.0, 1.0) * h).round() as i32;
        let right = (x1.clamp(0.0, 1.0) * w).round() as i32;
        let bottom = (y1.clamp(0.0, 1.0) * h).round() as i32;
        let size = Size::new((right - left).max(1) as u32, (bottom - top).max(1) as u32);
        let _ = Rectangle::new(Point::new(left, top), size)
            .into_styled(
                PrimitiveStyleBuilder::new()
                    .stroke_color(colour)
                    .stroke_width(thickness)
                    .stroke_alignment(StrokeAlignment::Inside)
                    .build(),
            )
            .draw(&mut canvas);

        let label = format!("{} {:.2}", d.class, d.score);
        let glyph = font.character_size;
        let pad = 2;
        let label_w = glyph.width * label.len() as u32 + 2 * pad;
        let label_h = glyph.height + 2 * pad;
        let label_top = if top >= label_h as i32 {
            top - label_h as i32
        } else {
            top
        };
        let _ = Rectangle::new(Point::new(left, label_top), Size::new(label_w, label_h))
            .into_styled(PrimitiveStyle::with_fill(colour))
            .draw(&mut canvas);
        let _ = Text::with_baseline(
            &label,
            Point::new(left + pad as i32, label_top + pad as i32),
            MonoTextStyle::new(font, Rgb888::BLACK),
            Baseline::Top,
        )
        .draw(&mut canvas);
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
