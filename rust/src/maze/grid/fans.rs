//! Candidate lists for fans of range finders: per small cell and per
//! direction bucket, every wall segment that a ray from that cell, along a
//! direction of that bucket, could reach within the robot's laser range.
//!
//! A range finder then tests one short list (about 3 blocks in the multimodal
//! maze) in a straight loop instead of walking the grid cell by cell: the
//! walk's loop exits and its cell-to-cell chain were most of a cast's time.
//! The nearest hit over a list is the nearest hit over all segments (the
//! list holds every segment the ray can touch, and each is tested with the
//! walk's own arithmetic), so the answer has the same bits as the walk's,
//! which the tests check against brute force.
//!
//! The region a list must cover is the cell swept along the bucket's cone
//! of directions up to the range: the Minkowski sum of the cell (a box) and
//! a triangle that contains the cone's circular sector. A segment goes in
//! the list unless a separating axis (the box's, the triangle's or the
//! segment's normal) shows it misses that region by more than a margin far
//! above rounding.

use parry2d_f64::math::Vector;

use super::{Block, Lists, SegmentGrid, LANES, PADDING};

/// Direction buckets, by diamond angle (a quarter of them per quadrant).
const BUCKETS: usize = 32;
/// List cells per grid cell side: smaller cells give shorter lists
/// (measured on the multimodal maze: 4.9 blocks per list with the grid's
/// 32-unit cells, 3.0 with 16-unit ones, 2.1 with 8-unit ones, for twice
/// and four times the memory; 16 units were as fast as 8).
const SPLIT: usize = 2;
/// Most lists (their index), most blocks in all lists (16 MiB) and most
/// candidate tests while building (a few tenths of a second): a maze that
/// needs more walks the grid instead.
const MAX_LISTS: usize = 1 << 20;
const MAX_BLOCKS: usize = 1 << 17;
const MAX_WORK: usize = 1 << 24;
/// Longest range the lists are built for, in grid cells: longer rays would
/// make lists of most of the maze.
const MAX_RANGE_CELLS: f64 = 8.0;
/// The cones are widened by this angle on each side (radians), far above
/// the rounding of a direction's bucket.
const WIDEN: f64 = 1e-9;

#[derive(Debug, Clone)]
pub(super) struct FanLists {
    /// The range the lists cover (rays up to it may use them).
    range: f64,
    nx: usize,
    ny: usize,
    inv_cell: f64,
    /// List `c · BUCKETS + b`: the candidates of cell c's bucket b.
    lists: Lists,
}

/// The point of the unit diamond (|x| + |y| = 1) at diamond angle `a` in
/// [0, 4] (1 per quadrant, counter-clockwise from +x): bucket b's cone is
/// spanned by the points at 4b / BUCKETS and 4(b + 1) / BUCKETS.
fn diamond_point(a: f64) -> Vector {
    if a <= 1.0 {
        Vector::new(1.0 - a, a)
    } else if a <= 2.0 {
        Vector::new(1.0 - a, 2.0 - a)
    } else if a <= 3.0 {
        Vector::new(a - 3.0, 2.0 - a)
    } else {
        Vector::new(a - 3.0, a - 4.0)
    }
}

/// The direction bucket of `d`: its quadrant, then which eighth (for 32
/// buckets) of the quadrant's diamond edge it points to, by comparisons
/// (no division or `atan2` on the range finder's path; their rounding
/// near a boundary is far inside [`WIDEN`]).
#[inline(always)]
fn bucket(d: Vector) -> usize {
    const PER: usize = BUCKETS / 4;
    let (ax, ay) = (d.x.abs(), d.y.abs());
    let (xn, yn) = (d.x < 0.0, d.y < 0.0);
    let num = if xn ^ yn { ax } else { ay } * PER as f64;
    let q = ax + ay;
    let quadrant = match (xn, yn) {
        (false, false) => 0,
        (true, false) => 1,
        (true, true) => 2,
        (false, true) => 3,
    };
    let mut f = 0;
    for k in 1..PER {
        f += (num >= k as f64 * q) as usize;
    }
    quadrant * PER + f
}

/// Whether the lists may answer a ray along `d`: a direction of at most
/// unit length (the lists reach `range` along unit directions), not zero,
/// not NaN.
#[inline(always)]
fn usable(d: Vector) -> bool {
    let n2 = d.x * d.x + d.y * d.y;
    n2 > 0.0 && n2 <= 1.0 + 1e-12
}

/// Lower and upper end of a point set's projection on `axis`.
fn project(points: &[Vector], axis: Vector) -> (f64, f64) {
    points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let v = p.dot(axis);
            (lo.min(v), hi.max(v))
        })
}

