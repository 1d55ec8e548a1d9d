"""The user selection model: projection, T̂, Decision, drift, penalty."""

from __future__ import annotations

import io
import os
import warnings

import numpy as np
import pytest
from sklearn.exceptions import ConvergenceWarning

import udqd
from udqd.udhm import Decision, ProjectionModel, mean_pairwise_distance, penalized_objective, project


def blobs(m=150, n=14, k=3, spread=0.15, seed=0):
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-1.0, 1.0, (k, n))
    labels = np.arange(m) % k
    return centers[labels] + spread * rng.standard_normal((m, n)), labels


def blob_coords(labels, seed=1):
    """2-D stand-in for a t-SNE map: one well separated cluster per blob."""
    rng = np.random.default_rng(seed)
    centers = np.array([[20.0, 0.0], [-20.0, 0.0], [0.0, 25.0]])
    return centers[labels] + 3.0 * rng.standard_normal((len(labels), 2))


@pytest.fixture(scope="module")
def data():
    x, lab = blobs()
    return x, lab, blob_coords(lab)


@pytest.fixture(scope="module")
def decision(data):
    x, lab, c = data
    return Decision.fit(x, lab == 0, coords=c, variant="combined", penalty_weight=2.0)


@pytest.fixture(scope="module")
def tsne_coords(data):
    return project(data[0], seed=0)


# -- projection ---------------------------------------------------------------


def test_project_is_deterministic_and_separates_blobs(data, tsne_coords):
    x, lab, _ = data
    assert tsne_coords.shape == (len(x), 2) and tsne_coords.dtype == np.float64
    again = project(x, seed=0)
    np.testing.assert_array_equal(tsne_coords, again)
    # Each point's nearest neighbour in the map is in its own blob.
    from scipy.spatial.distance import cdist

    d = cdist(tsne_coords, tsne_coords)
    np.fill_diagonal(d, np.inf)
    assert np.mean(lab[d.argmin(1)] == lab) > 0.99


@pytest.mark.skipif(not os.environ.get("UDQD_SLOW_TESTS"), reason="threaded t-SNE can take a minute on a loaded 2-core machine; set UDQD_SLOW_TESTS=1")
def test_project_does_not_depend_on_threads(data):
    x = data[0][:60]
    np.testing.assert_array_equal(project(x, seed=3, n_jobs=1), project(x, seed=3, n_jobs=2))


def test_project_small_archives():
    x, _ = blobs(m=10, n=5)
    c = project(x, seed=0)  # perplexity reduced to (10 - 1) / 3 = 3
    assert c.shape == (10, 2) and np.all(np.isfinite(c))
    np.testing.assert_array_equal(c, project(x, perplexity=3.0, seed=0))
    # scikit-learn refuses perplexity >= m itself: the reduction is ours.
    s = project(x, seed=0, method="sklearn")
    np.testing.assert_array_equal(s, project(x, perplexity=3.0, seed=0, method="sklearn"))
    assert project(x[:4]).shape == (4, 2)
    with pytest.raises(ValueError, match="at least 4"):
        project(x[:3])
    with pytest.raises(ValueError, match="method"):
        project(x, method="umap")
    with pytest.raises(ValueError):
        project(np.full((10, 5), np.nan))


# -- projection model ------------------------------------------------------------


def test_projection_model_reproduces_training_coords(data, tsne_coords):
    x, _, _ = data
    model = ProjectionModel.fit(x, tsne_coords)
    spread = np.sqrt(((tsne_coords - tsne_coords.mean(0)) ** 2).sum(1).mean())
    err = np.linalg.norm(model.predict(x) - tsne_coords, axis=1)
    assert err.mean() < 0.05 * spread, (err.mean(), spread)
    # Hyperparameters within their documented bounds.
    l0 = mean_pairwise_distance(x)
    assert np.all(model.length_scales >= l0 / 100 * (1 - 1e-9)) and np.all(model.length_scales <= l0 * 100 * (1 + 1e-9))
    assert np.all(model.noise >= 1e-6 * (1 - 1e-9))
    assert model.training_genomes.shape == x.shape


