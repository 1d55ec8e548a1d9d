"""udqd.GridArchive: hand-worked insertion, agreement with pyribs, stats, I/O, errors."""

from __future__ import annotations

import copy
import io
import pickle

import numpy as np
import pytest

import udqd
from udqd.archives import IMPROVED, NEW, NOT_ADDED, GridArchive

ribs_archives = pytest.importorskip("ribs.archives")


def small(minimize=False, **kw):
    return GridArchive(2, (2, 2), ((0, 1), (0, 1)), minimize=minimize, **kw)


def test_exported():
    assert udqd.GridArchive is GridArchive
    a = GridArchive(3)
    assert (a.solution_dim, a.dims, a.ranges, a.minimize, a.cells) == (3, (30, 30), ((0.0, 1.0), (0.0, 1.0)), False, 900)
    assert a.extra_fields == {} and len(a) == 0 and a.empty


# -- hand-worked insertion ------------------------------------------------------


def test_maximise_hand_worked():
    a = small()
    sol = np.arange(12, dtype=float).reshape(6, 2)
    obj = np.array([1.0, 1.0, 2.0, 0.5, 3.0, 3.0])
    meas = np.array([[0.1, 0.1], [0.2, 0.2], [0.3, 0.3], [0.4, 0.4], [0.9, 0.9], [0.6, 0.7]])
    r = a.add(sol, obj, meas)
    # row 1 ties row 0 (kept out), row 2 improves, row 3 is worse, row 5 ties row 4
    assert r["status"].tolist() == [NEW, NOT_ADDED, IMPROVED, NOT_ADDED, NEW, NOT_ADDED]
    assert r["index"].tolist() == [0, 0, 0, 0, 3, 3]
    d = a.data()
    assert d["index"].tolist() == [0, 3]
    assert d["objective"].tolist() == [2.0, 3.0]
    np.testing.assert_array_equal(d["solution"], sol[[2, 4]])
    np.testing.assert_array_equal(d["measures"], meas[[2, 4]])
    # a second batch against the filled archive: tie does not replace
    r = a.add([[9.0, 9.0], [8.0, 8.0]], [2.0, 3.5], [[0.0, 0.0], [1.0, 1.0]])
    assert r["status"].tolist() == [NOT_ADDED, IMPROVED]
    assert a.data("dict", "objective").tolist() == [2.0, 3.5]
    assert a.data("dict", "solution")[1].tolist() == [8.0, 8.0]


def test_minimise_hand_worked():
    a = small(minimize=True)
    obj = np.array([5.0, 6.0, 4.0, 4.0, -1.0])
    meas = np.array([[0.6, 0.1]] * 4 + [[0.0, 0.9]])
    sol = np.arange(10, dtype=float).reshape(5, 2)
    r = a.add(sol, obj, meas)
    assert r["status"].tolist() == [NEW, NOT_ADDED, IMPROVED, NOT_ADDED, NEW]
    assert r["index"].tolist() == [2, 2, 2, 2, 1]
    d = a.data()
    assert d["index"].tolist() == [1, 2]
    assert d["objective"].tolist() == [-1.0, 4.0]
    assert d["solution"].tolist() == [[8.0, 9.0], [4.0, 5.0]]


def test_edges_and_index_of_like_pyribs():
    rng = np.random.default_rng(3)
    dims, ranges = (7, 5, 3), ((-1.0, 2.0), (0.0, 0.3), (10.0, 11.0))
    ours = GridArchive(2, dims, ranges)
    theirs = ribs_archives.GridArchive(solution_dim=2, dims=dims, ranges=ranges)
    lo = np.array([r[0] for r in ranges])
    hi = np.array([r[1] for r in ranges])
    m = lo + (hi - lo) * rng.uniform(-0.3, 1.3, size=(5000, 3))
    # exact cell boundaries, bounds and values just off them
    bnd = [np.linspace(l, h, d + 1) for l, h, d in zip(lo, hi, dims)]
    k = 50
    m2 = np.stack([rng.choice(b, k) + rng.choice([0, 1e-7, -1e-7, 1e-12], k) for b in bnd], axis=1)
    m = np.concatenate([m, m2, [lo, hi, lo - 1e3, hi + 1e3]])
    np.testing.assert_array_equal(ours.index_of(m), theirs.index_of(m))
    assert ours.index_of(np.array([hi + 5]))[0] == ours.cells - 1
    assert ours.index_of(np.array([lo - 5]))[0] == 0


