"""Batches without an analysis: the store's bookkeeping, the options, the documented answers.

* the store: a batch's members are ordinary recordings whose jobs only the batch's job runs —
  never in :meth:`Store.queued_jobs` (what the dispatcher submits) nor among the re-run jobs
  after a restart — and a member job whose batch's job ends unfinished is failed, never left
  queued forever; a data directory without the ``batch`` column is migrated;
* :class:`AnalysisOptions`: each malformed field is an InputError naming it;
* the HTTP answers of ``/batches`` are the documented ones (each provoked for real, as
  ``tests/unit/service/test_openapi.py`` does for the other routes).
"""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from imunoise.errors import InputError
from imunoise.service.app import create_app
from imunoise.service.batchjob import AnalysisOptions, unique_labels
from imunoise.service.settings import Settings
from imunoise.service.store import Store, new_id

TOKEN = "s3cret"


def _batch(store: Store, n: int = 2) -> tuple[str, str, list[dict[str, Any]]]:
    batch_id, job_id = new_id(), new_id()
    meta = {"rate_hz": 1.0, "n_samples": 10, "names": ["g"], "kinds": ["gyro"],
            "units": ["rad/s"], "warnings": [], "segments": [[0, 10]], "source": "s"}
    members = [{"id": new_id(), "name": f"r{k}.csv", "upload": "u", "meta": meta,
                "options": {"batch": batch_id}, "job_id": new_id()} for k in range(n)]
    plan = {"name": "b", "analysis": {}, "members": [
        {"id": m["id"], "job_id": m["job_id"], "name": m["name"]} for m in members]}
    store.add_batch(batch_id, "b", {"options": {"loader": {}, "analysis": {}},
                                   "n_recordings": n}, plan, job_id, members)
    return batch_id, job_id, members


def _status(store: Store, job_id: str) -> str:
    job = store.get_job(job_id)
    assert job is not None
    return str(job["status"])


def test_members_are_recordings_run_only_by_their_batch(tmp_path: Path) -> None:
    store = Store(tmp_path)
    rec_id, rec_job = new_id(), new_id()
    store.add_recording(rec_id, "plain", "u", {}, {}, rec_job)
    batch_id, job_id, members = _batch(store)
    # the dispatcher's queue: the plain recording's job and the batch's, not the members'
    assert {j for j, _ in store.queued_jobs()} == {rec_job, job_id}
    assert store.count_active() == 2  # a batch is one job
    # the members are ordinary recordings, listed with the others; the batch is not
    listed = [r["id"] for r in store.list_recordings()]
    assert set(listed) == {rec_id, *(m["id"] for m in members)}
    assert store.get_recording(batch_id) is None
    assert [b["id"] for b in store.list_recordings(kind="batch")] == [batch_id]
    assert store.batch_of(members[0]["id"]) == batch_id and store.batch_of(rec_id) is None
    job = store.get_job(job_id)
    assert job is not None and job["kind"] == "batch" and job["batch_id"] == batch_id
    member_job = store.get_job(members[0]["job_id"])
    assert member_job is not None and member_job["kind"] == "analysis"
    assert member_job["recording_id"] == members[0]["id"]
    # after a restart: the batch's job is re-run, the members wait for it
    assert store.start_job(job_id) and store.start_job(members[0]["job_id"])
    again = store.requeue_unfinished(max_attempts=3)
    assert [j["id"] for j in again] == [rec_job, job_id]
    assert all("recording_id" in j for j in again)  # (the dispatcher's key, any kind)
    assert _status(store, members[0]["job_id"]) == "queued"
    store.close()


