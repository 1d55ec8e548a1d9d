//! Task 1, path planning (docs/design.md §3): a genome `[x1..x7, y1..y7]` of offsets
//! from the start; the path start → node 1 → … → node 7 must not touch a wall;
//! the objective is its length, the measures its end point / world size.

use std::sync::Arc;

use super::batch::{self, Slot};
use super::Evaluation;
use super::{descriptor, Task};
use crate::error::{invalid, Result};
use crate::maze::Maze;

/// Most way points a path may have (keeps `2 * n_nodes` and the per-path
/// buffers sane).
pub const MAX_NODES: usize = 1 << 20;

/// Batches of fewer path segments than this are evaluated on the calling
/// thread (see [`batch::evaluate_min_parallel`]): below it, the pool's hand-off
/// costs more than a second thread saves.
const MIN_PARALLEL_SEGMENTS: usize = 2048;

#[derive(Debug, Clone)]
pub struct PathPlanning {
    pub maze: Arc<Maze>,
    pub n_nodes: usize,
    /// What [`Task::evaluate_with_descriptors`] writes (the arc-length
    /// resampling unless set).
    pub descriptor: descriptor::Kind,
}

impl PathPlanning {
    pub fn new(maze: Arc<Maze>, n_nodes: usize) -> Result<PathPlanning> {
        if n_nodes == 0 {
            return invalid("a path needs at least one node");
        }
        if n_nodes > MAX_NODES {
            return invalid(format!(
                "a path has at most {MAX_NODES} nodes, got {n_nodes}"
            ));
        }
        Ok(PathPlanning {
            maze,
            n_nodes,
            descriptor: descriptor::Kind::default(),
        })
    }

    /// The path's points: start, then the nodes (n_nodes + 1 points).
    pub fn path(&self, genome: &[f64], out: &mut [[f64; 2]]) {
        let s = self.maze.start();
        out[0] = s;
        for i in 0..self.n_nodes {
            out[i + 1] = [s[0] + genome[i], s[1] + genome[self.n_nodes + i]];
        }
    }

    /// `f` of the path of `genome` (built in a buffer that lives on the
    /// stack for paths of up to 15 nodes: small, it is zeroed per call).
    fn with_path<R>(&self, genome: &[f64], f: impl FnOnce(&[[f64; 2]]) -> R) -> R {
        let mut pts = [[0.0; 2]; 16];
        let mut heap;
        let pts: &mut [[f64; 2]] = if self.n_nodes < 16 {
            &mut pts[..self.n_nodes + 1]
        } else {
            heap = vec![[0.0; 2]; self.n_nodes + 1];
            &mut heap
        };
        self.path(genome, pts);
        f(pts)
    }

    fn evaluate_one(&self, genome: &[f64], slot: Slot<'_>) {
        self.with_path(genome, |pts| self.evaluate_path(pts, slot))
    }

    fn evaluate_path(&self, pts: &[[f64; 2]], slot: Slot<'_>) {
        // Beyond ±MAX_COORD the wall test has no precision left: such a
        // path is invalid (it also lies absurdly far outside the world).
        let m = crate::maze::MAX_COORD;
        if !pts.iter().flatten().all(|v| v.abs() <= m) {
            return slot.write_invalid();
        }
        // Most children of a run are invalid: stop at the first wall hit,
        // before the length, the measures and the exits. The far end of a
        // path hits walls most often, so the test walks it backwards
        // (about 2.5 segments tested per invalid child of a run instead of 4).
        if pts
            .windows(2)
            .rev()
            .any(|s| self.maze.segment_hits(s[0], s[1]))
        {
            return slot.write_invalid();
        }
        let mut length = 0.0;
        for s in pts.windows(2) {
            // sqrt, not hypot: hypot's overflow care costs ~10% of a path evaluation.
            let (dx, dy) = (s[1][0] - s[0][0], s[1][1] - s[0][1]);
            length += (dx * dx + dy * dy).sqrt();
        }
        slot.write_outcome(&self.maze, true, length, pts);
    }

    /// The paths of a batch: n × (n_nodes + 1) × 2, flat.
    pub fn paths(&self, genomes: &[f64]) -> Result<Vec<f64>> {
        let n = batch::check_genomes(genomes, self.solution_dim())?;
        let k = self.n_nodes + 1;
        let total = n.checked_mul(2 * k).ok_or_else(|| {
            crate::Error::Memory(format!(
                "{n} paths of {k} points are too many to return at once"
            ))
        })?;
        let mut out: Vec<f64> = crate::memory::zeroed(total, "the paths")?;
        let mut pts = vec![[0.0; 2]; k];
        for (g, o) in genomes
            .chunks(self.solution_dim())
            .zip(out.chunks_mut(2 * k))
        {
            self.path(g, &mut pts);
            for (p, q) in pts.iter().zip(o.chunks_mut(2)) {
                q.copy_from_slice(p);
            }
        }
        Ok(out)
    }
}

