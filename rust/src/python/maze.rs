//! `udqd._core.Maze`: an immutable maze shared with the tasks.

use std::sync::Arc;

use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use super::convert::{array, coords, finite, owned, points};
use crate::maze::{json, multimodal, pbm, Maze, Ring};

#[pyclass(name = "Maze", module = "udqd._core", frozen)]
pub struct PyMaze {
    pub inner: Arc<Maze>,
}

type RingTuple = ([f64; 2], f64, Vec<[f64; 2]>);

fn rings_from(rings: Vec<RingTuple>) -> Vec<Ring> {
    rings
        .into_iter()
        .map(|(center, radius, exits)| Ring {
            center,
            radius,
            exits,
        })
        .collect()
}

#[pymethods]
impl PyMaze {
    /// Walls come flat: `points` (P, 2) of all polylines one after the
    /// other and `lengths` (W,) the number of points of each (one array per
    /// wall would cost a conversion per wall for mazes of millions).
    #[new]
    fn new(
        py: Python<'_>,
        size: [f64; 2],
        start: [f64; 2],
        points: PyReadonlyArray2<'_, f64>,
        lengths: PyReadonlyArray1<'_, i64>,
        rings: Vec<RingTuple>,
    ) -> PyResult<Self> {
        let pts = self::points(&points, "wall points")?;
        let lengths = owned(&lengths)?
            .into_iter()
            .enumerate()
            .map(|(i, l)| {
                usize::try_from(l).map_err(|_| {
                    PyValueError::new_err(format!("wall {i} has a negative length {l}"))
                })
            })
            .collect::<PyResult<Vec<usize>>>()?;
        let rings = rings_from(rings);
        let m = py.detach(move || Maze::from_flat(size, start, &pts, &lengths, rings))?;
        Ok(PyMaze { inner: Arc::new(m) })
    }

    #[staticmethod]
    fn multimodal() -> Self {
        PyMaze {
            inner: Arc::new(multimodal::multimodal()),
        }
    }

    #[staticmethod]
    fn from_json_str(py: Python<'_>, text: &str) -> PyResult<Self> {
        let m = py.detach(|| json::from_json(text))?;
        Ok(PyMaze { inner: Arc::new(m) })
    }

    fn to_json_str(&self) -> String {
        json::to_json(&self.inner)
    }

    #[staticmethod]
    #[pyo3(signature = (data, size=None, start=None, rings=vec![]))]
    fn from_pbm_bytes(
        py: Python<'_>,
        data: &Bound<'_, PyBytes>,
        size: Option<[f64; 2]>,
        start: Option<[f64; 2]>,
        rings: Vec<RingTuple>,
    ) -> PyResult<Self> {
        // Bytes objects are immutable, so the slice stays valid detached.
        let (bytes, rings) = (data.as_bytes(), rings_from(rings));
        let m = py.detach(move || pbm::from_pbm(bytes, size, start, rings))?;
        Ok(PyMaze { inner: Arc::new(m) })
    }

    #[getter]
    fn size(&self) -> [f64; 2] {
        self.inner.size()
    }

    #[getter]
    fn num_segments(&self) -> usize {
        self.inner.num_segments()
    }

    #[getter]
    fn start(&self) -> [f64; 2] {
        self.inner.start()
    }

    #[getter]
    fn walls<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyAny>>> {
        // One array per wall needs the GIL; a maze of millions of walls takes
        // seconds, so Ctrl-C is checked on the way.
        self.inner
            .walls()
            .iter()
            .enumerate()
            .map(|(i, w)| {
                if i % (1 << 16) == 0 {
                    py.check_signals()?;
                }
                array(py, w.iter().flatten().copied().collect(), &[w.len(), 2])
            })
            .collect()
    }

    #[getter]
    fn rings(&self) -> Vec<RingTuple> {
        self.inner
            .rings()
            .iter()
            .map(|r| (r.center, r.radius, r.exits.clone()))
            .collect()
    }

