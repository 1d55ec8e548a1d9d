"""The experiment runner on Dask (``dask.distributed``).

Every run is a task; so are the first iterations, the similarity maps
with T̂, the fitted models and the baseline's continuations, each
submitted once and shared by the runs that need them (a run's
:attr:`~RunSpec.first_key`, :attr:`~RunSpec.projection_key`,
:attr:`~RunSpec.model_key` and :attr:`~RunSpec.continuation_key`: no
selection enters the map and T̂, so the exits share them; the baseline
neither penalises nor seeds, so its three exits score one continuation). Finished runs go
to the :class:`~udqd.experiments.store.RunStore` as they finish; runs whose
key is already there are not submitted again.

:func:`connect` gives a client: a ``LocalCluster`` with one single-threaded
worker process per core by default, or an existing scheduler's address
(``tcp://host:port``) — the same code path either way. Every worker runs
Rust on one thread and BLAS on one thread (:class:`SingleThreaded`), so
``n`` workers use ``n`` cores and no more; a local cluster's workers run
OpenBLAS's AVX2 kernels (:mod:`udqd.experiments.blas`).
"""

from __future__ import annotations

import logging
import os
import sys
from collections import Counter

try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # the `experiments` extra is not installed: connect() says so
    WorkerPlugin = object

from . import blas
from .runs import RunSpec, continue_exit_free, continue_run, fit_projection, fit_selection, first_iteration

#: Seconds to wait for a scheduler before giving up (a clear error, not a hang).
CONNECT_TIMEOUT = 5.0


class SingleThreaded(WorkerPlugin):
    """Worker initialiser: one Rust thread (``udqd.set_num_threads(1)``) and
    one BLAS/OpenMP thread (threadpoolctl; LocalCluster's nannies also set
    ``OMP_NUM_THREADS=1`` etc. before the worker starts)."""

    name = "udqd-single-threaded"

    def setup(self, worker):
        from threadpoolctl import threadpool_limits

        import udqd

        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[var] = "1"
        self._limits = threadpool_limits(1)  # kept: the limits hold while it lives
        udqd.set_num_threads(1)


def cores() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def connect(scheduler: str | None = None, workers: int | None = None, *, timeout: float | None = None,
            quiet: bool = False, native_blas: bool = False):
    """A Dask client: on ``scheduler`` (an address such as
    ``tcp://host:8786``) or on a new ``LocalCluster`` of ``workers``
    single-threaded worker processes (default: one per core). Prints the
    dashboard link. Raises ``ValueError`` when the scheduler cannot be
    reached within ``timeout`` seconds (default :data:`CONNECT_TIMEOUT`). Close it with ``client.close()``
    (a local cluster closes with it).

    A local cluster's workers run OpenBLAS's AVX2 kernels on any x86-64
    CPU that has them (:func:`udqd.experiments.blas.worker_env`), so that
    the selection model's numbers agree between machines; ``native_blas``
    lets OpenBLAS pick this CPU's own. An existing scheduler's workers keep
    whatever their machines were started with (each run records it)."""
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise RuntimeError("the experiments need Dask: pip install 'udqd[experiments]'") from None

    timeout = CONNECT_TIMEOUT if timeout is None else float(timeout)
    env = {}
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ValueError(f"cannot reach the Dask scheduler at {scheduler} within {timeout:g} s ({exc})") from None
    else:
        n = cores() if workers is None else int(workers)
        if n < 1:
            raise ValueError(f"workers must be 1 or more, got {workers!r}")
        env = blas.worker_env(native_blas)
        # Set before each worker process is spawned (a Nanny's `env` is set
        # after the worker's imports, too late for OpenBLAS). The Nanny writes
        # them into this process's environment, which is put back afterwards
        # (a worker the Nanny restarts gets them again).
        saved = {k: os.environ.get(k) for k in env}
        try:
            with dask.config.set({f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in env.items()}):
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                                       silence_logs=logging.ERROR)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        client = Client(cluster)
        client._udqd_cluster = cluster  # closed by close()
    client.register_plugin(SingleThreaded())
    if not quiet:
        kernels = f" (OpenBLAS kernels {env['OPENBLAS_CORETYPE']})" if env else ""
        where = scheduler or f"a local cluster of {len(client.scheduler_info()['workers'])} workers{kernels}"
        print(f"Dask: {where}; dashboard {client.dashboard_link}", file=sys.stderr)
    return client


