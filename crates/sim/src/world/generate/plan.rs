//! A world being generated, in plan view: footprints, heights, the route.
//! Placement is by construction: every obstacle is accepted only if its
//! footprint keeps the route's clearance and overlaps nothing placed before,
//! so the loader's route check passes by design.

use glam::Vec2;

/// An axis-aligned footprint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub min: Vec2,
    pub max: Vec2,
}

impl Rect {
    pub fn new(min: Vec2, max: Vec2) -> Rect {
        Rect {
            min: min.min(max),
            max: min.max(max),
        }
    }
    pub fn centered(c: Vec2, size: Vec2) -> Rect {
        Rect::new(c - size * 0.5, c + size * 0.5)
    }
    pub fn center(&self) -> Vec2 {
        (self.min + self.max) * 0.5
    }
    pub fn size(&self) -> Vec2 {
        self.max - self.min
    }
    pub fn grow(&self, d: f32) -> Rect {
        Rect {
            min: self.min - Vec2::splat(d),
            max: self.max + Vec2::splat(d),
        }
    }
    /// Overlap with positive area (touching edges do not count).
    pub fn overlaps(&self, o: &Rect) -> bool {
        self.min.x < o.max.x && o.min.x < self.max.x && self.min.y < o.max.y && o.min.y < self.max.y
    }
    pub fn within(&self, o: &Rect) -> bool {
        self.min.x >= o.min.x
            && self.min.y >= o.min.y
            && self.max.x <= o.max.x
            && self.max.y <= o.max.y
    }
    fn corners(&self) -> [Vec2; 4] {
        [
            self.min,
            Vec2::new(self.max.x, self.min.y),
            self.max,
            Vec2::new(self.min.x, self.max.y),
        ]
    }
    pub fn dist_point(&self, p: Vec2) -> f32 {
        let d = (self.min - p).max(p - self.max).max(Vec2::ZERO);
        d.length()
    }
    /// Whether segment `a -> b` passes through the rectangle (slab clipping).
    fn hit_by_segment(&self, a: Vec2, b: Vec2) -> bool {
        let d = b - a;
        let (mut t0, mut t1) = (0.0f32, 1.0f32);
        for k in 0..2 {
            if d[k].abs() < 1e-9 {
                if a[k] < self.min[k] || a[k] > self.max[k] {
                    return false;
                }
            } else {
                let (u, v) = ((self.min[k] - a[k]) / d[k], (self.max[k] - a[k]) / d[k]);
                t0 = t0.max(u.min(v));
                t1 = t1.min(u.max(v));
                if t0 > t1 {
                    return false;
                }
            }
        }
        true
    }
    /// Shortest distance between segment `a -> b` and the rectangle.
    pub fn dist_segment(&self, a: Vec2, b: Vec2) -> f32 {
        if self.hit_by_segment(a, b) {
            return 0.0;
        }
        let corner = self
            .corners()
            .iter()
            .map(|&c| point_segment(c, a, b))
            .fold(f32::INFINITY, f32::min);
        corner.min(self.dist_point(a)).min(self.dist_point(b))
    }
    /// Distance from `p` along unit axis direction `dir` to this rectangle's
    /// near face, if the ray meets it.
    fn ray(&self, p: Vec2, dir: Vec2) -> Option<f32> {
        let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
        for k in 0..2 {
            if dir[k].abs() < 1e-9 {
                if p[k] <= self.min[k] || p[k] >= self.max[k] {
                    return None;
                }
            } else {
                let (u, v) = ((self.min[k] - p[k]) / dir[k], (self.max[k] - p[k]) / dir[k]);
                t0 = t0.max(u.min(v));
                t1 = t1.min(u.max(v));
            }
        }
        (t0 <= t1).then_some(t0)
    }
}

fn point_segment(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let d = b - a;
    let t = if d.length_squared() > 0.0 {
        ((p - a).dot(d) / d.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t - p).length()
}

/// What a solid is, for its name and material.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Kind {
    /// A wall block of a corridor layout (the wall material).
    Block,
    Partition,
    Pillar,
    Desk,
    Furniture,
    Protrusion,
    Beam,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Block => "wall_block",
            Kind::Partition => "partition",
            Kind::Pillar => "pillar",
            Kind::Desk => "desk",
            Kind::Furniture => "cabinet",
            Kind::Protrusion => "protrusion",
            Kind::Beam => "beam",
        }
    }
}

/// One box: footprint, height above its bottom, bottom's elevation.
#[derive(Clone, Copy, Debug)]
pub struct Solid {
    pub kind: Kind,
    pub rect: Rect,
    pub height: f32,
    pub elevation: f32,
}

/// A stair along axis `axis` (0: x, 1: y) climbing towards `sign`.
#[derive(Clone, Copy, Debug)]
pub struct Stair {
    pub start: Vec2,
    pub axis: usize,
    pub sign: f32,
    pub width: f32,
    pub steps: u32,
    pub rise: f32,
    pub run: f32,
    pub platform: f32,
}

impl Stair {
    pub fn length(&self) -> f32 {
        2.0 * self.steps as f32 * self.run + self.platform
    }
    pub fn footprint(&self) -> Rect {
        let mut along = Vec2::ZERO;
        along[self.axis] = self.sign * self.length();
        let mut across = Vec2::ZERO;
        across[1 - self.axis] = self.width * 0.5;
        Rect::new(self.start - across, self.start + along + across)
    }
}

