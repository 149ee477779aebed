"""The analysis job, run in a worker process (local pool or a dask worker).

A local job (:func:`run_job`, in a worker process forked by the LocalExecutor) reads the
validated recording from the data directory, runs the same pipeline as ``imunoise analyze``,
writes the analysis JSON, the HTML report and Kalibr's imu.yaml atomically, and records progress
and the outcome in the database. A dask job (:func:`remote_job`) gets the recording's bytes and
returns the files: dask workers need neither the data directory nor the SQLite database (which
must stay on a local disk), the server's executor writes both.
"""

from __future__ import annotations

import dataclasses
import errno
import json
import logging
import os
import shutil
import sqlite3
import sys
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import imunoise.pipeline  # (the forkserver pre-loads the analysis modules)
import imunoise.report  # noqa: F401
from imunoise import recording
from imunoise.errors import ImunoiseError, InputError
from imunoise.service.store import DiskFullError, Store, atomic_write, is_disk_full

__all__ = ["EXIT_NO_SPACE", "EXIT_SKIPPED", "ResultWriteError", "analyze_files", "load_validated",
           "local_job", "navigation_analysis", "remote_gather", "remote_job", "remote_member",
           "remote_navigation", "run_job", "save_validated", "streamed_samples_path",
           "validated_bytes",
           "write_results"]

log = logging.getLogger("imunoise.worker")

#: Exit status of a local worker that could not record its job's outcome because the disk is
#: full (the value of ``ENOSPC``); the executor then fails the job itself.
EXIT_NO_SPACE = errno.ENOSPC
#: Exit status of a local worker that did not run its job because the job was not queued any
#: more (a second submission of one job: another worker has it, or it has finished); the
#: executor then leaves the job alone.
EXIT_SKIPPED = 75

#: What each result file is, for error messages (never a server path).
_KINDS = {"analysis.json": "the analysis JSON (analysis.json)",
          "report.html": "the HTML report (report.html)",
          "kalibr.yaml": "Kalibr's imu.yaml (kalibr.yaml)",
          "summary.json": "the summary (summary.json)",
          "traj.csv": "the trajectory (traj.csv)"}


class ResultWriteError(ImunoiseError):
    """The result files could not be written (a full disk, usually); the message says which
    file kind and why, without server paths."""


def streamed_samples_path(path: Path) -> Path:
    """Where :func:`save_validated` keeps the samples of a recording larger than memory: a plain
    float64 ``.npy`` beside the metadata-only ``.npz`` at ``path``."""
    return path.with_suffix(".npy")


def save_validated(rec: Any, path: Path) -> None:
    """Write a Recording (SI data and metadata) as a pickle-free .npz, atomically.

    A :class:`~imunoise.recording.ChunkedRecording` (an upload larger than memory) is written
    chunk by chunk: its samples to :func:`streamed_samples_path` (a plain ``.npy``), the
    ``.npz`` then holds only the metadata (``streamed`` set, ``data`` of shape (0, k)).
    """
    if isinstance(rec, recording.ChunkedRecording):
        from imunoise.recording.chunked import write_npy

        write_npy(rec, streamed_samples_path(path))
        atomic_write(path, _npz_bytes(rec, np.zeros((0, rec.n_channels)), streamed=True))
        return
    atomic_write(path, validated_bytes(rec))


def validated_bytes(rec: Any) -> bytes:
    """A Recording (SI data and metadata) as the bytes of a pickle-free .npz (what
    :func:`save_validated` writes and :func:`load_validated` reads)."""
    return _npz_bytes(rec, np.asarray(rec.data))


def _npz_bytes(rec: Any, data: np.ndarray, streamed: bool = False) -> bytes:
    import io

    buf = io.BytesIO()
    np.savez(buf, data=data, rate_hz=np.asarray(rec.rate_hz),
             names=np.asarray(rec.names, dtype=str), kinds=np.asarray(rec.kinds, dtype=str),
             units=np.asarray(rec.units, dtype=str),
             segments=np.asarray(rec.segments, dtype=np.int64).reshape(-1, 2),
             warnings=np.asarray(rec.warnings, dtype=str), source=np.asarray(rec.source),
             n_samples=np.asarray(rec.n_samples, dtype=np.int64),
             streamed=np.asarray(streamed))
    return buf.getvalue()


def _close(rec: Any) -> None:
    """Release a streamed recording's open file (an in-memory one has nothing to close)."""
    close = getattr(rec, "close", None)
    if close is not None:
        close()


