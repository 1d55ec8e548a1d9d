"""The airfoil task's speed against its peers, and NeuralFoil against XFOIL.

    python benches/airfoil.py [--shapes 10000] [--own 1000] [--out udqd-out/airfoil-bench]
                              [--parts neuralfoil xfoil agreement]

Speed, each side by side in this one run (wall and CPU time; on a shared
machine CPU time is the fairer figure):

- ``neuralfoil``: udqd's batched evaluation of ``--shapes`` valid shapes
  (PARSEC, geometry, one network call, fitness), stage by stage, against
  NeuralFoil's own ``get_aero_from_coordinates`` on the same coordinates
  (timed on the first ``--own`` of them, per shape).
- ``xfoil``: shapes/s of udqd's child processes on 2 cores and in a plain
  loop on 1, against AeroSandbox's ``asb.XFoil`` two at a time on the same
  shapes (with the same floating-point shim preloaded).
- ``agreement``: the first iteration's wall time (the task's settings) on 2
  cores; then NeuralFoil against XFOIL on 100 random valid shapes and on
  that iteration's final archive: XFOIL's convergence rate, the failed
  shapes and why, Spearman's ρ of cD and of the objective over the
  converged shapes, the median relative difference of cD and cL; the plots
  docs/airfoil-agreement.png and docs/airfoil-shapes.png.

Numbers merge into OUT/airfoil-bench.json and are printed.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

import udqd
from udqd._io import atomic_write_text
from udqd.tasks.airfoil import Airfoil, drag_fitness, parsec
from udqd.tasks.airfoil import neuralfoil as nf
from udqd.tasks.airfoil import xfoil as xf

ROOT = Path(__file__).resolve().parents[1]
PARTS = ("neuralfoil", "xfoil", "agreement")


def valid_genes(task, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    while sum(len(o) for o in out) < n:
        g = rng.uniform(0, 1, (2 * n, task.solution_dim))
        out.append(g[task.geometry(g)[3]])
    return np.vstack(out)[:n]


class Clock:
    """Wall and CPU time (all threads of this process) since it was made:
    on a shared machine CPU time is what a step costs, wall time what it took."""

    def __init__(self):
        self.wall, self.cpu = time.perf_counter(), time.process_time()

    def lap(self) -> tuple[float, float]:
        w, c = time.perf_counter(), time.process_time()
        out = (w - self.wall, c - self.cpu)
        self.wall, self.cpu = w, c
        return out


def neuralfoil_speed(task, genes, own, repeat=3):
    """udqd's batched evaluation of ``genes``, stage by stage within each
    repetition (so that every stage sees the same load), against
    NeuralFoil's own ``get_aero_from_coordinates`` called on each outline.
    Each stage's best over ``repeat`` repetitions."""
    import neuralfoil

    stages = {k: [] for k in ("evaluate", "geometry", "normalize_kulfan_fit", "network", "fitness")}
    for _ in range(repeat):
        clock = Clock()
        task.evaluate(genes)
        stages["evaluate"].append(clock.lap())
        x, zu, zl, valid = task.geometry(genes)
        outlines = parsec.outline(x, zu[valid], zl[valid])
        area = parsec.area(outlines)
        stages["geometry"].append(clock.lap())
        norm, delta_alpha, scale = nf.normalize(outlines)
        params = nf.kulfan_parameters(norm)
        stages["normalize_kulfan_fit"].append(clock.lap())
        out = neuralfoil.get_aero_from_kulfan_parameters(params, alpha=task.alpha + delta_alpha, Re=task.re / scale,
                                                         model_size=task.model_size)
        stages["network"].append(clock.lap())
        base = task.base
        drag_fitness(out["CD"], out["CL"], area, base["area"], base["cl"])
        stages["fitness"].append(clock.lap())
    best = {k: (min(w for w, _ in v), min(c for _, c in v)) for k, v in stages.items()}
    outlines = task.outlines(genes[:own])
    clock = Clock()
    ref = [neuralfoil.get_aero_from_coordinates(c, alpha=task.alpha, Re=task.re, model_size=task.model_size)
           for c in outlines]
    own_wall, own_cpu = clock.lap()
    ours = nf.evaluate(outlines, alpha=task.alpha, re=task.re, model_size=task.model_size)
    diff = max(float(np.max(np.abs(ours[k] - np.array([r[k][0] for r in ref])) / np.abs([r[k][0] for r in ref])))
               for k in ("CL", "CD", "analysis_confidence"))
    n = len(genes)
    ev_w, ev_c = best["evaluate"]
    own_fit = best["normalize_kulfan_fit"][1] + best["network"][1]
    return {"shapes": n, "repeat": repeat,
            **{f"udqd_{k}_wall_s": v[0] for k, v in best.items()},
            **{f"udqd_{k}_cpu_s": v[1] for k, v in best.items()},
            "neuralfoil_own_shapes_timed": own,
            "neuralfoil_own_per_shape_wall_s": own_wall / own, "neuralfoil_own_per_shape_cpu_s": own_cpu / own,
            "speedup_vs_own_wall": own_wall / own * n / ev_w, "speedup_vs_own_cpu": own_cpu / own * n / ev_c,
            # udqd's own share: what evaluate costs beyond NeuralFoil's own steps
            # (its normalisation, Kulfan fit and network, done here for the batch)
            "udqd_overhead_share_cpu": (ev_c - own_fit) / ev_c,
            "max_rel_diff_vs_own": diff}


