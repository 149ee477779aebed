"""The OpenAPI document: what the routes' signatures cannot say, added in one place.

FastAPI derives the schema from the route functions. Three things it cannot see are completed
here by :func:`complete`:

* the upload bodies (the routes read the request stream themselves, so that they can enforce
  the budgets while streaming): ``POST /recordings`` takes a multipart form with the ``file``
  and the loader options, or a raw body of a recording type with the options as query
  parameters; ``POST /navigations`` a multipart form with the drive's files, one noise source
  and the options; ``POST /batches`` a multipart form with several ``file`` fields and the
  loader and analysis options;
* the media types of the responses that are not JSON (the HTML reports, Kalibr's YAML, the
  trajectory CSV, the ``format`` choices of ``POST /process-noise``);
* the error answers: every 4xx/5xx the service gives is ``{"detail": "..."}`` (a validation
  error adds ``errors``), listed per operation with what causes it.
"""

from __future__ import annotations

import copy
from typing import Any

__all__ = ["ERRORS", "complete"]

_ERROR_REF = {"$ref": "#/components/schemas/Error"}
_ERROR_SCHEMA: dict[str, Any] = {
    "title": "Error", "type": "object", "required": ["detail"],
    "description": "Every error answer: what is wrong, naming the field, file line or limit.",
    "properties": {
        "detail": {"type": "string", "title": "Detail"},
        "errors": {"type": "array", "title": "Errors",
                   "description": "request validation only: each offending field",
                   "items": {"type": "object", "properties": {
                       "loc": {"type": "array", "items": {}}, "msg": {"type": "string"}}}},
    },
}

#: What each error status means in this API.
ERRORS: dict[int, str] = {
    401: "a bearer token is required (IMUNOISE_API_TOKEN is set) and was missing or wrong",
    404: "no such recording, navigation, batch, job, datasheet or result",
    409: "the analysis (navigation, batch) is queued, running or failed (the detail says "
         "which, with the error)",
    413: "the body is larger than its budget (IMUNOISE_MAX_UPLOAD_MB / IMUNOISE_MAX_JSON_KB / "
         "IMUNOISE_MAX_BATCH_MB; a batch's file: IMUNOISE_MAX_UPLOAD_MB)",
    415: "the upload is not a recording type (CSV/TSV/TXT/DAT, NPY/NPZ, ROS bag, optionally .gz)",
    422: "the request or the file's content is invalid (the loader's message: line, column)",
    500: "an internal error (logged on the server; the answer says nothing more)",
    503: "the job queue is full or the database is busy; retry after Retry-After seconds",
    507: "the server's disk is full",
}

_WRITE = (401, 413, 422, 500, 507)
_OPERATIONS: dict[tuple[str, str], tuple[int, ...]] = {
    ("post", "/recordings"): (*_WRITE, 415, 503),
    ("get", "/recordings/{rec_id}"): (404, 500),
    ("delete", "/recordings/{rec_id}"): (401, 404, 409, 500, 503, 507),
    ("get", "/recordings/{rec_id}/analysis"): (404, 409, 500),
    ("get", "/recordings/{rec_id}/report"): (404, 409, 500),
    ("get", "/recordings/{rec_id}/kalibr.yaml"): (404, 409, 422, 500),
    ("get", "/jobs/{job_id}"): (404, 500),
    ("get", "/datasheets/{name}"): (404, 500),
    ("post", "/process-noise"): (*_WRITE, 404, 409),
    ("post", "/navigations"): (*_WRITE, 404, 409, 415, 503),
    ("get", "/navigations/{nav_id}"): (404, 500),
    ("delete", "/navigations/{nav_id}"): (401, 404, 409, 500, 503, 507),
    ("get", "/navigations/{nav_id}/report"): (404, 409, 500),
    ("get", "/navigations/{nav_id}/traj.csv"): (404, 409, 500),
    ("post", "/batches"): (*_WRITE, 415, 503),
    ("get", "/batches/{batch_id}"): (404, 500),
    ("delete", "/batches/{batch_id}"): (401, 404, 409, 500, 503, 507),
    ("get", "/batches/{batch_id}/report"): (404, 409, 500),
}

