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
//!
//! Two further settings follow pyribs (both off by default, where the rule
//! above is unchanged):
//! - [`Rule::Batch`]: pyribs's batch rule. Every row is compared with the
//!   archive as it was before the batch; per cell the first row with the
//!   best objective among those that beat it is kept.
//! - [`Soft`]: CMA-MAE's soft archive (Fontaine & Nikolaidis 2023). Each cell
//!   has a threshold apart from its elite's objective; a row enters when it
//!   beats the threshold (an empty cell's is `threshold_min`), and the
//!   threshold moves towards the row's objective by the learning rate. In
//!   order ([`Rule::Ordered`]) that is pyribs's `add_single` row after row;
//!   in a batch ([`Rule::Batch`]) it is pyribs's batch update
//!   `t ← (1−lr)^n · t + (1 − (1−lr)^n) · mean`, over the `n` rows that beat `t`.
//!
//! Each row also gets a value, pyribs's improvement: how far its objective
//! beats (positive) or misses (negative) the threshold it was compared with
//! (the elite's objective without [`Soft`]); for an empty cell, relative to
//! `threshold_min`, or to 0 without [`Soft`].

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
    /// How far the row's objective beats the threshold it was compared with
    /// (positive: better; see the module's notes).
    pub value: Vec<f64>,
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

/// How a batch is inserted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Rule {
    /// Row by row, each row's status relative to the archive as the rows
    /// before it left it (udqd's rule).
    #[default]
    Ordered,
    /// pyribs's rule: every row relative to the archive before the batch.
    Batch,
}

