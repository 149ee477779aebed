"""/recordings: upload (multipart or raw body), list, metadata, delete, results."""

from __future__ import annotations

import dataclasses
import json
import logging
import re
import shutil
import sqlite3
import warnings
from pathlib import Path
from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.responses import FileResponse, JSONResponse, Response
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import UploadFile
from starlette.exceptions import HTTPException as StarletteHTTPException

from imunoise import recording
from imunoise.errors import ImunoiseError, InputError, UnsupportedFormatError
from imunoise.recording import options
from imunoise.recording.chunked import DEFAULT_MEMORY_LIMIT
from imunoise.service.deps import BodyTooLarge, executor_of, require_token, settings_of, store_of
from imunoise.service.jobs import QueueFullError
from imunoise.service.reads import ReadError, analysis_json, recording_json, result_path
from imunoise.service.schemas import Created, RecordingInfo
from imunoise.service.store import is_disk_full, new_id
from imunoise.service.worker import save_validated

router = APIRouter(tags=["recordings"])
log = logging.getLogger("imunoise.service")

#: HTTP 507 Insufficient Storage: the server's disk is full.
DISK_FULL = 507
_DISK_FULL_UPLOAD = ("no space left on the server's disk to store the upload; the service "
                     "keeps serving the existing results; retry when space has been freed "
                     "(e.g. by deleting recordings)")


def _disk_full(detail: str) -> HTTPException:
    """A 507 Insufficient Storage error with ``detail`` (JSON ``{"detail": ...}``)."""
    return HTTPException(DISK_FULL, detail)

#: Loader options accepted as form fields (multipart) or query parameters (raw body).
OPTIONS = ("rate", "time_column", "time_unit", "columns", "gyro_unit", "accel_unit", "units",
           "kinds", "gaps", "name", "topic")
#: ROS bag files (a ROS2 bag *directory* cannot be uploaded: send its .db3 or .mcap file).
_BAG_SUFFIXES = (".bag", ".mcap", ".db3")
_SUFFIXES = (".csv", ".tsv", ".txt", ".dat", ".npy", ".npz", *_BAG_SUFFIXES)
_CONTENT_TYPES = {"text/csv": ".csv", "text/tab-separated-values": ".tsv",
                  "text/plain": ".txt", "application/x-npy": ".npy",
                  "application/x-npz": ".npz", "application/x-rosbag": ".bag",
                  "application/x-mcap": ".mcap", "application/vnd.sqlite3": ".db3",
                  "application/x-sqlite3": ".db3"}
_ID = re.compile(r"^[0-9a-f]{32}$")
#: The multipart parser's own cap on a text field, as a multiple of the per-field limit: fields
#: up to it are measured and named in the 422; longer ones are cut off by the parser.
_PARSER_SLACK = 16
#: Rooted paths: '/x', a backslash, '~/x', 'C:\\x', 'C:/x'.
_ROOTED = re.compile(r"^(?:[/\\]|~[/\\]|[A-Za-z]:[/\\])")


def _file_suffix(filename: str) -> str:
    name = filename.lower()
    return "".join(Path(name).suffixes[-2:]) if name.endswith(".gz") else Path(name).suffix


def _suffix(filename: str | None, content_type: str | None, fmt: str | None) -> str:
    expected = (f"expected {', '.join(_SUFFIXES)} (text and NumPy files optionally .gz; a "
                "ROS2 bag directory cannot be uploaded: send its .db3 or .mcap file)")
    mime = (content_type or "").split(";")[0].strip().lower()
    if fmt:
        s = "." + fmt.lower().lstrip(".")
    elif filename:
        s = _file_suffix(filename)
        if not s:
            if mime not in _CONTENT_TYPES:
                raise HTTPException(415, f"file name {filename!r} has no suffix and its content "
                                         f"type {mime or 'none'!r} is not a recording type: "
                                         f"{expected}")
            s = _CONTENT_TYPES[mime]
    else:
        s = _CONTENT_TYPES.get(mime, ".csv")
    base = s[:-3] if s.endswith(".gz") else s
    if base not in _SUFFIXES:
        raise HTTPException(415, f"unsupported file type {s!r}: {expected}")
    if base in _BAG_SUFFIXES and base != s:
        raise HTTPException(415, f"unsupported file type {s!r}: a ROS bag is read uncompressed; "
                                 f"upload the {base} file itself")
    return s


