"""End to end in headless Chromium: illuminate, lasso one exit's region of the
similarity map with the mouse, apply a combined decision, illuminate again;
the archive then holds more of that exit than before."""

import json
import os
import shutil
import socket
import threading
import time

import numpy as np
import pytest

import udqd

pytest.importorskip("fastapi")
playwright_sync = pytest.importorskip("playwright.sync_api")
httpx = pytest.importorskip("httpx")

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# CI sets UDQD_REQUIRE_BROWSER=1: there a missing Chromium fails instead of skipping.
REQUIRED = os.environ.get("UDQD_REQUIRE_BROWSER") == "1"
# Generations of the watched illumination: several of the worker's 0.5 s
# snapshots long even on a fast machine (a planning generation is ~0.2 ms).
GENERATIONS = 20000
pytestmark = pytest.mark.skipif(CHROMIUM is None and not REQUIRED,
                                reason="Chromium is not installed (apt-get install chromium)")


TOKEN = "token-of-the-browser-tests"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _get(url, **kw):
    return httpx.get(url, headers=AUTH, **kw)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def server(tmp_path):
    import uvicorn

    from udqd.ui.cli import open_session
    from udqd.ui.server import create_app
    from udqd.ui.service import SessionService

    session, name = open_session(tmp_path / "session", "planning", seed=3)
    service = SessionService(session, tmp_path / "session", task_name=name)
    port = _free_port()
    srv = uvicorn.Server(uvicorn.Config(create_app(service, token=TOKEN), host="127.0.0.1", port=port,
                                        log_level="warning"))
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    for _ in range(100):
        if srv.started:
            break
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}", service
    srv.should_exit = True
    thread.join(10)


def _wait_idle(base, timeout=300):
    t0 = time.time()
    while time.time() - t0 < timeout:
        st = _get(base + "/api/status").json()
        if not st["busy"] and not st["provisional"]:
            return st
        time.sleep(0.2)
    raise AssertionError(f"still busy after {timeout} s: {st}")


def _wait_not_busy(base, timeout=90):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if not _get(base + "/api/status").json()["busy"]:
            return
        time.sleep(0.2)
    raise AssertionError(f"still busy after {timeout} s")


