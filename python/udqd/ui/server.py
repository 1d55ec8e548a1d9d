"""The HTTP API and the page (FastAPI; OpenAPI schema at ``/docs``).

Every request is validated: wrong types and shapes give 422 (pydantic),
bad values 400, unknown ids 404, a busy session or a stale archive version
409, a session that could not be written 507 (disk full) or 500, each with a
message in ``detail``. A request that fails changes nothing.

Who may send them is :mod:`udqd.ui.security`'s job: the Host allow-list,
the token, the same-origin rule, JSON-only changes and the body cap.
"""

from __future__ import annotations

import asyncio
import json
from importlib import resources
from pathlib import Path
from typing import Literal, Optional


from fastapi import FastAPI, Request
from starlette.middleware.trustedhost import TrustedHostMiddleware
from fastapi.responses import FileResponse, JSONResponse, Response, StreamingResponse
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, Field

from .. import palette
from .security import RequestGuard, allowed_hosts, resolve_token
from .service import MAX_GENERATIONS, MAX_PATHS, Busy, NotFound, SessionService, Stale, save_error_detail

STATIC = Path(str(resources.files("udqd.ui") / "static"))


def plotly_js() -> Path:
    """``plotly.min.js`` as shipped inside the installed ``plotly`` package."""
    import plotly

    path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    if not path.exists():
        raise FileNotFoundError(f"plotly.min.js not found in the plotly package at {path}")
    return path


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class SelectionEdit(_Strict):
    op: Literal["set", "add", "remove", "invert", "clear"]
    version: int = Field(description="archive version the cells refer to (from /api/archive)")
    cells: Optional[list[int]] = Field(default=None, description="cell indices (set, add, remove)")


class IlluminateRequest(_Strict):
    generations: int = Field(ge=1, le=MAX_GENERATIONS)


class DecisionRequest(_Strict):
    variant: str = Field(default="combined", description="a registered variant (udqd.variants.names())")
    space: Optional[str] = Field(default=None, description="model the selection on 'genome' or 'behaviour' "
                                 "(default: the session's; behaviour needs a task with a descriptor)")
    penalty_weight: Optional[float] = Field(default=None, ge=0, le=1e6,
                                            description="w_p (default: the task's paper value)")
    version: int = Field(description="archive version the cells refer to (from /api/archive)")
    cells: list[int] = Field(description="the selected cells (what this page shows as selected)")


class PathsRequest(_Strict):
    cells: list[int] = Field(max_length=MAX_PATHS)
    max_points: int = Field(default=200, ge=2, le=5000)


