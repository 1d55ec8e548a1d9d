"""Time of the paper's first MAP-Elites iterations (docs/design.md §5):

* path planning: 2000 valid N(0, 20^2) samples, then 8192 generations x 32
  children (invalid children redrawn), mutation 5 %;
* neurocontrol: 200 Sobol samples in [-0.3, 0.3]^92, then 2048 generations
  x 32 rollouts of 1000 steps, mutation 1 %.

``--path`` picks how a generation runs: ``core`` (one Rust call, what
``udqd.MapElites`` does for these tasks), ``python`` (the Python loop:
ask, evaluate, redraw, tell) or ``both``, interleaved in one run (the order
alternates between repeats) so that both see the same machine load.
``--fraction`` runs that share of the generations. Prints CPU seconds of
this process and wall seconds, evaluations, coverage, and the ratio
python / core of the best CPU times.

Targets on a 2-core machine: under 3 s and under 30 s.

    python benches/first_iteration.py [--task planning|control|both] [--path core|python|both]
                                      [--repeats 3] [--fraction 1.0] [--threads 0]
"""

from __future__ import annotations

import argparse
import os
import time

from scipy.stats import qmc  # noqa: F401  imported here, not inside the first timed run

import udqd
from udqd.tasks import registry


def once(name: str, seed: int, use_core: bool, generations: int):
    task = registry.make(name)
    me = udqd.MapElites(task, seed=seed)  # the task's paper settings
    me._use_core = use_core
    t0, w0 = time.process_time(), time.perf_counter()
    me.run(generations, progress=False)
    return time.process_time() - t0, time.perf_counter() - w0, me


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", choices=["planning", "control", "both"], default="both")
    ap.add_argument("--path", choices=["core", "python", "both"], default="core")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fraction", type=float, default=1.0, help="share of the paper's generations to run")
    ap.add_argument("--threads", type=int, default=0, help="threads of batched work (0 = one per core)")
    args = ap.parse_args()
    udqd.set_num_threads(args.threads)
    names = ["planning", "control"] if args.task == "both" else [args.task]
    paths = ["core", "python"] if args.path == "both" else [args.path]
    print(f"threads {udqd.num_threads()}, load average {os.getloadavg()[0]:.2f}")
    for name in names:
        gens = max(1, round(registry.settings(name).generations * args.fraction))
        best = {}
        for r in range(args.repeats):
            for path in (paths if r % 2 == 0 else paths[::-1]):
                cpu, wall, me = once(name, r, path == "core", gens)
                best[path] = min(best.get(path, cpu), cpu)
                st = me.archive.stats
                print(f"  {name} {path} seed {r}: {cpu:.2f} s CPU, {wall:.2f} s wall, {me.evaluations} evaluations, "
                      f"coverage {st.coverage:.1%}, load {os.getloadavg()[0]:.2f}", flush=True)
        for path in paths:
            print(f"{name} {path}: best {best[path]:.2f} s CPU ({gens} generations x 32)")
        if len(paths) == 2:
            print(f"{name}: python / core = ×{best['python'] / best['core']:.2f}")


if __name__ == "__main__":
    main()
