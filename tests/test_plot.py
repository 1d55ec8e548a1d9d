"""Pictures: one colour per meaning, the raw objective by default, legends
and labelled colour bars, axes in and out, shared limits."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import udqd  # noqa: E402
from udqd import plot  # noqa: E402


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def _archive_with_penalty():
    a = udqd.GridArchive(2, (2, 2), minimize=True,
                         extra_fields={"raw_objective": ((), np.float64), "penalty": ((), np.float64)})
    a.add([[0, 0], [1, 1]], [10.0, 30.0], [[0.1, 0.1], [0.9, 0.9]], raw_objective=[1.0, 3.0], penalty=[9.0, 9.0])
    return a


def test_one_colour_per_meaning():
    colours = [c.lower() for c in plot.PALETTE.values()]
    assert len(set(colours)) == len(colours)
    assert set(plot.EXIT_COLORS) | set(plot.SELECTION_COLORS.values()) <= set(plot.PALETTE.values())


def test_archive_shows_the_raw_objective_unless_asked():
    a = _archive_with_penalty()
    ax = plot.archive(a)
    img = ax.images[0].get_array()
    assert sorted(img.compressed().tolist()) == [1.0, 3.0]  # raw, not 10 and 30
    assert ax.figure.axes[-1].get_ylabel() == "objective"
    ax = plot.archive(a, "penalized")
    assert sorted(ax.images[0].get_array().compressed().tolist()) == [10.0, 30.0]
    assert "penalised" in ax.figure.axes[-1].get_ylabel()
    ax = plot.archive(a, np.array([True, False]))
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["selected", "deselected"]
    with pytest.raises(ValueError, match="one value per elite"):
        plot.archive(a, np.zeros(5))


def test_every_picture_takes_and_returns_axes():
    task = udqd.tasks.PathPlanning()
    x = np.zeros((3, task.solution_dim))
    _, given = plt.subplots()
    for draw in (lambda ax: plot.maze(task.maze, task.paths(x), ax=ax),
                 lambda ax: plot.lines(task.paths(x), ax=ax),
                 lambda ax: plot.archive(_archive_with_penalty(), ax=ax),
                 lambda ax: plot.similarity_map(np.random.default_rng(0).normal(size=(5, 2)), ax=ax)):
        assert draw(given) is given
        assert isinstance(draw(None), matplotlib.axes.Axes)


def test_path_pictures_have_a_legend_by_exit():
    task = udqd.tasks.PathPlanning()
    x = np.random.default_rng(0).normal(0, 20, (200, task.solution_dim))
    x = x[task.evaluate(x).valid]
    ax = plot.maze(task.maze, task.paths(x))
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels and set(labels) <= {"no exit", "exit 1", "exit 2", "exit 3"}


def test_selection_figure_shares_similarity_map_limits():
    rng = np.random.default_rng(1)
    task = udqd.tasks.FunctionTask(lambda x: (np.sum(x**2, 1), (x[:, :2] + 1) / 2), 3, -1, 1)
    a = udqd.GridArchive(3, (5, 5), minimize=True)
    a.add(rng.uniform(-1, 1, (60, 3)), rng.uniform(size=60), rng.uniform(size=(60, 2)))
    b = udqd.archives.from_state(a.state())
    sel = udqd.users.Where(lambda d: d["measures"][:, 0] > 0.5, "right")
    ca, cb = rng.normal(size=(len(a), 2)), 10 + rng.normal(size=(len(b), 2))
    axes = plot.selection_figure(task, [("before", a, ca), ("after", b, cb)], sel)
    assert axes.shape == (2, 2)  # no paths column: the task has no trajectories
    assert axes[0, 1].get_xlim() == axes[1, 1].get_xlim() and axes[0, 1].get_ylim() == axes[1, 1].get_ylim()
    texts = [t.get_text() for t in axes[0, 0].figure.legends[0].get_texts()]
    assert texts == ["selected (right)", "deselected"]


def test_a_cvt_archive_is_drawn_as_its_voronoi_cells():
    from matplotlib.collections import PolyCollection

    from udqd.task_options import make_archive

    task = udqd.tasks.PathPlanning()
    me = udqd.MapElites(task, make_archive(task, "cvt", cells=40), seed=0, n_init=60)
    me.run(20, progress=False)
    ax = udqd.plot.archive(me.archive, "objective")
    polys = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(polys) == 1 and len(polys[0].get_paths()) == len(me.archive)
    assert np.allclose(polys[0].get_array(), me.archive.data("dict", fields="objective"))
    plt.close("all")
