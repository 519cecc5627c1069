//! Contact sheets: many pictures (world previews) downscaled into one grid,
//! each with a caption, for docs that show a distribution at a glance.

use crate::text::{draw_text, line_height};
use image::imageops::{overlay, resize, FilterType};
use image::{Rgb, RgbImage};

const GAP: u32 = 8;
const CAPTION: f32 = 13.0;
const BACKGROUND: Rgb<u8> = Rgb([30, 30, 34]);

/// `tiles` (caption, picture) in rows of `columns`, each picture scaled to
/// fit `tile` (width, height) pixels keeping its aspect, its caption above.
pub fn contact_sheet(tiles: &[(String, RgbImage)], columns: u32, tile: (u32, u32)) -> RgbImage {
    let columns = columns.max(1);
    let tile_width = tile.0;
    let scaled: Vec<(&str, RgbImage)> = tiles
        .iter()
        .map(|(c, img)| {
            let (w, h) = (img.width().max(1) as f32, img.height().max(1) as f32);
            let k = (tile.0 as f32 / w).min(tile.1 as f32 / h);
            let size = |v: f32| (v * k).round().max(1.0) as u32;
            (
                c.as_str(),
                resize(img, size(w), size(h), FilterType::Triangle),
            )
        })
        .collect();
    let caption_h = line_height(CAPTION) + 2;
    let rows: Vec<&[(&str, RgbImage)]> = scaled.chunks(columns as usize).collect();
    let row_heights: Vec<u32> = rows
        .iter()
        .map(|r| r.iter().map(|(_, i)| i.height()).max().unwrap_or(0) + caption_h)
        .collect();
    let width = columns * (tile_width + GAP) + GAP;
    let height = row_heights.iter().map(|h| h + GAP).sum::<u32>() + GAP;
    let mut sheet = RgbImage::from_pixel(width, height, BACKGROUND);
    let mut y = GAP;
    for (row, h) in rows.iter().zip(&row_heights) {
        for (i, (caption, img)) in row.iter().enumerate() {
            let x = GAP + i as u32 * (tile_width + GAP);
            draw_text(
                &mut sheet,
                (x as i32, y as i32),
                CAPTION,
                Rgb([230, 230, 230]),
                caption,
            );
            overlay(&mut sheet, img, x as i64, (y + caption_h) as i64);
        }
        y += h + GAP;
    }
    sheet
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_fill_a_grid_of_the_given_width() {
        let tiles: Vec<(String, RgbImage)> = (0..5)
            .map(|i| {
                (
                    format!("t{i}"),
                    RgbImage::from_pixel(200, 100, Rgb([200, 0, 0])),
                )
            })
            .collect();
        let s = contact_sheet(&tiles, 2, (100, 1000));
        assert_eq!(s.width(), 2 * 108 + 8);
        // Three rows of 50-pixel pictures with captions.
        assert!(s.height() > 3 * 50 && s.height() < 3 * 50 + 3 * 40);
        // A picture's pixel sits inside its cell, below the caption.
        assert_eq!(*s.get_pixel(8 + 50, s.height() - 8 - 10), Rgb([200, 0, 0]));
        // A tall picture fits the tile's height.
        let tall = [("t".to_string(), RgbImage::new(100, 400))];
        let s = contact_sheet(&tall, 1, (100, 200));
        assert!(s.height() < 200 + 40, "{}", s.height());
    }
}