# -- agreement with pyribs --------------------------------------------------------


@pytest.mark.parametrize("minimize", [False, True])
@pytest.mark.parametrize("batch", [1, 32, 1000])
def test_same_stream_as_pyribs(minimize, batch):
    rng = np.random.default_rng(42 + batch)
    dims, D = (10, 12), 4
    sign = -1.0 if minimize else 1.0
    # pyribs maximises: it sees -f when we minimise f, and a QD score of
    # sum(-f - (-offset)) = sum(offset - f), ours when minimising.
    ours = GridArchive(D, dims, ((0, 1), (-1, 1)), minimize=minimize, qd_score_offset=-5.0)
    theirs = ribs_archives.GridArchive(solution_dim=D, dims=dims, ranges=((0, 1), (-1, 1)),
                                       qd_score_offset=sign * -5.0)
    for _ in range(max(1, 4000 // batch)):
        sol = rng.normal(size=(batch, D))
        obj = rng.integers(-20, 20, size=batch).astype(float)  # many ties
        meas = np.column_stack([rng.uniform(-0.1, 1.1, batch), rng.uniform(-1.2, 1.2, batch)])
        r = ours.add(sol, obj, meas)
        t = theirs.add(sol, sign * obj, meas)
        # status agrees wherever a row's cell appears once in the batch
        cells, counts = np.unique(r["index"], return_counts=True)
        single = np.isin(r["index"], cells[counts == 1])
        np.testing.assert_array_equal(r["status"][single], t["status"][single])
        np.testing.assert_array_equal(r["index"], theirs.index_of(meas))
    d, td = ours.data(), theirs.data()
    order = np.argsort(td["index"])
    np.testing.assert_array_equal(d["index"], td["index"][order])
    np.testing.assert_array_equal(d["objective"], sign * td["objective"][order])
    np.testing.assert_array_equal(d["measures"], td["measures"][order])
    np.testing.assert_array_equal(d["solution"], td["solution"][order])
    s, ts = ours.stats, theirs.stats
    assert s.num_elites == ts.num_elites
    assert s.coverage == pytest.approx(float(ts.coverage))
    assert s.qd_score == pytest.approx(float(ts.qd_score))
    assert s.norm_qd_score == pytest.approx(float(ts.norm_qd_score))
    assert s.obj_mean == pytest.approx(sign * float(ts.obj_mean))
    best, worst = (s.obj_min, s.obj_max) if minimize else (s.obj_max, s.obj_min)
    assert best == sign * float(ts.obj_max)
    assert worst == sign * float(np.min(td["objective"]))


def test_pandas_columns_like_pyribs():
    ours = GridArchive(3, (4, 4), ((0, 1), (0, 1)), extra_fields={"penalty": ((), np.float64)})
    theirs = ribs_archives.GridArchive(
        solution_dim=3, dims=(4, 4), ranges=((0, 1), (0, 1)), extra_fields={"penalty": ((), np.float64)}
    )
    rng = np.random.default_rng(0)
    s, o, m, p = rng.normal(size=(50, 3)), rng.normal(size=50), rng.uniform(size=(50, 2)), rng.uniform(size=50)
    ours.add(s, o, m, penalty=p)
    theirs.add(s, o, m, penalty=p)
    df = ours.data("pandas")
    tdf = theirs.data(return_type="pandas")
    assert list(df.columns) == ["index", "objective", "measures_0", "measures_1", "solution_0", "solution_1",
                                "solution_2", "penalty"]
    assert set(df.columns) <= set(tdf.columns)
    tdf = tdf.sort_values("index").reset_index(drop=True)
    for c in df.columns:
        np.testing.assert_array_equal(df[c].to_numpy(), tdf[c].to_numpy())


# -- stats ---------------------------------------------------------------------------


def test_stats_values():
    a = GridArchive(1, (2, 5), ((0, 1), (0, 1)), qd_score_offset=-1.0)
    s = a.stats
    assert (s.num_elites, s.coverage, s.qd_score, s.obj_max, s.obj_min, s.obj_mean) == (0, 0.0, 0.0, None, None, None)
    a.add([[0], [0], [0]], [1.0, 4.0, -2.0], [[0.05, 0.05], [0.95, 0.95], [0.5, 0.5]])
    s = a.stats
    assert s.num_elites == 3 and s.coverage == pytest.approx(0.3)
    assert s.qd_score == pytest.approx((1 + 1) + (4 + 1) + (-2 + 1))
    assert s.norm_qd_score == pytest.approx(s.qd_score / 10)
    assert (s.obj_max, s.obj_min) == (4.0, -2.0)
    assert s.obj_mean == pytest.approx(1.0)

    b = GridArchive(1, (2, 5), ((0, 1), (0, 1)), minimize=True, qd_score_offset=10.0)
    b.add([[0], [0]], [1.0, 4.0], [[0.05, 0.05], [0.95, 0.95]])
    assert b.stats.qd_score == pytest.approx((10 - 1) + (10 - 4))
    b.clear()
    assert len(b) == 0 and b.stats.obj_max is None and b.stats.qd_score == 0.0


# -- extras ---------------------------------------------------------------------------------


FIELDS = {"exits": ((3,), np.int64), "escaped": ((), bool)}


def test_extras_follow_their_elite():
    a = small(minimize=True, extra_fields=FIELDS)
    r = a.add(
        np.zeros((4, 2)),
        [3.0, 2.0, 1.0, 5.0],
        [[0.1, 0.1], [0.1, 0.1], [0.9, 0.9], [0.1, 0.1]],
        exits=[[1, 1, 1], [2, 2, 2], [3, 3, 3], [4, 4, 4]],
        escaped=[False, True, False, True],
    )
    assert r["status"].tolist() == [NEW, IMPROVED, NEW, NOT_ADDED]
    d = a.data()
    assert d["exits"].dtype == np.int64 and d["exits"].shape == (2, 3)
    assert d["escaped"].dtype == bool and d["escaped"].shape == (2,)
    assert d["exits"].tolist() == [[2, 2, 2], [3, 3, 3]]
    assert d["escaped"].tolist() == [True, False]
    df = a.data("pandas")
    assert list(df.columns)[-4:] == ["exits_0", "exits_1", "exits_2", "escaped"]
    assert df["escaped"].dtype == bool and df["exits_0"].dtype == np.int64
    sub = a.data(fields=["objective", "exits"])
    assert list(sub) == ["objective", "exits"]
    elites = list(a)
    assert [e["index"] for e in elites] == [0, 3]
    assert elites[0]["exits"].tolist() == [2, 2, 2] and bool(elites[0]["escaped"]) is True


def test_bad_extras():
    a = small(extra_fields=FIELDS)
    ok = dict(exits=np.zeros((1, 3), int), escaped=[True])
    args = (np.zeros((1, 2)), [1.0], [[0.5, 0.5]])
    with pytest.raises(ValueError, match="missing"):
        a.add(*args, exits=ok["exits"])
    with pytest.raises(ValueError, match="unknown"):
        a.add(*args, **ok, penalty=[1.0])
    with pytest.raises(ValueError, match=r"exits must have shape \(1, 3\)"):
        a.add(*args, exits=np.zeros((1, 2), int), escaped=[True])
    with pytest.raises(TypeError, match="exits"):
        a.add(*args, exits=np.full((1, 3), 0.5), escaped=[True])
    with pytest.raises(ValueError, match="reserved"):
        small(extra_fields={"objective": ((), float)})
    with pytest.raises(TypeError, match="plain data"):
        small(extra_fields={"x": ((), object)})
    with pytest.raises(ValueError, match="no extra fields"):
        small().add(*args, penalty=[1.0])
    assert len(a) == 0


# -- bad inputs ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "sol,obj,meas,match",
    [
        (np.zeros((2, 3)), [1.0, 2.0], np.zeros((2, 2)), r"solution must have 2 columns|solution must have shape \(N, 2\)"),
        (np.zeros((2, 2)), [1.0, 2.0], np.zeros((2, 3)), r"measures must have 2 columns|measures must have shape \(N, 2\)"),
        (np.zeros((2, 2)), np.array([1.0, np.nan]), np.zeros((2, 2)), "objective must be finite.*row 1"),
        (np.zeros((2, 2)), [1.0, np.nan], np.zeros((2, 2)), "objective must be finite"),
        (np.zeros((2, 2)), np.ones(2), np.array([[0.1, 0.2], [0.1, -np.inf]]), "measures must be finite.*row 1, column 1"),
        (np.zeros((2, 2)), [1.0, 2.0], [[0.1, 0.2], [np.nan, 0.1]], "measures must be finite"),
        (np.zeros((2, 2)), [1.0, 2.0], [[0.1, np.inf], [0.1, 0.1]], "measures must be finite"),
        ([[0.0, 0.0], [np.inf, 0.0]], [1.0, 2.0], np.zeros((2, 2)), "solution must be finite"),
        (np.zeros((3, 2)), [1.0, 2.0], np.zeros((2, 2)), "solution has 3 rows but objective has 2"),
        (np.zeros((2, 2)), [1.0, 2.0], np.zeros((1, 2)), "measures has 1 rows but objective has 2"),
        (np.zeros(2), [1.0], np.zeros((1, 2)), r"solution must have shape \(N, 2\)"),
        (np.zeros((1, 2)), [[1.0]], np.zeros((1, 2)), r"objective must have shape \(N,\)"),
    ],
)
def test_bad_inputs_raise_and_leave_archive_unchanged(sol, obj, meas, match):
    a = small()
    a.add([[7.0, 7.0]], [0.0], [[0.9, 0.9]])
    before = a.state()
    with pytest.raises(ValueError, match=match):
        a.add(sol, obj, meas)
    after = a.state()
    for k in before:
        np.testing.assert_array_equal(before[k], after[k])


def test_bad_types_and_construction():
    a = small()
    with pytest.raises(TypeError):
        a.add([["a", "b"]], [1.0], [[0.1, 0.1]])
    with pytest.raises(ValueError, match="finite"):
        a.index_of([[np.nan, 0.0]])
    with pytest.raises(ValueError, match="same length"):
        GridArchive(2, (3, 3), ((0, 1),))
    with pytest.raises(ValueError, match="lower < upper"):
        GridArchive(2, (3,), ((1, 0),))
    with pytest.raises(ValueError, match="at least 1"):
        GridArchive(2, (0, 3), ((0, 1), (0, 1)))
    with pytest.raises(ValueError, match="solution_dim"):
        GridArchive(0)
    with pytest.raises(ValueError, match="return_type"):
        a.data("tuple")
    with pytest.raises(ValueError, match="unknown fields"):
        a.data(fields=["nope"])


def test_empty_batch_and_non_float_input():
    a = small()
    r = a.add(np.empty((0, 2)), np.empty(0), np.empty((0, 2)))
    assert r["status"].shape == (0,) and r["index"].shape == (0,)
    r = a.add([], [], [])
    assert r["status"].shape == (0,)
    # int and float32 inputs and non-contiguous views are fine
    big = np.arange(20, dtype=float).reshape(2, 10)
    r = a.add(big[:, ::5], np.array([1, 2], dtype=np.int32), np.array([[0.1, 0.1], [0.9, 0.9]], dtype=np.float32))
    assert r["status"].tolist() == [NEW, NEW]
    assert a.data()["solution"].tolist() == [[0.0, 5.0], [10.0, 15.0]]
    assert len(a) == 2


# -- sampling, rescoring, saving ---------------------------------------------------------------


def test_sample_elites_deterministic():
    a = GridArchive(2, (10, 10), extra_fields={"escaped": ((), bool)})
    with pytest.raises(ValueError, match="empty"):
        a.sample_elites(3, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    a.add(rng.normal(size=(200, 2)), rng.normal(size=200), rng.uniform(size=(200, 2)), escaped=rng.uniform(size=200) < 0.5)
    s1 = a.sample_elites(64, np.random.default_rng(5))
    s2 = a.sample_elites(64, np.random.default_rng(5))
    for k in s1:
        np.testing.assert_array_equal(s1[k], s2[k])
    occ = a.occupied_indices()
    np.testing.assert_array_equal(occ, a.data()["index"])
    want = occ[np.random.default_rng(5).integers(0, len(occ), 64)]
    np.testing.assert_array_equal(s1["index"], want)
    d = a.data()
    pos = np.searchsorted(d["index"], want)
    for k in ("objective", "measures", "solution", "escaped"):
        np.testing.assert_array_equal(s1[k], d[k][pos])


def test_rescore():
    a = small(extra_fields={"penalty": ((), float)})
    a.add(np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]), [1.0, 2.0, 3.0], [[0.1, 0.1], [0.9, 0.1], [0.9, 0.9]],
          penalty=[0.1, 0.2, 0.3])
    seen = {}

    def fn(sol, data):
        seen.update(data)
        return sol[:, 0] * 10 - data["penalty"]

    r = a.rescore(fn)
    assert r["status"].tolist() == [NEW, NEW, NEW]
    assert set(seen) == {"index", "objective", "measures", "solution", "penalty"}
    d = a.data()
    np.testing.assert_allclose(d["objective"], [9.9, 19.8, 29.7])
    assert d["penalty"].tolist() == [0.1, 0.2, 0.3]
    before = a.state()
    with pytest.raises(ValueError, match="3 objectives"):
        a.rescore(lambda s, d: np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        a.rescore(lambda s, d: np.full(3, np.nan))
    with pytest.raises(RuntimeError):
        a.rescore(lambda s, d: (_ for _ in ()).throw(RuntimeError("boom")))
    after = a.state()
    for k in before:
        np.testing.assert_array_equal(before[k], after[k])


def test_state_roundtrip_npz_bit_for_bit(tmp_path):
    rng = np.random.default_rng(11)
    a = GridArchive(3, (5, 6), ((0, 1), (-2, 2)), minimize=True, qd_score_offset=3.0, extra_fields=FIELDS)
    n = 300
    a.add(rng.normal(size=(n, 3)), rng.normal(size=n), rng.uniform(-2, 2, size=(n, 2)),
          exits=rng.integers(0, 4, (n, 3)), escaped=rng.uniform(size=n) < 0.3)
    buf = io.BytesIO()
    np.savez(buf, **a.state())
    buf.seek(0)
    with np.load(buf, allow_pickle=False) as z:
        b = GridArchive.from_state(z)
    assert (b.solution_dim, b.dims, b.ranges, b.minimize, b.qd_score_offset) == (3, (5, 6), ((0.0, 1.0), (-2.0, 2.0)), True, 3.0)
    assert b.extra_fields == a.extra_fields
    da, db = a.data(), b.data()
    for k in da:
        assert da[k].dtype == db[k].dtype
        np.testing.assert_array_equal(da[k], db[k])
    assert a.stats == b.stats
    # the restored archive keeps working the same way
    s, o, m = rng.normal(size=(50, 3)), rng.normal(size=50), rng.uniform(-2, 2, size=(50, 2))
    ex = dict(exits=rng.integers(0, 4, (50, 3)), escaped=rng.uniform(size=50) < 0.3)
    ra, rb = a.add(s, o, m, **ex), b.add(s, o, m, **ex)
    np.testing.assert_array_equal(ra["status"], rb["status"])
    with pytest.raises(ValueError, match="not a GridArchive state"):
        GridArchive.from_state({"format": np.array("something else")})


def test_from_data_and_replace_contents():
    rng = np.random.default_rng(2)
    a = GridArchive(2, (4, 4), extra_fields={"penalty": ((), np.float32)})
    a.add(rng.normal(size=(40, 2)), rng.normal(size=40), rng.uniform(size=(40, 2)), penalty=rng.uniform(size=40))
    d = a.data()
    b = GridArchive.from_data(2, (4, 4), ((0, 1), (0, 1)), d)
    assert b.extra_fields == {"penalty": ((), np.dtype(np.float32))}
    for k, v in b.data().items():
        np.testing.assert_array_equal(v, d[k])
    c = GridArchive(2, (4, 4), extra_fields={"penalty": ((), np.float32)})
    c.add([[0.0, 0.0]], [100.0], [[0.0, 0.0]], penalty=[0.0])
    c.replace_contents(d)
    for k, v in c.data().items():
        np.testing.assert_array_equal(v, d[k])
    before = c.state()
    with pytest.raises(ValueError):
        c.replace_contents({"solution": d["solution"], "objective": d["objective"] * np.nan, "measures": d["measures"],
                            "penalty": d["penalty"]})
    for k, v in c.state().items():
        np.testing.assert_array_equal(v, before[k])


def test_pickle_and_deepcopy_go_through_state():
    a = GridArchive(2, (3, 3), minimize=True, extra_fields={"escaped": ((), bool)})
    a.add([[1.0, 2.0], [3.0, 4.0]], [1.0, 2.0], [[0.1, 0.1], [0.9, 0.9]], escaped=[True, False])
    for b in (pickle.loads(pickle.dumps(a)), copy.deepcopy(a)):
        assert b is not a and b.minimize and b.extra_fields == a.extra_fields
        for k, v in a.data().items():
            np.testing.assert_array_equal(b.data()[k], v)
        b.clear()
        assert len(a) == 2


def test_empty_archive_reads():
    a = GridArchive(3, extra_fields=FIELDS)
    df = a.data("pandas")
    assert len(df) == 0
    assert list(df.columns) == ["index", "objective", "measures_0", "measures_1", "solution_0", "solution_1",
                                "solution_2", "exits_0", "exits_1", "exits_2", "escaped"]
    d = a.data()
    assert d["solution"].shape == (0, 3) and d["exits"].shape == (0, 3) and d["escaped"].dtype == bool
    assert list(a) == [] and a.occupied_indices().shape == (0,)
    assert a.rescore(lambda s, d: s[:, 0])["status"].shape == (0,)


def test_sample_solutions_is_sample_elites_solutions():
    a = udqd.GridArchive(3, (4, 4))
    rng = np.random.default_rng(0)
    a.add(rng.normal(size=(40, 3)), rng.normal(size=40), rng.uniform(size=(40, 2)))
    want = a.sample_elites(25, np.random.default_rng(7))["solution"]
    got = a.sample_solutions(25, np.random.default_rng(7))
    np.testing.assert_array_equal(got, want)
    # solutions of each drawn cell, by the cells' own data
    d = a.data("dict")
    assert all(any(np.array_equal(r, s) for s in d["solution"]) for r in got)
    with pytest.raises(ValueError, match="empty"):
        udqd.GridArchive(3, (4, 4)).sample_solutions(2, 0)
    with pytest.raises(ValueError, match="no elite"):
        a._core.solutions(np.array([999], dtype=np.int64))


# -- one owner of the record: Rust code filling the store ----------------------------


TAG = {"tag": ((), np.int64)}


def _batch(seed=0, n=40):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 2)), rng.normal(size=n), rng.uniform(0, 1, (n, 2)), rng.integers(0, 99, n)


