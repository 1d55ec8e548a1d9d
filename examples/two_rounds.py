"""Two decision rounds and a retraction: select, continue, select again,
then take the first decision back (its penalty term goes, the archive is
re-scored) and continue.

    python examples/two_rounds.py --out rounds-out
"""

import argparse
from pathlib import Path

import udqd
from arm import PlanarArm
from udqd.metrics import selection_metrics
from udqd.users import Where


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="rounds-out", help="output folder")
    ap.add_argument("--generations", type=int, default=80, help="generations per iteration")
    args = ap.parse_args()
    out = Path(args.out)

    session = udqd.DesignSession(PlanarArm(links=5), seed=2, init_sigma=1.0)
    session.illuminate(args.generations, progress=False)
    up = Where(lambda d: d["measures"][:, 1] > 0.6, "hand up")
    right = Where(lambda d: d["measures"][:, 0] > 0.6, "hand right")

    first = session.select(up(session.archive), variant="udhm")
    session.illuminate(args.generations, progress=False)
    second = session.select(right(session.archive), variant="udhm")
    session.illuminate(args.generations, progress=False)
    print(session.decision_table().to_string(index=False))
    print("hand up:", selection_metrics(session.archive, up, first)["correct"], "% of cells")

    session.retract(first)  # the designer changed their mind about "up"
    session.illuminate(args.generations, progress=False)
    print(session.decision_table().to_string(index=False))
    print("hand right:", selection_metrics(session.archive, right, second)["correct"], "% of cells")
    session.save(out / "session")
    back = udqd.DesignSession.load(out / "session")  # the task is rebuilt from the saved spec
    assert [d.active for d in back.decisions] == [False, True]
    print(f"wrote {out / 'session'}")


if __name__ == "__main__":
    main()
