"""The UI's HTTP API with FastAPI's test client: every endpoint, good and bad requests."""

import io
import json
import time

import numpy as np
import pytest

pytest.importorskip("fastapi")
pytest.importorskip("httpx")
from fastapi.testclient import TestClient  # noqa: E402

import udqd  # noqa: E402
from udqd import palette, plot  # noqa: E402
from udqd.session import DesignSession  # noqa: E402
from udqd.tasks.registry import SavedTaskError, from_spec  # noqa: E402
from ui_client import app, client_for, saved  # noqa: E402,F401  (app, saved: fixtures)
from udqd.ui.service import SessionService  # noqa: E402


def _archive(client):
    r = client.get("/api/archive")
    assert r.status_code == 200
    return r.json()


def _exit_cells(client, exit_):
    a = _archive(client)
    c = a["columns"]
    return a["version"], [cell for cell, e in zip(c["cell"], c["exit"]) if e == exit_]


def _wait(client, timeout=60):
    t0 = time.time()
    while time.time() - t0 < timeout:
        st = client.get("/api/status").json()
        if not st["busy"]:
            return st
        time.sleep(0.05)
    raise AssertionError("still busy")


def test_page_static_and_schema(app):
    client, _ = app
    r = client.get("/")
    assert r.status_code == 200 and "/static/plotly.min.js" in r.text and "/static/app.js" in r.text
    js = client.get("/static/plotly.min.js")
    assert js.status_code == 200 and len(js.content) > 1_000_000 and b"plotly" in js.content[:2000].lower()
    for f in ("app.js", "style.css", "index.html"):
        assert client.get(f"/static/{f}").status_code == 200
    assert client.get("/static/nothing.js").status_code == 404
    assert client.get("/docs").status_code == 200
    paths = client.get("/openapi.json").json()["paths"]
    for p in ("/api/task", "/api/palette", "/api/maze", "/api/status", "/api/events", "/api/archive",
              "/api/selection", "/api/selection/undo", "/api/paths", "/api/illuminate", "/api/illuminate/cancel",
              "/api/decisions", "/api/decisions/{k}/retract", "/api/save", "/api/export/selection.csv",
              "/api/export/genomes.npy", "/api/export/picture.png"):
        assert p in paths, p


def test_task_palette_maze(app):
    client, svc = app
    t = client.get("/api/task").json()
    assert t["type"] == "PathPlanning" and t["has_exits"] and t["has_maze"] and t["minimize"]
    assert t["dims"] == [30, 30] and t["cells"] == 900
    assert t["default_penalty_weight"] == udqd.tasks.PathPlanning.settings.penalty_weight == 10.0
    assert t["variants"] == list(udqd.variants.names())  # the registry, weight-free variants included
    assert t["variants"][:4] == ["none", "udhm", "seeding", "combined"]
    pal = client.get("/api/palette").json()
    assert pal == json.loads(json.dumps(palette.as_dict()))
    # one palette: the matplotlib pictures use the same colours
    assert pal["exits"] == list(plot.EXIT_COLORS) and pal["selection"] == plot.SELECTION_COLORS
    assert pal["selection"]["selected"] not in pal["exits"] and pal["selection"]["deselected"] not in pal["exits"]
    m = client.get("/api/maze").json()
    maze = svc.session.task.maze
    assert m["size"] == list(maze.size) and m["start"] == list(maze.start)
    assert len(m["walls"]) == len(maze.walls)
    for w, ref in zip(m["walls"], maze.walls):
        assert np.allclose(w["points"], ref, atol=0.01)
    assert len(m["exits"]) == 9 and {e["ring"] for e in m["exits"]} == {1, 2, 3}


