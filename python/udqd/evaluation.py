"""Evaluations on a Dask cluster: :class:`DaskEvaluator`.

An expensive task (a simulator that takes seconds per design) is evaluated
on the workers of a Dask cluster (``dask.distributed``; a ``LocalCluster``
or a scheduler's address). Two ways to use it:

* **Steady state** (:meth:`DaskEvaluator.run`, what ``MapElites.run`` does
  when it has an evaluator): a new child is made from the archive each
  time a result comes back, and each result is inserted as it arrives
  (``distributed.as_completed``), so no worker waits for the slowest
  evaluation of a generation (the generational ``client.map`` + ``gather``
  loop does). The new children are sent half an in-flight pool at a time
  (the scheduler spends time on each message); the pool keeps every worker's
  next evaluation waiting.
* **Batches** (:meth:`DaskEvaluator.evaluate`): a batch in, its results in
  order (initial samples, ``MapElites.step``, a surrogate's few true
  evaluations per round).

Other loops (a surrogate-assisted search, your own) use the stream
underneath: :meth:`~DaskEvaluator.submit` a chunk of solutions, take
results with :meth:`~DaskEvaluator.next_result` or
:meth:`~DaskEvaluator.results` (as they arrive, or in submission order in
deterministic mode), :meth:`~DaskEvaluator.cancel` what is left.

Every evaluation asked for comes back: one lost with a worker is
resubmitted, and a task that raises on a solution marks that solution
invalid and keeps the error (:attr:`DaskEvaluator.errors`).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import traceback
from dataclasses import dataclass

import numpy as np

from .tasks.base import TaskResult
from .tasks.base import evaluate as evaluate_task

#: Worker time the steady state aims for per submission of a Python task
#: (Dask's own cost per submission is about a millisecond on an idle
#: machine and far more on a loaded one).
SECONDS_PER_SUBMISSION = 0.25

#: Jobs lost with a worker are resubmitted at most this many times each
#: (a job that kills every worker it runs on is an error, not bad luck).
MAX_RESUBMITS = 5


@dataclass(frozen=True)
class EvaluationError:
    """A solution the task raised on: ``solution`` (its genes), ``error``
    (``"ValueError: ..."``) and the worker's ``traceback``."""

    solution: np.ndarray
    error: str
    traceback: str


# -- the worker side -----------------------------------------------------------

#: Tasks rebuilt on this worker from what a client sent (key -> task), so a
#: task crosses the network once per worker, not once per submission.
_WORKER_TASKS: dict = {}


def _worker_task(key, kind, payload):
    task = _WORKER_TASKS.get(key)
    if task is None:
        if kind == "pickle":
            import cloudpickle

            task = cloudpickle.loads(payload)
        else:  # a udqd task whose Rust core does not pickle: rebuilt from its spec
            from .tasks.registry import from_spec

            task = from_spec(json.loads(payload), "a Dask worker")
        if len(_WORKER_TASKS) >= 16:
            _WORKER_TASKS.clear()
        _WORKER_TASKS[key] = task
    return task


def _error_text(exc) -> str:
    return f"{type(exc).__name__}: {exc}"


def _set_invalid(res: TaskResult, rows) -> TaskResult:
    """``res`` with ``rows`` set invalid (and zeroed)."""
    res.valid[rows] = False
    res.objective[rows] = 0.0
    res.measures[rows] = 0.0
    for k, v in res.extras.items():
        v[rows] = 0
    return res


def _empty_result(n, measure_dim, extra_fields) -> TaskResult:
    """n invalid rows (every row of a chunk raised)."""
    extras = {}
    for k, (shape, dtype) in (extra_fields or {}).items():
        extras[k] = np.zeros((n, *tuple(shape)), dtype=dtype)
    return TaskResult(np.zeros(n), np.zeros((n, measure_dim)), np.zeros(n, dtype=bool), extras)


def _evaluate_chunk(key, kind, payload, solutions, descriptors):
    """Run on a worker: the task's result of ``solutions``, the errors
    ``[(row, error, traceback)]`` of the rows it raised on, and the seconds
    it took. When the batch raises, each row is evaluated alone to find the
    ones that raise."""
    task = _worker_task(key, kind, payload)
    start = time.perf_counter()
    res, errors = _evaluate_rows(task, solutions, descriptors)
    return res, errors, time.perf_counter() - start


