//! The PARSEC airfoil geometry of a batch, for Python.

use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use super::convert::{array, owned, rows};
use crate::parsec::{self, Stations, GENES};

/// `(valid, area)` of each row of `genes` (N, 10) in [0, 1]: SAIL's
/// validity and the enclosed area at its 200 cosine-spaced stations.
#[pyfunction]
fn parsec_shapes<'py>(
    py: Python<'py>,
    genes: PyReadonlyArray2<'_, f64>,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let (n, g) = rows(&genes, GENES, "genes")?;
    let st = Stations::sail();
    let shapes = py.detach(move || parsec::shapes(&g, &st))?;
    let valid = shapes.iter().map(|s| s.valid).collect();
    let area = shapes.iter().map(|s| s.area).collect();
    Ok((array(py, valid, &[n])?, array(py, area, &[n])?))
}

/// `(z_upper, z_lower)`, each (N, K): both surfaces of each row of `genes`
/// at the chord stations `x` (K,) in [0, 1] (default SAIL's 200).
#[pyfunction]
#[pyo3(signature = (genes, x=None))]
fn parsec_surfaces<'py>(
    py: Python<'py>,
    genes: PyReadonlyArray2<'_, f64>,
    x: Option<PyReadonlyArray1<'_, f64>>,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let (n, g) = rows(&genes, GENES, "genes")?;
    let st = match x {
        Some(x) => Stations::new(owned(&x)?)?,
        None => Stations::sail(),
    };
    let k = st.len();
    let (u, l) = py.detach(move || parsec::batch_surfaces(&g, &st))?;
    Ok((array(py, u, &[n, k])?, array(py, l, &[n, k])?))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(parsec_shapes, m)?)?;
    m.add_function(wrap_pyfunction!(parsec_surfaces, m)?)?;
    Ok(())
}
