//! The forward camera: a pinhole at the drone's pose rendering AirSim's
//! image types by ray casting ([`raycast`]), with buffers reused between
//! frames.

mod lanes;
pub mod raycast;

use crate::api::{CameraSpec, Image};
use crate::figure::{Figure, FigurePart, PARTS, SHADOW_RADIUS};
use crate::world::Light;
use glam::Vec3;
use raycast::{Geom, Hits, Prepared, Rays, SimdPath, NO_HIT};

/// Inclusive pixel rectangle `[i0, i1] x [j0, j1]`; empty when `i0 > i1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct PixelRect {
    i0: usize,
    i1: usize,
    j0: usize,
    j1: usize,
}

impl PixelRect {
    const EMPTY: PixelRect = PixelRect {
        i0: 1,
        i1: 0,
        j0: 1,
        j1: 0,
    };
    fn is_empty(&self) -> bool {
        self.i0 > self.i1 || self.j0 > self.j1
    }
    fn covers(&self, i: usize, j: usize) -> bool {
        i >= self.i0 && i <= self.i1 && j >= self.j0 && j <= self.j1
    }
    fn union(self, o: PixelRect) -> PixelRect {
        if self.is_empty() {
            return o;
        }
        if o.is_empty() {
            return self;
        }
        PixelRect {
            i0: self.i0.min(o.i0),
            i1: self.i1.max(o.i1),
            j0: self.j0.min(o.j0),
            j1: self.j1.max(o.j1),
        }
    }
    fn width(&self) -> usize {
        self.i1 + 1 - self.i0
    }
}

/// The figure drawn over the last trace: where, and what lay behind it.
struct Overlay {
    figure: Figure,
    rects: [PixelRect; PARTS],
    /// Every part's rectangle and the contact shadow's.
    rect: PixelRect,
    /// The static world's hits inside `rect`, row-major.
    bg_t: Vec<f32>,
    bg_idx: Vec<u16>,
}

/// One visible surface and how it looks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneItem {
    pub geom: Geom,
    /// Segmentation id.
    pub seg: u8,
    pub color: [u8; 3],
    /// Checkerboard square side, metres (0 = plain).
    pub checker: f32,
    /// A second colour on one side of a plane (the person's hair, sleeves,
    /// shoes): colour only, so depth and segmentation never depend on it.
    pub tone: Option<Tone>,
}

/// Where a [`SceneItem`] wears its second colour: the surface points `p`
/// with `(p - point) . normal > 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tone {
    pub point: Vec3,
    pub normal: Vec3,
    pub color: [u8; 3],
}

/// Colour where a ray meets nothing within range.
const VOID: [u8; 3] = [20, 20, 30];

/// A pinhole camera with its ray table and frame buffers.
pub struct Camera {
    pub spec: CameraSpec,
    /// Depth where nothing is hit, metres.
    pub max_range: f32,
    rays: Rays,
    /// Cosine of each pixel's ray with the optical axis (perspective to planar).
    cos: Vec<f32>,
    prepared: Prepared,
    path: SimdPath,
    t: Vec<f32>,
    idx: Vec<u16>,
    origin: Vec3,
    yaw: f32,
    /// The person's figure cast over the last trace, if any.
    overlay: Option<Overlay>,
}

impl Camera {
    /// A camera with the CPU's best SIMD path.
    pub fn new(spec: CameraSpec, max_range: f32) -> Camera {
        let focal = spec.focal_px();
        let rays = Rays::new(spec.width, spec.height, focal);
        let mut cos = Vec::with_capacity(spec.width * spec.height);
        for j in 0..spec.height {
            for i in 0..spec.width {
                cos.push(Rays::body_dir(spec.width, spec.height, focal, i, j).x);
            }
        }
        let n = spec.width * spec.height;
        Camera {
            spec,
            max_range,
            rays,
            cos,
            prepared: Prepared::default(),
            path: SimdPath::detect(),
            t: vec![0.0; n],
            idx: vec![NO_HIT; n],
            origin: Vec3::ZERO,
            yaw: 0.0,
            overlay: None,
        }
    }

    /// The SIMD path the caster runs (default: [`SimdPath::detect`]).
    pub fn path(&self) -> SimdPath {
        self.path
    }

