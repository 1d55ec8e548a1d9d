"""Who may use the app: the protections of the tools designers already trust.

``udqd ui`` serves a design session on this machine. A web page in the same
browser, on any other site, can send requests to it; a page on a domain that
re-resolves to 127.0.0.1 (DNS rebinding) can even read the answers. So, as
Jupyter Server and Streamlit do:

- **Host allow-list.** Only the host names the server was started for
  (127.0.0.1, localhost, [::1] and ``--host``) are served
  (Starlette's ``TrustedHostMiddleware``); a rebinding page's requests carry
  its own host name and get 400.
- **A per-launch token.** Every ``/api/`` request must carry it, as
  ``Authorization: Bearer TOKEN`` (the page sends it; a GET may pass
  ``?token=TOKEN``, for the event stream and for links). The printed URL
  carries it as ``?token=…``; ``UDQD_UI_TOKEN`` in the environment sets it
  (scripts, tests), as ``JUPYTER_TOKEN`` does. Missing: 401; wrong: 403.
- **Same origin.** A request that changes something must not come from
  another origin: a foreign ``Origin`` (or, without one, a foreign
  ``Referer``) gets 403.
- **JSON only.** A request that changes something must be
  ``Content-Type: application/json`` (415 otherwise), which a page on
  another site cannot send without the browser asking first (CORS), and
  the app never answers that question with yes.
- **A body cap.** Bodies are read up to a limit (a selection is never longer
  than the archive) and refused with 413 beyond it.

Starlette has no body-size or token middleware, so :class:`RequestGuard`
is written here, as one small ASGI layer in front of the routes.
"""

from __future__ import annotations

import hmac
import os
import secrets
from typing import Callable
from urllib.parse import parse_qs, urlsplit

__all__ = ["TOKEN_ENV", "LOCAL_HOSTS", "RequestGuard", "allowed_hosts", "resolve_token", "token_header"]

#: the environment variable that sets the token (as JUPYTER_TOKEN does)
TOKEN_ENV = "UDQD_UI_TOKEN"
#: host names that always mean this machine
LOCAL_HOSTS = ("127.0.0.1", "localhost", "[::1]")
#: methods that change nothing
SAFE_METHODS = ("GET", "HEAD", "OPTIONS")


def resolve_token(token: str | None = None) -> str:
    """``token``, else ``$UDQD_UI_TOKEN``, else a new random one (32 bytes)."""
    if token is None:
        token = os.environ.get(TOKEN_ENV) or None
    if token is None:
        return secrets.token_urlsafe(32)
    if not isinstance(token, str) or len(token) < 8 or not token.isprintable() or " " in token:
        raise ValueError(f"the app's token must be a printable string of at least 8 characters without spaces "
                         f"(from {TOKEN_ENV} or token=...)")
    return token


def allowed_hosts(host: str | None = None) -> list[str]:
    """The Host names to serve: this machine's, plus ``host`` (``--host``)."""
    out = list(LOCAL_HOSTS)
    if host:
        h = host.strip().lower()
        if ":" in h and not h.startswith("["):  # an IPv6 address appears bracketed in Host
            h = f"[{h}]"
        if h in ("0.0.0.0", "[::]"):  # every interface: serve this machine's own names and addresses
            out += _machine_names()
        out.append(h)
    return list(dict.fromkeys(out))


def _machine_names() -> list[str]:
    """This machine's host name, full name and their addresses."""
    import socket

    names = {socket.gethostname().lower(), socket.getfqdn().lower()}
    for name in list(names):
        try:
            names.update(a.lower() for a in socket.gethostbyname_ex(name)[2])
        except OSError:
            pass
    return sorted(n for n in names if n)


def _json(status: int, detail: str, headers: dict | None = None):
    from starlette.responses import JSONResponse

    return JSONResponse({"detail": detail}, status_code=status, headers=headers)


def _netloc(url: str) -> str | None:
    try:
        parts = urlsplit(url)
    except ValueError:
        return None
    if parts.scheme not in ("http", "https") or not parts.netloc:
        return None
    return parts.netloc.lower()


class RequestGuard:
    """The token, the same-origin rule, JSON-only changes and the body cap
    for every ``/api/`` request (see the module's docstring).

    ``max_body``: a callable giving the byte limit now (it grows with the
    archive)."""

    def __init__(self, app, *, token: str, max_body: Callable[[], int]):
        self.app = app
        self.token = token.encode()
        self.max_body = max_body

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or not scope["path"].startswith("/api/"):
            await self.app(scope, receive, send)
            return
        from starlette.datastructures import Headers

        headers = Headers(scope=scope)
        method = scope["method"].upper()
        refusal = self._token_refusal(headers, scope, method)
        if refusal is None and method not in SAFE_METHODS:
            refusal = self._origin_refusal(headers) or self._type_refusal(headers)
        if refusal is not None:
            await refusal(scope, receive, send)
            return
        if method in SAFE_METHODS:
            await self.app(scope, receive, send)
            return
        # Read the body up to the cap, then hand the app exactly those bytes.
        limit = int(self.max_body())
        declared = headers.get("content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > limit):
            await _json(413, f"the request body is larger than this session allows ({limit} bytes)")(
                scope, receive, send)
            return
        body, more = bytearray(), True
        while more:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            body += message.get("body", b"")
            more = message.get("more_body", False)
            if len(body) > limit:
                await _json(413, f"the request body is larger than this session allows ({limit} bytes)")(
                    scope, receive, send)
                return
        sent = False

        async def replay():
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": bytes(body), "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    def _token_refusal(self, headers, scope, method):
        given = None
        auth = headers.get("authorization")
        if auth is not None:
            kind, _, value = auth.partition(" ")
            if kind.lower() == "bearer":
                given = value.strip()
        if given is None and method in SAFE_METHODS:  # the event stream and links cannot set headers
            query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
            if query.get("token"):
                given = query["token"][0]
        if given is None:
            return _json(401, "this app needs its token: open the address that `udqd ui` printed (it ends in "
                              "?token=...), or send Authorization: Bearer TOKEN",
                         headers={"WWW-Authenticate": "Bearer"})
        if not hmac.compare_digest(given.encode(), self.token):
            return _json(403, "wrong token: open the address that `udqd ui` printed")
        return None

    @staticmethod
    def _origin_refusal(headers):
        host = (headers.get("host") or "").lower()
        origin = headers.get("origin")
        if origin is not None:
            if _netloc(origin) != host:
                return _json(403, f"cross-origin request refused (Origin {origin!r}): changes come only from "
                                  "the app's own page")
            return None
        referer = headers.get("referer")
        if referer is not None and _netloc(referer) != host:
            return _json(403, "cross-origin request refused (Referer from another site): changes come only "
                              "from the app's own page")
        return None

    @staticmethod
    def _type_refusal(headers):
        ctype = (headers.get("content-type") or "").split(";", 1)[0].strip().lower()
        if ctype != "application/json":
            return _json(415, f"a request that changes the session must be application/json, got "
                              f"{ctype or 'no Content-Type'!r}")
        return None


def token_header(token: str) -> dict:
    """The header a script sends: ``{"Authorization": "Bearer TOKEN"}``."""
    return {"Authorization": f"Bearer {token}"}


