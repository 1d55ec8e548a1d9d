//! `udqd._core.Generation`: one MAP-Elites generation of a Rust task in one
//! call (`rust/src/generation.rs`), for `udqd.MapElites`.

use std::sync::Arc;

use numpy::PyReadonlyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use pyo3::IntoPyObjectExt;

use super::archive::PyArchive;
use super::convert::{array, owned};
use super::tasks::PyTask;
use crate::generation::{self, Children, Settings};
use crate::rng::Rng;

#[pyclass(name = "Generation", module = "udqd._core", frozen)]
pub struct PyGeneration {
    task: Arc<dyn crate::tasks::Task>,
    settings: Settings,
    /// Points per behaviour descriptor of each child; 0: none.
    descriptor_points: usize,
}

/// The valid children as numpy arrays: solution (or None), objective,
/// measures, exits (int64), escaped.
fn valid_rows<'py>(
    py: Python<'py>,
    v: Children,
    with_solutions: bool,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let k = v.len();
    let ev = v.ev;
    let exits: Vec<i64> = ev.exits.iter().map(|&e| e as i64).collect();
    Ok(vec![
        if with_solutions {
            array(py, v.solutions, &[k, v.solution_dim])?
        } else {
            py.None().into_bound(py)
        },
        array(py, ev.objective, &[k])?,
        array(py, ev.measures, &[k, ev.n_measures])?,
        array(py, exits, &[k, ev.n_rings])?,
        array(py, ev.escaped, &[k])?,
    ])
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
    /// archive (binned as the archive bins) and the answer is
    /// `(evaluated, valid_rate, None, objective, measures, exits, escaped,
    /// status, index, kept)` of the valid children (`kept`: rows whose data
    /// are in the archive now); without, the archive is only read and the
    /// answer is `(evaluated, valid_rate, solution, objective, measures,
    /// exits, escaped, None, None, None)`. Last comes one more item: the
    /// valid children's descriptors `(K, 2 × descriptor_points)`, or None
    /// without descriptor points.
    fn step<'py>(
        &self,
        py: Python<'py>,
        archive: &PyArchive,
        seed: u64,
        valid_rate: f64,
        insert: bool,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let mut guard = archive.lock(py);
        let inner = &mut guard.inner;
        let (task, s, points) = (&self.task, &self.settings, self.descriptor_points);
        let out = py.detach(move || {
            let mut rng = Rng::new(seed);
            let evaluate = |g: &[f64]| match points {
                0 => task.evaluate(g),
                k => task.evaluate_with_descriptors(g, k),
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
        let (evaluated, rate, v, r) = out?;
        let mut items = vec![
            evaluated.into_bound_py_any(py)?,
            rate.into_bound_py_any(py)?,
        ];
        let mut v = v;
        let (w, desc) = (v.ev.descriptor_width, std::mem::take(&mut v.ev.descriptors));
        let k = v.len();
        items.extend(valid_rows(py, v, r.is_none())?);
        match r {
            Some(r) => {
                let (n, k) = (r.status.len(), r.kept.len());
                let kept: Vec<i64> = r.kept.into_iter().map(|x| x as i64).collect();
                items.push(array(py, r.status, &[n])?);
                items.push(array(py, r.index, &[n])?);
                items.push(array(py, kept, &[k])?);
            }
            None => items.extend((0..3).map(|_| py.None().into_bound(py))),
        }
        items.push(match w {
            0 => py.None().into_bound(py),
            w => array(py, desc, &[k, w])?,
        });
        PyTuple::new(py, items)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyGeneration>()
}
