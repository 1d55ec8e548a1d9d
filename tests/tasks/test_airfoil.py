"""The airfoil task: PARSEC geometry against independent numbers, the
batched NeuralFoil call against NeuralFoil's own, bad input, XFOIL as a
child process (its FPE shim, a missing program, timeouts), determinism."""

import os
import sys

import numpy as np
import pytest

import udqd
from udqd.drawing import Polylines, check_drawings
from udqd.tasks import registry
from udqd.tasks.airfoil import Airfoil, drag_fit, drag_fitness, parsec
from udqd.tasks.airfoil.task import DESCRIPTOR_STATIONS
from udqd.tasks.airfoil import neuralfoil as nf
from udqd.tasks.airfoil import xfoil as xf
from udqd.users import AboveQuantile

pytest.importorskip("neuralfoil")
asb = pytest.importorskip("aerosandbox")

XFOIL = xf.shutil.which("xfoil")
# CI sets UDQD_REQUIRE_XFOIL=1: there a missing XFOIL fails instead of skipping.
REQUIRE_XFOIL = os.environ.get("UDQD_REQUIRE_XFOIL") == "1"
needs_xfoil = pytest.mark.skipif(XFOIL is None and not REQUIRE_XFOIL,
                                 reason="XFOIL is not installed (apt-get install xfoil)")


@pytest.fixture(scope="module")
def task():
    return Airfoil()


def random_genes(n, seed=0):
    return np.random.default_rng(seed).uniform(0, 1, (n, len(parsec.GENE_NAMES)))


def naca4_thickness(x, t=0.12):
    """NACA 4-digit half thickness (open trailing edge, 0.1015 x^4)."""
    return 5 * t * (0.2969 * np.sqrt(x) - 0.1260 * x - 0.3516 * x**2 + 0.2843 * x**3 - 0.1015 * x**4)


# -- geometry ----------------------------------------------------------------


def test_naca0012_area_through_the_area_code():
    x = parsec.cosspace(2001)
    yt = naca4_thickness(x)
    outline = np.concatenate([np.stack([x[::-1], yt[::-1]], 1), np.stack([x[1:], -yt[1:]], 1)])
    # 0.0821 of chord²; exactly ∫ 2 y_t dx = 10 t (0.2969·2/3 − 0.126/2 − 0.3516/3 + 0.2843/4 − 0.1015/5)
    exact = 10 * 0.12 * (0.2969 * 2 / 3 - 0.126 / 2 - 0.3516 / 3 + 0.2843 / 4 - 0.1015 / 5)
    assert parsec.area(outline) == pytest.approx(0.0821, abs=2e-4)
    assert parsec.area(outline) == pytest.approx(exact, rel=1e-5)


def test_base_is_the_rae2822():
    x, zu, zl = parsec.surfaces(parsec.BASE_GENOME[None])
    rae = asb.Airfoil("rae2822")
    up, lo = rae.upper_coordinates()[::-1], rae.lower_coordinates()
    # AeroSandbox's RAE2822 coordinates, independent of SAIL's fit
    assert parsec.area(parsec.outline(x, zu, zl))[0] == pytest.approx(rae.area(), rel=0.01)
    assert np.max(np.abs(np.interp(x, up[:, 0], up[:, 1]) - zu[0])) < 0.004
    assert np.max(np.abs(np.interp(x, lo[:, 0], lo[:, 1]) - zl[0])) < 0.004
    assert parsec.validity(parsec.BASE_GENOME[None], x, zu, zl)[0]


def test_crests_read_back_from_the_coordinates():
    g = random_genes(200, seed=3)
    x, zu, zl = parsec.surfaces(g)
    valid = parsec.validity(g, x, zu, zl)
    assert 0.2 < valid.mean() < 0.9
    p = parsec.physical(g)
    # PARSEC's conditions hold at the crest: z(X) = Z exactly, z'(X) = 0
    for k, (xi, zi, sign) in enumerate(((1, 2, 1), (5, 6, -1))):
        a = parsec.coefficients(p)[k]
        e = np.arange(1, 12, 2) / 2
        z = sign * np.sum(a * p[:, [xi]] ** e, axis=1)
        dz = np.sum(a * e * p[:, [xi]] ** (e - 1), axis=1)
        np.testing.assert_allclose(z, p[:, zi], atol=1e-12)
        np.testing.assert_allclose(dz, 0, atol=1e-10)
    # ... and a valid shape's highest point read back from a fine grid is that crest
    fine = np.linspace(0, 1, 20001)
    xf_, zuf, zlf = parsec.surfaces(g[valid], fine)
    c = parsec.crests(xf_, zuf, zlf)
    np.testing.assert_allclose(c[:, 1], p[valid, 2], atol=1e-7)
    np.testing.assert_allclose(c[:, 3], p[valid, 6], atol=1e-7)
    assert np.max(np.abs(c[:, 0] - p[valid, 1])) < 5e-3
    assert np.max(np.abs(c[:, 2] - p[valid, 5])) < 5e-3


