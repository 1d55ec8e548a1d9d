"""``udqd ui``: start the local design-session server."""

from __future__ import annotations

import socket
import sys
from pathlib import Path

LOCAL = ("127.0.0.1", "localhost", "::1")
#: files a session folder holds (anything else means it is not one)
SESSION_FILES = ("session.npz", "session.json")


def setup(p):
    """The arguments of ``udqd ui`` (registered by :mod:`udqd.cli`)."""
    from ..task_options import add_archive, add_descriptor, add_heading, add_task

    add_task(p, help="planning, control or MODULE:FACTORY (default: the saved session's task, else planning)")
    p.add_argument("--session", default="udqd-out/session",
                   help="session folder: opened if it holds a session, else a new one is saved there "
                        "(default: udqd-out/session)")
    p.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8765, help="port to listen on (default 8765)")
    p.add_argument("--open", action="store_true", help="open the page in the web browser")
    p.add_argument("--seed", type=int, default=0, help="seed of a new session")
    p.add_argument("--dims", type=int, nargs="+", default=None, metavar="N",
                   help="archive grid of a new session, cells per measure (default: the task's, 30 30 for the "
                        "maze tasks)")
    add_archive(p)
    add_heading(p, default=30.0)
    add_descriptor(p)
    p.add_argument("--sail", action="store_true",
                   help="a new session over SAIL (docs/sail.md): each illumination spends --budget true "
                        "evaluations, the map shown is the model's prediction")
    p.add_argument("--budget", type=int, default=1000, help="with --sail: true evaluations per illumination")


def make_task(name: str, heading: float = 30.0, descriptor: str | None = None):
    """``planning``, ``control`` or ``module:factory`` (a callable returning a
    task); ``descriptor`` None: the task's own (arc planning, multiscale control)."""
    from ..tasks import registry

    kwargs = {"heading_deg": heading} if name == "control" else {}
    if descriptor is not None:
        if name not in ("planning", "control"):
            raise ValueError(f"--descriptor is an option of the planning and control tasks, not of {name!r}")
        kwargs["descriptor"] = descriptor
    return registry.make(name, **kwargs)


def check_session_folder(directory) -> bool:
    """True when ``directory`` holds a session, False when it is missing or
    empty (a new session goes there); a ``ValueError`` for a file or a folder
    of other files, which udqd will not write into."""
    directory = Path(directory)
    if not directory.exists():
        return False
    if not directory.is_dir():
        raise ValueError(f"--session {directory} is a file, not a folder")
    if (directory / "session.npz").exists():
        return True
    others = sorted(p.name for p in directory.iterdir())
    if others:
        shown = ", ".join(others[:5]) + (" ..." if len(others) > 5 else "")
        raise ValueError(f"--session {directory} holds other files ({shown}) and no session; choose an empty "
                         "or new folder for a new session")
    return False


def open_session(directory, task_name=None, *, seed=0, dims=None, heading=30.0, descriptor=None,
                 archive="grid", cells=500, sail_budget=None, space=None):
    """The session in ``directory`` (checked against ``task_name`` if given),
    or a new one on ``task_name`` (default planning) in a new or empty
    folder (its archive: ``archive`` ``grid`` of ``dims``, or ``cvt`` of
    ``cells`` centroids; with ``sail_budget`` a session over SAIL spending
    that many true evaluations per illumination). A session made with your own task opens only with ``task_name``
    naming it (``MODULE:FACTORY``): the saved files never name code to run.
    ``descriptor`` None: the task's own; ``space``: what a new session models
    the selection on, None for the task's ``model_space`` (control: the
    behaviour model, planning: the genome, as in the paper); a saved session
    keeps its own. Returns (session, name)."""
    from ..session import DesignSession

    directory = Path(directory)
    if check_session_folder(directory):
        if task_name is not None and ":" not in task_name and (heading != 30.0 or descriptor is not None):
            task = make_task(task_name, heading, descriptor)
        else:
            task = task_name  # rebuilt from the saved settings; the user's own task only by its name
        s = DesignSession.load(directory, task)
        kind = getattr(s.task, "descriptor_kind", "arc")
        if descriptor is not None and kind != descriptor:  # an option that would be ignored is an error
            raise ValueError(f"the session in {directory} uses the {kind!r} descriptor, not {descriptor!r}; "
                             "start a new session in another folder")
        return s, task_name or _task_name(s.task)
    from ..session import SESSION_FIELDS
    from ..task_options import make_archive

    name = task_name or "planning"
    task = make_task(name, heading, descriptor)
    if space is None:  # SAIL's surrogate predicts no behaviour descriptors: its sessions model on the genome
        space = "genome" if sail_budget is not None else model_space(task)
    if sail_budget is not None:
        from ..sail import Sail, SailSearch

        if sail_budget < 50:
            raise ValueError(f"--budget must be at least 50 (SAIL's initial samples), got {sail_budget}")
        grid = make_archive(task, archive, cells=cells, seed=seed, dims=None if dims is None else tuple(dims))
        s = DesignSession(task, seed=seed, space=space,
                          map_elites=SailSearch(Sail(task, grid, budget=sail_budget, seed=seed)))
    elif archive == "grid":
        s = DesignSession(task, seed=seed, space=space, dims=None if dims is None else tuple(dims))
    else:
        s = DesignSession(task, seed=seed, space=space, archive=make_archive(task, archive, cells=cells, seed=seed,
                                                                             extra_fields=SESSION_FIELDS))
    s.save(directory)
    return s, name


