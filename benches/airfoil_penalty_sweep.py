"""The airfoil task's short penalty-weight sweep (UDHM against w_p = 0,
paper Fig. 8's protocol): picks the w_p of its Table 1.

    python benches/airfoil_penalty_sweep.py --out udqd-out/airfoil-sweep

Writes penalty_sweep.md/.png into --out (runs kept in runs.parquet, so a
second call only reports).
"""

import argparse

from udqd.experiments import penalty_sweep, report
from udqd.experiments.runner import close, connect, run_specs
from udqd.experiments.store import RunStore

WEIGHTS = (0.0, 0.5, 1.0, 2.0, 5.0)


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="udqd-out/airfoil-sweep")
    p.add_argument("--replicates", type=int, default=3)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--weights", type=float, nargs="+", default=WEIGHTS)
    a = p.parse_args()
    specs = penalty_sweep.specs("airfoil", a.replicates, weights=a.weights)
    store = RunStore(a.out)
    with store:
        if {s.key for s in specs} - store.done_keys():
            client = connect(None, a.workers, quiet=True)
            try:
                run_specs(specs, store, client, desc="airfoil penalty sweep")
            finally:
                close(client)
        df = store.rows([s.key for s in specs])
        for path in report.write_penalty_sweep(df, a.out):
            print("wrote", path)
    print(penalty_sweep.summarize(df).to_string())


if __name__ == "__main__":
    main()
