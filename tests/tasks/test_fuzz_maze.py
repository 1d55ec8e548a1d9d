"""Fuzzing Maze, its loaders (JSON, PBM) and its queries: every input gives
a clear exception or the right answer (checked against brute force over the
wall segments); big PBMs run in a memory-capped sandbox."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import udqd
from fuzz_support import NASTY, Sandbox, assert_clean, clear_or, floats, fuzz, laid_out

MAX = 1e7


def segments_of(walls):
    segs = [(w[k], w[k + 1]) for w in walls for k in range(len(w) - 1)]
    if not segs:
        return np.zeros((0, 2)), np.zeros((0, 2))
    return np.array([s[0] for s in segs], float), np.array([s[1] for s in segs], float)


def cross(u, v):
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def brute_segment_hit(a, b, p, q):
    """True / False where the answer is clear by a margin, None when the
    query touches a wall within rounding (then either answer is right)."""
    if len(a) == 0:
        return False
    d, e = q - p, b - a
    scale = max(np.abs(np.concatenate([a, b, [p, q]])).max(), 1.0) ** 2 * 1e-9
    o1, o2 = cross(d, a - p), cross(d, b - p)
    o3, o4 = cross(e, p - a), cross(e, q - a)
    near = (np.abs(o1) < scale) | (np.abs(o2) < scale) | (np.abs(o3) < scale) | (np.abs(o4) < scale)
    hit = (o1 * o2 < 0) & (o3 * o4 < 0) & ~near
    if hit.any():
        return True
    if near.any():
        return None
    return False


def brute_raycast(a, b, o, ang, max_range):
    d = np.array([np.cos(ang), np.sin(ang)])
    if len(a) == 0:
        return np.inf, False
    e = b - a
    den = cross(np.broadcast_to(d, e.shape), e)
    w = a - o
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = cross(w, e) / den
        u = cross(w, np.broadcast_to(d, e.shape)) / den
        ok = (np.abs(den) > 1e-9 * np.abs(e).sum(1)) & (t >= 0) & (u >= 0) & (u <= 1) & (t <= max_range)
        delicate = (np.abs(den) <= 1e-6 * np.abs(e).sum(1)) | (np.abs(u) < 1e-6) | (np.abs(u - 1) < 1e-6) | \
                   (np.abs(t) < 1e-6) | (np.abs(t - max_range) < 1e-6)
    best = t[ok].min() if ok.any() else np.inf
    return best, bool(delicate.any())


def valid_maze_input(size, start, walls):
    pts = [p for w in walls for p in w]
    finite = all(np.isfinite(v) for v in [*size, *start, *np.ravel(pts)])
    return (finite and all(0 < s <= MAX for s in size) and 0 <= start[0] <= size[0] and 0 <= start[1] <= size[1]
            and all(len(w) >= 2 for w in walls) and all(abs(v) <= MAX for v in np.ravel(pts)))


coord = floats(-50, 450, nasty=0.05)
walls_st = st.lists(st.lists(st.tuples(coord, coord), min_size=0, max_size=5), max_size=8)


@fuzz(150)
@given(size=st.tuples(st.one_of(floats(-10, 1000), NASTY), st.one_of(floats(-10, 1000), NASTY)),
       start=st.tuples(coord, coord), walls=walls_st, data=st.data())
def test_constructor_builds_exactly_the_valid_mazes(size, start, walls, data):
    given_walls = [data.draw(laid_out(np.array(w, float).reshape(-1, 2))) for w in walls]
    kind, out = clear_or(udqd.Maze, size, start, given_walls)
    ok = valid_maze_input(size, start, walls)
    assert (kind == "ok") == ok, (kind, out)
    if ok:
        assert out.n_segments == sum(len(w) - 1 for w in walls)
        for w, got in zip(walls, out.walls):
            np.testing.assert_array_equal(got, np.array(w, float).reshape(-1, 2))


@st.composite
def mazes(draw):
    walls = draw(st.lists(st.lists(st.tuples(floats(0, 400, 0), floats(0, 400, 0)), min_size=2, max_size=5),
                          min_size=0, max_size=10))
    return walls, udqd.Maze((400, 400), (200, 200), [np.array(w) for w in walls])


@fuzz(150)
@given(m=mazes(), p=st.tuples(floats(-100, 500), floats(-100, 500)), q=st.tuples(floats(-100, 500), floats(-100, 500)),
       data=st.data())
def test_segments_hit_matches_brute_force(m, p, q, data):
    walls, maze = m
    pa, qa = data.draw(laid_out(np.array([p])), label="a"), data.draw(laid_out(np.array([q])), label="b")
    kind, out = clear_or(maze.segments_hit, pa, qa)
    coords = np.array([*p, *q])
    if not (np.isfinite(coords).all() and (np.abs(coords) <= MAX).all()):
        assert kind == "error" and isinstance(out, ValueError)
        return
    assert kind == "ok", out
    a, b = segments_of(walls)
    want = brute_segment_hit(a, b, np.array(p), np.array(q))
    if want is not None and not np.array_equal(p, q):
        assert bool(out[0]) == want


@fuzz(150)
@given(m=mazes(), o=st.tuples(floats(-100, 500, 0), floats(-100, 500, 0)), ang=floats(-10, 10, 0),
       max_range=st.one_of(floats(0, 600, 0), st.just(np.inf)))
def test_raycast_matches_brute_force(m, o, ang, max_range):
    walls, maze = m
    kind, got = clear_or(maze.raycast, np.array([o]), np.array([ang]), max_range)
    if max_range <= 0:
        assert kind == "error" and isinstance(got, ValueError)
        return
    assert kind == "ok", got
    got = got[0]
    a, b = segments_of(walls)
    want, delicate = brute_raycast(a, b, np.array(o), ang, max_range)
    if not delicate:
        if np.isinf(want):
            assert np.isinf(got)
        else:
            assert got == pytest.approx(want, rel=1e-9, abs=1e-7)


@fuzz(100)
@given(m=mazes(), centers=st.lists(st.tuples(floats(), floats()), max_size=5), radius=st.one_of(floats(), NASTY),
       traj=st.lists(st.tuples(floats(), floats()), max_size=6), res=st.one_of(floats(0, 50), NASTY))
def test_other_queries_answer_or_refuse(m, centers, radius, traj, res):
    _, maze = m
    c = np.array(centers, float).reshape(-1, 2)
    kind, out = clear_or(maze.discs_hit, c, radius)
    if kind == "ok":
        assert out.shape == (len(c),) and out.dtype == bool
    kind, out = clear_or(maze.exits, np.array(traj, float).reshape(-1, 2))
    if kind == "ok":
        assert out.exits.shape == (maze.n_rings,)
    kind, out = clear_or(maze.rasterize, res)
    if kind == "ok":
        assert out.dtype == bool and out.ndim == 2


# -- loaders -----------------------------------------------------------------------------------


@fuzz(150)
@given(edits=st.lists(st.tuples(st.integers(0, 10**6), st.sampled_from(list('{}[],:"0123456789.-eE ntrufalsx'))),
                      max_size=4),
       cut=st.one_of(st.none(), st.integers(0, 10**6)))
def test_json_loader_on_damaged_files(tmp_path_factory, edits, cut):
    base = udqd.Maze((100, 80), (10, 10), [np.array([[0.0, 0.0], [50, 5], [60, 70]]), np.array([[5.0, 5], [6, 6]])],
                     rings=[((50, 40), 20, [(0, 30)])])
    path = tmp_path_factory.mktemp("json") / "m.json"
    text = list(json.dumps(json.loads(open(base.to_json(path)).read())))
    for pos, ch in edits:
        text[pos % len(text)] = ch
    if cut is not None:
        text = text[: cut % (len(text) + 1)]
    path.write_text("".join(text))
    kind, out = clear_or(udqd.Maze.from_json, path)
    if kind == "ok":
        again = udqd.Maze.from_json(out.to_json(path))
        assert again.size == out.size and again.start == out.start and again.n_segments == out.n_segments


json_values = st.recursive(st.none() | st.booleans() | st.integers(-10, 10**20) | st.floats() | st.text(max_size=3),
                           lambda kids: st.lists(kids, max_size=4) | st.dictionaries(
                               st.sampled_from(["size", "start", "walls", "rings", "center", "radius", "exits", "x"]),
                               kids, max_size=4), max_leaves=20)


@fuzz(150)
@given(doc=st.fixed_dictionaries({"size": json_values, "start": json_values, "walls": json_values}, optional={
    "rings": json_values}))
def test_json_loader_on_random_documents(tmp_path_factory, doc):
    path = tmp_path_factory.mktemp("jdoc") / "m.json"
    path.write_text(json.dumps(doc))
    kind, out = clear_or(udqd.Maze.from_json, path)
    if kind == "ok":
        assert out.n_segments == sum(len(w) - 1 for w in doc["walls"])


def pbm_bytes(w, h, data, comment=False):
    head = b"P4\n" + (b"# c\n" if comment else b"") + b"%d %d\n" % (w, h)
    return head + data


def expected_segments(w, h, data):
    """Boundary segments of a bitmap, counted independently with numpy:
    maximal runs of pixel edges between wall and free (or the border)."""
    rb = (w + 7) // 8
    bits = np.unpackbits(np.frombuffer(data[: rb * h], np.uint8).reshape(h, rb), axis=1)[:, :w].astype(bool)
    pad = np.zeros((h + 2, w + 2), bool)
    pad[1:-1, 1:-1] = bits
    horiz = pad[:-1, 1:-1] != pad[1:, 1:-1]  # (h+1, w) edges on lines y = i
    vert = (pad[1:-1, :-1] != pad[1:-1, 1:]).T  # (w+1, h) edges on lines x = j

    def runs(e):
        return int(e[:, 0].sum() + (e[:, 1:] & ~e[:, :-1]).sum())

    return runs(horiz) + runs(vert)


@fuzz(200)
@given(w=st.integers(1, 40), h=st.integers(1, 40), seed=st.integers(0, 2**32 - 1), extra=st.integers(-3, 3),
       comment=st.booleans())
def test_pbm_loader_counts_every_boundary(tmp_path_factory, w, h, seed, extra, comment):
    n = (w + 7) // 8 * h
    data = np.random.default_rng(seed).integers(0, 256, max(n + extra, 0), dtype=np.uint8).tobytes()
    path = tmp_path_factory.mktemp("pbm") / "m.pbm"
    path.write_bytes(pbm_bytes(w, h, data, comment))
    kind, out = clear_or(udqd.Maze.from_pbm, path)
    if extra < 0:
        assert kind == "error" and "bytes" in str(out)
    else:
        assert kind == "ok", out
        assert out.n_segments == expected_segments(w, h, data)


@fuzz(150)
@given(blob=st.binary(max_size=64), head=st.sampled_from([b"", b"P4", b"P4\n", b"P4 3 3\n", b"P1\n2 2\n",
                                                          b"P4\n99999999999999999999 1\n", b"P4\n-3 2\n"]))
def test_pbm_loader_on_random_bytes(tmp_path_factory, blob, head):
    path = tmp_path_factory.mktemp("pbmraw") / "m.pbm"
    path.write_bytes(head + blob)
    kind, out = clear_or(udqd.Maze.from_pbm, path)
    assert kind == "error" or out.n_segments >= 0


@pytest.fixture(scope="module")
def sandbox():
    box = Sandbox(memory_cap_bytes=1536 << 20, timeout=120)
    yield box
    box.close()


BIG_PBM = """
def main(path):
    return udqd.Maze.from_pbm(path).n_segments
