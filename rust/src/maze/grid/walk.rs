//! The queries: ray casts (Amanatides & Woo walks through the cells, or
//! the range finders' candidate lists), whether a ray hits, and disc tests;
//! each compiled for AVX2 where the CPU has it.

use parry2d_f64::math::Vector;

use super::*;

impl SegmentGrid {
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
        if crate::cpu::has(crate::cpu::Level::Avx2) {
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
    pub(super) fn lists(&self) -> Option<&FanLists> {
        self.fans.get().and_then(Option::as_ref)
    }

    crate::cpu::simd_copy! { avx2:
    pub(super) unsafe fn fan_avx2<const K: usize>(
        &self,
        origin: Vector,
        dirs: [Vector; K],
        max_range: f64,
    ) -> [f64; K] {
        self.fan(origin, dirs, max_range)
    }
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
    pub(super) fn cast_dispatch<const ANY: bool>(
        &self,
        origin: Vector,
        dir: Vector,
        max_range: f64,
    ) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has(crate::cpu::Level::Avx2) {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.cast_avx2::<ANY>(origin, dir, max_range) };
        }
        self.cast::<ANY>(origin, dir, max_range)
    }

    crate::cpu::simd_copy! { avx2:
    pub(super) unsafe fn cast_avx2<const ANY: bool>(
        &self,
        origin: Vector,
        dir: Vector,
        max_range: f64,
    ) -> f64 {
        self.cast::<ANY>(origin, dir, max_range)
    }
    }

    /// The walk of a ray through the grid from its first cell: `None`
    /// when the ray misses the grid's box (or there is nothing to hit).
    #[inline(always)]
    pub(super) fn start_walk(&self, origin: Vector, dir: Vector, max_range: f64) -> Option<Walk> {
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
    pub(super) fn inside(&self, p: Vector) -> bool {
        p.x >= self.lo.x && p.x <= self.hi.x && p.y >= self.lo.y && p.y <= self.hi.y
    }

    /// Ray parameter of the walk's next vertical (`ax` 0) or horizontal
    /// (`ax` 1) cell edge from cell index `idx` on that axis.
    #[inline(always)]
    pub(super) fn edge(&self, w: &Walk, ax: usize, idx: usize) -> f64 {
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
    pub(super) fn next_cell(&self, w: &mut Walk, best: f64) -> bool {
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
    pub(super) fn walk<const ANY: bool>(&self, w: &mut Walk, max_range: f64, mut best: f64) -> f64 {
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
    pub(super) fn cast<const ANY: bool>(&self, origin: Vector, dir: Vector, max_range: f64) -> f64 {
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
        if crate::cpu::has(crate::cpu::Level::Avx2) {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.disc_avx2(center, radius) };
        }
        self.disc(center, radius)
    }

    crate::cpu::simd_copy! { avx2:
    pub(super) unsafe fn disc_avx2(&self, center: Vector, radius: f64) -> bool {
        self.disc(center, radius)
    }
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
                for blk in self.cell_blocks(j * self.nx + i).0 {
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
pub(super) fn within(best: f64, max_range: f64) -> f64 {
    if best <= max_range {
        best
    } else {
        f64::INFINITY
    }
}
