//! Camera images (depth, scene, segmentation) as RGB pictures.

use image::{Rgb, RgbImage};
use skyfollow_sim::Image;

/// Depth as grey: near is dark, `d_max` and beyond white (as the follow task
/// normalises it).
pub fn depth_to_rgb(depth: &Image<f32>, d_max: f32) -> RgbImage {
    RgbImage::from_fn(depth.width as u32, depth.height as u32, |x, y| {
        let v = (depth.at(x as usize, y as usize, 0) / d_max).clamp(0.0, 1.0);
        let g = (v * 255.0) as u8;
        Rgb([g, g, g])
    })
}

/// RGB scene image as is.
pub fn scene_to_rgb(scene: &Image<u8>) -> RgbImage {
    RgbImage::from_fn(scene.width as u32, scene.height as u32, |x, y| {
        let (x, y) = (x as usize, y as usize);
        Rgb([scene.at(x, y, 0), scene.at(x, y, 1), scene.at(x, y, 2)])
    })
}

/// A distinct, stable colour per segmentation id (0, nothing, is black).
pub fn id_color(id: u8) -> Rgb<u8> {
    if id == 0 {
        return Rgb([0, 0, 0]);
    }
    // Golden-ratio hue steps keep neighbouring ids apart.
    let h = (id as f32 * 0.618_034).fract() * 6.0;
    let (s, v) = (0.65, 0.95);
    let i = h.floor() as i32;
    let f = h - i as f32;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    let (r, g, b) = match i {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    Rgb([(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8])
}

/// Segmentation ids as colours; `highlight` (the person) drawn in white.
pub fn segmentation_to_rgb(seg: &Image<u8>, highlight: Option<u8>) -> RgbImage {
    RgbImage::from_fn(seg.width as u32, seg.height as u32, |x, y| {
        let id = seg.at(x as usize, y as usize, 0);
        if Some(id) == highlight {
            Rgb([255, 255, 255])
        } else {
            id_color(id)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_is_grey_ramp_and_ids_differ() {
        let mut d = Image::<f32>::new(3, 1, 1);
        d.data = vec![0.0, 10.0, 50.0];
        let img = depth_to_rgb(&d, 20.0);
        assert_eq!(img.get_pixel(0, 0).0, [0, 0, 0]);
        assert_eq!(img.get_pixel(1, 0).0, [127, 127, 127]);
        assert_eq!(img.get_pixel(2, 0).0, [255, 255, 255]);
        let colours: std::collections::HashSet<_> = (1..=20u8).map(|i| id_color(i).0).collect();
        assert_eq!(colours.len(), 20);
    }
}
