"""The state behind the UI: one :class:`~udqd.DesignSession`, its hand-made
selection, a worker thread for the long jobs and an immutable snapshot of the
archive that requests read.

Concurrency: ``lock`` is held around every access to the session (the
archive is not thread-safe). One job at a time holds the session's job
slot: an illumination, the similarity map, or a decision being applied
(claimed atomically before anything changes, so a request refused as
:class:`Busy` has changed nothing). Long jobs run in one worker thread; while
one runs, requests that would change the session are refused instead of
waiting, and reading requests are served from the last :class:`Snapshot`,
which the worker replaces about every 0.5 s during an illumination. The Rust
evaluation releases the GIL, so the server stays responsive.

Failures change nothing: a decision or retraction that fails (the model, or
writing the session to a full disk) is rolled back to the session as it was,
and says so. An illumination that cannot be saved keeps its generations in
memory and says so (Save writes them once there is space).
"""

from __future__ import annotations

import errno
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import drawing, variants
from ..metrics import selection_metrics
from ..session import DesignSession
from ..tasks.base import descriptor_dim
from ..udhm import SPACES, archive_drift
from . import archive_view
from .map_frame import MIN_MAP_POINTS, MapFrame

#: Seconds between snapshots while an illumination runs.
SNAPSHOT_EVERY = 0.5
#: Most generations one request may ask for.
MAX_GENERATIONS = 1_000_000
#: Most elites whose paths or drawings one request may ask for.
MAX_PATHS = 1000
#: Request bodies: this much for the fields, plus this much per archive cell
#: (a selection is never longer than the archive; a cell index is at most 20
#: characters and a comma in JSON).
BODY_BASE_BYTES = 64 * 1024
BODY_BYTES_PER_CELL = 24


class Busy(RuntimeError):
    """The session is running a job; try again when it is done (HTTP 409)."""


class Stale(RuntimeError):
    """The request refers to an archive version that has been replaced (HTTP 409)."""


class NotFound(LookupError):
    """An unknown decision or resource (HTTP 404)."""


@dataclass(frozen=True)
class Snapshot:
    """The archive as the views show it, in ``archive.data()`` (cell) order.

    ``version`` changes when the elites change (a selection refers to one
    version); ``view`` changes on any change of what is drawn (scores,
    coordinates). ``provisional``: the map coordinates are a placement of new
    elites at their nearest old elite (during an illumination), not yet
    their place on the map. ``placed``: how many elites the last update
    placed into the existing map (the others kept their coordinates).
    """

    version: int
    view: int
    cells: np.ndarray
    genomes: np.ndarray
    objective: np.ndarray
    raw_objective: np.ndarray
    penalty: np.ndarray
    coords: np.ndarray
    provisional: bool
    exits: np.ndarray | None
    drift: np.ndarray | None
    membership: list = field(default_factory=list)  # per decision: 2 selected, 1 deselected, 0 not a member
    generation: int = 0
    iteration: int = 0
    measures: np.ndarray | None = None
    placed: int = 0

    def __len__(self) -> int:
        return len(self.cells)

    def rows_of(self, cells) -> np.ndarray:
        """Rows of ``cells`` (int array); ``ValueError`` naming unknown cells."""
        cells = np.asarray(cells, dtype=np.int64)
        if not len(self.cells):
            rows, bad = np.zeros(0, np.int64), cells
        else:
            rows = np.minimum(np.searchsorted(self.cells, cells), len(self.cells) - 1)
            bad = cells[self.cells[rows] != cells]
        if len(bad):
            shown = ", ".join(str(int(c)) for c in bad[:5])
            raise ValueError(f"{len(bad)} cell(s) hold no elite in archive version {self.version}: {shown}"
                             + (" ..." if len(bad) > 5 else ""))
        return rows


def _pca2(x: np.ndarray) -> np.ndarray:
    """A quick 2-D placement (PCA) for a first archive that has no map yet."""
    if len(x) < 2:
        return np.zeros((len(x), 2))
    c = x - x.mean(axis=0)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    out = c @ vt[:2].T
    if out.shape[1] < 2:
        out = np.column_stack([out, np.zeros(len(out))])
    return out


def _majority_exit(exits: np.ndarray) -> int:
    """The most common ring-1 exit other than 0 (none), else 0."""
    e = exits[exits > 0]
    if not len(e):
        return 0
    vals, counts = np.unique(e, return_counts=True)
    return int(vals[np.argmax(counts)])


def _default_generations(task, iteration):
    """[this illumination, later ones]: the task's settings (the paper's for the maze tasks)."""
    from ..tasks.base import DEFAULT_SETTINGS

    st = getattr(task, "settings", DEFAULT_SETTINGS)
    return [st.generations if iteration == 0 else st.generations_after, st.generations_after]


