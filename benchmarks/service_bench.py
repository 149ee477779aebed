"""End-to-end speed of the web service against a real server (``imunoise serve`` subprocess).

    python benchmarks/service_bench.py [--hours 1] [--rate 200] [--clients 50]
                                       [--requests 2000] [--workers 2] [--processes 1,2]
                                       [--client all|httpx|lean] [--client-processes 5]
                                       [--keep DIR] [--health-uploads 20] [--health-rows 20000]

1. Writes a static 6-channel recording (white + random walk, ``--hours`` at ``--rate`` Hz; 1 h at
   200 Hz is 720 000 rows, ~65 MB of CSV) with the header ``t [s],gyro_x [rad/s],..``.
2. Starts the server on a free port with a temporary data directory (``IMUNOISE_PROCESSES`` =
   the first of ``--processes``), uploads the file (raw ``text/csv`` body) and polls the job
   until it has succeeded: the end-to-end time, split into the upload (transfer + parse +
   validation + storage, until 201), the wait for a worker, the job itself (load + Allan + fits
   + report, from the job's own timestamps) and the polling slack.
3. For each count of ``--processes`` (a server started on the same data directory each time):
   ``--clients`` concurrent keep-alive clients send ``--requests`` ``GET /recordings/{id}`` in
   total, then as many ``GET /recordings/{id}/analysis``; prints p50 / p95 / p99 latency, the
   throughput and the server's CPU time per request (all its processes). Three load
   generators: (a) httpx, one client per thread, 50 threads in this process — a realistic
   client, but on a small machine the interpreter lock makes it the bottleneck; (b) the same
   httpx clients spread over ``--client-processes`` processes, as 50 real clients would be;
   (c) a lean client (asyncio streams, one keep-alive connection per client, minimal
   HTTP/1.1) that costs the machine little, so its figures are the server's own.
4. ``GET /health`` latency while ``--health-uploads`` clients upload a small recording
   (``--health-rows`` rows, 100 Hz, 6 channels) at once and their analyses run: one prober
   every 50 ms, p50 / p95 / max split into the upload phase (until every 201) and the analysis
   phase (until every job has finished), with the most active jobs it saw. (The integration
   test ``test_concurrent_uploads_all_succeed_while_health_answers`` checks that /health
   answers 200 meanwhile; how fast is measured here, not asserted there.)

Targets (issue 4 §3, issue 12 §4): upload + analysis <= 10 s end to end; p95 <= 50 ms for both
GETs under 50 concurrent clients. Exits 0 either way (a benchmark reports; it does not fail).
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HEADER = ("t [s],gyro_x [rad/s],gyro_y [rad/s],gyro_z [rad/s],accel_x [m/s^2],"
          "accel_y [m/s^2],accel_z [m/s^2]")
TARGET_E2E_S = 10.0
TARGET_P95_MS = 50.0


def write_csv(path: Path, hours: float, rate: float, seed: int = 1) -> int:
    """Write the recording in chunks; returns the number of rows."""
    n = round(hours * 3600.0 * rate)
    rng = np.random.default_rng(seed)
    chunk = 200_000
    walk = np.zeros(6)
    white = np.array([1e-3] * 3 + [1e-2] * 3)  # rad/s, m/s²
    steps = np.array([2e-6] * 3 + [2e-5] * 3)
    offset = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 9.81])
    fmt = ",".join(["%.3f"] + ["%.7e"] * 6)
    with open(path, "w", encoding="ascii") as fh:
        fh.write(HEADER + "\n")
        for a in range(0, n, chunk):
            b = min(n, a + chunk)
            rw = walk + np.cumsum(steps * rng.standard_normal((b - a, 6)), axis=0)
            walk = rw[-1]
            block = np.column_stack([np.arange(a, b) / rate,
                                     offset + white * rng.standard_normal((b - a, 6)) + rw])
            np.savetxt(fh, block, fmt=fmt)
    return n


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_server(data_dir: Path, workers: int,
                 processes: int = 1) -> tuple[subprocess.Popen[bytes], str]:
    """``imunoise serve`` with ``processes`` server processes; returns once every one of them
    answers ``/health`` (each reports its pid)."""
    port = free_port()
    env = {**os.environ, "IMUNOISE_WORKERS": str(workers), "IMUNOISE_MAX_UPLOAD_MB": "4096",
           "IMUNOISE_PROCESSES": str(processes)}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(
        os.pathsep)
    log = open(data_dir / "server.log", "ab")  # open as long as the server runs
    proc = subprocess.Popen([sys.executable, "-m", "imunoise", "serve", "--host", "127.0.0.1",
                             "--port", str(port), "--data-dir", str(data_dir)],
                            env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 90.0
    pids: set[int] = set()
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"server exited: {(data_dir / 'server.log').read_text()}")
        try:  # a new connection each time: the kernel spreads them over the processes
            r = httpx.get(url + "/health", timeout=1.0)
            if r.status_code == 200:
                pids.add(int(r.json()["pid"]))
                if len(pids) >= processes:
                    return proc, url
        except httpx.HTTPError:
            pass
        time.sleep(0.05)
    proc.kill()
    raise SystemExit("server did not come up")


def end_to_end(url: str, csv: Path) -> dict[str, float]:
    """Upload, poll until done; returns the timings (s)."""
    with httpx.Client(base_url=url, timeout=600.0) as c:
        t0 = time.perf_counter()
        wall0 = time.time()
        with open(csv, "rb") as fh:
            r = c.post("/recordings", content=fh, headers={"content-type": "text/csv"},
                       params={"name": csv.name})
        t_up = time.perf_counter() - t0
        if r.status_code != 201:
            raise SystemExit(f"upload failed: {r.status_code} {r.text}")
        ids = r.json()
        while True:
            job = c.get(f"/jobs/{ids['job_id']}").json()
            if job["status"] in ("succeeded", "failed"):
                break
            time.sleep(0.02)
        total = time.perf_counter() - t0
        if job["status"] != "succeeded":
            raise SystemExit(f"job failed: {job['error']}")
        return {"rec_id": ids["id"], "upload": t_up, "total": total,
                "wait": job["started"] - (wall0 + t_up), "run": job["finished"] - job["started"],
                "slack": total - (job["finished"] - wall0)}


def hammer(url: str, path: str, clients: int, total: int,
           start: object = None) -> tuple[list[float], float, int]:
    """``total`` GETs of ``path`` from ``clients`` threads; (latencies s, wall s, errors).
    ``start``: a barrier shared with other client processes, passed once all are connected."""
    per = [total // clients + (1 if i < total % clients else 0) for i in range(clients)]
    lat: list[list[float]] = [[] for _ in range(clients)]
    errors = [0] * clients
    ready, go = threading.Barrier(clients + 1), threading.Barrier(clients + 1)

    def run(i: int) -> None:
        with httpx.Client(base_url=url, timeout=30.0) as c:
            c.get(path)  # connect outside the measurement
            ready.wait()
            go.wait()
            for _ in range(per[i]):
                t = time.perf_counter()
                r = c.get(path)
                lat[i].append(time.perf_counter() - t)
                if r.status_code != 200:
                    errors[i] += 1

    threads = [threading.Thread(target=run, args=(i,)) for i in range(clients)]
    for t in threads:
        t.start()
    ready.wait()
    if start is not None:
        start.wait()  # type: ignore[attr-defined]
    go.wait()
    t0 = time.perf_counter()
    for t in threads:
        t.join()
    return [x for li in lat for x in li], time.perf_counter() - t0, sum(errors)


def _hammer_part(url: str, path: str, clients: int, total: int, barrier: object,
                 out: object) -> None:
    """One client process of :func:`hammer_procs` (threads, as :func:`hammer`)."""
    lat, _, errors = hammer(url, path, clients, total, barrier)
    out.put((lat, errors))  # type: ignore[attr-defined]


def hammer_procs(url: str, path: str, clients: int, total: int,
                 procs: int) -> tuple[list[float], float, int]:
    """As :func:`hammer`, the ``clients`` spread over ``procs`` client processes (threads in
    each): 50 real clients are separate programs, not threads behind one interpreter lock."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    procs = max(1, min(procs, clients))
    n_cl = [clients // procs + (1 if i < clients % procs else 0) for i in range(procs)]
    n_rq = [total * c // clients for c in n_cl]
    n_rq[0] += total - sum(n_rq)
    barrier = ctx.Barrier(procs + 1)
    out = ctx.Queue()
    workers = [ctx.Process(target=_hammer_part, args=(url, path, c, r, barrier, out))
               for c, r in zip(n_cl, n_rq, strict=True)]
    for w in workers:
        w.start()
    barrier.wait()
    t0 = time.perf_counter()
    parts = [out.get() for _ in workers]
    wall = time.perf_counter() - t0
    for w in workers:
        w.join()
    return [x for lat, _ in parts for x in lat], wall, sum(e for _, e in parts)


async def _lean(host: str, port: int, path: str, clients: int,
                total: int) -> tuple[list[float], float, int]:
    import asyncio

    per = [total // clients + (1 if i < total % clients else 0) for i in range(clients)]
    lat: list[float] = []
    errors = 0
    request = f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\n\r\n".encode()
    conns = [await asyncio.open_connection(host, port) for _ in range(clients)]

    async def one(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> bool:
        writer.write(request)
        head = await reader.readuntil(b"\r\n\r\n")
        length = 0
        for line in head.split(b"\r\n")[1:]:
            name, _, value = line.partition(b":")
            if name.strip().lower() == b"content-length":
                length = int(value)
        await reader.readexactly(length)
        return head.startswith(b"HTTP/1.1 200")

    async def run(i: int) -> None:
        nonlocal errors
        reader, writer = conns[i]
        await one(reader, writer)  # warm
        for _ in range(per[i]):
            t = time.perf_counter()
            ok = await one(reader, writer)
            lat.append(time.perf_counter() - t)
            errors += not ok

    t0 = time.perf_counter()
    await asyncio.gather(*(run(i) for i in range(clients)))
    wall = time.perf_counter() - t0
    for _, writer in conns:
        writer.close()
    return lat, wall, errors


def hammer_lean(url: str, path: str, clients: int, total: int) -> tuple[list[float], float, int]:
    """As :func:`hammer`, with the lean asyncio client."""
    import asyncio

    host, port = url.split("//", 1)[1].rsplit(":", 1)
    return asyncio.run(_lean(host, int(port), path, clients, total))


def small_csv(rows: int, seed: int = 3) -> bytes:
    """A small 6-channel static recording (white + random walk) at 100 Hz, as CSV bytes."""
    rng = np.random.default_rng(seed)
    cols = [1e-3 * rng.standard_normal(rows) + w * np.cumsum(rng.standard_normal(rows))
            for w in (1e-5, 1e-4, 3e-4, 1e-5, 1e-4, 3e-4)]
    data = np.column_stack([np.arange(rows) / 100.0, *cols[:3], *(10.0 * c for c in cols[3:])])
    lines = [HEADER] + [",".join(f"{v:.9g}" for v in row) for row in data]
    return ("\n".join(lines) + "\n").encode("ascii")


def health_during_uploads(url: str, uploads: int, rows: int) -> dict[str, object]:
    """``GET /health`` probed every 50 ms while ``uploads`` clients upload at once and their
    analyses run; returns the latencies (s) per phase, the failures and the most active jobs."""
    body = small_csv(rows)
    phase = ["upload"]
    probes: list[tuple[str, float, int, int]] = []  # (phase, latency s, status, active jobs)
    done = threading.Event()

    def probe() -> None:
        with httpx.Client(base_url=url, timeout=30.0) as c:
            c.get("/health")  # connect outside the measurement
            while not done.is_set():
                t = time.perf_counter()
                try:
                    r = c.get("/health")
                    status = r.status_code
                    active = int(r.json().get("active_jobs", -1)) if status == 200 else -1
                except httpx.HTTPError:
                    status, active = -1, -1
                probes.append((phase[0], time.perf_counter() - t, status, active))
                time.sleep(0.05)

    results: list[httpx.Response | None] = [None] * uploads

    def upload(i: int) -> None:
        with httpx.Client(base_url=url, timeout=600.0) as c:
            results[i] = c.post("/recordings", files={"file": (f"h{i}.csv", body, "text/csv")},
                                data={"name": f"health-{i}"})

    prober = threading.Thread(target=probe)
    prober.start()
    try:
        threads = [threading.Thread(target=upload, args=(i,)) for i in range(uploads)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        phase[0] = "analysis"
        jobs = [r.json()["job_id"] for r in results if r is not None and r.status_code == 201]
        with httpx.Client(base_url=url, timeout=60.0) as c:
            pending = set(jobs)
            while pending:
                pending = {j for j in pending
                           if c.get(f"/jobs/{j}").json()["status"] not in ("succeeded", "failed")}
                time.sleep(0.1)
    finally:
        done.set()
        prober.join()
    return {"probes": probes, "created": len(jobs), "uploads": uploads}


def print_health(h: dict[str, object]) -> None:
    probes = h["probes"]
    assert isinstance(probes, list)
    print(f"GET /health during {h['uploads']} concurrent uploads ({h['created']} created) and "
          "their analyses:")
    for name in ("upload", "analysis"):
        lat = [dt for ph, dt, _, _ in probes if ph == name]
        bad = sum(1 for ph, _, st, _ in probes if ph == name and st != 200)
        active = max((a for ph, _, _, a in probes if ph == name), default=-1)
        if not lat:
            print(f"  {name} phase: no probe")
            continue
        p50, p95 = (1e3 * pct(lat, q) for q in (50, 95))
        print(f"  {name} phase: {len(lat)} probes, p50 {p50:.1f} ms, p95 {p95:.1f} ms, max "
              f"{1e3 * max(lat):.1f} ms; {bad} not 200; up to {active} active jobs")


def _stat(pid: int) -> list[str]:
    with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
        return fh.read().rsplit(")", 1)[1].split()


def cpu_seconds(pid: int) -> dict[int, float]:
    """User + system CPU time of a process and of each of its living descendants (the server
    processes of ``--processes N``), s, by pid."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                children.setdefault(int(_stat(int(entry))[1]), []).append(int(entry))
            except (OSError, IndexError, ValueError):
                continue
    out: dict[int, float] = {}
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            f = _stat(p)
        except OSError:
            continue
        out[p] = (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")
        todo.extend(children.get(p, []))
    return out


def client_cpu() -> float:
    """CPU seconds of this process (all threads) and of its reaped children (the client
    processes of :func:`hammer_procs`; the server, not reaped yet, is not counted)."""
    t = os.times()
    return time.process_time() + t.children_user + t.children_system


def cpu_used(before: dict[int, float], after: dict[int, float]) -> float:
    """CPU seconds spent between two :func:`cpu_seconds` snapshots by the processes in both."""
    return sum(after[p] - before[p] for p in before.keys() & after.keys())


def pct(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q))


def latency(url: str, pid: int, rec_id: str, args: argparse.Namespace, processes: int) -> None:
    """Print the GET latency figures of both endpoints for each client kind."""
    procs = args.client_processes

    def spread(url: str, path: str, clients: int, total: int) -> tuple[list[float], float, int]:
        return hammer_procs(url, path, clients, total, procs)

    clients = [("httpx", hammer), (f"httpx in {procs} processes", spread),
               ("lean", hammer_lean)]
    for cname, fn in clients:
        if args.client not in (cname.split()[0], "all"):
            continue
        for label, path in (("GET /recordings/{id}", f"/recordings/{rec_id}"),
                            ("GET /recordings/{id}/analysis", f"/recordings/{rec_id}/analysis")):
            cpu0 = cpu_seconds(pid)
            own0 = client_cpu()
            lat, wall, errors = fn(url, path, args.clients, args.requests)
            cpu = cpu_used(cpu0, cpu_seconds(pid)) / len(lat)
            own = (client_cpu() - own0) / len(lat)
            p50, p95, p99 = (1e3 * pct(lat, q) for q in (50, 95, 99))
            ok = "OK" if p95 <= TARGET_P95_MS else "MISSED"
            print(f"{label} [{cname} client, {processes} server processes]: {len(lat)} "
                  f"requests, {args.clients} clients: p50 {p50:.1f} ms, p95 {p95:.1f} ms "
                  f"(target <= {TARGET_P95_MS:g} ms: {ok}), p99 {p99:.1f} ms, "
                  f"{len(lat) / wall:.0f} req/s; server CPU {1e6 * cpu:.0f} us/request "
                  f"({100 * cpu * len(lat) / wall:.0f} % of a core); client CPU "
                  f"{1e6 * own:.0f} us/request (with connecting); {errors} errors")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--hours", type=float, default=1.0)
    p.add_argument("--rate", type=float, default=200.0)
    p.add_argument("--clients", type=int, default=50)
    p.add_argument("--requests", type=int, default=2000, help="GETs per endpoint (total)")
    p.add_argument("--workers", type=int, default=2, help="IMUNOISE_WORKERS of the server")
    p.add_argument("--processes", default="1,2", metavar="N[,N..]",
                   help="server process counts to measure the latency with, one server each on "
                        "the same data directory (default 1,2); the first does the upload")
    p.add_argument("--client", choices=("httpx", "lean", "all"), default="all",
                   help="load generators of the latency part (default all: httpx threads in "
                        "one process, the same spread over --client-processes, lean)")
    p.add_argument("--client-processes", type=int, default=5,
                   help="client processes of the spread httpx load (default 5)")
    p.add_argument("--keep", metavar="DIR", help="keep the CSV and data directory here")
    p.add_argument("--health-uploads", type=int, default=20,
                   help="concurrent uploads during the /health probe (0: skip it)")
    p.add_argument("--health-rows", type=int, default=20_000,
                   help="rows of each of those uploads (100 Hz, 6 channels)")
    args = p.parse_args()

    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="imunoise-bench-"))
    tmp.mkdir(parents=True, exist_ok=True)
    csv = tmp / "static_1h.csv"
    t = time.perf_counter()
    n = write_csv(csv, args.hours, args.rate)
    print(f"recording: {n} rows x 6 channels at {args.rate:g} Hz, "
          f"{csv.stat().st_size / 1e6:.1f} MB CSV (written in {time.perf_counter() - t:.1f} s)")
    data_dir = tmp / "data"
    data_dir.mkdir(exist_ok=True)
    counts = [int(x) for x in args.processes.split(",")]
    rec_id = ""
    try:
        for k, processes in enumerate(counts):
            t = time.perf_counter()
            proc, url = start_server(data_dir, args.workers, processes)
            print(f"server: up in {time.perf_counter() - t:.1f} s at {url} ({processes} server "
                  f"processes, {args.workers} worker processes)")
            try:
                if k == 0:
                    e = end_to_end(url, csv)
                    rec_id = str(e["rec_id"])
                    ok = "OK" if e["total"] <= TARGET_E2E_S else "MISSED"
                    print(f"upload + analysis end to end: {e['total']:.2f} s (target <= "
                          f"{TARGET_E2E_S:g} s: {ok})")
                    print(f"  upload until 201 (transfer, parse, validate, store): "
                          f"{e['upload']:.2f} s")
                    print(f"  queue -> worker started: {e['wait']:.2f} s")
                    print(f"  job (load, Allan, fits, report): {e['run']:.2f} s")
                    print(f"  polling slack: {e['slack']:.2f} s")
                latency(url, proc.pid, rec_id, args, processes)
                if args.health_uploads > 0 and k == len(counts) - 1:
                    print_health(health_during_uploads(url, args.health_uploads,
                                                       args.health_rows))
            finally:
                proc.terminate()
                try:
                    proc.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    proc.kill()
    finally:
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