def _evaluate_rows(task, solutions, descriptors):
    x = np.asarray(solutions, dtype=np.float64)
    try:
        res = evaluate_task(task, x, descriptors=descriptors)
        if len(res) != len(x):
            raise ValueError(f"the task returned {len(res)} results for {len(x)} solutions")
        return res, []
    except Exception as exc:  # noqa: BLE001 - the task's own error, kept for the user
        if len(x) == 1:
            return None, [(0, _error_text(exc), traceback.format_exc())]
    parts, errors = [], []
    for i in range(len(x)):
        try:
            r = evaluate_task(task, x[i:i + 1], descriptors=descriptors)
            if len(r) != 1:
                raise ValueError(f"the task returned {len(r)} results for 1 solution")
            parts.append(r)
        except Exception as exc:  # noqa: BLE001
            errors.append((i, _error_text(exc), traceback.format_exc()))
            parts.append(None)
    good = [p for p in parts if p is not None]
    if not good:
        return None, errors
    like = good[0]
    blank = TaskResult(like.objective * 0, like.measures * 0, np.zeros(1, dtype=bool),
                       {k: np.zeros_like(v) for k, v in like.extras.items()})
    res = TaskResult.concat([p if p is not None else blank for p in parts])
    return res, errors


# -- the client side -----------------------------------------------------------


class _Job:
    __slots__ = ("id", "task", "solutions", "descriptors", "future", "tries")

    def __init__(self, id_, task, solutions, descriptors):
        self.id, self.task, self.solutions, self.descriptors = id_, task, solutions, descriptors
        self.future, self.tries = None, 0


def _lost(fut, exc) -> bool:
    """Was ``fut``'s job lost with the cluster (a dead worker, a lost
    result) rather than failed on its own?"""
    from distributed.scheduler import KilledWorker

    if fut.status in ("cancelled", "lost"):
        return True
    try:
        from distributed.comm.core import CommClosedError
    except ImportError:  # pragma: no cover - older distributed
        CommClosedError = OSError
    return isinstance(exc, (KilledWorker, CommClosedError, OSError, TimeoutError))


def _as_completed():
    from distributed import as_completed

    return as_completed()