def test_rust_predict_equals_sklearn(decision, data):
    x = data[0]
    rng = np.random.default_rng(5)
    q = np.vstack([x[:10], rng.uniform(-2, 2, (40, x.shape[1]))])
    np.testing.assert_allclose(decision.model.predict(q), decision.model.predict_sklearn(q), rtol=0, atol=1e-9)


def test_projection_model_arrays_roundtrip(decision, data):
    x = data[0]
    d = decision.model.to_arrays()
    buf = io.BytesIO()
    np.savez(buf, **d)
    buf.seek(0)
    with np.load(buf, allow_pickle=False) as f:
        loaded = ProjectionModel.from_arrays(f)
    q = x[::7] + 0.05
    np.testing.assert_array_equal(loaded.predict(q), decision.model.predict(q))
    # The rebuilt scikit-learn reference (hyperparameters fixed) agrees too.
    np.testing.assert_allclose(loaded.predict_sklearn(q), decision.model.predict(q), atol=1e-8)
    np.testing.assert_array_equal(loaded.length_scales, decision.model.length_scales)


def _sklearn_gp(x, y, theta=None):
    """scikit-learn's regressor with T̂'s kernel, fit by its own objective and
    search (``optimizer=None``: at ``theta``, unfitted)."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    var, l0 = float(np.var(y)), mean_pairwise_distance(x)
    kernel = ConstantKernel(var, (1e-4 * var, 1e4 * var)) * Matern(length_scale=l0, length_scale_bounds=(l0 / 100.0, l0 * 100.0), nu=1.5) + WhiteKernel(0.1**2, (1e-6, 10.0 * var + 1.0))
    if theta is not None:
        kernel.theta = theta
    gp = GaussianProcessRegressor(kernel=kernel, alpha=1e-10, optimizer=None if theta is not None else "fmin_l_bfgs_b")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)  # the noise at its bound
        return gp.fit(x, y - y.mean())


def test_kept_distance_likelihood_is_scikit_learns(data):
    """The fit's objective (distances computed once) is scikit-learn's log
    marginal likelihood and gradient, at the start, near bounds and far off."""
    from udqd._gp_likelihood import MaternLikelihood

    x, _, c = data
    y = c[:, 0] - c[:, 0].mean()
    gp = _sklearn_gp(x, c[:, 0], theta=np.zeros(3))
    lml = MaternLikelihood(x, y, 1e-10)
    l0 = np.log(mean_pairwise_distance(x))
    for theta in ([np.log(np.var(y)), l0, np.log(0.01)], [0.0, l0 - 4.6, np.log(1e-6)], [5.0, l0 + 4.6, 2.0], [-3.0, l0 + 1.0, -8.0]):
        want, want_grad = gp.log_marginal_likelihood(np.array(theta), eval_gradient=True)
        got, got_grad = lml(theta)
        assert got == pytest.approx(want, rel=1e-11)
        np.testing.assert_allclose(got_grad, want_grad, rtol=1e-8, atol=1e-9 * np.abs(want_grad).max())


def test_kept_distance_likelihood_of_a_singular_kernel():
    """A kernel matrix that is not positive definite gives −inf, as in
    scikit-learn (which the search then steps away from)."""
    from udqd._gp_likelihood import MaternLikelihood

    x = np.zeros((4, 3))  # identical genomes: rank one without noise
    lml, grad = MaternLikelihood(x, np.array([1.0, -1.0, 0.5, -0.5]), 0.0)([0.0, 0.0, -np.inf])
    assert lml == -np.inf and np.array_equal(grad, np.zeros(3))


def test_fit_reaches_scikit_learns_optimum(data, tsne_coords):
    """T̂'s hyperparameters are those scikit-learn's own fit finds, to the
    search's tolerance, with a likelihood as high (to 1e-8)."""
    x = data[0]
    ours = ProjectionModel.fit(x, tsne_coords)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        ref = ProjectionModel.fit(x, tsne_coords, sklearn_objective=True)
    for c, gp in enumerate(ref._sklearn_models()):
        got = [ours.signal_variances[c], ours.length_scales[c], ours.noise[c]]
        np.testing.assert_allclose(got, [ref.signal_variances[c], ref.length_scales[c], ref.noise[c]], rtol=1e-4)
        best = gp.log_marginal_likelihood_value_
        assert gp.log_marginal_likelihood(np.log(got)) >= best - 1e-8 * abs(best)