def test_crossing_surfaces_are_invalid():
    g = parsec.BASE_GENOME.copy()[None]
    g[0, 2], g[0, 6] = 0.0, 1.0  # the thinnest upper crest above the highest lower one
    g[0, 8], g[0, 9] = 1.0, 0.0  # trailing-edge wedge at its most negative
    x, zu, zl = parsec.surfaces(g)
    assert not parsec.validity(g, x, zu, zl)[0]


def test_rust_geometry_equals_numpys():
    """udqd._core's PARSEC geometry (what SAIL's acquisition uses) against
    the numpy reference: the base, a crossing shape and random shapes."""
    cross = parsec.BASE_GENOME.copy()
    cross[[2, 6, 8, 9]] = 0.0, 1.0, 1.0, 0.0
    g = np.vstack([parsec.BASE_GENOME, cross, np.zeros(10), np.ones(10), random_genes(5000, seed=4)])
    with np.errstate(all="ignore"):
        x, zu, zl = parsec.surfaces(g)
        valid = parsec.validity(g, x, zu, zl)
        area = parsec.area(parsec.outline(x, zu, zl))
    rv, ra = udqd._core.parsec_shapes(g)
    assert rv.dtype == bool and rv[0] and not rv[1] and 0.2 < rv.mean() < 0.9
    np.testing.assert_array_equal(rv, valid)
    np.testing.assert_allclose(ra, area, rtol=0, atol=1e-12)
    ru, rl = udqd._core.parsec_surfaces(g)
    np.testing.assert_allclose(ru, zu, rtol=0, atol=1e-11)
    np.testing.assert_allclose(rl, zl, rtol=0, atol=1e-11)
    # any chord stations, e.g. the behaviour descriptor's
    ru, rl = udqd._core.parsec_surfaces(g[:50], DESCRIPTOR_STATIONS)
    _, zu, zl = parsec.surfaces(g[:50], DESCRIPTOR_STATIONS)
    np.testing.assert_allclose(np.hstack([ru, rl]), np.hstack([zu, zl]), rtol=0, atol=1e-11)
    # each shape on its own: the same numbers alone as in a batch
    one = udqd._core.parsec_shapes(g[7:8])
    assert one[0][0] == rv[7] and one[1][0] == ra[7]


def test_rust_geometry_refuses_bad_genes():
    g = random_genes(3)
    for bad, word in ((np.where(np.eye(3, 10, dtype=bool), 1.5, g), "in \\[0, 1\\]"),
                      (np.full((2, 10), np.nan), "in \\[0, 1\\]"), (g[:, :9], "10")):
        with pytest.raises(ValueError, match=word):
            udqd._core.parsec_shapes(bad)
    with pytest.raises(ValueError, match="stations"):
        udqd._core.parsec_surfaces(g, np.array([0.5, 1.5]))
    v, a = udqd._core.parsec_shapes(np.empty((0, 10)))
    assert v.shape == a.shape == (0,)


# -- the task ----------------------------------------------------------------


def test_registered_and_rebuilt_from_its_spec(task):
    assert "airfoil" in registry.names()
    t = registry.make("airfoil")
    assert t.spec() == task.spec() == {"type": "Airfoil", "solver": "neuralfoil", "re": 1e6, "alpha": 2.7,
                                       "model_size": "xlarge"}
    assert registry.from_spec(t.spec()).spec() == t.spec()
    assert registry.settings("airfoil").dims == (25, 25)


def test_bad_input_is_refused(task):
    g = random_genes(3)
    for bad, word in ((np.where(np.eye(3, 10, dtype=bool), 1.5, g), "rLeUp"), (g - 1, "gene"),
                      (np.full((2, 10), np.nan), "finite"), (g[:, :9], "10")):
        with pytest.raises(ValueError, match=word):
            task.evaluate(bad)
    with pytest.raises(ValueError, match="solver"):
        Airfoil("panel")
    with pytest.raises(ValueError, match="Mach"):
        Airfoil(mach=0.5)
    with pytest.raises(ValueError, match="model_size"):
        Airfoil(model_size="huge")
    with pytest.raises(ValueError, match="min_confidence"):
        Airfoil(min_confidence=2)


def test_invalid_shapes_never_reach_the_solver(task, monkeypatch):
    g = random_genes(64, seed=1)
    _, _, _, valid = task.geometry(g)
    assert 0 < valid.sum() < len(g)
    task.base  # the reference shape is solved once, beforehand
    seen = []
    real = task.solve

    def spy(outlines):
        seen.append(len(outlines))
        return real(outlines)

    monkeypatch.setattr(task, "solve", spy)
    res = task.evaluate(g)
    assert seen == [valid.sum()]
    np.testing.assert_array_equal(res.valid, valid)
    assert np.all(np.isnan(res.objective[~valid])) and np.all(res.extras["status"][~valid] == 1)
    assert task.reasons(res)[int(np.flatnonzero(~valid)[0])] == "invalid geometry"
    assert np.all(res.objective[valid] >= 0)


