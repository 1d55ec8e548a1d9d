"""MAP-Elites on a CVT archive: cells are the Voronoi regions of centroids
that k-means places in the measure space.

    python examples/cvt_archive.py --out cvt-out
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import udqd  # noqa: E402
from arm import PlanarArm  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="cvt-out", help="output folder")
    ap.add_argument("--generations", type=int, default=200, help="generations")
    ap.add_argument("--cells", type=int, default=200, help="centroids")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    task = PlanarArm(links=7)
    archive = udqd.CVTArchive(task.solution_dim, args.cells, task.measure_ranges, minimize=True,
                              qd_score_offset=task.settings.qd_score_offset, samples=20_000, seed=0)
    me = udqd.MapElites(task, archive, init_sigma=1.0, seed=0)
    me.run(args.generations, progress=False)
    print(archive.stats)
    ax = udqd.plot.archive(archive, "objective", title="CVT archive: variance of the joint angles")
    ax.figure.savefig(out / "cvt_archive.png", dpi=80)
    plt.close("all")
    me.save(out / "run.npz")
    again = udqd.MapElites.load(out / "run.npz", task)  # the archive's kind is in its saved state
    assert isinstance(again.archive, udqd.CVTArchive) and len(again.archive) == len(archive)
    print(f"wrote {out / 'cvt_archive.png'}, {out / 'run.npz'}")


if __name__ == "__main__":
    main()
