"""How fast the `udqd ui` page is, in headless Chromium (Debian's chromium).

Starts the server on a new planning session, illuminates ``--generations``,
opens the page and measures, with ``performance.now()`` in the page:

- load: from the page's first script to the views drawn (``timings.load_ms``);
- map redraw: ``Plotly.react`` of the similarity map (the page's own
  ``drawMap``) on the real archive, then on synthetic archives of 900 and
  10 000 elites (random coordinates and scores put into the page's state, the
  grid set to 30 × 30 and 100 × 100: a real 10 000-elite archive needs every
  cell of a 100 × 100 grid filled, and its t-SNE takes a minute);
- hover: the linked hover labels on map and grid (``Plotly.Fx.hover``), to the next frame;
- select: the selection overlay restyle (1000 selected) on map and grid, to the next frame;
- apply: from the "apply selection" click (combined, the elites of ring-1
  exit 1) to the first redrawn views.

    python benches/ui_views.py [--generations 2000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import shutil
import socket
import tempfile
import threading
import time

import httpx
import uvicorn
from playwright.sync_api import sync_playwright

from udqd.ui.cli import open_session
from udqd.ui.server import create_app
from udqd.ui.service import SessionService

#: The app's token for this run (the app refuses requests without one).
TOKEN = "ui-views-benchmark"
AUTH = {"Authorization": f"Bearer {TOKEN}"}

SYNTHETIC = """async ([n, dims, repeats]) => {
  const S = window.udqd.S, rnd = (k) => Array.from({length: n}, () => Math.random() * k);
  const cells = Array.from({length: n}, (_, i) => i);
  const frame = () => new Promise((r) => requestAnimationFrame(() => r()));
  S.task.dims = [dims, dims];
  S.task.archive = {kind: "grid", dims: [dims, dims], cells: dims * dims, measure_dim: 2, ranges: [[0, 1], [0, 1]],
                    labels: ["measure 0", "measure 1"], edges: null};
  S.data = Object.assign({}, S.data, {version: -n, elites: n, membership: [], columns: {
    cell: cells, col: cells.map((c) => Math.floor(c / dims)), row: cells.map((c) => c % dims),
    centre: [cells.map((c) => (Math.floor(c / dims) + 0.5) / dims), cells.map((c) => (c % dims + 0.5) / dims)],
    measures: [rnd(1), rnd(1)],
    x: rnd(100), y: rnd(100), objective: rnd(500), raw_objective: rnd(500), penalty: rnd(0),
    exit: cells.map(() => Math.floor(Math.random() * 4)), drift: null}});
  S.rowOf = new Map(cells.map((c, i) => [c, i]));
  S.selected = new Set(); S.hover = null;
  const t = window.udqd.timings.map_react_ms; t.length = 0;
  const out = {react: [], react_to_frame: [], grid: [], hover_linked: [], select1000: []};
  for (let k = 0; k < repeats; k++) {
    S.colorBy = k % 2 ? "exit" : "raw_objective";
    let t0 = performance.now(); drawMap(); out.react.push(t[t.length - 1]);
    await frame(); out.react_to_frame.push(performance.now() - t0);
    t0 = performance.now(); drawGrid(); await frame(); out.grid.push(performance.now() - t0);
    t0 = performance.now();
    Plotly.Fx.hover("map", [{curveNumber: 0, pointNumber: k * 7 % n}]);
    Plotly.Fx.hover("grid", [{curveNumber: 0, pointNumber: k * 7 % n}]);
    await frame(); out.hover_linked.push(performance.now() - t0);
    S.selected = new Set(cells.slice(0, 1000));
    t0 = performance.now(); drawOverlays(); await frame(); out.select1000.push(performance.now() - t0);
    S.selected = new Set(); drawOverlays();
  }
  return out;
}"""


def _med(v):
    v = sorted(v)
    return v[len(v) // 2] if v else None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--generations", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    tmp = tempfile.mkdtemp()
    session, name = open_session(f"{tmp}/s", "planning", seed=0)
    svc = SessionService(session, f"{tmp}/s", task_name=name)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    srv = uvicorn.Server(uvicorn.Config(create_app(svc, token=TOKEN), host="127.0.0.1", port=port, log_level="warning"))
    threading.Thread(target=srv.run, daemon=True).start()
    while not srv.started:
        time.sleep(0.05)
    base = f"http://127.0.0.1:{port}"
    httpx.post(base + "/api/illuminate", json={"generations": args.generations}, headers=AUTH)
    svc.wait()
    res = {"elites": len(session.archive)}
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=shutil.which("chromium"), headless=True, args=["--no-sandbox"])
        page = b.new_page(viewport={"width": 1500, "height": 1000})
        loads = []
        for _ in range(args.repeats):
            page.goto(base + f"/?token={TOKEN}")
            page.wait_for_function("window.udqd.ready")
            loads.append(page.evaluate("window.udqd.timings.load_ms"))
        res["load_ms"] = _med(loads)
        res["load_ms_all"] = loads
        res["map_react_real_ms"] = page.evaluate("window.udqd.timings.map_react_ms")
        a = httpx.get(base + "/api/archive", headers=AUTH).json()
        cells = [c for c, e in zip(a["columns"]["cell"], a["columns"]["exit"]) if e == 1]
        httpx.post(base + "/api/selection", json={"op": "set", "version": a["version"], "cells": cells}, headers=AUTH)
        page.goto(base + f"/?token={TOKEN}")
        page.wait_for_function("window.udqd.ready")
        page.click("#btn-apply")
        page.wait_for_function("window.udqd.timings.apply_to_view_ms !== null", timeout=120000)
        res["apply_to_first_view_ms"] = page.evaluate("window.udqd.timings.apply_to_view_ms")
        res["apply_selected"] = len(cells)
        svc.wait()
        for n, dims in ((900, 30), (10000, 100)):
            out = page.evaluate(SYNTHETIC, [n, dims, args.repeats])
            res[f"synthetic_{n}"] = {k: {"median_ms": _med(v), "all_ms": [round(x, 1) for x in v]} for k, v in out.items()}
        page.screenshot(path=f"{tmp}/ui-10000.png")
        res["screenshot_10000"] = f"{tmp}/ui-10000.png"
        b.close()
    srv.should_exit = True
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