def xfoil_speed(task, genes, asb_timeout=60.0):
    """XFOIL on the same outlines: udqd's child processes on 2 cores and in a
    plain loop on 1, against AeroSandbox's ``asb.XFoil`` two at a time."""
    import aerosandbox as asb

    outlines = task.outlines(genes)
    res = {"shapes": len(genes)}
    for workers in (2, 1):
        solver = xf.Xfoil(re=task.re, alpha=task.alpha, workers=workers)
        t0 = time.perf_counter()
        polar = solver.run(outlines)
        res[f"udqd_{workers}_workers_shapes_per_s"] = len(genes) / (time.perf_counter() - t0)
        res[f"udqd_{workers}_workers_converged"] = int(np.sum(polar.status == xf.CONVERGED))
    # AeroSandbox's wrapper with the same shim preloaded (without it Debian's
    # XFOIL dies and asb reports a Goldstein singularity).
    os.environ["LD_PRELOAD"] = solver.shim

    def one(o):
        try:
            r = asb.XFoil(airfoil=asb.Airfoil(coordinates=o), Re=task.re, mach=0, max_iter=100,
                          timeout=asb_timeout).alpha(task.alpha)
            return "converged" if len(r["CL"]) else "not converged"
        except Exception as e:  # asb raises on a failed run: keep why
            return f"{type(e).__name__}: {str(e).splitlines()[0][:80]}"

    t0 = time.perf_counter()
    with ThreadPoolExecutor(2) as pool:
        outcomes = list(pool.map(one, outlines))
    res["asb_2_threads_shapes_per_s"] = len(genes) / (time.perf_counter() - t0)
    del os.environ["LD_PRELOAD"]
    res["asb_outcomes"] = dict(Counter(outcomes))
    res["ratio_udqd_2_vs_asb_2"] = res["udqd_2_workers_shapes_per_s"] / res["asb_2_threads_shapes_per_s"]
    res["ratio_udqd_2_vs_loop_1"] = res["udqd_2_workers_shapes_per_s"] / res["udqd_1_workers_shapes_per_s"]
    return res


