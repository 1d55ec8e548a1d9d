//! The grid archive of MAP-Elites: one elite per cell of a regular grid over
//! the measure space, flat storage, ordered batch insertion.
//!
//! Cells are numbered row-major (C order) over `dims`, as numpy's
//! `ravel_multi_index` and pyribs's `GridArchive.index_of` do. A measure value
//! maps to its cell with pyribs's rule, epsilon included:
//! `floor((dims_i * (m_i - lower_i) + epsilon) / (upper_i - lower_i))`,
//! clipped to `0..dims_i`, so values at or above the upper bound land in the
//! last cell and values below the lower bound in the first.
//!
//! A batch is inserted row by row in order: a row enters its cell when the
//! cell is empty (status [`NEW`]) or when its objective is strictly better than
//! the elite there (status [`IMPROVED`]; "better" is lower when minimising,
//! higher when maximising); ties keep the elite already there ([`NOT_ADDED`]).
//! The whole batch is checked before anything changes, so a bad batch leaves
//! the archive as it was.

use crate::error::{invalid, Error, Result};

/// The row did not enter the archive.
pub const NOT_ADDED: i32 = 0;
/// The row replaced a worse elite.
pub const IMPROVED: i32 = 1;
/// The row filled an empty cell.
pub const NEW: i32 = 2;

/// pyribs's default epsilon for the cell computation.
pub const DEFAULT_EPSILON: f64 = 1e-6;

/// What a batch insertion did, one entry per row (`kept` excepted).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AddResult {
    /// [`NOT_ADDED`], [`IMPROVED`] or [`NEW`], relative to the archive as it was
    /// when that row was inserted.
    pub status: Vec<i32>,
    /// The row's cell.
    pub index: Vec<i64>,
    /// Rows whose data are in the archive after the batch (each cell's last
    /// successful row), ascending. Callers that store per-cell extras on
    /// their side copy exactly these rows.
    pub kept: Vec<usize>,
}

/// Summary of the elites, computed over the occupied cells in index order.
#[derive(Debug, Clone, PartialEq)]
pub struct Stats {
    pub num_elites: usize,
    /// `num_elites / cells`.
    pub coverage: f64,
    /// Maximising: `Σ objective − num_elites · offset` (pyribs's definition).
    /// Minimising: `num_elites · offset − Σ objective`, so that lower
    /// objectives give a higher score.
    pub qd_score: f64,
    pub obj_max: Option<f64>,
    pub obj_min: Option<f64>,
    pub obj_mean: Option<f64>,
}

#[derive(Debug, Clone)]
pub struct GridArchive {
    solution_dim: usize,
    dims: Vec<usize>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    interval: Vec<f64>,
    epsilon: f64,
    minimize: bool,
    cells: usize,
    num_elites: usize,
    occupied: Vec<bool>,
    /// The occupied cells, ascending: parents are drawn from it without a
    /// scan of the whole grid.
    filled: Vec<usize>,
    objective: Vec<f64>,
    /// `cells × measure_dim`, row-major.
    measures: Vec<f64>,
    /// `cells × solution_dim`, row-major.
    solutions: Vec<f64>,
    /// Per-cell scratch for deciding a batch: the batch that last changed
    /// the cell, the objective and the row it left there.
    stamp: Vec<u32>,
    pending_obj: Vec<f64>,
    pending_row: Vec<u32>,
    batch: u32,
}

fn zeros<T: crate::memory::Zeroable>(n: usize, what: &str) -> Result<Vec<T>> {
    // Lazily zeroed: an empty archive over a big grid costs no time.
    crate::memory::zeroed(n, &format!("the archive's {what} ({n} entries)"))
}

