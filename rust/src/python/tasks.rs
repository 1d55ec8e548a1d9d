//! The tasks' batched evaluation for Python.

use std::sync::Arc;

use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::convert::{array, owned, rows};
use super::maze::PyMaze;
use crate::tasks::descriptor::Kind;
use crate::tasks::neurocontrol::Neurocontrol;
use crate::tasks::planner::PathPlanning;
use crate::tasks::robot::RobotParams;
use crate::tasks::{Evaluation, Extra, Task, Values};

/// The extra fields of a batch of `n` as a dict of numpy arrays, each
/// (n, *shape).
pub fn extras_dict<'py>(
    py: Python<'py>,
    n: usize,
    extras: Vec<Extra>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for e in extras {
        let mut shape = vec![n];
        shape.extend_from_slice(&e.field.shape);
        let a = match e.values {
            Values::Bool(v) => array(py, v, &shape)?,
            Values::I64(v) => array(py, v, &shape)?,
            Values::F64(v) => array(py, v, &shape)?,
        };
        d.set_item(e.field.name, a)?;
    }
    Ok(d)
}

/// A task's evaluation of a batch, as numpy arrays (`udqd._core.Evaluation`).
#[pyclass(name = "Evaluation", module = "udqd._core", frozen, get_all)]
pub struct PyEvaluation {
    valid: Py<PyAny>,
    objective: Py<PyAny>,
    measures: Py<PyAny>,
    extras: Py<PyDict>,
    descriptors: Option<Py<PyAny>>,
}

impl PyEvaluation {
    pub fn new(py: Python<'_>, ev: Evaluation) -> PyResult<PyEvaluation> {
        let n = ev.n;
        let w = ev.descriptor_width;
        Ok(PyEvaluation {
            valid: array(py, ev.valid, &[n])?.unbind(),
            objective: array(py, ev.objective, &[n])?.unbind(),
            measures: array(py, ev.measures, &[n, ev.n_measures])?.unbind(),
            extras: extras_dict(py, n, ev.extras)?.unbind(),
            descriptors: match w {
                0 => None,
                w => Some(array(py, ev.descriptors, &[n, w])?.unbind()),
            },
        })
    }
}

/// Base class of the Rust tasks: `solution_dim` and the batched `evaluate`,
/// written once for both.
#[pyclass(name = "Task", module = "udqd._core", subclass, frozen)]
pub struct PyTask {
    pub(crate) task: Arc<dyn Task>,
}

#[pymethods]
impl PyTask {
    #[getter]
    fn solution_dim(&self) -> usize {
        self.task.solution_dim()
    }

    /// The per-solution extras of every evaluation: `(name, shape, dtype)`
    /// in order, dtype as numpy names it.
    #[getter]
    fn extra_fields(&self) -> Vec<(String, Vec<usize>, &'static str)> {
        self.task
            .extra_fields()
            .into_iter()
            .map(|f| (f.name, f.shape, f.dtype.name()))
            .collect()
    }

    /// Does `evaluate_with_descriptors` give behaviour descriptors?
    #[getter]
    fn has_descriptors(&self) -> bool {
        self.task.has_descriptors()
    }

    /// Evaluate an (N, solution_dim) batch with the GIL released.
    fn evaluate(
        &self,
        py: Python<'_>,
        solutions: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<PyEvaluation> {
        let task = self.task.clone();
        let (_, ev) = on_batch(py, &solutions, task.solution_dim(), move |g| {
            checked(&*task, g, task.evaluate(g))
        })?;
        PyEvaluation::new(py, ev)
    }

    /// `evaluate` plus `descriptors` (N, 2k): each path or trajectory
    /// resampled by arc length to `k` points (x0, y0, x1, y1, ...), divided
    /// by the world size; from the same evaluation (one rollout).
    #[pyo3(signature = (solutions, k=crate::tasks::descriptor::DEFAULT_POINTS))]
    fn evaluate_with_descriptors(
        &self,
        py: Python<'_>,
        solutions: PyReadonlyArray2<'_, f64>,
        k: usize,
    ) -> PyResult<PyEvaluation> {
        let task = self.task.clone();
        let (_, ev) = on_batch(py, &solutions, task.solution_dim(), move |g| {
            checked(&*task, g, task.evaluate_with_descriptors(g, k))
        })?;
        PyEvaluation::new(py, ev)
    }
}

/// `ev`, `task`'s evaluation of `genomes`, if it has the rows and extra
/// fields the task declares (a clear error for a task that breaks its own
/// declaration, rather than a wrong array later).
pub fn checked(
    task: &dyn Task,
    genomes: &[f64],
    ev: crate::Result<Evaluation>,
) -> crate::Result<Evaluation> {
    let ev = ev?;
    ev.check(
        genomes.len() / task.solution_dim().max(1),
        &task.extra_fields(),
    )?;
    Ok(ev)
}

/// Copy an (N, dim) solution batch and run `f` on it with the GIL released.
fn on_batch<T: Send>(
    py: Python<'_>,
    solutions: &PyReadonlyArray2<'_, f64>,
    dim: usize,
    f: impl FnOnce(&[f64]) -> crate::Result<T> + Send,
) -> PyResult<(usize, T)> {
    let (n, g) = rows(solutions, dim, "solutions")?;
    Ok((n, py.detach(move || f(&g))?))
}

fn with_base<T: Task + 'static, S: pyo3::PyClass<BaseType = PyTask>>(
    task: Arc<T>,
    sub: S,
) -> PyClassInitializer<S> {
    PyClassInitializer::from(PyTask { task }).add_subclass(sub)
}