    /// Forces a SIMD path (benchmarks and tests compare them).
    pub fn set_path(&mut self, path: SimdPath) {
        self.path = path;
    }

    /// The ray table (for tests that cast the same rays another way).
    pub fn rays(&self) -> &Rays {
        &self.rays
    }

    /// Casts every pixel's ray from `origin` at heading `yaw` into `items`.
    pub fn trace(&mut self, items: &[SceneItem], origin: Vec3, yaw: f32) {
        self.prepared.prepare_items(items, origin, yaw, &self.rays);
        raycast::cast(
            self.path,
            &self.prepared,
            &self.rays,
            yaw,
            self.max_range,
            Hits {
                t: &mut self.t,
                idx: &mut self.idx,
            },
        );
        self.origin = origin;
        self.yaw = yaw;
        if let Some(o) = &mut self.overlay {
            o.rect = PixelRect::EMPTY;
        }
    }

    /// Pixels a sphere at `c` of radius `r` may cover (one pixel of margin).
    fn sphere_rect(&self, c: Vec3, r: f32) -> PixelRect {
        let (fw, rt, dn) = raycast::axes(self.yaw);
        let q = c - self.origin;
        let (x, y, z) = (q.dot(fw), q.dot(rt), q.dot(dn));
        let (Some(u), Some(v)) = (raycast::disc_slopes(x, y, r), raycast::disc_slopes(x, z, r))
        else {
            return PixelRect::EMPTY;
        };
        let (w, h) = (self.spec.width, self.spec.height);
        let px = |k: f32, n: usize| k * self.rays.focal + n as f32 / 2.0 - 0.5;
        let (i0, i1) = (px(u.0, w) - 1.0, px(u.1, w) + 1.0);
        let (j0, j1) = (px(v.0, h) - 1.0, px(v.1, h) + 1.0);
        if i1.is_nan() || j1.is_nan() || i0.is_nan() || j0.is_nan() {
            return PixelRect {
                i0: 0,
                i1: w - 1,
                j0: 0,
                j1: h - 1,
            };
        }
        if i1 < 0.0 || j1 < 0.0 || i0 > (w - 1) as f32 || j0 > (h - 1) as f32 {
            return PixelRect::EMPTY;
        }
        let clamp = |p: f32, n: usize| p.clamp(0.0, (n - 1) as f32) as usize;
        PixelRect {
            i0: clamp(i0.floor(), w),
            i1: clamp(i1.ceil(), w),
            j0: clamp(j0.floor(), h),
            j1: clamp(j1.ceil(), h),
        }
    }

    /// Casts `figure` at every pixel centre of its parts' screen
    /// rectangles over the last [`Camera::trace`] (which must not have
    /// held the person): where a part is nearer, the depth is its distance
    /// and the item index `item` (the person's, for segmentation). The
    /// Scene image then draws the figure itself ([`Camera::scene`]).
    pub fn overlay_figure(&mut self, figure: &Figure, item: u16) {
        let mut rects = [PixelRect::EMPTY; PARTS];
        let mut rect = PixelRect::EMPTY;
        for (r, p) in rects.iter_mut().zip(&figure.parts) {
            // A round cone lies in the hull of its end spheres, whose screen
            // box is the union of theirs (far tighter than a bounding sphere
            // for a long limb).
            *r = match p.prim {
                crate::figure::Prim::Cone { a, b, ra, rb }
                    if !self.sphere_rect(a, ra).is_empty()
                        && !self.sphere_rect(b, rb).is_empty() =>
                {
                    self.sphere_rect(a, ra).union(self.sphere_rect(b, rb))
                }
                // An end behind the camera or off screen: the bounding sphere.
                _ => {
                    let (c, radius) = p.prim.bounds();
                    self.sphere_rect(c, radius)
                }
            };
            rect = rect.union(*r);
        }
        let solid = rect;
        if figure.style.shading() {
            rect = rect.union(self.sphere_rect(figure.feet, SHADOW_RADIUS));
        }
        let mut o = self.overlay.take().unwrap_or(Overlay {
            figure: figure.clone(),
            rects,
            rect,
            bg_t: Vec::new(),
            bg_idx: Vec::new(),
        });
        o.figure = figure.clone();
        o.rects = rects;
        o.rect = rect;
        o.bg_t.clear();
        o.bg_idx.clear();
        if !rect.is_empty() {
            let w = self.spec.width;
            for j in rect.j0..=rect.j1 {
                o.bg_t
                    .extend_from_slice(&self.t[j * w + rect.i0..=j * w + rect.i1]);
                o.bg_idx
                    .extend_from_slice(&self.idx[j * w + rect.i0..=j * w + rect.i1]);
            }
        }
        if !solid.is_empty() {
            let (s, c) = self.yaw.sin_cos();
            let w = self.spec.width;
            for j in solid.j0..=solid.j1 {
                for i in solid.i0..=solid.i1 {
                    let k = j * w + i;
                    let b = self.rays.body_dir_at(i as f32 + 0.5, j as f32 + 0.5);
                    let d = Vec3::new(c * b.x - s * b.y, s * b.x + c * b.y, b.z);
                    if let Some((t, _, _)) =
                        figure.hit(self.origin, d, self.t[k], |n| rects[n].covers(i, j))
                    {
                        self.t[k] = t;
                        self.idx[k] = item;
                    }
                }
            }
        }
        self.overlay = Some(o);
    }

