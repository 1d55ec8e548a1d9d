"""udqd's archives as pyribs's: both insertion rules against pyribs itself,
CMA-MAE's soft archive, dtypes and shapes, the state round trip of the new
settings, pyribs's visualize, scheduler and emitters on udqd's archives, and
pyribs emitters driving udqd's MapElites and DesignSession."""

import warnings

import numpy as np
import pytest

ribs = pytest.importorskip("ribs")
from ribs.archives import GridArchive as RibsGrid  # noqa: E402

import udqd  # noqa: E402
import udqd.pyribs  # noqa: E402
from udqd.archives import AddStatus, EmptyArchiveError, from_state  # noqa: E402


def _stream(seed, n=400, d=3):
    rng = np.random.default_rng(seed)
    # few distinct objectives, so ties are common
    return (rng.normal(size=(n, d)), np.round(rng.normal(size=n), 1), rng.uniform(-1.2, 1.2, (n, 2)))


def _elites(archive):
    d = archive.data()
    order = np.argsort(d["index"])
    return {k: np.asarray(d[k])[order] for k in ("index", "objective", "measures", "solution")}


def _same_elites(a, b):
    ea, eb = _elites(a), _elites(b)
    for k in ea:
        np.testing.assert_array_equal(ea[k], eb[k], err_msg=k)


@pytest.mark.parametrize("soft", [False, True], ids=["map-elites", "cma-mae"])
def test_pyribs_rule_equals_pyribs_batch_add(soft):
    kw = dict(learning_rate=0.1, threshold_min=-0.5) if soft else {}
    ours = udqd.pyribs.GridArchive(solution_dim=3, dims=[6, 5], ranges=[(-1, 1), (-1, 1)], **kw)
    theirs = RibsGrid(solution_dim=3, dims=[6, 5], ranges=[(-1, 1), (-1, 1)], **kw)
    assert ours.insertion == "pyribs"
    s, o, m = _stream(1)
    for rows in np.array_split(np.arange(len(o)), 9):
        a = ours.add(s[rows], o[rows], m[rows])
        b = theirs.add(s[rows], o[rows], m[rows])
        np.testing.assert_array_equal(a["status"], b["status"])
        np.testing.assert_allclose(a["value"], b["value"], rtol=0, atol=1e-12)
    _same_elites(ours, theirs)
    np.testing.assert_allclose(np.sort(ours.data("threshold")), np.sort(theirs.data("threshold")), atol=1e-12)


@pytest.mark.parametrize("soft", [False, True], ids=["map-elites", "cma-mae"])
def test_ordered_rule_equals_pyribs_add_single_row_after_row(soft):
    kw = dict(learning_rate=0.1, threshold_min=-0.5) if soft else {}
    ours = udqd.GridArchive(3, dims=(6, 5), ranges=((-1, 1), (-1, 1)), **kw)
    theirs = RibsGrid(solution_dim=3, dims=[6, 5], ranges=[(-1, 1), (-1, 1)], **kw)
    assert ours.insertion == "ordered"
    s, o, m = _stream(2, n=150)
    a = ours.add(s, o, m)
    b = [theirs.add_single(s[i], o[i], m[i]) for i in range(len(o))]
    np.testing.assert_array_equal(a["status"], [x["status"] for x in b])
    np.testing.assert_allclose(a["value"], [x["value"] for x in b], atol=1e-12)
    _same_elites(ours, theirs)


def test_the_two_rules_differ_in_status_only_within_a_batch():
    """Same elites, but the second row into one empty cell is NEW under
    pyribs's rule (the cell was empty before the batch) and IMPROVE_EXISTING
    under udqd's (the first row filled it)."""
    rows = ([[0.0] * 3] * 2, [1.0, 2.0], [[0.1, 0.1]] * 2)
    ordered = udqd.GridArchive(3, (4, 4), ((0, 1), (0, 1)))
    batch = udqd.GridArchive(3, (4, 4), ((0, 1), (0, 1)), insertion="pyribs")
    assert ordered.add(*rows)["status"].tolist() == [AddStatus.NEW, AddStatus.IMPROVE_EXISTING]
    assert batch.add(*rows)["status"].tolist() == [AddStatus.NEW, AddStatus.NEW]
    assert ordered.add(*rows)["value"].tolist() == batch.add(*rows)["value"].tolist() == [-1.0, 0.0]
    _same_elites(ordered, batch)
    with pytest.raises(ValueError, match="insertion"):
        udqd.GridArchive(3, insertion="fifo")


