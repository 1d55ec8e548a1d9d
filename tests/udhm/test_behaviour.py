"""The selection model on behaviour descriptors, and the
weight-free feasibility rule (docs/design.md §8)."""

import numpy as np
import pytest

import udqd
from udqd import variants
from udqd.archives import GridArchive
from udqd.tasks import FunctionTask
from udqd.tasks.base import DESCRIPTOR_FIELD, descriptor_dim
from udqd.udhm import DRIFT_RESOLUTION, Decision, feasibility_objective, lexicographic_objective, penalized_objective

K = 32


def _genome(nodes):
    """PathPlanning genome [x1..x7, y1..y7] of the given offsets from the start."""
    nodes = np.asarray(nodes, float)
    return np.concatenate([nodes[:, 0], nodes[:, 1]])[None]


def _resample_reference(points, k):
    """Independent reference: numpy interpolation along the cumulative arc length."""
    p = np.asarray(points, float)
    seg = np.hypot(*np.diff(p, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] == 0:
        return np.repeat(p[:1], k, axis=0)
    keep = np.concatenate([[True], seg > 0])  # np.interp needs increasing x
    t = np.linspace(0, s[-1], k)
    return np.column_stack([np.interp(t, s[keep], p[keep, 0]), np.interp(t, s[keep], p[keep, 1])])


# -- descriptors -------------------------------------------------------------


def test_straight_path_descriptor_is_evenly_spaced_points():
    t = udqd.tasks.PathPlanning()
    # Seven nodes on the way from the start (200, 200) to (200, 138): straight up, in ring 1.
    nodes = [(0.0, -62.0 * (i + 1) / 7) for i in range(7)]
    d = t.evaluate_descriptors(_genome(nodes)).extras[DESCRIPTOR_FIELD]
    assert d.shape == (1, 2 * K) == (1, t.descriptor_dim)
    pts = d[0].reshape(K, 2) * 400.0
    np.testing.assert_allclose(pts[:, 0], 200.0, atol=1e-9)
    np.testing.assert_allclose(pts[:, 1], 200.0 - 62.0 * np.arange(K) / (K - 1), atol=1e-9)


def test_l_shaped_path_descriptor_turns_at_equal_arc_length():
    t = udqd.tasks.PathPlanning()
    # 31 units right in 3 nodes, then 31 units down in 4: total 62 = 31 steps of 2 units.
    nodes = [(31.0 * (i + 1) / 3, 0.0) for i in range(3)] + [(31.0, 31.0 * (i + 1) / 4) for i in range(4)]
    pts = t.evaluate_descriptors(_genome(nodes)).extras[DESCRIPTOR_FIELD][0].reshape(K, 2) * 400.0
    s = 2.0 * np.arange(K)  # arc length of each point
    want = np.where(s[:, None] <= 31.0, np.column_stack([s, 0 * s]), np.column_stack([31.0 + 0 * s, s - 31.0]))
    np.testing.assert_allclose(pts, want + 200.0, atol=1e-9)
    assert np.allclose(pts[15], [230.0, 200.0]) and np.allclose(pts[16], [231.0, 201.0])


def test_zero_length_path_descriptor_is_the_start_repeated():
    t = udqd.tasks.PathPlanning()
    res = t.evaluate_descriptors(np.zeros((2, 14)))
    np.testing.assert_array_equal(res.extras[DESCRIPTOR_FIELD], np.full((2, 2 * K), 0.5))
    # Nodes that go out and come back to the same point: a path of length 0 between repeats.
    nodes = [(0.0, 0.0)] * 3 + [(10.0, 0.0)] * 4
    pts = t.evaluate_descriptors(_genome(nodes)).extras[DESCRIPTOR_FIELD][0].reshape(K, 2) * 400.0
    np.testing.assert_allclose(pts[:, 0], 200.0 + 10.0 * np.arange(K) / (K - 1), atol=1e-9)


def test_descriptors_come_with_the_plain_evaluation():
    rng = np.random.default_rng(0)
    for t, x in ((udqd.tasks.PathPlanning(), rng.normal(0, 40, (25, 14))),
                 (udqd.tasks.Neurocontrol(heading_deg=150.0, steps=300, descriptor="arc"),
                  rng.uniform(-1, 1, (10, 92)))):
        plain, desc = t.evaluate(x), t.evaluate_descriptors(x)
        np.testing.assert_array_equal(plain.objective, desc.objective)
        np.testing.assert_array_equal(plain.measures, desc.measures)
        np.testing.assert_array_equal(plain.valid, desc.valid)
        np.testing.assert_array_equal(plain.exits, desc.exits)
        assert set(desc.extras) == set(plain.extras) | {DESCRIPTOR_FIELD}  # only when asked
        traj = t.trajectories(x)
        for i in range(len(x)):
            np.testing.assert_allclose(desc.extras[DESCRIPTOR_FIELD][i].reshape(K, 2),
                                       _resample_reference(traj[i], K) / 400.0, atol=1e-9)


def _multiscale_reference(points, k, world=400.0):
    """Independent reference: (p(s) - p(0)) / s by numpy interpolation at
    geometric arc lengths from world/200 to 5 worlds (the end beyond the path)."""
    p = np.asarray(points, float)
    seg = np.hypot(*np.diff(p, axis=0).T)
    c = np.concatenate([[0.0], np.cumsum(seg)])
    keep = np.concatenate([[True], seg > 0])
    s = world / 200.0 * (1000.0 ** (np.arange(k) / (k - 1)))
    q = np.minimum(s, c[-1])
    at = np.column_stack([np.interp(q, c[keep], p[keep, 0]), np.interp(q, c[keep], p[keep, 1])])
    return (at - p[0]) / s[:, None]


def test_multiscale_descriptor_of_hand_checked_paths():
    t = udqd.tasks.PathPlanning(descriptor="multiscale")
    s = 2.0 * 1000.0 ** (np.arange(K) / (K - 1))  # 2 ... 2000 units
    # Straight up for 62 units: (0, -1) while s <= 62, then the end over s.
    nodes = [(0.0, -62.0 * (i + 1) / 7) for i in range(7)]
    pts = t.evaluate_descriptors(_genome(nodes)).extras[DESCRIPTOR_FIELD][0].reshape(K, 2)
    np.testing.assert_allclose(pts[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(pts[:, 1], -np.minimum(s, 62.0) / s, atol=1e-12)
    assert np.all(np.abs(pts) <= 1.0 + 1e-12)
    # A path of length 0 stays at the start: every point is 0.
    np.testing.assert_array_equal(t.evaluate_descriptors(np.zeros((1, 14))).extras[DESCRIPTOR_FIELD], 0.0)


def test_multiscale_descriptors_match_their_trajectories_and_the_plain_evaluation():
    rng = np.random.default_rng(1)
    for t, x in ((udqd.tasks.PathPlanning(descriptor="multiscale"), rng.normal(0, 40, (25, 14))),
                 (udqd.tasks.Neurocontrol(heading_deg=150.0, steps=300, descriptor="multiscale"),
                  rng.uniform(-1, 1, (10, 92)))):
        plain, desc = t.evaluate(x), t.evaluate_descriptors(x)
        np.testing.assert_array_equal(plain.objective, desc.objective)
        np.testing.assert_array_equal(plain.exits, desc.exits)
        traj = t.trajectories(x)
        for i in range(len(x)):
            np.testing.assert_allclose(desc.extras[DESCRIPTOR_FIELD][i].reshape(K, 2),
                                       _multiscale_reference(traj[i], K), atol=1e-9)


def test_descriptor_kind_is_checked_and_always_part_of_the_spec(tmp_path):
    from udqd.tasks import registry

    assert udqd.tasks.PathPlanning().descriptor_kind == "arc"
    assert udqd.tasks.Neurocontrol().descriptor_kind == "multiscale"
    for cls in (udqd.tasks.PathPlanning, udqd.tasks.Neurocontrol):
        with pytest.raises(ValueError, match="descriptor must be one of"):
            cls(descriptor="time")
        for kind in ("arc", "multiscale"):
            spec = cls(descriptor=kind).spec()
            assert spec["descriptor"] == kind
            assert registry.from_spec(spec).descriptor_kind == kind
        # A spec written before the descriptor was saved was made with arc.
        old = {k: v for k, v in cls(descriptor="arc").spec().items() if k != "descriptor"}
        assert registry.from_spec(old).descriptor_kind == "arc"
    # A session saved with the multiscale descriptor comes back with it.
    s = udqd.DesignSession(udqd.tasks.PathPlanning(descriptor="multiscale"), seed=0, n_init=100, space="behaviour")
    s.illuminate(5, progress=False)
    s.select(udqd.users.ExitSelector(1)(s.archive), variant="combined")
    s.save(tmp_path)
    back = udqd.DesignSession.load(tmp_path)
    assert back.task.descriptor_kind == "multiscale"
    x = back.archive.data("dict")["solution"]
    np.testing.assert_array_equal(back.describe(x), s.task.descriptor(x))


def test_task_protocol_descriptor_is_optional():
    plain = FunctionTask(lambda x: (np.sum(x**2, 1), (x[:, :2] + 1) / 2), 3, -1, 1)
    assert descriptor_dim(plain) is None
    with pytest.raises(ValueError, match="declares no behaviour descriptor"):
        udqd.DesignSession(plain, space="behaviour")
    with pytest.raises(ValueError, match="space must be one of"):
        udqd.DesignSession(plain, space="phenotype")
    described = FunctionTask(lambda x: (np.sum(x**2, 1), (x[:, :2] + 1) / 2), 3, -1, 1,
                             descriptor=lambda x: np.abs(x))
    assert descriptor_dim(described) == 3
    x = np.array([[0.5, -0.25, 1.0]])
    np.testing.assert_array_equal(described.evaluate_descriptors(x).extras[DESCRIPTOR_FIELD], np.abs(x))
    with pytest.raises(TypeError, match="callable"):
        FunctionTask(lambda x: x, 3, -1, 1, descriptor=3)


# -- behaviour-space sessions --------------------------------------------------


def _left(archive):
    return archive.data("dict", fields="measures")[:, 0] < 0.5


def _session(**kw):
    task = FunctionTask(lambda x: (np.sum(x**2, 1) + 1.0, (x[:, :2] + 1) / 2), 4, -1, 1,
                        descriptor=lambda x: np.column_stack([x[:, :2] ** 3, np.sin(3 * x[:, 2:])]))
    s = udqd.DesignSession(task, seed=1, dims=(8, 8), n_init=120, **kw)
    s.illuminate(15, progress=False)
    return s


def test_behaviour_decision_is_fit_on_descriptors_and_round_trips(tmp_path):
    s = _session(space="behaviour")
    dec = s.select(_left(s.archive), variant="udhm")
    assert dec.space == "behaviour" and dec.model.dim == 4
    d = s.archive.data("dict")
    np.testing.assert_allclose(d[DESCRIPTOR_FIELD], s.task.evaluate_descriptors(d["solution"]).extras[DESCRIPTOR_FIELD])
    assert s.map_elites.descriptors  # the steering decision needs every child's descriptor
    s.illuminate(5, progress=False)
    d = s.archive.data("dict")
    assert not np.isnan(d[DESCRIPTOR_FIELD]).any()
    pen = d["raw_objective"] * (1 + s.penalty_weight * dec.drift(d["solution"], descriptors=d[DESCRIPTOR_FIELD]))
    np.testing.assert_allclose(d["objective"], pen, rtol=1e-12)
    s.save(tmp_path)
    back = udqd.DesignSession.load(tmp_path, task=s.task)
    assert back.space == "behaviour" and back.map_elites.descriptors
    b = back.decisions[0]
    assert (b.space, b.variant) == ("behaviour", "udhm")
    np.testing.assert_array_equal(b.descriptors, dec.descriptors)
    np.testing.assert_array_equal(b.drift(d["solution"], descriptors=d[DESCRIPTOR_FIELD]),
                                  dec.drift(d["solution"], descriptors=d[DESCRIPTOR_FIELD]))
    # Without descriptors the loaded decision describes the genomes through its session's task.
    np.testing.assert_allclose(b.drift(d["solution"]), dec.drift(d["solution"], descriptors=d[DESCRIPTOR_FIELD]))
    assert list(back.decision_table()["space"]) == ["behaviour"]
    back.illuminate(3, progress=False)  # and goes on


def test_chained_decisions_may_mix_spaces_and_retraction_stops_describing():
    s = _session()
    assert s.space == "genome" and DESCRIPTOR_FIELD not in s.archive.extra_fields
    g = s.select(_left(s.archive), variant="udhm")
    assert not s.map_elites.descriptors
    b = s.select(~_left(s.archive), variant="udhm", space="behaviour")
    assert (g.space, b.space) == ("genome", "behaviour") and s.map_elites.descriptors
    s.illuminate(4, progress=False)
    d = s.archive.data("dict")
    p = s.penalty_weight * (g.drift(d["solution"]) + b.drift(d["solution"], descriptors=d[DESCRIPTOR_FIELD]))
    np.testing.assert_allclose(d["penalty"], p, rtol=1e-12)
    s.retract(b)
    assert not s.map_elites.descriptors
    d = s.archive.data("dict")
    np.testing.assert_allclose(d["penalty"], s.penalty_weight * g.drift(d["solution"]), rtol=1e-12)
    with pytest.raises(ValueError, match="pass descriptors"):
        Decision.from_arrays(b.to_arrays()).drift(d["solution"])  # no session, no describe


# -- the weight-free rule --------------------------------------------------------


def test_feasibility_objective_orders_hand_made_cells():
    f = np.array([10.0, 3.0, 500.0, 1.0, 1.0])
    feasible = np.array([True, True, True, False, False])
    violation = np.array([0.0, 0.0, 0.0, 0.3, 0.1])
    lo = feasibility_objective(f, feasible, violation, minimize=True)
    # Minimised: feasible by raw objective (3 < 10 < 500), then infeasible by violation (0.1 < 0.3).
    assert list(np.argsort(lo)) == [1, 0, 2, 4, 3]
    assert lo[:3].max() < lo[3:].min()
    hi = feasibility_objective(f, feasible, violation, minimize=False)
    # Maximised: feasible by raw objective (500 > 10 > 3), then infeasible by violation.
    assert list(np.argsort(-hi)) == [2, 0, 1, 4, 3]
    assert hi[:3].min() > hi[3:].max()
    # Ties stay ties; nearby objectives stay ordered at the maze tasks' scale.
    t = feasibility_objective(np.array([3677.0, 3677.0, 3677.0 + 1e-9, -2.0, -1.0]), np.ones(5, bool), np.zeros(5))
    assert t[0] == t[1] < t[2] and t[3] < t[4] < t[0]


@pytest.mark.parametrize("minimize", [True, False])
def test_feasible_elite_wins_its_cell_in_the_archive(minimize):
    a = GridArchive(2, dims=(2, 2), ranges=((0, 1), (0, 1)), minimize=minimize)
    same_cell = np.array([[0.2, 0.2]] * 3)
    good = 1.0 if minimize else 100.0  # the better raw objective in this direction
    worse = 100.0 if minimize else 1.0
    # An infeasible elite with the better raw objective is beaten by a feasible worse one...
    key = feasibility_objective([good, worse], [False, True], [0.2, 0.0], minimize=minimize)
    a.add(np.zeros((2, 2)) + [[0, 0], [1, 1]], key, same_cell[:2])
    assert a.data("dict")["solution"].tolist() == [[1.0, 1.0]]
    # ...and a feasible better one beats that.
    a.add([[2.0, 2.0]], feasibility_objective([good], [True], [0.0], minimize=minimize), same_cell[:1])
    assert a.data("dict")["solution"].tolist() == [[2.0, 2.0]]


def test_weight_free_variants_are_registered_for_every_front_end(capsys):
    assert {"feasibility", "combined-feasibility"} <= set(variants.names())
    assert variants.get("combined-feasibility").seeds and variants.get("feasibility").rule == "feasibility"
    from udqd.cli import main

    with pytest.raises(SystemExit):
        main(["select", "--help"])
    out = capsys.readouterr().out  # the CLI's --variant choices
    assert "combined-feasibility" in out and "combined-strict" in out and "combined-gated" in out


def test_chained_weight_free_decisions_use_the_worst_drift_and_retract():
    s = _session()
    d1 = s.select(_left(s.archive), variant="feasibility")
    d2 = s.select(s.archive.data("dict", fields="measures")[:, 1] < 0.5, variant="feasibility", space="behaviour")
    s.illuminate(4, progress=False)
    d = s.archive.data("dict")
    r1 = d1.drift(d["solution"])
    r2 = d2.drift(d["solution"], descriptors=d[DESCRIPTOR_FIELD])
    worst = np.maximum(r1, r2)
    violation = np.maximum(0, r1 - 0.5) + np.maximum(0, r2 - 0.5)
    np.testing.assert_array_equal(d["objective"], feasibility_objective(d["raw_objective"], worst < 0.5, violation))
    np.testing.assert_array_equal(d["penalty"], violation)
    # The archive keeps the raw objective for the maps.
    np.testing.assert_allclose(d["raw_objective"], np.sum(d["solution"] ** 2, 1) + 1.0)
    s.retract(d2)
    d = s.archive.data("dict")
    r1 = d1.drift(d["solution"])
    np.testing.assert_array_equal(d["objective"], feasibility_objective(d["raw_objective"], r1 < 0.5,
                                                                        np.maximum(0, r1 - 0.5)))
    s.retract(d1)
    d = s.archive.data("dict")
    np.testing.assert_array_equal(d["objective"], d["raw_objective"])  # re-scored: no decision left


def test_weighted_and_weight_free_decisions_compose():
    s = _session()
    w = s.select(_left(s.archive), variant="udhm")
    f = s.select(~_left(s.archive), variant="feasibility")
    d = s.archive.data("dict")
    x = d["solution"]
    weighted = d["raw_objective"] * (1 + w.penalty_weight * w.drift(x))
    obj, pen = penalized_objective(d["raw_objective"], x, [w, f])
    df = f.drift(x)
    np.testing.assert_array_equal(obj, feasibility_objective(weighted, df < 0.5, np.maximum(0, df - 0.5)))
    np.testing.assert_array_equal(d["objective"], obj)


# -- the drift-first (lexicographic) rule ----------------------------------------


def test_lexicographic_objective_orders_hand_made_cells():
    f = np.array([10.0, 3.0, 500.0, 1.0, 1e300, -7.0])
    d = np.array([0.2, 0.2, 0.0, 0.9, 0.2, 0.2])
    lo = lexicographic_objective(f, d, minimize=True)
    # Minimised: the lower drift first (0 < 0.2 < 0.9) whatever the objective;
    # equal drifts by raw objective (-7 < 3 < 10 < 1e300).
    assert list(np.argsort(lo)) == [2, 5, 1, 0, 4, 3]
    hi = lexicographic_objective(f, d, minimize=False)
    # Maximised: the lower drift first as well; equal drifts by the larger objective.
    assert list(np.argsort(-hi)) == [2, 4, 0, 1, 5, 3]
    # Drifts one resolution step apart are ordered whatever the objective; a
    # tie stays a tie (the incumbent keeps its cell).
    step = np.array([0.5, 0.5 + DRIFT_RESOLUTION])
    assert lexicographic_objective(np.array([1e300, -1e300]), step)[0] < lexicographic_objective(np.array([1e300, -1e300]), step)[1]
    t = lexicographic_objective(np.array([3677.0, 3677.0, 3677.1]), np.array([0.3, 0.3, 0.3]))
    assert t[0] == t[1] < t[2]
    with pytest.raises(ValueError, match="drift must have shape"):
        lexicographic_objective([1.0, 2.0], [0.1])


@pytest.mark.parametrize("minimize", [True, False])
def test_lower_drift_wins_its_cell_under_the_lexicographic_rule(minimize):
    a = GridArchive(2, dims=(2, 2), ranges=((0, 1), (0, 1)), minimize=minimize)
    same_cell = np.array([[0.2, 0.2]] * 2)
    good, worse = (1.0, 100.0) if minimize else (100.0, 1.0)
    # The better objective at the higher drift loses to the worse one nearer the selection.
    a.add(np.array([[0.0, 0.0], [1.0, 1.0]]), lexicographic_objective([good, worse], [0.3, 0.1], minimize=minimize), same_cell)
    assert a.data("dict")["solution"].tolist() == [[1.0, 1.0]]
    # At the same drift the better objective takes the cell.
    a.add([[2.0, 2.0]], lexicographic_objective([good], [0.1], minimize=minimize), same_cell[:1])
    assert a.data("dict")["solution"].tolist() == [[2.0, 2.0]]


def test_drift_first_variants_chain_by_the_worst_drift_and_retract():
    assert variants.get("combined-drift-first").seeds and variants.get("drift-first").rule == "lexicographic"
    s = _session()
    d1 = s.select(_left(s.archive), variant="drift-first")
    d2 = s.select(s.archive.data("dict", fields="measures")[:, 1] < 0.5, variant="drift-first", space="behaviour")
    s.illuminate(4, progress=False)
    d = s.archive.data("dict")
    worst = np.maximum(d1.drift(d["solution"]), d2.drift(d["solution"], descriptors=d[DESCRIPTOR_FIELD]))
    np.testing.assert_array_equal(d["objective"], lexicographic_objective(d["raw_objective"], worst))
    np.testing.assert_array_equal(d["penalty"], worst)
    s.retract(d2)
    d = s.archive.data("dict")
    np.testing.assert_array_equal(d["objective"], lexicographic_objective(d["raw_objective"], d1.drift(d["solution"])))
    # With a weighted decision in the chain, the weighted objective breaks the ties.
    w = s.select(~_left(s.archive), variant="udhm")
    x = d["solution"]
    obj, pen = penalized_objective(d["raw_objective"], x, [d1, w])
    weighted = d["raw_objective"] * (1 + w.penalty_weight * w.drift(x))
    np.testing.assert_array_equal(obj, lexicographic_objective(weighted, d1.drift(x)))
    s.retract(d1)
    s.retract(w)
    d = s.archive.data("dict")
    np.testing.assert_array_equal(d["objective"], d["raw_objective"])


def test_gated_decision_keeps_far_candidates_out_even_of_empty_cells():
    s = _session()
    dec = s.select(_left(s.archive), variant="combined-strict")
    assert dec.gate and dec.seeds and dec.rule == "feasibility"
    # Hand-made candidates: copies of a selected and of a deselected elite;
    # seeding emptied the deselected one's cell (its measures are its genes).
    sel = dec.genomes[dec.selected][0]
    far = dec.genomes[~dec.selected][0]
    assert dec.drift(far[None])[0] >= 0.5 > dec.drift(sel[None])[0]
    before = len(s.archive)
    me = s.map_elites
    out = me.tell(me.evaluate(np.stack([sel, far])), np.stack([sel, far]))
    assert len(out["status"]) == 1  # the far candidate was not even offered to the archive
    kept = s.archive.data("dict")["solution"]
    assert len(s.archive) <= before + 1
    assert not any(np.array_equal(k, far) for k in kept)
    # Over a run, every elite that entered after the selection is feasible.
    s.illuminate(6, progress=False)
    d = s.archive.data("dict")
    assert (dec.drift(d["solution"]) < 0.5).all()
    np.testing.assert_array_equal(d["objective"], feasibility_objective(d["raw_objective"], np.ones(len(d["objective"]), bool),
                                                                        np.zeros(len(d["objective"]))))
    # Retracted, the gate is gone: far candidates enter again.
    s.retract(dec)
    me.tell(me.evaluate(far[None]), far[None])
    assert any(np.array_equal(k, far) for k in s.archive.data("dict")["solution"])


def test_weighted_gate_keeps_the_paper_penalty_inside():
    s = _session()
    dec = s.select(_left(s.archive), variant="combined-gated")
    assert dec.gate and dec.rule == "weighted"
    s.illuminate(4, progress=False)
    d = s.archive.data("dict")
    r = dec.drift(d["solution"])
    seeds = {tuple(g) for g in dec.genomes[dec.selected]}
    new = np.array([tuple(x) not in seeds for x in d["solution"]])
    assert new.any() and (r[new] < 0.5).all()
    np.testing.assert_allclose(d["objective"], d["raw_objective"] * (1 + dec.penalty_weight * r))
    x = np.stack([dec.genomes[~dec.selected][0], dec.genomes[dec.selected][0]])
    obj, pen, rejected = penalized_objective(np.ones(2), x, [dec], with_rejected=True)
    assert rejected.tolist() == [True, False]
    np.testing.assert_allclose(pen, dec.penalty_weight * dec.drift(x))


def test_planning_session_in_behaviour_space_round_trips(tmp_path):
    s = udqd.DesignSession(udqd.tasks.PathPlanning(), seed=0, n_init=200, space="behaviour")
    s.illuminate(20, progress=False)
    dec = s.select(udqd.users.ExitSelector(1)(s.archive), variant="combined-feasibility")
    s.illuminate(10, progress=False)
    s.save(tmp_path)
    back = udqd.DesignSession.load(tmp_path)  # the task is rebuilt from its spec
    d, b = s.archive.data("dict"), back.archive.data("dict")
    np.testing.assert_array_equal(d[DESCRIPTOR_FIELD], b[DESCRIPTOR_FIELD])
    np.testing.assert_array_equal(back.decisions[0].drift(b["solution"]), dec.drift(d["solution"]))
    m = udqd.metrics.selection_metrics(back.archive, 1, back.decisions[0])
    assert m["drift"] == pytest.approx(float(np.median(dec.drift(d["solution"], descriptors=d[DESCRIPTOR_FIELD]))))


# -- the comparison experiment ---------------------------------------------------


def test_comparison_specs_share_table1s_genome_runs_and_key_the_space():
    from udqd.experiments import behaviour, table1

    runs = behaviour.specs("planning", 2, quick=True)
    assert len(runs) == 2 * 3 * 4 * 12  # replicates x exits x distances x combinations
    t1 = {s.key for s in table1.specs("planning", 2, quick=True, variants=("combined",))}
    genome_weighted = {s.key for s in runs if s.space == "genome" and s.variant == "combined"}
    assert genome_weighted == t1  # the paper's runs keep their keys: one folder shares them
    assert len({s.key for s in runs}) == len(runs)
    beh = next(s for s in runs if s.space == "behaviour")
    assert beh.settings()["space"] == "behaviour" and beh.model_key != next(
        s for s in runs if s.space == "genome" and s.first_key == beh.first_key and s.exit == beh.exit).model_key
    with pytest.raises(ValueError, match="space must be one of"):
        udqd.experiments.RunSpec("planning", 0, 1, "combined", 1, 1, 0.05, 10.0, space="phenotype")


def test_comparison_descriptor_keys_only_the_behaviour_runs():
    from udqd.experiments import behaviour

    arc = behaviour.specs("control", 1, quick=True)
    multi = behaviour.specs("control", 1, quick=True, descriptor="multiscale")
    def genome(runs):
        return {s.key for s in runs if s.space == "genome"}

    assert genome(arc) == genome(multi)  # genome runs are shared
    beh_arc = {s.key for s in arc if s.space == "behaviour"}
    beh_multi = [s for s in multi if s.space == "behaviour"]
    assert beh_arc.isdisjoint({s.key for s in beh_multi})
    assert all(s.settings()["descriptor"] == "multiscale" for s in beh_multi)
    assert "descriptor" not in next(s for s in arc if s.space == "behaviour").settings()  # old keys kept
    s = beh_multi[0]
    assert s.first_key != next(a for a in arc if a.space == "behaviour").first_key  # its state records the task
    with pytest.raises(ValueError, match="for behaviour-space runs"):
        udqd.experiments.RunSpec("control", 0, 1, "combined", 1, 1, 0.01, 200.0, descriptor="multiscale")
    with pytest.raises(ValueError, match="descriptor must be one of"):
        udqd.experiments.RunSpec("control", 0, 1, "combined", 1, 1, 0.01, 200.0, space="behaviour",
                                 descriptor="time")


def test_comparison_summary_and_report_from_hand_made_rows(tmp_path):
    import pandas as pd

    from udqd.experiments import behaviour

    rows = []
    for i, (space, variant) in enumerate(behaviour.COMBINATIONS):
        for rate in (0.01, 0.05):
            for r, correct in enumerate((10.0 * i, 10.0 * i + 2, 10.0 * i + 4)):
                rows.append(dict(task="planning", replicate=r, exit=1, variant=variant, space=space,
                                 generations=1, generations_after=1, mutation_rate=rate, penalty_weight=10.0,
                                 seed=0, exit_rule="crossing", version="t", run_key=f"{i}{rate}{r}",
                                 correct=correct + (rate == 0.05), incorrect=50.0 - 10 * r, drift=0.1,
                                 elites=9, selected=3 + r, seconds=1.0))
    df = pd.DataFrame(rows)
    single = behaviour.summarize(df, "single")
    assert single.loc[("planning", "correct"), "behaviour, weighted"] == 13.0  # median of 11, 13, 15 at 5 %
    paper = behaviour.summarize(df, "paper")
    assert paper.loc[("planning", "correct"), "genome, weight-free"] == 22.5  # mean of 22 (1 %) and 23 (5 %)
    assert paper.loc[("planning", "correct"), "paper combined"] == 72
    # Planning: behaviour within 3 pp of genome (or better) at the stated distance.
    assert single.loc[("planning", "correct"), "genome, weighted"] == 3.0
    assert single.loc[("planning", "correct"), "behaviour, weighted"] >= 3.0 - 3
    written = behaviour.write_report(df, tmp_path)
    md = (tmp_path / "behaviour.md").read_text()
    assert "| correct % | 2.5 | 12.5 | 22.5 | 32.5 | 42.5 | 52.5 | 62.5 | 72.5 | 82.5 | 92.5 | 102.5 | 112.5 | 72 |" in md
    # A report states results, not targets; control is not in these planning rows.
    assert "## Targets" not in md and "Control" not in single.index.get_level_values(0)
    # Incorrect % falls by 10 per extra selected elite: r = -1; the median
    # selection is 4 (selections 3, 4, 5), so "small" is 3 and 4 (40, 50).
    sizes = behaviour.by_selection_size(df)
    assert np.allclose(sizes["r"], -1.0) and set(sizes["runs"]) == {6}
    assert set(sizes["small"]) == {45.0} and set(sizes["large"]) == {30.0}
    assert "| Path planning | behaviour, weight-free | 6 | -1.00 | 45.0 | 30.0 |" in md
    assert {p.name for p in written} == {"behaviour.md", "behaviour.png", "behaviour.svg",
                                         "behaviour-selection.png", "behaviour-selection.svg"}
    # Runs away from the paper's stated distance (5 % in planning): no one-distance table, and it says so.
    other = df[df["mutation_rate"] == 0.01]
    assert behaviour.summarize(other, "single").empty
    behaviour.write_report(other, tmp_path / "other")
    md = (tmp_path / "other" / "behaviour.md").read_text()
    assert "Not in these runs: none ran at the paper's stated distance (Path planning 5 %)." in md
    assert "| correct % | 2.0 | 12.0 | 22.0 | 32.0 | 42.0 | 52.0 | 62.0 | 72.0 | 82.0 | 92.0 | 102.0 | 112.0 | 72 |" in md
    # A subset of the combinations (--variants, --spaces): only their columns, all of their blocks kept.
    sub = df[df["variant"].isin(["combined", "combined-drift-first"]) & (df["space"] == "behaviour")]
    behaviour.write_report(sub, tmp_path / "sub")
    md = (tmp_path / "sub" / "behaviour.md").read_text()
    assert "| | behaviour, weighted | behaviour, drift-first | paper, combined |" in md
    assert "| correct % | 12.5 | 92.5 | 72 |" in md and "lack a combination" not in md


def test_comparison_cli_checks_its_options():
    import argparse

    from udqd.experiments import cli

    p = argparse.ArgumentParser()
    cli.add_parser(p.add_subparsers())
    args = p.parse_args(["experiment", "behaviour", "--quick", "--task", "control", "--distances", "0.01"])
    specs = cli._specs(args)
    assert {s.mutation_rate for s in specs} == {0.01} and len(specs) == 3 * 12  # exits x combinations
    two = cli._specs(p.parse_args(["experiment", "behaviour", "--quick", "--task", "control", "--distances", "0.01",
                                   "--variants", "combined", "combined-drift-first", "--spaces", "behaviour"]))
    assert {(s.space, s.variant) for s in two} == {("behaviour", "combined"), ("behaviour", "combined-drift-first")}
    assert len(two) == 3 * 2
    with pytest.raises(SystemExit):  # argparse names the choices
        p.parse_args(["experiment", "behaviour", "--variants", "udhm"])
    bad = p.parse_args(["experiment", "behaviour", "--distances", "2"])
    with pytest.raises(ValueError, match="fractions"):
        cli._specs(bad)
    one = cli._specs(p.parse_args(["experiment", "behaviour", "--quick", "--distances", "single"]))
    assert {(s.task, s.mutation_rate) for s in one} == {("planning", 0.05), ("control", 0.01)}
    with pytest.raises(ValueError, match="paper, single or fractions"):
        cli._specs(p.parse_args(["experiment", "behaviour", "--distances", "many"]))
    multi = cli._specs(p.parse_args(["experiment", "behaviour", "--quick", "--task", "control",
                                     "--descriptor", "multiscale"]))
    assert {s.descriptor for s in multi if s.space == "behaviour"} == {"multiscale"}
    assert {s.descriptor for s in multi if s.space == "genome"} == {"arc"}


def test_behaviour_steered_generations_describe_each_child_in_its_own_evaluation():
    t = udqd.tasks.PathPlanning()
    s = udqd.DesignSession(t, seed=0, n_init=200)
    s.illuminate(5, progress=False)  # a Rust task: whole generations in Rust
    s.select(udqd.users.ExitSelector(1)(s.archive), variant="udhm", space="behaviour")

    def second_evaluation(x):
        raise AssertionError("a child was evaluated a second time for its descriptor")

    s.describe = second_evaluation
    s.illuminate(5, progress=False)
    d = s.archive.data("dict")
    np.testing.assert_array_equal(d[DESCRIPTOR_FIELD], t.evaluate_descriptors(d["solution"]).extras[DESCRIPTOR_FIELD])


def test_partial_blocks_are_left_out_of_the_comparison():
    import pandas as pd

    from udqd.experiments import behaviour

    rows = [dict(task="control", replicate=r, exit=1, mutation_rate=0.01, space=sp, variant=v)
            for r in (0, 1) for sp, v in behaviour.COMBINATIONS]
    df = pd.DataFrame(rows[:-1])  # replicate 1 lacks one combination
    kept = behaviour.complete_blocks(df)
    assert len(kept) == len(behaviour.COMBINATIONS) and set(kept["replicate"]) == {0}


@pytest.mark.parametrize("name", ["planning", "control"])
def test_behaviour_steered_generations_run_in_rust_with_the_cores_descriptors(name, monkeypatch):
    # While descriptors are asked for, the one-call Rust generation hands the
    # transform each valid child's descriptor, the same numbers the task's
    # own evaluate_descriptors gives for that child.
    kw = {"steps": 150} if name == "control" else {}
    task = udqd.tasks.registry.make(name, **kw)
    seen = []

    def transform(solutions, res):
        seen.append((solutions.copy(), res.extras.pop(DESCRIPTOR_FIELD)))
        return res  # the plain archive keeps no descriptors

    me = udqd.MapElites(task, batch_size=16, n_init=64, seed=3)
    me.run(2)
    me.objective_transform = transform
    me.descriptors = True
    monkeypatch.setattr(me, "_python_step", lambda: pytest.fail("the Python loop ran"))
    me.run(3)
    assert len(seen) == 3
    for x, d in seen:
        assert d.shape == (len(x), descriptor_dim(task))
        want = task.evaluate_descriptors(x).extras[DESCRIPTOR_FIELD]
        np.testing.assert_array_equal(d, want)


def test_generation_rejects_bad_descriptor_points():
    task = udqd.tasks.registry.make("planning")
    lo, hi = np.asarray(task.lower_bounds, float), np.asarray(task.upper_bounds, float)
    with pytest.raises(ValueError, match="points"):
        udqd._core.Generation(task._task, 8, 10, 0.05 * (hi - lo), lo, hi, descriptor_points=1)


def test_a_drift_first_run_records_the_objective_of_its_correct_elites(monkeypatch):
    import udqd.metrics
    from udqd.experiments import behaviour, runs

    spec = behaviour.specs("planning", 1, exits=(1,), combinations=(("behaviour", "combined-drift-first"),),
                           distances=(0.05,), generations=150, generations_after=10)[0]
    state = runs.first_iteration(spec.task, spec.replicate, spec.generations, spec.seed)
    fitted = runs.fit_selection(spec.task, spec.replicate, state, spec.exit, spec.space)
    seen = {}
    real = udqd.metrics.selection_metrics

    def spy(archive, *a, **kw):
        seen["archive"], seen["decision"] = archive, a[1]
        return real(archive, *a, **kw)

    monkeypatch.setattr(udqd.metrics, "selection_metrics", spy)
    row = runs.continue_run(spec, state, fitted)
    d = seen["archive"].data("dict")
    hit = udqd.users.ExitSelector(1)(seen["archive"])
    assert hit.any() and row["objective"] == np.median(d["raw_objective"][hit])
    # The final archive is ordered by the drift-first rule on its raw objective.
    drift = udqd.udhm.archive_drift(seen["decision"], seen["archive"])
    np.testing.assert_array_equal(d["objective"], lexicographic_objective(d["raw_objective"], drift))


# -- the calibrated feasibility rule ---------------------------------------------


def test_leave_one_out_matches_refits_without_each_point():
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    from udqd.udhm import ProjectionModel

    rng = np.random.default_rng(0)
    x = rng.normal(size=(30, 3))
    m = ProjectionModel.fit(x, np.column_stack([np.sin(x[:, 0]) + x[:, 1], x[:, 2] ** 2]))
    loo = m.leave_one_out()
    for i in (0, 7, 29):
        keep = np.arange(30) != i
        for c in range(2):  # the same hyperparameters and constant mean, point i left out
            k = ConstantKernel(m.signal_variances[c], "fixed") * Matern(length_scale=m.length_scales[c],
                                                                         length_scale_bounds="fixed", nu=1.5)
            gp = GaussianProcessRegressor(kernel=k + WhiteKernel(m.noise[c], "fixed"), alpha=1e-10, optimizer=None)
            gp.fit(x[keep], m.training_coords[keep, c] - m.y_mean[c])
            assert abs(gp.predict(x[i:i + 1])[0] + m.y_mean[c] - loo[i, c]) < 1e-9


def test_calibrated_rule_is_debs_at_the_held_out_drift(tmp_path):
    s = _session(space="behaviour")
    dec = s.select(_left(s.archive), variant="combined-calibrated")
    assert dec.rule == "calibrated" and dec.seeds
    tau = dec.held_out_drift()
    assert 0.0 < tau < 0.5  # stricter than ½, and not the trained points' own drift (0)
    s.illuminate(4, progress=False)
    d = s.archive.data("dict")
    r = dec.drift(d["solution"], descriptors=d[DESCRIPTOR_FIELD])
    np.testing.assert_array_equal(d["objective"], feasibility_objective(d["raw_objective"], r < tau,
                                                                        np.maximum(0.0, r - tau)))
    s.save(tmp_path)
    back = udqd.DesignSession.load(tmp_path, task=s.task)
    assert back.decisions[0].held_out_drift() == tau  # recomputed from the saved model: the same
    s.retract(dec)
    d = s.archive.data("dict")
    np.testing.assert_array_equal(d["objective"], d["raw_objective"])