def close(client):
    """Close a client from :func:`connect` (and its local cluster)."""
    cluster = getattr(client, "_udqd_cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()


def run(specs, store, client, *, progress=True, desc="runs") -> int:
    """Run every :class:`RunSpec` and :class:`~udqd.experiments.jobs.Job`
    of ``specs`` whose rows are not in ``store`` (:func:`run_specs`,
    :func:`run_jobs`); returns the rows added."""
    from .jobs import Job

    runs = [s for s in specs if not isinstance(s, Job)]
    jobs = [s for s in specs if isinstance(s, Job)]
    n = run_specs(runs, store, client, progress=progress, desc=desc) if runs else 0
    return n + (run_jobs(jobs, store, client, progress=progress, desc=desc) if jobs else 0)


def run_jobs(jobs, store, client, *, progress=True, desc="jobs") -> int:
    """Run every job with a row missing from ``store`` on ``client``; a
    job's rows are added to the store when it finishes. The first
    iterations, and their similarity maps with T̂, are submitted once and
    shared by the jobs that continue them. Returns the rows added; a failed
    job does not stop the others, and afterwards a ``RuntimeError`` names
    how many failed and the first error."""
    from distributed import as_completed
    from tqdm.auto import tqdm

    from .jobs import Job, run_job

    done = store.done_keys()
    todo, seen = [], set()
    for j in jobs:
        if not isinstance(j, Job):
            raise TypeError(f"jobs must be Job, got {type(j).__name__}")
        if not set(j.row_keys) <= done and j.key not in seen:
            seen.add(j.key)
            todo.append(j)
    if not todo:
        return 0
    todo.sort(key=lambda j: (j.task, j.replicate, j.exit))
    firsts, projections, futures = {}, {}, []
    for j in todo:
        if j.first_key not in firsts:
            firsts[j.first_key] = client.submit(first_iteration, j.task, j.replicate, j.generations, j.seed,
                                                j.descriptor, j.children,
                                                key=f"first-{j.task}-r{j.replicate}-{j.first_key}")
        if j.projection_key not in projections:
            projections[j.projection_key] = client.submit(
                fit_projection, j.task, j.replicate, firsts[j.first_key], j.space, j.descriptor,
                key=f"projection-{j.task}-r{j.replicate}-{j.projection_key}")
        futures.append(client.submit(run_job, j, firsts[j.first_key], projections[j.projection_key],
                                     key=f"{j.experiment}-{j.task}-r{j.replicate}-e{j.exit}-{j.variant}-{j.key}"))
    bar = tqdm(total=len(todo), desc=desc, unit="job", disable=not progress, smoothing=0.1)
    failed, n = [], 0
    try:
        for fut in as_completed(futures):
            if fut.status == "error":
                failed.append((fut.key, fut.exception()))
            else:
                rows = [r for r in fut.result() if r["run_key"] not in done]
                store.extend(rows)
                n += len(rows)
            fut.release()
            bar.update(1)
    finally:
        bar.close()
        for f in futures + list(firsts.values()) + list(projections.values()):
            f.cancel()
    if failed:
        key, exc = failed[0]
        raise RuntimeError(f"{len(failed)} of {len(todo)} jobs failed; the first ({key}): {exc!r}")
    return n


def run_specs(specs, store, client, *, progress=True, desc="runs") -> int:
    """Run every spec whose key is not in ``store`` on ``client``; each
    finished run is added to the store as it finishes. Returns the number
    of runs done now. A failed run does not stop the others; afterwards a
    ``RuntimeError`` names how many failed and the first error."""
    from distributed import as_completed
    from tqdm.auto import tqdm

    done = store.done_keys()
    todo, seen = [], set()
    for s in specs:
        if not isinstance(s, RunSpec):
            raise TypeError(f"specs must be RunSpec, got {type(s).__name__}")
        if s.key not in done and s.key not in seen:
            seen.add(s.key)
            todo.append(s)
    if not todo:
        return 0
    # Runs of one first iteration together: a replicate's runs finish before
    # the next replicate's first iteration is needed.
    todo.sort(key=lambda s: (s.task, s.replicate, s.exit))
    firsts, projections, fits, shared, futures = {}, {}, {}, {}, []
    sharers = Counter(s.continuation_key for s in todo)
    models_per_projection = Counter(k for k, _ in {(s.projection_key, s.model_key) for s in todo})
    for s in todo:
        if s.first_key not in firsts:
            firsts[s.first_key] = client.submit(first_iteration, s.task, s.replicate, s.generations, s.seed,
                                                s.descriptor, s.children,
                                                key=f"first-{s.task}-r{s.replicate}-{s.first_key}")
        if s.projection_key not in projections:
            projections[s.projection_key] = client.submit(
                fit_projection, s.task, s.replicate, firsts[s.first_key], s.space, s.descriptor,
                key=f"projection-{s.task}-r{s.replicate}-{s.projection_key}")
        if s.model_key not in fits:
            fits[s.model_key] = client.submit(fit_selection, s.task, s.replicate, firsts[s.first_key], s.exit,
                                              s.space, s.descriptor, projections[s.projection_key],
                                              models_per_projection[s.projection_key],
                                              key=f"fit-{s.task}-r{s.replicate}-e{s.exit}-{s.model_key}")
        continued = None
        if s.exit_free:  # the baseline: one continuation, scored per exit
            if s.continuation_key not in shared:
                shared[s.continuation_key] = client.submit(
                    continue_exit_free, s, firsts[s.first_key],
                    key=f"continue-{s.task}-r{s.replicate}-{s.variant}-{s.continuation_key}")
            continued = shared[s.continuation_key]
        futures.append(client.submit(continue_run, s, firsts[s.first_key], fits[s.model_key], continued,
                                     sharers[s.continuation_key],
                                     key=f"run-{s.task}-r{s.replicate}-e{s.exit}-{s.variant}-{s.key}"))
    bar = tqdm(total=len(todo), desc=desc, unit="run", disable=not progress, smoothing=0.1)
    failed = []
    n = 0
    try:
        for fut in as_completed(futures):
            if fut.status == "error":
                failed.append((fut.key, fut.exception()))
            else:
                store.add(fut.result())
                n += 1
            fut.release()
            bar.update(1)
    finally:
        bar.close()
        for f in futures:
            f.cancel()
        for f in list(firsts.values()) + list(projections.values()) + list(fits.values()) + list(shared.values()):
            f.cancel()
    if failed:
        key, exc = failed[0]
        raise RuntimeError(f"{len(failed)} of {len(todo)} runs failed; the first ({key}): {exc!r}")
    return n
