"""Speed of the navigation filter: a 1 h, 200 Hz drive through ins15 and ins21.

    python benchmarks/nav_bench.py [--hours 1] [--rate 200] [--noise adis16465-1]

Simulates a drive (the urban_block scenario's segments repeated to ``hours``; IMU at ``rate``,
GNSS 1 Hz with velocity, four wheel speeds at 10 Hz) in memory, then runs
:func:`imunoise.nav.filter.ekf.run` with the drive's geometry (rear wheels, NHC, ZUPT/ZARU, output
at 10 Hz) for the ``ins15`` and the ``ins21`` layout. Prints the IMU epochs per second of each
run against the target (≥ 300,000 epochs/s for ins15: 1 h at 200 Hz in ≤ 2.4 s) and against the
"before" anchor (the figures of the filter with every measurement written inline in the
compiled loop, measured on the 2-core development machine before the measurement units of
:mod:`imunoise.nav.measurements`), the time to simulate, and the peak resident memory of the
process.

The numba compile time is NOT in the numbers: both layouts are first run once on a short
(100 s) drive, which compiles (or loads from the cache) every kernel; the timed runs then
measure the filter alone (input checks, state layout, alignment, the compiled loop, the result
arrays). Reading CSV files is not included either (``imunoise navigate`` prints it apart).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import resource
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: Required IMU epochs per second of the ins15 run.
TARGET_EPOCHS_PER_S = 300_000.0
#: The anchor: epochs/s of the inline-measurement loop (commit 4b2b8a2, same machine, same
#: command), to which every run is compared.
BEFORE_EPOCHS_PER_S = {"ins15": 483_501.0, "ins21": 373_273.0}


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _drive_config(hours: float, rate: float) -> Any:
    from imunoise.simulate import scenario

    cfg = scenario.load_scenario("urban_block")
    sc = cfg.scenario
    loop = sum(s.duration for s in sc.segments)
    reps = max(1, math.ceil((hours * 3600.0 - sc.static_start - sc.static_end) / loop))
    long = dataclasses.replace(sc, segments=tuple(sc.segments) * reps, imu_rate_hz=rate)
    gnss = dataclasses.replace(cfg.gnss, rate_hz=1.0, velocity=True)
    wheels = dataclasses.replace(cfg.wheels, rate_hz=10.0)
    return dataclasses.replace(cfg, scenario=long, gnss=gnss, wheels=wheels)


def _inputs(d: Any) -> tuple[Any, Any, Any]:
    from imunoise.nav.filter import ekf

    g, w = d.gnss, d.wheels
    imu = ekf.ImuInput(d.imu.time, d.imu.gyro, d.imu.accel)
    gnss = ekf.GnssInput(g.time, np.column_stack([g.lat, g.lon, g.h]), g.sigma_enu, g.v_enu,
                         g.sigma_v)
    return imu, gnss, ekf.WheelInput(w.time, w.speed, w.steer)


def _run(d: Any, model: Any, layout: str) -> tuple[float, Any]:
    from imunoise.nav import config
    from imunoise.nav.filter import ekf

    imu, gnss, wheels = _inputs(d)
    cfg = config.config_from_drive(d, layout=layout)
    t0 = time.perf_counter()
    res = ekf.run(imu, model, cfg, gnss, wheels)
    return time.perf_counter() - t0, res


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--hours", type=float, default=1.0, help="drive length, h (default 1)")
    p.add_argument("--rate", type=float, default=200.0, help="IMU rate, Hz (default 200)")
    p.add_argument("--noise", default="adis16465-1", help="datasheet of the IMU noise")
    args = p.parse_args(argv)

    from imunoise.simulate import drive

    model = drive.load_noise_model(args.noise)
    print(f"nav bench: {args.hours:g} h drive at {args.rate:g} Hz, noise {args.noise}")
    t0 = time.perf_counter()
    warm = drive.simulate_drive(_drive_config(100.0 / 3600.0, args.rate), model, 0)
    for layout in ("ins15", "ins21"):
        _run(warm, model, layout)
    print(f"  warm-up (compile or load the numba cache; excluded below): "
          f"{time.perf_counter() - t0:.1f} s")
    t0 = time.perf_counter()
    d = drive.simulate_drive(_drive_config(args.hours, args.rate), model, 1)
    t_sim = time.perf_counter() - t0
    n = int(d.truth.time.size)
    print(f"  simulate: {d.truth.time[-1]:.0f} s, {n:,} IMU epochs, "
          f"{0 if d.gnss is None else d.gnss.time.size:,} GNSS fixes, "
          f"{0 if d.wheels is None else d.wheels.time.size:,} wheel samples in {t_sim:.1f} s "
          f"(peak RSS so far {_rss_mb():.0f} MB)")
    for layout in ("ins15", "ins21"):
        dt, res = _run(d, model, layout)
        rate = n / dt
        target = (f"target >= {TARGET_EPOCHS_PER_S:,.0f}: "
                  f"{'met' if rate >= TARGET_EPOCHS_PER_S else 'NOT met'}"
                  if layout == "ins15" else "no target")
        before = BEFORE_EPOCHS_PER_S[layout]
        target += f"; before {before:,.0f}, now {rate / before:.2f}x of it"
        acc = {s.kind: s.n_accepted for s in res.stats}
        print(f"  {layout} ({len(res.states)} states): {dt:.2f} s, {rate:,.0f} epochs/s "
              f"({target}); {res.n:,} output epochs, updates {acc}")
    print(f"  peak RSS of the process: {_rss_mb():.0f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
