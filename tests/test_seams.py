"""The extension points: the Task protocol and the registry, variants as
data, the archive base (state dispatch, threads, sizes), and the modules'
import graph."""

import ast
import threading
from pathlib import Path

import numpy as np
import pytest

import udqd
from udqd import variants
from udqd.tasks import BaseTask, FunctionTask, Task, TaskResult, TaskSettings, registry

PKG = Path(udqd.__file__).resolve().parent


# -- tasks -----------------------------------------------------------------------


def test_registry_names_and_settings():
    assert {"planning", "control"} <= set(registry.names())
    assert registry.settings("planning").penalty_weight == 10.0
    assert registry.settings("control").penalty_weight == 200.0
    assert registry.settings("control").init == "sobol"
    t = registry.make("control", heading_deg=90.0)
    assert isinstance(t, udqd.tasks.Neurocontrol) and t.heading_deg == 90.0
    assert isinstance(t, Task)
    with pytest.raises(ValueError, match="unknown task"):
        registry.make("nope")
    with pytest.raises(ValueError, match="does not take"):
        registry.make("planning", heading_deg=3.0)
    with pytest.raises(ValueError, match="cannot load the task factory"):
        registry.make("no_such_module_xyz:f")


def _sphere(dim: int = 3):
    return FunctionTask(lambda x: (np.sum(x**2, 1), (x[:, :2] + 1) / 2), dim, -1, 1)


def test_make_from_module_factory_and_rebuild_from_spec():
    t = registry.make("udqd.tasks:PathPlanning", n_nodes=5)
    assert t.n_nodes == 5 and t.spec()["n_nodes"] == 5
    spec = registry.task_spec(t)
    with pytest.raises(registry.SavedTaskError, match="pass --task udqd.tasks:PathPlanning"):
        registry.from_spec(spec)  # a saved file never names code to run: the user names it
    back = registry.from_spec(spec, given="udqd.tasks:PathPlanning")
    assert back.spec() == t.spec()
    c = registry.from_spec(udqd.tasks.Neurocontrol(heading_deg=150.0).spec())
    assert c.heading_deg == 150.0
    other = udqd.tasks.PathPlanning(udqd.Maze((100, 100), (50, 50), [np.array([[10.0, 10.0], [20.0, 10.0]])]))
    with pytest.raises(ValueError, match="cannot rebuild"):
        registry.from_spec(other.spec())
    with pytest.raises(registry.SavedTaskError, match="type 'Unknown', which is not built in"):
        registry.from_spec({"type": "Unknown"})
    with pytest.raises(ValueError, match="cannot rebuild"):
        registry.from_spec("PathPlanning")
    assert registry.check_name("control") == "control"
    with pytest.raises(ValueError, match="unknown task"):
        registry.check_name("arm:PlanarArm")


def test_session_load_without_the_task(tmp_path):
    s = udqd.DesignSession(udqd.tasks.PathPlanning(n_nodes=4), seed=0, dims=(5, 5), n_init=30)
    s.illuminate(3, progress=False)
    s.save(tmp_path)
    back = udqd.DesignSession.load(tmp_path)
    assert back.task.n_nodes == 4 and len(back.archive) == len(s.archive)


def test_protocol_is_checked():
    class NotATask:
        solution_dim = 2

    with pytest.raises(TypeError, match="not a udqd task.*lower_bounds"):
        udqd.MapElites(NotATask())


class _Line(BaseTask):
    """A hand-worked task: objective = x0, measure = x1."""

    minimize = False
    measure_ranges = ((0.0, 1.0),)
    extra_fields = {}
    settings = TaskSettings(n_init=5, batch_size=4, mutation_rate=0.1, dims=(4,), perplexity=5.0,
                            penalty_weight=3.0)

    def __init__(self):
        super().__init__(2, 0.0, 1.0)

    def evaluate(self, solutions):
        x = self.check_solutions(solutions)
        return TaskResult(x[:, 0], x[:, 1:2], np.ones(len(x), bool))


