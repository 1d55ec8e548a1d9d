import json

import numpy as np
import pytest

import udqd
from udqd.metrics import selection_metrics
from udqd.users import ExitSelector


def _archive_equal(a, b):
    da, db = a.data("dict"), b.data("dict")
    for k in da:
        np.testing.assert_array_equal(da[k], db[k], err_msg=k)


@pytest.fixture(scope="module")
def first_iteration(tmp_path_factory):
    """A small first iteration, saved, so tests start from the same state."""
    task = udqd.tasks.PathPlanning()
    s = udqd.DesignSession(task, seed=5, n_init=300)
    s.illuminate(600, progress=False)
    path = tmp_path_factory.mktemp("first") / "session"
    s.save(path)
    return task, path


def _fresh(first_iteration):
    task, path = first_iteration
    return udqd.DesignSession.load(path, task)


def test_no_decision_means_no_penalty(first_iteration):
    s = _fresh(first_iteration)
    d = s.archive.data("dict")
    np.testing.assert_array_equal(d["objective"], d["raw_objective"])
    assert np.all(d["penalty"] == 0)
    assert s.iteration == 1 and len(d["index"]) > 200


def test_similarity_map(first_iteration, monkeypatch):
    import udqd.session

    s = _fresh(first_iteration)
    calls = []
    real = udqd.session.project

    def counting(x, **kw):
        calls.append(len(x))
        return real(x, **kw)

    monkeypatch.setattr(udqd.session, "project", counting)
    df = s.similarity_map()
    assert len(df) == len(s.archive)
    assert {"tsne_0", "tsne_1", "objective", "exits_0"} <= set(df.columns)
    # Rows in archive.data() order, the coordinates a t-SNE of the elites.
    np.testing.assert_array_equal(df["index"], s.archive.data("dict")["index"])
    # Cached: a second call projects nothing and gives the same map.
    again = s.similarity_map()
    assert calls == [len(s.archive)]
    np.testing.assert_array_equal(df[["tsne_0", "tsne_1"]], again[["tsne_0", "tsne_1"]])
    # A changed archive is projected again.
    s.illuminate(5, progress=False)
    s.similarity_map()
    assert calls == [len(df), len(s.archive)]


@pytest.mark.parametrize("variant", ["seeding", "combined"])
def test_seeding_leaves_exactly_the_selection(first_iteration, variant):
    s = _fresh(first_iteration)
    d = s.archive.data("dict")
    mask = ExitSelector(1)(s.archive)
    dec = s.select(mask, variant=variant)
    after = s.archive.data("dict")
    np.testing.assert_array_equal(after["index"], d["index"][mask])
    np.testing.assert_array_equal(after["solution"], d["solution"][mask])
    np.testing.assert_array_equal(after["raw_objective"], d["objective"][mask])
    assert np.all(after["exits"][:, 0] == 1)
    if variant == "seeding":  # no penalty
        np.testing.assert_array_equal(after["objective"], d["objective"][mask])
    else:  # and the penalty of the selected elites' drift
        pen = s.penalty_weight * dec.drift(after["solution"])
        np.testing.assert_allclose(after["objective"], d["objective"][mask] * (1 + pen), rtol=1e-12)


def test_udhm_penalises_and_retract_removes_it(first_iteration):
    s = _fresh(first_iteration)
    mask = ExitSelector(2)(s.archive)
    dec = s.select(mask, variant="udhm", penalty_weight=10.0)
    d = s.archive.data("dict")
    assert len(d["index"]) == len(mask)  # udhm keeps the whole archive
    drift = dec.drift(d["solution"])
    np.testing.assert_allclose(d["penalty"], 10.0 * drift, rtol=1e-12)
    np.testing.assert_allclose(d["objective"], d["raw_objective"] * (1 + 10.0 * drift), rtol=1e-12)
    # Deselected elites pay more than selected ones.
    sel = d["exits"][:, 0] == 2
    assert np.median(d["penalty"][sel]) < 1.0 < np.median(d["penalty"][~sel])
    # A second decision adds its term.
    mask2 = ExitSelector(1, ring=2)(s.archive) if (ExitSelector(1, ring=2)(s.archive).any()) else ~mask
    dec2 = s.select(mask2, variant="udhm", penalty_weight=5.0)
    d2 = s.archive.data("dict")
    np.testing.assert_allclose(d2["penalty"], 10.0 * dec.drift(d2["solution"]) + 5.0 * dec2.drift(d2["solution"]), rtol=1e-12)
    s.retract(dec)
    d3 = s.archive.data("dict")
    np.testing.assert_allclose(d3["penalty"], 5.0 * dec2.drift(d3["solution"]), rtol=1e-12)
    s.retract(dec2)
    d4 = s.archive.data("dict")
    np.testing.assert_array_equal(d4["objective"], d4["raw_objective"])
    table = s.decision_table()
    assert list(table["variant"]) == ["udhm", "udhm"] and not table["active"].any()


