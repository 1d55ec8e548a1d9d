"""The shop window for any task and any archive: drawings, the archive view's
geometry, a map that stays put, prototypes, decisions said in plain words,
and the pictures a designer exports."""

import sys
from pathlib import Path

import numpy as np
import pytest

import udqd
from udqd import drawing
from udqd.prototypes import elbow_eps, find_prototypes
from udqd.ui.archive_view import cell_centres, geometry
from udqd.ui.map_frame import MapFrame, alignment

pytest.importorskip("fastapi")

from udqd.ui.service import SessionService, decision_summary  # noqa: E402

from ui_client import client_for  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
from arm import PlanarArm  # noqa: E402


def _sphere(dims, measures):
    """A plain task with ``measures`` measures and no drawing, no exits."""
    return udqd.tasks.FunctionTask(lambda x: (np.sum(x**2, 1), (np.tanh(x[:, :measures]) + 1) / 2), 5, -2, 2,
                                   measure_ranges=((0.0, 1.0),) * measures)


class Pictures(udqd.tasks.BaseTask):
    """A task whose drawings are images: a 4 x 4 grey square per solution."""

    minimize = True
    measure_ranges = ((0.0, 1.0), (0.0, 1.0))

    def __init__(self):
        super().__init__(3, -1.0, 1.0)

    def evaluate(self, solutions):
        x = self.check_solutions(solutions)
        return udqd.tasks.TaskResult(np.sum(x**2, 1), (x[:, :2] + 1) / 2, np.ones(len(x), bool))

    def draw(self, solutions):
        return [np.full((4, 4, 3), int(40 + 50 * (s[0] + 1)), np.uint8) for s in solutions]


def _service(tmp_path, session, generations=200):
    session.illuminate(generations, progress=False)
    return SessionService(session, tmp_path / "session")


# -- drawings ---------------------------------------------------------------------


def test_maze_tasks_draw_their_paths_over_the_walls():
    task = udqd.tasks.PathPlanning()
    x = np.random.default_rng(0).normal(size=(4, task.solution_dim))
    d = task.draw(x)
    paths = task.trajectories(x)
    assert len(d) == 4 and all(isinstance(v, drawing.Polylines) for v in d)
    assert d[0].bounds == (0.0, 400.0, 0.0, 400.0) and d[0].y_down
    assert np.array_equal(d[1].lines[0], paths[1])
    assert len(d[0].background) == len(task.maze.walls)


def test_the_arm_draws_its_links_from_the_base_to_the_hand():
    arm = PlanarArm(links=3)
    d = arm.draw(np.array([[0.0, 0.0, 0.0], [np.pi / 2, 0.0, 0.0]]))
    assert np.allclose(d[0].lines[0], [[0, 0], [1 / 3, 0], [2 / 3, 0], [1, 0]])
    assert np.allclose(d[1].lines[0][-1], [0, 1])  # straight up
    assert not d[0].y_down


def test_polylines_refuse_bad_backgrounds():
    with pytest.raises(ValueError, match="background line 0"):
        drawing.Polylines(([[0, 0], [1, 1]],), (0, 1, 0, 1), background=([[0, 0]],))
    with pytest.raises(ValueError, match="non-finite"):
        drawing.Polylines(([[0, 0], [1, 1]],), (0, 1, 0, 1), background=([[0, 0], [np.nan, 1]],))


def test_the_app_serves_lines_images_or_genomes(tmp_path):
    maze = _service(tmp_path / "m", udqd.DesignSession(udqd.tasks.PathPlanning(), seed=0), 50)
    cells = maze.snapshot.cells[:3].tolist()
    r = maze.drawings(cells)
    assert r["own"] and len(r["drawings"]) == 3 and r["background"] is not None
    assert r["drawings"][0]["kind"] == "lines" and r["drawings"][0]["y_down"]
    assert max(len(line) for line in r["drawings"][0]["lines"]) <= 200  # thinned for the page

    pics = _service(tmp_path / "p", udqd.DesignSession(Pictures(), seed=0, dims=(5, 5)), 20)
    r = pics.drawings(pics.snapshot.cells[:2].tolist())
    assert r["drawings"][0]["kind"] == "image" and r["drawings"][0]["png"].startswith("data:image/png;base64,")

    plain = _service(tmp_path / "f", udqd.DesignSession(_sphere((10, 10), 2), seed=0, dims=(10, 10)), 20)
    snap = plain.snapshot
    r = plain.drawings(snap.cells[:2].tolist())
    assert not r["own"] and r["background"] is None
    line = np.asarray(r["drawings"][0]["lines"][0])
    task = plain.session.task
    expected = (snap.genomes[0] - task.lower_bounds) / (task.upper_bounds - task.lower_bounds)
    assert np.allclose(line[:, 1], expected, atol=1e-4)  # parallel coordinates: each gene scaled to [0, 1]

    with pytest.raises(ValueError, match="hold no elite"):
        plain.drawings([10**6])
    with pytest.raises(ValueError, match="max_points"):
        plain.drawings(snap.cells[:1].tolist(), max_points=1)


