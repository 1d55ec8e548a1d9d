//! One MAP-Elites generation (docs/design.md §5) without a round trip to
//! Python, for the tasks that live in Rust: parents drawn uniformly from the
//! filled cells, Gaussian mutation clipped to the bounds, evaluation,
//! redraws of invalid children, then insertion into the archive.
//!
//! The semantics are those of `udqd.MapElites.step`: a batch of
//! `batch_size` children; while some are invalid and fewer than
//! `max_redraws` rounds have run, a round draws `ceil(1.1 · invalid /
//! max(rate, 0.01))` candidates (at most [`MAX_ROUND`]), where `rate` is a
//! running mean of the valid fraction (`rate ← 0.9 rate + 0.1 · valid
//! fraction of the round`), and its first valid candidates fill the invalid
//! slots in order. All parents of a generation come from the archive as it
//! was before the generation (nothing is inserted until the end).
//!
//! Every random draw comes from one [`Rng`] the caller seeds, in a fixed
//! order (a round's parent cells, then its normal draws row by row), and
//! every child is evaluated on its own, so a generation is the same for any
//! number of threads.

use crate::archive::{AddResult, Archive};
use crate::error::{invalid, Result};
use crate::mutation;
use crate::rng::Rng;
use crate::tasks::Evaluation;

/// Most candidates one redraw round evaluates.
pub const MAX_ROUND: usize = 4096;

/// Lowest valid rate a round is sized from (so a round stays bounded when
/// nothing has been valid for a while).
pub const MIN_RATE: f64 = 0.01;

/// What stays fixed from one generation to the next.
#[derive(Debug, Clone)]
pub struct Settings {
    pub batch_size: usize,
    pub max_redraws: usize,
    /// σ of the mutation per gene.
    pub sigma: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl Settings {
    pub fn new(
        batch_size: usize,
        max_redraws: usize,
        sigma: Vec<f64>,
        lower: Vec<f64>,
        upper: Vec<f64>,
    ) -> Result<Settings> {
        if batch_size == 0 {
            return invalid("batch_size must be at least 1");
        }
        mutation::check(&sigma, &lower, &upper)?;
        Ok(Settings {
            batch_size,
            max_redraws,
            sigma,
            lower,
            upper,
        })
    }

    pub fn solution_dim(&self) -> usize {
        self.sigma.len()
    }
}

/// The children of a generation after the redraws, in slot order; rows of
/// invalid children (no valid redraw found) are kept with `valid` false.
#[derive(Debug, Clone, PartialEq)]
pub struct Children {
    pub solution_dim: usize,
    /// `batch_size × solution_dim`.
    pub solutions: Vec<f64>,
    /// The children's evaluation, row by row.
    pub ev: Evaluation,
    /// Children evaluated, redraws included.
    pub evaluated: usize,
    /// The running valid rate after this generation.
    pub valid_rate: f64,
}

/// `n` children: parents drawn uniformly (with replacement) from the
/// filled cells in ascending order, then mutated.
fn breed(archive: &Archive, s: &Settings, n: usize, rng: &mut Rng) -> Vec<f64> {
    let filled = archive.filled();
    let mut out = Vec::with_capacity(n * s.solution_dim());
    for _ in 0..n {
        out.extend_from_slice(archive.solution(filled[rng.below(filled.len())]));
    }
    mutation::mutate_with(&mut out, &s.sigma, &s.lower, &s.upper, rng);
    out
}

impl Children {
    fn new(solutions: Vec<f64>, ev: Evaluation, solution_dim: usize) -> Children {
        Children {
            solution_dim,
            evaluated: ev.n,
            solutions,
            ev,
            valid_rate: 0.0,
        }
    }

    pub fn len(&self) -> usize {
        self.ev.n
    }

    pub fn is_empty(&self) -> bool {
        self.ev.n == 0
    }

    /// Slot `slot` takes row `row` of a redraw round.
    fn fill(&mut self, slot: usize, cand: &[f64], ev: &Evaluation, row: usize) {
        let d = self.solution_dim;
        self.solutions[slot * d..(slot + 1) * d].copy_from_slice(&cand[row * d..(row + 1) * d]);
        self.ev.copy_row(slot, ev, row);
    }

