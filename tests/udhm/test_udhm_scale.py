"""T̂ and the map at archive sizes beyond the paper's: the switch from the
exact fit to the subsample fit, the subsample fit's agreement with the
exact one, its determinism and saved state, the memory-lean pieces
(blocked distances, in-place solves) against their references, and
placing new points on an existing map (docs/model-scale.md)."""

import numpy as np
import pytest
from scipy.spatial.distance import pdist
from scipy.stats import spearmanr

import udqd
from udqd import _gp_scalable, udhm
from udqd.udhm import projection
from udqd.udhm import Decision, ProjectionModel, fit_method, place_on_map, project


def _blobs(m, n=6, k=4, seed=0, spread=0.25):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-1.0, 1.0, (k, n))
    labels = np.arange(m) % k
    return centres[labels] + spread * rng.standard_normal((m, n)), labels, centres


@pytest.fixture(scope="module")
def problem():
    """240 genomes in 4 blobs, their map, the exact fit and a selection (two blobs)."""
    x, labels, centres = _blobs(240)
    coords = project(x, seed=0)
    exact = ProjectionModel.fit(x, coords, seed=0, method="exact")
    return x, labels, centres, coords, exact, labels < 2


def _arrays_equal(a: dict, b: dict) -> bool:
    return sorted(a) == sorted(b) and all(np.array_equal(a[k], b[k]) for k in a)


# -- the switch ---------------------------------------------------------------


def test_auto_is_exact_up_to_the_limit_and_subsample_above():
    lim = udhm.EXACT_FIT_LIMIT
    assert lim >= 900  # every archive of the paper's 30 x 30 experiments keeps the exact fit
    assert fit_method(2) == fit_method(lim) == "exact"
    assert fit_method(lim + 1) == fit_method(100_000) == "subsample"
    assert fit_method(lim + 1, "exact") == "exact" and fit_method(10, "subsample") == "subsample"
    assert udhm.SUBSAMPLE_SIZE < lim  # above the limit the subsample is a true subset


def test_default_fit_at_paper_size_is_the_exact_fit(problem):
    x, _, _, coords, exact, _ = problem
    auto = ProjectionModel.fit(x, coords, seed=0)
    assert auto.fit_method == "exact" and auto.subsample is None
    # The same numbers, bit for bit, and the same saved arrays as before
    # subsample fits existed (no new keys).
    assert _arrays_equal(auto.to_arrays(), exact.to_arrays())
    assert "fit_method" not in auto.to_arrays() and "subsample" not in auto.to_arrays()


def test_auto_switches_above_the_limit(problem, monkeypatch):
    x, _, _, coords, _, _ = problem
    monkeypatch.setattr(projection, "EXACT_FIT_LIMIT", 200)
    monkeypatch.setattr(projection, "SUBSAMPLE_SIZE", 120)
    model = ProjectionModel.fit(x, coords, seed=0)
    assert model.fit_method == "subsample" and len(model.subsample) == 120
    assert "subsample" in repr(model)


def test_a_subsample_of_every_elite_is_the_exact_fit(problem):
    x, _, _, coords, exact, _ = problem
    model = ProjectionModel.fit(x, coords, seed=0, method="subsample", subsample=len(x))
    assert model.fit_method == "exact"
    assert _arrays_equal(model.to_arrays(), exact.to_arrays())


# -- the subsample fit ----------------------------------------------------------


@pytest.fixture(scope="module")
def subsample_model(problem):
    x, _, _, coords, _, _ = problem
    return ProjectionModel.fit(x, coords, seed=0, method="subsample", subsample=120)


def test_subsample_fit_agrees_with_the_exact_fit(problem, subsample_model):
    x, labels, centres, coords, exact, sel = problem
    rng = np.random.default_rng(3)
    # Candidates as MAP-Elites makes them: members, moved a little.
    cand = x[rng.integers(len(x), size=400)] + 0.1 * rng.standard_normal((400, x.shape[1]))
    d_exact = Decision(model=exact, coords=coords, genomes=x, selected=sel).drift(cand)
    d_sub = Decision(model=subsample_model, coords=coords, genomes=x, selected=sel).drift(cand)
    assert spearmanr(d_exact, d_sub).statistic >= 0.95
    assert np.median(np.abs(d_exact - d_sub)) <= 0.02
    # Both put a blob's centre on its own side of the selection.
    d_centres = Decision(model=subsample_model, coords=coords, genomes=x, selected=sel).drift(centres)
    assert np.all(d_centres[:2] < 0.5) and np.all(d_centres[2:] > 0.5)


