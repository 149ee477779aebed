"""Persistence: SQLite (WAL) for metadata, jobs and results; files written atomically.

Every process (the web app and the analysis workers) opens its own connection; WAL lets them
read while one writes. All paths under the data directory are built from server-generated ids.
"""

from __future__ import annotations

import json
import os
import sqlite3
import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = ["JOB_STATES", "Store", "atomic_write", "new_id"]

JOB_STATES = ("queued", "running", "succeeded", "failed")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS recordings (
    id TEXT PRIMARY KEY,
    name TEXT NOT NULL,
    created REAL NOT NULL,
    upload TEXT NOT NULL,
    meta TEXT NOT NULL,
    options TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    recording_id TEXT NOT NULL REFERENCES recordings(id) ON DELETE CASCADE,
    status TEXT NOT NULL,
    progress REAL NOT NULL DEFAULT 0,
    error TEXT,
    created REAL NOT NULL,
    started REAL,
    finished REAL,
    attempts INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS jobs_status ON jobs(status);
CREATE INDEX IF NOT EXISTS jobs_recording ON jobs(recording_id);
"""


def new_id() -> str:
    """A server-generated identifier (32 hex digits)."""
    return uuid.uuid4().hex


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file in the same directory + rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


class Store:
    """The service's database and file layout under ``data_dir``."""

    def __init__(self, data_dir: Path) -> None:
        self.data_dir = Path(data_dir)
        self.db_path = self.data_dir / "imunoise.sqlite3"
        for sub in ("uploads", "recordings", "results", "tmp"):
            (self.data_dir / sub).mkdir(parents=True, exist_ok=True)
        self._local = threading.local()
        self._con().executescript(_SCHEMA)

    # -- connections ---------------------------------------------------------------------
    def _con(self) -> sqlite3.Connection:
        con = getattr(self._local, "con", None)
        if con is None:
            con = sqlite3.connect(self.db_path, timeout=30.0, isolation_level=None)
            con.row_factory = sqlite3.Row
            con.execute("PRAGMA journal_mode=WAL")
            con.execute("PRAGMA synchronous=NORMAL")
            con.execute("PRAGMA foreign_keys=ON")
            self._local.con = con
        return con

    @contextmanager
    def connect(self) -> Iterator[sqlite3.Connection]:
        """A connection of this thread inside one IMMEDIATE transaction."""
        con = self._con()
        con.execute("BEGIN IMMEDIATE")
        try:
            yield con
            con.execute("COMMIT")
        except BaseException:
            con.execute("ROLLBACK")
            raise

    # -- paths ---------------------------------------------------------------------------
    def upload_path(self, rec_id: str, suffix: str) -> Path:
        """The stored original upload (suffix from an allow-list, never the client's name)."""
        return self.data_dir / "uploads" / f"{rec_id}{suffix}"

    def data_path(self, rec_id: str) -> Path:
        """The validated recording (SI data + metadata) as .npz."""
        return self.data_dir / "recordings" / f"{rec_id}.npz"

    def result_dir(self, rec_id: str) -> Path:
        """Directory of a recording's analysis, report and kalibr files."""
        return self.data_dir / "results" / rec_id

    def tmp_path(self) -> Path:
        """A fresh temporary file name under the data directory."""
        return self.data_dir / "tmp" / f"{new_id()}.part"

    # -- recordings ----------------------------------------------------------------------
    def add_recording(self, rec_id: str, name: str, upload: str, meta: dict[str, Any],
                      options: dict[str, Any], job_id: str) -> None:
        """Insert a recording and its queued analysis job."""
        now = time.time()
        with self.connect() as con:
            con.execute("INSERT INTO recordings VALUES (?, ?, ?, ?, ?, ?)",
                        (rec_id, name, now, upload, json.dumps(meta), json.dumps(options)))
            con.execute("INSERT INTO jobs (id, recording_id, status, created) VALUES "
                        "(?, ?, 'queued', ?)", (job_id, rec_id, now))

    def _recording(self, row: sqlite3.Row) -> dict[str, Any]:
        job = self._con().execute(
            "SELECT * FROM jobs WHERE recording_id = ? ORDER BY created DESC LIMIT 1",
            (row["id"],)).fetchone()
        return {"id": row["id"], "name": row["name"], "created": row["created"],
                **json.loads(row["meta"]),
                "job": None if job is None else self._job(job)}

    def get_recording(self, rec_id: str) -> dict[str, Any] | None:
        """A recording's metadata (with its latest job), or None."""
        row = self._con().execute("SELECT * FROM recordings WHERE id = ?",
                                  (rec_id,)).fetchone()
        return None if row is None else self._recording(row)

    def list_recordings(self) -> list[dict[str, Any]]:
        """All recordings, newest first."""
        rows = self._con().execute("SELECT * FROM recordings ORDER BY created DESC").fetchall()
        return [self._recording(r) for r in rows]

    def delete_recording(self, rec_id: str) -> None:
        """Delete a recording, its jobs and files."""
        with self.connect() as con:
            row = con.execute("SELECT upload FROM recordings WHERE id = ?",
                              (rec_id,)).fetchone()
            con.execute("DELETE FROM jobs WHERE recording_id = ?", (rec_id,))
            con.execute("DELETE FROM recordings WHERE id = ?", (rec_id,))
        if row is not None:
            for p in (Path(row["upload"]), self.data_path(rec_id)):
                p.unlink(missing_ok=True)
            rdir = self.result_dir(rec_id)
            if rdir.exists():
                for f in rdir.iterdir():
                    f.unlink(missing_ok=True)
                rdir.rmdir()

    # -- jobs ----------------------------------------------------------------------------
    @staticmethod
    def _job(row: sqlite3.Row) -> dict[str, Any]:
        return {"id": row["id"], "recording_id": row["recording_id"], "status": row["status"],
                "progress": row["progress"], "error": row["error"], "created": row["created"],
                "started": row["started"], "finished": row["finished"],
                "attempts": row["attempts"]}

    def get_job(self, job_id: str) -> dict[str, Any] | None:
        """A job's state, or None."""
        row = self._con().execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return None if row is None else self._job(row)

    def count_active(self) -> int:
        """Jobs queued or running."""
        return int(self._con().execute(
            "SELECT COUNT(*) FROM jobs WHERE status IN ('queued', 'running')").fetchone()[0])

    def unfinished_jobs(self) -> list[dict[str, Any]]:
        """Jobs that were queued or running (to re-run after a restart), oldest first."""
        rows = self._con().execute("SELECT * FROM jobs WHERE status IN ('queued', 'running') "
                                   "ORDER BY created").fetchall()
        return [self._job(r) for r in rows]

    def recording_options(self, rec_id: str) -> dict[str, Any]:
        """The analysis options stored with a recording."""
        row = self._con().execute("SELECT options FROM recordings WHERE id = ?",
                                  (rec_id,)).fetchone()
        return {} if row is None else dict(json.loads(row["options"]))

    def set_job(self, job_id: str, status: str, *, progress: float | None = None,
                error: str | None = None) -> None:
        """Move a job to ``status`` unconditionally (and set its progress / error).

        The workers use :meth:`start_job` and :meth:`finish_job`, which never move a job out of
        a finished state.
        """
        now = time.time()
        with self.connect() as con:
            if status == "running":
                con.execute("UPDATE jobs SET status='running', started=?, progress=0, "
                            "error=NULL, attempts=attempts+1 WHERE id=?", (now, job_id))
            elif status == "queued":
                con.execute("UPDATE jobs SET status='queued', progress=0 WHERE id=?",
                            (job_id,))
            else:
                con.execute("UPDATE jobs SET status=?, finished=?, error=?, "
                            "progress=COALESCE(?, progress) WHERE id=?",
                            (status, now, error, progress, job_id))

    def start_job(self, job_id: str) -> bool:
        """queued → running (one more attempt); False if the job is not queued (already
        started by another worker, finished, or deleted): the caller must not run it then."""
        with self.connect() as con:
            cur = con.execute("UPDATE jobs SET status='running', started=?, progress=0, "
                              "error=NULL, attempts=attempts+1 WHERE id=? AND status='queued'",
                              (time.time(), job_id))
            return cur.rowcount > 0

    def finish_job(self, job_id: str, status: str, error: str | None = None) -> bool:
        """queued/running → ``status`` ("succeeded" or "failed"); False if already finished."""
        if status not in ("succeeded", "failed"):
            raise ValueError(f"finish_job: {status!r} is not a final state")
        with self.connect() as con:
            cur = con.execute(
                "UPDATE jobs SET status=?, finished=?, error=?, progress=CASE WHEN ?='succeeded' "
                "THEN 1.0 ELSE progress END WHERE id=? AND status IN ('queued', 'running')",
                (status, time.time(), error, status, job_id))
            return cur.rowcount > 0

    def requeue_unfinished(self, max_attempts: int) -> list[dict[str, Any]]:
        """After a restart: put the jobs that were queued or running back to queued and return
        them, oldest first; a job that already started ``max_attempts`` times is failed instead
        (a job that takes the server down with it must not do so forever)."""
        now = time.time()
        with self.connect() as con:
            con.execute("UPDATE jobs SET status='failed', finished=?, error=? WHERE status IN "
                        "('queued', 'running') AND attempts >= ?",
                        (now, f"gave up after {max_attempts} attempts: the server stopped while "
                              "this job was running each time", max_attempts))
            con.execute("UPDATE jobs SET status='queued', progress=0 WHERE status='running'")
            rows = con.execute("SELECT * FROM jobs WHERE status='queued' "
                               "ORDER BY created").fetchall()
        return [self._job(r) for r in rows]

    def fail_if_unfinished(self, job_id: str, error: str) -> bool:
        """Mark a job failed unless it already finished; True if it was marked."""
        now = time.time()
        with self.connect() as con:
            cur = con.execute("UPDATE jobs SET status='failed', finished=?, error=? WHERE id=? "
                              "AND status IN ('queued', 'running')", (now, error, job_id))
            return cur.rowcount > 0

    def set_progress(self, job_id: str, progress: float) -> None:
        """Update a running job's progress (0..1)."""
        with self.connect() as con:
            con.execute("UPDATE jobs SET progress=? WHERE id=? AND status='running'",
                        (float(progress), job_id))

    # -- housekeeping --------------------------------------------------------------------
    def clean_tmp(self, older_than_s: float = 3600.0) -> int:
        """Remove partial uploads older than ``older_than_s`` (left by a killed server)."""
        removed = 0
        cutoff = time.time() - older_than_s
        for p in (self.data_dir / "tmp").iterdir():
            try:
                if p.is_file() and p.stat().st_mtime < cutoff:
                    p.unlink()
                    removed += 1
            except OSError:
                pass
        return removed

    def close(self) -> None:
        """Close this thread's connection (others close when their thread ends)."""
        con = getattr(self._local, "con", None)
        if con is not None:
            con.close()
            self._local.con = None
