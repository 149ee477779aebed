"""Persistence: SQLite (WAL) for metadata, jobs and results; files written atomically.

Every process (the web app and the analysis workers) opens its own connection; WAL lets them
read while one writes. All paths under the data directory are built from server-generated ids.
"""

from __future__ import annotations

import errno
import json
import logging
import os
import shutil
import sqlite3
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

__all__ = ["JOB_KINDS", "JOB_STATES", "SUBJECT_KINDS", "DiskFullError", "Store", "atomic_write",
           "is_disk_full", "new_id"]

log = logging.getLogger("imunoise.store")
_T = TypeVar("_T")

#: errno values that mean "the disk (or the user's quota) is full".
_FULL_ERRNOS = frozenset({errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC)})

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

#: What a row of the ``recordings`` table is: an uploaded static recording (its job is an
#: analysis), a navigation run's uploaded inputs (its job runs the filter) or a batch of
#: recordings (its job analyses every member and compares them). Added to data directories of
#: earlier versions by :meth:`Store.__init__` (every old row a recording).
SUBJECT_KINDS = ("recording", "navigation", "batch")
#: The job kind of each subject kind.
JOB_KINDS = {"recording": "analysis", "navigation": "navigation", "batch": "batch"}
#: The ``batch`` column of a batch member's row: the id of its batch (NULL otherwise). A
#: member's job is run by its batch's job, never dispatched on its own.
_MEMBER = "recordings.batch IS NOT NULL"
#: A member job whose batch has no unfinished job any more (it failed, or gave up).
_ORPHAN_MEMBER_JOBS = """
    UPDATE jobs SET status='failed', finished=?, error=? WHERE status IN ('queued', 'running')
    AND recording_id IN (SELECT r.id FROM recordings r WHERE r.batch IS NOT NULL AND NOT EXISTS
        (SELECT 1 FROM jobs b WHERE b.recording_id = r.batch
         AND b.status IN ('queued', 'running')))
"""


def new_id() -> str:
    """A server-generated identifier (32 hex digits)."""
    return uuid.uuid4().hex


class DiskFullError(OSError):
    """The data directory's disk (or quota) is full: a file or the database cannot be written.

    Its message names what was being written but no absolute server path, so it can be shown
    to clients (HTTP 507) and stored as a job's error.
    """

    def __init__(self, message: str) -> None:
        super().__init__(errno.ENOSPC, message)
        self.message = message

    def __str__(self) -> str:
        return self.message


def is_disk_full(exc: BaseException) -> bool:
    """Whether ``exc`` says the disk is full.

    Parameters
    ----------
    exc : BaseException
        An error raised while writing a file or the SQLite database.

    Returns
    -------
    bool
        True for an :class:`OSError` with ``ENOSPC`` / ``EDQUOT`` and for SQLite's
        ``SQLITE_FULL`` ("database or disk is full").
    """
    if isinstance(exc, OSError):
        return exc.errno in _FULL_ERRNOS
    if isinstance(exc, sqlite3.Error):
        code = getattr(exc, "sqlite_errorcode", None)
        return code == sqlite3.SQLITE_FULL or "database or disk is full" in str(exc)
    return False


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file in the same directory + rename).

    Parameters
    ----------
    path : Path
        The destination; it appears complete or not at all.
    data : bytes
        The file's content.

    Raises
    ------
    OSError
        When the file cannot be written (``ENOSPC`` on a full disk); the temporary file is
        removed first, so a failed write leaves nothing behind.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


