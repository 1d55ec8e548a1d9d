//! Batched evaluation on all cores. Each solution writes only its own slots,
//! so results are identical for any number of threads.

use rayon::prelude::*;

use super::evaluation::{Dtype, Evaluation, Extra, Field, Values};
use crate::error::{invalid, Result};
use crate::maze::{exits, Maze};

/// The extra fields of the maze tasks: `exits` (n × rings, the exit per
/// ring, 0 = ends inside) and `escaped`.
pub fn maze_fields(n_rings: usize) -> Vec<Field> {
    vec![
        Field::new("exits", &[n_rings], Dtype::I64),
        Field::new("escaped", &[], Dtype::Bool),
    ]
}

/// An evaluation of the maze tasks from its columns.
pub fn maze_evaluation(
    mut ev: Evaluation,
    n_rings: usize,
    exits: Vec<i64>,
    escaped: Vec<bool>,
) -> Evaluation {
    let [f_exits, f_escaped]: [Field; 2] = maze_fields(n_rings).try_into().expect("two fields");
    ev.extras = vec![
        Extra {
            field: f_exits,
            values: Values::I64(exits),
        },
        Extra {
            field: f_escaped,
            values: Values::Bool(escaped),
        },
    ];
    ev
}

/// The `exits` of a maze task's evaluation (empty for other tasks).
pub fn exits_of(ev: &Evaluation) -> &[i64] {
    ev.extra("exits").and_then(Values::as_i64).unwrap_or(&[])
}

/// The `escaped` of a maze task's evaluation (empty for other tasks).
pub fn escaped_of(ev: &Evaluation) -> &[bool] {
    ev.extra("escaped").and_then(Values::as_bool).unwrap_or(&[])
}

/// One solution's slots in an [`Evaluation`] of a maze task.
pub struct Slot<'a> {
    pub valid: &'a mut bool,
    pub objective: &'a mut f64,
    pub measures: &'a mut [f64],
    pub exits: &'a mut [i64],
    pub escaped: &'a mut bool,
}

impl Slot<'_> {
    /// Fill the slot from a solution's path or trajectory: validity, the
    /// objective, the end point / world size (clipped) as measures, the ring
    /// exits and whether it escaped. Shared by the maze tasks. A solution
    /// whose objective or end point is not finite (an overflow on the way)
    /// is never valid.
    pub fn write_outcome(self, maze: &Maze, valid: bool, objective: f64, traj: &[[f64; 2]]) {
        let size = maze.size();
        let end = traj.last().copied().unwrap_or(maze.start());
        let finite = objective.is_finite() && end[0].is_finite() && end[1].is_finite();
        *self.valid = valid && finite;
        *self.objective = objective;
        self.measures[0] = (end[0] / size[0]).clamp(0.0, 1.0);
        self.measures[1] = (end[1] / size[1]).clamp(0.0, 1.0);
        for (k, ring) in maze.rings().iter().enumerate() {
            self.exits[k] = i64::from(ring.trajectory_exit(traj));
        }
        *self.escaped = exits::escaped(maze.rings(), end);
    }

    /// The row of a solution found invalid before its outcome was computed
    /// (a path that hits a wall): not valid, objective and measures NaN, no
    /// exits, not escaped. NaN, not a number that looks like a result: such
    /// a row can never be inserted by mistake (archives refuse NaN).
    pub fn write_invalid(self) {
        *self.valid = false;
        *self.objective = f64::NAN;
        self.measures.fill(f64::NAN);
        self.exits.fill(0);
        *self.escaped = false;
    }
}

/// Check a flat genome batch: a whole number of rows of `dim`, all finite.
pub fn check_genomes(genomes: &[f64], dim: usize) -> Result<usize> {
    if dim == 0 || genomes.len() % dim != 0 {
        return invalid(format!(
            "expected solutions of width {dim}, got {} numbers",
            genomes.len()
        ));
    }
    if let Some(i) = genomes.iter().position(|v| !v.is_finite()) {
        return invalid(format!(
            "solution {} has a non-finite value (NaN or inf) at column {}",
            i / dim,
            i % dim
        ));
    }
    Ok(genomes.len() / dim)
}

/// Measures of the maze tasks: the end point divided by the world size.
pub const MAZE_MEASURES: usize = 2;

