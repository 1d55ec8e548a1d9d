//! A fitted GP's batch prediction (SAIL's surrogate) and the airfoil's
//! surrogate of a batch in one call, for Python.

use std::sync::Arc;

use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use super::convert::{array, owned, rows};
use crate::acquisition::AirfoilSurrogate;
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

/// SAIL's airfoil surrogate: the PARSEC geometry, the GPs of log cD and
/// cL on the valid shapes, the drag fitness (`udqd.sail.outputs`).
#[pyclass(name = "AirfoilSurrogate", module = "udqd._core", frozen)]
pub struct PyAirfoilSurrogate {
    inner: Arc<AirfoilSurrogate>,
}

#[pymethods]
impl PyAirfoilSurrogate {
    /// `log_cd` (with the spread when `kappa` > 0) and `cl`: the GPs;
    /// `lower`, `upper` (10,): the box their inputs are scaled from;
    /// `kappa`: the optimism on log cD; `base_area`, `base_cl`: A0 and cL0.
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(
        log_cd: &PyGpPredictor,
        cl: &PyGpPredictor,
        lower: PyReadonlyArray1<'_, f64>,
        upper: PyReadonlyArray1<'_, f64>,
        kappa: f64,
        base_area: f64,
        base_cl: f64,
    ) -> PyResult<Self> {
        let inner = AirfoilSurrogate::new(
            log_cd.gp.clone(),
            cl.gp.clone(),
            owned(&lower)?,
            owned(&upper)?,
            kappa,
            base_area,
            base_cl,
        )?;
        Ok(PyAirfoilSurrogate {
            inner: Arc::new(inner),
        })
    }

    /// `(objective, valid, log_cd_mean, log_cd_std, cl_mean)`, each (N,),
    /// of `genes` (N, 10) in [0, 1].
    #[allow(clippy::type_complexity)]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        genes: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<(
        Bound<'py, PyAny>,
        Bound<'py, PyAny>,
        Bound<'py, PyAny>,
        Bound<'py, PyAny>,
        Bound<'py, PyAny>,
    )> {
        let (n, g) = rows(&genes, crate::parsec::GENES, "genes")?;
        let s = self.inner.clone();
        let p = py.detach(move || s.predict(&g))?;
        Ok((
            array(py, p.objective, &[n])?,
            array(py, p.valid, &[n])?,
            array(py, p.log_cd_mean, &[n])?,
            array(py, p.log_cd_std, &[n])?,
            array(py, p.cl_mean, &[n])?,
        ))
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyGpPredictor>()?;
    m.add_class::<PyAirfoilSurrogate>()
}
