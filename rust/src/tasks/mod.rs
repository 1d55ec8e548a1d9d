//! The tasks: genome batches in, per-solution objective, measures and the
//! task's own extra fields out.

#[cfg(feature = "ablation")]
pub mod ablation;
pub mod batch;
pub mod descriptor;
pub mod elman;
pub mod evaluation;
pub mod neurocontrol;
pub mod planner;
pub mod robot;

pub use evaluation::{Dtype, Evaluation, Extra, Field, Values};

use crate::error::{invalid, Result};

/// A task that lives in Rust: what the Python boundary (`udqd._core.Task`)
/// and the one-call MAP-Elites generation need. A new Rust task implements
/// `solution_dim` and `evaluate`; the rest have defaults (no extra fields,
/// no behaviour descriptors).
pub trait Task: Send + Sync {
    /// Genes per solution.
    fn solution_dim(&self) -> usize;
    /// The per-solution extras every [`Evaluation`] of this task carries,
    /// in this order (the maze tasks: `exits` and `escaped`; none unless
    /// declared).
    fn extra_fields(&self) -> Vec<Field> {
        Vec::new()
    }
    /// Evaluate a flat batch (rows of `solution_dim`), in parallel.
    fn evaluate(&self, genomes: &[f64]) -> Result<Evaluation>;
    /// Does [`Task::evaluate_with_descriptors`] give behaviour descriptors?
    fn has_descriptors(&self) -> bool {
        false
    }
    /// [`Task::evaluate`] plus each solution's behaviour descriptor with `k`
    /// points (the evaluation's `descriptors`, n × 2k; see [`descriptor`]),
    /// from the same evaluation
    /// (one rollout or path per row; [`descriptor::evaluate`] is the loop
    /// for tasks that evaluate row by row). Tasks without descriptors
    /// refuse.
    fn evaluate_with_descriptors(&self, genomes: &[f64], k: usize) -> Result<Evaluation> {
        let _ = (genomes, k);
        invalid("this task has no behaviour descriptors")
    }
}
