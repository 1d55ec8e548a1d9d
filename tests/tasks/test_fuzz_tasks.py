"""Fuzzing both tasks, MapElites and Decision.drift: genome batches of every
shape, value and memory layout give a clear exception or results that obey
the tasks' definitions (checked independently: path length, wall test by
brute force, measures = end point / size, C and other layouts agree)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import udqd
from udqd.tasks import FunctionTask
from fuzz_support import NASTY, clear_or, floats, fuzz, laid_out

PLANNING = udqd.tasks.PathPlanning()
CONTROL = udqd.tasks.Neurocontrol(steps=60)


def genomes(dim, lo, hi):
    return st.one_of(
        hnp.arrays(np.float64, st.tuples(st.integers(0, 6), st.just(dim)), elements=floats(lo, hi, nasty=0.0)),
        hnp.arrays(np.float64, st.tuples(st.integers(0, 4), st.just(dim)), elements=floats(lo, hi, nasty=0.2)),
    )


def evaluated(task, g, data):
    """``task.evaluate`` of ``g`` in a drawn layout: the result, or None
    after the ValueError that non-finite genes must give."""
    kind, res = clear_or(task.evaluate, data.draw(laid_out(g)))
    if not np.isfinite(g).all():
        assert kind == "error" and isinstance(res, ValueError)
        return None
    assert kind == "ok", res
    return res


def polyline_lengths(points):
    """Length of each (K, 2) polyline of a (N, K, 2) batch."""
    return np.sqrt((np.diff(points, axis=1) ** 2).sum(-1)).sum(1)


@fuzz(150)
@given(g=genomes(14, -200, 200), data=st.data())
def test_planning_results_follow_the_definition(g, data):
    res = evaluated(PLANNING, g, data)
    if res is None:
        return
    paths = PLANNING.paths(g)
    with np.errstate(over="ignore", invalid="ignore"):
        length = polyline_lengths(paths)
    far = (np.abs(paths) > 1e7).any((1, 2))
    for i in range(len(g)):
        if res.valid[i]:
            assert np.isfinite(res.objective[i]) and not far[i]
            assert res.objective[i] == pytest.approx(length[i], rel=1e-12)
            assert not PLANNING.maze.segments_hit(paths[i, :-1], paths[i, 1:]).any()
        elif not far[i] and np.isfinite(length[i]):
            assert PLANNING.maze.segments_hit(paths[i, :-1], paths[i, 1:]).any()
    ok = res.valid
    np.testing.assert_array_equal(res.measures[ok], np.clip(paths[ok, -1] / 400.0, 0, 1))
    again = PLANNING.evaluate(np.ascontiguousarray(g))
    np.testing.assert_array_equal(again.objective, res.objective)
    np.testing.assert_array_equal(again.valid, res.valid)


@fuzz(60)
@given(g=genomes(92, -3, 3), data=st.data())
def test_control_results_follow_the_definition(g, data):
    res = evaluated(CONTROL, g, data)
    if res is None:
        return
    traj = CONTROL.trajectories(g)
    assert np.isfinite(traj).all()
    length = polyline_lengths(traj)
    assert res.valid.all()
    np.testing.assert_allclose(res.objective, length, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(res.measures, np.clip(traj[:, -1] / 400.0, 0, 1))


@fuzz(100)
@given(x=st.one_of(st.sampled_from([None, "abc", 3.0, [[1, 2]], [[]], np.zeros((2, 14), complex),
                                     np.zeros((1, 14), object), np.zeros((2, 7, 2)), np.zeros(14)]),
                   hnp.arrays(st.sampled_from([np.int8, np.int64, np.float32, np.uint16, bool]),
                              st.tuples(st.integers(0, 3), st.sampled_from([13, 14, 15])))))
def test_wrong_batches_are_refused_clearly(x):
    kind, res = clear_or(PLANNING.evaluate, x)
    if kind == "ok":
        assert np.asarray(x).shape[1:] == (14,)


@fuzz(80)
@given(kw=st.fixed_dictionaries({}, optional={
    "n_nodes": st.one_of(st.integers(-2, 2**70), st.sampled_from([2.7, "7", None, True])),
    "bound": st.one_of(floats(-10, 1e3), NASTY, st.sampled_from(["200", None])),
}))
def test_planning_arguments(kw):
    kind, t = clear_or(udqd.tasks.PathPlanning, **kw)
    if kind == "ok":
        assert isinstance(t.n_nodes, int) and t.solution_dim == 2 * t.n_nodes
        assert np.isfinite(t.upper_bounds).all() and (t.upper_bounds > 0).all()


@fuzz(60)
@given(kw=st.fixed_dictionaries({}, optional={
    "heading_deg": st.one_of(floats(), NASTY), "steps": st.one_of(st.integers(-5, 10**7), st.sampled_from([2.5, "9"])),
    "start": st.one_of(st.none(), st.tuples(st.one_of(floats(), NASTY), floats())),
    "laser_range": st.one_of(floats(-5, 500), NASTY), "radius": st.one_of(floats(-5, 50), NASTY),
    "gain": st.one_of(floats(), NASTY), "bound": st.one_of(floats(-1, 10), NASTY),
}))
def test_control_arguments(kw):
    kind, t = clear_or(udqd.tasks.Neurocontrol, **kw)
    if kind == "ok" and t.steps <= 200:
        res = t.evaluate(np.zeros((1, 92)))
        assert res.valid.all() and np.isfinite(res.objective).all()


# -- MapElites -----------------------------------------------------------------------------------


def sphere(x):
    return (x**2).sum(1), np.array([x[:, 0], x[:, 1]]).T  # measures built transposed on purpose


@fuzz(40)
@given(d=st.integers(2, 5), batch=st.integers(1, 16), seed=st.integers(0, 2**31), gens=st.integers(0, 6),
       data=st.data())
def test_map_elites_stores_only_true_elites(d, batch, seed, gens, data):
    task = FunctionTask(sphere, d, -1.0, 1.0, minimize=True, measure_ranges=((-1, 1), (-1, 1)))
    x0 = np.random.default_rng(seed).uniform(-1, 1, (data.draw(st.integers(1, 30)), d))
    init = data.draw(laid_out(x0))
    me = udqd.MapElites(task, init=init, batch_size=batch, seed=seed, archive=udqd.GridArchive(
        d, (5, 5), ((-1, 1), (-1, 1)), minimize=True))
    me.run(gens, progress=False)
    el = me.archive.data()
    obj, meas = sphere(el["solution"])
    np.testing.assert_array_equal(el["objective"], obj)
    np.testing.assert_array_equal(el["measures"], meas)
    np.testing.assert_array_equal(me.archive.index_of(meas), el["index"])
    twin = udqd.MapElites(task, init=x0, batch_size=batch, seed=seed, archive=udqd.GridArchive(
        d, (5, 5), ((-1, 1), (-1, 1)), minimize=True))
    twin.run(gens, progress=False)
    np.testing.assert_array_equal(twin.archive.data()["solution"], el["solution"])


# -- Decision.drift --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def decision():
    rng = np.random.default_rng(0)
    g = rng.normal(size=(40, 4))
    coords = g[:, :2] * 10
    return udqd.Decision.fit(g, coords[:, 0] > 0, coords=coords, seed=0)


@fuzz(120)
@given(x=st.one_of(hnp.arrays(np.float64, st.tuples(st.integers(0, 8), st.just(4)), elements=floats(-1e3, 1e3, 0.2)),
                   st.sampled_from([None, "x", [[1, 2, 3]], np.zeros((2, 5)), np.zeros(4), np.zeros((1, 4), complex)])),
       data=st.data())
def test_drift_is_in_unit_interval_or_refused(decision, x, data):
    given_x = data.draw(laid_out(x)) if isinstance(x, np.ndarray) and x.dtype == np.float64 else x
    kind, d = clear_or(decision.drift, given_x)
    if kind == "ok":
        a = np.asarray(x, float)
        assert np.isfinite(a).all() and d.shape == (len(a),)
        assert ((d >= 0) & (d <= 1)).all()
        np.testing.assert_array_equal(d, decision.drift(np.ascontiguousarray(a)))
