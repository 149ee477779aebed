"""The hot reads (imunoise.service.reads): the fast lane and the routes answer alike.

Each hot GET is served by two doors — :class:`HotReads` in front of the router, and the FastAPI
route for everything else (and for the OpenAPI schema). Both call the same function, so these
tests check (1) that function against an independent reading of the database (the spliced
metadata document equals ``json.loads`` of what was stored, with its job), and (2) that the two
doors give the same status and body for every case, success and error alike.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from imunoise.service.reads import HotReads
from imunoise.service.routes import jobs, recordings
from imunoise.service.store import Store, new_id

META = {"rate_hz": 100.0, "n_samples": 12, "names": ["gyro_x"], "kinds": ["gyro"],
        "units": ["rad/s"], "warnings": ["a gap of 0.2 s at 1.0 s", 'quote " and \\ slash'],
        "segments": [[0, 5], [6, 12]], "source": "r.csv"}


class Executor:
    """What the reads need of the dispatcher."""

    kind = "local"
    is_supervisor = True

    def __init__(self) -> None:
        self.failures: dict[str, str] = {}

    def pending_failure(self, job_id: str) -> str | None:
        return self.failures.get(job_id)


@pytest.fixture()
def doors(tmp_path: Path) -> tuple[Store, Executor, TestClient, TestClient]:
    store = Store(tmp_path)
    app = FastAPI()
    app.include_router(recordings.router)
    app.include_router(jobs.router)
    app.state.store = store
    app.state.executor = Executor()

    @app.get("/health")
    def health() -> dict[str, str]:  # (not compared here: /health carries the pid)
        return {"status": "routed"}

    return (store, app.state.executor, TestClient(app),
            TestClient(HotReads(app, app.state)))  # type: ignore[arg-type]


def add(store: Store, status: str = "queued", meta: dict[str, Any] | None = None,
        result: bytes | None = None) -> tuple[str, str]:
    rec, job = new_id(), new_id()
    store.add_recording(rec, "display name", "/x", META if meta is None else meta, {}, job)
    if status != "queued":
        store.start_job(job)
    if status in ("succeeded", "failed"):
        store.finish_job(job, status, "it broke" if status == "failed" else None)
    if result is not None:
        store.result_dir(rec).mkdir(parents=True, exist_ok=True)
        (store.result_dir(rec) / "analysis.json").write_bytes(result)
    return rec, job


def test_spliced_metadata_equals_the_stored_document(tmp_path: Path) -> None:
    store = Store(tmp_path)
    for meta in (META, {}, {"rate_hz": 1e-3, "names": [], "x": {"nested": [1, 2.5, None]}}):
        rec, _ = add(store, "running", meta=meta)
        store.set_progress(_, 0.25)
        got = json.loads(store.get_recording_json(rec) or b"")
        assert got == store.get_recording(rec)  # the dict the model was validated from
        assert got["job"]["progress"] == 0.25 and got["name"] == "display name"
    assert store.get_recording_json(new_id()) is None


def test_metadata_with_nan_is_refused_when_stored(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="JSON"):
        add(Store(tmp_path), meta={"rate_hz": math.nan})


@pytest.mark.parametrize("case", ["ok", "unknown", "malformed", "queued", "running", "failed",
                                  "no_result", "job", "job_unknown", "job_pending_failure"])
def test_both_doors_answer_alike(doors: tuple[Store, Executor, TestClient, TestClient],
                                 case: str) -> None:
    store, executor, routed, fast = doors
    doc = b'{"channels": {}, "id": "abc"}'
    if case == "ok":
        rec, job = add(store, "succeeded", result=doc)
        paths = [f"/recordings/{rec}", f"/recordings/{rec}/analysis", f"/jobs/{job}"]
    elif case in ("unknown", "job_unknown"):
        paths = [f"/recordings/{new_id()}", f"/recordings/{new_id()}/analysis",
                 f"/jobs/{new_id()}"]
    elif case == "malformed":
        paths = ["/recordings/..%2F..", "/recordings/ABC/analysis", "/jobs/x%00y"]
    elif case == "no_result":
        rec, _ = add(store, "succeeded")
        paths = [f"/recordings/{rec}/analysis"]
    elif case == "job_pending_failure":
        rec, job = add(store, "running")
        executor.failures[job] = "no space left on the device"
        paths = [f"/jobs/{job}", f"/recordings/{rec}/analysis"]
    else:
        rec, job = add(store, {"job": "queued"}.get(case, case))
        paths = [f"/recordings/{rec}", f"/recordings/{rec}/analysis", f"/jobs/{job}"]
    for path in paths:
        a, b = routed.get(path), fast.get(path)
        assert (a.status_code, a.json()) == (b.status_code, b.json()), path
        assert b.headers["content-type"].startswith("application/json")
        if case == "ok" and path.endswith("/analysis"):
            assert b.content == doc  # the stored bytes, as they are
        if case == "job_pending_failure" and path.startswith("/jobs/"):
            assert b.json()["status"] == "failed" and "no space" in b.json()["error"]


def test_the_fast_lane_answers_only_plain_gets(
        doors: tuple[Store, Executor, TestClient, TestClient]) -> None:
    store, _, routed, fast = doors
    r = fast.get("/health")
    assert r.json()["status"] == "ok" and r.json()["supervisor"] is True  # answered here
    assert fast.get("/health?verbose=1").json() == {"status": "routed"}  # query: the app
    rec, _ = add(store, "succeeded", result=b"{}")
    assert fast.head(f"/recordings/{rec}").status_code == routed.head(
        f"/recordings/{rec}").status_code  # HEAD goes to the app
    assert fast.get("/recordings").status_code == 200  # not a hot path: routed