def test_member_jobs_fail_with_their_batch(tmp_path: Path) -> None:
    store = Store(tmp_path)
    _, job_id, members = _batch(store, 3)
    assert store.start_job(job_id) and store.start_job(members[0]["job_id"])
    assert store.finish_job(members[0]["job_id"], "succeeded")
    assert store.start_job(members[1]["job_id"])
    # the executor fails the batch's job (worker killed, time limit): no member left waiting
    assert store.fail_if_unfinished(job_id, "worker process was killed (SIGKILL)")
    assert _status(store, members[0]["job_id"]) == "succeeded"  # a finished member stands
    for m in members[1:]:
        job = store.get_job(m["job_id"])
        assert job is not None and job["status"] == "failed"
        assert "batch's job failed: worker process was killed" in str(job["error"])
    # a batch that takes the server down each time: given up, its members with it
    _, j2, m2 = _batch(store, 1)
    for _ in range(2):
        assert store.start_job(j2)
        store.requeue_unfinished(max_attempts=2)
    assert _status(store, j2) == "failed" and _status(store, m2[0]["job_id"]) == "failed"
    # finish_job of a batch (an uncaught error in its worker) fails the rest too
    _, j3, m3 = _batch(store, 1)
    assert store.start_job(j3) and store.finish_job(j3, "failed", "boom")
    job = store.get_job(m3[0]["job_id"])
    assert job is not None and job["status"] == "failed" and "boom" in str(job["error"])
    store.close()


def test_a_data_directory_without_the_batch_column_is_migrated(tmp_path: Path) -> None:
    con = sqlite3.connect(tmp_path / "imunoise.sqlite3")
    con.executescript("""
    CREATE TABLE recordings (id TEXT PRIMARY KEY, name TEXT NOT NULL, created REAL NOT NULL,
        upload TEXT NOT NULL, meta TEXT NOT NULL, options TEXT NOT NULL,
        kind TEXT NOT NULL DEFAULT 'recording');
    CREATE TABLE jobs (id TEXT PRIMARY KEY, recording_id TEXT NOT NULL, status TEXT NOT NULL,
        progress REAL NOT NULL DEFAULT 0, error TEXT, created REAL NOT NULL, started REAL,
        finished REAL, attempts INTEGER NOT NULL DEFAULT 0);
    INSERT INTO recordings VALUES ('a', 'old', 1.0, 'u', '{}', '{}', 'recording');
    INSERT INTO jobs (id, recording_id, status, created) VALUES ('j', 'a', 'queued', 1.0);
    """)
    con.commit()
    con.close()
    store = Store(tmp_path)
    Store(tmp_path).close()  # idempotent
    assert store.queued_jobs() == [("j", "a")] and store.batch_of("a") is None
    store.close()


@pytest.mark.parametrize(("fields", "named"), [
    ({"stats": "oadev,xdev"}, "stats"), ({"stats": ","}, "stats"),
    ({"taus": "octaves"}, "taus"), ({"taus": "1,-2"}, "taus"), ({"taus": "0"}, "taus"),
    ({"confidence": "high"}, "confidence"), ({"confidence": "1"}, "confidence"),
    ({"confidence": "nan"}, "confidence"), ({"fit_stat": "mdev"}, "fit_stat"),
    ({"edf": "exact"}, "edf"), ({"mode": "exact"}, "mode"),
])
def test_analysis_options_name_the_bad_field(fields: dict[str, str], named: str) -> None:
    with pytest.raises(InputError, match=f"^{named}: "):
        AnalysisOptions.from_fields(fields)


def test_analysis_options_round_trip() -> None:
    opts = AnalysisOptions.from_fields({"stats": "ADEV, mdev", "taus": "0.1, 1,10",
                                        "confidence": "0.95", "fit_stat": "totdev",
                                        "edf": "sampled", "mode": "stable32"})
    assert opts.stats == ("adev", "mdev") and opts.fit_stat == "totdev"
    assert (opts.edf, opts.mode) == ("sampled", "stable32")
    np.testing.assert_array_equal(opts.tau_grid(), [0.1, 1.0, 10.0])
    assert AnalysisOptions.from_json(opts.to_json()) == opts
    assert AnalysisOptions.from_fields({}) == AnalysisOptions() == AnalysisOptions.from_json(None)
    assert AnalysisOptions(taus="8").tau_grid() == 8
    assert unique_labels(["a.csv", "b.csv", "a.csv", "a.csv (2)"]) == \
        ["a.csv", "b.csv", "a.csv (2)", "a.csv (2) (2)"]


# -- the HTTP answers ------------------------------------------------------------------------

CSV = ("t [s],gyro_x [rad/s],accel_z [m/s^2]\n"
       + "".join(f"{k / 100:.2f},{0.001 * ((k * 7919) % 13 - 6):.4f},9.8\n"
                 for k in range(400))).encode()


@pytest.fixture()
def client(tmp_path: Path) -> Any:
    app = create_app(Settings(data_dir=tmp_path, api_token=TOKEN, max_upload_mb=0.05,
                              max_batch_mb=0.1, max_batch_files=3, workers=1))
    with TestClient(app) as c:
        yield c


