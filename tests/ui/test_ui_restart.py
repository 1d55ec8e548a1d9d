"""Sessions outlive their process: a server killed with SIGKILL and started
again with the same --session shows the same archive and history; and
`udqd select --session DIR --mask FILE` continues a session for another round."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi")
httpx = pytest.importorskip("httpx")

import udqd  # noqa: E402
from udqd.session import DesignSession  # noqa: E402

PYTHON_DIR = str(Path(udqd.__file__).resolve().parent.parent)


TOKEN = "token-of-the-restart-tests"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _get(url, **kw):
    return httpx.get(url, headers=AUTH, **kw)


def _post(url, **kw):
    return httpx.post(url, headers=AUTH, **kw)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = PYTHON_DIR + os.pathsep + env.get("PYTHONPATH", "")
    env["UDQD_UI_TOKEN"] = TOKEN
    return env


def _start(session_dir, port, *extra):
    p = subprocess.Popen([sys.executable, "-m", "udqd.cli", "ui", "--session", str(session_dir), "--port", str(port),
                          *extra], env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    base = f"http://127.0.0.1:{port}"
    t0 = time.time()
    while time.time() - t0 < 60:
        try:
            if _get(base + "/api/status", timeout=1).status_code == 200:
                return p, base
        except httpx.HTTPError:
            pass
        if p.poll() is not None:
            raise AssertionError(f"the server exited: {p.stdout.read()}")
        time.sleep(0.2)
    p.kill()
    raise AssertionError("the server did not start")


def _wait_idle(base, timeout=120):
    t0 = time.time()
    while time.time() - t0 < timeout:
        st = _get(base + "/api/status").json()
        if not st["busy"]:
            return st
        time.sleep(0.2)
    raise AssertionError("still busy")


def _view(base):
    a = _get(base + "/api/archive").json()
    return a, _get(base + "/api/decisions").json()


def test_sigkill_and_restart_show_the_same_session(tmp_path):
    d = tmp_path / "session"
    port = _free_port()
    p, base = _start(d, port, "--seed", "2")
    try:
        assert _post(base + "/api/illuminate", json={"generations": 150}).status_code == 202
        _wait_idle(base)
        a = _get(base + "/api/archive").json()
        cells = [c for c, e in zip(a["columns"]["cell"], a["columns"]["exit"]) if e == 1]
        r = _post(base + "/api/selection", json={"op": "set", "version": a["version"], "cells": cells})
        assert r.status_code == 200
        r = _post(base + "/api/decisions", json={"variant": "udhm", "penalty_weight": 4.0, "version": a["version"],
                                                 "cells": cells}, timeout=120)
        assert r.status_code == 201, r.text
        _wait_idle(base)
        before, history = _view(base)
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait(10)
    assert p.returncode == -signal.SIGKILL

    p, base = _start(d, port)
    try:
        _wait_idle(base)
        after, history_after = _view(base)
        out = ""
    finally:
        p.terminate()
        out = p.communicate(timeout=10)[0]
    assert "planning session" in out and "1 decisions" in out
    assert history_after == history and history[0]["variant"] == "udhm" and history[0]["penalty_weight"] == 4.0
    assert history[0]["before"]["correct"] == pytest.approx(100 * len(cells) / 900)
    for key in ("cell", "objective", "raw_objective", "penalty", "exit", "drift"):
        assert after["columns"][key] == before["columns"][key], key
    assert after["generation"] == before["generation"] == 150
    assert after["iteration"] == before["iteration"]
    # the map is the same t-SNE (same seed, same elites)
    assert np.allclose(after["columns"]["x"], before["columns"]["x"]) and after["membership"] == before["membership"]


def test_host_other_than_localhost_warns(tmp_path, monkeypatch, capsys):
    import uvicorn

    from udqd.cli import main

    from udqd.ui import cli as ui_cli

    calls = []

    class FakeServer:
        def __init__(self, config, service):
            self.config = config

        def run(self, sockets):
            calls.append(sockets[0].getsockname()[:2])

    monkeypatch.setattr(ui_cli, "_make_server", FakeServer)
    monkeypatch.setenv("UDQD_UI_TOKEN", TOKEN)
    port = _free_port()
    assert main(["ui", "--session", str(tmp_path / "s"), "--host", "0.0.0.0", "--port", str(port)]) == 0
    err = capsys.readouterr()
    assert "warning" in err.err and "0.0.0.0" in err.err and f"http://0.0.0.0:{port}/?token={TOKEN}" in err.out
    assert calls == [("0.0.0.0", port)]
    assert main(["ui", "--session", str(tmp_path / "s"), "--port", str(port)]) == 0  # the saved session opens again
    err = capsys.readouterr()
    assert "warning" not in err.err and calls[-1][0] == "127.0.0.1"
    assert main(["ui", "--session", str(tmp_path / "s"), "--task", "control", "--port", str(port)]) == 2
    assert "made with task planning, not control" in capsys.readouterr().err  # names the fix


def test_select_session_with_masks_runs_further_rounds(tmp_path):
    from udqd.cli import main

    d = tmp_path / "s"
    s = DesignSession(udqd.tasks.PathPlanning(), seed=4, n_init=300)
    s.illuminate(150, progress=False)
    s.save(d)
    ex = s.archive.data("dict", fields=["index", "exits"])
    mask = ex["exits"][:, 0] == 2
    np.save(tmp_path / "round1.npy", mask)
    assert main(["select", "--session", str(d), "--mask", str(tmp_path / "round1.npy"), "--variant", "udhm",
                 "--generations", "50", "--quiet"]) == 0
    back = DesignSession.load(d)
    assert len(back.decisions) == 1 and back.decisions[0].variant == "udhm"
    assert np.array_equal(back.decisions[0].selected, mask) and back.map_elites.generation == 200
    # second round: a CSV of cell indices of the new archive
    cells = back.archive.data("dict", fields=["index"])["index"][::3]
    (tmp_path / "round2.csv").write_text("index\n" + "\n".join(str(c) for c in cells) + "\n")
    assert main(["select", "--session", str(d), "--mask", str(tmp_path / "round2.csv"), "--generations", "50",
                 "--quiet"]) == 0
    back = DesignSession.load(d)
    assert len(back.decisions) == 2 and back.decisions[1].selected.sum() == len(cells)
    assert back.map_elites.generation == 250 and back.iteration == 3
    assert (d / "round3-round2-combined" / "metrics.json").exists()
    # a stale mask, an unknown cell, both --exit and --mask: clear errors
    assert main(["select", "--session", str(d), "--mask", str(tmp_path / "round1.npy"), "--quiet"]) == 2
    (tmp_path / "bad.csv").write_text("index\n-5\n")
    assert main(["select", "--session", str(d), "--mask", str(tmp_path / "bad.csv"), "--quiet"]) == 2
    with pytest.raises(SystemExit) as exc:  # the parser refuses --exit with --mask
        main(["select", "--session", str(d), "--mask", str(tmp_path / "bad.csv"), "--exit", "1"])
    assert exc.value.code == 2