def test_minimising_soft_archive_values_are_improvements():
    a = udqd.GridArchive(1, (2,), ((0, 1),), minimize=True, learning_rate=0.5, threshold_min=10.0)
    info = a.add([[0.0], [0.0], [0.0]], [12.0, 4.0, 8.0], [[0.2], [0.2], [0.2]])
    # 12 misses the bound 10; 4 beats it by 6; the threshold is then 7, and 8 misses it by 1
    assert info["status"].tolist() == [0, 2, 0]
    np.testing.assert_allclose(info["value"], [-2.0, 6.0, -1.0])
    assert a.data(["threshold"])["threshold"].tolist() == [7.0]


def test_soft_settings_follow_pyribs_rules():
    with pytest.raises(ValueError, match="learning_rate"):
        udqd.GridArchive(2, threshold_min=0.0)
    with pytest.raises(ValueError, match="infinite"):
        udqd.GridArchive(2, learning_rate=0.5)
    with pytest.raises(ValueError, match="learning_rate"):
        udqd.GridArchive(2, learning_rate=1.5, threshold_min=0.0)
    with pytest.raises(ValueError, match="retessellate"):
        udqd.GridArchive(2, learning_rate=0.5, threshold_min=0.0).retessellate((3, 3))


@pytest.mark.parametrize("kind", ["grid", "cvt"])
def test_state_round_trip_of_pyribs_settings(kind):
    kw = dict(solution_dim=(2, 2), learning_rate=0.25, threshold_min=-1.0, dtype=np.float32, insertion="pyribs")
    if kind == "grid":
        a = udqd.GridArchive(dims=(4, 4), ranges=((-1, 1), (-1, 1)), **kw)
    else:
        a = udqd.CVTArchive(centroids=[[0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]], ranges=((-1, 1), (-1, 1)), **kw)
    rng = np.random.default_rng(3)
    a.add(rng.normal(size=(50, 2, 2)), rng.normal(size=50), rng.uniform(-1, 1, (50, 2)))
    b = from_state(a.state())
    assert (b.solution_dim, b.learning_rate, b.threshold_min, b.insertion) == ((2, 2), 0.25, -1.0, "pyribs")
    assert b.dtypes["solution"] == b.dtypes["objective"] == np.float32
    da, db = a.data(), b.data()
    assert da.keys() == db.keys() and "threshold" in da
    for k in da:
        np.testing.assert_array_equal(da[k], db[k], err_msg=k)
        assert da[k].dtype == db[k].dtype
    assert da["solution"].shape[1:] == (2, 2) and da["objective"].dtype == np.float32
    # the thresholds differ from the objectives and survive the round trip
    assert not np.array_equal(da["threshold"], da["objective"])
    # the next batch goes the same way in both
    x = (rng.normal(size=(20, 2, 2)), rng.normal(size=20), rng.uniform(-1, 1, (20, 2)))
    np.testing.assert_array_equal(a.add(*x)["status"], b.add(*x)["status"])


def test_default_archive_state_has_no_new_entries():
    a = udqd.GridArchive(2, (3, 3))
    a.add([[0.0, 0.0]], [1.0], [[0.5, 0.5]])
    st = a.state()
    assert not {"threshold", "insertion", "learning_rate", "threshold_min", "solution_shape",
                "solution_dtype"} & set(st)
    assert a.field_list == ["index", "objective", "measures", "solution"]
    assert "threshold" not in a.data()


def test_int_and_object_solutions():
    a = udqd.pyribs.GridArchive(solution_dim=2, dims=[3], ranges=[(0, 1)], solution_dtype=np.int64)
    a.add([[1, 2], [3, 4]], [1.0, 2.0], [[0.1], [0.9]])
    d = a.data()
    assert d["solution"].dtype == np.int64 and d["solution"].tolist() == [[1, 2], [3, 4]]
    assert from_state(a.state()).data("solution").tolist() == [[1, 2], [3, 4]]
    b = udqd.pyribs.GridArchive(solution_dim=(), dims=[3], ranges=[(0, 1)], solution_dtype=object)
    b.add(["x", "y"], [1.0, 2.0], [[0.1], [0.9]])
    assert b.data("solution").tolist() == ["x", "y"]
    with pytest.raises(TypeError, match="pickle"):
        b.state()


