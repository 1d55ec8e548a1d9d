//! The tasks: genome batches in, per-solution objective, measures and exits out.

pub mod batch;
pub mod planner;

pub use batch::Evaluation;
