"""The open-question experiments (chains of decisions, retraction, a noisy
user, Pareto cells) on tiny budgets, the Pareto fronts' invariants, and
the experiment registry (no cluster)."""

import argparse

import numpy as np
import pandas as pd
import pytest

from udqd import pareto
from udqd.users import ExitSelector
from udqd.experiments import decisions, jobs, noisy_user, registry, retraction, runs
from udqd.experiments import pareto as pareto_experiment

TINY = dict(generations=96, generations_after=48)


@pytest.fixture(scope="module")
def first():
    """Replicate 0's first iteration of the planning task and its map + T̂."""
    state = runs.first_iteration("planning", 0, TINY["generations"], 0)
    return state, runs.fit_projection("planning", 0, state)


def _run(specs, first):
    state, projection = first
    rows = []
    for j in specs:
        assert isinstance(j, jobs.Job)
        rows += jobs.run_job(j, state, projection)
    return pd.DataFrame(rows)


# -- the registry and the command line -------------------------------------------


def test_every_experiment_is_registered_once_with_a_writer():
    found = registry.experiments()
    assert list(found) == ["table1", "penalty-sweep", "mutation-sweep", "behaviour", "decisions", "retraction",
                           "noisy-user", "pareto"]
    for e in found.values():
        assert callable(e.specs) and callable(e.write) and e.help
    with pytest.raises(ValueError, match="experiment must be one of"):
        registry.get("tabel1")


def test_command_line_builds_each_new_experiments_runs():
    from udqd.experiments.cli import _specs, add_parser

    p = argparse.ArgumentParser()
    add_parser(p.add_subparsers())
    quick = {name: _specs(p.parse_args(["experiment", name, "--quick", "--task", "planning"]))
             for name in ("decisions", "retraction", "noisy-user", "pareto")}
    assert [len(v) for v in quick.values()] == [3, 1, 3, 4]
    chosen = _specs(p.parse_args(["experiment", "decisions", "--task", "control", "--replicates", "2", "--exits",
                                  "2", "--variants", "combined", "combined (behaviour model)"]))
    assert {(j.replicate, j.exit, j.space, j.variant, j.descriptor) for j in chosen} == {
        (r, 2, sp, "combined", d) for r in (0, 1) for sp, d in (("genome", "arc"), ("behaviour", "multiscale"))}
    assert all(j.generations == 2048 and j.generations_after == 4096 for j in chosen)  # the paper's budgets
    noisy = _specs(p.parse_args(["experiment", "noisy-user", "--task", "planning", "--replicates", "1",
                                 "--rates", "0", "0.3", "--kinds", "border"]))
    assert {(j.param("noise"), j.param("p")) for j in noisy} == {("none", 0.0), ("border", 0.3)}
    back = _specs(p.parse_args(["experiment", "retraction", "--task", "control", "--replicates", "1",
                                "--variants", "udhm", "combined (behaviour model)"]))
    assert {(j.variant, j.space, j.descriptor) for j in back} == {
        ("udhm", "genome", "arc"), ("combined", "behaviour", "multiscale")}
    with pytest.raises(ValueError, match="--exits"):
        _specs(p.parse_args(["experiment", "pareto", "--exits", "0"]))
    with pytest.raises(ValueError, match="maze task"):
        decisions.specs("airfoil", 1)


def test_job_keys_are_settings_and_rows_have_their_own():
    a = decisions.specs("planning", 1, exits=(1,), quick=True)[0]
    b = decisions.specs("planning", 1, exits=(1,), quick=True, penalty_weight=5.0)[0]
    assert a.key != b.key and len(set(a.row_keys)) == len(a.labels) == decisions.STEPS
    assert a.key == decisions.specs("planning", 1, exits=(1,), quick=True)[0].key  # deterministic
    # The first iteration is Table 1's (one folder could share it).
    t1 = runs.RunSpec("planning", 0, 1, "combined", a.generations, 1, 0.05, 10.0)
    assert a.first_key == t1.first_key
    with pytest.raises(ValueError, match="labels must be distinct"):
        jobs.Job("decisions", "planning", 0, 1, "combined", 1, 1, 0.05, 10.0, ("x", "x"))
    with pytest.raises(ValueError, match="not a step"):
        a.row_key("step9")