def agreement(nf_task, xf_task, genes, label):
    a = nf_task.evaluate(genes)
    b = xf_task.evaluate(genes)
    ok = b.valid & a.valid
    from scipy.stats import spearmanr

    base = xf_task.base
    # the objective of both solvers against one reference: each its own base
    rel = np.abs(a.cd[ok] - b.cd[ok]) / b.cd[ok]
    reasons = Counter(xf_task.reasons(b.subset(~b.valid)))
    return {
        "label": label, "shapes": len(genes), "xfoil_converged": int(b.valid.sum()),
        "xfoil_convergence_rate": float(b.valid.mean()), "xfoil_failures": dict(reasons),
        "spearman_cd": float(spearmanr(a.cd[ok], b.cd[ok]).statistic),
        "spearman_objective": float(spearmanr(a.objective[ok], b.objective[ok]).statistic),
        "median_rel_cd_diff": float(np.median(rel)),
        "median_rel_cl_diff": float(np.median(np.abs(a.cl[ok] - b.cl[ok]) / np.abs(b.cl[ok]))),
        "failed_confidence_median": float(np.median(a.confidence[~b.valid])) if (~b.valid).any() else None,
        "converged_confidence_median": float(np.median(a.confidence[ok])),
        "base_xfoil": base, "base_neuralfoil": nf_task.base,
    }, (a, b)


def failures(pairs, task):
    """Which shapes XFOIL fails on and why: per failed shape its reason,
    NeuralFoil's cD, cL and confidence, thickness and genes; and each
    gene's median over the failed and over the converged shapes."""
    rows, failed_genes, ok_genes = [], [], []
    for label, (a, b), genes in pairs:
        bad = a.valid & ~b.valid
        x, zu, zl, _ = task.geometry(genes)
        thickness = np.max(zu - zl, axis=1)
        for i in np.flatnonzero(bad):
            rows.append({"set": label, "reason": task.reasons(b.subset([i]))[0],
                         "neuralfoil_cd": float(a.cd[i]), "neuralfoil_cl": float(a.cl[i]),
                         "confidence": float(a.confidence[i]), "thickness": float(thickness[i]),
                         "genes": dict(zip(parsec.GENE_NAMES, np.round(genes[i], 3).tolist()))})
        failed_genes.append(genes[bad])
        ok_genes.append(genes[a.valid & b.valid])
    f, o = np.vstack(failed_genes), np.vstack(ok_genes)
    median = {"failed": dict(zip(parsec.GENE_NAMES, np.round(np.median(f, 0), 3).tolist())) if len(f) else None,
              "converged": dict(zip(parsec.GENE_NAMES, np.round(np.median(o, 0), 3).tolist()))}
    return {"shapes": rows, "gene_medians": median}


