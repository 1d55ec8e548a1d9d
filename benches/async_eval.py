"""Asynchronous evaluation on Dask against the generational loop, in ONE
run, interleaved (so all loops see the same machine load).

Setup: a ``LocalCluster`` of worker processes (``--slots 8`` = 4 workers x
2 threads; sleeping tasks need no CPU, so this fits 2 cores), a batch of
32, and a ``FunctionTask`` (4 genes, the sphere) whose evaluation sleeps a
log-normal time per solution (median 50 ms, sigma 1; drawn from the
solution's bytes, so a solution always takes the same time). Loops:

* ``udqd-async``: ``MapElites(..., evaluator=DaskEvaluator(client)).run``,
  the steady state (a new child each time a result returns);
* ``udqd-async-det``: the same with ``deterministic=True`` (results taken
  in submission order);
* ``udqd-async-chunk4``: the steady state with 4 solutions per submission
  (a quarter of the scheduler's work per evaluation);
* ``udqd-generational``: ``MapElites.step`` on the same evaluator (a
  generation's batch out, all of it back, then insertion);
* ``pyribs``: pyribs's own Dask pattern (``examples/lunar_lander.py``):
  ``scheduler.ask()``, ``client.map`` one future per solution,
  ``client.gather``, ``scheduler.tell`` (``benches/peers.py``,
  :func:`run_pyribs_dask`).

Each loop runs ``--generations`` generations of 32 after its initial
samples (not timed). Reported: evaluations per second (wall), the workers'
busy fraction (the compute time Dask's task stream records, over slots x
wall time), and the gain over ``pyribs``. Beside them, the ideal gain of a
simulation of list scheduling (each job to the first free slot) with the
same log-normal times: the generational loop waits for each generation's
makespan, the steady state's slots never wait.

    python benches/async_eval.py [--slots 8 16] [--generations 30] [--repeats 2] [--quick]
"""

from __future__ import annotations

import argparse
import hashlib
import logging
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import udqd  # noqa: E402
from udqd.tasks import FunctionTask  # noqa: E402

MEDIAN_S, SIGMA, BATCH, DIM = 0.05, 1.0, 32, 4


def sleep_time(x: np.ndarray) -> float:
    """The log-normal evaluation time of one solution (from its bytes)."""
    seed = int.from_bytes(hashlib.blake2b(np.ascontiguousarray(x).tobytes(), digest_size=8).digest(), "little")
    return float(MEDIAN_S * np.exp(SIGMA * np.random.default_rng(seed).standard_normal()))


def slow_sphere(x):
    time.sleep(sum(sleep_time(row) for row in x))
    return np.sum(x ** 2, 1), (np.clip(x[:, :2], -1, 1) + 1) / 2


def make_task():
    return FunctionTask(slow_sphere, DIM, -1, 1, measure_ranges=((0, 1), (0, 1)))


# -- the ideal: a simulation of list scheduling -----------------------------------


def list_schedule(times, slots) -> float:
    """Makespan of jobs taken in order, each by the first free slot."""
    free = np.zeros(slots)
    for t in times:
        i = int(np.argmin(free))
        free[i] += t
    return float(free.max())


def ideal_gain(slots, batch=BATCH, generations=2000, seed=0) -> float:
    """Generational time (sum of each generation's makespan) over
    steady-state time (the makespan of all the jobs in one stream)."""
    rng = np.random.default_rng(seed)
    times = MEDIAN_S * np.exp(SIGMA * rng.standard_normal((generations, batch)))
    generational = sum(list_schedule(g, slots) for g in times)
    return generational / list_schedule(times.ravel(), slots)


# -- the loops ----------------------------------------------------------------------


def busy_seconds(stream) -> float:
    return sum(s["stop"] - s["start"] for rec in stream for s in rec.get("startstops", ())
               if s.get("action") == "compute")


def timed(client, fn):
    from distributed import get_task_stream

    with get_task_stream(client) as ts:
        w0 = time.perf_counter()
        evaluations = fn()
        wall = time.perf_counter() - w0
    return evaluations, wall, busy_seconds(ts.data)


