//! The cell store of an archive: one elite per cell (objective, measures,
//! solution), flat storage, ordered batch insertion into cells that the
//! archive's binning ([`super::Binning`]) computed.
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
pub struct EliteStore {
    solution_dim: usize,
    measure_dim: usize,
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
    pub(super) batch: u32,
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
pub(super) fn check_rows(values: &[f64], n: usize, width: usize, name: &str) -> Result<()> {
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

impl EliteStore {
    /// An empty store of `cells` cells for solutions of `solution_dim`
    /// genes and `measure_dim` measures (all at least 1).
    pub fn new(
        solution_dim: usize,
        measure_dim: usize,
        cells: usize,
        minimize: bool,
    ) -> Result<Self> {
        if solution_dim == 0 {
            return invalid("solution_dim must be at least 1");
        }
        if measure_dim == 0 || cells == 0 {
            return invalid("an archive needs at least one measure and one cell");
        }
        let too_big = || Error::Invalid(format!("an archive of {cells} cells is too big"));
        if cells > i64::MAX as usize {
            return Err(too_big());
        }
        let n_meas = cells.checked_mul(measure_dim).ok_or_else(too_big)?;
        let n_sol = cells.checked_mul(solution_dim).ok_or_else(too_big)?;
        Ok(EliteStore {
            solution_dim,
            measure_dim,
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
        self.measure_dim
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

    /// Shape and finiteness of a batch's solutions (`n` rows).
    pub fn check_solutions(&self, solutions: &[f64], n: usize) -> Result<()> {
        check_rows(solutions, n, self.solution_dim, "solution")?;
        check_finite(solutions, self.solution_dim, "solution")
    }

    /// Shape and finiteness of a batch's objective and measures, and its
    /// size (a row number must fit the per-cell scratch).
    pub fn check_batch(&self, objective: &[f64], measures: &[f64]) -> Result<()> {
        let (m, n) = (self.measure_dim, objective.len());
        check_rows(measures, n, m, "measures")?;
        check_finite(objective, 0, "objective")?;
        check_finite(measures, m, "measures")?;
        if n > u32::MAX as usize {
            return invalid(format!("a batch holds at most {} rows", u32::MAX));
        }
        Ok(())
    }

    /// Decides every row of a checked batch ([`check_batch`](Self::check_batch))
    /// whose rows fall in `cells` (each below [`cells`](Self::cells)), as if
    /// it were inserted in order, without changing the elites.
    /// [`commit`](Self::commit) with the same batch then applies the result;
    /// nothing else may change the store in between.
    pub fn decide(&mut self, objective: &[f64], cells: &[usize]) -> AddResult {
        let n = objective.len();
        debug_assert_eq!(cells.len(), n);
        self.batch = self.batch.wrapping_add(1);
        if self.batch == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.batch = 1;
        }
        let batch = self.batch;
        let mut status = Vec::with_capacity(n);
        let mut index = Vec::with_capacity(n);
        let mut added = 0usize;
        for (r, (obj, &cell)) in objective.iter().copied().zip(cells).enumerate() {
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
        AddResult {
            status,
            index,
            kept,
        }
    }

    /// Stores the kept rows of a batch that [`decide`](Self::decide) saw,
    /// with its checked solutions.
    pub fn commit(
        &mut self,
        r: &AddResult,
        objective: &[f64],
        measures: &[f64],
        solutions: &[f64],
    ) {
        let (d, m) = (self.solution_dim, self.measure_dim);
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
        let (d, m) = (self.solution_dim, self.measure_dim);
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

    /// Puts elites into the given cells (for restoring saved state):
    /// replaces the archive's contents. Cells must be distinct and in range,
    /// values finite, and each elite's measures must fall in its cell by
    /// `bin` (the archive's binning of finite rows): a hand-edited or
    /// corrupt state is refused.
    pub fn restore(
        &mut self,
        bin: impl FnOnce(&[f64]) -> Vec<usize>,
        cells: &[i64],
        objective: &[f64],
        measures: &[f64],
        solutions: &[f64],
    ) -> Result<()> {
        let (d, m, k) = (self.solution_dim, self.measure_dim, cells.len());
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
        let binned = bin(measures);
        if let Some(r) = (0..k).find(|&r| binned[r] as i64 != cells[r]) {
            return invalid(format!(
                "elite {r} is stored in cell {} but its measures {:?} belong to cell {}",
                cells[r],
                &measures[r * m..(r + 1) * m],
                binned[r]
            ));
        }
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