impl FanLists {
    /// The lists of `grid` for rays up to `range`, or `None` when they do
    /// not apply (no segments, a range that is not a positive number or is
    /// more than [`MAX_RANGE_CELLS`] cells) or would be too large or too
    /// slow to build.
    pub(super) fn build(grid: &SegmentGrid, range: f64) -> Option<FanLists> {
        if grid.segments.is_empty() || !(range > 0.0 && range <= MAX_RANGE_CELLS * grid.cell) {
            return None;
        }
        let (nx, ny) = (grid.nx * SPLIT, grid.ny * SPLIT);
        if nx.checked_mul(ny)?.checked_mul(BUCKETS)? > MAX_LISTS {
            return None;
        }
        let cell = grid.cell / SPLIT as f64;
        let scale = 1.0 + grid.lo.abs().max(grid.hi.abs()).max_element();
        let margin = 1e-6 * scale;
        let perp = |v: Vector| Vector::new(-v.y, v.x);
        // Per bucket: a triangle with its apex at 0 that holds every ray of
        // the (widened) cone up to `range`, and its edges' normals. Its far
        // side is tangent to the range's circle at the cone's middle, so the
        // sector lies inside it.
        let cones: Vec<([Vector; 3], [Vector; 3])> = (0..BUCKETS)
            .map(|b| {
                let p0 = diamond_point(4.0 * b as f64 / BUCKETS as f64);
                let p1 = diamond_point(4.0 * (b + 1) as f64 / BUCKETS as f64);
                let from = p0.y.atan2(p0.x) - WIDEN;
                let span = (p0.x * p1.y - p0.y * p1.x).atan2(p0.dot(p1)) + 2.0 * WIDEN;
                let reach = range * (1.0 + 1e-9) / (0.5 * span).cos() + margin;
                let u0 = Vector::new(from.cos(), from.sin());
                let u1 = Vector::new((from + span).cos(), (from + span).sin());
                let tri = [Vector::ZERO, u0 * reach, u1 * reach];
                (tri, [perp(u0), perp(u1), perp(u1 - u0).normalize()])
            })
            .collect();
        let mut starts = Vec::with_capacity(nx * ny * BUCKETS + 1);
        starts.push(0u32);
        let (mut blocks, mut seg_of) = (Vec::new(), Vec::new());
        let mut seen = vec![usize::MAX; grid.segments.len()];
        let mut candidates = Vec::new();
        let mut work = 0usize;
        for c in 0..nx * ny {
            let (i, j) = ((c % nx) as f64, (c / nx) as f64);
            let lo = grid.lo + Vector::new(i * cell, j * cell) - Vector::splat(margin);
            let hi =
                grid.lo + Vector::new((i + 1.0) * cell, (j + 1.0) * cell) + Vector::splat(margin);
            let corners = [lo, Vector::new(hi.x, lo.y), Vector::new(lo.x, hi.y), hi];
            for (b, (tri, normals)) in cones.iter().enumerate() {
                let key = c * BUCKETS + b;
                // The region's extent along an axis (a Minkowski sum's is
                // the sum of its parts'), widened by the margin.
                let span = |axis: Vector| {
                    let (b0, b1) = project(&corners, axis);
                    let (t0, t1) = project(tri, axis);
                    (b0 + t0 - margin, b1 + t1 + margin)
                };
                // Its own axes: the box's, the triangle's edges'.
                let axes = [Vector::X, Vector::Y, normals[0], normals[1], normals[2]];
                let spans = axes.map(span);
                // Candidates: the segments of the grid cells under the
                // region's bounding box, each once.
                let ((x0, x1), (y0, y1)) = (spans[0], spans[1]);
                let (ci0, cj0) = grid.cell_of(Vector::new(x0, y0));
                let (ci1, cj1) = grid.cell_of(Vector::new(x1, y1));
                candidates.clear();
                for cj in cj0..=cj1 {
                    for ci in ci0..=ci1 {
                        let g = cj * grid.nx + ci;
                        for &k in grid.cell_blocks(g).1 {
                            if k != PADDING && seen[k as usize] != key {
                                seen[k as usize] = key;
                                candidates.push(k);
                            }
                        }
                    }
                }
                work += candidates.len();
                if work > MAX_WORK {
                    return None;
                }
                // In segment order, so that a list does not depend on the
                // grid's layout.
                candidates.sort_unstable();
                let mut n = 0;
                for &k in &candidates {
                    let s = &grid.segments[k as usize];
                    let e = s.b - s.a;
                    let apart = |axis: Vector, (r0, r1): (f64, f64)| {
                        let (s0, s1) = project(&[s.a, s.b], axis);
                        s1 < r0 || s0 > r1
                    };
                    let mut separated = axes.iter().zip(&spans).any(|(&axis, &r)| apart(axis, r));
                    if !separated && (e.x != 0.0 || e.y != 0.0) {
                        let own = perp(e).normalize();
                        separated = apart(own, span(own));
                    }
                    if separated {
                        continue;
                    }
                    if n % LANES == 0 {
                        if blocks.len() == MAX_BLOCKS {
                            return None;
                        }
                        blocks.push(Block::EMPTY);
                        seg_of.extend([PADDING; LANES]);
                    }
                    let (last, l) = (blocks.len() - 1, n % LANES);
                    let blk = &mut blocks[last];
                    // As the grid stores them (the same bits in the narrow phase).
                    (blk.ax[l], blk.ay[l], blk.ex[l], blk.ey[l]) = (s.a.x, s.a.y, e.x, e.y);
                    seg_of[last * LANES + l] = k;
                    n += 1;
                }
                starts.push(blocks.len() as u32);
            }
        }
        Some(FanLists {
            range,
            nx,
            ny,
            inv_cell: 1.0 / cell,
            lists: Lists {
                starts,
                blocks,
                seg_of,
            },
        })
    }