#[pyclass(name = "PathPlanning", module = "udqd._core", extends = PyTask, frozen)]
pub struct PyPathPlanning {
    inner: Arc<PathPlanning>,
}

#[pymethods]
impl PyPathPlanning {
    #[new]
    /// `descriptor`: what `evaluate_with_descriptors` writes, "arc" or
    /// "multiscale" (`tasks::descriptor::Kind`).
    #[pyo3(signature = (maze, n_nodes=7, *, descriptor="arc"))]
    fn new(maze: &PyMaze, n_nodes: usize, descriptor: &str) -> PyResult<PyClassInitializer<Self>> {
        let mut t = PathPlanning::new(maze.inner.clone(), n_nodes)?;
        t.descriptor = Kind::parse(descriptor)?;
        let t = Arc::new(t);
        Ok(with_base(t.clone(), PyPathPlanning { inner: t }))
    }

    fn paths<'py>(
        &self,
        py: Python<'py>,
        solutions: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let task = self.inner.clone();
        let (n, p) = on_batch(py, &solutions, task.solution_dim(), move |g| task.paths(g))?;
        array(py, p, &[n, self.inner.n_nodes + 1, 2])
    }
}

#[pyclass(name = "Neurocontrol", module = "udqd._core", extends = PyTask, frozen)]
pub struct PyNeurocontrol {
    inner: Arc<Neurocontrol>,
}

#[pymethods]
impl PyNeurocontrol {
    /// Angles in degrees; `start` and `beacon` default to the maze's start;
    /// `descriptor` as for `PathPlanning`.
    #[new]
    #[pyo3(signature = (
        maze, heading_deg=30.0, steps=1000, *, start=None, beacon=None,
        laser_angles_deg=[-45.0, 0.0, 45.0], laser_range=100.0, gain=5.0,
        wheel_scale=2.0, radius=4.0, wheel_distance=8.0, descriptor="arc"
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        maze: &PyMaze,
        heading_deg: f64,
        steps: usize,
        start: Option<[f64; 2]>,
        beacon: Option<[f64; 2]>,
        laser_angles_deg: [f64; 3],
        laser_range: f64,
        gain: f64,
        wheel_scale: f64,
        radius: f64,
        wheel_distance: f64,
        descriptor: &str,
    ) -> PyResult<PyClassInitializer<Self>> {
        let m = maze.inner.clone();
        let mut p = RobotParams::paper(&m);
        p.heading = heading_deg.to_radians();
        p.steps = steps;
        if let Some(s) = start {
            p.start = s;
        }
        if let Some(b) = beacon {
            p.beacon = b;
        }
        p.laser_angles = laser_angles_deg.map(f64::to_radians);
        p.laser_range = laser_range;
        p.gain = gain;
        p.wheel_scale = wheel_scale;
        p.radius = radius;
        p.wheel_distance = wheel_distance;
        let mut t = Neurocontrol::new(m, p)?;
        t.descriptor = Kind::parse(descriptor)?;
        let t = Arc::new(t);
        Ok(with_base(t.clone(), PyNeurocontrol { inner: t }))
    }

    #[getter]
    fn steps(&self) -> usize {
        self.inner.params.steps
    }

    fn trajectories<'py>(
        &self,
        py: Python<'py>,
        solutions: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let task = self.inner.clone();
        let dim = task.solution_dim();
        let (n, t) = on_batch(py, &solutions, dim, move |g| task.trajectories(g))?;
        array(py, t, &[n, self.inner.params.steps + 1, 2])
    }

    /// Sensor values (N, 7) at positions (N, 2) with headings (N,) in degrees.
    fn sensors<'py>(
        &self,
        py: Python<'py>,
        positions: PyReadonlyArray2<'_, f64>,
        headings_deg: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (n, p) = rows(&positions, 2, "positions")?;
        let h: Vec<f64> = owned(&headings_deg)?
            .into_iter()
            .map(f64::to_radians)
            .collect();
        let task = self.inner.clone();
        let s = py.detach(move || task.sensors(&p, &h))?;
        array(py, s, &[n, crate::tasks::elman::N_IN])
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTask>()?;
    m.add_class::<PyEvaluation>()?;
    m.add_class::<PyPathPlanning>()?;
    m.add_class::<PyNeurocontrol>()
}
