//! What the drone has seen: a local voxel map integrated from its own depth
//! images and its odometry, the memory of the space a forward camera no
//! longer sees (behind and beside the drone). The guard flies its actions
//! through it; the state encoder's `scan` reads it out as a ring of
//! distances round the drone.
//!
//! A square window of `side` metres round the episode's first position, in
//! cells of `resolution` metres, each holding two masks over
//! [`SLICES`] height slices of [`SLICE`] metres from the floor: *seen free*
//! (a depth ray passed through it) and *hit* (a depth ray ended in it). A
//! hit stays until a later ray passes through it (the world is static; the
//! person, who is not, is left out by their box, and where they stood
//! undetected is cleared when seen through), and a cell outside the window
//! is unknown.

use crate::observation::pixel_span;
use glam::{Vec2, Vec3};
use skyfollow_sim::camera::raycast::Rays;
use std::ops::Range;

/// The person's height (m) for their distance from the box, and how far
/// (m) before that distance the box's rays stop carving.
pub(crate) const PERSON_HEIGHT: f32 = 1.75;
const PERSON_GAP: f32 = 0.6;
/// A box within this fraction of the frame's top or bottom is taken as cut
/// by it: a detector's box of a cut figure often stops short of the edge,
/// and its height would put the person too far.
const CUT: f32 = 0.03;

/// The whole figure is in the frame: its box clear of the top and bottom
/// (by [`CUT`]), so that its height gives the person's distance.
pub(crate) fn whole(bbox: &[f32; 4]) -> bool {
    bbox[1] > CUT && bbox[3] < 1.0 - CUT
}

/// Height of one slice, metres (a ceiling's return marks its slice: the
/// drone may fly within `SLICE` of where it could).
pub const SLICE: f32 = 0.125;
/// Slices kept (0 to 4 m above the floor; higher is never flown).
pub const SLICES: usize = 32;

/// The voxel masks of one episode.
pub struct SeenMap {
    resolution: f32,
    /// Cells per side.
    n: usize,
    /// World xy of the window's corner.
    corner: Vec2,
    /// Row-major, the two masks of a cell side by side (one cache line
    /// holds both).
    cells: Vec<Voxels>,
}

/// One cell's masks over the height slices.
#[derive(Clone, Copy, Default)]
struct Voxels {
    free: u32,
    hit: u32,
}

/// The slices a vertical span `[low, high]` (heights, metres) touches.
fn slices(low: f32, high: f32) -> u32 {
    let a = (low / SLICE).floor().max(0.0) as usize;
    let b = ((high / SLICE).floor().max(0.0) as usize).min(SLICES - 1);
    if low >= SLICES as f32 * SLICE || high < 0.0 || a > b {
        return 0;
    }
    let bits = (1u64 << (b + 1)) - (1u64 << a);
    bits as u32
}

impl Default for SeenMap {
    /// The guard's default window and cells (`GuardConfig`).
    fn default() -> Self {
        let g = crate::policy::GuardConfig::default();
        Self::new(g.resolution, g.side)
    }
}

impl SeenMap {
    /// An empty map of `side` metres in cells of `resolution` metres.
    pub fn new(resolution: f32, side: f32) -> Self {
        let n = (side / resolution).ceil().max(1.0) as usize;
        Self {
            resolution,
            n,
            corner: Vec2::ZERO,
            cells: vec![Voxels::default(); n * n],
        }
    }

    /// Forgets everything and centres the window on `centre` (world xy).
    pub fn reset(&mut self, centre: Vec2) {
        self.cells.fill(Voxels::default());
        self.corner = centre - Vec2::splat(self.n as f32 * self.resolution / 2.0);
    }

    fn cell(&self, xy: Vec2) -> Option<usize> {
        let q = (xy - self.corner) / self.resolution;
        if q.x < 0.0 || q.y < 0.0 {
            return None;
        }
        let (i, j) = (q.x as usize, q.y as usize);
        (i < self.n && j < self.n).then(|| j * self.n + i)
    }

    /// Marks the ball of `radius` round `p` (NED) as seen free: where the
    /// drone is, there is nothing.
    pub fn clear_ball(&mut self, p: Vec3, radius: f32) {
        let h = -p.z;
        let bits = slices(h - radius, h + radius);
        let mut inside = Vec::new();
        self.disc(p.truncate(), radius, |c| {
            inside.extend(c);
            true
        });
        for c in inside {
            self.cells[c].free |= bits;
        }
    }

