"""``udqd ui``: start the local design-session server."""

from __future__ import annotations

import sys
from pathlib import Path

LOCAL = ("127.0.0.1", "localhost", "::1")


def add_parser(subparsers):
    """Register ``udqd ui`` on the ``udqd`` command's subparsers."""
    p = subparsers.add_parser(
        "ui", help="select by hand in the browser: a local server over a design session",
        description="Start a local web app over a design session: the similarity map, the archive grid and "
                    "the maze, selection by lasso, box or click, illumination with live progress, decisions "
                    "and their history. The session is saved after every decision and illumination.")
    p.add_argument("--task", default=None,
                   help="planning, control or MODULE:FACTORY (default: the saved session's task, else planning)")
    p.add_argument("--session", default="udqd-out/session",
                   help="session folder: opened if it holds a session, else a new one is saved there "
                        "(default: udqd-out/session)")
    p.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8765, help="port to listen on (default 8765)")
    p.add_argument("--open", action="store_true", help="open the page in the web browser")
    p.add_argument("--seed", type=int, default=0, help="seed of a new session")
    p.add_argument("--dims", type=int, nargs=2, default=(30, 30), metavar=("X", "Y"),
                   help="archive grid of a new session (default 30 30)")
    p.add_argument("--heading", type=float, default=30.0, help="robot start heading in degrees (control)")
    p.add_argument("--descriptor", choices=["arc", "multiscale"], default="arc",
                   help="behaviour descriptor of a new planning or control session: arc (the path at 32 equal "
                        "steps of arc length, the default) or multiscale (where it has led after 32 geometric arc "
                        "lengths: which way a robot left the start counts as much as where it ended)")
    p.set_defaults(func=run)
    return p


def make_task(name: str, heading: float = 30.0, descriptor: str = "arc"):
    """``planning``, ``control`` or ``module:factory`` (a callable returning a task)."""
    from ..tasks import registry

    kwargs = {"heading_deg": heading} if name == "control" else {}
    if descriptor != "arc":
        if name not in ("planning", "control"):
            raise ValueError(f"--descriptor is an option of the planning and control tasks, not of {name!r}")
        kwargs["descriptor"] = descriptor
    return registry.make(name, **kwargs)


def open_session(directory, task_name=None, *, seed=0, dims=(30, 30), heading=30.0, descriptor="arc"):
    """The session in ``directory`` (checked against ``task_name`` if given),
    or a new one on ``task_name`` (default planning). Returns (session, name)."""
    from ..session import DesignSession

    directory = Path(directory)
    if (directory / "session.npz").exists():
        task = make_task(task_name, heading, descriptor) if task_name else None
        s = DesignSession.load(directory, task)
        kind = getattr(s.task, "descriptor_kind", "arc")
        if descriptor != "arc" and kind != descriptor:  # an option that would be ignored is an error
            raise ValueError(f"the session in {directory} uses the {kind!r} descriptor, not {descriptor!r}; "
                             "start a new session in another folder")
        return s, task_name or _task_name(s.task)
    name = task_name or "planning"
    s = DesignSession(make_task(name, heading, descriptor), seed=seed, dims=tuple(dims))
    s.save(directory)
    return s, name


def _task_name(task) -> str:
    """The registry name of a task (or the factory it was made by, or its type)."""
    from ..tasks import registry

    for name in registry.names():
        if type(task) is registry.factory(name):
            return name
    return getattr(task, "factory", None) or type(task).__name__


def run(args) -> int:
    import uvicorn

    from .server import create_app
    from .service import SessionService

    session, name = open_session(args.session, args.task, seed=args.seed, dims=args.dims, heading=args.heading,
                                 descriptor=args.descriptor)
    service = SessionService(session, args.session, task_name=name)
    app = create_app(service)
    host = args.host
    if host not in LOCAL:
        print(f"udqd ui: warning: binding to {host}: anyone who can reach this machine on port {args.port} "
              "can drive the session (there is no login)", file=sys.stderr)
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{shown}:{args.port}/"
    print(f"udqd ui: {name} session in {args.session} ({len(session.archive)} elites, "
          f"{len(session.decisions)} decisions)", flush=True)
    print(f"udqd ui: serving {url}  (API docs: {url}docs; Ctrl-C stops)", flush=True)
    if args.open:
        import threading
        import webbrowser

        threading.Timer(1.0, webbrowser.open, args=(url,)).start()
    uvicorn.run(app, host=host, port=args.port, log_level="warning")
    return 0
