"""Fuzzing GridArchive against pyribs's GridArchive on random streams of
batches, in every memory layout (C, Fortran, stepped, negative strides,
read-only, unaligned, lists), and its bad inputs."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from ribs.archives import GridArchive as RibsGrid

import udqd
from fuzz_support import NASTY, clear_or, floats, fuzz, laid_out


@st.composite
def archive_setup(draw):
    m = draw(st.integers(1, 3))
    dims = tuple(draw(st.lists(st.integers(1, 12), min_size=m, max_size=m)))
    ranges = []
    for _ in range(m):
        lo = draw(st.floats(-100, 100))
        width = draw(st.sampled_from([1.0, 0.5, 2.0, 3.7, 1e-3, 1e3]))
        ranges.append((lo, lo + width))
    return draw(st.integers(1, 5)), dims, tuple(ranges), draw(st.booleans())


@st.composite
def batch(draw, d, ranges, ties):
    n = draw(st.integers(0, 40))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    lo = np.array([r[0] for r in ranges])
    hi = np.array([r[1] for r in ranges])
    span = hi - lo
    meas = rng.uniform(lo - 0.2 * span, hi + 0.2 * span, (n, len(ranges)))  # some outside the ranges
    obj = rng.normal(size=n)
    if ties:
        obj = np.round(obj)
    sol = rng.normal(size=(n, d))
    return (draw(laid_out(sol)), draw(laid_out(obj)), draw(laid_out(meas)))


@fuzz(120)
@given(setup=archive_setup(), ties=st.booleans(), data=st.data())
def test_stream_matches_pyribs(setup, ties, data):
    d, dims, ranges, minimize = setup
    ours = udqd.GridArchive(d, dims, ranges, minimize=minimize)
    ribs = RibsGrid(solution_dim=d, dims=dims, ranges=ranges)
    sign = -1.0 if minimize else 1.0
    for _ in range(data.draw(st.integers(1, 5))):
        sol, obj, meas = data.draw(batch(d, ranges, ties))
        s, o, m = (np.array(x, dtype=float).reshape(shape) for x, shape in
                   ((sol, (-1, d)), (obj, (-1,)), (meas, (-1, len(dims)))))
        res = ours.add(sol, obj, meas)
        np.testing.assert_array_equal(res["index"], ribs.index_of(m) if len(m) else np.zeros(0, int))
        np.testing.assert_array_equal(ours.index_of(meas) if len(m) else [], res["index"])
        if len(o):
            ribs.add(s, sign * o, m)
    mine = ours.data()
    theirs = ribs.data()
    order = np.argsort(theirs["index"])
    np.testing.assert_array_equal(mine["index"], theirs["index"][order])
    np.testing.assert_array_equal(mine["objective"], sign * theirs["objective"][order])
    if not ties:  # with ties the winning row of a cell may be another one of the same objective
        np.testing.assert_array_equal(mine["measures"], theirs["measures"][order])
        np.testing.assert_array_equal(mine["solution"], theirs["solution"][order])
    st_ = ours.stats
    assert st_.num_elites == len(theirs["index"])
    assert st_.coverage == len(theirs["index"]) / np.prod(dims)
    back = udqd.GridArchive.from_state(ours.state())
    for k, v in back.data().items():
        np.testing.assert_array_equal(v, mine[k])


@fuzz(200)
@given(sol=st.one_of(st.lists(st.lists(st.one_of(floats(), NASTY), max_size=4), max_size=4),
                     st.sampled_from([None, "x", 3, [[1, 2]], np.zeros((2, 3), complex), np.zeros((2, 3, 1))])),
       obj=st.one_of(st.lists(st.one_of(floats(), NASTY), max_size=4), st.sampled_from([None, "x", [[1.0]]])),
       meas=st.one_of(st.lists(st.lists(st.one_of(floats(), NASTY), max_size=3), max_size=4),
                      st.sampled_from([None, [1.0, 2.0], np.zeros((2, 2), np.int8)])))
def test_bad_adds_raise_and_leave_the_archive_unchanged(sol, obj, meas):
    a = udqd.GridArchive(3, (4, 4), ((0, 1), (0, 1)))
    a.add(np.ones((2, 3)), [1.0, 2.0], [[0.1, 0.1], [0.9, 0.9]])
    before = a.data()
    kind, out = clear_or(a.add, sol, obj, meas)
    if kind == "error":
        after = a.data()
        for k in before:
            np.testing.assert_array_equal(before[k], after[k])
    else:
        s = np.asarray(sol, float)
        assert (s.shape[1:] == (3,) or s.size == 0) and np.isfinite(s).all()
        assert len(a) == len(before["index"]) + int((out["status"] == 2).sum())
        assert np.isfinite(np.asarray(obj, float)).all() and np.isfinite(np.asarray(meas, float)).all()


@fuzz(150)
@given(solution_dim=st.one_of(st.integers(-2, 2**65), st.sampled_from([2.5, "3", None, True])),
       dims=st.lists(st.one_of(st.integers(-1, 2**65), st.sampled_from([2.5, "3", None])), min_size=0, max_size=3),
       lo=st.one_of(floats(), NASTY), width=st.one_of(floats(-1, 10), NASTY))
def test_constructor_refuses_absurd_arguments_before_allocating(solution_dim, dims, lo, width):
    ranges = [(lo, lo + width)] * len(dims)
    kind, out = clear_or(udqd.GridArchive, solution_dim, dims, ranges)
    if kind == "ok":
        assert out.cells == int(np.prod([int(d) for d in dims])) and len(out) == 0
