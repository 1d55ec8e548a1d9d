import numpy as np
import pytest

import udqd


def test_face():
    t = udqd.tasks.PathPlanning()
    assert t.solution_dim == 14
    np.testing.assert_array_equal(t.lower_bounds, -200)
    np.testing.assert_array_equal(t.upper_bounds, 200)
    assert t.minimize


def test_batch_matches_single_rows_and_threads():
    t = udqd.tasks.PathPlanning()
    x = np.random.default_rng(3).normal(0, 30, (500, 14))
    full = t.evaluate(x)
    assert full.valid.dtype == bool and full.exits.shape == (500, 3)
    assert 0 < full.valid.sum() < 500
    for i in [0, 17, 499]:
        one = t.evaluate(x[i : i + 1])
        assert one.valid[0] == full.valid[i]
        np.testing.assert_array_equal(one.objective[0], full.objective[i])  # NaN when invalid
    before = udqd.num_threads()
    try:
        udqd.set_num_threads(1)
        r1 = t.evaluate(x)
        udqd.set_num_threads(2)
        r2 = t.evaluate(x)
    finally:
        udqd.set_num_threads(0)
    for a, b in [(r1, full), (r2, full)]:
        np.testing.assert_array_equal(a.valid, b.valid)
        np.testing.assert_array_equal(a.objective, b.objective)
        np.testing.assert_array_equal(a.exits, b.exits)
    assert before >= 1


def test_measures_are_clipped_end_points():
    # One short wall far from the path: the path leaves the world, stays valid.
    m = udqd.Maze((400, 400), (200, 200), [np.array([[0.0, 390.0], [10.0, 390.0]])])
    t = udqd.tasks.PathPlanning(m)
    g = np.zeros((1, 14))
    g[0, 6], g[0, 13] = 250, -250
    res = t.evaluate(g)
    assert res.valid[0]
    np.testing.assert_allclose(res.measures[0], [1.0, 0.0])
    np.testing.assert_allclose(res.objective[0], np.hypot(250, 250))


def test_invalid_paths_get_nan_and_no_exits():
    """A path that hits a wall is thrown away before its outcome is computed:
    NaN objective and measures, no exits, not escaped; valid rows in the same
    batch are evaluated as if alone."""
    t = udqd.tasks.PathPlanning()
    x = np.random.default_rng(4).normal(0, 30, (300, 14))
    res = t.evaluate(x)
    bad, good = ~res.valid, res.valid
    assert bad.sum() > 50 and good.sum() > 10
    assert np.isnan(res.objective[bad]).all() and np.isnan(res.measures[bad]).all()
    assert (res.exits[bad] == 0).all() and not res.escaped[bad].any()
    # each invalid path does touch a wall
    p = t.paths(x[bad])
    assert all(t.maze.segments_hit(q[:-1], q[1:]).any() for q in p)
    # valid rows: the length by hand, finite measures in [0, 1]
    q = t.paths(x[good])
    np.testing.assert_allclose(res.objective[good], np.linalg.norm(np.diff(q, axis=1), axis=2).sum(1), rtol=1e-12)
    assert np.isfinite(res.measures[good]).all()
    with pytest.raises(ValueError, match="finite"):
        udqd.GridArchive(14, minimize=True).add(x, res.objective, res.measures)


@pytest.mark.parametrize(
    "bad, exc",
    [
        (np.zeros((2, 13)), ValueError),
        (np.zeros(14), ValueError),
        (np.full((1, 14), np.nan), ValueError),
        (np.full((1, 14), np.inf), ValueError),
        (np.array([["x"] * 14]), TypeError),
    ],
)
def test_bad_solutions(bad, exc):
    with pytest.raises(exc):
        udqd.tasks.PathPlanning().evaluate(bad)


def test_empty_batch():
    t = udqd.tasks.PathPlanning()
    res = t.evaluate(np.zeros((0, 14)))
    assert len(res) == 0 and res.exits.shape == (0, 3) and res.measures.shape == (0, 2)
    # Same dtypes as a full batch: concatenating with it changes nothing.
    x = np.random.default_rng(1).normal(0, 30, (20, 14))
    full = t.evaluate(x)
    both = udqd.tasks.TaskResult.concat([res, full])
    for k in ("objective", "measures", "valid", "exits", "escaped"):
        a, b = getattr(both, k), getattr(full, k)
        assert a.dtype == b.dtype, k
        np.testing.assert_array_equal(a, b, err_msg=k)


def test_plot_draws(tmp_path, maze):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.colors import to_rgba

    t = udqd.tasks.PathPlanning(maze)
    x = np.random.default_rng(0).normal(0, 20, (50, 14))
    ax = udqd.plot.maze(maze, t.paths(x))
    lcs = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(lcs) == 1
    segs = lcs[0].get_segments()
    assert len(segs) == 50
    for seg, path in zip(segs, t.paths(x)):
        np.testing.assert_array_equal(seg, path)
    # Coloured by ring-1 exit of each drawn path (grey = none), valid or not;
    # for valid paths that is the task's exit.
    ex = np.array([maze.exits(p).exits[0] for p in t.paths(x)])
    res = t.evaluate(x)
    np.testing.assert_array_equal(ex[res.valid], res.exits[res.valid, 0])
    assert len(set(ex)) > 1
    want = np.array([to_rgba(udqd.plot.EXIT_COLORS[e], alpha=0.7) for e in ex])
    np.testing.assert_allclose(lcs[0].get_colors(), want)
    ax.figure.savefig(tmp_path / "m.png")
    plt.close("all")
    assert (tmp_path / "m.png").stat().st_size > 1000


def test_cli_demo(tmp_path, monkeypatch):
    import matplotlib.image

    import udqd.plot
    from udqd.cli import main

    drawn = []
    real = udqd.plot.maze

    def spy(m, paths=None, *a, **kw):
        drawn.append(np.asarray(paths))
        return real(m, paths, *a, **kw)

    monkeypatch.setattr(udqd.plot, "maze", spy)
    assert main(["demo", "--out", str(tmp_path), "--paths", "20"]) == 0
    # 20 paths from the centre, none touching a wall, drawn into a PNG.
    assert len(drawn) == 1 and drawn[0].shape == (20, 8, 2)
    m = udqd.Maze.multimodal()
    for p in drawn[0]:
        np.testing.assert_array_equal(p[0], m.start)
        assert not m.segments_hit(p[:-1], p[1:]).any()
    img = matplotlib.image.imread(tmp_path / "maze.png")
    assert img.ndim == 3 and min(img.shape[:2]) > 300
