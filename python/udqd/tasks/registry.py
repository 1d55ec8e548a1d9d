"""Tasks by name: the registry the CLI, the sessions and the experiments use.

``make("planning")``, ``make("control", heading_deg=90)``, or
``make("mypackage.arm:make_arm", links=5)`` for any factory (a class or a
function) importable as ``MODULE:NAME``. Each task class owns its settings
(``cls.settings``, a :class:`~udqd.tasks.base.TaskSettings`): the paper's
settings live on :class:`PathPlanning` and :class:`Neurocontrol` and nowhere
else. A new task is registered with :func:`register` (see docs/design.md,
"Where to extend").
"""

from __future__ import annotations

import importlib
import inspect
import json
from typing import Any, Callable

# The airfoil task imports without its extra (NeuralFoil is loaded when one is made).
from .airfoil import Airfoil
from .base import DEFAULT_SETTINGS, TaskSettings
from .neurocontrol import Neurocontrol
from .planning import PathPlanning

__all__ = ["check_name", "factory", "from_spec", "make", "names", "register", "settings"]

_TASKS: dict[str, Callable[..., Any]] = {}
#: spec key that names how a task was made when it is not a registered class
FACTORY_KEY = "factory"


def register(name: str, factory_: Callable[..., Any], *, replace: bool = False) -> None:
    """Register a task class (or factory function) under ``name``."""
    if not isinstance(name, str) or not name or ":" in name:
        raise ValueError(f"a task name must be a non-empty string without ':', got {name!r}")
    if not callable(factory_):
        raise TypeError(f"the task factory for {name!r} must be callable")
    if name in _TASKS and not replace and _TASKS[name] is not factory_:
        raise ValueError(f"a task named {name!r} is registered already (pass replace=True)")
    _TASKS[name] = factory_


def names() -> tuple[str, ...]:
    """The registered task names."""
    return tuple(_TASKS)


def _import(path: str) -> Callable[..., Any]:
    module, _, attr = path.partition(":")
    if not module or not attr:
        raise ValueError(f"a task factory must be MODULE:NAME, got {path!r}")
    try:
        obj = importlib.import_module(module)
    except ImportError as exc:
        raise ValueError(f"cannot load the task factory {path!r}: {exc}") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ValueError(f"cannot load the task factory {path!r}: module {module!r} has no {attr!r}") from None
    if not callable(obj):
        raise TypeError(f"cannot load the task factory {path!r}: it is not callable")
    return obj


def check_name(name: str) -> str:
    """``name`` if it is a registered task name, else a ValueError naming
    the registered ones."""
    if not isinstance(name, str) or name not in _TASKS:
        raise ValueError(f"unknown task {name!r}; expected one of {', '.join(names())}")
    return name


def factory(name: str) -> Callable[..., Any]:
    """The class or function behind a task name or ``MODULE:NAME``."""
    if not isinstance(name, str):
        raise TypeError(f"a task is named by a string, got {name!r}")
    if name in _TASKS:
        return _TASKS[name]
    if ":" in name:
        return _import(name)
    raise ValueError(f"unknown task {name!r}; expected one of {', '.join(names())} or MODULE:FACTORY")


def settings(name: str) -> TaskSettings:
    """The settings of a task name (its class's ``settings``, else the
    defaults) without building the task."""
    return getattr(factory(name), "settings", DEFAULT_SETTINGS)


def make(name: str, **kwargs):
    """A task from its name or ``MODULE:FACTORY``; ``kwargs`` go to the factory.

    A task made from ``MODULE:FACTORY`` remembers it (``task.factory``), so
    its saved spec can rebuild it.
    """
    f = factory(name)
    try:
        inspect.signature(f).bind(**kwargs)
    except TypeError as exc:
        raise ValueError(f"task {name!r} does not take the options {sorted(kwargs)}: {exc}") from None
    except ValueError:  # no signature to inspect (some builtins): let the call say
        pass
    task = f(**kwargs)
    if name not in _TASKS:
        try:
            task.factory = name
        except AttributeError:
            pass
    return task


def _class_for(type_name: str):
    for f in _TASKS.values():
        if getattr(f, "__name__", None) == type_name:
            return f
    return None


def from_spec(spec: dict):
    """Rebuild a task from its ``task.spec()``: the registered class named by
    ``spec["type"]`` (or the ``factory`` a spec records) with the spec's
    fields as arguments; the rebuilt task's spec must equal ``spec`` (so a
    maze task made with another maze than the default cannot be rebuilt: pass
    that task instead)."""
    if not isinstance(spec, dict) or "type" not in spec:
        raise ValueError(f"cannot rebuild the task from its spec: a task spec is a dict with a 'type', got {spec!r}")
    spec = json.loads(json.dumps(spec))
    args = {k: v for k, v in spec.items() if k not in ("type", "maze", FACTORY_KEY)}
    if FACTORY_KEY in spec:
        task = make(spec[FACTORY_KEY], **args)
    else:
        cls = _class_for(spec["type"])
        if cls is None:
            raise ValueError(f"cannot rebuild the task: no registered task of type {spec['type']!r}; pass the "
                             f"task (registered: {', '.join(names())})")
        task = cls(**args)
    got = json.loads(json.dumps(task_spec(task)))
    if got != spec:
        diff = sorted(k for k in set(got) | set(spec) if got.get(k) != spec.get(k))
        raise ValueError(f"cannot rebuild the task from its spec (differs in {', '.join(diff)}); pass the task")
    return task


def task_spec(task) -> dict:
    """A task's spec: ``task.spec()`` (plus the factory it was made by), or its type."""
    spec = getattr(task, "spec", None)
    out = dict(spec()) if callable(spec) else {"type": type(task).__name__}
    made_by = getattr(task, FACTORY_KEY, None)
    if isinstance(made_by, str):
        out[FACTORY_KEY] = made_by
    return out


register("planning", PathPlanning)
register("control", Neurocontrol)
register("airfoil", Airfoil)