def test_moved_report_writers_keep_their_old_names():
    from udqd.experiments import report, table1

    with pytest.warns(DeprecationWarning, match="moved"):
        assert report.write_table1 is table1.write_report
    with pytest.raises(AttributeError):
        report.write_nothing  # noqa: B018


# -- the experiments on tiny budgets ------------------------------------------------


def test_a_chain_of_decisions_measures_every_step(first, tmp_path):
    specs = decisions.specs("planning", 1, exits=(1,), combinations=(("genome", "combined"), ("genome", "none")),
                            **TINY)
    df = _run(specs, first)
    assert len(df) == 2 * decisions.STEPS and set(df["label"]) == set(decisions.LABELS)
    assert df["run_key"].is_unique
    for _, g in df.groupby("variant"):
        g = g.sort_values("step")
        # The conjunction narrows: never more correct elites than decision 1 alone.
        assert (g["correct"] <= g["correct_d1"] + 1e-9).all()
        assert (g["correct"] + g["incorrect"] - g["coverage"]).abs().max() < 1e-9
        stopped = g["stopped"].to_numpy()
        assert not stopped[0] and (np.diff(stopped.astype(int)) >= 0).all()  # a chain stays stopped
        assert (g.loc[g["stopped"], "correct"] == 0).all()
        assert (g.loc[~g["stopped"], "selected"] >= 1).all() and g.loc[g["stopped"], "selected"].isna().all()
    # Decision 1 selects exit 1's elites of the first iteration's archive.
    s = jobs.session(specs[0], first[0])
    assert (df.loc[df["step"] == 1, "selected"] == ExitSelector(1, 1)(s.archive).sum()).all()
    summary = decisions.summarize(df)
    first_share = jobs.measure(s.archive, ExitSelector(1, 1))["correct"]
    assert np.allclose(summary.loc[summary["step"] == 1, "selected"], first_share)
    written = decisions.write_report(df, tmp_path)
    md = (tmp_path / "decisions.md").read_text()
    assert {p.name for p in written} == {"decisions.md", "decisions.png", "decisions.svg"}
    assert "| Path planning | combined |" in md and "1 replicates × ring-1 exits [1]" in md


def test_retraction_measures_both_branches_at_the_same_generations(first, tmp_path):
    specs = retraction.specs("planning", 1, exits=(1,), variants=("combined",), every=16, **TINY)
    df = _run(specs, first)
    ticks = retraction.checkpoints(TINY["generations_after"], 16)
    assert ticks == (0, 16, 32, 48)
    for arm in retraction.ARMS:
        assert sorted(df.loc[df["arm"] == arm, "since_retraction"]) == list(ticks)
    assert df["coverage"].between(0, 100).all() and df["drift"].between(0, 1).all()
    rec = retraction.recovery(df)
    assert len(rec) == 1 and np.isclose(rec["gap at end"].iloc[0],
                                        rec["retracted, end"].iloc[0] - rec["never, end"].iloc[0])
    # What the archive keeps of decision 2: its conjunction's share at the retraction and at the ends.
    at = df[(df["arm"] == "retracted") & (df["since_retraction"] == 0)]["correct_d2"].iloc[0]
    end = df[(df["arm"] == "never") & (df["since_retraction"] == 48)]["correct_d2"].iloc[0]
    assert rec["d2 at retraction"].iloc[0] == at and rec["d2 never, end"].iloc[0] == end
    retraction.write_report(df, tmp_path)
    assert "## Does the archive return to what decision 1 alone gives?" in (tmp_path / "retraction.md").read_text()


