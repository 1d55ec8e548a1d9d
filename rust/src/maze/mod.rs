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
pub use grid::MAX_SEGMENTS;

use crate::error::{invalid, Result};
use crate::memory;

/// Wall polylines stored flat: all points in one buffer, and where each
/// polyline ends (a maze from a big bitmap has millions of two-point walls;
/// one allocation per wall would dominate its memory).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Walls {
    points: Vec<[f64; 2]>,
    ends: Vec<usize>,
}

impl Walls {
    /// Room for `walls` polylines of `points` points in all, or
    /// [`crate::Error::Memory`].
    pub fn with_capacity(walls: usize, points: usize) -> Result<Walls> {
        Ok(Walls {
            points: memory::with_capacity(points, "the maze's wall points")?,
            ends: memory::with_capacity(walls, "the maze's walls")?,
        })
    }

    /// Append one polyline.
    pub fn push(&mut self, polyline: &[[f64; 2]]) {
        self.points.extend_from_slice(polyline);
        self.ends.push(self.points.len());
    }

    pub fn len(&self) -> usize {
        self.ends.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ends.is_empty()
    }

    /// Number of points of all polylines together.
    pub fn num_points(&self) -> usize {
        self.points.len()
    }

    /// The polylines, in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &[[f64; 2]]> + '_ {
        (0..self.ends.len()).map(move |i| {
            let a = if i == 0 { 0 } else { self.ends[i - 1] };
            &self.points[a..self.ends[i]]
        })
    }

    /// Every segment (consecutive points of a polyline).
    fn segments(&self) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
        self.iter().flat_map(|w| w.windows(2).map(|s| (s[0], s[1])))
    }
}

impl<'a> IntoIterator for &'a Walls {
    type Item = &'a [[f64; 2]];
    type IntoIter = Box<dyn Iterator<Item = &'a [[f64; 2]]> + 'a>;
    fn into_iter(self) -> Self::IntoIter {
        Box::new(self.iter())
    }
}

impl From<Vec<Vec<[f64; 2]>>> for Walls {
    fn from(walls: Vec<Vec<[f64; 2]>>) -> Walls {
        let mut w = Walls::default();
        for p in &walls {
            w.push(p);
        }
        w
    }
}

