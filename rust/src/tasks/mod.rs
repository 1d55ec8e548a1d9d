//! The tasks: genome batches in, per-solution objective, measures and exits out.

pub mod batch;
pub mod descriptor;
pub mod elman;
pub mod neurocontrol;
pub mod planner;
pub mod robot;

pub use batch::Evaluation;
