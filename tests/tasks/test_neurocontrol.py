"""The neurocontrol task (docs/design.md §4): robot kinematics, sensors, the Elman
network's weight order, batching and input checks, from Python."""

import numpy as np
import pytest

import udqd
from udqd.tasks import Neurocontrol

STEP = 2.0 * np.tanh(15.0)  # wheel displacement for a bias of 3 (gain 5, scale 2)


@pytest.fixture(scope="module")
def mm():
    return udqd.Maze.multimodal()


def bias_genome(left, right):
    g = np.zeros(92)
    g[90], g[91] = left, right
    return g


def arc(x, y, th, dl, dr, w=8.0):
    """fastsim's move, by hand: exact arc of the mid point."""
    a = (dr - dl) / w
    if abs(a) < 1e-10:
        d = (dl + dr) / 2
        return x + d * np.cos(th), y + d * np.sin(th), th
    r = (dl + dr) / (2 * a)
    return x + r * (np.sin(th + a) - np.sin(th)), y + r * (np.cos(th) - np.cos(th + a)), th + a


def test_face(mm):
    t = Neurocontrol(mm)
    assert t.solution_dim == 92
    assert np.all(t.lower_bounds == -3) and np.all(t.upper_bounds == 3)
    assert t.minimize
    # `steps` sets the rollout: 10 straight steps at the paper's heading 30°.
    tr = Neurocontrol(mm, steps=10).trajectories(bias_genome(3.0, 3.0)[None])[0]
    u = np.array([np.cos(np.deg2rad(30.0)), np.sin(np.deg2rad(30.0))])
    np.testing.assert_allclose(tr, 200.0 + np.outer(np.arange(11) * STEP, u), atol=1e-9)
    # A batch is its rows: each row alone gives the same results.
    g = np.random.default_rng(8).uniform(-3, 3, (3, 92))
    r = t.evaluate(g)
    assert r.valid.dtype == bool and r.valid.all() and r.exits.dtype == np.int64
    for i in range(3):
        one = t.evaluate(g[i : i + 1])
        for k in ("objective", "measures", "exits", "escaped"):
            np.testing.assert_array_equal(getattr(one, k)[0], getattr(r, k)[i], err_msg=k)
    np.testing.assert_array_equal(t.trajectories(g)[1], t.trajectories(g[1:2])[0])
    assert "Neurocontrol" in repr(t)
    empty = t.evaluate(np.zeros((0, 92)))
    assert len(empty) == 0 and empty.exits.shape == (0, 3)
    assert t.trajectories(np.zeros((0, 92))).shape == (0, 1001, 2)


def test_zero_genome_stands_still(mm):
    t = Neurocontrol(mm)
    r = t.evaluate(np.zeros((1, 92)))
    assert r.objective[0] == 0.0
    np.testing.assert_array_equal(r.measures[0], [0.5, 0.5])
    np.testing.assert_array_equal(r.exits[0], [0, 0, 0])
    assert not r.escaped[0]
    tr = t.trajectories(np.zeros((1, 92)))[0]
    assert np.all(tr == [200.0, 200.0])


@pytest.mark.parametrize(
    "heading, ring_face",
    # 30°, 150°, 270° pass ring 1 through exits 2, 3, 1 and meet ring 2's
    # inner face (96.1 - 2); 90°, 210°, 330° meet ring 1's (51.8 - 2).
    [(30, 94.1), (90, 49.8), (150, 94.1), (210, 49.8), (270, 94.1), (330, 49.8)],
)
def test_equal_biases_drive_straight_until_the_wall(mm, heading, ring_face):
    t = Neurocontrol(mm, heading_deg=heading, steps=200)
    g = bias_genome(3.0, 3.0)
    tr = t.trajectories(g[None])[0]
    r = t.evaluate(g[None])
    u = np.array([np.cos(np.deg2rad(heading)), np.sin(np.deg2rad(heading))])
    # Expected stop by hand: the last multiple of the step whose disc is free.
    k = np.arange(0, 200)
    cand = np.array([200.0, 200.0]) + np.outer(k * STEP, u)
    first_hit = int(np.argmax(mm.discs_hit(cand, 4.0)))
    assert first_hit > 0
    stop = cand[first_hit - 1]
    np.testing.assert_allclose(tr[-1], stop, atol=1e-9)
    # It got there in a straight line and stayed.
    np.testing.assert_allclose(tr[first_hit - 1:], np.broadcast_to(stop, tr[first_hit - 1:].shape), atol=1e-9)
    d = np.linalg.norm(tr[-1] - 200.0)
    assert ring_face - 4.0 - STEP - 0.25 < d <= ring_face - 4.0
    np.testing.assert_allclose(r.objective[0], d, atol=1e-9)
    np.testing.assert_allclose(r.measures[0], tr[-1] / 400.0)
    ex = r.exits[0]
    if ring_face > 90:  # left ring 1
        assert ex[0] == {30: 2, 150: 3, 270: 1}[heading] and ex[1] == 0
    else:
        assert ex[0] == 0


