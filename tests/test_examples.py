"""The scripts in examples/ run (small budgets) and write what they say."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import udqd

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {
    "planar_arm.py": ["arm_selection.png", "arm_archive.png", "session/session.npz"],
    "hand_mask.py": ["selection.npy", "hand_selection.png", "after_drift.png"],
    "two_rounds.py": ["session/session.npz"],
    "cvt_archive.py": ["cvt_archive.png", "run.npz"],
}


def _env():
    """The environment of an example: this udqd first on the path, no display."""
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join(p for p in [str(Path(udqd.__file__).resolve().parents[1]), env.get("PYTHONPATH", "")] if p)
    return env


@pytest.mark.parametrize("script", sorted(EXAMPLES))
def test_example_runs(script, tmp_path):
    env = _env()
    r = subprocess.run([sys.executable, str(ROOT / "examples" / script), "--out", str(tmp_path)],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    for name in EXAMPLES[script]:
        assert (tmp_path / name).exists(), name
    assert "wrote" in r.stdout


def test_seeding_drift_example_prints_a_residual_that_grows_with_the_noise():
    env = _env()
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "seeding_drift_and_gp_noise.py"), "--replicates", "0",
                        "--exits", "1", "2", "3", "--generations", "40"], env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = [line.split() for line in r.stdout.splitlines()[1:] if "skipped" not in line]
    assert rows and len(rows) % 5 == 0  # the fitted noise, then the four fixed ones, per decision
    for k in range(0, len(rows), 5):
        noise = [float(x[2]) for x in rows[k:k + 5]]
        rms = [float(x[3]) for x in rows[k:k + 5]]
        drift = [float(x[4]) for x in rows[k:k + 5]]
        assert noise[1:] == [0.01, 1.0, 10.0, 100.0]
        assert rms[1:] == sorted(rms[1:]) and all(0 <= d <= 1 for d in drift)