def _finite_or_none(v):
    v = float(v)
    return v if np.isfinite(v) else None


def _clean_metrics(m: dict | None) -> dict | None:
    if m is None:
        return None
    return {k: _finite_or_none(m[k]) for k in ("correct", "incorrect", "drift")} | {"elites": int(m["elites"])}


class SessionService:
    """A design session served to the browser and to scripts.

    Args:
        session: the :class:`~udqd.DesignSession`.
        directory: where the session is saved (atomically, after every
            decision, retraction and illumination).
        task_name: how the task was named (``planning``, ``control`` or
            ``module:factory``), for display.
    """

    def __init__(self, session: DesignSession, directory, *, task_name: str | None = None):
        self.session = session
        self.directory = Path(directory)
        self.task_name = task_name or type(session.task).__name__
        self.lock = threading.Lock()
        self._sel_lock = threading.Lock()
        self._job: dict | None = None
        self._job_thread: threading.Thread | None = None
        self._cancel = threading.Event()
        self._error: str | None = None
        self._version = 0
        self._view = 0
        self._selection = np.zeros(0, np.int64)
        self._undo: list[np.ndarray] = []
        self._stopping = threading.Event()
        self._ui = session.notes.setdefault("ui", {"decisions": [], "pending_after": []})
        self._ui.setdefault("decisions", [])
        self._ui.setdefault("pending_after", [])
        # Decisions made outside the app (`udqd`, `udqd select`) get history rows too.
        while len(self._ui["decisions"]) < len(session.decisions):
            self._ui["decisions"].append(self._outside_row(session.decisions[len(self._ui["decisions"])]))
        self.frame = MapFrame()
        self._prototypes: tuple | None = None  # (view, payload)
        with self.lock:
            self.snapshot = self._build_snapshot(map="follow", bump=True)

    # -- facts about the task ----------------------------------------------------

    def max_body(self) -> int:
        """The largest request body this session takes, in bytes."""
        return BODY_BASE_BYTES + BODY_BYTES_PER_CELL * int(self.session.archive.cells)

    @property
    def has_exits(self) -> bool:
        return "exits" in self.session.archive.extra_fields

    @property
    def has_maze(self) -> bool:
        return hasattr(self.session.task, "maze") and hasattr(self.session.task, "trajectories")

    def task_info(self) -> dict:
        from ..map_elites import task_spec

        a = self.session.archive
        return {
            "name": self.task_name,
            "type": type(self.session.task).__name__,
            "spec": task_spec(self.session.task),
            "has_exits": self.has_exits,
            "has_maze": self.has_maze,
            "minimize": a.minimize,
            "dims": list(a.dims) if hasattr(a, "dims") else None,
            "ranges": [list(r) for r in a.ranges],
            "cells": int(a.cells),
            "archive": archive_view.geometry(a, self.session.task),
            "draws": drawing.draws(self.session.task),
            "variants": list(variants.names()),
            "variant_descriptions": {v: variants.get(v).description for v in variants.names()},
            # genome always; behaviour when the task declares a descriptor
            "spaces": ["genome"] + (["behaviour"] if descriptor_dim(self.session.task) is not None else []),
            # what the model is on when the page opens: the session's (a new control session: behaviour)
            "space": self.session.space,
            "default_penalty_weight": self.session.penalty_weight,
            # first iteration and continuation from the task's settings (the paper's for the maze tasks)
            "default_generations": _default_generations(self.session.task, self.session.iteration),
            "directory": str(self.directory),
        }

    def maze_info(self) -> dict:
        if not self.has_maze:
            raise NotFound("this task has no maze")
        m = self.session.task.maze
        walls = []
        for w in m.walls:
            w = np.asarray(w, dtype=float)
            walls.append({"points": np.round(w, 2).tolist(), "closed": bool(len(w) > 2 and np.allclose(w[0], w[-1]))})
        exits = []
        for k, ring in enumerate(m.rings):
            for e, (x, y) in enumerate(ring.exit_points()):
                exits.append({"ring": k + 1, "exit": e + 1, "x": float(x), "y": float(y)})
        return {"size": list(m.size), "start": list(m.start), "walls": walls, "exits": exits}

    # -- snapshots ---------------------------------------------------------------

    def _map_points(self, genomes) -> np.ndarray:
        """What the map is made of: the genomes, or the behaviour descriptors."""
        return self.session.elite_descriptors() if self.session.space == "behaviour" else genomes

    def _build_snapshot(self, *, map: str, bump: bool) -> Snapshot:
        """Read the session into a new snapshot (caller holds ``lock``).
        ``map``: ``"layout"``, a new t-SNE layout aligned onto the old map
        (slow); ``"follow"``, the elites on the map keep their coordinates
        and new ones are placed into it (a layout if there is no map yet);
        ``"provisional"``, new elites at their nearest elite of the previous
        snapshot (fast, during an illumination). ``bump``: the elites
        changed (a new version; the selection is cleared)."""
        s = self.session
        d = s.archive.data("dict")
        n = len(d["index"])
        prev = getattr(self, "snapshot", None)
        provisional, placed = True, 0
        if map == "follow" and n and len(self.frame) >= MIN_MAP_POINTS:
            coords, placed = self.frame.follow(d["solution"], self._map_points(d["solution"]), seed=s.seed)
            provisional = False
        elif map in ("layout", "follow") and n >= MIN_MAP_POINTS:
            coords = s.similarity_map()[["tsne_0", "tsne_1"]].to_numpy()
            coords = self.frame.lay_out(d["solution"], self._map_points(d["solution"]), coords)
            provisional, placed = False, n
        elif prev is not None and len(prev) and n:
            from scipy.spatial import cKDTree

            _, nn = cKDTree(prev.genomes).query(d["solution"])
            coords = prev.coords[nn]
        else:
            coords = _pca2(d["solution"])
        exits = d["exits"][:, 0].astype(np.int64) if "exits" in d and d["exits"].ndim == 2 else None
        active = s.active_decisions
        drift = None
        if active and n:
            # in each decision's space (behaviour: the archive's descriptors)
            drift = np.mean([archive_drift(dec, s.archive) for dec in active], axis=0)
        membership = []
        for dec in s.decisions:
            code = np.zeros(n, np.int8)
            if n:
                r, i = dec._member_rows(d["solution"])
                if len(r):
                    code[r] = np.where(dec.selected[i], 2, 1)
            membership.append(code)
        if bump:
            self._version += 1
            with self._sel_lock:
                self._selection = np.zeros(0, np.int64)
                self._undo.clear()
        self._view += 1
        return Snapshot(version=self._version, view=self._view, cells=d["index"].astype(np.int64),
                        genomes=d["solution"], objective=d["objective"],
                        raw_objective=d.get("raw_objective", d["objective"]), penalty=d.get("penalty", np.zeros(n)),
                        coords=np.asarray(coords, dtype=float), provisional=provisional, exits=exits, drift=drift,
                        membership=membership, generation=s.map_elites.generation, iteration=s.iteration,
                        measures=np.asarray(d["measures"], dtype=np.float64), placed=placed)

    def archive_payload(self) -> dict:
        """The current snapshot as JSON-able columns."""
        snap = self.snapshot
        a = self.session.archive
        dims = getattr(a, "dims", None)
        cells = snap.cells
        r4 = lambda a: np.round(np.asarray(a, dtype=float), 6).tolist()  # noqa: E731
        grid2 = dims is not None and len(dims) == 2
        centres = archive_view.cell_centres(a, cells)
        cols = {
            "cell": cells.tolist(),
            "col": (cells // dims[1]).tolist() if grid2 else None,
            "row": (cells % dims[1]).tolist() if grid2 else None,
            # per measure: the elite's cell centre, and its measures, in measure units
            "centre": [r4(centres[:, j]) for j in range(centres.shape[1])],
            "measures": [r4(snap.measures[:, j]) for j in range(snap.measures.shape[1])] if len(cells) else
                        [[] for _ in a.ranges],
            "x": r4(snap.coords[:, 0]) if len(cells) else [],
            "y": r4(snap.coords[:, 1]) if len(cells) else [],
            "objective": r4(snap.objective),
            "raw_objective": r4(snap.raw_objective),
            "penalty": r4(snap.penalty),
            "exit": snap.exits.tolist() if snap.exits is not None else None,
            "drift": r4(snap.drift) if snap.drift is not None else None,
        }
        return {"version": snap.version, "view": snap.view, "provisional": snap.provisional, "placed": snap.placed,
                "generation": snap.generation, "iteration": snap.iteration, "elites": len(snap),
                "columns": cols, "membership": [m.tolist() for m in snap.membership]}

    # -- status and jobs ---------------------------------------------------------

    def status(self) -> dict:
        snap = self.snapshot
        job = dict(self._job) if self._job else None
        sel = self._selection
        return {"busy": job is not None, "job": job, "error": self._error, "version": snap.version,
                "view": snap.view, "provisional": snap.provisional, "elites": len(snap),
                "generation": snap.generation, "iteration": snap.iteration,
                "decisions": len(self.session.decisions), "selected": int(len(sel)),
                "deselected": int(len(snap) - len(sel))}

    def _claim(self, kind: str, total: int = 0) -> dict:
        """Take the job slot for ``kind`` (atomically); ``Busy`` if a job has it."""
        if self._stopping.is_set():
            raise Busy("the app is shutting down")
        with self._sel_lock:
            if self._job is not None:
                raise Busy(f"the session is busy ({self._job['kind']}, {self._job['phase']}); "
                           "wait for it or cancel it")
            self._job = {"kind": kind, "phase": "starting", "done": 0, "total": int(total),
                         "started": time.time(), "cancelling": False}
            self._cancel.clear()
            self._error = None
            return self._job

    def _release(self):
        with self._sel_lock:
            self._job = None

    def _start(self, kind: str, target, total: int = 0, *, claimed: bool = False):
        """Run ``target`` in the worker thread; ``Busy`` if a job runs.
        ``claimed``: the caller holds the slot already and hands it on."""
        if claimed:
            self._job.update(kind=kind, phase="starting", done=0, total=int(total))
        else:
            self._claim(kind, total)

        def run():
            try:
                target()
            except OSError as exc:  # the work is kept in memory; Save writes it once there is space
                self._error = f"{kind}: {save_error_detail(exc)[1]}; what was found is kept in memory (Save again)"
            except Exception as exc:  # shown in the page; the server keeps running
                self._error = f"{kind} failed: {type(exc).__name__}: {exc}"
            finally:
                self._release()

        self._job_thread = threading.Thread(target=run, name=f"udqd-ui-{kind}", daemon=True)
        self._job_thread.start()

    def wait(self, timeout=None) -> bool:
        """Wait for the running job (tests, scripts); True when idle."""
        t = self._job_thread
        if t is not None:
            t.join(timeout)
        return self._job is None

    def stop(self) -> None:
        """Shutting down (Ctrl-C): refuse new jobs and stop an illumination
        after its current generation; it saves what it found."""
        self._stopping.set()
        self._cancel.set()

    def shutdown(self, timeout=None) -> bool:
        """:meth:`stop`, then wait for an illumination to save its
        generations (a similarity map in progress is not waited for: the
        session is saved before it starts). True when nothing was lost."""
        self.stop()
        job, t = self._job, self._job_thread
        if job is not None and job["kind"] == "illuminate" and t is not None:
            t.join(timeout)
            return not t.is_alive()
        return True

    def illuminate(self, generations: int) -> dict:
        """Start ``generations`` generations of MAP-Elites in the worker."""
        if isinstance(generations, bool) or not isinstance(generations, (int, np.integer)):
            raise TypeError(f"generations must be an integer, got {generations!r}")
        if not 1 <= generations <= MAX_GENERATIONS:
            raise ValueError(f"generations must be between 1 and {MAX_GENERATIONS}, got {generations}")
        self._start("illuminate", lambda: self._illuminate(int(generations)), total=generations)
        return self.status()

    def _illuminate(self, generations: int):
        job = self._job
        with self.lock:
            start_gen = self.session.map_elites.generation
            last = [time.monotonic()]
            job["phase"] = "running"

            def callback(me):
                job["done"] = me.generation - start_gen
                if time.monotonic() - last[0] >= SNAPSHOT_EVERY:
                    self.snapshot = self._build_snapshot(map="provisional", bump=True)
                    last[0] = time.monotonic()
                return not self._cancel.is_set()

            try:
                self.session.illuminate(generations, progress=False, callback=callback)
            finally:  # an error or a stop keeps the generations done
                job["done"] = self.session.map_elites.generation - start_gen
                self.snapshot = self._build_snapshot(map="provisional", bump=True)
                self._fill_after()
                job["phase"] = "saving"
                self.session.save(self.directory)
            if self._stopping.is_set():
                return
            job["phase"] = "placing new elites on the map"
            self.snapshot = self._build_snapshot(map="follow", bump=False)

    def remap(self) -> dict:
        """Start a new layout of the similarity map (t-SNE of the archive
        now), aligned onto the old one; the map otherwise stays put."""
        if len(self.snapshot) < MIN_MAP_POINTS:
            raise ValueError(f"a map needs at least {MIN_MAP_POINTS} elites: illuminate first")
        self._start("similarity map", self._remap)
        return self.status()

    def _remap(self):
        self._job["phase"] = "t-SNE"
        with self.lock:
            self.snapshot = self._build_snapshot(map="layout", bump=False)

    def cancel(self) -> dict:
        job = self._job
        if job is None or job["kind"] != "illuminate":
            raise Busy("no illumination is running") if job else NotFound("no illumination is running")
        self._cancel.set()
        job["cancelling"] = True
        return self.status()

    # -- selection ---------------------------------------------------------------

    def selection(self) -> dict:
        snap = self.snapshot
        sel = self._selection
        return {"version": snap.version, "cells": sel.tolist(), "selected": int(len(sel)),
                "deselected": int(len(snap) - len(sel)), "can_undo": bool(self._undo)}

    def edit_selection(self, op: str, version: int, cells=None) -> dict:
        """``op``: ``set``, ``add``, ``remove`` (with ``cells``), ``invert``,
        ``clear``; ``version``: the archive version the cells refer to."""
        if op not in ("set", "add", "remove", "invert", "clear"):
            raise ValueError(f"op must be set, add, remove, invert or clear, got {op!r}")
        with self._sel_lock:
            snap = self.snapshot
            if self._job is not None and self._job["kind"] == "illuminate":
                raise Busy("the archive is changing (illumination running): select when it is done")
            if version != snap.version:
                raise Stale(f"the selection refers to archive version {version}, the archive is now version "
                            f"{snap.version}: reload")
            needs_cells = op in ("set", "add", "remove")
            if needs_cells and cells is None:
                raise ValueError(f"op {op!r} needs cells")
            if not needs_cells and cells:
                raise ValueError(f"op {op!r} takes no cells")
            c = np.unique(np.asarray(cells if cells is not None else [], dtype=np.int64))
            if len(c):
                snap.rows_of(c)
            cur = self._selection
            if op == "set":
                new = c
            elif op == "add":
                new = np.union1d(cur, c)
            elif op == "remove":
                new = np.setdiff1d(cur, c)
            elif op == "invert":
                new = np.setdiff1d(snap.cells, cur)
            else:
                new = np.zeros(0, np.int64)
            if not np.array_equal(new, cur):
                self._undo.append(cur)
                del self._undo[:-200]
                self._selection = new.astype(np.int64)
        return self.selection()

    def undo_selection(self) -> dict:
        with self._sel_lock:
            if not self._undo:
                raise ValueError("nothing to undo")
            self._selection = self._undo.pop()
        return self.selection()

    def _selected_rows(self) -> tuple[Snapshot, np.ndarray]:
        snap = self.snapshot
        if not len(self._selection):
            raise ValueError("nothing is selected")
        return snap, snap.rows_of(self._selection)

    # -- decisions ---------------------------------------------------------------

    @contextmanager
    def _exclusive(self, what: str):
        """Hold the job slot and ``lock`` for a change made on the request
        path; ``Busy`` at once (no waiting, nothing changed) while a job has
        the session. A failure inside rolls the session back to what it was
        and re-raises. Yields a list; append ``(kind, target)`` to hand the
        slot on to a worker job instead of releasing it."""
        try:
            self._claim(what)
        except Busy:
            raise Busy(f"the session is busy ({self._job['kind'] if self._job else 'a job'}): "
                       f"{what} when it is done") from None
        follow: list = []
        try:
            if not self.lock.acquire(blocking=False):
                raise Busy("the session is busy: try again in a moment")
            try:
                before = self._capture()
                try:
                    yield follow
                except BaseException:
                    self._restore(before)
                    raise
            finally:
                self.lock.release()
        except BaseException:
            self._release()
            raise
        if follow:
            kind, target = follow[0]
            self._start(kind, target, claimed=True)
        else:
            self._release()

    def _capture(self) -> tuple:
        """What a failed change restores: the session's state and the views'."""
        return (self.session.state(), self.snapshot, self._version, self._view,
                self._selection.copy(), list(self._undo))

    def _restore(self, before: tuple) -> None:
        arrays, snapshot, version, view, selection, undo = before
        self.session = DesignSession.from_state(arrays, self.session.task)
        self._ui = self.session.notes["ui"]
        self.snapshot, self._version, self._view = snapshot, version, view
        with self._sel_lock:
            self._selection, self._undo = selection, undo

    def decide(self, variant: str, penalty_weight=None, version=None, cells=None, space=None) -> dict:
        """Apply the selection (or ``cells``) as a decision, its model on
        ``space`` (default: the session's); returns its history row."""
        seeds = variants.get(variant).seeds  # ValueError names the known variants
        if space is not None and space not in SPACES:
            raise ValueError(f"space must be one of {SPACES}, got {space!r}")
        if space == "behaviour" and descriptor_dim(self.session.task) is None:
            raise ValueError(f"the task {self.task_name!r} has no behaviour descriptor: model on the genome")
        if penalty_weight is not None:
            w = float(penalty_weight)
            if not (np.isfinite(w) and 0 <= w <= 1e6):
                raise ValueError(f"penalty_weight must be between 0 and 1e6, got {penalty_weight!r}")
        if cells is not None and version is None:
            raise ValueError("a decision on given cells needs the archive version they refer to")
        if cells is not None and len(cells) > self.session.archive.cells:
            raise ValueError(f"the selection names {len(cells)} cells; the archive has {self.session.archive.cells}")
        with self._exclusive("apply") as follow:
            snap = self.snapshot
            if version is not None and version != snap.version:
                raise Stale(f"the decision refers to archive version {version}, the archive is now version "
                            f"{snap.version}: reload")
            chosen = np.asarray(self._selection if cells is None else np.unique(np.asarray(cells, dtype=np.int64)))
            n = len(snap)
            if len(chosen) == 0:
                raise ValueError("the selection is empty: select some elites first")
            if len(chosen) >= n:
                raise ValueError(f"the selection holds all {n} elites: leave some deselected")
            rows = snap.rows_of(chosen)
            mask = np.zeros(n, bool)
            mask[rows] = True
            s = self.session
            exit_ = before = None
            if self.has_exits:
                exit_ = _majority_exit(snap.exits[mask])
                before = selection_metrics(s.archive, exit_)
            dec = s.select(mask, variant=variant, penalty_weight=penalty_weight, space=space)
            if before is not None:
                before["drift"] = float(np.median(dec.drift(dec.genomes, descriptors=dec.descriptors)))
            self._ui["decisions"].append({"exit": exit_, "before": _clean_metrics(before), "after": None})
            self._ui["pending_after"].append(len(s.decisions) - 1)
            changed = seeds
            # Seeding keeps the selected elites: they keep their place on the map
            # (provisional) until the worker has the new map.
            self.snapshot = self._build_snapshot(map="provisional", bump=changed)
            s.save(self.directory)
            if changed:
                follow.append(("similarity map", self._refresh_map))
        return self.decision_rows()[-1]

    def _refresh_map(self):
        self._job["phase"] = "placing the elites on the map"
        with self.lock:
            self.snapshot = self._build_snapshot(map="follow", bump=False)

    def _fill_after(self):
        """The first illumination after a decision gives its "after" metrics."""
        s = self.session
        if self.has_exits:
            for k in self._ui["pending_after"]:
                row = self._ui["decisions"][k]
                if row.get("exit") is not None:
                    row["after"] = _clean_metrics(selection_metrics(s.archive, row["exit"], s.decisions[k]))
        self._ui["pending_after"] = []

    def retract(self, k: int) -> dict:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise TypeError(f"decision index must be an integer, got {k!r}")
        if not 0 <= k < len(self.session.decisions):
            raise NotFound(f"no decision {k} (the session has {len(self.session.decisions)})")
        with self._exclusive("retract"):
            dec = self.session.decisions[k]
            if not dec.active:
                raise ValueError(f"decision {k} is already retracted")
            self.session.retract(dec)
            self.snapshot = self._build_snapshot(map="provisional" if self.snapshot.provisional else "follow", bump=False)
            self.session.save(self.directory)
        return self.decision_rows()[k]

    def _outside_row(self, dec) -> dict:
        """The history row of a decision made outside the app. On a maze
        task its members (the archive it was made on) are evaluated again
        for their exits: the selection's majority exit, the metrics before
        it, and those of the archive now if it was illuminated since."""
        row = {"exit": None, "before": None, "after": None}
        if not self.has_exits or not len(dec.genomes):
            return row
        exits = np.asarray(self.session.task.evaluate(dec.genomes).extras["exits"])[:, 0]
        e = _majority_exit(exits[dec.selected])
        if not e:
            return row
        cells = int(self.session.archive.cells)
        match = exits == e
        drift = dec.drift(dec.genomes, descriptors=dec.descriptors)
        row["exit"] = e
        row["before"] = _clean_metrics({"correct": 100.0 * match.sum() / cells,
                                        "incorrect": 100.0 * (~match).sum() / cells,
                                        "drift": float(np.median(drift)), "elites": len(match)})
        if self.session.iteration > dec.iteration and len(self.session.archive):
            row["after"] = _clean_metrics(selection_metrics(self.session.archive, e, dec))
        return row

    def decision_rows(self) -> list[dict]:
        rows = []
        for k, (dec, ui) in enumerate(zip(self.session.decisions, self._ui["decisions"])):
            selected = int(dec.selected.sum())
            rows.append({"k": k, "iteration": dec.iteration, "selected": selected,
                         "members": int(len(dec.selected)), "variant": dec.variant, "space": dec.space,
                         "penalty_weight": dec.penalty_weight, "active": dec.active,
                         "exit": ui.get("exit"), "before": ui.get("before"), "after": ui.get("after"),
                         "summary": decision_summary(dec.variant, selected, int(len(dec.selected)), dec.active),
                         "seeds": dec.variant in variants.names() and variants.get(dec.variant).seeds})
        return rows

    # -- saving and export -------------------------------------------------------

    def save(self) -> dict:
        """Write the session to its folder; ``OSError`` (disk full) changes nothing."""
        if not self.lock.acquire(timeout=5):
            raise Busy("the session is busy: it is saved when the job ends")
        try:
            self.session.save(self.directory)
        finally:
            self.lock.release()
        return {"directory": str(self.directory), "files": ["session.npz", "session.json"]}

    def paths(self, cells, max_points: int = 200) -> dict:
        """Paths (planning) or trajectories (control) of the elites in
        ``cells`` of the current snapshot, each thinned to ``max_points``."""
        if not self.has_maze:
            raise NotFound("this task draws no paths")
        snap = self.snapshot
        cells = np.asarray(cells, dtype=np.int64)
        if len(cells) > MAX_PATHS:
            raise ValueError(f"ask for at most {MAX_PATHS} paths at once, got {len(cells)}")
        if not 2 <= max_points <= 5000:
            raise ValueError(f"max_points must be between 2 and 5000, got {max_points}")
        rows = snap.rows_of(cells)
        if not len(rows):
            return {"version": snap.version, "cells": [], "paths": []}
        p = self.session.task.trajectories(snap.genomes[rows])
        if p.shape[1] > max_points:
            idx = np.unique(np.linspace(0, p.shape[1] - 1, max_points).round().astype(int))
            p = p[:, idx]
        return {"version": snap.version, "cells": cells.tolist(), "paths": np.round(p, 2).tolist()}

    def drawings(self, cells, max_points: int = 200) -> dict:
        """The drawings of the elites in ``cells`` (:mod:`udqd.drawing`):
        the task's own, else each genome as parallel coordinates. Lines come
        as ``{"kind": "lines", "lines", "bounds", "closed", "y_down"}``,
        images as ``{"kind": "image", "png": data URL}``; a background
        shared by all (a maze's walls) comes once, beside them."""
        snap = self.snapshot
        cells = np.asarray(cells, dtype=np.int64)
        if len(cells) > MAX_PATHS:
            raise ValueError(f"ask for at most {MAX_PATHS} drawings at once, got {len(cells)}")
        if not 2 <= max_points <= 5000:
            raise ValueError(f"max_points must be between 2 and 5000, got {max_points}")
        rows = snap.rows_of(cells)
        task = self.session.task
        own = drawing.draws(task)
        if not len(rows):
            out = []
        elif own:
            out = drawing.draw(task, snap.genomes[rows])
        else:
            out = drawing.parallel_coordinates(snap.genomes[rows], task.lower_bounds, task.upper_bounds)
        background, items = None, []
        for d in out:
            if isinstance(d, drawing.Polylines):
                d = d.resampled(max_points)
                if d.background:
                    bg = [np.round(b, 3).tolist() for b in d.background]
                    background = bg if background is None else background
                items.append({"kind": "lines", "lines": [np.round(a, 4).tolist() for a in d.lines],
                              "bounds": list(d.bounds), "closed": d.closed, "y_down": d.y_down})
            else:
                items.append({"kind": "image", "png": _png_data_url(d)})
        return {"version": snap.version, "cells": cells.tolist(), "own": own, "background": background,
                "drawings": items}

    def prototypes(self) -> dict:
        """The map's classes (:func:`udqd.prototypes.find_prototypes` on the
        map as shown): per class its medoid's cell, its size and its cells,
        largest first; cached per view."""
        from ..prototypes import find_prototypes

        snap = self.snapshot
        cached = self._prototypes
        if cached is not None and cached[0] == snap.view:
            return cached[1]
        if len(snap) < MIN_MAP_POINTS + 1:
            payload = {"version": snap.version, "view": snap.view, "classes": [], "noise": int(len(snap))}
        else:
            labels, table = find_prototypes(snap.coords)
            classes = [{"cluster": int(r.cluster), "cell": int(snap.cells[r.row]), "size": int(r.size),
                        "cells": snap.cells[labels == r.cluster].tolist()} for r in table.itertuples()]
            payload = {"version": snap.version, "view": snap.view, "classes": classes,
                       "noise": int((labels < 0).sum())}
        self._prototypes = (snap.view, payload)
        return payload

    def export_csv(self) -> str:
        import io

        snap, rows = self._selected_rows()
        df = _snapshot_frame(snap).iloc[rows]
        buf = io.StringIO()
        df.to_csv(buf, index=False)
        return buf.getvalue()

    def export_npy(self) -> bytes:
        import io

        snap, rows = self._selected_rows()
        buf = io.BytesIO()
        np.save(buf, snap.genomes[rows], allow_pickle=False)
        return buf.getvalue()

    def export_png(self) -> bytes:
        snap, rows = self._selected_rows()
        return _selection_picture(self, snap, rows)


def save_error_detail(exc: OSError) -> tuple[int, str]:
    """The HTTP status and the words for a session that could not be written."""
    if getattr(exc, "errno", None) == errno.ENOSPC:
        return 507, f"disk full: the session was not saved ({exc})"
    return 500, f"the session could not be written, so it was not saved: {exc}"


def decision_summary(variant: str, selected: int, members: int, active: bool = True) -> str:
    """What a decision does, in plain words."""
    v = variants.get(variant) if variant in variants.names() else None
    if not active:
        return f"{variant}: retracted; it no longer steers the search."
    if v is None:
        return f"{variant}: {selected} of {members} elites selected."
    parts = []
    if v.seeds:
        parts.append(f"the archive restarts from your {selected} selected elites")
    if v.penalizes:
        # the paper's penalty scales the objective; every other rule ranks by the drift
        how = "penalised" if v.rule == "weighted" else "ranked below those like them"
        parts.append(f"solutions unlike {'them' if v.seeds else f'your {selected} selected elites'} are {how}"
                     + (" and kept out of empty cells" if v.gate else ""))
    if not parts:
        return (f"{variant}: recorded ({selected} of {members} elites selected); it does not change the search "
                "(the baseline).")
    text = f"{variant}: " + ", and ".join(parts) + "."
    return text + (" Illuminate to grow it." if v.seeds else " Illuminate to see its effect.")


def _png_data_url(image: np.ndarray) -> str:
    """An RGB(A) uint8 image as a PNG ``data:`` URL (matplotlib writes it)."""
    import base64
    import io

    import matplotlib.image

    buf = io.BytesIO()
    matplotlib.image.imsave(buf, image, format="png")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _snapshot_frame(snap: Snapshot):
    """The snapshot's elites as a table: cell, map coordinates, scores, exit, genome."""
    import pandas as pd

    cols = {"index": snap.cells, "tsne_0": snap.coords[:, 0], "tsne_1": snap.coords[:, 1],
            "objective": snap.objective, "raw_objective": snap.raw_objective, "penalty": snap.penalty}
    if snap.exits is not None:
        cols["exit_ring1"] = snap.exits
    if snap.drift is not None:
        cols["drift"] = snap.drift
    for j in range(snap.genomes.shape[1]):
        cols[f"solution_{j}"] = snap.genomes[:, j]
    return pd.DataFrame(cols)


def _selection_picture(svc: SessionService, snap: Snapshot, rows: np.ndarray) -> bytes:
    """The selection's drawings (the maze with its paths, or the task's
    drawings, else genomes), the archive and the map, coloured selected /
    deselected with the shared palette."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from .. import plot
    from ..palette import SELECTION_COLORS

    sel = np.zeros(len(snap), bool)
    sel[rows] = True
    colors = np.where(sel, SELECTION_COLORS["selected"], SELECTION_COLORS["deselected"])
    fig, axes = plt.subplots(1, 3, figsize=(13.2, 4.6))
    task = svc.session.task
    if svc.has_maze:
        paths = task.trajectories(snap.genomes[rows[:300]])
        plot.maze(task.maze, paths, color_by=SELECTION_COLORS["selected"], ax=axes[0])
        axes[0].set_title(f"{len(rows)} selected elites" + (" (first 300)" if len(rows) > 300 else ""))
    else:
        shown = rows[:24]
        plot.gallery(task, snap.genomes[shown], ax=axes[0], titles=[f"cell {c}" for c in snap.cells[shown]])
        axes[0].set_title(f"{len(rows)} selected elites" + (" (first 24)" if len(rows) > 24 else ""))
    a = svc.session.archive
    ax = axes[1]
    geo = archive_view.geometry(a, task)
    centres = archive_view.cell_centres(a, snap.cells)
    x = centres[:, 0]
    y = centres[:, 1] if centres.shape[1] > 1 else np.full(len(x), 0.5)
    if geo["edges"]:
        e = np.asarray(geo["edges"])
        ax.plot(e[:, [0, 2]].T, e[:, [1, 3]].T, color="#cccccc", linewidth=0.5)
    ax.scatter(x, y, c=list(colors), marker="s" if geo["kind"] == "grid" else "o",
               s=max(2.0, 12000.0 / max(a.cells, 1)), linewidths=0)
    ax.set_xlim(*a.ranges[0])
    ax.set_xlabel(geo["labels"][0])
    if centres.shape[1] > 1:
        ax.set_ylim(*a.ranges[1])
        ax.set_ylabel(geo["labels"][1])
    else:
        ax.set_ylim(0, 1)
        ax.set_yticks([])
    if svc.has_maze:
        ax.invert_yaxis()  # the maze's y points down, as in its picture
    ax.set_title("archive" + (f" (measures 1-2 of {centres.shape[1]})" if centres.shape[1] > 2 else ""))
    plot.similarity_map(snap.coords, np.where(sel, "selected", "deselected"), ax=axes[2], s=8,
                        title="similarity map" + (" (provisional)" if snap.provisional else ""))
    fig.legend(handles=[Patch(color=SELECTION_COLORS[k], label=k) for k in ("selected", "deselected")],
               loc="lower center", ncol=2)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()
