"""udqd against pyribs (``ribs``), in ONE run, interleaved (so both see the
same machine load):

1. archive insertion: the same random stream (normal solutions and
   objectives, uniform measures in [0, 1]^2) into a 30 x 30 udqd.GridArchive
   and a 30 x 30 ribs GridArchive, in batches of 1, 32, 1 000 and 10 000
   solutions of 14 and of 92 genes; µs per solution, best of the repeats.
2. the path-planning first iteration (docs/design.md §5: 2000 valid
   N(0, 20^2) samples, then ``--generations`` generations of 32 valid
   children, mutation sigma 5 % of the range, invalid children redrawn):

   * ``udqd``: ``udqd.MapElites`` (a generation is one Rust call);
   * ``udqd-python``: the same with the Python generation loop
     (``MapElites._use_core = False``: ask, evaluate, redraw, tell);
   * ``pyribs``: the loop a pyribs user writes around udqd's evaluate: a
     ribs GridArchive (with the exits/escaped extras, objective = -length),
     a GaussianEmitter (sigma 20, bounds ±200, batch 32) and a Scheduler;
     invalid children are redrawn in place in the scheduler's batch, each
     round evaluating ``ceil(1.1 · invalid / valid rate)`` candidates from
     repeated ``emitter.ask()`` calls (the same sizing as udqd's), then
     ``scheduler.tell``.

Times are CPU seconds of this process (``time.process_time``), which a
shared, loaded machine disturbs much less than wall time; batched work runs
on ``--threads`` threads (default 1, so CPU time is the work done). Wall
times are printed beside them. Prints tables with the ratios (pyribs time /
udqd time) and the load average.

    python benches/peers.py [--quick] [--repeats 3] [--generations 8192] [--threads 1]
                            [--skip-insert] [--skip-planning]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from scipy.stats import qmc  # noqa: F401  imported here, not inside the first timed run

import udqd
from udqd.tasks import PathPlanning

try:
    import ribs
    from ribs.archives import GridArchive as RibsGridArchive
    from ribs.emitters import GaussianEmitter
    from ribs.schedulers import Scheduler
except ImportError:  # pragma: no cover
    ribs = None


# -- 1. archive insertion ---------------------------------------------------------------------


def _stream(total, batch, dim, seed):
    rng = np.random.default_rng(seed)
    return [(rng.normal(size=(batch, dim)), rng.normal(size=batch), rng.uniform(size=(batch, 2)))
            for _ in range(max(1, total // batch))]


def _fill(make, batches):
    a = make()
    t0 = time.process_time()
    for s, o, m in batches:
        a.add(s, o, m)
    return time.process_time() - t0, a


def insertion(repeats, quick):
    print("## archive insertion (30 x 30, maximise), µs per solution, best of", repeats)
    print()
    print("| genes | batch | udqd | pyribs | pyribs / udqd |")
    print("|---|---|---|---|---|")
    for dim in (14, 92):
        for batch in (1, 32, 1_000, 10_000):
            total = {1: 3_000, 32: 20_000, 1_000: 100_000, 10_000: 200_000}[batch]
            if quick:
                total = max(batch, total // 10)
            batches = _stream(total, batch, dim, seed=batch + dim)
            n = len(batches) * batch
            makers = {
                "udqd": lambda: udqd.GridArchive(dim, (30, 30), ((0.0, 1.0), (0.0, 1.0))),
                "pyribs": lambda: RibsGridArchive(solution_dim=dim, dims=(30, 30), ranges=[(0, 1), (0, 1)]),
            }
            best = {k: float("inf") for k in makers}
            elites = {}
            for r in range(repeats):
                order = list(makers) if r % 2 == 0 else list(makers)[::-1]
                for k in order:
                    dt, a = _fill(makers[k], batches)
                    best[k] = min(best[k], dt)
                    elites[k] = len(a)
            assert elites["udqd"] == elites["pyribs"], elites  # same stream, same cells filled
            u, p = (best[k] / n * 1e6 for k in ("udqd", "pyribs"))
            print(f"| {dim} | {batch} | {u:.3f} | {p:.3f} | ×{p / u:.1f} |", flush=True)
    print()


# -- 2. the planning first iteration ----------------------------------------------------------


def _initial(task, rng, n_init=2000):
    """2000 valid N(0, 20^2) samples, clipped (as udqd's ``init="normal"``)."""
    found = []
    while sum(len(f) for f in found) < n_init:
        x = np.clip(rng.normal(0.0, 20.0, (2 * n_init, task.solution_dim)), task.lower_bounds, task.upper_bounds)
        found.append(x[task.evaluate(x).valid])
    return np.concatenate(found)[:n_init]


def run_udqd(task, generations, seed, use_core):
    me = udqd.MapElites(task, seed=seed)
    me._use_core = use_core
    t0, w0 = time.process_time(), time.perf_counter()
    me.run(generations, progress=False)
    return time.process_time() - t0, time.perf_counter() - w0, me.archive.stats.coverage


def run_pyribs(task, generations, seed, max_redraws=100):
    t0, w0 = time.process_time(), time.perf_counter()
    rng = np.random.default_rng(seed)
    archive = RibsGridArchive(solution_dim=task.solution_dim, dims=(30, 30), ranges=[(0, 1), (0, 1)],
                              extra_fields={"exits": ((3,), np.int64), "escaped": ((), np.bool_)}, seed=seed)
    x0 = _initial(task, rng)
    res = task.evaluate(x0)
    archive.add(x0, -res.objective, res.measures, exits=res.exits, escaped=res.escaped)
    bound = float(task.upper_bounds[0])
    emitter = GaussianEmitter(archive, sigma=0.05 * 2 * bound, bounds=[(-bound, bound)] * task.solution_dim,
                              batch_size=32, seed=seed + 1, initial_solutions=x0[:32])
    scheduler = Scheduler(archive, [emitter])
    rate = 1.0
    for _ in range(generations):
        x = scheduler.ask()
        res = task.evaluate(x)
        obj, meas, exits, esc, valid = -res.objective, res.measures, res.exits, res.escaped, res.valid
        rounds = 0
        while not valid.all() and rounds < max_redraws:
            bad = np.flatnonzero(~valid)
            m = int(np.ceil(1.1 * len(bad) / max(rate, 0.01)))
            cand = np.concatenate([emitter.ask() for _ in range(-(-m // 32))])
            sub = task.evaluate(cand)
            rate = 0.9 * rate + 0.1 * float(sub.valid.mean())
            ok = np.flatnonzero(sub.valid)[: len(bad)]
            fill = bad[: len(ok)]
            x[fill] = cand[ok]  # the scheduler's own batch, filled in place
            obj[fill], meas[fill], exits[fill], esc[fill], valid[fill] = (
                -sub.objective[ok], sub.measures[ok], sub.exits[ok], sub.escaped[ok], True)
            rounds += 1
        if not valid.all():
            raise RuntimeError("invalid children left after the redraws")
        scheduler.tell(obj, meas, exits=exits, escaped=esc)
    return time.process_time() - t0, time.perf_counter() - w0, archive.stats.coverage


def planning(repeats, generations):
    task = PathPlanning()
    print(f"## planning first iteration: 2000 initial samples + {generations} generations x 32, "
          f"best of {repeats} (interleaved)")
    print()
    runners = {
        "udqd": lambda s: run_udqd(task, generations, s, True),
        "udqd-python": lambda s: run_udqd(task, generations, s, False),
        "pyribs": lambda s: run_pyribs(task, generations, s),
    }
    times = {k: [] for k in runners}
    walls = {k: [] for k in runners}
    cov = {k: [] for k in runners}
    for r in range(repeats):
        names = list(runners)
        names = names[r % len(names):] + names[: r % len(names)]  # rotate the order
        for k in names:
            dt, wall, c = runners[k](r)
            times[k].append(dt)
            walls[k].append(wall)
            cov[k].append(c)
            print(f"  repeat {r} {k}: {dt:.2f} s CPU, {wall:.2f} s wall, coverage {c:.1%}, "
                  f"load {os.getloadavg()[0]:.2f}", flush=True)
    print()
    print("| loop | best CPU s | median CPU s | best wall s | coverage | pyribs / this (CPU) |")
    print("|---|---|---|---|---|---|")
    pb = min(times["pyribs"])
    for k in runners:
        b, med = min(times[k]), sorted(times[k])[len(times[k]) // 2]
        print(f"| {k} | {b:.2f} | {med:.2f} | {min(walls[k]):.2f} | {np.mean(cov[k]):.1%} | ×{pb / b:.1f} |")
    print()
    print(f"udqd-python / udqd: ×{min(times['udqd-python']) / min(times['udqd']):.2f}")
    print()


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="small sizes (about half a minute)")
    p.add_argument("--repeats", type=int, default=None, help="default 3 (1 with --quick)")
    p.add_argument("--generations", type=int, default=None, help="default 8192 (512 with --quick)")
    p.add_argument("--threads", type=int, default=1, help="threads of batched work (0 = one per core)")
    p.add_argument("--skip-insert", action="store_true")
    p.add_argument("--skip-planning", action="store_true")
    args = p.parse_args()
    if ribs is None:
        raise SystemExit("pyribs is not installed (pip install ribs)")
    udqd.set_num_threads(args.threads)
    repeats = args.repeats or (1 if args.quick else 3)
    generations = args.generations or (512 if args.quick else 8192)
    print(f"# udqd {udqd.__version__} vs pyribs {ribs.__version__}; {platform.machine()}, "
          f"python {platform.python_version()}, numpy {np.__version__}; threads {udqd.num_threads()}, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    print()
    if not args.skip_insert:
        insertion(max(repeats, 2) if not args.quick else 2, args.quick)
    if not args.skip_planning:
        planning(repeats, generations)
    print(f"load average at the end: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
