import json

import numpy as np
import pytest

import udqd
from conftest import RINGS, mid_angle, polar, route

C = np.array([200.0, 200.0])


def test_multimodal_basics(maze):
    assert maze.size == (400.0, 400.0)
    assert maze.start == (200.0, 200.0)
    assert maze.n_rings == 3
    assert len(maze.walls) == 9
    for w in maze.walls:
        assert w.ndim == 2 and w.shape[1] == 2
    # The maze's ring data is DESIGN's table (conftest.RINGS).
    assert [r.radius for r in maze.rings] == [r for r, _ in RINGS]
    assert [r.exits for r in maze.rings] == [e for _, e in RINGS]
    assert all(r.center == (200.0, 200.0) for r in maze.rings)


def test_rays_from_centre_hit_ring_one_inner_face(maze):
    # Angles away from every ring-1 exit.
    ang = np.deg2rad(np.array([0.0, 80.0, 100.0, 190.0, 220.0, 300.0, 340.0]))
    d = maze.raycast(np.tile(C, (len(ang), 1)), ang, 100.0)
    np.testing.assert_allclose(d, 49.8, atol=0.25)


def test_rays_pass_through_the_middle_of_each_ring_one_exit(maze):
    ang = np.array([mid_angle(e) for e in RINGS[0][1]])
    d = maze.raycast(np.tile(C, (3, 1)), ang, 400.0)
    # Past ring 1 (outer face 53.8); they stop at ring 2 or 3 or fly out.
    assert np.all(d > 53.8)
    ring_faces = np.array([r + s for r, _ in RINGS[1:] for s in (-2.0, 2.0)])
    for v in d[np.isfinite(d)]:
        assert np.min(np.abs(ring_faces - v)) < 0.3


def test_raycast_range_and_directions(maze):
    d = maze.raycast([[200, 200]], [0.0], 40.0)
    assert np.isinf(d[0])
    # Far outside the rings nothing is hit.
    d = maze.raycast([[5, 5]], [np.pi], 1000.0)
    assert np.isinf(d[0])
    # Straight down from the top border hits ring 3's outer face at y = 200 - 140.6,
    # but the top of ring 3 is exit 1 (261.5-279.3 deg): the ray passes to ring 2.
    d = maze.raycast([[200, 0]], [np.pi / 2], 400.0)
    assert abs(d[0] - (200 - 96.1 - 2.0)) < 0.3


@pytest.mark.parametrize("exits", [(1, 1, 1), (2, 3, 1), (3, 2, 2), (1, 3, 3), (2, 2, 3)])
def test_route_through_exits_reports_them_and_escapes(maze, exits):
    pts = route(exits)
    path = np.vstack([C, pts])
    hits = maze.segments_hit(path[:-1], path[1:])
    assert not hits.any(), f"route {exits} touches a wall at legs {np.flatnonzero(hits)}"
    ex = maze.exits(path)
    assert tuple(ex.exits) == exits
    assert ex.escaped
    # The planner agrees, with as many nodes as the route needs.
    task = udqd.tasks.PathPlanning(maze, n_nodes=len(pts))
    g = np.concatenate([pts[:, 0] - 200, pts[:, 1] - 200])[None]
    res = task.evaluate(g)
    assert res.valid[0] and res.escaped[0]
    assert tuple(res.exits[0]) == exits
    np.testing.assert_allclose(res.objective[0], np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))


def test_ending_inside_reports_zero(maze):
    ex = maze.exits(np.vstack([C, polar(74, mid_angle(RINGS[0][1][1]))]))
    assert tuple(ex.exits) == (2, 0, 0) and not ex.escaped
    ex = maze.exits(np.array([C, C + 1]))
    assert tuple(ex.exits) == (0, 0, 0)


def test_leave_reenter_leave_counts_the_last_exit(maze):
    a1, a2 = mid_angle(RINGS[0][1][0]), mid_angle(RINGS[0][1][1])
    path = np.array([C, polar(70, a1), C, polar(70, a2)])
    assert not maze.segments_hit(path[:-1], path[1:]).any()
    assert maze.exits(path).exits[0] == 2
    assert maze.exits(path[:2]).exits[0] == 1


def test_path_into_a_wall_is_invalid(maze):
    task = udqd.tasks.PathPlanning(maze)
    g = np.zeros((2, 14))
    g[0, :7] = np.linspace(10, 70, 7)  # due east (0 deg): ring-1 wall
    g[1, 7:] = -np.linspace(10, 70, 7)  # due north (270 deg): exit 1, valid
    res = task.evaluate(g)
    assert list(res.valid) == [False, True]
    assert res.exits[1, 0] == 1
    # thrown away at the wall: nothing computed for it
    assert np.isnan(res.objective[0]) and np.isnan(res.measures[0]).all() and res.exits[0, 0] == 0
    np.testing.assert_allclose(res.measures[1], [0.5, 130 / 400])
    assert task.paths(g).shape == (2, 8, 2)
    np.testing.assert_allclose(task.paths(g)[1, -1], [200, 130])


