"""examples/cma_mae_planning.py runs (a tiny budget): pyribs's CMA-MAE
emitters in a design session on the path-planning maze, steered by a
decision."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import udqd

ROOT = Path(__file__).resolve().parents[2]


def test_cma_mae_planning_example_runs_and_writes_its_files(tmp_path):
    pytest.importorskip("ribs")
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join(p for p in [str(Path(udqd.__file__).resolve().parents[1]),
                                                    env.get("PYTHONPATH", "")] if p)
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "cma_mae_planning.py"), "--out", str(tmp_path),
                        "--generations", "12", "--emitters", "2", "--batch-size", "12"],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "cma_mae_exits.png").exists()
    back = udqd.DesignSession.load(tmp_path / "session")
    assert len(back.decisions) == 1 and len(back.archive) > 0
    assert "exit 1" in r.stdout and "wrote" in r.stdout
