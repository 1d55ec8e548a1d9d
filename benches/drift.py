"""Benchmark of the UDHM hot paths against the peer libraries.

* drift of a batch (32 genomes × 92 dims against 900 training points): the
  Rust path (``Decision.drift``) vs scikit-learn ``predict`` + scipy nearest
  neighbours (``Decision.drift_sklearn``), µs per batch, and their largest
  difference;
* the Rust drift's candidates per second against 900, 3 282 and 10 000
  training points (``--scale``), 14 and 92 dims;
* t-SNE of 900 points (14 and 92 dims): openTSNE vs scikit-learn, seconds;
* the two GP fits of ``ProjectionModel.fit``, seconds, and how well T̂
  reproduces held-out members' t-SNE coordinates;
* that fit against the same fit with scikit-learn computing the likelihood
  its search maximises (``sklearn_objective=True``), alternated, CPU time:
  the ratio and the largest relative difference of the hyperparameters.

Synthetic genomes with cluster structure (Gaussian blobs), so the benchmark
needs no archive. Run: ``python benches/drift.py [--quick] [--skip-tsne]``.
Wall-clock times; on a shared machine report the load next to them.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from _timing import per_call_us
from udqd.udhm import Decision, ProjectionModel, mean_pairwise_distance, project


def blobs(m: int, n: int, k: int = 3, spread: float = 0.15, seed: int = 0):
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-1.0, 1.0, (k, n))
    labels = np.arange(m) % k
    return centers[labels] + spread * rng.standard_normal((m, n)), labels


def bench_tsne(m: int, dims, jobs) -> None:
    from threadpoolctl import threadpool_limits

    for n in dims:
        x, _ = blobs(m, n)
        for method in ("opentsne", "sklearn"):
            for nj in jobs:
                with threadpool_limits(nj):
                    t0 = time.perf_counter()
                    a = project(x, seed=0, method=method, n_jobs=nj)
                    t1 = time.perf_counter()
                    b = project(x, seed=0, method=method, n_jobs=nj)
                    t2 = time.perf_counter()
                print(f"t-SNE {method:8s} m={m} n={n:3d} n_jobs={nj}: {t1 - t0:6.2f} s, {t2 - t1:6.2f} s (deterministic: {np.array_equal(a, b)})", flush=True)


def bench_fit_and_holdout(m: int, n: int, seed: int = 0) -> None:
    x, lab = blobs(m, n, seed=seed)
    c = project(x, seed=seed)
    t0 = time.perf_counter()
    model = ProjectionModel.fit(x, c, seed=seed)
    fit_s = time.perf_counter() - t0
    train_err = np.linalg.norm(model.predict(x) - c, axis=1)
    spread = float(np.sqrt(((c - c.mean(0)) ** 2).sum(1).mean()))
    # Held-out 20 %: fit on 80 % of (genome, coordinate) pairs of the same
    # t-SNE map, predict the rest.
    rng = np.random.default_rng(seed)
    perm = rng.permutation(m)
    test, train = perm[: m // 5], perm[m // 5 :]
    t0 = time.perf_counter()
    m80 = ProjectionModel.fit(x[train], c[train], seed=seed)
    fit80_s = time.perf_counter() - t0
    p = m80.predict(x[test])
    err = np.linalg.norm(p - c[test], axis=1)
    ss_res = ((p - c[test]) ** 2).sum(0)
    ss_tot = ((c[test] - c[test].mean(0)) ** 2).sum(0)
    r2 = 1 - ss_res / ss_tot
    # Does a held-out member land nearest a member of its own cluster?
    from scipy.spatial.distance import cdist

    nn = cdist(p, c[train]).argmin(1)
    same = float(np.mean(lab[train][nn] == lab[test]))
    print(
        f"GP fit m={m} n={n}: {fit_s:.2f} s (two GPs; 80 %: {fit80_s:.2f} s); length scales {np.array2string(model.length_scales, precision=4)} (L0 {mean_pairwise_distance(x):.4g}), noise var {np.array2string(model.noise, precision=3)}\n"
        f"  training reproduction: mean |T̂(x) - A'(x)| = {train_err.mean():.3g} (max {train_err.max():.3g}), t-SNE spread (rms radius) {spread:.3g}\n"
        f"  held-out 20 %: mean error {err.mean():.3g} = {err.mean() / spread:.1%} of the spread (median {np.median(err):.3g}), R² per coordinate {r2.round(3)}, nearest training member in the same cluster {same:.1%}",
        flush=True,
    )


def bench_fit_vs_sklearn(m: int, n: int, pairs: int, seed: int = 0) -> None:
    import warnings

    from sklearn.exceptions import ConvergenceWarning

    x, _ = blobs(m, n, seed=seed)
    c = project(x, seed=seed)
    times = {False: [], True: []}
    fits = {}
    for k in range(pairs):
        for ref in ((False, True) if k % 2 == 0 else (True, False)):
            t0 = time.process_time()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                fits[ref] = ProjectionModel.fit(x, c, seed=seed, sklearn_objective=ref)
            times[ref].append(time.process_time() - t0)
    ours, theirs = np.median(times[False]), np.median(times[True])
    hyper = lambda f: np.concatenate([f.signal_variances, f.length_scales, f.noise])  # noqa: E731
    rel = np.abs(hyper(fits[False]) - hyper(fits[True])) / np.abs(hyper(fits[True]))
    print(f"GP fits m={m} n={n}, CPU median of {pairs}: udqd {ours:.2f} s, scikit-learn's objective {theirs:.2f} s: "
          f"x{theirs / ours:.2f}; hyperparameters differ by {rel.max():.1e} (relative)", flush=True)


def bench_drift(m: int, n: int, k: int, number: int) -> None:
    x, lab = blobs(m, n)
    rng = np.random.default_rng(1)
    c = project(x, seed=0)
    t0 = time.perf_counter()
    dec = Decision.fit(x, lab == 0, coords=c, seed=0)
    fit_s = time.perf_counter() - t0
    q = x[rng.integers(0, m, k)] + 0.1 * rng.standard_normal((k, n))
    a = dec.drift(q)
    b = dec.drift_sklearn(q)
    dp = np.abs(dec.predict(q) - dec.model.predict_sklearn(q)).max()
    wide = rng.uniform(-1.5, 1.5, (1000, n))
    dw = np.abs(dec.drift(wide) - dec.drift_sklearn(wide)).max()
    ours = per_call_us(lambda: dec.drift(q), number)
    core = dec._core()
    raw = per_call_us(lambda: core.drift(q), number)
    ref = per_call_us(lambda: dec.drift_sklearn(q), max(1, number // 10))
    pred = per_call_us(lambda: dec.model.predict_sklearn(q), max(1, number // 10))
    print(
        f"drift {k}x{n} vs {m} training points (fit {fit_s:.1f} s):\n"
        f"  udqd Decision.drift   wall best {ours[0]:7.1f} µs, median {ours[1]:7.1f} µs; CPU best {ours[2]:7.1f} µs\n"
        f"  udqd _core.drift      wall best {raw[0]:7.1f} µs, median {raw[1]:7.1f} µs; CPU best {raw[2]:7.1f} µs (without the Python checks)\n"
        f"  sklearn predict + NN  wall best {ref[0]:7.1f} µs, median {ref[1]:7.1f} µs; CPU best {ref[2]:7.1f} µs (predict alone: wall best {pred[0]:.1f} µs)\n"
        f"  max |Rust - sklearn| drift {max(np.abs(a - b).max(), dw):.3g} (T̂ coords {dp:.3g})",
        flush=True,
    )


def bench_drift_scale(sizes, n: int, k: int, number: int) -> None:
    """Candidates per second of the Rust drift against ``sizes`` training
    points. The cost of a batch depends on the number of training points
    and their width only (one kernel row and one nearest-neighbour search
    per candidate), not on the fitted numbers, so the model is built from
    plain arrays (random weights, the map's coordinates a projection of
    the genomes) instead of fitting GPs and t-SNE at 10 000 points."""
    rng = np.random.default_rng(2)
    for m in sizes:
        x, lab = blobs(m, n)
        coords = x[:, :2] * 10.0
        model = ProjectionModel(x, coords, rng.standard_normal((m, 2)), coords.mean(0), [25.0, 25.0],
                                [mean_pairwise_distance(x[:1000])] * 2, [1e-2, 1e-2])
        dec = Decision(model=model, coords=coords, genomes=x, selected=lab == 0)
        q = x[rng.integers(0, m, k)] + 0.1 * rng.standard_normal((k, n))
        best, median, cpu = per_call_us(lambda: dec.drift(q), number)
        print(f"drift of {k} candidates x {n} dims vs {m:6d} training points: wall best {best:9.1f} µs "
              f"(median {median:9.1f}), CPU best {cpu:9.1f} µs: {k / (best * 1e-6):12,.0f} candidates/s "
              f"(CPU: {k / (cpu * 1e-6):12,.0f})", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--skip-tsne", action="store_true")
    ap.add_argument("--skip-fit", action="store_true")
    ap.add_argument("--jobs", default="1,2", help="n_jobs values for t-SNE")
    ap.add_argument("--scale", default="900,3282,10000",
                    help="training-set sizes for the drift's candidates per second ('' to skip)")
    ap.add_argument("--blas-threads", type=int, default=1, help="BLAS threads for scikit-learn predict (0: library default)")
    args = ap.parse_args()
    if args.blas_threads:
        from threadpoolctl import threadpool_limits

        threadpool_limits(args.blas_threads)
    print(f"cores: {len(os.sched_getaffinity(0))}, load average: {os.getloadavg()}", flush=True)
    bench_drift(900, 92, 32, 100 if args.quick else 500)
    bench_drift(900, 14, 32, 100 if args.quick else 500)
    if args.scale:
        for n in (14, 92):
            bench_drift_scale([int(m) for m in args.scale.split(",")], n, 32, 20 if args.quick else 100)
    if not args.skip_fit:
        for n in (14, 92):
            bench_fit_and_holdout(900, n)
        for n in (14, 92):
            bench_fit_vs_sklearn(900, n, 2 if args.quick else 4)
    if not args.skip_tsne:
        bench_tsne(900, (14, 92), [int(j) for j in args.jobs.split(",")])
    print(f"load average: {os.getloadavg()}")


if __name__ == "__main__":
    main()
