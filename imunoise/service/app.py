"""The FastAPI application: a thin adapter over the imunoise library.

``create_app(settings)`` wires the store (SQLite, WAL), the job dispatcher and one router per
resource. Jobs that were queued or running when the process died are re-run on start (up to
``max_attempts`` starts in all).

Any number of server processes may serve one data directory (``imunoise serve --processes N``
starts them on one socket): one of them, the holder of the data directory's executor lock,
owns the job executor (local worker processes or dask) and runs every process's jobs; the
others only serve, and one of them takes over when it dies (:mod:`imunoise.service.dispatch`).
:func:`serve_app` is the factory each of those processes calls.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.openapi.utils import get_openapi
from fastapi.responses import JSONResponse, Response
from starlette.concurrency import run_in_threadpool

from imunoise import __version__
from imunoise.errors import ImunoiseError, UnsupportedFormatError
from imunoise.service.deps import BodyLimit, RequireToken
from imunoise.service.dispatch import Dispatcher
from imunoise.service.openapi import complete as complete_openapi
from imunoise.service.reads import HotReads, health_json
from imunoise.service.routes import (
    batches,
    datasheets,
    docs,
    jobs,
    navigations,
    pages,
    process_noise,
    recordings,
)
from imunoise.service.schemas import Health
from imunoise.service.settings import Settings
from imunoise.service.store import Store

__all__ = ["SETTINGS_ENV", "create_app", "serve_app"]

_log = logging.getLogger("imunoise.service")

#: Paths with the upload budget (``max_upload_mb``); every other body has ``max_json_kb``.
UPLOAD_PATHS: tuple[str, ...] = ("/recordings", "/navigations")
#: The batch upload: its own budget (``max_batch_mb``, all files together).
BATCH_PATH = "/batches"


def create_app(settings: Settings | None = None) -> FastAPI:
    """The imunoise web app for ``settings`` (default: from the environment)."""
    settings = settings or Settings.from_env()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = Store(settings.data_dir)
        dispatcher = Dispatcher(store, settings)
        # the supervisor cleans partial uploads, starts the executor (a dask client connects
        # here: blocking, so not on the event loop) and re-runs what was left unfinished
        await run_in_threadpool(dispatcher.start)
        app.state.store = store
        app.state.executor = dispatcher
        try:
            yield
        finally:
            await run_in_threadpool(dispatcher.shutdown)

    app = FastAPI(title="imunoise", version=__version__, lifespan=lifespan,
                  docs_url=None, redoc_url=None,  # (served with local assets: routes/docs.py)
                  description="IMU noise characterization: upload static recordings, get the "
                              "Allan family with intervals, noise terms, reports and Q.")
    app.state.settings = settings
    # added last = runs first: CORS, then the token (before any body byte), then the budgets,
    # then the hot reads (plain GETs answered without the router)
    app.add_middleware(HotReads, state=app.state)
    upload = (settings.max_upload_bytes, "IMUNOISE_MAX_UPLOAD_MB")
    budgets = {p: upload for p in UPLOAD_PATHS}
    budgets[BATCH_PATH] = (settings.max_batch_bytes, "IMUNOISE_MAX_BATCH_MB")
    app.add_middleware(BodyLimit, limit=settings.max_json_bytes, setting="IMUNOISE_MAX_JSON_KB",
                       per_path=budgets)
    app.add_middleware(RequireToken, token=settings.api_token)
    if settings.cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=list(settings.cors_origins),
                           allow_methods=["GET", "POST", "DELETE"],
                           allow_headers=["Authorization", "Content-Type"])

    @app.exception_handler(UnsupportedFormatError)
    async def unsupported(request: Request, exc: UnsupportedFormatError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=415)

    @app.exception_handler(ImunoiseError)
    async def bad_input(request: Request, exc: ImunoiseError) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=422)

    @app.exception_handler(RequestValidationError)
    async def bad_request(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = [{"loc": list(e.get("loc", ())), "msg": e.get("msg", "")}
                  for e in exc.errors()]
        msg = "; ".join(f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in errors)
        return JSONResponse({"detail": msg or "invalid request", "errors": errors},
                            status_code=422)

    @app.exception_handler(Exception)
    async def internal(request: Request, exc: Exception) -> JSONResponse:
        # last resort: the traceback goes to the server log, the client learns nothing of it
        _log.error("internal error on %s %s", request.method, request.url.path, exc_info=exc)
        return JSONResponse({"detail": "internal error (logged)"}, status_code=500)

    @app.get("/health", response_model=Health, tags=["health"])
    async def health(request: Request) -> Response:
        """Liveness, the number of active jobs, the answering process and its role."""
        # async: a probe must not wait for a free thread when every thread is busy with
        # uploads (a WAL read never waits for a writer)
        return Response(health_json(request.app.state.store, request.app.state.executor),
                        media_type="application/json")

    for router in (recordings.router, batches.router, navigations.router, jobs.router,
                   datasheets.router, process_noise.router, pages.router, docs.router):
        app.include_router(router)

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            base = get_openapi(title=app.title, version=app.version,
                               description=app.description, routes=app.routes)
            app.openapi_schema = complete_openapi(base, recordings.OPTIONS)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
    return app


#: Environment variable through which ``imunoise serve --processes N`` hands its settings to
#: the server processes (JSON of :class:`Settings`).
SETTINGS_ENV = "IMUNOISE_SERVE_SETTINGS"


def serve_app() -> FastAPI:
    """The app of one of the server processes of ``imunoise serve --processes N``.

    The settings come from :data:`SETTINGS_ENV` (else from the environment). The process ends
    when the process that started it ends — a killed ``imunoise serve`` leaves no server
    process behind, nor the worker processes of its supervisor.
    """
    raw = os.environ.get(SETTINGS_ENV)
    settings = Settings.from_json(json.loads(raw)) if raw else Settings.from_env()
    _end_with_parent()
    return create_app(settings)


def _end_with_parent() -> None:
    """End this process (exit status 1) as soon as its parent process has ended."""
    import select
    import threading

    parent = os.getppid()
    try:
        fd = os.pidfd_open(parent)
    except ProcessLookupError:
        os._exit(1)
    except (AttributeError, OSError):  # pragma: no cover - no pidfd (not Linux >= 5.3)
        return

    def watch() -> None:
        select.select([fd], [], [])  # readable once the parent has exited
        _log.error("the parent process %d ended: stopping server process %d", parent,
                   os.getpid())
        os._exit(1)

    threading.Thread(target=watch, name="imunoise-parent-watch", daemon=True).start()
