"""Your own task through the whole loop: a planar arm in a DesignSession,
a hand-made selection ("arms whose hand ends on the right"), a second
iteration steered by it, the metrics and the pictures.

    python examples/planar_arm.py --out arm-out
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import udqd  # noqa: E402
from arm import PlanarArm  # noqa: E402
from udqd.metrics import selection_metrics  # noqa: E402
from udqd.users import Where  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="arm-out", help="output folder")
    ap.add_argument("--generations", type=int, default=None, help="per iteration (default: the task's, 150)")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    task = PlanarArm(links=7)
    gens = args.generations or task.settings.generations
    session = udqd.DesignSession(task, seed=0, init_sigma=1.0)
    session.illuminate(gens, progress=False)
    print("first iteration:", session.archive.stats)

    # The designer likes arms whose hand ends on the right (x > 0.4 in the
    # arm's frame, measure 0 > 0.7): a predicate over the elites' data.
    right = Where(lambda d: d["measures"][:, 0] > 0.7, "hand on the right")
    before = udqd.archives.from_state(session.archive.state())
    before_coords = session.similarity_map()[["tsne_0", "tsne_1"]].to_numpy()
    m_before = selection_metrics(session.archive, right)
    decision = session.select(right(session.archive), variant="combined")
    session.illuminate(task.settings.generations_after if args.generations is None else gens, progress=False)
    m_after = selection_metrics(session.archive, right, decision)
    print(f"matching the selection: {m_before['correct']:.1f}% of cells before, {m_after['correct']:.1f}% after; "
          f"others {m_before['incorrect']:.1f}% before, {m_after['incorrect']:.1f}% after")

    after_coords = decision.predict(session.archive.data("dict", fields="solution"))
    axes = udqd.plot.selection_figure(task, [("before", before, before_coords),
                                             ("after", session.archive, after_coords)], right, every=3)
    axes[0, 0].figure.savefig(out / "arm_selection.png", dpi=80)
    ax = udqd.plot.archive(session.archive, "objective", title="after: variance of the joint angles")
    ax.figure.savefig(out / "arm_archive.png", dpi=80)
    plt.close("all")
    session.save(out / "session")
    print(f"wrote {out / 'arm_selection.png'}, {out / 'arm_archive.png'}, {out / 'session'}")


if __name__ == "__main__":
    main()