def test_subsample_fit_hyperparameters_come_from_its_subsample(problem, subsample_model):
    x, _, _, coords, _, _ = problem
    idx = subsample_model.subsample
    np.testing.assert_array_equal(idx, _gp_scalable.random_subsample(len(x), 120, seed=0))
    # The subsample's hyperparameters, then alpha solved on every elite:
    # the prediction at the elites is the GP posterior mean there.
    k = _gp_scalable.kernel_matrix(x, subsample_model.signal_variances[0], subsample_model.length_scales[0], 0.0)
    k[np.diag_indices(len(x))] += subsample_model.noise[0] + projection._GP_ALPHA
    np.testing.assert_allclose(k @ subsample_model.alpha[:, 0], coords[:, 0] - subsample_model.y_mean[0],
                               rtol=0, atol=1e-8 * np.abs(coords[:, 0]).max())


def test_subsample_fit_is_deterministic_and_independent_of_threads(problem, subsample_model):
    x, _, _, coords, _, _ = problem
    for n_jobs in (1, 2):
        again = ProjectionModel.fit(x, coords, seed=0, method="subsample", subsample=120, n_jobs=n_jobs)
        assert _arrays_equal(again.to_arrays(), subsample_model.to_arrays())


def test_subsample_model_round_trips_bit_for_bit(problem, subsample_model):
    x, _, _, coords, _, sel = problem
    back = ProjectionModel.from_arrays(subsample_model.to_arrays())
    assert back.fit_method == "subsample"
    assert _arrays_equal(back.to_arrays(), subsample_model.to_arrays())
    np.testing.assert_array_equal(back.predict(x[:7] + 0.01), subsample_model.predict(x[:7] + 0.01))
    dec = Decision(model=subsample_model, coords=coords, genomes=x, selected=sel)
    dback = Decision.from_arrays(dec.to_arrays())
    assert dback.model.fit_method == "subsample"
    np.testing.assert_array_equal(dback.model.subsample, subsample_model.subsample)
    np.testing.assert_array_equal(dback.drift(x[:9] * 0.9), dec.drift(x[:9] * 0.9))


def test_session_with_a_subsample_fit_saves_and_loads_bit_for_bit(tmp_path, monkeypatch):
    monkeypatch.setattr(projection, "EXACT_FIT_LIMIT", 60)
    monkeypatch.setattr(projection, "SUBSAMPLE_SIZE", 50)
    task = udqd.tasks.PathPlanning()
    s = udqd.DesignSession(task, seed=2, n_init=200)
    s.illuminate(60, progress=False)
    mask = udqd.users.ExitSelector(1)(s.archive)
    dec = s.select(mask, variant="udhm")
    assert dec.model.fit_method == "subsample" and len(s.archive) > 60
    s.save(tmp_path / "s")
    back = udqd.DesignSession.load(tmp_path / "s", task)
    assert _arrays_equal(back.decisions[0].to_arrays(), dec.to_arrays())
    probe = s.archive.data(return_type="dict", fields="solution")[:16] * 0.97
    np.testing.assert_array_equal(back.decisions[0].drift(probe), dec.drift(probe))
    for k in ("objective", "penalty"):
        np.testing.assert_array_equal(back.archive.data(return_type="dict", fields=k),
                                      s.archive.data(return_type="dict", fields=k))


def test_leave_one_out_of_a_large_model_matches_the_full_inverse(problem, monkeypatch):
    _, _, _, _, exact, _ = problem
    full = exact.leave_one_out()
    monkeypatch.setattr(projection, "EXACT_FIT_LIMIT", 100)  # the in-place path, as above the limit
    lean = exact.leave_one_out()
    np.testing.assert_allclose(lean, full, rtol=0, atol=1e-9 * np.abs(full).max())


# -- the memory-lean pieces -----------------------------------------------------


def test_random_subsample_is_a_seeded_uniform_subset():
    idx = _gp_scalable.random_subsample(1000, 300, seed=3)
    assert idx.dtype == np.int64 and len(np.unique(idx)) == 300 and np.all(np.diff(idx) > 0)
    assert 0 <= idx.min() and idx.max() < 1000
    np.testing.assert_array_equal(idx, _gp_scalable.random_subsample(1000, 300, seed=3))
    assert not np.array_equal(idx, _gp_scalable.random_subsample(1000, 300, seed=4))
    # Uniform: each half of the rows holds about half of the subset.
    assert 120 < np.sum(idx < 500) < 180
    np.testing.assert_array_equal(_gp_scalable.random_subsample(11, 11), np.arange(11))


def test_blocked_mean_distance_matches_pdist(monkeypatch):
    x, _, _ = _blobs(150, n=5)
    monkeypatch.setattr(_gp_scalable, "_BLOCK", 32)  # several blocks and a ragged last one
    assert _gp_scalable.mean_pairwise_distance(x) == pytest.approx(float(np.mean(pdist(x))), rel=1e-12)


