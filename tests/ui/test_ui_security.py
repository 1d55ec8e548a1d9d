"""Strangers get nothing: the app serves only its own Host names, wants its
token, takes changes only as same-origin JSON of a bounded size; a refused
or failed request changes nothing; the files udqd opens never name code."""

import errno
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi")
httpx = pytest.importorskip("httpx")

import udqd  # noqa: E402
from udqd.session import DesignSession  # noqa: E402
from udqd.tasks.registry import SavedTaskError  # noqa: E402

from ui_client import AUTH, TOKEN, app, saved  # noqa: E402,F401  (app, saved: fixtures)


def _files(directory) -> dict:
    return {p.name: p.read_bytes() for p in sorted(Path(directory).iterdir()) if p.is_file()}


def _decide_body(client, n=10):
    a = client.get("/api/archive").json()
    return {"variant": "combined", "version": a["version"], "cells": a["columns"]["cell"][:n]}


def _changes(client):
    """Every request that changes the session, with a body it would accept."""
    body = _decide_body(client)
    return [("/api/selection", {"op": "set", "version": body["version"], "cells": body["cells"]}),
            ("/api/selection/undo", {}), ("/api/illuminate", {"generations": 5}), ("/api/illuminate/cancel", {}),
            ("/api/decisions", body), ("/api/decisions/0/retract", {}), ("/api/save", {})]


READS = ["/api/task", "/api/status", "/api/archive", "/api/selection", "/api/decisions", "/api/maze",
         "/api/palette", "/api/events", "/api/export/selection.csv"]


def _unchanged(client, svc, files, status):
    svc.wait(30)
    assert _files(svc.directory) == files
    now = client.get("/api/status").json()
    assert {k: now[k] for k in ("version", "generation", "decisions", "selected", "elites")} == \
        {k: status[k] for k in ("version", "generation", "decisions", "selected", "elites")}


# -- who may ask -------------------------------------------------------------


def test_foreign_host_names_are_refused(app):
    """DNS rebinding: a page on attacker.example resolved to 127.0.0.1 sends
    its own Host; it gets 400 for reads (no path, no data) and changes."""
    client, svc = app
    files, status = _files(svc.directory), client.get("/api/status").json()
    for host in ("attacker.example:8811", "attacker.example", "127.0.0.1.attacker.example", "localhost.evil:1"):
        r = client.get("/api/task", headers={"Host": host})
        assert r.status_code == 400 and str(svc.directory) not in r.text
        for path, body in _changes(client):
            assert client.post(path, json=body, headers={"Host": host}).status_code == 400, (host, path)
    for host in ("127.0.0.1:8765", "localhost:8765", "[::1]:8765", "LOCALHOST"):
        assert client.get("/api/status", headers={"Host": host}).status_code == 200, host
    _unchanged(client, svc, files, status)


def test_the_token_is_required_everywhere(app):
    client, svc = app
    files, status = _files(svc.directory), client.get("/api/status").json()
    for auth in ({"Authorization": ""}, {"Authorization": "Basic abc"}):
        for path in READS:
            assert client.get(path, headers=auth).status_code == 401, path
        for path, body in _changes(client):
            r = client.post(path, json=body, headers=auth)
            assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer", path
    wrong = {"Authorization": "Bearer " + TOKEN[:-1] + "x"}
    for path in READS:
        assert client.get(path, headers=wrong).status_code == 403, path
    for path, body in _changes(client):
        assert client.post(path, json=body, headers=wrong).status_code == 403, path
        # the query form is for reads (the event stream, links): a change needs the header
        assert client.post(f"{path}?token={TOKEN}", json=body, headers={"Authorization": ""}).status_code == 401
    _unchanged(client, svc, files, status)
    assert client.get(f"/api/status?token={TOKEN}", headers={"Authorization": ""}).status_code == 200
    # the page and its scripts carry no data and load without the token
    for path in ("/", "/static/app.js", "/favicon.ico"):
        assert client.get(path, headers={"Authorization": ""}).status_code == 200, path