def _region_of_one_exit(cols):
    """(exit, centre, radius) of a disc on the map holding mostly one ring-1
    exit's elites: for each exit, around each of its elites, the radius with
    the most of that exit at >= 90 % purity."""
    x = np.column_stack([cols["x"], cols["y"]])
    ex = np.asarray(cols["exit"])
    span = np.ptp(x, axis=0).max()
    best = (0, None)
    for e in (1, 2, 3):
        idx = np.flatnonzero(ex == e)
        for i in idx[:: max(1, len(idx) // 40)]:
            d = np.linalg.norm(x - x[i], axis=1)
            for r in span * np.array([0.04, 0.07, 0.1, 0.14, 0.2]):
                inside = d < r
                hit = int((ex[inside] == e).sum())
                if hit / inside.sum() >= 0.9 and hit > best[0]:
                    best = (hit, (e, x[i], r))
    assert best[1] is not None, "no region of the map holds one exit's elites"
    return best[1]


def test_lasso_apply_illuminate(server, tmp_path):
    assert CHROMIUM is not None, "UDQD_REQUIRE_BROWSER=1 but Chromium is not installed (apt-get install chromium)"
    base, service = server
    with playwright_sync.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1500, "height": 1000})
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e.stack)[:600]))
        page.goto(base + f"/?token={TOKEN}")
        page.wait_for_function("window.udqd && window.udqd.ready", timeout=30000)
        # the decision choices come from the registries
        options = "(sel) => Array.from(document.querySelectorAll(sel + ' option')).map((o) => o.value)"
        assert page.evaluate(options, "#variant") == list(udqd.variants.names())
        assert page.evaluate(options, "#space") == ["genome", "behaviour"]
        assert page.input_value("#variant") == "combined"

        page.fill("#generations", "400")
        page.click("#btn-illuminate")
        _wait_idle(base)
        page.wait_for_function("(v) => window.udqd.S.data && window.udqd.S.data.view >= v && !window.udqd.S.data.provisional && !window.udqd.S.fetching",
                               arg=_get(base + "/api/status").json()["view"], timeout=30000)

        cols = _get(base + "/api/archive").json()["columns"]
        exit_, centre, radius = _region_of_one_exit(cols)
        before = int((np.asarray(cols["exit"]) == exit_).sum())

        # The lasso polygon in screen pixels, from plotly's own axis mapping.
        angles = np.linspace(0, 2 * np.pi, 25)
        poly = np.column_stack([centre[0] + radius * np.cos(angles), centre[1] + radius * np.sin(angles)]).tolist()
        pixels = page.evaluate("""(poly) => {
            const gd = document.getElementById('map'), fl = gd._fullLayout, r = gd.getBoundingClientRect();
            return poly.map(([x, y]) => [r.left + fl._size.l + fl.xaxis.d2p(x), r.top + fl._size.t + fl.yaxis.d2p(y)]);
        }""", poly)
        page.mouse.move(*pixels[0])
        page.mouse.down()
        for px in pixels[1:]:
            page.mouse.move(*px, steps=3)
        page.mouse.up()
        try:
            page.wait_for_function("window.udqd.S.selected.size > 0", timeout=30000)
        except Exception:
            page.screenshot(path=str(tmp_path / "lasso-failed.png"), full_page=True)
            state = page.evaluate("({v: window.udqd.S.version, view: window.udqd.S.data.view, fetching: window.udqd.S.fetching,"
                                  " n: window.udqd.S.data.columns.cell.length})")
            raise AssertionError(f"the lasso selected nothing; page says {page.inner_text('#msg')!r}, "
                                 f"polygon {pixels[:3]}..., errors {errors}, page state {state}, "
                                 f"server {_get(base + '/api/status').json()}") from None
        sel = _get(base + "/api/selection").json()
        assert sel["selected"] > 0 and int(page.inner_text("#n-selected")) == sel["selected"]
        rows = {c: i for i, c in enumerate(cols["cell"])}
        sel_exits = np.asarray(cols["exit"])[[rows[c] for c in sel["cells"]]]
        assert (sel_exits == exit_).mean() >= 0.8, f"the lasso took other exits: {np.bincount(sel_exits)}"

        page.wait_for_timeout(400)  # the maze and the thumbnails follow the selection
        page.screenshot(path=str(tmp_path / "ui-selected.png"), full_page=True)

        page.select_option("#variant", "combined")
        assert float(page.input_value("#weight")) == service.session.penalty_weight  # the paper default
        page.click("#btn-apply")
        page.wait_for_function("window.udqd.timings.apply_to_view_ms !== null", timeout=30000)
        _wait_idle(base)
        # the views follow the archive while it fills: record what the page shows
        page.evaluate("""() => { window.seen = [];
            window.seenTimer = setInterval(() => window.seen.push(window.udqd.S.data.generation), 50); }""")
        g0 = _get(base + "/api/status").json()["generation"]
        page.fill("#generations", str(GENERATIONS))
        page.click("#btn-illuminate")
        time.sleep(0.5)
        _wait_idle(base)
        page.wait_for_function("(v) => window.udqd.S.data.view >= v", arg=_get(base + "/api/status").json()["view"],
                               timeout=30000)
        page.wait_for_timeout(500)
        seen = page.evaluate("clearInterval(window.seenTimer), window.seen")
        page.screenshot(path=str(tmp_path / "ui.png"), full_page=True)
        timings = page.evaluate("window.udqd.timings")
        browser.close()

    after_cols = _get(base + "/api/archive").json()["columns"]
    after = int((np.asarray(after_cols["exit"]) == exit_).sum())
    history = _get(base + "/api/decisions").json()
    print(f"\ngenerations shown while illuminating: {sorted({g for g in seen if g0 < g < g0 + GENERATIONS})}")
    print(f"exit {exit_}: {before} elites before, {after} after; {sel['selected']} selected; "
          f"timings {json.dumps(timings)}; history {json.dumps(history)}; screenshot {tmp_path / 'ui.png'}")
    assert not errors, errors
    during = sorted({g for g in seen if g0 < g < g0 + GENERATIONS})
    assert during, f"the page showed no archive between generation {g0} and {g0 + GENERATIONS}: {sorted(set(seen))}"
    assert after > before
    assert history[0]["exit"] == exit_ and history[0]["variant"] == "combined"
    assert history[0]["after"]["correct"] > history[0]["before"]["correct"]
    assert (tmp_path / "ui.png").stat().st_size > 10000