def test_children_inserted_under_a_decision_keep_raw_and_penalised(first_iteration):
    s = _fresh(first_iteration)
    dec = s.select(ExitSelector(2)(s.archive), variant="udhm", penalty_weight=10.0)
    before = {row.tobytes() for row in s.archive.data("dict")["solution"]}
    s.illuminate(30, progress=False)
    d = s.archive.data("dict")
    assert sum(row.tobytes() not in before for row in d["solution"]) > 10  # children were inserted
    # Every elite, old or newly inserted: raw = the task's objective,
    # penalty = w · drift, objective = raw · (1 + penalty).
    np.testing.assert_allclose(d["raw_objective"], s.task.evaluate(d["solution"]).objective, rtol=1e-12)
    np.testing.assert_allclose(d["penalty"], 10.0 * dec.drift(d["solution"]), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(d["objective"], d["raw_objective"] * (1 + d["penalty"]), rtol=1e-12)


def test_combined_beats_no_selection(first_iteration):
    results = {}
    for variant in ("none", "combined"):
        s = _fresh(first_iteration)
        dec = s.select(ExitSelector(1)(s.archive), variant=variant)
        s.illuminate(600, progress=False)
        results[variant] = selection_metrics(s.archive, 1, dec)
    none, comb = results["none"], results["combined"]
    assert comb["correct"] > none["correct"]
    assert comb["incorrect"] < none["incorrect"]
    assert comb["drift"] < none["drift"]


def test_save_load_continues_identically(first_iteration, tmp_path):
    s = _fresh(first_iteration)
    s.select(ExitSelector(3)(s.archive), variant="combined")
    s.illuminate(30, progress=False)
    s.save(tmp_path / "s")
    s.save(tmp_path / "s")  # overwriting an existing session is fine
    back = udqd.DesignSession.load(tmp_path / "s", s.task)
    assert back.iteration == s.iteration and len(back.decisions) == 1
    x = s.archive.data("dict")["solution"][:40]
    np.testing.assert_array_equal(back.decisions[0].drift(x), s.decisions[0].drift(x))
    s.illuminate(40, progress=False)
    back.illuminate(40, progress=False)
    _archive_equal(s.archive, back.archive)
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())


def test_bad_selections(first_iteration):
    s = _fresh(first_iteration)
    n = len(s.archive)
    with pytest.raises(ValueError, match="one entry per elite"):
        s.select(np.ones(n - 1, bool))
    with pytest.raises(ValueError, match="some but not all"):
        s.select(np.zeros(n, bool))
    with pytest.raises(ValueError, match="some but not all"):
        s.select(np.ones(n, bool))
    with pytest.raises(ValueError, match="variant"):
        s.select(ExitSelector(1)(s.archive), variant="both")
    with pytest.raises(ValueError, match="boolean"):
        s.select(np.full(n, 2))
    with pytest.raises(FileNotFoundError):
        udqd.DesignSession.load("/nonexistent/session", s.task)