def test_add_with_keeps_the_extras_of_the_rows_the_store_kept():
    sol, obj, meas, tag = _batch()
    a, b = small(extra_fields=TAG), small(extra_fields=TAG)

    def fill(store):
        status, index, kept, _ = store.add(sol, obj, meas)
        return (index, kept, {"tag": tag}), status

    status = a.add_with(fill)
    ref = b.add(sol, obj, meas, tag=tag)
    np.testing.assert_array_equal(status, ref["status"])
    da, db = a.data(), b.data()
    for k in ("index", "objective", "solution", "tag"):
        np.testing.assert_array_equal(da[k], db[k])
    # a bool mask of kept rows means the same as their indices
    c = small(extra_fields=TAG)
    c.add_with(lambda store: ((lambda s, i, k, v: ((i, np.isin(np.arange(len(obj)), k), {"tag": tag}), None))
                              (*store.add(sol, obj, meas))))
    np.testing.assert_array_equal(c.data()["tag"], db["tag"])


def test_add_with_that_inserts_nothing_returns_its_result_and_leaves_the_archive():
    a = small(extra_fields=TAG)
    a.add(*_batch()[:3], tag=_batch()[3])
    before = a.data()
    assert a.add_with(lambda store: (None, len(store))) == len(a)
    after = a.data()
    for k in before:
        np.testing.assert_array_equal(before[k], after[k])