/// The route's mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Loop,
    PingPong,
}

/// A world in plan view. The room spans `[0, size.x] x [0, size.y]`.
#[derive(Clone, Debug)]
pub struct Plan {
    pub layout: &'static str,
    pub size: glam::Vec3,
    pub solids: Vec<Solid>,
    pub stairs: Vec<Stair>,
    pub route: Vec<Vec2>,
    pub mode: Mode,
    /// Person radius + detour + margin: what every floor obstacle keeps from
    /// the route.
    pub clearance: f32,
}

/// Gap kept between two obstacles' footprints, metres.
pub const GAP: f32 = 0.3;
/// Boxes whose bottom is above this height do not block the person.
pub const OVERHEAD: f32 = 1.9;

impl Plan {
    pub fn new(layout: &'static str, size: glam::Vec3, clearance: f32) -> Plan {
        Plan {
            layout,
            size,
            solids: Vec::new(),
            stairs: Vec::new(),
            route: Vec::new(),
            mode: Mode::PingPong,
            clearance,
        }
    }

    pub fn room(&self) -> Rect {
        Rect::new(Vec2::ZERO, self.size.truncate())
    }

    pub fn segments(&self) -> Vec<(Vec2, Vec2)> {
        let n = self.route.len();
        let count = match self.mode {
            Mode::Loop => n,
            Mode::PingPong => n.saturating_sub(1),
        };
        (0..count)
            .map(|i| (self.route[i], self.route[(i + 1) % n]))
            .collect()
    }

    /// Distance from the route to `r`.
    pub fn route_distance(&self, r: &Rect) -> f32 {
        self.segments()
            .iter()
            .map(|(a, b)| r.dist_segment(*a, *b))
            .fold(f32::INFINITY, f32::min)
    }

    /// Whether a floor obstacle at `r` fits: inside the room, clear of the
    /// route, `GAP` from every solid (but wall blocks) and stair below the
    /// overhead height.
    pub fn fits(&self, r: &Rect) -> bool {
        r.within(&self.room())
            && self.route_distance(r) >= self.clearance
            && !self
                .solids
                .iter()
                .filter(|s| s.elevation < OVERHEAD)
                .any(|s| {
                    // Things may stand against a wall block, not against furniture.
                    let gap = if s.kind == Kind::Block { 0.0 } else { GAP };
                    s.rect.grow(gap).overlaps(r)
                })
            && !self
                .stairs
                .iter()
                .any(|s| s.footprint().grow(GAP).overlaps(r))
    }

    pub fn add(&mut self, kind: Kind, rect: Rect, height: f32, elevation: f32) {
        self.solids.push(Solid {
            kind,
            rect,
            height,
            elevation,
        });
    }

    /// Distance from `p` along the axis direction `dir` to the nearest wall
    /// or wall-like solid (blocks, partitions, full-height boxes).
    pub fn wall_distance(&self, p: Vec2, dir: Vec2) -> f32 {
        let room = self.room();
        let mut best = f32::INFINITY;
        for k in 0..2 {
            if dir[k] > 0.0 {
                best = best.min((room.max[k] - p[k]) / dir[k]);
            } else if dir[k] < 0.0 {
                best = best.min((room.min[k] - p[k]) / dir[k]);
            }
        }
        for s in &self.solids {
            if s.elevation < OVERHEAD {
                if let Some(t) = s.rect.ray(p, dir) {
                    best = best.min(t);
                }
            }
        }
        best
    }

    /// Mirrors the whole plan (a corridor's bends turn either way). No
    /// rotation: the simulator is the same along either axis, and keeping
    /// layouts long along x keeps previews wide.
    pub fn mirror(&mut self, flip_x: bool, flip_y: bool) {
        let size = self.size.truncate();
        let map = |p: Vec2| {
            let mut q = p;
            if flip_x {
                q.x = size.x - q.x;
            }
            if flip_y {
                q.y = size.y - q.y;
            }
            q
        };
        for s in &mut self.solids {
            s.rect = Rect::new(map(s.rect.min), map(s.rect.max));
        }
        for st in &mut self.stairs {
            st.start = map(st.start);
            if (st.axis == 0 && flip_x) || (st.axis == 1 && flip_y) {
                st.sign = -st.sign;
            }
        }
        for p in &mut self.route {
            *p = map(*p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_rect_distance() {
        let r = Rect::new(Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0));
        assert_eq!(
            r.dist_segment(Vec2::new(-1.0, 0.5), Vec2::new(2.0, 0.5)),
            0.0
        );
        assert!((r.dist_segment(Vec2::new(-1.0, 2.0), Vec2::new(2.0, 2.0)) - 1.0).abs() < 1e-6);
        // Diagonal past a corner: the corner's distance to the line.
        let d = r.dist_segment(Vec2::new(2.0, 0.0), Vec2::new(0.0, 2.0));
        assert!((d - 0.0).abs() < 1e-6, "{d}");
        let d = r.dist_segment(Vec2::new(3.0, 0.0), Vec2::new(0.0, 3.0));
        assert!((d - 0.5f32.sqrt()).abs() < 1e-5, "{d}");
        assert_eq!(r.ray(Vec2::new(-2.0, 0.5), Vec2::X), Some(2.0));
        assert_eq!(r.ray(Vec2::new(-2.0, 1.5), Vec2::X), None);
    }
}
