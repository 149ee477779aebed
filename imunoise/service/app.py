"""The FastAPI application: a thin adapter over the imunoise library.

``create_app(settings)`` wires the store (SQLite, WAL), the job executor (local worker processes
or dask) and one router per resource. Jobs that were queued or running when the process died
are re-run on start (up to ``max_attempts`` starts in all).

Run one server process per data directory: each process has its own executor and re-runs the
unfinished jobs on start, so two processes on one directory would run jobs twice. Scale the
analyses out with ``--dask`` instead.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from imunoise import __version__
from imunoise.errors import ImunoiseError, UnsupportedFormatError
from imunoise.service.deps import BodyLimit, RequireToken
from imunoise.service.jobs import make_executor
from imunoise.service.routes import datasheets, jobs, pages, process_noise, recordings
from imunoise.service.schemas import Health
from imunoise.service.settings import Settings
from imunoise.service.store import Store

__all__ = ["create_app"]

_log = logging.getLogger("imunoise.service")

#: Paths with the upload budget (``max_upload_mb``); every other body has ``max_json_kb``.
UPLOAD_PATHS: tuple[str, ...] = ("/recordings",)


def create_app(settings: Settings | None = None) -> FastAPI:
    """The imunoise web app for ``settings`` (default: from the environment)."""
    settings = settings or Settings.from_env()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = Store(settings.data_dir)
        store.clean_tmp()  # partial uploads of a killed server
        # (a dask client connects here: blocking, so not on the event loop)
        executor = await run_in_threadpool(make_executor, store, settings.workers,
                                           settings.max_queue, settings.dask_scheduler,
                                           settings.job_timeout)
        app.state.store = store
        app.state.executor = executor
        # no upload is ever lost: what was queued or running when the server stopped runs now
        for job in store.requeue_unfinished(max(1, settings.max_attempts)):
            executor.submit(job["id"], job["recording_id"], force=True)
        try:
            yield
        finally:
            await run_in_threadpool(executor.shutdown)

    app = FastAPI(title="imunoise", version=__version__, lifespan=lifespan,
                  description="IMU noise characterization: upload static recordings, get the "
                              "Allan family with intervals, noise terms, reports and Q.")
    app.state.settings = settings
    # added last = runs first: CORS, then the token (before any body byte), then the budgets
    upload = (settings.max_upload_bytes, "IMUNOISE_MAX_UPLOAD_MB")
    app.add_middleware(BodyLimit, limit=settings.max_json_bytes, setting="IMUNOISE_MAX_JSON_KB",
                       per_path={p: upload for p in UPLOAD_PATHS})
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
    async def health(request: Request) -> Health:
        """Liveness and the number of active jobs."""
        # async: a probe must not wait for a free thread when every thread is busy with
        # uploads (a WAL read never waits for a writer)
        kind = "dask" if settings.dask_scheduler else "local"
        return Health(status="ok", version=__version__, executor=kind,
                      active_jobs=request.app.state.store.count_active())

    for router in (recordings.router, jobs.router, datasheets.router, process_noise.router,
                   pages.router):
        app.include_router(router)
    return app