def test_world_border_stops_the_robot():
    open_maze = udqd.Maze((100.0, 100.0), (50.0, 50.0), [])
    t = Neurocontrol(open_maze, heading_deg=0.0, steps=100)
    tr = t.trajectories(bias_genome(3.0, 3.0)[None])[0]
    k = int(np.floor((96.0 - 50.0) / STEP))
    np.testing.assert_allclose(tr[-1], [50.0 + k * STEP, 50.0], atol=1e-9)
    r = t.evaluate(bias_genome(3.0, 3.0)[None])
    assert r.exits.shape == (1, 0) and not r.escaped[0]


def test_opposite_biases_turn_in_place(mm):
    t = Neurocontrol(mm, steps=300)
    for left, right in [(-1.0, 1.0), (2.5, -2.5)]:
        g = bias_genome(left, right)
        r = t.evaluate(g[None])
        assert r.objective[0] == 0.0
        np.testing.assert_array_equal(r.measures[0], [0.5, 0.5])
        assert np.all(t.trajectories(g[None])[0] == [200.0, 200.0])


def test_sensors_by_hand(mm):
    t = Neurocontrol(mm)
    # From the centre with heading 0°: the lasers at -45° and 0° meet ring 1's
    # inner face at 49.8 (its chords are at most 0.2 nearer); the one at +45°
    # leaves through ring 1's exit 2 and meets ring 2's inner face at 94.1.
    s = t.sensors([200.0, 200.0], 0.0)
    assert s.shape == (7,)
    d = (1 - s[:3]) * 100 / 2
    assert np.all((49.6 - 1e-9 <= d[:2]) & (d[:2] <= 49.8 + 1e-9)), d
    assert 93.9 - 1e-9 <= d[2] <= 94.1 + 1e-9, d
    # The laser values are the maze's ray casts, at the right angles.
    pos = np.array([[230.0, 170.0]])
    s = t.sensors(pos, [75.0])[0]
    for k, phi in enumerate((-45.0, 0.0, 45.0)):
        d = mm.raycast(pos, np.deg2rad([75.0 + phi]), 100.0)[0]
        want = -1.0 if not np.isfinite(d) else 1 - 2 * d / 100
        np.testing.assert_allclose(s[k], want, atol=1e-9)
    # Outside ring 3 looking down and away from the rings: nothing in range.
    s = t.sensors([200.0, 390.0], 90.0)
    np.testing.assert_array_equal(s[:3], [-1.0, -1.0, -1.0])
    # Ring 1 ahead at 49.8 but a range of 40: out of range; with 60, in range.
    s = Neurocontrol(mm, laser_range=40.0).sensors([200.0, 200.0], 0.0)
    np.testing.assert_array_equal(s[:2], [-1.0, -1.0])
    s = Neurocontrol(mm, laser_range=60.0).sensors([200.0, 200.0], 0.0)
    assert -1.0 < s[1] == 1 - 2 * mm.raycast([[200.0, 200.0]], [0.0])[0] / 60.0
    # Beacon at (200, 200) seen from (300, 200) lies at 180°; a heading in
    # each quadrant before it puts it in slice 0, 1, 2, 3.
    for k in range(4):
        heading = 180.0 - (k + 0.5) * 90.0
        s = t.sensors([300.0, 200.0], heading)
        want = -np.ones(4)
        want[k] = 1.0
        np.testing.assert_array_equal(s[3:], want)
    # The formula floor(((atan2(hy - y, hx - x) - θ) mod 2π) / (π/2)) at
    # random poses, and a beacon placed elsewhere.
    rng = np.random.default_rng(3)
    tb = Neurocontrol(mm, beacon=(120.0, 310.0))
    p = rng.uniform(10, 390, (200, 2))
    h = rng.uniform(-400, 400, 200)
    rel = (np.arctan2(310.0 - p[:, 1], 120.0 - p[:, 0]) - np.deg2rad(h)) % (2 * np.pi)
    idx = np.floor(rel / (np.pi / 2)).astype(int)
    s = tb.sensors(p, h)
    np.testing.assert_array_equal(np.argmax(s[:, 3:], axis=1), idx)
    assert np.all(np.sum(s[:, 3:] == 1.0, axis=1) == 1) and np.all(np.isin(s[:, 3:], [-1.0, 1.0]))


