"""The ``imunoise navigate`` command: run the navigation filter over IMU/GNSS/wheel files.

``imunoise navigate --imu imu.csv --gnss gnss.csv [--gnss-format auto|csv|rtklib|nmea|ubx]
[--gnss-time-base gps_sow|gps] [--gnss-sigma H V] [--wheels wheels.csv] (--datasheet NAME |
--analysis JSON | --spec TOML) [--config nav.toml] [--drive-json drive.json]
[--layout ins15|ins21] --out traj.csv [--truth truth.csv] [--smooth] [--json]
[--allow-inconsistent] [--nav-out FILE.nav] [--pos-out FILE.pos] [--geojson-out FILE.geojson]
[--kml-out FILE.kml] [--track-every N] [--gps-week WEEK]``, or for a KF-GINS data set
``imunoise navigate --kfgins-config kf-gins.yaml|DIR --out traj.csv [--truth truth.nav]``
(:mod:`imunoise.nav.kfgins`: the YAML gives the files, times, initial state, noise model and
lever arm; the run is in the IMU file's FRD frame).

An adapter only: read the files (:mod:`imunoise.nav.io`; the IMU file block by block), build
the configuration (:mod:`imunoise.nav.config`: ``drive.json`` geometry first, then the nav
TOML, then ``--layout``), run :func:`imunoise.nav.filter.ekf.run_stream` in a worker thread
(its compiled loop releases the GIL) while this thread appends each chunk to ``traj.csv``
(:class:`imunoise.nav.io.TrajectoryWriter`), and print a summary (:mod:`imunoise.nav.evaluate`
with ``--truth``). Errors are one ``imunoise: error: ...`` line
(raised as :class:`~imunoise.errors.ImunoiseError`, printed by :func:`imunoise.cli.main`).

Exit status: 0; 2 for an input error; :data:`EXIT_INCONSISTENT` (3) when the filter's verdict
is bad (``NavResult.consistent`` False: the solution diverged from its covariance; the
trajectory is still written, the reason printed as ``imunoise: error: ...`` on stderr)
unless ``--allow-inconsistent`` is given.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from typing import Any

from imunoise.constants import DEG
from imunoise.errors import ImunoiseError

__all__ = ["EXIT_INCONSISTENT", "add_parser", "navigate"]

#: Exit status of a run whose solution is inconsistent with its covariance.
EXIT_INCONSISTENT = 3


def _model(args: argparse.Namespace) -> Any:
    from imunoise.cli._common import model_from_args

    return model_from_args(args)


def _config(args: argparse.Namespace) -> tuple[Any, Any, Any, Any]:
    """(NavConfig, InitialState or None, Mounting, Heights): drive.json, then the nav TOML,
    then the command-line overrides."""
    from imunoise.nav import config as navcfg
    from imunoise.nav.filter.ekf import NavConfig

    base = navcfg.config_from_drive_json(args.drive_json) if args.drive_json else None
    run = (navcfg.load_run_config(args.config, base=base) if args.config
           else navcfg.RunConfig(base if base is not None else NavConfig()))
    cfg = run.nav
    if args.layout:
        cfg = dataclasses.replace(cfg, layout=args.layout)
    mounting = run.mounting
    kw = _mounting_overrides(args)
    if kw:
        mounting = dataclasses.replace(mounting, **kw)
    return cfg, run.initial, mounting, run.heights


def _fmt3(v: Any, scale: float = 1.0, digits: int = 3) -> str:
    return ", ".join(f"{float(x) * scale:.{digits}f}" for x in v)


def navigate(args: argparse.Namespace) -> int:
    """Run the command (``args`` from :func:`add_parser`'s parser); returns the exit status."""
    from imunoise.nav.filter import warm

    kf = _kfgins(args)          # the command line is checked before any compilation starts
    if kf is None:
        _require_files(args)
    cold = not warm.cached()
    warm.start()  # cold numba cache: compile the filter loop in a second process meanwhile
    if cold:
        print("imunoise: note: compiling the numba kernels on this first run (about a minute; "
              "once per install: 'imunoise compile' does it ahead)", file=sys.stderr)
    warm.compile_late_callees()
    from imunoise.nav import evaluate, io
    from imunoise.nav.filter import ekf
    from imunoise.nav.mounting import apply_gnss_offset, apply_mounting

    t0 = time.perf_counter()
    if kf is not None:
        model = _model(args) if _has_model(args) else kf.noise_model()
        cfg, initial, mounting, heights = _kfgins_config(args, kf)
        imu_path, gnss_path = str(kf.imu_path), str(kf.gnss_path)
    else:
        model = _model(args)
        cfg, initial, mounting, heights = _config(args)
        imu_path, gnss_path = args.imu, args.gnss
    if getattr(args, "smooth", False):
        cfg = dataclasses.replace(cfg, smooth=True)
    if kf is not None:
        from imunoise.nav import kfgins

        gnss = apply_gnss_offset(kfgins.read_gnss(kf.gnss_path), mounting)
    else:
        gnss = apply_gnss_offset(_read_gnss(io, args, heights), mounting)
    assert gnss is not None  # a file was read
    wheels = io.read_wheels(args.wheels) if args.wheels else None
    truth = io.read_truth(args.truth, heights=heights) if args.truth else None
    if wheels is not None and cfg.wheel_config != "none":
        have = io.wheels_present(wheels.speed)
        missing = [w for w in cfg.wheels_used if w not in have]
        if missing:
            raise ImunoiseError(f"{args.wheels}: wheel_config={cfg.wheel_config!r} needs "
                                f"wheel(s) {', '.join(missing)}, which the file does not have "
                                f"(it has {', '.join(have)}); set wheel_config in --config")
    t_read = time.perf_counter() - t0
    clock = _Clock()
    raw_imu = kf.iter_imu() if kf is not None else io.iter_imu(args.imu)
    imu_chunks = clock.wrap("read", (apply_mounting(c, mounting, cfg.body_frame)
                                     for c in raw_imu), counter=True)
    comments = (f"inputs: {imu_path}, {gnss_path}" + (f", {args.wheels}" if args.wheels else "")
                + f"; noise model: {(model.source or 'model').split(';')[0]}",
                mounting.describe(), *(kf.notes if kf is not None else ()))
    writer = _Writers(io.TrajectoryWriter(args.out, truth, comments=comments, heights=heights),
                      _extra_writers(args, imu_path))
    errors: list[Any] = []
    result: Any = None
    n_out, t_first = 0, math.nan
    try:
        stream = clock.wrap("filter", ekf.run_stream(imu_chunks, model, cfg, gnss, wheels,
                                                      initial))
        for chunk in _ahead(stream):
            t2 = time.perf_counter()
            err = evaluate.compare(chunk, truth) if truth is not None else None
            if err is not None:
                errors.append(err)
            writer.write(chunk, err)
            if n_out == 0 and chunk.time.size:
                t_first = float(chunk.time[0])
            n_out += int(chunk.time.size)
            result = chunk
            clock.add("write", time.perf_counter() - t2)
        t2 = time.perf_counter()
        path = writer.close()
        clock.add("write", time.perf_counter() - t2)
    except BaseException:
        writer.abort()
        raise
    assert result is not None
    summary = (evaluate.summarize(evaluate.concat(errors)) if errors else None)
    extra_out = writer.extra_paths
    n_imu = clock.samples
    t_run = clock.get("filter") - clock.get("read")
    doc: dict[str, Any] = {
        "out": str(path), "imu_epochs": n_imu,
        "duration_s": clock.t_last - clock.t_first,
        "gnss_fixes": int(gnss.time.size),
        "wheel_samples": 0 if wheels is None else int(wheels.time.size),
        "config": cfg.to_dict(), "result": result.to_dict(),
        "timing_s": {"read": t_read + clock.get("read"), "filter": t_run,
                     "write": clock.get("write")},
        "epochs_per_s": n_imu / t_run if t_run > 0 else None,
        "errors": None if summary is None else summary.to_dict(),
        "mounting": mounting.to_dict(), "heights": heights.to_dict(),
    }
    if extra_out:
        doc["outputs"] = extra_out
    if kf is not None:
        doc["kfgins"] = {"config": str(kf.source), "imu": imu_path, "gnss": gnss_path,
                         "start_time_s": kf.start_time, "end_time_s": kf.end_time,
                         "notes": list(kf.notes)}
    r = doc["result"]
    r["n_epochs"], r["t0_s"] = n_out, t_first
    r["valid_fraction"] = _valid_fraction(result)
    if args.json:
        print(json.dumps(doc, indent=2, allow_nan=False, default=_json_default))
    else:
        _print_summary(doc, result, summary)
    if not result.consistent:
        allow = bool(getattr(args, "allow_inconsistent", False))
        print(f"imunoise: {'warning' if allow else 'error'}: inconsistent solution: "
              f"{result.failure_reason}"
              + ("" if allow else " (the trajectory was written; pass --allow-inconsistent to "
                                  "exit 0)"), file=sys.stderr)
        if not allow:
            return EXIT_INCONSISTENT
    return 0


def _has_model(args: argparse.Namespace) -> bool:
    return bool(args.datasheet or args.analysis or args.spec)


def _require_files(args: argparse.Namespace) -> None:
    """Without --kfgins-config: --imu, --gnss and a noise source are required."""
    missing = [o for o, v in (("--imu", args.imu), ("--gnss", args.gnss)) if not v]
    if not _has_model(args):
        missing.append("one of --datasheet, --analysis, --spec")
    if missing:
        raise ImunoiseError(f"navigate: the following arguments are required: "
                            f"{', '.join(missing)} (or --kfgins-config for a KF-GINS data set)")


def _kfgins(args: argparse.Namespace) -> Any:
    """The KF-GINS configuration of --kfgins-config (None without it); refuses the options
    it replaces."""
    path = getattr(args, "kfgins_config", None)
    if not path:
        return None
    clash = [o for o, v in (("--imu", args.imu), ("--gnss", args.gnss),
                            ("--config", args.config), ("--drive-json", args.drive_json),
                            ("--wheels", args.wheels),
                            ("--gnss-format", args.gnss_format not in (None, "auto")),
                            ("--gnss-time-base", args.gnss_time_base),
                            ("--gnss-sigma", args.gnss_sigma)) if v]
    if clash:
        raise ImunoiseError(f"--kfgins-config: {', '.join(clash)} cannot be combined with it "
                            "(the KF-GINS YAML gives the files, the lever arm and the initial "
                            "state)")
    from imunoise.nav import kfgins

    return kfgins.read_config(path)


def _kfgins_config(args: argparse.Namespace, kf: Any) -> tuple[Any, Any, Any, Any]:
    """(NavConfig, InitialState, Mounting, Heights) of a KF-GINS run (FRD body frame)."""
    from imunoise.geo.geoid import Heights
    from imunoise.nav.mounting import Mounting

    cfg = kf.nav_config(**({"layout": args.layout} if args.layout else {}))
    kw: dict[str, Any] = {"body_frame": "frd", **_mounting_overrides(args)}
    return cfg, kf.initial_state(), Mounting(**kw), Heights()


def _mounting_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The Mounting fields the command line sets (--mounting-rpy, the time offsets)."""
    kw: dict[str, Any] = {}
    if args.mounting_rpy is not None:
        kw["rpy"] = tuple(x * DEG for x in args.mounting_rpy)
    if args.imu_time_offset is not None:
        kw["imu_time_offset_s"] = args.imu_time_offset
    if args.gnss_time_offset is not None:
        kw["gnss_time_offset_s"] = args.gnss_time_offset
    return kw


def _extra_writers(args: argparse.Namespace, source: str) -> list[Any]:
    """The writers of --nav-out, --pos-out, --geojson-out, --kml-out."""
    from imunoise.nav import trajectory_formats as tf

    week = getattr(args, "gps_week", None)
    every = getattr(args, "track_every", None) or 1
    out = []
    for fmt in ("nav", "pos", "geojson", "kml"):
        path = getattr(args, f"{fmt}_out", None)
        if path:
            out.append(tf.open_writer(fmt, path, week=week, every=every, source=source))
    return out


class _Writers:
    """traj.csv's writer and the extra format writers, fed and finished together."""

    def __init__(self, main: Any, extra: list[Any]) -> None:
        self.main, self.extra = main, extra
        self.extra_paths: dict[str, str] = {}

    def write(self, chunk: Any, err: Any) -> None:
        self.main.write(chunk, err)
        for w in self.extra:
            w.write(chunk)

    def close(self) -> Any:
        path = self.main.close()
        for w in self.extra:
            self.extra_paths[w.kind] = str(w.close())
        return path

    def abort(self) -> None:
        self.main.abort()
        for w in self.extra:
            w.abort()


def _read_gnss(io: Any, args: argparse.Namespace, heights: Any) -> Any:
    """The GNSS file in the format and time base asked for (``--gnss-format``,
    ``--gnss-time-base``, ``--gnss-sigma``); skipped receiver records are printed as
    ``imunoise: warning: ...`` lines."""
    import warnings

    from imunoise.nav.gnss_formats import GnssFormatWarning

    sigma = getattr(args, "gnss_sigma", None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", GnssFormatWarning)
        gnss = io.read_gnss(args.gnss, heights=heights,
                            fmt=getattr(args, "gnss_format", None) or "auto",
                            time_base=getattr(args, "gnss_time_base", None),
                            default_sigma=None if sigma is None else tuple(sigma))
    for w in caught:
        if issubclass(w.category, GnssFormatWarning):
            print(f"imunoise: warning: {w.message}", file=sys.stderr)
        else:  # pragma: no cover - other warnings keep their normal route
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    return gnss


def _ahead(it: Any, depth: int = 1) -> Any:
    """Items of ``it``, produced by a worker thread up to ``depth`` ahead: the filter (whose
    compiled loop releases the GIL) runs while the caller writes the previous chunk. An
    exception of the worker is raised here; closing early stops the worker."""
    import queue
    import threading

    q: queue.Queue[tuple[str, Any]] = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def work() -> None:
        try:
            for x in it:
                while not stop.is_set():
                    try:
                        q.put(("item", x), timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
            q.put(("end", None))
        except BaseException as exc:  # handed to the consumer
            q.put(("error", exc))

    th = threading.Thread(target=work, name="imunoise-filter", daemon=True)
    th.start()
    try:
        while True:
            kind, x = q.get()
            if kind == "end":
                break
            if kind == "error":
                raise x
            yield x
    finally:
        stop.set()
        th.join(timeout=5.0)


def _valid_fraction(result: Any) -> float | None:
    """The run's fraction of valid output epochs, from its note (the last chunk's counts)."""
    for w in result.warnings:
        if w.startswith("valid: "):
            bad, _, rest = w[7:].partition(" of ")
            return 1.0 - int(bad) / int(rest.split()[0])
    return 1.0 if result.valid is not None else None


class _Clock:
    """Wall time spent inside generators (reading, filtering) and in the writing."""

    def __init__(self) -> None:
        self.spent: dict[str, float] = {}
        self.samples = 0
        self.t_first = math.nan
        self.t_last = math.nan

    def add(self, key: str, dt: float) -> None:
        self.spent[key] = self.spent.get(key, 0.0) + dt

    def get(self, key: str) -> float:
        return self.spent.get(key, 0.0)

    def wrap(self, key: str, it: Any, counter: bool = False) -> Any:
        it = iter(it)
        while True:
            t0 = time.perf_counter()
            try:
                x = next(it)
            except StopIteration:
                self.add(key, time.perf_counter() - t0)
                return
            self.add(key, time.perf_counter() - t0)
            if counter:
                if self.samples == 0:
                    self.t_first = float(x.time[0])
                self.samples += int(x.time.size)
                self.t_last = float(x.time[-1])
            yield x


def _json_default(o: Any) -> Any:
    if isinstance(o, float) and not math.isfinite(o):  # pragma: no cover - cleaned before
        return None
    return str(o)


def _print_summary(doc: dict[str, Any], result: Any, summary: Any) -> None:
    r = doc["result"]
    print(f"imunoise navigate: {doc['duration_s']:.1f} s of IMU data ({doc['imu_epochs']} "
          f"epochs), {doc['gnss_fixes']} GNSS fixes, {doc['wheel_samples']} wheel samples")
    print(f"  layout {r['layout']} ({len(r['states'])} states), initialisation "
          f"{r['init_method']} at t = {r['init_time_s']:.2f} s"
          + (f", heading from the GNSS course at t = {r['heading_time_s']:.2f} s"
             if r["heading_time_s"] is not None else ""))
    print(f"  {r['n_epochs']} output epochs, t = {r['t0_s']:.2f} .. {r['t1_s']:.2f} s; "
          f"wrote {doc['out']}")
    print("  updates         accepted  rejected  numerical  skipped  mean NIS (dof)"
          "  down-weighted  recoveries")
    for s in r["stats"]:
        if s["n_accepted"] + s["n_rejected"] + s["n_numerical"] + s["n_skipped"] == 0:
            continue
        nis = "-" if s["nis_mean"] is None else f"{s['nis_mean']:.2f}"
        print(f"    {s['kind']:12s} {s['n_accepted']:9d} {s['n_rejected']:9d} "
              f"{s['n_numerical']:10d} {s['n_skipped']:8d}  {nis} ({s['dof']})"
              f"  {s.get('n_downweighted', 0):13d}  {s.get('n_recoveries', 0):10d}")
    f = r["final"]
    print(f"  final 1-sigma: position N,E,D [{_fmt3(f['sigma_pos'])}] m, velocity "
          f"[{_fmt3(f['sigma_vel'])}] m/s, attitude [{_fmt3(f['sigma_att'], 1 / DEG)}] deg")
    ts = doc["timing_s"]
    rate = doc["epochs_per_s"]
    print(f"  run time: filter {ts['filter']:.2f} s"
          + (f" ({rate:,.0f} epochs/s)" if rate else "")
          + f", reading {ts['read']:.2f} s, writing {ts['write']:.2f} s")
    for w in r["warnings"]:
        print(f"  note: {w}")
    vf = r.get("valid_fraction")
    print("  verdict: " + ("consistent" if r["consistent"] else
                           f"INCONSISTENT: {r['failure_reason']}")
          + ("" if vf is None else f" ({100 * vf:.1f} % of the output epochs valid)"))
    if summary is None:
        return
    from imunoise.nav import evaluate

    for line in evaluate.format_summary(summary):
        print("  " + line)


def add_parser(sub: Any) -> None:
    """Add the ``navigate`` command to the ``imunoise`` sub-command parser ``sub``."""
    p = sub.add_parser(
        "navigate", help="run the INS/GNSS/odometry filter over IMU, GNSS and wheel files",
        description="Run the loosely coupled INS/GNSS filter (with wheel odometry, NHC and "
                    "ZUPT) over imu.csv / gnss.csv / wheels.csv files (as written by "
                    "imunoise simulate drive) with the IMU noise of a datasheet, an analysis "
                    "or a spec; write traj.csv and print a summary (error statistics and NEES "
                    "with --truth).")
    p.add_argument("--kfgins-config", metavar="YAML_OR_DIR",
                   help="run a KF-GINS data set: its kf-gins.yaml (or the directory holding "
                        "it) gives the IMU file (header-less increments, FRD), the GNSS file "
                        "(7/13 columns), start/end time, initial state and std, the imunoise "
                        "noise block and antlever; replaces --imu, --gnss, --config and the "
                        "noise source (--datasheet/--analysis/--spec still override the noise "
                        "model). Relative paths: the current directory, then the YAML's "
                        "directory, then its parent")
    p.add_argument("--imu", help="IMU file: time [s], gyro_x..z, accel_x..z "
                                 "(or dtheta_x..z, dv_x..z) with units")
    p.add_argument("--gnss", help="GNSS file: imunoise CSV (time, lat, lon, h, "
                                                 "sigma_e/n/u, optional v_e/n/u, "
                                                 "sigma_ve/vn/vu), RTKLIB .pos, NMEA or UBX")
    p.add_argument("--gnss-format", choices=("auto", "csv", "rtklib", "nmea", "ubx"),
                   default="auto",
                   help="format of --gnss (default auto: by content: UBX sync bytes, an RTKLIB "
                        "'%%' header, NMEA '$G' sentences, else the imunoise CSV)")
    p.add_argument("--gnss-time-base", choices=("gps_sow", "gps"),
                   help="time base of the IMU file, for RTKLIB/NMEA/UBX GNSS files: gps_sow "
                        "(default: GPS seconds of week, continued across a week rollover) or "
                        "gps (seconds since 1980-01-06); UTC stamps get the leap seconds")
    p.add_argument("--gnss-sigma", nargs=2, type=float, metavar=("H", "V"),
                   help="NMEA only: 1-sigma (m) of the horizontal axes and of the height for "
                        "fixes without a GST sentence (HDOP is not turned into a sigma)")
    p.add_argument("--wheels", help="wheel-speed file: time, v_fl/v_fr/v_bl/v_br (any subset), "
                                    "optional steer")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--datasheet", metavar="NAME", help="a bundled datasheet (imunoise "
                                                         "datasheets) or a datasheet TOML")
    src.add_argument("--analysis", metavar="JSON", help="an imunoise analyze --json document")
    src.add_argument("--spec", metavar="TOML", help="a noise spec TOML (see README)")
    p.add_argument("--config", metavar="TOML", help="nav configuration (imunoise.nav.config "
                                                    "schema); overrides --drive-json")
    p.add_argument("--drive-json", metavar="JSON", help="drive.json of imunoise simulate drive: "
                                                        "lever arms, wheelbase, track, frames")
    p.add_argument("--layout", choices=("ins15", "ins21"), help="error-state layout "
                                                                "(overrides the config)")
    p.add_argument("--out", required=True, help="output trajectory CSV (traj.csv)")
    p.add_argument("--truth", help="truth file (time + position; velocity and attitude "
                                   "optional): error statistics and NEES; a KF-GINS .nav "
                                   "(truth.nav: 11 header-less columns) is found by content")
    p.add_argument("--nav-out", metavar="FILE", help="also write the trajectory as a KF-GINS "
                                                     ".nav file (week time lat lon h vn ve vd "
                                                     "roll pitch yaw)")
    p.add_argument("--pos-out", metavar="FILE", help="also write the trajectory as an RTKLIB "
                                                     ".pos solution (llh, GPST week tow)")
    p.add_argument("--geojson-out", metavar="FILE", help="also write the track as an RFC 7946 "
                                                         "GeoJSON LineString")
    p.add_argument("--kml-out", metavar="FILE", help="also write the track as a KML 2.2 "
                                                     "LineString")
    p.add_argument("--track-every", type=int, metavar="N",
                   help="GeoJSON/KML: every N-th output epoch (and the last; default 1)")
    p.add_argument("--gps-week", type=int, metavar="WEEK",
                   help="GPS week of the time stamps (seconds of week) for --nav-out and "
                        "--pos-out (default: 0, unknown)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--mounting-rpy", nargs=3, type=float, metavar=("ROLL", "PITCH", "YAW"),
                   help="IMU-to-body rotation, deg (C_bs = Rz Ry Rx; applied after the "
                        "[mounting] axes of --config; overrides its rpy_deg)")
    p.add_argument("--imu-time-offset", type=float, metavar="S",
                   help="added to the IMU stamps: t_true = t_file + S (stamps 0.125 s late: "
                        "-0.125); overrides [mounting] imu_time_offset_s")
    p.add_argument("--gnss-time-offset", type=float, metavar="S",
                   help="added to the GNSS stamps: t_true = t_file + S")
    p.add_argument("--smooth", action="store_true",
                   help="post-process with a Rauch-Tung-Striebel smoother over the forward "
                        "filter (the trajectory written is the smoothed one)")
    p.add_argument("--allow-inconsistent", action="store_true",
                   help="exit 0 even when the solution is inconsistent with its covariance "
                        "(default: exit status 3)")
    p.set_defaults(func=navigate)
