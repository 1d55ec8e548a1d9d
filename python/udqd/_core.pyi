"""Type stubs of ``udqd._core``, the Rust extension (``rust/src/python``).

Arrays are float64 unless said otherwise; any memory layout is accepted
(Fortran order, strided, read-only, unaligned: read in C order). Errors of
the Rust core arrive as ``ValueError`` (bad values, unparsable files),
``MemoryError`` (an allocation larger than this process may make, with the
size in the message) or ``RuntimeError`` (e.g. threads could not start);
wrong argument types are ``TypeError``. Batch work runs with the GIL
released, on the thread pool of :func:`set_num_threads`.
"""

from typing import Any, Optional, Sequence

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
Bool = npt.NDArray[np.bool_]
Ring = tuple[tuple[float, float], float, Sequence[tuple[float, float]]]

def set_num_threads(n: int) -> None:
    """Worker threads for batched work (0 = one per core)."""

def num_threads() -> int:
    """Threads batched work uses now."""

def mutate(parents: F64, sigma: F64, lower: F64, upper: F64, seed: int) -> F64:
    """``clip(parents + sigma * N(0, 1), lower, upper)`` for an (N, D)
    batch, the draws from xoshiro256++ seeded with ``seed``."""

class Maze:
    """An immutable maze: world size, start, wall polylines, rings."""

    def __init__(
        self,
        size: tuple[float, float],
        start: tuple[float, float],
        points: F64,
        lengths: I64,
        rings: Sequence[Ring],
    ) -> None:
        """Walls given flat: ``points`` (P, 2) of all polylines one after the
        other, ``lengths`` (W,) the number of points of each."""
    @staticmethod
    def multimodal() -> "Maze": ...
    @staticmethod
    def from_json_str(text: str) -> "Maze": ...
    def to_json_str(self) -> str: ...
    @staticmethod
    def from_pbm_bytes(
        data: bytes,
        size: Optional[tuple[float, float]] = None,
        start: Optional[tuple[float, float]] = None,
        rings: Sequence[Ring] = ...,
    ) -> "Maze": ...
    @property
    def size(self) -> tuple[float, float]: ...
    @property
    def start(self) -> tuple[float, float]: ...
    @property
    def num_segments(self) -> int: ...
    @property
    def walls(self) -> list[F64]: ...
    @property
    def rings(self) -> list[tuple[tuple[float, float], float, list[tuple[float, float]]]]: ...
    def raycast(self, origins: F64, angles: F64, max_range: float) -> F64:
        """(N, 2) origins, (N,) angles (radians) → (N,) distances, inf = no hit.
        Coordinates must lie within ±1e7."""
    def segments_hit(self, a: F64, b: F64) -> Bool: ...
    def discs_hit(self, centers: F64, radius: float) -> Bool: ...
    def exits(self, trajectories: F64) -> tuple[npt.NDArray[np.uint8], Bool]:
        """(N, T, 2) → (exits (N, rings), escaped (N,))."""
    def rasterize(self, resolution: float) -> Bool: ...

class Evaluation:
    """A task's evaluation of a batch of N solutions. A maze path found
    invalid (a wall hit) has NaN objective and measures, exits 0 and
    escaped False."""

    @property
    def valid(self) -> Bool:
        """(N,)."""
    @property
    def objective(self) -> F64:
        """(N,)."""
    @property
    def measures(self) -> F64:
        """(N, measure_dim)."""
    @property
    def extras(self) -> dict[str, np.ndarray]:
        """The extra fields the task declares (:attr:`Task.extra_fields`),
        (N, *shape) each: the maze tasks' ``"exits"`` int64 (N, rings) and
        ``"escaped"`` bool (N,)."""
    @property
    def descriptors(self) -> Optional[F64]:
        """(N, 2k) behaviour descriptors from ``evaluate_with_descriptors``,
        else None."""

class Task:
    """Base of the Rust tasks: the batched evaluation, written once."""

    @property
    def solution_dim(self) -> int: ...
    @property
    def extra_fields(self) -> list[tuple[str, list[int], str]]:
        """``(name, shape, dtype)`` of each per-solution extra, in order
        (dtype as numpy names it: "bool", "int64", "float64")."""
    @property
    def has_descriptors(self) -> bool:
        """Does ``evaluate_with_descriptors`` give behaviour descriptors?"""
    def evaluate(self, solutions: F64) -> Evaluation:
        """(N, solution_dim) → the evaluation (GIL released)."""

    def evaluate_with_descriptors(self, solutions: F64, k: int = 32) -> Evaluation:
        """``evaluate`` plus ``descriptors`` (N, 2k): each path or
        trajectory resampled by arc length to ``k`` points (x0, y0, x1, ...),
        divided by the world size; from the same evaluation. ``ValueError``
        for a task without descriptors."""

