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

3. CMA-MAE (pyribs's ``tutorials/cma_mae.ipynb``): the 100-D sphere, a
   100 x 100 soft archive (learning rate 0.01, threshold_min 0) and a
   separate result archive, 15 ``EvolutionStrategyEmitter``s (sigma0 0.5,
   ``ranker="imp"``, ``selection_rule="mu"``, ``restart_rule="basic"``,
   batch 36) under a ``Scheduler``, ``--cma-mae-iterations`` iterations, on
   ``udqd.pyribs.GridArchive`` and on ribs's ``GridArchive``, the same
   emitter seeds for both: CPU and wall time, and the result archive's QD
   score and coverage. Each side runs with two sets of seeds, so the spread
   between seeds shows what "agree within seed noise" means.
4. :func:`run_pyribs_dask`, pyribs's generational loop on a Dask cluster
   (``client.map`` + ``gather`` per generation), which
   ``benches/async_eval.py`` times against udqd's steady state.

Times are CPU seconds of this process (``time.process_time``), which a
shared, loaded machine disturbs much less than wall time; batched work runs
on ``--threads`` threads (default 1, so CPU time is the work done). Wall
times are printed beside them. Prints tables with the ratios (pyribs time /
udqd time) and the load average.

    python benches/peers.py [--quick] [--repeats 3] [--generations 8192] [--threads 1]
                            [--skip-insert] [--skip-planning] [--cma-mae-iterations 1000] [--skip-cma-mae]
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


# -- 3. CMA-MAE ----------------------------------------------------------------------------------


def sphere(solutions):
    """pyribs's tutorial sphere: objective in [0, 100] (100 best), measures
    the clipped sums of each half of the genes."""
    dim = solutions.shape[1]
    shift = 5.12 * 0.4
    worst = (-5.12 - shift) ** 2 * dim
    raw = np.sum(np.square(solutions - shift), axis=1)
    objectives = (raw - worst) / (0.0 - worst) * 100
    clipped = solutions.copy()
    mask = (clipped < -5.12) | (clipped > 5.12)
    clipped[mask] = 5.12 / clipped[mask]
    measures = np.stack((clipped[:, : dim // 2].sum(1), clipped[:, dim // 2:].sum(1)), axis=1)
    return objectives, measures


def run_cma_mae(grid, iterations, seed, dim=100):
    """The tutorial's CMA-MAE on archive class ``grid``; returns CPU s,
    wall s, QD score, normalised QD score and coverage of the result archive."""
    from ribs.emitters import EvolutionStrategyEmitter

    bound = dim / 2 * 5.12
    ranges = [(-bound, bound), (-bound, bound)]
    archive = grid(solution_dim=dim, dims=(100, 100), ranges=ranges, learning_rate=0.01, threshold_min=0.0)
    result = grid(solution_dim=dim, dims=(100, 100), ranges=ranges)
    emitters = [EvolutionStrategyEmitter(archive, x0=np.zeros(dim), sigma0=0.5, ranker="imp", selection_rule="mu",
                                         restart_rule="basic", batch_size=36, seed=1000 * seed + i)
                for i in range(15)]
    scheduler = Scheduler(archive, emitters, result_archive=result)
    t0, w0 = time.process_time(), time.perf_counter()
    for _ in range(iterations):
        x = scheduler.ask()
        scheduler.tell(*sphere(x))
    st = result.stats
    return (time.process_time() - t0, time.perf_counter() - w0, float(st.qd_score), float(st.norm_qd_score),
            float(st.coverage))


def cma_mae(iterations, seeds=(0, 1)):
    import udqd.pyribs

    print(f"## CMA-MAE (pyribs's tutorial): sphere 100-D, 100 x 100, 15 emitters x 36, learning rate 0.01, "
          f"{iterations} iterations")
    print()
    print("| archive | seed | CPU s | wall s | QD score | norm. QD score | coverage |")
    print("|---|---|---|---|---|---|---|")
    rows = {"udqd": [], "pyribs": []}
    for grid in (udqd.pyribs.GridArchive, RibsGridArchive):  # warm-up: imports, first allocations
        run_cma_mae(grid, 3, 99)
    for seed in seeds:
        for name, grid in (("udqd", udqd.pyribs.GridArchive), ("pyribs", RibsGridArchive))[:: 1 if seed % 2 == 0
                                                                                           else -1]:
            r = run_cma_mae(grid, iterations, seed)
            rows[name].append(r)
            print(f"| {name} | {seed} | {r[0]:.1f} | {r[1]:.1f} | {r[2]:.0f} | {r[3]:.3f} | {r[4]:.2%} |", flush=True)
    print()
    cpu = sum(r[0] for r in rows["pyribs"]) / sum(r[0] for r in rows["udqd"])
    wall = sum(r[1] for r in rows["pyribs"]) / sum(r[1] for r in rows["udqd"])
    print(f"pyribs / udqd: CPU ×{cpu:.2f}, wall ×{wall:.2f} (the CMA-ES emitters, not the archive, take most of "
          f"the time)")
    print()


# -- 4. pyribs's Dask loop (benches/async_eval.py times it) -------------------------------------


def run_pyribs_dask(client, task, generations, *, batch_size=32, seed=0, sigma=0.05):
    """pyribs's Dask pattern (its ``examples/lunar_lander.py``) on a udqd
    task: each generation's ``scheduler.ask()`` batch goes out with
    ``client.map`` (one future per solution), ``client.gather`` waits for
    all of it, then ``scheduler.tell``; a GaussianEmitter (sigma
    ``sigma`` of each gene's range) on a 30 x 30 ribs GridArchive. Returns
    the number of evaluations (``benches/async_eval.py`` times it)."""
    lo, hi = np.asarray(task.lower_bounds), np.asarray(task.upper_bounds)
    archive = RibsGridArchive(solution_dim=task.solution_dim, dims=(30, 30), ranges=list(task.measure_ranges),
                              seed=seed)
    emitter = GaussianEmitter(archive, sigma=sigma * (hi - lo), x0=(lo + hi) / 2, bounds=list(zip(lo, hi)),
                              batch_size=batch_size, seed=seed + 1)
    scheduler = Scheduler(archive, [emitter])
    sign = -1.0 if task.minimize else 1.0  # pyribs maximises

    def evaluate_one(x):
        res = task.evaluate(x[None])
        return sign * res.objective[0], res.measures[0]

    evaluations = 0
    for _ in range(generations):
        solutions = scheduler.ask()
        results = client.gather(client.map(evaluate_one, list(solutions), pure=False))
        scheduler.tell(np.array([r[0] for r in results]), np.array([r[1] for r in results]))
        evaluations += len(solutions)
    return evaluations


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="small sizes (about half a minute)")
    p.add_argument("--repeats", type=int, default=None, help="default 3 (1 with --quick)")
    p.add_argument("--generations", type=int, default=None, help="default 8192 (512 with --quick)")
    p.add_argument("--threads", type=int, default=1, help="threads of batched work (0 = one per core)")
    p.add_argument("--skip-insert", action="store_true")
    p.add_argument("--skip-planning", action="store_true")
    p.add_argument("--cma-mae-iterations", type=int, default=None, help="default 1000 (50 with --quick)")
    p.add_argument("--skip-cma-mae", action="store_true")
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
    if not args.skip_cma_mae:
        cma_mae(args.cma_mae_iterations or (50 if args.quick else 1000))
    print(f"load average at the end: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
