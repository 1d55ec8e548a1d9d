"""SAIL (udqd.Sail) and its GP surrogate: the Rust prediction against
scikit-learn's, the budget, failed evaluations, cheap and modelled measures,
the state round trip, bad input."""

import numpy as np
import pytest

import udqd
from udqd.sail import GaussianProcess, ObjectiveOutputs, Sail
from udqd.tasks import FunctionTask


def sphere(x):
    return np.sum((x - 0.3) ** 2, axis=1), x[:, :2]


class Counting(FunctionTask):
    """A FunctionTask that records every batch it evaluates."""

    def __init__(self, fn=sphere, dim=4, **kw):
        super().__init__(fn, dim, -1.0, 1.0, minimize=True, measure_ranges=((-1, 1), (-1, 1)), **kw)
        self.calls = []

    def evaluate(self, solutions):
        self.calls.append(len(solutions))
        return super().evaluate(solutions)


class CheapMeasures(Counting):
    def measures(self, solutions):
        return np.asarray(solutions)[:, :2]


SMALL = dict(initial_samples=12, samples_per_round=4, generations=8, batch_size=16, prediction_generations=8)


@pytest.mark.parametrize("kernel", ["rbf", "matern52"])
def test_rust_prediction_equals_scikit_learn(kernel):
    rng = np.random.default_rng(0)
    x = rng.uniform(-2, 3, (60, 5))
    y = np.sin(x[:, 0]) + x[:, 1] ** 2 + 0.01 * rng.normal(size=60)
    gp = GaussianProcess(np.full(5, -2.0), np.full(5, 3.0), kernel=kernel, max_fun=30).fit(x, y)
    q = rng.uniform(-2, 3, (300, 5))
    mean, std = gp.predict(q, return_std=True)
    ref_mean, ref_std = gp.regressor.predict((q + 2) / 5, return_std=True)
    np.testing.assert_allclose(mean, ref_mean, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(std, ref_std, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(gp.predict(q), ref_mean, rtol=1e-9, atol=1e-9)
    # At the training points the mean is close to the data and the spread small.
    m, s = gp.predict(x, return_std=True)
    assert np.max(np.abs(m - y)) < 0.1 and np.all(s < ref_std.mean())


def test_gp_bad_input():
    gp = GaussianProcess([0, 0], [1, 1])
    with pytest.raises(RuntimeError, match="fit"):
        gp.predict(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="at least 2"):
        gp.fit(np.zeros((1, 2)), np.zeros(1))
    with pytest.raises(ValueError):
        gp.fit(np.zeros((3, 2)), np.array([0.0, np.nan, 1.0]))
    gp.fit(np.random.default_rng(0).uniform(size=(5, 2)), np.arange(5.0))
    with pytest.raises(ValueError):
        gp.predict(np.zeros((2, 3)))
    with pytest.raises(ValueError):
        gp.predict(np.array([[np.inf, 0.0]]))
    with pytest.raises(ValueError, match="kernel"):
        GaussianProcess([0], [1], kernel="cubic")
    with pytest.raises(ValueError):
        udqd._core.GpPredictor(np.zeros((2, 1)), np.ones(1), np.zeros(3), 1.0, 0.0, 0.0, 1.0)


def test_budget_is_spent_exactly_and_never_exceeded():
    task = Counting()
    sail = Sail(task, budget=31, seed=1, **SMALL)
    sail.run(progress=False)
    assert sum(task.calls) == sail.evaluations == 31
    assert len(sail.observations) == 31  # every evaluation of this task is valid
    assert sail.rounds == 5  # 12 initial, then 4 per round, the last round cut to 3
    # The archive holds true results only.
    d = sail.archive.data("dict")
    obj, _ = sphere(d["solution"])
    np.testing.assert_allclose(d["objective"], obj)
    pred = sail.prediction_map()
    assert len(pred) > 0 and "objective_mean" in pred.extra_fields and "measure_0_mean" in pred.extra_fields
    assert sail.prediction_map() is pred  # cached while the model is unchanged


def test_failed_evaluations_count_and_are_retried():
    def half_invalid(x):
        obj, meas = sphere(x)
        return {"objective": obj, "measures": meas, "valid": x[:, 2] > 0}

    task = Counting(half_invalid)
    sail = Sail(task, budget=40, seed=2, **SMALL)
    sail.run(progress=False)
    assert sum(task.calls) == sail.evaluations == 40
    assert np.all(sail.observations[:, 2] > 0)
    assert len(sail.observations) < 40


def test_validity_is_modelled_where_evaluations_fail():
    def half_invalid(x):
        obj, meas = sphere(x)
        return {"objective": obj, "measures": meas, "valid": x[:, 2] > 0}

    sail = Sail(Counting(half_invalid), budget=40, seed=2, **SMALL)
    assert sail.validity_gp is not None
    assert Sail(Counting(), validity=False).validity_gp is None
    sail.run(progress=False)
    x = sail.prediction_map().data("dict")["solution"]
    assert np.mean(x[:, 2] > 0) > 0.8  # the model keeps most predicted failures out
    with pytest.raises(ValueError, match="validity"):
        Sail(Counting(), validity="maybe")


def test_samples_come_from_the_acquisition_map_and_are_new():
    task = Counting()
    sail = Sail(task, budget=24, seed=3, **SMALL)
    sail.step()  # initial samples
    assert sail.evaluations == 12 and sail.rounds == 0
    sail.step()
    acq = sail.acquisition_map.data("dict")["solution"]
    new = sail.observations[12:]
    assert len(new) == 4
    assert all(any(np.array_equal(s, a) for a in acq) for s in new)
    assert len(np.unique(sail.observations, axis=0)) == len(sail.observations)


def test_cheap_measures_are_not_modelled():
    task = CheapMeasures()
    sail = Sail(task, budget=20, seed=4, **SMALL)
    assert sail.outputs.names == ("objective",)
    assert ObjectiveOutputs(Counting()).names == ("objective", "measure_0", "measure_1")
    sail.run(progress=False)
    d = sail.prediction_map().data("dict")
    np.testing.assert_allclose(d["measures"], d["solution"][:, :2])


def test_acquisition_is_optimistic_by_kappa_std():
    task = Counting()
    sail = Sail(task, budget=20, seed=5, kappa=2.0, **SMALL)
    sail.run(progress=False)
    x = np.random.default_rng(0).uniform(-1, 1, (50, 4))
    mean = sail.surrogate(0.0).evaluate(x).objective
    acq = sail.surrogate().evaluate(x)
    np.testing.assert_allclose(acq.objective, mean - 2.0 * acq.extras["objective_std"])  # minimised


def test_state_round_trip_resumes_the_same_run(tmp_path):
    straight = Sail(Counting(), budget=28, seed=6, **SMALL)
    straight.run(progress=False)
    task = Counting()
    first = Sail(task, budget=28, seed=6, **SMALL)
    first.step()
    first.step()
    path = first.save(tmp_path / "sail.npz")
    resumed = Sail.load(path, task)
    assert resumed.evaluations == first.evaluations and resumed.rounds == first.rounds
    resumed.run(progress=False)
    np.testing.assert_array_equal(resumed.observations, straight.observations)
    assert len(resumed.archive) == len(straight.archive)


def test_checkpoint_is_written_each_round_and_checked(tmp_path):
    task = Counting()
    path = tmp_path / "run.npz"
    Sail(task, budget=20, seed=7, **SMALL).run(progress=False, checkpoint=path)
    s = Sail.load(path, task)
    assert s.evaluations == 20
    other = Counting(dim=5)
    with pytest.raises(ValueError, match="task"):
        Sail.load(path, other)
    st = dict(np.load(path))
    st["counters"] = np.array([99, 0, 0, 0, 0], dtype=np.int64)
    with pytest.raises(ValueError, match="counters"):
        Sail.from_state(st, task)
    st = dict(np.load(path))
    st["observations"] = st["observations"][:-1]
    with pytest.raises(ValueError, match="observations"):
        Sail.from_state(st, task)
    st = dict(np.load(path))
    st["format"] = np.array("udqd.MapElites/1")
    with pytest.raises(ValueError, match="not a udqd Sail"):
        Sail.from_state(st, task)
    for key in ("observations", "failures"):  # a damaged file is a clear error, not a TypeError
        st = dict(np.load(path))
        del st[key]
        with pytest.raises(ValueError):
            Sail.from_state(st, task)
    st = dict(np.load(path))
    st["failures"] = np.array(3.0)
    with pytest.raises(ValueError, match="failures"):
        Sail.from_state(st, task)
    with pytest.raises(FileNotFoundError):
        Sail.load(tmp_path / "missing.npz", task)


@pytest.mark.parametrize("kw, match", [
    (dict(budget=10, initial_samples=50), "exceed"),
    (dict(samples_per_round=0), "samples_per_round"),
    (dict(kappa=-1.0), "kappa"),
    (dict(kappa=float("nan")), "kappa"),
    (dict(budget=True), "budget"),
    (dict(kernel="linear"), "kernel"),
    (dict(generations=2.5), "generations"),
])
def test_bad_settings_are_clear_errors(kw, match):
    with pytest.raises(ValueError, match=match):
        Sail(Counting(), **kw)
    with pytest.raises(TypeError):
        Sail(Counting(), archive="grid")
    with pytest.raises(TypeError, match="evaluator"):
        Sail(Counting(), evaluator=object())


def test_an_evaluator_runs_the_true_evaluations():
    class Recording:
        def __init__(self):
            self.batches = 0

        def evaluate(self, task, solutions):
            self.batches += 1
            return task.evaluate(solutions)

    ev = Recording()
    task = Counting()
    Sail(task, budget=16, seed=8, evaluator=ev, **SMALL).run(progress=False)
    assert ev.batches == len(task.calls) and sum(task.calls) == 16


def test_airfoil_models_drag_and_lift_with_cheap_crests():
    pytest.importorskip("neuralfoil")
    task = udqd.tasks.Airfoil(model_size="xxsmall")
    sail = Sail(task, budget=26, seed=0, **dict(SMALL, initial_samples=20, samples_per_round=6))
    assert sail.outputs.names == ("log_cd", "cl")
    sail.run(progress=False)
    assert sail.evaluations == 26
    assert np.all(task.geometry(sail.observations)[3])  # no invalid shape was sent to the solver
    d = sail.prediction_map().data("dict")
    np.testing.assert_allclose(d["measures"], d["solution"][:, [1, 2]])
    assert np.all(d["objective"] >= 0) and np.all(np.isfinite(d["cl_mean"]))


@pytest.mark.parametrize("kappa", [1.0, 0.0])
def test_airfoil_surrogate_in_one_call_equals_numpys(kappa):
    """The acquisition (κ > 0) and the prediction (κ = 0) of a batch from
    udqd._core.AirfoilSurrogate equal the numpy assembly: the PARSEC
    geometry, each GP's prediction, the task's drag fitness."""
    pytest.importorskip("neuralfoil")
    from udqd.tasks.airfoil import drag_fitness, parsec

    task = udqd.tasks.Airfoil(model_size="xxsmall")
    sail = Sail(task, budget=40, initial_samples=40, seed=1, **{k: v for k, v in SMALL.items()
                                                                if k != "initial_samples"})
    sail.step()
    sur = sail.surrogate(kappa)
    x = np.vstack([parsec.BASE_GENOME, np.random.default_rng(5).uniform(0, 1, (600, 10))])
    res = sur.evaluate(x)
    assert sur.predictions == int(res.valid.sum())
    with np.errstate(all="ignore"):
        xs, zu, zl = parsec.surfaces(x)
        valid = parsec.validity(x, xs, zu, zl)
        area = parsec.area(parsec.outline(xs, zu, zl))
    np.testing.assert_array_equal(res.valid, valid)
    log_cd, cl = sail.gps
    m, sd = log_cd.predict(x[valid], return_std=True)
    lift = cl.predict(x[valid])
    base = task.base
    want = drag_fitness(np.exp(m - kappa * sd), lift, area[valid], base["area"], base["cl"])
    np.testing.assert_allclose(res.objective[valid], want, rtol=1e-11, atol=1e-12)
    assert np.all(res.objective[~valid] == 0) and np.all(res.measures[~valid] == 0)
    np.testing.assert_array_equal(res.measures[valid], x[valid][:, [1, 2]])
    np.testing.assert_array_equal(res.extras["log_cd_mean"][valid], m)
    np.testing.assert_array_equal(res.extras["cl_mean"][valid], lift)
    np.testing.assert_array_equal(res.extras["log_cd_std"][valid], sd if kappa else 0.0)
    assert np.all(np.isnan(res.extras["log_cd_std"][~valid]))
    # a refit reaches a surrogate made before it
    log_cd.fit(sail.observations[:20], sail.targets[:20, 0], optimize=False)
    np.testing.assert_array_equal(sur.evaluate(x).extras["log_cd_mean"][valid], log_cd.predict(x[valid]))
    with pytest.raises(ValueError, match="spread"):
        udqd._core.AirfoilSurrogate(log_cd.predictor(False), cl.predictor(False), np.zeros(10), np.ones(10),
                                    1.0, base["area"], base["cl"])
    with pytest.raises(ValueError, match="kappa"):
        udqd._core.AirfoilSurrogate(log_cd.predictor(True), cl.predictor(False), np.zeros(10), np.ones(10),
                                    -1.0, base["area"], base["cl"])
    with pytest.raises(ValueError, match="genes"):
        udqd._core.AirfoilSurrogate(log_cd.predictor(True), cl.predictor(False), np.zeros(10), np.ones(10),
                                    1.0, base["area"], base["cl"]).predict(x[:, :9])


def test_design_session_over_sail_steers_both_maps_and_saves(tmp_path):
    from udqd.sail import SailSearch

    task = Counting()
    grid = udqd.GridArchive(4, dims=(8, 8), ranges=((-1, 1), (-1, 1)), minimize=True)  # a small map: a fast t-SNE
    sail = Sail(task, grid, budget=20, seed=9, **SMALL)
    session = udqd.DesignSession(task, map_elites=SailSearch(sail, samples_per_iteration=8), seed=9)
    session.illuminate(8, progress=False)
    assert sail.evaluations == 20 and len(session.archive) > 0
    assert "raw_objective" in session.archive.extra_fields
    d = session.archive.data("dict")
    mask = d["solution"][:, 0] < np.median(d["solution"][:, 0])
    session.select(mask, variant="combined", penalty_weight=1.0)
    assert np.array_equal(session.archive.data("dict", fields="solution"), d["solution"][mask])  # seeded
    seen = []
    orig = sail.surrogate

    def spy(kappa=None):
        sur = orig(kappa)
        seen.append(sur.kappa)
        return sur

    sail.surrogate = spy
    session.illuminate(8, progress=False)
    assert sail.evaluations == 28 and sum(task.calls) == 28  # one iteration's budget more
    assert sail.kappa in seen and 0.0 in seen  # acquisition and prediction map both illuminated
    after = session.archive.data("dict")
    # The drift penalty scored the new prediction map.
    assert np.any(after["penalty"] > 0)
    session.save(tmp_path / "s")
    back = udqd.DesignSession.load(tmp_path / "s", task=task)
    assert isinstance(back.map_elites, SailSearch) and back.map_elites.evaluations == 28
    np.testing.assert_array_equal(back.archive.data("dict")["solution"], after["solution"])
    with pytest.raises(ValueError, match="behaviour"):
        back.map_elites.descriptors = True


def test_ui_opens_a_new_session_over_sail_and_reopens_it(tmp_path):
    from udqd.sail import SailSearch
    from udqd.ui.cli import open_session

    s, name = open_session(tmp_path / "s", "planning", sail_budget=60)
    assert isinstance(s.map_elites, SailSearch) and s.map_elites.sail.budget == 60
    again, _ = open_session(tmp_path / "s", "planning")
    assert isinstance(again.map_elites, SailSearch) and again.map_elites.evaluations == 0
    with pytest.raises(ValueError, match="budget"):
        open_session(tmp_path / "t", "planning", sail_budget=10)
