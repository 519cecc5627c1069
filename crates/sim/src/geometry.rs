//! The primitive shapes the embedded worlds are made of, in NED metres, and
//! their parry3d counterparts (parry does contact tests and is the oracle the
//! camera's fast ray caster is tested against).

use glam::Vec3;
use parry3d::math::Pose as PPose;
use parry3d::shape::SharedShape;

/// An axis-aligned box, `min <= max` component-wise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxShape {
    pub min: Vec3,
    pub max: Vec3,
}

impl BoxShape {
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }
    pub fn half_extents(&self) -> Vec3 {
        (self.max - self.min) * 0.5
    }
    /// Whether `(x, y)` lies within the box's footprint (borders included).
    pub fn contains_xy(&self, x: f32, y: f32) -> bool {
        x >= self.min.x && x <= self.max.x && y >= self.min.y && y <= self.max.y
    }
}

/// A sphere (the person's head, the drone).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    pub center: Vec3,
    pub radius: f32,
}

/// A capsule: the segment `a`-`b` swept by a sphere of `radius` (the person's
/// limbs and torso).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    pub a: Vec3,
    pub b: Vec3,
    pub radius: f32,
}

/// One solid of the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    Box(BoxShape),
    Sphere(Sphere),
    Capsule(Capsule),
}

impl Shape {
    /// The same solid as a parry shape and its pose.
    pub fn to_parry(&self) -> (PPose, SharedShape) {
        match *self {
            Shape::Box(b) => {
                let h = b.half_extents();
                (
                    PPose::from_translation(b.center()),
                    SharedShape::cuboid(h.x, h.y, h.z),
                )
            }
            Shape::Sphere(s) => (
                PPose::from_translation(s.center),
                SharedShape::ball(s.radius),
            ),
            Shape::Capsule(c) => (PPose::IDENTITY, SharedShape::capsule(c.a, c.b, c.radius)),
        }
    }

    /// Outward unit normal at a surface point `p` of this shape.
    pub fn normal_at(&self, p: Vec3) -> Vec3 {
        match *self {
            Shape::Box(b) => {
                // The face whose plane is nearest to p.
                let c = b.center();
                let h = b.half_extents().max(Vec3::splat(1e-6));
                let q = (p - c) / h;
                let a = q.abs();
                if a.x >= a.y && a.x >= a.z {
                    Vec3::new(q.x.signum(), 0.0, 0.0)
                } else if a.y >= a.z {
                    Vec3::new(0.0, q.y.signum(), 0.0)
                } else {
                    Vec3::new(0.0, 0.0, q.z.signum())
                }
            }
            Shape::Sphere(s) => (p - s.center).normalize_or(Vec3::NEG_Z),
            Shape::Capsule(c) => {
                let ab = c.b - c.a;
                let t = ((p - c.a).dot(ab) / ab.length_squared().max(1e-12)).clamp(0.0, 1.0);
                (p - (c.a + ab * t)).normalize_or(Vec3::NEG_Z)
            }
        }
    }
}