    /// Calls `f` on the cells whose centres are within `radius` of `xy`
    /// (and the cell of `xy` itself), `None` for one outside the window,
    /// while `f` returns true; whether it always did.
    fn disc(&self, xy: Vec2, radius: f32, mut f: impl FnMut(Option<usize>) -> bool) -> bool {
        let res = self.resolution;
        let q = (xy - self.corner) / res;
        let (ci, cj) = (q.x.floor() as i64, q.y.floor() as i64);
        let r = (radius / res).ceil() as i64 + 1;
        let r2 = (radius / res).powi(2);
        let n = self.n as i64;
        for j in cj - r..=cj + r {
            let dy = j as f32 + 0.5 - q.y;
            for i in ci - r..=ci + r {
                let dx = i as f32 + 0.5 - q.x;
                if dx * dx + dy * dy > r2 && (i != ci || j != cj) {
                    continue;
                }
                let inside = i >= 0 && j >= 0 && i < n && j < n;
                if !f(inside.then(|| (j * n + i) as usize)) {
                    return false;
                }
            }
        }
        true
    }

    /// Integrates one depth frame from the camera at `origin`: each ray
    /// (a unit direction, a range, whether it ended on a surface) marks
    /// the cells it passed as seen free and clears their hits (the person
    /// who stood there has gone, or the return was a mixed pixel); then
    /// the frame's own returns are marked hits, so that what is seen now
    /// wins over what was seen through.
    ///
    /// Only every `stride`-th ray marches (1: all of them): adjacent rays
    /// cross the same cells, and the march is the map's whole cost.
    pub fn insert_frame(&mut self, origin: Vec3, rays: &[(Vec3, f32, bool)], stride: usize) {
        for &(dir, range, _) in rays.iter().step_by(stride.max(1)) {
            self.carve(origin, dir, range);
        }
        for &(dir, range, hit) in rays {
            let p = origin + dir * range;
            if let (true, Some(c)) = (hit, self.cell(p.truncate())) {
                self.cells[c].hit |= slices(-p.z, -p.z);
            }
        }
    }

    /// Marks every cell the ray `origin + dir * t`, `t` in `[0, range]`,
    /// passes through (a grid walk, Amanatides and Woo's) as seen free in
    /// the slices it crosses there, and clears their hits. A straight ray
    /// that leaves the window or the slices does not come back.
    fn carve(&mut self, origin: Vec3, dir: Vec3, range: f32) {
        let inv = 1.0 / self.resolution;
        let p = (origin.truncate() - self.corner) * inv;
        let d = dir.truncate() * inv;
        let n = self.n as i64;
        let (mut i, mut j) = (p.x.floor() as i64, p.y.floor() as i64);
        let axis = |p: f32, d: f32, c: i64| -> (i64, f32, f32) {
            if d > 0.0 {
                (1, (c as f32 + 1.0 - p) / d, 1.0 / d)
            } else if d < 0.0 {
                (-1, (p - c as f32) / -d, -1.0 / d)
            } else {
                (0, f32::INFINITY, f32::INFINITY)
            }
        };
        let (si, mut ti, di) = axis(p.x, d.x, i);
        let (sj, mut tj, dj) = axis(p.y, d.y, j);
        let top = SLICES as f32 * SLICE;
        let mut t = 0.0;
        while t < range && i >= 0 && j >= 0 && i < n && j < n {
            let next = ti.min(tj).min(range);
            let (ha, hb) = (-(origin.z + dir.z * t), -(origin.z + dir.z * next));
            let (lo, hi) = (ha.min(hb), ha.max(hb));
            if hi < 0.0 || lo >= top {
                break;
            }
            let bits = slices(lo, hi);
            let v = &mut self.cells[(j * n + i) as usize];
            v.free |= bits;
            v.hit &= !bits;
            t = next;
            if ti < tj {
                i += si;
                ti += di;
            } else {
                j += sj;
                tj += dj;
            }
        }
    }

