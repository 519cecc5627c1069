//! Text on pictures without system fonts: one TrueType font (Hack, shipped by
//! the `epaint_default_fonts` crate and embedded in the binary) rasterised
//! with `ab_glyph`, so CI machines without fontconfig draw the same pixels.
//!
//! [`draw_text`] writes anti-aliased text onto an `RgbImage` (recordings);
//! [`register_plot_fonts`] hands the same font to `plotters` (plots).

use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};
use image::{Rgb, RgbImage};
use std::sync::OnceLock;

/// The embedded font's bytes (Hack Regular, a monospaced font: columns of
/// numbers in recordings stay aligned).
pub const FONT_BYTES: &[u8] = epaint_default_fonts::HACK_REGULAR;

fn font() -> &'static FontRef<'static> {
    static FONT: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT.get_or_init(|| {
        FontRef::try_from_slice(FONT_BYTES)
            .expect("the embedded Hack font is a valid TrueType font")
    })
}

/// Registers the embedded font with `plotters` under the generic families
/// (`sans-serif`, `serif`, `monospace`) so every plot style resolves to it.
/// Idempotent; plots call it before drawing.
pub fn register_plot_fonts() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        for family in ["sans-serif", "serif", "monospace"] {
            plotters::style::register_font(family, plotters::style::FontStyle::Normal, FONT_BYTES)
                .unwrap_or_else(|_| panic!("plotters rejected the embedded font for {family}"));
        }
    });
}

/// Width in pixels of `text` at `size` pixels per em.
pub fn text_width(text: &str, size: f32) -> u32 {
    let f = font().as_scaled(PxScale::from(size));
    let mut w = 0.0;
    let mut prev = None;
    for c in text.chars() {
        let id = f.glyph_id(c);
        if let Some(p) = prev {
            w += f.kern(p, id);
        }
        w += f.h_advance(id);
        prev = Some(id);
    }
    w.ceil() as u32
}

/// Height in pixels of one line of text at `size` (ascent + descent).
pub fn line_height(size: f32) -> u32 {
    let f = font().as_scaled(PxScale::from(size));
    (f.ascent() - f.descent()).ceil() as u32
}

/// Draws `text` with its top-left corner at `(x, y)`, `size` pixels per em,
/// blending glyph coverage over what is there (clipped to the image).
/// Returns the drawn width in pixels.
pub fn draw_text(
    img: &mut RgbImage,
    (x, y): (i32, i32),
    size: f32,
    colour: Rgb<u8>,
    text: &str,
) -> u32 {
    let scale = PxScale::from(size);
    let f = font().as_scaled(scale);
    let baseline = y as f32 + f.ascent();
    let mut caret = x as f32;
    let mut prev = None;
    for c in text.chars() {
        let id = f.glyph_id(c);
        if let Some(p) = prev {
            caret += f.kern(p, id);
        }
        let glyph = id.with_scale_and_position(scale, point(caret, baseline));
        if let Some(outline) = font().outline_glyph(glyph) {
            let b = outline.px_bounds();
            outline.draw(|gx, gy, cov| {
                let (px, py) = (b.min.x as i64 + gx as i64, b.min.y as i64 + gy as i64);
                if px < 0 || py < 0 || px >= img.width() as i64 || py >= img.height() as i64 {
                    return;
                }
                let p = img.get_pixel_mut(px as u32, py as u32);
                let a = cov.clamp(0.0, 1.0);
                for k in 0..3 {
                    p.0[k] = (p.0[k] as f32 * (1.0 - a) + colour.0[k] as f32 * a).round() as u8;
                }
            });
        }
        caret += f.h_advance(id);
        prev = Some(id);
    }
    (caret - x as f32).ceil() as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_puts_ink_inside_its_box_and_nowhere_else() {
        let bg = Rgb([10, 10, 10]);
        let mut img = RgbImage::from_pixel(200, 40, bg);
        let size = 16.0;
        let w = draw_text(&mut img, (20, 8), size, Rgb([255, 255, 0]), "step 12");
        assert_eq!(w, text_width("step 12", size));
        let h = line_height(size);
        let mut inked = 0;
        for (x, y, p) in img.enumerate_pixels() {
            if *p != bg {
                inked += 1;
                assert!(
                    (20..=20 + w).contains(&x) && (8..=8 + h).contains(&y),
                    "ink at ({x}, {y}) outside the text box"
                );
            }
        }
        assert!(inked > 50, "only {inked} pixels inked");
    }

    /// `text` drawn at `at` on a `w x h` image whose pixels all start at `bg`.
    fn drawn(w: u32, h: u32, bg: Rgb<u8>, at: (i32, i32), text: &str) -> RgbImage {
        let mut img = RgbImage::from_pixel(w, h, bg);
        draw_text(&mut img, at, 20.0, Rgb([255, 255, 255]), text);
        img
    }

    #[test]
    fn text_is_clipped_at_the_border() {
        // Text running off each edge of a 10x10 image draws the part of it
        // that falls inside: the pixels of the matching 10x10 window of the
        // same text drawn whole on a large image (within 1 per channel: the
        // shifted caret rounds differently in the last bits).
        let bg = Rgb([0, 0, 0]);
        for (at, text) in [((-30, -5), "clipped text"), ((4, -6), "off the edge")] {
            let (ox, oy) = (40, 20);
            let small = drawn(10, 10, bg, at, text);
            let large = drawn(300, 60, bg, (at.0 + ox, at.1 + oy), text);
            let window = image::imageops::crop_imm(&large, ox as u32, oy as u32, 10, 10).to_image();
            assert!(
                small.pixels().any(|p| *p != bg),
                "{text:?} at {at:?} leaves the image blank"
            );
            for ((x, y, p), q) in small.enumerate_pixels().zip(window.pixels()) {
                assert!(
                    p.0.iter().zip(q.0).all(|(a, b)| a.abs_diff(b) <= 1),
                    "{text:?} at {at:?}: pixel ({x}, {y}) is {p:?}, drawn whole {q:?}"
                );
            }
        }
    }
}
