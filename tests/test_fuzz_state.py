"""Fuzzing the loaders of saved state: MapElites.load and DesignSession.load
on damaged files (bit flips, truncation) and on hand-edited fields (any
field replaced by a random value of random kind and shape). Either a
ValueError naming the file, or a run that is internally consistent."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import udqd
from udqd.tasks import FunctionTask
from fuzz_support import NASTY, fuzz

TASK = FunctionTask(lambda x: (x.sum(1), (x[:, :2] + 1) / 2), 3, -1.0, 1.0, minimize=True)


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    me = udqd.MapElites(TASK, seed=5, n_init=40, batch_size=8, archive=udqd.GridArchive(
        3, (6, 6), ((0, 1), (0, 1)), minimize=True))
    me.run(4, progress=False)
    return me.save(tmp_path_factory.mktemp("fz") / "run.npz")


@pytest.fixture(scope="module")
def session_dir(tmp_path_factory):
    s = udqd.DesignSession(TASK, seed=1, n_init=80, batch_size=8, dims=(6, 6))
    s.illuminate(2, progress=False)
    mask = s.archive.data()["measures"][:, 0] > 0.5
    s.select(mask, variant="udhm")
    d = tmp_path_factory.mktemp("fzs")
    s.save(d)
    return d


def load_or_refuse(load, path, named):
    """``load(path, TASK)``, or None after a ValueError whose message names ``named``."""
    try:
        return load(path, TASK)
    except ValueError as exc:
        assert named in str(exc)
        return None


def consistent(me):
    el = me.archive.data()
    np.testing.assert_array_equal(me.archive.index_of(el["measures"]), el["index"])
    assert me.generation >= 0 and me.evaluations >= 0 and 0 <= me._valid_rate <= 1


@fuzz(120)
@given(flips=st.lists(st.tuples(st.integers(0, 10**7), st.integers(0, 7)), min_size=1, max_size=3),
       cut=st.one_of(st.none(), st.integers(0, 10**7)))
def test_damaged_checkpoint(run_file, tmp_path_factory, flips, cut):
    b = bytearray(run_file.read_bytes())
    for pos, bit in flips:
        b[pos % len(b)] ^= 1 << bit
    if cut is not None:
        b = b[: cut % (len(b) + 1)]
    p = tmp_path_factory.mktemp("dmg") / "run.npz"
    p.write_bytes(bytes(b))
    me = load_or_refuse(udqd.MapElites.load, p, str(p))
    if me is not None:
        consistent(me)


random_values = st.one_of(
    NASTY.map(np.array), st.integers(-10, 10**12).map(np.array), st.booleans().map(np.array),
    st.text(max_size=8).map(np.array), st.sampled_from(["{}", "[]", "null", '{"a": 1}', "nan"]).map(np.array),
    hnp.arrays(st.sampled_from([np.float64, np.int64, np.bool_, np.float32]), hnp.array_shapes(max_dims=2, max_side=5)),
)


@fuzz(150)
@given(data=st.data(), value=random_values, delete=st.booleans())
def test_edited_checkpoint(run_file, tmp_path_factory, data, value, delete):
    with np.load(run_file) as f:
        st_ = {k: f[k] for k in f.files}
    key = data.draw(st.sampled_from(sorted(st_)))
    if delete:
        del st_[key]
    else:
        st_[key] = value
    p = tmp_path_factory.mktemp("edit") / "run.npz"
    np.savez(p, **st_)
    me = load_or_refuse(udqd.MapElites.load, p, str(p))
    if me is not None:
        consistent(me)
        me.run(1, progress=False)  # whatever was accepted still runs


@fuzz(100)
@given(data=st.data(), value=random_values, delete=st.booleans(), meta_edit=st.booleans(),
       meta_value=st.one_of(st.integers(-5, 5), st.floats(allow_nan=True), st.text(max_size=3), st.none()))
def test_edited_session(session_dir, tmp_path_factory, data, value, delete, meta_edit, meta_value):
    with np.load(session_dir / "session.npz") as f:
        st_ = {k: f[k] for k in f.files}
    if meta_edit:
        meta = json.loads(str(st_["meta"]))
        key = data.draw(st.sampled_from(sorted(meta)))
        meta[key] = meta_value
        st_["meta"] = np.array(json.dumps(meta))
    else:
        key = data.draw(st.sampled_from(sorted(st_)))
        if delete:
            del st_[key]
        else:
            st_[key] = value
    d = tmp_path_factory.mktemp("sess")
    np.savez(d / "session.npz", **st_)
    shutil.copy(session_dir / "session.json", d / "session.json")
    s = load_or_refuse(udqd.DesignSession.load, d, "session.npz")
    if s is None:
        return
    consistent(s.map_elites)
    for dec in s.decisions:
        assert dec.genomes.shape[1] == 3
        d_ = dec.drift(dec.genomes[:3])
        assert np.isfinite(d_).all()


@fuzz(60)
@given(flips=st.lists(st.tuples(st.integers(0, 10**7), st.integers(0, 7)), min_size=1, max_size=2))
def test_damaged_session(session_dir, tmp_path_factory, flips):
    b = bytearray((session_dir / "session.npz").read_bytes())
    for pos, bit in flips:
        b[pos % len(b)] ^= 1 << bit
    d = tmp_path_factory.mktemp("sdmg")
    (d / "session.npz").write_bytes(bytes(b))
    s = load_or_refuse(udqd.DesignSession.load, d, "session.npz")
    if s is not None:
        consistent(s.map_elites)
