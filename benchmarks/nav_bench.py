"""Speed of the navigation filter: a 1 h, 200 Hz drive through ins15 and ins21, in memory and
end to end through ``imunoise navigate`` (files in, every epoch out), against KF-GINS.

    python benchmarks/nav_bench.py [--mode filter|end-to-end|both] [--hours 1] [--rate 200]
        [--noise adis16465-1] [--kfgins PATH] [--repeat 2] [--long [--hours-long 10]]
        [--workdir DIR]

``--mode filter`` (part of the default ``both``)
-----------------------------------------------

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

``--mode end-to-end`` (part of the default ``both``)
---------------------------------------------------
The issue's targets for long logs: peak memory of ``imunoise navigate`` on a 1 h, 200 Hz log
<= 250 MB and independent of the log length; reading, filtering and writing every epoch at
least 2x faster than KF-GINS (github.com/i2Nav-WHU/KF-GINS, C++) on the same file, same run.

1. Simulates the drive once (urban_block's segments repeated to ``--hours``; IMU at ``--rate``,
   GNSS 1 Hz with velocity, no wheels: KF-GINS is GNSS/INS only) and writes it into the work
   directory (``--workdir``, default a temporary directory that is removed) in both formats:
   ``imu.csv``/``gnss.csv`` (:func:`imunoise.simulate.drive.write_drive`) + ``nav.toml``
   (ins15, ``out_every = 1``, GNSS position updates only as KF-GINS, no wheels/NHC/ZUPT, the
   GNSS lever arm, ``[initial]`` = the truth at the first epoch), and ``kfgins/imu.txt``
   (increments, FRD), ``kfgins/gnss.txt``, ``kfgins/kf-gins.yaml`` (same initial state and
   std, the same noise model in KF-GINS's units: :mod:`kfgins_io` states every format rule and
   the KF-GINS source file it comes from, and the noise mapping).
2. Runs ``python -m imunoise navigate --imu --gnss --datasheet/--spec/--analysis --config
   --out traj.csv`` (the real command line, whatever it does now) and ``KF-GINS
   kf-gins.yaml`` as child processes; each child's wall time and peak RSS come from
   ``os.wait4`` (the child's own rusage). imunoise first runs once on a 100 s cut of the log
   (start-up + numba compile or cache load: printed as the warm-up, not timed below); then
   ``--repeat`` (>= 2) alternating runs of each; min and max are printed, the ratio KF-GINS /
   imunoise of the minima and the final position error of both against the truth (a diverged
   KF-GINS would make the ratio meaningless).
3. ``--long``: the same on a ``--hours-long`` (10) h log, imunoise only, for peak RSS vs length.
   The simulator holds a whole drive in memory (~1.2 GB per hour), so the long files are
   written copy by copy from the 1 h drive (bounded memory): copy c is shifted in time by
   c x (1 h log length) and, since urban_block repeated does not end where it started, rotated
   about the vertical by c x (end yaw - start yaw) and moved to start where copy c-1 ended
   (GNSS positions and velocities transformed; the IMU's Earth-rate and Coriolis terms
   corrected for the rotated heading). The drive starts and ends at rest, so the seams are
   continuous (the IMU noise repeats, which does not matter for a memory test).
4. ``--kfgins PATH``: a KF-GINS checkout (CMakeLists.txt, src/, ThirdParty/) built with cmake in
   Release unless ``PATH/bin/KF-GINS`` exists, or the binary itself. Without it only
   imunoise's figures are printed.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import kfgins_io  # benchmarks/kfgins_io.py

#: Required IMU epochs per second of the ins15 run.
TARGET_EPOCHS_PER_S = 300_000.0
#: The anchor: epochs/s of the inline-measurement loop (commit 4b2b8a2, same machine, same
#: command), to which every run is compared.
BEFORE_EPOCHS_PER_S = {"ins15": 483_501.0, "ins21": 373_273.0}
#: Issue targets of the end-to-end mode: peak RSS of ``imunoise navigate`` on a 1 h log, MB;
#: KF-GINS time / imunoise time; peak RSS (10 h) / peak RSS (1 h) ("independent of the log
#: length": our reading is within 10 %).
TARGET_RSS_MB = 250.0
TARGET_SPEEDUP = 2.0
TARGET_RSS_GROWTH = 1.10
#: Length of the warm-up cut of the log, s.
WARMUP_S = 100.0
#: Initial-state 1-sigma given to both filters (N, E, D): position m, velocity m/s, attitude deg.
INIT_SIGMA_POS = (1.0, 1.0, 1.0)
INIT_SIGMA_VEL = (0.1, 0.1, 0.1)
INIT_SIGMA_ATT = (1.0, 1.0, 5.0)
#: Final horizontal error above which a solution is reported as diverged, m (GNSS 1.5 m 1-sigma).
SANE_HORIZONTAL_M = 10.0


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


def _filter_mode(args: argparse.Namespace) -> int:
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


# ------------------------------------------------------------------------------ end to end

@dataclasses.dataclass
class _Log:
    """One log in both formats (paths) and the truth at its last IMU epoch."""

    imu: Path
    gnss: Path
    nav_toml: Path
    kf_yaml: Path | None
    kf_out: Path | None
    n_imu: int
    n_gnss: int
    duration_s: float
    t_end: float
    lla_end: np.ndarray          # truth of the IMU point at t_end: lat, lon (rad), h (m)


@dataclasses.dataclass
class _Run:
    wall_s: float
    rss_mb: float        # peak RSS of the child's own program (and its descendants), MB
    ru_maxrss_mb: float  # os.wait4's ru_maxrss, MB (see _run_child)
    rc: int


def _hwm_kib(pid: int) -> int:
    """VmHWM (peak RSS, KiB) of ``pid`` and, recursively, its live children; 0 if gone."""
    best = 0
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                best = int(line.split()[1])
                break
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except (OSError, ValueError):
        return best
    for k in kids:
        best = max(best, _hwm_kib(int(k)))
    return best


def _run_child(cmd: list[str], log: Path, poll_s: float = 0.005) -> _Run:
    """Run ``cmd`` (stdout/stderr to ``log``): wall time, peak RSS and exit status.

    The child is reaped with ``os.wait4`` (its own rusage). Its ``ru_maxrss`` is NOT the
    peak of the measured program alone on Linux: exec records the high-water RSS of the
    pre-exec image, which for a child forked (or vforked, as subprocess does) from this
    process is this benchmark's own peak (≥ 1 GB after simulating the drive). So the peak is
    also read from ``/proc/<pid>/status`` VmHWM (the high-water mark of the exec'd program's
    own address space, monotonic, so polling misses at most the last ``poll_s``) of the
    child and its descendants; ``rss_mb`` is that, ``ru_maxrss_mb`` the wait4 figure.
    """
    hwm = 0
    with open(log, "wb") as fh:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT)
        while True:
            pid, status, ru = os.wait4(proc.pid, os.WNOHANG)
            if pid != 0:
                break
            hwm = max(hwm, _hwm_kib(proc.pid))
            time.sleep(poll_s)
        wall = time.perf_counter() - t0
    rc = os.waitstatus_to_exitcode(status)
    proc.returncode = rc          # reaped by wait4: tell Popen
    return _Run(wall, hwm / 1024.0, ru.ru_maxrss / 1024.0, rc)  # KiB on Linux


def _noise_option(noise: str) -> list[str]:
    """The ``imunoise navigate`` option naming the noise model of ``--noise``."""
    p = Path(noise)
    if p.suffix.lower() == ".json":
        return ["--analysis", noise]
    if p.suffix.lower() == ".toml":
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
        return ["--datasheet" if "datasheet" in doc else "--spec", noise]
    return ["--datasheet", noise]


def _imunoise_cmd(log: _Log, noise: str, out: Path) -> list[str]:
    return [sys.executable, "-m", "imunoise", "navigate", "--imu", str(log.imu), "--gnss",
            str(log.gnss), *_noise_option(noise), "--config", str(log.nav_toml),
            "--out", str(out)]


def _nav_toml(path: Path, lever_flu: Any, t0: float, lla: np.ndarray, v_ned: np.ndarray,
              rpy_ned_deg: np.ndarray) -> None:
    """nav TOML (imunoise/nav/config.py schema): GNSS/INS only, every epoch out, [initial]."""
    def vec(v: Any) -> str:
        return "[" + ", ".join(f"{float(x):.15g}" for x in v) + "]"
    path.write_text("\n".join([
        "# written by benchmarks/nav_bench.py: GNSS/INS only, as KF-GINS",
        'layout = "ins15"', "out_every = 1", 'body_frame = "flu"', "earth_rotation = true",
        f"gnss_lever_arm_m = {vec(lever_flu)}",
        "use_gnss_velocity = false          # KF-GINS uses GNSS position only",
        "gnss_error_tau_s = 0               # white GNSS errors, as KF-GINS",
        'wheel_config = "none"', "nhc = false", "zupt = false", "",
        "[initial]", f"time_s = {t0:.15g}", f"lat_deg = {math.degrees(lla[0]):.15g}",
        f"lon_deg = {math.degrees(lla[1]):.15g}", f"h_m = {lla[2]:.15g}",
        f"v_ned_mps = {vec(v_ned)}", f"rpy_deg = {vec(rpy_ned_deg)}",
        f"sigma_pos_m = {vec(INIT_SIGMA_POS)}", f"sigma_vel_mps = {vec(INIT_SIGMA_VEL)}",
        f"sigma_att_deg = {vec(INIT_SIGMA_ATT)}", ""]), encoding="utf-8")


def _header(path: Path) -> bytes:
    """The ``#`` comment lines and the header line of a CSV written by write_drive."""
    out = []
    with open(path, "rb") as fh:
        for line in fh:
            out.append(line)
            if not line.startswith(b"#"):
                break
    return b"".join(out)


