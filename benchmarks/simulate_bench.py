"""Speed and memory of the simulator, and the round trip simulate → analyze over many seeds.

    python benchmarks/simulate_bench.py [--hours 24] [--rate 200] [--seeds 8] [--skip-roundtrip]

1. Static streaming: a ``hours`` h, ``rate`` Hz, 6-channel recording of a MEMS datasheet model
   (true flicker, white, random walk, turn-on bias) streamed to ``.npy`` and, for 1 h, to CSV.
   Each run is in its own fresh process; it prints samples/s and the peak resident memory, and
   the same for a run 24x shorter: bounded memory means the two peaks are about equal (the
   output file is many times larger than either).
2. Drive: a 1 h, 200 Hz drive (urban block scenario repeated) with IMU, GNSS and wheels.
3. Round trip (issue 5): ``seeds`` independent 6 h, 100 Hz recordings of ADIS16465-1 + RRW
   (the model of tests/test_simulate_static.py) through ``imunoise.pipeline.analyze``; prints
   the distribution of the N, B, K errors of the five-term fit and the fraction of channel
   draws within 5 % / 15 % / 30 %.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import resource
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _static_run(hours: float, rate: float, suffix: str, q: Any) -> None:
    from imunoise.simulate import static
    from imunoise.specs import sources

    model = sources.from_datasheet("adis16465-1")
    before = _rss_mb()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / f"rec{suffix}"
        t0 = time.perf_counter()
        info = static.write_static(out, static.StaticStream(model, hours * 3600.0, rate, 1))
        dt = time.perf_counter() - t0
        q.put({"hours": hours, "suffix": suffix, "seconds": dt, "samples": info.n_samples,
               "bytes": info.bytes, "rss_before_mb": before, "rss_peak_mb": _rss_mb()})


def _drive_run(q: Any) -> None:
    from imunoise.simulate import drive, scenario
    from imunoise.specs import sources

    cfg = scenario.load_scenario("urban_block")
    sc = cfg.scenario
    reps = math.ceil(3600.0 / sum(s.duration for s in sc.segments))
    long = type(sc)(**{**{f: getattr(sc, f) for f in sc.__dataclass_fields__},
                       "segments": tuple(sc.segments) * reps})
    cfg = type(cfg)(**{**{f: getattr(cfg, f) for f in cfg.__dataclass_fields__},
                       "scenario": long})
    model = sources.from_datasheet("adis16465-1")
    t0 = time.perf_counter()
    d = drive.simulate_drive(cfg, model, 1)
    t1 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        drive.write_drive(d, tmp)
    t2 = time.perf_counter()
    q.put({"epochs": len(d.truth.time), "duration_s": float(d.truth.time[-1]),
           "simulate_s": t1 - t0, "write_s": t2 - t1, "rss_peak_mb": _rss_mb()})


def _in_process(target: Any, *args: Any) -> dict[str, Any]:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=target, args=(*args, q))
    p.start()
    res = q.get()
    p.join()
    return dict(res)


def _round_trip(seeds: int) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_simulate_static import _round_trip_model  # the model the test uses

    from imunoise import pipeline as analysis
    from imunoise.simulate import static

    model = _round_trip_model()
    errs = []
    t0 = time.perf_counter()
    for seed in range(1, seeds + 1):
        rec = static.simulate_static(model, 6 * 3600.0, 100.0, seed)
        doc = analysis.analyze(rec).to_dict()
        for ch in doc["channels"].values():
            tr = model.gyro[0] if ch["kind"] == "gyro" else model.accel[0]
            nz = ch["noise"]
            errs.append((nz["N"] / tr.white - 1, nz["B"] / tr.bias_instability - 1,
                         nz["K"] / tr.random_walk - 1))
    e = np.abs(np.array(errs))
    print(f"\nround trip: {seeds} seeds x 6 channels, 6 h at 100 Hz "
          f"({time.perf_counter() - t0:.0f} s)")
    for j, (term, bound) in enumerate((("N", 0.05), ("B", 0.15), ("K", 0.30))):
        print(f"  {term}: |error| median {np.median(e[:, j]):.4f}  90th pct "
              f"{np.quantile(e[:, j], 0.9):.4f}  max {e[:, j].max():.4f}  within "
              f"{bound:.0%}: {np.mean(e[:, j] < bound):.0%} of {len(e)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hours", type=float, default=24.0)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--skip-roundtrip", action="store_true")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores")
    runs = [(args.hours, ".npy"), (args.hours / 24.0, ".npy"), (1.0, ".csv")]
    for hours, suffix in runs:
        r = _in_process(_static_run, hours, args.rate, suffix)
        print(f"static {r['hours']:g} h x {args.rate:g} Hz x 6 ch -> {suffix}: "
              f"{r['samples']} samples in {r['seconds']:.1f} s "
              f"({r['samples'] / r['seconds'] / 1e6:.2f} M six-channel rows/s), "
              f"file {r['bytes'] / 1e6:.0f} MB, peak RSS {r['rss_peak_mb']:.0f} MB "
              f"(process before: {r['rss_before_mb']:.0f} MB)")
    r = _in_process(_drive_run)
    print(f"drive {r['duration_s'] / 3600:.2f} h at 200 Hz ({r['epochs']} epochs): simulate "
          f"{r['simulate_s']:.1f} s, write {r['write_s']:.1f} s, "
          f"peak RSS {r['rss_peak_mb']:.0f} MB")
    if not args.skip_roundtrip:
        _round_trip(args.seeds)


if __name__ == "__main__":
    main()
