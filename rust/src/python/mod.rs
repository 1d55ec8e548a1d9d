//! The pyo3 layer (`udqd._core`): converts numpy arrays and errors
//! (`convert`), releases the GIL around Rust work. No logic of its own lives
//! here; the Rust core checks the values, and `python/udqd/_core.pyi`
//! describes this module.

mod archive;
mod convert;
mod cvt;
mod drift;
mod generation;
mod maze;
mod parsec;
mod surrogate;
mod tasks;

use pyo3::prelude::*;

#[pyfunction]
fn set_num_threads(n: usize) -> PyResult<()> {
    Ok(crate::parallel::set_num_threads(n)?)
}

/// Gaussian mutation of a batch: clip(parents + sigma * N(0, 1), lower, upper).
#[pyfunction]
fn mutate<'py>(
    py: Python<'py>,
    parents: numpy::PyReadonlyArray2<'_, f64>,
    sigma: numpy::PyReadonlyArray1<'_, f64>,
    lower: numpy::PyReadonlyArray1<'_, f64>,
    upper: numpy::PyReadonlyArray1<'_, f64>,
    seed: u64,
) -> PyResult<Bound<'py, PyAny>> {
    use numpy::PyUntypedArrayMethods;
    let d = sigma.len();
    let (n, mut x) = convert::rows(&parents, d, "parents")?;
    let (s, l, u) = (
        convert::owned(&sigma)?,
        convert::owned(&lower)?,
        convert::owned(&upper)?,
    );
    py.detach(|| crate::mutation::mutate(&mut x, &s, &l, &u, seed))?;
    convert::array(py, x, &[n, d])
}

#[pyfunction]
fn num_threads() -> usize {
    crate::parallel::num_threads()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(mutate, m)?)?;
    archive::register(m)?;
    maze::register(m)?;
    drift::register(m)?;
    tasks::register(m)?;
    cvt::register(m)?;
    generation::register(m)?;
    surrogate::register(m)?;
    parsec::register(m)?;
    Ok(())
}
