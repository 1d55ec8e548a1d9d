"""Crash safety: a process that runs MapElites with checkpoints (or a design
session that saves after every iteration) is killed with SIGKILL at random
moments. The last checkpoint always loads, resuming from it gives the same
run as one that was never interrupted, bit for bit, no temp file survives
the next save, and a session's summary describes its data.

Kills per target: 5 in the CI profile, 100 with UDQD_FUZZ=long."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import udqd
from fuzz_support import SCALE

KILLS = 5 * SCALE
GENERATIONS = 60
SEED = 11


def child(code: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(Path(udqd.__file__).resolve().parents[1]) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(code)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)


def kill_after_start(proc: subprocess.Popen, delay: float) -> None:
    """Wait for the child's 'go' line (imports done), then SIGKILL it ``delay`` s later."""
    assert proc.stdout.readline().strip() == b"go", proc.stderr.read().decode()[-2000:]
    time.sleep(delay)
    proc.send_signal(signal.SIGKILL)
    proc.wait()


def same_archive(a, b):
    da, db = a.data(), b.data()
    assert da.keys() == db.keys()
    for k in da:
        np.testing.assert_array_equal(da[k], db[k], err_msg=k)


def planner():
    return udqd.tasks.PathPlanning()


def new_map_elites():
    return udqd.MapElites(planner(), seed=SEED, n_init=200, batch_size=32)


@pytest.fixture(scope="module")
def uninterrupted():
    me = new_map_elites()
    me.run(GENERATIONS, progress=False)
    return me


def test_map_elites_checkpoints_survive_sigkill(tmp_path, uninterrupted):
    rng = np.random.default_rng(0 if SCALE == 1 else None)
    resumed_from = []
    for k in range(KILLS):
        ck = tmp_path / f"k{k}" / "run.npz"
        proc = child(f"""
            import sys, udqd
            me = udqd.MapElites(udqd.tasks.PathPlanning(), seed={SEED}, n_init=200, batch_size=32)
            print("go", flush=True)
            me.run({GENERATIONS}, progress=False, checkpoint={str(ck)!r}, checkpoint_every=1)
            print("done", flush=True)
        """)
        kill_after_start(proc, float(rng.uniform(0.0, 1.5)))
        if not ck.exists():
            assert proc.returncode == -signal.SIGKILL
            resumed_from.append(None)  # killed before the first checkpoint
            continue
        me = udqd.MapElites.load(ck, planner())
        resumed_from.append(me.generation)
        me.run(GENERATIONS - me.generation, progress=False, checkpoint=ck)
        assert me.generation == GENERATIONS
        same_archive(me.archive, uninterrupted.archive)
        assert me.evaluations == uninterrupted.evaluations
        assert sorted(p.name for p in ck.parent.iterdir()) == ["run.npz"]  # no temp file left
    assert any(g is not None for g in resumed_from), resumed_from


ITERATIONS, GENS_PER = 12, 5


def session_script(directory) -> str:
    return f"""
        import udqd
        s = udqd.DesignSession(udqd.tasks.PathPlanning(), seed={SEED}, n_init=200, batch_size=32)
        print("go", flush=True)
        for _ in range({ITERATIONS}):
            s.illuminate({GENS_PER}, progress=False)
            s.save({str(directory)!r})
    """


@pytest.fixture(scope="module")
def uninterrupted_session():
    s = udqd.DesignSession(planner(), seed=SEED, n_init=200, batch_size=32)
    for _ in range(ITERATIONS):
        s.illuminate(GENS_PER, progress=False)
    return s


def test_session_saves_survive_sigkill(tmp_path, uninterrupted_session):
    rng = np.random.default_rng(1 if SCALE == 1 else None)
    loaded = 0
    for k in range(KILLS):
        d = tmp_path / f"s{k}"
        proc = child(session_script(d))
        kill_after_start(proc, float(rng.uniform(0.2, 2.0)))
        if not (d / "session.npz").exists():
            continue
        s = udqd.DesignSession.load(d, planner())
        loaded += 1
        summary = json.loads((d / "session.json").read_text())
        assert summary["generation"] == s.map_elites.generation and summary["iteration"] == s.iteration
        assert s.map_elites.generation == GENS_PER * s.iteration
        while s.iteration < ITERATIONS:
            s.illuminate(GENS_PER, progress=False)
        s.save(d)
        same_archive(s.archive, uninterrupted_session.archive)
        assert sorted(p.name for p in d.iterdir()) == ["session.json", "session.npz"]
    assert loaded > 0
