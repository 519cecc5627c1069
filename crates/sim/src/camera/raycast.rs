//! The camera's hot loop: a primitive ray caster (boxes, spheres, capsules,
//! horizontal planes) that traces 16 rays at a time (a 4x4 pixel tile),
//! branch-free within the tile, and skips primitives whose projection misses
//! the tile.
//!
//! The same generic kernel is compiled for several instruction sets
//! (`#[target_feature]`) and picked at run time ([`SimdPath::detect`]), so
//! one binary runs everywhere and uses AVX-512 or AVX2 where the CPU has
//! them. No fused multiply-add is used, so every path gives bit-identical
//! results. parry3d is the oracle the tests compare these results to.

use crate::geometry::Shape;
use glam::Vec3;

use super::lanes::{F, LANES, M};
const TILE: usize = 4;
/// Pixel index value meaning "no hit".
pub const NO_HIT: u16 = u16::MAX;

/// A surface the camera can see.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Geom {
    Solid(Shape),
    /// The horizontal plane at NED height `z` (floor or ceiling).
    Plane {
        z: f32,
    },
}

/// The instruction set the kernel runs with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimdPath {
    /// x86-64 AVX-512F (16 lanes in one register).
    Avx512,
    /// x86-64 AVX2 + FMA feature level (two 8-lane registers).
    Avx2,
    /// Whatever the build target guarantees (SSE2 on x86-64).
    Baseline,
}

impl SimdPath {
    /// The best path this CPU supports.
    pub fn detect() -> SimdPath {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return SimdPath::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return SimdPath::Avx2;
            }
        }
        SimdPath::Baseline
    }

    /// Every path this CPU can run, best first.
    pub fn available() -> Vec<SimdPath> {
        let best = Self::detect();
        [SimdPath::Avx512, SimdPath::Avx2, SimdPath::Baseline]
            .into_iter()
            .skip_while(|p| *p != best)
            .collect()
    }

    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Avx512 => "avx512",
            SimdPath::Avx2 => "avx2",
            SimdPath::Baseline => "baseline",
        }
    }

    /// Parses a name as printed by [`SimdPath::name`].
    pub fn from_name(name: &str) -> Option<SimdPath> {
        [SimdPath::Avx512, SimdPath::Avx2, SimdPath::Baseline]
            .into_iter()
            .find(|p| p.name() == name)
    }
}

/// Unit ray directions of every pixel in the camera's body frame (x forward,
/// y right, z down), stored per 4x4 tile.
#[derive(Clone, Debug)]
pub struct Rays {
    pub width: usize,
    pub height: usize,
    pub focal: f32,
    tiles_x: usize,
    tiles_y: usize,
    /// Per tile: the lanes' direction components.
    dirs: Vec<[[f32; LANES]; 3]>,
}

impl Rays {
    /// Rays of a pinhole camera: `width x height` pixels, focal length in
    /// pixels; pixel `(i, j)` looks through its centre `(i + 0.5, j + 0.5)`.
    pub fn new(width: usize, height: usize, focal: f32) -> Rays {
        let tiles_x = width.div_ceil(TILE);
        let tiles_y = height.div_ceil(TILE);
        let mut dirs = Vec::with_capacity(tiles_x * tiles_y);
        for ty in 0..tiles_y {
            for tx in 0..tiles_x {
                let v: [_; LANES] = std::array::from_fn(|l| {
                    let (i, j) = (tx * TILE + l % TILE, ty * TILE + l / TILE);
                    Self::body_dir(width, height, focal, i, j)
                });
                dirs.push([v.map(|v| v.x), v.map(|v| v.y), v.map(|v| v.z)]);
            }
        }
        Rays {
            width,
            height,
            focal,
            tiles_x,
            tiles_y,
            dirs,
        }
    }

    /// Unit body-frame direction of pixel `(i, j)` (may lie outside the
    /// image, for the tiles' padding).
    pub fn body_dir(width: usize, height: usize, focal: f32, i: usize, j: usize) -> Vec3 {
        let u = (i as f32 + 0.5 - width as f32 / 2.0) / focal;
        let v = (j as f32 + 0.5 - height as f32 / 2.0) / focal;
        Vec3::new(1.0, u, v).normalize()
    }

    /// Unit body-frame direction through the image point `(x, y)`, in
    /// pixels from the top-left corner (pixel `(i, j)`'s centre is
    /// `(i + 0.5, j + 0.5)`).
    pub fn body_dir_at(&self, x: f32, y: f32) -> Vec3 {
        let u = (x - self.width as f32 / 2.0) / self.focal;
        let v = (y - self.height as f32 / 2.0) / self.focal;
        Vec3::new(1.0, u, v).normalize()
    }