def one_neuron_genome():
    """Bias -> hidden 2 -> both outputs: the robot drives an arc at constant wheel speeds."""
    g = np.zeros(92)
    g[2 * 8 + 7] = 0.2  # bias -> hidden 2 (row 2 of the 5 x 8 block, column 7)
    g[80 + 0 * 5 + 2] = 0.5  # hidden 2 -> output 0 (left wheel)
    g[80 + 1 * 5 + 2] = 0.3  # hidden 2 -> output 1 (right wheel)
    return g


def test_weight_order_one_hidden_neuron(mm):
    steps = 15
    t = Neurocontrol(mm, heading_deg=30.0, steps=steps)
    g = one_neuron_genome()
    tr = t.trajectories(g[None])[0]
    h = np.tanh(5 * 0.2)
    dl, dr = 2 * np.tanh(5 * 0.5 * h), 2 * np.tanh(5 * 0.3 * h)
    x, y, th = 200.0, 200.0, np.deg2rad(30.0)
    want = [(x, y)]
    for _ in range(steps):
        x, y, th = arc(x, y, th, dl, dr)
        want.append((x, y))
    np.testing.assert_allclose(tr, want, atol=1e-9)
    r = t.evaluate(g[None])
    np.testing.assert_allclose(r.objective[0], np.sum(np.linalg.norm(np.diff(want, axis=0), axis=1)), atol=1e-9)

    # Weights off that route change nothing: the other hidden neurons' inputs
    # (their outputs are not wired), the other hidden rows of context ->
    # hidden, and everything of the context layer (context -> hidden 2 is 0).
    rng = np.random.default_rng(0)
    off = [j * 8 + i for j in (0, 1, 3, 4) for i in range(8)]
    off += [40 + j * 5 + k for j in (0, 1, 3, 4) for k in range(5)]
    off += list(range(65, 80))
    g2 = g.copy()
    g2[off] = rng.uniform(-3, 3, len(off))
    np.testing.assert_array_equal(t.trajectories(g2[None])[0], tr)
    # ... and weights on it do.
    for i in (2 * 8 + 7, 82, 87, 2 * 8 + 1, 40 + 2 * 5 + 3):
        g3 = g2.copy()
        g3[i] += 0.1
        if i == 40 + 2 * 5 + 3:  # context 3 -> hidden 2 needs a live context 3
            assert np.any(g3[65:80] != 0)
        assert not np.array_equal(t.trajectories(g3[None])[0], tr), i


def by_hand_rollout(maze, heading_deg, dl, dr, steps, radius=4.0):
    """Constant wheel displacements, arc by arc; a move whose disc overlaps a
    wall or leaves the world box [radius, size - radius] restores the whole
    pose (position and heading). Returns the positions and the blocked steps."""
    x, y = maze.start
    th = np.deg2rad(heading_deg)
    w, h = maze.size
    pts, blocked = [(x, y)], 0
    for _ in range(steps):
        nx, ny, nth = arc(x, y, th, dl, dr)
        if (nx, ny) == (x, y):  # turning in place
            th = nth
        elif not (radius <= nx <= w - radius and radius <= ny <= h - radius) or maze.discs_hit([[nx, ny]], radius)[0]:
            blocked += 1
        else:
            x, y, th = nx, ny, nth
        pts.append((x, y))
    return np.array(pts), blocked


@pytest.mark.parametrize("heading", [30.0, 150.0, 270.0])
def test_bias_only_trajectories_by_hand(mm, heading):
    """Bias-only genomes: the hidden layer stays at 0, so the wheels turn by
    2·tanh(5·b) every step; 300 steps against the arc-by-arc computation."""
    biases = [(3.0, 3.0), (0.3, 0.2), (-0.1, 0.25), (1.0, -0.05), (0.06, 0.05), (-0.2, -0.3), (0.4, -0.4)]
    g = np.array([bias_genome(bl, br) for bl, br in biases])
    open_box = udqd.Maze((120.0, 90.0), (60.0, 45.0), [])
    total_blocked = 0
    for maze in (mm, open_box):
        t = Neurocontrol(maze, heading_deg=heading, steps=300)
        tr = t.trajectories(g)
        r = t.evaluate(g)
        for i, (bl, br) in enumerate(biases):
            want, blocked = by_hand_rollout(maze, heading, 2 * np.tanh(5 * bl), 2 * np.tanh(5 * br), 300)
            total_blocked += blocked
            np.testing.assert_allclose(tr[i], want, rtol=0, atol=1e-9, err_msg=f"{biases[i]} in {maze!r}")
            np.testing.assert_allclose(r.objective[i], np.linalg.norm(np.diff(want, axis=0), axis=1).sum(), atol=1e-8)
    assert total_blocked > 300  # walls and the box do stop the robots