    /// Walks from `p` (NED) along the horizontal direction `dir` (unit)
    /// through the slices of `[h - half, h + half]` round the drone's
    /// height, from `start` out to `range` metres, in steps of half a cell:
    /// the distance to the first hit, and to the first cell never seen free
    /// there (or outside the window); `range` for none.
    pub fn scan(&self, p: Vec3, half: f32, dir: Vec2, start: f32, range: f32) -> (f32, f32) {
        let h = -p.z;
        let bits = slices(h - half, h + half);
        let (mut hit, mut unknown) = (range, range);
        let step = self.resolution * 0.5;
        let mut t = start;
        while t < range && hit == range {
            match self.cell(p.truncate() + dir * t) {
                None => {
                    unknown = unknown.min(t);
                    break;
                }
                Some(c) => {
                    let v = self.cells[c];
                    if v.hit & bits != 0 {
                        hit = t;
                    }
                    if v.free & bits != bits {
                        unknown = unknown.min(t);
                    }
                }
            }
            t += step;
        }
        (hit, unknown.min(hit))
    }

    /// Whether the point `p` (NED) lies in space a ray has passed through
    /// (its cell, in the slice of its height).
    pub fn seen_free(&self, p: Vec3) -> bool {
        let bits = slices(-p.z, -p.z);
        self.cell(p.truncate())
            .is_some_and(|c| self.cells[c].free & bits == bits)
    }

    /// Whether a ball of `radius` round `p` (NED) may be flown: no hit
    /// within it, and, when `need_seen`, every cell of it seen free.
    pub fn passable(&self, p: Vec3, radius: f32, need_seen: bool) -> bool {
        let h = -p.z;
        let bits = slices(h - radius, h + radius);
        self.disc(p.truncate(), radius, |c| match c {
            None => !need_seen,
            Some(c) => {
                let v = self.cells[c];
                v.hit & bits == 0 && (!need_seen || v.free & bits == bits)
            }
        })
    }
}

/// How an encoded frame's pixels map to rays: the camera's field of view,
/// the depth of a pixel's 255, and which rows hold depth.
#[derive(Clone, Debug)]
pub struct FrameGeometry {
    pub width: usize,
    pub height: usize,
    /// Horizontal field of view, radians.
    pub fov_h: f32,
    /// Depth (m) of a pixel's 255 (`task.observation.d_max`).
    pub d_max: f32,
    /// The rows that hold depth (the others hold painted state).
    pub rows: Range<usize>,
    /// Depth (m) integrated; farther returns mark space free up to here.
    pub range: f32,
    /// Every this many rays carve the space they passed.
    pub carve_stride: usize,
}

impl FrameGeometry {
    /// The frames of `o` from a camera of horizontal field of view `fov_h`,
    /// integrated as the guard's defaults say: the map that
    /// `task.observation.scan` paints and `planner.w_unseen` reads.
    pub fn of(o: &crate::config::ObservationConfig, fov_h: f32) -> Self {
        let g = crate::policy::GuardConfig::default();
        Self {
            width: o.width,
            height: o.height,
            fov_h,
            d_max: o.d_max,
            rows: o.depth_rows(),
            range: g.range,
            carve_stride: g.carve_stride,
        }
    }

    /// Focal length, pixels.
    pub fn focal(&self) -> f32 {
        (self.width as f32 / 2.0) / (self.fov_h / 2.0).tan()
    }
}

/// A map of what the drone has seen, filled from its encoded frames: what
/// the encoder's `scan` and the planner's `w_unseen` keep (the map with
/// the guard's default settings).
pub struct Memory {
    pub map: SeenMap,
    pub geometry: FrameGeometry,
    rays: FrameRays,
}

impl Memory {
    pub fn new(geometry: FrameGeometry) -> Self {
        Self {
            map: SeenMap::default(),
            geometry,
            rays: FrameRays::default(),
        }
    }

    /// Marks the drone's own ball (`radius` round `eye`) free, then
    /// integrates `frame` seen from `eye` at heading `yaw`, the person's box
    /// `bbox` left out.
    pub fn see(&mut self, frame: &[u8], bbox: Option<&[f32; 4]>, eye: Vec3, yaw: f32, radius: f32) {
        self.map.clear_ball(eye, radius);
        self.rays
            .integrate(&mut self.map, &self.geometry, frame, bbox, eye, yaw);
    }
}

/// Turns encoded frames into rays and integrates them (its buffers kept
/// between frames).
#[derive(Default)]
pub struct FrameRays {
    /// Each pixel's ray in the body frame (row-major).
    body: Vec<Vec3>,
    rays: Vec<(Vec3, f32, bool)>,
}

