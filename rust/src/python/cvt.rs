//! `udqd._core.CentroidIndex`: nearest-centroid binning for `udqd.CVTArchive`.

use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use super::convert::{array, rows};
use crate::archive::Centroids;

#[pyclass(name = "CentroidIndex", module = "udqd._core", frozen)]
pub struct PyCentroidIndex {
    pub(crate) inner: Centroids,
}

#[pymethods]
impl PyCentroidIndex {
    #[new]
    fn new(centroids: PyReadonlyArray2<'_, f64>) -> PyResult<Self> {
        let dim = centroids.shape()[1];
        let (_, v) = rows(&centroids, dim, "centroids")?;
        Ok(PyCentroidIndex {
            inner: Centroids::new(v, dim)?,
        })
    }

    #[getter]
    fn cells(&self) -> usize {
        self.inner.cells()
    }

    #[getter]
    fn measure_dim(&self) -> usize {
        self.inner.dim()
    }

    /// The centroids, `(cells, measure_dim)`.
    fn centroids<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c = &self.inner;
        array(py, c.points().to_vec(), &[c.cells(), c.dim()])
    }

    /// Cell (int64) of each row of an (N, measure_dim) array, with the GIL
    /// released (the rows are an owned copy).
    fn index_of<'py>(
        &self,
        py: Python<'py>,
        measures: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (n, m) = rows(&measures, self.inner.dim(), "measures")?;
        let inner = &self.inner;
        let idx = py.detach(|| inner.nearest(&m))?;
        array(py, idx, &[n])
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCentroidIndex>()
}