    /// World direction of pixel `(i, j)` for a camera at heading `yaw`.
    pub fn world_dir(&self, yaw: f32, i: usize, j: usize) -> Vec3 {
        let b = Self::body_dir(self.width, self.height, self.focal, i, j);
        let (s, c) = yaw.sin_cos();
        Vec3::new(c * b.x - s * b.y, s * b.x + c * b.y, b.z)
    }
}

/// Tile rectangle `[tx0, tx1] x [ty0, ty1]` a primitive may cover.
#[derive(Clone, Copy, Debug)]
struct TileRect {
    tx0: u16,
    tx1: u16,
    ty0: u16,
    ty1: u16,
}

impl TileRect {
    #[inline(always)]
    fn covers(&self, tx: u16, ty: u16) -> bool {
        tx >= self.tx0 && tx <= self.tx1 && ty >= self.ty0 && ty <= self.ty1
    }
}

struct PBox {
    lo: [f32; 3],
    hi: [f32; 3],
    idx: u16,
    rect: TileRect,
}
struct PSphere {
    oc: [f32; 3],
    cc: f32,
    idx: u16,
    rect: TileRect,
}
struct PCapsule {
    ba: [f32; 3],
    oa: [f32; 3],
    ob: [f32; 3],
    baba: f32,
    baoa: f32,
    oaoa_r2: f32,
    obob_r2: f32,
    cyl_c: f32,
    idx: u16,
    rect: TileRect,
}
struct PPlane {
    dz: f32,
    idx: u16,
    rect: TileRect,
}

/// The scene prepared for one camera position: primitives relative to the
/// ray origin, each with the tiles it may cover. Buffers are reused between
/// frames.
#[derive(Default)]
pub struct Prepared {
    boxes: Vec<PBox>,
    spheres: Vec<PSphere>,
    capsules: Vec<PCapsule>,
    planes: Vec<PPlane>,
}

/// Slope interval `[lo, hi]` (tangent of the angle off the optical axis) in
/// which rays can meet a disc of radius `r` at `(f, s)` (forward, sideways)
/// in one of the camera's two principal planes. `None`: entirely behind.
pub(crate) fn disc_slopes(f: f32, s: f32, r: f32) -> Option<(f32, f32)> {
    use std::f32::consts::FRAC_PI_2;
    let dist = (f * f + s * s).sqrt();
    if dist <= r * 1.001 + 1e-4 {
        return Some((f32::NEG_INFINITY, f32::INFINITY));
    }
    let centre = s.atan2(f);
    let half = (r / dist).asin() * 1.001 + 1e-5;
    let (lo, hi) = (centre - half, centre + half);
    if hi <= -FRAC_PI_2 || lo >= FRAC_PI_2 {
        return None;
    }
    let lo = if lo <= -FRAC_PI_2 {
        f32::NEG_INFINITY
    } else {
        lo.tan()
    };
    let hi = if hi >= FRAC_PI_2 {
        f32::INFINITY
    } else {
        hi.tan()
    };
    Some((lo, hi))
}

fn hull(a: Option<(f32, f32)>, b: Option<(f32, f32)>) -> Option<(f32, f32)> {
    match (a, b) {
        (Some(a), Some(b)) => Some((a.0.min(b.0), a.1.max(b.1))),
        (None, None) => None,
        // One end in front, one behind: the segment crosses the camera plane.
        _ => Some((f32::NEG_INFINITY, f32::INFINITY)),
    }
}

/// Camera-frame axes for heading `yaw`: forward, right, down.
pub(crate) fn axes(yaw: f32) -> (Vec3, Vec3, Vec3) {
    let (s, c) = yaw.sin_cos();
    (Vec3::new(c, s, 0.0), Vec3::new(-s, c, 0.0), Vec3::Z)
}

impl Prepared {
    /// Prepares `geoms` (the index of each is what the caster reports) for
    /// rays from `origin` through `rays` at heading `yaw`.
    pub fn prepare(&mut self, geoms: &[Geom], origin: Vec3, yaw: f32, rays: &Rays) {
        self.prepare_iter(geoms.iter().copied(), origin, yaw, rays)
    }

    /// [`Prepared::prepare`] for the geometry of camera items.
    pub fn prepare_items(
        &mut self,
        items: &[super::SceneItem],
        origin: Vec3,
        yaw: f32,
        rays: &Rays,
    ) {
        self.prepare_iter(items.iter().map(|i| i.geom), origin, yaw, rays)
    }