def _cut(src: Path, dst: Path, t_max: float) -> None:
    """Copy the header and the rows with time <= t_max of a CSV (the warm-up log)."""
    with open(src, "rb") as fi, open(dst, "wb") as fo:
        head = True
        for line in fi:
            if head:
                fo.write(line)
                head = line.startswith(b"#")
                continue
            if float(line.split(b",", 1)[0]) > t_max:
                break
            fo.write(line)


def _simulate(args: argparse.Namespace, model: Any) -> Any:
    from imunoise.simulate import drive

    cfg = _drive_config(args.hours, args.rate)
    cfg = dataclasses.replace(cfg, wheels=dataclasses.replace(cfg.wheels, enabled=False),
                              gnss=dataclasses.replace(cfg.gnss, rate_hz=1.0, velocity=True))
    return drive.simulate_drive(cfg, model, 1)


def _write_logs(d: Any, model: Any, args: argparse.Namespace, wd: Path,
                kfgins: bool) -> tuple[_Log, _Log, str]:
    """The 1 h log in both formats and its 100 s warm-up cut; the KF-GINS noise note."""
    from imunoise.geo import attitude
    from imunoise.simulate import drive

    tr, g = d.truth, d.gnss
    drive.write_drive(d, wd, truth_rate_hz=1.0)
    k0 = 0
    t0 = float(tr.time[k0])
    lla0 = np.asarray(tr.lla[k0], dtype=float)
    v_ned = attitude.C_NED_ENU @ tr.v_enu_local[k0]
    rpy = np.degrees(attitude.rpy_enu_flu_to_ned_frd(tr.rpy[k0]))
    lever = np.asarray(g.options.lever_arm_b, dtype=float)
    _nav_toml(wd / "nav.toml", lever, t0, lla0, v_ned, rpy)
    noise, note = kfgins_io.noise_params(model, args.rate)
    kf_yaml = kf_out = None
    if kfgins:
        kd = wd / "kfgins"
        kf_out = kd / "out"
        kf_out.mkdir(parents=True, exist_ok=True)
        kfgins_io.write_imu(kd / "imu.txt", d.imu.time, d.imu.gyro, d.imu.accel, args.rate)
        kfgins_io.write_gnss(kd / "gnss.txt", g.time, np.degrees(g.lat), np.degrees(g.lon), g.h,
                             g.sigma_enu)
        kf_yaml = kd / "kf-gins.yaml"
        kfgins_io.write_config(
            kf_yaml, imu=kd / "imu.txt", gnss=kd / "gnss.txt", out_dir=kf_out,
            rate_hz=args.rate, start_s=t0,
            lla_deg=[math.degrees(lla0[0]), math.degrees(lla0[1]), lla0[2]], v_ned=v_ned,
            rpy_ned_deg=rpy, sigma_pos=INIT_SIGMA_POS, sigma_vel=INIT_SIGMA_VEL,
            sigma_att_deg=INIT_SIGMA_ATT, noise=noise, lever_frd=lever * kfgins_io.FLU_TO_FRD)
    dur = float(tr.time[-1] - tr.time[0]) + 1.0 / args.rate
    one = _Log(wd / "imu.csv", wd / "gnss.csv", wd / "nav.toml", kf_yaml, kf_out,
               int(d.imu.time.size), int(g.time.size), dur, float(tr.time[-1]),
               np.asarray(tr.lla[-1], dtype=float))
    ww = wd / "warmup"
    ww.mkdir(exist_ok=True)
    _cut(one.imu, ww / "imu.csv", t0 + WARMUP_S)
    _cut(one.gnss, ww / "gnss.csv", t0 + WARMUP_S)
    warm = dataclasses.replace(one, imu=ww / "imu.csv", gnss=ww / "gnss.csv", kf_yaml=None,
                               kf_out=None)
    return one, warm, note


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _write_long(d: Any, one: _Log, hours: float, wd: Path) -> tuple[_Log, str]:
    """A ``hours`` h log from copies of the 1 h drive (see the module docstring, item 3)."""
    from imunoise.constants import OMEGA_EARTH
    from imunoise.geo import earth
    from imunoise.simulate.drive import ANGLE_DIGITS, DIGITS

    tr, g, imu = d.truth, d.gnss, d.imu
    reps = max(1, round(hours * 3600.0 / one.duration_s))
    o = np.asarray(tr.lla[0], dtype=float)
    e_end = earth.lla_to_enu(tr.lla[-1, 0], tr.lla[-1, 1], tr.lla[-1, 2], *o)
    p_gnss = earth.lla_to_enu(g.lat, g.lon, g.h, *o)            # antenna, ENU at the start
    dyaw = math.remainder(float(tr.rpy[-1, 2] - tr.rpy[0, 2]), 2.0 * math.pi)
    lat = tr.lla[:, 0]
    w_ie = OMEGA_EARTH * np.column_stack([np.zeros_like(lat), np.cos(lat), np.sin(lat)])
    C = tr.C_nb                                                 # body FLU -> local ENU
    v = tr.v_enu_local
    ld = wd / "long"
    ld.mkdir(exist_ok=True)
    imu_digits = DIGITS
    gnss_digits = [DIGITS, ANGLE_DIGITS, ANGLE_DIGITS] + [DIGITS] * 10
    start = o.copy()
    with open(ld / "imu.csv", "wb") as fi, open(ld / "gnss.csv", "wb") as fg:
        fi.write(_header(one.imu))
        fg.write(_header(one.gnss))
        for c in range(reps):
            R = _rz(c * dyaw)
            dt_c = c * one.duration_s
            # heading rotated by R about the vertical: C_nb' = R C_nb. omega_ib = omega_nb +
            # C_bn' omega_ie (+ omega_en, ~1e-6 rad/s, ignored) and f = C_bn' (dv/dt - g +
            # 2 omega_ie x v'): the IMU changes by C_bn y and 2 C_bn (y x v), y = (R^T - I) w_ie
            y = w_ie @ (R - np.eye(3))                          # rows: (R^T - I) w_ie
            dgyro = np.einsum("nji,nj->ni", C, y)
            daccel = 2.0 * np.einsum("nji,nj->ni", C, np.cross(y, v))
            for i in range(0, imu.time.size, 65536):
                sl = slice(i, i + 65536)
                fi.write(kfgins_io._fmt(np.column_stack(
                    [imu.time[sl] + dt_c, imu.gyro[sl] + dgyro[sl],
                     imu.accel[sl] + daccel[sl]]), imu_digits))
            lla = earth.enu_to_lla(p_gnss @ R.T, *start)
            cols = [g.time + dt_c, np.degrees(lla[:, 0]), np.degrees(lla[:, 1]), lla[:, 2],
                    g.sigma_enu]
            if g.v_enu is not None and g.sigma_v is not None:
                cols += [g.v_enu @ R.T, g.sigma_v]
            fg.write(kfgins_io._fmt(np.column_stack(cols), gnss_digits[:sum(
                1 if np.ndim(a) == 1 else a.shape[1] for a in cols)]))
            start = np.asarray(earth.enu_to_lla(R @ e_end, *start), dtype=float)
    long = dataclasses.replace(
        one, imu=ld / "imu.csv", gnss=ld / "gnss.csv", kf_yaml=None, kf_out=None,
        n_imu=one.n_imu * reps, n_gnss=one.n_gnss * reps, duration_s=one.duration_s * reps,
        t_end=one.t_end + (reps - 1) * one.duration_s, lla_end=start)
    gap = float(np.linalg.norm(e_end[:2]))
    note = (f"{reps} copies of the {one.duration_s:.1f} s log (its end is {gap:.0f} m from its "
            f"start, yaw {math.degrees(dyaw):+.1f} deg: each copy rotated and moved to start "
            f"where the previous ended)")
    return long, note


