"""Insertion cost per solution: udqd.GridArchive vs pyribs's GridArchive.

Feeds the same random stream (solution_dim 14, uniform measures in [0, 1]^2,
normal objectives) in batches of 32 and of 10 000 into 30 × 30 and
100 × 100 archives, both libraries in the same run, and prints µs per solution
(best of ``--repeats`` runs, each into a fresh archive). ``--extras`` adds
two per-solution extra fields (exits (3,) int64, escaped bool) to both.

    python benches/archive_insert.py [--repeats 5] [--solutions 200000] [--extras]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

import udqd

try:
    import ribs
    from ribs.archives import GridArchive as RibsGridArchive
except ImportError:  # pragma: no cover
    ribs = None


def stream(n_batches, batch, dim, seed, upper=1.0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_batches):
        out.append(
            (
                rng.normal(size=(batch, dim)),
                rng.normal(size=batch),
                rng.uniform(0.0, upper, size=(batch, 2)),
                {"exits": rng.integers(0, 4, size=(batch, 3)), "escaped": rng.uniform(size=batch) < 0.5},
            )
        )
    return out


def time_one(make, batches, extras):
    a = make()
    t0 = time.perf_counter()
    if extras:
        for s, o, m, ex in batches:
            a.add(s, o, m, **ex)
    else:
        for s, o, m, _ in batches:
            a.add(s, o, m)
    return time.perf_counter() - t0, a


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--solutions", type=int, default=100_000, help="solutions per run and configuration")
    p.add_argument("--dim", type=int, default=14)
    p.add_argument("--extras", action="store_true")
    p.add_argument("--no-ribs", action="store_true")
    p.add_argument("--upper", type=float, default=1.0,
                   help="upper bound of both measure ranges (1.0: a power-of-two interval; try 0.3)")
    args = p.parse_args()

    fields = {"exits": ((3,), np.int64), "escaped": ((), np.bool_)} if args.extras else None
    print(f"# archive insertion, solution_dim={args.dim}, best of {args.repeats}, extras={bool(args.extras)}, "
          f"ranges [0, {args.upper}]^2")
    print(f"# {platform.processor() or platform.machine()}, python {platform.python_version()}, "
          f"numpy {np.__version__}, udqd {udqd.__version__}, ribs {ribs.__version__ if ribs else '-'}")
    print()
    print("| archive | batch | udqd µs/solution | pyribs µs/solution | speed-up |")
    print("|---|---|---|---|---|")
    for dims in ((30, 30), (100, 100)):
        for batch in (32, 10_000):
            n_batches = max(1, args.solutions // batch)
            batches = stream(n_batches, batch, args.dim, seed=1, upper=args.upper)
            ranges = ((0.0, args.upper), (0.0, args.upper))
            n = n_batches * batch
            ours = lambda: udqd.GridArchive(args.dim, dims, ranges, extra_fields=fields)  # noqa: E731
            t_ours = min(time_one(ours, batches, args.extras)[0] for _ in range(args.repeats)) / n * 1e6
            if ribs is not None and not args.no_ribs:
                theirs = lambda: RibsGridArchive(  # noqa: E731
                    solution_dim=args.dim, dims=dims, ranges=ranges, extra_fields=fields
                )
                t_ribs = min(time_one(theirs, batches, args.extras)[0] for _ in range(args.repeats)) / n * 1e6
                print(f"| {dims[0]}×{dims[1]} | {batch} | {t_ours:.3f} | {t_ribs:.3f} | {t_ribs / t_ours:.1f}× |")
            else:
                print(f"| {dims[0]}×{dims[1]} | {batch} | {t_ours:.3f} | – | – |")


if __name__ == "__main__":
    main()
