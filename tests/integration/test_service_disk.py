"""A full disk is an ordinary failure (issue 12): the real server on a small filesystem.

``imunoise serve`` runs with its data directory on a small filesystem (a tmpfs, else a
loop-mounted ext4 image; skipped only when the machine can mount neither), which a filler
file then fills:

* an upload answers 507 JSON and leaves no temporary file;
* a job whose results do not fit fails with "no space left on the device" and leaves no
  partial result file;
* ``DELETE /recordings/{id}`` answers 204 and frees the space; a new upload then succeeds;
* ``/health`` and the existing results keep answering 200 throughout.

The in-process tests below check the same logic without a mount (injected ``ENOSPC`` and
"database or disk is full" errors).
"""

from __future__ import annotations

import errno
import os
import sqlite3
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from imunoise import recording
from imunoise.service import jobs as jobs_mod
from imunoise.service import worker
from imunoise.service.routes import recordings as rec_routes
from imunoise.service.store import DiskFullError, Store, is_disk_full
from tests.service_helpers import Server, _start, free_port, stop, wait_job

HEADER = "t [s],gyro_x [deg/s],gyro_y [deg/s],gyro_z [deg/s]\n"


def csv(n: int, seed: int = 0) -> str:
    """A valid static recording of ``n`` rows at 100 Hz."""
    rng = np.random.default_rng(seed)
    g = rng.normal(0.0, 0.01, size=(n, 3))
    return HEADER + "".join(f"{i * 0.01:.2f},{a:.6f},{b:.6f},{c:.6f}\n"
                            for i, (a, b, c) in enumerate(g))


def free_bytes(path: Path) -> int:
    """Bytes available to us on the filesystem of ``path``."""
    st = os.statvfs(path)
    return st.f_bavail * st.f_frsize


def fill(path: Path, leave: int) -> None:
    """Write filler file ``path`` so that about ``leave`` bytes stay free."""
    size = max(0, free_bytes(path.parent) - leave)
    with open(path, "ab") as fh:
        chunk = b"\0" * (1 << 20)
        while size > 0:
            try:
                fh.write(chunk[:size])
                fh.flush()
            except OSError:
                break
            size -= min(size, len(chunk))


def leftovers(data: Path) -> list[str]:
    """Temporary or partial files anywhere under the data directory."""
    rel = [p.relative_to(data) for p in data.rglob("*") if p.is_file()]
    return sorted(str(p) for p in rel if p.suffix in (".tmp", ".part") or p.parts[0] == "tmp")


def _run(*cmd: str) -> str | None:
    """Run a command; None on success, else why it failed."""
    r = subprocess.run(cmd, capture_output=True, text=True)
    return None if r.returncode == 0 else f"{' '.join(cmd)}: {(r.stderr or r.stdout).strip()}"


