import numpy as np
import pandas as pd
import pytest

import udqd
from udqd.experiments import run_table1, summarize

# Table 1 of the paper (Hagg et al. 2019), typed in from the paper's LaTeX:
# medians of correct %, incorrect % and drift; "-" = no drift without a model.
PAPER = {
    ("planning", "correct"): {"none": 33, "udhm": 58, "seeding": 65, "combined": 72},
    ("planning", "incorrect"): {"none": 66, "udhm": 39, "seeding": 18, "combined": 7},
    ("planning", "drift"): {"none": None, "udhm": 0.01, "seeding": 0.17, "combined": 0.00},
    ("control", "correct"): {"none": 33, "udhm": 60, "seeding": 44, "combined": 60},
    ("control", "incorrect"): {"none": 66, "udhm": 39, "seeding": 52, "combined": 36},
    ("control", "drift"): {"none": None, "udhm": 0.03, "seeding": 0.48, "combined": 0.02},
}
VARIANTS = ("none", "udhm", "seeding", "combined")


def _counting_runs(monkeypatch):
    """Count MapElites.run calls (first iterations and continuations)."""
    calls = []
    real = udqd.MapElites.run

    def run(self, generations, *args, **kwargs):
        calls.append(int(generations))
        return real(self, generations, *args, **kwargs)

    monkeypatch.setattr(udqd.MapElites, "run", run)
    return calls


def test_table1_small_budget_and_resume(tmp_path, monkeypatch):
    out = tmp_path / "runs.csv"
    calls = _counting_runs(monkeypatch)
    kw = dict(replicates=1, exits=(1,), generations=150, generations_after=40, out=out, progress=False)
    df = run_table1("planning", **kw)
    # One first iteration shared by the four variants, then one continuation each.
    assert calls == [150, 40, 40, 40, 40]
    assert sorted(df["variant"]) == sorted(VARIANTS)
    assert df["correct"].between(0, 100).all() and df["drift"].between(0, 1).all()
    seeded = df.set_index("variant")
    # Seeding starts from the selection only: nothing incorrect is carried over.
    assert seeded.loc["combined", "incorrect"] <= seeded.loc["none", "incorrect"]
    # Resuming runs nothing: every (replicate, exit, variant) is on disk.
    calls.clear()
    again = run_table1("planning", **kw)
    assert calls == []
    key = ["replicate", "exit", "variant"]
    pd.testing.assert_frame_equal(again.sort_values(key).reset_index(drop=True)[df.columns],
                                  df.sort_values(key).reset_index(drop=True), check_dtype=False)
    table = summarize(df)
    assert np.isfinite(table.loc[("planning", "correct"), "none"])


def test_summarize_takes_medians_beside_the_paper():
    rows = [dict(task="planning", replicate=r, exit=1, variant=v, correct=c, incorrect=100 - c,
                 drift=d, elites=10) for v in VARIANTS for r, c, d in zip(range(3), (1.0, 2.0, 10.0), (0.0, 0.0, 0.9))]
    table = summarize(pd.DataFrame(rows))
    for v in VARIANTS:
        assert table.loc[("planning", "correct"), v] == 2.0  # median of 1, 2, 10 (mean 4.33)
        assert table.loc[("planning", "incorrect"), v] == 98.0
        assert table.loc[("planning", "drift"), v] == 0.0  # median of 0, 0, 0.9
    assert "control" not in table.index.get_level_values(0)


def test_paper_columns_are_the_papers_table():
    rows = [dict(task=t, replicate=0, exit=1, variant=v, correct=1.0, incorrect=1.0, drift=0.1, elites=1)
            for t in ("planning", "control") for v in VARIANTS]
    table = summarize(pd.DataFrame(rows))
    assert set(table.index) == set(PAPER)
    for (task, metric), paper in PAPER.items():
        for v, want in paper.items():
            got = table.loc[(task, metric), f"{v} (paper)"]
            if want is None:
                assert got is None or np.isnan(got)
            else:
                assert got == pytest.approx(want), (task, metric, v)


def test_robot_replicates_start_at_the_papers_headings_and_seeds(monkeypatch):
    """Replicate r starts at heading 30° + 60°·r with seed r (docs/design.md §7).
    Zero generations: nothing is run, so every row records an empty selection."""
    seen = []
    real = udqd.MapElites.run

    def run(self, generations, *args, **kwargs):
        seen.append((self.task.heading_deg, self.seed, int(generations)))
        return real(self, generations, *args, **kwargs)

    monkeypatch.setattr(udqd.MapElites, "run", run)
    df = run_table1("control", replicates=3, exits=(1,), generations=0, generations_after=0, progress=False)
    assert seen == [(30.0, 0, 0), (90.0, 1, 0), (150.0, 2, 0)]
    assert len(df) == 12 and df["correct"].isna().all() and (df["selected"] == 0).all()
