"""A hand selection from a mask: the designer points at a region of the
similarity map; the mask is saved as a ``.npy`` file (what a web page or
``udqd select --mask`` would hand over), loaded again and applied.

    python examples/hand_mask.py --out mask-out
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import udqd  # noqa: E402
from udqd.users import Mask  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="mask-out", help="output folder")
    ap.add_argument("--generations", type=int, default=100, help="generations per iteration")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    session = udqd.DesignSession(udqd.tasks.PathPlanning(), seed=1, dims=(15, 15), n_init=300)
    session.illuminate(args.generations, progress=False)
    df = session.similarity_map()  # one row per elite, in archive.data() order

    # "These ones": every elite in the left third of the map.
    xy = df[["tsne_0", "tsne_1"]].to_numpy()
    mask = xy[:, 0] < np.quantile(xy[:, 0], 1 / 3)
    np.save(out / "selection.npy", mask)

    chosen = Mask(np.load(out / "selection.npy"), "left third of the map")
    ax = udqd.plot.similarity_map(xy, chosen(session.archive), title="the hand selection on the similarity map")
    ax.figure.savefig(out / "hand_selection.png", dpi=80)
    decision = session.select(chosen(session.archive), variant="udhm")
    session.illuminate(args.generations, progress=False)
    drift = decision.drift(session.archive.data("dict", fields="solution"))
    print(f"selected {int(mask.sum())} of {len(mask)} elites; after the second iteration "
          f"{np.mean(drift < 0.5):.0%} of the elites are closer to the selection than to the rest")
    ax = udqd.plot.archive(session.archive, drift, label="drift from the selection (0 = like it)",
                           cmap=udqd.plot.DRIFT_CMAP, vmin=0, vmax=1, title="after: drift of each cell's elite")
    ax.figure.savefig(out / "after_drift.png", dpi=80)
    plt.close("all")
    print(f"wrote {out / 'hand_selection.png'}, {out / 'after_drift.png'}")


if __name__ == "__main__":
    main()
