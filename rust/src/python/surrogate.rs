//! A fitted GP's batch prediction (SAIL's surrogate), for Python.

use std::sync::Arc;

use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use super::convert::{array, owned, rows};
use crate::surrogate::{GpFit, GpPredictor, Kernel};

/// Mean and spread of a GP fitted by scikit-learn (`udqd.surrogate`).
#[pyclass(name = "GpPredictor", module = "udqd._core", frozen)]
pub struct PyGpPredictor {
    gp: Arc<GpPredictor>,
}

#[pymethods]
impl PyGpPredictor {
    /// `x` (n, d) training inputs, `length_scale` (d,), `alpha` (n,),
    /// `amplitude`, `noise`, `y_mean`, `y_std`; `l_inv` (n, n) for the
    /// spread (None: the mean only); `kernel` "rbf" or "matern52".
    #[new]
    #[pyo3(signature = (x, length_scale, alpha, amplitude, noise, y_mean, y_std, l_inv=None, kernel="rbf"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        x: PyReadonlyArray2<'_, f64>,
        length_scale: PyReadonlyArray1<'_, f64>,
        alpha: PyReadonlyArray1<'_, f64>,
        amplitude: f64,
        noise: f64,
        y_mean: f64,
        y_std: f64,
        l_inv: Option<PyReadonlyArray2<'_, f64>>,
        kernel: &str,
    ) -> PyResult<Self> {
        let ls = owned(&length_scale)?;
        let (n, xv) = rows(&x, ls.len(), "x")?;
        let l_inv = match l_inv {
            Some(a) => Some(rows(&a, n, "l_inv")?.1),
            None => None,
        };
        let gp = GpPredictor::new(GpFit {
            kernel: Kernel::parse(kernel)?,
            x: xv,
            length_scale: ls,
            alpha: owned(&alpha)?,
            amplitude,
            noise,
            y_mean,
            y_std,
            l_inv,
        })?;
        Ok(PyGpPredictor { gp: Arc::new(gp) })
    }

    #[getter]
    fn dim(&self) -> usize {
        self.gp.dim()
    }

    #[getter]
    fn n_training(&self) -> usize {
        self.gp.len()
    }

    #[getter]
    fn has_std(&self) -> bool {
        self.gp.has_std()
    }

    /// Mean (k,) of each row of `solutions` (k, d), or with `return_std`
    /// the pair (mean, std).
    #[pyo3(signature = (solutions, return_std=false))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        solutions: PyReadonlyArray2<'_, f64>,
        return_std: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (k, s) = rows(&solutions, self.gp.dim(), "solutions")?;
        let gp = self.gp.clone();
        let (m, sd) = py.detach(move || gp.predict(&s, return_std))?;
        let mean = array(py, m, &[k])?;
        match sd {
            Some(sd) => Ok((mean, array(py, sd, &[k])?).into_pyobject(py)?.into_any()),
            None => Ok(mean),
        }
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyGpPredictor>()
}