class Store:
    """The service's database and file layout under ``data_dir``."""

    def __init__(self, data_dir: Path) -> None:
        self.data_dir = Path(data_dir)
        self.db_path = self.data_dir / "imunoise.sqlite3"
        for sub in ("uploads", "recordings", "results", "tmp", "navigations"):
            (self.data_dir / sub).mkdir(parents=True, exist_ok=True)
        self._local = threading.local()
        con = self._con()
        con.executescript(_SCHEMA)
        self._migrate(con)

    #: Columns added after the first version, with their definitions.
    _ADDED_COLUMNS = (("kind", "TEXT NOT NULL DEFAULT 'recording'"), ("batch", "TEXT"))

    @classmethod
    def _migrate(cls, con: sqlite3.Connection) -> None:
        """Add the ``kind`` and ``batch`` columns to a database of an earlier version
        (idempotent; several server processes may start at once, hence the transaction and
        the second look)."""
        def missing() -> list[tuple[str, str]]:
            have = {r["name"] for r in con.execute("PRAGMA table_info(recordings)").fetchall()}
            return [(n, d) for n, d in cls._ADDED_COLUMNS if n not in have]
        if not missing():
            return
        con.execute("BEGIN IMMEDIATE")
        try:
            for name, definition in missing():
                con.execute(f"ALTER TABLE recordings ADD COLUMN {name} {definition}")
            con.execute("COMMIT")
        except BaseException:
            con.execute("ROLLBACK")
            raise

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
            if con.in_transaction:  # a failed COMMIT (disk full) may have ended it already
                try:
                    con.execute("ROLLBACK")
                except sqlite3.Error:  # never hide the original error
                    log.debug("rollback failed", exc_info=True)
            raise

    def _write(self, what: str, fn: Callable[[sqlite3.Connection], _T],
               attempts: int = 4) -> _T:
        """Run ``fn`` in one transaction, retrying when the disk is full.

        A full disk usually still lets SQLite (WAL mode) update or delete rows: the write-ahead
        log is reused from its start after a checkpoint. So on ``SQLITE_FULL`` this
        checkpoints the log (``wal_checkpoint(RESTART)``) and tries again, a few times.

        Parameters
        ----------
        what : str
            What is being written, for the error message ("the job's status").
        fn : callable
            Does the writes on the connection it is given; its result is returned.
        attempts : int
            Tries in all.

        Raises
        ------
        DiskFullError
            The database still cannot be written after ``attempts`` tries.
        """
        for attempt in range(attempts):
            try:
                with self.connect() as con:
                    return fn(con)
            except sqlite3.Error as exc:
                if not is_disk_full(exc):
                    raise
                log.warning("database full while writing %s (attempt %d of %d)", what,
                            attempt + 1, attempts)
                self.checkpoint()
                time.sleep(0.05 * (attempt + 1))
        raise DiskFullError(f"no space left on the device: the database could not record "
                            f"{what}")

    def checkpoint(self) -> None:
        """Copy the write-ahead log into the database so later writes reuse its space."""
        try:
            self._con().execute("PRAGMA wal_checkpoint(RESTART)").fetchall()
        except sqlite3.Error:
            log.debug("checkpoint failed", exc_info=True)

    # -- paths ---------------------------------------------------------------------------
    def upload_path(self, rec_id: str, suffix: str) -> Path:
        """The stored original upload (suffix from an allow-list, never the client's name)."""
        return self.data_dir / "uploads" / f"{rec_id}{suffix}"

    def data_path(self, rec_id: str) -> Path:
        """The validated recording (SI data + metadata) as .npz."""
        return self.data_dir / "recordings" / f"{rec_id}.npz"

    def result_dir(self, rec_id: str) -> Path:
        """Directory of a recording's analysis, report and kalibr files (of a navigation:
        its summary, report and trajectory)."""
        return self.data_dir / "results" / rec_id

    def input_dir(self, nav_id: str) -> Path:
        """Directory of a navigation's uploaded input files (stored under fixed names)."""
        return self.data_dir / "navigations" / nav_id

    def tmp_path(self) -> Path:
        """A fresh temporary file name under the data directory."""
        return self.data_dir / "tmp" / f"{new_id()}.part"

    # -- recordings ----------------------------------------------------------------------
    def add_recording(self, rec_id: str, name: str, upload: str, meta: dict[str, Any],
                      options: dict[str, Any], job_id: str, *, kind: str = "recording") -> None:
        """Insert a recording (or, ``kind="navigation"``, a navigation's inputs) and its
        queued job."""
        if kind not in SUBJECT_KINDS:
            raise ValueError(f"kind: expected one of {SUBJECT_KINDS}, got {kind!r}")
        now = time.time()
        with self.connect() as con:
            con.execute("INSERT INTO recordings (id, name, created, upload, meta, options, kind) "
                        "VALUES (?, ?, ?, ?, ?, ?, ?)",
                        (rec_id, name, now, upload, json.dumps(meta, allow_nan=False),
                         json.dumps(options), kind))
            con.execute("INSERT INTO jobs (id, recording_id, status, created) VALUES "
                        "(?, ?, 'queued', ?)", (job_id, rec_id, now))

    def add_batch(self, batch_id: str, name: str, meta: dict[str, Any], plan: dict[str, Any],
                  job_id: str, members: list[dict[str, Any]]) -> None:
        """Insert a batch, its members and their queued jobs in one transaction.

        Parameters
        ----------
        batch_id, name, meta, plan, job_id
            The batch's row (``plan`` in its options column) and its job.
        members : list of dict
            Per member ``{"id", "name", "upload", "meta", "options", "job_id"}``: an ordinary
            recording row (marked with the batch's id) and its job, which only the batch's
            job runs.
        """
        now = time.time()
        with self.connect() as con:
            con.execute("INSERT INTO recordings (id, name, created, upload, meta, options, kind) "
                        "VALUES (?, ?, ?, ?, ?, ?, 'batch')",
                        (batch_id, name, now, str(self.result_dir(batch_id)),
                         json.dumps(meta, allow_nan=False), json.dumps(plan)))
            con.execute("INSERT INTO jobs (id, recording_id, status, created) VALUES "
                        "(?, ?, 'queued', ?)", (job_id, batch_id, now))
            for k, m in enumerate(members):
                created = now - 1e-6 * (k + 1)  # (listed newest first: in upload order)
                con.execute("INSERT INTO recordings (id, name, created, upload, meta, options, "
                            "kind, batch) VALUES (?, ?, ?, ?, ?, ?, 'recording', ?)",
                            (m["id"], m["name"], created, m["upload"],
                             json.dumps(m["meta"], allow_nan=False), json.dumps(m["options"]),
                             batch_id))
                con.execute("INSERT INTO jobs (id, recording_id, status, created) VALUES "
                            "(?, ?, 'queued', ?)", (m["job_id"], m["id"], created))

    def batch_of(self, rec_id: str) -> str | None:
        """The batch a recording belongs to (None: none, or no such recording)."""
        row = self._con().execute("SELECT batch FROM recordings WHERE id = ?",
                                  (rec_id,)).fetchone()
        return None if row is None or row["batch"] is None else str(row["batch"])

    def _recording(self, row: sqlite3.Row) -> dict[str, Any]:
        job = self._con().execute(
            "SELECT jobs.*, ? AS kind FROM jobs WHERE recording_id = ? ORDER BY created DESC "
            "LIMIT 1", (row["kind"], row["id"])).fetchone()
        return {"id": row["id"], "name": row["name"], "created": row["created"],
                **json.loads(row["meta"]),
                "job": None if job is None else self._job(job)}

    def get_recording(self, rec_id: str, kind: str = "recording") -> dict[str, Any] | None:
        """A recording's (``kind="navigation"``: a navigation's) metadata with its latest
        job, or None."""
        row = self._con().execute("SELECT * FROM recordings WHERE id = ? AND kind = ?",
                                  (rec_id, kind)).fetchone()
        return None if row is None else self._recording(row)

    def subject_kind(self, rec_id: str) -> str | None:
        """``"recording"``, ``"navigation"`` or ``"batch"`` (None: no such row)."""
        row = self._con().execute("SELECT kind FROM recordings WHERE id = ?",
                                  (rec_id,)).fetchone()
        return None if row is None else str(row["kind"])

    def get_recording_json(self, rec_id: str) -> bytes | None:
        """:meth:`get_recording` as its JSON document, or None: the stored metadata text is
        spliced in as it is (not parsed and written again), so the cost does not grow with the
        number of warnings or segments it lists."""
        con = self._con()
        row = con.execute("SELECT id, name, created, meta FROM recordings WHERE id = ? AND "
                          "kind = 'recording'", (rec_id,)).fetchone()
        if row is None:
            return None
        job = con.execute("SELECT * FROM jobs WHERE recording_id = ? ORDER BY created DESC "
                          "LIMIT 1", (rec_id,)).fetchone()
        meta = str(row["meta"]).strip()
        head = json.dumps({"id": row["id"], "name": row["name"], "created": row["created"]})
        tail = json.dumps({"job": None if job is None else self._job(job, "recording")},
                          allow_nan=False)
        inner = meta[1:-1].strip()  # the stored object without its braces
        parts = [head[:-1], inner, tail[1:]] if inner else [head[:-1], tail[1:]]
        return ", ".join(parts).encode()

    def latest_job(self, rec_id: str, kind: str = "recording") -> dict[str, Any] | None:
        """The latest job of a recording (``kind="navigation"``: of a navigation), or None
        (no such subject of that kind, or no job)."""
        row = self._con().execute(
            "SELECT jobs.*, recordings.kind AS kind FROM jobs JOIN recordings ON "
            "recordings.id = jobs.recording_id WHERE jobs.recording_id = ? AND "
            "recordings.kind = ? ORDER BY jobs.created DESC LIMIT 1", (rec_id, kind)).fetchone()
        return None if row is None else self._job(row)

    def list_recordings(self, kind: str = "recording") -> list[dict[str, Any]]:
        """All recordings (``kind="navigation"``: navigations), newest first."""
        rows = self._con().execute("SELECT * FROM recordings WHERE kind = ? ORDER BY created "
                                   "DESC", (kind,)).fetchall()
        return [self._recording(r) for r in rows]

    def delete_recording(self, rec_id: str) -> None:
        """Delete a recording's files, then its row and jobs.

        The files go first, so deleting works on a full disk (it is how space is freed): the
        database's delete then has room, and is retried after a checkpoint if it has not.

        Raises
        ------
        DiskFullError
            The files are gone but the database still could not delete the row (retrying the
            delete finishes it).
        """
        row = self._con().execute("SELECT upload FROM recordings WHERE id = ?",
                                  (rec_id,)).fetchone()
        if row is not None:
            self.remove_files(rec_id, Path(row["upload"]))

        def delete(con: sqlite3.Connection) -> None:
            con.execute("DELETE FROM jobs WHERE recording_id = ?", (rec_id,))
            con.execute("DELETE FROM recordings WHERE id = ?", (rec_id,))
        self._write("the deletion of the recording", delete)

    def remove_files(self, rec_id: str, upload: Path | None = None) -> None:
        """Remove a recording's stored files (upload, validated copy, results; a navigation's
        input directory); never raises for a file that is already gone."""
        data = self.data_path(rec_id)  # (and the samples of one stored streamed, .npy)
        for p in (upload, data, data.with_suffix(".npy")):
            if p is not None and not p.is_dir():
                p.unlink(missing_ok=True)
        shutil.rmtree(self.input_dir(rec_id), ignore_errors=True)
        shutil.rmtree(self.result_dir(rec_id), ignore_errors=True)

    # -- jobs ----------------------------------------------------------------------------
    @staticmethod
    def _job(row: sqlite3.Row, kind: str | None = None) -> dict[str, Any]:
        """A job's JSON document; ``kind`` (or the row's ``kind`` column) is its subject's:
        an analysis job names its ``recording_id``, a navigation job its ``navigation_id``."""
        subject = kind or (row["kind"] if "kind" in row.keys() else "recording")
        key = {"navigation": "navigation_id", "batch": "batch_id"}.get(subject, "recording_id")
        return {"id": row["id"], "kind": JOB_KINDS.get(subject, "analysis"),
                key: row["recording_id"], "status": row["status"],
                "progress": row["progress"], "error": row["error"], "created": row["created"],
                "started": row["started"], "finished": row["finished"],
                "attempts": row["attempts"]}

    def get_job(self, job_id: str) -> dict[str, Any] | None:
        """A job's state, or None."""
        row = self._con().execute(
            "SELECT jobs.*, recordings.kind AS kind FROM jobs LEFT JOIN recordings ON "
            "recordings.id = jobs.recording_id WHERE jobs.id = ?", (job_id,)).fetchone()
        return None if row is None else self._job(row)

    def count_active(self) -> int:
        """Jobs queued or running (a batch counts once: its members' jobs are its own)."""
        return int(self._con().execute(
            "SELECT COUNT(*) FROM jobs JOIN recordings ON recordings.id = jobs.recording_id "
            f"WHERE jobs.status IN ('queued', 'running') AND NOT {_MEMBER}").fetchone()[0])

    def unfinished_jobs(self) -> list[dict[str, Any]]:
        """Jobs that were queued or running (to re-run after a restart), oldest first."""
        rows = self._con().execute("SELECT * FROM jobs WHERE status IN ('queued', 'running') "
                                   "ORDER BY created").fetchall()
        return [self._job(r) for r in rows]

    def queued_jobs(self) -> list[tuple[str, str]]:
        """``(job id, recording id)`` of the queued jobs, oldest first (not the jobs of batch
        members: their batch's job runs them)."""
        rows = self._con().execute(
            "SELECT jobs.id, jobs.recording_id FROM jobs JOIN recordings ON recordings.id = "
            f"jobs.recording_id WHERE jobs.status = 'queued' AND NOT {_MEMBER} "
            "ORDER BY jobs.created").fetchall()
        return [(str(r[0]), str(r[1])) for r in rows]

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
        """queued/running → ``status`` ("succeeded" or "failed"); False if already finished.

        Raises
        ------
        DiskFullError
            The database cannot record it (full disk, after retries).
        """
        if status not in ("succeeded", "failed"):
            raise ValueError(f"finish_job: {status!r} is not a final state")
        def finish(con: sqlite3.Connection) -> bool:
            now = time.time()
            cur = con.execute(
                "UPDATE jobs SET status=?, finished=?, error=?, progress=CASE WHEN ?='succeeded' "
                "THEN 1.0 ELSE progress END WHERE id=? AND status IN ('queued', 'running')",
                (status, now, error, status, job_id))
            con.execute(_ORPHAN_MEMBER_JOBS, (now, f"the batch's job ended before this "
                                                  f"recording was analysed: {error}"))
            return cur.rowcount > 0
        return self._write("the job's status", finish)

    def requeue_unfinished(self, max_attempts: int) -> list[dict[str, Any]]:
        """After a restart: put the jobs that were queued or running back to queued and return
        them (not the batch members': their batch's job runs them; the returned documents
        name the subject ``recording_id`` whatever its kind), oldest first; a job that
        already started ``max_attempts`` times is failed instead (a job that takes the server
        down with it must not do so forever), and so are the members of a batch so failed."""
        now = time.time()
        with self.connect() as con:
            con.execute("UPDATE jobs SET status='failed', finished=?, error=? WHERE status IN "
                        "('queued', 'running') AND attempts >= ?",
                        (now, f"gave up after {max_attempts} attempts: the server stopped while "
                              "this job was running each time", max_attempts))
            con.execute(_ORPHAN_MEMBER_JOBS, (now, f"the batch's job gave up after "
                                                  f"{max_attempts} attempts"))
            con.execute("UPDATE jobs SET status='queued', progress=0 WHERE status='running'")
            rows = con.execute(
                "SELECT jobs.* FROM jobs JOIN recordings ON "
                "recordings.id = jobs.recording_id WHERE jobs.status='queued' AND NOT "
                f"{_MEMBER} ORDER BY jobs.created").fetchall()
        return [self._job(r) for r in rows]

    def fail_if_unfinished(self, job_id: str, error: str) -> bool:
        """Mark a job failed unless it already finished; True if it was marked.

        Raises
        ------
        DiskFullError
            The database cannot record it (full disk, after retries).
        """
        def fail(con: sqlite3.Connection) -> bool:
            now = time.time()
            cur = con.execute("UPDATE jobs SET status='failed', finished=?, error=? WHERE id=? "
                              "AND status IN ('queued', 'running')",
                              (now, error, job_id))
            con.execute(_ORPHAN_MEMBER_JOBS, (now, f"the batch's job failed: {error}"))
            return cur.rowcount > 0
        return self._write("the job's failure", fail)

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
