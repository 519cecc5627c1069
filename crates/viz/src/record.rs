//! Recordings of one episode as an animated GIF, like the article's
//! Figures 10 and 11: per step, the drone's first-person depth view (grey,
//! near dark) with the detected box drawn on it, next to the top-down map
//! with the drone's and the person's trails, and the step, reward, return,
//! action and detection status printed on the frame.
//!
//! The caller keeps one [`StepRecord`] per step (small: the depth image is
//! the camera's, e.g. 84x84) and passes a map closure; [`write_gif`] renders
//! and encodes the frames one at a time, so a 600-step episode never holds
//! 600 pictures in memory. [`world_map`] is the usual closure.
//!
//! The GIF has one global palette (built from sample frames spread over the
//! episode) and stores only the rectangle of pixels that changed since the
//! previous frame, the rest transparent: the map barely changes between
//! steps, so files stay small (a few MB for 600 steps).

use crate::draw::line;
use crate::images::depth_to_rgb;
use crate::map::{draw_map, MapView};
use crate::text::{draw_text, line_height, text_width};
use glam::Vec3;
use image::imageops::{overlay, resize, FilterType};
use image::{Rgb, RgbImage};
use skyfollow_sim::{CameraSpec, Image, Pose, VelocityCommand, World};
use std::borrow::Cow;
use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// What a recording keeps of one step (or of the reset, `action: None`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepRecord {
    /// Steps taken in the episode (0 at reset).
    pub step: usize,
    /// The depth-perspective image the agent saw, metres, one channel.
    pub depth: Image<f32>,
    /// The detected box, `[x_min, y_min, x_max, y_max]` normalised to the
    /// image; `None`: the person is lost.
    pub bbox: Option<[f32; 4]>,
    pub drone: Pose,
    /// The person's ground-truth pose, when the backend knows it.
    pub person: Option<Pose>,
    /// Reward of this step (0 at reset).
    pub reward: f32,
    /// Sum of rewards so far, this step's included.
    pub episode_return: f32,
    /// The action taken on this step, `None` at reset.
    pub action: Option<usize>,
    /// A short name of the action, see [`action_label`].
    pub action_label: String,
    pub collided: bool,
}

/// How frames look and how fast the GIF plays.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordStyle {
    /// Depth shown white at and beyond this distance, metres (the follow
    /// task's `d_max`, so the picture is what the agent's input shows).
    pub depth_max: f32,
    /// Integer (nearest-neighbour) upscale of the depth view: 84 px x 3 =
    /// 252 px reads well without blurring the agent's pixels.
    pub depth_scale: u32,
    /// Printed above everything, e.g. `"servo · hallway · seed 3"`; empty:
    /// no title line.
    pub title: String,
    /// GIF frame delay in hundredths of a second; 25 plays a 0.25 s control
    /// period in real time.
    pub delay_cs: u16,
}

impl Default for RecordStyle {
    fn default() -> Self {
        Self {
            depth_max: 20.0,
            depth_scale: 3,
            title: String::new(),
            delay_cs: 25,
        }
    }
}

/// Why a recording could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("nothing to record: {0}")]
    Empty(&'static str),
    #[error("step {step}: the depth image is {width}x{height} with {channels} channels; a recording needs a non-empty one-channel image")]
    BadDepth {
        step: usize,
        width: usize,
        height: usize,
        channels: usize,
    },
    #[error("record style: {0}")]
    BadStyle(String),
    #[error("frame {index} is {got:?} pixels but the recording is {expected:?} (the map must keep its size)")]
    FrameSize {
        index: usize,
        expected: (u32, u32),
        got: (u32, u32),
    },
    #[error("a {0:?} frame is too large for a GIF (65535 pixels a side at most)")]
    TooLarge((u32, u32)),
    #[error("writing {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("encoding {path}: {source}")]
    Gif {
        path: PathBuf,
        source: gif::EncodingError,
    },
}

/// What [`write_gif`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GifStats {
    pub path: PathBuf,
    pub frames: usize,
    pub width: u32,
    pub height: u32,
    /// File size.
    pub bytes: u64,
}

/// A short name for a velocity command, as printed on frames: `"fwd 2.0"`,
/// `"fwd 1.0 left 30"`, `"fwd 0.25 right 60"`, `"fwd 1.0 up"`, `"hover"`.
/// Yaw in degrees per second (positive turns right), vertical by sign (NED:
/// positive is down).
pub fn action_label(c: &VelocityCommand) -> String {
    let mut parts = Vec::new();
    if c.forward != 0.0 {
        let digits = if (c.forward * 10.0).fract().abs() > 1e-4 {
            2
        } else {
            1
        };
        parts.push(format!("fwd {:.*}", digits, c.forward));
    }
    let yaw = c.yaw_rate.to_degrees();
    if yaw.abs() >= 0.5 {
        let side = if yaw > 0.0 { "right" } else { "left" };
        parts.push(format!("{side} {:.0}", yaw.abs()));
    }
    if c.vertical != 0.0 {
        parts.push(if c.vertical < 0.0 { "up" } else { "down" }.to_string());
    }
    if parts.is_empty() {
        "hover".into()
    } else {
        parts.join(" ")
    }
}

