//! Grid binning: a regular grid over the measure space.
//!
//! Cells are numbered row-major (C order) over `dims`, as numpy's
//! `ravel_multi_index` and pyribs's `GridArchive.index_of` do. A measure value
//! maps to its cell with pyribs's rule, epsilon included:
//! `floor((dims_i * (m_i - lower_i) + epsilon) / (upper_i - lower_i))`,
//! clipped to `0..dims_i`, so values at or above the upper bound land in the
//! last cell and values below the lower bound in the first.

use crate::error::{invalid, Error, Result};

/// pyribs's default epsilon for the cell computation.
pub const DEFAULT_EPSILON: f64 = 1e-6;

/// A regular grid: `dims[i]` equal bins over `ranges[i]` per measure.
#[derive(Debug, Clone)]
pub struct Grid {
    dims: Vec<usize>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    interval: Vec<f64>,
    epsilon: f64,
    cells: usize,
}

/// pyribs's bin of one measure value: `(d · (v − lo) + eps) / iv` truncated
/// towards zero, then clipped to `0..d`; clipping the float first gives the
/// same bin.
#[inline(always)]
fn bin(v: f64, d: usize, lo: f64, iv: f64, eps: f64) -> usize {
    let df = d as f64;
    let f = (df * (v - lo) + eps) / iv;
    f.clamp(0.0, df - 1.0) as i64 as usize
}

/// [`bin`] for an interval that is a power of two, `recip = 1 / iv`: then
/// `x · recip` and `x / iv` are the same rounding of the same real number,
/// so the bins are identical, without the division.
#[inline(always)]
fn bin_pow2(v: f64, d: usize, lo: f64, recip: f64, eps: f64) -> usize {
    let df = d as f64;
    let f = (df * (v - lo) + eps) * recip;
    f.clamp(0.0, df - 1.0) as i64 as usize
}

/// `1 / iv` when `iv` is a power of two and both are normal numbers.
fn pow2_recip(iv: f64) -> Option<f64> {
    const MANTISSA: u64 = (1 << 52) - 1;
    let r = 1.0 / iv;
    let exact = iv.to_bits() & MANTISSA == 0 && r.to_bits() & MANTISSA == 0;
    (exact && iv.is_normal() && r.is_normal() && r * iv == 1.0).then_some(r)
}

impl Grid {
    /// `ranges[i] = (lower, upper)` with `lower < upper`, both finite; every
    /// `dims[i] ≥ 1`; at most 2^63 cells.
    pub fn new(dims: &[usize], ranges: &[(f64, f64)], epsilon: f64) -> Result<Self> {
        if dims.is_empty() {
            return invalid("dims must have at least one entry");
        }
        if dims.len() != ranges.len() {
            return invalid(format!(
                "dims (length {}) and ranges (length {}) must be the same length",
                dims.len(),
                ranges.len()
            ));
        }
        if let Some(i) = dims.iter().position(|&d| d == 0) {
            return invalid(format!("dims[{i}] must be at least 1, got 0"));
        }
        for (i, &(lo, hi)) in ranges.iter().enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return invalid(format!(
                    "ranges[{i}] must be (lower, upper) with finite lower < upper, got ({lo}, {hi})"
                ));
            }
            if !(hi - lo).is_finite() {
                return invalid(format!("ranges[{i}] is too wide: ({lo}, {hi})"));
            }
        }
        if !(epsilon.is_finite() && epsilon >= 0.0) {
            return invalid(format!("epsilon must be finite and ≥ 0, got {epsilon}"));
        }
        let cells = dims
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
            .filter(|&c| c <= i64::MAX as usize)
            .ok_or_else(|| Error::Invalid(format!("the grid {dims:?} has too many cells")))?;
        Ok(Grid {
            dims: dims.to_vec(),
            lower: ranges.iter().map(|r| r.0).collect(),
            upper: ranges.iter().map(|r| r.1).collect(),
            interval: ranges.iter().map(|r| r.1 - r.0).collect(),
            epsilon,
            cells,
        })
    }

    pub fn cells(&self) -> usize {
        self.cells
    }
    pub fn measure_dim(&self) -> usize {
        self.dims.len()
    }
    pub fn dims(&self) -> &[usize] {
        &self.dims
    }
    pub fn lower_bounds(&self) -> &[f64] {
        &self.lower
    }
    pub fn upper_bounds(&self) -> &[f64] {
        &self.upper
    }
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// The cell of one row of measures, the plain way (the reference for
    /// [`cells_of`](Self::cells_of) in the tests).
    #[cfg(test)]
    fn cell_of(&self, m: &[f64]) -> usize {
        let mut idx = 0usize;
        let per_dim = self.dims.iter().zip(self.lower.iter().zip(&self.interval));
        for (&v, (&d, (&lo, &iv))) in m.iter().zip(per_dim) {
            idx = idx * d + bin(v, d, lo, iv, self.epsilon);
        }
        idx
    }

    /// The cells of a batch of rows (finite; not checked here), computed one
    /// measure dimension at a time.
    pub fn cells_of(&self, measures: &[f64]) -> Vec<usize> {
        let m = self.dims.len();
        let n = measures.len() / m;
        let mut idx = vec![0usize; n];
        for i in 0..m {
            let (d, lo, iv, eps) = (self.dims[i], self.lower[i], self.interval[i], self.epsilon);
            let rows = idx.iter_mut().zip(measures.chunks_exact(m));
            if let Some(r) = pow2_recip(iv) {
                rows.for_each(|(c, row)| *c = *c * d + bin_pow2(row[i], d, lo, r, eps));
            } else {
                rows.for_each(|(c, row)| *c = *c * d + bin(row[i], d, lo, iv, eps));
            }
        }
        idx
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_follow_pyribs_rule() {
        let a = Grid::new(&[10, 5], &[(0.0, 1.0); 2], DEFAULT_EPSILON).unwrap();
        let m = [
            0.0, 0.0, // first cell
            0.99999, 0.99999, // last cell
            1.0, 1.0, // upper bound: last cell
            -3.0, 7.0, // clipped
            0.15, 0.45, // (1, 2)
            0.3, 0.2, // 3 * 10 = 2.99999..+eps -> 3; 0.2*5 = 1
        ];
        let idx = a.cells_of(&m);
        assert_eq!(idx, vec![0, 49, 49, 4, 7, 16]);
    }

    #[test]
    fn power_of_two_intervals_bin_like_division() {
        assert_eq!(pow2_recip(1.0), Some(1.0));
        assert_eq!(pow2_recip(0.25), Some(4.0));
        assert_eq!(pow2_recip(0.3), None);
        assert_eq!(pow2_recip(3.0), None);
        let mut rng = crate::rng::Rng::new(7);
        for &(lo, hi) in &[
            (0.0, 1.0),
            (-2.0, 2.0),
            (0.0, 0.125),
            (-1.0, 1.0),
            (10.0, 10.5),
            // and widths that are not powers of two: the division path
            (0.0, 0.3),
            (-1.0, 2.0),
        ] {
            let a = Grid::new(&[30, 7], &[(lo, hi); 2], 1e-6).unwrap();
            let mut m = Vec::new();
            for _ in 0..20000 {
                let u = rng.next();
                // include exact cell boundaries
                let k = rng.below(31);
                m.push(if rng.below(2) == 0 {
                    lo + (hi - lo) * (1.4 * u - 0.2)
                } else {
                    lo + (hi - lo) * k as f64 / 30.0
                });
            }
            let fast = a.cells_of(&m);
            for (j, row) in m.chunks_exact(2).enumerate() {
                assert_eq!(fast[j], a.cell_of(row));
            }
        }
    }
}