    /// Only the valid rows, in order.
    pub fn valid_only(&self) -> Children {
        let d = self.solution_dim;
        let rows: Vec<usize> = (0..self.len()).filter(|&i| self.ev.valid[i]).collect();
        Children {
            solutions: rows
                .iter()
                .flat_map(|&i| self.solutions[i * d..(i + 1) * d].iter().copied())
                .collect(),
            ev: self.ev.select(&rows),
            solution_dim: d,
            evaluated: self.evaluated,
            valid_rate: self.valid_rate,
        }
    }
}

/// A generation's children (see the module's text). `evaluate` evaluates a
/// flat batch of solutions; `valid_rate` is the running valid rate so far.
/// An empty archive is an error.
pub fn children<F>(
    archive: &Archive,
    s: &Settings,
    evaluate: F,
    rng: &mut Rng,
    valid_rate: f64,
) -> Result<Children>
where
    F: Fn(&[f64]) -> Result<Evaluation>,
{
    if archive.solution_dim() != s.solution_dim() {
        return invalid(format!(
            "the archive holds solutions of width {}, the generation makes {}",
            archive.solution_dim(),
            s.solution_dim()
        ));
    }
    if archive.filled().is_empty() {
        return invalid("cannot draw parents from an empty archive");
    }
    if !(0.0..=1.0).contains(&valid_rate) {
        return invalid(format!("valid_rate must lie in [0, 1], got {valid_rate}"));
    }
    let x = breed(archive, s, s.batch_size, rng);
    let ev = evaluate(&x)?;
    let mut ch = Children::new(x, ev, s.solution_dim());
    let mut rate = valid_rate;
    for _ in 0..s.max_redraws {
        let bad: Vec<usize> = (0..ch.len()).filter(|&i| !ch.ev.valid[i]).collect();
        if bad.is_empty() {
            break;
        }
        let want = (1.1 * bad.len() as f64 / rate.max(MIN_RATE)).ceil();
        let m = (want as usize).clamp(1, MAX_ROUND);
        let cand = breed(archive, s, m, rng);
        let sub = evaluate(&cand)?;
        ch.evaluated += m;
        let ok: Vec<usize> = (0..m).filter(|&i| sub.valid[i]).collect();
        rate = 0.9 * rate + 0.1 * (ok.len() as f64 / m as f64);
        for (&slot, &row) in bad.iter().zip(&ok) {
            ch.fill(slot, &cand, &sub, row);
        }
    }
    ch.valid_rate = rate;
    Ok(ch)
}

/// Inserts the valid children (in slot order) into `archive`. Returns the
/// valid children and what the insertion did.
pub fn insert(archive: &mut Archive, ch: &Children) -> Result<(Children, AddResult)> {
    let v = ch.valid_only();
    let r = archive.add(&v.solutions, &v.ev.objective, &v.ev.measures)?;
    Ok((v, r))
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::archive::Centroids;
    use crate::maze::multimodal::multimodal;
    use crate::tasks::planner::PathPlanning;
    use crate::tasks::Task;

    fn planning() -> PathPlanning {
        PathPlanning::new(Arc::new(multimodal()), 7).unwrap()
    }

    fn settings(batch: usize, redraws: usize) -> Settings {
        Settings::new(
            batch,
            redraws,
            vec![20.0; 14],
            vec![-200.0; 14],
            vec![200.0; 14],
        )
        .unwrap()
    }

    /// A 30 × 30 archive holding the valid rows of some short random paths.
    fn seeded_archive(t: &PathPlanning) -> Archive {
        let mut a = Archive::grid(14, &[30, 30], &[(0.0, 1.0), (0.0, 1.0)], true, 1e-6).unwrap();
        let mut rng = Rng::new(5);
        let g: Vec<f64> = (0..14 * 500).map(|_| 20.0 * rng.normal()).collect();
        let ev = t.evaluate(&g).unwrap();
        let ch = Children::new(g, ev, 14);
        insert(&mut a, &ch).unwrap();
        assert!(a.len() > 10);
        a
    }

    #[test]
    fn redraws_fill_the_batch_with_valid_children_of_elites() {
        let t = planning();
        let a = seeded_archive(&t);
        let s = settings(32, 100);
        let ch = children(&a, &s, |g| t.evaluate(g), &mut Rng::new(1), 0.5).unwrap();
        assert_eq!(ch.len(), 32);
        assert!(ch.ev.valid.iter().all(|&v| v));
        assert!(ch.evaluated > 32, "some children were invalid and redrawn");
        // Each row is the task's own evaluation of its solution.
        let ev = t.evaluate(&ch.solutions).unwrap();
        assert_eq!(ev.objective, ch.ev.objective);
        assert_eq!(ev.measures, ch.ev.measures);
        assert_eq!(ev.extras, ch.ev.extras);
        assert!(ch.solutions.iter().all(|v| (-200.0..=200.0).contains(v)));
        assert!(ch.valid_rate > 0.0 && ch.valid_rate < 1.0);
    }

    #[test]
    fn rounds_are_sized_from_the_valid_rate_and_capped() {
        let t = planning();
        let a = seeded_archive(&t);
        // Nothing is ever valid: every round has 1.1 · 32 / max(rate, 0.01)
        // candidates (at most MAX_ROUND), and the rate decays by 0.9.
        let never = |g: &[f64]| {
            let mut ev = t.evaluate(g)?;
            ev.valid.iter_mut().for_each(|v| *v = false);
            Ok(ev)
        };
        let ch = children(&a, &settings(32, 3), never, &mut Rng::new(2), 0.5).unwrap();
        let mut rate: f64 = 0.5;
        let mut want = 32;
        for _ in 0..3 {
            want += ((1.1 * 32.0 / rate.max(MIN_RATE)).ceil() as usize).min(MAX_ROUND);
            rate *= 0.9;
        }
        assert_eq!(ch.evaluated, want);
        assert!((ch.valid_rate - rate).abs() < 1e-15);
        assert!(ch.ev.valid.iter().all(|&v| !v));
        let ch = children(&a, &settings(32, 1), never, &mut Rng::new(2), 0.0).unwrap();
        assert_eq!(ch.evaluated, 32 + MAX_ROUND.min(3520));
        // No redraws allowed: one batch.
        let ch = children(&a, &settings(32, 0), never, &mut Rng::new(2), 0.5).unwrap();
        assert_eq!(ch.evaluated, 32);
    }

    #[test]
    fn same_seed_same_generation_for_any_thread_count() {
        let t = planning();
        let a = seeded_archive(&t);
        let s = settings(32, 100);
        let run = || children(&a, &s, |g| t.evaluate(g), &mut Rng::new(9), 0.2).unwrap();
        let one = crate::parallel::with_threads(1, run);
        let two = crate::parallel::with_threads(2, run);
        assert_eq!(one, two);
        assert_ne!(
            one,
            children(&a, &s, |g| t.evaluate(g), &mut Rng::new(10), 0.2).unwrap()
        );
    }

    #[test]
    fn insertion_stores_the_valid_children_in_order() {
        let t = planning();
        let mut a = seeded_archive(&t);
        let mut b = a.clone();
        let ch = children(
            &a,
            &settings(64, 0),
            |g| t.evaluate(g),
            &mut Rng::new(3),
            0.2,
        )
        .unwrap();
        assert!(ch.ev.valid.iter().any(|&v| !v), "some invalid rows stay");
        let (v, r) = insert(&mut a, &ch).unwrap();
        assert_eq!(v.len(), ch.ev.valid.iter().filter(|&&x| x).count());
        // The same as adding the valid rows by hand.
        let rows: Vec<usize> = (0..ch.len()).filter(|&i| ch.ev.valid[i]).collect();
        let sol: Vec<f64> = rows
            .iter()
            .flat_map(|&i| ch.solutions[i * 14..(i + 1) * 14].to_vec())
            .collect();
        let obj: Vec<f64> = rows.iter().map(|&i| ch.ev.objective[i]).collect();
        let meas: Vec<f64> = rows
            .iter()
            .flat_map(|&i| ch.ev.measures[2 * i..2 * i + 2].to_vec())
            .collect();
        assert_eq!(b.add(&sol, &obj, &meas).unwrap(), r);
        assert_eq!(a.occupied_indices(), b.occupied_indices());
        let occ = a.occupied_indices();
        assert_eq!(a.gather(&occ).unwrap(), b.gather(&occ).unwrap());
    }

    #[test]
    fn cvt_insertion_bins_to_the_nearest_centroid() {
        let t = planning();
        let c = Centroids::new(vec![0.25, 0.5, 0.75, 0.5], 2).unwrap();
        let mut a = Archive::cvt(14, c, true).unwrap();
        let g = vec![0.0; 14]; // stays at the start (0.5, 0.5): a tie, cell 0
        let ev = t.evaluate(&g).unwrap();
        let (_, r) = insert(&mut a, &Children::new(g, ev, 14)).unwrap();
        assert_eq!(r.index, vec![0]);
    }

    #[test]
    fn bad_settings_and_empty_archives() {
        assert!(Settings::new(0, 1, vec![1.0], vec![0.0], vec![1.0]).is_err());
        assert!(Settings::new(1, 1, vec![f64::NAN], vec![0.0], vec![1.0]).is_err());
        assert!(Settings::new(1, 1, vec![1.0], vec![1.0], vec![0.0]).is_err());
        assert!(Settings::new(1, 1, vec![1.0, 1.0], vec![0.0], vec![1.0]).is_err());
        let t = planning();
        let empty = Archive::grid(14, &[3], &[(0.0, 1.0)], true, 1e-6).unwrap();
        let s = settings(4, 1);
        assert!(children(&empty, &s, |g| t.evaluate(g), &mut Rng::new(1), 0.5).is_err());
        let a = seeded_archive(&t);
        assert!(children(&a, &s, |g| t.evaluate(g), &mut Rng::new(1), 1.5).is_err());
        let narrow = Settings::new(4, 1, vec![1.0; 3], vec![0.0; 3], vec![1.0; 3]).unwrap();
        assert!(children(&a, &narrow, |g| t.evaluate(g), &mut Rng::new(1), 0.5).is_err());
    }
}
