//! Building the grid: the cell size, the per-cell segment copies (CSR),
//! the empty-space clearance and the fine sub-cell map.

use parry2d_f64::math::Vector;
use parry2d_f64::shape::Segment;

use super::*;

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
            lists: Lists::default(),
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

    pub(super) fn set_cell(&mut self, cell: f64, nx: usize, ny: usize) {
        self.cell = cell;
        self.inv_cell = 1.0 / cell;
        self.nx = nx;
        self.ny = ny;
    }

    /// The cell range a segment's bounding box (padded by 1e-9) covers.
    #[inline]
    pub(super) fn cell_range(&self, s: &Segment) -> ((usize, usize), (usize, usize)) {
        let eps = Vector::splat(1e-9);
        (
            self.cell_of(s.a.min(s.b) - eps),
            self.cell_of(s.a.max(s.b) + eps),
        )
    }

    /// Per-cell copies the current cell size gives, counting stops once
    /// past `limit`.
    pub(super) fn count_copies(&self, limit: usize) -> usize {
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
    pub(super) fn fill(&mut self) -> Result<()> {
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
        self.lists = Lists {
            starts,
            blocks,
            seg_of,
        };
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
    pub(super) fn fine_clearance(&self) -> Result<Vec<u8>> {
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
    pub(super) fn fine_index(&self, gx: usize, gy: usize) -> usize {
        ((gy / SUB) * self.nx + gx / SUB) * SUB * SUB + (gy % SUB) * SUB + gx % SUB
    }

    /// The fine map's lower bound on the distance from `p` to any segment,
    /// for `p` inside the grid's box [lo, hi]; 0 without a fine map.
    #[inline(always)]
    pub(super) fn fine_bound(&self, p: Vector) -> f64 {
        if self.fine.is_empty() {
            return 0.0;
        }
        let inv_sub = self.inv_cell * SUB as f64;
        let gx = (((p.x - self.lo.x) * inv_sub) as usize).min(self.nx * SUB - 1);
        let gy = (((p.y - self.lo.y) * inv_sub) as usize).min(self.ny * SUB - 1);
        self.fine[self.fine_index(gx, gy)] as f64 * (self.cell / FINE_UNITS)
    }
}

/// Per cell, (k - 1)·cell where k is the Chebyshev distance in cells to the
/// nearest cell holding a segment (two-pass distance transform), 0 for
/// k <= 1. Every segment lies in the cells its bounding box covers, so all
/// cells within k - 1 of this one are empty and every point of it is at
/// least (k - 1)·cell from any segment.
pub(super) fn clearance(count: &[u32], nx: usize, ny: usize, cell: f64, any: bool) -> Vec<f64> {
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