/// All values finite? `x · 0` is 0 for finite `x` and NaN otherwise, and NaN
/// sticks in a sum: eight independent accumulators let this vectorise.
fn all_finite(v: &[f64]) -> bool {
    let mut acc = [0.0f64; 8];
    let chunks = v.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for i in 0..8 {
            acc[i] += c[i] * 0.0;
        }
    }
    for (i, x) in rest.iter().enumerate() {
        acc[i] += x * 0.0;
    }
    acc.iter().sum::<f64>() == 0.0
}

pub(crate) fn check_finite(v: &[f64], width: usize, name: &str) -> Result<()> {
    if all_finite(v) {
        return Ok(());
    }
    if let Some(k) = v.iter().position(|x| !x.is_finite()) {
        let w = width.max(1);
        let (row, col) = (k / w, k % w);
        return if width == 0 {
            invalid(format!(
                "{name} must be finite; found {} at row {row}",
                v[k]
            ))
        } else {
            invalid(format!(
                "{name} must be finite; found {} at row {row}, column {col}",
                v[k]
            ))
        };
    }
    Ok(())
}

/// `values` holds `n` rows of `width` (the objective's row count).
fn check_rows(values: &[f64], n: usize, width: usize, name: &str) -> Result<()> {
    if values.len() == n * width {
        return Ok(());
    }
    if values.len().is_multiple_of(width) {
        return invalid(format!(
            "{name} has {} rows but objective has {n}",
            values.len() / width
        ));
    }
    invalid(format!(
        "{name} must have {width} columns, got {} values",
        values.len()
    ))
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

impl GridArchive {
    /// An empty archive. `ranges[i] = (lower, upper)` with `lower < upper`,
    /// both finite; every `dims[i] ≥ 1`; `solution_dim ≥ 1`.
    pub fn new(
        solution_dim: usize,
        dims: &[usize],
        ranges: &[(f64, f64)],
        minimize: bool,
        epsilon: f64,
    ) -> Result<Self> {
        if solution_dim == 0 {
            return invalid("solution_dim must be at least 1");
        }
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
        let too_big = || Error::Invalid(format!("the grid {dims:?} has too many cells"));
        let cells = dims
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
            .filter(|&c| c <= i64::MAX as usize)
            .ok_or_else(too_big)?;
        let m = dims.len();
        let n_meas = cells.checked_mul(m).ok_or_else(too_big)?;
        let n_sol = cells.checked_mul(solution_dim).ok_or_else(too_big)?;
        Ok(GridArchive {
            solution_dim,
            dims: dims.to_vec(),
            lower: ranges.iter().map(|r| r.0).collect(),
            upper: ranges.iter().map(|r| r.1).collect(),
            interval: ranges.iter().map(|r| r.1 - r.0).collect(),
            epsilon,
            minimize,
            cells,
            num_elites: 0,
            occupied: zeros(cells, "occupancy")?,
            filled: Vec::new(),
            objective: zeros(cells, "objectives")?,
            measures: zeros(n_meas, "measures")?,
            solutions: zeros(n_sol, "solutions")?,
            stamp: zeros(cells, "scratch")?,
            pending_obj: zeros(cells, "scratch")?,
            pending_row: zeros(cells, "scratch")?,
            batch: 0,
        })
    }

    pub fn solution_dim(&self) -> usize {
        self.solution_dim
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
    pub fn minimize(&self) -> bool {
        self.minimize
    }
    pub fn cells(&self) -> usize {
        self.cells
    }
    pub fn len(&self) -> usize {
        self.num_elites
    }
    pub fn is_empty(&self) -> bool {
        self.num_elites == 0
    }
    pub fn is_occupied(&self, cell: usize) -> bool {
        self.occupied.get(cell).copied().unwrap_or(false)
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
    fn cells_of(&self, measures: &[f64]) -> Vec<usize> {
        let m = self.measure_dim();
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

    fn check_measures(&self, measures: &[f64]) -> Result<usize> {
        let m = self.measure_dim();
        if !measures.len().is_multiple_of(m) {
            return invalid(format!(
                "measures must have {m} columns, got {} values",
                measures.len()
            ));
        }
        check_finite(measures, m, "measures")?;
        Ok(measures.len() / m)
    }

    /// Cells of a batch of measures (`N × measure_dim`, row-major).
    pub fn index_of(&self, measures: &[f64]) -> Result<Vec<i64>> {
        self.check_measures(measures)?;
        Ok(self
            .cells_of(measures)
            .into_iter()
            .map(|c| c as i64)
            .collect())
    }

    /// Inserts a batch in row order (see the module notes). `solutions` is
    /// `N × solution_dim`, `objective` `N`, `measures` `N × measure_dim`,
    /// all row-major and finite.
    pub fn add(
        &mut self,
        solutions: &[f64],
        objective: &[f64],
        measures: &[f64],
    ) -> Result<AddResult> {
        let r = self.decide(objective, measures)?;
        self.check_solutions(solutions, objective.len())?;
        self.commit(&r, objective, measures, solutions);
        Ok(r)
    }

    /// Shape and finiteness of a batch's solutions (`n` rows).
    pub fn check_solutions(&self, solutions: &[f64], n: usize) -> Result<()> {
        check_rows(solutions, n, self.solution_dim, "solution")?;
        check_finite(solutions, self.solution_dim, "solution")
    }

    /// The first half of [`add`](Self::add): checks objective and measures
    /// and decides every row as if the batch were inserted in order, without
    /// changing the archive. [`commit`](Self::commit) with the same objective
    /// and measures (and checked solutions) then applies the result; nothing
    /// else may change the archive in between.
    pub fn decide(&mut self, objective: &[f64], measures: &[f64]) -> Result<AddResult> {
        let m = self.measure_dim();
        let n = objective.len();
        check_rows(measures, n, m, "measures")?;
        check_finite(objective, 0, "objective")?;
        check_finite(measures, m, "measures")?;
        if n > u32::MAX as usize {
            return invalid(format!("a batch holds at most {} rows", u32::MAX));
        }

        self.batch = self.batch.wrapping_add(1);
        if self.batch == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.batch = 1;
        }
        let batch = self.batch;
        let mut status = Vec::with_capacity(n);
        let mut index = Vec::with_capacity(n);
        let mut added = 0usize;
        let cells = self.cells_of(measures);
        for (r, (obj, cell)) in objective.iter().copied().zip(cells).enumerate() {
            // The cell as this batch has left it so far.
            let (occupied, cur) = if self.stamp[cell] == batch {
                (true, self.pending_obj[cell])
            } else {
                (self.occupied[cell], self.objective[cell])
            };
            let st = if !occupied {
                NEW
            } else if self.minimize && obj < cur || !self.minimize && obj > cur {
                IMPROVED
            } else {
                NOT_ADDED
            };
            if st != NOT_ADDED {
                self.stamp[cell] = batch;
                self.pending_obj[cell] = obj;
                self.pending_row[cell] = r as u32;
                added += 1;
            }
            status.push(st);
            index.push(cell as i64);
        }
        // Each cell's last successful row.
        let mut kept = Vec::with_capacity(added);
        kept.extend((0..n).filter(|&r| {
            status[r] != NOT_ADDED && self.pending_row[index[r] as usize] as usize == r
        }));
        Ok(AddResult {
            status,
            index,
            kept,
        })
    }

    /// The second half of [`add`](Self::add): stores the kept rows of a batch
    /// that [`decide`](Self::decide) saw, with its checked solutions.
    pub fn commit(
        &mut self,
        r: &AddResult,
        objective: &[f64],
        measures: &[f64],
        solutions: &[f64],
    ) {
        let (d, m) = (self.solution_dim, self.measure_dim());
        let before = self.filled.len();
        for &row in &r.kept {
            let cell = r.index[row] as usize;
            if !self.occupied[cell] {
                self.occupied[cell] = true;
                self.num_elites += 1;
                self.filled.push(cell);
            }
            self.objective[cell] = objective[row];
            self.measures[cell * m..(cell + 1) * m]
                .copy_from_slice(&measures[row * m..(row + 1) * m]);
            self.solutions[cell * d..(cell + 1) * d]
                .copy_from_slice(&solutions[row * d..(row + 1) * d]);
        }
        let new = self.filled.len() - before;
        if new > 0 && new <= 8 {
            // A generation fills a few cells: move each into place.
            for k in before..self.filled.len() {
                let cell = self.filled[k];
                let at = self.filled[..k].partition_point(|&c| c < cell);
                self.filled[at..=k].rotate_right(1);
            }
        } else if new > 8 {
            self.filled.sort_unstable();
        }
    }

    /// Removes every elite.
    pub fn clear(&mut self) {
        self.occupied.iter_mut().for_each(|o| *o = false);
        self.filled.clear();
        self.num_elites = 0;
    }

    /// Occupied cells, ascending.
    pub fn occupied_indices(&self) -> Vec<i64> {
        self.filled.iter().map(|&c| c as i64).collect()
    }

    /// Occupied cells, ascending.
    pub fn filled(&self) -> &[usize] {
        &self.filled
    }

    /// The elite solution of occupied cell `cell` (an entry of
    /// [`filled`](Self::filled)).
    #[inline]
    pub fn solution(&self, cell: usize) -> &[f64] {
        let d = self.solution_dim;
        &self.solutions[cell * d..(cell + 1) * d]
    }

    /// The solutions (row-major) of the given occupied cells, in that order:
    /// what parent sampling needs, without objectives and measures.
    pub fn solutions_of(&self, cells: &[i64]) -> Result<Vec<f64>> {
        let mut sol = Vec::with_capacity(cells.len() * self.solution_dim);
        for &c in cells {
            if c < 0 || c as u64 >= self.cells as u64 || !self.occupied[c as usize] {
                return invalid(format!("cell {c} holds no elite"));
            }
            sol.extend_from_slice(self.solution(c as usize));
        }
        Ok(sol)
    }

    /// Objective, measures and solutions (row-major) of the given cells, in
    /// the given order; every cell must be occupied.
    pub fn gather(&self, cells: &[i64]) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        let (d, m) = (self.solution_dim, self.measure_dim());
        let mut obj = Vec::with_capacity(cells.len());
        let mut meas = Vec::with_capacity(cells.len() * m);
        let mut sol = Vec::with_capacity(cells.len() * d);
        for &c in cells {
            if c < 0 || c as u64 >= self.cells as u64 || !self.occupied[c as usize] {
                return invalid(format!("cell {c} holds no elite"));
            }
            let c = c as usize;
            obj.push(self.objective[c]);
            meas.extend_from_slice(&self.measures[c * m..(c + 1) * m]);
            sol.extend_from_slice(&self.solutions[c * d..(c + 1) * d]);
        }
        Ok((obj, meas, sol))
    }

    /// Puts elites into the given cells as they are (for restoring saved
    /// state): replaces the archive's contents. Cells must be distinct and in
    /// range; values finite. The measures are not re-binned.
    pub fn restore(
        &mut self,
        cells: &[i64],
        objective: &[f64],
        measures: &[f64],
        solutions: &[f64],
    ) -> Result<()> {
        let (d, m, k) = (self.solution_dim, self.measure_dim(), cells.len());
        if objective.len() != k || measures.len() != k * m || solutions.len() != k * d {
            return invalid(format!(
                "restore needs {k} objectives, {k}×{m} measures and {k}×{d} solution values, got {}, {} and {}",
                objective.len(),
                measures.len(),
                solutions.len()
            ));
        }
        check_finite(objective, 0, "objective")?;
        check_finite(measures, m, "measures")?;
        check_finite(solutions, d, "solution")?;
        let mut seen = zeros::<bool>(self.cells, "occupancy")?;
        for &c in cells {
            if c < 0 || c as u64 >= self.cells as u64 {
                return invalid(format!("cell index {c} is outside 0..{}", self.cells));
            }
            if std::mem::replace(&mut seen[c as usize], true) {
                return invalid(format!("cell index {c} appears twice"));
            }
        }
        self.occupied = seen;
        self.num_elites = k;
        self.filled = cells.iter().map(|&c| c as usize).collect();
        self.filled.sort_unstable();
        for (r, &c) in cells.iter().enumerate() {
            let c = c as usize;
            self.objective[c] = objective[r];
            self.measures[c * m..(c + 1) * m].copy_from_slice(&measures[r * m..(r + 1) * m]);
            self.solutions[c * d..(c + 1) * d].copy_from_slice(&solutions[r * d..(r + 1) * d]);
        }
        Ok(())
    }

    /// Stats with the given qd-score offset.
    pub fn stats(&self, qd_score_offset: f64) -> Stats {
        let mut sum = 0.0;
        let mut max = f64::NEG_INFINITY;
        let mut min = f64::INFINITY;
        for (o, &f) in self.objective.iter().zip(&self.occupied) {
            if f {
                sum += o;
                max = max.max(*o);
                min = min.min(*o);
            }
        }
        let n = self.num_elites;
        let nf = n as f64;
        let qd_score = if n == 0 {
            0.0
        } else if self.minimize {
            nf * qd_score_offset - sum
        } else {
            sum - nf * qd_score_offset
        };
        Stats {
            num_elites: n,
            coverage: nf / self.cells as f64,
            qd_score,
            obj_max: (n > 0).then_some(max),
            obj_min: (n > 0).then_some(min),
            obj_mean: (n > 0).then(|| sum / nf),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(dims: &[usize], minimize: bool) -> GridArchive {
        GridArchive::new(
            2,
            dims,
            &vec![(0.0, 1.0); dims.len()],
            minimize,
            DEFAULT_EPSILON,
        )
        .unwrap()
    }

    #[test]
    fn cells_follow_pyribs_rule() {
        let a = unit(&[10, 5], false);
        let m = [
            0.0, 0.0, // first cell
            0.99999, 0.99999, // last cell
            1.0, 1.0, // upper bound: last cell
            -3.0, 7.0, // clipped
            0.15, 0.45, // (1, 2)
            0.3, 0.2, // 3 * 10 = 2.99999..+eps -> 3; 0.2*5 = 1
        ];
        let idx = a.index_of(&m).unwrap();
        assert_eq!(idx, vec![0, 49, 49, 4, 7, 16]);
    }

    #[test]
    fn power_of_two_intervals_bin_like_division() {
        assert_eq!(pow2_recip(1.0), Some(1.0));
        assert_eq!(pow2_recip(0.25), Some(4.0));
        assert_eq!(pow2_recip(0.3), None);
        assert_eq!(pow2_recip(3.0), None);
        let mut state = 7u64;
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
            let a = GridArchive::new(1, &[30, 7], &[(lo, hi); 2], false, 1e-6).unwrap();
            let mut m = Vec::new();
            for _ in 0..20000 {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                // include exact cell boundaries
                let k = (state >> 3) % 31;
                m.push(if state & 1 == 0 {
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

    #[test]
    fn maximise_order_and_ties() {
        let mut a = unit(&[2, 2], false);
        let s = [1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0, 5.0, 5.0];
        let o = [1.0, 1.0, 2.0, 0.5, 3.0];
        let m = [0.1, 0.1, 0.2, 0.2, 0.3, 0.3, 0.4, 0.4, 0.9, 0.9];
        let r = a.add(&s, &o, &m).unwrap();
        assert_eq!(r.status, vec![NEW, NOT_ADDED, IMPROVED, NOT_ADDED, NEW]);
        assert_eq!(r.index, vec![0, 0, 0, 0, 3]);
        assert_eq!(r.kept, vec![2, 4]);
        let (obj, meas, sol) = a.gather(&a.occupied_indices()).unwrap();
        assert_eq!(obj, vec![2.0, 3.0]);
        assert_eq!(meas, vec![0.3, 0.3, 0.9, 0.9]);
        assert_eq!(sol, vec![3.0, 3.0, 5.0, 5.0]);
        let st = a.stats(0.0);
        assert_eq!(st.num_elites, 2);
        assert_eq!(st.coverage, 0.5);
        assert_eq!(st.qd_score, 5.0);
        assert_eq!(
            (st.obj_max, st.obj_min, st.obj_mean),
            (Some(3.0), Some(2.0), Some(2.5))
        );
    }

    #[test]
    fn minimise() {
        let mut a = unit(&[2, 2], true);
        let s = [0.0; 8];
        let o = [5.0, 6.0, 4.0, 4.0];
        let m = [0.6, 0.1, 0.6, 0.1, 0.6, 0.1, 0.6, 0.1];
        let r = a.add(&s, &o, &m).unwrap();
        assert_eq!(r.status, vec![NEW, NOT_ADDED, IMPROVED, NOT_ADDED]);
        assert_eq!(r.index, vec![2; 4]);
        assert_eq!(a.stats(10.0).qd_score, 6.0);
    }

    #[test]
    fn bad_input_leaves_archive_unchanged() {
        let mut a = unit(&[3, 3], false);
        a.add(&[0.0, 0.0], &[1.0], &[0.5, 0.5]).unwrap();
        let e = a.add(
            &[0.0, 0.0, 1.0, 1.0],
            &[2.0, f64::NAN],
            &[0.1, 0.1, 0.2, 0.2],
        );
        assert!(
            matches!(e, Err(Error::Invalid(ref s)) if s.contains("objective") && s.contains("row 1"))
        );
        let e = a.add(&[0.0, 0.0], &[2.0], &[0.1, f64::INFINITY]);
        assert!(matches!(e, Err(Error::Invalid(ref s)) if s.contains("measures")));
        let e = a.add(&[0.0, f64::NAN], &[2.0], &[0.1, 0.1]);
        assert!(matches!(e, Err(Error::Invalid(ref s)) if s.contains("solution")));
        assert!(a.add(&[0.0, 0.0, 0.0], &[2.0], &[0.1, 0.1]).is_err());
        assert!(a.add(&[0.0, 0.0], &[2.0], &[0.1]).is_err());
        assert!(a
            .add(&[0.0, 0.0], &[2.0, 3.0], &[0.1, 0.1, 0.1, 0.1])
            .is_err());
        assert!(a.index_of(&[0.1, f64::NAN]).is_err());
        assert_eq!(a.len(), 1);
        assert_eq!(a.occupied_indices(), vec![4]);
        assert!(a.gather(&[0]).is_err());
        assert!(a.gather(&[-1]).is_err());
        assert!(a.gather(&[99]).is_err());
        let r = a.add(&[], &[], &[]).unwrap();
        assert!(r.status.is_empty());
    }

    #[test]
    fn bad_construction() {
        assert!(GridArchive::new(0, &[2], &[(0.0, 1.0)], false, 1e-6).is_err());
        assert!(GridArchive::new(1, &[], &[], false, 1e-6).is_err());
        assert!(GridArchive::new(1, &[2, 2], &[(0.0, 1.0)], false, 1e-6).is_err());
        assert!(GridArchive::new(1, &[0], &[(0.0, 1.0)], false, 1e-6).is_err());
        assert!(GridArchive::new(1, &[2], &[(1.0, 1.0)], false, 1e-6).is_err());
        assert!(GridArchive::new(1, &[2], &[(0.0, f64::NAN)], false, 1e-6).is_err());
        assert!(GridArchive::new(1, &[2], &[(0.0, 1.0)], false, f64::NAN).is_err());
        assert!(GridArchive::new(1, &[usize::MAX, 3], &[(0.0, 1.0); 2], false, 1e-6).is_err());
    }

    #[test]
    fn clear_restore_and_stamps() {
        let mut a = unit(&[4], true);
        let mut b = unit(&[4], true);
        for k in 0..5 {
            let o = [k as f64, -(k as f64)];
            a.add(&[k as f64; 4], &o, &[0.3, 0.3]).unwrap();
        }
        let occ = a.occupied_indices();
        let (o, m, s) = a.gather(&occ).unwrap();
        b.restore(&occ, &o, &m, &s).unwrap();
        assert_eq!(b.filled(), a.filled());
        assert_eq!(b.solutions_of(&occ).unwrap(), s);
        assert!(b.solutions_of(&[0]).is_err() || occ.contains(&0));
        assert_eq!(b.gather(&occ).unwrap(), (o, m, s));
        assert_eq!(b.stats(0.0), a.stats(0.0));
        assert!(b
            .restore(&[1, 1], &[0.0, 0.0], &[0.0; 2], &[0.0; 4])
            .is_err());
        assert!(b.restore(&[9], &[0.0], &[0.0], &[0.0; 2]).is_err());
        a.clear();
        assert!(a.is_empty() && a.filled().is_empty());
        assert_eq!(a.stats(0.0).obj_max, None);
        a.batch = u32::MAX;
        let r = a.add(&[0.0; 4], &[1.0, 0.0], &[0.3, 0.3]).unwrap();
        assert_eq!(r.kept, vec![1]);
    }

    #[test]
    fn matches_naive_sequential_insertion() {
        // A tiny LCG keeps the test free of dependencies.
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for minimize in [false, true] {
            let mut a = unit(&[5, 4], minimize);
            type Elite = (f64, [f64; 2], [f64; 2]);
            let mut best: Vec<Option<Elite>> = vec![None; 20];
            for batch in [1usize, 7, 64, 300] {
                let mut s = Vec::new();
                let mut o = Vec::new();
                let mut m = Vec::new();
                for _ in 0..batch {
                    s.extend([next(), next()]);
                    o.push((next() * 6.0).floor()); // ties
                    m.extend([next() * 1.2 - 0.1, next() * 1.2 - 0.1]);
                }
                let r = a.add(&s, &o, &m).unwrap();
                for k in 0..batch {
                    let cell = a.cell_of(&m[2 * k..2 * k + 2]);
                    assert_eq!(r.index[k], cell as i64);
                    let want = match best[cell] {
                        None => NEW,
                        Some((c, _, _)) if (minimize && o[k] < c) || (!minimize && o[k] > c) => {
                            IMPROVED
                        }
                        _ => NOT_ADDED,
                    };
                    assert_eq!(r.status[k], want);
                    if want != NOT_ADDED {
                        best[cell] =
                            Some((o[k], [m[2 * k], m[2 * k + 1]], [s[2 * k], s[2 * k + 1]]));
                    }
                }
            }
            let occ = a.occupied_indices();
            // the sorted list of filled cells is the scan of the occupancy
            let scan: Vec<usize> = (0..20).filter(|&c| a.is_occupied(c)).collect();
            assert_eq!(a.filled(), &scan[..]);
            let want: Vec<i64> = (0..20)
                .filter(|&c| best[c].is_some())
                .map(|c| c as i64)
                .collect();
            assert_eq!(occ, want);
            let (obj, meas, sol) = a.gather(&occ).unwrap();
            for (j, &c) in occ.iter().enumerate() {
                let (bo, bm, bs) = best[c as usize].unwrap();
                assert_eq!(obj[j], bo);
                assert_eq!(&meas[2 * j..2 * j + 2], &bm);
                assert_eq!(&sol[2 * j..2 * j + 2], &bs);
            }
        }
    }
}
