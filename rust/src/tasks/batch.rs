//! Batched evaluation on all cores. Each solution writes only its own slots,
//! so results are identical for any number of threads.

use rayon::prelude::*;

use crate::error::{invalid, Result};
use crate::maze::{exits, Maze};

/// Per-solution results of a batch, flat row-major arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub n: usize,
    /// Measures per solution (2 for the maze tasks: the end point).
    pub n_measures: usize,
    pub n_rings: usize,
    pub valid: Vec<bool>,
    pub objective: Vec<f64>,
    /// n × n_measures (the maze tasks: final position / world size,
    /// clipped to [0, 1]).
    pub measures: Vec<f64>,
    /// n × n_rings: exit per ring, 0 = ends inside.
    pub exits: Vec<u8>,
    pub escaped: Vec<bool>,
    /// Numbers per behaviour descriptor (2 × points); 0 when none were
    /// asked for.
    pub descriptor_width: usize,
    /// n × descriptor_width: the behaviour descriptors, when asked for.
    pub descriptors: Vec<f64>,
}

impl Evaluation {
    /// `n` rows, not valid yet, with `n_measures` measures and `n_rings`
    /// exits each.
    pub fn new(n: usize, n_measures: usize, n_rings: usize) -> Evaluation {
        Evaluation {
            n,
            n_measures,
            n_rings,
            valid: vec![false; n],
            objective: vec![0.0; n],
            measures: vec![0.0; n_measures * n],
            exits: vec![0; n * n_rings],
            escaped: vec![false; n],
            descriptor_width: 0,
            descriptors: Vec::new(),
        }
    }
}

impl Evaluation {
    /// Row `slot` takes row `row` of `from` (an evaluation of the same
    /// widths).
    pub fn copy_row(&mut self, slot: usize, from: &Evaluation, row: usize) {
        let (m, r, w) = (self.n_measures, self.n_rings, self.descriptor_width);
        self.valid[slot] = from.valid[row];
        self.objective[slot] = from.objective[row];
        self.measures[slot * m..(slot + 1) * m]
            .copy_from_slice(&from.measures[row * m..(row + 1) * m]);
        self.exits[slot * r..(slot + 1) * r].copy_from_slice(&from.exits[row * r..(row + 1) * r]);
        self.escaped[slot] = from.escaped[row];
        self.descriptors[slot * w..(slot + 1) * w]
            .copy_from_slice(&from.descriptors[row * w..(row + 1) * w]);
    }

    /// The given rows, in that order.
    pub fn select(&self, rows: &[usize]) -> Evaluation {
        fn pick<T: Copy>(v: &[T], w: usize, rows: &[usize]) -> Vec<T> {
            rows.iter()
                .flat_map(|&i| v[i * w..(i + 1) * w].iter().copied())
                .collect()
        }
        Evaluation {
            n: rows.len(),
            n_measures: self.n_measures,
            n_rings: self.n_rings,
            valid: pick(&self.valid, 1, rows),
            objective: pick(&self.objective, 1, rows),
            measures: pick(&self.measures, self.n_measures, rows),
            exits: pick(&self.exits, self.n_rings, rows),
            escaped: pick(&self.escaped, 1, rows),
            descriptor_width: self.descriptor_width,
            descriptors: pick(&self.descriptors, self.descriptor_width, rows),
        }
    }

    /// This evaluation with its descriptors (n × `width`, flat).
    pub fn with_descriptors(mut self, width: usize, descriptors: Vec<f64>) -> Evaluation {
        debug_assert_eq!(descriptors.len(), self.n * width);
        self.descriptor_width = width;
        self.descriptors = descriptors;
        self
    }
}

/// One solution's slots in an [`Evaluation`].
pub struct Slot<'a> {
    pub valid: &'a mut bool,
    pub objective: &'a mut f64,
    pub measures: &'a mut [f64],
    pub exits: &'a mut [u8],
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
            self.exits[k] = ring.trajectory_exit(traj);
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
    let mut ev = Evaluation::new(n, MAZE_MEASURES, n_rings);
    let m = MAZE_MEASURES;
    if n < min_parallel || crate::parallel::num_threads() == 1 {
        for (i, g) in genomes.chunks(dim).enumerate() {
            let slot = Slot {
                valid: &mut ev.valid[i],
                objective: &mut ev.objective[i],
                measures: &mut ev.measures[m * i..m * (i + 1)],
                exits: &mut ev.exits[i * n_rings..(i + 1) * n_rings],
                escaped: &mut ev.escaped[i],
            };
            f(g, slot, &mut extra[i * width..(i + 1) * width]);
        }
        return Ok(ev.with_descriptors(width, extra));
    }
    crate::parallel::install(|| {
        // Dummy rows keep the zip aligned when a row has no exits or no
        // extra numbers (chunks of 0 do not exist); untouched, so their
        // zeroed pages are never written.
        let mut no_exits = vec![0u8; if n_rings == 0 { n } else { 0 }];
        let exits: &mut [u8] = if n_rings == 0 {
            &mut no_exits
        } else {
            &mut ev.exits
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
            .zip(ev.escaped.par_iter_mut())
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
    Ok(ev.with_descriptors(width, extra))
}