def _pos_error(lat_deg: float, lon_deg: float, h: float, truth: np.ndarray) -> tuple[float, float]:
    """Horizontal and 3-D error (m) of an estimate against the truth lla (rad)."""
    from imunoise.geo import earth

    ned = earth.lla_to_ned(math.radians(lat_deg), math.radians(lon_deg), h, *truth)
    return float(math.hypot(ned[0], ned[1])), float(np.linalg.norm(ned))


def _imunoise_final(traj: Path, log: _Log) -> tuple[float, float, float]:
    """time offset to the log's end (s), horizontal and 3-D error (m) of traj.csv's last row."""
    v = [float(x) for x in kfgins_io.last_line(traj).split(",")[:4]]
    return (v[0] - log.t_end, *_pos_error(v[1], v[2], v[3], log.lla_end))


def _kfgins_final(out: Path, log: _Log) -> tuple[float, float, float]:
    t, lat, lon, h = kfgins_io.final_nav(out)
    return (t - log.t_end, *_pos_error(lat, lon, h, log.lla_end))


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def _minmax(runs: list[_Run]) -> str:
    w = [r.wall_s for r in runs]
    return (f"wall min {min(w):.2f} s, max {max(w):.2f} s ({len(runs)} runs); peak RSS "
            f"{max(r.rss_mb for r in runs):,.1f} MB (max over runs)")


