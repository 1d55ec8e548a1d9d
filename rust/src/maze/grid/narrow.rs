//! The narrow phase: rays and discs against one cell's segments (a block
//! of four lanes at a time), and the exact ray–segment and point–segment
//! tests the tests check against parry2d's own queries.

use parry2d_f64::math::Vector;
use parry2d_f64::shape::Segment;

use super::*;

impl SegmentGrid {
    /// Nearest hit among cell c's segments for each of the rays from
    /// `origin` along `dirs` (a fan's rays read each block once).
    #[inline(always)]
    pub(super) fn cell_hits<const K: usize>(
        &self,
        c: usize,
        origin: Vector,
        dirs: [Vector; K],
        max_range: f64,
    ) -> [f64; K] {
        let (blocks, seg_of) = self.cell_blocks(c);
        self.block_hits(blocks, seg_of, origin, dirs, max_range)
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
    pub(super) fn block_hits<const K: usize>(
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
    pub(super) fn hit_parallel(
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
}

#[inline(always)]
pub(super) fn cross(a: Vector, b: Vector) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Ray parameter t = (w×e)/den of a non-parallel crossing when it lies in
/// [0, max_range] and within the segment (u = (w×d)/den in [0, 1]), else
/// infinity; one reciprocal and a select, no data-dependent branch.
#[inline(always)]
pub(super) fn crossing(den: f64, we: f64, wd: f64, max_range: f64) -> f64 {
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
pub(super) fn ray_segment(origin: Vector, dir: Vector, s: &Segment, max_range: f64) -> Option<f64> {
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
pub(super) fn point_segment_dist2(p: Vector, s: &Segment) -> f64 {
    point_dist2(p, s.a, s.b - s.a)
}

/// Squared distance from `p` to the segment from `a` along `e`. Written
/// with selects (the clamp, and a division computed whether or not it is
/// used) so that a block's lanes vectorise in the wall test; a degenerate
/// segment (`e` = 0) gives the distance to `a`.
#[inline(always)]
pub(super) fn point_dist2(p: Vector, a: Vector, e: Vector) -> f64 {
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
pub(super) fn point_dist2_lanes(p: Vector, blk: &Block, l: usize) -> f64 {
    point_dist2(
        p,
        Vector::new(blk.ax[l], blk.ay[l]),
        Vector::new(blk.ex[l], blk.ey[l]),
    )
}