def udqd_loop(client, generations, *, steady=True, deterministic=False, chunk_size=None, seed=0):
    ev = udqd.DaskEvaluator(client, deterministic=deterministic, chunk_size=chunk_size)
    me = udqd.MapElites(make_task(), batch_size=BATCH, n_init=BATCH, init="uniform", evaluator=ev, seed=seed)
    me.initialize()

    def go():
        before = me.evaluations
        if steady:
            me.run(generations, progress=False)
        else:
            for _ in range(generations):
                me.step()
        return me.evaluations - before

    return timed(client, go)


def pyribs_loop(client, generations, seed=0):
    from peers import run_pyribs_dask

    task = make_task()
    return timed(client, lambda: run_pyribs_dask(client, task, generations, batch_size=BATCH, seed=seed))


LOOPS = {
    "udqd-async": lambda c, g, s: udqd_loop(c, g, seed=s),
    "udqd-async-det": lambda c, g, s: udqd_loop(c, g, deterministic=True, seed=s),
    "udqd-async-chunk4": lambda c, g, s: udqd_loop(c, g, chunk_size=4, seed=s),
    "udqd-generational": lambda c, g, s: udqd_loop(c, g, steady=False, seed=s),
    "pyribs": lambda c, g, s: pyribs_loop(c, g, seed=s),
}


def cluster_of(slots):
    from distributed import Client, LocalCluster

    threads = 2 if slots <= 8 else 4
    workers = max(1, slots // threads)
    cluster = LocalCluster(n_workers=workers, threads_per_worker=threads, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster)
    client.wait_for_workers(workers)
    return cluster, client, f"{workers} workers x {threads} threads"


def bench(slots, generations, repeats):
    cluster, client, shape = cluster_of(slots)
    try:
        # Warm-up: the workers import udqd and take the task once.
        udqd.DaskEvaluator(client).evaluate(make_task(), np.zeros((2 * slots, DIM)) + 0.5)
        rows = {k: [] for k in LOOPS}
        names = list(LOOPS)
        for r in range(repeats):
            # Each repeat in another order, so that a load that changes over the run does not favour a loop.
            for name in names[r % len(names):] + names[:r % len(names)]:
                n, wall, busy = LOOPS[name](client, generations, r)
                rows[name].append((n, wall, busy))
                print(f"  [{slots} slots, repeat {r}] {name}: {n} evaluations in {wall:.2f} s "
                      f"({n / wall:.1f}/s, busy {busy / (slots * wall):.0%})", flush=True)
    finally:
        client.close()
        cluster.close()
    return shape, rows


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--slots", type=int, nargs="+", default=[8, 16])
    p.add_argument("--generations", type=int, default=30)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--quick", action="store_true", help="8 slots, 6 generations, 1 repeat")
    a = p.parse_args()
    if a.quick:
        a.slots, a.generations, a.repeats = [8], 6, 1
    print(f"# async evaluation: batch {BATCH}, log-normal sleep (median {MEDIAN_S * 1000:.0f} ms, sigma {SIGMA:g}), "
          f"{a.generations} generations x {a.repeats} repeats; load average {os.getloadavg()[0]:.1f}")
    print("\n## ideal gain (list scheduling, 2000 generations)")
    for s in sorted({2, *a.slots}):
        print(f"  {s:2d} slots: x{ideal_gain(s):.2f}")
    results = {}
    for s in a.slots:
        results[s] = bench(s, a.generations, a.repeats)
    print(f"\n## measured (load average now {os.getloadavg()[0]:.1f})\n")
    print("| slots | loop | evaluations/s | busy fraction | gain over pyribs | ideal gain |")
    print("|---|---|---:|---:|---:|---:|")
    for s, (shape, rows) in results.items():
        rate = {k: sum(n for n, _, _ in v) / sum(w for _, w, _ in v) for k, v in rows.items()}
        busy = {k: sum(b for _, _, b in v) / (s * sum(w for _, w, _ in v)) for k, v in rows.items()}
        for k in LOOPS:
            ideal = f"x{ideal_gain(s):.2f}" if k == "udqd-async" else ""
            print(f"| {s} ({shape}) | {k} | {rate[k]:.1f} | {busy[k]:.0%} | x{rate[k] / rate['pyribs']:.2f} | {ideal} |")


if __name__ == "__main__":
    main()
