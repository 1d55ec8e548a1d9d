"""CMA-MAE steered by a designer: pyribs's CMA-MAE emitters illuminate the
path-planning maze in a DesignSession, the designer selects the paths that
leave the inner ring through exit 1, and the next iteration's emitters rank
their children by the objective with the selection model's drift penalty.

The emitters work on a soft archive (CMA-MAE's archive with a learning
rate); the session's own archive keeps the elites, their exits and the
penalty, as with udqd's mutation. Needs pyribs (``pip install ribs``).

    python examples/cma_mae_planning.py --out cma-mae-out
"""

import argparse
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from ribs.emitters import EvolutionStrategyEmitter  # noqa: E402

import udqd  # noqa: E402
from udqd.metrics import selection_metrics  # noqa: E402
from udqd.users import ExitSelector  # noqa: E402


def cma_mae_emitters(task, n, batch_size, seed):
    """CMA-MAE as in pyribs's tutorial (improvement ranking, learning rate
    0.01), on a soft archive of the session's grid. Path lengths are
    minimised, so an empty cell's threshold is a length longer than any path
    (the task's QD score offset)."""
    soft = udqd.GridArchive(task.solution_dim, task.settings.dims, task.measure_ranges, minimize=True,
                            learning_rate=0.01, threshold_min=task.settings.qd_score_offset)
    bounds = list(zip(task.lower_bounds, task.upper_bounds))
    return [EvolutionStrategyEmitter(soft, x0=np.zeros(task.solution_dim), sigma0=20.0, ranker="imp",
                                     selection_rule="mu", restart_rule="basic", batch_size=batch_size,
                                     bounds=bounds, seed=seed + i)
            for i in range(n)]


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="cma-mae-out", help="output folder")
    ap.add_argument("--generations", type=int, default=400, help="generations per iteration")
    ap.add_argument("--emitters", type=int, default=5, help="CMA-MAE emitters")
    ap.add_argument("--batch-size", type=int, default=36, help="children per emitter and generation")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    task = udqd.tasks.PathPlanning()
    emitters = cma_mae_emitters(task, args.emitters, args.batch_size, args.seed)
    session = udqd.DesignSession(task, seed=args.seed, emitters=emitters)
    with warnings.catch_warnings():
        # CMA-ES warns when a restart rule fires on a flat ranking; harmless here
        warnings.simplefilter("ignore", RuntimeWarning)
        session.illuminate(args.generations, progress=False)
        print("first iteration:", session.archive.stats)

        # The designer likes the paths that leave the inner ring through exit 1.
        exit1 = ExitSelector(1)
        before = udqd.archives.from_state(session.archive.state())
        m_before = selection_metrics(session.archive, exit1)
        decision = session.select(exit1(session.archive), variant="combined")
        session.illuminate(args.generations, progress=False)
    m_after = selection_metrics(session.archive, exit1, decision)
    print("second iteration:", session.archive.stats)
    print(f"cells whose path leaves through exit 1: {m_before['correct']:.1f}% before the decision, "
          f"{m_after['correct']:.1f}% after; through other exits {m_before['incorrect']:.1f}% before, "
          f"{m_after['incorrect']:.1f}% after")

    fig, axes = plt.subplots(1, 2, figsize=(9, 4.2))
    udqd.plot.archive(before, "exit", ax=axes[0], title="CMA-MAE, before the decision")
    udqd.plot.archive(session.archive, "exit", ax=axes[1], title="after selecting exit 1")
    fig.tight_layout()
    fig.savefig(out / "cma_mae_exits.png", dpi=80)
    plt.close(fig)
    session.save(out / "session")
    print(f"wrote {out / 'cma_mae_exits.png'}, {out / 'session'}")


if __name__ == "__main__":
    main()