    fn prepare_iter(
        &mut self,
        geoms: impl Iterator<Item = Geom>,
        origin: Vec3,
        yaw: f32,
        rays: &Rays,
    ) {
        self.boxes.clear();
        self.spheres.clear();
        self.capsules.clear();
        self.planes.clear();
        let (fw, rt, dn) = axes(yaw);
        let cam = |p: Vec3| {
            let q = p - origin;
            Vec3::new(q.dot(fw), q.dot(rt), q.dot(dn))
        };
        let to_rect = |u: Option<(f32, f32)>, v: Option<(f32, f32)>| -> Option<TileRect> {
            let (u, v) = (u?, v?);
            let px = |k: f32, n: usize| -> f32 { k * rays.focal + n as f32 / 2.0 - 0.5 };
            // One pixel of margin for rounding.
            let (i0, i1) = (px(u.0, rays.width) - 1.0, px(u.1, rays.width) + 1.0);
            let (j0, j1) = (px(v.0, rays.height) - 1.0, px(v.1, rays.height) + 1.0);
            if i0.is_nan() || i1.is_nan() || j0.is_nan() || j1.is_nan() {
                return Some(TileRect {
                    tx0: 0,
                    tx1: u16::MAX,
                    ty0: 0,
                    ty1: u16::MAX,
                });
            }
            let maxi = rays.width as f32 - 1.0;
            let maxj = rays.height as f32 - 1.0;
            if i1 < 0.0 || i0 > maxi || j1 < 0.0 || j0 > maxj {
                return None;
            }
            let t = |p: f32, m: f32| (p.clamp(0.0, m) as usize / TILE) as u16;
            Some(TileRect {
                tx0: t(i0, maxi),
                tx1: t(i1, maxi),
                ty0: t(j0, maxj),
                ty1: t(j1, maxj),
            })
        };
        for (n, g) in geoms.enumerate() {
            let idx = n as u16;
            match g {
                Geom::Plane { z } => {
                    let dz = z - origin.z;
                    // Below the camera (dz > 0) only rays pointing down reach it.
                    let v = if dz > 0.0 {
                        (0.0, f32::INFINITY)
                    } else {
                        (f32::NEG_INFINITY, 0.0)
                    };
                    if let Some(rect) = to_rect(Some((f32::NEG_INFINITY, f32::INFINITY)), Some(v)) {
                        self.planes.push(PPlane { dz, idx, rect });
                    }
                }
                Geom::Solid(Shape::Box(b)) => {
                    if let Some(rect) =
                        box_rect(b.min, b.max, &cam).and_then(|(u, v)| to_rect(Some(u), Some(v)))
                    {
                        self.boxes.push(PBox {
                            lo: (b.min - origin).to_array(),
                            hi: (b.max - origin).to_array(),
                            idx,
                            rect,
                        });
                    }
                }
                Geom::Solid(Shape::Sphere(s)) => {
                    let c = cam(s.center);
                    if let Some(rect) = to_rect(
                        disc_slopes(c.x, c.y, s.radius),
                        disc_slopes(c.x, c.z, s.radius),
                    ) {
                        let oc = origin - s.center;
                        self.spheres.push(PSphere {
                            oc: oc.to_array(),
                            cc: oc.length_squared() - s.radius * s.radius,
                            idx,
                            rect,
                        });
                    }
                }
                Geom::Solid(Shape::Capsule(k)) => {
                    let (a, b) = (cam(k.a), cam(k.b));
                    let u = hull(
                        disc_slopes(a.x, a.y, k.radius),
                        disc_slopes(b.x, b.y, k.radius),
                    );
                    let v = hull(
                        disc_slopes(a.x, a.z, k.radius),
                        disc_slopes(b.x, b.z, k.radius),
                    );
                    if let Some(rect) = to_rect(u, v) {
                        let ba = k.b - k.a;
                        let oa = origin - k.a;
                        let ob = origin - k.b;
                        let r2 = k.radius * k.radius;
                        let baba = ba.dot(ba);
                        let baoa = ba.dot(oa);
                        let oaoa = oa.dot(oa);
                        self.capsules.push(PCapsule {
                            ba: ba.to_array(),
                            oa: oa.to_array(),
                            ob: ob.to_array(),
                            baba,
                            baoa,
                            oaoa_r2: oaoa - r2,
                            obob_r2: ob.dot(ob) - r2,
                            cyl_c: baba * oaoa - baoa * baoa - r2 * baba,
                            idx,
                            rect,
                        });
                    }
                }
            }
        }
    }
}

