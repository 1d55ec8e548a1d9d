//! The Rust task seam (docs/design.md §9): a task outside the crate
//! implements `tasks::Task` (two required methods, its own extra fields)
//! and runs through the one-call MAP-Elites generation as the maze tasks do.

use udqd::archive::Archive;
use udqd::generation::{children, insert, Settings};
use udqd::rng::Rng;
use udqd::tasks::{batch, Dtype, Evaluation, Field, Task, Values};
use udqd::Result;

/// The sphere: minimise |x|², measures = the first two genes mapped from
/// [-1, 1] to [0, 1]; every row valid. One extra: the norm |x|.
struct Sphere {
    dim: usize,
}

impl Task for Sphere {
    fn solution_dim(&self) -> usize {
        self.dim
    }

    fn extra_fields(&self) -> Vec<Field> {
        vec![Field::new("norm", &[], Dtype::F64)]
    }

    fn evaluate(&self, genomes: &[f64]) -> Result<Evaluation> {
        let n = batch::check_genomes(genomes, self.dim)?;
        let mut ev = Evaluation::new(n, 2, &self.extra_fields());
        let mut norm = Vec::with_capacity(n);
        for (i, x) in genomes.chunks(self.dim).enumerate() {
            let sq: f64 = x.iter().map(|v| v * v).sum();
            ev.valid[i] = true;
            ev.objective[i] = sq;
            ev.measures[2 * i] = (x[0] + 1.0) / 2.0;
            ev.measures[2 * i + 1] = (x[1] + 1.0) / 2.0;
            norm.push(sq.sqrt());
        }
        ev.extras[0].values = Values::F64(norm);
        Ok(ev.with_descriptors(0, Vec::new()))
    }
}

fn sphere_archive(t: &Sphere) -> Archive {
    let mut a = Archive::grid(t.dim, &[10, 10], &[(0.0, 1.0), (0.0, 1.0)], true, 1e-9).unwrap();
    let mut rng = Rng::new(3);
    let g: Vec<f64> = (0..t.dim * 50)
        .map(|_| rng.normal().clamp(-1.0, 1.0))
        .collect();
    let ev = t.evaluate(&g).unwrap();
    a.add(&g, &ev.objective, &ev.measures).unwrap();
    a
}

#[test]
fn a_task_declares_its_extras_and_its_evaluation_has_them() {
    let t = Sphere { dim: 3 };
    let ev = t.evaluate(&[0.6, 0.8, 0.0, 0.0, 0.0, 0.0]).unwrap();
    ev.check(2, &t.extra_fields()).unwrap();
    assert_eq!(ev.objective, vec![1.0, 0.0]);
    assert_eq!(ev.measures, vec![0.8, 0.9, 0.5, 0.5]);
    assert_eq!(ev.extra("norm").unwrap().as_f64().unwrap(), &[1.0, 0.0]);
    assert!(
        ev.extra("exits").is_none(),
        "no maze fields unless declared"
    );
    assert!(!t.has_descriptors());
    assert!(t.evaluate_with_descriptors(&[0.0; 3], 4).is_err());
    assert!(t.evaluate(&[0.0; 4]).is_err(), "not a whole number of rows");
}

#[test]
fn the_one_call_generation_runs_a_new_task() {
    let t = Sphere { dim: 3 };
    let mut a = sphere_archive(&t);
    let before = a.len();
    let s = Settings::new(16, 5, vec![0.1; 3], vec![-1.0; 3], vec![1.0; 3]).unwrap();
    let mut rng = Rng::new(7);
    for _ in 0..20 {
        let ch = children(&a, &s, |g| t.evaluate(g), &mut rng, 1.0).unwrap();
        assert_eq!(ch.len(), 16);
        assert_eq!(ch.evaluated, 16, "all valid: no redraws");
        // The children's rows are the task's evaluation of their solutions,
        // extras included.
        assert_eq!(t.evaluate(&ch.solutions).unwrap(), ch.ev);
        insert(&mut a, &ch).unwrap();
    }
    assert!(a.len() > before);
    // Every elite is the task's own evaluation of its solution.
    let occ = a.occupied_indices();
    let (obj, meas, sol) = a.gather(&occ).unwrap();
    let ev = t.evaluate(&sol).unwrap();
    assert_eq!(ev.objective, obj);
    assert_eq!(ev.measures, meas);
}