@pytest.fixture(scope="module")
def disk(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A mounted filesystem of 24 MiB (tmpfs, else loop ext4); unmounted at the end."""
    base = tmp_path_factory.mktemp("disk")
    mnt = base / "mnt"
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip(f"cannot mount a small filesystem: not root (uid {os.geteuid()})")
    why = _run("mount", "-t", "tmpfs", "-o", "size=24m", "tmpfs", str(mnt))
    if why is not None:
        img = base / "disk.img"
        why2 = (_run("truncate", "-s", "32M", str(img))
                or _run("mkfs.ext4", "-q", "-m", "0", str(img))
                or _run("mount", "-o", "loop", str(img), str(mnt)))
        if why2 is not None:
            pytest.skip(f"cannot mount a small filesystem: {why}; {why2}")
    try:
        yield mnt
    finally:
        if _run("umount", str(mnt)) is not None:
            _run("umount", "-l", str(mnt))


@pytest.fixture(scope="module")
def srv(disk: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """The server, its data directory on the small filesystem, its log outside it."""
    data = disk / "data"
    data.mkdir()
    log = tmp_path_factory.mktemp("disk-log") / "server.log"
    server = _start(data, free_port(), {"IMUNOISE_WORKERS": "1"}, [], log)
    try:
        yield server
    finally:
        stop(server)


def check_log(srv: Server) -> None:
    """No traceback of an unhandled request error in the server log."""
    text = srv.log.read_text(errors="replace")
    for bad in ("Exception in ASGI", "Internal Server Error", " 500 "):
        assert bad not in text, text[-4000:]


def test_full_disk(srv: Server, disk: Path) -> None:
    data = srv.data_dir
    c = srv.client()
    statuses: dict[str, Any] = {}
    # a first recording is analysed while there is room: its results are served throughout
    r = c.post("/recordings", files={"file": ("a.csv", csv(500), "text/csv")})
    assert r.status_code == 201, r.text
    a = r.json()
    assert wait_job(c, a["job_id"], timeout=300)["status"] == "succeeded"
    result_size = sum(p.stat().st_size for p in (data / "results" / a["id"]).iterdir())
    assert result_size > 1 << 20  # the report is large: it cannot fit in what is left below

    # room for an upload, not for its results: the job fails with a reason
    fill(disk / "filler1", leave=600 * 1024)
    r = c.post("/recordings", files={"file": ("b.csv", csv(300, 1), "text/csv")})
    statuses["upload with room for it only"] = r.status_code
    assert r.status_code == 201, r.text
    b = r.json()
    job = wait_job(c, b["job_id"], timeout=300)
    statuses["job whose results do not fit"] = (job["status"], job["error"])
    assert job["status"] == "failed", job
    assert "no space left on the device" in str(job["error"])
    assert "report" in str(job["error"]) or "analysis" in str(job["error"])
    assert str(disk) not in str(job["error"])  # no server path
    rdir = data / "results" / b["id"]
    assert not rdir.exists() or not any(rdir.iterdir()), list(rdir.iterdir())
    assert leftovers(data) == []

    # the disk is full: uploads answer 507 JSON and leave nothing behind
    fill(disk / "filler2", leave=4 * 1024)
    before = {p.name for sub in ("uploads", "recordings") for p in (data / sub).iterdir()}
    for kw in ({"files": {"file": ("c.csv", csv(2000, 2), "text/csv")}},
               {"content": csv(2000, 3).encode(), "headers": {"content-type": "text/csv"}}):
        r = c.post("/recordings", **kw)
        statuses.setdefault("upload on a full disk", []).append(r.status_code)
        assert r.status_code == 507, r.text
        assert r.headers["content-type"].startswith("application/json")
        assert "no space left on the server's disk" in r.json()["detail"]
        assert leftovers(data) == []
        after = {p.name for sub in ("uploads", "recordings") for p in (data / sub).iterdir()}
        assert after == before
    # ... while the service keeps serving what it has
    assert c.get("/health").status_code == 200
    assert c.get(f"/recordings/{a['id']}/analysis").status_code == 200
    assert c.get(f"/recordings/{a['id']}/report").status_code == 200
    assert c.get(f"/jobs/{b['job_id']}").json()["status"] == "failed"
    assert c.get("/recordings").status_code == 200

    # deleting frees the space, on the full disk
    free0 = free_bytes(disk)
    r = c.delete(f"/recordings/{a['id']}")
    statuses["delete on a full disk"] = r.status_code
    assert r.status_code == 204, r.text
    assert free_bytes(disk) - free0 >= result_size // 2
    assert c.get(f"/recordings/{a['id']}").status_code == 404
    assert not (data / "results" / a["id"]).exists()
    r = c.delete(f"/recordings/{b['id']}")
    assert r.status_code == 204, r.text
    assert c.get("/health").status_code == 200

    # with the space freed, a new upload is stored and analysed
    (disk / "filler1").unlink()
    (disk / "filler2").unlink()
    r = c.post("/recordings", files={"file": ("d.csv", csv(500, 4), "text/csv")})
    statuses["upload after freeing"] = r.status_code
    assert r.status_code == 201, r.text
    assert wait_job(c, r.json()["job_id"], timeout=300)["status"] == "succeeded"
    assert leftovers(data) == []
    assert c.get("/health").status_code == 200
    c.close()
    check_log(srv)
    print("statuses measured:", statuses)


# -- without a mount: injected faults ----------------------------------------------------------

def _enospc_on(name: str) -> Any:
    real = worker._write_file

    def write(path: Path, data: bytes) -> None:
        if path.name.startswith(f".{name}."):
            with open(path, "wb") as fh:  # a partial file, as a real full disk leaves it
                fh.write(data[: len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, data)
    return write


FILES = {"analysis.json": b"{}", "report.html": b"<html>" + b"x" * 5000, "kalibr.yaml": b"a: 1"}


@pytest.mark.parametrize("name", ["analysis.json", "report.html", "kalibr.yaml"])
def test_write_results_all_or_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                      name: str) -> None:
    store = Store(tmp_path)
    monkeypatch.setattr(worker, "_write_file", _enospc_on(name))
    with pytest.raises(worker.ResultWriteError) as info:
        worker.write_results(store, "r" * 32, FILES)
    msg = str(info.value)
    assert "no space left on the device" in msg and name in msg, msg
    assert str(tmp_path) not in msg
    rdir = store.result_dir("r" * 32)
    assert not rdir.exists() or not any(rdir.iterdir())


def test_write_results_keeps_earlier_results_on_failure(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    store = Store(tmp_path)
    worker.write_results(store, "r" * 32, FILES)
    monkeypatch.setattr(worker, "_write_file", _enospc_on("report.html"))
    with pytest.raises(worker.ResultWriteError):
        worker.write_results(store, "r" * 32, {k: v + b"new" for k, v in FILES.items()})
    rdir = store.result_dir("r" * 32)
    assert sorted(p.name for p in rdir.iterdir()) == sorted(FILES)  # no temporaries
    assert (rdir / "analysis.json").read_bytes() == FILES["analysis.json"]  # not half-new


def _queued_job(store: Store) -> tuple[str, str]:
    noise = np.random.default_rng(0).normal(0.0, 1e-3, size=(200, 3))
    rec = recording.from_array(noise, 100.0, names=["x", "y", "z"],
                               kinds=["gyro"] * 3, units=["rad/s"] * 3)
    rec_id, job_id = "a" * 32, "b" * 32
    worker.save_validated(rec, store.data_path(rec_id))
    store.add_recording(rec_id, "r", str(store.upload_path(rec_id, ".csv")), {}, {}, job_id)
    return rec_id, job_id


def _full_sometimes(store: Store, monkeypatch: pytest.MonkeyPatch, fails: int) -> list[int]:
    """Make the store's next ``fails`` transactions raise "database or disk is full"."""
    calls = [0]
    real = Store.connect

    def connect(self: Store) -> Any:
        calls[0] += 1
        if calls[0] <= fails:
            raise sqlite3.OperationalError("database or disk is full")
        return real(self)
    monkeypatch.setattr(Store, "connect", connect)
    return calls


def test_job_fails_with_reason_even_if_the_database_write_fails_first(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    store = Store(tmp_path)
    rec_id, job_id = _queued_job(store)
    monkeypatch.setattr(worker, "analyze_files", lambda rec, progress=None: dict(FILES))
    monkeypatch.setattr(worker, "_write_file", _enospc_on("report.html"))
    real_finish = Store.finish_job

    def finish(self: Store, *a: Any, **kw: Any) -> bool:
        _full_sometimes(self, monkeypatch, 2)  # its first two attempts fail
        return real_finish(self, *a, **kw)
    monkeypatch.setattr(Store, "finish_job", finish)
    assert worker.run_job(str(tmp_path), job_id, rec_id) == "failed"
    monkeypatch.undo()
    job = store.get_job(job_id)
    assert job is not None and job["status"] == "failed", job
    assert "no space left on the device" in job["error"] and "report.html" in job["error"]
    assert not store.result_dir(rec_id).exists()
    assert leftovers(tmp_path) == []


def test_worker_exits_no_space_when_nothing_can_be_recorded(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    store = Store(tmp_path)
    rec_id, job_id = _queued_job(store)
    monkeypatch.setattr(worker, "analyze_files", lambda rec, progress=None: dict(FILES))
    monkeypatch.setattr(worker, "_write_file", _enospc_on("analysis.json"))
    monkeypatch.setattr(worker, "_exit_with", lambda pid: None)
    real_finish = Store.finish_job

    def finish(self: Store, *a: Any, **kw: Any) -> bool:
        _full_sometimes(self, monkeypatch, 100)
        return real_finish(self, *a, **kw)
    monkeypatch.setattr(Store, "finish_job", finish)
    with pytest.raises(SystemExit) as info:
        worker.local_job(str(tmp_path), job_id, rec_id, os.getpid())
    assert info.value.code == worker.EXIT_NO_SPACE
    assert "no space left" in jobs_mod._describe_exit(worker.EXIT_NO_SPACE)


def test_supervisor_retries_an_unrecorded_failure(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    store = Store(tmp_path)
    _, job_id = _queued_job(store)
    store.start_job(job_id)
    failures = jobs_mod._Failures(store, every_s=0.0)
    calls = _full_sometimes(store, monkeypatch, 4 * 2)  # two full rounds of 4 attempts fail
    failures.fail(job_id, "no space left on the device: x")
    assert failures.get(job_id) == "no space left on the device: x"
    assert store.get_job(job_id)["status"] == "running"  # type: ignore[index]
    failures.retry()  # still full
    assert failures.get(job_id) is not None
    failures.retry()  # room again
    assert failures.get(job_id) is None and calls[0] > 8
    job = store.get_job(job_id)
    assert job is not None and job["status"] == "failed" and "no space" in job["error"]


def test_disk_full_detection() -> None:
    assert is_disk_full(OSError(errno.ENOSPC, "x"))
    assert is_disk_full(OSError(errno.EDQUOT, "x"))
    assert is_disk_full(sqlite3.OperationalError("database or disk is full"))
    assert not is_disk_full(OSError(errno.EACCES, "x"))
    assert not is_disk_full(sqlite3.OperationalError("database is locked"))
    assert str(DiskFullError("no space left on the device: y")) == \
        "no space left on the device: y"


@pytest.fixture()
def app_client(tmp_path: Path) -> Iterator[httpx.Client]:
    from fastapi.testclient import TestClient

    from imunoise.service.app import create_app
    from imunoise.service.settings import Settings

    app = create_app(Settings(data_dir=tmp_path / "data", workers=1))
    with TestClient(app) as client:
        yield client


def _enospc(*a: Any, **kw: Any) -> None:
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "/secret/path")


@pytest.mark.parametrize("where", ["save_validated", "add_recording", "receive"])
def test_upload_507_in_process(app_client: httpx.Client, tmp_path: Path,
                               monkeypatch: pytest.MonkeyPatch, where: str) -> None:
    if where == "save_validated":
        monkeypatch.setattr(rec_routes, "save_validated", _enospc)
    elif where == "add_recording":
        def full(*a: Any, **kw: Any) -> None:
            raise sqlite3.OperationalError("database or disk is full")
        monkeypatch.setattr(Store, "add_recording", full)
    else:
        monkeypatch.setattr(rec_routes.shutil, "copyfileobj", _enospc)
    r = app_client.post("/recordings", files={"file": ("a.csv", csv(200), "text/csv")})
    assert r.status_code == 507, r.text
    assert "no space left on the server's disk" in r.json()["detail"]
    assert "/secret" not in r.text
    data = tmp_path / "data"
    for sub in ("tmp", "uploads", "recordings", "results"):
        assert list((data / sub).iterdir()) == [], sub
    assert app_client.get("/health").status_code == 200


def test_delete_507_in_process(app_client: httpx.Client, tmp_path: Path,
                               monkeypatch: pytest.MonkeyPatch) -> None:
    store = Store(tmp_path / "data")
    rec_id, job_id = _queued_job(store)
    store.finish_job(job_id, "failed", "x")
    calls = _full_sometimes(store, monkeypatch, 100)
    r = app_client.delete(f"/recordings/{rec_id}")
    assert r.status_code == 507, r.text
    assert "retry the delete" in r.json()["detail"]
    assert not store.data_path(rec_id).exists()  # the files went first
    assert calls[0] >= 4
    monkeypatch.undo()
    time.sleep(0.01)
    assert app_client.delete(f"/recordings/{rec_id}").status_code == 204
    assert app_client.get(f"/recordings/{rec_id}").status_code == 404