    /// Ray length and item index per pixel of the last trace (`NO_HIT`: none).
    pub fn hits(&self) -> (&[f32], &[u16]) {
        (&self.t, &self.idx)
    }

    fn image<T: Copy + Default>(&self, channels: usize) -> Image<T> {
        Image::new(self.spec.width, self.spec.height, channels)
    }

    /// Distance along each pixel's ray, metres.
    pub fn depth_perspective(&self) -> Image<f32> {
        Image {
            width: self.spec.width,
            height: self.spec.height,
            channels: 1,
            data: self.t.clone(),
        }
    }

    /// Distance from the camera plane, metres; `max_range` where nothing is hit.
    pub fn depth_planar(&self) -> Image<f32> {
        let mut img = self.image::<f32>(1);
        for ((o, &t), (&c, &i)) in img
            .data
            .iter_mut()
            .zip(&self.t)
            .zip(self.cos.iter().zip(&self.idx))
        {
            *o = if i == NO_HIT { self.max_range } else { t * c };
        }
        img
    }

    /// Segmentation id per pixel (0 where nothing is hit).
    pub fn segmentation(&self, items: &[SceneItem]) -> Image<u8> {
        // Ids by item index, with 0 last for NO_HIT (indices clamp onto it).
        let mut lut: Vec<u8> = items.iter().map(|i| i.seg).collect();
        let none = lut.len();
        lut.push(0);
        let lut: &[u8] = &lut;
        let mut img = self.image::<u8>(1);
        let out: &mut [u8] = &mut img.data;
        for (o, &i) in out.iter_mut().zip(self.idx.iter()) {
            *o = lut[(i as usize).min(none)];
        }
        img
    }

    /// RGB with Lambert shading under `light`.
    pub fn scene(&self, items: &[SceneItem], light: &Light) -> Image<u8> {
        let mut img = self.image::<u8>(3);
        let (w, h) = (self.spec.width, self.spec.height);
        for j in 0..h {
            for i in 0..w {
                let k = j * w + i;
                let rgb = match self.idx[k] {
                    NO_HIT => VOID,
                    n => {
                        let item = &items[n as usize];
                        let p = self.origin + self.rays.world_dir(self.yaw, i, j) * self.t[k];
                        shade(item, p, self.origin, light)
                    }
                };
                img.data[k * 3..k * 3 + 3].copy_from_slice(&rgb);
            }
        }
        if let Some(o) = self.overlay.as_ref().filter(|o| !o.rect.is_empty()) {
            self.draw_figure(o, items, light, &mut img);
        }
        img
    }

