"""A real imunoise server for the tests: ``imunoise serve`` in a subprocess on a free port."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx

__all__ = ["Server", "free_port", "restart", "running_server", "stop", "wait_job"]


def free_port() -> int:
    """A free TCP port on the loopback interface."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Server:
    """A running server: its URL, process and data directory."""

    url: str
    proc: subprocess.Popen[bytes]
    data_dir: Path
    log: Path

    def client(self, **kw: object) -> httpx.Client:
        """An httpx client for this server."""
        return httpx.Client(base_url=self.url, timeout=60.0, **kw)  # type: ignore[arg-type]

    def kill(self) -> None:
        """SIGKILL the server process (and only it)."""
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=30)


def _start(data_dir: Path, port: int, env: Mapping[str, str] | None, args: list[str],
           log: Path) -> Server:
    # one server process unless a test asks for more: the process-tree, RSS and kill tests
    # watch that process (tests/integration/test_service_processes.py runs several)
    full_env = {**os.environ, "IMUNOISE_PROCESSES": "1", **(env or {})}
    cmd = [sys.executable, "-m", "imunoise", "serve", "--host", "127.0.0.1", "--port",
           str(port), "--data-dir", str(data_dir), *args]
    fh = open(log, "ab")  # kept open for the process lifetime
    proc = subprocess.Popen(cmd, env=full_env, stdout=fh, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"server exited with {proc.returncode}: {log.read_text()}")
        try:
            if httpx.get(url + "/health", timeout=1.0).status_code == 200:
                return Server(url, proc, data_dir, log)
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    proc.kill()
    raise RuntimeError(f"server did not come up: {log.read_text()}")


@contextmanager
def running_server(data_dir: Path, env: Mapping[str, str] | None = None,
                   args: list[str] | None = None, port: int | None = None) -> Iterator[Server]:
    """Start a server, yield it, always stop it (SIGTERM, then SIGKILL)."""
    data_dir.mkdir(parents=True, exist_ok=True)
    server = _start(data_dir, port or free_port(), env, args or [], data_dir / "server.log")
    try:
        yield server
    finally:
        stop(server)


def stop(server: Server) -> None:
    """Stop a server process if it still runs (SIGTERM, then SIGKILL after 15 s)."""
    if server.proc.poll() is None:
        server.proc.terminate()
        try:
            server.proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            server.proc.kill()
            server.proc.wait()


def restart(server: Server, env: Mapping[str, str] | None = None,
            args: list[str] | None = None) -> Server:
    """Start a new server process on the same port and data directory."""
    port = int(server.url.rsplit(":", 1)[1])
    return _start(server.data_dir, port, env, args or [], server.log)


def wait_job(client: httpx.Client, job_id: str, timeout: float = 120.0) -> dict[str, object]:
    """Poll ``GET /jobs/{id}`` until the job has finished; returns its last state."""
    deadline = time.monotonic() + timeout
    while True:
        r = client.get(f"/jobs/{job_id}")
        r.raise_for_status()
        job: dict[str, object] = r.json()
        if job["status"] in ("succeeded", "failed"):
            return job
        if time.monotonic() > deadline:
            raise TimeoutError(f"job {job_id} still {job['status']} after {timeout} s")
        time.sleep(0.2)
