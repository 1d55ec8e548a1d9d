//! The tasks: genome batches in, per-solution objective, measures and exits out.

#[cfg(feature = "ablation")]
pub mod ablation;
pub mod batch;
pub mod descriptor;
pub mod elman;
pub mod neurocontrol;
pub mod planner;
pub mod robot;

pub use batch::Evaluation;

use crate::error::Result;

/// A task that lives in Rust: what the Python boundary (`udqd._core.Task`)
/// and the one-call MAP-Elites generation need. A new Rust task implements
/// the three required methods; descriptors come with them.
pub trait Task: Send + Sync {
    /// Genes per solution.
    fn solution_dim(&self) -> usize;
    /// Exits per solution (the maze's rings; 0 where a task has none).
    fn n_rings(&self) -> usize;
    /// Evaluate a flat batch (rows of `solution_dim`), in parallel.
    fn evaluate(&self, genomes: &[f64]) -> Result<Evaluation>;
    /// [`Task::evaluate`] plus each solution's behaviour descriptor with `k`
    /// points (the evaluation's `descriptors`, n × 2k; see [`descriptor`]),
    /// from the same evaluation
    /// (one rollout or path per row; [`descriptor::evaluate`] is the loop
    /// for tasks that evaluate row by row).
    fn evaluate_with_descriptors(&self, genomes: &[f64], k: usize) -> Result<Evaluation>;
}
