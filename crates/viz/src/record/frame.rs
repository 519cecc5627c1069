//! One frame of a recording: the depth view with its box, the printed
//! step, reward, return, action and status, and the map, laid out on one
//! picture.

use super::{RecordError, RecordStyle, StepRecord};
use crate::draw::line;
use crate::images::depth_to_rgb;
use crate::map::{draw_map, MapView};
use crate::text::{draw_text, line_height, text_width};
use glam::Vec3;
use image::imageops::{overlay, resize, FilterType};
use image::{Rgb, RgbImage};
use skyfollow_sim::{CameraSpec, World};

const BACKGROUND: Rgb<u8> = Rgb([28, 28, 32]);
const TEXT: Rgb<u8> = Rgb([235, 235, 235]);
const DIM: Rgb<u8> = Rgb([160, 160, 170]);
pub(super) const BOX: Rgb<u8> = Rgb([60, 255, 60]);
const DETECTED: Rgb<u8> = Rgb([90, 230, 90]);
const LOST: Rgb<u8> = Rgb([255, 170, 40]);
const COLLIDED: Rgb<u8> = Rgb([255, 60, 60]);
pub(super) const GAP: u32 = 8;
const FONT: f32 = 15.0;
pub(super) const TITLE_FONT: f32 = 17.0;
/// The widest printed line the layout makes room for.
const INFO_WIDEST: &str = "action 0: fwd 0.25 right 60";

/// The depth view, upscaled, with the detected box (bright green outline)
/// and a faint cross at the image centre (where the reward wants the box);
/// framed red on a collision; beside it the Scene image the detector read,
/// when the record has one.
fn depth_panel(rec: &StepRecord, style: &RecordStyle) -> RgbImage {
    let small = depth_to_rgb(&rec.depth, style.depth_max);
    let (w, h) = (
        small.width() * style.depth_scale,
        small.height() * style.depth_scale,
    );
    let mut img = resize(&small, w, h, FilterType::Nearest);
    let (wf, hf) = (w as f32, h as f32);
    let cross = Rgb([110, 150, 255]);
    let arm = wf.min(hf) * 0.04;
    line(
        &mut img,
        (wf / 2.0 - arm, hf / 2.0),
        (wf / 2.0 + arm, hf / 2.0),
        1.0,
        cross,
    );
    line(
        &mut img,
        (wf / 2.0, hf / 2.0 - arm),
        (wf / 2.0, hf / 2.0 + arm),
        1.0,
        cross,
    );
    if let Some(b) = rec.bbox {
        let (x0, y0, x1, y1) = (b[0] * wf, b[1] * hf, b[2] * wf, b[3] * hf);
        outline(&mut img, (x0, y0), (x1, y1), 2.0, BOX);
    }
    if rec.collided {
        outline(&mut img, (1.0, 1.0), (wf - 2.0, hf - 2.0), 3.0, COLLIDED);
    }
    match &rec.scene {
        Some(scene) => beside(&img, &scene_panel(scene, rec.bbox, h)),
        None => img,
    }
}

/// The Scene image the detector read, scaled to `height` (smoothly: it
/// is a picture, not the agent's pixels), with the box.
fn scene_panel(scene: &RgbImage, bbox: Option<[f32; 4]>, height: u32) -> RgbImage {
    let width = (scene.width() as u64 * height as u64 / scene.height().max(1) as u64).max(1);
    let mut img = resize(scene, width as u32, height, FilterType::Triangle);
    if let Some(b) = bbox {
        let (wf, hf) = (img.width() as f32, img.height() as f32);
        outline(
            &mut img,
            (b[0] * wf, b[1] * hf),
            (b[2] * wf, b[3] * hf),
            2.0,
            BOX,
        );
    }
    img
}

/// `a` and `b` side by side, `GAP` apart, tops aligned.
fn beside(a: &RgbImage, b: &RgbImage) -> RgbImage {
    let (w, h) = (a.width() + GAP + b.width(), a.height().max(b.height()));
    let mut img = RgbImage::from_pixel(w, h, BACKGROUND);
    overlay(&mut img, a, 0, 0);
    overlay(&mut img, b, (a.width() + GAP) as i64, 0);
    img
}

/// A rectangle's outline, `t` pixels thick, between two corners.
fn outline(img: &mut RgbImage, (x0, y0): (f32, f32), (x1, y1): (f32, f32), t: f32, c: Rgb<u8>) {
    for (a, b) in [
        ((x0, y0), (x1, y0)),
        ((x1, y0), (x1, y1)),
        ((x1, y1), (x0, y1)),
        ((x0, y1), (x0, y0)),
    ] {
        line(img, a, b, t, c);
    }
}

