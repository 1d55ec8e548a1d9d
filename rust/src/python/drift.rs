//! The projection model's GP mean and the drift of a batch, for Python.

use std::sync::Arc;

use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use super::convert::{array, finite, owned, points, rows};
use crate::drift::{DriftModel, ProjectionGp};

fn pair(a: &PyReadonlyArray1<'_, f64>, name: &str) -> PyResult<[f64; 2]> {
    let v = owned(a)?;
    if v.len() != 2 {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (2,) (one value per coordinate), got ({},)",
            v.len()
        )));
    }
    Ok([v[0], v[1]])
}

/// GP mean of T̂ plus, optionally, the selection it scores drift against.
#[pyclass(name = "DriftModel", module = "udqd._core", frozen)]
pub struct PyDriftModel {
    gp: Arc<ProjectionGp>,
    drift: Option<Arc<DriftModel>>,
}

#[pymethods]
impl PyDriftModel {
    /// `x` (m, n) training genomes, `alpha` (m, 2), `y_mean`,
    /// `signal_variance`, `length_scale` (2,) each; `coords` (m', 2) and
    /// `selected` (m',) bool for drift (both or neither).
    #[new]
    #[pyo3(signature = (x, alpha, y_mean, signal_variance, length_scale, coords=None, selected=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        x: PyReadonlyArray2<'_, f64>,
        alpha: PyReadonlyArray2<'_, f64>,
        y_mean: PyReadonlyArray1<'_, f64>,
        signal_variance: PyReadonlyArray1<'_, f64>,
        length_scale: PyReadonlyArray1<'_, f64>,
        coords: Option<PyReadonlyArray2<'_, f64>>,
        selected: Option<PyReadonlyArray1<'_, bool>>,
    ) -> PyResult<Self> {
        let n = x.shape()[1];
        let (_, xv) = rows(&x, n, "x")?;
        let (_, av) = rows(&alpha, 2, "alpha")?;
        let a0 = av.iter().step_by(2).copied().collect();
        let a1 = av.iter().skip(1).step_by(2).copied().collect();
        let gp = ProjectionGp::new(
            &xv,
            n,
            [a0, a1],
            pair(&y_mean, "y_mean")?,
            pair(&signal_variance, "signal_variance")?,
            pair(&length_scale, "length_scale")?,
        )?;
        let drift = match (coords, selected) {
            (Some(c), Some(s)) => {
                let pts = points(&c, "coords")?;
                let mask = owned(&s)?;
                Some(Arc::new(DriftModel::new(gp.clone(), &pts, &mask)?))
            }
            (None, None) => None,
            _ => {
                return Err(PyValueError::new_err(
                    "give coords and selected together (or neither)",
                ))
            }
        };
        Ok(PyDriftModel {
            gp: Arc::new(gp),
            drift,
        })
    }

    #[getter]
    fn dim(&self) -> usize {
        self.gp.dim()
    }

    #[getter]
    fn n_training(&self) -> usize {
        self.gp.len()
    }

    /// T̂ of each row of `solutions` (k, n) → (k, 2).
    fn predict<'py>(
        &self,
        py: Python<'py>,
        solutions: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (k, s) = rows(&solutions, self.gp.dim(), "solutions")?;
        let gp = self.gp.clone();
        let p = py.detach(move || gp.predict(&s))?;
        array(py, p.into_iter().flatten().collect(), &[k, 2])
    }

    /// Drift d ∈ [0, 1] of each row of `solutions` (k, n) → (k,).
    fn drift<'py>(
        &self,
        py: Python<'py>,
        solutions: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let dm = self.drift.clone().ok_or_else(|| {
            PyValueError::new_err("this DriftModel has no coords/selection; only predict works")
        })?;
        let (k, s) = rows(&solutions, self.gp.dim(), "solutions")?;
        let d = py.detach(move || dm.drift(&s))?;
        array(py, d, &[k])
    }

    /// Drift of points already in similarity space, (k, 2) → (k,).
    fn drift_of_points<'py>(
        &self,
        py: Python<'py>,
        points_2d: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let dm = self
            .drift
            .clone()
            .ok_or_else(|| PyValueError::new_err("this DriftModel has no coords/selection"))?;
        let p = points(&points_2d, "points")?;
        finite(p.as_flattened(), "points")?;
        let k = p.len();
        array(py, dm.drift_of_points(&p), &[k])
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDriftModel>()
}
