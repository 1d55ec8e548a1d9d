//! Uniform-grid broad phase over wall segments (parry2d `Segment`s), with an
//! inlined narrow phase (ray vs segment, point vs segment) that the tests
//! check against parry2d's own queries; the inlined one is what made the
//! robot's range finders fast enough (a parry call per candidate segment was
//! half of a robot step). A grid rather than parry's BVH because
//! the walls are many short, evenly spread segments and every query is local
//! (range-100 rays, a radius-4 disc): walking a few cells beats a tree descent.
//!
//! One concept in four parts: the grid and its cells here, `build.rs`
//! (building it), `walk.rs` (the queries and their walks through the cells),
//! `narrow.rs` (one cell's segments against a ray or a disc); `fans.rs`
//! holds the range finders' candidate lists.

use parry2d_f64::math::Vector;
use parry2d_f64::shape::Segment;

use crate::error::{Error, Result};
use crate::memory;

mod build;
mod fans;
mod narrow;
mod walk;

use fans::FanLists;
use narrow::{point_dist2, point_dist2_lanes};
#[cfg(test)]
use narrow::{point_segment_dist2, ray_segment};
use walk::within;

#[derive(Debug, Clone)]
pub struct SegmentGrid {
    segments: Vec<Segment>,
    lo: Vector,
    hi: Vector,
    cell: f64,
    nx: usize,
    ny: usize,
    inv_cell: f64,
    /// The segments of each cell (list c is cell c).
    lists: Lists,
    /// Per cell, a lower bound on the distance from any of its points to any
    /// segment: (k - 1)·cell for a cell k cells (Chebyshev) from the nearest
    /// cell that holds a segment, 0 near walls. Rays jump across such empty
    /// space and discs far from walls answer at once.
    clear: Vec<f64>,
    /// Per cell, [`SUB`]² sub-cells (row-major, one cache line per cell): a
    /// lower bound on the distance from any point of the sub-cell to any
    /// segment, in units of `cell / FINE_UNITS`, saturated at [`FINE_CAP`]
    /// (half a cell). Most robot discs near walls are still a few units
    /// clear of them; this answers those without the cell's segments.
    /// Empty when the walls would make it too costly to build.
    fine: Vec<u8>,
    /// The range finders' candidate lists ([`fans`]), built by the first
    /// [`SegmentGrid::prepare_fans`]; `None` inside when they do not apply.
    fans: std::sync::OnceLock<Option<FanLists>>,
}

/// Lists of segment copies in CSR layout, the grid's cells' and the range
/// finders' candidate lists ([`fans`]) alike: list k is
/// `blocks[starts[k]..starts[k + 1]]`, stored by value so a list's
/// candidates are one contiguous read.
#[derive(Debug, Clone, Default)]
struct Lists {
    starts: Vec<u32>,
    blocks: Vec<Block>,
    /// Per copy (block-major, lane-minor), the index of its segment in the
    /// grid's `segments`; [`PADDING`] for the lanes that pad a list's last
    /// block.
    seg_of: Vec<u32>,
}

impl Lists {
    /// List k's blocks and their segment indices (one per lane).
    #[inline(always)]
    fn get(&self, k: usize) -> (&[Block], &[u32]) {
        let (a, b) = (self.starts[k] as usize, self.starts[k + 1] as usize);
        (&self.blocks[a..b], &self.seg_of[a * LANES..b * LANES])
    }
}

/// A ray's walk through the grid's cells (Amanatides & Woo): the ray, its
/// clipped end `t1`, the current cell, the ray parameters of its next
/// vertical and horizontal edges and between two of them, and where the
/// ray entered the cell (or started in it).
#[derive(Debug, Clone, Copy)]
struct Walk {
    origin: Vector,
    dir: Vector,
    inv: Vector,
    t1: f64,
    i: usize,
    j: usize,
    sx: isize,
    sy: isize,
    tx: f64,
    ty: f64,
    dtx: f64,
    dty: f64,
    t_enter: f64,
}

/// Segments of one cell, [`LANES`] at a time, as a structure of arrays:
/// start point `a` and direction `e = b − a` (computed as the narrow phase
/// did, so the bits are the same). The narrow phase runs over a block's
/// lanes without branches, which the compiler turns into vector code
/// (the old one-`Segment`-at-a-time loop, with a select per segment, was
/// most of a ray cast). Padding lanes have `a = NaN`, so they never hit.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Block {
    ax: [f64; LANES],
    ay: [f64; LANES],
    ex: [f64; LANES],
    ey: [f64; LANES],
}