def test_elman_context_hidden_output_by_hand(mm):
    """bias -> hidden 0 -> context 0 (with its self loop and bias) -> hidden 1
    -> both outputs: equal wheels, so the robot drives straight and each
    step's displacement is 2·y."""
    b_h, w_hc, w_cc, b_c, w_ch, w_ho, b_o = 0.3, 0.8, 0.5, -0.1, 0.6, 0.4, 0.1
    g = np.zeros(92)
    g[0 * 8 + 7] = b_h  # bias -> hidden 0
    g[65 + 0] = w_hc  # hidden 0 -> context 0
    g[70 + 0] = w_cc  # context 0 -> itself
    g[75 + 0] = b_c  # bias -> context 0
    g[40 + 1 * 5 + 0] = w_ch  # context 0 -> hidden 1
    g[80 + 0 * 5 + 1] = g[80 + 1 * 5 + 1] = w_ho  # hidden 1 -> outputs 0, 1
    g[90] = g[91] = b_o
    t = Neurocontrol(mm, heading_deg=30.0, steps=6)
    tr = t.trajectories(g[None])[0]
    step = np.linalg.norm(np.diff(tr, axis=0), axis=1)
    act = lambda a: np.tanh(5.0 * a)  # noqa: E731
    # Step 1: the context is 0, so hidden 1 is 0 and y = act(b_o).
    assert step[0] == pytest.approx(2 * act(b_o), abs=1e-12)
    # Step 2 by hand: the context after step 1 is built from step 1's hidden
    # state, c = act(w_hc·act(b_h) + w_cc·0 + b_c) = tanh(5·(0.8·tanh(1.5) - 0.1));
    # hidden 1 = act(w_ch·c); y = act(w_ho·hidden 1 + b_o).
    c = np.tanh(5 * (0.8 * np.tanh(1.5) - 0.1))
    y2 = np.tanh(5 * (0.4 * np.tanh(5 * 0.6 * c) + 0.1))
    assert step[1] == pytest.approx(2 * y2, abs=1e-12)
    # And on: the recursion for the other steps.
    for k in range(2, 6):
        c = act(w_hc * act(b_h) + w_cc * c + b_c)
        assert step[k] == pytest.approx(2 * act(w_ho * act(w_ch * c) + b_o), abs=1e-12), k
    u = np.array([np.cos(np.deg2rad(30.0)), np.sin(np.deg2rad(30.0))])
    np.testing.assert_allclose(tr - tr[0], np.outer(np.cumsum(np.r_[0, step]), u), atol=1e-12)


def test_front_laser_feeds_the_wheels_every_step(mm):
    """front laser -> hidden 0 -> both wheels: the robot drives straight at
    0° towards ring 1, faster as the wall nears; the laser is read at the
    pose of every step (by hand: the maze's ray cast)."""
    w_in, w_ho, b_o = 0.5, 0.4, 0.1
    g = np.zeros(92)
    g[0 * 8 + 1] = w_in  # input 1 (the laser at 0°) -> hidden 0
    g[80 + 0] = g[80 + 5] = w_ho  # hidden 0 -> outputs 0, 1
    g[90] = g[91] = b_o
    steps = 60
    t = Neurocontrol(mm, heading_deg=0.0, steps=steps)
    tr = t.trajectories(g[None])[0]
    x, y = 200.0, 200.0
    want, speeds = [(x, y)], []
    for _ in range(steps):
        d = mm.raycast([[x, y]], [0.0], 100.0)[0]
        s1 = 1 - 2 * d / 100 if np.isfinite(d) else -1.0
        dx = 2 * np.tanh(5 * (w_ho * np.tanh(5 * w_in * s1) + b_o))
        speeds.append(dx)
        if not mm.discs_hit([[x + dx, y]], 4.0)[0]:
            x += dx
        want.append((x, y))
    np.testing.assert_allclose(tr, want, rtol=0, atol=1e-9)
    moved = np.diff(np.array(want)[:, 0]) > 0
    assert moved[:10].all() and not moved[-10:].any()  # drove, then met the wall
    assert speeds[int(np.argmin(moved)) - 1] > speeds[0] + 0.5  # faster as the wall nears