def test_the_token_comes_from_the_environment_or_is_random(monkeypatch):
    from udqd.ui.security import TOKEN_ENV, resolve_token

    monkeypatch.delenv(TOKEN_ENV, raising=False)
    a, b = resolve_token(), resolve_token()
    assert a != b and len(a) >= 32
    monkeypatch.setenv(TOKEN_ENV, "from-the-environment")
    assert resolve_token() == "from-the-environment"
    for bad in ("short", "has space in it", "tab\there12"):
        with pytest.raises(ValueError, match="token"):
            resolve_token(bad)


def test_changes_come_only_from_the_apps_own_origin(app):
    client, svc = app
    files, status = _files(svc.directory), client.get("/api/status").json()
    for headers in ({"Origin": "http://evil.example"}, {"Origin": "null"}, {"Origin": "http://127.0.0.1:9999"},
                    {"Referer": "http://evil.example/page.html"}, {"Referer": "http://localhost:8765.evil/"}):
        for path, body in _changes(client):
            r = client.post(path, json=body, headers=headers)
            assert r.status_code == 403 and "cross-origin" in r.json()["detail"], (headers, path)
    _unchanged(client, svc, files, status)
    same = {"Origin": "http://127.0.0.1:8765", "Referer": "http://127.0.0.1:8765/"}
    body = _changes(client)[0][1]
    assert client.post("/api/selection", json=body, headers=same).status_code == 200


@pytest.mark.parametrize("content_type", [None, "text/plain", "application/x-www-form-urlencoded",
                                          "multipart/form-data; boundary=x", "application/jsonx"])
def test_changes_must_be_json(app, content_type):
    """What a page on another site can send without asking the browser first
    (no-cors: text/plain, a form, a Blob with no type) is refused."""
    client, svc = app
    files, status = _files(svc.directory), client.get("/api/status").json()
    for path, body in _changes(client):
        headers = {} if content_type is None else {"Content-Type": content_type}
        r = client.post(path, content=json.dumps(body).encode(), headers=headers)
        assert r.status_code == 415 and "application/json" in r.json()["detail"], (path, r.text)
    _unchanged(client, svc, files, status)


