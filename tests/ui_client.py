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
