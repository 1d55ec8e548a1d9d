"""benches/peers.py keeps working (a few generations, no timing): the
pyribs loop it times does what udqd's MapElites does."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import udqd

pytest.importorskip("ribs")


def _peers():
    path = Path(__file__).resolve().parents[1] / "benches" / "peers.py"
    spec = importlib.util.spec_from_file_location("peers", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_three_loops_fill_alike_archives():
    peers = _peers()
    task = udqd.tasks.PathPlanning()
    cov = {}
    for name, run in [("core", lambda: peers.run_udqd(task, 40, 0, True)),
                      ("python", lambda: peers.run_udqd(task, 40, 0, False)),
                      ("pyribs", lambda: peers.run_pyribs(task, 40, 0))]:
        cpu, wall, cov[name] = run()
        assert cpu >= 0 and wall > 0
    # 2000 initial samples and 40 x 32 valid children cover some 15-30 % of
    # the 30 x 30 grid whoever runs the loop
    assert all(0.1 < c < 0.5 for c in cov.values()), cov
    assert max(cov.values()) - min(cov.values()) < 0.1, cov


def test_the_insertion_streams_are_the_same_for_both_libraries():
    peers = _peers()
    batches = peers._stream(100, 32, 14, seed=1)
    assert len(batches) == 3 and batches[0][0].shape == (32, 14)
    _, a = peers._fill(lambda: udqd.GridArchive(14, (30, 30)), batches)
    from ribs.archives import GridArchive

    _, b = peers._fill(lambda: GridArchive(solution_dim=14, dims=(30, 30), ranges=[(0, 1), (0, 1)]), batches)
    assert len(a) == len(b)
    np.testing.assert_allclose(np.sort(a.data("dict")["objective"]), np.sort(b.data("objective")))


def test_the_cma_mae_side_by_side_runs_alike_on_both_archives():
    """The same emitter seeds give the same search on udqd's archive and on
    pyribs's (the tutorial's setup, a few iterations)."""
    import udqd.pyribs
    from ribs.archives import GridArchive

    peers = _peers()
    ours = peers.run_cma_mae(udqd.pyribs.GridArchive, 3, 0, dim=10)
    theirs = peers.run_cma_mae(GridArchive, 3, 0, dim=10)
    assert ours[2:] == pytest.approx(theirs[2:], rel=1e-9) and ours[4] > 0
