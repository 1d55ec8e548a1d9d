//! Uniform-grid broad phase over wall segments (parry2d `Segment`s), with an
//! inlined narrow phase (ray vs segment, point vs segment) that the tests
//! check against parry2d's own queries; the inlined one is what made the
//! robot's range finders fast enough (a parry call per candidate segment was
//! half of a robot step). A grid rather than parry's BVH because
//! the walls are many short, evenly spread segments and every query is local
//! (range-100 rays, a radius-4 disc): walking a few cells beats a tree descent.

use parry2d_f64::math::Vector;
use parry2d_f64::shape::Segment;

use crate::error::{Error, Result};
use crate::memory;

mod fans;
use fans::FanLists;

#[derive(Debug, Clone)]
pub struct SegmentGrid {
    segments: Vec<Segment>,
    lo: Vector,
    hi: Vector,
    cell: f64,
    nx: usize,
    ny: usize,
    inv_cell: f64,
    /// CSR layout: the segments of cell c are in blocks[starts[c]..starts[c + 1]],
    /// stored by value so a cell's candidates are one contiguous read.
    starts: Vec<u32>,
    blocks: Vec<Block>,
    /// Per copy (block-major, lane-minor), the index of its segment in
    /// `segments`; [`PADDING`] for the lanes that pad a cell's last block.
    seg_of: Vec<u32>,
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
    /// The grid over `segments`, starting from cells of side `cell` and
    /// growing them until the grid is small: at most 2^20 cells and at most
    /// max(2^23, 2 n) per-cell copies of the n segments. Each try costs
    /// O(n) and doubles the cell, and a single cell (n copies) always
    /// passes, so building ends after at most ~log2(extent / cell) tries.
    /// Memory is sized before it is allocated ([`Error::Memory`] otherwise).
    pub fn new(segments: &[([f64; 2], [f64; 2])], cell: f64) -> Result<SegmentGrid> {
        let n = segments.len();
        if n >= MAX_SEGMENTS {
            return Err(Error::Invalid(format!(
                "a maze has at most {MAX_SEGMENTS} wall segments, got {n}"
            )));
        }
        let mut segs: Vec<Segment> = memory::with_capacity(n, "the maze's wall segments")?;
        segs.extend(
            segments
                .iter()
                .map(|(a, b)| Segment::new(Vector::new(a[0], a[1]), Vector::new(b[0], b[1]))),
        );
        let mut lo = Vector::splat(f64::INFINITY);
        let mut hi = Vector::splat(f64::NEG_INFINITY);
        for s in &segs {
            lo = lo.min(s.a.min(s.b));
            hi = hi.max(s.a.max(s.b));
        }
        if segs.is_empty() {
            lo = Vector::ZERO;
            hi = Vector::ZERO;
        }
        // Pad so that points on the outline fall strictly inside the grid.
        lo -= Vector::splat(1.0);
        hi += Vector::splat(1.0);
        let mut grid = SegmentGrid {
            segments: segs,
            lo,
            hi,
            cell,
            nx: 1,
            ny: 1,
            inv_cell: 1.0 / cell,
            starts: vec![],
            blocks: vec![],
            seg_of: vec![],
            clear: vec![],
            fine: vec![],
            fans: std::sync::OnceLock::new(),
        };
        // Grow the cell until the grid and its per-cell copies stay small:
        // walls spread far apart (or long diagonal ones) must not allocate
        // gigabytes. The copies are counted exactly (as they will be filled).
        let copy_limit = MAX_COPIES.max(2 * n);
        let mut cell = cell;
        loop {
            let nx = (((hi.x - lo.x) / cell).ceil() as usize).max(1);
            let ny = (((hi.y - lo.y) / cell).ceil() as usize).max(1);
            let single = nx == 1 && ny == 1;
            if single || (nx as f64) * (ny as f64) <= MAX_CELLS {
                grid.set_cell(cell, nx, ny);
                let copies = grid.count_copies(copy_limit);
                if single || copies <= copy_limit {
                    break;
                }
            }
            cell *= 2.0;
        }
        grid.fill()?;
        Ok(grid)
    }