def _check_rc(what: str, run: _Run, log: Path) -> None:
    # imunoise navigate exits 3 when the solution is inconsistent with its covariance (only
    # with --truth, which is not given here); anything else non-zero is a failure.
    if run.rc != 0:
        tail = log.read_text(encoding="utf-8", errors="replace")[-2000:]
        raise RuntimeError(f"{what} exited with status {run.rc}; end of {log}:\n{tail}")


def _sanity(err_h: float) -> str:
    return "sane" if err_h < SANE_HORIZONTAL_M else f"DIVERGED (>= {SANE_HORIZONTAL_M:g} m)"


def _end_to_end_mode(args: argparse.Namespace) -> int:
    from imunoise.simulate import drive

    if args.repeat < 2:
        raise SystemExit("--repeat: at least 2 timed runs")
    kf_bin: Path | None = None
    kf_note = "not given (--kfgins PATH): imunoise's figures alone, no speed ratio"
    if args.kfgins:
        kf_bin, kf_note = kfgins_io.find_or_build(args.kfgins)
    tmp = None
    if args.workdir:
        wd = Path(args.workdir).resolve()
        wd.mkdir(parents=True, exist_ok=True)
    else:
        tmp = tempfile.mkdtemp(prefix="nav_bench_")
        wd = Path(tmp)
    try:
        return _end_to_end(args, wd, kf_bin, kf_note, drive.load_noise_model(args.noise))
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _end_to_end(args: argparse.Namespace, wd: Path, kf_bin: Path | None, kf_note: str,
                model: Any) -> int:
    print(f"end-to-end bench: {args.hours:g} h drive at {args.rate:g} Hz, GNSS 1 Hz, no wheels, "
          f"noise {args.noise}, output every IMU epoch; work dir {wd}")
    print(f"  KF-GINS: {kf_note}")
    t0 = time.perf_counter()
    d = _simulate(args, model)
    t_sim = time.perf_counter() - t0
    t0 = time.perf_counter()
    one, warm, noise_note = _write_logs(d, model, args, wd, kf_bin is not None)
    long = long_note = None
    if args.long:
        long, long_note = _write_long(d, one, args.hours_long, wd)
    t_write = time.perf_counter() - t0
    del d
    mb = 1024.0 * 1024.0
    print(f"  log: {one.duration_s:,.1f} s, {one.n_imu:,} IMU epochs, {one.n_gnss:,} GNSS fixes; "
          f"simulated in {t_sim:.1f} s, files written in {t_write:.1f} s")
    sizes = (f"imu.csv {one.imu.stat().st_size / mb:,.1f} MB, "
             f"gnss.csv {one.gnss.stat().st_size / mb:.1f} MB")
    if one.kf_yaml is not None:
        kd = one.kf_yaml.parent
        sizes += (f"; KF-GINS imu.txt {(kd / 'imu.txt').stat().st_size / mb:,.1f} MB, "
                  f"gnss.txt {(kd / 'gnss.txt').stat().st_size / mb:.1f} MB")
        print(f"  {noise_note}")
    print(f"  files: {sizes}")
    if long is not None:
        print(f"  long log: {long.duration_s / 3600.0:.2f} h, {long.n_imu:,} IMU epochs: "
              f"{long_note}; imu.csv {long.imu.stat().st_size / mb:,.0f} MB")

    src_hash = _source_hash()
    r = _run_child(_imunoise_cmd(warm, args.noise, wd / "warmup" / "traj.csv"),
                   wd / "warmup" / "navigate.log")
    _check_rc("imunoise navigate (warm-up)", r, wd / "warmup" / "navigate.log")
    print(f"  imunoise warm-up ({WARMUP_S:g} s cut of the log: start-up + numba compile or "
          f"cache load; NOT in the figures below): {r.wall_s:.1f} s")

    traj = wd / "traj.csv"
    imu_runs: list[_Run] = []
    kf_runs: list[_Run] = []
    for _ in range(args.repeat):
        traj.unlink(missing_ok=True)
        r = _run_child(_imunoise_cmd(one, args.noise, traj), wd / "navigate.log")
        _check_rc("imunoise navigate", r, wd / "navigate.log")
        imu_runs.append(r)
        if kf_bin is not None and one.kf_yaml is not None and one.kf_out is not None:
            for f in one.kf_out.iterdir():
                f.unlink()
            kl = one.kf_yaml.parent / "kf-gins.log"
            r = _run_child([str(kf_bin), str(one.kf_yaml)], kl)
            _check_rc("KF-GINS", r, kl)
            kf_runs.append(r)

    hours = one.duration_s / 3600.0
    rss1 = max(x.rss_mb for x in imu_runs)
    t_imu = min(x.wall_s for x in imu_runs)
    print(f"  imunoise navigate ({hours:.2f} h log): {_minmax(imu_runs)}; "
          f"{one.n_imu / t_imu:,.0f} epochs/s")
    print(f"    peak RSS {rss1:,.1f} MB (target <= {TARGET_RSS_MB:g} MB at 1 h): "
          f"{_verdict(rss1 <= TARGET_RSS_MB)}")
    dt_i, eh_i, e3_i = _imunoise_final(traj, one)
    finals = [f"imunoise {eh_i:.2f} m horizontal, {e3_i:.2f} m 3-D (last row at log end "
              f"{dt_i:+.3f} s) {_sanity(eh_i)}"]
    if kf_runs and one.kf_out is not None:
        t_kf = min(x.wall_s for x in kf_runs)
        print(f"  KF-GINS ({hours:.2f} h log):           {_minmax(kf_runs)}; "
              f"{one.n_imu / t_kf:,.0f} epochs/s")
        ratio = t_kf / t_imu
        print(f"  speed ratio KF-GINS / imunoise (min / min): {ratio:.2f}x "
              f"(target >= {TARGET_SPEEDUP:g}x): {_verdict(ratio >= TARGET_SPEEDUP)}")
        dt_k, eh_k, e3_k = _kfgins_final(one.kf_out, one)
        finals.append(f"KF-GINS {eh_k:.2f} m horizontal, {e3_k:.2f} m 3-D (last row at log "
                      f"end {dt_k:+.3f} s) {_sanity(eh_k)}")
    else:
        print("  KF-GINS: not run (no --kfgins); no speed ratio")
    print("  final position error vs truth: " + "; ".join(finals))

    if long is not None:
        traj_l = wd / "long" / "traj.csv"
        traj_l.unlink(missing_ok=True)
        r = _run_child(_imunoise_cmd(long, args.noise, traj_l), wd / "long" / "navigate.log")
        _check_rc("imunoise navigate (long)", r, wd / "long" / "navigate.log")
        hl = long.duration_s / 3600.0
        growth = r.rss_mb / rss1
        print(f"  imunoise navigate ({hl:.2f} h log): wall {r.wall_s:.2f} s "
              f"({long.n_imu / r.wall_s:,.0f} epochs/s), peak RSS {r.rss_mb:,.1f} MB")
        print(f"    peak RSS {hl:.2f} h / {hours:.2f} h: {growth:.2f} (target: independent of "
              f"the length, <= {TARGET_RSS_GROWTH:.2f}): {_verdict(growth <= TARGET_RSS_GROWTH)}")
        dt_l, eh_l, e3_l = _imunoise_final(traj_l, long)
        print(f"    final position error vs truth: {eh_l:.2f} m horizontal, {e3_l:.2f} m 3-D "
              f"(last row at log end {dt_l:+.3f} s) {_sanity(eh_l)}")
        traj_l.unlink(missing_ok=True)
    ru = [f"imunoise {max(x.ru_maxrss_mb for x in imu_runs):,.0f} MB"]
    if kf_runs:
        ru.append(f"KF-GINS {max(x.ru_maxrss_mb for x in kf_runs):,.0f} MB")
    print(f"  (os.wait4 ru_maxrss of the children, not used above: {', '.join(ru)}; it "
          f"includes this process's own high-water RSS of {_rss_mb():,.0f} MB, inherited "
          f"through fork/exec)")
    if _source_hash() != src_hash:
        print("  WARNING: imunoise's sources changed during the benchmark (the numba cache is "
              "keyed by them): a timed run may include compile time; run again")
    return 0