def test_takes_store_batches_only_where_the_store_holds_the_whole_row():
    assert small(extra_fields=TAG).takes_store_batches(TAG)
    assert small().takes_store_batches({})
    assert not small().takes_store_batches(TAG)
    assert not small(extra_fields=TAG).takes_store_batches({"tag": ((), np.float64)})
    assert not small(objective_dtype=np.float32).takes_store_batches({})
    assert not GridArchive((2, 1), (2, 2), ((0, 1), (0, 1))).takes_store_batches({})
    assert not GridArchive(2, (2, 2), ((0, 1), (0, 1)), solution_dtype=np.int32).takes_store_batches({})


def test_add_with_bad_extras_raises_and_leaves_no_stale_extras():
    sol, obj, meas, tag = _batch()
    a = small(extra_fields=TAG)
    a.add(sol, obj, meas, tag=tag)
    better = obj + 10.0  # every row beats its cell's elite

    def fill(extras):
        return lambda store: ((lambda s, i, k, v: ((i, k, extras), None))(*store.add(sol, better, meas)))

    with pytest.raises(ValueError, match="extra fields"):
        a.add_with(fill({"other": tag}))
    np.testing.assert_array_equal(a.data()["tag"], 0)
    with pytest.raises(ValueError, match="shape"):
        a.add_with(fill({"tag": tag[:3]}))
    f32 = small(objective_dtype=np.float32)
    with pytest.raises(ValueError, match="add\\(\\)"):
        f32.add_with(lambda store: ((lambda s, i, k, v: ((i, k, {}), None))(*store.add(sol, obj, meas))))


