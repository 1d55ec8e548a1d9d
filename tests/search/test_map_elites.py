import numpy as np
import pytest

import udqd
from udqd.tasks import FunctionTask


def _same_archive(a, b):
    da, db = a.data("dict"), b.data("dict")
    assert da.keys() == db.keys()
    for k in da:
        np.testing.assert_array_equal(da[k], db[k])


def test_planning_run_fills_archive_with_valid_elites():
    task = udqd.tasks.PathPlanning()
    me = udqd.MapElites(task, seed=1, n_init=200)
    me.run(100, progress=False)
    assert me.generation == 100
    d = me.archive.data("dict")
    assert len(d["index"]) > 50
    res = task.evaluate(d["solution"])
    assert res.valid.all()
    np.testing.assert_array_equal(res.objective, d["objective"])
    np.testing.assert_array_equal(res.exits, d["exits"])
    np.testing.assert_array_equal(me.archive.index_of(res.measures), d["index"])
    assert np.all(d["solution"] >= -200) and np.all(d["solution"] <= 200)


def test_checkpoint_resume_equals_uninterrupted(tmp_path):
    task = udqd.tasks.PathPlanning()
    full = udqd.MapElites(task, seed=7, n_init=300)
    full.run(100, progress=False)
    half = udqd.MapElites(task, seed=7, n_init=300)
    half.run(50, progress=False)
    path = half.save(tmp_path / "ck.npz")
    with np.load(path, allow_pickle=False) as f:
        assert "rng_state" in f.files
    resumed = udqd.MapElites.load(path, task)
    assert resumed.generation == 50
    resumed.run(50, progress=False)
    assert resumed.generation == 100
    _same_archive(full.archive, resumed.archive)
    assert resumed.evaluations == full.evaluations


def test_run_checkpoints_periodically(tmp_path, monkeypatch):
    task = udqd.tasks.PathPlanning()
    me = udqd.MapElites(task, seed=0, n_init=100)
    saved = []
    orig = udqd.MapElites.save

    def spy(self, path):
        saved.append(self.generation)
        return orig(self, path)

    monkeypatch.setattr(udqd.MapElites, "save", spy)
    me.run(25, progress=False, checkpoint=tmp_path / "ck.npz", checkpoint_every=10)
    # Every 10 generations, and once more at the end.
    assert saved == [10, 20, 25]
    back = udqd.MapElites.load(tmp_path / "ck.npz", task)
    assert back.generation == 25
    _same_archive(back.archive, me.archive)
    saved.clear()
    me.run(5, progress=False)  # no checkpoint path: no saves
    assert saved == []


def test_independent_of_thread_count():
    task = udqd.tasks.PathPlanning()
    runs = []
    try:
        for n in (1, 2):
            udqd.set_num_threads(n)
            me = udqd.MapElites(task, seed=3, n_init=200)
            me.run(40, progress=False)
            runs.append(me.archive)
    finally:
        udqd.set_num_threads(0)
    _same_archive(*runs)


def test_function_task_maximise_and_sobol_init():
    from scipy.stats import qmc

    seen = []

    def sphere(x):
        seen.append(x.copy())
        return -np.sum(x**2, axis=1), (x[:, :2] + 1) / 2

    task = FunctionTask(sphere, 4, -1.0, 1.0, minimize=False)
    me = udqd.MapElites(task, udqd.GridArchive(4, (10, 10), minimize=False), init="sobol", n_init=64,
                        mutation_rate=0.1, seed=0)
    me.initialize()
    # The initial genomes are scipy's scrambled Sobol points, seeded from the
    # run's generator, scaled to [-init_range, init_range] = [-0.3, 0.3].
    assert len(seen) == 1
    want = qmc.Sobol(4, scramble=True, seed=np.random.default_rng(0)).random(64) * 0.6 - 0.3
    np.testing.assert_allclose(seen[0], want, rtol=0, atol=1e-15)
    # A property of the points themselves: 2^6 Sobol points put one point in
    # each of 64 equal bins of every coordinate.
    for j in range(4):
        bins = np.floor((seen[0][:, j] + 0.3) / 0.6 * 64).astype(int)
        assert sorted(bins) == list(range(64)), j
    me.run(200, progress=False)
    st = me.archive.stats
    assert st.num_elites > 60
    assert st.obj_max <= 0 and st.obj_max > -0.05