def create_app(service: SessionService, *, token: str | None = None, host: str | None = None) -> FastAPI:
    """The app serving ``service``'s session.

    ``token``: the per-launch token every API request must carry (default:
    ``$UDQD_UI_TOKEN``, else a new random one; ``app.state.token``).
    ``host``: the ``--host`` the server listens on, served beside
    127.0.0.1, localhost and [::1]; requests naming any other Host get 400.
    """
    app = FastAPI(title="udqd design session", version="1",
                  description="User driven quality diversity: select by hand, steer the search. Every /api/ "
                              "request carries the token that `udqd ui` printed: Authorization: Bearer TOKEN.")
    app.state.service = service
    app.state.token = resolve_token(token)
    app.add_middleware(RequestGuard, token=app.state.token, max_body=service.max_body)
    app.add_middleware(TrustedHostMiddleware, allowed_hosts=allowed_hosts(host))  # outermost: added last

    def _err(status, exc):
        return JSONResponse({"detail": str(exc)}, status_code=status)

    def _os_err(request, exc):
        status, detail = save_error_detail(exc)
        return JSONResponse({"detail": detail}, status_code=status)

    app.add_exception_handler(OSError, _os_err)
    app.add_exception_handler(Busy, lambda r, e: _err(409, e))
    app.add_exception_handler(Stale, lambda r, e: _err(409, e))
    app.add_exception_handler(NotFound, lambda r, e: _err(404, e))
    app.add_exception_handler(ValueError, lambda r, e: _err(400, e))
    app.add_exception_handler(TypeError, lambda r, e: _err(400, e))

    @app.get("/", include_in_schema=False)
    def index():
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-cache"})

    @app.get("/favicon.ico", include_in_schema=False)
    def favicon():
        return FileResponse(STATIC / "favicon.svg", media_type="image/svg+xml")

    @app.get("/static/plotly.min.js", include_in_schema=False)
    def plotly_bundle():
        return FileResponse(plotly_js(), media_type="text/javascript")

    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/api/task", summary="The task, its grid and the decision variants")
    def task():
        return service.task_info()

    @app.get("/api/palette", summary="One colour per meaning (shared with the saved pictures)")
    def get_palette():
        return palette.as_dict()

    @app.get("/api/maze", summary="The maze's walls as polylines, its start and exits")
    def maze():
        return service.maze_info()

    @app.get("/api/status", summary="Job, progress, counts")
    def status():
        return service.status()

    @app.get("/api/events", summary="Server-sent events: the status while a job runs (ends when idle)")
    async def events(request: Request):
        async def stream():
            last = None
            while True:
                if await request.is_disconnected():
                    break
                st = service.status()
                text = json.dumps(st)
                if text != last:
                    yield f"data: {text}\n\n"
                    last = text
                if not st["busy"]:
                    break
                await asyncio.sleep(0.25)

        return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"})

    @app.get("/api/archive", summary="The elites as columns (cell, map x/y, scores, exit, drift, membership)")
    def archive():
        return service.archive_payload()

    @app.get("/api/selection", summary="The hand-made selection (cell indices)")
    def get_selection():
        return service.selection()

    @app.post("/api/selection", summary="Edit the selection: set / add / remove cells, invert, clear")
    def edit_selection(body: SelectionEdit):
        return service.edit_selection(body.op, body.version, body.cells)

    @app.post("/api/selection/undo", summary="Undo the last selection edit")
    def undo_selection():
        return service.undo_selection()

    @app.post("/api/paths", summary="Paths (planning) or trajectories (control) of some elites")
    def paths(body: PathsRequest):
        return service.paths(body.cells, body.max_points)

    @app.post("/api/drawings", summary="Drawings of some elites (the task's own, or their genomes)")
    def drawings(body: PathsRequest):
        return service.drawings(body.cells, body.max_points)

    @app.get("/api/prototypes", summary="The map's classes, each with its medoid (HDBSCAN)")
    def prototypes():
        return service.prototypes()

    @app.post("/api/map/remap", status_code=202, summary="A new layout of the similarity map, aligned to the old")
    def remap():
        return service.remap()

    @app.post("/api/illuminate", status_code=202, summary="Start N generations in the worker (progress: /api/events)")
    def illuminate(body: IlluminateRequest):
        return service.illuminate(body.generations)

    @app.post("/api/illuminate/cancel", summary="Stop the illumination; what was found is kept")
    def cancel():
        return service.cancel()

    @app.get("/api/decisions", summary="The decision history with before/after metrics")
    def decisions():
        return service.decision_rows()

    @app.post("/api/decisions", status_code=201, summary="Apply the selection as a decision")
    def decide(body: DecisionRequest):
        return service.decide(body.variant, body.penalty_weight, body.version, body.cells, body.space)

    @app.post("/api/decisions/{k}/retract", summary="Take decision k back (its penalty goes)")
    def retract(k: int):
        return service.retract(k)

    @app.post("/api/save", summary="Write the session to its folder (also done after every change)")
    def save():
        return service.save()

    @app.get("/api/export/selection.csv", summary="The selected elites as CSV")
    def export_csv():
        return Response(service.export_csv(), media_type="text/csv",
                        headers={"Content-Disposition": 'attachment; filename="selection.csv"'})

    @app.get("/api/export/genomes.npy", summary="The selected genomes as a .npy array")
    def export_npy():
        return Response(service.export_npy(), media_type="application/octet-stream",
                        headers={"Content-Disposition": 'attachment; filename="genomes.npy"'})

    @app.get("/api/export/picture.png", summary="The selection's drawings, archive and map")
    def export_png():
        return Response(service.export_png(), media_type="image/png",
                        headers={"Content-Disposition": 'attachment; filename="selection.png"'})

    return app
