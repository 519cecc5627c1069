//! The forward camera: a pinhole at the drone's pose rendering AirSim's
//! image types by ray casting ([`raycast`]), with buffers reused between
//! frames.

mod lanes;
pub mod raycast;

use crate::api::{CameraSpec, Image};
use crate::world::Light;
use glam::Vec3;
use raycast::{Geom, Hits, Prepared, Rays, SimdPath, NO_HIT};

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
        img
    }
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