def test_mutation_spread_and_uniform_parents():
    """Children are parent + N(0, (mutation_rate * (hi - lo))^2) per gene, and
    parents are drawn uniformly from the elites."""
    from scipy import stats

    lo, hi = np.array([-1.0, 0.0, -10.0]), np.array([1.0, 5.0, 10.0])
    span = hi - lo

    def fn(x):
        return x[:, 0], (x[:, :2] - lo[:2]) / span[:2]

    task = FunctionTask(fn, 3, lo, hi, minimize=True)
    # k elites in k different cells, far apart (>= 20 sigma) and far from the
    # bounds, so a child's nearest elite is its parent and nothing is clipped.
    k = 5
    t = (np.arange(k) + 1) / (k + 1)
    elites = lo + span * np.column_stack([t, t[::-1], np.full(k, 0.5)])
    me = udqd.MapElites(task, udqd.GridArchive(3, (10, 10)), init=elites, batch_size=20_000,
                        mutation_rate=0.01, seed=4)
    x = me.ask()
    assert x.shape == (20_000, 3)
    assert len(me.archive) == k
    dist = np.linalg.norm(((x[:, None, :] - elites[None]) / span), axis=2)
    parent = dist.argmin(1)
    assert np.all(np.sort(dist, 1)[:, 1] > 10 * 0.01)  # unambiguous parents
    delta = x - elites[parent]
    np.testing.assert_allclose(delta.std(axis=0), 0.01 * span, rtol=0.03)
    assert np.all(np.abs(delta.mean(axis=0)) < 4 * 0.01 * span / np.sqrt(len(x)))
    counts = np.bincount(parent, minlength=k)
    assert stats.chisquare(counts).pvalue > 1e-3, counts


def test_normal_init_is_clipped_to_the_bounds():
    seen = []

    def fn(x):
        seen.append(x.copy())
        return x[:, 0], (x[:, :2] + 1) / 2

    task = FunctionTask(fn, 3, -1.0, 1.0)
    me = udqd.MapElites(task, udqd.GridArchive(3, (5, 5)), init="normal", init_sigma=20.0, n_init=64, seed=0)
    me.initialize()
    x = np.concatenate(seen)
    assert x.min() == -1.0 and x.max() == 1.0  # N(0, 20^2) draws land on the bounds
    assert np.all((x >= -1.0) & (x <= 1.0))


def test_callback_can_stop_and_ask_tell():
    task = udqd.tasks.PathPlanning()
    me = udqd.MapElites(task, seed=0, n_init=50)
    me.run(100, progress=False, callback=lambda m: m.generation < 5)
    assert me.generation == 5
    x = me.ask()
    assert x.shape == (32, 14)
    out = me.tell(task.evaluate(x))
    assert out["status"].shape[0] <= 32 and me.generation == 6
    with pytest.raises(RuntimeError):
        me.tell(task.evaluate(x))


@pytest.mark.parametrize("use_core", [True, False])
def test_invalid_children_are_redrawn_to_a_full_batch(use_core):
    task = udqd.tasks.PathPlanning()
    me = udqd.MapElites(task, seed=0, n_init=50, mutation_rate=0.05)
    me._use_core = use_core
    me.ask()  # initialise
    seen = []
    orig = me.archive.add

    def spy(*args, **kw):
        seen.append(len(args[1]))
        return orig(*args, **kw)

    me.archive.add = spy  # the Python path inserts through add()
    before = me.evaluations
    for _ in range(5):
        out = me.step()
        # 32 children, all valid (only valid ones are inserted)
        assert len(out["status"]) == len(out["index"]) == 32
    assert seen == ([] if use_core else [32] * 5)
    # Most random children hit a wall: many more than 5 x 32 were evaluated.
    assert me.evaluations - before > 2 * 5 * 32


def test_bad_arguments():
    task = udqd.tasks.PathPlanning()
    with pytest.raises(ValueError, match="init must be"):
        udqd.MapElites(task, init="halton")
    with pytest.raises(ValueError):
        udqd.MapElites(task, batch_size=0)
    with pytest.raises(ValueError):
        udqd.MapElites(task, mutation_rate=np.nan)
    with pytest.raises(ValueError):
        udqd.MapElites(task, udqd.GridArchive(3))
    with pytest.raises(TypeError):
        udqd.MapElites(object())
    me = udqd.MapElites(task, n_init=20)
    with pytest.raises(ValueError):
        me.run(-1)


