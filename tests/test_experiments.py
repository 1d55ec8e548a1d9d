import numpy as np
import pandas as pd

from udqd.experiments import run_table1, summarize
from udqd.experiments.table1 import COLUMNS


def test_table1_small_budget_and_resume(tmp_path):
    out = tmp_path / "runs.csv"
    df = run_table1("planning", replicates=1, exits=(1,), generations=150, generations_after=40,
                    out=out, progress=False)
    assert list(df.columns) == COLUMNS
    assert sorted(df["variant"]) == ["combined", "none", "seeding", "udhm"]
    assert df["correct"].between(0, 100).all() and df["drift"].between(0, 1).all()
    seeded = df.set_index("variant")
    # Seeding starts from the selection only: nothing incorrect is carried over.
    assert seeded.loc["combined", "incorrect"] <= seeded.loc["none", "incorrect"]
    # Resuming runs nothing new: the CSV rows are returned as they are.
    again = run_table1("planning", replicates=1, exits=(1,), generations=150, generations_after=40,
                       out=out, progress=False)
    pd.testing.assert_frame_equal(again.reset_index(drop=True), pd.read_csv(out))
    table = summarize(df)
    assert table.loc[("planning", "correct"), "combined (paper)"] == 72
    assert np.isfinite(table.loc[("planning", "correct"), "none"])
