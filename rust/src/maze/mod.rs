//! Mazes as wall geometry: thin wall polylines (closed ones outline solid
//! material), a world size, a start point and optional ring definitions used
//! for the exit test. Queries go through a uniform grid of parry2d segments.

pub mod exits;
mod grid;
pub mod json;
pub mod multimodal;
pub mod pbm;

use parry2d_f64::math::Vector;

pub use exits::Ring;
use grid::SegmentGrid;

use crate::error::{invalid, Result};

/// A 2-D maze: world `size` (origin top-left, y down), `start` point, wall
/// polylines and optional rings (centre, radius, exit intervals).
#[derive(Debug, Clone)]
pub struct Maze {
    size: [f64; 2],
    start: [f64; 2],
    walls: Vec<Vec<[f64; 2]>>,
    rings: Vec<Ring>,
    grid: SegmentGrid,
}

/// Largest coordinate or world size accepted (keeps the grid arithmetic sane).
pub const MAX_COORD: f64 = 1e7;
/// Most pixels `rasterize` makes.
pub const MAX_PIXELS: f64 = 1e8;

fn finite2(p: [f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

impl Maze {
    /// Build a maze, checking the data: finite coordinates, a positive size,
    /// at least two points per wall polyline, sane rings.
    pub fn new(
        size: [f64; 2],
        start: [f64; 2],
        walls: Vec<Vec<[f64; 2]>>,
        rings: Vec<Ring>,
    ) -> Result<Maze> {
        if !(finite2(size) && size[0] > 0.0 && size[1] > 0.0 && size[0].max(size[1]) <= MAX_COORD) {
            return invalid(format!(
                "maze size must be two positive numbers up to {MAX_COORD:e}, got {size:?}"
            ));
        }
        if !finite2(start) {
            return invalid(format!("maze start must be finite, got {start:?}"));
        }
        for (i, w) in walls.iter().enumerate() {
            if w.len() < 2 {
                return invalid(format!(
                    "wall {i} has {} point(s); a wall polyline needs at least 2",
                    w.len()
                ));
            }
            if let Some(p) = w.iter().find(|p| !finite2(**p)) {
                return invalid(format!("wall {i} has a non-finite point {p:?}"));
            }
            if let Some(p) = w
                .iter()
                .find(|p| p[0].abs() > MAX_COORD || p[1].abs() > MAX_COORD)
            {
                return invalid(format!(
                    "wall {i} has a point {p:?} beyond ±{MAX_COORD:e}; rescale the maze"
                ));
            }
        }
        for (i, r) in rings.iter().enumerate() {
            r.check()
                .map_err(|e| crate::Error::Invalid(format!("ring {i}: {e}")))?;
        }
        let segments = walls
            .iter()
            .flat_map(|w| w.windows(2).map(|s| (s[0], s[1])))
            .collect::<Vec<_>>();
        // 16-unit cells: the robot's range-100 rays cross half as many cells
        // as with 8 and the narrow phase is cheap (+8% robot steps/s).
        let grid = SegmentGrid::new(&segments, 16.0);
        Ok(Maze {
            size,
            start,
            walls,
            rings,
            grid,
        })
    }

    pub fn size(&self) -> [f64; 2] {
        self.size
    }
    pub fn start(&self) -> [f64; 2] {
        self.start
    }
    pub fn walls(&self) -> &[Vec<[f64; 2]>] {
        &self.walls
    }
    pub fn rings(&self) -> &[Ring] {
        &self.rings
    }
    pub fn num_segments(&self) -> usize {
        self.grid.num_segments()
    }

    /// Distance from `origin` along `angle` (radians, maze frame) to the
    /// first wall, or `f64::INFINITY` when nothing is hit within `max_range`.
    #[inline]
    pub fn raycast(&self, origin: [f64; 2], angle: f64, max_range: f64) -> f64 {
        let (s, c) = angle.sin_cos();
        self.grid.raycast(
            Vector::new(origin[0], origin[1]),
            Vector::new(c, s),
            max_range,
        )
    }

    /// Like [`Maze::raycast`] with the direction given as a unit vector
    /// (saves the `sin_cos` when the caller has it, as the robot's range
    /// finders do).
    #[inline]
    pub fn raycast_dir(&self, origin: [f64; 2], dir: [f64; 2], max_range: f64) -> f64 {
        self.grid.raycast(
            Vector::new(origin[0], origin[1]),
            Vector::new(dir[0], dir[1]),
            max_range,
        )
    }

    /// Whether the segment a–b touches any wall.
    #[inline]
    pub fn segment_hits(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let d = Vector::new(b[0] - a[0], b[1] - a[1]);
        let len = d.length();
        if len == 0.0 {
            return self.grid.disc_hits(Vector::new(a[0], a[1]), 0.0);
        }
        self.grid.ray_hits(Vector::new(a[0], a[1]), d / len, len)
    }

    /// Whether a disc of `radius` at `center` overlaps any wall (a wall at
    /// exactly `radius` counts as touching, not overlapping).
    #[inline]
    pub fn disc_hits(&self, center: [f64; 2], radius: f64) -> bool {
        self.grid
            .disc_hits(Vector::new(center[0], center[1]), radius)
    }

    /// Per ring, the exit the trajectory leaves through (1-based, 0 = ends
    /// inside the ring), and whether it ends outside the outermost ring.
    pub fn exits(&self, trajectory: &[[f64; 2]]) -> (Vec<u8>, bool) {
        exits::trajectory_exits(&self.rings, trajectory)
    }

    /// Whether a point lies inside a closed wall outline (even-odd rule).
    pub fn inside_wall(&self, p: [f64; 2]) -> bool {
        let mut inside = false;
        for w in self
            .walls
            .iter()
            .filter(|w| w.len() > 2 && w[0] == w[w.len() - 1])
        {
            for s in w.windows(2) {
                let (a, b) = (s[0], s[1]);
                if (a[1] > p[1]) != (b[1] > p[1]) {
                    let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                    if p[0] < x {
                        inside = !inside;
                    }
                }
            }
        }
        inside
    }

    /// Rasterise: `true` where a pixel centre lies inside a wall, rows = y.
    pub fn rasterize(&self, resolution: f64) -> Result<(usize, usize, Vec<bool>)> {
        if !(resolution.is_finite() && resolution > 0.0) {
            return invalid(format!(
                "resolution must be a positive number, got {resolution}"
            ));
        }
        let (wf, hf) = (
            (self.size[0] / resolution).round().max(1.0),
            (self.size[1] / resolution).round().max(1.0),
        );
        if wf * hf > MAX_PIXELS {
            return invalid(format!(
                "resolution {resolution} gives {wf} x {hf} pixels, more than {MAX_PIXELS:e}"
            ));
        }
        let (w, h) = (wf as usize, hf as usize);
        let mut img = vec![false; w * h];
        for i in 0..h {
            for j in 0..w {
                let p = [(j as f64 + 0.5) * resolution, (i as f64 + 0.5) * resolution];
                img[i * w + j] = self.inside_wall(p);
            }
        }
        Ok((h, w, img))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Maze {
        // A closed 10x10 block with its top-left corner at (20, 20).
        let wall = vec![
            [20.0, 20.0],
            [30.0, 20.0],
            [30.0, 30.0],
            [20.0, 30.0],
            [20.0, 20.0],
        ];
        Maze::new([100.0, 100.0], [5.0, 5.0], vec![wall], vec![]).unwrap()
    }

    #[test]
    fn raycast_hits_block_face() {
        let m = square();
        let d = m.raycast([0.0, 25.0], 0.0, 100.0);
        assert!((d - 20.0).abs() < 1e-12, "{d}");
        assert!(m
            .raycast([0.0, 25.0], std::f64::consts::PI, 100.0)
            .is_infinite());
        assert!(m.raycast([0.0, 25.0], 0.0, 19.0).is_infinite());
        // From below, straight up (y down frame: up is -pi/2).
        let d = m.raycast([25.0, 90.0], -std::f64::consts::FRAC_PI_2, 100.0);
        assert!((d - 60.0).abs() < 1e-9, "{d}");
    }

    #[test]
    fn segment_and_disc_queries() {
        let m = square();
        assert!(m.segment_hits([0.0, 25.0], [50.0, 25.0]));
        assert!(!m.segment_hits([0.0, 10.0], [50.0, 10.0]));
        assert!(m.disc_hits([25.0, 16.0], 4.5));
        assert!(!m.disc_hits([25.0, 16.0], 3.5));
        assert!(m.inside_wall([25.0, 25.0]));
        assert!(!m.inside_wall([35.0, 25.0]));
    }

    #[test]
    fn far_apart_walls_stay_small() {
        // A long diagonal wall and a far corner: the grid grows its cells.
        let walls = vec![vec![[0.0, 0.0], [9e6, 9e6]], vec![[-9e6, 5.0], [-9e6, 6.0]]];
        let m = Maze::new([400.0, 400.0], [200.0, 100.0], walls, vec![]).unwrap();
        assert!((m.raycast([100.0, 0.0], std::f64::consts::FRAC_PI_2, 1e3) - 100.0).abs() < 1e-6);
        assert!(Maze::new(
            [1.0, 1.0],
            [0.0, 0.0],
            vec![vec![[0.0, 0.0], [1e300, 1.0]]],
            vec![]
        )
        .is_err());
        assert!(m.rasterize(1e-6).is_err());
        assert!(m.rasterize(0.0).is_err());
    }

    #[test]
    fn bad_walls_are_rejected() {
        assert!(Maze::new([10.0, 10.0], [1.0, 1.0], vec![vec![[0.0, 0.0]]], vec![]).is_err());
        assert!(Maze::new(
            [10.0, 10.0],
            [1.0, 1.0],
            vec![vec![[0.0, f64::NAN], [1.0, 1.0]]],
            vec![]
        )
        .is_err());
        assert!(Maze::new([0.0, 10.0], [1.0, 1.0], vec![], vec![]).is_err());
    }
}