_MEDIA: dict[tuple[str, str], dict[str, Any]] = {
    ("get", "/recordings/{rec_id}/report"): {
        "text/html": {"schema": {"type": "string"}}},
    ("get", "/recordings/{rec_id}/kalibr.yaml"): {
        "application/yaml": {"schema": {"type": "string"}}},
    ("get", "/navigations/{nav_id}/report"): {
        "text/html": {"schema": {"type": "string"}}},
    ("get", "/navigations/{nav_id}/traj.csv"): {
        "text/csv": {"schema": {"type": "string"}}},
    ("get", "/batches/{batch_id}/report"): {
        "text/html": {"schema": {"type": "string"}}},
    ("post", "/process-noise"): {
        "application/json": {"schema": {"type": "object"}},
        "application/yaml": {"schema": {"type": "string"},
                             "description": "format yaml, kalibr, openvins, vins or "
                                            "kfgins"},
        "text/csv": {"schema": {"type": "string"}},
        "text/plain": {"schema": {"type": "string"}, "description": "format matlab"},
        "application/octet-stream": {"schema": {"type": "string", "format": "binary"},
                                     "description": "format npz"}},
}

#: Raw upload bodies and the recording type each stands for.
_RAW_TYPES = {"text/csv": "CSV", "text/tab-separated-values": "TSV", "text/plain": "text",
              "application/x-npy": "NumPy .npy", "application/x-npz": "NumPy .npz",
              "application/octet-stream": "any type, named by the format query parameter "
                                          "(e.g. format=csv.gz, npy, bag, mcap)"}


def _upload_body(options: tuple[str, ...]) -> dict[str, Any]:
    fields: dict[str, Any] = {
        "file": {"type": "string", "format": "binary",
                 "description": "the recording (its name's suffix gives the type)"}}
    for name in options:
        fields[name] = {"type": "string", "description": f"loader option {name!r} (as the "
                                                         f"CLI option --{name.replace('_', '-')})"}
    raw = {mime: {"schema": {"type": "string", "format": "binary"},
                  "description": f"{what}; loader options as query parameters"}
           for mime, what in _RAW_TYPES.items()}
    return {"required": True, "description": "the recording: a multipart form, or the raw file",
            "content": {"multipart/form-data": {"schema": {
                "type": "object", "required": ["file"], "properties": fields}}, **raw}}


def _navigation_body() -> dict[str, Any]:
    """The multipart form of ``POST /navigations`` (:mod:`imunoise.service.routes.
    navigations`)."""
    from imunoise.service import navjob

    what = {"imu": "IMU file (time, gyro, accel with units; or increments), required",
            "gnss": "GNSS fixes: imunoise CSV, RTKLIB .pos, NMEA or UBX (by content), "
                    "required",
            "bag": "a ROS bag (.bag, .mcap, .db3) instead of imu and gnss: Imu, NavSatFix "
                   "and velocity topics",
            "wheels": "wheel speeds (time, v_fl/v_fr/v_bl/v_br, optional steer)",
            "odo": "odometer: time [s], v [m/s] (forward speed, the KF-GINS-family ODO.txt)",
            "truth": "truth trajectory (errors against it, NEES; a KF-GINS .nav too)",
            "config": "nav TOML (imunoise.nav.config)",
            "drive_json": "drive.json of imunoise simulate drive (geometry, lever arms)",
            "spec": "noise source: a noise spec TOML",
            "analysis": "noise source: an imunoise analyze --json document"}
    fields: dict[str, Any] = {k: {"type": "string", "format": "binary", "description": v}
                              for k, v in what.items()}
    fields["datasheet"] = {"type": "string", "description": "noise source: a bundled "
                                                            "datasheet's name"}
    fields["recording"] = {"type": "string", "description": "noise source: the id of a "
                                                            "recording whose analysis "
                                                            "succeeded"}
    for key, text in navjob.OPTION_FIELDS.items():
        fields[key] = {"type": "string", "description": text}
    return {"required": True,
            "description": "the drive's files, exactly one noise source, the options",
            "content": {"multipart/form-data": {"schema": {
                "type": "object", "properties": fields}}}}