def load_validated(src: Path | bytes) -> Any:
    """Read a Recording written by :func:`save_validated` (a path or the file's bytes); a
    recording stored streamed comes back as a :class:`~imunoise.recording.ChunkedRecording`
    over its ``.npy`` (close it when done)."""
    import io
    import warnings

    with np.load(io.BytesIO(src) if isinstance(src, bytes) else src, allow_pickle=False) as z:
        segs = tuple((int(a), int(b)) for a, b in z["segments"])
        warns = tuple(str(w) for w in z["warnings"])
        if "streamed" in z.files and bool(z["streamed"]):
            if isinstance(src, bytes):
                raise ImunoiseError("this recording is larger than memory: it is analysed "
                                    "by the service's local executor only (not on dask)")
            from imunoise.recording.chunked import from_npy

            return from_npy(streamed_samples_path(src), rate_hz=float(z["rate_hz"]),
                            names=list(z["names"]), kinds=list(z["kinds"]),
                            units=list(z["units"]), warnings=warns, segments=segs,
                            source=str(z["source"]), n_samples=int(z["n_samples"]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the loader's warnings were kept in the file
            rec = recording.from_array(z["data"], float(z["rate_hz"]),
                                       names=list(z["names"]), kinds=list(z["kinds"]),
                                       units=list(z["units"]), source=str(z["source"]))
        return dataclasses.replace(rec, segments=segs, warnings=warns)


#: The result files of an analysis job, in the order they are written.
RESULT_FILES = ("analysis.json", "report.html", "kalibr.yaml")


def analyze_files(rec: Any, progress: Callable[[float], None] | None = None
                  ) -> dict[str, bytes]:
    """The analysis of a recording as result files (name → bytes); raises ImunoiseError.

    ``kalibr.yaml`` is absent when the recording has no gyro/accel channel.
    """
    from imunoise.service.batchjob import analysis_files

    # (one implementation with the batch members' analyses, whose options may differ)
    return analysis_files(rec, progress=progress)


def _write_reason(exc: OSError, name: str) -> str:
    """A job error for ``exc`` raised while writing result file ``name`` (no server path)."""
    kind = _KINDS.get(name, name)
    if is_disk_full(exc):
        quota = " (disk quota exceeded)" if exc.errno == getattr(errno, "EDQUOT", None) else ""
        return (f"could not write the results: no space left on the device{quota} while "
                f"writing {kind}; free space on the server and re-upload the recording")
    reason = exc.strerror or type(exc).__name__
    return f"could not write the results: {reason} while writing {kind}"


def _write_file(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` and flush it to the disk (raises OSError)."""
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def write_results(store: Store, rec_id: str, files: dict[str, bytes],
                  names: tuple[str, ...] = RESULT_FILES) -> None:
    """Write the result files: all of them, or none.

    Each file is written to a temporary file in the result directory first; only when every
    one is complete are they renamed into place (and a file of an earlier run that is not
    produced now is removed). On any error the temporaries are removed.

    Parameters
    ----------
    store : Store
        The data directory.
    rec_id : str
        The recording.
    files : dict
        Result file name → content (names from ``names``).
    names : tuple of str
        The job kind's result files (default :data:`RESULT_FILES`, an analysis's; a
        navigation's: :data:`imunoise.service.navjob.NAV_RESULT_FILES`).

    Raises
    ------
    ResultWriteError
        A file could not be written; the message says "no space left on the device" on a full
        disk and names the file kind, never a server path.
    """
    rdir = store.result_dir(rec_id)
    tmps: dict[str, Path] = {}
    name = names[0]
    try:
        rdir.mkdir(parents=True, exist_ok=True)
        for name in names:
            if name in files:
                tmps[name] = rdir / f".{name}.{uuid.uuid4().hex}.tmp"
                _write_file(tmps[name], files[name])
        for name in names:
            if name in tmps:
                os.replace(tmps.pop(name), rdir / name)
            else:
                (rdir / name).unlink(missing_ok=True)
    except OSError as exc:
        raise ResultWriteError(_write_reason(exc, name)) from None
    finally:
        for tmp in tmps.values():
            tmp.unlink(missing_ok=True)
        try:
            if rdir.is_dir() and not any(rdir.iterdir()):
                rdir.rmdir()  # nothing was written (no partial results of a first run)
        except OSError:  # never hide the error being raised
            log.debug("could not remove %s", rdir, exc_info=True)


def _describe_error(exc: BaseException) -> str:
    if isinstance(exc, ImunoiseError):
        return str(exc)
    return f"internal error: {type(exc).__name__}: {exc}"  # a bug must fail the job, not hang it


def _throttled(report_progress: Callable[[float], None],
               every_s: float = 0.2) -> Callable[[float], None]:
    last = [0.0]

    def progress(frac: float) -> None:
        now = time.monotonic()
        if now - last[0] > every_s:
            last[0] = now
            report_progress(min(0.99, frac))
    return progress


def run_job(data_dir: str, job_id: str, rec_id: str) -> str:
    """Run one analysis job against the data directory and its database.

    Returns the final status ("succeeded" or "failed"), or "skipped" when the job was not
    queued any more (another worker took it, or it has finished).
    """
    store = Store(Path(data_dir))
    try:
        if not store.start_job(job_id):
            return "skipped"

        def progress(frac: float) -> None:
            try:
                store.set_progress(job_id, frac)
            except sqlite3.Error:  # best effort: a full disk must not fail the analysis
                log.debug("progress of job %s not recorded", job_id, exc_info=True)

        try:
            kind = store.subject_kind(rec_id)
            if kind == "navigation":
                _navigate(store, rec_id, _throttled(progress))
            elif kind == "batch":
                from imunoise.service import batchjob

                batchjob.run_local(store, rec_id, _throttled(progress))
            else:
                rec = load_validated(store.data_path(rec_id))
                try:
                    files = analyze_files(rec, _throttled(progress))
                finally:
                    _close(rec)
                write_results(store, rec_id, files)  # all files or none; no temporaries left
        except OSError as exc:  # (a navigation writes its trajectory while it runs)
            store.finish_job(job_id, "failed", _write_reason(exc, "results") if
                             is_disk_full(exc) else _describe_error(exc))
            return "failed"
        except Exception as exc:
            store.finish_job(job_id, "failed", _describe_error(exc))
            return "failed"
        try:
            store.finish_job(job_id, "succeeded")
        except DiskFullError:
            # the results are complete but unrecorded: remove them, then record the failure
            shutil.rmtree(store.result_dir(rec_id), ignore_errors=True)
            store.finish_job(job_id, "failed", "no space left on the device: the job's "
                                               "success could not be recorded")
            return "failed"
        return "succeeded"
    finally:
        store.close()


def navigation_analysis(store: Store, plan: dict[str, Any]) -> dict[str, Any] | None:
    """The analysis document of the stored recording a navigation's noise source names
    (None when the plan names none); InputError when it is not (or no longer) available."""
    rec_id = plan.get("noise", {}).get("recording")
    if rec_id is None:
        return None
    path = store.result_dir(str(rec_id)) / "analysis.json"
    try:
        doc: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"recording: no analysis of recording {rec_id!r} (deleted, or its "
                         "analysis has not succeeded)") from None
    return doc


def _navigate(store: Store, nav_id: str, progress: Callable[[float], None]) -> None:
    """A navigation job (:mod:`imunoise.service.navjob`): results all or none."""
    from imunoise.service import navjob

    plan = store.recording_options(nav_id)
    navjob.run_local(plan, store.input_dir(nav_id), store.result_dir(nav_id),
                     analysis_doc=navigation_analysis(store, plan), progress=progress)


def _exit_with(server_pid: int) -> None:
    """End this worker process as soon as the server process ``server_pid`` is gone.

    (The forkserver cannot do it: it outlives the server while any worker runs.) So a killed
    server leaves no orphan running a job that the restarted server runs again.
    """
    import os
    import select
    import threading

    try:
        fd: int | None = os.pidfd_open(server_pid)
    except ProcessLookupError:
        os._exit(1)  # already gone
    except (AttributeError, OSError):  # pragma: no cover - no pidfd (not Linux >= 5.3)
        fd = None

    def watch() -> None:
        if fd is not None:
            select.select([fd], [], [])  # readable once the process has exited
        else:  # pragma: no cover
            while True:
                time.sleep(0.5)
                try:
                    os.kill(server_pid, 0)
                except ProcessLookupError:
                    break
                except PermissionError:
                    pass
        os._exit(1)

    threading.Thread(target=watch, name="imunoise-server-watch", daemon=True).start()


def local_job(data_dir: str, job_id: str, rec_id: str, server_pid: int) -> None:
    """Entry point of a LocalExecutor worker process (see :func:`run_job`).

    When the database cannot record the job's outcome because the disk is full, the process
    exits with :data:`EXIT_NO_SPACE` and the executor fails the job.
    """
    _exit_with(server_pid)
    try:
        status = run_job(data_dir, job_id, rec_id)
    except DiskFullError:
        log.error("job %s: the disk is full; its outcome could not be recorded", job_id)
        sys.exit(EXIT_NO_SPACE)
    if status == "skipped":
        sys.exit(EXIT_SKIPPED)


#: dask event topic of the remote jobs' progress messages.
DASK_TOPIC = "imunoise-jobs"


def _remote(job_id: str, compute: Callable[[Callable[[float], None]], dict[str, bytes]]
            ) -> dict[str, Any]:
    """Run ``compute(progress)`` on a dask worker: the "started" and progress events on
    :data:`DASK_TOPIC`, the outcome as ``{"status": ..., "files" | "error": ...}``."""
    try:
        from distributed import get_worker

        worker: Any = get_worker()
    except (ImportError, ValueError):  # called outside a dask worker (tests)
        worker = None

    def event(msg: dict[str, Any]) -> None:
        if worker is not None:
            try:
                worker.log_event(DASK_TOPIC, msg)
            except Exception:  # pragma: no cover - progress is best effort
                pass

    event({"job": job_id, "started": True})
    try:
        files = compute(_throttled(lambda f: event({"job": job_id, "progress": f}),
                                   every_s=0.5))
    except Exception as exc:
        return {"status": "failed", "error": _describe_error(exc)}
    return {"status": "succeeded", "files": files}


def remote_job(job_id: str, npz: bytes) -> dict[str, Any]:
    """A job on a dask worker: needs neither the data directory nor the database.

    Takes the validated recording's .npz bytes and returns ``{"status": "succeeded", "files":
    {...}}`` or ``{"status": "failed", "error": ...}``; progress goes to the scheduler as events
    on :data:`DASK_TOPIC` (``{"job": id, "started": true}``, ``{"job": id, "progress": f}``),
    which the server's executor records.
    """
    return _remote(job_id, lambda progress: analyze_files(load_validated(npz), progress))


def remote_navigation(job_id: str, plan: dict[str, Any], inputs: dict[str, bytes],
                      analysis_doc: dict[str, Any] | None) -> dict[str, Any]:
    """A navigation job on a dask worker (see :func:`remote_job`): the input files' bytes
    in, ``{"status": "succeeded", "files": {...}}`` (:data:`~imunoise.service.navjob.
    NAV_RESULT_FILES`) or ``{"status": "failed", "error": ...}`` out."""
    from imunoise.service import navjob

    return _remote(job_id, lambda progress: navjob.remote_files(
        plan, inputs, analysis_doc=analysis_doc, progress=progress))


def remote_member(job_id: str, npz: bytes, options: dict[str, Any] | None = None, *,
                  report: bool = True, kalibr: bool = True,
                  datasheet: str | None = None) -> dict[str, Any]:
    """One recording's analysis on a dask worker with a batch's options (see
    :func:`remote_job`): the validated recording's .npz bytes and
    :meth:`~imunoise.service.batchjob.AnalysisOptions.to_json` in, ``{"status": "succeeded",
    "files": {...}}`` (:func:`imunoise.service.batchjob.analysis_files`) or ``{"status":
    "failed", "error": ...}`` out. The job function of a batch member on the service's dask
    executor and of ``imunoise analyze A B ... --dask-scheduler``; ``report`` and ``kalibr``
    say which files besides ``analysis.json`` to make, ``datasheet`` names a datasheet whose
    figures the report overlays."""
    from imunoise.report import overlay_from_datasheet
    from imunoise.service.batchjob import AnalysisOptions, analysis_files

    def compute(progress: Callable[[float], None]) -> dict[str, bytes]:
        overlay = overlay_from_datasheet(datasheet) if (report and datasheet) else None
        return analysis_files(load_validated(npz), AnalysisOptions.from_json(options),
                              report=report, kalibr=kalibr, overlay=overlay, progress=progress)

    return _remote(job_id, compute)


def remote_gather(*outcomes: dict[str, Any]) -> dict[str, Any]:
    """The outcomes of a batch's :func:`remote_member` tasks as one task's result:
    ``{"status": "succeeded", "members": [outcome, ...]}`` (in the members' order)."""
    return {"status": "succeeded", "members": list(outcomes)}