    fn raycast<'py>(
        &self,
        py: Python<'py>,
        origins: PyReadonlyArray2<'_, f64>,
        angles: PyReadonlyArray1<'_, f64>,
        max_range: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        let o = points(&origins, "origins")?;
        let a = owned(&angles)?;
        coords(o.as_flattened(), "origins")?;
        finite(&a, "angles")?;
        if max_range.is_nan() || max_range < 0.0 {
            return Err(PyValueError::new_err(format!(
                "max_range must be >= 0, got {max_range}"
            )));
        }
        if a.len() != o.len() {
            return Err(PyValueError::new_err(format!(
                "angles must have shape ({},) to match origins, got ({},)",
                o.len(),
                a.len()
            )));
        }
        let maze = self.inner.clone();
        let d = py.detach(move || {
            use rayon::prelude::*;
            crate::parallel::install(|| {
                o.par_iter()
                    .zip(a.par_iter())
                    .with_min_len(256)
                    .map(|(p, ang)| maze.raycast(*p, *ang, max_range))
                    .collect::<Vec<f64>>()
            })
        });
        let n = d.len();
        array(py, d, &[n])
    }

    fn segments_hit<'py>(
        &self,
        py: Python<'py>,
        a: PyReadonlyArray2<'_, f64>,
        b: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (a, b) = (points(&a, "a")?, points(&b, "b")?);
        coords(a.as_flattened(), "a")?;
        coords(b.as_flattened(), "b")?;
        if a.len() != b.len() {
            return Err(PyValueError::new_err(
                "a and b must have the same number of rows",
            ));
        }
        let maze = self.inner.clone();
        let hits: Vec<bool> = py.detach(move || {
            a.iter()
                .zip(&b)
                .map(|(p, q)| maze.segment_hits(*p, *q))
                .collect()
        });
        let n = hits.len();
        array(py, hits, &[n])
    }

    fn discs_hit<'py>(
        &self,
        py: Python<'py>,
        centers: PyReadonlyArray2<'_, f64>,
        radius: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        let c = points(&centers, "centers")?;
        coords(c.as_flattened(), "centers")?;
        if !(radius.is_finite() && radius >= 0.0) {
            return Err(PyValueError::new_err(format!(
                "radius must be a finite number >= 0, got {radius}"
            )));
        }
        let maze = self.inner.clone();
        let hits: Vec<bool> =
            py.detach(move || c.iter().map(|p| maze.disc_hits(*p, radius)).collect());
        let n = hits.len();
        array(py, hits, &[n])
    }

    /// Exits of a batch of trajectories (N, T, 2) → (exits (N, rings), escaped (N,)).
    fn exits<'py>(
        &self,
        py: Python<'py>,
        trajectories: numpy::PyReadonlyArray3<'_, f64>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let shape = trajectories.shape().to_vec();
        if shape[2] != 2 {
            return Err(PyValueError::new_err(
                "trajectories must have shape (N, T, 2)",
            ));
        }
        let flat = owned(&trajectories)?;
        finite(&flat, "trajectories")?;
        let (n, t) = (shape[0], shape[1]);
        let maze = self.inner.clone();
        let nr = maze.rings().len();
        let (ex, esc) = py.detach(move || {
            let mut ex = Vec::with_capacity(n * nr);
            let mut esc = Vec::with_capacity(n);
            let mut pts = vec![[0.0; 2]; t];
            for k in 0..n {
                for (i, p) in pts.iter_mut().enumerate() {
                    let o = (k * t + i) * 2;
                    *p = [flat[o], flat[o + 1]];
                }
                let (e, s) = maze.exits(&pts);
                ex.extend(e);
                esc.push(s);
            }
            (ex, esc)
        });
        Ok((array(py, ex, &[n, nr])?, array(py, esc, &[n])?))
    }

    fn rasterize<'py>(&self, py: Python<'py>, resolution: f64) -> PyResult<Bound<'py, PyAny>> {
        let maze = self.inner.clone();
        let (h, w, img) = py.detach(move || maze.rasterize(resolution))?;
        array(py, img, &[h, w])
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMaze>()
}