def test_data_fields_first_tuple_pandas_and_the_older_order():
    a = udqd.GridArchive(2, (3, 3))
    a.add([[0.0, 1.0], [2.0, 3.0]], [1.0, 2.0], [[0.1, 0.1], [0.9, 0.9]])
    obj, idx = a.data(["objective", "index"], return_type="tuple")
    assert obj.tolist() == [1.0, 2.0] and idx.tolist() == [0, 8]
    assert a.data("objective").tolist() == a.data("dict", "objective").tolist() == [1.0, 2.0]
    df = a.data(return_type="pandas")
    assert type(df).__name__ == "ArchiveDataFrame" and list(df.columns)[:3] == ["index", "objective", "measures_0"]
    assert a.data("pandas")["objective"].tolist() == [1.0, 2.0]
    with pytest.raises(ValueError, match="return_type"):
        a.data(return_type="list")


def test_retrieve_index_conversions_and_sampling():
    a = udqd.GridArchive(2, (3, 4), ((0, 1), (0, 1)), seed=7)
    a.add([[1.0, 1.0]], [5.0], [[0.5, 0.9]])
    occ, d = a.retrieve([[0.5, 0.9], [0.0, 0.0]])
    assert occ.tolist() == [True, False] and d["index"].tolist() == [7, -1]
    assert d["objective"][0] == 5.0 and np.isnan(d["objective"][1]) and np.isnan(d["solution"][1]).all()
    assert a.retrieve_single([0.5, 0.9])[1]["objective"] == 5.0
    assert a.index_of_single([0.5, 0.9]) == 7
    assert a.grid_to_int_index([[1, 3]]).tolist() == [7]
    assert a.int_to_grid_index([7]).tolist() == [[1, 3]]
    with pytest.raises(ValueError):
        a.int_to_grid_index(7)
    assert a.best_elite["objective"] == 5.0
    assert a.sample_elites(3)["solution"].shape == (3, 2)  # the archive's own generator
    with pytest.raises(EmptyArchiveError):  # a ValueError for udqd, an IndexError for pyribs
        udqd.GridArchive(2).sample_elites(1)


def test_cvt_centroids_argument_and_deprecated_names():
    c = [[0.0, 0.0], [1.0, 1.0]]
    a = udqd.CVTArchive(2, centroids=c, ranges=((0, 1), (0, 1)))
    with pytest.warns(DeprecationWarning):
        b = udqd.CVTArchive(2, 2, ((0, 1), (0, 1)), custom_centroids=c)
    np.testing.assert_array_equal(a.centroids, b.centroids)
    with pytest.raises(ValueError, match="Euclidean"):
        udqd.CVTArchive(2, centroids=c, ranges=((0, 1), (0, 1)), kdtree_query_kwargs={"p": 1})


@pytest.mark.parametrize("module", ["udqd", "udqd.pyribs"])
def test_pyribs_visualize_draws_udqd_archives(tmp_path, module):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import colormaps
    from ribs.visualize import (archive_ecdf, archive_histogram, cvt_archive_3d_plot, cvt_archive_heatmap,
                                grid_archive_heatmap, parallel_axes_plot)

    mod = udqd.pyribs if module == "udqd.pyribs" else udqd
    rng = np.random.default_rng(0)
    grid = mod.GridArchive(2, (5, 4), ((0, 1), (0, 1)))
    cvt = mod.CVTArchive(2, centroids=rng.uniform(0, 1, (12, 2)), ranges=((0, 1), (0, 1)))
    strip = mod.GridArchive(2, (6,), ((0, 1),))
    cube = mod.CVTArchive(2, centroids=rng.uniform(0, 1, (20, 3)), ranges=((0, 1),) * 3)
    for a in (grid, cvt, strip, cube):
        a.add(rng.normal(size=(60, 2)), rng.normal(size=60), rng.uniform(0, 1, (60, a.measure_dim)))
    fig, (ax1, ax2, ax3, ax4) = plt.subplots(1, 4, figsize=(12, 3))
    grid_archive_heatmap(grid, ax=ax1)
    cvt_archive_heatmap(cvt, ax=ax2, cmap="magma")
    grid_archive_heatmap(strip, ax=ax3)
    parallel_axes_plot(cube, ax=ax4)
    # the grid heatmap's mesh holds each filled cell's objective
    mesh = ax1.collections[0].get_array().reshape(4, 5)
    d = grid.data()
    g = grid.int_to_grid_index(d["index"])
    np.testing.assert_array_equal(mesh[g[:, 1], g[:, 0]], d["objective"])
    assert np.ma.count_masked(mesh) == grid.cells - len(grid)  # the empty cells are left blank
    # the CVT heatmap paints each filled cell (its polygon holds its centroid), the best brightest
    polys = ax2.collections[0]
    faces = polys.get_facecolors()
    assert len(faces) == cvt.cells
    cell_of = [int(np.flatnonzero(p.contains_points(cvt.centroids))[0]) for p in polys.get_paths()]
    assert sorted(cell_of) == list(range(cvt.cells))
    dc = cvt.data()
    painted = sorted(c for c, f in zip(cell_of, faces) if f[3] > 0)
    assert painted == sorted(dc["index"].tolist())
    best = cell_of.index(int(dc["index"][np.argmax(dc["objective"])]))
    np.testing.assert_allclose(faces[best], colormaps["magma"](1.0))
    strip_mesh = ax3.collections[0].get_array().reshape(-1)
    ds = strip.data()
    np.testing.assert_array_equal(strip_mesh[ds["index"]], ds["objective"])
    assert len(ax4.lines) == len(cube)  # one line per elite
    cvt_archive_3d_plot(cube)
    archive_histogram(cvt)
    archive_ecdf(cvt)
    fig.savefig(tmp_path / "maps.png")
    plt.close("all")