impl Task for PathPlanning {
    fn solution_dim(&self) -> usize {
        2 * self.n_nodes
    }

    /// `exits` and `escaped` ([`batch::maze_fields`]).
    fn extra_fields(&self) -> Vec<crate::tasks::Field> {
        batch::maze_fields(self.maze.rings().len())
    }

    fn has_descriptors(&self) -> bool {
        true
    }

    /// A path is valid when no segment touches a wall and every node lies
    /// within ±[`crate::maze::MAX_COORD`]; an invalid path's row is
    /// [`Slot::write_invalid`]'s (NaN objective and measures, no exits).
    fn evaluate(&self, genomes: &[f64]) -> Result<Evaluation> {
        // A path costs well under a µs: small batches stay on this thread.
        batch::evaluate_min_parallel(
            genomes,
            self.solution_dim(),
            self.maze.rings().len(),
            (MIN_PARALLEL_SEGMENTS / self.n_nodes).max(2),
            |g, s| self.evaluate_one(g, s),
        )
    }

    /// The path's descriptor ([`PathPlanning::descriptor`]); each path is
    /// built once for both.
    fn evaluate_with_descriptors(&self, genomes: &[f64], k: usize) -> Result<Evaluation> {
        let size = self.maze.size();
        descriptor::evaluate(
            genomes,
            self.solution_dim(),
            self.maze.rings().len(),
            k,
            |g, s, d| {
                self.with_path(g, |pts| {
                    self.evaluate_path(pts, s);
                    self.descriptor.write(pts, size, d);
                })
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maze::multimodal::multimodal;

    fn task() -> PathPlanning {
        PathPlanning::new(Arc::new(multimodal()), 7).unwrap()
    }

    /// Genome whose nodes lie evenly on the ray from the centre at `deg`.
    fn radial(deg: f64, r: f64) -> Vec<f64> {
        let a = deg.to_radians();
        let mut g = vec![0.0; 14];
        for i in 0..7 {
            let t = r * (i + 1) as f64 / 7.0;
            g[i] = t * a.cos();
            g[7 + i] = t * a.sin();
        }
        g
    }

    #[test]
    fn straight_path_through_ring_one_exit_one_is_valid_until_ring_two() {
        let t = task();
        let ev = t.evaluate(&radial(270.0, 80.0)).unwrap();
        assert!(ev.valid[0]);
        assert!((ev.objective[0] - 80.0).abs() < 1e-9);
        assert_eq!(batch::exits_of(&ev), &[1, 0, 0]);
        assert!(!batch::escaped_of(&ev)[0]);
        // Into the ring-1 wall at 0 degrees: invalid, and nothing else is
        // computed for it (NaN objective and measures, no exits).
        let ev = t.evaluate(&radial(0.0, 80.0)).unwrap();
        assert!(!ev.valid[0]);
        assert!(ev.objective[0].is_nan() && ev.measures.iter().all(|v| v.is_nan()));
        assert_eq!(batch::exits_of(&ev), &[0, 0, 0]);
        assert!(!batch::escaped_of(&ev)[0]);
    }

    #[test]
    fn paths_of_any_length_are_evaluated_alike() {
        // 15 nodes fit the stack buffer, 16 and more go to the heap: the
        // same zig-zag inside ring 1 (valid, length by hand) for each.
        for n in [1usize, 14, 15, 16, 17, 40] {
            let t = PathPlanning::new(Arc::new(multimodal()), n).unwrap();
            let mut g = vec![0.0; 2 * n];
            for i in 0..n {
                g[i] = if i % 2 == 0 { 10.0 } else { -10.0 };
                g[n + i] = 20.0 * (i + 1) as f64 / n as f64;
            }
            let ev = t.evaluate(&g).unwrap();
            let mut pts = vec![[200.0, 200.0]];
            pts.extend((0..n).map(|i| [200.0 + g[i], 200.0 + g[n + i]]));
            let len: f64 = pts
                .windows(2)
                .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
                .sum();
            assert!(ev.valid[0], "{n} nodes");
            assert!((ev.objective[0] - len).abs() < 1e-9, "{n} nodes");
            assert_eq!(ev.measures, vec![pts[n][0] / 400.0, pts[n][1] / 400.0]);
        }
    }

    #[test]
    fn bad_batches_are_errors() {
        let t = task();
        assert!(t.evaluate(&[0.0; 13]).is_err());
        let mut g = vec![0.0; 14];
        g[3] = f64::NAN;
        assert!(t.evaluate(&g).is_err());
        assert_eq!(t.evaluate(&[]).unwrap().n, 0);
    }
}