const LANES: usize = 4;
const PADDING: u32 = u32::MAX;

/// Sub-cells per cell side in the fine clearance map.
const SUB: usize = 8;
/// The fine map's unit is `cell / FINE_UNITS`, its largest value
/// `FINE_CAP` units (half a cell): enough for a robot's disc, and it keeps
/// each segment's share of the building local.
const FINE_UNITS: f64 = 256.0;
const FINE_CAP: u8 = 128;
/// Most sub-cell updates the fine map may take to build (a few tenths of
/// a second) and most cells it covers (16 MiB); a maze that needs more
/// goes without it.
const FINE_WORK: usize = 1 << 26;
const FINE_CELLS: usize = 1 << 18;

impl Block {
    const EMPTY: Block = Block {
        ax: [f64::NAN; LANES],
        ay: [f64::NAN; LANES],
        ex: [1.0; LANES],
        ey: [1.0; LANES],
    };
}

/// Most cells a grid may hold, and the per-cell segment copies it aims
/// for (a maze with more segments gets up to two copies per segment).
const MAX_CELLS: f64 = (1 << 20) as f64;
const MAX_COPIES: usize = 1 << 23;
/// Most segments a maze may have: per-cell copies are indexed by `u32`.
pub const MAX_SEGMENTS: usize = 1 << 31;

impl SegmentGrid {
    pub fn num_segments(&self) -> usize {
        self.segments.len()
    }

    #[inline]
    fn cell_of(&self, p: Vector) -> (usize, usize) {
        // `as usize` saturates (negative and NaN give 0) and truncates, which
        // is floor for the non-negative values that remain; it avoids a libm
        // `floor` call on baseline x86-64.
        let i = ((p.x - self.lo.x) * self.inv_cell) as usize;
        let j = ((p.y - self.lo.y) * self.inv_cell) as usize;
        (i.min(self.nx - 1), j.min(self.ny - 1))
    }

