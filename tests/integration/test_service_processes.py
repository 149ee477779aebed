"""``imunoise serve --processes N``: several server processes, one executor per data directory.

A real server (subprocess, loopback) with two processes: both answer, exactly one runs the jobs
(an upload received by the other is run once), a killed supervisor is replaced (its job re-run
by the one that takes over, a new process started), and a killed ``imunoise serve`` leaves no
process behind. The election itself is unit-tested in tests/unit/service/test_dispatch.py.
"""

from __future__ import annotations

import os
import signal
import time
from contextlib import closing
from pathlib import Path

import httpx

from imunoise import recording
from tests.integration.test_service_robust import (
    _procs,
    alive,
    imu_csv,
    upload_csv,
    wait_running,
    worker_pids,
)
from tests.service_helpers import Server, running_server, wait_job

ENV = {"IMUNOISE_PROCESSES": "2", "IMUNOISE_WORKERS": "1"}
EXAMPLE = recording.example_path().read_bytes()


def descendants(pid: int) -> set[int]:
    """Living (not zombie) descendants of ``pid``."""
    procs = _procs()
    out: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        for child, (parent, state) in procs.items():
            if parent == p and state != "Z" and child not in out:
                out.add(child)
                todo.append(child)
    return out


def roles(srv: Server, tries: int = 60) -> dict[int, bool]:
    """pid → supervisor? of the server processes, from /health on new connections."""
    seen: dict[int, bool] = {}
    for _ in range(tries):
        h = httpx.get(srv.url + "/health", timeout=5.0).json()
        seen[int(h["pid"])] = bool(h["supervisor"])
    return seen


def wait_processes(srv: Server, n: int, without: int = 0, timeout: float = 60.0) -> dict[int, bool]:
    """Wait until ``n`` server processes answer (none of them ``without``) and one of them is
    the supervisor; their roles."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            seen = roles(srv, tries=20)
        except httpx.HTTPError:
            seen = {}
        if len(seen) >= n and without not in seen and sum(seen.values()) == 1:
            return seen
        assert time.monotonic() < deadline, f"server processes seen: {seen}"
        time.sleep(0.2)


def client_of(srv: Server, supervisor: bool) -> httpx.Client:
    """A keep-alive client whose connection is served by the supervisor (or not)."""
    for _ in range(100):
        c = httpx.Client(base_url=srv.url, timeout=60.0)
        if c.get("/health").json()["supervisor"] is supervisor:
            return c
        c.close()
    raise AssertionError(f"no connection to a process with supervisor={supervisor}")


def test_two_processes_one_executor(tmp_path: Path) -> None:
    with running_server(tmp_path / "data", env=ENV) as srv:
        seen = wait_processes(srv, 2)
        assert len(seen) == 2 and sorted(seen.values()) == [False, True], seen
        assert descendants(srv.proc.pid) >= set(seen)  # both are children of imunoise serve
        [supervisor] = [p for p, s in seen.items() if s]
        # uploads sent to the process that does not run jobs, and to the one that does
        ids = []
        for sup in (False, True, False):
            with closing(client_of(srv, sup)) as c:
                r = upload_csv(c, imu_csv(), f"imu-{sup}")
                assert r.status_code == 201, r.text
                ids.append(r.json())
        with httpx.Client(base_url=srv.url, timeout=60.0) as c:
            jobs = [wait_job(c, x["job_id"], timeout=120) for x in ids]
            assert [(j["status"], j["attempts"]) for j in jobs] == [("succeeded", 1)] * 3, jobs
            # every process serves every result (one database, one data directory)
            for sup in (False, True):
                with closing(client_of(srv, sup)) as c2:
                    for x in ids:
                        assert c2.get(f"/recordings/{x['id']}/analysis").status_code == 200
        # the jobs ran under the supervisor only: only it has a forkserver
        others = [p for p in seen if p != supervisor]
        assert all(not worker_pids(p) for p in others)
        forks = [p for p in descendants(srv.proc.pid)
                 if b"forkserver" in Path(f"/proc/{p}/cmdline").read_bytes()]
        assert forks and all(_procs()[p][0] == supervisor for p in forks), forks
        assert "Traceback" not in srv.log.read_text()


def test_killed_supervisor_is_replaced_and_its_job_rerun(tmp_path: Path) -> None:
    with running_server(tmp_path / "data", env=ENV) as srv:
        seen = wait_processes(srv, 2)
        [supervisor] = [p for p, s in seen.items() if s]
        # sent to the process that does not run jobs; run by the supervisor
        with closing(client_of(srv, False)) as c:
            ids = upload_csv(c, EXAMPLE, "example").json()  # ~2.5 s of analysis
            wait_running(c, ids["job_id"], timeout=60)
        [worker] = worker_pids(supervisor)
        os.kill(supervisor, signal.SIGKILL)
        deadline = time.monotonic() + 10.0
        while alive(worker):  # the supervisor's worker ends with it
            assert time.monotonic() < deadline, "the job's worker outlived its supervisor"
            time.sleep(0.05)
        # the other process takes over; uvicorn starts a new one in place of the dead one
        after = wait_processes(srv, 2, without=supervisor)
        assert supervisor not in after
        with httpx.Client(base_url=srv.url, timeout=60.0) as c:
            job = wait_job(c, ids["job_id"], timeout=120)
            assert job["status"] == "succeeded" and job["attempts"] == 2, job
            assert c.get(f"/recordings/{ids['id']}/analysis").status_code == 200
        assert "took over the job executor" in srv.log.read_text()
        assert srv.proc.poll() is None


def test_killed_serve_leaves_no_process(tmp_path: Path) -> None:
    with running_server(tmp_path / "data", env=ENV) as srv:
        wait_processes(srv, 2)
        with httpx.Client(base_url=srv.url, timeout=60.0) as c:
            ids = upload_csv(c, EXAMPLE, "example").json()
            wait_running(c, ids["job_id"], timeout=60)
        tree = descendants(srv.proc.pid)
        assert len(tree) >= 4, tree  # 2 server processes, forkserver, the job's worker
        srv.kill()
        deadline = time.monotonic() + 15.0
        while any(alive(p) for p in tree):
            assert time.monotonic() < deadline, \
                f"processes outlived imunoise serve: {[p for p in tree if alive(p)]}"
            time.sleep(0.05)