def plot(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for (label, (a, b), _), colour in zip(results, ("#1f77b4", "#e08a00")):
        ok = a.valid & b.valid
        axes[0].scatter(b.cd[ok], a.cd[ok], s=8, alpha=0.6, color=colour, label=label)
        axes[1].scatter(b.objective[ok], a.objective[ok], s=8, alpha=0.6, color=colour, label=label)
        axes[2].scatter(a.confidence[ok], np.abs(a.cd[ok] - b.cd[ok]) / b.cd[ok], s=8, alpha=0.6, color=colour,
                        label=label)
        bad = a.valid & ~b.valid
        axes[2].scatter(a.confidence[bad], np.full(bad.sum(), 0.6), marker="x", color=colour, s=20)
    lo, hi = axes[0].get_xlim()
    axes[0].plot([lo, hi], [lo, hi], color="grey", lw=0.8)
    axes[0].set(xscale="log", yscale="log", xlabel="cD, XFOIL", ylabel="cD, NeuralFoil", title="drag")
    lo, hi = axes[1].get_xlim()
    axes[1].plot([lo, hi], [lo, hi], color="grey", lw=0.8)
    axes[1].set(xlabel="objective (−dragFit), XFOIL", ylabel="objective, NeuralFoil", title="objective")
    axes[2].set(yscale="log", xlabel="NeuralFoil confidence", ylabel="|ΔcD| / cD(XFOIL)",
                title="error against confidence (x: XFOIL failed)")
    for ax in axes:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def shapes_figure(task, archive, path):
    """The archive's elites at a 4 × 4 spread of its map (X_up across, Z_up
    up), each outline beside the RAE2822 base, coloured by nose radius."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = archive.data("dict")
    m, sol = d["measures"], d["solution"]
    base = task.draw(parsec.BASE_GENOME[None])[0].lines[0]
    fig, axes = plt.subplots(4, 4, figsize=(12, 6.5), sharex=True, sharey=True)
    for i, zq in enumerate((0.875, 0.625, 0.375, 0.125)):
        for j, xq in enumerate((0.125, 0.375, 0.625, 0.875)):
            ax = axes[i, j]
            k = int(np.argmin((m[:, 0] - xq) ** 2 + (m[:, 1] - zq) ** 2))
            line = task.draw(sol[k:k + 1])[0].lines[0]
            ax.plot(base[:, 0], base[:, 1], color="#9e9e9e", lw=0.8)
            ax.fill(line[:, 0], line[:, 1], color=plt.cm.viridis(sol[k, 0]), alpha=0.8)
            ax.set_aspect("equal")
            ax.set_title(f"X_up {m[k, 0]:.2f}, Z_up {m[k, 1]:.2f}, cD {d['cd'][k]:.4f}", fontsize=8)
            ax.axis("off")
    fig.suptitle("Elites across the map (grey: the RAE2822 base; colour: nose radius gene rLeUp)")
    fig.tight_layout(rect=(0, 0, 0.93, 1))
    bar = fig.colorbar(plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(0, 1)), cax=fig.add_axes(
        (0.94, 0.15, 0.012, 0.7)))
    bar.set_label("rLeUp gene (0: radius 0.00375, 1: 0.05)")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--shapes", type=int, default=10000)
    p.add_argument("--own", type=int, default=1000, help="shapes to time NeuralFoil's own call on")
    p.add_argument("--xfoil-shapes", type=int, default=60)
    p.add_argument("--generations", type=int, default=None, help="first iteration (default: the task's)")
    p.add_argument("--out", default="udqd-out/airfoil-bench")
    p.add_argument("--figure", default=str(ROOT / "docs" / "airfoil-agreement.png"))
    p.add_argument("--shapes-figure", default=str(ROOT / "docs" / "airfoil-shapes.png"))
    p.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS),
                   help="what to run (default: all); results merge into OUT/airfoil-bench.json")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "airfoil-bench.json"
    res = json.loads(path.read_text()) if path.is_file() else {}
    res["load_average_at_start"] = os.getloadavg()
    task = Airfoil()
    genes = valid_genes(task, a.shapes, seed=0)
    if "neuralfoil" in a.parts:
        res["neuralfoil_speed"] = neuralfoil_speed(task, genes, a.own)
        print(json.dumps(res["neuralfoil_speed"], indent=1), flush=True)
    if "xfoil" in a.parts:
        res["xfoil_speed"] = xfoil_speed(task, genes[:a.xfoil_shapes])
        print(json.dumps(res["xfoil_speed"], indent=1), flush=True)
    if "agreement" in a.parts:
        gens = task.settings.generations if a.generations is None else a.generations
        udqd.set_num_threads(2)
        me = udqd.MapElites(task, seed=0)
        clock = Clock()
        me.run(gens, progress=False)
        wall, cpu = clock.lap()
        res["first_iteration"] = {"generations": gens, "wall_s": wall, "cpu_s": cpu, "elites": len(me.archive),
                                  "evaluations": me.evaluations, "cells": int(me.archive.cells),
                                  "load_average": os.getloadavg()}
        print(json.dumps(res["first_iteration"], indent=1), flush=True)
        shapes_figure(task, me.archive, a.shapes_figure)
        xtask = Airfoil("xfoil", workers=2)
        pairs, res["agreement"] = [], []
        for label, g in (("100 random valid shapes", genes[-100:]),
                         ("final archive's elites", me.archive.data("dict")["solution"])):
            r, ab = agreement(task, xtask, g, label)
            res["agreement"].append(r)
            pairs.append((label, ab, g))
            print(json.dumps(r, indent=1), flush=True)
        plot(pairs, a.figure)
        failed = failures(pairs, task)
        res["xfoil_failed_shapes"] = failed
        print(json.dumps(failed, indent=1), flush=True)
    res["load_average_at_end"] = os.getloadavg()
    atomic_write_text(path, json.dumps(res, indent=1))
    print("wrote", path)


if __name__ == "__main__":
    main()