    fn set_cell(&mut self, cell: f64, nx: usize, ny: usize) {
        self.cell = cell;
        self.inv_cell = 1.0 / cell;
        self.nx = nx;
        self.ny = ny;
    }

    /// The cell range a segment's bounding box (padded by 1e-9) covers.
    #[inline]
    fn cell_range(&self, s: &Segment) -> ((usize, usize), (usize, usize)) {
        let eps = Vector::splat(1e-9);
        (
            self.cell_of(s.a.min(s.b) - eps),
            self.cell_of(s.a.max(s.b) + eps),
        )
    }

    /// Per-cell copies the current cell size gives, counting stops once
    /// past `limit`.
    fn count_copies(&self, limit: usize) -> usize {
        let mut copies = 0usize;
        for s in &self.segments {
            let ((i0, j0), (i1, j1)) = self.cell_range(s);
            copies = copies.saturating_add((i1 - i0 + 1).saturating_mul(j1 - j0 + 1));
            if copies > limit {
                break;
            }
        }
        copies
    }

    /// Fill the CSR layout (counting sort: count per cell, prefix sums of
    /// the blocks each cell needs, place) and the clearance map.
    fn fill(&mut self) -> Result<()> {
        let cells = self.nx * self.ny;
        let mut count: Vec<u32> = memory::zeroed(cells, "the maze grid's cells")?;
        for s in &self.segments {
            let ((i0, j0), (i1, j1)) = self.cell_range(s);
            for j in j0..=j1 {
                for i in i0..=i1 {
                    count[j * self.nx + i] += 1;
                }
            }
        }
        let mut starts: Vec<u32> = memory::zeroed(cells + 1, "the maze grid's cells")?;
        let mut total = 0usize;
        for c in 0..cells {
            total += (count[c] as usize).div_ceil(LANES);
            if total > u32::MAX as usize / LANES {
                return Err(Error::Invalid(
                    "the maze's walls need more grid copies than fit an index".into(),
                ));
            }
            starts[c + 1] = total as u32;
        }
        let mut blocks: Vec<Block> =
            memory::with_capacity(total, "the maze grid's segment copies")?;
        blocks.resize(total, Block::EMPTY);
        let mut seg_of: Vec<u32> =
            memory::with_capacity(total * LANES, "the maze grid's segment copies")?;
        seg_of.resize(total * LANES, PADDING);
        // Next free copy of each cell, counted in lanes.
        let mut next: Vec<usize> = starts[..cells]
            .iter()
            .map(|&b| b as usize * LANES)
            .collect();
        for (k, s) in self.segments.iter().enumerate() {
            let ((i0, j0), (i1, j1)) = self.cell_range(s);
            let e = s.b - s.a;
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let c = j * self.nx + i;
                    let (b, l) = (next[c] / LANES, next[c] % LANES);
                    let blk = &mut blocks[b];
                    (blk.ax[l], blk.ay[l], blk.ex[l], blk.ey[l]) = (s.a.x, s.a.y, e.x, e.y);
                    seg_of[next[c]] = k as u32;
                    next[c] += 1;
                }
            }
        }
        self.clear = clearance(
            &count,
            self.nx,
            self.ny,
            self.cell,
            !self.segments.is_empty(),
        );
        self.starts = starts;
        self.blocks = blocks;
        self.seg_of = seg_of;
        self.fine = self.fine_clearance()?;
        Ok(())
    }

    /// The fine clearance map (see [`SegmentGrid::fine`]): each segment
    /// lowers the sub-cells within the cap of it to its distance from the
    /// sub-cell's centre minus the half diagonal and a margin far above
    /// rounding (so a point that rounds into a neighbouring sub-cell is
    /// still covered), floored to the unit. Empty without segments, for
    /// more than [`FINE_CELLS`] cells, or when it would take more than
    /// [`FINE_WORK`] updates.
    fn fine_clearance(&self) -> Result<Vec<u8>> {
        if self.segments.is_empty() || self.nx * self.ny > FINE_CELLS {
            return Ok(vec![]);
        }
        let sub = self.cell / SUB as f64;
        let unit = self.cell / FINE_UNITS;
        let half_diag = sub * std::f64::consts::FRAC_1_SQRT_2;
        let scale = 1.0 + self.lo.abs().max(self.hi.abs()).max_element();
        let margin = 1e-6 * scale;
        let reach = FINE_CAP as f64 * unit + half_diag + margin;
        let (gnx, gny) = (self.nx * SUB, self.ny * SUB);
        // The sub-cells within `reach` of a segment's bounding box.
        let region = |s: &Segment| {
            let at = |v: f64, lo: f64, n: usize| (((v - lo) / sub).max(0.0) as usize).min(n - 1);
            let (a, b) = (
                s.a.min(s.b) - Vector::splat(reach),
                s.a.max(s.b) + Vector::splat(reach),
            );
            (
                (at(a.x, self.lo.x, gnx), at(a.y, self.lo.y, gny)),
                (at(b.x, self.lo.x, gnx), at(b.y, self.lo.y, gny)),
            )
        };
        let mut work = 0usize;
        for s in &self.segments {
            let ((x0, y0), (x1, y1)) = region(s);
            work = work.saturating_add((x1 - x0 + 1) * (y1 - y0 + 1));
            if work > FINE_WORK {
                return Ok(vec![]);
            }
        }
        let len = self.nx * self.ny * SUB * SUB;
        let mut fine: Vec<u8> = memory::with_capacity(len, "the maze grid's fine clearance")?;
        fine.resize(len, FINE_CAP);
        for s in &self.segments {
            let ((x0, y0), (x1, y1)) = region(s);
            let e = s.b - s.a;
            for gy in y0..=y1 {
                for gx in x0..=x1 {
                    let c = self.lo + Vector::new((gx as f64 + 0.5) * sub, (gy as f64 + 0.5) * sub);
                    let d = point_dist2(c, s.a, e).sqrt() - half_diag - margin;
                    // `as u8` saturates; a negative or NaN bound gives 0.
                    let q = ((d / unit).floor() as u8).min(FINE_CAP);
                    let k = self.fine_index(gx, gy);
                    fine[k] = fine[k].min(q);
                }
            }
        }
        Ok(fine)
    }

    /// Index in the fine map of global sub-cell (gx, gy).
    #[inline(always)]
    fn fine_index(&self, gx: usize, gy: usize) -> usize {
        ((gy / SUB) * self.nx + gx / SUB) * SUB * SUB + (gy % SUB) * SUB + gx % SUB
    }

    /// The fine map's lower bound on the distance from `p` to any segment,
    /// for `p` inside the grid's box [lo, hi]; 0 without a fine map.
    #[inline(always)]
    fn fine_bound(&self, p: Vector) -> f64 {
        if self.fine.is_empty() {
            return 0.0;
        }
        let inv_sub = self.inv_cell * SUB as f64;
        let gx = (((p.x - self.lo.x) * inv_sub) as usize).min(self.nx * SUB - 1);
        let gy = (((p.y - self.lo.y) * inv_sub) as usize).min(self.ny * SUB - 1);
        self.fine[self.fine_index(gx, gy)] as f64 * (self.cell / FINE_UNITS)
    }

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

    /// The blocks of cell c and the index of their first one.
    #[inline]
    fn cell_blocks(&self, c: usize) -> (usize, &[Block]) {
        let (a, b) = (self.starts[c] as usize, self.starts[c + 1] as usize);
        (a, &self.blocks[a..b])
    }

    /// Nearest hit among cell c's segments for each of the rays from
    /// `origin` along `dirs` (a fan's rays read each block once).
    #[inline(always)]
    fn cell_hits<const K: usize>(
        &self,
        c: usize,
        origin: Vector,
        dirs: [Vector; K],
        max_range: f64,
    ) -> [f64; K] {
        let (first, blocks) = self.cell_blocks(c);
        self.block_hits(
            blocks,
            &self.seg_of[first * LANES..],
            origin,
            dirs,
            max_range,
        )
    }

    /// Nearest hit among the segments of `blocks` (`seg_of`: their lanes'
    /// segment indices) for each of the rays from `origin` along `dirs`.
    /// Each block's lanes run branch-free (one select per lane,
    /// vectorised); a near-parallel segment, rare, is then handled by
    /// [`ray_segment`]. The tests are joined with `&`, not `&&`: with three
    /// rays, `&&` compiled to branches. The per-ray results are gathered in
    /// plain loops, as an `array::from_fn` closure there stopped the block
    /// loop from vectorising.
    #[inline(always)]
    fn block_hits<const K: usize>(
        &self,
        blocks: &[Block],
        seg_of: &[u32],
        origin: Vector,
        dirs: [Vector; K],
        max_range: f64,
    ) -> [f64; K] {
        let mut best = [[f64::INFINITY; LANES]; K];
        let mut parallel = [[false; LANES]; K];
        for blk in blocks {
            for k in 0..K {
                let dir = dirs[k];
                for l in 0..LANES {
                    let (ex, ey) = (blk.ex[l], blk.ey[l]);
                    let (wx, wy) = (blk.ax[l] - origin.x, blk.ay[l] - origin.y);
                    let den = dir.x * ey - dir.y * ex;
                    let we = wx * ey - wy * ex;
                    let wd = wx * dir.y - wy * dir.x;
                    let near = !(den.abs() > 1e-12 * (ex.abs() + ey.abs()));
                    let inv = 1.0 / den;
                    let (t, u) = (we * inv, wd * inv);
                    let ok = (t >= 0.0) & (t <= max_range) & (u >= 0.0) & (u <= 1.0) & !near;
                    best[k][l] = if ok & (t < best[k][l]) { t } else { best[k][l] };
                    parallel[k][l] |= near;
                }
            }
        }
        let mut hits = [f64::INFINITY; K];
        for k in 0..K {
            let mut hit = best[k][0];
            for &b in &best[k][1..] {
                hit = if b < hit { b } else { hit };
            }
            if parallel[k].iter().any(|&p| p) {
                hit = hit.min(self.hit_parallel(blocks, seg_of, origin, dirs[k], max_range));
            }
            hits[k] = hit;
        }
        hits
    }

    /// The near-parallel segments of `blocks`, through [`ray_segment`].
    #[cold]
    #[inline(never)]
    fn hit_parallel(
        &self,
        blocks: &[Block],
        seg_of: &[u32],
        origin: Vector,
        dir: Vector,
        max_range: f64,
    ) -> f64 {
        let mut hit = f64::INFINITY;
        for (b, blk) in blocks.iter().enumerate() {
            for l in 0..LANES {
                let (ex, ey) = (blk.ex[l], blk.ey[l]);
                let den = dir.x * ey - dir.y * ex;
                let k = seg_of[b * LANES + l];
                if !(den.abs() > 1e-12 * (ex.abs() + ey.abs())) && k != PADDING {
                    if let Some(t) = ray_segment(origin, dir, &self.segments[k as usize], max_range)
                    {
                        hit = hit.min(t);
                    }
                }
            }
        }
        hit
    }

    /// Distance along the unit direction `dir` to the first segment within
    /// `max_range`, or infinity. Walks the grid cells the ray crosses
    /// (Amanatides & Woo) and stops once the best hit is inside the cells
    /// seen; after [`Self::prepare_fans`] for a range of at least
    /// `max_range`, tests the ray's candidate list instead (a fan of one).
    pub fn raycast(&self, origin: Vector, dir: Vector, max_range: f64) -> f64 {
        let [d] = self.raycast_fan(origin, [dir], max_range);
        d
    }

    /// Whether the ray hits any segment within `max_range` (stops at the
    /// first hit found rather than looking for the nearest).
    pub fn ray_hits(&self, origin: Vector, dir: Vector, max_range: f64) -> bool {
        self.cast_dispatch::<true>(origin, dir, max_range)
            .is_finite()
    }

    /// [`Self::raycast`] along each of the unit directions `dirs` from one
    /// origin, the same bits as one cast at a time (a robot's range
    /// finders: one call for the three). After [`Self::prepare_fans`] for
    /// a range of at least `max_range`, each ray from inside the grid tests
    /// its candidate list ([`fans`]). Otherwise rays from an origin inside
    /// the grid start in one cell, whose segments are then read and tested
    /// for all of them at once, and each ray walks on alone from there.
    pub fn raycast_fan<const K: usize>(
        &self,
        origin: Vector,
        dirs: [Vector; K],
        max_range: f64,
    ) -> [f64; K] {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.fan_avx2(origin, dirs, max_range) };
        }
        self.fan(origin, dirs, max_range)
    }

    /// Build, once, the candidate lists that [`Self::raycast_fan`] uses
    /// for rays up to `range` (the robot's laser range: about 5 MB and
    /// 12 ms for the multimodal maze). The first call
    /// decides the range; fans longer than it walk the grid, as do all fans
    /// when the lists do not apply (more than 8 cells of range, or lists
    /// over 16 MiB). Thread-safe; the answers are the same bits either way.
    pub fn prepare_fans(&self, range: f64) {
        self.fans.get_or_init(|| FanLists::build(self, range));
    }

    /// The candidate lists, when built and applicable.
    #[cfg(test)]
    fn lists(&self) -> Option<&FanLists> {
        self.fans.get().and_then(Option::as_ref)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn fan_avx2<const K: usize>(
        &self,
        origin: Vector,
        dirs: [Vector; K],
        max_range: f64,
    ) -> [f64; K] {
        self.fan(origin, dirs, max_range)
    }

    /// [`Self::raycast_fan`] without the dispatch, compiled into the
    /// caller for the caller's instruction set (the copies here, and the
    /// robot lanes' AVX2 and AVX-512 loops); the same bits.
    #[inline(always)]
    pub(crate) fn fan<const K: usize>(
        &self,
        origin: Vector,
        dirs: [Vector; K],
        max_range: f64,
    ) -> [f64; K] {
        let mut out = [f64::INFINITY; K];
        if self.segments.is_empty() || !(max_range >= 0.0) {
            return out;
        }
        if let Some(lists) = self.fans.get().and_then(Option::as_ref) {
            if let Some(c) = lists.cell(self, origin, max_range) {
                for k in 0..K {
                    out[k] = match lists.cast(self, c, origin, dirs[k], max_range) {
                        Some(d) => d,
                        None => self.cast::<false>(origin, dirs[k], max_range),
                    };
                }
                return out;
            }
        }
        let (i, j) = self.cell_of(origin);
        let c = j * self.nx + i;
        if !self.inside(origin) || self.clear[c] >= 4.0 * self.cell {
            // Rays that start outside the box, or in empty space they jump
            // out of, walk alone from the start.
            for k in 0..K {
                out[k] = self.cast::<false>(origin, dirs[k], max_range);
            }
            return out;
        }
        let hits = self.cell_hits(c, origin, dirs, max_range);
        for k in 0..K {
            // Inside the box a walk always starts, in cell (i, j).
            if let Some(mut w) = self.start_walk(origin, dirs[k], max_range) {
                out[k] = if self.next_cell(&mut w, hits[k]) {
                    self.walk::<false>(&mut w, max_range, hits[k])
                } else {
                    within(hits[k], max_range)
                };
            }
        }
        out
    }

    /// [`Self::cast`] compiled for AVX2 where the CPU has it (a block's four
    /// lanes in one vector), the baseline copy elsewhere; the same bits
    /// either way (no fused multiply-add is generated).
    #[inline(always)]
    fn cast_dispatch<const ANY: bool>(&self, origin: Vector, dir: Vector, max_range: f64) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.cast_avx2::<ANY>(origin, dir, max_range) };
        }
        self.cast::<ANY>(origin, dir, max_range)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn cast_avx2<const ANY: bool>(
        &self,
        origin: Vector,
        dir: Vector,
        max_range: f64,
    ) -> f64 {
        self.cast::<ANY>(origin, dir, max_range)
    }

    /// The walk of a ray through the grid from its first cell: `None`
    /// when the ray misses the grid's box (or there is nothing to hit).
    #[inline(always)]
    fn start_walk(&self, origin: Vector, dir: Vector, max_range: f64) -> Option<Walk> {
        if self.segments.is_empty() || !(max_range >= 0.0) {
            return None;
        }
        // Clip the ray to the grid box (two divisions in all: they are on
        // the critical path of every range finder).
        let inv = Vector::new(1.0 / dir.x, 1.0 / dir.y);
        let (mut t0, mut t1) = (0.0f64, max_range);
        for ax in 0..2 {
            let (o, d, lo, hi) = (origin[ax], dir[ax], self.lo[ax], self.hi[ax]);
            if d.abs() < 1e-300 {
                if o < lo || o > hi {
                    return None;
                }
            } else {
                let (mut ta, mut tb) = ((lo - o) * inv[ax], (hi - o) * inv[ax]);
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
            }
        }
        if t0 > t1 {
            return None;
        }
        // An origin inside the box (every range finder's) starts in its own
        // cell: t0 is then 0 and `origin + dir·0` is `origin`; taking the
        // cell from the origin keeps the clip's division off that path.
        let (i, j) = self.cell_of(if self.inside(origin) {
            origin
        } else {
            origin + dir * t0
        });
        let step = |d: f64| if d > 0.0 { 1isize } else { -1isize };
        let dtx = if dir.x.abs() < 1e-300 {
            f64::INFINITY
        } else {
            self.cell * inv.x.abs()
        };
        let dty = if dir.y.abs() < 1e-300 {
            f64::INFINITY
        } else {
            self.cell * inv.y.abs()
        };
        let mut w = Walk {
            origin,
            dir,
            inv,
            t1,
            i,
            j,
            sx: step(dir.x),
            sy: step(dir.y),
            tx: 0.0,
            ty: 0.0,
            dtx,
            dty,
            t_enter: t0,
        };
        (w.tx, w.ty) = (self.edge(&w, 0, i), self.edge(&w, 1, j));
        Some(w)
    }

    /// Whether `p` lies in the grid's box.
    #[inline(always)]
    fn inside(&self, p: Vector) -> bool {
        p.x >= self.lo.x && p.x <= self.hi.x && p.y >= self.lo.y && p.y <= self.hi.y
    }

    /// Ray parameter of the walk's next vertical (`ax` 0) or horizontal
    /// (`ax` 1) cell edge from cell index `idx` on that axis.
    #[inline(always)]
    fn edge(&self, w: &Walk, ax: usize, idx: usize) -> f64 {
        let d = w.dir[ax];
        if d.abs() < 1e-300 {
            return f64::INFINITY;
        }
        let e = self.lo[ax] + (idx as f64 + if d > 0.0 { 1.0 } else { 0.0 }) * self.cell;
        (e - w.origin[ax]) * w.inv[ax]
    }

    /// After the walk's current cell gave `best`: move to the next cell,
    /// or `false` when the walk is over (the hit lies within the cells
    /// seen, the ray is past its range, or it leaves the grid).
    #[inline(always)]
    fn next_cell(&self, w: &mut Walk, best: f64) -> bool {
        let t_exit = if w.tx < w.ty { w.tx } else { w.ty };
        if best <= t_exit || t_exit > w.t1 {
            return false;
        }
        w.t_enter = t_exit;
        // Step in x or in y, written with selects: which one comes next
        // is a coin toss for the branch predictor.
        let along_x = w.tx < w.ty;
        let ni = w.i.wrapping_add(if along_x { w.sx as usize } else { 0 });
        let nj = w.j.wrapping_add(if along_x { 0 } else { w.sy as usize });
        // Leaving the grid (a wrapped -1 is huge too) ends the walk.
        if ni >= self.nx || nj >= self.ny {
            return false;
        }
        (w.i, w.j) = (ni, nj);
        w.tx += if along_x { w.dtx } else { 0.0 };
        w.ty += if along_x { 0.0 } else { w.dty };
        true
    }

    /// Walk on from the walk's current cell with the best hit so far
    /// `best`; the nearest hit within `max_range`, or infinity.
    #[inline(always)]
    fn walk<const ANY: bool>(&self, w: &mut Walk, max_range: f64, mut best: f64) -> f64 {
        loop {
            let c = w.j * self.nx + w.i;
            let clear = self.clear[c];
            if clear >= 4.0 * self.cell {
                // No wall within `clear` of any point of this cell: jump.
                w.t_enter += clear;
                if w.t_enter > w.t1 {
                    break;
                }
                (w.i, w.j) = self.cell_of(w.origin + w.dir * w.t_enter);
                (w.tx, w.ty) = (self.edge(w, 0, w.i), self.edge(w, 1, w.j));
                continue;
            }
            // Selects rather than `f64::min` (no NaN here: a cell's hit is a
            // distance or infinity), which costs a NaN test per call.
            let [hit] = self.cell_hits(c, w.origin, [w.dir], max_range);
            best = if hit < best { hit } else { best };
            if ANY && best.is_finite() {
                return best;
            }
            if !self.next_cell(w, best) {
                break;
            }
        }
        within(best, max_range)
    }

    #[inline(always)]
    fn cast<const ANY: bool>(&self, origin: Vector, dir: Vector, max_range: f64) -> f64 {
        match self.start_walk(origin, dir, max_range) {
            Some(mut w) => self.walk::<ANY>(&mut w, max_range, f64::INFINITY),
            None => f64::INFINITY,
        }
    }

    /// Whether any segment is closer than `radius` to `center` (for radius 0:
    /// whether the point lies on a segment). Compiled for AVX2 where the
    /// CPU has it, as the casts are.
    pub fn disc_hits(&self, center: Vector, radius: f64) -> bool {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.disc_avx2(center, radius) };
        }
        self.disc(center, radius)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn disc_avx2(&self, center: Vector, radius: f64) -> bool {
        self.disc(center, radius)
    }

    /// [`Self::disc_hits`] without the dispatch (see [`Self::fan`]).
    #[inline(always)]
    pub(crate) fn disc(&self, center: Vector, radius: f64) -> bool {
        if self.segments.is_empty() {
            return false;
        }
        if self.inside(center) {
            if self.fine_bound(center) > radius {
                return false;
            }
            let (i, j) = self.cell_of(center);
            if self.clear[j * self.nx + i] > radius {
                return false;
            }
        }
        let r = Vector::splat(radius.max(0.0) + 1e-9);
        let (i0, j0) = self.cell_of(center - r);
        let (i1, j1) = self.cell_of(center + r);
        for j in j0..=j1 {
            for i in i0..=i1 {
                for blk in self.cell_blocks(j * self.nx + i).1 {
                    // A block's lanes without a branch (vectorised), then
                    // one test of them all.
                    let mut hit = false;
                    for l in 0..LANES {
                        // Padding lanes (NaN) compare false.
                        let d2 = point_dist2_lanes(center, blk, l);
                        hit |= (d2 < radius * radius) | ((radius <= 0.0) & (d2 <= 1e-24));
                    }
                    if hit {
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// A walk's best hit, or infinity past `max_range`.
#[inline(always)]
fn within(best: f64, max_range: f64) -> f64 {
    if best <= max_range {
        best
    } else {
        f64::INFINITY
    }
}

/// Per cell, (k - 1)·cell where k is the Chebyshev distance in cells to the
/// nearest cell holding a segment (two-pass distance transform), 0 for
/// k <= 1. Every segment lies in the cells its bounding box covers, so all
/// cells within k - 1 of this one are empty and every point of it is at
/// least (k - 1)·cell from any segment.
fn clearance(count: &[u32], nx: usize, ny: usize, cell: f64, any: bool) -> Vec<f64> {
    let far = u32::MAX / 2;
    let mut k: Vec<u32> = count
        .iter()
        .map(|&n| if n == 0 { far } else { 0 })
        .collect();
    if !any {
        return vec![f64::INFINITY; nx * ny];
    }
    for j in 0..ny {
        for i in 0..nx {
            let mut v = k[j * nx + i];
            if i > 0 {
                v = v.min(k[j * nx + i - 1] + 1);
            }
            if j > 0 {
                for ii in i.saturating_sub(1)..(i + 2).min(nx) {
                    v = v.min(k[(j - 1) * nx + ii] + 1);
                }
            }
            k[j * nx + i] = v;
        }
    }
    for j in (0..ny).rev() {
        for i in (0..nx).rev() {
            let mut v = k[j * nx + i];
            if i + 1 < nx {
                v = v.min(k[j * nx + i + 1] + 1);
            }
            if j + 1 < ny {
                for ii in i.saturating_sub(1)..(i + 2).min(nx) {
                    v = v.min(k[(j + 1) * nx + ii] + 1);
                }
            }
            k[j * nx + i] = v;
        }
    }
    k.iter()
        .map(|&v| v.saturating_sub(1) as f64 * cell)
        .collect()
}

#[inline(always)]
fn cross(a: Vector, b: Vector) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Ray parameter t = (w×e)/den of a non-parallel crossing when it lies in
/// [0, max_range] and within the segment (u = (w×d)/den in [0, 1]), else
/// infinity; one reciprocal and a select, no data-dependent branch.
#[inline(always)]
fn crossing(den: f64, we: f64, wd: f64, max_range: f64) -> f64 {
    let inv = 1.0 / den;
    let (t, u) = (we * inv, wd * inv);
    let ok = t >= 0.0 && t <= max_range && u >= 0.0 && u <= 1.0;
    if ok {
        t
    } else {
        f64::INFINITY
    }
}

/// First `t` in [0, max_range] with `origin + t·dir` on the segment (`dir` a
/// unit vector), as parry's solid `cast_local_ray`: 0 when the origin lies on
/// the segment, the nearer end point's distance for a collinear segment ahead.
#[inline(always)]
fn ray_segment(origin: Vector, dir: Vector, s: &Segment, max_range: f64) -> Option<f64> {
    let e = s.b - s.a;
    let w = s.a - origin;
    let den = cross(dir, e);
    let we = cross(w, e);
    let wd = cross(w, dir);
    let scale = e.x.abs() + e.y.abs();
    if den.abs() > 1e-12 * scale {
        let t = crossing(den, we, wd, max_range);
        return t.is_finite().then_some(t);
    }
    // Parallel: a hit only when collinear.
    if wd.abs() > 1e-12 * (w.x.abs() + w.y.abs()).max(1.0) {
        return None;
    }
    let (t0, t1) = (w.dot(dir), (s.b - origin).dot(dir));
    let (lo, hi) = if t0 <= t1 { (t0, t1) } else { (t1, t0) };
    if hi < 0.0 {
        return None;
    }
    let t = lo.max(0.0);
    (t <= max_range).then_some(t)
}

/// Squared distance from `p` to the segment.
#[cfg(test)]
fn point_segment_dist2(p: Vector, s: &Segment) -> f64 {
    point_dist2(p, s.a, s.b - s.a)
}

/// Squared distance from `p` to the segment from `a` along `e`. Written
/// with selects (the clamp, and a division computed whether or not it is
/// used) so that a block's lanes vectorise in the wall test; a degenerate
/// segment (`e` = 0) gives the distance to `a`.
#[inline(always)]
fn point_dist2(p: Vector, a: Vector, e: Vector) -> f64 {
    let w = p - a;
    let ee = e.dot(e);
    let t = w.dot(e) / ee;
    let t = if t < 0.0 { 0.0 } else { t };
    let t = if t > 1.0 { 1.0 } else { t };
    let t = if ee > 0.0 { t } else { 0.0 };
    let q = w - e * t;
    q.dot(q)
}

/// [`point_dist2`] from `p` to lane `l` of a block.
#[inline(always)]
fn point_dist2_lanes(p: Vector, blk: &Block, l: usize) -> f64 {
    point_dist2(
        p,
        Vector::new(blk.ax[l], blk.ay[l]),
        Vector::new(blk.ex[l], blk.ey[l]),
    )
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