def test_gallery_draws_one_tile_per_solution():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arm = PlanarArm(links=4)
    x = np.random.default_rng(1).uniform(-1, 1, (5, 4))
    ax = udqd.plot.gallery(arm, x, columns=3, titles=list("abcde"))
    assert len(ax.patches) == 5 and len(ax.lines) == 5 and [t.get_text() for t in ax.texts] == list("abcde")
    assert ax.get_xlim() == (0, 3)
    ax = udqd.plot.gallery(Pictures(), x[:, :3])
    assert len(ax.images) == 5
    ax = udqd.plot.gallery(_sphere(None, 2), np.zeros((2, 5)))  # no draw: parallel coordinates
    assert len(ax.lines) == 2
    with pytest.raises(ValueError, match="titles"):
        udqd.plot.gallery(arm, x, titles=["a"])
    plt.close("all")


# -- any archive ------------------------------------------------------------------------


def test_cvt_sessions_show_centroids_over_voronoi_edges(tmp_path):
    from udqd.task_options import make_archive
    from udqd.ui.cli import open_session

    s, _ = open_session(tmp_path / "session", "planning", archive="cvt", cells=60, seed=2)
    assert isinstance(s.archive, udqd.CVTArchive) and s.archive.cells == 60
    svc = _service(tmp_path, s, 300)
    info = svc.task_info()
    assert info["archive"]["kind"] == "cvt" and info["dims"] is None
    assert info["archive"]["labels"] == ["end point x / maze width", "end point y / maze height"]
    edges = np.asarray(info["archive"]["edges"])
    assert len(edges) >= 60 and edges.min() >= -1e-9 and edges.max() <= 1 + 1e-9  # inside the measure box
    cols = client_for(svc).get("/api/archive").json()["columns"]
    centres = np.column_stack(cols["centre"])
    assert np.allclose(centres, s.archive.centroids[np.asarray(cols["cell"])], atol=1e-6)
    assert cols["col"] is None
    with pytest.raises(ValueError, match="archive must be one of"):
        make_archive(s.task, "hex")
    with pytest.raises(ValueError, match="--cells"):
        make_archive(s.task, "cvt", cells=1)


@pytest.mark.parametrize("dims", [(12,), (6, 5), (4, 3, 5)])
def test_grids_of_any_dimension_and_no_exits(tmp_path, dims):
    s = udqd.DesignSession(_sphere(dims, len(dims)), seed=0, dims=dims)
    svc = _service(tmp_path, s, 150)
    c = client_for(svc)
    info = c.get("/api/task").json()
    assert info["archive"]["dims"] == list(dims) and info["archive"]["measure_dim"] == len(dims)
    assert not info["has_exits"] and not info["draws"]
    cols = c.get("/api/archive").json()["columns"]
    assert cols["exit"] is None and len(cols["centre"]) == len(dims) == len(cols["measures"])
    cells = np.asarray(cols["cell"])
    idx = s.archive.int_to_grid_index(cells)
    for j, d in enumerate(dims):  # each centre is the middle of its cell
        assert np.allclose(cols["centre"][j], (idx[:, j] + 0.5) / d, atol=1e-6)
    m = np.column_stack(cols["measures"])
    assert np.array_equal(s.archive.index_of(m), cells)
    version = c.get("/api/status").json()["version"]
    r = c.post("/api/decisions", json={"variant": "combined", "version": version, "cells": cols["cell"][:3]})
    assert r.status_code == 201, r.text
    assert r.json()["exit"] is None and r.json()["before"] is None
    assert svc.wait(60)
    assert c.post("/api/illuminate", json={"generations": 50}).status_code == 202 and svc.wait(60)
    c.post("/api/selection", json={"op": "set", "version": c.get("/api/status").json()["version"],
                                   "cells": c.get("/api/archive").json()["columns"]["cell"][:2]})
    png = c.get("/api/export/picture.png")
    assert png.status_code == 200 and png.content[:4] == b"\x89PNG"