def test_metrics_by_hand():
    task = udqd.tasks.PathPlanning()
    arch = udqd.map_elites.default_archive(task)
    g = np.zeros((3, 14))
    g[0, 7:] = -np.linspace(10, 70, 7)  # north, exit 1, ends at (200, 130)
    g[1, :7] = np.linspace(5, 30, 7)  # east, ends inside ring 1
    g[2, :7] = -np.linspace(5, 30, 7)  # west, inside, another cell
    res = task.evaluate(g)
    arch.add(g, res.objective, res.measures, **res.extras)
    m = selection_metrics(arch, 1)
    assert m["correct"] == pytest.approx(100 / 900)
    assert m["incorrect"] == pytest.approx(200 / 900)
    assert np.isnan(m["drift"]) and m["elites"] == 3
    assert list(ExitSelector(1)(arch)) == [e == 1 for e in arch.data("dict")["exits"][:, 0]]


def test_metrics_drift_is_the_median_over_elites():
    task = udqd.tasks.PathPlanning()
    arch = udqd.map_elites.default_archive(task)
    g = np.zeros((3, 14))
    g[0, 7:] = -np.linspace(10, 70, 7)
    g[1, :7] = np.linspace(5, 30, 7)
    g[2, :7] = -np.linspace(5, 30, 7)
    res = task.evaluate(g)
    arch.add(g, res.objective, res.measures, **res.extras)
    sol = arch.data("dict")["solution"]

    class Fixed:
        """A stand-in decision with known drifts per elite."""

        def drift(self, x):
            np.testing.assert_array_equal(x, sol)
            return np.array([0.0, 0.0, 0.9])

    assert selection_metrics(arch, 1, Fixed())["drift"] == 0.0  # the median, not the mean 0.3


def test_metrics_and_selector_read_the_ring_asked_for():
    from conftest import route

    # Exit counts differ from ring to ring (ring 1: exit 1 twice).
    routes = [(1, 2, 3), (1, 3, 1), (2, 1, 2)]
    pts = [route(r) for r in routes]
    n = max(len(p) for p in pts)
    pts = [np.vstack([p, np.repeat(p[-1:], n - len(p), axis=0)]) for p in pts]  # pad: stay at the end
    task = udqd.tasks.PathPlanning(n_nodes=n)
    arch = udqd.map_elites.default_archive(task)
    g = np.array([np.concatenate([p[:, 0] - 200, p[:, 1] - 200]) for p in pts])
    res = task.evaluate(g)
    assert res.valid.all() and [tuple(e) for e in res.exits] == routes
    arch.add(g, res.objective, res.measures, **res.extras)
    order = [routes[i] for i in np.argsort(arch.index_of(res.measures))]  # archive.data() order
    for ring in (1, 2, 3):
        for exit in (1, 2, 3):
            want = [r[ring - 1] == exit for r in order]
            assert list(ExitSelector(exit, ring=ring)(arch)) == want, (exit, ring)
            m = selection_metrics(arch, exit, ring=ring)
            assert m["correct"] == pytest.approx(100 * sum(want) / 900), (exit, ring)
            assert m["incorrect"] == pytest.approx(100 * (3 - sum(want)) / 900), (exit, ring)


