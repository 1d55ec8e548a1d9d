"""Benchmark of a behaviour-space decision against a genome-space one: the
cost of the model fit as a ratio to the genome one, and the drift of a
32-candidate batch (one generation's children, as the session scores them).

On real archives of both maze tasks (a short first iteration at the
paper's settings), for each space: the t-SNE map and the two GP fits
(seconds), and the drift of a 32-candidate batch (µs; in behaviour space
from the candidates' descriptors, as the session scores them at
insertion). For control also the cost of asking for descriptors: a
32-genome evaluation with and without them.

Run: ``PYTHONPATH=python python benches/behaviour.py [--quick]``.
Wall-clock times; on a shared machine report the load next to them.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import udqd
from _timing import per_call_us
from udqd.tasks.base import DESCRIPTOR_FIELD
from udqd.udhm import Decision, ProjectionModel, project


def archive_of(task, generations: int, seed: int = 0):
    me = udqd.MapElites(task, seed=seed)
    me.run(generations, progress=False)
    sol = me.archive.data("dict", fields="solution")
    return sol, task.evaluate_descriptors(sol).extras[DESCRIPTOR_FIELD]


def bench_task(name: str, task, generations: int, number: int) -> None:
    t0 = time.perf_counter()
    sol, desc = archive_of(task, generations)
    print(f"\n{name}: {len(sol)} elites after {generations} generations ({time.perf_counter() - t0:.1f} s)")
    mask = task.evaluate(sol).exits[:, 0] == 1  # the simulated user: ring-1 exit 1
    if not mask.any() or mask.all():
        mask = np.arange(len(sol)) % 2 == 0
    rng = np.random.default_rng(1)
    idx = rng.choice(len(sol), 32)
    sigma = task.settings.mutation_rate * (task.upper_bounds - task.lower_bounds)
    cand = np.clip(sol[idx] + sigma * rng.standard_normal((32, task.solution_dim)), task.lower_bounds, task.upper_bounds)
    cand_desc = task.evaluate_descriptors(cand).extras[DESCRIPTOR_FIELD]
    for space, x, cx in (("genome", sol, None), ("behaviour", desc, cand_desc)):
        t0 = time.perf_counter()
        coords = project(x, seed=0)
        t1 = time.perf_counter()
        model = ProjectionModel.fit(x, coords, seed=0)
        t2 = time.perf_counter()
        dec = Decision(model=model, coords=coords, genomes=sol, selected=mask, space=space,
                       descriptors=desc if space == "behaviour" else None)
        dec.drift(cand, descriptors=cx)  # warm the Rust model
        wall, _, cpu = per_call_us(lambda: dec.drift(cand, descriptors=cx), number)
        print(f"  {space:9s} ({x.shape[1]:2d} dims): t-SNE {t1 - t0:5.2f} s, GP fits {t2 - t1:5.2f} s, "
              f"drift of 32 candidates {wall:6.1f} µs wall, {cpu:6.1f} µs CPU (best of 7)")


def bench_descriptor_cost(number: int) -> None:
    task = udqd.tasks.Neurocontrol()
    g = np.random.default_rng(0).uniform(-1, 1, (32, 92))
    task.evaluate(g), task.evaluate_descriptors(g)
    plain = per_call_us(lambda: task.evaluate(g), number)
    desc = per_call_us(lambda: task.evaluate_descriptors(g), number)
    print(f"\ncontrol, 32 genomes x 1000 steps: evaluate {plain[0] / 1e3:.2f} ms wall ({plain[2] / 1e3:.2f} CPU), "
          f"evaluate_descriptors {desc[0] / 1e3:.2f} ms wall ({desc[2] / 1e3:.2f} CPU)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smaller archives, fewer repetitions")
    args = ap.parse_args()
    udqd.set_num_threads(1)
    print(f"load average {os.getloadavg()[0]:.1f}; Rust on 1 thread, BLAS on 1 thread")
    n = 50 if args.quick else 500
    bench_task("planning", udqd.tasks.PathPlanning(), 300 if args.quick else 3000, n)
    bench_task("control", udqd.tasks.Neurocontrol(), 60 if args.quick else 600, n)
    bench_descriptor_cost(3 if args.quick else 20)


if __name__ == "__main__":
    main()
