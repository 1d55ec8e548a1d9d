"""The web app inside a notebook: :meth:`udqd.DesignSession.app` serves the
session from a background thread and shows the page inline (an IFrame).

The app is the one ``udqd ui`` serves, with the same protections: it
listens on 127.0.0.1 only, takes only its own Host names, and every request
carries a per-launch token (in the IFrame's address).
"""

from __future__ import annotations

import html
import tempfile
import threading
import time
from pathlib import Path


class AppHandle:
    """A running app: its ``url`` (with the token), the ``service`` behind
    it, and :meth:`stop`. In a notebook it shows itself as the page."""

    def __init__(self, url, service, server, thread, *, width="100%", height=900):
        self.url, self.service = url, service
        self._server, self._thread = server, thread
        self.width, self.height = width, height

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def stop(self, timeout: float = 30) -> None:
        """Stop the server; a running illumination is stopped and what it
        found is saved first."""
        self.service.stop()
        self._server.should_exit = True
        self._thread.join(timeout)
        self.service.shutdown(timeout)

    def _repr_html_(self) -> str:
        w = self.width if isinstance(self.width, str) else f"{int(self.width)}px"
        return (f'<iframe src="{html.escape(self.url)}" width="{html.escape(w)}" height="{int(self.height)}" '
                'style="border: 1px solid #ddd"></iframe>')

    def __repr__(self) -> str:
        return f"<udqd app at {self.url} ({'running' if self.running else 'stopped'})>"


def start_app(session, directory=None, *, port: int = 0, token=None, width="100%", height=900) -> AppHandle:
    """Serve ``session`` on 127.0.0.1:``port`` (0: a free port) from a
    background thread, saving it to ``directory`` (default: a new temporary
    folder, printed) after every decision and illumination. Returns an
    :class:`AppHandle`; as the last line of a notebook cell it shows the
    page inline."""
    import uvicorn

    from .cli import app_url, bind_socket, check_session_folder
    from .security import resolve_token
    from .server import create_app
    from .service import SessionService

    if directory is None:
        directory = Path(tempfile.mkdtemp(prefix="udqd-session-")) / "session"
        print(f"udqd: the session is saved in {directory}")
    directory = Path(directory)
    if check_session_folder(directory):
        raise ValueError(f"{directory} holds a saved session already: pass a new or empty folder "
                         "(or open that one with DesignSession.load)")
    session.save(directory)
    token = resolve_token(token)
    sock = bind_socket("127.0.0.1", int(port))
    service = SessionService(session, directory)
    server = uvicorn.Server(uvicorn.Config(create_app(service, token=token), log_level="warning"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True, name="udqd-app")
    thread.start()
    for _ in range(200):
        if server.started:
            break
        time.sleep(0.05)
    else:
        raise RuntimeError("the app did not start within 10 s")
    return AppHandle(app_url("127.0.0.1", sock.getsockname()[1], token), service, server, thread,
                     width=width, height=height)