    /// The list cell of `origin`, or `None` when the lists cannot answer
    /// rays from it up to `max_range` (outside the grid's box, or longer
    /// than the lists' range).
    #[inline(always)]
    pub(super) fn cell(&self, grid: &SegmentGrid, origin: Vector, max_range: f64) -> Option<usize> {
        if !(max_range <= self.range) || !grid.inside(origin) {
            return None;
        }
        // `as usize` truncates (the origin is inside the box, so this is
        // floor) and saturates.
        let i = ((origin.x - grid.lo.x) * self.inv_cell) as usize;
        let j = ((origin.y - grid.lo.y) * self.inv_cell) as usize;
        Some(j.min(self.ny - 1) * self.nx + i.min(self.nx - 1))
    }

    /// The nearest hit within `max_range` along `dir` from `origin` in
    /// list cell `c` (from [`FanLists::cell`]), or `None` for a direction
    /// the lists do not cover (then the ray walks).
    #[inline(always)]
    pub(super) fn cast(
        &self,
        grid: &SegmentGrid,
        c: usize,
        origin: Vector,
        dir: Vector,
        max_range: f64,
    ) -> Option<f64> {
        if !usable(dir) {
            return None;
        }
        let k = c * BUCKETS + bucket(dir);
        let (blocks, seg_of) = self.lists.get(k);
        let [hit] = grid.block_hits(blocks, seg_of, origin, [dir], max_range);
        Some(super::within(hit, max_range))
    }

    /// The range the lists were built for.
    #[cfg(test)]
    pub(super) fn range(&self) -> f64 {
        self.range
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Buckets follow the angle round the circle, and each direction
    /// lies in the cone its bucket's list is built for.
    #[test]
    fn buckets_match_their_cones() {
        let mut last = 0;
        for k in 0..=100_000 {
            let a = std::f64::consts::TAU * k as f64 / 100_000.0;
            let b = bucket(Vector::new(a.cos(), a.sin()));
            assert!(b < BUCKETS);
            if k < 100_000 {
                assert!(b >= last, "{a}: {b} after {last}");
                last = b;
            }
            let p0 = diamond_point(4.0 * b as f64 / BUCKETS as f64);
            let p1 = diamond_point(4.0 * (b + 1) as f64 / BUCKETS as f64);
            let u = Vector::new(a.cos(), a.sin());
            // Between the cone's edges (both cross products non-negative, to rounding).
            let c0 = p0.x * u.y - p0.y * u.x;
            let c1 = u.x * p1.y - u.y * p1.x;
            assert!(c0 >= -1e-12 && c1 >= -1e-12, "{a}: bucket {b}");
        }
        // The axes' own directions, with either sign of zero: a direction
        // between two quadrants goes to the one whose sign tests it passes
        // (−0 counts as positive), at that quadrant's start or end.
        let q = BUCKETS / 4;
        for (d, b) in [
            (Vector::new(1.0, 0.0), 0),
            (Vector::new(1.0, -0.0), 0),
            (Vector::new(0.0, 1.0), q - 1),
            (Vector::new(-0.0, 1.0), q - 1),
            (Vector::new(-1.0, 0.0), 2 * q - 1),
            (Vector::new(-1.0, -0.0), 2 * q - 1),
            (Vector::new(0.0, -1.0), 3 * q),
            (Vector::new(-0.0, -1.0), 3 * q),
            (Vector::new(1.0, -1e-300), 4 * q - 1),
        ] {
            assert_eq!(bucket(d), b, "{d:?}");
        }
    }

    #[test]
    fn only_unit_or_shorter_directions_use_the_lists() {
        assert!(usable(Vector::new(0.6, 0.8)));
        assert!(usable(Vector::new(1e-3, 0.0)));
        assert!(!usable(Vector::new(0.0, 0.0)));
        assert!(!usable(Vector::new(1.0, 1.0)));
        assert!(!usable(Vector::new(f64::NAN, 0.0)));
        assert!(!usable(Vector::new(f64::INFINITY, 0.0)));
    }
}