def test_cell_centres_of_a_grid():
    a = udqd.GridArchive(2, dims=(4, 2), ranges=((0.0, 4.0), (-1.0, 1.0)))
    assert np.allclose(cell_centres(a, [0, 1, 7]), [[0.5, -0.5], [0.5, 0.5], [3.5, 0.5]])
    assert geometry(a, _sphere(None, 2))["labels"] == ["measure 0", "measure 1"]


# -- the map stays put --------------------------------------------------------------


def test_old_elites_keep_their_place_and_new_ones_join_the_map(tmp_path):
    svc = _service(tmp_path, udqd.DesignSession(PlanarArm(), seed=0), 150)
    before = svc.snapshot
    assert not before.provisional
    svc.illuminate(300)
    assert svc.wait(120)
    after = svc.snapshot
    assert not after.provisional and after.placed > 0
    old = {g.tobytes(): c for g, c in zip(before.genomes, before.coords)}
    kept = [(old[g.tobytes()], c) for g, c in zip(after.genomes, after.coords) if g.tobytes() in old]
    assert kept and all(np.array_equal(a, b) for a, b in kept)
    assert after.placed == len(after) - len(kept)
    # the new elites land among the old ones, not somewhere off the map
    lo, hi = before.coords.min(0), before.coords.max(0)
    span = hi - lo
    assert np.all(after.coords >= lo - span) and np.all(after.coords <= hi + span)


def test_a_remap_is_turned_onto_the_old_map(tmp_path):
    svc = _service(tmp_path, udqd.DesignSession(PlanarArm(), seed=0), 200)
    before = svc.snapshot.coords.copy()
    svc.session.seed += 1  # another t-SNE layout of the same elites
    svc.session._map_cache = None
    c = client_for(svc)
    assert c.post("/api/map/remap", json={}).status_code == 202 and svc.wait(120)
    after = svc.snapshot.coords
    raw = svc.session.similarity_map()[["tsne_0", "tsne_1"]].to_numpy()
    best = alignment(raw, before)(raw)
    assert np.allclose(after, best)  # the layout, turned, scaled and shifted onto the old map
    assert np.linalg.norm(after - before) < np.linalg.norm(raw - before)


def test_alignment_undoes_rotation_reflection_scale_and_shift():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(30, 2))
    t = 1.1
    rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    b = (a @ rot) * [-1, 1] * 2.5 + [3, -4]
    assert np.allclose(alignment(a, b)(a), b)


def test_a_frame_needs_a_map_before_placing():
    f = MapFrame()
    with pytest.raises(ValueError, match="lay it out first"):
        f.follow(np.zeros((2, 3)), np.zeros((2, 3)))


# -- prototypes ---------------------------------------------------------------------


def test_prototypes_find_the_blobs_and_their_medoids():
    rng = np.random.default_rng(0)
    centres = np.array([[0, 0], [10, 0], [0, 10]])
    sizes = [60, 40, 25]
    x = np.concatenate([c + rng.normal(scale=0.5, size=(n, 2)) for c, n in zip(centres, sizes)])
    labels, table = find_prototypes(x)
    assert list(table["size"]) == sizes
    for (_, row), c in zip(table.iterrows(), centres):
        assert np.linalg.norm(x[row["row"]] - c) < 0.6  # the medoid sits in the middle of its blob
        assert (labels == row["cluster"]).sum() == row["size"]
    eps = elbow_eps(x)
    assert 0 < eps < 5
    _, by_dbscan = find_prototypes(x, method="dbscan", eps=1.0)  # the authors' rule at a fitting eps
    assert list(by_dbscan["size"]) == sizes


