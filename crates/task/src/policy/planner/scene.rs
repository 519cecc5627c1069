//! The planner's view of a world: its solid boxes, floor and ceiling as
//! closed-form clearance and line-of-sight queries, and a floor-plan grid
//! of where the drone fits at some flying height.

use glam::{Vec2, Vec3};
use skyfollow_sim::World;

/// An axis-aligned solid, NED metres.
#[derive(Clone, Copy, Debug)]
pub struct Solid {
    pub min: Vec3,
    pub max: Vec3,
}

impl Solid {
    /// Distance from `p` to the box (0 inside).
    #[inline]
    pub fn distance(&self, p: Vec3) -> f32 {
        let d = (self.min - p).max(p - self.max).max(Vec3::ZERO);
        d.length()
    }

    /// Whether the segment `a -> b` passes through the box (slab test).
    pub fn blocks(&self, a: Vec3, b: Vec3) -> bool {
        let d = b - a;
        let (mut t0, mut t1) = (0.0f32, 1.0f32);
        for k in 0..3 {
            let (o, v, lo, hi) = (a[k], d[k], self.min[k], self.max[k]);
            if v.abs() < 1e-9 {
                if o < lo || o > hi {
                    return false;
                }
                continue;
            }
            let (mut ta, mut tb) = ((lo - o) / v, (hi - o) / v);
            if ta > tb {
                std::mem::swap(&mut ta, &mut tb);
            }
            t0 = t0.max(ta);
            t1 = t1.min(tb);
            if t0 > t1 {
                return false;
            }
        }
        true
    }
}

/// The world's geometry in the form the planner queries it.
pub struct Scene {
    solids: Vec<Solid>,
    /// The ceiling's height above the floor, metres.
    pub ceiling: f32,
    pub size: Vec2,
}

impl Scene {
    pub fn new(world: &World) -> Self {
        Self {
            solids: world
                .boxes
                .iter()
                .map(|b| Solid {
                    min: b.shape.min,
                    max: b.shape.max,
                })
                .collect(),
            ceiling: world.size.z,
            size: world.size.truncate(),
        }
    }

    /// The solids within `reach` of `p` (horizontally and vertically), the
    /// only ones a plan from `p` can touch.
    pub fn near(&self, p: Vec3, reach: f32, out: &mut Vec<Solid>) {
        out.clear();
        out.extend(
            self.solids
                .iter()
                .filter(|s| s.distance(p) <= reach)
                .copied(),
        );
    }

    /// Clearance from `p` to the floor, the ceiling and `solids`.
    #[inline]
    pub fn clearance(&self, p: Vec3, solids: &[Solid]) -> f32 {
        let floor = -p.z;
        let ceiling = p.z + self.ceiling;
        solids
            .iter()
            .fold(floor.min(ceiling), |m, s| m.min(s.distance(p)))
    }

    /// Whether a box of `solids` cuts the sight line `a -> b`.
    pub fn occluded(a: Vec3, b: Vec3, solids: &[Solid]) -> bool {
        solids.iter().any(|s| s.blocks(a, b))
    }

    /// The floor plan at `resolution` metres: a cell is free when a drone of
    /// `radius` (plus `margin`) fits at some height between `low` and `high`
    /// metres above the floor (under a beam, over a table).
    pub fn floor_plan(&self, resolution: f32, radius: f32, low: f32, high: f32) -> Grid {
        let nx = (self.size.x / resolution).ceil().max(1.0) as usize;
        let ny = (self.size.y / resolution).ceil().max(1.0) as usize;
        let high = high.min(self.ceiling - radius).max(low);
        let mut free = vec![false; nx * ny];
        // Heights blocked at a cell: the solids' vertical spans grown by the
        // radius, where the solid is within the radius horizontally.
        let mut spans: Vec<(f32, f32)> = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let c = Vec2::new((i as f32 + 0.5) * resolution, (j as f32 + 0.5) * resolution);
                spans.clear();
                for s in &self.solids {
                    let d = (s.min.truncate() - c)
                        .max(c - s.max.truncate())
                        .max(Vec2::ZERO);
                    if d.length() < radius {
                        // Heights above the floor are -z.
                        spans.push((-s.max.z - radius, -s.min.z + radius));
                    }
                }
                free[j * nx + i] = free_height(low, high, &mut spans).is_some();
            }
        }
        Grid {
            nx,
            ny,
            resolution,
            free,
        }
    }
}