/// The printed lines: (text, colour).
fn info_lines(rec: &StepRecord) -> Vec<(String, Rgb<u8>)> {
    let action = match rec.action {
        Some(a) => format!("action {a}: {}", rec.action_label),
        None => "action -: reset".to_string(),
    };
    let status = if rec.collided {
        ("COLLISION".to_string(), COLLIDED)
    } else if rec.bbox.is_some() {
        ("person detected".to_string(), DETECTED)
    } else {
        ("person lost".to_string(), LOST)
    };
    vec![
        (format!("step   {}", rec.step), TEXT),
        (format!("reward {:+.3}", rec.reward), TEXT),
        (format!("return {:+.2}", rec.episode_return), TEXT),
        // NED: z grows downward, so the height above the floor is -z.
        (format!("height {:.2} m", -rec.drone.position.z), TEXT),
        (action, TEXT),
        status,
    ]
}

/// Renders one frame: the depth view with its box, the printed step,
/// reward, return, action and status, and `map` (drawn by the caller, e.g.
/// with [`world_map`]). A map more than twice as wide as tall (a hallway)
/// goes under the depth view and the text beside it; otherwise the map goes
/// right of the depth view and the text under it.
pub fn render_frame(
    rec: &StepRecord,
    map: &RgbImage,
    style: &RecordStyle,
) -> Result<RgbImage, RecordError> {
    let d = &rec.depth;
    if d.width == 0 || d.height == 0 || d.channels != 1 || d.data.len() != d.width * d.height {
        return Err(RecordError::BadDepth {
            step: rec.step,
            width: d.width,
            height: d.height,
            channels: d.channels,
        });
    }
    if style.depth_max.is_nan() || style.depth_max <= 0.0 || style.depth_scale == 0 {
        return Err(RecordError::BadStyle(format!(
            "depth_max must be > 0 and depth_scale >= 1, got {} and {}",
            style.depth_max, style.depth_scale
        )));
    }
    let depth = depth_panel(rec, style);
    let lines = info_lines(rec);
    let lh = line_height(FONT) + 3;
    // A fixed width, so every frame of a recording has the same size.
    let info_w = text_width(INFO_WIDEST, FONT);
    let info_h = lh * lines.len() as u32;
    let title_h = if style.title.is_empty() {
        0
    } else {
        line_height(TITLE_FONT) + GAP
    };

    // Positions of the depth view, the text and the map, below the title.
    let stacked = map.width() > 2 * map.height();
    let (text_at, map_at, body) = if stacked {
        let text_x = depth.width() + 2 * GAP;
        let row_h = depth.height().max(info_h);
        let w = (text_x + info_w).max(map.width());
        (
            (text_x, 0),
            (0, row_h + GAP),
            (w, row_h + GAP + map.height()),
        )
    } else {
        let col_w = depth.width().max(info_w);
        let col_h = depth.height() + GAP + info_h;
        let map_x = col_w + GAP;
        (
            (0, depth.height() + GAP),
            (map_x, 0),
            (map_x + map.width(), col_h.max(map.height())),
        )
    };
    let mut img = RgbImage::from_pixel(body.0 + 2 * GAP, body.1 + title_h + 2 * GAP, BACKGROUND);
    let (ox, oy) = (GAP, GAP + title_h);
    if !style.title.is_empty() {
        draw_text(
            &mut img,
            (GAP as i32, GAP as i32),
            TITLE_FONT,
            DIM,
            &style.title,
        );
    }
    overlay(&mut img, &depth, ox as i64, oy as i64);
    overlay(
        &mut img,
        map,
        (ox + map_at.0) as i64,
        (oy + map_at.1) as i64,
    );
    for (i, (t, c)) in lines.iter().enumerate() {
        let y = oy + text_at.1 + i as u32 * lh;
        draw_text(&mut img, ((ox + text_at.0) as i32, y as i32), FONT, *c, t);
    }
    Ok(img)
}

/// The usual map closure for [`write_gif`]: `world` from above at
/// `px_per_m`, with the drone (and `camera`'s field of view), the person,
/// and both trails up to the current step.
pub fn world_map(
    world: &World,
    camera: Option<CameraSpec>,
    px_per_m: f32,
) -> impl FnMut(&[StepRecord]) -> RgbImage + '_ {
    move |history: &[StepRecord]| {
        let drone_trail: Vec<Vec3> = history.iter().map(|r| r.drone.position).collect();
        let person_trail: Vec<Vec3> = history
            .iter()
            .filter_map(|r| r.person.map(|p| p.position))
            .collect();
        let now = history.last();
        let view = MapView {
            drone: now.map(|r| r.drone),
            person: now.and_then(|r| r.person),
            camera,
            drone_trail: &drone_trail,
            person_trail: &person_trail,
            ..MapView::new(world)
        };
        draw_map(&view, px_per_m)
    }
}