def test_archive_columns_match_the_session(app):
    client, svc = app
    a = _archive(client)
    s = svc.session
    d = s.archive.data("dict")
    c = a["columns"]
    assert a["elites"] == len(d["index"]) == len(c["cell"]) and not a["provisional"]
    assert c["cell"] == d["index"].tolist()
    assert [x * 30 + y for x, y in zip(c["col"], c["row"])] == c["cell"]
    # the cell of each elite is where its measures fall
    assert np.array_equal(np.asarray(c["col"]), np.minimum((d["measures"][:, 0] * 30).astype(int), 29))
    assert c["exit"] == d["exits"][:, 0].tolist()
    xy = s.similarity_map()[["tsne_0", "tsne_1"]].to_numpy()
    assert np.allclose(np.column_stack([c["x"], c["y"]]), xy, atol=1e-5)
    assert np.allclose(c["raw_objective"], d["raw_objective"]) and c["drift"] is None and a["membership"] == []


def test_selection_edits_and_undo(app):
    client, _ = app
    a = _archive(client)
    v, cells = a["version"], a["columns"]["cell"]
    n = len(cells)

    def edit(**body):
        r = client.post("/api/selection", json=body)
        assert r.status_code == 200, r.text
        return r.json()

    s = edit(op="set", version=v, cells=cells[:5])
    assert s["cells"] == cells[:5] and s["selected"] == 5 and s["deselected"] == n - 5 and s["can_undo"]
    s = edit(op="add", version=v, cells=cells[3:8])
    assert s["cells"] == cells[:8]
    s = edit(op="remove", version=v, cells=[cells[0], cells[7]])
    assert s["cells"] == cells[1:7]
    s = edit(op="invert", version=v)
    assert s["cells"] == [cells[0]] + cells[7:] and s["selected"] == n - 6
    s = edit(op="clear", version=v)
    assert s["cells"] == [] and s["deselected"] == n
    assert client.get("/api/status").json()["selected"] == 0
    for expect in ([cells[0]] + cells[7:], cells[1:7], cells[:8], cells[:5], []):
        r = client.post("/api/selection/undo", json={})
        assert r.status_code == 200 and r.json()["cells"] == expect
    r = client.post("/api/selection/undo", json={})
    assert r.status_code == 400 and "nothing to undo" in r.json()["detail"]
    assert client.get("/api/selection").json()["cells"] == []


@pytest.mark.parametrize("body, status, words", [
    ({"op": "set", "version": 999, "cells": [0]}, 409, "version"),
    ({"op": "set", "version": None, "cells": [0]}, 422, ""),
    ({"op": "set", "version": "1", "cells": [0]}, 422, ""),  # strict: no strings for numbers
    ({"op": "set", "version": 1, "cells": ["a"]}, 422, ""),
    ({"op": "set", "version": 1, "cells": [1.5]}, 422, ""),
    ({"op": "set", "version": 1, "cells": 3}, 422, ""),
    ({"op": "grow", "version": 1, "cells": [0]}, 422, ""),
    ({"op": "set", "version": 1}, 400, "needs cells"),
    ({"op": "invert", "version": 1, "cells": [1]}, 400, "takes no cells"),
    ({"op": "set", "version": 1, "cells": [0], "colour": "red"}, 422, ""),
    ({"op": "set", "version": 1, "cells": [-3]}, 400, "hold no elite"),
    ({"op": "set", "version": 1, "cells": [10**12]}, 400, "hold no elite"),
])
def test_selection_bad_requests(app, body, status, words):
    client, _ = app
    v = _archive(client)["version"]
    if body.get("version") == 1:
        body = dict(body, version=v)
    r = client.post("/api/selection", json=body)
    assert r.status_code == status, r.text
    assert words in json.dumps(r.json()["detail"])
    assert client.get("/api/selection").json()["cells"] == []  # unchanged


def test_selection_rejects_empty_cells_and_non_json(app):
    client, _ = app
    v, cells = _exit_cells(client, 1)
    r = client.post("/api/selection", content=b"{not json", headers={"Content-Type": "application/json"})
    assert r.status_code == 422
    # a cell without an elite among good ones: nothing changes
    empty = sorted(set(range(900)) - set(_archive(client)["columns"]["cell"]))[0]
    r = client.post("/api/selection", json={"op": "set", "version": v, "cells": cells[:3] + [empty]})
    assert r.status_code == 400 and str(empty) in r.json()["detail"]


