//! Uniform-grid broad phase over wall segments; parry2d does the narrow phase
//! (ray vs segment, point vs segment). A grid rather than parry's BVH because
//! the walls are many short, evenly spread segments and every query is local
//! (range-100 rays, a radius-4 disc): walking a few cells beats a tree descent.

use parry2d_f64::math::Vector;
use parry2d_f64::query::PointQuery;
use parry2d_f64::shape::Segment;

#[derive(Debug, Clone)]
pub struct SegmentGrid {
    segments: Vec<Segment>,
    lo: Vector,
    hi: Vector,
    cell: f64,
    nx: usize,
    ny: usize,
    /// CSR layout: the segments of cell c are items[starts[c]..starts[c + 1]].
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl SegmentGrid {
    pub fn new(segments: &[([f64; 2], [f64; 2])], cell: f64) -> SegmentGrid {
        let segs: Vec<Segment> = segments
            .iter()
            .map(|(a, b)| Segment::new(Vector::new(a[0], a[1]), Vector::new(b[0], b[1])))
            .collect();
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
        let nx = (((hi.x - lo.x) / cell).ceil() as usize).max(1);
        let ny = (((hi.y - lo.y) / cell).ceil() as usize).max(1);
        let mut grid = SegmentGrid {
            segments: segs,
            lo,
            hi,
            cell,
            nx,
            ny,
            starts: vec![],
            items: vec![],
        };
        let mut per_cell: Vec<Vec<u32>> = vec![Vec::new(); nx * ny];
        for (k, s) in grid.segments.iter().enumerate() {
            let eps = Vector::splat(1e-9);
            let (i0, j0) = grid.cell_of(s.a.min(s.b) - eps);
            let (i1, j1) = grid.cell_of(s.a.max(s.b) + eps);
            for j in j0..=j1 {
                for i in i0..=i1 {
                    per_cell[j * nx + i].push(k as u32);
                }
            }
        }
        grid.starts.push(0);
        for c in per_cell {
            grid.items.extend(c);
            grid.starts.push(grid.items.len() as u32);
        }
        grid
    }

    pub fn num_segments(&self) -> usize {
        self.segments.len()
    }

    #[inline]
    fn cell_of(&self, p: Vector) -> (usize, usize) {
        // Truncation equals floor once clamped at 0 (and avoids a libm call).
        let i = (p.x - self.lo.x) / self.cell;
        let j = (p.y - self.lo.y) / self.cell;
        (
            (i.max(0.0) as usize).min(self.nx - 1),
            (j.max(0.0) as usize).min(self.ny - 1),
        )
    }

    #[inline]
    fn cell_items(&self, i: usize, j: usize) -> &[u32] {
        let c = j * self.nx + i;
        &self.items[self.starts[c] as usize..self.starts[c + 1] as usize]
    }

    /// Distance along the unit direction `dir` to the first segment within
    /// `max_range`, or infinity. Walks the grid cells the ray crosses
    /// (Amanatides & Woo) and stops once the best hit is inside the cells seen.
    pub fn raycast(&self, origin: Vector, dir: Vector, max_range: f64) -> f64 {
        if self.segments.is_empty() || !(max_range >= 0.0) {
            return f64::INFINITY;
        }
        // Clip the ray to the grid box.
        let (mut t0, mut t1) = (0.0f64, max_range);
        for ax in 0..2 {
            let (o, d, lo, hi) = (origin[ax], dir[ax], self.lo[ax], self.hi[ax]);
            if d.abs() < 1e-300 {
                if o < lo || o > hi {
                    return f64::INFINITY;
                }
            } else {
                let (mut ta, mut tb) = ((lo - o) / d, (hi - o) / d);
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
            }
        }
        if t0 > t1 {
            return f64::INFINITY;
        }
        let (mut i, mut j) = self.cell_of(origin + dir * t0);
        let step = |d: f64| if d > 0.0 { 1isize } else { -1isize };
        let next = |ax: usize, idx: usize| -> (f64, f64) {
            let d = dir[ax];
            if d.abs() < 1e-300 {
                return (f64::INFINITY, f64::INFINITY);
            }
            let edge = self.lo[ax] + (idx as f64 + if d > 0.0 { 1.0 } else { 0.0 }) * self.cell;
            ((edge - origin[ax]) / d, self.cell / d.abs())
        };
        let (mut tx, dtx) = next(0, i);
        let (mut ty, dty) = next(1, j);
        let (sx, sy) = (step(dir.x), step(dir.y));
        let mut best = f64::INFINITY;
        loop {
            for &k in self.cell_items(i, j) {
                best = best.min(ray_segment(origin, dir, &self.segments[k as usize]));
            }
            let t_exit = tx.min(ty);
            if best <= t_exit || t_exit > t1 {
                break;
            }
            if tx < ty {
                let ni = i as isize + sx;
                if ni < 0 || ni >= self.nx as isize {
                    break;
                }
                i = ni as usize;
                tx += dtx;
            } else {
                let nj = j as isize + sy;
                if nj < 0 || nj >= self.ny as isize {
                    break;
                }
                j = nj as usize;
                ty += dty;
            }
        }
        if best <= max_range {
            best
        } else {
            f64::INFINITY
        }
    }

    /// Whether any segment is closer than `radius` to `center` (for radius 0:
    /// whether the point lies on a segment).
    pub fn disc_hits(&self, center: Vector, radius: f64) -> bool {
        if self.segments.is_empty() {
            return false;
        }
        let r = Vector::splat(radius.max(0.0) + 1e-9);
        let (i0, j0) = self.cell_of(center - r);
        let (i1, j1) = self.cell_of(center + r);
        for j in j0..=j1 {
            for i in i0..=i1 {
                for &k in self.cell_items(i, j) {
                    let d = self.segments[k as usize].distance_to_local_point(center, true);
                    if d < radius || (radius <= 0.0 && d <= 1e-12) {
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// Distance along the unit ray to the segment, or infinity. Written out
/// rather than parry's `Segment::cast_local_ray`, which also solves for the
/// closest points and the normal: this is the innermost loop of every ray
/// cast and path check, and only the distance is needed. A ray parallel to
/// the segment counts as missing it (closed outlines are hit at the
/// neighbouring edge instead).
#[inline(always)]
fn ray_segment(o: Vector, dir: Vector, s: &Segment) -> f64 {
    let d = s.b - s.a;
    let w = s.a - o;
    let denom = dir.perp_dot(d);
    let t_num = w.perp_dot(d);
    let u_num = w.perp_dot(dir);
    let (t_num, u_num, denom) = if denom < 0.0 {
        (-t_num, -u_num, -denom)
    } else {
        (t_num, u_num, denom)
    };
    if denom > 0.0 && t_num >= 0.0 && u_num >= 0.0 && u_num <= denom {
        t_num / denom
    } else {
        f64::INFINITY
    }
}