def test_request_bodies_are_capped(app):
    client, svc = app
    files, status = _files(svc.directory), client.get("/api/status").json()
    limit = svc.max_body()
    assert limit < 1_000_000  # a 900-cell archive: tens of kB
    big = json.dumps({"op": "set", "version": 1, "cells": list(range(limit // 2))}).encode()
    assert len(big) > limit
    r = client.post("/api/selection", content=big, headers={"Content-Type": "application/json"})
    assert r.status_code == 413 and "larger than" in r.json()["detail"]

    def chunks():  # no Content-Length: counted while it arrives
        yield b'{"op": "set", "version": 1, "cells": ['
        for _ in range(limit // 1000 + 2):
            yield b"1," * 500
        yield b"1]}"

    r = client.post("/api/decisions", content=chunks(), headers={"Content-Type": "application/json"})
    assert r.status_code == 413
    r = client.post("/api/illuminate", content=b"{}", headers={"Content-Type": "application/json",
                                                                "Content-Length": "99000000"})
    assert r.status_code == 413
    _unchanged(client, svc, files, status)
    # a selection longer than the archive is refused by the service too
    a = client.get("/api/archive").json()
    r = client.post("/api/decisions", json={"variant": "udhm", "version": a["version"], "cells": list(range(901))})
    assert r.status_code == 400 and "the archive has 900" in r.json()["detail"]


# -- a refused or failed request changes nothing ------------------------------


def test_an_apply_records_the_cells_its_page_showed(app):
    """Two tabs: B's selection does not leak into A's apply; a stale version
    is 409 and changes nothing."""
    client, svc = app
    a = client.get("/api/archive").json()
    v, cells = a["version"], a["columns"]["cell"]
    tab_a, tab_b = cells[:10], cells[10:60]
    client.post("/api/selection", json={"op": "set", "version": v, "cells": tab_a})
    client.post("/api/selection", json={"op": "set", "version": v, "cells": tab_b})  # the other tab, later
    r = client.post("/api/decisions", json={"variant": "udhm", "version": v, "cells": tab_a})
    assert r.status_code == 201 and r.json()["selected"] == 10
    files, status = _files(svc.directory), client.get("/api/status").json()
    r = client.post("/api/decisions", json={"variant": "combined", "version": v - 1, "cells": tab_a})
    assert r.status_code == 409 and "version" in r.json()["detail"]
    _unchanged(client, svc, files, status)
    assert len(svc.session.decisions) == 1


def test_an_apply_answered_busy_was_not_applied(app):
    """An apply racing an illumination: whichever wins, the answer says
    what happened (201 applied, 409 nothing changed)."""
    client, svc = app
    outcomes = []
    for trial in range(6):
        body = _decide_body(client, 20)
        n0 = len(svc.session.decisions)
        answers = {}

        def apply():
            answers["apply"] = client.post("/api/decisions", json={**body, "variant": "udhm"}).status_code

        def illuminate():
            answers["illuminate"] = client.post("/api/illuminate", json={"generations": 3}).status_code

        threads = [threading.Thread(target=apply), threading.Thread(target=illuminate)]
        for t in (threads if trial % 2 else threads[::-1]):
            t.start()
        for t in threads:
            t.join(60)
        svc.wait(60)
        while client.get("/api/status").json()["busy"]:
            time.sleep(0.05)
        added = len(svc.session.decisions) - n0
        assert answers["apply"] in (201, 409), answers
        assert added == (1 if answers["apply"] == 201 else 0), (answers, added)
        assert len(DesignSession.load(svc.directory).decisions) == len(svc.session.decisions)
        outcomes.append(answers["apply"])
    assert outcomes  # each trial checked its own outcome


def _disk_full(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_rolls_the_change_back_and_says_so(app, monkeypatch):
    client, svc = app
    body = _decide_body(client, 30)
    files = _files(svc.directory)
    before = svc.session.archive.data()
    monkeypatch.setattr("udqd.session.atomic_savez", _disk_full)
    r = client.post("/api/decisions", json=body)
    assert r.status_code == 507 and r.headers["content-type"].startswith("application/json")
    assert r.json()["detail"].startswith("disk full: the session was not saved")
    assert svc.session.decisions == [] and client.get("/api/decisions").json() == []
    for k, v in before.items():
        np.testing.assert_array_equal(svc.session.archive.data()[k], v)
    assert client.get("/api/status").json()["version"] == body["version"]  # the page's cells still hold
    r = client.post("/api/save", json={})
    assert r.status_code == 507 and "disk full" in r.json()["detail"]
    assert _files(svc.directory) == files
    monkeypatch.undo()
    r = client.post("/api/decisions", json=body)  # the retry applies it once
    assert r.status_code == 201 and len(svc.session.decisions) == 1
    svc.wait(60)
    monkeypatch.setattr("udqd.session.atomic_savez", _disk_full)
    r = client.post("/api/decisions/0/retract", json={})
    assert r.status_code == 507 and svc.session.decisions[0].active
    monkeypatch.undo()
    assert DesignSession.load(svc.directory).decisions[0].active


def test_an_illumination_that_cannot_be_saved_keeps_its_generations(app, monkeypatch):
    client, svc = app
    g0 = svc.session.map_elites.generation
    monkeypatch.setattr("udqd.session.atomic_savez", _disk_full)
    assert client.post("/api/illuminate", json={"generations": 20}).status_code == 202
    svc.wait(60)
    st = client.get("/api/status").json()
    assert "disk full" in st["error"] and "kept in memory" in st["error"]
    assert svc.session.map_elites.generation == g0 + 20
    monkeypatch.undo()
    assert client.post("/api/save", json={}).status_code == 200
    assert DesignSession.load(svc.directory).map_elites.generation == g0 + 20


# -- the command line ----------------------------------------------------------


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(udqd.__file__).resolve().parents[1]) + os.pathsep + env.get("PYTHONPATH", "")
    env["UDQD_UI_TOKEN"] = TOKEN
    env.update(extra)
    return env


def test_ctrl_c_during_an_illumination_keeps_the_generations(tmp_path):
    port = _free_port()
    d = tmp_path / "s"
    p = subprocess.Popen([sys.executable, "-m", "udqd.cli", "ui", "--session", str(d), "--port", str(port)],
                         env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    base = f"http://127.0.0.1:{port}"
    try:
        for _ in range(300):
            try:
                if httpx.get(base + "/api/status", headers=AUTH, timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.2)
        r = httpx.post(base + "/api/illuminate", json={"generations": 1_000_000}, headers=AUTH)
        assert r.status_code == 202
        seen = 0
        t0 = time.time()
        while seen < 500 and time.time() - t0 < 60:
            time.sleep(0.3)
            seen = httpx.get(base + "/api/status", headers=AUTH).json()["job"]["done"]
        assert seen >= 500
        p.send_signal(signal.SIGINT)
        out = p.communicate(timeout=60)[0]
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, out
    assert "the session is saved" in out
    s = DesignSession.load(d)
    assert seen <= s.map_elites.generation < 1_000_000 and len(s.archive) > 0


def test_a_busy_port_is_named_and_creates_nothing(tmp_path, capsys):
    from udqd.cli import main

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        assert main(["ui", "--session", str(tmp_path / "new"), "--port", str(port)]) == 2
    err = capsys.readouterr()
    assert f"cannot listen on 127.0.0.1:{port}" in err.err and "--port" in err.err and "serving" not in err.out
    assert not (tmp_path / "new").exists()


def test_a_folder_of_other_files_is_not_made_a_session(tmp_path, capsys):
    from udqd.cli import main
    from udqd.ui.cli import open_session

    d = tmp_path / "thesis"
    d.mkdir()
    (d / "chapter1.tex").write_text("...")
    with pytest.raises(ValueError, match="holds other files"):
        open_session(d, "planning")
    assert sorted(p.name for p in d.iterdir()) == ["chapter1.tex"]
    port = _free_port()
    assert main(["ui", "--session", str(d), "--port", str(port)]) == 2
    assert "holds other files (chapter1.tex)" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    s, _ = open_session(tmp_path / "empty", "planning")  # an empty folder is fine
    assert (tmp_path / "empty" / "session.npz").exists() and len(s.archive) == 0


# -- files never name code -------------------------------------------------------


def _plant_code(directory, where="task"):
    """Edit a saved session so that its task spec names os:system."""
    path = Path(directory) / "session.npz"
    arrays = dict(np.load(path, allow_pickle=False))
    meta = json.loads(str(arrays["meta"]))
    meta["task"] = {"type": "PathPlanning", "factory": "os:system", "command": "touch PWNED"}
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)


def test_a_session_that_names_code_never_runs_it(saved, tmp_path, monkeypatch, capsys):
    from udqd.cli import main
    from udqd.ui.cli import open_session

    monkeypatch.chdir(tmp_path)
    d = tmp_path / "shared"
    shutil.copytree(saved, d)
    _plant_code(d)
    with pytest.raises(SavedTaskError, match="made with task os:system; pass --task os:system"):
        DesignSession.load(d)
    with pytest.raises(SavedTaskError):
        open_session(d)
    assert main(["select", "--session", str(d), "--exit", "1", "--quiet"]) == 2
    assert "pass --task os:system" in capsys.readouterr().err
    assert main(["ui", "--session", str(d), "--port", str(_free_port())]) == 2
    assert "pass --task os:system" in capsys.readouterr().err
    assert not (tmp_path / "PWNED").exists()


def test_run_and_loop_files_that_name_code_never_run_it(tmp_path, monkeypatch, capsys):
    from udqd.cli import main

    monkeypatch.chdir(tmp_path)
    run = tmp_path / "run"
    assert main(["illuminate", "--generations", "3", "--out", str(run), "--quiet"]) == 0
    meta = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps({**meta, "task": "os:system", "task_kwargs": {"command": "touch PWNED"}}))
    (run / "checkpoint.npz").write_bytes((run / "run.npz").read_bytes())
    assert main(["illuminate", "--resume", "--out", str(run), "--quiet"]) == 2
    assert "pass --task os:system" in capsys.readouterr().err
    assert main(["select", "--run", str(run), "--exit", "1", "--quiet"]) == 2
    assert "pass --task os:system" in capsys.readouterr().err

    loop = tmp_path / "loop"
    (loop / "checkpoint").mkdir(parents=True)
    DesignSession(udqd.tasks.PathPlanning(), seed=0).save(loop / "checkpoint")
    base = {"task": "planning", "task_kwargs": {}, "seed": 0, "exit": 1, "selector": None, "variant": "combined",
            "space": "genome", "penalty_weight": None, "generations": 2, "generations_after": 2}
    (loop / "loop.json").write_text(json.dumps({**base, "task": "os:system", "task_kwargs": {"command": "touch PWNED"}}))
    assert main(["loop", "--resume", "--out", str(loop), "--quiet"]) == 2
    assert "pass --task os:system" in capsys.readouterr().err
    (loop / "loop.json").write_text(json.dumps({**base, "exit": None, "selector": "os:system"}))
    assert main(["loop", "--resume", "--out", str(loop), "--quiet"]) == 2
    assert "pass --selector os:system" in capsys.readouterr().err
    assert not (tmp_path / "PWNED").exists()


def test_another_task_on_a_session_names_the_fix(saved, tmp_path):
    from udqd.ui.cli import open_session

    d = tmp_path / "s"
    shutil.copytree(saved, d)
    with pytest.raises(SavedTaskError) as e:
        open_session(d, "control")
    text = str(e.value)
    assert "made with task planning, not control" in text and "another folder" in text
    assert "heading_deg" not in text  # no field-by-field difference


# -- files and arguments ----------------------------------------------------------


def test_a_results_store_that_is_not_one_is_a_clear_error(tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    from udqd.experiments.store import RunStore

    d = tmp_path / "st"
    d.mkdir()
    pd.DataFrame({"x": [1, 2]}).to_parquet(d / "runs.parquet")
    with pytest.raises(ValueError, match="no run_key, correct, incorrect, drift column"):
        RunStore(d).done_keys()
    pd.DataFrame({"run_key": ["a"], "correct": [50.0], "drift": [0.1]}).to_parquet(d / "runs.parquet")
    with pytest.raises(ValueError, match="no incorrect column"):
        RunStore(d).rows()
    for col, value in (("correct", np.nan), ("incorrect", 1e308), ("drift", 7.0), ("correct", -1.0)):
        row = {"run_key": "a", "correct": 40.0, "incorrect": 50.0, "drift": 0.2, col: value}
        pd.DataFrame([row]).to_parquet(d / "runs.parquet")
        with pytest.raises(ValueError, match=f"has {col} = "):
            RunStore(d).rows()
    (d / "runs.parquet").write_bytes(b"not parquet at all")
    with pytest.raises(ValueError, match="not a Parquet results store"):
        RunStore(d).rows()
    (d / "runs.parquet").unlink()
    store = RunStore(d)
    store.add({"run_key": "ok", "correct": 40.0, "incorrect": 50.0, "drift": np.nan})  # no model: NaN drift
    with pytest.raises(ValueError, match="has incorrect = inf"):
        store.add({"run_key": "bad", "correct": 40.0, "incorrect": np.inf, "drift": 0.1})
    assert RunStore(d).done_keys() == {"ok"}  # the bad row never reached the file


@pytest.mark.parametrize("text, words", [("index\n18.7\n", "'18.7'"),
                                         ("100000000000000000000000000000\n", "'100000000000000000000000000000'"),
                                         ("-3\n", "'-3'"), ("cell\n4\nabc\n", "'abc'")])
def test_a_mask_csv_takes_whole_cell_indices_only(saved, tmp_path, text, words):
    from udqd.cli import read_mask

    s = DesignSession.load(saved)
    path = tmp_path / "m.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match="whole numbers") as e:
        read_mask(path, s.archive)
    assert words in str(e.value)
    cells = s.archive.data("dict", fields="index")[:3]
    path.write_text("index\n" + "\n".join(f" {c} " for c in cells) + "\n")
    assert read_mask(path, s.archive).mask.sum() == 3