/// A 2-D maze: world `size` (origin top-left, y down), `start` point, wall
/// polylines and optional rings (centre, radius, exit intervals).
#[derive(Debug, Clone)]
pub struct Maze {
    size: [f64; 2],
    start: [f64; 2],
    walls: Walls,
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
    /// a start inside the world, at least two points per wall polyline,
    /// sane rings. Any number of walls up to [`MAX_SEGMENTS`] segments
    /// builds in time linear in their number (see `grid.rs`); memory is
    /// sized first ([`crate::Error::Memory`] when it does not fit).
    pub fn new(
        size: [f64; 2],
        start: [f64; 2],
        walls: impl Into<Walls>,
        rings: Vec<Ring>,
    ) -> Result<Maze> {
        let walls = walls.into();
        if !(finite2(size) && size[0] > 0.0 && size[1] > 0.0 && size[0].max(size[1]) <= MAX_COORD) {
            return invalid(format!(
                "maze size must be two positive numbers up to {MAX_COORD:e}, got {size:?}"
            ));
        }
        let inside = (0.0..=size[0]).contains(&start[0]) && (0.0..=size[1]).contains(&start[1]);
        if !inside {
            return invalid(format!(
                "maze start must lie in the world [0, {}] x [0, {}], got {start:?}",
                size[0], size[1]
            ));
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
        let n_segments = walls.num_points() - walls.len();
        if n_segments >= MAX_SEGMENTS {
            return invalid(format!(
                "a maze has at most {MAX_SEGMENTS} wall segments, got {n_segments}"
            ));
        }
        let mut segments = memory::with_capacity(n_segments, "the maze's wall segments")?;
        segments.extend(walls.segments());
        // 32-unit cells: with the vectorised narrow phase (grid.rs) a cell's
        // segments cost less than walking to the next cell; measured on the
        // multimodal maze against 16, 24, 48 and 64: range-100 rays +20 %,
        // robot steps +15 %, planner paths +10 % over 16.
        let grid = SegmentGrid::new(&segments, 32.0)?;
        Ok(Maze {
            size,
            start,
            walls,
            rings,
            grid,
        })
    }

    /// A maze from walls given flat: `points` of all polylines one after
    /// the other and the number of points of each (`lengths`).
    pub fn from_flat(
        size: [f64; 2],
        start: [f64; 2],
        points: &[[f64; 2]],
        lengths: &[usize],
        rings: Vec<Ring>,
    ) -> Result<Maze> {
        let total = lengths.iter().try_fold(0usize, |a, &l| a.checked_add(l));
        if total != Some(points.len()) {
            return invalid(format!(
                "the wall lengths add up to {}, but {} points were given",
                total.map_or("more than 2^64".into(), |t| t.to_string()),
                points.len()
            ));
        }
        let mut walls = Walls::with_capacity(lengths.len(), points.len())?;
        let mut at = 0;
        for &l in lengths {
            walls.push(&points[at..at + l]);
            at += l;
        }
        Maze::new(size, start, walls, rings)
    }

    pub fn size(&self) -> [f64; 2] {
        self.size
    }
    pub fn start(&self) -> [f64; 2] {
        self.start
    }
    pub fn walls(&self) -> &Walls {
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
        let (s, c) = crate::fastmath::sin_cos(angle);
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

    /// Build, once per maze, the candidate lists that make
    /// [`Maze::raycast_fan`] and the single casts ([`Maze::raycast`],
    /// [`Maze::raycast_dir`]) fast for rays up to `range`; the first call
    /// decides the range (see `SegmentGrid::prepare_fans`). Answers are the
    /// same bits with or without them.
    pub fn prepare_fans(&self, range: f64) {
        self.grid.prepare_fans(range);
    }

    /// [`Maze::raycast_dir`] along each of the unit directions `dirs` from
    /// one origin, in one call (the same bits; after
    /// [`Maze::prepare_fans`] each ray tests a short candidate list, else
    /// the rays share their first grid cell's reads).
    #[inline]
    pub fn raycast_fan<const K: usize>(
        &self,
        origin: [f64; 2],
        dirs: [[f64; 2]; K],
        max_range: f64,
    ) -> [f64; K] {
        self.grid.raycast_fan(
            Vector::new(origin[0], origin[1]),
            dirs.map(|d| Vector::new(d[0], d[1])),
            max_range,
        )
    }

    /// [`Self::raycast_fan`] compiled into the caller, for the caller's
    /// instruction set: the robot lanes' AVX2 and AVX-512 copies call it
    /// rather than dispatch at run time and call out. The same bits.
    #[inline(always)]
    pub(crate) fn raycast_fan_inline<const K: usize>(
        &self,
        origin: [f64; 2],
        dirs: [[f64; 2]; K],
        max_range: f64,
    ) -> [f64; K] {
        self.grid.fan(
            Vector::new(origin[0], origin[1]),
            dirs.map(|d| Vector::new(d[0], d[1])),
            max_range,
        )
    }

    /// [`Self::disc_hits`] compiled into the caller (see
    /// [`Self::raycast_fan_inline`]).
    #[inline(always)]
    pub(crate) fn disc_hits_inline(&self, center: [f64; 2], radius: f64) -> bool {
        self.grid.disc(Vector::new(center[0], center[1]), radius)
    }

    /// Whether the segment a–b touches any wall.
    #[inline]
    pub fn segment_hits(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let d = Vector::new(b[0] - a[0], b[1] - a[1]);
        let len = d.length(); // sqrt, not hypot: this is the planner's hot path
        if len > 0.0 && len.is_finite() {
            return self.grid.ray_hits(Vector::new(a[0], a[1]), d / len, len);
        }
        self.segment_hits_rare(a, b)
    }

    /// [`Self::segment_hits`] for a point segment, NaN input, or a length
    /// that overflowed (huge finite coordinates): scaled so that no
    /// intermediate overflows; NaN never reports a clear path.
    #[cold]
    fn segment_hits_rare(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let (mut d, mut scale) = (Vector::new(b[0] - a[0], b[1] - a[1]), 1.0);
        let mut norm = d.x.hypot(d.y);
        if !norm.is_finite() {
            d = Vector::new(b[0] * 0.25 - a[0] * 0.25, b[1] * 0.25 - a[1] * 0.25);
            (norm, scale) = (d.x.hypot(d.y), 4.0);
        }
        if norm == 0.0 {
            return self.grid.disc_hits(Vector::new(a[0], a[1]), 0.0);
        }
        if !norm.is_finite() || !(a[0].is_finite() && a[1].is_finite()) {
            return true;
        }
        // The length may overflow to infinity: the ray is then clipped to
        // the grid's box, beyond which there are no walls.
        self.grid
            .ray_hits(Vector::new(a[0], a[1]), d / norm, norm * scale)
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
    /// Scanline even-odd fill: each closed outline's segments add their
    /// crossings to the rows they span, each row is filled from its sorted
    /// crossings, so the cost is pixels + crossings rather than pixels ×
    /// segments. The answer is the same as [`Maze::inside_wall`] per pixel
    /// centre (same crossing formula, same half-open rule).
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
        let closed = || {
            self.walls
                .iter()
                .filter(|w| w.len() > 2 && w[0] == w[w.len() - 1])
                .flat_map(|w| w.windows(2))
        };
        // Rows whose centre y = (i + 0.5)·res a segment may cross (checked
        // exactly below), clamped to the image.
        // (An empty range is i0 = i1 + 1.)
        let rows_of = |a: [f64; 2], b: [f64; 2]| -> std::ops::Range<usize> {
            let (lo, hi) = (a[1].min(b[1]), a[1].max(b[1]));
            let i0 = ((lo / resolution - 0.5).floor() - 1.0).max(0.0);
            let i1 = ((hi / resolution - 0.5).ceil() + 2.0).min(h as f64);
            i0 as usize..(i1.max(i0) as usize)
        };
        let mut crossings_total = 0u128;
        for s in closed() {
            crossings_total += rows_of(s[0], s[1]).len() as u128;
        }
        if crossings_total > 4 * MAX_PIXELS as u128 {
            return invalid(format!(
                "rasterizing at resolution {resolution} means {crossings_total} row crossings; \
                 use a coarser resolution"
            ));
        }
        let mut rows: Vec<Vec<f64>> = vec![Vec::new(); h];
        for s in closed() {
            let (a, b) = (s[0], s[1]);
            let range = rows_of(a, b);
            for (i, row) in rows
                .iter_mut()
                .enumerate()
                .take(range.end)
                .skip(range.start)
            {
                let y = (i as f64 + 0.5) * resolution;
                if (a[1] > y) != (b[1] > y) {
                    row.push(a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1]));
                }
            }
        }
        let mut img: Vec<bool> = memory::zeroed(w * h, "the rasterized image")?;
        for (i, xs) in rows.iter_mut().enumerate() {
            xs.sort_by(f64::total_cmp);
            // Inside when an odd number of crossings lie strictly right of
            // the pixel centre (inside_wall's `p.x < x`).
            let mut k = 0;
            for j in 0..w {
                let x = (j as f64 + 0.5) * resolution;
                while k < xs.len() && xs[k] <= x {
                    k += 1;
                }
                img[i * w + j] = (xs.len() - k) % 2 == 1;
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
    fn rasterize_agrees_with_inside_wall() {
        let mut rng = crate::rng::Rng::new(3);
        let mut walls = vec![];
        for _ in 0..12 {
            let c = [100.0 * rng.next(), 80.0 * rng.next()];
            let k = 3 + (rng.bits() % 5) as usize;
            let mut w: Vec<[f64; 2]> = (0..k)
                .map(|_| {
                    [
                        c[0] + 30.0 * rng.next() - 15.0,
                        c[1] + 30.0 * rng.next() - 15.0,
                    ]
                })
                .collect();
            w.push(w[0]);
            walls.push(w);
        }
        walls.push(vec![[0.0, 0.0], [50.0, 50.0]]); // open: never filled
        let m = Maze::new([100.0, 80.0], [1.0, 1.0], walls, vec![]).unwrap();
        for res in [1.0, 0.7, 3.0] {
            let (h, w, img) = m.rasterize(res).unwrap();
            let mut inside = 0;
            for i in 0..h {
                for j in 0..w {
                    let p = [(j as f64 + 0.5) * res, (i as f64 + 0.5) * res];
                    assert_eq!(img[i * w + j], m.inside_wall(p), "pixel {i} {j} at {res}");
                    inside += img[i * w + j] as usize;
                }
            }
            assert!(inside > 10, "{inside}");
        }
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