def test_task_settings_are_the_defaults():
    me = udqd.MapElites(_Line(), seed=0)
    assert (me.batch_size, me.n_init, me.mutation_rate) == (4, 5, 0.1)
    assert me.archive.dims == (4,) and not me.archive.minimize
    s = udqd.DesignSession(_Line())
    assert s.penalty_weight == 3.0 and s.perplexity == 5.0
    assert _Line.default_penalty_weight == 3.0 and udqd.tasks.PathPlanning.default_penalty_weight == 10.0
    assert udqd.tasks.Neurocontrol().map_elites_defaults["init"] == "sobol"
    with pytest.raises(Exception):
        _Line.settings.penalty_weight = 1.0  # frozen


def test_qd_score_is_positive_for_the_minimised_maze_tasks():
    me = udqd.MapElites(udqd.tasks.PathPlanning(), n_init=50, seed=0)
    me.run(2, progress=False)
    st = me.archive.stats
    assert me.archive.qd_score_offset == 4000.0
    assert st.qd_score == pytest.approx(np.sum(4000.0 - me.archive.data()["objective"]))
    assert st.qd_score > 0


# -- variants ---------------------------------------------------------------------


def test_variants_are_data():
    assert variants.names() == ("none", "udhm", "seeding", "combined", "feasibility", "combined-feasibility",
                                "drift-first", "combined-drift-first", "calibrated", "combined-calibrated",
                                "strict", "combined-strict", "combined-gated", "pareto", "combined-pareto")
    assert variants.PAPER_VARIANTS == variants.names()[:4]
    assert variants.penalising() == ("udhm", "combined") + variants.names()[4:]
    assert [variants.get(v).seeds for v in variants.names()] == [False, False, True, True, False, True,
                                                                 False, True, False, True, False, True, True,
                                                                 False, True]
    assert [variants.get(v).rule for v in variants.penalising()] == \
        ["weighted"] * 2 + ["feasibility"] * 2 + ["lexicographic"] * 2 + ["calibrated"] * 2 + ["feasibility"] * 2 + \
        ["weighted"] + ["pareto"] * 2
    assert [variants.get(v).gate for v in variants.penalising()] == [False] * 8 + [True] * 3 + [False] * 2
    with pytest.raises(ValueError, match="gate needs a drift"):
        variants.Variant("gate-only", penalizes=False, seeds=True, description="x", gate=True)
    with pytest.raises(ValueError, match="variant must be one of"):
        variants.get("bogus")
    with pytest.raises(ValueError, match="exists already"):
        variants.register(variants.Variant("udhm", True, False, "again"))


