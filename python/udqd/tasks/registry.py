"""Tasks by name: the registry the CLI, the sessions and the experiments use.

``make("planning")``, ``make("control", heading_deg=90)``, or
``make("mypackage.arm:make_arm", links=5)`` for any factory (a class or a
function) importable as ``MODULE:NAME``.

**A saved file never names code to run.** :func:`from_spec` and
:func:`make_saved` rebuild only registered tasks from what a file says; a
task the user made from their own code (``MODULE:FACTORY``) is rebuilt only
from the code the user names again now (``--task MODULE:FACTORY``, or
``DesignSession.load(directory, task=...)``), and the saved spec is then
only compared with it. Sessions are files that people share, and importing
a name found in one would run whatever it names. Each task class owns its settings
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
from .._io import StateError
from .airfoil import Airfoil
from .base import DEFAULT_SETTINGS, TaskSettings
from .neurocontrol import Neurocontrol
from .planning import PathPlanning

__all__ = ["SavedTaskError", "check_name", "factory", "from_spec", "make", "make_saved", "names", "register",
           "saved_spec", "settings"]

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


class SavedTaskError(StateError):
    """A saved file names a task that only the user's own code can rebuild
    (or another task than the one asked for); the message says what to pass."""


def _user_task_error(made_by: str, where: str) -> SavedTaskError:
    return SavedTaskError(
        f"{where} was made with task {made_by}; pass --task {made_by} to open it "
        f"(in Python: the task made by {made_by}, as task=...). A saved file never names code to run, "
        "so udqd does not import it from the file")


def make_saved(name, kwargs, *, given=None, where: str = "this run"):
    """The task a saved file names (``run.json``, ``loop.json``): ``name``
    with its keyword arguments ``kwargs``.

    A registered name is built from the file's plain settings. A
    ``MODULE:FACTORY`` name is built only when the user names the same
    factory now (``given``, from ``--task``); otherwise a
    :class:`SavedTaskError` says what to pass. ``given`` naming another
    task than the file's is an error too (it would be compared, and fail,
    field by field)."""
    if not isinstance(name, str) or not name:
        raise StateError(f"{where}: the saved task name must be a non-empty string, got {name!r}")
    if kwargs is None:
        kwargs = {}
    if not isinstance(kwargs, dict) or not all(isinstance(k, str) for k in kwargs):
        raise StateError(f"{where}: the saved task options must be a JSON object, got {kwargs!r}")
    kwargs = json.loads(json.dumps(kwargs))  # plain values only
    if name in _TASKS:  # options older files left out keep the values they had then
        kwargs = _with_fallbacks(_TASKS[name], kwargs, options=True)
    if given is not None and given != name:
        raise SavedTaskError(f"{where} was made with task {name}, not {given}: leave --task out (or pass "
                             f"--task {name}) to open it, or choose another folder for a {given} run")
    if name in _TASKS:
        return make(name, **kwargs)
    if ":" in name:
        if given != name:
            raise _user_task_error(name, where)
        return make(name, **kwargs)
    raise ValueError(f"{where}: unknown task {name!r}; expected one of {', '.join(names())}")


def _with_fallbacks(cls, fields: dict, *, options: bool = False) -> dict:
    """``fields`` with ``cls.spec_fallbacks`` filled in where missing (with
    ``options``, only those ``cls`` takes as keyword arguments)."""
    fallbacks = dict(getattr(cls, "spec_fallbacks", None) or {})
    if options and fallbacks:
        try:
            params = inspect.signature(cls).parameters
        except (TypeError, ValueError):
            return fields
        fallbacks = {k: v for k, v in fallbacks.items() if k in params}
    return {**fallbacks, **fields}


def saved_spec(spec: dict, cls=None) -> dict:
    """A saved ``task.spec()`` as the task would write it now: the fields
    that older files of the task's class (``cls``, else the registered class
    the spec's ``type`` names) leave out get the values they meant then (its
    ``spec_fallbacks``: a maze task's spec without a ``descriptor`` was made
    with ``"arc"``). Other specs are returned as they are."""
    if not isinstance(spec, dict):
        return spec
    if cls is None and isinstance(spec.get("type"), str):
        cls = _class_for(spec["type"])
    return spec if cls is None else _with_fallbacks(cls, spec)


def _name_of_type(type_name: str) -> str:
    """The registered name of a task type (the type itself when none)."""
    for name, f in _TASKS.items():
        if getattr(f, "__name__", None) == type_name:
            return name
    return str(type_name)


def _class_for(type_name: str):
    for f in _TASKS.values():
        if getattr(f, "__name__", None) == type_name:
            return f
    return None


def from_spec(spec: dict, where: str = "this session", *, given: str | None = None):
    """Rebuild a registered task from its saved ``task.spec()``: the
    registered class named by ``spec["type"]`` with the spec's plain fields
    as arguments; the rebuilt task's spec must equal ``spec`` (so a maze
    task made with another maze than the default cannot be rebuilt: pass
    that task instead).

    A spec that records a ``factory`` (a task made from the user's own code)
    is never rebuilt from the file alone: :class:`SavedTaskError` names the
    factory to pass. When the user names it now (``given``, from
    ``--task``), that factory is called with the spec's plain fields. A
    ``given`` registered name must be the spec's task."""
    if not isinstance(spec, dict) or "type" not in spec:
        raise ValueError(f"cannot rebuild the task from its spec: a task spec is a dict with a 'type', got {spec!r}")
    spec = saved_spec(json.loads(json.dumps(spec)))  # fields older files left out: what they meant
    made_by = spec.get(FACTORY_KEY)
    args = {k: v for k, v in spec.items() if k not in ("type", "maze", FACTORY_KEY)}
    saved_name = made_by if made_by is not None else _name_of_type(spec["type"])
    if given is not None and given != saved_name:
        raise SavedTaskError(f"{where} was made with task {saved_name}, not {given}: leave --task out"
                             + (f" (or pass --task {saved_name})" if made_by is not None else "")
                             + f" to open it, or choose another folder for a new {given} session")
    if made_by is not None:
        if given != made_by:
            raise _user_task_error(made_by if isinstance(made_by, str) else repr(made_by), where)
        task = make(made_by, **args)
    else:
        cls = _class_for(spec["type"])
        if cls is None:
            raise SavedTaskError(f"{where} was made with a task of type {spec['type']!r}, which is not built in "
                                 f"(built in: {', '.join(names())}); pass that task (--task MODULE:FACTORY, or "
                                 "task=... in Python) to open it")
        task = cls(**args)
    got = json.loads(json.dumps(task_spec(task)))
    spec = saved_spec(spec, type(task))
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
