//! `udqd._core.ArchiveCore`: the Rust archive (grid or CVT binning, one
//! cell store) under `udqd.GridArchive` and `udqd.CVTArchive`.
//!
//! Shared between threads (the web app, Dask workers): the archive sits
//! behind a mutex, so concurrent calls serialise and every read sees the
//! archive between two whole batches. The mutex is only ever waited for
//! with the GIL released (`lock_py_attached`), so a thread holding it can
//! always take the GIL back.
//!
//! Small batches work on the borrowed numpy data directly (per-call overhead
//! dominates there); for big ones the cell decisions run with the GIL
//! released on owned copies of objective and measures, and only the kept
//! rows' solutions are copied in, with the GIL held.

use std::sync::{Mutex, MutexGuard};

use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::sync::MutexExt;

use super::convert::{array, c_order, rows_cow, size_arg};
use super::cvt::PyCentroidIndex;
use crate::archive::{AddResult, Archive, Centroids, Rule, Soft, Stats};
use crate::memory;

/// Batches with at least this many objective and measure values are
/// decided detached, on owned copies.
const DETACH_VALUES: usize = 1 << 13;

pub(crate) struct State {
    pub(crate) inner: Archive,
    /// Owned copies of a big batch, kept between calls so that their pages
    /// are not faulted in again for every batch.
    scratch: [Vec<f64>; 2],
}

#[pyclass(name = "ArchiveCore", module = "udqd._core", frozen)]
pub struct PyArchive {
    state: Mutex<State>,
    cells: usize,
    solution_dim: usize,
    measure_dim: usize,
}

type Gathered<'py> = (Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>);
type Added<'py> = (
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
);

fn add_result(py: Python<'_>, r: AddResult, n: usize) -> PyResult<Added<'_>> {
    let k = r.kept.len();
    let kept: Vec<i64> = r.kept.into_iter().map(|x| x as i64).collect();
    Ok((
        array(py, r.status, &[n])?,
        array(py, r.index, &[n])?,
        array(py, kept, &[k])?,
        array(py, r.value, &[n])?,
    ))
}

fn gathered<'py>(py: Python<'py>, a: &Archive, cells: &[i64]) -> PyResult<Gathered<'py>> {
    let (o, m, s) = a.gather(cells)?;
    let k = cells.len();
    Ok((
        array(py, o, &[k])?,
        array(py, m, &[k, a.measure_dim()])?,
        array(py, s, &[k, a.solution_dim()])?,
    ))
}

/// Bytes an archive of `cells` cells needs: occupancy, objective, measures,
/// solutions and the per-cell scratch of a batch (see `archive.rs`).
fn archive_bytes(cells: usize, measure_dim: usize, solution_dim: usize) -> u128 {
    let per_cell = 1 + 8 + 8 * measure_dim as u128 + 8 * solution_dim as u128 + 4 + 8 + 4;
    cells as u128 * per_cell
}

impl PyArchive {
    /// An archive from `build`, after checking that its storage fits.
    fn sized(
        cells: usize,
        measure_dim: usize,
        solution_dim: usize,
        build: impl FnOnce() -> crate::Result<Archive>,
    ) -> PyResult<Self> {
        memory::check_fits(
            archive_bytes(cells, measure_dim, solution_dim),
            &format!("an archive of {cells} cells with {solution_dim} genes"),
        )?;
        let inner = build()?;
        Ok(PyArchive {
            cells: inner.cells(),
            solution_dim,
            measure_dim,
            state: Mutex::new(State {
                inner,
                scratch: Default::default(),
            }),
        })
    }

