"""The shop window in headless Chromium with real mouse moves: the arm's
drawings in the shop window and on hover, a CVT session selected, applied and
illuminated, a 1-D grid selected by a drag, a map that stays put through 1 000
generations, and a prototype click that selects its whole class."""

import os
import shutil
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

import udqd

pytest.importorskip("fastapi")
playwright_sync = pytest.importorskip("playwright.sync_api")

from udqd.ui.service import SessionService  # noqa: E402

from ui_client import AUTH, TOKEN, served  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
from arm import PlanarArm  # noqa: E402

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
REQUIRED = os.environ.get("UDQD_REQUIRE_BROWSER") == "1"
pytestmark = pytest.mark.skipif(CHROMIUM is None and not REQUIRED,
                                reason="Chromium is not installed (apt-get install chromium)")


@pytest.fixture(scope="module")
def browser():
    assert CHROMIUM is not None, "UDQD_REQUIRE_BROWSER=1 but Chromium is not installed (apt-get install chromium)"
    with playwright_sync.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        yield b
        b.close()


def _open(browser, base):
    page = browser.new_page(viewport={"width": 1500, "height": 1100})
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(base + f"/?token={TOKEN}")
    page.wait_for_function("window.udqd && window.udqd.ready", timeout=60000)
    return page, errors


def _wait_idle(base, timeout=120):
    t0 = time.time()
    while time.time() - t0 < timeout:
        st = httpx.get(base + "/api/status", headers=AUTH).json()
        if not st["busy"] and not st["provisional"]:
            return st
        time.sleep(0.2)
    raise AssertionError(f"still busy after {timeout} s")


def _pixels(page, div, points):
    """Screen pixels of data points of a plotly view (its own axis mapping)."""
    return page.evaluate("""([id, pts]) => {
        const gd = document.getElementById(id), fl = gd._fullLayout, r = gd.getBoundingClientRect();
        return pts.map(([x, y]) => [r.left + fl._size.l + fl.xaxis.d2p(x), r.top + fl._size.t + fl.yaxis.d2p(y)]);
    }""", [div, [list(map(float, p)) for p in points]])


def _lasso(page, pixels):
    page.mouse.move(*pixels[0])
    page.mouse.down()
    for px in pixels[1:] + pixels[:1]:
        page.mouse.move(*px, steps=4)
    page.mouse.up()


def _box(lo, hi):
    (x0, y0), (x1, y1) = lo, hi
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def _session(task, generations, **kw):
    s = udqd.DesignSession(task, seed=0, **kw)
    s.illuminate(generations, progress=False)
    return s


def test_the_arms_drawings_show_in_the_shop_window_and_on_hover(browser, tmp_path):
    svc = SessionService(_session(PlanarArm(), 300), tmp_path / "session")
    with served(svc) as base:
        page, errors = _open(browser, base)
        assert page.inner_text("#designs-title") == "designs"
        snap = svc.snapshot
        target = snap.coords[0]
        px = _pixels(page, "map", [target])[0]
        page.mouse.move(*px)
        page.wait_for_function("window.udqd.S.hover !== null", timeout=10000)
        hovered = page.evaluate("window.udqd.S.hover")
        page.wait_for_function("document.getElementById('maze').layout && "
                               "document.getElementById('maze').layout.shapes.length > 0", timeout=10000)
        page.mouse.click(*px)
        page.wait_for_function("window.udqd.S.selected.size === 1", timeout=10000)
        page.wait_for_selector("#thumbs .thumb svg polyline", timeout=10000)
        cell = int(page.get_attribute("#thumbs .thumb", "data-cell"))
        assert cell == hovered
        # the thumbnail is the arm: its polyline has the links' joints, base to hand
        points = page.get_attribute("#thumbs .thumb svg polyline", "points").split()
        assert len(points) == PlanarArm().links + 1
        row = int(np.flatnonzero(snap.cells == cell)[0])
        joints = PlanarArm().trajectories(snap.genomes[row:row + 1])[0]
        got = np.array([[float(v) for v in p.split(",")] for p in points])
        assert np.allclose(got, joints, atol=1e-3)
        page.screenshot(path=str(tmp_path / "arm.png"), full_page=True)
        assert not errors, errors


