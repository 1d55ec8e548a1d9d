"""A decision's cost as the archive grows: ``DesignSession.select`` on path
planning archives of about 900, 3 300 and 10 000 elites, with T̂ fit
exactly (the paper) and by the subsample fit (docs/design.md §6, "Large
archives"), side by side in one run.

Per archive and fit, in a fresh child process (so that its peak memory is
its own): the whole ``select(mask, variant="combined")`` (ring-1 exit 1
selected), split into t-SNE, the GP fit and the rest, after the libraries
it uses are imported (timed apart: a process pays them once); CPU seconds; peak
resident memory (``ru_maxrss``); the Rust drift of a batch of 32
candidates (candidates per second). The exact fit runs only up to
``--exact-up-to`` elites (at 10 000 it would take about an hour: its cost
grows as m³ at each step of its search).

Agreement, where both fits ran: the drift of 2 000 valid candidates from
either model (same map, same selection): Spearman ρ and the median
absolute difference. Two kinds of candidates: children (an elite mutated
at the task's 5 %, what MAP-Elites scores) and random genomes (the first
iteration's N(0, 20²) samples), valid ones only.

Archives: ``DesignSession(PathPlanning(), dims=(d, d), seed=0)`` after
``illuminate(g)``: 30 × 30 after 8192 generations (900 elites), 60 × 60
after 9000 (3294), 100 × 100 after 131072 (9999).

    python benches/selection_scale.py [--dims 30 60 100] [--exact-up-to 4000]
                                      [--subsample 1000] [--markdown FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

GENERATIONS = {30: 8192, 60: 9000, 100: 131072}


def build(d: int, folder: Path):
    """The archive of a d × d session (cached in ``folder``)."""
    from udqd.session import DesignSession
    from udqd.tasks import PathPlanning

    path = folder / f"planning{d}"
    if (path / "session.npz").exists():
        return DesignSession.load(path)
    s = DesignSession(PathPlanning(), dims=(d, d), seed=0)
    s.illuminate(GENERATIONS.get(d, 8192 * max(1, (d // 30) ** 3)), progress=False)
    s.save(path)
    return s


def candidates(s, k: int, seed: int = 1) -> dict:
    """``k`` valid children of random elites (σ = 5 % of the range) and
    ``k`` valid random N(0, 20²) genomes."""
    task = s.task
    rng = np.random.default_rng(seed)
    lo, hi = task.lower_bounds, task.upper_bounds
    elites = s.archive.data(return_type="dict", fields="solution")

    def valid(draw):
        out = np.zeros((0, task.solution_dim))
        while len(out) < k:
            x = draw(4 * k)
            out = np.vstack([out, x[task.evaluate(x).valid]])
        return out[:k]

    children = valid(lambda n: np.clip(elites[rng.integers(len(elites), size=n)]
                                       + rng.normal(0.0, 0.05 * (hi - lo), (n, task.solution_dim)), lo, hi))
    random = valid(lambda n: np.clip(rng.normal(0.0, 20.0, (n, task.solution_dim)), lo, hi))
    return {"children": children, "random": random}


def case(d: int, method: str, subsample: int, folder: Path, out: Path) -> None:
    """One timed ``select`` (child process)."""
    from _timing import per_call_us
    from threadpoolctl import threadpool_info

    from udqd.udhm import ProjectionModel
    from udqd.users import ExitSelector

    s = build(d, folder)
    cand = dict(np.load(folder / f"candidates{d}.npz"))
    mask = ExitSelector(1)(s.archive)
    m = len(s.archive)
    # The libraries a decision uses are imported once per process (about
    # 2 s, mostly scikit-learn's): timed apart, as an app or a notebook
    # pays them at its first decision only.
    i0 = time.perf_counter()
    import openTSNE  # noqa: F401
    import sklearn.gaussian_process  # noqa: F401
    import sklearn.neighbors  # noqa: F401
    imports_s = time.perf_counter() - i0
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    c0, t0 = time.process_time(), time.perf_counter()
    coords = s.similarity_map()[["tsne_0", "tsne_1"]].to_numpy()
    t1 = time.perf_counter()
    inputs = s.archive.data(return_type="dict", fields="solution")
    model = ProjectionModel.fit(inputs, coords, seed=s.seed + s.iteration, method=method, subsample=subsample)
    t2 = time.perf_counter()
    dec = s.select(mask, variant="combined", model=model)
    t3 = time.perf_counter()
    cpu = time.process_time() - c0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    batch = cand["children"][:32]
    best_us, median_us, _ = per_call_us(lambda: dec.drift(batch), number=20)
    drift = {k: dec.drift(v) for k, v in cand.items()}
    np.savez(out.with_suffix(".npz"), **drift)
    out.write_text(json.dumps({
        "dims": d, "elites": m, "selected": int(mask.sum()), "method": model.fit_method, "asked": method,
        "subsample": None if model.subsample is None else len(model.subsample),
        "imports_s": imports_s, "tsne_s": t1 - t0, "gp_s": t2 - t1, "rest_s": t3 - t2, "select_s": t3 - t0, "cpu_s": cpu,
        "peak_rss_gb": rss * 1024 / 1e9, "rss_before_gb": rss0 * 1024 / 1e9,
        "drift_batch32_us": best_us, "drift_batch32_median_us": median_us,
        "candidates_per_s": 32 / (best_us * 1e-6),
        "length_scales": model.length_scales.tolist(), "noise": model.noise.tolist(),
        "blas_threads": [i.get("num_threads") for i in threadpool_info()],
    }))


def agreement(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    from scipy.stats import spearmanr

    return float(spearmanr(a, b).statistic), float(np.median(np.abs(a - b)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dims", type=int, nargs="+", default=[30, 60, 100])
    ap.add_argument("--exact-up-to", type=int, default=4000, help="run the exact fit only on archives up to this size")
    ap.add_argument("--subsample", type=int, default=None, help="subsample size (default: udqd's)")
    ap.add_argument("--candidates", type=int, default=2000)
    ap.add_argument("--folder", default=None, help="where the archives are cached (default: a temporary folder)")
    ap.add_argument("--markdown", default=None, help="also write the table to this file")
    ap.add_argument("--case", nargs=4, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.case:
        d, method, sub, out = args.case
        case(int(d), method, int(sub), Path(out).parent, Path(out))
        return
    from udqd.udhm import EXACT_FIT_LIMIT, SUBSAMPLE_SIZE

    sub = args.subsample or SUBSAMPLE_SIZE
    folder = Path(args.folder or tempfile.mkdtemp(prefix="udqd-selection-scale-"))
    folder.mkdir(parents=True, exist_ok=True)
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; exact fit up to {EXACT_FIT_LIMIT} "
          f"elites by default, subsample {sub}; archives in {folder}", flush=True)
    rows = []
    for d in args.dims:
        s = build(d, folder)
        np.savez(folder / f"candidates{d}.npz", **candidates(s, args.candidates))
        m = len(s.archive)
        methods = ["subsample", "exact"] if m <= args.exact_up_to else ["subsample"]
        if m <= EXACT_FIT_LIMIT:
            methods = ["auto"]  # the exact fit: what udqd does at this size
        res = {}
        for method in methods:
            out = folder / f"case{d}_{method}.json"
            load0 = os.getloadavg()[0]
            subprocess.run([sys.executable, __file__, "--case", str(d), method, str(sub), str(out)], check=True,
                           cwd=Path(__file__).parent)
            r = json.loads(out.read_text())
            r["load"] = (load0 + os.getloadavg()[0]) / 2
            r["drift"] = dict(np.load(out.with_suffix(".npz")))
            res[method] = r
            rows.append(r)
            print(f"{m:6d} elites, {r['method']:9s}: select {r['select_s']:6.1f} s (t-SNE {r['tsne_s']:.1f}, "
                  f"GP {r['gp_s']:.1f}, rest {r['rest_s']:.1f}; imports before it {r['imports_s']:.1f}), "
                  f"{r['cpu_s']:.1f} s CPU, peak {r['peak_rss_gb']:.2f} GB, "
                  f"drift {r['candidates_per_s']:,.0f} candidates/s, load {r['load']:.1f}", flush=True)
        if "exact" in res and "subsample" in res:
            e, q = res["exact"], res["subsample"]
            for kind in ("children", "random"):
                rho, med = agreement(e["drift"][kind], q["drift"][kind])
                q[f"rho_{kind}"], q[f"median_abs_{kind}"] = rho, med
                print(f"    agreement on {len(e['drift'][kind])} {kind}: Spearman {rho:.4f}, median |Δ| {med:.4f}")
            q["speedup"] = e["select_s"] / q["select_s"]
            q["speedup_cpu"] = e["cpu_s"] / q["cpu_s"]
            print(f"    exact / subsample: ×{q['speedup']:.1f} wall, ×{q['speedup_cpu']:.1f} CPU")
    lines = ["| elites | fit | t-SNE s | GP fit s | whole `select` s | CPU s | peak GB | drift, candidates/s | load |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        fit = r["method"] + (f" ({r['subsample']})" if r["subsample"] else "")
        lines.append(f"| {r['elites']} | {fit} | {r['tsne_s']:.1f} | {r['gp_s']:.1f} | {r['select_s']:.1f} | {r['cpu_s']:.1f} "
                     f"| {r['peak_rss_gb']:.2f} | {r['candidates_per_s']:,.0f} | {r['load']:.1f} |")
    table = "\n".join(lines)
    print(table)
    if args.markdown:
        Path(args.markdown).write_text(table + "\n")


if __name__ == "__main__":
    main()
