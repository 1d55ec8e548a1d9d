//! `udqd._core.Generation`: one MAP-Elites generation of a Rust task in one
//! call (`rust/src/generation.rs`), for `udqd.MapElites`.

use std::sync::Arc;

use numpy::PyReadonlyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::archive::PyArchive;
use super::convert::{array, owned};
use super::tasks::{checked, extras_dict, PyTask};
use crate::generation::{self, Settings};
use crate::rng::Rng;

#[pyclass(name = "Generation", module = "udqd._core", frozen)]
pub struct PyGeneration {
    task: Arc<dyn crate::tasks::Task>,
    settings: Settings,
    /// Points per behaviour descriptor of each child; 0: none.
    descriptor_points: usize,
}

/// What one generation gives back (`udqd._core.GenerationStep`): its
/// valid children's rows and, when they were inserted, the add result.
#[pyclass(name = "GenerationStep", module = "udqd._core", frozen, get_all)]
pub struct PyGenerationStep {
    /// Children evaluated, redraws included.
    evaluated: usize,
    /// The running valid rate after this generation.
    valid_rate: f64,
    /// (K, solution_dim), or None when the children were inserted.
    solutions: Option<Py<PyAny>>,
    objective: Py<PyAny>,
    measures: Py<PyAny>,
    /// The task's extra fields, (K, *shape) each.
    extras: Py<PyDict>,
    /// The add result, when inserted: status (K,), cell index (K,), and the
    /// rows whose data are in the archive now.
    status: Option<Py<PyAny>>,
    index: Option<Py<PyAny>>,
    kept: Option<Py<PyAny>>,
    /// (K, 2 × descriptor_points), or None without descriptor points.
    descriptors: Option<Py<PyAny>>,
}

#[pymethods]
impl PyGeneration {
    /// `descriptor_points` > 0: the children are evaluated with behaviour
    /// descriptors of that many points (returned last by `step`).
    #[new]
    #[pyo3(signature = (task, batch_size, max_redraws, sigma, lower, upper, descriptor_points=0))]
    fn new(
        task: PyRef<'_, PyTask>,
        batch_size: usize,
        max_redraws: usize,
        sigma: PyReadonlyArray1<'_, f64>,
        lower: PyReadonlyArray1<'_, f64>,
        upper: PyReadonlyArray1<'_, f64>,
        descriptor_points: usize,
    ) -> PyResult<Self> {
        if descriptor_points > 0 {
            crate::tasks::descriptor::check_points(descriptor_points)?;
            if !task.task.has_descriptors() {
                return Err(PyValueError::new_err(
                    "descriptor_points > 0, but the task has no behaviour descriptors",
                ));
            }
        }
        let settings = Settings::new(
            batch_size,
            max_redraws,
            owned(&sigma)?,
            owned(&lower)?,
            owned(&upper)?,
        )?;
        let task = task.task.clone();
        if task.solution_dim() != settings.solution_dim() {
            return Err(PyValueError::new_err(format!(
                "the task's solutions have {} genes, sigma and the bounds {}",
                task.solution_dim(),
                settings.solution_dim()
            )));
        }
        Ok(PyGeneration {
            task,
            settings,
            descriptor_points,
        })
    }

    /// One generation on `archive` from a stream seeded with `seed`, with
    /// the GIL released. With `insert`, the valid children go into the
    /// archive (binned as the archive bins) and the step carries the add
    /// result but no solutions; without, the archive is only read and the
    /// step carries the solutions but no add result.
    fn step(
        &self,
        py: Python<'_>,
        archive: &PyArchive,
        seed: u64,
        valid_rate: f64,
        insert: bool,
    ) -> PyResult<PyGenerationStep> {
        let mut guard = archive.lock(py);
        let inner = &mut guard.inner;
        let (task, s, points) = (&self.task, &self.settings, self.descriptor_points);
        let out = py.detach(move || {
            let mut rng = Rng::new(seed);
            let evaluate = |g: &[f64]| {
                let ev = match points {
                    0 => task.evaluate(g),
                    k => task.evaluate_with_descriptors(g, k),
                };
                checked(&**task, g, ev)
            };
            let ch = generation::children(inner, s, evaluate, &mut rng, valid_rate)?;
            if insert {
                let (v, r) = generation::insert(inner, &ch)?;
                Ok::<_, crate::Error>((ch.evaluated, ch.valid_rate, v, Some(r)))
            } else {
                Ok((ch.evaluated, ch.valid_rate, ch.valid_only(), None))
            }
        });
        drop(guard);
        let (evaluated, valid_rate, v, r) = out?;
        let (k, d) = (v.len(), v.solution_dim);
        let ev = v.ev;
        let w = ev.descriptor_width;
        let (solutions, status, index, kept) = match r {
            Some(r) => {
                let (n, kk) = (r.status.len(), r.kept.len());
                let kept: Vec<i64> = r.kept.into_iter().map(|x| x as i64).collect();
                (
                    None,
                    Some(array(py, r.status, &[n])?.unbind()),
                    Some(array(py, r.index, &[n])?.unbind()),
                    Some(array(py, kept, &[kk])?.unbind()),
                )
            }
            None => (
                Some(array(py, v.solutions, &[k, d])?.unbind()),
                None,
                None,
                None,
            ),
        };
        Ok(PyGenerationStep {
            evaluated,
            valid_rate,
            solutions,
            objective: array(py, ev.objective, &[k])?.unbind(),
            measures: array(py, ev.measures, &[k, ev.n_measures])?.unbind(),
            extras: extras_dict(py, k, ev.extras)?.unbind(),
            status,
            index,
            kept,
            descriptors: match w {
                0 => None,
                w => Some(array(py, ev.descriptors, &[k, w])?.unbind()),
            },
        })
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyGeneration>()?;
    m.add_class::<PyGenerationStep>()
}
