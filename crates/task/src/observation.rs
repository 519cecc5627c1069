//! The state encoder: depth image + detected box -> stacked u8 frames.
//!
//! Each frame is `min(d, d_max) / d_max` (near is dark, open space white),
//! area-averaged to `H x W` when the backend renders another size, with the
//! detected box filled with 1.0. Frames are quantised to u8 (`v * 255`),
//! which is what the replay buffer stores; `k` frames are stacked oldest
//! first and the stack is refilled with the first frame at each reset.
//! With `proprio` the top rows carry the drone's own state; with `target`
//! the rows under them where the person was last seen; with `scan` the
//! bottom rows what the drone remembers round it.

use crate::config::ObservationConfig;
use crate::detector::Detection;
use crate::seen::{FrameGeometry, Memory, SeenMap};
use crate::sighting::Tracker;
use glam::Vec2;
use skyfollow_sim::{Image, VehicleState};

/// One observation: `stack` frames of `height x width` u8 values, oldest
/// first; `value / 255` is the `[0, 1]` intensity the network sees.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    pub stack: usize,
    pub height: usize,
    pub width: usize,
    pub data: Vec<u8>,
}

impl Observation {
    pub fn frame_len(&self) -> usize {
        self.height * self.width
    }
    /// Frame `i` of the stack (0 = oldest).
    pub fn frame(&self, i: usize) -> &[u8] {
        let n = self.frame_len();
        &self.data[i * n..(i + 1) * n]
    }
    /// The newest frame.
    pub fn latest(&self) -> &[u8] {
        self.frame(self.stack - 1)
    }
    /// Intensities in `[0, 1]`, stack-major, as the network takes them.
    pub fn to_f32(&self) -> Vec<f32> {
        self.data.iter().map(|&v| v as f32 / 255.0).collect()
    }
}

/// The box observation space: `shape = [stack, height, width]`, values u8
/// standing for `[0, 1]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ObservationSpace {
    pub shape: [usize; 3],
}

/// Encodes frames and keeps the stack of the current episode.
pub struct StateEncoder {
    cfg: ObservationConfig,
    /// Ring of the last `stack` frames; `head` is the oldest.
    frames: Vec<Vec<u8>>,
    head: usize,
    resized: Vec<f32>,
    /// `scan`'s map of what the drone has seen this episode.
    scan: Option<Memory>,
    /// `target`'s last sighting of the person, and how its frames read.
    target: Option<(Tracker, FrameGeometry)>,
    /// Seconds between frames (the control period), for `target`'s ages.
    period: f32,
}

impl StateEncoder {
    /// An encoder for a camera of 90 degrees' horizontal field of view
    /// ([`Self::with_fov_h`] for another) and frames the task's default
    /// control period apart ([`Self::with_period`]).
    pub fn new(cfg: ObservationConfig) -> Self {
        let n = cfg.width * cfg.height;
        let geometry = FrameGeometry::of(&cfg, std::f32::consts::FRAC_PI_2);
        let scan = cfg.scan.then(|| Memory::new(geometry.clone()));
        let target = cfg.target.then(|| (Tracker::default(), geometry));
        Self {
            frames: vec![vec![0; n]; cfg.stack],
            head: 0,
            resized: vec![0.0; n],
            scan,
            target,
            period: crate::config::TaskConfig::default().control_period,
            cfg,
        }
    }

    /// The camera's horizontal field of view (radians), for `scan`'s rays
    /// and `target`'s bearings.
    pub fn with_fov_h(mut self, fov_h: f32) -> Self {
        if let Some(s) = &mut self.scan {
            s.geometry.fov_h = fov_h;
        }
        if let Some((_, g)) = &mut self.target {
            g.fov_h = fov_h;
        }
        self
    }

    /// Seconds between frames, for `target`'s ages.
    pub fn with_period(mut self, period: f32) -> Self {
        self.period = period;
        self
    }