def test_the_generations_rust_batches_keep_each_elites_exits():
    task = udqd.tasks.PathPlanning()
    me = udqd.MapElites(task, n_init=64, batch_size=32, seed=3)
    me.run(6, progress=False)
    assert me.archive.takes_store_batches(task.extra_fields)
    d = me.archive.data()
    res = task.evaluate(d["solution"])
    np.testing.assert_array_equal(d["exits"], res.extras["exits"])
    np.testing.assert_array_equal(d["escaped"], res.extras["escaped"])


# -- geometry -------------------------------------------------------------------------


def _area(p):
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def test_grid_geometry_by_hand():
    a = GridArchive(2, (3, 2), ((0, 3), (0, 1)))
    g = a.geometry
    assert (g.kind, g.cells, g.dims, g.measure_dim, g.ranges) == ("grid", 6, (3, 2), 2, ((0.0, 3.0), (0.0, 1.0)))
    # cell (1, 0) is 1 * 2 + 0 = 2: the middle column, lower row
    np.testing.assert_allclose(g.centres([2]), [[1.5, 0.25]])
    lo, hi = g.cell_bounds([2])
    np.testing.assert_allclose(lo, [[1.0, 0.0]])
    np.testing.assert_allclose(hi, [[2.0, 0.5]])
    np.testing.assert_array_equal(g.neighbours(2), [0, 3, 4])
    np.testing.assert_array_equal(g.neighbours(5), [3, 4])
    # every centre is in its own cell; neighbours are mutual
    np.testing.assert_array_equal(a.index_of(g.centres()), np.arange(6))
    for c in range(6):
        assert all(c in g.neighbours(n) for n in g.neighbours(c))
    e = g.edges()
    assert e.shape == (4 + 3, 2, 2)
    np.testing.assert_allclose(e[1], [[1, 0], [1, 1]])
    polys = g.polygons()
    assert len(polys) == 6 and sum(_area(p) for p in polys) == pytest.approx(3.0)
    np.testing.assert_allclose([p.mean(axis=0) for p in polys], g.centres())
    d = g.to_dict()
    assert d["dims"] == [3, 2] and len(d["edges"]) == 7 and d["edges"][1] == [1, 0, 1, 1]
    import json

    json.dumps(d)