def model_space(task) -> str:
    """What a new session on ``task`` models the selection on: the task's
    ``model_space`` where it has a behaviour descriptor (control:
    ``"behaviour"``), else ``"genome"``."""
    from ..tasks.base import descriptor_dim
    from ..udhm import SPACES

    space = getattr(task, "model_space", "genome")
    if space not in SPACES or (space == "behaviour" and descriptor_dim(task) is None):
        return "genome"
    return space


def _task_name(task) -> str:
    """The registry name of a task (or the factory it was made by, or its type)."""
    from ..tasks import registry

    for name in registry.names():
        if type(task) is registry.factory(name):
            return name
    return getattr(task, "factory", None) or type(task).__name__


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening socket on ``host:port``, bound before anything is created,
    so a busy port is a clear error and leaves no session folder behind."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise ValueError(f"--host {host}: not an address of this machine ({exc})") from None
    family, _, _, _, addr = infos[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(addr)
    except OSError as exc:
        sock.close()
        raise ValueError(f"cannot listen on {host}:{port}: {exc.strerror or exc}; is another `udqd ui` running? "
                         "Pass --port for another port") from None
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def app_url(host: str, port: int, token: str) -> str:
    """The address to open: the page with its token."""
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/?token={token}"


def run(args) -> int:
    import uvicorn

    from .security import allowed_hosts, resolve_token
    from .server import create_app
    from .service import SessionService

    host = args.host
    hosts = allowed_hosts(host)  # a bad --host fails before anything is created
    token = resolve_token()
    sock = bind_socket(host, args.port)
    try:
        session, name = open_session(args.session, args.task, seed=args.seed, dims=args.dims,
                                     heading=args.heading, descriptor=args.descriptor,
                                     archive=args.archive, cells=args.cells,
                                     sail_budget=args.budget if args.sail else None)
    except BaseException:
        sock.close()
        raise
    service = SessionService(session, args.session, task_name=name)
    app = create_app(service, token=token, host=host)
    if host not in LOCAL:
        print(f"udqd ui: warning: listening on {host}: anyone who can reach this machine on port {args.port} "
              "and has the token can drive the session", file=sys.stderr)
    url = app_url(host, args.port, token)
    print(f"udqd ui: {name} session in {args.session} ({len(session.archive)} elites, "
          f"{len(session.decisions)} decisions)", flush=True)
    print(f"udqd ui: serving {url}", flush=True)
    print(f"udqd ui: served as {', '.join(hosts)} only; API docs at /docs; Ctrl-C stops and saves", flush=True)
    if args.open:
        import threading
        import webbrowser

        threading.Timer(1.0, webbrowser.open, args=(url,)).start()
    server = _make_server(uvicorn.Config(app, log_level="warning", timeout_graceful_shutdown=5), service)
    try:
        server.run(sockets=[sock])
    except KeyboardInterrupt:  # uvicorn re-raises the Ctrl-C it handled
        pass
    finally:
        sock.close()
        print("udqd ui: stopping: saving the session ...", file=sys.stderr, flush=True)
        if service.shutdown():
            print(f"udqd ui: the session is saved in {args.session}", file=sys.stderr, flush=True)
    return 0


def _make_server(config, service):
    """A uvicorn server over ``config`` that stops ``service`` first on Ctrl-C."""
    import uvicorn

    class Server(uvicorn.Server):
        """uvicorn's server that, on Ctrl-C, first stops an illumination (it
        saves its generations), so the open event stream ends and the
        graceful shutdown can proceed."""

        def __init__(self, config, service):
            super().__init__(config)
            self.service = service

        def handle_exit(self, sig, frame):
            self.service.stop()
            super().handle_exit(sig, frame)

    return Server(config, service)
