//! The network's input: the scene image resized to the graph's input size and
//! scaled to `[-1, 1]`, exactly as the frozen graph's own `Preprocessor` did
//! when the model was trained.
//!
//! The resize is hand-written on purpose: the graph used TensorFlow 1's
//! `ResizeBilinear` with `align_corners = false` and
//! `half_pixel_centers = false` (source coordinate `dst * in / out`, no
//! anti-aliasing), and general-purpose resizers (the `image` crate's filters,
//! `fast_image_resize`) use pixel-centre sampling with filter support scaled
//! on downsampling, which gives the network different inputs than it was
//! trained on.

use skyfollow_sim::Image;

/// For each output coordinate, the two source indices and the weight of the
/// second, in TensorFlow 1's legacy bilinear convention.
fn taps(out_len: usize, in_len: usize) -> Vec<(usize, usize, f32)> {
    let scale = in_len as f32 / out_len as f32;
    (0..out_len)
        .map(|o| {
            let src = o as f32 * scale;
            let lo = (src.floor() as usize).min(in_len - 1);
            let hi = (lo + 1).min(in_len - 1);
            (lo, hi, src - lo as f32)
        })
        .collect()
}

/// Writes `image` (RGB, or RGBA whose alpha is ignored) resized to
/// `width x height` and scaled as `x * 2 / 255 - 1` into `out`, as
/// `[height, width, 3]` row-major f32 (NHWC without the batch axis).
pub fn preprocess_into(
    image: &Image<u8>,
    width: usize,
    height: usize,
    out: &mut Vec<f32>,
) -> Result<(), String> {
    if image.width == 0 || image.height == 0 {
        return Err(format!(
            "the image is {}x{}: expected a non-empty image",
            image.width, image.height
        ));
    }
    if image.channels != 3 && image.channels != 4 {
        return Err(format!(
            "the image has {} channels: expected RGB (3) or RGBA (4)",
            image.channels
        ));
    }
    if image.data.len() != image.width * image.height * image.channels {
        return Err(format!(
            "the image claims {}x{}x{} but holds {} values",
            image.width,
            image.height,
            image.channels,
            image.data.len()
        ));
    }
    let xs = taps(width, image.width);
    let ys = taps(height, image.height);
    let ch = image.channels;
    let row_len = image.width * ch;
    out.clear();
    out.reserve(width * height * 3);
    for &(y0, y1, wy) in &ys {
        let r0 = &image.data[y0 * row_len..(y0 + 1) * row_len];
        let r1 = &image.data[y1 * row_len..(y1 + 1) * row_len];
        for &(x0, x1, wx) in &xs {
            for c in 0..3 {
                let top = r0[x0 * ch + c] as f32 * (1.0 - wx) + r0[x1 * ch + c] as f32 * wx;
                let bottom = r1[x0 * ch + c] as f32 * (1.0 - wx) + r1[x1 * ch + c] as f32 * wx;
                let v = top * (1.0 - wy) + bottom * wy;
                out.push(v * (2.0 / 255.0) - 1.0);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(
        width: usize,
        height: usize,
        channels: usize,
        f: impl Fn(usize, usize, usize) -> u8,
    ) -> Image<u8> {
        let mut img = Image::new(width, height, channels);
        for y in 0..height {
            for x in 0..width {
                for c in 0..channels {
                    img.data[(y * width + x) * channels + c] = f(x, y, c);
                }
            }
        }
        img
    }

    /// The first channel of each pixel of `out`, back in 0..=255.
    fn first_channel(out: &[f32]) -> Vec<f32> {
        out.iter()
            .step_by(3)
            .map(|v| ((v + 1.0) * 127.5).round())
            .collect()
    }

    #[test]
    fn same_size_only_rescales_to_minus_one_one() {
        let img = image(3, 2, 3, |x, y, c| [0, 255, 51][(x + y + c) % 3]);
        let mut out = Vec::new();
        preprocess_into(&img, 3, 2, &mut out).unwrap();
        let want: Vec<f32> = img
            .data
            .iter()
            .map(|&v| v as f32 * 2.0 / 255.0 - 1.0)
            .collect();
        assert_eq!(out.len(), 18);
        for (a, b) in out.iter().zip(&want) {
            assert!((a - b).abs() < 1e-6);
        }
        assert!((out[0] + 1.0).abs() < 1e-6 && (out[1] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn halving_samples_the_top_left_pixels_as_tensorflow_1_does() {
        // Legacy convention: output pixel o reads source 2*o exactly, so a
        // 2x downscale picks even pixels instead of averaging 2x2 blocks.
        let img = image(4, 4, 3, |x, y, _| (10 * x + 50 * y) as u8);
        let mut out = Vec::new();
        preprocess_into(&img, 2, 2, &mut out).unwrap();
        let got = first_channel(&out);
        assert_eq!(got, vec![0.0, 20.0, 100.0, 120.0]);
    }

    #[test]
    fn upscaling_interpolates_and_clamps_at_the_last_pixel() {
        let img = image(2, 1, 4, |x, _, c| if c == 3 { 7 } else { [0, 200][x] });
        let mut out = Vec::new();
        preprocess_into(&img, 4, 1, &mut out).unwrap();
        // Source coordinates 0, 0.5, 1, 1.5 (clamped to pixel 1): alpha ignored.
        let got = first_channel(&out);
        assert_eq!(got, vec![0.0, 100.0, 200.0, 200.0]);
        assert_eq!(out.len(), 12);
    }

    #[test]
    fn bad_images_are_rejected_with_what_was_expected() {
        let mut out = Vec::new();
        let grey = Image::<u8>::new(4, 4, 1);
        assert!(preprocess_into(&grey, 2, 2, &mut out)
            .unwrap_err()
            .contains("1 channels"));
        let empty = Image::<u8>::new(0, 4, 3);
        assert!(preprocess_into(&empty, 2, 2, &mut out)
            .unwrap_err()
            .contains("0x4"));
    }
}
