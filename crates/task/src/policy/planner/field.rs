//! Cost-to-go over free floor: the walked distance from every free cell to
//! the nearest good viewpoint (a cell at the standoff with a clear sight
//! line to the person), by Dijkstra on the floor-plan grid (8-connected).
//! It is what turns a dead end into "back off along the corridor" and a
//! pillar into "go round": the straight-line distance says "stay".

use super::scene::Grid;
use glam::Vec2;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Walked distances (metres) to a source cell; `f32::INFINITY` where not
/// reached.
#[derive(Default)]
pub struct Field {
    pub dist: Vec<f32>,
    heap: BinaryHeap<Reverse<(u32, u32)>>,
}

impl Field {
    /// Fills the walked distances from `sources` (cells with a starting
    /// distance each) over `grid`'s free cells. With `until`, it stops once
    /// that cell is settled and everything within `beyond` metres past it
    /// (the planner reads only cells within its reach of the drone).
    pub fn fill(
        &mut self,
        grid: &Grid,
        sources: &[(usize, f32)],
        until: Option<usize>,
        beyond: f32,
    ) {
        self.dist.clear();
        self.dist.resize(grid.nx * grid.ny, f32::INFINITY);
        self.heap.clear();
        for &(c, d) in sources {
            if grid.free[c] && d < self.dist[c] {
                self.dist[c] = d;
                self.heap.push(Reverse((mm(d), c as u32)));
            }
        }
        const STEPS: [(i64, i64, f32); 8] = [
            (1, 0, 1.0),
            (-1, 0, 1.0),
            (0, 1, 1.0),
            (0, -1, 1.0),
            (1, 1, std::f32::consts::SQRT_2),
            (1, -1, std::f32::consts::SQRT_2),
            (-1, 1, std::f32::consts::SQRT_2),
            (-1, -1, std::f32::consts::SQRT_2),
        ];
        let mut limit = u32::MAX;
        while let Some(Reverse((d, c))) = self.heap.pop() {
            if d > limit {
                break;
            }
            let c = c as usize;
            let here = self.dist[c];
            if mm(here) < d {
                continue;
            }
            if Some(c) == until {
                limit = mm(here + beyond);
            }
            let (i, j) = ((c % grid.nx) as i64, (c / grid.nx) as i64);
            for &(di, dj, w) in &STEPS {
                let (ni, nj) = (i + di, j + dj);
                if ni < 0 || nj < 0 || ni >= grid.nx as i64 || nj >= grid.ny as i64 {
                    continue;
                }
                let n = nj as usize * grid.nx + ni as usize;
                // Diagonals only between two free sides (no corner cutting).
                let side_a = j as usize * grid.nx + ni as usize;
                let side_b = nj as usize * grid.nx + i as usize;
                if !grid.free[n]
                    || (di != 0 && dj != 0 && !(grid.free[side_a] && grid.free[side_b]))
                {
                    continue;
                }
                let nd = here + w * grid.resolution;
                if nd < self.dist[n] {
                    self.dist[n] = nd;
                    self.heap.push(Reverse((mm(nd), n as u32)));
                }
            }
        }
    }

    /// The walked distance of the cell under `p`, `None` off the grid or
    /// where the fill did not reach.
    pub fn at(&self, grid: &Grid, p: Vec2) -> Option<f32> {
        let c = grid.cell(p)?;
        let d = self.dist[c];
        d.is_finite().then_some(d)
    }
}

/// Millimetres, for the heap's integer order.
fn mm(d: f32) -> u32 {
    (d * 1000.0).min(u32::MAX as f32) as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 5 x 3 grid, 1 m cells, with a wall at x = 2 except at the top row.
    fn walled() -> Grid {
        let mut free = vec![true; 15];
        free[2] = false;
        free[5 + 2] = false;
        Grid {
            nx: 5,
            ny: 3,
            resolution: 1.0,
            free,
        }
    }

    #[test]
    fn the_walked_distance_goes_round_a_wall() {
        let g = walled();
        let mut f = Field::default();
        f.fill(&g, &[(0, 0.0)], None, 0.0);
        // Straight through the wall it is 4 m; round by the top row more.
        let d = f.at(&g, Vec2::new(4.5, 0.5)).unwrap();
        assert!(d > 5.0, "{d}");
        assert_eq!(
            f.at(&g, Vec2::new(2.5, 0.5)),
            None,
            "a wall cell is not reached"
        );
        assert_eq!(f.at(&g, Vec2::new(0.5, 0.5)), Some(0.0));
    }

    #[test]
    fn the_fill_stops_past_its_limit() {
        let g = walled();
        let mut f = Field::default();
        // Stop 1 m past the cell (1, 0).
        f.fill(&g, &[(0, 0.0)], Some(1), 1.0);
        assert_eq!(f.at(&g, Vec2::new(4.5, 2.5)), None);
        assert!(f.at(&g, Vec2::new(1.5, 1.5)).is_some());
    }
}