def test_projection_model_rejects_bad_input(data):
    x, _, c = data
    with pytest.raises(ValueError):
        ProjectionModel.fit(x, c[:-1])
    with pytest.raises(ValueError):
        ProjectionModel.fit(x, c[:, :1])
    with pytest.raises(ValueError, match="identical"):
        ProjectionModel.fit(np.ones((5, 3)), np.zeros((5, 2)))
    model = ProjectionModel.fit(x[:20], c[:20])
    with pytest.raises(ValueError):
        model.predict(x[:3, :5])
    with pytest.raises(ValueError, match="finite"):
        model.predict(np.full((2, x.shape[1]), np.inf))


# -- decision and drift -------------------------------------------------------


def test_drift_on_members(decision, data):
    x, lab, _ = data
    d = decision.drift(x)
    assert d.shape == (len(x),)
    # On T̂(member): zero/one up to the GP's residual.
    assert d[lab == 0].max() < 0.1
    assert d[lab != 0].min() > 0.9
    exact = decision.drift(x, exact_members=True)
    np.testing.assert_array_equal(exact[lab == 0], 0.0)
    np.testing.assert_array_equal(exact[lab != 0], 1.0)
    np.testing.assert_array_equal(decision.drift_sklearn(x, exact_members=True), exact)


def test_drift_in_unit_interval_and_equal_to_sklearn(decision, data):
    x = data[0]
    rng = np.random.default_rng(9)
    q = np.vstack([
        x[rng.integers(0, len(x), 100)] + 0.2 * rng.standard_normal((100, x.shape[1])),
        rng.uniform(-3, 3, (200, x.shape[1])),
        1e3 * rng.standard_normal((5, x.shape[1])),  # far away: T̂ → the mean
    ])
    d = decision.drift(q)
    assert np.all((d >= 0) & (d <= 1))
    np.testing.assert_allclose(d, decision.drift_sklearn(q), rtol=0, atol=1e-8)
    assert decision.drift(q[:0]).shape == (0,)


def test_drift_rows_independent_of_batch(decision, data):
    q = data[0][:70] + 0.01
    whole = decision.drift(q)
    parts = np.concatenate([decision.drift(q[i : i + 1]) for i in range(len(q))])
    np.testing.assert_array_equal(whole, parts)


def test_decision_fit_projects_and_validates(data, tsne_coords):
    x, lab, _ = data
    dec = Decision.fit(x, lab == 1, variant="udhm", seed=0, iteration=3)
    np.testing.assert_array_equal(dec.coords, tsne_coords)
    assert dec.iteration == 3 and dec.variant == "udhm" and dec.active and dec.penalizes
    with pytest.raises(ValueError, match="empty"):
        Decision.fit(x, np.zeros(len(x), bool), coords=tsne_coords)
    with pytest.raises(ValueError, match="every member"):
        Decision.fit(x, np.ones(len(x), bool), coords=tsne_coords)
    with pytest.raises(ValueError, match="shape"):
        Decision.fit(x, (lab == 0)[:-1], coords=tsne_coords)
    with pytest.raises(ValueError, match="rows"):
        Decision.fit(x, lab == 0, coords=tsne_coords[:-1])
    with pytest.raises(ValueError, match="variant"):
        Decision.fit(x, lab == 0, coords=tsne_coords, variant="udqd")
    with pytest.raises(ValueError, match="penalty_weight"):
        Decision.fit(x, lab == 0, coords=tsne_coords, penalty_weight=-1)
    with pytest.raises(ValueError):
        dec.drift(x[:, :3])


def test_decision_arrays_roundtrip(decision, data):
    x = data[0]
    d = decision.to_arrays()
    assert all(isinstance(v, np.ndarray) and v.dtype != object for v in d.values())
    buf = io.BytesIO()
    np.savez(buf, **d)
    buf.seek(0)
    with np.load(buf, allow_pickle=False) as f:
        back = Decision.from_arrays(f)
    assert (back.variant, back.penalty_weight, back.iteration, back.active) == (decision.variant, decision.penalty_weight, decision.iteration, decision.active)
    np.testing.assert_array_equal(back.selected, decision.selected)
    q = x[::5] + 0.03
    np.testing.assert_array_equal(back.drift(q), decision.drift(q))
    with pytest.raises(ValueError, match="format"):
        Decision.from_arrays({**d, "format": np.array("something else")})


