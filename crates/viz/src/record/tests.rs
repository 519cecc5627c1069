use super::frame::{BOX, GAP, TITLE_FONT};
use super::*;
use crate::text::line_height;
use glam::Vec3;
use image::Rgb;
use std::fs::File;

/// A synthetic step: a depth ramp with a near blob, a box on the blob.
fn record(step: usize) -> StepRecord {
    let (w, h) = (84, 84);
    let mut depth = Image::<f32>::new(w, h, 1);
    for y in 0..h {
        for x in 0..w {
            let blob = (x as i32 - 30 - step as i32 * 2).abs() < 6 && (20..70).contains(&y);
            depth.data[y * w + x] = if blob {
                3.0
            } else {
                4.0 + 16.0 * y as f32 / h as f32
            };
        }
    }
    let bx = (24.0 + step as f32 * 2.0) / w as f32;
    StepRecord {
        step,
        depth,
        bbox: (step != 2).then_some([bx, 20.0 / 84.0, bx + 12.0 / 84.0, 70.0 / 84.0]),
        scene: None,
        drone: Pose {
            position: Vec3::new(1.0 + step as f32 * 0.3, 1.5, -1.5),
            ..Pose::default()
        },
        person: None,
        reward: 0.5,
        episode_return: 0.5 * step as f32,
        action: (step > 0).then_some(1),
        action_label: "fwd 2.0".into(),
        collided: false,
    }
}

fn plain_map(_: &[StepRecord]) -> RgbImage {
    RgbImage::from_pixel(200, 150, Rgb([200, 190, 170]))
}

