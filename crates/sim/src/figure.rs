//! The person as the camera draws it: an analytic human figure of round
//! cones and ellipsoids (closed-form ray hits), posed by the walking gait
//! of [`crate::person::Person`] ([`Person::figure`]).
//!
//! The camera's SIMD caster traces the static world; the figure is then
//! cast per pixel, inside each part's own screen rectangle only
//! ([`crate::camera::Camera::overlay_figure`]), into the same depth and
//! item buffers, so DepthPerspective, DepthPlanar, Segmentation and Scene
//! all show this one figure. Collisions (and `EmbeddedSim::person_shapes`)
//! keep the six capsules of [`Person::body`]; the drawn figure reaches up to
//! 0.28 m outside them (swinging shins and feet, hands).
//!
//! [`Person::figure`]: crate::person::Person::figure
//! [`Person::body`]: crate::person::Person::body

use crate::person::{Part, PartTone};
use glam::Vec3;

/// How the person is drawn: the steps of the ladder in docs/detectors.md,
/// each adding to the one before.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FigureStyle {
    /// The six capsules of [`crate::person::Person::body`] (the figure
    /// before issue 27), traced by the SIMD caster.
    Capsules,
    /// Human-proportioned round cones and ellipsoids, standing still.
    Shape,
    /// And walking: hips, knees, shoulders and elbows swing with the gait.
    Gait,
    /// And wrap-around light with a sky/ground ambient term and a contact shadow.
    Shading,
    /// And 3x3 supersampling inside the person's screen box (what SSDLite
    /// sees best: docs/detectors.md).
    Full,
}

impl FigureStyle {
    pub const ALL: [FigureStyle; 5] = [
        FigureStyle::Capsules,
        FigureStyle::Shape,
        FigureStyle::Gait,
        FigureStyle::Shading,
        FigureStyle::Full,
    ];

    pub fn name(self) -> &'static str {
        match self {
            FigureStyle::Capsules => "capsules",
            FigureStyle::Shape => "shape",
            FigureStyle::Gait => "gait",
            FigureStyle::Shading => "shading",
            FigureStyle::Full => "full",
        }
    }

    pub fn from_name(name: &str) -> Option<FigureStyle> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Whether the analytic figure is drawn (else the capsules).
    pub fn analytic(self) -> bool {
        self != FigureStyle::Capsules
    }

    pub fn gait(self) -> bool {
        self >= FigureStyle::Gait
    }

    pub fn shading(self) -> bool {
        self >= FigureStyle::Shading
    }

    /// Samples per pixel side in the Scene image.
    pub fn supersample(self) -> usize {
        if self >= FigureStyle::Full {
            3
        } else {
            1
        }
    }
}

impl PartialOrd for FigureStyle {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for FigureStyle {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (*self as u8).cmp(&(*other as u8))
    }
}

/// A solid with a closed-form ray hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Prim {
    /// Spheres of radius `ra` at `a` and `rb` at `b` and the cone tangent
    /// to both (a capsule when `ra == rb`).
    Cone { a: Vec3, b: Vec3, ra: f32, rb: f32 },
    /// Centre, three orthonormal axes and the radius along each.
    Ellipsoid {
        c: Vec3,
        axes: [Vec3; 3],
        radii: Vec3,
    },
}

impl Prim {
    /// A sphere holding the solid: centre and radius.
    pub fn bounds(&self) -> (Vec3, f32) {
        match *self {
            Prim::Cone { a, b, ra, rb } => {
                let c = (a + b) * 0.5;
                (c, (b - a).length() * 0.5 + ra.max(rb))
            }
            Prim::Ellipsoid { c, radii, .. } => (c, radii.max_element()),
        }
    }

    /// Nearest entry of the ray `o + t d` (`d` unit) with `t >= 0`, and the
    /// outward unit normal there.
    pub fn hit(&self, o: Vec3, d: Vec3) -> Option<(f32, Vec3)> {
        match *self {
            Prim::Cone { a, b, ra, rb } => round_cone(o, d, a, b, ra, rb),
            Prim::Ellipsoid { c, axes, radii } => {
                let q = o - c;
                let oo = Vec3::new(q.dot(axes[0]), q.dot(axes[1]), q.dot(axes[2])) / radii;
                let dd = Vec3::new(d.dot(axes[0]), d.dot(axes[1]), d.dot(axes[2])) / radii;
                let (a2, b, cc) = (dd.dot(dd), oo.dot(dd), oo.dot(oo) - 1.0);
                let h = b * b - a2 * cc;
                if h < 0.0 {
                    return None;
                }
                let t = (-b - h.sqrt()) / a2;
                if t < 0.0 {
                    return None;
                }
                let p = (oo + dd * t) / radii;
                let n = axes[0] * p.x + axes[1] * p.y + axes[2] * p.z;
                Some((t, n.normalize_or_zero()))
            }
        }
    }
}

