"""The Rust task seam: a task evaluated by a ``udqd._core.Task`` declares
its extras in Rust, and any such task that keeps the core's evaluation gets
the one-call Rust generation (chosen by what the task is, not by a list)."""

import numpy as np
import udqd
from udqd import _core
from udqd.tasks.base import TaskSettings
from udqd.tasks.rust_task import RustTask, core_describes, generation_core


class Paths(RustTask):
    """A task of its own on the Rust path planner: not a maze task class."""

    settings = TaskSettings(n_init=50, batch_size=16)

    def __init__(self):
        maze = udqd.Maze.multimodal()
        self._task = _core.PathPlanning(maze._core, 3)
        super().__init__(6, -200.0, 200.0)


def test_the_rust_task_declares_its_extras():
    core = udqd.tasks.PathPlanning()._task
    assert core.extra_fields == [("exits", [3], "int64"), ("escaped", [], "bool")]
    assert core.has_descriptors
    ev = core.evaluate(np.zeros((2, 14)))
    assert isinstance(ev, _core.Evaluation)
    assert sorted(ev.extras) == ["escaped", "exits"]
    assert ev.extras["exits"].dtype == np.int64 and ev.extras["exits"].shape == (2, 3)
    assert ev.extras["escaped"].dtype == np.bool_ and ev.extras["escaped"].shape == (2,)
    assert ev.valid.shape == (2,) and ev.measures.shape == (2, 2) and ev.descriptors is None
    d = core.evaluate_with_descriptors(np.zeros((2, 14)), 4)
    assert d.descriptors.shape == (2, 8)
    np.testing.assert_array_equal(d.objective, ev.objective)


def test_a_new_rust_task_gets_the_one_call_generation():
    task = Paths()
    assert task.extra_fields == {"exits": ((3,), np.dtype(np.int64)), "escaped": ((), np.dtype(np.bool_))}
    assert generation_core(task) is task._task
    assert not core_describes(task)  # no descriptor_points: descriptors are not the core's
    me = udqd.MapElites(task, seed=1)
    assert me._core_task is task._task
    me.run(5, progress=False)
    d = me.archive.data("dict")
    again = task.evaluate(d["solution"])
    np.testing.assert_array_equal(again.objective, d["objective"])
    np.testing.assert_array_equal(again.extras["exits"], d["exits"])
    np.testing.assert_array_equal(again.extras["escaped"], d["escaped"])


def test_tasks_that_evaluate_their_own_way_keep_the_python_loop():
    class Own(Paths):
        def evaluate(self, solutions):
            return super().evaluate(solutions)

    class OtherExtras(Paths):
        extra_fields = {"exits": ((3,), np.int64)}

    assert generation_core(Own()) is None
    assert generation_core(OtherExtras()) is None
    assert generation_core(udqd.tasks.FunctionTask(lambda x: (x[:, 0], x[:, :2]), 2, 0, 1)) is None


def test_the_generation_step_is_named():
    task = udqd.tasks.PathPlanning()
    me = udqd.MapElites(task, seed=0, n_init=50)
    me.initialize()
    g = _core.Generation(task._task, 8, 10, np.full(14, 20.0), task.lower_bounds, task.upper_bounds)
    with me.archive._lock:
        s = g.step(me.archive._core, 3, 0.5, False)
    assert isinstance(s, _core.GenerationStep)
    k = len(s.objective)
    assert s.solutions.shape == (k, 14) and s.status is None and s.index is None and s.kept is None
    assert s.extras["exits"].shape == (k, 3) and s.descriptors is None and s.evaluated >= 8