impl FrameRays {
    /// Integrates `frame` (u8 depth, `geometry`'s layout) seen from the
    /// camera at `eye`, heading `yaw`, into `map`. The (widened) box
    /// `bbox` is left out: the person moves. Where the whole figure is in
    /// the frame, its height gives their distance, and the rays through
    /// it carve the space in front of them (where they stood unseen by
    /// the detector).
    pub fn integrate(
        &mut self,
        map: &mut SeenMap,
        g: &FrameGeometry,
        frame: &[u8],
        bbox: Option<&[f32; 4]>,
        eye: Vec3,
        yaw: f32,
    ) {
        let (w, h) = (g.width, g.height);
        let focal = g.focal();
        let boxed = bbox.map(|b| {
            let (x0, x1) = pixel_span(b[0], b[2], w);
            let (y0, y1) = pixel_span(b[1], b[3], h);
            let tall = (b[3] - b[1]).max(1e-3) * h as f32;
            let before = whole(b).then(|| focal * PERSON_HEIGHT / tall - PERSON_GAP);
            (
                x0.saturating_sub(1),
                x1 + 1,
                y0.saturating_sub(1),
                y1 + 1,
                before,
            )
        });
        let (s, c) = yaw.sin_cos();
        if self.body.len() != w * h {
            // The camera's own pinhole rays, body frame, once per frame size.
            self.body = (0..h)
                .flat_map(|j| (0..w).map(move |i| Rays::body_dir(w, h, focal, i, j)))
                .collect();
        }
        let rays = &mut self.rays;
        rays.clear();
        for j in g.rows.clone() {
            for i in 0..w {
                let b = self.body[j * w + i];
                let dir = Vec3::new(c * b.x - s * b.y, s * b.x + c * b.y, b.z);
                if let Some((x0, x1, y0, y1, before)) = boxed {
                    if (x0..x1).contains(&i) && (y0..y1).contains(&j) {
                        if let Some(t) = before.filter(|&t| t > 0.0) {
                            rays.push((dir, (t / b.x).min(g.range), false));
                        }
                        continue;
                    }
                }
                let value = frame[j * w + i];
                let depth = value as f32 / 255.0 * g.d_max;
                let hit = value < 255 && depth <= g.range;
                rays.push((dir, depth.min(g.range), hit));
            }
        }
        map.insert_frame(eye, rays, g.carve_stride);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slices_cover_the_span() {
        assert_eq!(slices(0.0, 0.1), 0b1);
        assert_eq!(slices(1.2, 1.8), 0b11_1111 << 9);
        assert_eq!(slices(-1.0, -0.5), 0);
        assert_eq!(slices(3.9, 9.0), 1 << 31);
    }

    #[test]
    fn a_wall_seen_blocks_and_the_space_before_it_is_free() {
        let mut m = SeenMap::new(0.1, 20.0);
        m.reset(Vec2::ZERO);
        let eye = Vec3::new(0.0, 0.0, -1.5);
        // A fan of rays ending on a wall 3 m ahead, at the drone's height
        // (off the cells' edges: a return exactly on one may fall in the
        // cell the next ray's walk passes by at the corner).
        let fan = |x: f32, hit: bool| -> Vec<(Vec3, f32, bool)> {
            let mut rays = Vec::new();
            for k in -10..=10 {
                for v in -5..=5 {
                    let dir = Vec3::new(1.0, k as f32 * 0.05, v as f32 * 0.05).normalize();
                    rays.push((dir, x / dir.x, hit));
                }
            }
            rays
        };
        m.insert_frame(eye, &fan(3.03, true), 1);
        assert!(m.passable(Vec3::new(1.5, 0.0, -1.5), 0.3, true));
        assert!(!m.passable(Vec3::new(2.9, 0.0, -1.5), 0.3, false));
        // Behind the camera nothing was seen: passable only if unknown is free.
        assert!(m.passable(Vec3::new(-1.5, 0.0, -1.5), 0.3, false));
        assert!(!m.passable(Vec3::new(-1.5, 0.0, -1.5), 0.3, true));
        m.clear_ball(Vec3::new(-1.5, 0.0, -1.5), 0.3);
        assert!(m.passable(Vec3::new(-1.5, 0.0, -1.5), 0.3, true));
        // Far above the wall's top slices nothing was hit.
        assert!(m.passable(Vec3::new(2.9, 0.0, -3.5), 0.3, false));
        // Seen through later (it was someone standing there): cleared.
        m.insert_frame(eye, &fan(6.0, false), 1);
        assert!(m.passable(Vec3::new(2.9, 0.0, -1.5), 0.3, false));
    }
}