def test_blocked_kernel_and_in_place_solve_match_scikit_learn(monkeypatch):
    from sklearn.gaussian_process.kernels import Matern

    x, _, _ = _blobs(100, n=5)
    y = np.sin(x[:, 0]) + x[:, 1]
    monkeypatch.setattr(_gp_scalable, "_BLOCK", 30)
    ref = 2.5 * Matern(length_scale=0.7, nu=1.5)(x) + 0.01 * np.eye(len(x))
    np.testing.assert_allclose(_gp_scalable.kernel_matrix(x, 2.5, 0.7, 0.01), ref, rtol=1e-13, atol=1e-15)
    alpha = _gp_scalable.posterior_weights(x, y, 2.5, 0.7, 0.009, 0.001)
    np.testing.assert_allclose(alpha, np.linalg.solve(ref, y), rtol=1e-9)
    np.testing.assert_allclose(_gp_scalable.inverse_diagonal(x, 2.5, 0.7, 0.01), np.diag(np.linalg.inv(ref)), rtol=1e-9)


def test_threads_default_to_the_available_cores_within_omp_num_threads(monkeypatch):
    from udqd.udhm.tsne import available_cores

    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    cores = available_cores()
    assert cores >= 1
    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # what Dask's workers set
    assert available_cores() == 1
    monkeypatch.setenv("OMP_NUM_THREADS", "not a number")
    assert available_cores() == cores


def test_factorisations_without_the_gil_are_scipys_and_run_side_by_side():
    from concurrent.futures import ThreadPoolExecutor

    from scipy.linalg import lapack

    x, _, _ = _blobs(300, n=5)
    k = _gp_scalable.kernel_matrix(x, 2.5, 0.7, 0.01)
    chol, info = lapack.dpotrf(k.copy().T, lower=1, clean=0)
    assert info == 0
    inv, info = lapack.dpotri(chol.copy(), lower=1)
    ours = [k.copy() for _ in range(4)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        list(pool.map(lambda a: _gp_scalable._in_place("dpotrf", a), ours))
    for a in ours:  # the lower factor in Fortran order is the upper triangle in C order
        np.testing.assert_array_equal(np.tril(a.T), np.tril(chol))
    _gp_scalable._in_place("dpotri", ours[0])
    np.testing.assert_array_equal(np.tril(ours[0].T), np.tril(inv))


def test_without_scipys_capsules_the_wrappers_give_the_same_bits(monkeypatch):
    x, _, _ = _blobs(80, n=5)
    k = _gp_scalable.kernel_matrix(x, 2.5, 0.7, 0.01)
    ours, theirs = k.copy(), k.copy()
    _gp_scalable._in_place("dpotrf", ours)

    def missing(name):
        raise KeyError(name)

    monkeypatch.setattr(_gp_scalable, "_lapack", missing)
    _gp_scalable._in_place("dpotrf", theirs)
    np.testing.assert_array_equal(np.tril(ours.T), np.tril(theirs.T))
    _gp_scalable._in_place("dpotri", theirs)
    assert np.all(np.isfinite(np.diag(theirs)))


def test_a_kernel_matrix_that_is_not_positive_definite_is_a_clear_error():
    k = np.array([[1.0, 2.0], [2.0, 1.0]])
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        _gp_scalable._in_place("dpotrf", k)
    with pytest.raises(ValueError, match="square, C-contiguous float64"):
        _gp_scalable._in_place("dpotrf", np.eye(3)[:, :2])


# -- the map --------------------------------------------------------------------


def test_a_large_map_is_the_same_on_any_number_of_threads():
    # From 1000 points openTSNE's own default finds neighbours with Annoy,
    # whose index depends on the thread count; udqd's exact neighbours
    # make the map repeat bit for bit with the seed, on 1 or 2 threads.
    x, labels, _ = _blobs(1050, n=6, k=3, spread=0.1)
    a, b = project(x, seed=4, n_jobs=1), project(x, seed=4, n_jobs=2)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, project(x, seed=4))  # every core by default
    # Blobs stay apart on the map: each point's nearest neighbour on the
    # map is from its own blob.
    d = np.linalg.norm(a[:, None] - a[None], axis=2)
    np.fill_diagonal(d, np.inf)
    assert np.mean(labels[d.argmin(axis=1)] == labels) > 0.98


