//! The one conversion module of the pyo3 layer: Rust errors → Python
//! exceptions, numpy arrays → Rust buffers (with shape checks), Rust buffers
//! → numpy arrays, and Python ints → sizes.
//!
//! Arrays are read in C (row-major) order whatever their memory layout:
//! Fortran-ordered, sliced with steps, negative strides, read-only or
//! unaligned arrays are read element by element through their strides;
//! only a C-contiguous, aligned array is used as it lies. Borrowed numpy
//! data is copied into owned buffers before the GIL is released
//! (rust-numpy#497).

use std::borrow::Cow;

use numpy::ndarray::Dimension;
use numpy::{
    Element, PyArray1, PyArrayMethods, PyReadonlyArray, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyMemoryError, PyOverflowError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBool;

use crate::Error;

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        match e {
            Error::Invalid(m) | Error::Parse(m) => PyValueError::new_err(m),
            Error::Memory(m) => PyMemoryError::new_err(m),
            Error::Runtime(m) => PyRuntimeError::new_err(m),
        }
    }
}

/// The elements of `a` in C order: borrowed when its memory already is
/// that (C-contiguous and aligned), else an owned copy read through its
/// strides.
pub fn c_order<'a, T: Element + Copy, D: Dimension>(
    a: &'a PyReadonlyArray<'_, T, D>,
) -> PyResult<Cow<'a, [T]>> {
    if a.is_c_contiguous() && a.is_aligned() {
        if let Ok(s) = a.as_slice() {
            return Ok(Cow::Borrowed(s));
        }
    }
    Ok(Cow::Owned(strided_copy(a)?))
}

/// `a`'s elements in C order, read through its byte strides with unaligned
/// loads (so any layout numpy can describe is read correctly).
fn strided_copy<T: Element + Copy, D: Dimension>(
    a: &PyReadonlyArray<'_, T, D>,
) -> PyResult<Vec<T>> {
    let (shape, strides, n) = (a.shape(), a.strides(), a.len());
    let mut out: Vec<T> = crate::memory::with_capacity(n, "a copy of an input array")?;
    if n == 0 {
        return Ok(out);
    }
    let base = a.data() as *const u8;
    let nd = shape.len();
    let mut idx = vec![0usize; nd];
    let mut off: isize = 0;
    for _ in 0..n {
        // SAFETY: `idx` stays within `shape`, so `off` is the byte offset of
        // an element of the array; the readonly borrow keeps it alive and
        // unchanged; `read_unaligned` needs no alignment.
        out.push(unsafe { (base.offset(off) as *const T).read_unaligned() });
        let mut ax = nd;
        while ax > 0 {
            ax -= 1;
            idx[ax] += 1;
            off += strides[ax];
            if idx[ax] < shape[ax] {
                break;
            }
            off -= strides[ax] * shape[ax] as isize;
            idx[ax] = 0;
        }
    }
    Ok(out)
}

/// Check that an (N, width) array has that width.
fn check_width(shape: &[usize], width: usize, name: &str) -> PyResult<()> {
    if shape[1] != width {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape (N, {width}), got ({}, {})",
            shape[0], shape[1]
        )));
    }
    Ok(())
}

/// An (N, width) float64 array in C order, borrowed where possible.
pub fn rows_cow<'a>(
    a: &'a PyReadonlyArray2<'_, f64>,
    width: usize,
    name: &str,
) -> PyResult<(usize, Cow<'a, [f64]>)> {
    check_width(a.shape(), width, name)?;
    Ok((a.shape()[0], c_order(a)?))
}

/// An (N, width) float64 array as an owned flat row-major buffer.
pub fn rows(
    a: &PyReadonlyArray2<'_, f64>,
    width: usize,
    name: &str,
) -> PyResult<(usize, Vec<f64>)> {
    let (n, v) = rows_cow(a, width, name)?;
    Ok((n, v.into_owned()))
}

/// An (N, 2) array as points.
pub fn points(a: &PyReadonlyArray2<'_, f64>, name: &str) -> PyResult<Vec<[f64; 2]>> {
    let (_, v) = rows_cow(a, 2, name)?;
    Ok(v.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
}

/// Any array's elements in C order, owned.
pub fn owned<T: Element + Copy, D: Dimension>(a: &PyReadonlyArray<'_, T, D>) -> PyResult<Vec<T>> {
    Ok(c_order(a)?.into_owned())
}

/// ValueError unless every value is finite.
pub fn finite(v: &[f64], name: &str) -> PyResult<()> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(PyValueError::new_err(format!(
            "{name} must be finite; found {} at flat index {i}",
            v[i]
        ))),
    }
}

/// ValueError unless every value is a coordinate the maze geometry handles
/// exactly: finite and within ±`MAX_COORD` (beyond that a segment's
/// parametrisation has no precision left for the walls).
pub fn coords(v: &[f64], name: &str) -> PyResult<()> {
    finite(v, name)?;
    let m = crate::maze::MAX_COORD;
    match v.iter().position(|x| x.abs() > m) {
        None => Ok(()),
        Some(i) => Err(PyValueError::new_err(format!(
            "{name} must lie within ±{m:e}; found {} at flat index {i}",
            v[i]
        ))),
    }
}

/// A size argument: a Python int ≥ `min` (bool and float are `TypeError`;
/// negative, too small or beyond 2^64 are `ValueError`).
pub fn size_arg(obj: &Bound<'_, PyAny>, name: &str, min: u64) -> PyResult<usize> {
    let not_int = || {
        let t = obj
            .get_type()
            .name()
            .map(|t| t.to_string())
            .unwrap_or_default();
        PyTypeError::new_err(format!("{name} must be an int, got {t} {obj}"))
    };
    if obj.is_instance_of::<PyBool>() {
        return Err(not_int());
    }
    let too_large = || PyValueError::new_err(format!("{name} = {obj} is too large"));
    let v: i128 = match obj.extract::<i128>() {
        Ok(v) => v,
        Err(e) if e.is_instance_of::<PyOverflowError>(obj.py()) => return Err(too_large()),
        Err(_) => return Err(not_int()),
    };
    if v < min as i128 {
        return Err(PyValueError::new_err(format!(
            "{name} must be at least {min}, got {v}"
        )));
    }
    usize::try_from(v).map_err(|_| too_large())
}

/// A flat buffer as an array of the given shape.
pub fn array<'py, T: Element>(
    py: Python<'py>,
    v: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let a = PyArray1::from_vec(py, v);
    Ok(a.reshape(shape)?.into_any())
}
