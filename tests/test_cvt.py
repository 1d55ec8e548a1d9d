"""CVTArchive: nearest-centroid cells, the same elites as pyribs on the same
centroids and stream, state round trips, and use in MapElites."""

import numpy as np
import pytest

import udqd
from udqd.archives import CVTArchive, from_state

ribs = pytest.importorskip("ribs.archives")


def _ribs_elites(arch):
    d = arch.data()
    order = np.argsort(d["index"])
    return {k: np.asarray(d[k])[order] for k in ("index", "objective", "measures", "solution")}


def test_nearest_centroid_by_hand():
    c = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    a = CVTArchive(2, 3, ((0, 1), (0, 1)), custom_centroids=c)
    assert a.index_of([[0.1, 0.1], [0.9, 0.2], [0.2, 0.8], [5.0, -3.0]]).tolist() == [0, 1, 2, 1]
    np.testing.assert_array_equal(a.centroids, c)


@pytest.mark.parametrize("minimize", [False, True])
def test_same_elites_as_pyribs(minimize):
    rng = np.random.default_rng(3)
    centroids = rng.uniform(-1, 1, (50, 2))
    ours = CVTArchive(4, 50, ((-1, 1), (-1, 1)), custom_centroids=centroids, minimize=minimize)
    theirs = ribs.CVTArchive(solution_dim=4, centroids=centroids, ranges=((-1, 1), (-1, 1)))
    for _ in range(30):
        x = rng.normal(size=(16, 4))
        obj = rng.normal(size=16).round(1)  # ties happen
        meas = rng.uniform(-1.2, 1.2, (16, 2))
        ours.add(x, obj, meas)
        theirs.add(x, -obj if minimize else obj, meas)
    np.testing.assert_array_equal(ours.index_of(meas), theirs.index_of(meas))
    mine, ref = ours.data(), _ribs_elites(theirs)
    np.testing.assert_array_equal(mine["index"], ref["index"])
    np.testing.assert_array_equal(mine["objective"], -ref["objective"] if minimize else ref["objective"])
    np.testing.assert_array_equal(mine["measures"], ref["measures"])
    np.testing.assert_array_equal(mine["solution"], ref["solution"])


def test_kmeans_centroids_seeded_and_in_range():
    a = CVTArchive(2, 20, ((0, 1), (-5, 5)), samples=2000, seed=1)
    b = CVTArchive(2, 20, ((0, 1), (-5, 5)), samples=2000, seed=1)
    np.testing.assert_array_equal(a.centroids, b.centroids)
    assert a.centroids.shape == (20, 2) and a.cells == 20
    assert np.all(a.centroids[:, 0] >= 0) and np.all(a.centroids[:, 1] <= 5)


def test_state_round_trip_and_dispatch():
    rng = np.random.default_rng(0)
    a = CVTArchive(3, 10, ((0, 1),), custom_centroids=rng.uniform(0, 1, (10, 1)), minimize=True,
                   extra_fields={"tag": ((), np.int64)})
    a.add(rng.normal(size=(40, 3)), rng.normal(size=40), rng.uniform(0, 1, (40, 1)), tag=np.arange(40))
    b = from_state(a.state())
    assert type(b) is CVTArchive
    for k, v in a.data().items():
        np.testing.assert_array_equal(b.data()[k], v)
    with pytest.raises(ValueError, match="not a GridArchive state"):
        udqd.GridArchive.from_state(a.state())
    bad = a.state()
    bad["measures"] = bad["measures"][::-1].copy()  # measures no longer in their cells
    with pytest.raises(ValueError, match="but its measures .* belong to cell"):
        from_state(bad)


def test_bad_arguments():
    with pytest.raises(ValueError):
        CVTArchive(2, 3, ((0, 1), (0, 1)), custom_centroids=np.zeros((0, 2)))
    with pytest.raises(ValueError):
        CVTArchive(2, 3, ((0, 1), (0, 1)), custom_centroids=[[0.0, np.nan]])
    with pytest.raises(ValueError):
        CVTArchive(2, 3, ((0, 1), (0, 1)), custom_centroids=np.zeros((3, 3)))
    with pytest.raises(TypeError):
        CVTArchive(2, 2.5, ((0, 1), (0, 1)))
    with pytest.raises(ValueError):
        CVTArchive(2, 10, ((1, 0),))
    a = CVTArchive(2, 2, ((0, 1),), custom_centroids=[[0.2], [0.8]])
    with pytest.raises(ValueError):
        a.add([[0.0, 0.0]], [1.0], [[np.inf]])
    assert len(a) == 0


def test_map_elites_on_a_cvt_archive():
    task = udqd.tasks.FunctionTask(lambda x: (np.sum(x**2, 1), (x[:, :2] + 1) / 2), 3, -1, 1, minimize=True)
    arch = CVTArchive(3, 25, ((0, 1), (0, 1)), samples=2000, seed=0, minimize=True)
    me = udqd.MapElites(task, arch, n_init=50, seed=0)
    me.run(20, progress=False)
    assert len(me.archive) > 5
    me2 = udqd.MapElites.from_state(me.state(), task)
    assert type(me2.archive) is CVTArchive
    np.testing.assert_array_equal(me2.archive.data()["solution"], me.archive.data()["solution"])