def _check_name(value: str, what: str, *, allow_slash: bool) -> str:
    """Refuse a path-like or control-character name (the stored files never use it).

    A display name may contain '/' (``"gyro 1/2"``, ``"</b>"``); it is refused when it reads as
    a path: absolute, with a drive letter, or with a '.' or '..' component. A file name must
    not contain any separator at all (browsers send the base name only).
    """
    if any(ord(c) < 32 or ord(c) == 127 for c in value):
        raise HTTPException(422, f"{what}: control characters (NUL, newline, ...) are not "
                                 f"allowed in {value!r}")
    parts = re.split(r"[/\\]", value)
    path_like = (
        (not allow_slash and len(parts) > 1)
        or _ROOTED.match(value) is not None
        or any(p.strip() in (".", "..") for p in parts)
    )
    if path_like:
        raise HTTPException(422, f"{what}: {value!r} looks like a path; give a plain name")
    return value


def _loader_kwargs(opts: dict[str, str]) -> dict[str, Any]:
    """The loader's keyword arguments from the form fields / query parameters (422 if bad).

    The text options are parsed by :mod:`imunoise.recording.options`, as on the command line.
    """
    try:
        return _parse_options(opts)
    except InputError as exc:
        raise HTTPException(422, str(exc)) from None


def _parse_options(opts: dict[str, str]) -> dict[str, Any]:
    kw: dict[str, Any] = {}
    if opts.get("rate"):
        try:
            kw["rate"] = float(opts["rate"])
        except ValueError:
            raise HTTPException(422, f"rate: expected a number of Hz, got "
                                     f"{opts['rate']!r}") from None
    for key in ("time_unit", "gyro_unit", "accel_unit", "gaps", "topic"):
        if opts.get(key):
            kw[key] = opts[key]
    if opts.get("time_column"):
        kw["time_column"] = options.index_or_name(opts["time_column"], "time_column")
    kw["columns"] = options.parse_columns(opts.get("columns"), "columns")
    kw["units"] = options.parse_pairs(opts.get("units"), "units") or None
    kw["kinds"] = options.parse_pairs(opts.get("kinds"), "kinds") or None
    return kw


def _close(rec: Any) -> None:
    """Release a streamed (chunked) recording's spool files; nothing for one in memory."""
    close = getattr(rec, "close", None)
    if close is not None:
        close()


def _validate(path: Path, kw: dict[str, Any], max_columns: int, max_rows: int,
              limits: Any = None, stream_above: int | None = None) -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the findings are in rec.warnings
        # larger than memory (float64 samples > 512 MiB, a .npy or text upload): checked and
        # later stored chunk by chunk (a ChunkedRecording; its text spool is closed once stored)
        rec: Any = recording.load(path, **kw, limits=limits, stream="auto",
                                  memory_limit=(DEFAULT_MEMORY_LIMIT
                                                if stream_above is None else stream_above))
    problem = None
    if rec.n_channels > max_columns:
        problem = f"{rec.n_channels} channels: at most {max_columns} accepted"
    elif rec.n_samples > max_rows:
        problem = f"{rec.n_samples} rows: at most {max_rows} accepted"
    if problem is not None:
        _close(rec)
        raise HTTPException(422, problem)
    return rec