    pub fn space(&self) -> ObservationSpace {
        ObservationSpace {
            shape: [self.cfg.stack, self.cfg.height, self.cfg.width],
        }
    }

    /// One frame from a depth-perspective image (metres) and the detection
    /// (and, with `proprio`, the drone's own state).
    pub fn encode_frame(
        &mut self,
        depth: &Image<f32>,
        detection: Option<&Detection>,
        vehicle: &VehicleState,
        out: &mut [u8],
    ) {
        let (w, h) = (self.cfg.width, self.cfg.height);
        let inv = 1.0 / self.cfg.d_max;
        let quant = |d: f32| -> u8 {
            // NaN (no return) counts as far.
            let v = if d.is_nan() {
                1.0
            } else {
                (d.max(0.0) * inv).min(1.0)
            };
            (v * 255.0 + 0.5) as u8
        };
        if depth.width == w && depth.height == h {
            for (o, &d) in out.iter_mut().zip(&depth.data) {
                *o = quant(d);
            }
        } else {
            area_resize(
                &depth.data,
                depth.width,
                depth.height,
                &mut self.resized,
                w,
                h,
            );
            for (o, &d) in out.iter_mut().zip(&self.resized) {
                *o = quant(d);
            }
        }
        if let Some(d) = detection {
            let (x0, x1) = pixel_span(d.bbox[0], d.bbox[2], w);
            let (y0, y1) = pixel_span(d.bbox[1], d.bbox[3], h);
            for y in y0..y1 {
                out[y * w + x0..y * w + x1].fill(255);
            }
        }
        if self.cfg.proprio {
            paint_proprio(vehicle, w, out);
        }
        if let Some((t, g)) = &mut self.target {
            let (eye, yaw) = (vehicle.pose.position, vehicle.pose.yaw);
            t.update(detection.map(|d| &d.bbox), g, eye, yaw, self.period);
            paint_target(t, eye, yaw, w, self.cfg.target_row(), out);
        }
        if let Some(s) = &mut self.scan {
            let (eye, yaw) = (vehicle.pose.position, vehicle.pose.yaw);
            let bbox = detection.map(|d| &d.bbox);
            s.see(out, bbox, eye, yaw, SCAN_HALF_HEIGHT);
            paint_scan(&s.map, eye, yaw, w, h, out);
        }
    }

    /// Starts an episode: the stack becomes `stack` copies of this frame.
    pub fn reset(
        &mut self,
        depth: &Image<f32>,
        detection: Option<&Detection>,
        vehicle: &VehicleState,
    ) -> Observation {
        if let Some(s) = &mut self.scan {
            s.map.reset(vehicle.pose.position.truncate());
        }
        if let Some((t, _)) = &mut self.target {
            t.reset();
        }
        let mut first = std::mem::take(&mut self.frames[0]);
        self.encode_frame(depth, detection, vehicle, &mut first);
        for f in self.frames.iter_mut().skip(1) {
            f.copy_from_slice(&first);
        }
        self.frames[0] = first;
        self.head = 0;
        self.observation()
    }

    /// Pushes the newest frame, dropping the oldest.
    pub fn push(
        &mut self,
        depth: &Image<f32>,
        detection: Option<&Detection>,
        vehicle: &VehicleState,
    ) -> Observation {
        let mut slot = std::mem::take(&mut self.frames[self.head]);
        self.encode_frame(depth, detection, vehicle, &mut slot);
        self.frames[self.head] = slot;
        self.head = (self.head + 1) % self.cfg.stack;
        self.observation()
    }

    fn observation(&self) -> Observation {
        let k = self.cfg.stack;
        let mut data = Vec::with_capacity(k * self.cfg.width * self.cfg.height);
        for i in 0..k {
            data.extend_from_slice(&self.frames[(self.head + i) % k]);
        }
        Observation {
            stack: k,
            height: self.cfg.height,
            width: self.cfg.width,
            data,
        }
    }
}

/// The rows `proprio` paints, from the top.
pub const PROPRIO_ROWS: usize = 2;

