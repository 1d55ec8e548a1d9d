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


# -- geometry -------------------------------------------------------------------------


def _area(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


#: A centre and four around it: the centre's Voronoi cell is the square
#: [0.3, 0.7]^2, each outer cell touches the centre and the two outer cells
#: beside it, never the one opposite.
FIVE = np.array([[0.5, 0.5], [0.1, 0.5], [0.5, 0.1], [0.9, 0.5], [0.5, 0.9]])


def test_cvt_geometry_by_hand():
    a = CVTArchive(2, centroids=FIVE, ranges=((0, 1), (0, 1)))
    g = a.geometry
    assert (g.kind, g.cells, g.measure_dim) == ("cvt", 5, 2)
    np.testing.assert_array_equal(g.centres(), FIVE)
    np.testing.assert_array_equal(g.centroids, FIVE)
    np.testing.assert_array_equal(g.neighbours(0), [1, 2, 3, 4])
    np.testing.assert_array_equal(g.neighbours(1), [0, 2, 4])
    np.testing.assert_array_equal(g.neighbours(3), [0, 2, 4])
    polys = g.polygons()
    np.testing.assert_allclose(np.sort(polys[0], axis=0), [[0.3, 0.3], [0.3, 0.3], [0.7, 0.7], [0.7, 0.7]], atol=1e-12)
    assert _area(polys[0]) == pytest.approx(0.16)
    assert sum(_area(p) for p in polys) == pytest.approx(1.0)
    d = g.to_dict()
    assert d["kind"] == "cvt" and d["centroids"] == FIVE.tolist() and len(d["edges"]) == len(g.edges())
    import json

    json.dumps(d)


def test_cvt_geometry_outlines_bound_the_cells():
    rng = np.random.default_rng(4)
    c = rng.uniform(0, 1, (40, 2)) * [2, 1] + [-1, 0]
    a = CVTArchive(2, centroids=c, ranges=((-1, 1), (0, 1)))
    g = a.geometry
    polys = g.polygons()
    assert sum(_area(p) for p in polys) == pytest.approx(2.0)
    # each cell's polygon holds its centroid, and a point inside is binned there
    np.testing.assert_array_equal(a.index_of(np.array([p.mean(axis=0) for p in polys])), np.arange(40))
    # every edge is a border between two cells (its middle is as near to two centroids) or the box's side
    e = g.edges()
    mid = e.mean(axis=1)
    d = np.sort(np.linalg.norm(mid[:, None] - c[None], axis=2), axis=1)
    on_side = np.isclose(mid[:, 0], -1) | np.isclose(mid[:, 0], 1) | np.isclose(mid[:, 1], 0) | np.isclose(mid[:, 1], 1)
    assert np.all(on_side | np.isclose(d[:, 0], d[:, 1]))
    assert np.all((e >= [-1 - 1e-9, -1e-9]) & (e <= [1 + 1e-9, 1 + 1e-9]))
    # the polygons' sides cover each border twice and the box's sides once; the edges each once
    perimeters = sum(np.linalg.norm(q - np.roll(q, -1, axis=0), axis=1).sum() for q in polys)
    assert np.linalg.norm(e[:, 1] - e[:, 0], axis=1).sum() == pytest.approx((perimeters + 6.0) / 2)
    # neighbours are mutual, and the two nearest centroids of any point near a border are neighbours
    for i in range(40):
        assert all(i in g.neighbours(j) for j in g.neighbours(i))
    p = rng.uniform([-1, 0], [1, 1], (2000, 2))
    dist = np.linalg.norm(p[:, None] - c[None], axis=2)
    near = np.argsort(dist, axis=1)[:, :2]
    gap = np.take_along_axis(dist, near, axis=1)
    for (i, j) in near[gap[:, 1] - gap[:, 0] < 1e-3]:
        assert j in g.neighbours(i)


def test_cvt_geometry_in_other_dimensions_and_small():
    g3 = CVTArchive(2, centroids=np.random.default_rng(0).uniform(0, 1, (30, 3)), ranges=((0, 1),) * 3).geometry
    for i in range(30):
        assert len(g3.neighbours(i)) >= 3 and all(i in g3.neighbours(j) for j in g3.neighbours(i))
    with pytest.raises(ValueError, match="2 measures"):
        g3.polygons()
    assert g3.to_dict()["edges"] is None
    g1 = CVTArchive(2, centroids=[[0.9], [0.1], [0.5]], ranges=((0, 1),)).geometry
    np.testing.assert_array_equal(g1.neighbours(2), [0, 1])
    np.testing.assert_array_equal(g1.neighbours(0), [2])
    two = CVTArchive(2, centroids=[[0.2, 0.5], [0.8, 0.5]], ranges=((0, 1), (0, 1))).geometry
    np.testing.assert_array_equal(two.neighbours(0), [1])
    assert sum(_area(p) for p in two.polygons()) == pytest.approx(1.0)
    one = CVTArchive(2, centroids=[[0.2, 0.5]], ranges=((0, 1), (0, 1))).geometry
    assert one.neighbours(0).size == 0 and _area(one.polygons()[0]) == pytest.approx(1.0)
    assert one.edges().shape == (4, 2, 2)  # the box's sides
    # a centroid outside the ranges has no polygon there, and takes nothing from the others
    out = CVTArchive(2, centroids=[[0.2, 0.5], [0.8, 0.5], [1.3, 0.5]], ranges=((0, 1), (0, 1))).geometry
    p = out.polygons()
    assert [_area(q) for q in p[:2]] == [pytest.approx(0.5), pytest.approx(0.5)] and p[2].shape == (0, 2)
    assert len(out.edges()) == 1 + 4  # the border at x = 0.5, then the four sides
    line = CVTArchive(2, centroids=[[0.1, 0.5], [0.4, 0.5], [0.7, 0.5], [0.9, 0.5]], ranges=((0, 1), (0, 1))).geometry
    assert 1 in line.neighbours(0) and 2 in line.neighbours(1)
    assert sum(_area(p) for p in line.polygons()) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="cell"):
        g1.neighbours(3)
