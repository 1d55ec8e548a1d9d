//! numpy ↔ Rust conversions with shape checks. Borrowed numpy data is copied
//! into owned buffers before the GIL is released (rust-numpy#497).

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

pub fn to_py(e: crate::Error) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// An (N, width) float64 array as an owned flat row-major buffer.
pub fn rows(
    a: &PyReadonlyArray2<'_, f64>,
    width: usize,
    name: &str,
) -> PyResult<(usize, Vec<f64>)> {
    let shape = a.shape();
    if shape[1] != width {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (N, {width}), got ({}, {})",
            shape[0], shape[1]
        )));
    }
    let v = match a.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => a.as_array().iter().copied().collect(),
    };
    Ok((shape[0], v))
}

/// An (N, 2) array as points.
pub fn points(a: &PyReadonlyArray2<'_, f64>, name: &str) -> PyResult<Vec<[f64; 2]>> {
    let (_, v) = rows(a, 2, name)?;
    Ok(v.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
}

pub fn vec1(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    match a.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => a.as_array().iter().copied().collect(),
    }
}

/// A flat buffer as an array of the given shape.
pub fn array<'py, T: numpy::Element>(
    py: Python<'py>,
    v: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let a = PyArray1::from_vec(py, v);
    Ok(a.reshape(shape)?.into_any())
}