def test_segment_and_disc_queries(maze):
    a = np.array([[200.0, 200.0], [200.0, 200.0]])
    b = np.array([[260.0, 200.0], [210.0, 200.0]])
    assert list(maze.segments_hit(a, b)) == [True, False]
    # A radius-4 disc reaching 49.0 from the centre is clear of the inner face
    # (49.8, chords at most 0.2 inside it); one reaching 50.5 overlaps it.
    assert list(maze.discs_hit([[245.0, 200.0], [246.5, 200.0]], 4.0)) == [False, True]


def test_rasterized_maze_matches_design_table(maze):
    img = maze.rasterize(1.0)
    assert img.shape == (400, 400)

    def px(r, deg):
        x, y = polar(r, np.deg2rad(deg))
        return img[int(y), int(x)]

    for radius, exits in RINGS:
        for deg in np.arange(0.0, 360.0, 0.5):
            in_gap = [((deg - a) % 360) <= ((b - a) % 360) for a, b in exits]
            near_edge = any(min(abs((deg - a + 180) % 360 - 180), abs((deg - b + 180) % 360 - 180)) < 1.5 for a, b in exits)
            if near_edge:
                continue
            # The wall's middle is solid away from the gaps, free inside them.
            assert px(radius, deg) == (not any(in_gap)), (radius, deg)
            # Free floor just beside the 4-unit wall.
            assert not px(radius - 3.5, deg) and not px(radius + 3.5, deg)
    # The wall geometry: walking the centre line of each ring in 0.05° steps,
    # a tiny disc touches a wall outline only at the gaps' end caps, at the
    # table's angles; the gaps are about 42 units wide there.
    deg = np.arange(0.0, 360.0, 0.05)
    for ring, (radius, exits) in zip(maze.rings, RINGS):
        a = np.deg2rad(deg)
        hit = maze.discs_hit(np.column_stack([200 + ring.radius * np.cos(a), 200 + ring.radius * np.sin(a)]), 1e-3)
        ends = np.array(sorted(v for e in exits for v in e))
        off = np.abs((deg[hit][:, None] - ends[None] + 180) % 360 - 180)
        assert off.min(axis=1).max() <= 0.05 + 1e-9  # every touch is at an end cap
        assert off.min(axis=0).max() <= 0.05 + 1e-9  # every end cap is touched
        for a0, b0 in exits:
            width = np.deg2rad((b0 - a0) % 360) * ring.radius
            assert 38 < width < 48


def test_json_round_trip(maze, tmp_path):
    p = maze.to_json(tmp_path / "m.json")
    back = udqd.Maze.from_json(p)
    assert len(back.walls) == len(maze.walls)
    for w0, w1 in zip(maze.walls, back.walls):
        np.testing.assert_array_equal(w0, w1)
    assert back.rings == maze.rings
    o = np.random.default_rng(0).uniform(100, 300, (50, 2))
    ang = np.random.default_rng(1).uniform(0, 2 * np.pi, 50)
    np.testing.assert_array_equal(maze.raycast(o, ang, 100), back.raycast(o, ang, 100))


def test_custom_maze_from_json(tmp_path):
    spec = {"size": [100, 50], "start": [10, 25], "walls": [[[50, 0], [50, 40]]]}
    (tmp_path / "m.json").write_text(json.dumps(spec))
    m = udqd.Maze.from_json(tmp_path / "m.json")
    assert m.n_rings == 0
    d = m.raycast([[10, 20], [10, 45]], [0.0, 0.0], 100)
    assert d[0] == pytest.approx(40.0) and np.isinf(d[1])
    task = udqd.tasks.PathPlanning(m, bound=40)
    res = task.evaluate(np.zeros((1, 14)))
    assert res.exits.shape == (1, 0) and not res.escaped[0]


def _write_pbm(path, rows):
    h, w = len(rows), len(rows[0])
    data = bytearray()
    for r in rows:
        bits = [1 if c == "#" else 0 for c in r] + [0] * (-w % 8)
        for k in range(0, len(bits), 8):
            data.append(int("".join(map(str, bits[k : k + 8])), 2))
    path.write_bytes(b"P4\n# udqd test\n%d %d\n" % (w, h) + bytes(data))