    /// Redraws the overlay's rectangle: the figure over the static world,
    /// `n x n` samples a pixel (the style's), the contact shadow on the ground.
    fn draw_figure(&self, o: &Overlay, items: &[SceneItem], light: &Light, img: &mut Image<u8>) {
        let (s, c) = self.yaw.sin_cos();
        let world = |b: Vec3| Vec3::new(c * b.x - s * b.y, s * b.x + c * b.y, b.z);
        let n = o.figure.style.supersample();
        let (w, rw) = (self.spec.width, o.rect.width());
        for j in o.rect.j0..=o.rect.j1 {
            for i in o.rect.i0..=o.rect.i1 {
                let local = (j - o.rect.j0) * rw + (i - o.rect.i0);
                let bg_t = o.bg_t[local];
                let background = match o.bg_idx[local] {
                    NO_HIT => VOID,
                    m => {
                        let d = world(self.rays.body_dir_at(i as f32 + 0.5, j as f32 + 0.5));
                        let p = self.origin + d * bg_t;
                        let k = o.figure.shadow(p);
                        shade(&items[m as usize], p, self.origin, light)
                            .map(|v| (v as f32 * k) as u8)
                    }
                };
                let mut sum = [0u32; 3];
                for sy in 0..n {
                    for sx in 0..n {
                        let (x, y) = (
                            i as f32 + (sx as f32 + 0.5) / n as f32,
                            j as f32 + (sy as f32 + 0.5) / n as f32,
                        );
                        let d = world(self.rays.body_dir_at(x, y));
                        let rgb = match o
                            .figure
                            .hit(self.origin, d, bg_t, |q| o.rects[q].covers(i, j))
                        {
                            Some((t, q, normal)) => shade_figure(
                                &o.figure.parts[q],
                                &o.figure,
                                self.origin + d * t,
                                normal,
                                light,
                            ),
                            None => background,
                        };
                        for (a, v) in sum.iter_mut().zip(rgb) {
                            *a += v as u32;
                        }
                    }
                }
                let k = (j * w + i) * 3;
                let nn = (n * n) as u32;
                for (ch, a) in sum.iter().enumerate() {
                    img.data[k + ch] = ((a + nn / 2) / nn) as u8;
                }
            }
        }
    }
}

/// Colour of the figure's `part` at `p` with outward `normal`.
fn shade_figure(part: &FigurePart, fig: &Figure, p: Vec3, normal: Vec3, light: &Light) -> [u8; 3] {
    let which = match part.tone {
        Some(t) if (p - t.point).dot(t.normal) > 0.0 => t.part,
        _ => part.part,
    };
    let color = fig.palette[which as usize];
    let ndl = -normal.dot(light.direction);
    let k = if fig.style.shading() {
        // Light wrapping a little past the terminator, and an ambient term
        // brighter on faces turned up (sky) than down (ground).
        let wrap = ((ndl + 0.3) / 1.3).max(0.0);
        let sky = 0.8 - 0.3 * normal.z;
        light.ambient * sky + (1.0 - light.ambient) * wrap
    } else {
        let back = (-ndl).max(0.0) * 0.1;
        light.ambient + (1.0 - light.ambient) * ndl.max(0.0) - back * light.ambient
    };
    color.map(|c| (c as f32 * k).clamp(0.0, 255.0) as u8)
}

/// Colour of `item` at surface point `p` seen from `eye`.
fn shade(item: &SceneItem, p: Vec3, eye: Vec3, light: &Light) -> [u8; 3] {
    let normal = match item.geom {
        // A plane faces the side the camera is on.
        Geom::Plane { z } => {
            if eye.z < z {
                Vec3::NEG_Z
            } else {
                Vec3::Z
            }
        }
        Geom::Solid(s) => s.normal_at(p),
    };
    let lambert = (-normal.dot(light.direction)).max(0.0);
    // Faces turned away from the light still show their shape a little.
    let back = (normal.dot(light.direction)).max(0.0) * 0.1;
    let mut k = light.ambient + (1.0 - light.ambient) * lambert - back * light.ambient;
    if item.checker > 0.0 {
        // Squares on the surface's own two axes (the normal's coordinate is
        // constant there up to rounding, so it must not pick the square).
        let q = (p / item.checker).floor() * (Vec3::ONE - normal.abs());
        if (q.x + q.y + q.z) as i64 % 2 != 0 {
            k *= 0.85;
        }
    }
    let color = match item.tone {
        Some(t) if (p - t.point).dot(t.normal) > 0.0 => t.color,
        _ => item.color,
    };
    color.map(|c| (c as f32 * k).clamp(0.0, 255.0) as u8)
}