def test_cli_select_and_loop(tmp_path, capsys):
    from udqd.cli import main

    run = tmp_path / "run"
    assert main(["illuminate", "--generations", "200", "--out", str(run), "--quiet"]) == 0
    out = tmp_path / "sel"
    assert main(["select", "--run", str(run), "--exit", "2", "--variant", "combined",
                 "--generations", "50", "--out", str(out), "--quiet"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit"] == 2 and m["variant"] == "combined" and m["penalty_weight"] == 10.0
    assert set(m["before"]) == set(m["after"]) >= {"correct", "incorrect", "drift"}
    for name in ["selection.png", "drift_map.png", "after_archive_drift.png", "after_archive.csv", "after_paths.png"]:
        assert (out / name).exists(), name
    back = udqd.DesignSession.load(out / "session", udqd.tasks.PathPlanning())
    assert back.decisions[0].variant == "combined"
    # The numbers in metrics.json are the metrics of the saved archives:
    # before = the illuminate run, after = the continued session.
    first = udqd.MapElites.load(run / "run.npz", udqd.tasks.PathPlanning())
    assert first.generation == 200 and back.map_elites.generation == 250
    want_before = selection_metrics(first.archive, 2, back.decisions[0])
    want_after = selection_metrics(back.archive, 2, back.decisions[0])
    for got, want in [(m["before"], want_before), (m["after"], want_after)]:
        for k in ("correct", "incorrect", "elites"):
            assert got[k] == pytest.approx(want[k]), k
        assert got["drift"] == pytest.approx(want["drift"], abs=1e-12)
    assert main(["select", "--run", str(tmp_path / "nothing"), "--exit", "1"]) == 2
    text = capsys.readouterr()
    assert "after:" in text.out and "missing run.json" in text.err


def test_load_with_another_task_is_refused(first_iteration):
    _, path = first_iteration
    with pytest.raises(ValueError, match="another task"):
        udqd.DesignSession.load(path, udqd.tasks.PathPlanning(n_nodes=5))


def test_metrics_ring_is_checked(first_iteration):
    s = _fresh(first_iteration)
    with pytest.raises(ValueError, match="ring"):
        selection_metrics(s.archive, 1, ring=0)
    with pytest.raises(ValueError, match="ring"):
        selection_metrics(s.archive, 1, ring=4)


def test_selecting_again_on_one_archive_fits_the_model_once(monkeypatch, first_iteration):
    """T̂ does not depend on the selection: a second selection of the same
    archive reuses it, and gets the model a fresh fit gives."""
    from udqd import udhm

    session = _fresh(first_iteration)
    calls = []
    real = udhm.ProjectionModel.fit.__func__
    monkeypatch.setattr(udhm.ProjectionModel, "fit", classmethod(lambda cls, *a, **k: calls.append(1) or real(cls, *a, **k)))
    n = len(session.archive)
    first = session.select(np.arange(n) < n // 3, variant="none")
    second = session.select(np.arange(n) >= n // 2, variant="none")
    assert len(calls) == 1 and second.model is first.model
    x = session.archive.data("dict", fields=["solution"])["solution"]
    fresh = udhm.Decision.fit(x, np.arange(n) >= n // 2, variant="none", coords=first.coords,
                              seed=session.seed + session.iteration)
    for k, v in fresh.model.to_arrays().items():
        np.testing.assert_array_equal(v, second.model.to_arrays()[k], err_msg=k)
    with pytest.raises(ValueError, match="other members"):
        udhm.Decision.fit(x[1:], np.arange(n - 1) < 3, model=first.model)


def test_the_sessions_perplexity_reaches_the_similarity_map(first_iteration, tmp_path):
    """A perplexity other than the paper's 30 is the one the map is made
    with, before and after a save and load."""
    from udqd.udhm import project

    task, _ = first_iteration
    s = _fresh(first_iteration)
    s = udqd.DesignSession(task, seed=s.seed, perplexity=7.0, archive=s.archive)
    assert s.perplexity == 7.0 != task.settings.perplexity
    sol = s.archive.data("dict", fields="solution")
    got = s.similarity_map()[["tsne_0", "tsne_1"]].to_numpy()
    seed = s.seed + s.iteration
    np.testing.assert_array_equal(got, project(sol, perplexity=7.0, seed=seed))
    assert not np.allclose(got, project(sol, perplexity=task.settings.perplexity, seed=seed))
    back = udqd.DesignSession.load(s.save(tmp_path / "s"), task)
    assert back.perplexity == 7.0
    np.testing.assert_array_equal(back.similarity_map()[["tsne_0", "tsne_1"]].to_numpy(), got)


def test_a_saved_pareto_session_keeps_its_fronts_after_loading(tmp_path):
    from udqd.users import ExitSelector

    s = udqd.DesignSession(udqd.tasks.PathPlanning(), seed=0, n_init=100)
    s.illuminate(100, progress=False)
    s.select(ExitSelector(1)(s.archive), variant="pareto")
    s.illuminate(20, progress=False)
    s.save(tmp_path)
    back = udqd.DesignSession.load(tmp_path)
    assert hasattr(back, "pareto") and back.map_elites.objective_transform is not back._transform
    a, b = s.archive.data("dict"), back.archive.data("dict")
    assert all(np.array_equal(a[k], b[k]) for k in a)  # the fronts restart from the saved elites