/// CMA-MAE's soft archive: per-cell thresholds that move towards the
/// objectives inserted there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Soft {
    /// In [0, 1]; 1 makes the threshold the last inserted objective, 0
    /// keeps it at `threshold_min`.
    pub learning_rate: f64,
    /// The threshold of an empty cell (finite).
    pub threshold_min: f64,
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
    rule: Rule,
    soft: Option<Soft>,
    /// Per-cell thresholds (only with [`Soft`]).
    threshold: Vec<f64>,
    /// Per-cell scratch of the batch rule: rows that beat the threshold, and
    /// the sum of their objectives.
    pending_count: Vec<u32>,
    pending_sum: Vec<f64>,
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
    /// genes (0 for an archive that keeps its solutions elsewhere) and
    /// `measure_dim` measures (both at least 1).
    pub fn new(
        solution_dim: usize,
        measure_dim: usize,
        cells: usize,
        minimize: bool,
    ) -> Result<Self> {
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
            rule: Rule::Ordered,
            soft: None,
            threshold: Vec::new(),
            pending_count: Vec::new(),
            pending_sum: Vec::new(),
        })
    }

    /// Sets the insertion rule and the soft archive (`None`: thresholds are
    /// the elites' objectives). Call on an empty store.
    pub fn set_rule(&mut self, rule: Rule, soft: Option<Soft>) -> Result<()> {
        if let Some(s) = soft {
            if !(s.learning_rate >= 0.0 && s.learning_rate <= 1.0) {
                return invalid(format!(
                    "learning_rate must be in [0, 1], got {}",
                    s.learning_rate
                ));
            }
            if !s.threshold_min.is_finite() {
                return invalid(format!(
                    "threshold_min must be finite for a soft archive, got {}",
                    s.threshold_min
                ));
            }
            if self.threshold.is_empty() {
                self.threshold = zeros(self.cells, "thresholds")?;
            }
        }
        if rule == Rule::Batch && self.pending_count.is_empty() {
            self.pending_count = zeros(self.cells, "scratch")?;
            self.pending_sum = zeros(self.cells, "scratch")?;
        }
        self.rule = rule;
        self.soft = soft;
        Ok(())
    }

    pub fn rule(&self) -> Rule {
        self.rule
    }
    pub fn soft(&self) -> Option<Soft> {
        self.soft
    }

    /// The thresholds of the given occupied cells (the objectives without
    /// [`Soft`]).
    pub fn thresholds_of(&self, cells: &[i64]) -> Result<Vec<f64>> {
        let src = if self.soft.is_some() {
            &self.threshold
        } else {
            &self.objective
        };
        let mut out = Vec::with_capacity(cells.len());
        for &c in cells {
            if c < 0 || c as u64 >= self.cells as u64 || !self.occupied[c as usize] {
                return invalid(format!("cell {c} holds no elite"));
            }
            out.push(src[c as usize]);
        }
        Ok(out)
    }

    /// Sets the thresholds of occupied cells (restoring a soft archive).
    pub fn set_thresholds(&mut self, cells: &[i64], values: &[f64]) -> Result<()> {
        if self.soft.is_none() {
            return invalid("only a soft archive (learning_rate, threshold_min) keeps thresholds");
        }
        if cells.len() != values.len() {
            return invalid("one threshold per cell is needed");
        }
        check_finite(values, 0, "threshold")?;
        for &c in cells {
            if c < 0 || c as u64 >= self.cells as u64 || !self.occupied[c as usize] {
                return invalid(format!("cell {c} holds no elite"));
            }
        }
        for (&c, &v) in cells.iter().zip(values) {
            self.threshold[c as usize] = v;
        }
        Ok(())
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
        debug_assert_eq!(cells.len(), objective.len());
        self.batch = self.batch.wrapping_add(1);
        if self.batch == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.batch = 1;
        }
        match (self.rule, self.soft) {
            (Rule::Ordered, None) => self.decide_ordered(objective, cells),
            (Rule::Ordered, Some(soft)) => self.decide_ordered_soft(objective, cells, soft),
            (Rule::Batch, soft) => self.decide_batch(objective, cells, soft),
        }
    }

    /// `a` beats `b` in this store's direction.
    #[inline(always)]
    fn beats(&self, a: f64, b: f64) -> bool {
        if self.minimize {
            a < b
        } else {
            a > b
        }
    }

    /// How far `a` beats `b` (positive: better).
    #[inline(always)]
    fn margin(&self, a: f64, b: f64) -> f64 {
        if self.minimize {
            b - a
        } else {
            a - b
        }
    }

    /// Each cell's last successful row, ascending.
    fn kept_rows(&self, status: &[i32], index: &[i64], added: usize) -> Vec<usize> {
        let mut kept = Vec::with_capacity(added);
        kept.extend((0..status.len()).filter(|&r| {
            status[r] != NOT_ADDED && self.pending_row[index[r] as usize] as usize == r
        }));
        kept
    }

    fn decide_ordered(&mut self, objective: &[f64], cells: &[usize]) -> AddResult {
        let n = objective.len();
        let batch = self.batch;
        let mut status = Vec::with_capacity(n);
        let mut index = Vec::with_capacity(n);
        let mut value = Vec::with_capacity(n);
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
            value.push(self.margin(obj, if occupied { cur } else { 0.0 }));
        }
        let kept = self.kept_rows(&status, &index, added);
        AddResult {
            status,
            index,
            value,
            kept,
        }
    }

    /// pyribs's `add_single`, row after row; `pending_obj` holds the
    /// threshold the batch has left in a cell so far.
    fn decide_ordered_soft(&mut self, objective: &[f64], cells: &[usize], soft: Soft) -> AddResult {
        let n = objective.len();
        let batch = self.batch;
        let lr = soft.learning_rate;
        let mut status = Vec::with_capacity(n);
        let mut index = Vec::with_capacity(n);
        let mut value = Vec::with_capacity(n);
        let mut added = 0usize;
        for (r, (obj, &cell)) in objective.iter().copied().zip(cells).enumerate() {
            let (occupied, thr) = if self.stamp[cell] == batch {
                (true, self.pending_obj[cell])
            } else if self.occupied[cell] {
                (true, self.threshold[cell])
            } else {
                (false, soft.threshold_min)
            };
            let st = if !self.beats(obj, thr) {
                NOT_ADDED
            } else if occupied {
                IMPROVED
            } else {
                NEW
            };
            if st != NOT_ADDED {
                self.stamp[cell] = batch;
                self.pending_obj[cell] = thr * (1.0 - lr) + obj * lr;
                self.pending_row[cell] = r as u32;
                added += 1;
            }
            status.push(st);
            index.push(cell as i64);
            value.push(self.margin(obj, thr));
        }
        let kept = self.kept_rows(&status, &index, added);
        AddResult {
            status,
            index,
            value,
            kept,
        }
    }

    /// pyribs's batch `add`: rows against the archive before the batch; per
    /// cell the first best row that beats its threshold is kept, and
    /// `pending_obj` ends as the cell's new threshold.
    fn decide_batch(
        &mut self,
        objective: &[f64],
        cells: &[usize],
        soft: Option<Soft>,
    ) -> AddResult {
        let n = objective.len();
        let batch = self.batch;
        let mut status = Vec::with_capacity(n);
        let mut index = Vec::with_capacity(n);
        let mut value = Vec::with_capacity(n);
        let mut added = 0usize;
        for (r, (obj, &cell)) in objective.iter().copied().zip(cells).enumerate() {
            let occupied = self.occupied[cell];
            let thr = match (occupied, soft) {
                (true, Some(_)) => self.threshold[cell],
                (true, None) => self.objective[cell],
                (false, Some(s)) => s.threshold_min,
                (false, None) => f64::NAN, // no bound
            };
            let can = if occupied || soft.is_some() {
                self.beats(obj, thr)
            } else {
                true
            };
            let st = match (can, occupied) {
                (false, _) => NOT_ADDED,
                (true, true) => IMPROVED,
                (true, false) => NEW,
            };
            if can {
                if self.stamp[cell] != batch {
                    self.stamp[cell] = batch;
                    self.pending_row[cell] = r as u32;
                    self.pending_obj[cell] = obj;
                    self.pending_count[cell] = 1;
                    self.pending_sum[cell] = obj;
                    added += 1;
                } else {
                    if self.beats(obj, objective[self.pending_row[cell] as usize]) {
                        self.pending_row[cell] = r as u32;
                    }
                    self.pending_count[cell] += 1;
                    self.pending_sum[cell] += obj;
                }
            }
            status.push(st);
            index.push(cell as i64);
            value.push(self.margin(obj, if thr.is_nan() { 0.0 } else { thr }));
        }
        // One kept row per cell: its first best row.
        let mut kept = Vec::with_capacity(added);
        kept.extend((0..n).filter(|&r| {
            status[r] != NOT_ADDED && self.pending_row[index[r] as usize] as usize == r
        }));
        for &r in &kept {
            let cell = index[r] as usize;
            self.pending_obj[cell] = match soft {
                None => objective[r],
                Some(s) => {
                    let cur = if self.occupied[cell] {
                        self.threshold[cell]
                    } else {
                        s.threshold_min
                    };
                    let k = self.pending_count[cell];
                    let ratio = (1.0 - s.learning_rate).powi(k as i32);
                    ratio * cur + (self.pending_sum[cell] / k as f64) * (1.0 - ratio)
                }
            };
        }
        AddResult {
            status,
            index,
            value,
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
            if self.soft.is_some() {
                self.threshold[cell] = self.pending_obj[cell];
            }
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
            if self.soft.is_some() {
                // until set_thresholds gives the saved ones
                self.threshold[c] = objective[r];
            }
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