def test_a_cvt_session_select_apply_illuminate(browser, tmp_path):
    from udqd.ui.cli import open_session

    s, name = open_session(tmp_path / "session", "planning", archive="cvt", cells=150, seed=1)
    s.illuminate(1500, progress=False)
    svc = SessionService(s, tmp_path / "session", task_name=name)
    with served(svc) as base:
        page, errors = _open(browser, base)
        assert page.evaluate("window.udqd.S.task.archive.kind") == "cvt"
        assert page.evaluate("document.getElementById('grid').data.length") >= 3  # elites, halo, edges
        _lasso(page, _pixels(page, "grid", _box((0.05, 0.05), (0.5, 0.5))))
        page.wait_for_function("window.udqd.S.selected.size > 0", timeout=20000)
        sel = httpx.get(base + "/api/selection", headers=AUTH).json()["cells"]
        centroids = s.archive.centroids[sel]
        assert np.all((centroids > 0.0) & (centroids < 0.55))  # the cells inside the drawn box
        page.click("#btn-apply")
        page.wait_for_function("window.udqd.timings.apply_to_view_ms !== null", timeout=60000)
        assert "combined: the archive restarts from your" in page.inner_text("#msg")
        _wait_idle(base)
        page.fill("#generations", "500")
        page.click("#btn-illuminate")
        time.sleep(0.5)
        st = _wait_idle(base)
        page.wait_for_function("(v) => window.udqd.S.data.view >= v", arg=st["view"], timeout=30000)
        history = httpx.get(base + "/api/decisions", headers=AUTH).json()
        assert len(history) == 1 and history[0]["after"] is not None
        page.screenshot(path=str(tmp_path / "cvt.png"), full_page=True)
        assert not errors, errors


def test_a_1d_grid_is_a_strip_selected_by_a_drag(browser, tmp_path):
    task = udqd.tasks.FunctionTask(lambda x: (np.sum(x**2, 1), (np.tanh(x[:, :1]) + 1) / 2), 4, -2, 2,
                                   measure_ranges=((0.0, 1.0),))
    svc = SessionService(_session(task, 300, dims=(30,)), tmp_path / "session")
    with served(svc) as base:
        page, errors = _open(browser, base)
        assert page.inner_text("#designs-title") == "measures"
        _lasso(page, _pixels(page, "grid", _box((0.0, 0.3), (0.5, 0.7))))
        page.wait_for_function("window.udqd.S.selected.size > 0", timeout=20000)
        sel = np.asarray(httpx.get(base + "/api/selection", headers=AUTH).json()["cells"])
        assert sel.max() < 15  # the left half of the strip
        page.wait_for_selector("#thumbs .thumb svg polyline", timeout=10000)  # genomes as parallel coordinates
        assert not errors, errors


def test_the_map_stays_put_through_1000_generations(browser, tmp_path):
    svc = SessionService(_session(udqd.tasks.PathPlanning(), 1000), tmp_path / "session")
    with served(svc) as base:
        page, errors = _open(browser, base)
        cols = page.evaluate("window.udqd.S.data.columns")
        before = {c: (x, y) for c, x, y in zip(cols["cell"], cols["x"], cols["y"])}
        genomes = {c: g.tobytes() for c, g in zip(svc.snapshot.cells, svc.snapshot.genomes)}
        page.fill("#generations", "1000")
        page.click("#btn-illuminate")
        time.sleep(0.5)
        st = _wait_idle(base)
        page.wait_for_function("(v) => window.udqd.S.data.view >= v", arg=st["view"], timeout=30000)
        cols = page.evaluate("window.udqd.S.data.columns")
        now = svc.snapshot
        same = {c for c, g in zip(now.cells, now.genomes) if genomes.get(c) == g.tobytes()}
        assert len(same) > 50
        after = {c: (x, y) for c, x, y in zip(cols["cell"], cols["x"], cols["y"])}
        moved = np.array([np.hypot(after[c][0] - before[c][0], after[c][1] - before[c][1]) for c in same])
        xy = np.array(list(before.values()))
        extent = float(np.max(xy.max(0) - xy.min(0)))
        assert np.median(moved) < 0.05 * extent
        assert not errors, errors


def test_a_prototype_click_selects_its_whole_class(browser, tmp_path):
    svc = SessionService(_session(PlanarArm(), 300), tmp_path / "session")
    with served(svc) as base:
        page, errors = _open(browser, base)
        page.wait_for_selector("#prototypes .proto", timeout=20000)
        classes = httpx.get(base + "/api/prototypes", headers=AUTH).json()["classes"]
        assert len(classes) >= 2
        page.click("#prototypes .proto >> nth=0")
        page.wait_for_function("(n) => window.udqd.S.selected.size === n", arg=classes[0]["size"], timeout=10000)
        assert sorted(httpx.get(base + "/api/selection", headers=AUTH).json()["cells"]) == sorted(classes[0]["cells"])
        page.click("#prototypes .proto >> nth=1", modifiers=["Shift"])
        both = classes[0]["size"] + classes[1]["size"]
        page.wait_for_function("(n) => window.udqd.S.selected.size === n", arg=both, timeout=10000)
        page.screenshot(path=str(tmp_path / "prototypes.png"), full_page=True)
        assert not errors, errors