class PathPlanning(Task):
    def __init__(self, maze: Maze, n_nodes: int = 7, *, descriptor: str = "arc") -> None:
        """``descriptor``: "arc" or "multiscale" (what evaluate_with_descriptors writes)."""
    def paths(self, solutions: F64) -> F64:
        """(N, n_nodes + 1, 2): the start, then the way points."""

class Neurocontrol(Task):
    def __init__(
        self,
        maze: Maze,
        heading_deg: float = 30.0,
        steps: int = 1000,
        *,
        start: Optional[tuple[float, float]] = None,
        beacon: Optional[tuple[float, float]] = None,
        laser_angles_deg: tuple[float, float, float] = (-45.0, 0.0, 45.0),
        laser_range: float = 100.0,
        gain: float = 5.0,
        wheel_scale: float = 2.0,
        radius: float = 4.0,
        wheel_distance: float = 8.0,
        descriptor: str = "arc",
    ) -> None: ...
    @property
    def steps(self) -> int: ...
    def trajectories(self, solutions: F64) -> F64:
        """(N, steps + 1, 2) robot positions."""
    def sensors(self, positions: F64, headings_deg: F64) -> F64:
        """(N, 7) network inputs at (N, 2) positions with (N,) headings."""

class ArchiveCore:
    """An archive's cell store and binning (a grid, or with :meth:`cvt` the
    nearest centroid); thread-safe (calls serialise on an internal lock)."""

    def __init__(
        self,
        solution_dim: int,
        dims: Sequence[int],
        ranges: Sequence[tuple[float, float]],
        minimize: bool = False,
        epsilon: float = 1e-6,
    ) -> None:
        """A grid archive (``solution_dim`` 0: solutions are kept elsewhere).
        ``ValueError`` for dims beyond 2^64 or more than 2^63 cells,
        ``MemoryError`` for an archive larger than the memory available."""
    @staticmethod
    def cvt(solution_dim: int, centroids: CentroidIndex, minimize: bool = False) -> "ArchiveCore":
        """A CVT archive: one cell per centroid."""
    @property
    def cells(self) -> int: ...
    def __len__(self) -> int: ...
    def set_rule(self, batch: bool, learning_rate: Optional[float] = None,
                 threshold_min: Optional[float] = None) -> None:
        """Insertion rule (``batch``: pyribs's) and CMA-MAE's soft archive
        (both ``learning_rate`` and a finite ``threshold_min``, or neither);
        on an empty archive."""
    def thresholds(self, cells: I64) -> F64:
        """Thresholds of occupied cells (their objectives unless soft)."""
    def set_thresholds(self, cells: I64, values: F64) -> None:
        """Set thresholds of occupied cells of a soft archive."""
    def add(self, solution: F64, objective: F64, measures: F64) -> tuple[npt.NDArray[np.int32], I64, I64, F64]:
        """→ (status (N,), cell index (N,), kept rows (K,), value (N,))."""
    def index_of(self, measures: F64) -> I64: ...
    def occupied_indices(self) -> I64: ...
    def gather(self, cells: I64) -> tuple[F64, F64, F64]:
        """(objective, measures, solution) of occupied cells."""
    def solutions(self, cells: I64) -> F64:
        """(K, solution_dim) solutions of occupied cells."""
    def data(self) -> tuple[I64, tuple[F64, F64, F64]]: ...
    def clear(self) -> None: ...
    def restore(self, cells: I64, objective: F64, measures: F64, solution: F64) -> None:
        """Replace the contents; each elite's measures must lie in its cell."""
    def stats(self, qd_score_offset: float) -> StoreStats:
        """The elites' statistics, the QD score with ``qd_score_offset``."""

class StoreStats:
    """What :meth:`ArchiveCore.stats` gives; the objective's max, min and
    mean are None for an empty archive."""

    @property
    def num_elites(self) -> int: ...
    @property
    def coverage(self) -> float: ...
    @property
    def qd_score(self) -> float: ...
    @property
    def obj_max(self) -> Optional[float]: ...
    @property
    def obj_min(self) -> Optional[float]: ...
    @property
    def obj_mean(self) -> Optional[float]: ...

class DriftModel:
    """The projection model's GP mean T̂ and, with coords and selection, drift."""

    def __init__(
        self,
        x: F64,
        alpha: F64,
        y_mean: F64,
        signal_variance: F64,
        length_scale: F64,
        coords: Optional[F64] = None,
        selected: Optional[Bool] = None,
    ) -> None: ...
    @property
    def dim(self) -> int: ...
    @property
    def n_training(self) -> int: ...
    def predict(self, solutions: F64) -> F64:
        """(k, n) → (k, 2)."""
    def drift(self, solutions: F64) -> F64:
        """(k, n) → (k,) in [0, 1]."""
    def drift_of_points(self, points_2d: F64) -> F64: ...

