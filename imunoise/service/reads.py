"""The service's hot reads, as JSON bytes: one implementation for two doors.

The metadata, job and analysis GETs are what pollers and dashboards send many times a second.
Each is one function here that returns the finished response body — stored JSON is sent as it
is, never parsed and written again — or raises :class:`ReadError` with the status and message.
The FastAPI routes call these functions (so the OpenAPI schema documents them), and
:class:`HotReads`, an ASGI middleware in front of the router, calls the same functions for a
plain ``GET`` of those paths without going through the framework's routing, dependency
injection and response validation (about 0.3 ms of CPU per request on a small machine;
``benchmarks/service_bench.py`` prints the latency under 50 concurrent clients).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from starlette.types import ASGIApp, Receive, Scope, Send

from imunoise import __version__
from imunoise.service.store import Store

__all__ = ["HotReads", "ReadError", "analysis_json", "health_json", "job_json",
           "recording_json", "result_path"]

_ID = re.compile(r"^[0-9a-f]{32}$")


class ReadError(Exception):
    """A read that answers an error: HTTP ``status`` and the ``detail`` message."""

    def __init__(self, status: int, detail: str) -> None:
        super().__init__(detail)
        self.status = status
        self.detail = detail


def recording_json(store: Store, rec_id: str) -> bytes:
    """``GET /recordings/{id}``: the recording's metadata and latest job (404 if unknown)."""
    doc = store.get_recording_json(rec_id) if _ID.match(rec_id) else None
    if doc is None:
        raise ReadError(404, f"no recording {rec_id!r}")
    return doc


def result_path(store: Store, rec_id: str, filename: str) -> Path:
    """The path of a result file of a recording whose analysis has succeeded.

    Raises
    ------
    ReadError
        404 for an unknown recording or a result that is not there; 409 while the analysis is
        queued or running, or when it failed (with its progress or error).
    """
    if not _ID.match(rec_id):
        raise ReadError(404, f"no recording {rec_id!r}")
    job = store.latest_job(rec_id)  # (the job's row only: no metadata is read)
    if job is None and store.get_recording(rec_id) is None:
        raise ReadError(404, f"no recording {rec_id!r}")
    if job is None or job["status"] != "succeeded":
        status = "missing" if job is None else job["status"]
        detail = f"the analysis is {status}"
        if job is not None and job["status"] == "running":
            detail += f" ({100 * job['progress']:.0f} %)"
        if job is not None and job["error"]:
            detail += f": {job['error']}"
        raise ReadError(409, detail)
    path = store.result_dir(rec_id) / filename
    if not path.is_file():
        raise ReadError(404, f"{filename} is not available for this recording")
    return path


def analysis_json(store: Store, rec_id: str) -> bytes:
    """``GET /recordings/{id}/analysis``: the stored ``imunoise analyze --json`` document."""
    path = result_path(store, rec_id, "analysis.json")
    try:
        return path.read_bytes()
    except FileNotFoundError:  # deleted between the check and the read
        raise ReadError(404, f"no recording {rec_id!r}") from None


def job_json(store: Store, job_id: str,
             pending_failure: Callable[[str], str | None] | None = None) -> bytes:
    """``GET /jobs/{id}``: the job's state (404 if unknown). A failure that the database
    could not record yet (``pending_failure``, full disk) is shown as it is."""
    job = store.get_job(job_id) if _ID.match(job_id) else None
    if job is None:
        raise ReadError(404, f"no job {job_id!r}")
    if job["status"] in ("queued", "running") and pending_failure is not None:
        error = pending_failure(job_id)
        if error is not None:
            job = {**job, "status": "failed", "error": error}
    return json.dumps(job, allow_nan=False).encode()


def health_json(store: Store, executor: Any) -> bytes:
    """``GET /health``: liveness, the active jobs, this process and its role."""
    return json.dumps({"status": "ok", "version": __version__, "executor": executor.kind,
                       "active_jobs": store.count_active(), "pid": os.getpid(),
                       "supervisor": bool(executor.is_supervisor)}).encode()


_RECORDING = re.compile(r"^/recordings/([^/]+)$")
_ANALYSIS = re.compile(r"^/recordings/([^/]+)/analysis$")
_JOB = re.compile(r"^/jobs/([^/]+)$")


class HotReads:
    """ASGI middleware: a plain ``GET`` of ``/health``, ``/recordings/{id}``,
    ``/recordings/{id}/analysis`` or ``/jobs/{id}`` is answered here, by the same functions the
    routes call; everything else (other methods, a query string, other paths) goes on to the
    application. Needs the app's ``state.store`` and ``state.executor`` (set on startup)."""

    def __init__(self, app: ASGIApp, state: Any) -> None:
        self.app = app
        self.state = state

    def _body(self, path: str) -> bytes | None:
        store: Store | None = getattr(self.state, "store", None)
        executor = getattr(self.state, "executor", None)
        if store is None or executor is None:  # not started (yet): the app answers
            return None
        if path == "/health":
            return health_json(store, executor)
        if (m := _ANALYSIS.match(path)) is not None:
            return analysis_json(store, m.group(1))
        if (m := _RECORDING.match(path)) is not None:
            return recording_json(store, m.group(1))
        if (m := _JOB.match(path)) is not None:
            return job_json(store, m.group(1), executor.pending_failure)
        return None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope.get("method") != "GET" or scope.get("query_string"):
            await self.app(scope, receive, send)
            return
        try:
            body = self._body(str(scope.get("path", "")))
        except ReadError as err:
            status, body = err.status, json.dumps({"detail": err.detail}).encode()
        else:
            if body is None:
                await self.app(scope, receive, send)
                return
            status = 200
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})