def test_paths(app):
    client, svc = app
    a = _archive(client)
    cells = a["columns"]["cell"][:4]
    r = client.post("/api/paths", json={"cells": cells})
    assert r.status_code == 200
    p = np.asarray(r.json()["paths"])
    d = svc.session.archive.data("dict")
    rows = np.searchsorted(d["index"], cells)
    assert np.allclose(p, svc.session.task.paths(d["solution"][rows]), atol=0.01)
    assert client.post("/api/paths", json={"cells": []}).json()["paths"] == []
    assert client.post("/api/paths", json={"cells": [-1]}).status_code == 400
    assert client.post("/api/paths", json={"cells": list(range(1001))}).status_code == 422
    assert client.post("/api/paths", json={"cells": cells, "max_points": 1}).status_code == 422
    assert client.post("/api/paths", json={"cells": "all"}).status_code == 422


def test_illuminate_progress_events_and_save(app):
    client, svc = app
    g0, it0 = svc.session.map_elites.generation, svc.session.iteration
    r = client.post("/api/illuminate", json={"generations": 60})
    assert r.status_code == 202 and r.json()["busy"]
    assert client.post("/api/illuminate", json={"generations": 5}).status_code == 409
    events = []
    with client.stream("GET", "/api/events") as s:
        for line in s.iter_lines():
            if line.startswith("data: "):
                events.append(json.loads(line[6:]))
    assert events and events[-1]["busy"] is False and all(e["busy"] for e in events[:-1])
    done = [e["job"]["done"] for e in events if e["job"]]
    assert done == sorted(done)
    st = _wait(client)
    assert st["generation"] == g0 + 60 and st["iteration"] == it0 + 1 and st["error"] is None
    assert not st["provisional"]
    back = DesignSession.load(svc.directory)  # saved after the illumination
    assert back.map_elites.generation == g0 + 60
    assert np.array_equal(back.archive.data("dict")["index"], svc.session.archive.data("dict")["index"])
    # when idle the event stream sends the state once and ends
    with client.stream("GET", "/api/events") as s:
        lines = [ln for ln in s.iter_lines() if ln.startswith("data: ")]
    assert len(lines) == 1 and json.loads(lines[0][6:])["busy"] is False


@pytest.mark.parametrize("body", [{"generations": 0}, {"generations": -5}, {"generations": 10**7},
                                  {"generations": "100"}, {"generations": 10.5}, {}, {"gens": 10}])
def test_illuminate_bad_requests(app, body):
    client, svc = app
    r = client.post("/api/illuminate", json=body)
    assert r.status_code == 422 and r.json()["detail"]
    assert not client.get("/api/status").json()["busy"]


def test_cancel_keeps_what_was_found(app):
    client, svc = app
    n0, g0 = len(svc.session.archive), svc.session.map_elites.generation
    assert client.post("/api/illuminate/cancel", json={}).status_code == 404  # nothing runs
    assert client.post("/api/illuminate", json={"generations": 500000}).status_code == 202
    time.sleep(0.3)
    # while it runs: edits and decisions are refused, reading works
    assert client.post("/api/selection", json={"op": "clear", "version": 0}).status_code == 409
    assert client.post("/api/decisions", json={"variant": "udhm", "version": 0, "cells": [0]}).status_code == 409
    assert client.post("/api/decisions/0/retract", json={}).status_code in (404, 409)
    assert client.get("/api/archive").status_code == 200
    r = client.post("/api/illuminate/cancel", json={})
    assert r.status_code == 200 and r.json()["job"]["cancelling"]
    st = _wait(client)
    assert g0 < st["generation"] < g0 + 500000 and st["elites"] >= n0
    assert DesignSession.load(svc.directory).map_elites.generation == st["generation"]


