"""DaskEvaluator on a LocalCluster of 3 worker processes: the steady state
asks exactly what it gets back, a seed gives one archive in deterministic
mode whatever the timing (a worker killed mid-run included), a raising
task marks its solutions invalid with the error kept, checkpoints hold the
children in flight, bad input is a clear error."""

import os
import signal
import sys
import time

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")
import cloudpickle  # noqa: E402
from distributed import Client, LocalCluster  # noqa: E402

import udqd  # noqa: E402
from udqd.tasks import FunctionTask, PathPlanning  # noqa: E402

# The workers cannot import this test module: its functions travel by value.
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def sphere(x):
    return np.sum(x ** 2, 1), (x[:, :2] + 1) / 2


def jittered(x):
    """The sphere after a random pause (0-5 ms per solution, from the
    worker's own clock), so that results come back in a random order."""
    time.sleep(np.random.default_rng().uniform(0.0, 0.005) * len(x))
    return sphere(x)


def raises_right(x):
    """Raises on any batch holding a solution with gene 0 > 0.5."""
    if (x[:, 0] > 0.5).any():
        raise ValueError("gene 0 beyond 0.5")
    return sphere(x)


def make_task(fn=jittered):
    return FunctionTask(fn, 4, -1, 1, measure_ranges=((0, 1), (0, 1)))


def archive_state(me):
    return me.archive.state()


def assert_same_archive(a, b):
    sa, sb = archive_state(a), archive_state(b)
    assert sa.keys() == sb.keys()
    for k in sa:
        assert np.array_equal(sa[k], sb[k]), k