def test_objective_is_sails_drag_fit_negated(task):
    g = random_genes(64, seed=2)
    r = task.evaluate(g)
    ok = r.valid
    b = task.base
    np.testing.assert_allclose(r.extras["drag_fit"][ok],
                               drag_fit(r.cd[ok], r.cl[ok], r.area[ok], b["area"], b["cl"]))
    # where SAIL's penalties keep their sign (its squared lift penalty grows
    # again for a lift off by more than cL0; the task clips both at 0)
    sane = ok & (np.abs(r.area - b["area"]) < b["area"]) & (np.abs(r.cl - b["cl"]) < b["cl"])
    assert sane.sum() > 10
    np.testing.assert_allclose(r.objective[sane], -r.extras["drag_fit"][sane])
    np.testing.assert_allclose(r.measures[ok], g[ok][:, [1, 2]])
    # the base itself: no penalty, −log(cD)
    assert drag_fitness(b["cd"], b["cl"], b["area"], b["area"], b["cl"]) == pytest.approx(-np.log(b["cd"]))
    # lift above the base's is not rewarded; an area over twice the base's scores 0, not a negative product
    assert drag_fitness(0.01, 2 * b["cl"], b["area"], b["area"], b["cl"]) == pytest.approx(-np.log(0.01))
    assert drag_fitness(0.01, b["cl"], 2.5 * b["area"], b["area"], b["cl"]) == 0.0


def test_batched_neuralfoil_equals_its_own_call(task):
    import neuralfoil

    g = random_genes(40, seed=4)
    o = task.outlines(g)[task.geometry(g)[3]][:6]
    ours = nf.evaluate(o, alpha=2.7, re=1e6)
    for i, c in enumerate(o):
        ref = neuralfoil.get_aero_from_coordinates(c, alpha=2.7, Re=1e6, model_size="xlarge")
        for k in ("CL", "CD", "analysis_confidence"):
            assert ours[k][i] == pytest.approx(float(ref[k][0]), rel=1e-9)


def test_low_confidence_can_be_made_invalid():
    g = random_genes(64, seed=5)
    kept = Airfoil().evaluate(g)
    cut = float(np.nanmedian(kept.confidence))
    strict = Airfoil(min_confidence=cut).evaluate(g)
    low = kept.valid & (kept.confidence < cut)
    assert low.any()
    assert not strict.valid[low].any() and np.all(strict.extras["status"][low] == 2)
    np.testing.assert_array_equal(strict.valid, kept.valid & ~low)


def test_draw_and_descriptor(task):
    g = random_genes(5, seed=6)
    d = check_drawings(udqd.drawing.draw(task, g), 5)
    assert all(isinstance(p, Polylines) and p.closed and p.bounds == d[0].bounds for p in d)
    line = d[0].lines[0]
    np.testing.assert_array_equal(line[0], line[-1])
    assert line[:, 0].min() >= d[0].bounds[0] and line[:, 0].max() <= d[0].bounds[1]
    res = task.evaluate_descriptors(g)
    assert res.descriptor.shape == (5, task.descriptor_dim) == (5, 32)


def test_draw_gives_closed_outlines_in_chord_units(task):
    g = random_genes(400, seed=8)
    g = np.vstack([parsec.BASE_GENOME, g[task.geometry(g)[3]][:50]])
    drawings = task.draw(g)
    assert len(drawings) == len(g)
    x0, x1, z0, z1 = drawings[0].bounds
    assert x0 < 0 < 1 < x1 and x1 - x0 < 1.1  # one chord, small margins
    for d, o in zip(drawings, task.outlines(g)):
        assert isinstance(d, Polylines) and d.closed and len(d.lines) == 1
        line = d.lines[0]
        np.testing.assert_array_equal(line[0], line[-1])  # closed: back to the trailing edge
        np.testing.assert_array_equal(line[:-1], o)
        assert line[:, 0].min() == pytest.approx(0.0, abs=1e-12)  # leading edge at the origin
        assert line[:, 0].max() == pytest.approx(1.0, abs=1e-12)  # trailing edge one chord behind
        assert np.all((line[:, 0] >= x0) & (line[:, 0] <= x1) & (line[:, 1] >= z0) & (line[:, 1] <= z1))
        # the drawn polygon encloses the shape's area (shoelace, chord²)
        shoelace = 0.5 * abs(np.sum(line[:-1, 0] * line[1:, 1] - line[1:, 0] * line[:-1, 1]))
        assert shoelace == pytest.approx(parsec.area(o[None])[0], rel=1e-9)
    assert drawings[0].lines[0][:, 1].max() == pytest.approx(0.0621, abs=0.003)  # the RAE2822 is 12 % thick
    assert task.draw(np.empty((0, 10))) == []


