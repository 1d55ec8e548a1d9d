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


@pytest.mark.parametrize("script", sorted(EXAMPLES))
def test_example_runs(script, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join(p for p in [str(Path(udqd.__file__).resolve().parents[1]), env.get("PYTHONPATH", "")] if p)
    r = subprocess.run([sys.executable, str(ROOT / "examples" / script), "--out", str(tmp_path)],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    for name in EXAMPLES[script]:
        assert (tmp_path / name).exists(), name
    assert "wrote" in r.stdout