const BACKGROUND: Rgb<u8> = Rgb([28, 28, 32]);
const TEXT: Rgb<u8> = Rgb([235, 235, 235]);
const DIM: Rgb<u8> = Rgb([160, 160, 170]);
const BOX: Rgb<u8> = Rgb([60, 255, 60]);
const DETECTED: Rgb<u8> = Rgb([90, 230, 90]);
const LOST: Rgb<u8> = Rgb([255, 170, 40]);
const COLLIDED: Rgb<u8> = Rgb([255, 60, 60]);
const GAP: u32 = 8;
const FONT: f32 = 15.0;
const TITLE_FONT: f32 = 17.0;
/// The widest printed line the layout makes room for.
const INFO_WIDEST: &str = "action 0: fwd 0.25 right 60";

/// The depth view, upscaled, with the detected box (bright green outline)
/// and a faint cross at the image centre (where the reward wants the box);
/// framed red on a collision.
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

/// Renders `records` (one episode, in order) and writes them to `path` as a
/// looping GIF. `map` gets the records up to and including the frame's
/// step and draws the map for it (same size every time).
pub fn write_gif(
    path: &Path,
    records: &[StepRecord],
    style: &RecordStyle,
    mut map: impl FnMut(&[StepRecord]) -> RgbImage,
) -> Result<GifStats, RecordError> {
    if records.is_empty() {
        return Err(RecordError::Empty("no step records"));
    }
    let mut frame = |i: usize| render_frame(&records[i], &map(&records[..=i]), style);
    // Palette samples spread over the episode, first and last included.
    let n = records.len();
    let k = n.min(8);
    let mut picks: Vec<usize> = (0..k)
        .map(|j| if k == 1 { 0 } else { j * (n - 1) / (k - 1) })
        .collect();
    picks.dedup();
    let samples = picks
        .iter()
        .map(|&i| frame(i))
        .collect::<Result<Vec<_>, _>>()?;
    let mut gif = GifWriter::create(path, &samples, style.delay_cs)?;
    drop(samples);
    for i in 0..n {
        gif.push(&frame(i)?)?;
    }
    gif.finish()
}

/// A streaming GIF encoder with one global palette and frame differencing.
pub struct GifWriter {
    path: PathBuf,
    encoder: gif::Encoder<BufWriter<File>>,
    palette: Palette,
    size: (u32, u32),
    delay_cs: u16,
    prev: Option<RgbImage>,
    frames: usize,
}

/// Index of the transparent entry: "as in the previous frame".
const TRANSPARENT: u8 = 255;

impl GifWriter {
    /// Opens `path` for frames of the size of `samples[0]`; the global
    /// palette is built from `samples`, which should represent the whole
    /// recording (colours that only appear later get the nearest entry).
    pub fn create(path: &Path, samples: &[RgbImage], delay_cs: u16) -> Result<Self, RecordError> {
        let first = samples
            .first()
            .ok_or(RecordError::Empty("no palette samples"))?;
        let size = first.dimensions();
        if size.0 == 0 || size.1 == 0 || size.0 > u16::MAX as u32 || size.1 > u16::MAX as u32 {
            return Err(RecordError::TooLarge(size));
        }
        if let Some((index, s)) = samples
            .iter()
            .enumerate()
            .find(|(_, s)| s.dimensions() != size)
        {
            return Err(RecordError::FrameSize {
                index,
                expected: size,
                got: s.dimensions(),
            });
        }
        let palette = Palette::from_samples(samples);
        let file = File::create(path).map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let gif_err = |source| RecordError::Gif {
            path: path.to_path_buf(),
            source,
        };
        let mut encoder = gif::Encoder::new(
            BufWriter::new(file),
            size.0 as u16,
            size.1 as u16,
            &palette.table(),
        )
        .map_err(gif_err)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
        Ok(Self {
            path: path.to_path_buf(),
            encoder,
            palette,
            size,
            delay_cs,
            prev: None,
            frames: 0,
        })
    }