@pytest.fixture(scope="module")
def client():
    with LocalCluster(n_workers=3, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as c:
        c.wait_for_workers(3)
        yield c


def make_run(client, *, task=None, deterministic=True, seed=3, in_flight=4, **kw):
    ev = udqd.DaskEvaluator(client, deterministic=deterministic, in_flight=in_flight, **kw)
    me = udqd.MapElites(task or make_task(), batch_size=4, n_init=12, init="uniform", evaluator=ev, seed=seed)
    return me, ev


def test_steady_state_asks_what_it_gets_back(client):
    me, ev = make_run(client, deterministic=False)
    me.run(8, progress=False)
    assert me.generation == 8
    assert ev.submitted == ev.returned == 12 + 8 * 4
    assert me.evaluations == ev.returned
    assert ev.pending == 0 and me._in_flight == []
    assert len(me.archive) > 0
    # Every elite is the sphere of its solution.
    d = me.archive.data()
    assert np.allclose(d["objective"], np.sum(d["solution"] ** 2, 1))


def test_deterministic_mode_same_seed_same_archive(client):
    a, _ = make_run(client)
    b, _ = make_run(client)
    a.run(8, progress=False)
    b.run(8, progress=False)
    assert_same_archive(a, b)
    c, _ = make_run(client, seed=4)
    c.run(8, progress=False)
    assert not np.array_equal(archive_state(a)["solution"], archive_state(c)["solution"])


def test_batches_come_back_in_order(client):
    ev = udqd.DaskEvaluator(client)
    task = make_task()
    x = np.random.default_rng(0).uniform(-1, 1, (40, 4))
    res = ev.evaluate(task, x)
    want = task.evaluate(x)
    assert np.array_equal(res.objective, want.objective) and np.array_equal(res.measures, want.measures)
    assert res.valid.all()
    assert ev.submitted == ev.returned == 40


def test_rust_task_travels_as_its_spec(client):
    task = PathPlanning()
    ev = udqd.DaskEvaluator(client)
    x = np.random.default_rng(1).normal(0, 20, (50, task.solution_dim)).clip(task.lower_bounds, task.upper_bounds)
    res, want = ev.evaluate(task, x), task.evaluate(x)
    assert np.array_equal(res.objective, want.objective, equal_nan=True) and np.array_equal(res.valid, want.valid)
    assert np.array_equal(res.exits, want.exits)
    assert ev.chunk_for(task, 32) == 32 and ev.chunk_for(make_task(), 32) == 1


@pytest.mark.parametrize("chunk_size", [1, 4])
def test_a_raising_task_marks_solutions_invalid_and_keeps_the_error(client, chunk_size):
    task = make_task(raises_right)
    ev = udqd.DaskEvaluator(client, chunk_size=chunk_size)
    x = np.random.default_rng(2).uniform(-1, 1, (16, 4))
    res = ev.evaluate(task, x)
    bad = x[:, 0] > 0.5
    assert bad.any() and not bad.all()
    assert np.array_equal(res.valid, ~bad)
    assert np.array_equal(res.objective[~bad], np.sum(x[~bad] ** 2, 1))
    assert len(ev.errors) == bad.sum()
    assert all(e.error == "ValueError: gene 0 beyond 0.5" and "raises_right" in e.traceback for e in ev.errors)
    assert np.array_equal(np.array([e.solution for e in ev.errors]), x[bad])
    # A whole run goes on; no raising solution reaches the archive.
    me, ev = make_run(client, task=task, deterministic=False)
    me.run(5, progress=False)
    assert me.generation == 5 and ev.errors
    assert ev.returned == ev.submitted == me.evaluations  # initial draws are redrawn until 30 are valid
    assert (me.archive.data()["solution"][:, 0] <= 0.5).all()


def test_a_killed_worker_loses_no_evaluation(client):
    reference, _ = make_run(client)
    reference.run(8, progress=False)
    me, ev = make_run(client)
    killed = []

    def kill_one(m):
        if m.generation == 3 and not killed:
            pids = client.run(os.getpid)
            victim = sorted(pids.values())[0]
            os.kill(victim, signal.SIGKILL)
            killed.append(victim)

    me.run(8, progress=False, callback=kill_one)
    assert killed
    assert me.generation == 8
    assert ev.submitted == ev.returned == me.evaluations == 12 + 8 * 4
    assert_same_archive(me, reference)
    client.wait_for_workers(3, timeout=60)  # the nanny restarts it; the next tests get 3 again


def test_checkpoint_holds_the_children_in_flight(client, tmp_path):
    whole, _ = make_run(client)
    periodic, saved = tmp_path / "every3.npz", []
    whole.run(8, progress=False, checkpoint=periodic, checkpoint_every=3,
              callback=lambda m: saved.append(dict(np.load(periodic))) if m.generation == 3 else None)
    # The checkpoint saved at generation 3 of a running run holds its children in flight.
    assert saved and int(saved[0]["generation"]) == 3 and len(saved[0]["in_flight"]) > 0
    path = tmp_path / "run.npz"
    first, ev = make_run(client)
    first.run(8, progress=False, checkpoint=path, callback=lambda m: m.generation < 3)
    assert first.generation == 3
    assert first._in_flight, "the stopped run holds its children in flight"
    held = sum(len(x) for x in first._in_flight)
    assert ev.submitted == ev.returned == 12 + 3 * 4  # cancelled children are not counted as asked
    state = dict(np.load(path))
    assert state["in_flight"].shape == (held, 4) and state["in_flight_sizes"].sum() == held
    resumed = udqd.MapElites.load(path, make_task(), evaluator=udqd.DaskEvaluator(client, deterministic=True, in_flight=4))
    assert [x.tolist() for x in resumed._in_flight] == [x.tolist() for x in first._in_flight]
    resumed.run(5, progress=False)
    assert resumed.generation == 8 and resumed._in_flight == []
    assert_same_archive(resumed, whole)
    # A checkpoint with damaged in-flight children is refused.
    bad = dict(state, in_flight_sizes=state["in_flight_sizes"] + 1)
    with pytest.raises(ValueError, match="in_flight_sizes"):
        udqd.MapElites.from_state(bad, make_task())
    bad = dict(state, in_flight=state["in_flight"][:, :3])
    with pytest.raises(ValueError, match="in_flight"):
        udqd.MapElites.from_state(bad, make_task())


def test_design_session_illuminates_on_the_cluster(client):
    ev = udqd.DaskEvaluator(client)
    s = udqd.DesignSession(make_task(sphere), batch_size=4, n_init=12, init="uniform", evaluator=ev)
    s.illuminate(3, progress=False)
    assert s.map_elites.generation == 3 and ev.returned == 12 + 12
    # Generational steps go to the cluster too.
    s.map_elites.step()
    assert ev.returned >= 12 + 16


def test_stream_for_other_loops(client):
    ev = udqd.DaskEvaluator(client, deterministic=True)
    task = make_task()
    x = np.random.default_rng(5).uniform(-1, 1, (9, 4))
    ids = [ev.submit(task, x[i:i + 3]) for i in range(0, 9, 3)]
    got = list(ev.results())
    assert [g[0] for g in got] == ids  # in submission order
    assert np.array_equal(np.concatenate([g[1] for g in got]), x)
    assert np.array_equal(np.concatenate([g[2].objective for g in got]), np.sum(x ** 2, 1))
    ev = udqd.DaskEvaluator(client)
    ev.submit(task, x)
    assert [len(s) for s in ev.cancel()] == [9] and ev.pending == 0 and ev.submitted == 0


def test_bad_input(client):
    with pytest.raises(TypeError, match="distributed.Client"):
        udqd.DaskEvaluator("tcp://nowhere:8786")
    for kw in ({"in_flight": 0}, {"chunk_size": 1.5}, {"in_flight": True}, {"max_resubmits": -1}):
        with pytest.raises(ValueError):
            udqd.DaskEvaluator(client, **kw)
    ev = udqd.DaskEvaluator(client)
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        ev.submit(make_task(), np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        ev.evaluate(make_task(), np.zeros(4))
    with pytest.raises(RuntimeError, match="nothing in flight"):
        ev.next_result()
    with pytest.raises(TypeError, match="evaluator"):
        udqd.MapElites(make_task(), evaluator=object())
    me, _ = make_run(client)
    with pytest.raises(ValueError, match="generations"):
        me.run(-1, progress=False)


def test_cli_illuminates_on_a_scheduler(client, tmp_path, capsys):
    from udqd.cli import main

    out = tmp_path / "run"
    address = client.scheduler.address
    assert main(["illuminate", "--task", "planning", "--generations", "4", "--scheduler", address,
                 "--deterministic", "--out", str(out), "--quiet"]) == 0
    me = udqd.MapElites.load(out / "run.npz", PathPlanning())
    assert me.generation == 4 and me.evaluations >= 2000 + 4 * 32
    assert len(me.archive) > 0
    assert main(["illuminate", "--task", "planning", "--deterministic", "--out", str(tmp_path / "x"),
                 "--quiet"]) == 2
    assert "--deterministic needs --scheduler" in capsys.readouterr().err


def test_a_loaded_session_illuminates_on_the_cluster(client, tmp_path):
    s = udqd.DesignSession(make_task(sphere), batch_size=4, n_init=12, init="uniform")
    s.illuminate(2, progress=False)
    s.save(tmp_path / "s")
    ev = udqd.DaskEvaluator(client)
    loaded = udqd.DesignSession.load(tmp_path / "s", task=make_task(sphere), evaluator=ev)
    assert loaded.map_elites.evaluator is ev
    loaded.illuminate(2, progress=False)
    assert loaded.map_elites.generation == 4 and ev.returned == 8


def test_sail_spends_its_budget_on_the_cluster(client):
    ev = udqd.DaskEvaluator(client)
    sail = udqd.Sail(make_task(sphere), budget=20, initial_samples=10, samples_per_round=5, generations=8,
                     batch_size=16, evaluator=ev, seed=0)
    sail.run(progress=False)
    assert sail.evaluations == ev.returned == ev.submitted == 20


def slow_sphere(x):
    time.sleep(0.3 * len(x))
    return sphere(x)


def test_short_evaluations_go_in_chunks_long_ones_one_by_one(client):
    x = np.random.default_rng(6).uniform(-1, 1, (12, 4))
    ev = udqd.DaskEvaluator(client)
    assert ev.chunk_for(make_task(), 32, slots=8) == 1  # nothing timed yet
    ev.evaluate(make_task(), x)
    assert 0 < ev.seconds_per_solution < 0.25
    assert ev.chunk_for(make_task(), 32, slots=8) == 4  # a generation's share per thread at most
    assert ev.chunk_for(make_task(), 32) == 1  # batches keep their own split
    slow = udqd.DaskEvaluator(client)
    slow.evaluate(make_task(slow_sphere), x[:3])
    assert slow.seconds_per_solution >= 0.3 and slow.chunk_for(make_task(), 32, slots=8) == 1
    det = udqd.DaskEvaluator(client, deterministic=True)
    det.evaluate(make_task(), x)
    assert det.chunk_for(make_task(), 32, slots=8) == 1  # a timing-dependent chunk would break determinism
    assert udqd.DaskEvaluator(client, chunk_size=3).chunk_for(make_task(), 32, slots=8) == 3