ATTACKER_PAGE = """<!doctype html><html><body><iframe name="sink"></iframe><script>
const T = "%(target)s", V = %(version)d, C = %(cells)s;
const routes = [["/api/selection", {op: "clear", version: V}], ["/api/selection/undo", {}],
                ["/api/illuminate", {generations: 1000000}], ["/api/illuminate/cancel", {}],
                ["/api/decisions", {variant: "combined", version: V, cells: C, penalty_weight: 1e6}],
                ["/api/decisions/0/retract", {}], ["/api/save", {}]];
const tries = [];
for (const [path, body] of routes) {
  const text = JSON.stringify(body), url = T + path;
  tries.push(fetch(url, {method: "POST", mode: "no-cors", body: text}));                       // text/plain
  tries.push(fetch(url, {method: "POST", mode: "no-cors"}));                                   // no body
  tries.push(fetch(url, {method: "POST", mode: "no-cors", body: new Blob([text])}));           // a Blob, no type
  tries.push(fetch(url, {method: "POST", mode: "no-cors", body: new URLSearchParams({j: text})}));  // a form
  const fd = new FormData(); fd.append("j", text);
  tries.push(fetch(url, {method: "POST", mode: "no-cors", body: fd}));                         // multipart
  tries.push(fetch(url, {method: "POST", mode: "no-cors", credentials: "include", body: text}));
  tries.push(fetch(url + "?token=guess", {method: "POST", mode: "no-cors", body: text}));
  tries.push(fetch(url, {method: "POST", headers: {"Content-Type": "application/json",        // preflighted
                                                   "Authorization": "Bearer guess"}, body: text}));
}
window.leak = null;
tries.push(fetch(T + "/api/task").then((r) => r.text()).then((t) => { window.leak = t; }));
tries.push(fetch(T + "/api/task?token=guess", {mode: "no-cors"}));
// a plain HTML form, as a page would submit it
const form = document.createElement("form");
form.method = "post"; form.action = T + "/api/save"; form.enctype = "text/plain"; form.target = "sink";
const input = document.createElement("input"); input.name = '{"x":'; input.value = '1}';
form.appendChild(input); document.body.appendChild(form); form.submit();
Promise.allSettled(tries).then((rs) => { window.done = rs.map((r) => r.status); });
</script></body></html>"""


def _session_files(directory):
    from pathlib import Path

    return {p.name: p.read_bytes() for p in sorted(Path(directory).iterdir()) if p.is_file()}


def test_a_page_on_another_origin_changes_nothing(server, tmp_path):
    """Another site's page, in the same browser, tries every route that
    changes the session (no-cors text/plain, form, multipart and Blob bodies,
    a guessed token, a preflighted request, an HTML form) and a read; then
    rebinding-style Host headers. Nothing changes, nothing is read."""
    import functools
    import http.server

    assert CHROMIUM is not None, "UDQD_REQUIRE_BROWSER=1 but Chromium is not installed (apt-get install chromium)"
    base, service = server
    post = functools.partial(httpx.post, headers=AUTH, timeout=120)
    assert post(base + "/api/illuminate", json={"generations": 150}).status_code == 202
    _wait_idle(base)
    a = _get(base + "/api/archive").json()
    cells = [c for c, e in zip(a["columns"]["cell"], a["columns"]["exit"]) if e == 1]
    assert post(base + "/api/decisions", json={"variant": "udhm", "version": a["version"],
                                               "cells": cells}).status_code == 201
    assert post(base + "/api/selection", json={"op": "set", "version": a["version"],
                                               "cells": cells[:5]}).status_code == 200
    _wait_not_busy(base)
    files, status = _session_files(service.directory), _get(base + "/api/status").json()

    site = tmp_path / "site"
    site.mkdir()
    (site / "index.html").write_text(ATTACKER_PAGE % {"target": base, "version": a["version"],
                                                      "cells": json.dumps(cells[:3])})
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    other = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=other.serve_forever, daemon=True).start()
    try:
        with playwright_sync.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
            page = browser.new_page()
            page.goto(f"http://127.0.0.1:{other.server_address[1]}/index.html")
            page.wait_for_function("window.done !== undefined", timeout=30000)
            page.wait_for_timeout(500)  # the HTML form's navigation
            assert page.evaluate("window.leak") is None  # the answer to a read is not the page's to see
            n_tries = len(page.evaluate("window.done"))
            browser.close()
    finally:
        other.shutdown()
    assert n_tries >= 7 * 8
    # rebinding: the attacker's own host name, with or without a token
    for host in ("attacker.example:%d" % int(base.rsplit(":", 1)[1]), "attacker.example"):
        for headers in ({"Host": host}, {"Host": host, **AUTH}):
            assert httpx.get(base + "/api/task", headers=headers).status_code == 400
            r = httpx.post(base + "/api/decisions/0/retract", json={}, headers=headers)
            assert r.status_code == 400
    _wait_not_busy(base)
    assert _session_files(service.directory) == files
    now = _get(base + "/api/status").json()
    keys = ("version", "generation", "decisions", "selected", "elites", "busy")
    assert {k: now[k] for k in keys} == {k: status[k] for k in keys}
    assert [d["active"] for d in _get(base + "/api/decisions").json()] == [True]