def test_a_new_variant_works_in_a_session():
    v = variants.register(variants.Variant("seed-only-test", penalizes=False, seeds=True, description="test"),
                          replace=True)
    try:
        s = udqd.DesignSession(_sphere(), seed=0, dims=(6, 6), n_init=60)
        s.illuminate(5, progress=False)
        mask = np.zeros(len(s.archive), bool)
        mask[: len(mask) // 2] = True
        dec = s.select(mask, variant=v.name)
        assert dec.seeds and not dec.penalizes
        assert len(s.archive) == int(mask.sum())  # seeded with the selection
    finally:
        variants._VARIANTS.pop(v.name)


# -- archives ---------------------------------------------------------------------


def test_state_dispatch():
    a = udqd.GridArchive(2, (3, 3), epsilon=1e-3)
    a.add([[0.0, 0.0]], [1.0], [[0.5, 0.5]])
    b = udqd.archives.from_state(a.state())
    assert type(b) is udqd.archives.GridArchive and b.epsilon == 1e-3
    with pytest.raises(ValueError, match="no 'format'"):
        udqd.archives.from_state({})
    with pytest.raises(ValueError, match="format 'x'"):
        udqd.archives.from_state({"format": np.array("x")})
    c = a.copy_empty(extra_fields={"tag": ((), np.int64)})
    assert len(c) == 0 and c.epsilon == 1e-3 and c.dims == (3, 3) and "tag" in c.extra_fields


def test_sizes_are_checked_before_allocating():
    import time

    with pytest.raises(ValueError, match="dims.*cells"):
        udqd.GridArchive(2, dims=(2**64,))
    with pytest.raises(MemoryError, match=r"would need \d+\.\d GB"):
        udqd.GridArchive(14, dims=(10**6, 10**6))
    with pytest.raises(TypeError):
        udqd.GridArchive(2, dims=(2.5, 3))
    t0 = time.perf_counter()
    a = udqd.GridArchive(14, dims=(3000, 3000))  # 9e6 cells: storage is zeroed lazily
    assert time.perf_counter() - t0 < 5 and len(a) == 0
    a.add([[1.0] * 14], [1.0], [[0.5, 0.5]])
    assert len(a) == 1


def test_concurrent_adds_and_reads_are_serialised():
    rng = np.random.default_rng(0)
    a = udqd.GridArchive(3, (50, 50))
    batches = [(rng.normal(size=(20000, 3)), rng.normal(size=20000), rng.uniform(0, 1, (20000, 2)))
               for _ in range(8)]
    errors, seen = [], []

    def add(b):
        try:
            a.add(*b)
        except Exception as exc:  # pragma: no cover - the failure this test looks for
            errors.append(exc)

    def read():
        for _ in range(200):
            try:
                n, st = len(a), a.stats
                assert st.num_elites <= a.cells
                d = a.data()
                seen.append((n <= a.cells, len(d["index"]) == len(d["objective"])))
            except Exception as exc:  # pragma: no cover
                errors.append(exc)

    threads = [threading.Thread(target=add, args=(b,)) for b in batches] + [threading.Thread(target=read)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert all(all(s) for s in seen)
    ref = udqd.GridArchive(3, (50, 50))
    for b in batches:  # the elites are the best per cell, whatever the order of the batches
        ref.add(*b)
    np.testing.assert_array_equal(np.sort(a.data()["objective"]), np.sort(ref.data()["objective"]))


# -- the import graph -------------------------------------------------------------


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path, modules: set) -> set:
    """udqd modules ``path`` imports anywhere (module level or in functions)."""
    me = _module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = set()
    tree = ast.parse(path.read_text())
    for node in list(tree.body):  # code under `if __name__ == "__main__":` runs only as a script
        if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test):
            tree.body.remove(node)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name in modules}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                sub = f"{target}.{a.name}"
                if sub in modules:
                    out.add(sub)
                elif target in modules:
                    out.add(target)
    out.discard(me)
    return out


def test_no_import_circle():
    files = [p for p in PKG.rglob("*.py")]
    modules = {_module_name(p) for p in files} | {"udqd._core"}  # the Rust extension
    graph = {_module_name(p): _imports(p, modules) for p in files}
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                cycles.append(stack[stack.index(n):] + [n])
            elif n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not cycles, "import circles: " + "; ".join(" -> ".join(c) for c in cycles)


# -- selections -------------------------------------------------------------------


def test_selectors_for_any_task():
    from udqd.metrics import selection_metrics
    from udqd.users import LikeSelection, Mask, Where

    s = udqd.DesignSession(_sphere(), seed=0, dims=(6, 6), n_init=80)
    s.illuminate(5, progress=False)
    right = Where(lambda d: d["measures"][:, 0] > 0.5, "right")
    mask = right(s.archive)
    m = selection_metrics(s.archive, right)
    assert m["correct"] == pytest.approx(100 * mask.sum() / 36)
    assert m["incorrect"] == pytest.approx(100 * (~mask).sum() / 36)
    with pytest.raises(ValueError, match="one entry per elite"):
        Mask(mask[:-1])(s.archive)
    dec = s.select(mask, variant="none")
    assert np.array_equal(LikeSelection(dec)(s.archive), mask)  # on its own archive: the selection
    with pytest.raises(ValueError, match="ExitSelector needs a maze task"):
        selection_metrics(s.archive, 1)
    with pytest.raises(ValueError, match="predicate's result"):
        Where(lambda d: d["objective"][:2] > 0)(s.archive)
