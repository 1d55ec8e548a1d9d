//! The one error type of the crate. Each kind maps to its own Python
//! exception in the pyo3 layer (`impl From<Error> for PyErr` in
//! `python/convert.rs`): `Invalid` and `Parse` → `ValueError`, `Memory` →
//! `MemoryError`, `Runtime` → `RuntimeError`.

use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// Input that does not have the expected form (shape, range, finiteness).
    Invalid(String),
    /// A file or text that could not be parsed (PBM, JSON).
    Parse(String),
    /// An allocation that is larger than this machine's memory or failed;
    /// the message names the size.
    Memory(String),
    /// The system refused a resource other than memory (e.g. threads).
    Runtime(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Invalid(m) | Error::Parse(m) | Error::Memory(m) | Error::Runtime(m) => {
                write!(f, "{m}")
            }
        }
    }
}

impl std::error::Error for Error {}

pub type Result<T> = std::result::Result<T, Error>;

pub(crate) fn invalid<T>(msg: impl Into<String>) -> Result<T> {
    Err(Error::Invalid(msg.into()))
}