    /// Appends a frame (the size given at `create`).
    pub fn push(&mut self, img: &RgbImage) -> Result<(), RecordError> {
        if img.dimensions() != self.size {
            return Err(RecordError::FrameSize {
                index: self.frames,
                expected: self.size,
                got: img.dimensions(),
            });
        }
        let (w, h) = self.size;
        // The rectangle that changed; all of it for the first frame.
        let (x0, y0, x1, y1) = match &self.prev {
            None => (0, 0, w - 1, h - 1),
            Some(prev) => {
                let mut r = (u32::MAX, u32::MAX, 0, 0);
                for (x, y, p) in img.enumerate_pixels() {
                    if prev.get_pixel(x, y) != p {
                        r = (r.0.min(x), r.1.min(y), r.2.max(x), r.3.max(y));
                    }
                }
                if r.0 == u32::MAX {
                    (0, 0, 0, 0) // nothing changed: one transparent pixel
                } else {
                    r
                }
            }
        };
        let (fw, fh) = (x1 - x0 + 1, y1 - y0 + 1);
        let mut buf = Vec::with_capacity((fw * fh) as usize);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let p = img.get_pixel(x, y);
                let same = self
                    .prev
                    .as_ref()
                    .is_some_and(|prev| prev.get_pixel(x, y) == p);
                buf.push(if same {
                    TRANSPARENT
                } else {
                    self.palette.index(p.0)
                });
            }
        }
        let frame = gif::Frame {
            delay: self.delay_cs,
            dispose: gif::DisposalMethod::Keep,
            transparent: Some(TRANSPARENT),
            left: x0 as u16,
            top: y0 as u16,
            width: fw as u16,
            height: fh as u16,
            buffer: Cow::Owned(buf),
            ..gif::Frame::default()
        };
        self.encoder
            .write_frame(&frame)
            .map_err(|source| RecordError::Gif {
                path: self.path.clone(),
                source,
            })?;
        self.prev = Some(img.clone());
        self.frames += 1;
        Ok(())
    }

    /// Ends the file; says what was written.
    pub fn finish(self) -> Result<GifStats, RecordError> {
        if self.frames == 0 {
            return Err(RecordError::Empty("no frames were pushed"));
        }
        let path = self.path;
        let mut w = self
            .encoder
            .into_inner()
            .map_err(|source| RecordError::Gif {
                path: path.clone(),
                source,
            })?;
        std::io::Write::flush(&mut w).map_err(|source| RecordError::Io {
            path: path.clone(),
            source,
        })?;
        drop(w);
        let bytes = std::fs::metadata(&path)
            .map_err(|source| RecordError::Io {
                path: path.clone(),
                source,
            })?
            .len();
        Ok(GifStats {
            path,
            frames: self.frames,
            width: self.size.0,
            height: self.size.1,
            bytes,
        })
    }
}

/// Up to 255 colours (index 255 is transparent). Exact when the samples
/// have that few colours, else NeuQuant's; colours not in the table map to
/// the nearest entry, cached.
struct Palette {
    colours: Vec<[u8; 3]>,
    quant: Option<color_quant::NeuQuant>,
    cache: HashMap<[u8; 3], u8>,
}

impl Palette {
    fn from_samples(samples: &[RgbImage]) -> Self {
        let mut cache: HashMap<[u8; 3], u8> = HashMap::new();
        let mut colours = Vec::new();
        'count: for s in samples {
            for p in s.pixels() {
                if let std::collections::hash_map::Entry::Vacant(e) = cache.entry(p.0) {
                    if colours.len() == TRANSPARENT as usize {
                        colours.clear();
                        break 'count;
                    }
                    e.insert(colours.len() as u8);
                    colours.push(p.0);
                }
            }
        }
        if !colours.is_empty() {
            return Self {
                colours,
                quant: None,
                cache,
            };
        }
        let rgba: Vec<u8> = samples
            .iter()
            .flat_map(|s| s.pixels().flat_map(|p| [p.0[0], p.0[1], p.0[2], 255]))
            .collect();
        let q = color_quant::NeuQuant::new(10, TRANSPARENT as usize, &rgba);
        let colours = q
            .color_map_rgb()
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        Self {
            colours,
            quant: Some(q),
            cache: HashMap::new(),
        }
    }

    /// The 256-entry RGB table the GIF header carries.
    fn table(&self) -> Vec<u8> {
        let mut t: Vec<u8> = self.colours.iter().flatten().copied().collect();
        t.resize(256 * 3, 0);
        t
    }

    fn index(&mut self, c: [u8; 3]) -> u8 {
        if let Some(&i) = self.cache.get(&c) {
            return i;
        }
        let i = match &self.quant {
            Some(q) => q.index_of(&[c[0], c[1], c[2], 255]) as u8,
            None => {
                let d = |p: &[u8; 3]| {
                    (0..3)
                        .map(|k| (p[k] as i32 - c[k] as i32).pow(2))
                        .sum::<i32>()
                };
                (0..self.colours.len())
                    .min_by_key(|&i| d(&self.colours[i]))
                    .unwrap_or(0) as u8
            }
        };
        self.cache.insert(c, i);
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let path =
            std::env::temp_dir().join(format!("skyfollow-viz-rec-{}.gif", std::process::id()));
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
}