/// What `proprio` paints, each `(lo, hi)` mapped to 0..255: forward and
/// rightward body-frame velocity (m/s), vertical velocity (m/s, NED, + down),
/// yaw rate (rad/s) and height above the takeoff point (m).
pub const PROPRIO_RANGES: [(f32, f32); 5] = [
    (-2.5, 2.5),
    (-2.5, 2.5),
    (-1.5, 1.5),
    (-1.6, 1.6),
    (0.0, 4.0),
];

/// The drone's own state in the frame's top two rows, one band of
/// `width / 5` pixels per value of [`PROPRIO_RANGES`], so that a network
/// that reads images reads it too (the odometry and the altitude a real
/// drone's autopilot reports).
fn paint_proprio(v: &VehicleState, w: usize, out: &mut [u8]) {
    let (s, c) = v.pose.yaw.sin_cos();
    let vel = v.velocity;
    let values = [
        c * vel.x + s * vel.y,
        -s * vel.x + c * vel.y,
        vel.z,
        v.yaw_rate,
        -v.pose.position.z,
    ];
    let band = w / values.len();
    for (i, (x, (lo, hi))) in values.iter().zip(PROPRIO_RANGES).enumerate() {
        let q = (((x - lo) / (hi - lo)).clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
        for row in 0..PROPRIO_ROWS {
            out[row * w + i * band..row * w + (i + 1) * band].fill(q);
        }
    }
}

/// The rows `target` paints, under `proprio`'s.
pub const TARGET_ROWS: usize = 2;
/// Seconds a sighting is painted (its first row fades to black over them).
pub const TARGET_MEMORY: f32 = 8.0;
/// The distance (m) of `target`'s 255 in its second row.
pub const TARGET_RANGE: f32 = 8.0;
/// Seconds the person is taken to walk on as last seen.
const TARGET_HORIZON: f32 = 1.0;

/// Where the person was last seen, in the rows from `row`: each column a
/// bearing round the drone as `scan`'s (the centre ahead, the edges
/// behind), black but for three columns at the person's bearing (where
/// they would be had they walked on for up to a second as seen): in the
/// first row how fresh the sighting is (255 now, fading over
/// [`TARGET_MEMORY`]), in the second its distance (`/ TARGET_RANGE`).
fn paint_target(t: &Tracker, eye: glam::Vec3, yaw: f32, w: usize, row: usize, out: &mut [u8]) {
    let rows = &mut out[row * w..(row + TARGET_ROWS) * w];
    rows.fill(0);
    let Some((at, age)) = t.predicted(TARGET_HORIZON) else {
        return;
    };
    if age > TARGET_MEMORY {
        return;
    }
    let d = at - eye.truncate();
    let bearing = skyfollow_sim::drone::wrap_angle(d.y.atan2(d.x) - yaw);
    let column = ((bearing + std::f32::consts::PI) / std::f32::consts::TAU * w as f32) as isize;
    let fresh = (((1.0 - age / TARGET_MEMORY) * 255.0 + 0.5) as u8).max(1);
    let far = ((d.length() / TARGET_RANGE).clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
    for c in column - 1..=column + 1 {
        let c = c.rem_euclid(w as isize) as usize;
        rows[c] = fresh;
        rows[w + c] = far;
    }
}

/// The rows `scan` paints, from the bottom.
pub const SCAN_ROWS: usize = 2;
/// The distance (m) of `scan`'s 255; farther reads as 255 too.
pub const SCAN_RANGE: f32 = 4.0;
/// Half the height band (m) round the drone's height `scan` looks through
/// (the drone's radius).
const SCAN_HALF_HEIGHT: f32 = 0.25;

/// What the drone remembers round it, in the frame's bottom two rows: each
/// column a horizontal bearing round the drone (the centre column ahead,
/// the left and right edges behind, turning the way the image does), the
/// row above the distance to the nearest surface seen there at the
/// drone's height, the bottom row the distance to the nearest space never
/// seen (or that surface), each `distance / SCAN_RANGE` as the depth is.
fn paint_scan(map: &SeenMap, eye: glam::Vec3, yaw: f32, w: usize, h: usize, out: &mut [u8]) {
    let rows = SCAN_ROWS.min(h);
    for i in 0..w {
        let bearing =
            yaw - std::f32::consts::PI + std::f32::consts::TAU * (i as f32 + 0.5) / w as f32;
        let (s, c) = bearing.sin_cos();
        let (hit, unknown) = map.scan(eye, SCAN_HALF_HEIGHT, Vec2::new(c, s), 0.0, SCAN_RANGE);
        let q = |d: f32| ((d / SCAN_RANGE).clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
        let values = [q(hit), q(unknown)];
        for (r, v) in values.iter().rev().take(rows).enumerate() {
            out[(h - 1 - r) * w + i] = *v;
        }
    }
}

/// Pixel columns (or rows) `[start, end)` a normalised span covers, at least
/// one pixel for a non-empty box.
pub(crate) fn pixel_span(lo: f32, hi: f32, n: usize) -> (usize, usize) {
    let lo = (lo.clamp(0.0, 1.0) * n as f32).floor() as usize;
    let hi = (hi.clamp(0.0, 1.0) * n as f32).ceil() as usize;
    let lo = lo.min(n.saturating_sub(1));
    (lo, hi.max(lo + 1).min(n))
}

/// Area-averaging resize (each output pixel is the mean of the source area it
/// covers, fractional pixels weighted), the right filter for shrinking depth.
pub fn area_resize(src: &[f32], sw: usize, sh: usize, dst: &mut [f32], dw: usize, dh: usize) {
    let wx = axis_weights(sw, dw);
    let wy = axis_weights(sh, dh);
    for (oy, row_w) in wy.iter().enumerate() {
        for (ox, col_w) in wx.iter().enumerate() {
            let mut acc = 0.0f32;
            let mut wsum = 0.0f32;
            for &(sy, wy) in row_w {
                for &(sx, wx) in col_w {
                    let v = src[sy * sw + sx];
                    let v = if v.is_nan() { f32::INFINITY } else { v };
                    acc += v * wy * wx;
                    wsum += wy * wx;
                }
            }
            dst[oy * dw + ox] = acc / wsum;
        }
    }
}

/// For each output index, the source indices it covers with their overlap.
fn axis_weights(src: usize, dst: usize) -> Vec<Vec<(usize, f32)>> {
    let scale = src as f32 / dst as f32;
    (0..dst)
        .map(|o| {
            let a = o as f32 * scale;
            let b = (o + 1) as f32 * scale;
            let mut v = Vec::new();
            let mut s = a.floor() as usize;
            while (s as f32) < b && s < src {
                let w = (b.min(s as f32 + 1.0) - a.max(s as f32)).max(0.0);
                if w > 0.0 {
                    v.push((s, w));
                }
                s += 1;
            }
            v
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn depth(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> Image<f32> {
        let mut img = Image::new(w, h, 1);
        for y in 0..h {
            for x in 0..w {
                img.data[y * w + x] = f(x, y);
            }
        }
        img
    }
    fn cfg(w: usize, h: usize, k: usize) -> ObservationConfig {
        ObservationConfig {
            width: w,
            height: h,
            stack: k,
            d_max: 20.0,
            proprio: false,
            scan: false,
            target: false,
        }
    }

    #[test]
    fn depth_is_normalised_and_clipped() {
        let mut e = StateEncoder::new(cfg(4, 1, 1));
        let img = depth(4, 1, |x, _| [0.0, 10.0, 20.0, 50.0][x]);
        let o = e.reset(&img, None, &VehicleState::default());
        assert_eq!(o.data, vec![0, 128, 255, 255]);
    }

    #[test]
    fn box_region_is_white() {
        let mut e = StateEncoder::new(cfg(10, 10, 2));
        let img = depth(10, 10, |_, _| 2.0);
        let d = Detection {
            class: "person".into(),
            score: 1.0,
            bbox: [0.2, 0.3, 0.5, 0.9],
        };
        let o = e.reset(&img, Some(&d), &VehicleState::default());
        let f = o.to_f32();
        for y in 0..10 {
            for x in 0..10 {
                let inside = (2..5).contains(&x) && (3..9).contains(&y);
                let v = f[100 + y * 10 + x]; // newest frame
                if inside {
                    assert_eq!(v, 1.0, "({x},{y})");
                } else {
                    assert!((v - 0.1).abs() < 0.01, "({x},{y}) {v}");
                }
            }
        }
    }

    #[test]
    fn stack_keeps_order_and_resets_between_episodes() {
        let mut e = StateEncoder::new(cfg(1, 1, 3));
        let at = |m: f32| depth(1, 1, move |_, _| m);
        e.reset(&at(2.0), None, &VehicleState::default());
        e.push(&at(4.0), None, &VehicleState::default());
        let o = e.push(&at(6.0), None, &VehicleState::default());
        assert_eq!(o.data, vec![26, 51, 77]); // oldest first
                                              // a new episode must not see the last episode's frames
        let o = e.reset(&at(20.0), None, &VehicleState::default());
        assert_eq!(o.data, vec![255, 255, 255]);
        let o = e.push(&at(0.0), None, &VehicleState::default());
        assert_eq!(o.data, vec![255, 255, 0]);
    }

    /// `scan` remembers a wall the camera saw once: ahead at 3 m in the
    /// centre column, then behind (the edge columns) once the drone has
    /// turned round and sees open space.
    #[test]
    fn scan_remembers_a_wall_behind() {
        let (w, h) = (42, 42);
        let mut c = cfg(w, h, 1);
        c.scan = true;
        let mut e = StateEncoder::new(c);
        let focal = (w as f32 / 2.0) / (std::f32::consts::FRAC_PI_4).tan();
        // A wall 3.03 m ahead: each pixel's ray length to the plane x = 3.03.
        let wall = depth(w, h, |i, j| {
            3.03 / skyfollow_sim::camera::raycast::Rays::body_dir(w, h, focal, i, j).x
        });
        let mut v = VehicleState::default();
        v.pose.position.z = -1.5;
        let o = e.reset(&wall, None, &v);
        let metres = |o: &Observation, row: usize, col: usize| {
            o.latest()[row * w + col] as f32 / 255.0 * SCAN_RANGE
        };
        let (hit_row, unknown_row) = (h - 2, h - 1);
        assert!(
            (metres(&o, hit_row, w / 2) - 3.0).abs() < 0.15,
            "{}",
            metres(&o, hit_row, w / 2)
        );
        // Behind: nothing seen, no surface.
        assert_eq!(o.latest()[hit_row * w], 255);
        assert!(metres(&o, unknown_row, 0) < 0.5);
        // The depth rows above are the wall's.
        assert!((o.latest()[(h / 2) * w + w / 2] as f32 / 255.0 * 20.0 - 3.03).abs() < 0.1);
        v.pose.yaw = std::f32::consts::PI;
        let open = depth(w, h, |_, _| f32::NAN);
        let o = e.push(&open, None, &v);
        for col in [0, w - 1] {
            assert!(
                (metres(&o, hit_row, col) - 3.0).abs() < 0.15,
                "{col}: {}",
                metres(&o, hit_row, col)
            );
        }
        assert_eq!(o.latest()[hit_row * w + w / 2], 255);
    }

    #[test]
    fn proprio_paints_the_drones_state_in_the_top_rows_only() {
        let mut c = cfg(10, 4, 1);
        c.proprio = true;
        let mut e = StateEncoder::new(c);
        let img = depth(10, 4, |_, _| 10.0);
        let mut v = VehicleState::default();
        v.pose.yaw = std::f32::consts::FRAC_PI_2; // facing east (+y)
        v.velocity = glam::Vec3::new(0.0, 2.5, 1.5); // forward at 2.5 m/s, descending
        v.pose.position.z = -2.0; // 2 m up
        let o = e.reset(&img, None, &v);
        // Bands of 10 / 5 = 2 px: forward 255, rightward 128, down 255,
        // yaw rate 128, height 128; then the depth below.
        for row in 0..PROPRIO_ROWS {
            let r = &o.data[row * 10..row * 10 + 10];
            assert_eq!(r, [255, 255, 128, 128, 255, 255, 128, 128, 128, 128]);
        }
        assert!(o.data[20..].iter().all(|&x| x == 128));
    }

    /// `target` points where the person was: ahead while their box is in
    /// the frame, behind once the drone has turned round without seeing
    /// them, fading, and under `proprio`'s rows when both are on.
    #[test]
    fn target_points_where_the_person_was_last_seen() {
        let (w, h) = (42, 42);
        let mut c = cfg(w, h, 1);
        c.target = true;
        c.proprio = true;
        let mut e = StateEncoder::new(c).with_period(0.5);
        let img = depth(w, h, |_, _| 10.0);
        // The whole figure 7.35 px tall in the centre: 5 m ahead.
        let d = Detection {
            class: "person".into(),
            score: 1.0,
            bbox: [0.48, 0.5 - 3.675 / 42.0, 0.52, 0.5 + 3.675 / 42.0],
        };
        let mut v = VehicleState::default();
        let row = |o: &Observation, r: usize| o.latest()[r * w..(r + 1) * w].to_vec();
        let o = e.reset(&img, Some(&d), &v);
        let (fresh, far) = (PROPRIO_ROWS, PROPRIO_ROWS + 1);
        let lit = |r: Vec<u8>| -> Vec<usize> { (0..w).filter(|&i| r[i] > 0).collect() };
        assert_eq!(lit(row(&o, fresh)), [w / 2 - 1, w / 2, w / 2 + 1]);
        assert_eq!(row(&o, fresh)[w / 2], 255);
        assert_eq!(row(&o, far)[w / 2], 159); // 5 m of 8
        assert_eq!(e.cfg.depth_rows(), 4..h);
        v.pose.yaw = std::f32::consts::PI;
        let o = e.push(&img, None, &v);
        assert_eq!(lit(row(&o, fresh)), [0, 1, w - 1]);
        // Half a second of eight old.
        assert_eq!(row(&o, fresh)[0], 239);
        // The rows below are depth again.
        assert!(o.latest()[4 * w..].iter().all(|&x| x == 128));
        // A new episode forgets the person.
        let o = e.reset(&img, None, &v);
        assert!(row(&o, fresh).iter().chain(&row(&o, far)).all(|&x| x == 0));
    }

    #[test]
    fn area_resize_averages() {
        let src = depth(4, 2, |x, y| (x + 4 * y) as f32);
        let mut dst = vec![0.0; 2];
        area_resize(&src.data, 4, 2, &mut dst, 2, 1);
        assert_eq!(
            dst,
            vec![(0.0 + 1.0 + 4.0 + 5.0) / 4.0, (2.0 + 3.0 + 6.0 + 7.0) / 4.0]
        );
        // non-integer ratio: 3 -> 2, weights 1 and 0.5
        let src = [0.0, 3.0, 6.0];
        let mut dst = vec![0.0; 2];
        area_resize(&src, 3, 1, &mut dst, 2, 1);
        assert!(
            (dst[0] - 1.0).abs() < 1e-6 && (dst[1] - 5.0).abs() < 1e-6,
            "{dst:?}"
        );
    }

    #[test]
    fn resized_observation_is_encoded_at_config_size() {
        let mut e = StateEncoder::new(cfg(8, 6, 1));
        let img = depth(32, 24, |_, _| 10.0);
        let o = e.reset(&img, None, &VehicleState::default());
        assert_eq!(o.data.len(), 48);
        assert!(o.data.iter().all(|&v| v == 128));
    }
}