async def _receive_upload(request: Request, tmp: Path, max_field: int) -> tuple[str, str, dict]:
    """Store the uploaded bytes at ``tmp``; returns (suffix, display name, options)."""
    ctype = request.headers.get("content-type", "")
    opts: dict[str, str] = {}
    if ctype.lower().startswith("multipart/form-data"):
        try:
            form = await request.form(max_files=1, max_fields=len(OPTIONS) + 2,
                                      max_part_size=_PARSER_SLACK * max_field)
        except BodyTooLarge:
            raise  # BodyLimit answers 413
        except StarletteHTTPException as exc:  # the parser's limits and syntax errors
            msg = str(exc.detail)
            if "exceeded maximum size" in msg:
                msg = (f"a form field is too long: more than {_PARSER_SLACK * max_field} bytes; "
                       f"each form field is limited to {max_field} bytes")
            raise HTTPException(422, f"malformed multipart body: {msg}") from None
        except Exception as exc:  # malformed multipart (or its spool file hit a full disk)
            if is_disk_full(exc):
                raise _disk_full(_DISK_FULL_UPLOAD) from None
            raise HTTPException(422, f"malformed multipart body: {exc}") from None
        upload = form.get("file")
        if not isinstance(upload, UploadFile):
            raise HTTPException(422, "multipart upload needs a file field named 'file'")
        for key, value in form.multi_items():
            if key == "file":
                continue
            if key not in OPTIONS:
                raise HTTPException(422, f"unknown form field {key!r}; expected file, "
                                         f"{', '.join(OPTIONS)}")
            if not isinstance(value, str):
                raise HTTPException(422, f"form field {key!r} must be text")
            size = len(value.encode("utf-8"))
            if size > max_field:
                raise HTTPException(422, f"form field {key!r} is too long: {size} bytes, at "
                                         f"most {max_field}")
            opts[key] = value
        filename = upload.filename or ""
        if filename:
            _check_name(filename, "file name", allow_slash=False)
        suffix = _suffix(filename, upload.content_type, None)
        with open(tmp, "wb") as out:
            await run_in_threadpool(shutil.copyfileobj, upload.file, out, 1 << 20)
        await upload.close()
        name = opts.get("name") or filename or "upload"
    else:
        for key, value in request.query_params.multi_items():
            if key not in (*OPTIONS, "format"):
                raise HTTPException(422, f"unknown query parameter {key!r}; expected "
                                         f"{', '.join((*OPTIONS, 'format'))}")
            size = len(value.encode("utf-8"))
            if size > max_field:
                raise HTTPException(422, f"query parameter {key!r} is too long: {size} bytes, "
                                         f"at most {max_field}")
            opts[key] = value
        suffix = _suffix(None, ctype, opts.pop("format", None))
        with open(tmp, "wb") as out:
            async for chunk in request.stream():
                out.write(chunk)
        name = opts.get("name") or "upload"
    _check_name(name, "name", allow_slash=True)
    return suffix, name[:200], opts


@router.post("/recordings", status_code=201, response_model=Created,
             dependencies=[Depends(require_token)])
async def upload_recording(request: Request) -> Created:
    """Upload a static recording (multipart field ``file`` or a raw body); analysis starts."""
    store, settings = store_of(request), settings_of(request)
    if store.count_active() >= settings.max_queue:
        raise HTTPException(503, "the analysis queue is full; retry later",
                            headers={"Retry-After": "5"})
    tmp = store.tmp_path()
    created: list[Path] = []  # files of this upload, removed if it does not complete
    rec_id, job_id = new_id(), new_id()
    try:
        return await _store_upload(request, tmp, rec_id, job_id, created)
    except (OSError, sqlite3.Error) as exc:
        if not is_disk_full(exc):
            raise
        log.warning("upload refused: the disk is full (%s)", type(exc).__name__)
        for p in created:
            p.unlink(missing_ok=True)
        raise _disk_full(_DISK_FULL_UPLOAD) from None
    finally:
        tmp.unlink(missing_ok=True)