/// Ray and round cone (after Inigo Quilez's closed form): entry distance
/// and normal.
fn round_cone(o: Vec3, d: Vec3, pa: Vec3, pb: Vec3, ra: f32, rb: f32) -> Option<(f32, Vec3)> {
    let ba = pb - pa;
    let oa = o - pa;
    let ob = o - pb;
    let rr = ra - rb;
    let m0 = ba.dot(ba);
    let m1 = ba.dot(oa);
    let m2 = ba.dot(d);
    let m3 = d.dot(oa);
    let m5 = oa.dot(oa);
    let m6 = ob.dot(d);
    let m7 = ob.dot(ob);
    let d2 = m0 - rr * rr;
    let k2 = d2 - m2 * m2;
    let k1 = d2 * m3 - m1 * m2 + m2 * rr * ra;
    let k0 = d2 * m5 - m1 * m1 + m1 * rr * ra * 2.0 - m0 * ra * ra;
    let h = k1 * k1 - k0 * k2;
    if h < 0.0 {
        return None;
    }
    let t = (-h.sqrt() - k1) / k2;
    let y = m1 - ra * rr + t * m2;
    if y > 0.0 && y < d2 && t >= 0.0 {
        let n = (oa + d * t) * d2 - ba * y;
        return Some((t, n.normalize_or_zero()));
    }
    // The end spheres.
    let mut best: Option<(f32, Vec3)> = None;
    for (oc, occ, r) in [(m3, m5, ra), (m6, m7, rb)] {
        let hh = oc * oc - occ + r * r;
        if hh > 0.0 {
            let t = -oc - hh.sqrt();
            if t >= 0.0 && best.is_none_or(|b| t < b.0) {
                let base = if r == ra { oa } else { ob };
                best = Some((t, (base + d * t) / r));
            }
        }
    }
    best.map(|(t, n)| (t, n.normalize_or_zero()))
}

/// One solid of the figure and what it wears.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FigurePart {
    pub prim: Prim,
    pub part: Part,
    /// A second colour on one side of a plane (sleeves, the hairline).
    pub tone: Option<PartTone>,
}

/// Number of solids in the figure.
pub const PARTS: usize = 19;

/// The posed figure of one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    pub parts: [FigurePart; PARTS],
    /// Feet centre on the ground, NED.
    pub feet: Vec3,
    pub style: FigureStyle,
    /// Colour of each [`Part`], indexed by `Part as usize`.
    pub palette: [[u8; 3]; 5],
}

/// Radius of the contact shadow on the ground, metres.
pub const SHADOW_RADIUS: f32 = 0.45;

impl Figure {
    /// Nearest part hit by the ray `o + t d` (`d` unit) nearer than
    /// `max_t`, among the parts `use_part` lets through: distance, part
    /// index and normal.
    pub fn hit(
        &self,
        o: Vec3,
        d: Vec3,
        max_t: f32,
        use_part: impl Fn(usize) -> bool,
    ) -> Option<(f32, usize, Vec3)> {
        let mut best: Option<(f32, usize, Vec3)> = None;
        for (n, p) in self.parts.iter().enumerate() {
            if !use_part(n) {
                continue;
            }
            if let Some((t, normal)) = p.prim.hit(o, d) {
                if t < max_t && best.is_none_or(|b| t < b.0) {
                    best = Some((t, n, normal));
                }
            }
        }
        best
    }

    /// Darkening of the ground at `p` by the contact shadow: a factor in
    /// (0, 1], 1 outside it.
    pub fn shadow(&self, p: Vec3) -> f32 {
        if !self.style.shading() || (p.z - self.feet.z).abs() > 0.02 {
            return 1.0;
        }
        let r = (p - self.feet).truncate().length() / SHADOW_RADIUS;
        if r >= 1.0 {
            1.0
        } else {
            1.0 - 0.5 * (1.0 - r * r)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Signed distance to a round cone (for checking hit points).
    fn sd_round_cone(p: Vec3, a: Vec3, b: Vec3, ra: f32, rb: f32) -> f32 {
        // Brute force: the union of spheres along the axis (dense).
        (0..=2000)
            .map(|k| {
                let s = k as f32 / 2000.0;
                (p - a.lerp(b, s)).length() - (ra + (rb - ra) * s)
            })
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn round_cone_hits_lie_on_the_surface_and_misses_stay_outside() {
        let (a, b, ra, rb) = (
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.3, 0.1, -0.4),
            0.08,
            0.04,
        );
        let cone = Prim::Cone { a, b, ra, rb };
        let o = Vec3::new(-2.0, 0.3, -0.2);
        let (mut hits, mut misses) = (0, 0);
        for i in 0..40 {
            for j in 0..40 {
                let target = Vec3::new(0.15, -0.2 + i as f32 * 0.015, 0.1 - j as f32 * 0.017);
                let d = (target - o).normalize();
                match cone.hit(o, d) {
                    Some((t, n)) => {
                        let p = o + d * t;
                        let sd = sd_round_cone(p, a, b, ra, rb);
                        assert!(sd.abs() < 2e-3, "hit off the surface by {sd}");
                        assert!(n.dot(d) < 1e-3, "normal faces the ray");
                        hits += 1;
                    }
                    None => {
                        let closest = (0..400)
                            .map(|k| sd_round_cone(o + d * (1.5 + k as f32 * 0.002), a, b, ra, rb))
                            .fold(f32::INFINITY, f32::min);
                        assert!(closest > -1e-3, "missed ray enters the solid: {closest}");
                        misses += 1;
                    }
                }
            }
        }
        assert!(hits > 100 && misses > 100, "{hits} hits, {misses} misses");
    }

    #[test]
    fn ellipsoid_hit_lies_on_the_surface() {
        let axes = [
            Vec3::new(0.6, 0.8, 0.0),
            Vec3::new(-0.8, 0.6, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        ];
        let e = Prim::Ellipsoid {
            c: Vec3::new(1.0, 2.0, -1.0),
            axes,
            radii: Vec3::new(0.2, 0.1, 0.3),
        };
        let o = Vec3::ZERO;
        let d = (Vec3::new(1.0, 2.0, -1.0) - o).normalize();
        let (t, _) = e.hit(o, d).expect("aimed at the centre");
        let q = o + d * t - Vec3::new(1.0, 2.0, -1.0);
        let l = Vec3::new(
            q.dot(axes[0]) / 0.2,
            q.dot(axes[1]) / 0.1,
            q.dot(axes[2]) / 0.3,
        );
        assert!((l.length() - 1.0).abs() < 1e-4);
        assert!(e.hit(o, Vec3::X).is_none());
    }
}
