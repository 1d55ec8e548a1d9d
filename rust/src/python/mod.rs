//! The pyo3 layer (`udqd._core`): converts numpy arrays and errors, releases
//! the GIL around Rust work. No logic of its own lives here.

mod archive;
mod convert;
mod drift;
mod maze;
mod tasks;

use pyo3::prelude::*;

#[pyfunction]
fn set_num_threads(n: usize) -> PyResult<()> {
    crate::parallel::set_num_threads(n).map_err(convert::to_py)
}

#[pyfunction]
fn num_threads() -> usize {
    crate::parallel::num_threads()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(num_threads, m)?)?;
    archive::register(m)?;
    maze::register(m)?;
    drift::register(m)?;
    tasks::register(m)?;
    Ok(())
}