def test_cli_illuminate_writes_outputs(tmp_path, capsys):
    import matplotlib.image
    import pandas as pd

    from udqd.cli import main

    assert main(["illuminate", "--generations", "20", "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    for name in ["run.npz", "archive.csv", "archive_objective.png", "archive_exits.png", "paths.png"]:
        assert (tmp_path / name).exists(), name
        assert str(tmp_path / name) in out
    for name in ["archive_objective.png", "archive_exits.png", "paths.png"]:
        assert matplotlib.image.imread(tmp_path / name).ndim == 3, name
    # The run is the library's run with the task's paper settings and seed 0,
    # and the CSV is its archive.
    task = udqd.tasks.PathPlanning()
    me = udqd.MapElites.load(tmp_path / "run.npz", task)
    want = udqd.MapElites(task, seed=0)
    want.run(20, progress=False)
    assert me.generation == 20 and me.evaluations == want.evaluations
    _same_archive(me.archive, want.archive)
    df = pd.read_csv(tmp_path / "archive.csv")
    d = want.archive.data("dict")
    np.testing.assert_array_equal(df["index"], d["index"])
    np.testing.assert_allclose(df["objective"], d["objective"], rtol=1e-15)
    np.testing.assert_allclose(df[[f"solution_{j}" for j in range(14)]], d["solution"], rtol=1e-15)
    np.testing.assert_array_equal(df[["exits_0", "exits_1", "exits_2"]], d["exits"])
    np.testing.assert_array_equal(df["escaped"], d["escaped"])


def test_int_validity_is_a_mask_not_an_index():
    def fn(x):
        return {"objective": x[:, 0], "measures": (x[:, :2] + 1) / 2, "valid": (x[:, 0] > 0).astype(int)}

    task = FunctionTask(fn, 2, -1.0, 1.0)
    me = udqd.MapElites(task, udqd.GridArchive(2, (10, 10), minimize=True), init=np.array([[-0.5, 0.2], [0.5, 0.5], [-0.9, -0.9]]))
    me.initialize()
    np.testing.assert_array_equal(me.archive.data("dict")["solution"], [[0.5, 0.5]])


def test_function_task_rejects_transposed_measures():
    task = FunctionTask(lambda x: (x[:, 0], x[:, :2].T), 2, -1.0, 1.0)
    with pytest.raises(ValueError, match=r"measures of shape \(3, 2\)"):
        task.evaluate(np.zeros((3, 2)))
    task = FunctionTask(lambda x: (x[:, :1], x[:, :2]), 2, -1.0, 1.0)
    with pytest.raises(ValueError, match="objective of shape"):
        task.evaluate(np.zeros((3, 2)))


def test_tell_applies_the_objective_transform():
    task = udqd.tasks.PathPlanning()

    def double(x, res):
        return udqd.tasks.TaskResult(2 * res.objective, res.measures, res.valid, res.extras)

    me = udqd.MapElites(task, seed=0, n_init=50, objective_transform=double)
    x = me.ask()
    res = task.evaluate(x)
    me.tell(res)
    d = me.archive.data("dict")
    np.testing.assert_allclose(d["objective"], 2 * task.evaluate(d["solution"]).objective)


def test_resume_with_another_task_is_refused(tmp_path):
    me = udqd.MapElites(udqd.tasks.PathPlanning(), seed=0, n_init=20)
    me.run(2, progress=False)
    me.save(tmp_path / "ck.npz")
    with pytest.raises(ValueError, match="another task"):
        udqd.MapElites.load(tmp_path / "ck.npz", udqd.tasks.PathPlanning(n_nodes=6))
    with pytest.raises(ValueError, match="another task"):
        udqd.MapElites.load(tmp_path / "ck.npz", udqd.tasks.PathPlanning(bound=100))


def test_saved_files_are_readable_by_others(tmp_path):
    import os
    import stat

    old = os.umask(0o022)
    try:
        me = udqd.MapElites(udqd.tasks.PathPlanning(), seed=0, n_init=20)
        p = me.save(tmp_path / "ck.npz")
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(p).st_mode) == 0o644


def test_task_defaults_are_the_papers():
    me = udqd.MapElites(udqd.tasks.Neurocontrol())
    assert (me.mutation_rate, me.init, me.n_init) == (0.01, "sobol", 200)
    me = udqd.MapElites(udqd.tasks.PathPlanning())
    assert (me.mutation_rate, me.init, me.n_init) == (0.05, "normal", 2000)
    s = udqd.DesignSession(udqd.tasks.Neurocontrol())
    assert s.penalty_weight == 200.0


# -- the generation in one Rust call -----------------------------------------------------------


def _small_control():
    return udqd.tasks.Neurocontrol(steps=60)


def _cvt_archive(task):
    lo, hi = np.meshgrid(np.linspace(0.05, 0.95, 8), np.linspace(0.05, 0.95, 8))
    return udqd.CVTArchive(task.solution_dim, 64, task.measure_ranges, minimize=True,
                           custom_centroids=np.column_stack([lo.ravel(), hi.ravel()]),
                           extra_fields=task.extra_fields)


def _make(kind, seed, use_core=True, **kw):
    task = _small_control() if kind == "control" else udqd.tasks.PathPlanning()
    archive = _cvt_archive(task) if kind == "cvt" else None
    n_init = 20 if kind == "control" else 100
    me = udqd.MapElites(task, archive, seed=seed, n_init=n_init, **kw)
    me._use_core = use_core
    return me


@pytest.mark.parametrize("kind", ["planning", "control", "cvt"])
@pytest.mark.parametrize("use_core", [True, False])
def test_split_run_equals_whole_run(kind, use_core, tmp_path):
    whole = _make(kind, 11, use_core)
    whole.run(30, progress=False)
    first = _make(kind, 11, use_core)
    first.run(12, progress=False)
    resumed = udqd.MapElites.load(first.save(tmp_path / "ck.npz"), first.task)
    resumed._use_core = use_core
    resumed.run(18, progress=False)
    _same_archive(whole.archive, resumed.archive)
    assert (resumed.generation, resumed.evaluations) == (whole.generation, whole.evaluations)
    assert resumed._valid_rate == whole._valid_rate
    assert len(whole.archive) > 10


@pytest.mark.parametrize("kind", ["planning", "control", "cvt"])
def test_core_generation_same_seed_same_archive_any_thread_count(kind):
    runs = []
    try:
        for n in (1, 2, 1):
            udqd.set_num_threads(n)
            me = _make(kind, 5)
            me.run(20, progress=False)
            runs.append(me)
    finally:
        udqd.set_num_threads(0)
    _same_archive(runs[0].archive, runs[1].archive)
    _same_archive(runs[0].archive, runs[2].archive)
    other = _make(kind, 6)
    other.run(20, progress=False)
    assert not np.array_equal(other.archive.data(fields="solution"), runs[0].archive.data(fields="solution"))


@pytest.mark.parametrize("kind", ["planning", "control", "cvt"])
def test_core_generation_stores_true_elites(kind):
    """Every elite is its solution's own evaluation, in its own cell, and
    the archive holds the best of everything inserted (checked against the
    Python path's archive of the same initial samples: both only ever keep
    better elites, so each cell's objective can only improve)."""
    me = _make(kind, 2)
    me.initialize()
    start = me.archive.data("dict")
    me.run(40, progress=False)
    d = me.archive.data("dict")
    res = me.task.evaluate(d["solution"])
    assert res.valid.all()
    np.testing.assert_array_equal(res.objective, d["objective"])
    np.testing.assert_array_equal(res.measures, d["measures"])
    np.testing.assert_array_equal(res.exits, d["exits"])
    np.testing.assert_array_equal(res.escaped, d["escaped"])
    np.testing.assert_array_equal(me.archive.index_of(res.measures), d["index"])
    assert np.all(d["solution"] >= me.task.lower_bounds) and np.all(d["solution"] <= me.task.upper_bounds)
    before = dict(zip(start["index"], start["objective"]))
    after = dict(zip(d["index"], d["objective"]))
    assert set(before) <= set(after) and len(after) > len(before)
    assert all(after[c] <= before[c] for c in before)  # minimised
    assert me.evaluations >= len(start["index"]) + 40 * 32


def test_core_generation_hands_valid_children_to_the_transform():
    task = udqd.tasks.PathPlanning()
    seen = []

    def double(x, res):
        seen.append((x.copy(), res))
        return udqd.tasks.TaskResult(2 * res.objective, res.measures, res.valid, res.extras)

    me = udqd.MapElites(task, seed=0, n_init=50, objective_transform=double)
    me.initialize()
    seen.clear()
    me.run(6, progress=False)
    assert len(seen) == 6  # one call per generation
    for x, res in seen:
        assert x.shape == (32, 14) and res.valid.all()
        again = task.evaluate(x)
        assert again.valid.all()
        np.testing.assert_array_equal(again.objective, res.objective)
        np.testing.assert_array_equal(again.exits, res.exits)
    d = me.archive.data("dict")
    np.testing.assert_allclose(d["objective"], 2 * task.evaluate(d["solution"]).objective)


def test_python_path_for_tasks_without_a_rust_core():
    from udqd.tasks.rust_task import generation_core as _core_task

    class Shifted(udqd.tasks.PathPlanning):
        def evaluate(self, solutions):
            return super().evaluate(solutions)

    plain = udqd.tasks.PathPlanning()
    assert _core_task(plain) is plain._task
    assert _core_task(udqd.tasks.Neurocontrol(steps=5)) is not None
    assert _core_task(Shifted()) is None
    patched = udqd.tasks.PathPlanning()
    patched.evaluate = lambda x: udqd.tasks.PathPlanning.evaluate(patched, x)
    assert _core_task(patched) is None
    task = FunctionTask(lambda x: (x[:, 0], (x[:, :2] + 1) / 2), 3, -1.0, 1.0)
    assert _core_task(task) is None
    me = udqd.MapElites(task, udqd.GridArchive(3, (5, 5), minimize=True), n_init=10, seed=0)
    assert me._core_task is None
    me.run(3, progress=False)
    assert me.generation == 3
    # A subclass's own evaluation is the one used.
    calls = []

    class Counted(udqd.tasks.PathPlanning):
        def evaluate(self, solutions):
            calls.append(len(solutions))
            return super().evaluate(solutions)

    me = udqd.MapElites(Counted(), seed=0, n_init=20)
    me.run(2, progress=False)
    assert sum(calls) == me.evaluations


def test_both_paths_find_alike_archives():
    """The two paths draw differently from the seed but do the same thing:
    after the same generations their archives are alike in size and quality."""
    cov = {}
    for use_core in (True, False):
        me = _make("planning", 3, use_core)
        me.run(300, progress=False)
        st = me.archive.stats
        cov[use_core] = (st.num_elites, st.obj_mean)
    (n1, m1), (n0, m0) = cov[True], cov[False]
    assert abs(n1 - n0) < 0.25 * max(n1, n0), cov
    assert abs(m1 - m0) < 0.25 * max(m1, m0), cov


@pytest.mark.parametrize("use_core", [True, False])
def test_settings_changed_after_construction_are_used(use_core):
    me = _make("planning", 4, use_core)
    me.run(20, progress=False)
    before = me.archive.data("dict")
    me.mutation_rate = 0.0  # children are copies of elites: nothing is better
    me.run(5, progress=False)
    _same_archive_dict(before, me.archive.data("dict"))
    me.mutation_rate, me.batch_size = 0.05, 4
    n = me.evaluations
    out = me.step()
    assert len(out["status"]) == 4 and me.evaluations > n


def _same_archive_dict(da, db):
    assert da.keys() == db.keys()
    for k in da:
        np.testing.assert_array_equal(da[k], db[k])


def test_core_generation_refuses_bad_input():
    from udqd import _core

    task = udqd.tasks.PathPlanning()
    lo, hi, sig = task.lower_bounds, task.upper_bounds, np.full(14, 20.0)
    with pytest.raises(ValueError, match="batch_size"):
        _core.Generation(task._task, 0, 10, sig, lo, hi)
    with pytest.raises(ValueError, match="genes"):
        _core.Generation(task._task, 8, 10, sig[:3], lo[:3], hi[:3])
    with pytest.raises(ValueError, match="sigma"):
        _core.Generation(task._task, 8, 10, np.full(14, np.nan), lo, hi)
    with pytest.raises(TypeError):
        _core.Generation(object(), 8, 10, sig, lo, hi)
    g = _core.Generation(task._task, 8, 10, sig, lo, hi)
    empty = udqd.GridArchive(14, minimize=True, extra_fields=task.extra_fields)
    with pytest.raises(ValueError, match="empty"):
        g.step(empty._core, 1, 0.5, True)
    me = udqd.MapElites(task, seed=0, n_init=20)
    me.initialize()
    before = me.archive.data("dict")
    for rate in (np.nan, -0.1, 1.5):
        with pytest.raises(ValueError, match="valid_rate"):
            g.step(me.archive._core, 1, rate, True)
    with pytest.raises(ValueError, match="width"):
        g.step(udqd.GridArchive(3)._core, 1, 0.5, True)
    with pytest.raises(OverflowError):
        g.step(me.archive._core, -1, 0.5, True)
    _same_archive_dict(before, me.archive.data("dict"))  # nothing above changed the archive