def test_mislabel_flips_the_given_share_uniformly_or_at_the_border():
    rng = np.random.default_rng(0)
    x = np.linspace(0, 1, 100)
    coords = np.stack([x, np.zeros(100)], axis=1)
    mask = x < 0.5  # the border lies between elites 49 and 50
    assert (noisy_user.mislabel(mask, 0.0, "uniform", rng=rng) == mask).all()
    u = noisy_user.mislabel(mask, 0.1, "uniform", rng=rng)
    assert (u != mask).sum() == 10
    b = noisy_user.mislabel(mask, 0.04, "border", coords)
    assert set(np.flatnonzero(b != mask)) == {48, 49, 50, 51}
    with pytest.raises(ValueError, match="p must be"):
        noisy_user.mislabel(mask, 1.5, "uniform")
    with pytest.raises(ValueError, match="kind must be"):
        noisy_user.mislabel(mask, 0.1, "sideways")
    with pytest.raises(ValueError, match="coords must have shape"):
        noisy_user.mislabel(mask, 0.1, "border", coords[:5])


def test_a_noisy_user_two_rounds(first, tmp_path):
    specs = noisy_user.specs("planning", 1, exits=(1,), rates=(0.0, 0.2), kinds=("border",), **TINY)
    df = _run(specs, first)
    assert sorted(zip(df["noise"], df["round"])) == [("border", 1), ("border", 2), ("none", 1), ("none", 2)]
    assert (df.loc[df["noise"] == "none", "mislabelled"] == 0).all()
    assert (df.loc[df["noise"] == "border", "mislabelled"] > 0).all()
    rep = noisy_user.repair(noisy_user.summarize(df))
    assert list(rep["noise"]) == ["none", "border"]  # the exact user first
    noisy_user.write_report(df, tmp_path)
    assert "## Does a second round repair" in (tmp_path / "noisy-user.md").read_text()


def test_a_noisy_user_and_a_retraction_on_the_behaviour_model(first, tmp_path):
    state, genome_projection = first
    behaviour = "combined (behaviour model)"
    noisy = noisy_user.specs("planning", 1, exits=(1,), variants=(behaviour,), rates=(0.2,), kinds=("border",),
                             **TINY)
    back = retraction.specs("planning", 1, exits=(1,), variants=(behaviour,), every=48, **TINY)
    for j in noisy + back:
        assert (j.variant, j.space, j.descriptor) == ("combined", "behaviour", "arc")
    genome = noisy_user.specs("planning", 1, exits=(1,), rates=(0.2,), kinds=("border",), **TINY)[0]
    assert noisy[0].projection_key != genome.projection_key and noisy[0].first_key == genome.first_key
    projection = runs.fit_projection("planning", 0, state, space="behaviour")
    assert projection["training_genomes"].shape[1] != genome_projection["training_genomes"].shape[1]
    df = _run(noisy, (state, projection))
    assert (df["mislabelled"] > 0).all() and df["drift"].between(0, 1).all()
    assert set(noisy_user.summarize(df)["variant"]) == {behaviour}
    noisy_user.write_report(df, tmp_path)
    assert f"| Path planning | {behaviour} | border | 20 % |" in (tmp_path / "noisy-user.md").read_text()
    df = _run(back, (state, projection))
    assert sorted(df["since_retraction"]) == [0, 0, 48, 48]
    assert list(retraction.recovery(df)["variant"]) == [behaviour]
    retraction.write_report(df, tmp_path)
    assert f"| Path planning | {behaviour} |" in (tmp_path / "retraction.md").read_text()
    fronts = pareto_experiment.specs("planning", 1, exits=(1,), variants=("combined-pareto (behaviour model)",),
                                     **TINY)
    assert [(j.variant, j.space) for j in fronts] == [("combined-pareto", "behaviour")]
    df = _run(fronts, (state, projection))
    assert df["front_correct"].iloc[0] >= df["correct"].iloc[0] - 1e-9
    pareto_experiment.write_report(df, tmp_path)
    md = (tmp_path / "pareto.md").read_text()
    assert "| | Pareto cells, behaviour model | paper, combined |" in md
    assert "Pareto cells, behaviour model: the fronts hold a correct member" in md
    with pytest.raises(ValueError, match="maze task"):
        pareto_experiment.specs("airfoil", 1, variants=(behaviour,))