    pub(crate) fn lock(&self, py: Python<'_>) -> MutexGuard<'_, State> {
        // A panic inside the archive cannot leave it half-written (each
        // batch is checked before it is committed), so a poisoned lock is
        // still safe to use.
        self.state
            .lock_py_attached(py)
            .unwrap_or_else(|e| e.into_inner())
    }
}

#[pymethods]
impl PyArchive {
    /// A grid archive. Sizes are checked before anything is allocated: dims
    /// beyond 2^64 or whose product overflows are `ValueError`, an archive
    /// larger than the memory this process may use is `MemoryError` (both
    /// name the size). The storage is zeroed lazily, so an empty archive
    /// over a big grid is cheap.
    #[new]
    #[pyo3(signature = (solution_dim, dims, ranges, minimize=false, epsilon=crate::archive::DEFAULT_EPSILON))]
    fn new(
        solution_dim: &Bound<'_, PyAny>,
        dims: Vec<Bound<'_, PyAny>>,
        ranges: Vec<(f64, f64)>,
        minimize: bool,
        epsilon: f64,
    ) -> PyResult<Self> {
        let solution_dim = size_arg(solution_dim, "solution_dim", 0)?;
        let dims = dims
            .iter()
            .enumerate()
            .map(|(i, d)| size_arg(d, &format!("dims[{i}]"), 1))
            .collect::<PyResult<Vec<usize>>>()?;
        let cells = dims
            .iter()
            .try_fold(1u128, |a, &d| a.checked_mul(d as u128))
            .filter(|&c| c <= i64::MAX as u128)
            .ok_or_else(|| {
                PyValueError::new_err(format!("dims {dims:?} give more than 2^63 cells"))
            })?;
        PyArchive::sized(cells as usize, dims.len(), solution_dim, || {
            Archive::grid(solution_dim, &dims, &ranges, minimize, epsilon)
        })
    }

    /// A CVT archive: one cell per centroid of `centroids`.
    #[staticmethod]
    #[pyo3(signature = (solution_dim, centroids, minimize=false))]
    fn cvt(
        solution_dim: &Bound<'_, PyAny>,
        centroids: PyRef<'_, PyCentroidIndex>,
        minimize: bool,
    ) -> PyResult<Self> {
        let solution_dim = size_arg(solution_dim, "solution_dim", 0)?;
        let c: Centroids = centroids.inner.clone();
        PyArchive::sized(c.cells(), c.dim(), solution_dim, || {
            Archive::cvt(solution_dim, c, minimize)
        })
    }

    #[getter]
    fn cells(&self) -> usize {
        self.cells
    }

    fn __len__(&self, py: Python<'_>) -> usize {
        self.lock(py).inner.len()
    }

    /// Sets the insertion rule (`batch`: pyribs's, else udqd's in-order
    /// rule) and CMA-MAE's soft archive (`learning_rate` and a finite
    /// `threshold_min`, or neither). Only on an empty archive.
    #[pyo3(signature = (batch, learning_rate=None, threshold_min=None))]
    fn set_rule(
        &self,
        py: Python<'_>,
        batch: bool,
        learning_rate: Option<f64>,
        threshold_min: Option<f64>,
    ) -> PyResult<()> {
        let soft = match (learning_rate, threshold_min) {
            (Some(learning_rate), Some(threshold_min)) => Some(Soft {
                learning_rate,
                threshold_min,
            }),
            (None, None) => None,
            _ => {
                return Err(PyValueError::new_err(
                    "a soft archive needs both learning_rate and threshold_min",
                ))
            }
        };
        let rule = if batch { Rule::Batch } else { Rule::Ordered };
        Ok(self.lock(py).inner.set_rule(rule, soft)?)
    }

    /// The thresholds of the given occupied cells (their objectives unless
    /// the archive is soft).
    fn thresholds<'py>(
        &self,
        py: Python<'py>,
        cells: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let c = c_order(&cells)?;
        let t = self.lock(py).inner.thresholds_of(&c)?;
        array(py, t, &[c.len()])
    }