async def _store_upload(request: Request, tmp: Path, rec_id: str, job_id: str,
                        created: list[Path]) -> Created:
    """Receive, validate and store an upload; the stored files are appended to ``created``.

    Raises
    ------
    OSError or sqlite3.Error
        When a file or the database cannot be written (the caller answers 507 on a full
        disk and removes ``created``).
    """
    store, settings = store_of(request), settings_of(request)
    suffix, name, opts = await _receive_upload(request, tmp, settings.max_form_bytes)
    if tmp.stat().st_size == 0:
        raise HTTPException(422, "empty upload: the file has no content")
    upload = store.upload_path(rec_id, suffix)
    tmp.replace(upload)
    created.append(upload)
    try:
        rec = await run_in_threadpool(_validate, upload, _loader_kwargs(opts),
                                      settings.max_columns, settings.max_rows,
                                      settings.read_limits, settings.stream_above_bytes)
    except UnsupportedFormatError as exc:
        upload.unlink(missing_ok=True)
        raise HTTPException(415, str(exc).replace(upload.name, "upload")) from None
    except ImunoiseError as exc:
        upload.unlink(missing_ok=True)
        raise HTTPException(422, str(exc).replace(upload.name, "upload")) from None
    except BaseException:
        upload.unlink(missing_ok=True)
        raise
    rec = dataclasses.replace(rec, source=name)  # the display name, not the stored file's
    created.append(store.data_path(rec_id))
    created.append(store.data_path(rec_id).with_suffix(".npy"))  # (a streamed one's samples)
    try:
        await run_in_threadpool(save_validated, rec, store.data_path(rec_id))
    finally:
        _close(rec)
    meta = rec.to_dict()
    store.add_recording(rec_id, name, str(upload), meta, {}, job_id)
    created.clear()  # stored: a later failure is handled by deleting the recording
    try:
        executor_of(request).submit(job_id, rec_id)
    except QueueFullError:
        store.delete_recording(rec_id)
        raise HTTPException(503, "the analysis queue is full; retry later",
                            headers={"Retry-After": "5"}) from None
    return Created(id=rec_id, job_id=job_id)


def _existing(request: Request, rec_id: str) -> dict[str, Any]:
    if not _ID.match(rec_id):
        raise HTTPException(404, f"no recording {rec_id!r}")
    info = store_of(request).get_recording(rec_id)
    if info is None:
        raise HTTPException(404, f"no recording {rec_id!r}")
    return info


@router.get("/recordings", response_model=list[RecordingInfo])
def list_recordings(request: Request) -> list[dict[str, Any]]:
    """All stored recordings, newest first."""
    return store_of(request).list_recordings()


@router.get("/recordings/{rec_id}", response_model=RecordingInfo)
async def get_recording(rec_id: str, request: Request) -> Response:
    """A recording's metadata and loader warnings."""
    try:  # (the stored JSON as it is: no model validation and no second serialisation)
        doc = recording_json(store_of(request), rec_id)
    except ReadError as err:
        raise HTTPException(err.status, err.detail) from None
    return Response(doc, media_type="application/json")


@router.delete("/recordings/{rec_id}", status_code=204, dependencies=[Depends(require_token)])
def delete_recording(rec_id: str, request: Request) -> Response:
    """Delete a recording and its results (409 while its analysis runs).

    Works on a full disk (the files are removed first, which frees space for the database's
    delete); 507 if the database still cannot be written, 503 if it is busy.
    """
    info = _existing(request, rec_id)
    job = info["job"]
    pending = getattr(executor_of(request), "pending_failure", None)
    if job and job["status"] in ("queued", "running") \
            and (pending is None or pending(job["id"]) is None):  # (failed, unrecorded: ok)
        raise HTTPException(409, "the recording's analysis is still "
                                 f"{job['status']}; delete it when it has finished")
    try:
        store_of(request).delete_recording(rec_id)
    except (OSError, sqlite3.Error) as exc:
        log.warning("delete of recording %s failed: %s: %s", rec_id, type(exc).__name__, exc)
        if isinstance(exc, sqlite3.OperationalError) and "locked" in str(exc):
            raise HTTPException(503, "the database is busy; retry the delete",
                                headers={"Retry-After": "2"}) from None
        why = "no space left on the server's disk" if is_disk_full(exc) else \
            f"the server's storage failed ({type(exc).__name__})"
        raise _disk_full(f"{why}: the recording's files were removed but the database could "
                         "not record the deletion; retry the delete") from None
    return Response(status_code=204)