def test_deterministic_and_a_short_run(task):
    g = random_genes(32, seed=7)
    a, b = task.evaluate(g), task.evaluate(g)
    np.testing.assert_array_equal(a.objective, b.objective)
    runs = []
    for _ in range(2):
        me = udqd.MapElites(task, n_init=64, seed=3)
        me.run(3, progress=False)
        runs.append(me.archive.data("dict"))
    np.testing.assert_array_equal(runs[0]["solution"], runs[1]["solution"])
    assert set(runs[0]) >= {"cd", "cl", "area", "confidence", "status"}
    assert np.all(runs[0]["solution"] >= 0) and np.all(runs[0]["solution"] <= 1)


def test_nose_radius_selector_keeps_its_threshold(task):
    me = udqd.MapElites(task, n_init=64, seed=1)
    me.initialize()
    sel = AboveQuantile("solution", 0, 2 / 3)
    m = sel(me.archive)
    assert abs(m.mean() - 1 / 3) < 0.05
    t = sel.threshold
    me.run(2, progress=False)
    sel(me.archive)
    assert sel.threshold == t
    with pytest.raises(ValueError, match="column"):
        AboveQuantile("solution")(me.archive)
    # the command line's selector (--selector udqd.experiments.selections:nose_radius) is the same rule
    from udqd.experiments.selections import nose_radius, selector

    rle = me.archive.data("dict")["solution"][:, 0]
    mask = nose_radius(me.archive)
    np.testing.assert_array_equal(mask, rle >= np.quantile(rle, 2 / 3))
    np.testing.assert_array_equal(mask, selector("airfoil", 1)(me.archive))
    with pytest.raises(ValueError, match="rules"):
        selector("airfoil", 2)


def test_missing_neuralfoil_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "neuralfoil", None)
    with pytest.raises(ImportError, match=r"udqd\[airfoil\]"):
        Airfoil()


# -- XFOIL -------------------------------------------------------------------


def test_xfoil_missing_from_path_names_the_package(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(xf.XfoilNotFound, match="apt-get install xfoil"):
        Airfoil("xfoil")
    with pytest.raises(xf.XfoilNotFound, match="not an executable"):
        xf.find_xfoil(str(tmp_path / "xfoil"))


def test_fpe_shim_is_built_once_atomically(tmp_path):
    if xf._compiler() is None:
        pytest.skip("no C compiler")
    lib = xf.fpe_shim(tmp_path)
    assert lib.is_file() and lib.parent == tmp_path
    mtime = lib.stat().st_mtime_ns
    assert xf.fpe_shim(tmp_path) == lib and lib.stat().st_mtime_ns == mtime
    assert sorted(p.name for p in tmp_path.iterdir()) == [lib.name]  # no half-built leftovers


def test_fpe_shim_without_a_compiler_says_so(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-compiler")
    with pytest.raises(RuntimeError, match="C compiler"):
        xf.fpe_shim(tmp_path / "cache")


@needs_xfoil
def test_xfoil_on_the_base_and_its_failures(tmp_path):
    assert XFOIL is not None, "UDQD_REQUIRE_XFOIL=1 but XFOIL is not installed (apt-get install xfoil)"
    t = Airfoil("xfoil", workers=2)
    b = t.base  # the RAE2822 base, converged by the warm start
    assert b["cl"] == pytest.approx(0.4927, abs=0.01) and b["cd"] == pytest.approx(0.00765, rel=0.05)
    g = np.vstack([parsec.BASE_GENOME, random_genes(7, seed=8)])
    r = t.evaluate(g)
    assert r.valid[0] and r.objective[0] == pytest.approx(-np.log(b["cd"]))
    assert np.all(np.isnan(r.confidence))
    # the same flow in NeuralFoil gives a close lift
    assert Airfoil().base["cl"] == pytest.approx(b["cl"], abs=0.03)
    # a timeout and a crash are a reason, never an exception
    outline = t.outlines(parsec.BASE_GENOME[None])
    slow = xf.Xfoil(timeout=1e-3)
    assert slow.run(outline).reasons == ["timeout"]
    fake = tmp_path / "xfoil"
    fake.write_text("#!/bin/sh\nkill -SEGV $$\n")
    fake.chmod(0o755)
    assert xf.Xfoil(executable=str(fake)).run(outline).reasons == ["crashed"]
    fake.write_text("#!/bin/sh\ncat > /dev/null\n")
    assert xf.Xfoil(executable=str(fake)).run(outline).reasons == ["no output"]