def test_place_on_map_puts_new_points_among_their_neighbours():
    # Four blobs well apart in genome space, and so on the map.
    x, labels, centres = _blobs(240, spread=0.15)
    coords = project(x, seed=0)
    kept = coords.copy()
    rng = np.random.default_rng(5)
    new = np.repeat(centres, 5, axis=0) + 0.15 * rng.standard_normal((20, x.shape[1]))
    placed = place_on_map(new, x, coords, seed=1)
    assert placed.shape == (20, 2) and placed.dtype == np.float64
    np.testing.assert_array_equal(coords, kept)  # the map's own points stay where they are
    np.testing.assert_array_equal(placed, place_on_map(new, x, coords, seed=1))
    np.testing.assert_array_equal(placed, place_on_map(new, x, coords, seed=1, n_jobs=1))
    np.testing.assert_array_equal(placed, place_on_map(new, x, coords, seed=1, n_jobs=2))
    # Each new point lands nearest its own blob on the map, and its
    # nearest map point is from that blob too.
    blob_centres = np.array([coords[labels == k].mean(axis=0) for k in range(4)])
    nearest = np.linalg.norm(placed[:, None] - blob_centres[None], axis=2).argmin(axis=1)
    np.testing.assert_array_equal(nearest, np.repeat(np.arange(4), 5))
    nearest_point = np.linalg.norm(placed[:, None] - coords[None], axis=2).argmin(axis=1)
    np.testing.assert_array_equal(labels[nearest_point], np.repeat(np.arange(4), 5))
    assert place_on_map(np.zeros((0, x.shape[1])), x, coords).shape == (0, 2)


# -- bad inputs -----------------------------------------------------------------


@pytest.mark.parametrize("kwargs, match", [
    ({"method": "fast"}, "method must be one of"),
    ({"subsample": 1}, "subsample must be an integer >= 2"),
    ({"subsample": 2.5}, "subsample must be an integer >= 2"),
    ({"subsample": True}, "subsample must be an integer >= 2"),
    ({"n_jobs": 0}, "n_jobs must be an integer >= 1"),
    ({"n_jobs": "2"}, "n_jobs must be an integer >= 1"),
])
def test_fit_rejects_bad_options(problem, kwargs, match):
    x, _, _, coords, _, _ = problem
    with pytest.raises(ValueError, match=match):
        ProjectionModel.fit(x[:20], coords[:20], **kwargs)


def test_subsample_fit_rejects_identical_genomes():
    with pytest.raises(ValueError, match="identical"):
        ProjectionModel.fit(np.ones((30, 3)), np.random.default_rng(0).normal(size=(30, 2)), method="subsample", subsample=10)


@pytest.mark.parametrize("edit, match", [
    ({"fit_method": np.array("magic")}, "fit_method must be"),
    ({"subsample": np.array([0, 0, 1])}, "distinct row indices"),
    ({"subsample": np.array([0, 10_000])}, "distinct row indices"),
    ({"subsample": np.array([-1, 2])}, "distinct row indices"),
    ({"subsample": np.array([0.5, 2.0])}, "row indices"),
    ({"subsample": np.zeros((0,), dtype=np.int64)}, "non-empty"),
])
def test_saved_subsample_model_is_checked(subsample_model, edit, match):
    d = dict(subsample_model.to_arrays(), **edit)
    with pytest.raises(ValueError, match=match):
        ProjectionModel.from_arrays(d)


def test_saved_model_needs_its_subsample(subsample_model, problem):
    d = subsample_model.to_arrays()
    del d["subsample"]
    with pytest.raises(ValueError, match="needs the indices"):
        ProjectionModel.from_arrays(d)
    _, _, _, _, exact, _ = problem
    d = dict(exact.to_arrays(), subsample=np.arange(3))
    with pytest.raises(ValueError, match="belong to subsample fits"):
        ProjectionModel.from_arrays(d)


def test_random_subsample_rejects_bad_sizes():
    for size in (0, 12):
        with pytest.raises(ValueError, match="between 1 and 11"):
            _gp_scalable.random_subsample(11, size)


@pytest.mark.parametrize("args, match", [
    ((np.zeros((3, 5)), np.zeros((10, 6)), np.zeros((10, 2))), "width 6|6 columns|shape"),
    ((np.zeros((3, 6)), np.zeros((3, 6)), np.zeros((3, 2))), "at least 4"),
    ((np.zeros((3, 6)), np.zeros((10, 6)), np.zeros((9, 2))), "reference_coords has 9 rows"),
    ((np.full((3, 6), np.nan), np.zeros((10, 6)), np.zeros((10, 2))), "finite|NaN"),
    ((np.zeros((3, 6)), np.zeros((10, 6)), np.zeros((10, 3))), "reference_coords"),
])
def test_place_on_map_rejects_bad_inputs(args, match):
    with pytest.raises(ValueError, match=match):
        place_on_map(*args)
    with pytest.raises(ValueError, match="n_jobs"):
        place_on_map(np.zeros((2, 6)), np.random.default_rng(0).normal(size=(10, 6)), np.zeros((10, 2)), n_jobs=0)
