//! `udqd._core.GridArchiveCore`: the Rust grid archive for `udqd.archive`.
//! Small batches work on the borrowed numpy data directly (per-call overhead
//! dominates there); for big ones the cell decisions run with the GIL
//! released on owned copies of objective and measures, and only the kept
//! rows' solutions are copied in, with the GIL held.

use std::borrow::Cow;

use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::convert::{array, to_py};
use crate::archive::{AddResult, GridArchive, Stats};

/// Batches with at least this many objective and measure values are
/// decided detached, on owned copies.
const DETACH_VALUES: usize = 1 << 13;

#[pyclass(name = "GridArchiveCore", module = "udqd._core")]
pub struct PyGridArchive {
    inner: GridArchive,
    /// Owned copies of a big batch, kept between calls so that their pages
    /// are not faulted in again for every batch.
    scratch: [Vec<f64>; 2],
}

fn flat2<'a>(
    a: &'a PyReadonlyArray2<'_, f64>,
    width: usize,
    name: &str,
) -> PyResult<Cow<'a, [f64]>> {
    let shape = a.shape();
    if shape[1] != width {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (N, {width}), got ({}, {})",
            shape[0], shape[1]
        )));
    }
    Ok(match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    })
}

fn flat1<'a, T: numpy::Element + Copy>(a: &'a PyReadonlyArray1<'_, T>) -> Cow<'a, [T]> {
    match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    }
}

type Gathered<'py> = (Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>);

fn add_result(py: Python<'_>, r: AddResult, n: usize) -> PyResult<Gathered<'_>> {
    let k = r.kept.len();
    let kept: Vec<i64> = r.kept.into_iter().map(|x| x as i64).collect();
    Ok((
        array(py, r.status, &[n])?,
        array(py, r.index, &[n])?,
        array(py, kept, &[k])?,
    ))
}

impl PyGridArchive {
    fn gathered<'py>(&self, py: Python<'py>, cells: &[i64]) -> PyResult<Gathered<'py>> {
        let (o, m, s) = self.inner.gather(cells).map_err(to_py)?;
        let k = cells.len();
        Ok((
            array(py, o, &[k])?,
            array(py, m, &[k, self.inner.measure_dim()])?,
            array(py, s, &[k, self.inner.solution_dim()])?,
        ))
    }
}

#[pymethods]
impl PyGridArchive {
    #[new]
    #[pyo3(signature = (solution_dim, dims, ranges, minimize=false, epsilon=crate::archive::DEFAULT_EPSILON))]
    fn new(
        solution_dim: usize,
        dims: Vec<usize>,
        ranges: Vec<(f64, f64)>,
        minimize: bool,
        epsilon: f64,
    ) -> PyResult<Self> {
        let inner =
            GridArchive::new(solution_dim, &dims, &ranges, minimize, epsilon).map_err(to_py)?;
        Ok(PyGridArchive {
            inner,
            scratch: Default::default(),
        })
    }

    #[getter]
    fn cells(&self) -> usize {
        self.inner.cells()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// `(status int32 (N,), index int64 (N,), kept int64 (K,))`; `kept` are the
    /// rows whose data are in the archive after the batch.
    fn add<'py>(
        &mut self,
        py: Python<'py>,
        solution: PyReadonlyArray2<'py, f64>,
        objective: PyReadonlyArray1<'py, f64>,
        measures: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Gathered<'py>> {
        // For a big batch the decisions run detached on owned copies of
        // objective and measures; solutions are checked and only the kept
        // rows copied in afterwards, with the GIL held, so a big batch of
        // solutions is never copied whole.
        let s = flat2(&solution, self.inner.solution_dim(), "solution")?;
        let m = flat2(&measures, self.inner.measure_dim(), "measures")?;
        let o = flat1(&objective);
        let n = o.len();
        if m.len() + n >= DETACH_VALUES {
            let [bo, bm] = &mut self.scratch;
            for (buf, src) in [(&mut *bo, &*o), (&mut *bm, &*m)] {
                buf.clear();
                buf.shrink_to(2 * src.len()); // a one-off huge batch is not kept
                buf.extend_from_slice(src);
            }
            let inner = &mut self.inner;
            let (bo, bm) = (&*bo, &*bm);
            let r = py.detach(|| inner.decide(bo, bm)).map_err(to_py)?;
            inner.check_solutions(&s, n).map_err(to_py)?;
            inner.commit(&r, bo, bm, &s);
            return add_result(py, r, n);
        }
        let r = self.inner.decide(&o, &m).map_err(to_py)?;
        self.inner.check_solutions(&s, n).map_err(to_py)?;
        self.inner.commit(&r, &o, &m, &s);
        add_result(py, r, n)
    }
    fn index_of<'py>(
        &self,
        py: Python<'py>,
        measures: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let m = flat2(&measures, self.inner.measure_dim(), "measures")?;
        let idx = self.inner.index_of(&m).map_err(to_py)?;
        let n = idx.len();
        array(py, idx, &[n])
    }

    fn occupied_indices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = self.inner.occupied_indices();
        let n = v.len();
        array(py, v, &[n])
    }

    /// `(objective, measures, solution)` of the given occupied cells.
    fn gather<'py>(
        &self,
        py: Python<'py>,
        cells: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Gathered<'py>> {
        let c = flat1(&cells);
        self.gathered(py, &c)
    }

    /// `(index, objective, measures, solution)` of all elites, by cell.
    fn data<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Gathered<'py>)> {
        let occ = self.inner.occupied_indices();
        let g = self.gathered(py, &occ)?;
        let n = occ.len();
        Ok((array(py, occ, &[n])?, g))
    }

    fn clear(&mut self) {
        self.inner.clear()
    }

    fn restore(
        &mut self,
        cells: PyReadonlyArray1<'_, i64>,
        objective: PyReadonlyArray1<'_, f64>,
        measures: PyReadonlyArray2<'_, f64>,
        solution: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<()> {
        let m = flat2(&measures, self.inner.measure_dim(), "measures")?;
        let s = flat2(&solution, self.inner.solution_dim(), "solution")?;
        self.inner
            .restore(&flat1(&cells), &flat1(&objective), &m, &s)
            .map_err(to_py)
    }

    /// `(num_elites, coverage, qd_score, obj_max, obj_min, obj_mean)`.
    fn stats(
        &self,
        qd_score_offset: f64,
    ) -> (usize, f64, f64, Option<f64>, Option<f64>, Option<f64>) {
        let Stats {
            num_elites,
            coverage,
            qd_score,
            obj_max,
            obj_min,
            obj_mean,
        } = self.inner.stats(qd_score_offset);
        (num_elites, coverage, qd_score, obj_max, obj_min, obj_mean)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyGridArchive>()
}
