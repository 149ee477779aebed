"""/batches: several recordings analysed with the same options in one job, and compared.

``POST /batches`` (multipart) takes one ``file`` field per recording (as many as
``IMUNOISE_MAX_BATCH_FILES``, all together at most ``IMUNOISE_MAX_BATCH_MB``, each at most
``IMUNOISE_MAX_UPLOAD_MB``), the loader options of ``POST /recordings`` and the analysis options
of :data:`~imunoise.service.batchjob.ANALYSIS_FIELDS` as text fields (applied to every file),
and ``name`` (the batch's display name). Every file is validated at once, as ``POST
/recordings`` validates one (415 / 422 naming the file); then each is stored as an ordinary
recording — every ``/recordings/{id}`` route works on it, ``GET /recordings/{id}`` names its
``batch_id`` — and one job of kind ``batch`` analyses them all (:mod:`imunoise.service.
batchjob`; on the dask executor one task per recording). Results: ``GET /batches/{id}`` (the
options, the batch's job, each recording's id, name, own job, and its N, B, K once analysed, or
its error), ``GET /batches/{id}/report`` (the comparison report). ``DELETE /batches/{id}``
deletes the batch and its recordings.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import re
import shutil
import sqlite3
from pathlib import Path
from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Request
from fastapi.responses import FileResponse, Response
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import UploadFile
from starlette.exceptions import HTTPException as StarletteHTTPException

from imunoise.errors import ImunoiseError, InputError, UnsupportedFormatError
from imunoise.service import batchjob
from imunoise.service.deps import BodyTooLarge, executor_of, require_token, settings_of, store_of
from imunoise.service.jobs import QueueFullError
from imunoise.service.routes import recordings
from imunoise.service.routes.recordings import (
    _check_name,
    _close,
    _loader_kwargs,
    _suffix,
    _validate,
)
from imunoise.service.schemas import BatchCreated, BatchInfo, Created
from imunoise.service.store import Store, is_disk_full, new_id
from imunoise.service.worker import save_validated

router = APIRouter(tags=["batches"])
log = logging.getLogger("imunoise.service")

_ID = re.compile(r"^[0-9a-f]{32}$")
#: The loader options (those of ``POST /recordings`` but the per-file ``name``).
LOADER_FIELDS = tuple(o for o in recordings.OPTIONS if o != "name")
#: Every text field of ``POST /batches``.
TEXT_FIELDS = (*LOADER_FIELDS, *batchjob.ANALYSIS_FIELDS, "name")
_PARSER_SLACK = 16
_DISK_FULL = 507


def _display(filename: str) -> str:
    base = re.split(r"[/\\]", filename)[-1] if filename else "upload"
    return "".join(c for c in base if c.isprintable())[:200] or "upload"


async def _receive(request: Request, max_files: int, max_field: int
                   ) -> tuple[list[UploadFile], dict[str, str], Any]:
    """The uploaded files and the text fields (the form is closed by the caller)."""
    ctype = request.headers.get("content-type", "")
    if not ctype.lower().startswith("multipart/form-data"):
        raise HTTPException(415, "POST /batches takes a multipart/form-data body: one 'file' "
                                 f"field per recording and the text fields "
                                 f"{', '.join(TEXT_FIELDS)}")
    try:
        form = await request.form(max_files=max_files, max_fields=len(TEXT_FIELDS) + 2,
                                  max_part_size=_PARSER_SLACK * max_field)
    except BodyTooLarge:
        raise
    except StarletteHTTPException as exc:
        msg = str(exc.detail)
        if "Too many files" in msg:
            raise HTTPException(422, f"file: more than {max_files} files; a batch takes at "
                                     f"most {max_files} (IMUNOISE_MAX_BATCH_FILES)") from None
        raise HTTPException(422, f"malformed multipart body: {msg}") from None
    except Exception as exc:
        if is_disk_full(exc):
            raise HTTPException(_DISK_FULL, "no space left on the server's disk to store the "
                                            "upload") from None
        raise HTTPException(422, f"malformed multipart body: {exc}") from None
    files: list[UploadFile] = []
    fields: dict[str, str] = {}
    try:
        for key, value in form.multi_items():
            if key == "file":
                if not isinstance(value, UploadFile):
                    raise HTTPException(422, "form field 'file' must be a file")
                files.append(value)
            elif key in TEXT_FIELDS:
                if not isinstance(value, str):
                    raise HTTPException(422, f"form field {key!r} must be text")
                if key in fields:
                    raise HTTPException(422, f"form field {key!r} is given twice")
                size = len(value.encode("utf-8"))
                if size > max_field:
                    raise HTTPException(422, f"form field {key!r} is too long: {size} bytes, "
                                             f"at most {max_field}")
                fields[key] = value
            else:
                raise HTTPException(422, f"unknown form field {key!r}; expected 'file' (one "
                                         f"per recording) or {', '.join(TEXT_FIELDS)}")
        if not files:
            raise HTTPException(422, "file: a batch needs at least one recording (one "
                                     "multipart file field named 'file' per recording)")
    except BaseException:
        await form.close()
        raise
    return files, fields, form


def _member_error(status: int, name: str, detail: str) -> HTTPException:
    """An error naming the uploaded file (once: the loader's own "name: " prefix is dropped)."""
    return HTTPException(status, f"file {name!r}: {detail.removeprefix(f'{name}: ')}")


async def _store_batch(request: Request, batch_id: str, job_id: str,
                       created: list[Path]) -> BatchCreated:
    store, settings = store_of(request), settings_of(request)
    files, fields, form = await _receive(request, settings.max_batch_files,
                                         settings.max_form_bytes)
    try:
        loader = {k: v for k, v in fields.items() if k in LOADER_FIELDS}
        kw = _loader_kwargs(loader)
        try:
            options = batchjob.AnalysisOptions.from_fields(
                {k: v for k, v in fields.items() if k in batchjob.ANALYSIS_FIELDS})
        except InputError as exc:
            raise HTTPException(422, str(exc)) from None
        name = fields.get("name", "").strip()
        if name:
            _check_name(name, "name", allow_slash=True)
        names = []
        for up in files:
            if up.filename:
                _check_name(up.filename, "file name", allow_slash=False)
            names.append(_display(up.filename or ""))
        labels = batchjob.unique_labels(names)
        name = (name or f"{len(files)} recordings: {', '.join(labels[:3])}"
                + (", ..." if len(labels) > 3 else ""))[:200]
        members: list[dict[str, Any]] = []
        for up, label in zip(files, labels, strict=True):
            try:
                suffix = _suffix(up.filename or "", up.content_type, None)
            except HTTPException as exc:
                raise _member_error(exc.status_code, label, str(exc.detail)) from None
            rec_id = new_id()
            upload = store.upload_path(rec_id, suffix)
            created.append(upload)
            with open(upload, "wb") as out:
                await run_in_threadpool(shutil.copyfileobj, up.file, out, 1 << 20)
            size = upload.stat().st_size
            if size == 0:
                raise _member_error(422, label, "empty upload: the file has no content")
            if size > settings.max_upload_bytes:
                raise _member_error(413, label, f"{size} bytes, more than the upload budget "
                                                f"of {settings.max_upload_bytes} bytes "
                                                "(IMUNOISE_MAX_UPLOAD_MB)")
            try:
                rec = await run_in_threadpool(_validate, upload, kw, settings.max_columns,
                                              settings.max_rows, settings.read_limits,
                                              settings.stream_above_bytes)
            except UnsupportedFormatError as exc:
                raise _member_error(415, label, str(exc).replace(upload.name, label)) from None
            except ImunoiseError as exc:
                raise _member_error(422, label, str(exc).replace(upload.name, label)) from None
            except HTTPException as exc:
                raise _member_error(exc.status_code, label, str(exc.detail)) from None
            rec = dataclasses.replace(rec, source=label)
            created.append(store.data_path(rec_id))
            created.append(store.data_path(rec_id).with_suffix(".npy"))  # (streamed samples)
            try:
                await run_in_threadpool(save_validated, rec, store.data_path(rec_id))
            finally:
                _close(rec)
            members.append({"id": rec_id, "name": label, "upload": str(upload),
                            "meta": {**rec.to_dict(), "batch_id": batch_id},
                            "options": {"batch": batch_id, "analysis": options.to_json()},
                            "job_id": new_id()})
            del rec
    finally:
        await form.close()
    meta = {"options": {"loader": loader, "analysis": options.to_json()},
            "n_recordings": len(members)}
    plan = {"name": name, "analysis": options.to_json(),
            "members": [{"id": m["id"], "job_id": m["job_id"], "name": m["name"]}
                        for m in members]}
    store.add_batch(batch_id, name, meta, plan, job_id, members)
    created.clear()  # stored: a later failure is handled by deleting the batch
    try:
        executor_of(request).submit(job_id, batch_id)
    except QueueFullError:
        _delete_batch(store, batch_id)
        raise HTTPException(503, "the job queue is full; retry later",
                            headers={"Retry-After": "5"}) from None
    return BatchCreated(id=batch_id, job_id=job_id,
                        recordings=[Created(id=m["id"], job_id=m["job_id"]) for m in members])


@router.post("/batches", status_code=201, response_model=BatchCreated,
             dependencies=[Depends(require_token)])
async def create_batch(request: Request) -> BatchCreated:
    """Upload several recordings; one job analyses them all (multipart: see the module)."""
    store, settings = store_of(request), settings_of(request)
    if store.count_active() >= settings.max_queue:
        raise HTTPException(503, "the job queue is full; retry later",
                            headers={"Retry-After": "5"})
    created: list[Path] = []
    batch_id, job_id = new_id(), new_id()
    try:
        return await _store_batch(request, batch_id, job_id, created)
    except (OSError, sqlite3.Error) as exc:
        if not is_disk_full(exc):
            raise
        raise HTTPException(_DISK_FULL, "no space left on the server's disk to store the "
                                        "upload") from None
    finally:
        for p in created:
            p.unlink(missing_ok=True)


def _members(store: Store, batch_id: str, *, summaries: bool) -> list[dict[str, Any]]:
    plan = store.recording_options(batch_id)
    out = []
    for k, m in enumerate(plan.get("members", [])):
        job = store.get_job(m["job_id"])
        entry: dict[str, Any] = {"index": k, "id": m["id"], "name": m["name"],
                                 "status": "deleted" if job is None else job["status"],
                                 "error": None if job is None else job["error"], "job": job,
                                 "summary": None}
        if summaries and job is not None and job["status"] == "succeeded":
            try:
                doc = json.loads((store.result_dir(m["id"]) / "analysis.json")
                                 .read_text(encoding="utf-8"))
            except FileNotFoundError:  # deleted meanwhile
                entry["status"] = "deleted"
            else:
                entry["summary"] = batchjob.member_summary(doc)
        out.append(entry)
    return out


def _info(request: Request, batch_id: str) -> dict[str, Any]:
    info = store_of(request).get_recording(batch_id, kind="batch") \
        if _ID.match(batch_id) else None
    if info is None:
        raise HTTPException(404, f"no batch {batch_id!r}")
    return info


@router.get("/batches", response_model=list[BatchInfo])
def list_batches(request: Request) -> list[dict[str, Any]]:
    """All batches, newest first (their recordings without the N, B, K summaries)."""
    store = store_of(request)
    return [{**b, "recordings": _members(store, b["id"], summaries=False)}
            for b in store.list_recordings(kind="batch")]


@router.get("/batches/{batch_id}", response_model=BatchInfo)
def get_batch(batch_id: str, request: Request) -> dict[str, Any]:
    """A batch's options and job, and each recording's id, name, job and (once analysed) its
    N, B, K per channel, or its error."""
    info = _info(request, batch_id)
    return {**info, "recordings": _members(store_of(request), batch_id, summaries=True)}


@router.get("/batches/{batch_id}/report")
def get_batch_report(batch_id: str, request: Request) -> FileResponse:
    """The comparison report (self-contained HTML): every recording's fit statistic per axis
    on one plot, the N, B, K table and their spread."""
    info = _info(request, batch_id)
    job = info.get("job")
    if job is None or job["status"] != "succeeded":
        status = "missing" if job is None else job["status"]
        detail = f"the batch is {status}"
        if job is not None and job["status"] == "running":
            detail += f" ({100 * job['progress']:.0f} %)"
        if job is not None and job.get("error"):
            detail += f": {job['error']}"
        raise HTTPException(409, detail)
    path = store_of(request).result_dir(batch_id) / "report.html"
    if not path.is_file():
        raise HTTPException(404, "report.html is not available for this batch")
    return FileResponse(path, media_type="text/html; charset=utf-8")


def _delete_batch(store: Store, batch_id: str) -> None:
    for m in store.recording_options(batch_id).get("members", []):
        if store.batch_of(m["id"]) == batch_id:
            store.delete_recording(m["id"])
    store.delete_recording(batch_id)


@router.delete("/batches/{batch_id}", status_code=204, dependencies=[Depends(require_token)])
def delete_batch(batch_id: str, request: Request) -> Response:
    """Delete a batch, its recordings and their results (409 while its job runs)."""
    info = _info(request, batch_id)
    job = info["job"]
    pending = getattr(executor_of(request), "pending_failure", None)
    if job and job["status"] in ("queued", "running") \
            and (pending is None or pending(job["id"]) is None):
        raise HTTPException(409, f"the batch's job is still {job['status']}; delete it when "
                                 "it has finished")
    try:
        _delete_batch(store_of(request), batch_id)
    except (OSError, sqlite3.Error) as exc:
        log.warning("delete of batch %s failed: %s: %s", batch_id, type(exc).__name__, exc)
        raise HTTPException(_DISK_FULL if is_disk_full(exc) else 503,
                            "the batch's files were removed but the database could not "
                            "record the deletion; retry the delete") from None
    return Response(status_code=204)
