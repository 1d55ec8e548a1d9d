"""The experiment protocols, their summaries and reports (no cluster)."""

import numpy as np
import pandas as pd
import pytest
from scipy.stats import ks_2samp

from udqd.experiments import table1
from udqd.experiments import mutation_sweep, penalty_sweep
from udqd.experiments.exit_rules import first_goal_exits, resample
from udqd.experiments.runs import RunSpec, budget
from udqd.experiments.stats import ks_table, quantiles, stars


def _spec(**kw):
    d = dict(task="planning", replicate=0, exit=1, variant="udhm", generations=100, generations_after=20,
             mutation_rate=0.05, penalty_weight=10.0)
    d.update(kw)
    return RunSpec(**d)


def test_run_key_holds_every_setting():
    a = _spec()
    # Equal settings written differently are the same run.
    assert _spec(replicate=np.int64(0), penalty_weight=10, mutation_rate=0.05).key == a.key
    for change in [dict(generations=101), dict(generations_after=21), dict(mutation_rate=0.02),
                   dict(penalty_weight=0.0), dict(seed=1), dict(exit=2), dict(variant="combined"),
                   dict(replicate=1), dict(task="control"), dict(exit_rule="crossing+first-goal"),
                   dict(version="0.0.0")]:
        assert _spec(**change).key != a.key, change
    # Runs of one first iteration share it; of one exit, the model too.
    assert _spec(variant="seeding", mutation_rate=0.08).first_key == a.first_key
    assert _spec(variant="seeding", mutation_rate=0.08).model_key == a.model_key
    assert _spec(exit=2).model_key != a.model_key and _spec(exit=2).first_key == a.first_key
    assert _spec(generations=50).first_key != a.first_key
    # Children per generation: the paper's 32 is the default and keeps the key; any other is a new
    # run with its own first iteration.
    assert _spec(children=32).key == a.key and _spec(children=32).children is None
    assert "children" not in a.settings()
    thirty = _spec(children=30)
    assert thirty.key != a.key and thirty.first_key != a.first_key and thirty.settings()["children"] == 30


def test_children_per_generation_reach_both_iterations():
    import json

    from udqd.experiments.runs import continue_run, fit_selection, first_iteration, with_children

    state = first_iteration("planning", 0, 20, 0, children=30)
    assert json.loads(str(state["config"]))["batch_size"] == 30
    spec = with_children(table1.specs("planning", 1, exits=(1,), variants=("udhm",), distances=(0.05,),
                                      generations=20, generations_after=5), 30)[0]
    assert spec.children == 30
    row = continue_run(spec, state, fit_selection("planning", 0, state, 1))
    assert row["children"] == 30 and row["run_key"] == spec.key
    # The row records the BLAS kernels its model was computed with (here: this process's).
    from udqd.experiments import blas

    assert row["blas"] == blas.kernels() and row["blas"] != blas.NOT_RECORDED
    # A first iteration of another batch size is refused, not silently resumed.
    paper = table1.specs("planning", 1, exits=(1,), variants=("udhm",), distances=(0.05,), generations=20,
                         generations_after=5)[0]
    with pytest.raises(ValueError, match="made 30 children per generation, the run's settings say 32"):
        continue_run(paper, state, fit_selection("planning", 0, state, 1))


@pytest.mark.parametrize("bad", [dict(variant="both"), dict(generations=-1), dict(generations_after=-5),
                                 dict(exit=0), dict(mutation_rate=float("nan")), dict(penalty_weight=-1),
                                 dict(task="walking"), dict(exit_rule="mine"), dict(children=0),
                                 dict(children=2.5), dict(children=True)])
def test_run_spec_rejects_bad_settings(bad):
    with pytest.raises(ValueError):
        _spec(**bad)