    /// The blocks of cell c and their segment indices.
    #[inline]
    fn cell_blocks(&self, c: usize) -> (&[Block], &[u32]) {
        self.lists.get(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry2d_f64::query::{PointQuery, Ray, RayCast};

    use crate::rng::Rng;

    /// Ray casts and disc tests of the grid (with its empty-space jumps)
    /// against brute force over every segment.
    fn check_against_brute_force(segs: &[([f64; 2], [f64; 2])], size: f64, seed: u64) {
        let grid = SegmentGrid::new(segs, 8.0).unwrap();
        // The robot's grid and fans: 32-unit cells, lists for range 100.
        let listed = SegmentGrid::new(segs, 32.0).unwrap();
        listed.prepare_fans(100.0);
        assert!(listed.lists().is_some());
        let all: Vec<Segment> = segs
            .iter()
            .map(|(a, b)| Segment::new(Vector::new(a[0], a[1]), Vector::new(b[0], b[1])))
            .collect();
        let mut rng = Rng::new(seed);
        let mut hits = 0;
        for _ in 0..20_000 {
            let o = Vector::new(
                size * (1.2 * rng.next() - 0.1),
                size * (1.2 * rng.next() - 0.1),
            );
            let ang = std::f64::consts::TAU * rng.next();
            let dir = Vector::new(ang.cos(), ang.sin());
            let range = if rng.next() < 0.2 {
                1e300
            } else {
                150.0 * rng.next()
            };
            let brute = all
                .iter()
                .filter_map(|s| ray_segment(o, dir, s, range))
                .fold(f64::INFINITY, f64::min);
            let got = grid.raycast(o, dir, range);
            assert_eq!(got, brute, "ray from {o:?} along {dir:?}, range {range}");
            // The baseline copy (what a CPU without AVX2 runs).
            assert_eq!(grid.cast::<false>(o, dir, range), got);
            let parry = all
                .iter()
                .filter_map(|s| s.cast_local_ray(&Ray::new(o, dir), range, true))
                .fold(f64::INFINITY, f64::min);
            assert!(
                got == parry || (got - parry).abs() < 1e-9,
                "{got} vs parry {parry}"
            );
            hits += got.is_finite() as usize;
            // A fan of three rays from the origin gives each ray's cast,
            // by both copies (the first ray is this one).
            let turn = |a: f64| Vector::new((ang + a).cos(), (ang + a).sin());
            let dirs = [dir, turn(-0.8 * rng.next()), turn(0.8 * rng.next())];
            let each = dirs.map(|d| grid.raycast(o, d, range));
            assert_eq!(grid.raycast_fan(o, dirs, range), each, "fan from {o:?}");
            assert_eq!(grid.fan(o, dirs, range), each);
            // Through the candidate lists where the range allows (the
            // others walk), by both copies.
            assert_eq!(
                listed.raycast_fan(o, dirs, range),
                each,
                "listed fan from {o:?}, range {range}"
            );
            assert_eq!(listed.fan(o, dirs, range), each);
            let r = 10.0 * rng.next();
            let near = all.iter().any(|s| s.distance_to_local_point(o, true) < r);
            let d_min = all
                .iter()
                .map(|s| s.distance_to_local_point(o, true))
                .fold(f64::INFINITY, f64::min);
            if (d_min - r).abs() > 1e-9 {
                assert_eq!(grid.disc_hits(o, r), near, "disc at {o:?} radius {r}");
                // The baseline copy.
                assert_eq!(grid.disc(o, r), near);
            }
        }
        assert!(hits > 1000, "{hits}");
    }

    /// The multimodal maze's wall segments, moved by `shift` on both axes.
    fn multimodal_segments(shift: f64) -> Vec<([f64; 2], [f64; 2])> {
        crate::maze::multimodal::multimodal()
            .walls()
            .iter()
            .flat_map(|w| w.windows(2).map(|s| (s[0], s[1])))
            .map(|(a, b)| ([a[0] + shift, a[1] + shift], [b[0] + shift, b[1] + shift]))
            .collect()
    }

    /// The fine clearance map bounds the distance to the walls from below,
    /// and not by much more than a sub-cell; discs a few ulps either side
    /// of the nearest wall get the exact test's answer, also far from the
    /// origin (where rounding is coarser).
    #[test]
    fn fine_clearance_is_a_tight_lower_bound() {
        for shift in [0.0, 3e6] {
            let segs = multimodal_segments(shift);
            let grid = SegmentGrid::new(&segs, 32.0).unwrap();
            assert!(!grid.fine.is_empty());
            let cap = FINE_CAP as f64 * grid.cell / FINE_UNITS;
            let slack = 2.0 * (grid.cell / SUB as f64) * std::f64::consts::FRAC_1_SQRT_2
                + grid.cell / FINE_UNITS
                + 1e-5 * (1.0 + shift);
            let mut rng = Rng::new(5);
            let mut answered = 0;
            for _ in 0..20_000 {
                // A point of the grid's box (the map covers it; disc_hits
                // answers discs outside it by their cells).
                let (lo, hi) = (grid.lo, grid.hi);
                let p = Vector::new(
                    lo.x + (hi.x - lo.x) * rng.next(),
                    lo.y + (hi.y - lo.y) * rng.next(),
                );
                let exact = |r: f64| {
                    segs.iter().any(|(a, b)| {
                        let (a, b) = (Vector::new(a[0], a[1]), Vector::new(b[0], b[1]));
                        point_dist2(p, a, b - a) < r * r
                    })
                };
                let d = segs
                    .iter()
                    .map(|(a, b)| {
                        let (a, b) = (Vector::new(a[0], a[1]), Vector::new(b[0], b[1]));
                        point_dist2(p, a, b - a)
                    })
                    .fold(f64::INFINITY, f64::min)
                    .sqrt();
                let bound = grid.fine_bound(p);
                assert!(bound <= d, "bound {bound} above the distance {d} at {p:?}");
                assert!(
                    bound >= d.min(cap) - slack,
                    "bound {bound} far below {d} at {p:?}"
                );
                answered += (bound > 4.0) as usize;
                for k in -3i64..=3 {
                    let r = f64::from_bits((d.to_bits() as i64 + k) as u64);
                    assert_eq!(grid.disc_hits(p, r), exact(r), "disc at {p:?}, radius {r}");
                }
            }
            // The map answers most radius-4 discs of this maze by itself.
            assert!(answered > 9_000, "{answered}");
        }
    }

    /// A sparse maze over a large world gets no fine map (it would be
    /// mostly empty space) and answers discs by its cells as before.
    #[test]
    fn large_sparse_grids_go_without_the_fine_map() {
        let segs = [([0.0, 0.0], [3.0, 1.0]), ([9e5, 8e5], [9e5 + 2.0, 8e5])];
        let grid = SegmentGrid::new(&segs, 1.0).unwrap();
        assert!(grid.nx * grid.ny > FINE_CELLS);
        assert!(grid.fine.is_empty());
        assert_eq!(grid.fine_bound(Vector::new(1.0, 5.0)), 0.0);
        assert!(grid.disc_hits(Vector::new(1.5, 1.5), 1.0));
        assert!(!grid.disc_hits(Vector::new(1.5, 3.0), 1.0));
        assert!(grid.disc_hits(Vector::new(9e5 + 1.0, 8e5 + 0.5), 0.6));
    }

    #[test]
    fn grid_queries_match_brute_force() {
        check_against_brute_force(&multimodal_segments(0.0), 400.0, 99);
        // Random long and short segments, axis-parallel ones included.
        let mut rng = Rng::new(7);
        let mut segs = vec![];
        for k in 0..60 {
            let a = [400.0 * rng.next(), 400.0 * rng.next()];
            let len = if k % 3 == 0 { 200.0 } else { 20.0 };
            let b = match k % 5 {
                0 => [a[0] + len * rng.next(), a[1]],
                1 => [a[0], a[1] + len * rng.next()],
                _ => [
                    a[0] + len * (rng.next() - 0.5),
                    a[1] + len * (rng.next() - 0.5),
                ],
            };
            segs.push((a, b));
        }
        check_against_brute_force(&segs, 400.0, 5);
    }

    /// Robot-like fans (three rays 45° apart, range 100) from the
    /// multimodal maze's free space, also off-grid and at its box's edges,
    /// and with the maze moved far from the origin (where rounding is
    /// coarser): the lists give each ray's walk; directions the lists do
    /// not cover (longer than unit, zero, NaN) and longer ranges walk.
    #[test]
    fn fans_through_lists_match_the_walk() {
        for shift in [0.0, 3e6] {
            fans_through_lists_match_the_walk_at(shift);
        }
    }

    fn fans_through_lists_match_the_walk_at(shift: f64) {
        let segs = multimodal_segments(shift);
        let walked = SegmentGrid::new(&segs, 32.0).unwrap();
        let listed = SegmentGrid::new(&segs, 32.0).unwrap();
        listed.prepare_fans(100.0);
        // The first range prepared stays.
        listed.prepare_fans(10.0);
        assert_eq!(listed.lists().map(|l| l.range()), Some(100.0));
        let mut rng = Rng::new(21);
        let (lo, hi) = (listed.lo, listed.hi);
        let mut hits = 0;
        for k in 0..50_000 {
            let o = match k % 10 {
                // On the box's edges and corners.
                0 => Vector::new(
                    if rng.next() < 0.5 { lo.x } else { hi.x },
                    lo.y + (hi.y - lo.y) * rng.next(),
                ),
                1 => Vector::new(
                    lo.x + (hi.x - lo.x) * rng.next(),
                    if rng.next() < 0.5 { lo.y } else { hi.y },
                ),
                2 => Vector::new(hi.x, hi.y),
                _ => Vector::new(
                    shift - 20.0 + 440.0 * rng.next(),
                    shift - 20.0 + 440.0 * rng.next(),
                ),
            };
            let h = std::f64::consts::TAU * rng.next();
            let at = |a: f64| Vector::new((h + a).cos(), (h + a).sin());
            let mut dirs = [
                at(-0.25 * std::f64::consts::PI),
                at(0.0),
                at(0.25 * std::f64::consts::PI),
            ];
            match k % 50 {
                7 => dirs[1] = dirs[1] * 1.5,
                8 => dirs[0] = Vector::ZERO,
                9 => dirs[2] = Vector::new(f64::NAN, 0.0),
                10 => dirs[1] = Vector::new(0.0, -1.0),
                11 => dirs[1] = Vector::new(-1.0, -0.0),
                _ => {}
            }
            let range = if k % 7 == 0 {
                150.0
            } else {
                100.0 * rng.next()
            };
            let each = dirs.map(|d| walked.cast::<false>(o, d, range));
            // Single casts through the lists too.
            assert_eq!(
                dirs.map(|d| listed.raycast(o, d, range).to_bits()),
                each.map(f64::to_bits)
            );
            let got = listed.raycast_fan(o, dirs, range);
            assert_eq!(
                got.map(f64::to_bits),
                each.map(f64::to_bits),
                "fan from {o:?} along {dirs:?}, range {range}"
            );
            assert_eq!(
                listed.fan(o, dirs, range).map(f64::to_bits),
                each.map(f64::to_bits)
            );
            hits += each.iter().filter(|d| d.is_finite()).count();
        }
        assert!(hits > 30_000, "{hits}");
    }

    /// Lists are not built where they cannot help: no walls, a range that
    /// is not a positive number or longer than 8 cells, or too many lists.
    #[test]
    fn fan_lists_are_skipped_where_they_do_not_apply() {
        let segs = [([0.0, 0.0], [10.0, 0.0]), ([0.0, 5.0], [10.0, 7.0])];
        for range in [0.0, -1.0, f64::NAN, f64::INFINITY, 8.0 * 32.0 + 1.0] {
            let grid = SegmentGrid::new(&segs, 32.0).unwrap();
            grid.prepare_fans(range);
            assert!(grid.lists().is_none(), "range {range}");
        }
        let grid = SegmentGrid::new(&segs, 32.0).unwrap();
        grid.prepare_fans(8.0 * 32.0);
        assert!(grid.lists().is_some());
        let empty = SegmentGrid::new(&[], 32.0).unwrap();
        empty.prepare_fans(100.0);
        assert!(empty.lists().is_none());
        assert_eq!(
            empty.raycast_fan(Vector::ZERO, [Vector::X], 100.0),
            [f64::INFINITY]
        );
        // 4 000 short walls in the multimodal maze's box: lists of about 20
        // blocks, over 16 MiB in all; the fans walk.
        let mut rng = Rng::new(3);
        let dense: Vec<_> = (0..4000)
            .map(|_| {
                let (x, y, a) = (400.0 * rng.next(), 400.0 * rng.next(), 7.0 * rng.next());
                ([x, y], [x + 5.0 * a.cos(), y + 5.0 * a.sin()])
            })
            .collect();
        let grid = SegmentGrid::new(&dense, 32.0).unwrap();
        grid.prepare_fans(100.0);
        assert!(grid.lists().is_none());
        let dirs = [Vector::X, Vector::Y, -Vector::X];
        let o = Vector::new(200.0, 200.0);
        assert_eq!(
            grid.raycast_fan(o, dirs, 100.0),
            dirs.map(|d| grid.cast::<false>(o, d, 100.0))
        );
        // A grid of 2^20 cells (each 1 unit) would need 2^27 lists.
        let wide = [
            ([0.0, 0.0], [1022.0, 0.0]),
            ([0.0, 1022.0], [1022.0, 1022.0]),
        ];
        let grid = SegmentGrid::new(&wide, 1.0).unwrap();
        grid.prepare_fans(4.0);
        assert!(grid.lists().is_none());
    }

    #[test]
    fn parallel_and_collinear_rays_match_brute_force() {
        // Axis-parallel walls on a lattice and rays along the axes from
        // lattice points: most candidates are parallel or collinear (the
        // narrow phase's slow path), some cells hold more than one block.
        let mut segs = vec![];
        for k in 0..40 {
            let (x, y) = ((k % 8) as f64 * 10.0, (k / 8) as f64 * 10.0);
            segs.push(([x, y], [x + 5.0, y]));
            segs.push(([x, y], [x, y + 5.0]));
            segs.push(([x + 1.0, y + 1.0], [x + 3.0, y + 1.0]));
        }
        let grid = SegmentGrid::new(&segs, 16.0).unwrap();
        let listed = SegmentGrid::new(&segs, 16.0).unwrap();
        listed.prepare_fans(60.0);
        assert!(listed.lists().is_some());
        let all: Vec<Segment> = segs
            .iter()
            .map(|(a, b)| Segment::new(Vector::new(a[0], a[1]), Vector::new(b[0], b[1])))
            .collect();
        let mut hits = 0;
        for k in 0..2000 {
            let o = Vector::new((k % 83) as f64 - 2.0, (k / 83 % 53) as f64 - 2.0);
            let dir = [
                Vector::new(1.0, 0.0),
                Vector::new(0.0, 1.0),
                Vector::new(-1.0, 0.0),
                Vector::new(0.0, -1.0),
            ][k % 4];
            let brute = all
                .iter()
                .filter_map(|s| ray_segment(o, dir, s, 60.0))
                .fold(f64::INFINITY, f64::min);
            assert_eq!(
                grid.raycast(o, dir, 60.0),
                brute,
                "from {o:?} along {dir:?}"
            );
            assert_eq!(grid.ray_hits(o, dir, 60.0), brute.is_finite());
            // Fans along the axes: parallel and collinear segments in the
            // shared first cell.
            let dirs = [dir, Vector::new(dir.y, -dir.x), Vector::new(-dir.y, dir.x)];
            let each = dirs.map(|d| grid.raycast(o, d, 60.0));
            assert_eq!(grid.raycast_fan(o, dirs, 60.0), each, "fan from {o:?}");
            assert_eq!(grid.fan(o, dirs, 60.0), each);
            assert_eq!(
                listed.raycast_fan(o, dirs, 60.0),
                each,
                "listed fan from {o:?}"
            );
            assert_eq!(listed.fan(o, dirs, 60.0), each);
            hits += brute.is_finite() as usize;
        }
        assert!(hits > 500, "{hits}");
    }

    #[test]
    fn narrow_phase_agrees_with_parry() {
        let mut rng = Rng::new(12345);
        let mut hits = 0;
        for i in 0..200_000 {
            let v = |r: &mut Rng| Vector::new(20.0 * r.next() - 10.0, 20.0 * r.next() - 10.0);
            let (a, mut b, o) = (v(&mut rng), v(&mut rng), v(&mut rng));
            if i % 10 == 0 {
                b = a; // degenerate segments
            }
            let s = Segment::new(a, b);
            let ang = std::f64::consts::TAU * rng.next();
            let dir = Vector::new(ang.cos(), ang.sin());
            let range = 15.0 * rng.next();
            let ours = ray_segment(o, dir, &s, range);
            let theirs = s.cast_local_ray(&Ray::new(o, dir), range, true);
            match (ours, theirs) {
                (Some(x), Some(y)) => {
                    hits += 1;
                    assert!((x - y).abs() < 1e-9, "{x} vs {y}");
                }
                (None, None) => {}
                // Grazing rays may differ at the end points, within rounding.
                (x, y) => {
                    let t = x.or(y).unwrap();
                    let p = o + dir * t;
                    let d = s.distance_to_local_point(p, true);
                    assert!(d < 1e-9 || (t - range).abs() < 1e-9, "{x:?} vs {y:?}");
                }
            }
            let d2 = point_segment_dist2(o, &s);
            let d = s.distance_to_local_point(o, true);
            assert!((d2.sqrt() - d).abs() < 1e-9);
            // The disc test's lane copy gives the same bits.
            let mut blk = Block::EMPTY;
            let e = s.b - s.a;
            (blk.ax[1], blk.ay[1], blk.ex[1], blk.ey[1]) = (a.x, a.y, e.x, e.y);
            assert_eq!(point_dist2_lanes(o, &blk, 1).to_bits(), d2.to_bits());
            assert!(point_dist2_lanes(o, &blk, 0).is_nan(), "padding lane");
        }
        assert!(hits > 10_000);
        // Collinear: a segment ahead on the ray, one behind, one around the origin.
        let dir = Vector::new(1.0, 0.0);
        let o = Vector::new(0.0, 0.0);
        let ahead = Segment::new(Vector::new(5.0, 0.0), Vector::new(3.0, 0.0));
        assert_eq!(ray_segment(o, dir, &ahead, 10.0), Some(3.0));
        assert_eq!(ray_segment(o, dir, &ahead, 2.0), None);
        let behind = Segment::new(Vector::new(-5.0, 0.0), Vector::new(-3.0, 0.0));
        assert_eq!(ray_segment(o, dir, &behind, 10.0), None);
        let around = Segment::new(Vector::new(-1.0, 0.0), Vector::new(1.0, 0.0));
        assert_eq!(ray_segment(o, dir, &around, 10.0), Some(0.0));
    }
}
