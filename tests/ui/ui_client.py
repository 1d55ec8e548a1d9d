"""The API test client: the app with a known token, reached as 127.0.0.1."""

from fastapi.testclient import TestClient

from udqd.ui.server import create_app

TOKEN = "test-token-for-the-api-suite"
BASE_URL = "http://127.0.0.1:8765"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def client_for(service, **headers) -> TestClient:
    """A test client of ``service``'s app that sends the token (and ``headers``)."""
    return TestClient(create_app(service, token=TOKEN), base_url=BASE_URL, headers={**AUTH, **headers},
                      raise_server_exceptions=False)


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class served:
    """``with served(service) as base:`` the app on a free local port in a
    thread (uvicorn), for the browser tests; ``base`` is its address."""

    def __init__(self, service):
        self.service = service

    def __enter__(self) -> str:
        import threading
        import time

        import uvicorn

        port = free_port()
        self.server = uvicorn.Server(uvicorn.Config(create_app(self.service, token=TOKEN), host="127.0.0.1",
                                                    port=port, log_level="warning"))
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        for _ in range(200):
            if self.server.started:
                break
            time.sleep(0.05)
        return f"http://127.0.0.1:{port}"

    def __exit__(self, *exc):
        self.server.should_exit = True
        self.thread.join(10)


# The API tests' session fixtures (imported by their modules): one small
# illuminated planning session on disk per module, copied for each test.
import pytest  # noqa: E402


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A small illuminated planning session on disk (copied per test)."""
    import udqd
    from udqd.session import DesignSession

    d = tmp_path_factory.mktemp("base")
    s = DesignSession(udqd.tasks.PathPlanning(), seed=1, n_init=300)
    s.illuminate(150, progress=False)
    s.save(d)
    return d


@pytest.fixture()
def app(saved, tmp_path):
    """``(client, service)`` over a fresh copy of ``saved``."""
    import shutil

    from udqd.session import DesignSession
    from udqd.ui.service import SessionService

    shutil.copytree(saved, tmp_path / "s")
    svc = SessionService(DesignSession.load(tmp_path / "s"), tmp_path / "s", task_name="planning")
    yield client_for(svc), svc
    svc.wait(60)