def test_pareto_run_and_its_report(first, tmp_path):
    from udqd.experiments.runs import continue_run, fit_selection

    state, projection = first
    fitted = fit_selection("planning", 0, state, 1, projection=projection)
    rows = []
    for s in pareto_experiment.specs("planning", 1, exits=(1,), **TINY):
        rows += jobs.run_job(s, state, projection) if isinstance(s, jobs.Job) else [continue_run(s, state, fitted)]
    df = pd.DataFrame(rows)
    assert list(df["variant"]) == list(pareto_experiment.VARIANTS)
    par = df[df["variant"] == "combined-pareto"].iloc[0]
    # The fronts hold at least what the archive shows.
    assert par["front_correct"] >= par["correct"] - 1e-9 and 1 <= par["front_size"] <= pareto.CAPACITY
    pareto_experiment.write_report(df, tmp_path)
    md = (tmp_path / "pareto.md").read_text()
    assert "| | weighted (paper w_p) | weight-free: feasibility | weight-free: drift-first | Pareto cells |" in md


# -- the Pareto cells ---------------------------------------------------------------


def test_non_dominated_and_crowding_by_hand():
    f = np.array([1.0, 2.0, 3.0, 2.0, 1.0, 4.0])
    d = np.array([0.9, 0.5, 0.1, 0.6, 0.9, 0.1])
    # 3 is dominated by 1, 4 repeats 0, 5 is dominated by 2.
    assert list(pareto.non_dominated(f, d)) == [True, True, True, False, False, False]
    cd = pareto.crowding_distance(f[:3], d[:3])
    assert np.isinf(cd[0]) and np.isinf(cd[2]) and np.isclose(cd[1], (3 - 1) / 2 + (0.9 - 0.1) / 0.8)


def test_pareto_cells_keep_a_bounded_front_and_show_the_least_drift_near_the_best():
    cells = pareto.ParetoCells(capacity=3, tolerance=0.5)
    rec = lambda f: {"solution": np.array(f)[:, None], "objective": np.array(f)}  # noqa: E731
    f = [10.0, 12.0, 14.0, 20.0, 30.0]
    d = [0.9, 0.7, 0.3, 0.2, 0.0]
    changed = cells.offer([7] * 5, rec(f), f, d)
    front = cells.fronts[7]
    # All five are non-dominated; crowding prunes 12 (0.87), then 20 (1.13
    # against 14's 1.28); the two ends are never pruned.
    assert changed == {7} and sorted(front["_f"]) == [10.0, 14.0, 30.0]
    # Within 50 % of the best (10): objective <= 15, so 10 or 14; 14 has the less drift.
    assert cells.contents()["objective"].tolist() == [14.0]
    # A dominated candidate changes nothing.
    assert cells.offer([7], rec([40.0]), [40.0], [0.5]) == set()
    with pytest.raises(ValueError, match="capacity"):
        pareto.ParetoCells(capacity=0)
    with pytest.raises(ValueError, match="tolerance"):
        pareto.ParetoCells(tolerance=float("nan"))


def test_pareto_variant_in_a_session_shows_fronts_representatives():
    import udqd

    s = udqd.DesignSession(udqd.tasks.PathPlanning(), seed=0)
    s.illuminate(64, progress=False)
    mask = udqd.users.ExitSelector(1)(s.archive)
    s.select(mask, variant="pareto")
    s.illuminate(32, progress=False)
    d = s.archive.data("dict")
    assert len(d["solution"]) == len(s.pareto.fronts)
    # The archive's objective is the raw one, its penalty the drift.
    assert np.allclose(d["objective"], d["raw_objective"])
    dec = s.decisions[0]
    assert np.allclose(d["penalty"], dec.drift(d["solution"]), atol=1e-9)
    assert (s.pareto.sizes() <= pareto.CAPACITY).all()
