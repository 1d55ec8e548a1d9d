//! The tasks' batched evaluation for Python.

use std::sync::Arc;

use numpy::PyReadonlyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::convert::{array, rows, to_py};
use super::maze::PyMaze;
use crate::tasks::planner::PathPlanning;
use crate::tasks::Evaluation;

/// An evaluation as a dict of numpy arrays.
pub fn evaluation_dict<'py>(py: Python<'py>, ev: Evaluation) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = ev.n;
    d.set_item("valid", array(py, ev.valid, &[n])?)?;
    d.set_item("objective", array(py, ev.objective, &[n])?)?;
    d.set_item("measures", array(py, ev.measures, &[n, 2])?)?;
    d.set_item("exits", array(py, ev.exits, &[n, ev.n_rings])?)?;
    d.set_item("escaped", array(py, ev.escaped, &[n])?)?;
    Ok(d)
}

#[pyclass(name = "PathPlanning", module = "udqd._core", frozen)]
pub struct PyPathPlanning {
    inner: Arc<PathPlanning>,
}

#[pymethods]
impl PyPathPlanning {
    #[new]
    #[pyo3(signature = (maze, n_nodes=7))]
    fn new(maze: &PyMaze, n_nodes: usize) -> PyResult<Self> {
        let t = PathPlanning::new(maze.inner.clone(), n_nodes).map_err(to_py)?;
        Ok(PyPathPlanning { inner: Arc::new(t) })
    }

    #[getter]
    fn solution_dim(&self) -> usize {
        self.inner.solution_dim()
    }

    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        solutions: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (_, g) = rows(&solutions, self.inner.solution_dim(), "solutions")?;
        let task = self.inner.clone();
        let ev = py.detach(move || task.evaluate(&g)).map_err(to_py)?;
        evaluation_dict(py, ev)
    }

    fn paths<'py>(
        &self,
        py: Python<'py>,
        solutions: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (n, g) = rows(&solutions, self.inner.solution_dim(), "solutions")?;
        let p = self.inner.paths(&g).map_err(to_py)?;
        array(py, p, &[n, self.inner.n_nodes + 1, 2])
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPathPlanning>()
}