#[test]
fn a_recording_decodes_back_with_every_frame_at_its_size() {
    let path = std::env::temp_dir().join(format!("skyfollow-viz-rec-{}.gif", std::process::id()));
    let records: Vec<StepRecord> = (0..5).map(record).collect();
    let style = RecordStyle::default();
    let stats = write_gif(&path, &records, &style, plain_map).unwrap();
    assert_eq!(stats.frames, 5);
    let want = render_frame(&records[4], &plain_map(&records), &style).unwrap();
    assert_eq!((stats.width, stats.height), want.dimensions());

    use image::AnimationDecoder;
    let file = std::io::BufReader::new(File::open(&path).unwrap());
    let frames = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert_eq!(frames.len(), 5);
    for f in &frames {
        assert_eq!(f.buffer().dimensions(), want.dimensions());
    }
    // The last decoded frame (composited from differences) is the
    // rendering, up to palette quantisation.
    let last = image::DynamicImage::ImageRgba8(frames[4].buffer().clone()).to_rgb8();
    let err: u64 = last
        .as_raw()
        .iter()
        .zip(want.as_raw())
        .map(|(a, b)| (*a as i64 - *b as i64).unsigned_abs())
        .sum();
    let mean = err as f64 / want.as_raw().len() as f64;
    assert!(mean < 2.0, "mean error {mean} per channel");
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn the_frame_shows_the_box_the_text_and_the_map() {
    let style = RecordStyle {
        title: "synthetic".into(),
        ..RecordStyle::default()
    };
    let map = plain_map(&[]);
    let rec = record(1);
    let img = render_frame(&rec, &map, &style).unwrap();
    let px = |p: Rgb<u8>| img.pixels().filter(|q| **q == p).count();
    assert!(px(BOX) > 100, "the box outline is missing");
    assert!(px(map.get_pixel(0, 0).to_owned()) >= (200 * 150) as usize);
    // Status text (anti-aliased) below the depth view, in its colour.
    let below = GAP + line_height(TITLE_FONT) + GAP + 252;
    let tinted = |img: &RgbImage, like: fn(&[u8; 3]) -> bool| {
        img.enumerate_pixels()
            .filter(|(_, y, p)| *y > below && like(&p.0))
            .count()
    };
    let greenish = |p: &[u8; 3]| {
        let [r, g, b] = p.map(i32::from);
        g > r + 60 && g > b + 60
    };
    let orange = |p: &[u8; 3]| {
        let [r, g, b] = p.map(i32::from);
        r > b + 100 && g > b + 40
    };
    assert!(tinted(&img, greenish) > 20, "'person detected' is missing");
    assert_eq!(tinted(&img, orange), 0);
    let lost = render_frame(&record(2), &map, &style).unwrap();
    assert_eq!(lost.pixels().filter(|q| **q == BOX).count(), 0);
    assert!(tinted(&lost, orange) > 20, "'person lost' is missing");
}

#[test]
fn a_scene_image_is_drawn_beside_the_depth_view_with_the_box() {
    let style = RecordStyle::default();
    let map = plain_map(&[]);
    let plain = render_frame(&record(1), &map, &style).unwrap();
    let mut rec = record(1);
    let sky = Rgb([120, 160, 230]);
    // 300x300, as SSDLite reads it: scaled to the depth view's 252 px.
    rec.scene = Some(RgbImage::from_pixel(300, 300, sky));
    let img = render_frame(&rec, &map, &style).unwrap();
    assert_eq!(img.width(), plain.width() + GAP + 252);
    let count = |img: &RgbImage, p: Rgb<u8>| img.pixels().filter(|q| **q == p).count();
    assert!(count(&img, sky) > 200 * 200, "the scene is missing");
    // The box outline, once on each view.
    let boxes = count(&plain, BOX);
    assert!(
        count(&img, BOX) >= 2 * boxes - boxes / 10,
        "{} {boxes}",
        count(&img, BOX)
    );
}

#[test]
fn wide_maps_go_under_the_depth_view() {
    let style = RecordStyle::default();
    let wide = RgbImage::from_pixel(800, 90, Rgb([1, 2, 3]));
    let img = render_frame(&record(0), &wide, &style).unwrap();
    assert!(img.width() >= 800 + 2 * GAP && img.height() >= 252 + 90);
    let tall = RgbImage::from_pixel(300, 300, Rgb([1, 2, 3]));
    let img = render_frame(&record(0), &tall, &style).unwrap();
    assert!(img.width() >= 252 + 300 && img.height() < 252 + 300);
}

#[test]
fn bad_inputs_are_refused_with_what_was_wrong() {
    let mut r = record(3);
    r.depth.channels = 3;
    let e = render_frame(&r, &plain_map(&[]), &RecordStyle::default()).unwrap_err();
    assert!(
        e.to_string().contains("step 3") && e.to_string().contains("3 channels"),
        "{e}"
    );
    let path = std::env::temp_dir().join("skyfollow-viz-never.gif");
    let e = write_gif(&path, &[], &RecordStyle::default(), plain_map).unwrap_err();
    assert!(matches!(e, RecordError::Empty(_)));
    let mut grow = 0;
    let e = write_gif(
        &path,
        &[record(0), record(1)],
        &RecordStyle::default(),
        |_| {
            grow += 10;
            RgbImage::new(100 + grow, 100)
        },
    )
    .unwrap_err();
    assert!(matches!(e, RecordError::FrameSize { .. }), "{e}");
}

#[test]
fn actions_get_short_labels() {
    let c = |forward, vertical, yaw_deg: f32| VelocityCommand {
        forward,
        vertical,
        yaw_rate: yaw_deg.to_radians(),
    };
    assert_eq!(action_label(&c(2.0, 0.0, 0.0)), "fwd 2.0");
    assert_eq!(action_label(&c(1.0, 0.0, -30.0)), "fwd 1.0 left 30");
    assert_eq!(action_label(&c(0.25, 0.0, 60.0)), "fwd 0.25 right 60");
    assert_eq!(action_label(&c(1.0, -0.5, 0.0)), "fwd 1.0 up");
    assert_eq!(action_label(&c(0.0, 0.5, 0.0)), "down");
    assert_eq!(action_label(&c(0.0, 0.0, 0.0)), "hover");
}
