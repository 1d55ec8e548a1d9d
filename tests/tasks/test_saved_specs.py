"""A task's saved spec names its behaviour descriptor; files written before it
did (no ``descriptor`` field) load with the arc-length descriptor they were
made with, whatever the task's default is now."""

import json

import numpy as np
import pytest

import udqd
from udqd._io import StateError
from udqd.map_elites import check_task
from udqd.tasks import registry
from udqd.tasks.registry import from_spec, make_saved, saved_spec


def _without_descriptor(spec: dict) -> dict:
    return {k: v for k, v in spec.items() if k != "descriptor"}


def _write_the_old_way(directory):
    """Rewrite a saved session as files from before the descriptor was saved:
    every task spec in it without its ``descriptor`` field."""
    path = directory / "session.npz"
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    assert meta["task"]["descriptor"] == "arc"  # only arc sessions were written so
    meta["task"] = _without_descriptor(meta["task"])
    arrays["meta"] = np.array(json.dumps(meta))
    arrays["me__task_spec"] = np.array(json.dumps(_without_descriptor(json.loads(str(arrays["me__task_spec"])))))
    np.savez(path, **arrays)
    summary = json.loads((directory / "session.json").read_text())
    summary["task"] = _without_descriptor(summary["task"])
    (directory / "session.json").write_text(json.dumps(summary))


def test_defaults_per_task_and_the_spec_always_names_the_descriptor():
    assert udqd.tasks.PathPlanning().spec()["descriptor"] == "arc"
    assert udqd.tasks.Neurocontrol().spec()["descriptor"] == "multiscale"
    assert registry.make("control").descriptor_kind == "multiscale"
    assert registry.make("planning").descriptor_kind == "arc"
    for kind in ("arc", "multiscale"):
        spec = udqd.tasks.Neurocontrol(heading_deg=90.0, descriptor=kind).spec()
        back = from_spec(spec)
        assert back.descriptor_kind == kind and back.heading_deg == 90.0 and back.spec() == spec


def test_a_spec_without_a_descriptor_means_arc():
    old = _without_descriptor(udqd.tasks.Neurocontrol(heading_deg=150.0, descriptor="arc").spec())
    assert saved_spec(old)["descriptor"] == "arc"
    task = from_spec(old)
    assert task.descriptor_kind == "arc" and task.heading_deg == 150.0
    check_task(old, udqd.tasks.Neurocontrol(heading_deg=150.0, descriptor="arc"))  # the same task
    with pytest.raises(StateError, match="descriptor 'arc' \\(saved\\) vs 'multiscale'"):
        check_task(old, udqd.tasks.Neurocontrol(heading_deg=150.0))
    # A spec that names its descriptor keeps it; specs of other tasks are left as they are.
    assert saved_spec(udqd.tasks.Neurocontrol().spec())["descriptor"] == "multiscale"
    assert saved_spec({"type": "Mystery", "a": 1}) == {"type": "Mystery", "a": 1}


def test_saved_options_without_a_descriptor_mean_arc():
    """``run.json`` / ``loop.json`` keep the task's options; older ones name no descriptor."""
    assert make_saved("control", {"heading_deg": 90.0}).descriptor_kind == "arc"
    assert make_saved("planning", {}).descriptor_kind == "arc"
    assert make_saved("control", {"descriptor": "multiscale"}).descriptor_kind == "multiscale"


def test_saved_options_name_the_descriptor():
    from udqd.task_options import saved_kwargs

    control = registry.make("control", heading_deg=90.0)
    assert saved_kwargs(control, {"heading_deg": 90.0}) == {"heading_deg": 90.0, "descriptor": "multiscale"}
    assert make_saved("control", saved_kwargs(control, {"heading_deg": 90.0})).spec() == control.spec()
    assert saved_kwargs(registry.make("planning"), {}) == {"descriptor": "arc"}
    assert saved_kwargs(udqd.tasks.FunctionTask(lambda x: (x[:, 0], x[:, :2]), 2, -1, 1), {}) == {}


def test_a_control_session_written_the_old_way_loads_as_arc(tmp_path):
    task = udqd.tasks.Neurocontrol(steps=40, descriptor="arc")
    s = udqd.DesignSession(task, seed=0, n_init=30, batch_size=8)
    s.illuminate(2, progress=False)
    s.save(tmp_path)
    _write_the_old_way(tmp_path)
    back = udqd.DesignSession.load(tmp_path)
    assert back.task.descriptor_kind == "arc" and back.task.steps == 40 and back.space == "genome"
    np.testing.assert_array_equal(back.archive.data("dict")["solution"], s.archive.data("dict")["solution"])
    with pytest.raises(ValueError, match="another task"):
        udqd.DesignSession.load(tmp_path, udqd.tasks.Neurocontrol(steps=40))  # multiscale is not that task
    back.save(tmp_path)  # saved again, the spec names the descriptor
    assert json.loads((tmp_path / "session.json").read_text())["task"]["descriptor"] == "arc"
    assert udqd.DesignSession.load(tmp_path).task.descriptor_kind == "arc"