"""


@settings(fuzz(8), deadline=None)  # each job has the sandbox's own timeout
@given(w=st.sampled_from([2048, 8192, 65536, 65537]), h=st.sampled_from([1, 3000, 8192]),
       pattern=st.sampled_from(["random", "checker", "empty", "full", "short"]))
def test_big_pbms_answer_or_refuse_in_a_capped_sandbox(tmp_path_factory, sandbox, w, h, pattern):
    rb = (w + 7) // 8
    n = rb * h
    assume(n <= 10_000_000)
    rng = np.random.default_rng(w * h)
    if pattern == "random":
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
    elif pattern == "checker":
        data = b"".join((b"\xaa" * rb) if i % 2 == 0 else (b"\x00" * rb) for i in range(h))
    elif pattern == "full":
        data = b"\xff" * n
    elif pattern == "short":
        data = b"\x00" * (n // 2)
    else:
        data = b"\x00" * n
    path = tmp_path_factory.mktemp("bigpbm") / "m.pbm"
    path.write_bytes(pbm_bytes(w, h, data))
    reply = sandbox.run(BIG_PBM, str(path))
    assert_clean(reply)
    if reply[0] == "raised" and reply[1] == "MemoryError":
        assert "MB" in reply[2] or "GB" in reply[2]
    if w > 65536 or pattern == "short":
        assert reply[0] == "raised" and reply[1] == "ValueError"
    if pattern in ("empty", "full") and w <= 65536:
        assert reply == ("ok", "0" if pattern == "empty" else "4")