def test_batch_answers_are_the_documented_ones(client: Any) -> None:
    schema = client.get("/openapi.json").json()
    auth = {"Authorization": f"Bearer {TOKEN}"}
    store = client.app.state.store
    batch_id, _, _ = _batch(store)  # members without data: its job fails them all

    def post(files: list[tuple[str, tuple[str, bytes, str]]], **data: str) -> Any:
        return client.post("/batches", headers=auth, files=files, data=data)

    good = ("file", ("a.csv", CSV, "text/csv"))
    cases = [
        ("post", "/batches", client.post("/batches", files=[good]), 401),
        ("post", "/batches", post([good, ("file", ("b.exe", b"MZ", "x/y"))]), 415),
        ("post", "/batches", post([good], confidence="2"), 422),
        ("post", "/batches", post([good], colour="red"), 422),
        ("post", "/batches", client.post(  # a multipart form without a file
            "/batches", headers={**auth, "content-type": "multipart/form-data; boundary=b"},
            content=b'--b\r\nContent-Disposition: form-data; name="name"\r\n\r\nx\r\n--b--\r\n'),
         422),
        ("post", "/batches", post([good] * 4), 422),  # more than max_batch_files
        ("post", "/batches", post([good, ("file", ("b.csv", b"t,x\n1,2\n", "text/csv"))]),
         422),
        ("post", "/batches", post([good, ("file", ("big.csv", b"1,2\n" * 14_000, "text/csv"))]),
         413),  # one file over max_upload_mb
        ("post", "/batches", client.post("/batches", headers={**auth, "content-type":
                                                              "text/csv"}, content=b"x"), 415),
        ("post", "/batches", client.post("/batches", headers={**auth, "content-type":
                                                              "multipart/form-data; b=x"},
                                         content=b"0" * 200_000), 413),  # over max_batch_mb
        ("get", "/batches/{batch_id}", client.get(f"/batches/{new_id()}"), 404),
        ("get", "/batches/{batch_id}", client.get("/batches/not-an-id"), 404),
        ("get", "/batches/{batch_id}/report", client.get(f"/batches/{batch_id}/report"), 409),
        ("get", "/batches/{batch_id}/report", client.get(f"/batches/{new_id()}/report"), 404),
        ("delete", "/batches/{batch_id}", client.delete(f"/batches/{new_id()}", headers=auth),
         404),
        ("delete", "/batches/{batch_id}", client.delete(f"/batches/{batch_id}"), 401),
    ]
    for method, path, r, status in cases:
        assert r.status_code == status, (method, path, r.status_code, r.text)
        documented = schema["paths"][path][method]["responses"]
        assert str(status) in documented, (method, path, status, list(documented))
        assert isinstance(r.json().get("detail"), str) and r.json()["detail"]
        ref = documented[str(status)]["content"]["application/json"]["schema"]
        assert ref == {"$ref": "#/components/schemas/Error"}
    details = [r.json()["detail"] for _, _, r, _ in cases]
    assert "file 'b.exe'" in details[1]
    assert details[2].startswith("confidence: ")
    assert "unknown form field 'colour'" in details[3]
    assert "at least one recording" in details[4]
    assert "at most 3 (IMUNOISE_MAX_BATCH_FILES)" in details[5]
    assert details[6].startswith("file 'b.csv': ")
    assert "file 'big.csv'" in details[7] and "IMUNOISE_MAX_UPLOAD_MB" in details[7]
    assert "IMUNOISE_MAX_BATCH_MB" in details[9]
    body = schema["paths"]["/batches"]["post"]["requestBody"]["content"]
    form = body["multipart/form-data"]["schema"]
    assert form["required"] == ["file"] and form["properties"]["file"]["type"] == "array"
    assert {"rate", "columns", "stats", "taus", "confidence", "fit_stat", "edf", "name"} \
        <= set(form["properties"])
    report = schema["paths"]["/batches/{batch_id}/report"]["get"]["responses"]["200"]
    assert list(report["content"]) == ["text/html"]
    # nothing of the refused uploads was kept
    assert [b["id"] for b in client.get("/batches").json()] == [batch_id]
    assert len(client.get("/recordings").json()) == 2