def test_decision_combined_then_illuminate_then_retract(app):
    client, svc = app
    v, cells = _exit_cells(client, 2)
    assert client.post("/api/selection", json={"op": "set", "version": v, "cells": cells}).status_code == 200
    before_n = len(svc.session.archive)
    r = client.post("/api/decisions", json={"variant": "combined", "version": v, "cells": cells})
    assert r.status_code == 201, r.text
    row = r.json()
    assert row["k"] == 0 and row["variant"] == "combined" and row["penalty_weight"] == 10.0 and row["active"]
    assert row["selected"] == len(cells) and row["members"] == before_n and row["exit"] == 2
    assert row["before"]["correct"] == pytest.approx(100 * len(cells) / 900)
    assert row["after"] is None
    _wait(client)
    a = _archive(client)
    assert a["version"] > v and a["columns"]["cell"] == sorted(cells)  # seeded with the selection
    assert a["membership"][0] == [2] * len(cells)  # every elite was selected in decision 0
    assert a["columns"]["drift"] is not None and client.get("/api/selection").json()["cells"] == []
    assert DesignSession.load(svc.directory).decisions[0].variant == "combined"  # saved
    client.post("/api/illuminate", json={"generations": 80})
    _wait(client)
    row = client.get("/api/decisions").json()[0]
    assert row["after"] is not None and row["after"]["elites"] == len(svc.session.archive)
    r = client.post("/api/decisions/0/retract", json={})
    assert r.status_code == 200 and r.json()["active"] is False
    assert not svc.session.decisions[0].active and DesignSession.load(svc.directory).decisions[0].active is False
    assert client.post("/api/decisions/0/retract", json={}).status_code == 400  # already retracted
    assert client.post("/api/decisions/5/retract", json={}).status_code == 404
    assert client.post("/api/decisions/-1/retract", json={}).status_code == 404
    assert client.post("/api/decisions/x/retract", json={}).status_code == 422


def test_decision_udhm_keeps_the_archive_and_colours_drift(app):
    client, svc = app
    v, cells = _exit_cells(client, 1)
    client.post("/api/selection", json={"op": "set", "version": v, "cells": cells})
    r = client.post("/api/decisions", json={"variant": "udhm", "penalty_weight": 3.5, "version": v, "cells": cells})
    assert r.status_code == 201 and r.json()["penalty_weight"] == 3.5
    a = _archive(client)
    assert a["version"] == v  # same elites, re-scored
    c = a["columns"]
    drift = np.asarray(c["drift"])
    sel = np.isin(c["cell"], cells)
    assert drift[sel].mean() < drift[~sel].mean()
    assert np.allclose(c["objective"], np.asarray(c["raw_objective"]) * (1 + np.asarray(c["penalty"])), rtol=1e-5)
    assert sorted(np.asarray(c["cell"])[np.asarray(a["membership"][0]) == 2].tolist()) == sorted(cells)
    # the selection survives a decision that keeps the elites
    assert client.get("/api/selection").json()["cells"] == sorted(cells)


@pytest.mark.parametrize("body, status", [
    ({"variant": "magic"}, 400), ({"variant": 3}, 422), ({"penalty_weight": -1.0}, 422),
    ({"penalty_weight": "ten"}, 422), ({"penalty_weight": 1e9}, 422), ({"version": 999}, 409),
    ({"cells": [-7]}, 400), ({"cells": []}, 400), ({"extra": 1}, 422),
])
def test_decision_bad_requests(app, body, status):
    client, svc = app
    v, cells = _exit_cells(client, 1)
    client.post("/api/selection", json={"op": "set", "version": v, "cells": cells})
    r = client.post("/api/decisions", json={"variant": "combined", "version": v, "cells": cells, **body})
    assert r.status_code == status, r.text
    assert r.json()["detail"]
    assert svc.session.decisions == []


def test_decision_needs_some_but_not_all(app):
    client, svc = app
    a = _archive(client)
    v = a["version"]
    r = client.post("/api/decisions", json={"variant": "combined", "version": v, "cells": []})
    assert r.status_code == 400 and "empty" in r.json()["detail"]
    r = client.post("/api/decisions", json={"variant": "combined", "version": v, "cells": a["columns"]["cell"]})
    assert r.status_code == 400 and "all" in r.json()["detail"]
    for missing in ("version", "cells"):  # an apply names what it applies, and on which archive
        body = {"variant": "combined", "version": v, "cells": a["columns"]["cell"][:3]}
        del body[missing]
        assert client.post("/api/decisions", json=body).status_code == 422
    assert svc.session.decisions == []