def test_protocol_sizes_follow_the_paper():
    t1 = table1.specs("control", 6)
    assert len(t1) == 6 * 3 * 4 * 4
    assert sorted({s.mutation_rate for s in t1}) == [1e-5, 1e-4, 1e-3, 1e-2]
    assert {(s.generations, s.generations_after, s.penalty_weight) for s in t1} == {(2048, 4096, 200.0)}
    assert len({s.first_key for s in t1}) == 6 and len({s.model_key for s in t1}) == 18
    ms = mutation_sweep.specs("planning", 6)
    assert len(ms) == 18 * (1 + 9 * 3)
    assert {s.mutation_rate for s in ms if s.variant == "none"} == {0.05}
    # Table 1's planning runs (except none off 5 %) are part of the sweep.
    assert {s.key for s in table1.specs("planning", 6) if s.variant != "none"} <= {s.key for s in ms}
    ps = penalty_sweep.specs("planning", 6)
    assert {0.0, 10.0, 200.0} <= {s.penalty_weight for s in ps} and max(s.penalty_weight for s in ps) == 500
    assert {s.mutation_rate for s in ps} == {0.05} and {s.variant for s in ps} == {"udhm"}
    assert sorted(s.exit for s in ps if s.penalty_weight == 0) == [1, 1, 2, 2, 3, 3]
    assert budget("planning", quick=True) == (1024, 256)
    with pytest.raises(ValueError):
        table1.specs("planning", 0)
    with pytest.raises(ValueError):
        penalty_sweep.specs("planning", 1, weights=(1, 2))


def test_quantiles_match_matlab_prctile():
    # MATLAB prctile([1 2 3 4], 25) = 1.5, median 2.5, prctile(.., 75) = 3.5.
    assert quantiles([4, 1, 3, 2, np.nan]) == (2.5, 1.5, 3.5)
    assert all(np.isnan(quantiles([np.nan])))


def _rows(task, rates, values):
    """Run rows: values[variant][rate] = list of per-run (correct, incorrect, drift)."""
    rows = []
    for v, per_rate in values.items():
        for rate, runs in zip(rates, per_rate):
            for i, (c, ic, d) in enumerate(runs):
                rows.append(dict(task=task, replicate=i, exit=1, variant=v, generations=10, generations_after=5,
                                 mutation_rate=rate, penalty_weight=10.0, seed=0, exit_rule="crossing",
                                 version="x", run_key=f"{task}{v}{rate}{i}", correct=c, incorrect=ic, drift=d,
                                 elites=100, selected=10, seconds=1.0))
    return pd.DataFrame(rows)


def test_table1_aggregations_by_hand():
    rates = table1.DISTANCES["planning"]
    # Per distance, three runs; medians 10, 20, 30, 40 for correct → paper aggregation 25;
    # at 5 % (the third distance) the single-distance median is 30.
    runs = lambda m: [(m - 1, 50, 0.2), (m, 60, 0.1), (m + 5, 70, 0.3)]
    vals = {v: [runs(10), runs(20), runs(30), runs(40)] for v in ("none", "udhm", "seeding", "combined")}
    df = _rows("planning", rates, vals)
    paper = table1.summarize(df, "paper")
    single = table1.summarize(df, "single")
    assert paper.loc[("planning", "correct"), "udhm"] == pytest.approx(25.0)
    assert single.loc[("planning", "correct"), "udhm"] == pytest.approx(30.0)
    assert paper.loc[("planning", "incorrect"), "combined"] == pytest.approx(60.0)
    assert paper.loc[("planning", "drift"), "seeding"] == pytest.approx(0.2)
    assert paper.loc[("planning", "correct"), "combined (paper)"] == 72
    assert paper.loc[("planning", "correct"), "runs"] == 3
    with pytest.raises(ValueError):
        table1.summarize(df, "mean")


def test_table1_paper_aggregation_is_the_mean_of_the_per_distance_medians():
    # Three distances with an uneven spread of medians (10, 20, 90): their mean
    # is 40, their median 20; within each distance the runs' mean (m + 8) is
    # not their median (m) either.
    rates = table1.DISTANCES["planning"][:3]
    runs = lambda m: [(m - 1, 50, 0.1), (m, 60, 0.2), (m + 25, 70, 0.9)]
    variants = ("none", "udhm", "seeding", "combined")
    df = _rows("planning", rates, {v: [runs(10), runs(20), runs(90)] for v in variants})
    paper = table1.summarize(df, "paper")
    assert paper.loc[("planning", "correct"), "combined"] == pytest.approx(40.0)
    assert paper.loc[("planning", "incorrect"), "udhm"] == pytest.approx(60.0)
    assert paper.loc[("planning", "drift"), "none"] == pytest.approx(0.2)


