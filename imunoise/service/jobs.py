"""Job executors: where analyses run. The web app only talks to :class:`Executor`.

* :class:`LocalExecutor` — a bounded set of worker processes on this machine, one fresh process
  per job (forked from a pre-loaded forkserver), so a crashing or killed worker fails only its
  own job and the service keeps serving. A worker dies with the server (no orphan keeps running
  a job the restarted server re-runs), and one running past the job time limit is killed.
* :class:`DaskExecutor` — sends jobs to a dask.distributed cluster (``--dask ADDRESS``). The
  task gets the validated recording's bytes and returns the result files; this process writes
  them and the database, so the cluster's workers need no shared disk and never touch SQLite.
  A batch is one task per member (:func:`~imunoise.service.worker.remote_member`, spread over
  the cluster's workers) and one that gathers their outcomes.

Both keep the job's state in the database up to date; a job that was queued or running when
the server stopped is re-submitted on start (``submit(..., force=True)``).
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import queue
import signal
import threading
import time
from typing import Any, Protocol

from imunoise.errors import ImunoiseError
from imunoise.service.batchjob import finish as finish_batch
from imunoise.service.navjob import NAV_RESULT_FILES
from imunoise.service.store import Store, new_id
from imunoise.service.worker import (
    DASK_TOPIC,
    EXIT_NO_SPACE,
    EXIT_SKIPPED,
    RESULT_FILES,
    ResultWriteError,
    local_job,
    navigation_analysis,
    remote_gather,
    remote_job,
    remote_member,
    remote_navigation,
    write_results,
)

__all__ = ["DaskExecutor", "Executor", "LocalExecutor", "QueueFullError", "make_executor"]

log = logging.getLogger("imunoise.jobs")


class QueueFullError(Exception):
    """The executor accepts no more jobs right now."""


class Executor(Protocol):
    """Runs analysis jobs in the background."""

    def submit(self, job_id: str, rec_id: str, *, force: bool = False) -> None:
        """Start (or queue) a job; raise :class:`QueueFullError` when full (unless
        ``force``: jobs re-submitted after a restart are never refused)."""

    def shutdown(self) -> None:
        """Stop accepting jobs and release resources; unfinished jobs stay queued/running in
        the database and are re-run on the next start."""

    def pending_failure(self, job_id: str) -> str | None:
        """The error of a job that has failed but that the database could not record yet
        (full disk), or None."""


class _Failures:
    """Job failures the database could not record yet (a full disk): kept here, retried.

    A job is never left "running" because its failure could not be written: the executor
    retries every ``every_s`` seconds, and ``GET /jobs/{id}`` shows the pending failure
    meanwhile (:meth:`get`).
    """

    def __init__(self, store: Store, every_s: float = 1.0) -> None:
        self.store = store
        self.every_s = every_s
        self._lock = threading.Lock()
        self._pending: dict[str, str] = {}
        self._last = 0.0

    def fail(self, job_id: str, error: str) -> None:
        """Mark ``job_id`` failed with ``error`` now, or keep it to retry."""
        try:
            self.store.fail_if_unfinished(job_id, error)
        except Exception:  # DiskFullError, a locked database, ...: retried
            log.exception("could not record the failure of job %s; will retry", job_id)
            with self._lock:
                self._pending[job_id] = error
            return
        with self._lock:
            self._pending.pop(job_id, None)

    def retry(self) -> None:
        """Try again to record the pending failures (at most every ``every_s`` s)."""
        now = time.monotonic()
        with self._lock:
            if not self._pending or now - self._last < self.every_s:
                return
            self._last = now
            pending = list(self._pending.items())
        for job_id, error in pending:
            try:
                self.store.fail_if_unfinished(job_id, error)
            except Exception:
                continue
            with self._lock:
                self._pending.pop(job_id, None)
            log.info("recorded the failure of job %s", job_id)

    def get(self, job_id: str) -> str | None:
        """The pending error of ``job_id``, or None."""
        with self._lock:
            return self._pending.get(job_id)


def _describe_exit(code: int | None) -> str:
    if code is None:
        return "worker process vanished"
    if code == EXIT_NO_SPACE:
        return ("no space left on the device: the worker could not record this job's outcome "
                "(free space on the server and re-upload the recording)")
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"worker process was killed ({name}) while running this job"
    return f"worker process exited with status {code} before finishing this job"


class LocalExecutor:
    """Up to ``workers`` concurrent worker processes fed from a queue of ``max_queue`` jobs.

    ``job_timeout`` (s, 0 = none): a worker still running after that long is killed and its job
    failed with a message saying so. ``context``: a multiprocessing context (default the
    forkserver, pre-loaded with :mod:`service.worker`).
    """

    def __init__(self, store: Store, workers: int = 2, max_queue: int = 64,
                 job_timeout: float = 0.0, context: Any = None) -> None:
        self.store = store
        self.workers = max(1, int(workers))
        self.max_queue = max(1, int(max_queue))
        self.job_timeout = float(job_timeout)
        self._queue: queue.Queue[tuple[str, str]] = queue.Queue()
        self._lock = threading.Lock()
        self._ctx: Any = context
        if self._ctx is None:
            try:
                self._ctx = mp.get_context("forkserver")
                self._ctx.set_forkserver_preload(["imunoise.service.worker"])
            except ValueError:  # pragma: no cover - platforms without forkserver
                self._ctx = mp.get_context("spawn")
        self._running: dict[str, tuple[Any, float]] = {}  # job id → (process, start time)
        self._timed_out: set[str] = set()
        self._failures = _Failures(store)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._supervise, name="imunoise-jobs",
                                        daemon=True)
        self._thread.start()

    def submit(self, job_id: str, rec_id: str, *, force: bool = False) -> None:
        """Queue a job (non-blocking)."""
        with self._lock:
            if not force and self._queue.qsize() >= self.max_queue:
                raise QueueFullError("the job queue is full")
            self._queue.put((job_id, rec_id))

    def _reap(self) -> None:
        now = time.monotonic()
        with self._lock:
            running = list(self._running.items())
        for job_id, (proc, started) in running:
            if proc.is_alive():
                if self.job_timeout > 0 and now - started > self.job_timeout \
                        and job_id not in self._timed_out:
                    self._timed_out.add(job_id)
                    proc.kill()
                continue
            proc.join()
            if proc.exitcode == EXIT_SKIPPED and job_id not in self._timed_out:
                # a second submission of the job: the worker that has it records its outcome
                with self._lock:
                    del self._running[job_id]
                continue
            if job_id in self._timed_out:
                self._timed_out.discard(job_id)
                msg = (f"the job ran longer than the time limit of {self.job_timeout:g} s "
                       "(IMUNOISE_JOB_TIMEOUT) and its worker process was killed")
            elif proc.exitcode != 0:
                msg = _describe_exit(proc.exitcode)
            else:  # exited cleanly: the job recorded its own outcome (or it is a bug)
                msg = "worker exited without a result"
            self._failures.fail(job_id, msg)  # retried later if the disk is full
            with self._lock:
                del self._running[job_id]
        self._failures.retry()

    def pending_failure(self, job_id: str) -> str | None:
        """The error of a failed job not recorded yet (full disk), or None."""
        return self._failures.get(job_id)

    def _start(self, job_id: str, rec_id: str) -> None:
        with self._lock:
            if job_id in self._running:  # submitted twice: its worker is running it
                return
        proc = self._ctx.Process(target=local_job,
                                 args=(str(self.store.data_dir), job_id, rec_id, os.getpid()),
                                 name=f"imunoise-job-{job_id[:8]}", daemon=True)
        try:
            proc.start()
        except Exception as exc:  # e.g. out of processes or memory: fail this job, go on
            log.exception("could not start a worker process for job %s", job_id)
            self._failures.fail(job_id, f"could not start a worker process: {exc}")
            return
        with self._lock:
            self._running[job_id] = (proc, time.monotonic())

    def _supervise(self) -> None:
        try:  # start the forkserver (imports numpy, scipy, imunoise) before the first job
            from multiprocessing import forkserver

            if self._ctx.get_start_method() == "forkserver":
                forkserver.ensure_running()
        except Exception:  # pragma: no cover - the first job starts it then
            log.exception("could not pre-start the forkserver")
        while not self._stop.is_set():
            try:
                self._reap()
                if len(self._running) >= self.workers:
                    self._stop.wait(0.02)
                    continue
                try:
                    job_id, rec_id = self._queue.get(timeout=0.02)
                except queue.Empty:
                    continue
                self._start(job_id, rec_id)
            except Exception:  # the supervisor must survive anything (e.g. a locked database)
                log.exception("job supervisor error")
                self._stop.wait(0.5)

    def running_pids(self) -> dict[str, int]:
        """Process ids of the running jobs (for tests and operators)."""
        with self._lock:
            return {j: p.pid for j, (p, _) in self._running.items() if p.pid is not None}

    def shutdown(self) -> None:
        """Stop the supervisor and the running workers (their jobs stay "running" in the
        database, so they are re-run on the next start)."""
        self._stop.set()
        self._thread.join(timeout=5)
        with self._lock:
            procs = [p for p, _ in self._running.values()]
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
        for proc in procs:
            proc.join(timeout=5)


class DaskExecutor:
    """Jobs on a dask.distributed cluster; at most ``max_queue`` unfinished at a time.

    One thread of this process does everything that touches the disk or the database: it reads
    the recording, sends it to the cluster (``scatter``), and records the events (started,
    progress) and the outcomes that the cluster reports.
    """

    def __init__(self, store: Store, address: str, max_queue: int = 64) -> None:
        from distributed import Client

        self.store = store
        self.max_queue = max(1, int(max_queue))
        self.client = Client(address, timeout="10s", set_as_default=False)
        self._lock = threading.Lock()
        self._pending: dict[str, Any] = {}  # job id → its future (None until sent)
        self._members: dict[str, list[dict[str, Any]]] = {}  # batch job id → members sent
        self._work: queue.Queue[tuple[str, Any, Any] | None] = queue.Queue()
        self._closing = False
        self._failures = _Failures(store)
        self.client.subscribe_topic(DASK_TOPIC, self._on_event)
        self._thread = threading.Thread(target=self._run, name="imunoise-dask", daemon=True)
        self._thread.start()

    def submit(self, job_id: str, rec_id: str, *, force: bool = False) -> None:
        """Send a job to the cluster (non-blocking)."""
        with self._lock:
            if not force and len(self._pending) >= self.max_queue:
                raise QueueFullError("the dask job queue is full")
            self._pending[job_id] = None
        self._work.put(("submit", job_id, rec_id))

    def _on_event(self, event: tuple[float, Any]) -> None:  # on the client's event loop
        msg = event[1]
        if isinstance(msg, dict) and isinstance(msg.get("job"), str):
            self._work.put(("event", msg["job"], msg))

    def _run(self) -> None:
        while True:
            try:
                item = self._work.get(timeout=1.0)
            except queue.Empty:
                self._failures.retry()
                continue
            if item is None:
                return
            kind, job_id, arg = item
            try:
                if kind == "submit":
                    self._send(job_id, arg)
                elif kind == "event":
                    if arg.get("started"):
                        self.store.start_job(job_id)
                    elif isinstance(arg.get("progress"), int | float):
                        self.store.set_progress(job_id, float(arg["progress"]))
                elif kind == "done":
                    self._record(job_id, arg)
            except Exception as exc:
                log.exception("dask executor: %s of job %s", kind, job_id)
                if kind != "event":
                    self._failures.fail(job_id, f"internal error: {type(exc).__name__}: {exc}")
                    with self._lock:
                        self._pending.pop(job_id, None)
            self._failures.retry()

    def pending_failure(self, job_id: str) -> str | None:
        """The error of a failed job not recorded yet (full disk), or None."""
        return self._failures.get(job_id)

    def _send(self, job_id: str, rec_id: str) -> None:
        key = f"imunoise-{job_id}-{new_id()[:8]}"
        try:
            kind = self.store.subject_kind(rec_id)
            if kind == "batch":
                fut, blob = self._send_batch(job_id, rec_id, key)
            elif kind == "navigation":
                plan = self.store.recording_options(rec_id)
                idir = self.store.input_dir(rec_id)
                inputs = {p.name: p.read_bytes() for p in sorted(idir.iterdir()) if p.is_file()}
                doc = navigation_analysis(self.store, plan)
                [blob] = self.client.scatter([inputs], hash=False)
                fut = self.client.submit(remote_navigation, job_id, plan, blob, doc,
                                         pure=False, retries=0, key=key)
            else:
                data = self.store.data_path(rec_id).read_bytes()
                [blob] = self.client.scatter([data], hash=False)
                fut = self.client.submit(remote_job, job_id, blob, pure=False, retries=0,
                                         key=key)
        except Exception as exc:
            with self._lock:
                self._pending.pop(job_id, None)
            self._failures.fail(job_id, f"could not send the job to the dask scheduler: "
                                        f"{type(exc).__name__}: {exc}")
            return
        with self._lock:
            self._pending[job_id] = (fut, blob)
        fut.add_done_callback(lambda f: self._work.put(("done", job_id, (rec_id, f))))

    def _send_batch(self, job_id: str, batch_id: str, key: str) -> tuple[Any, Any]:
        """Submit one task per member still queued and the task gathering their outcomes;
        returns (the gathering future, a list of the members' futures and data)."""
        plan = self.store.recording_options(batch_id)
        todo = []
        for m in plan.get("members", []):
            job = self.store.get_job(m["job_id"])
            if job is not None and job["status"] in ("queued", "running"):
                todo.append(m)
        blobs = self.client.scatter([self.store.data_path(m["id"]).read_bytes() for m in todo],
                                    hash=False) if todo else []
        futs = [self.client.submit(remote_member, m["job_id"], blob, plan.get("analysis"),
                                   pure=False, retries=0, key=f"{key}-m{k}")
                for k, (m, blob) in enumerate(zip(todo, blobs, strict=True))]
        self.store.start_job(job_id)
        done = [0]

        def member_done(_: Any) -> None:  # (on the client's event loop)
            done[0] += 1
            self._work.put(("event", job_id, {"job": job_id,
                                              "progress": 0.99 * done[0] / len(futs)}))
        for f in futs:
            f.add_done_callback(member_done)
        gather = self.client.submit(remote_gather, *futs, pure=False, retries=0, key=key)
        with self._lock:
            self._members[job_id] = todo
        return gather, [*futs, *blobs]

    def _record_batch(self, job_id: str, batch_id: str, out: dict[str, Any],
                      todo: list[dict[str, Any]]) -> None:
        """Write each member's results and outcome, then the batch's comparison."""
        for m, res in zip(todo, out.get("members", []), strict=True):
            if res.get("status") == "succeeded":
                self.store.start_job(m["job_id"])  # in case the "started" event was lost
                try:
                    write_results(self.store, m["id"], res["files"], RESULT_FILES)
                except ResultWriteError as err:
                    self.store.finish_job(m["job_id"], "failed", str(err))
                else:
                    self.store.finish_job(m["job_id"], "succeeded")
            else:
                self.store.finish_job(m["job_id"], "failed", str(res.get("error")))
        try:
            finish_batch(self.store, batch_id)
        except ImunoiseError as err:
            self._failures.fail(job_id, str(err))
        else:
            self.store.finish_job(job_id, "succeeded")

    def _record(self, job_id: str, arg: tuple[str, Any]) -> None:
        rec_id, fut = arg
        with self._lock:
            entry = self._pending.pop(job_id, None)
            todo = self._members.pop(job_id, [])
        if fut.status == "finished" and self.store.subject_kind(rec_id) == "batch":
            self._record_batch(job_id, rec_id, fut.result(), todo)
        elif fut.status == "finished":
            out = fut.result()
            if out.get("status") == "succeeded":
                self.store.start_job(job_id)  # in case the "started" event was lost
                names = (NAV_RESULT_FILES if self.store.subject_kind(rec_id) == "navigation"
                         else RESULT_FILES)
                try:
                    write_results(self.store, rec_id, out["files"], names)  # all or nothing
                except ResultWriteError as err:
                    self._failures.fail(job_id, str(err))
                else:
                    self.store.finish_job(job_id, "succeeded")
            else:
                self.store.finish_job(job_id, "failed", str(out.get("error")))
        elif fut.status == "cancelled":
            if not self._closing:  # on shutdown the job stays unfinished: re-run on start
                self._failures.fail(job_id, "the dask task was cancelled (the connection to "
                                            "the scheduler was lost?)")
        else:
            exc = fut.exception()
            name = type(exc).__name__
            if name == "KilledWorker":
                msg = f"the dask worker running this job died ({name}: {exc})"
            else:
                msg = f"dask task failed: {name}: {exc}"
            self._failures.fail(job_id, msg)
        if entry:
            fut, data = entry
            for f in (fut, *(data if isinstance(data, list) else [data])):
                f.release()

    def shutdown(self) -> None:
        """Stop the recording thread and close the client (the cluster keeps running)."""
        self._closing = True
        self._work.put(None)
        self._thread.join(timeout=10)
        self.client.close()


def make_executor(store: Store, workers: int, max_queue: int, dask_scheduler: str | None,
                  job_timeout: float = 0.0) -> LocalExecutor | DaskExecutor:
    """The executor the settings ask for."""
    if dask_scheduler:
        return DaskExecutor(store, dask_scheduler, max_queue)
    return LocalExecutor(store, workers, max_queue, job_timeout)
