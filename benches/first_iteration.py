"""Wall time of the paper's first MAP-Elites iterations (docs/design.md §5):

* path planning: 2000 valid N(0, 20^2) samples, then 8192 generations x 32
  children (invalid children redrawn), mutation 5 %;
* neurocontrol: 200 Sobol samples in [-0.3, 0.3]^92, then 2048 generations
  x 32 rollouts of 1000 steps, mutation 1 %.

Targets on a 2-core machine: under 3 s and under 30 s. Also prints the
evaluations done and the final archive's coverage.

    python benches/first_iteration.py [--task planning|control|both] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import time

import udqd
from udqd.tasks import registry


def once(name: str, seed: int):
    task = registry.make(name)
    me = udqd.MapElites(task, seed=seed)  # the task's paper settings
    gens = registry.settings(name).generations
    t0 = time.perf_counter()
    me.run(gens, progress=False)
    return time.perf_counter() - t0, me


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", choices=["planning", "control", "both"], default="both")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    names = ["planning", "control"] if args.task == "both" else [args.task]
    print(f"threads {udqd.num_threads()}, load average {os.getloadavg()[0]:.2f}")
    for name in names:
        times = []
        for r in range(args.repeats):
            dt, me = once(name, seed=r)
            times.append(dt)
            st = me.archive.stats
            print(f"  {name} seed {r}: {dt:.2f} s, {me.evaluations} evaluations, coverage {st.coverage:.1%}")
        print(f"{name}: best {min(times):.2f} s, median {sorted(times)[len(times) // 2]:.2f} s "
              f"({registry.settings(name).generations} generations x 32)")


if __name__ == "__main__":
    main()