class GpPredictor:
    """A GP fitted by scikit-learn, predicted in batches (``udqd.sail.gp``):
    ``x`` (n, d) training inputs, ``length_scale`` (d,), ``alpha`` (n,),
    ``amplitude``, ``noise``, the target's ``y_mean`` and ``y_std``,
    ``l_inv`` (n, n) = L⁻¹ for the spread (None: the mean only), ``kernel``
    ``"rbf"`` or ``"matern52"``."""

    def __init__(
        self,
        x: F64,
        length_scale: F64,
        alpha: F64,
        amplitude: float,
        noise: float,
        y_mean: float,
        y_std: float,
        l_inv: Optional[F64] = None,
        kernel: str = "rbf",
    ) -> None: ...
    @property
    def dim(self) -> int: ...
    @property
    def n_training(self) -> int: ...
    @property
    def has_std(self) -> bool: ...
    def predict(self, solutions: F64, return_std: bool = False) -> Any:
        """(k, d) → mean (k,), or (mean, std) with ``return_std``."""

class AirfoilSurrogate:
    """SAIL's airfoil surrogate of a batch in one call (``udqd.sail.outputs``):
    the PARSEC geometry, the GPs ``log_cd`` (with the spread when ``kappa``
    > 0) and ``cl`` on the valid shapes, their inputs scaled from
    ``lower``..``upper``, and the drag fitness of ``exp(mean − κ·std)`` with
    the shape's area against ``base_area`` and ``base_cl``."""

    def __init__(self, log_cd: GpPredictor, cl: GpPredictor, lower: F64, upper: F64, kappa: float,
                 base_area: float, base_cl: float) -> None: ...
    def predict(self, genes: F64) -> tuple[F64, Bool, F64, F64, F64]:
        """(N, 10) → ``(objective, valid, log_cd_mean, log_cd_std, cl_mean)``,
        each (N,); rows the geometry refuses: invalid, mean 0, std NaN."""

def parsec_shapes(genes: F64) -> tuple[Bool, F64]:
    """(N, 10) genes in [0, 1] → ``(valid, area)`` (N,) each: SAIL's validity
    and the enclosed area at its 200 cosine-spaced stations."""

def parsec_surfaces(genes: F64, x: Optional[F64] = None) -> tuple[F64, F64]:
    """(N, 10) genes in [0, 1] → ``(z_upper, z_lower)``, (N, K) each, at the
    chord stations ``x`` (K,) in [0, 1] (default SAIL's 200)."""

class CentroidIndex:
    """Nearest-centroid binning of ``udqd.CVTArchive``; thread-safe (frozen)."""

    def __init__(self, centroids: F64) -> None:
        """``centroids``: (cells, measure_dim), finite."""
    @property
    def cells(self) -> int: ...
    @property
    def measure_dim(self) -> int: ...
    def centroids(self) -> F64:
        """(cells, measure_dim)."""
    def index_of(self, measures: F64) -> I64:
        """(N, measure_dim) → (N,) cell of the nearest centroid (GIL released)."""

class Generation:
    """One MAP-Elites generation of a Rust task in one call
    (``rust/src/generation.rs``): parents drawn uniformly from the filled
    cells, Gaussian mutation clipped to the bounds, evaluation, up to
    ``max_redraws`` rounds of redraws of invalid children, insertion."""

    def __init__(self, task: Task, batch_size: int, max_redraws: int, sigma: F64, lower: F64,
                 upper: F64, descriptor_points: int = 0) -> None:
        """``descriptor_points`` > 0: children are evaluated with behaviour
        descriptors of that many points."""
    def step(self, archive: ArchiveCore, seed: int, valid_rate: float, insert: bool) -> GenerationStep:
        """One generation, the draws from xoshiro256++ seeded with ``seed``
        (GIL released). With ``insert`` the valid children go into
        ``archive`` (binned as the archive bins) and the step has the add
        result (``status``, ``index``, ``kept``) but no ``solutions``;
        without, ``archive`` is only read and it is the other way round."""

class GenerationStep:
    """What :meth:`Generation.step` gives back: the K valid children."""

    @property
    def evaluated(self) -> int:
        """Children evaluated, redraws included."""
    @property
    def valid_rate(self) -> float:
        """The running valid rate after this generation."""
    @property
    def solutions(self) -> Optional[F64]:
        """(K, solution_dim), or None when they were inserted."""
    @property
    def objective(self) -> F64:
        """(K,)."""
    @property
    def measures(self) -> F64:
        """(K, measure_dim)."""
    @property
    def extras(self) -> dict[str, np.ndarray]:
        """The task's extra fields, (K, *shape) each."""
    @property
    def status(self) -> Optional[npt.NDArray[np.int32]]:
        """(K,) add status (0 not added, 1 improved, 2 new), when inserted."""
    @property
    def index(self) -> Optional[I64]:
        """(K,) cell of each child, when inserted."""
    @property
    def kept(self) -> Optional[I64]:
        """Rows whose data are in the archive now, when inserted."""
    @property
    def descriptors(self) -> Optional[F64]:
        """(K, 2 × descriptor_points), or None without descriptor points."""
