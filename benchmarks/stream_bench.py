"""Benchmark: a recording larger than memory analysed with bounded memory (issue 14, item 5).

Writes a synthetic static recording — by default 24 h at 1 kHz of 6 channels (3 gyro in rad/s,
3 accel in m/s², white noise plus a random walk, gravity on z), float64, 86.4 million rows,
4.1 GB — as a ``.npy`` in chunks, then analyses it in a *subprocess* through
``recording.load(path, stream=True)`` and ``pipeline.analyze`` (streamed Allan family, OADEV on
the octave grid, and the chunk-accumulated Welch spectrum), and prints the wall time, the
progress, and the subprocess's peak resident memory (``getrusage(RUSAGE_CHILDREN).ru_maxrss``)
against the 1 GB bound. A smaller text (CSV, with a time column) recording is analysed the same
way (``--text-hours``; 0 skips it).

Usage::

    python benchmarks/stream_bench.py                 # 24 h x 1 kHz x 6 (needs ~13 GB disk)
    python benchmarks/stream_bench.py --hours 0.5     # a quick run
    python benchmarks/stream_bench.py --dir /big/tmp --keep

Disk: the .npy (48 bytes a row) plus the temporary phase files (8 bytes a row and channel,
one channel at a time removed after use: 48 bytes a row at the peak), in ``--dir``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

#: The memory bound of the issue, bytes.
BOUND_BYTES = 1 << 30
#: Rows written per chunk.
WRITE_ROWS = 1 << 20
NAMES = ("gx", "gy", "gz", "ax", "ay", "az")
KINDS = {"gx": "gyro", "gy": "gyro", "gz": "gyro", "ax": "accel", "ay": "accel", "az": "accel"}
#: White density N (unit/√Hz) and random-walk density K (unit/√s) of the gyro / accel channels.
GYRO_NK = (1e-4, 1e-6)
ACCEL_NK = (1e-3, 1e-5)
GRAVITY = 9.80665  # m/s^2, on the z accelerometer


def _blocks(n: int, rate: float, seed: int, rows: int = WRITE_ROWS):  # type: ignore[no-untyped-def]
    """Chunks (r, 6) of the synthetic samples, SI, white + random walk, in order."""
    rng = np.random.default_rng(seed)
    nk = np.array([GYRO_NK] * 3 + [ACCEL_NK] * 3)
    white = nk[:, 0] * np.sqrt(rate)  # per-sample sigma of white noise of density N
    step = nk[:, 1] / np.sqrt(rate)  # per-sample step of a random walk of density K
    offset = np.array([1e-3, -2e-3, 5e-4, 0.02, -0.01, GRAVITY])
    walk = np.zeros(6)
    for a in range(0, n, rows):
        r = min(rows, n - a)
        rw = walk + np.cumsum(rng.standard_normal((r, 6)) * step, axis=0)
        walk = rw[-1]
        yield offset + rw + rng.standard_normal((r, 6)) * white


def write_npy(path: Path, n: int, rate: float, seed: int) -> None:
    """A plain (n, 6) float64 .npy written chunk by chunk."""
    with open(path, "wb") as fh:
        np.lib.format.write_array_header_2_0(fh, {"descr": "<f8", "fortran_order": False,
                                                  "shape": (n, 6)})
        for b in _blocks(n, rate, seed):
            b.tofile(fh)


def write_csv(path: Path, n: int, rate: float, seed: int) -> None:
    """A CSV with a time column [s] and the six channels (units in the header)."""
    header = "t [s]," + ",".join(f"{nm} [{'rad/s' if KINDS[nm] == 'gyro' else 'm/s^2'}]"
                                 for nm in NAMES)
    with open(path, "w", encoding="ascii") as fh:
        fh.write(header + "\n")
        row = 0
        for b in _blocks(n, rate, seed, 1 << 18):
            t = (row + np.arange(b.shape[0])) / rate
            np.savetxt(fh, np.column_stack([t, b]), fmt=["%.6f"] + ["%.9e"] * 6,
                       delimiter=",")
            row += b.shape[0]


def child(path: str, kind: str, tmp: str, edf: str = "") -> None:
    """The analysis in the subprocess: prints progress on stderr, a JSON line on stdout."""
    import warnings

    from imunoise import pipeline, recording

    t0 = time.perf_counter()
    last = [-1.0]

    def progress(f: float) -> None:
        if f - last[0] >= 0.1 or f >= 1.0:
            last[0] = f
            print(f"  progress {100 * f:5.1f} %  ({time.perf_counter() - t0:7.1f} s)",
                  file=sys.stderr, flush=True)

    opts: dict[str, object] = {}
    if kind == "npy":
        opts = {"rate": 1000.0, "kinds": {f"c{j}": KINDS[nm] for j, nm in enumerate(NAMES)},
                "gyro_unit": "rad/s", "accel_unit": "m/s^2"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = recording.load(path, stream=True, spool_dir=tmp, **opts)  # type: ignore[call-overload]
    t_open = time.perf_counter() - t0
    an = pipeline.analyze(rec, progress=progress, tmp_dir=tmp, edf=edf or None)
    wall = time.perf_counter() - t0
    res = an.allan["oadev"]
    doc = {"n_samples": rec.n_samples, "open_s": t_open, "wall_s": wall,
           "oadev_tau1": res.deviation[0].tolist(),
           "N_fit": [c.five_term.N for c in an.channels],
           "spectrum_segment": an.spectrum.segment if an.spectrum is not None else None,
           "self_maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}
    rec.close()
    print(json.dumps(doc), flush=True)


def run_child(path: Path, kind: str, tmp: Path, edf: str = "") -> tuple[dict[str, object], int]:
    """Run :func:`child` in a fresh interpreter; (its JSON, its peak RSS in bytes).

    The peak is the child's own ``ru_maxrss`` from :func:`os.wait4` (the per-child figure of
    ``getrusage(RUSAGE_CHILDREN)``, which is a maximum over all children waited for)."""
    proc = subprocess.Popen([sys.executable, __file__, "--child", str(path), kind, str(tmp),
                             edf], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    out = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"the analysis subprocess failed (exit {proc.returncode})")
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    assert usage.ru_maxrss <= children
    return json.loads(out.strip().splitlines()[-1]), usage.ru_maxrss * 1024


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hours", type=float, default=24.0, help="length of the .npy case, h")
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate, Hz")
    ap.add_argument("--text-hours", type=float, default=0.25,
                    help="length of the CSV case, h (0: skip)")
    ap.add_argument("--dir", help="where the files go (default: a new dir under /work/tmp)")
    ap.add_argument("--keep", action="store_true", help="keep the generated files")
    ap.add_argument("--npy", help="analyse this (N, 6) float64 .npy (e.g. kept from an earlier "
                                  "run) instead of writing one; it is not removed")
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--no-warmup", action="store_true",
                    help="measure without the warm-up run (a cold numba cache then compiles "
                         "inside the measured subprocess)")
    ap.add_argument("--edf", default="",
                    help="EDF model of the intervals (default '': the library's, the spectral "
                         "EDF of mode imu; greenhall, sampled or spectral)")
    ap.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        child(*args.child)
        return 0
    base = Path(args.dir) if args.dir else Path("/work/tmp") if Path("/work/tmp").is_dir() \
        else Path(tempfile.gettempdir())
    work = Path(tempfile.mkdtemp(prefix="stream_bench-", dir=base))
    ok = True
    try:
        if not args.no_warmup:  # compile the kernels into numba's cache first (not timed)
            tiny = work / "warmup.npy"
            write_npy(tiny, 20_000, args.rate, args.seed)
            _, peak = run_child(tiny, "npy", work, args.edf)
            print(f"warm-up (20000 rows; compiles the kernels when the cache is cold): peak RSS "
                  f"{peak / 2**20:.0f} MiB")
            tiny.unlink()
        cases = [("npy", args.hours)]
        if args.text_hours > 0:
            cases.append(("csv", args.text_hours))
        for kind, hours in cases:
            n = round(hours * 3600 * args.rate)
            path = work / f"static_{hours:g}h.{kind}"
            t0 = time.perf_counter()
            given = kind == "npy" and args.npy is not None
            if given:
                path = Path(args.npy)
                n = int(np.load(path, mmap_mode="r").shape[0])
            else:
                (write_npy if kind == "npy" else write_csv)(path, n, args.rate, args.seed)
            size = path.stat().st_size
            print(f"{kind}: {n / args.rate / 3600:g} h x {args.rate:g} Hz x 6 channels = {n} "
                  f"rows, {size / 1e9:.2f} GB {'given' if given else 'written'} in "
                  f"{time.perf_counter() - t0:.1f} s")
            # the float64 samples would take 48 bytes a row; one phase takes 8
            doc, peak = run_child(path, kind, work, args.edf)
            within = peak <= BOUND_BYTES
            ok &= within
            print(f"{kind}: opened+checked in {doc['open_s']:.1f} s, analysed in "
                  f"{doc['wall_s']:.1f} s wall ({n / float(doc['wall_s']) / 1e6:.2f} M rows/s)")  # type: ignore[arg-type]
            print(f"{kind}: peak RSS of the analysis subprocess {peak / 2**20:.0f} MiB "
                  f"(bound {BOUND_BYTES / 2**20:.0f} MiB: {'OK' if within else 'EXCEEDED'}); "
                  f"samples in memory would be {48 * n / 2**20:.0f} MiB, one phase "
                  f"{8 * (n + 1) / 2**20:.0f} MiB")
            print(f"{kind}: OADEV(tau0) = {[f'{v:.3e}' for v in doc['oadev_tau1']]}")  # type: ignore[attr-defined]
            if not args.keep and not given:
                path.unlink()
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    raise SystemExit(main())