def test_ks_column_on_a_fixed_table():
    sep = [(float(i), 0.0, 0.0) for i in range(6)]
    high = [(float(10 + i), 0.0, 0.0) for i in range(6)]
    df = _rows("planning", [0.01, 0.05], {"combined": [sep, sep], "seeding": [high, sep]})
    ks = ks_table(df).set_index("mutation_rate")
    # Completely separated samples of 6 and 6: D = 1, exact p = 2 / C(12, 6).
    assert ks.loc[0.01, "correct D"] == 1.0
    assert ks.loc[0.01, "correct p"] == pytest.approx(2 / 924)
    assert ks.loc[0.01, "correct sig"] == "**"
    assert ks.loc[0.05, "correct D"] == 0.0 and ks.loc[0.05, "correct sig"] == ""
    assert ks.loc[0.05, "correct p"] == pytest.approx(ks_2samp([0, 1, 2, 3, 4, 5], [0, 1, 2, 3, 4, 5]).pvalue)
    assert stars(0.04) == "*" and stars(0.001) == "**" and stars(0.5) == "" and stars(np.nan) == ""


def test_penalty_changes_against_weight_zero_of_the_same_replicate():
    df = pd.DataFrame([
        dict(task="planning", replicate=0, penalty_weight=0.0, correct=30.0, incorrect=60.0, drift=0.5),
        dict(task="planning", replicate=0, penalty_weight=10.0, correct=50.0, incorrect=20.0, drift=0.1),
        dict(task="planning", replicate=1, penalty_weight=0.0, correct=20.0, incorrect=70.0, drift=0.6),
        dict(task="planning", replicate=1, penalty_weight=10.0, correct=21.0, incorrect=69.0, drift=0.5),
    ])
    ch = penalty_sweep.changes(df).set_index(["replicate", "penalty_weight"])
    assert ch.loc[(0, 10.0), "d_correct"] == 20.0 and ch.loc[(0, 10.0), "d_incorrect"] == -40.0
    assert ch.loc[(1, 10.0), "d_correct"] == 1.0 and ch.loc[(1, 0.0), "d_correct"] == 0.0
    s = penalty_sweep.summarize(df).set_index("penalty_weight")
    assert s.loc[10.0, "d_correct"] == pytest.approx(10.5) and s.loc[10.0, "runs"] == 2


def test_report_layout(tmp_path):
    rates = table1.DISTANCES["planning"]
    runs = [(40.0, 10.0, 0.05), (42.0, 12.0, 0.07), (44.0, 14.0, 0.09)]
    df = _rows("planning", rates, {v: [runs] * 4 for v in ("none", "udhm", "seeding", "combined")})
    written = table1.write_report(df, tmp_path)
    assert {p.name for p in written} == {"table1.md", "table1.png", "table1.svg"}
    md = (tmp_path / "table1.md").read_text()
    heads = [l for l in md.splitlines() if l.startswith("## ")]
    assert heads == ["## The paper's aggregation (headline)", "## One mutation distance",
                     "## Per distance: medians [25 %, 75 %]"]
    assert "| | none | UDHM | Seeding | Combined |" in md
    assert "| **Path planning** (3 runs per cell) |" in md
    # ours (paper): median 42 at every distance; drift of none is "–" as in the paper.
    assert "| correct % | 42.0 (33) | 42.0 (58) | 42.0 (65) | 42.0 (72) |" in md
    assert "| drift | – (–) | 0.070 (0.01) | 0.070 (0.17) | 0.070 (0.00) |" in md
    # MATLAB prctile of 40, 42, 44: points at 16.7 %, 50 %, 83.3 %; 25 % → 40 + 2 * (25 - 16.7) / 33.3.
    assert "| planning | 5 % | UDHM | 3 | 42.0 [40.5, 43.5] |" in md
    assert "Combined: 42.0 vs 72 (off by -30)" in md
    assert (tmp_path / "table1.svg").read_text().lstrip().startswith("<?xml")

    sweep = _rows("planning", [0.01, 0.05], {"combined": [runs, runs], "seeding": [runs, [(90.0, 0, 0.5)] * 3],
                                              "none": [runs, runs]})
    mutation_sweep.write_report(sweep, tmp_path)
    md = (tmp_path / "mutation_sweep.md").read_text()
    assert "## Two-sample Kolmogorov–Smirnov test, combined vs seeding" in md
    assert "| planning | 5 % | 1.00, 0.1 |" in md  # 3 vs 3 separated: p = 2 / C(6, 3) = 0.1, not < 0.05
    assert (tmp_path / "mutation_sweep.png").stat().st_size > 0

    pen = df[df["variant"] == "udhm"].copy()
    pen["penalty_weight"] = np.repeat([0.0, 10.0, 200.0, 500.0], 3)
    penalty_sweep.write_report(pen, tmp_path)
    md = (tmp_path / "penalty_sweep.md").read_text()
    assert "| task | w_p | runs | Δ correct (pp) | Δ incorrect (pp) | drift |" in md
    assert "| planning | 10 | 3 | 0.0 [0.0, 0.0] | 0.0 [0.0, 0.0] |" in md


