//! `preview`: the drone's depth, scene and segmentation images side by side
//! above the top-down map.

use crate::images::{depth_to_rgb, scene_to_rgb, segmentation_to_rgb};
use crate::map::{draw_map, MapView};
use image::imageops::{overlay, resize, FilterType};
use image::{Rgb, RgbImage};
use skyfollow_sim::Frame;

/// Depth shown white at and beyond this distance, metres.
pub const PREVIEW_DEPTH_MAX: f32 = 20.0;
const GAP: u32 = 6;
const BACKGROUND: Rgb<u8> = Rgb([40, 40, 46]);

/// One picture of `frame`'s images (each the frame's size scaled up to
/// `panel` pixels wide) over the map of `view`. Missing images are left out.
pub fn preview(frame: &Frame, view: &MapView, panel: u32) -> RgbImage {
    let mut panels = Vec::new();
    if let Some(d) = &frame.depth_perspective {
        panels.push(depth_to_rgb(d, PREVIEW_DEPTH_MAX));
    }
    if let Some(s) = &frame.scene {
        panels.push(scene_to_rgb(s));
    }
    if let Some(s) = &frame.segmentation {
        panels.push(segmentation_to_rgb(s, frame.person_id));
    }
    let panels: Vec<RgbImage> = panels
        .into_iter()
        .map(|p| {
            let h = (panel as f32 * p.height() as f32 / p.width() as f32)
                .round()
                .max(1.0) as u32;
            resize(&p, panel, h, FilterType::Nearest)
        })
        .collect();
    let row_w = panels
        .iter()
        .map(|p| p.width() + GAP)
        .sum::<u32>()
        .saturating_sub(GAP)
        .max(panel);
    let row_h = panels.iter().map(|p| p.height()).max().unwrap_or(0);
    // The map as wide as the row of images.
    let w = view.world;
    let px_per_m = (row_w as f32 / (w.size.x + 1.2)).max(4.0);
    let map = draw_map(view, px_per_m);
    let width = row_w.max(map.width()) + 2 * GAP;
    let height = row_h + map.height() + 3 * GAP;
    let mut img = RgbImage::from_pixel(width, height, BACKGROUND);
    let mut x = GAP;
    for p in &panels {
        overlay(&mut img, p, x as i64, GAP as i64);
        x += p.width() + GAP;
    }
    overlay(&mut img, &map, GAP as i64, (row_h + 2 * GAP) as i64);
    img
}