/// Evaluate every row of `genomes` (width `dim`) with `f`, in parallel.
pub fn evaluate<F>(genomes: &[f64], dim: usize, n_rings: usize, f: F) -> Result<Evaluation>
where
    F: Fn(&[f64], Slot<'_>) + Sync,
{
    evaluate_min_parallel(genomes, dim, n_rings, 1, f)
}

/// [`evaluate`], but batches of fewer than `min_parallel` rows (and every
/// batch when batched work has one thread) run on the calling thread:
/// handing a batch to the pool and waiting for it costs several µs, more
/// than a small batch of cheap rows (paths) takes. The rows are the same
/// either way.
pub fn evaluate_min_parallel<F>(
    genomes: &[f64],
    dim: usize,
    n_rings: usize,
    min_parallel: usize,
    f: F,
) -> Result<Evaluation>
where
    F: Fn(&[f64], Slot<'_>) + Sync,
{
    evaluate_rows(genomes, dim, n_rings, 0, min_parallel, |g, s, _| f(g, s))
}

/// The loop under [`evaluate`] and the descriptor evaluation: every row of
/// `genomes` gets its [`Slot`] and its row of the evaluation's
/// `descriptors` (`width` numbers; 0: no descriptors). Rows
/// write only their own slots, so the result does not depend on the number
/// of threads; batches under `min_parallel` rows, or with one thread, stay
/// on the calling thread.
pub fn evaluate_rows<F>(
    genomes: &[f64],
    dim: usize,
    n_rings: usize,
    width: usize,
    min_parallel: usize,
    f: F,
) -> Result<Evaluation>
where
    F: Fn(&[f64], Slot<'_>, &mut [f64]) + Sync,
{
    let n = check_genomes(genomes, dim)?;
    let total = n.checked_mul(width).ok_or_else(|| {
        crate::Error::Memory(format!("{n} rows of {width} extra numbers are too many"))
    })?;
    let mut extra: Vec<f64> = crate::memory::zeroed(total, "the descriptors")?;
    let mut ev = Evaluation::new(n, MAZE_MEASURES, &[]);
    let mut all_exits: Vec<i64> = vec![0; n * n_rings];
    let mut all_escaped = vec![false; n];
    let m = MAZE_MEASURES;
    if n < min_parallel || crate::parallel::num_threads() == 1 {
        for (i, g) in genomes.chunks(dim).enumerate() {
            let slot = Slot {
                valid: &mut ev.valid[i],
                objective: &mut ev.objective[i],
                measures: &mut ev.measures[m * i..m * (i + 1)],
                exits: &mut all_exits[i * n_rings..(i + 1) * n_rings],
                escaped: &mut all_escaped[i],
            };
            f(g, slot, &mut extra[i * width..(i + 1) * width]);
        }
        let ev = maze_evaluation(ev, n_rings, all_exits, all_escaped);
        return Ok(ev.with_descriptors(width, extra));
    }
    crate::parallel::install(|| {
        // Dummy rows keep the zip aligned when a row has no exits or no
        // extra numbers (chunks of 0 do not exist); untouched, so their
        // zeroed pages are never written.
        let mut no_exits = vec![0i64; if n_rings == 0 { n } else { 0 }];
        let exits: &mut [i64] = if n_rings == 0 {
            &mut no_exits
        } else {
            &mut all_exits
        };
        let mut no_extra = vec![0.0f64; if width == 0 { n } else { 0 }];
        let extra: &mut [f64] = if width == 0 {
            &mut no_extra
        } else {
            &mut extra
        };
        genomes
            .par_chunks(dim)
            .zip(ev.valid.par_iter_mut())
            .zip(ev.objective.par_iter_mut())
            .zip(ev.measures.par_chunks_mut(m))
            .zip(exits.par_chunks_mut(n_rings.max(1)))
            .zip(all_escaped.par_iter_mut())
            .zip(extra.par_chunks_mut(width.max(1)))
            .with_min_len(4)
            .for_each(
                |((((((g, valid), objective), measures), exits), escaped), row)| {
                    let slot = Slot {
                        valid,
                        objective,
                        measures,
                        exits: &mut exits[..n_rings],
                        escaped,
                    };
                    f(g, slot, &mut row[..width])
                },
            );
    });
    let ev = maze_evaluation(ev, n_rings, all_exits, all_escaped);
    Ok(ev.with_descriptors(width, extra))
}