impl Scene {
    /// The floor plan of what hides the person: a cell is opaque where a
    /// solid spans `height` metres above the floor (a table does not, a
    /// wall or a pillar does).
    pub fn opaque_plan(&self, resolution: f32, height: f32) -> Grid {
        let nx = (self.size.x / resolution).ceil().max(1.0) as usize;
        let ny = (self.size.y / resolution).ceil().max(1.0) as usize;
        let mut free = vec![true; nx * ny];
        for s in &self.solids {
            if !(-s.max.z <= height && height <= -s.min.z) {
                continue;
            }
            // Every cell the solid overlaps (a 0.2 m wall too).
            let span = |lo: f32, hi: f32, n: usize| {
                let a = (lo / resolution).floor().max(0.0) as usize;
                let b = ((hi / resolution).floor().max(-1.0) as i64).min(n as i64 - 1);
                a as i64..=b
            };
            for j in span(s.min.y, s.max.y, ny) {
                for i in span(s.min.x, s.max.x, nx) {
                    free[j as usize * nx + i as usize] = false;
                }
            }
        }
        Grid {
            nx,
            ny,
            resolution,
            free,
        }
    }
}

/// Whether the straight line `a -> b` crosses no blocked cell of `grid`
/// (sampled every half cell, the end cells excluded).
pub fn line_of_sight(grid: &Grid, a: Vec2, b: Vec2) -> bool {
    let d = b - a;
    let n = (d.length() / (grid.resolution * 0.5)).ceil() as usize;
    (1..n).all(|k| {
        let p = a + d * (k as f32 / n as f32);
        grid.cell(p).is_none_or(|c| grid.free[c])
    })
}

/// The lowest height in `[low, high]` outside every span, if any.
fn free_height(low: f32, high: f32, spans: &mut [(f32, f32)]) -> Option<f32> {
    spans.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut h = low;
    for &(lo, hi) in spans.iter() {
        if lo > h {
            break;
        }
        h = h.max(hi);
    }
    (h <= high).then_some(h)
}

/// A floor-plan occupancy grid, row-major, cell `(i, j)` centred at
/// `((i + 0.5) res, (j + 0.5) res)`.
pub struct Grid {
    pub nx: usize,
    pub ny: usize,
    pub resolution: f32,
    pub free: Vec<bool>,
}

impl Grid {
    /// The cell under `p`, if inside the grid.
    pub fn cell(&self, p: Vec2) -> Option<usize> {
        let (i, j) = (p.x / self.resolution, p.y / self.resolution);
        if i < 0.0 || j < 0.0 {
            return None;
        }
        let (i, j) = (i as usize, j as usize);
        (i < self.nx && j < self.ny).then(|| j * self.nx + i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_span_free_below_a_beam_or_above_a_table_is_found() {
        assert_eq!(free_height(0.5, 2.5, &mut [(1.8, 3.0)]), Some(0.5));
        assert_eq!(free_height(0.5, 2.5, &mut [(0.0, 1.0)]), Some(1.0));
        assert_eq!(free_height(0.5, 2.5, &mut [(0.0, 1.5), (1.4, 2.6)]), None);
    }

    #[test]
    fn the_slab_test_sees_a_box_across_the_line() {
        let s = Solid {
            min: Vec3::new(1.0, -1.0, -1.0),
            max: Vec3::new(2.0, 1.0, 1.0),
        };
        assert!(s.blocks(Vec3::ZERO, Vec3::new(3.0, 0.0, 0.0)));
        assert!(!s.blocks(Vec3::ZERO, Vec3::new(0.9, 0.0, 0.0)));
        assert!(!s.blocks(Vec3::new(0.0, 2.0, 0.0), Vec3::new(3.0, 2.0, 0.0)));
        assert_eq!(s.distance(Vec3::new(0.0, 0.0, 0.0)), 1.0);
    }
}