/// Slope intervals (horizontal, vertical) of a box's projection, clipped to
/// the half-space in front of the camera. `None`: entirely behind.
fn box_rect(min: Vec3, max: Vec3, cam: &dyn Fn(Vec3) -> Vec3) -> Option<((f32, f32), (f32, f32))> {
    const NEAR: f32 = 1e-4;
    let corners: [Vec3; 8] = std::array::from_fn(|k| {
        cam(Vec3::new(
            if k & 1 == 0 { min.x } else { max.x },
            if k & 2 == 0 { min.y } else { max.y },
            if k & 4 == 0 { min.z } else { max.z },
        ))
    });
    let mut u = (f32::INFINITY, f32::NEG_INFINITY);
    let mut v = u;
    let mut add = |p: Vec3| {
        let (su, sv) = (p.y / p.x, p.z / p.x);
        u = (u.0.min(su), u.1.max(su));
        v = (v.0.min(sv), v.1.max(sv));
    };
    let mut any = false;
    for c in &corners {
        if c.x >= NEAR {
            add(*c);
            any = true;
        }
    }
    // Edges crossing the near plane: their crossing points bound the clipped box.
    for a in 0..8usize {
        for bit in [1usize, 2, 4] {
            let b = a | bit;
            if b == a {
                continue;
            }
            let (p, q) = (corners[a], corners[b]);
            if (p.x >= NEAR) != (q.x >= NEAR) {
                let t = (NEAR - p.x) / (q.x - p.x);
                add(p + (q - p) * t);
                any = true;
            }
        }
    }
    any.then_some((u, v))
}

/// Output of one frame: ray length and geometry index per pixel, row-major.
pub struct Hits<'a> {
    pub t: &'a mut [f32],
    pub idx: &'a mut [u16],
}