def _sphere(x):
    return -np.sum((x - 0.3) ** 2, axis=1), np.clip(x[:, :2] / 2 + 0.5, 0, 1)


def test_pyribs_scheduler_and_cma_mae_emitters_drive_udqd_archives():
    from ribs.emitters import EvolutionStrategyEmitter
    from ribs.schedulers import Scheduler

    def run(grid):
        archive = grid(solution_dim=4, dims=[8, 8], ranges=[(0, 1), (0, 1)], learning_rate=0.1,
                       threshold_min=-4.0)
        result = grid(solution_dim=4, dims=[8, 8], ranges=[(0, 1), (0, 1)])
        emitters = [EvolutionStrategyEmitter(archive, x0=np.zeros(4), sigma0=0.3, ranker="imp", batch_size=8,
                                             seed=s) for s in range(2)]
        sched = Scheduler(archive, emitters, result_archive=result)
        for _ in range(25):
            x = sched.ask()
            sched.tell(*_sphere(x))
        return result

    ours, theirs = run(udqd.pyribs.GridArchive), run(RibsGrid)
    # same seeds, same rule: the same search
    _same_elites(ours, theirs)
    assert ours.stats.num_elites > 10


def test_map_elites_with_emitters_applies_the_transform_first():
    from ribs.emitters import EvolutionStrategyEmitter

    task = udqd.tasks.FunctionTask(lambda x: _sphere(x), 4, -1, 1, minimize=False)
    soft = udqd.GridArchive(4, (8, 8), ((0, 1), (0, 1)), learning_rate=0.1, threshold_min=-4.0)
    emitters = [EvolutionStrategyEmitter(soft, x0=np.zeros(4), sigma0=0.3, ranker="imp", batch_size=6, seed=1)]
    seen = []

    def penalty(solutions, res):
        res = udqd.tasks.TaskResult(res.objective - 1.0, res.measures, res.valid, res.extras)
        seen.append(res.objective.copy())
        return res

    me = udqd.MapElites(task, emitters=emitters, objective_transform=penalty)
    told = []
    tell = emitters[0].tell
    emitters[0].tell = lambda *a, **k: (told.append(a[1].copy()), tell(*a, **k))
    me.run(10, progress=False)
    assert me.generation == 10 and len(me.archive) > 0 and len(soft) > 0
    # the emitter saw the penalised objective, and so did both archives
    np.testing.assert_array_equal(told[0], seen[0])
    assert me.archive.stats.obj_max <= 0.0 - 1.0 + 1e-12
    with pytest.raises(ValueError, match="one udqd archive"):
        udqd.MapElites(task, emitters=[EvolutionStrategyEmitter(RibsGrid(solution_dim=4, dims=[2, 2],
                                                                          ranges=[(0, 1), (0, 1)]),
                                                                x0=np.zeros(4), sigma0=0.1)])


def test_design_session_takes_emitters():
    from ribs.emitters import EvolutionStrategyEmitter

    task = udqd.tasks.PathPlanning()
    soft = udqd.GridArchive(task.solution_dim, (10, 10), task.measure_ranges, minimize=True,
                            learning_rate=0.05, threshold_min=4000.0)
    em = [EvolutionStrategyEmitter(soft, x0=np.zeros(14), sigma0=20.0, ranker="imp", batch_size=16, seed=0,
                                   bounds=[(-200, 200)] * 14)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = udqd.DesignSession(task, dims=(10, 10), emitters=em)
        s.illuminate(20, progress=False)
    assert len(s.archive) > 0 and s.map_elites.generation == 20