def test_reports_name_the_blas_kernels_and_warn_when_they_are_mixed(tmp_path):
    runs = [(40.0, 10.0, 0.05), (42.0, 12.0, 0.07), (44.0, 14.0, 0.09)]
    df = _rows("planning", [table1.SINGLE_DISTANCE["planning"]],
               {v: [runs] for v in ("none", "udhm", "seeding", "combined")})
    warning = "These runs mix"
    # Rows from before udqd recorded kernels.
    table1.write_report(df, tmp_path)
    md = (tmp_path / "table1.md").read_text()
    assert "- BLAS kernels of the selection model: `not recorded`" in md and warning not in md
    # One set: named, no warning.
    df["blas"] = "openblas 0.3.30 SkylakeX"
    table1.write_report(df, tmp_path)
    md = (tmp_path / "table1.md").read_text()
    assert "- BLAS kernels of the selection model: `openblas 0.3.30 SkylakeX`\n" in md and warning not in md
    # Two sets, or a set and rows without one: both named, and the warning.
    for other in ("openblas 0.3.30 Haswell", None):
        df.loc[df["variant"] == "udhm", "blas"] = other
        penalty_sweep.write_report(df, tmp_path)
        md = (tmp_path / "penalty_sweep.md").read_text()
        sets = sorted([other or "not recorded", "openblas 0.3.30 SkylakeX"])
        assert f"kernels of the selection model: `{sets[0]}` and `{sets[1]}`\n" in md
        assert "**These runs mix 2 sets of BLAS kernels**" in md


def test_blas_kernels_are_this_process_s_libraries():
    from threadpoolctl import threadpool_info

    from udqd.experiments import blas

    libs = [i for i in threadpool_info() if i["user_api"] == "blas"]
    got = blas.kernels()
    for lib in libs:
        assert f"{lib['internal_api']} {lib['version']}" in got
    assert got == blas.join([got, got])
    # A run's processes: each library once, in a fixed order; 0-d arrays as Dask hands them over.
    assert blas.join([np.array("b 1 X; a 2 Y"), None, "a 2 Y"]) == "a 2 Y; b 1 X"
    assert blas.join([None]) == ""


def test_a_single_distance_table_has_no_paper_aggregation(tmp_path):
    runs = [(40.0, 10.0, 0.05), (42.0, 12.0, 0.07), (44.0, 14.0, 0.09)]
    df = _rows("planning", [table1.SINGLE_DISTANCE["planning"]],
               {v: [runs] for v in ("none", "udhm", "seeding", "combined")})
    table1.write_report(df, tmp_path)
    md = (tmp_path / "table1.md").read_text()
    assert "## The paper's aggregation" not in md and "the paper's aggregation" in md
    assert "| correct % | 42.0 (33) | 42.0 (58) | 42.0 (65) | 42.0 (72) |" in md


def test_table1_distances_single_runs_a_quarter_of_the_runs():
    import argparse

    from udqd.experiments.cli import _specs, add_parser

    p = argparse.ArgumentParser()
    add_parser(p.add_subparsers())
    full = _specs(p.parse_args(["table1", "--task", "both"]))
    one = _specs(p.parse_args(["experiment", "table1", "--distances", "single"]))
    assert len(one) * 4 == len(full) == 2 * 4 * 6 * 3 * 4
    assert {(s.task, s.mutation_rate) for s in one} == {("planning", 0.05), ("control", 0.01)}
    # --penalty-weight: the paper's weights by default, any w >= 0 recorded in every run (its own keys).
    assert {(s.task, s.penalty_weight) for s in full} == {("planning", 10.0), ("control", 200.0)}
    half = _specs(p.parse_args(["table1", "--task", "planning", "--penalty-weight", "0.5"]))
    assert {s.penalty_weight for s in half} == {0.5}
    assert not {s.key for s in half} & {s.key for s in full}
    for bad in ("-1", "nan", "inf"):
        with pytest.raises(ValueError, match="--penalty-weight"):
            _specs(p.parse_args(["table1", "--penalty-weight", bad]))
    with pytest.raises(SystemExit):  # the sweep sets its own weights
        p.parse_args(["experiment", "penalty-sweep", "--penalty-weight", "1"])