def test_grid_geometry_in_one_and_three_measures_and_after_retessellate():
    g3 = GridArchive(2, (2, 3, 4), ((0, 1),) * 3).geometry
    assert g3.cells == 24 and len(g3.neighbours(0)) == 3 and len(g3.neighbours(17)) == 5
    with pytest.raises(ValueError, match="2 measures"):
        g3.edges()
    assert g3.to_dict()["edges"] is None
    g1 = GridArchive(2, (5,), ((0, 1),)).geometry
    np.testing.assert_array_equal(g1.neighbours(0), [1])
    np.testing.assert_allclose(g1.centres()[:, 0], [0.1, 0.3, 0.5, 0.7, 0.9])
    a = GridArchive(2, (2, 2), ((0, 1), (0, 1)))
    a.retessellate((4, 4))
    assert a.geometry.dims == (4, 4) and a.geometry.cells == 16


def test_geometry_bad_input():
    g = small().geometry
    with pytest.raises(ValueError, match="cell"):
        g.neighbours(4)
    with pytest.raises(TypeError, match="integer"):
        g.neighbours(1.0)
    with pytest.raises(TypeError, match="integer"):
        g.neighbours(True)
    with pytest.raises(ValueError, match=r"\[0, 4\)"):
        g.centres([0, 4])
    with pytest.raises(TypeError, match="integer"):
        g.centres([0.5])
    assert g.centres([]).shape == (0, 2)


def test_grid_geometry_image_puts_each_value_in_its_cell():
    a = GridArchive(2, (3, 2), ((0, 3), (0, 1)))
    g = a.geometry
    img = g.image([2, 5], [7.0, 9.0])
    assert img.shape == (2, 3) and np.isnan(img).sum() == 4
    # cell 2 is (1, 0): measure 0's middle interval, measure 1's lower one
    assert img[0, 1] == 7.0 and img[1, 2] == 9.0
    assert g.extent == (0.0, 3.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="one number per cell"):
        g.image([0, 1], [1.0])
    with pytest.raises(ValueError, match="2 measures"):
        GridArchive(2, (3,), ((0, 1),)).geometry.image([0], [1.0])
