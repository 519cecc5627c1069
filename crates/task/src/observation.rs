//! The state encoder: depth image + detected box -> stacked u8 frames.
//!
//! Each frame is `min(d, d_max) / d_max` (near is dark, open space white),
//! area-averaged to `H x W` when the backend renders another size, with the
//! detected box filled with 1.0. Frames are quantised to u8 (`v * 255`),
//! which is what the replay buffer stores; `k` frames are stacked oldest
//! first and the stack is refilled with the first frame at each reset.

use crate::config::ObservationConfig;
use crate::detector::Detection;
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
}

impl StateEncoder {
    pub fn new(cfg: ObservationConfig) -> Self {
        let n = cfg.width * cfg.height;
        Self {
            frames: vec![vec![0; n]; cfg.stack],
            head: 0,
            resized: vec![0.0; n],
            cfg,
        }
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
    }

    /// Starts an episode: the stack becomes `stack` copies of this frame.
    pub fn reset(
        &mut self,
        depth: &Image<f32>,
        detection: Option<&Detection>,
        vehicle: &VehicleState,
    ) -> Observation {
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
