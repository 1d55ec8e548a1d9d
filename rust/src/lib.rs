//! udqd's Rust core: maze geometry, the two tasks' batched evaluation, the
//! grid archive, drift scoring, the PARSEC airfoil geometry and SAIL's
//! batch surrogate. This crate is a plain library with its own
//! tests; the pyo3 layer (`python` feature) only converts types and errors.

pub mod acquisition;
pub mod archive;
pub mod cpu;
pub mod drift;
pub mod error;
pub mod fastmath;
pub mod generation;
pub mod maze;
pub mod memory;
pub mod mutation;
pub mod parallel;
pub mod parsec;
pub mod rng;
pub mod surrogate;
pub mod tasks;

#[cfg(feature = "python")]
mod python;

pub use error::{Error, Result};
pub use maze::Maze;