def test_exports(app):
    client, svc = app
    for path in ("/api/export/selection.csv", "/api/export/genomes.npy", "/api/export/picture.png"):
        r = client.get(path)
        assert r.status_code == 400 and "nothing is selected" in r.json()["detail"]
    v, cells = _exit_cells(client, 3)
    client.post("/api/selection", json={"op": "set", "version": v, "cells": cells})
    import pandas as pd

    df = pd.read_csv(io.StringIO(client.get("/api/export/selection.csv").text))
    assert df["index"].tolist() == sorted(cells) and (df["exit_ring1"] == 3).all()
    g = np.load(io.BytesIO(client.get("/api/export/genomes.npy").content), allow_pickle=False)
    d = svc.session.archive.data("dict")
    assert np.array_equal(g, d["solution"][np.isin(d["index"], cells)])
    assert np.allclose(df[[f"solution_{j}" for j in range(14)]].to_numpy(), g)
    png = client.get("/api/export/picture.png")
    assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n" and len(png.content) > 20000


def test_save(app):
    client, svc = app
    (svc.directory / "session.npz").unlink()
    r = client.post("/api/save", json={})
    assert r.status_code == 200 and (svc.directory / "session.npz").exists()
    back = DesignSession.load(svc.directory)
    assert np.array_equal(back.archive.data("dict")["solution"], svc.session.archive.data("dict")["solution"])


def test_garbage_never_gives_a_server_error(app):
    client, _ = app
    reqs = [("get", "/api/nothing", None), ("post", "/api/archive", {}), ("post", "/api/selection", []),
            ("post", "/api/selection", {"op": None}), ("post", "/api/decisions", "x"),
            ("post", "/api/decisions/99999999999999999999999/retract", None), ("post", "/api/paths", {"cells": [[1]]}),
            ("post", "/api/illuminate", {"generations": True}), ("post", "/api/illuminate", b'{"generations": 1e400}'),
            ("post", "/api/decisions", b'{"penalty_weight": NaN}'), ("post", "/api/decisions", b'{"penalty_weight": Infinity}'),
            ("delete", "/api/selection", None), ("get", "/static/../server.py", None)]
    for method, path, body in reqs:
        kw = {} if body is None else {"content": body, "headers": {"Content-Type": "application/json"}} \
            if isinstance(body, bytes) else {"json": body}
        r = getattr(client, method)(path, **kw)
        assert 400 <= r.status_code < 500, (method, path, r.status_code, r.text)


def test_task_from_spec_and_load_checks():
    t = from_spec(udqd.tasks.PathPlanning(n_nodes=5).spec())
    assert t.n_nodes == 5
    c = from_spec(udqd.tasks.Neurocontrol(heading_deg=90.0, steps=50).spec())
    assert c.heading_deg == 90.0 and c.steps == 50
    with pytest.raises(ValueError, match="not built in"):
        from_spec({"type": "Mystery"})
    with pytest.raises(ValueError):
        from_spec("PathPlanning")


def test_load_without_task(saved):
    s = DesignSession.load(saved)
    assert isinstance(s.task, udqd.tasks.PathPlanning) and s.iteration == 1
    with pytest.raises(ValueError, match="another task"):
        DesignSession.load(saved, udqd.tasks.PathPlanning(n_nodes=5))


def test_control_task_trajectories_are_thinned(tmp_path):
    task = udqd.tasks.Neurocontrol(steps=300)
    s = DesignSession(task, seed=0, n_init=40)
    s.illuminate(3, progress=False)
    svc = SessionService(s, tmp_path / "c", task_name="control")
    client = client_for(svc)
    assert client.get("/api/task").json()["default_penalty_weight"] == 200.0
    cells = _archive(client)["columns"]["cell"][:3]
    p = np.asarray(client.post("/api/paths", json={"cells": cells, "max_points": 50}).json()["paths"])
    assert p.shape == (3, 50, 2)
    full = task.trajectories(s.archive.data("dict")["solution"][:3])
    assert np.allclose(p[:, 0], full[:, 0], atol=0.01) and np.allclose(p[:, -1], full[:, -1], atol=0.01)