    /// Sets the thresholds of occupied cells of a soft archive.
    fn set_thresholds(
        &self,
        py: Python<'_>,
        cells: PyReadonlyArray1<'_, i64>,
        values: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<()> {
        let (c, v) = (c_order(&cells)?, c_order(&values)?);
        Ok(self.lock(py).inner.set_thresholds(&c, &v)?)
    }

    /// `(status int32 (N,), index int64 (N,), kept int64 (K,), value
    /// float64 (N,))`; `kept` are the rows whose data are in the archive
    /// after the batch, `value` each row's improvement over the threshold
    /// it met.
    fn add<'py>(
        &self,
        py: Python<'py>,
        solution: PyReadonlyArray2<'py, f64>,
        objective: PyReadonlyArray1<'py, f64>,
        measures: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Added<'py>> {
        // For a big batch the decisions run detached on owned copies of
        // objective and measures; solutions are checked and only the kept
        // rows copied in afterwards, with the GIL held, so a big batch of
        // solutions is never copied whole.
        let (_, s) = rows_cow(&solution, self.solution_dim, "solution")?;
        let (_, m) = rows_cow(&measures, self.measure_dim, "measures")?;
        let o = c_order(&objective)?;
        let n = o.len();
        let mut guard = self.lock(py);
        let State { inner, scratch } = &mut *guard;
        if m.len() + n >= DETACH_VALUES {
            let [bo, bm] = scratch;
            for (buf, src) in [(&mut *bo, &*o), (&mut *bm, &*m)] {
                buf.clear();
                buf.shrink_to(2 * src.len()); // a one-off huge batch is not kept
                memory::reserve(buf, src.len(), "a copy of the batch")?;
                buf.extend_from_slice(src);
            }
            let (bo, bm) = (&*bo, &*bm);
            let r = py.detach(|| inner.decide(bo, bm))?;
            inner.commit(&r, &s, bo, bm)?;
            return add_result(py, r, n);
        }
        let r = inner.decide(&o, &m)?;
        inner.commit(&r, &s, &o, &m)?;
        add_result(py, r, n)
    }

    fn index_of<'py>(
        &self,
        py: Python<'py>,
        measures: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (_, m) = rows_cow(&measures, self.measure_dim, "measures")?;
        let idx = self.lock(py).inner.index_of(&m)?;
        let n = idx.len();
        array(py, idx, &[n])
    }

    fn occupied_indices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = self.lock(py).inner.occupied_indices();
        let n = v.len();
        array(py, v, &[n])
    }

    /// `(objective, measures, solution)` of the given occupied cells.
    fn gather<'py>(
        &self,
        py: Python<'py>,
        cells: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Gathered<'py>> {
        let c = c_order(&cells)?;
        gathered(py, &self.lock(py).inner, &c)
    }

    /// The solutions `(K, solution_dim)` of the given occupied cells (what
    /// parent sampling needs, without the rest of the elite records).
    fn solutions<'py>(
        &self,
        py: Python<'py>,
        cells: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let c = c_order(&cells)?;
        let s = self.lock(py).inner.solutions_of(&c)?;
        array(py, s, &[c.len(), self.solution_dim])
    }

    /// `(index, objective, measures, solution)` of all elites, by cell, all
    /// read under one lock.
    fn data<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Gathered<'py>)> {
        let guard = self.lock(py);
        let occ = guard.inner.occupied_indices();
        let g = gathered(py, &guard.inner, &occ)?;
        let n = occ.len();
        Ok((array(py, occ, &[n])?, g))
    }

    fn clear(&self, py: Python<'_>) {
        self.lock(py).inner.clear()
    }

    /// Replace the contents by saved elites. Each elite's measures must lie
    /// in its cell (a hand-edited or corrupt state is refused).
    fn restore(
        &self,
        py: Python<'_>,
        cells: PyReadonlyArray1<'_, i64>,
        objective: PyReadonlyArray1<'_, f64>,
        measures: PyReadonlyArray2<'_, f64>,
        solution: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<()> {
        let (_, m) = rows_cow(&measures, self.measure_dim, "measures")?;
        let (_, s) = rows_cow(&solution, self.solution_dim, "solution")?;
        let (c, o) = (c_order(&cells)?, c_order(&objective)?);
        Ok(self.lock(py).inner.restore(&c, &o, &m, &s)?)
    }

    /// The elites' statistics, the QD score with `qd_score_offset`.
    fn stats(&self, py: Python<'_>, qd_score_offset: f64) -> PyStats {
        let Stats {
            num_elites,
            coverage,
            qd_score,
            obj_max,
            obj_min,
            obj_mean,
        } = self.lock(py).inner.stats(qd_score_offset);
        PyStats {
            num_elites,
            coverage,
            qd_score,
            obj_max,
            obj_min,
            obj_mean,
        }
    }
}

/// An archive's statistics (`udqd._core.StoreStats`); the objective's
/// max, min and mean are None for an empty archive.
#[pyclass(name = "StoreStats", module = "udqd._core", frozen, get_all)]
pub struct PyStats {
    num_elites: usize,
    coverage: f64,
    qd_score: f64,
    obj_max: Option<f64>,
    obj_min: Option<f64>,
    obj_mean: Option<f64>,
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyArchive>()?;
    m.add_class::<PyStats>()
}