def test_prototypes_refuse_bad_input():
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        find_prototypes(np.zeros((10, 3)))
    with pytest.raises(ValueError, match="finite"):
        find_prototypes(np.full((10, 2), np.nan))
    with pytest.raises(ValueError, match="eps"):
        find_prototypes(np.random.default_rng(0).normal(size=(10, 2)), method="dbscan", eps=-1)
    with pytest.raises(ValueError, match="method"):
        find_prototypes(np.zeros((10, 2)), method="kmeans")
    labels, table = find_prototypes(np.zeros((3, 2)))
    assert list(labels) == [-1, -1, -1] and table.empty


def test_the_session_and_the_app_give_the_classes(tmp_path):
    svc = _service(tmp_path, udqd.DesignSession(PlanarArm(), seed=0), 200)
    table = svc.session.prototypes()
    assert list(table.columns) == ["cluster", "row", "index", "size"]
    cells = svc.session.archive.data("dict", fields="index")
    assert np.array_equal(table["index"], np.asarray(cells)[table["row"]])
    r = client_for(svc).get("/api/prototypes").json()
    assert r["classes"] and sum(k["size"] for k in r["classes"]) + r["noise"] == len(svc.snapshot)
    for k in r["classes"]:
        assert k["cell"] in k["cells"] and len(k["cells"]) == k["size"]


# -- decisions in plain words -------------------------------------------------------


def test_decisions_are_said_in_plain_words():
    assert decision_summary("combined", 5, 90) == ("combined: the archive restarts from your 5 selected elites, "
                                                   "and solutions unlike them are penalised. Illuminate to grow it.")
    assert "restarts from your 7 selected" in decision_summary("seeding", 7, 90)
    assert "penalised" not in decision_summary("seeding", 7, 90)
    assert "unlike your 3 selected elites are penalised" in decision_summary("udhm", 3, 90)
    assert "does not change the search" in decision_summary("none", 3, 90)
    assert "retracted" in decision_summary("udhm", 3, 90, active=False)
    for v in udqd.variants.names():  # every registered variant, whatever its rule
        assert decision_summary(v, 3, 90).startswith(f"{v}: ")


def test_decisions_made_outside_the_app_get_their_metrics(tmp_path):
    from udqd.users import ExitSelector

    s = udqd.DesignSession(udqd.tasks.PathPlanning(), seed=0)
    s.illuminate(1500, progress=False)
    mask = ExitSelector(1)(s.archive)
    correct = 100.0 * mask.sum() / s.archive.cells
    s.select(mask, variant="combined")
    s.illuminate(300, progress=False)
    svc = SessionService(s, tmp_path / "session")
    row = svc.decision_rows()[0]
    assert row["exit"] == 1
    assert row["before"]["correct"] == pytest.approx(correct)
    assert row["after"] is not None and row["after"]["correct"] > 0
    assert row["summary"].startswith("combined:")


# -- in a notebook ------------------------------------------------------------------


def test_session_app_serves_the_session_inline(tmp_path):
    import httpx

    s = udqd.DesignSession(PlanarArm(), seed=0)
    s.illuminate(50, progress=False)
    handle = s.app(tmp_path / "session", height=700)
    try:
        assert handle.running and "?token=" in handle.url
        frame = handle._repr_html_()
        assert frame.startswith("<iframe") and 'height="700"' in frame
        token = handle.url.split("?token=")[1]
        base = handle.url.split("/?")[0]
        st = httpx.get(base + "/api/status", headers={"Authorization": f"Bearer {token}"}).json()
        assert st["elites"] == len(s.archive)
        assert httpx.get(base + "/api/status").status_code == 401  # the token is needed here too
        with pytest.raises(ValueError, match="holds a saved session"):
            s.app(tmp_path / "session")
    finally:
        handle.stop()
    assert not handle.running
    assert (tmp_path / "session" / "session.npz").exists()


def test_a_map_of_a_few_seeds_is_laid_out_again_when_it_grows(tmp_path):
    svc = _service(tmp_path, udqd.DesignSession(PlanarArm(), seed=0), 150)
    snap = svc.snapshot
    svc.decide("seeding", version=snap.version, cells=snap.cells[:2].tolist())  # 2 seeds: too few to place on
    assert svc.wait(60)
    svc.illuminate(100)
    assert svc.wait(120)
    assert svc.status()["error"] is None
    assert not svc.snapshot.provisional and len(svc.snapshot) > 4