def test_authors_exit_rule_by_hand():
    c = np.array([200.0, 200.0])
    up = np.array([c, c + [0, -40], c + [0, -60], c + [0, -120]])           # out through exit 1 (200, 150)
    near2 = np.array([c, c + [20, 12], c + [35, 22]])                        # ends inside ring 1 by exit 2's centre
    nowhere = np.array([c, c + [-10, 0], c + [-20, 0], c + [-21, 0]])        # stays far from every centre
    back = np.array([c + [0, -60], c + [0, -60], c, c + [-39, 25]])          # near exit 1 first, but ends by exit 3
    for path, want in [(up, 1), (near2, 2), (nowhere, 0), (back, 3)]:
        assert first_goal_exits(resample(path[None], 200))[0] == want
    r = resample(np.array([[[0, 0], [3, 0], [3, 4]]], float), 8)
    assert np.allclose(r[0, 0], [0, 0]) and np.allclose(r[0, -1], [3, 4])
    assert np.allclose(np.linalg.norm(np.diff(r[0], axis=0), axis=1), 1.0)
    with pytest.raises(ValueError):
        first_goal_exits(np.zeros((3, 2)))


def test_replicates_differ_by_heading_and_seed():
    import json

    from udqd.experiments.runs import _task, first_iteration

    # Paper §4.1: robot replicates start at 30°, 90°, …, 330°; every replicate has its own seed.
    assert [_task("control", r).heading_deg for r in range(6)] == [30, 90, 150, 210, 270, 330]
    seeds = [json.loads(str(first_iteration("planning", r, 2, 5)["config"]))["seed"] for r in (0, 1)]
    assert seeds == [5, 6]


def test_the_baseline_continues_once_for_all_exits():
    from udqd.experiments.runs import continue_exit_free, continue_run, fit_selection, first_iteration

    # The baseline neither penalises nor seeds: its exits share one continuation key ...
    runs = table1.specs("planning", 1, variants=("none", "udhm"), distances=(0.05,), generations=300,
                        generations_after=40)
    none = [s for s in runs if s.variant == "none"]
    assert len({s.continuation_key for s in none}) == 1 and len({s.key for s in none}) == 3
    from dataclasses import replace

    for change in [dict(mutation_rate=0.02), dict(generations_after=41), dict(generations=301), dict(replicate=1),
                   dict(seed=1), dict(penalty_weight=0.5), dict(children=30)]:
        assert replace(none[0], **change).continuation_key != none[0].continuation_key, change
    assert replace(none[0], exit_rule="crossing+first-goal").continuation_key == none[0].continuation_key
    steered = [s for s in runs if s.variant == "udhm"]
    assert all(s.continuation_key == s.key for s in steered)
    # ... and the shared continuation scores each exit as its own continuation would.
    state = first_iteration("planning", 0, 300, 0)
    shared = continue_exit_free(none[0], state)
    for s in none:
        fitted = fit_selection("planning", 0, state, s.exit)
        own, scored = continue_run(s, state, fitted), continue_run(s, state, fitted, shared, sharers=3)
        for k in ("correct", "incorrect", "drift", "elites", "selected", "objective", "run_key"):
            assert own[k] == scored[k], k
        assert scored["seconds"] >= float(shared["continuation_seconds"]) / 3  # its share of the continuation
    with pytest.raises(ValueError, match="steers the search"):
        continue_exit_free(steered[0], state)
    with pytest.raises(ValueError, match="steers the search"):
        continue_run(steered[0], state, fit_selection("planning", 0, state, 1), shared)


def test_the_exits_share_one_map_and_model():
    """No selection enters the t-SNE map and T̂: the exits of a replicate
    share one projection, and each exit's decision equals its own fit."""
    from dataclasses import replace

    from udqd.experiments.runs import fit_projection, fit_selection, first_iteration

    runs = table1.specs("planning", 1, variants=("udhm",), distances=(0.05,), generations=300, generations_after=40)
    assert len({s.projection_key for s in runs}) == 1 and len({s.model_key for s in runs}) == 3
    for change in [dict(replicate=1), dict(generations=301), dict(seed=1), dict(space="behaviour")]:
        assert replace(runs[0], **change).projection_key != runs[0].projection_key, change
    state = first_iteration("planning", 0, 300, 0)
    projection = fit_projection("planning", 0, state)
    for s in runs:
        own = fit_selection("planning", 0, state, s.exit)
        shared = fit_selection("planning", 0, state, s.exit, projection=projection, sharers=3)
        assert own.keys() == shared.keys()
        for k in own:
            if k != "fit_seconds":
                np.testing.assert_array_equal(own[k], shared[k], err_msg=k)
        assert float(shared["fit_seconds"]) >= float(projection["projection_seconds"]) / 3
