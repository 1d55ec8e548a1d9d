"""Saved files udqd cannot take back are a StateError (a ValueError), from
the file reader, the archives, the MapElites checkpoint and the saved task."""

import numpy as np
import pytest

import udqd
from udqd._io import load_npz
from udqd.tasks.registry import SavedTaskError


def test_state_error_is_a_value_error_and_public():
    assert issubclass(udqd.StateError, ValueError)
    assert issubclass(SavedTaskError, udqd.StateError)


def test_a_damaged_file_is_a_state_error(tmp_path):
    p = tmp_path / "run.npz"
    p.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(udqd.StateError, match="not a readable"):
        load_npz(p, "checkpoint")
    with pytest.raises(FileNotFoundError):
        load_npz(tmp_path / "missing.npz", "checkpoint")


def test_archive_states_of_another_kind_or_incomplete_are_refused():
    a = udqd.GridArchive(2, (3, 3))
    a.add(np.zeros((1, 2)), np.ones(1), np.full((1, 2), 0.5))
    state = a.state()
    with pytest.raises(udqd.StateError, match="format"):
        udqd.CVTArchive.from_state(state)
    del state["format"]
    with pytest.raises(udqd.StateError, match="format"):
        udqd.GridArchive.from_state(state)
    state = a.state()
    state.pop(next(k for k in state if k != "format"))
    with pytest.raises(udqd.StateError, match="missing"):
        udqd.GridArchive.from_state(state)


def test_a_checkpoint_of_another_format_is_refused(tmp_path):
    task = udqd.tasks.PathPlanning()
    me = udqd.MapElites(task, seed=0, n_init=20)
    me.initialize()
    path = me.save(tmp_path / "run.npz")
    d = load_npz(path, "checkpoint")
    d["format"] = np.array("udqd.Other/1")
    np.savez(tmp_path / "other.npz", **d)
    with pytest.raises(udqd.StateError, match="MapElites checkpoint"):
        udqd.MapElites.load(tmp_path / "other.npz", task)