def _result(request: Request, rec_id: str, filename: str) -> Path:
    try:
        return result_path(store_of(request), rec_id, filename)
    except ReadError as err:
        raise HTTPException(err.status, err.detail) from None


@router.get("/recordings/{rec_id}/analysis")
async def get_analysis(rec_id: str, request: Request) -> Response:
    """The ``imunoise analyze --json`` document of the recording.

    Served from the event loop (a small file read; no thread hops), which keeps p95 latency
    low under many concurrent clients.
    """
    try:
        doc = analysis_json(store_of(request), rec_id)  # the stored JSON as it is
    except ReadError as err:
        raise HTTPException(err.status, err.detail) from None
    return Response(doc, media_type="application/json")


@router.get("/recordings/{rec_id}/report")
def get_report(rec_id: str, request: Request) -> FileResponse:
    """The self-contained HTML report."""
    return FileResponse(_result(request, rec_id, "report.html"),
                        media_type="text/html; charset=utf-8")


#: The query parameters of ``GET /recordings/{id}/kalibr.yaml``.
KALIBR_QUERY = ("rostopic", "imu_rate")


@router.get("/recordings/{rec_id}/kalibr.yaml", response_model=None)
def get_kalibr(
    rec_id: str,
    request: Request,
    rostopic: str | None = Query(
        default=None, max_length=200,
        description="the IMU topic written to the file (a ROS name such as /imu0 or "
                    "imu/data; default /imu0), validated as in POST /process-noise"),
    imu_rate: float | None = Query(
        default=None, gt=0.0, le=1e6, allow_inf_nan=False,
        description="Kalibr's update_rate, Hz (default: the recording's rate)"),
) -> Response:
    """Kalibr's imu.yaml from the analysis.

    Without query parameters: the file the analysis stored (``rostopic`` /imu0, the
    recording's rate). With ``rostopic`` or ``imu_rate``: the same document rendered again
    from the stored analysis by :func:`imunoise.exports.kalibr_from_analysis`, the function
    the analysis used (so the defaults give the stored file byte for byte).
    """
    path = _result(request, rec_id, "kalibr.yaml")  # 404 / 409 as for the stored file
    unknown = [k for k in request.query_params if k not in KALIBR_QUERY]
    if unknown:
        raise HTTPException(422, f"unknown query parameter {unknown[0]!r}; expected "
                                 f"{', '.join(KALIBR_QUERY)}")
    if rostopic is None and imu_rate is None:
        return FileResponse(path, media_type="application/yaml")
    from imunoise.exports import ExportError, kalibr_from_analysis

    try:
        doc = json.loads(_result(request, rec_id, "analysis.json").read_text(encoding="utf-8"))
        text = kalibr_from_analysis(doc, rate_hz=imu_rate,
                                    rostopic="/imu0" if rostopic is None else rostopic,
                                    label=f"recording {rec_id}").text
    except FileNotFoundError:  # deleted between the check and the read
        raise HTTPException(404, f"no recording {rec_id!r}") from None
    except ExportError as exc:
        raise HTTPException(422, str(exc)) from None
    return Response(text, media_type="application/yaml")


def not_found_json(detail: str) -> JSONResponse:
    """A 404 JSON response."""
    return JSONResponse({"detail": detail}, status_code=404)