def test_pbm_loader(tmp_path):
    rows = [
        "..........",
        "..###.....",
        "..###.....",
        "..........",
        ".........#",
    ]
    _write_pbm(tmp_path / "m.pbm", rows)
    m = udqd.Maze.from_pbm(tmp_path / "m.pbm")
    assert m.size == (10.0, 5.0) and m.start == (5.0, 2.5)
    # Block outline = 4 merged segments, corner pixel = 4 more.
    assert len(m.walls) == 8
    d = m.raycast([[0.0, 1.5], [0.0, 4.5], [4.0, 0.0]], [0.0, 0.0, np.pi / 2], 20)
    np.testing.assert_allclose(d, [2.0, 9.0, 1.0])
    img = m.rasterize(1.0)  # outlines of PBM walls are open segments: no fill
    assert img.shape == (5, 10)
    # Scaling: the same bitmap spanning a 100 x 50 world.
    m2 = udqd.Maze.from_pbm(tmp_path / "m.pbm", size=(100, 50))
    assert m2.raycast([[0.0, 15.0]], [0.0], 200)[0] == pytest.approx(20.0)


@pytest.mark.parametrize(
    "content",
    [b"", b"P1\n2 2\n0101", b"P4\n2\n", b"P4\n-1 2\n\x00\x00", b"P4\n16 2\n\x00", b"P4 2 2 \x00"],
)
def test_malformed_pbm_raises(tmp_path, content):
    (tmp_path / "bad.pbm").write_bytes(content)
    with pytest.raises(ValueError, match="PBM"):
        udqd.Maze.from_pbm(tmp_path / "bad.pbm")


@pytest.mark.parametrize(
    "text",
    ["{", "[]", '{"size": [1, 1]}', '{"size": [1, 1], "start": [0, 0], "walls": [[[0, 0]]]}',
     '{"size": [1, 1], "start": [0, 0], "walls": [], "rings": [{"center": [0, 0], "radius": -1, "exits": []}]}',
     '{"size": [1, 1], "start": [0, 0], "walls": [], "extra": 1}'],
)
def test_malformed_json_raises(tmp_path, text):
    (tmp_path / "bad.json").write_text(text)
    with pytest.raises(ValueError):
        udqd.Maze.from_json(tmp_path / "bad.json")


def test_bad_query_inputs(maze):
    with pytest.raises(ValueError, match=r"\(N, 2\)|columns"):
        maze.raycast(np.zeros((3, 3)), np.zeros(3), 10)
    with pytest.raises(ValueError, match="shape"):
        maze.raycast(np.zeros((3, 2)), np.zeros(2), 10)
    with pytest.raises(ValueError, match="finite"):
        maze.raycast([[np.nan, 0.0]], [0.0], 10)
    with pytest.raises(ValueError, match="finite"):
        maze.raycast([[0.0, 0.0]], [np.inf], 10)
    with pytest.raises(TypeError):
        maze.raycast([["a", "b"]], [0.0], 10)
    with pytest.raises(ValueError):
        maze.raycast([[0.0, 0.0]], [0.0], -1)
    assert maze.raycast(np.zeros((0, 2)), np.zeros(0), 10).shape == (0,)
    with pytest.raises(ValueError):
        maze.exits(np.zeros((4, 3)))
    with pytest.raises(ValueError):
        udqd.Maze((400, 400), (200, 200), [np.zeros((1, 2))])
    with pytest.raises(ValueError):
        udqd.Maze((400, -1), (200, 200), [])


def test_far_flung_walls_and_tiny_pixels_are_refused_not_fatal(tmp_path):
    # Huge but accepted coordinates: the grid coarsens instead of allocating gigabytes.
    m = udqd.Maze((400, 400), (200, 200), [np.array([[0.0, 0.0], [5e6, 5e6]])])
    assert m.raycast([[100.0, 0.0]], [np.pi / 2], 1000)[0] == pytest.approx(100.0)
    with pytest.raises(ValueError, match="beyond"):
        udqd.Maze((400, 400), (200, 200), [np.array([[0.0, 0.0], [1e300, 1.0]])])
    with pytest.raises(ValueError, match="pixels"):
        m.rasterize(1e-5)
    _write_pbm(tmp_path / "m.pbm", ["#.......", "........"])
    with pytest.raises(ValueError):
        udqd.Maze.from_pbm(tmp_path / "m.pbm", size=(1e9, 1e9))
    big = udqd.Maze.from_pbm(tmp_path / "m.pbm", size=(1e6, 1e6))
    assert len(big.walls) == 4


def test_ring_exit_points_are_the_middle_of_each_exit_even_past_360():
    from udqd.maze import Ring

    ring = Ring((50.0, 40.0), 10.0, [(350.0, 10.0), (80.0, 100.0)])
    (x0, y0), (x1, y1) = ring.exit_points()
    assert (x0, y0) == pytest.approx((60.0, 40.0))  # the interval wraps: its middle is 0 degrees
    assert (x1, y1) == pytest.approx((50.0, 50.0), abs=1e-12)