/// Casts every pixel's ray at heading `yaw` against `scene`; rays that hit
/// nothing nearer than `max_range` get `max_range` and [`NO_HIT`].
pub fn cast(
    path: SimdPath,
    scene: &Prepared,
    rays: &Rays,
    yaw: f32,
    max_range: f32,
    out: Hits<'_>,
) {
    assert_eq!(out.t.len(), rays.width * rays.height);
    assert_eq!(out.idx.len(), rays.width * rays.height);
    match path {
        #[cfg(target_arch = "x86_64")]
        SimdPath::Avx512 if std::arch::is_x86_feature_detected!("avx512f") => {
            // SAFETY: the CPU supports AVX-512F (checked just above).
            unsafe { cast_avx512(scene, rays, yaw, max_range, out) }
        }
        #[cfg(target_arch = "x86_64")]
        SimdPath::Avx2
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma") =>
        {
            // SAFETY: the CPU supports AVX2 and FMA (checked just above).
            unsafe { cast_avx2(scene, rays, yaw, max_range, out) }
        }
        _ => cast_generic(scene, rays, yaw, max_range, out),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
unsafe fn cast_avx512(scene: &Prepared, rays: &Rays, yaw: f32, max_range: f32, out: Hits<'_>) {
    cast_generic(scene, rays, yaw, max_range, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
unsafe fn cast_avx2(scene: &Prepared, rays: &Rays, yaw: f32, max_range: f32, out: Hits<'_>) {
    cast_generic(scene, rays, yaw, max_range, out)
}

#[inline(always)]
fn cast_generic(scene: &Prepared, rays: &Rays, yaw: f32, max_range: f32, out: Hits<'_>) {
    let (s, c) = yaw.sin_cos();
    for ty in 0..rays.tiles_y {
        for tx in 0..rays.tiles_x {
            let b = &rays.dirs[ty * rays.tiles_x + tx];
            let d = [
                c * F(b[0]) - s * F(b[1]),
                s * F(b[0]) + c * F(b[1]),
                F(b[2]),
            ];
            let inv = [1.0 / d[0], 1.0 / d[1], 1.0 / d[2]];
            let mut best = Best {
                t: F::splat(max_range),
                i: [NO_HIT as u32; LANES],
            };
            let (txu, tyu) = (tx as u16, ty as u16);
            for p in scene.planes.iter().filter(|p| p.rect.covers(txu, tyu)) {
                plane_lanes(p, &inv, &mut best);
            }
            for p in scene.boxes.iter().filter(|p| p.rect.covers(txu, tyu)) {
                box_lanes(p, &inv, &mut best);
            }
            for p in scene.spheres.iter().filter(|p| p.rect.covers(txu, tyu)) {
                sphere_lanes(p, &d, &mut best);
            }
            for p in scene.capsules.iter().filter(|p| p.rect.covers(txu, tyu)) {
                capsule_lanes(p, &d, &mut best);
            }
            // Row r of the tile is lanes 4r..4r+4; copy what lies in the image.
            let (x0, cols) = (tx * TILE, TILE.min(rays.width - tx * TILE));
            for r in 0..TILE.min(rays.height - ty * TILE) {
                let at = (ty * TILE + r) * rays.width + x0;
                out.t[at..at + cols].copy_from_slice(&best.t.0[r * TILE..r * TILE + cols]);
                for (o, &i) in out.idx[at..at + cols]
                    .iter_mut()
                    .zip(&best.i[r * TILE..r * TILE + cols])
                {
                    *o = i as u16;
                }
            }
        }
    }
}

/// Three direction components (or their inverses) per lane.
type Dirs = [F; 3];

/// Nearest hit so far per lane: distance and geometry index.
struct Best {
    t: F,
    i: [u32; LANES],
}

impl Best {
    /// Keeps `t` (a miss is infinity) where it is nearer than the best so far.
    #[inline(always)]
    fn keep(&mut self, t: F, idx: u16) {
        let better = t.lt(self.t);
        self.t = F::select(better, t, self.t);
        self.i = better.select_u32([idx as u32; LANES], self.i);
    }
}

/// `t` where `hit`, else infinity.
#[inline(always)]
fn or_miss(hit: M, t: F) -> F {
    F::select(hit, t, F::splat(f32::INFINITY))
}

#[inline(always)]
fn plane_lanes(p: &PPlane, inv: &Dirs, best: &mut Best) {
    let t = p.dz * inv[2];
    best.keep(or_miss(t.ge(F::splat(0.0)), t), p.idx);
}

#[inline(always)]
fn box_lanes(p: &PBox, inv: &Dirs, best: &mut Best) {
    let (x1, x2) = (p.lo[0] * inv[0], p.hi[0] * inv[0]);
    let (y1, y2) = (p.lo[1] * inv[1], p.hi[1] * inv[1]);
    let (z1, z2) = (p.lo[2] * inv[2], p.hi[2] * inv[2]);
    let tmin = x1.min(x2).max(y1.min(y2)).max(z1.min(z2));
    let tmax = x1.max(x2).min(y1.max(y2)).min(z1.max(z2));
    let t = tmin.max(F::splat(0.0));
    best.keep(or_miss(tmax.ge(t), t), p.idx);
}

/// Entry distance of unit rays into a sphere, given `b = dot(o - c, d)` and
/// `cc = |o - c|^2 - r^2`; infinity for a miss, 0 from inside.
#[inline(always)]
fn sphere_entry(b: F, cc: f32) -> F {
    let disc = b * b - cc;
    let t = -b - disc.max(F::splat(0.0)).sqrt();
    let t = if cc < 0.0 { F::splat(0.0) } else { t };
    or_miss(disc.ge(F::splat(0.0)) & t.ge(F::splat(0.0)), t)
}

#[inline(always)]
fn dot(v: &[f32; 3], d: &Dirs) -> F {
    v[0] * d[0] + v[1] * d[1] + v[2] * d[2]
}

#[inline(always)]
fn sphere_lanes(p: &PSphere, d: &Dirs, best: &mut Best) {
    best.keep(sphere_entry(dot(&p.oc, d), p.cc), p.idx);
}

#[inline(always)]
fn capsule_lanes(p: &PCapsule, d: &Dirs, best: &mut Best) {
    let bard = dot(&p.ba, d);
    let rdoa = dot(&p.oa, d);
    let rdob = dot(&p.ob, d);
    // Lateral surface of the cylinder, between the end caps.
    let a = p.baba - bard * bard;
    let b = p.baba * rdoa - p.baoa * bard;
    let h = b * b - a * p.cyl_c;
    let tc = (-b - h.max(F::splat(0.0)).sqrt()) / a;
    let y = p.baoa + tc * bard;
    let zero = F::splat(0.0);
    let cyl = h.ge(zero) & y.gt(zero) & y.lt(F::splat(p.baba)) & tc.ge(zero);
    let t = or_miss(cyl, tc);
    // The two end spheres.
    let t = t
        .min(sphere_entry(rdoa, p.oaoa_r2))
        .min(sphere_entry(rdob, p.obob_r2));
    best.keep(t, p.idx);
}
