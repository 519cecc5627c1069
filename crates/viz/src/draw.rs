//! Small raster primitives on `image::RgbImage` (lines, discs, rectangles),
//! clipped to the image.

use image::{Rgb, RgbImage};

/// Sets a pixel if it lies inside the image.
pub fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

/// Filled axis-aligned rectangle between two corners (any order).
pub fn rect(img: &mut RgbImage, (x0, y0): (f32, f32), (x1, y1): (f32, f32), c: Rgb<u8>) {
    let (xa, xb) = (x0.min(x1).round() as i64, x0.max(x1).round() as i64);
    let (ya, yb) = (y0.min(y1).round() as i64, y0.max(y1).round() as i64);
    // Only the visible part is visited: a rectangle far larger than the
    // image costs no more than the image.
    let (w, h) = (img.width() as i64, img.height() as i64);
    for y in ya.max(0)..yb.max(ya + 1).min(h) {
        for x in xa.max(0)..xb.max(xa + 1).min(w) {
            put(img, x, y, c);
        }
    }
}

/// Line of the given thickness (pixels) from `a` to `b`.
pub fn line(img: &mut RgbImage, a: (f32, f32), b: (f32, f32), thickness: f32, c: Rgb<u8>) {
    let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
    let n = (len * 2.0).ceil().max(1.0) as usize;
    for k in 0..=n {
        let t = k as f32 / n as f32;
        disc(
            img,
            (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t),
            thickness / 2.0,
            c,
        );
    }
}

/// Filled disc.
pub fn disc(img: &mut RgbImage, centre: (f32, f32), radius: f32, c: Rgb<u8>) {
    let r = radius.max(0.5);
    let (cx, cy) = centre;
    for y in (cy - r).floor() as i64..=(cy + r).ceil() as i64 {
        for x in (cx - r).floor() as i64..=(cx + r).ceil() as i64 {
            let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
            if dx * dx + dy * dy <= r * r {
                put(img, x, y, c);
            }
        }
    }
}

/// Polyline through `points`; dashed draws every other segment of `dash` pixels.
pub fn polyline(
    img: &mut RgbImage,
    points: &[(f32, f32)],
    thickness: f32,
    c: Rgb<u8>,
    dash: Option<f32>,
) {
    let mut travelled = 0.0;
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        match dash {
            None => line(img, a, b, thickness, c),
            Some(d) => {
                let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
                let mut s = 0.0;
                while s < len {
                    let e = (s + d).min(len);
                    if ((travelled + s) / d) as i64 % 2 == 0 {
                        let p = |t: f32| (a.0 + (b.0 - a.0) * t / len, a.1 + (b.1 - a.1) * t / len);
                        line(img, p(s), p(e), thickness, c);
                    }
                    s = e;
                }
                travelled += len;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_are_clipped_and_drawn() {
        let mut img = RgbImage::new(10, 10);
        let red = Rgb([255, 0, 0]);
        line(&mut img, (-5.0, 5.0), (20.0, 5.0), 1.0, red);
        assert_eq!(*img.get_pixel(0, 5), red);
        assert_eq!(*img.get_pixel(9, 5), red);
        assert_eq!(*img.get_pixel(5, 0), Rgb([0, 0, 0]));
        disc(&mut img, (2.0, 2.0), 1.5, red);
        assert_eq!(*img.get_pixel(2, 2), red);
        rect(&mut img, (7.0, 7.0), (9.0, 9.0), red);
        assert_eq!(*img.get_pixel(8, 8), red);
        assert_eq!(*img.get_pixel(9, 9), Rgb([0, 0, 0]));
    }

    #[test]
    fn a_rectangle_far_larger_than_the_image_costs_only_the_image() {
        // A 4e9 m box at 4 px/m made `preview` visit 1.7e10 pixels (issue 18).
        let mut img = RgbImage::new(10, 10);
        let red = Rgb([255, 0, 0]);
        let start = std::time::Instant::now();
        rect(&mut img, (-1.7e10, 2.0), (1.7e10, 3.0), red);
        assert!(start.elapsed() < std::time::Duration::from_secs(1));
        assert_eq!(*img.get_pixel(0, 2), red);
        assert_eq!(*img.get_pixel(9, 2), red);
        assert_eq!(*img.get_pixel(5, 3), Rgb([0, 0, 0]));
    }
}