# -- penalised objective ---------------------------------------------------------


def test_penalties_add_and_retracting_removes(data):
    x, lab, c = data
    d1 = Decision.fit(x, lab == 0, coords=c, penalty_weight=2.0, variant="udhm")
    d2 = Decision.fit(x, lab != 2, coords=c, penalty_weight=0.5, variant="combined")
    rng = np.random.default_rng(2)
    q = x[rng.integers(0, len(x), 25)] + 0.3 * rng.standard_normal((25, x.shape[1]))
    f = rng.uniform(1, 2, 25)
    p1 = 2.0 * d1.drift(q)
    p2 = 0.5 * d2.drift(q)
    new, pen = penalized_objective(f, q, [d1, d2])
    np.testing.assert_allclose(pen, p1 + p2, rtol=1e-14)
    np.testing.assert_allclose(new, f * (1 + p1 + p2), rtol=1e-14)
    new_max, pen_max = penalized_objective(f, q, [d1, d2], minimize=False)
    np.testing.assert_allclose(new_max, f * (1 - p1 - p2), rtol=1e-14)
    np.testing.assert_array_equal(pen_max, pen)
    d2.active = False
    new, pen = penalized_objective(f, q, [d1, d2])
    np.testing.assert_array_equal(pen, p1)
    np.testing.assert_allclose(new, f * (1 + p1), rtol=1e-14)
    d2.active = True
    # Non-penalising variants add nothing.
    d3 = Decision(model=d1.model, coords=d1.coords, genomes=d1.genomes, selected=d1.selected, variant="seeding")
    d4 = Decision(model=d1.model, coords=d1.coords, genomes=d1.genomes, selected=d1.selected, variant="none")
    new, pen = penalized_objective(f, q, [d3, d4])
    np.testing.assert_array_equal(pen, 0.0)
    np.testing.assert_array_equal(new, f)
    new, pen = penalized_objective(f, q, [])
    np.testing.assert_array_equal(new, f)
    with pytest.raises(ValueError):
        penalized_objective(f[:-1], q, [d1])
    with pytest.raises(TypeError):
        penalized_objective(f, q, ["not a decision"])


def test_selected_members_are_not_penalised(decision, data):
    x, lab, _ = data
    f = np.ones(len(x))
    new, pen = penalized_objective(f, x, [decision], minimize=True)
    assert pen[lab == 0].max() < 0.1 * decision.penalty_weight
    assert pen[lab != 0].min() > 0.9 * decision.penalty_weight


def test_exports():
    # Every advertised name exists (and the two model classes are among them).
    assert {"Decision", "ProjectionModel"} <= set(udqd.__all__)
    missing = [n for n in udqd.__all__ if not hasattr(udqd, n)]
    assert missing == []


def test_duplicate_genomes_fit(data):
    """Near-duplicate genomes do not make the kernel matrix singular."""
    x, lab, c = data
    xd = np.vstack([x[:40], x[:40], x[:40] + 1e-12])
    cd = np.vstack([c[:40], c[:40] + 0.01, c[:40]])
    dec = Decision.fit(xd, np.concatenate([lab[:40] == 0] * 3), coords=cd)
    assert np.all(np.isfinite(dec.model.alpha))
    d = dec.drift(xd)
    assert np.all((d >= 0) & (d <= 1))
    np.testing.assert_allclose(d, dec.drift_sklearn(xd), atol=1e-8)


def test_drift_independent_of_threads(decision, data):
    x = data[0]
    rng = np.random.default_rng(4)
    q = x[rng.integers(0, len(x), 2000)] + 0.1 * rng.standard_normal((2000, x.shape[1]))  # parallel path
    try:
        udqd.set_num_threads(1)
        one = decision.drift(q)
        udqd.set_num_threads(2)
        two = decision.drift(q)
    finally:
        udqd.set_num_threads(0)
    np.testing.assert_array_equal(one, two)