def test_any_task_module_factory_without_maze(tmp_path, monkeypatch):
    """A task named MODULE:FACTORY with no maze and no exits: the views that
    need them answer 404, decisions work without exit metrics."""
    (tmp_path / "my_tasks.py").write_text(
        "import numpy as np\n"
        "from udqd.tasks import FunctionTask\n"
        "def sphere():\n"
        "    return FunctionTask(lambda x: (np.sum(x**2, 1), (x[:, :2] + 1) / 2), 4, -1, 1)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    from udqd.ui.cli import make_task, open_session

    with pytest.raises(ValueError, match="has no"):
        make_task("my_tasks:nothing")
    s, name = open_session(tmp_path / "s", "my_tasks:sphere", seed=0)
    s.illuminate(30, progress=False)
    svc = SessionService(s, tmp_path / "s", task_name=name)
    client = client_for(svc)
    t = client.get("/api/task").json()
    assert t["name"] == "my_tasks:sphere" and not t["has_exits"] and not t["has_maze"]
    assert t["default_generations"] == [1024, 1024]  # the default TaskSettings
    assert client.get("/api/maze").status_code == 404
    a = _archive(client)
    assert a["columns"]["exit"] is None
    assert client.post("/api/paths", json={"cells": a["columns"]["cell"][:1]}).status_code == 404
    r = client.post("/api/decisions", json={"variant": "udhm", "version": a["version"],
                                            "cells": a["columns"]["cell"][:10]})
    assert r.status_code == 201 and r.json()["exit"] is None and r.json()["before"] is None
    assert client.get("/api/export/picture.png").status_code == 400  # nothing selected
    client.post("/api/selection", json={"op": "set", "version": a["version"], "cells": a["columns"]["cell"][:5]})
    assert client.get("/api/export/picture.png").content[:4] == b"\x89PNG"
    # the spec records the factory, but a file never names code to run: the
    # session reopens only with the task named (or made) by the user now
    with pytest.raises(SavedTaskError, match="pass --task my_tasks:sphere"):
        DesignSession.load(tmp_path / "s")
    back = DesignSession.load(tmp_path / "s", "my_tasks:sphere")
    assert len(back.decisions) == 1 and back.task.factory == "my_tasks:sphere"
    assert len(DesignSession.load(tmp_path / "s", make_task("my_tasks:sphere")).decisions) == 1


def test_ui_sessions_keep_their_descriptor(tmp_path):
    """``udqd ui --descriptor multiscale``: a new session's task has it, the
    saved session reopens with it, other tasks refuse the option."""
    from udqd.ui.cli import make_task, open_session

    s, name = open_session(tmp_path / "m", "planning", seed=0, descriptor="multiscale")
    assert name == "planning" and s.task.descriptor_kind == "multiscale"
    back, _ = open_session(tmp_path / "m")  # the task comes back from the saved spec
    assert back.task.descriptor_kind == "multiscale"
    again, _ = open_session(tmp_path / "m", "planning")  # naming the task keeps its saved settings
    assert again.task.descriptor_kind == "multiscale"
    with pytest.raises(ValueError, match="made with task planning, not control"):
        open_session(tmp_path / "m", "control")  # names the fix, not a field-by-field difference
    open_session(tmp_path / "a", "planning", seed=0)
    with pytest.raises(ValueError, match="uses the 'arc' descriptor"):
        open_session(tmp_path / "a", descriptor="multiscale")  # not silently ignored
    with pytest.raises(ValueError, match="planning and control"):
        make_task("my_tasks:sphere", descriptor="multiscale")


def test_new_sessions_start_on_the_model_that_works_for_their_task(tmp_path):
    """``udqd ui``: a new control session models on behaviour (the multiscale
    descriptor), a planning one on the genome; the page opens on the
    session's model with the other one offered; a saved session keeps its own."""
    from udqd.ui.cli import open_session

    c, _ = open_session(tmp_path / "c", "control", seed=0)
    assert c.space == "behaviour" and c.task.descriptor_kind == "multiscale"
    info = client_for(SessionService(c, tmp_path / "c", task_name="control")).get("/api/task").json()
    assert info["space"] == "behaviour" and info["spaces"] == ["genome", "behaviour"]
    assert info["spec"]["descriptor"] == "multiscale"
    back, _ = open_session(tmp_path / "c")
    assert back.space == "behaviour" and back.task.descriptor_kind == "multiscale"
    p, _ = open_session(tmp_path / "p", "planning", seed=0)
    assert p.space == "genome" and p.task.descriptor_kind == "arc"
    assert client_for(SessionService(p, tmp_path / "p", task_name="planning")).get("/api/task").json()["space"] == "genome"
    arc, _ = open_session(tmp_path / "a", "control", seed=0, descriptor="arc")
    assert arc.space == "behaviour" and arc.task.descriptor_kind == "arc"
    g, _ = open_session(tmp_path / "g", "control", seed=0, space="genome")
    assert g.space == "genome"
    assert open_session(tmp_path / "g")[0].space == "genome"


def test_a_control_session_saved_before_the_descriptor_was_opens_as_it_was(tmp_path):
    """A session whose spec names no descriptor (files written before it was
    saved) was made with arc and opens with arc, on its saved model."""
    from udqd.ui.cli import open_session

    d = tmp_path / "old"
    s = DesignSession(udqd.tasks.Neurocontrol(steps=40, descriptor="arc"), seed=0, n_init=30, batch_size=8)
    s.illuminate(2, progress=False)
    s.save(d)
    with np.load(d / "session.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    for key in ("meta", "me__task_spec"):
        doc = json.loads(str(arrays[key]))
        spec = doc["task"] if key == "meta" else doc
        del spec["descriptor"]
        arrays[key] = np.array(json.dumps(doc))
    np.savez(d / "session.npz", **arrays)
    for name in (None, "control"):
        back, got = open_session(d, name)
        assert got == "control" and back.task.descriptor_kind == "arc" and back.space == "genome"
    with pytest.raises(ValueError, match="descriptor 'arc' \\(saved\\) vs 'multiscale'"):
        open_session(d, "control", descriptor="multiscale", heading=30.0)


def test_empty_archive(tmp_path):
    """A new session before its first illumination: empty views, clear refusals."""
    svc = SessionService(DesignSession(udqd.tasks.PathPlanning(), seed=0), tmp_path / "e", task_name="planning")
    client = client_for(svc)
    a = _archive(client)
    assert a["elites"] == 0 and a["columns"]["cell"] == [] and a["provisional"]
    assert client.get("/api/task").json()["default_generations"] == [8192, 4096]
    r = client.post("/api/selection", json={"op": "set", "version": a["version"], "cells": [5]})
    assert r.status_code == 400 and "hold no elite" in r.json()["detail"]
    assert client.post("/api/paths", json={"cells": [5]}).status_code == 400
    assert client.post("/api/decisions", json={"variant": "combined", "version": a["version"],
                                               "cells": []}).status_code == 400
    assert client.post("/api/selection", json={"op": "invert", "version": a["version"]}).json()["cells"] == []


@pytest.mark.parametrize("variant", ["combined-feasibility", "combined-drift-first"])
def test_a_decision_in_behaviour_space_through_the_api(app, variant):
    client, svc = app
    t = client.get("/api/task").json()
    assert t["spaces"] == ["genome", "behaviour"] and set(t["variant_descriptions"]) == set(t["variants"])
    assert {"combined-feasibility", "combined-drift-first", "drift-first"} <= set(t["variants"])
    v, cells = _exit_cells(client, 1)
    r = client.post("/api/decisions", json={"variant": variant, "space": "behaviour", "version": v,
                                            "cells": cells})
    assert r.status_code == 201, r.text
    assert r.json()["space"] == "behaviour" and r.json()["variant"] == variant
    _wait(client)
    drift = _archive(client)["columns"]["drift"]
    assert len(drift) > 0 and all(0 <= d <= 1 for d in drift)
    back = DesignSession.load(svc.directory).decisions[0]
    assert (back.space, back.variant) == ("behaviour", variant)
    r = client.post("/api/decisions", json={"space": "phenotype", "version": v, "cells": cells[:1]})
    assert r.status_code == 400 and "space must be one of" in r.json()["detail"]