class DaskEvaluator:
    """Evaluate a task's solutions on a Dask cluster.

    Pass it to ``MapElites(..., evaluator=...)`` or
    ``DesignSession(..., evaluator=...)``: ``run`` then illuminates in a
    steady state on the cluster, and every other evaluation (initial
    samples, ``step``) goes there in batches.

    Args:
        client: a ``distributed.Client`` (on a ``LocalCluster`` or a
            scheduler's address; :func:`udqd.experiments.runner.connect`
            gives one).
        in_flight: submissions kept running at once (default: four times
            the workers' threads, counted at the first submission, so that
            every worker has its next jobs waiting while the client handles
            results and sends new children, a thread's worth at a time).
        chunk_size: solutions per submission. Default (:meth:`chunk_for`):
            for udqd's Rust tasks a generation (``batch_size``) in the steady
            state and an even share per thread in a batch, so that the
            scheduler's cost per submission (about a millisecond on an idle
            machine) stays small; for a task whose evaluation is Python
            (``FunctionTask``, your own) one solution per submission while
            evaluations take a quarter second or more (as measured on the
            workers), and in the steady state, unless ``deterministic``, a
            chunk of about a quarter second of work for shorter ones (at most
            ``batch_size`` / threads).
        deterministic: take results in submission order, so that a seed
            gives one run whatever the timing (a slow evaluation holds the
            ones behind it back). The default, False, takes each result as
            it arrives: more evaluations per second, but the run depends on
            the order in which results came back.
        max_resubmits: how often one submission lost with a worker is sent
            again before it is an error.

    Attributes:
        errors: :class:`EvaluationError` of every solution the task raised on
            (each marked invalid in its result).
        submitted, returned: solutions sent and solutions whose results came
            back (equal once nothing is in flight).
        resubmitted: submissions sent again after a worker was lost.
    """

    def __init__(self, client, *, in_flight=None, chunk_size=None, deterministic=False,
                 max_resubmits=MAX_RESUBMITS):
        try:
            import distributed
        except ImportError:
            raise RuntimeError("DaskEvaluator needs Dask: pip install 'udqd[experiments]'") from None
        if not isinstance(client, distributed.Client):
            raise TypeError(f"client must be a distributed.Client, got {type(client).__name__}")
        for name, v in (("in_flight", in_flight), ("chunk_size", chunk_size)):
            if v is not None and (isinstance(v, bool) or int(v) != v or int(v) < 1):
                raise ValueError(f"{name} must be an integer of at least 1 (or None), got {v!r}")
        if isinstance(max_resubmits, bool) or int(max_resubmits) != max_resubmits or int(max_resubmits) < 0:
            raise ValueError(f"max_resubmits must be an integer >= 0, got {max_resubmits!r}")
        self.client = client
        self.in_flight = None if in_flight is None else int(in_flight)
        self.chunk_size = None if chunk_size is None else int(chunk_size)
        self.deterministic = bool(deterministic)
        self.max_resubmits = int(max_resubmits)
        self.errors: list[EvaluationError] = []
        self.submitted = 0
        self.returned = 0
        self.resubmitted = 0
        self._jobs: dict[int, _Job] = {}  # the stream's jobs, in submission order
        self._by_key: dict = {}
        self._next_id = 0
        self._stream = None  # distributed.as_completed of the stream's futures
        self._arrived: dict = {}  # job id -> (result, errors) arrived before older jobs (deterministic)
        self._payloads: dict = {}
        self._capacity = None
        self._seconds = 0.0  # worker time of the evaluations so far
        self._timed = 0

    # -- the cluster -------------------------------------------------------------

    @property
    def slots(self) -> int:
        """Threads of all the cluster's workers now (at least 1)."""
        return max(1, sum(self.client.nthreads().values()))

    @property
    def capacity(self) -> int:
        """Submissions the steady state keeps in flight (``in_flight``)."""
        if self.in_flight is not None:
            return self.in_flight
        if self._capacity is None:
            self._capacity = 4 * self.slots
        return self._capacity

    @property
    def seconds_per_solution(self):
        """Mean worker time of one evaluation so far (None before any)."""
        return self._seconds / self._timed if self._timed else None

    def chunk_for(self, task, n=None, *, slots=None) -> int:
        """Solutions per submission for ``task``: ``chunk_size``, else for a
        Rust task ``n`` (a generation) or 256; for a Python task 1, or, in
        the steady state (``n`` and ``slots`` given) and not deterministic,
        enough solutions for :data:`SECONDS_PER_SUBMISSION` of worker time
        (from the evaluations so far), at most ``n // slots`` (a
        generation's share per thread). Evaluations of a second or more
        thus go one by one; short ones in chunks, which the scheduler's
        cost per submission would otherwise dominate."""
        if self.chunk_size is not None:
            return self.chunk_size
        from .tasks.rust_task import generation_core

        if generation_core(task) is not None:
            return max(1, int(n) if n is not None else 256)
        t = self.seconds_per_solution
        if n is None or slots is None or self.deterministic or not t:
            return 1  # deterministic: a chunk that depended on timing would make the run depend on it
        return max(1, min(int(n) // int(slots), math.ceil(SECONDS_PER_SUBMISSION / t)))

    def _payload(self, task):
        """(key, kind, payload) that rebuilds ``task`` on a worker: the task
        pickled (cloudpickle, as Dask sends functions), or its spec for
        udqd's Rust tasks, which do not pickle."""
        entry = self._payloads.get(id(task))
        if entry is None or entry[0] is not task:
            import cloudpickle

            try:
                kind, payload = "pickle", cloudpickle.dumps(task)
            except Exception:  # noqa: BLE001 - anything that does not pickle
                from .tasks.registry import task_spec

                kind, payload = "spec", json.dumps(task_spec(task), sort_keys=True)
            raw = payload if isinstance(payload, bytes) else payload.encode()
            key = f"{kind}-{hashlib.sha256(raw).hexdigest()[:24]}"
            entry = (task, key, kind, payload)
            self._payloads[id(task)] = entry
        return entry[1:]

    def _start(self, job: _Job) -> None:
        self._start_all([job])

    def _start_all(self, jobs) -> None:
        """Send ``jobs`` (one task's) in one message to the scheduler
        (``client.map``: far cheaper than a ``submit`` each)."""
        if not jobs:
            return
        key, kind, payload = self._payload(jobs[0].task)
        n = len(jobs)
        futures = self.client.map(_evaluate_chunk, [key] * n, [kind] * n, [payload] * n,
                                  [j.solutions for j in jobs], [j.descriptors for j in jobs], pure=False)
        for job, fut in zip(jobs, futures):
            job.future = fut
            self._by_key[fut.key] = job

    def _retry(self, job: _Job, exc) -> None:
        """Send ``job`` again after its worker was lost (or raise)."""
        fut = job.future
        if not _lost(fut, exc):
            raise RuntimeError(f"an evaluation failed on the cluster (not in the task): {_error_text(exc)}") from exc
        if job.tries >= self.max_resubmits:
            raise RuntimeError(f"an evaluation of {len(job.solutions)} solutions was lost with a worker "
                               f"{job.tries + 1} times; giving up (max_resubmits={self.max_resubmits})")
        job.tries += 1
        self.resubmitted += 1
        fut.release()
        self._start(job)

    def _result(self, job: _Job, value):
        """The result of a finished job, with the rows the task raised on
        marked invalid, and their errors."""
        res, raised, seconds = value
        n = len(job.solutions)
        self._seconds += float(seconds)
        self._timed += n
        if res is None:
            fields = getattr(job.task, "extra_fields", None)
            res = _empty_result(n, len(job.task.measure_ranges), fields)
        if raised:
            _set_invalid(res, [i for i, _, _ in raised])
        return res, [EvaluationError(job.solutions[i].copy(), err, tb) for i, err, tb in raised]

    def _pull(self, stream, into: dict, block=True) -> None:
        """Move the finished jobs of ``stream`` into ``into`` (job id ->
        (result, errors)): all that are ready, fetched in one ``gather``
        (one round trip for the lot, not one each), waiting for at least
        one when ``block``. A job lost with a worker is sent again."""
        futures = stream.next_batch(block=block) if (block or stream.has_ready()) else []
        done = []
        for fut in futures:
            job = self._by_key.get(fut.key)
            if job is None or job.future is not fut:
                continue  # cancelled meanwhile
            if fut.status == "finished":
                done.append(job)
                continue
            self._retry(job, fut.exception() if fut.status == "error" else None)
            stream.add(job.future)
        if not done:
            return
        try:
            # direct: straight from the workers, not through the scheduler,
            # whose time is what limits a cluster of short evaluations.
            values = self.client.gather([j.future for j in done], direct=True)
        except Exception:  # noqa: BLE001 - a result lost on its way: look at each again
            for job in done:
                if job.tries >= self.max_resubmits:
                    raise
                job.tries += 1
                stream.add(job.future)
            return
        for job, value in zip(done, values):
            self._by_key.pop(job.future.key, None)
            job.future.release()
            into[job.id] = self._result(job, value)

    def _take(self, job: _Job, got):
        res, raised = got
        self.errors.extend(raised)
        self.returned += len(job.solutions)
        return res

    # -- the stream ----------------------------------------------------------------

    def submit(self, task, solutions, *, descriptors=False) -> int:
        """Send one chunk of ``solutions`` (an (N, solution_dim) array) to
        be evaluated by ``task`` (``descriptors``: with its behaviour
        descriptors, ``task.evaluate_descriptors``). Returns the job's id,
        which :meth:`next_result` gives back with its result."""
        return self.submit_many(task, [solutions], descriptors=descriptors)[0]

    def submit_many(self, task, chunks, *, descriptors=False) -> list[int]:
        """:meth:`submit` each of ``chunks`` (arrays of solutions), all in
        one message to the scheduler; returns their ids in order."""
        xs = [_batch(task, c) for c in chunks]
        if any(len(x) == 0 for x in xs):
            raise ValueError("a submission needs at least one solution")
        jobs = self._jobs_of(task, xs, descriptors)
        if self._stream is None:
            self._stream = _as_completed()
        for job in jobs:
            self._jobs[job.id] = job
            self._stream.add(job.future)
        return [job.id for job in jobs]

    def _jobs_of(self, task, xs, descriptors) -> list[_Job]:
        jobs = []
        for x in xs:
            jobs.append(_Job(self._next_id, task, x, bool(descriptors)))
            self._next_id += 1
        self._start_all(jobs)
        self.submitted += sum(len(x) for x in xs)
        return jobs

    @property
    def pending(self) -> int:
        """Submissions of the stream whose results were not taken yet."""
        return len(self._jobs)

    def pending_solutions(self) -> list[np.ndarray]:
        """The solutions of the stream's submissions not taken yet, one
        array per submission, in submission order."""
        return [j.solutions for j in self._jobs.values()]

    def next_result(self):
        """``(job_id, solutions, result)`` of the next finished submission:
        the first to finish, or in deterministic mode the oldest (later
        ones that finish first wait). A submission lost with a worker is
        sent again meanwhile."""
        if not self._jobs:
            raise RuntimeError("nothing in flight: submit() first")
        if self.deterministic:
            want = next(iter(self._jobs))
            while want not in self._arrived:
                self._pull(self._stream, self._arrived)
        else:
            while not self._arrived:
                self._pull(self._stream, self._arrived)
            want = next(iter(self._arrived))  # the first to arrive
        job, got = self._jobs.pop(want), self._arrived.pop(want)
        return job.id, job.solutions, self._take(job, got)

    def ready(self) -> bool:
        """Can :meth:`next_result` return without waiting?"""
        if not self._jobs:
            return False
        if self._stream is not None:
            self._pull(self._stream, self._arrived, block=False)
        if self.deterministic:
            return next(iter(self._jobs)) in self._arrived
        return bool(self._arrived)

    def results(self):
        """Iterate :meth:`next_result` until nothing is in flight (a
        submission made while iterating is waited for too)."""
        while self._jobs:
            yield self.next_result()

    def cancel(self) -> list[np.ndarray]:
        """Stop the stream's submissions not taken yet; returns their
        solutions (one array each, in submission order) so that they can be
        asked again (they no longer count in :attr:`submitted`)."""
        jobs = list(self._jobs.values())
        futures = [j.future for j in jobs if j.id not in self._arrived]
        if futures:
            self.client.cancel(futures)
        for j in jobs:
            self._by_key.pop(j.future.key, None)
            self.submitted -= len(j.solutions)
        self._jobs.clear()
        self._arrived.clear()
        self._stream = None
        return [j.solutions for j in jobs]

    # -- batches -------------------------------------------------------------------

    def evaluate(self, task, solutions, *, descriptors=False) -> TaskResult:
        """The task's result of a whole batch, in order (split into
        submissions: ``chunk_size``, else about four per thread for a
        Python task, so that a slow one holds little back, and one per
        thread for a Rust task). Rows the task raised on are invalid; their
        errors go to :attr:`errors`."""
        x = _batch(task, solutions)
        n = len(x)
        if n == 0:
            return evaluate_task(task, x, descriptors=descriptors)
        if self.chunk_size is not None:
            chunk = self.chunk_size
        elif self.chunk_for(task) == 1:
            chunk = max(1, -(-n // (4 * self.slots)))
        else:
            chunk = max(1, -(-n // self.slots))
        jobs, got = [], {}
        stream = _as_completed()
        try:
            jobs = self._jobs_of(task, [x[i:i + chunk].copy() for i in range(0, n, chunk)], descriptors)
            for job in jobs:
                stream.add(job.future)
            while len(got) < len(jobs):
                self._pull(stream, got)
        except BaseException:
            left = [j.future for j in jobs if j.id not in got]
            for j in jobs:
                self._by_key.pop(j.future.key, None)
            if left:
                self.client.cancel(left)
            self.submitted -= sum(len(j.solutions) for j in jobs)
            raise
        return _concat([self._take(j, got[j.id]) for j in jobs])

    # -- the steady state ----------------------------------------------------------

    def run(self, map_elites, generations: int, *, callback=None, progress=True, checkpoint=None,
            checkpoint_every=1000):
        """Illuminate with ``map_elites`` in a steady state:
        ``generations`` x ``batch_size`` children, each made from the
        archive as it is when a slot frees, each result inserted as it
        arrives (the objective transform applied; invalid children are
        counted, not redrawn: the freed slot makes a new child anyway).

        A generation is ``batch_size`` results; ``callback(map_elites)``
        runs after each (``False`` stops the run) and ``checkpoint`` is
        saved every ``checkpoint_every`` generations and at the end. The
        children in flight when the run stops or is saved are kept
        (``map_elites``'s checkpoint holds them) and asked first by the next
        run. Returns the archive."""
        me = map_elites
        generations = int(generations)
        if generations < 0:
            raise ValueError("generations must be >= 0")
        if int(checkpoint_every) < 1:
            raise ValueError("checkpoint_every must be at least 1")
        if self._jobs:
            raise RuntimeError("this evaluator's stream is busy (cancel() it, or use another DaskEvaluator)")
        if len(me.archive) == 0:
            me.initialize()
            if len(me.archive) == 0:
                raise RuntimeError("the archive is still empty after initialisation")
        task, batch = me.task, me.batch_size
        target = generations * batch
        asked = 0
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=generations, desc="MAP-Elites (Dask)", unit="gen", leave=False, mininterval=0.25)
        held, me._in_flight = list(me._in_flight), []
        # Children made as results are taken are sent together, half the
        # in-flight pool at a time (or when the workers would otherwise run short):
        # the scheduler's time per message, not the evaluations, is what
        # limits a busy cluster of short evaluations.
        queued = []
        slots = self.slots  # asked once (a round trip to the scheduler)
        send_at = max(1, self.capacity // 2)
        done = gens = 0

        def make_children():
            nonlocal asked
            chunk = self.chunk_for(task, batch, slots=slots)
            while self.pending + len(queued) < self.capacity and asked < target:
                n = min(chunk, target - asked)
                queued.append(me._mutants(n))
                asked += n

        try:
            if held:
                self.submit_many(task, held, descriptors=me.descriptors)
                asked += sum(len(x) for x in held)
            make_children()
            stop = False
            while (self._jobs or queued) and not stop:
                if queued and (len(queued) >= send_at or self.pending <= slots):
                    self.submit_many(task, queued, descriptors=me.descriptors)
                    queued.clear()
                _, x, res = self.next_result()
                me.evaluations += len(res)
                done += len(res)
                if res.valid.any():
                    me._insert(x, res)
                while gens < min(done // batch, generations):
                    gens += 1
                    me.generation += 1
                    if bar is not None:
                        bar.update(1)
                        if gens % 16 == 0 or gens == generations:
                            st = me.archive.stats
                            best = st.obj_min if me.archive.minimize else st.obj_max
                            bar.set_postfix(coverage=f"{st.coverage:.1%}", best=f"{best:.4g}", refresh=False)
                    if checkpoint is not None and gens % int(checkpoint_every) == 0:
                        me._in_flight = self.pending_solutions() + queued
                        me.save(checkpoint)
                        me._in_flight = []
                    if callback is not None and callback(me) is False:
                        stop = True
                        break
                if not stop:
                    make_children()
        finally:
            me._in_flight = self.cancel() + queued
            if bar is not None:
                bar.close()
        if checkpoint is not None:
            me.save(checkpoint)
        return me.archive

    def __repr__(self) -> str:
        mode = "deterministic" if self.deterministic else "as completed"
        return f"DaskEvaluator({self.client.scheduler.address if self.client.scheduler else None}, {mode})"


def _batch(task, solutions) -> np.ndarray:
    x = np.array(solutions, dtype=np.float64, copy=True)
    if x.ndim != 2 or x.shape[1] != task.solution_dim:
        raise ValueError(f"solutions must be an (N, {task.solution_dim}) array, got shape {x.shape}")
    return x


def _concat(parts) -> TaskResult:
    """Chunks' results as one; a chunk whose every row raised has no
    extras of its own and gets zeros shaped like the others'."""
    keys = [p for p in parts if p.extras]
    if keys and any(not p.extras for p in parts):
        like = keys[0].extras
        parts = [p if p.extras else TaskResult(p.objective, p.measures, p.valid,
                                               {k: np.zeros((len(p), *v.shape[1:]), dtype=v.dtype)
                                                for k, v in like.items()})
                 for p in parts]
    return parts[0] if len(parts) == 1 else TaskResult.concat(parts)