def _source_hash() -> str:
    import imunoise
    from imunoise import _numba_cache

    return _numba_cache.source_hash(Path(imunoise.__file__).resolve().parent)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--mode", choices=("filter", "end-to-end", "both"), default="both",
                   help="in-memory filter speed, end-to-end vs KF-GINS, or both (default)")
    p.add_argument("--hours", type=float, default=1.0, help="drive length, h (default 1)")
    p.add_argument("--rate", type=float, default=200.0, help="IMU rate, Hz (default 200)")
    p.add_argument("--noise", default="adis16465-1", help="datasheet of the IMU noise")
    p.add_argument("--kfgins", metavar="PATH",
                   help="KF-GINS checkout (built in Release unless PATH/bin/KF-GINS exists) or "
                        "binary (end-to-end mode)")
    p.add_argument("--repeat", type=int, default=2, help="timed end-to-end runs of each (>= 2)")
    p.add_argument("--long", action="store_true",
                   help="also run imunoise on a --hours-long log (peak RSS vs length)")
    p.add_argument("--hours-long", type=float, default=10.0, help="long log length, h (10)")
    p.add_argument("--workdir", help="keep the end-to-end files here (default: a temporary "
                                     "directory, removed)")
    args = p.parse_args(argv)
    rc = 0
    if args.mode in ("filter", "both"):
        rc = _filter_mode(args)
    if args.mode in ("end-to-end", "both") and rc == 0:
        rc = _end_to_end_mode(args)
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