def test_threads_do_not_change_results(mm):
    t = Neurocontrol(mm, steps=400)
    rng = np.random.default_rng(1)
    g = np.vstack([rng.uniform(-3, 3, (24, 92)), rng.uniform(-0.3, 0.3, (24, 92))])
    before = udqd.num_threads()
    try:
        udqd.set_num_threads(1)
        r1, t1 = t.evaluate(g), t.trajectories(g)
        udqd.set_num_threads(2)
        r2, t2 = t.evaluate(g), t.trajectories(g)
    finally:
        udqd.set_num_threads(0)
    assert udqd.num_threads() == before
    for a, b in [(r1.objective, r2.objective), (r1.measures, r2.measures), (r1.exits, r2.exits),
                 (r1.escaped, r2.escaped), (t1, t2)]:
        np.testing.assert_array_equal(a, b)


def test_results_agree_with_trajectories(mm):
    t = Neurocontrol(mm, heading_deg=270.0)
    rng = np.random.default_rng(2)
    g = np.vstack([rng.uniform(-3, 3, (30, 92)), rng.uniform(-0.3, 0.3, (30, 92))])
    r, tr = t.evaluate(g), t.trajectories(g)
    assert np.all(tr[:, 0] == [200.0, 200.0])
    np.testing.assert_allclose(r.objective, np.linalg.norm(np.diff(tr, axis=1), axis=2).sum(1), atol=1e-9)
    np.testing.assert_array_equal(r.measures, np.clip(tr[:, -1] / 400.0, 0, 1))
    ex, esc = mm.exits_batch(tr)
    np.testing.assert_array_equal(r.exits, ex)
    np.testing.assert_array_equal(r.escaped, esc)
    # The disc never overlaps a wall and stays in the world.
    pts = tr.reshape(-1, 2)
    assert not mm.discs_hit(pts, 4.0 - 1e-9).any()
    assert pts.min() >= 4.0 and pts.max() <= 396.0
    # Random genomes do move.
    assert (r.objective > 0).mean() > 0.5


def test_bad_inputs(mm):
    t = Neurocontrol(mm, steps=10)
    with pytest.raises(ValueError, match="92"):
        t.evaluate(np.zeros((2, 91)))
    with pytest.raises(ValueError, match="92"):
        t.trajectories(np.zeros((2, 93)))
    bad = np.zeros((2, 92))
    bad[1, 5] = np.nan
    with pytest.raises(ValueError, match="finite"):
        t.evaluate(bad)
    bad[1, 5] = np.inf
    with pytest.raises(ValueError, match="finite"):
        t.trajectories(bad)
    with pytest.raises(ValueError, match="shape"):
        t.evaluate(np.zeros(92))
    with pytest.raises(TypeError):
        t.evaluate([["a"] * 92])
    with pytest.raises(ValueError):
        t.sensors([[1.0, 2.0]], [0.0, 1.0])
    with pytest.raises(ValueError, match="finite"):
        t.sensors([[np.nan, 2.0]], [0.0])
    with pytest.raises(ValueError):
        Neurocontrol(mm, steps=-1)
    with pytest.raises(TypeError):
        Neurocontrol(mm, steps=2.5)
    with pytest.raises(ValueError):
        Neurocontrol(mm, heading_deg=np.nan)
    with pytest.raises(ValueError):
        Neurocontrol(mm, radius=0.0)
    with pytest.raises(ValueError):
        Neurocontrol(mm, laser_angles_deg=(0.0, 1.0))
    with pytest.raises(TypeError):
        Neurocontrol(maze="multimodal")
    with pytest.raises(ValueError, match="steps"):
        Neurocontrol(mm, steps=10_000_000)
    with pytest.raises(ValueError, match="smaller batches"):
        Neurocontrol(mm, steps=1_000_000).trajectories(np.zeros((200, 92)))
    # The Rust layer checks too.
    with pytest.raises(ValueError, match="92"):
        t._task.evaluate(np.zeros((1, 91)))
    with pytest.raises(ValueError, match="finite"):
        t._task.evaluate(np.full((1, 92), np.inf))


def test_plot_draws_trajectories(mm):
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    import udqd.plot

    t = Neurocontrol(mm, steps=200)
    g = np.random.default_rng(4).uniform(-3, 3, (5, 92))
    ax = udqd.plot.maze(mm, paths=t.trajectories(g))
    lcs = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(lcs) == 1
    segs = lcs[0].get_segments()
    assert len(segs) == 5
    for seg, tr in zip(segs, t.trajectories(g)):
        np.testing.assert_array_equal(seg, tr)
    plt.close(ax.figure)