def _batch_body(upload_options: tuple[str, ...]) -> dict[str, Any]:
    """The multipart form of ``POST /batches`` (:mod:`imunoise.service.routes.batches`)."""
    from imunoise.service.batchjob import ANALYSIS_FIELDS

    fields: dict[str, Any] = {
        "file": {"type": "array", "items": {"type": "string", "format": "binary"},
                 "description": "the recordings: one 'file' field each (the name's suffix "
                                "gives the type), at most IMUNOISE_MAX_BATCH_FILES"}}
    for name in upload_options:
        if name != "name":
            fields[name] = {"type": "string",
                            "description": f"loader option {name!r} of every file (as the "
                                           f"CLI option --{name.replace('_', '-')})"}
    for name, text in ANALYSIS_FIELDS.items():
        fields[name] = {"type": "string", "description": f"analysis option of every file: "
                                                         f"{text}"}
    fields["name"] = {"type": "string", "description": "the batch's display name"}
    return {"required": True,
            "description": "the recordings and the options applied to all of them",
            "content": {"multipart/form-data": {"schema": {
                "type": "object", "required": ["file"], "properties": fields}}}}


def complete(schema: dict[str, Any], upload_options: tuple[str, ...]) -> dict[str, Any]:
    """``schema`` (FastAPI's) with the upload body, media types and error answers added.

    Parameters
    ----------
    schema : dict
        The document of :func:`fastapi.openapi.utils.get_openapi`; not modified.
    upload_options : tuple of str
        The loader options ``POST /recordings`` accepts as form fields / query parameters.
    """
    out = copy.deepcopy(schema)
    schemas = out.setdefault("components", {}).setdefault("schemas", {})
    schemas["Error"] = _ERROR_SCHEMA
    paths = out.get("paths", {})
    for (method, path), statuses in _OPERATIONS.items():
        op = paths.get(path, {}).get(method)
        if op is None:
            continue
        responses = op.setdefault("responses", {})
        for status in statuses:
            responses[str(status)] = {"description": ERRORS[status],
                                      "content": {"application/json": {"schema": _ERROR_REF}}}
    for (method, path), media in _MEDIA.items():
        op = paths.get(path, {}).get(method)
        if op is not None:
            ok = next(code for code in op["responses"] if code.startswith("2"))
            op["responses"][ok]["content"] = media
    upload = paths.get("/recordings", {}).get("post")
    if upload is not None:
        upload["requestBody"] = _upload_body(upload_options)
        params = upload.setdefault("parameters", [])
        params += [{"name": n, "in": "query", "required": False, "schema": {"type": "string"},
                    "description": f"raw body: loader option {n!r}"}
                   for n in (*upload_options, "format")]
    nav = paths.get("/navigations", {}).get("post")
    if nav is not None:
        nav["requestBody"] = _navigation_body()
    batch = paths.get("/batches", {}).get("post")
    if batch is not None:
        batch["requestBody"] = _batch_body(upload_options)
    # (FastAPI's default validation-error schema is not what the service sends)
    for name in ("HTTPValidationError", "ValidationError"):
        schemas.pop(name, None)
    for ops in paths.values():
        for op in ops.values():
            r422 = op.get("responses", {}).get("422")
            if r422 is not None:
                r422["description"] = ERRORS[422]
                r422["content"] = {"application/json": {"schema": _ERROR_REF}}
    return out
