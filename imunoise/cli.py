"""The ``imunoise`` command line (an adapter: parse → library call → table/JSON).

Commands:

* ``imunoise allan [RECORDING] [loader options] [--stats ..] [--taus ..] [--confidence ..]
  [--json OUT]`` — the Allan family per channel (default recording: the bundled example).

Errors in the input are reported as one ``imunoise: error: ...`` line on stderr with exit
status 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from imunoise import __version__
from imunoise.analysis import allan_document, stat_unit
from imunoise.errors import ImunoiseError

__all__ = ["add_loader_options", "load_from_args", "main"]

_TIME_UNITS = ("s", "ms", "us", "ns")


def _pairs(text: str | None, option: str) -> dict[str, str] | None:
    """Parse ``NAME=VALUE,NAME=VALUE`` option text."""
    if text is None:
        return None
    out: dict[str, str] = {}
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if "=" not in part:
            raise ImunoiseError(f"{option}: expected NAME=VALUE pairs separated by commas, "
                                f"got {part!r}")
        key, value = part.split("=", 1)
        out[key.strip()] = value.strip()
    return out


def _index_or_name(text: str) -> str | int:
    text = text.strip()
    return int(text) if text.lstrip("-").isdigit() else text


def add_loader_options(p: argparse.ArgumentParser) -> None:
    """Add the recording-loader options shared by every command that reads a recording."""
    g = p.add_argument_group("recording loader options")
    g.add_argument("--rate", type=float, help="sample rate, Hz (default: from the time column)")
    g.add_argument("--time-column", help="time column name or index (default: auto-detect)")
    g.add_argument("--time-unit", choices=_TIME_UNITS, default="s",
                   help="unit of the time column (integer ms/us/ns timestamps), default s")
    g.add_argument("--columns", help="channels to use, NAME,NAME,.. or indices "
                                     "(default: every non-time column)")
    g.add_argument("--gyro-unit", help="unit of every gyro channel (rad/s, deg/s, dps, mdps, "
                                       "deg/h)")
    g.add_argument("--accel-unit", help="unit of every accelerometer channel (m/s^2, g, mg, ug)")
    g.add_argument("--units", help="per-channel units, NAME=UNIT,..")
    g.add_argument("--kinds", help="per-channel kinds, NAME=gyro|accel|other,..")
    g.add_argument("--gaps", choices=("refuse", "split", "fill"), default="refuse",
                   help="what to do with dropped samples: refuse (default), split into "
                        "gap-free segments, or fill by interpolation")


def load_from_args(args: argparse.Namespace) -> Any:
    """Load the recording named by ``args.recording`` (or the bundled example)."""
    from imunoise import recording

    path = args.recording if args.recording else recording.example_path()
    columns = None
    if args.columns:
        columns = [_index_or_name(c) for c in args.columns.split(",") if c.strip()]
    time_column = _index_or_name(args.time_column) if args.time_column else None
    with warnings.catch_warnings():
        # the loader also emits its findings as RecordingWarning; the CLI prints rec.warnings
        warnings.simplefilter("ignore", recording.RecordingWarning)
        return recording.load(
            path, rate=args.rate, time_column=time_column, time_unit=args.time_unit,
            columns=columns, gyro_unit=args.gyro_unit, accel_unit=args.accel_unit,
            units=_pairs(args.units, "--units"), kinds=_pairs(args.kinds, "--kinds"),
            gaps=args.gaps,
        )


def _parse_taus(text: str) -> str | int | np.ndarray:
    t = text.strip().lower()
    if t in ("octave", "decade", "all"):
        return t
    if t.isdigit():
        return int(t)
    try:
        return np.array([float(v) for v in t.split(",") if v.strip()])
    except ValueError:
        raise ImunoiseError(f"--taus: expected octave, decade, all, a number of points per "
                            f"decade or a comma-separated list of seconds, got {text!r}") from None


def _fmt(v: float) -> str:
    return f"{v:11.4e}" if np.isfinite(v) else f"{'-':>11}"


def _print_tables(rec: Any, aset: Any, out: Any) -> None:
    print(f"# {rec.source}: {rec.n_samples} samples x {rec.n_channels} channels "
          f"at {rec.rate_hz:g} Hz ({rec.n_samples / rec.rate_hz:g} s)", file=out)
    for w in rec.warnings:
        print(f"# warning: {w}", file=out)
    for j, name in enumerate(rec.names):
        for res in aset:
            unit = stat_unit(res.stat, rec.units[j])
            print(f"\n{name} ({rec.kinds[j]}) {res.stat.upper()} [{unit}], "
                  f"{res.confidence:g} confidence", file=out)
            print(f"{'tau [s]':>11} {'m':>9} {'deviation':>11} {'ci_low':>11} "
                  f"{'ci_high':>11} {'edf':>10} {'alpha':>5}", file=out)
            for i in range(res.taus.size):
                print(f"{_fmt(res.taus[i])} {int(res.m[i]):9d} {_fmt(res.deviation[i, j])} "
                      f"{_fmt(res.ci_low[i, j])} {_fmt(res.ci_high[i, j])} "
                      f"{res.edf[i, j]:10.4g} {int(res.alpha[i, j]):5d}", file=out)


def _cmd_allan(args: argparse.Namespace) -> int:
    from imunoise import allan

    rec = load_from_args(args)
    stats = [s.strip().lower() for s in args.stats.split(",") if s.strip()]
    taus = _parse_taus(args.taus)
    big = rec.n_samples * rec.n_channels * len(stats) > 5_000_000
    progress = None
    if big:
        def progress(frac: float) -> None:
            print(f"imunoise: allan {100 * frac:5.1f} % of channels done", file=sys.stderr,
                  flush=True)
    segments = getattr(rec, "segments", ((0, rec.n_samples),))
    if len(segments) > 1:
        print(f"imunoise: {len(segments)} gap-free segments; statistics pooled over them",
              file=sys.stderr)
    aset = allan.deviations(rec.data, rec.rate_hz, stats, taus=taus,
                            confidence=args.confidence, progress=progress,
                            segments=segments if len(segments) > 1 else None, edf=args.edf)
    if args.json:
        _write_json(allan_document(rec, aset), args.json)
    if args.json != "-":
        _print_tables(rec, aset, sys.stdout)
    return 0


def dumps(doc: Any) -> str:
    """JSON text with compact matrices (see :func:`imunoise.exports.dumps_compact`)."""
    from imunoise.exports import dumps_compact

    return dumps_compact(doc)


def _write_json(doc: dict[str, Any], target: str) -> None:
    text = dumps(doc)
    if target == "-":
        print(text)
    else:
        Path(target).write_text(text + "\n", encoding="utf-8")
        print(f"imunoise: wrote {target}", file=sys.stderr)


def _progress_printer(label: str) -> Any:
    def progress(frac: float) -> None:
        print(f"imunoise: {label} {100 * frac:5.1f} %", file=sys.stderr, flush=True)
    return progress


def _print_noise(an: Any, out: Any) -> None:
    from imunoise.constants import DEG, HOUR, MICRO_G

    rec = an.recording
    print(f"# {rec.source}: {rec.n_samples} samples x {rec.n_channels} channels at "
          f"{rec.rate_hz:g} Hz; noise terms fitted to {an.fit_stat.upper()}", file=out)
    for w in rec.warnings:
        print(f"# warning: {w}", file=out)
    for ch in an.channels:
        ft, ro, fm = ch.five_term, ch.readout, ch.model
        print(f"\n{ch.name} ({ch.kind}) [{ch.unit}]", file=out)
        if ch.kind == "gyro":
            conv = [("N", ft.N, ft.N_std, ro.N, 60.0 / DEG, "deg/sqrt(h)"),
                    ("B", ft.B, ft.B_std, ro.B, HOUR / DEG, "deg/h"),
                    ("K", ft.K, ft.K_std, ro.K, HOUR * 60.0 / DEG, "deg/h/sqrt(h)")]
        elif ch.kind == "accel":
            conv = [("N", ft.N, ft.N_std, ro.N, 60.0, "m/s/sqrt(h)"),
                    ("B", ft.B, ft.B_std, ro.B, 1.0 / MICRO_G, "ug"),
                    ("K", ft.K, ft.K_std, ro.K, 60.0, "m/s^2/sqrt(h)")]
        else:
            conv = [("N", ft.N, ft.N_std, ro.N, 1.0, "U/sqrt(Hz)"),
                    ("B", ft.B, ft.B_std, ro.B, 1.0, "U"),
                    ("K", ft.K, ft.K_std, ro.K, 1.0, "U/sqrt(s)")]
        si = {"N": f"{ch.unit}/sqrt(Hz)", "B": ch.unit, "K": f"{ch.unit}/sqrt(s)"}
        print(f"  {'term':4} {'five-term fit (SI)':>28} {'read-out (SI)':>13}   "
              f"{'fit in datasheet units':>30}", file=out)
        for name, val, std, rd, factor, label in conv:
            rd_s = f"{rd:13.4e}" if rd is not None else f"{'-':>13}"
            print(f"  {name:4} {val:12.4e} ± {std:10.3e} {si[name]:>3} {rd_s}   "
                  f"{val * factor:12.4g} ± {std * factor:9.3g} {label}", file=out)
        gms = ", ".join(f"(sigma {s:.3e}, tau_c {t:.3g} s)" for s, t in fm.gauss_markov)
        print(f"  filter model: white {fm.white:.4e}, GM [{gms}], random walk "
              f"{fm.random_walk:.4e}, quantization {fm.quantization:.3e}; max |log10 err| "
              f"{fm.quality.max_log10_error:.3f}, inside CI "
              f"{100 * fm.quality.fraction_inside_ci:.0f} %", file=out)
        for w in ch.warnings:
            print(f"  warning: {w}", file=out)


def _cmd_analyze(args: argparse.Namespace) -> int:
    from imunoise import analysis

    rec = load_from_args(args)
    stats = [s.strip().lower() for s in args.stats.split(",") if s.strip()]
    big = rec.n_samples * rec.n_channels > 2_000_000
    an = analysis.analyze(rec, stats, taus=_parse_taus(args.taus), confidence=args.confidence,
                          fit_stat=args.fit_stat, edf=args.edf,
                          progress=_progress_printer("analyze") if big else None)
    if args.json:
        _write_json(an.to_dict(), args.json)
    if args.kalibr:
        Path(args.kalibr).write_text(analysis.kalibr_yaml(an), encoding="utf-8")
        print(f"imunoise: wrote {args.kalibr}", file=sys.stderr)
    if args.report:
        from imunoise import report

        overlay = None
        if args.datasheet:
            overlay = report.overlay_from_datasheet(args.datasheet)
        Path(args.report).write_text(report.render(an, overlay=overlay), encoding="utf-8")
        print(f"imunoise: wrote {args.report}", file=sys.stderr)
    if args.json != "-":
        _print_noise(an, sys.stdout)
    return 0


def _cmd_units(args: argparse.Namespace) -> int:
    from imunoise import units

    if args.json:
        q = units.parse(args.value, args.kind)
        doc = {"text": q.text, "kind": q.kind, "value_si": q.value_si, "si_unit": q.si_unit,
               "number": q.number, "unit_text": q.unit_text, "qualifiers": list(q.qualifiers),
               "alternatives": [{"unit": a.unit, "value": a.value}
                                for a in units.alternatives(q.value_si, q.kind)]}
        print(json.dumps(doc, indent=1, allow_nan=False, ensure_ascii=False))
    else:
        print(units.describe(args.value, args.kind))
    return 0


def _read_toml(path: str, what: str) -> dict[str, Any]:
    import tomllib

    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ImunoiseError(f"{path}: not a valid TOML {what}: {exc}") from None


def _q_model(args: argparse.Namespace) -> Any:
    from imunoise import sources

    if args.datasheet:
        return sources.from_datasheet(args.datasheet)
    if args.analysis:
        try:
            doc = json.loads(Path(args.analysis).read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ImunoiseError(f"{args.analysis}: not a JSON document (line {exc.lineno}: "
                                f"{exc.msg})") from None
        return sources.from_analysis(doc, label=args.analysis)
    return sources.from_spec(_read_toml(args.spec, "spec"), label=args.spec)


def _cmd_q(args: argparse.Namespace) -> int:
    import math

    from imunoise import exports, process_noise
    from imunoise.constants import DEG

    if not (args.dt > 0 and math.isfinite(args.dt)):
        raise ImunoiseError(f"--dt: the filter step must be a finite time > 0 s, got {args.dt}")
    model = _q_model(args)
    nominal = process_noise.Nominal(latitude=args.latitude * DEG)
    esm = process_noise.build(model, layout=args.layout, dt=args.dt, nominal=nominal,
                              ramp="ignore" if args.ignore_ramp else "error")
    fmt = args.format
    if fmt == "npz" and not args.out:
        raise ImunoiseError("--format npz writes a binary file: give --out FILE.npz")
    payload = exports.render_q(esm, fmt)
    if args.out:
        Path(args.out).write_bytes(payload)
        print(f"imunoise: wrote {args.out}", file=sys.stderr)
    else:
        sys.stdout.write(payload.decode("utf-8"))
    for w in dict.fromkeys(esm.warnings):  # unique, in order
        print(f"imunoise: note: {w}", file=sys.stderr)
    return 0


def _cmd_datasheets(args: argparse.Namespace) -> int:
    from imunoise import datasheet, datasheet_text

    if args.action is None:
        if args.name:
            raise ImunoiseError(f"datasheets: unexpected {args.name!r}; use "
                                f"'imunoise datasheets show {args.name}'")
        sheets = datasheet.all_datasheets()
        if args.json:
            print(dumps([d.summary_dict() for d in sheets]))
        else:
            print(datasheet_text.format_list(sheets))
        return 0
    if not args.name:
        raise ImunoiseError("datasheets show: give a datasheet NAME (see 'imunoise datasheets')")
    ds = datasheet.load(args.name)
    if args.json:
        doc = ds.to_dict()
        doc["noise_model"] = datasheet.to_noise_model(ds).to_dict()
        print(dumps(doc))
    else:
        print(datasheet_text.format_show(ds))
    return 0


def _cmd_serve(args: argparse.Namespace) -> int:
    try:
        import uvicorn

        from service.app import create_app
        from service.settings import Settings
    except ImportError as exc:  # pragma: no cover - the service dependencies are required
        raise ImunoiseError(f"serve: the web service needs its dependencies ({exc.name})") \
            from None
    for name in ("workers", "max_queue", "max_attempts"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise ImunoiseError(f"--{name.replace('_', '-')}: must be >= 1, got {value}")
    for name in ("job_timeout", "max_upload_mb"):
        value = getattr(args, name)
        if value is not None and not value >= 0:
            raise ImunoiseError(f"--{name.replace('_', '-')}: must be >= 0, got {value}")
    settings = Settings.from_env(data_dir=args.data_dir, workers=args.workers,
                                 dask_scheduler=args.dask, max_queue=args.max_queue,
                                 job_timeout=args.job_timeout, max_attempts=args.max_attempts,
                                 max_upload_mb=args.max_upload_mb)
    where = (f"dask {settings.dask_scheduler}" if settings.dask_scheduler
             else f"{settings.workers} worker processes")
    print(f"imunoise: serving on http://{args.host}:{args.port} (data in "
          f"{settings.data_dir.resolve()}, {where})", file=sys.stderr, flush=True)
    uvicorn.run(create_app(settings), host=args.host, port=args.port, log_level="warning")
    return 0


def _add_stat_options(p: argparse.ArgumentParser, default_stats: str) -> None:
    p.add_argument("--stats", default=default_stats,
                   help="comma-separated statistics: adev, oadev, mdev, tdev, hdev, ohdev, "
                        f"totdev (default {default_stats})")
    p.add_argument("--taus", default="octave",
                   help="octave (default), decade (1-2-4), all, N points per decade, or "
                        "seconds t1,t2,..")
    p.add_argument("--confidence", type=float, default=0.683,
                   help="two-sided confidence level of the intervals (default 0.683)")
    p.add_argument("--edf", choices=("greenhall", "sampled"), default="greenhall",
                   help="EDF model of the intervals: greenhall (as Stable32, default) or "
                        "sampled (exact for rate data: phase points are exact samples)")
    p.add_argument("--json", metavar="OUT", help="also write the result as JSON (- = stdout)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``imunoise`` command."""
    p = argparse.ArgumentParser(prog="imunoise", description=__doc__.split("\n")[0])
    p.add_argument("--version", action="version", version=f"imunoise {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    a = sub.add_parser("allan", help="Allan-family deviations with confidence intervals",
                       description="Allan-family deviations of every channel of a static "
                                   "recording, with chi-square confidence intervals.")
    a.add_argument("recording", nargs="?",
                   help="recording file (CSV/TSV/text, .npy, .npz; default: bundled example)")
    add_loader_options(a)
    _add_stat_options(a, "oadev")
    a.set_defaults(func=_cmd_allan)
    z = sub.add_parser("analyze", help="characterize a static recording: Allan family and "
                                       "noise terms (five-term fit, read-out, filter model)",
                       description="Load, compute the Allan family and fit the noise terms of "
                                   "every channel.")
    z.add_argument("recording", nargs="?",
                   help="recording file (CSV/TSV/text, .npy, .npz; default: bundled example)")
    add_loader_options(z)
    _add_stat_options(z, "oadev")
    z.add_argument("--fit-stat", default="oadev", choices=("oadev", "adev", "totdev"),
                   help="the statistic the noise terms are fitted to (default oadev)")
    z.add_argument("--kalibr", metavar="IMU_YAML", help="also write Kalibr's imu.yaml")
    z.add_argument("--report", metavar="HTML", help="also write the interactive HTML report")
    z.add_argument("--datasheet", metavar="NAME",
                   help="overlay this datasheet's figures in the report for comparison")
    z.set_defaults(func=_cmd_analyze)
    u = sub.add_parser("units", help="read a datasheet figure as printed and convert it to SI",
                       description="Parse a value with its unit as vendors print it "
                                   "(e.g. \"0.15 deg/sqrt(hr)\", \"100 µg/√Hz rms\") for a "
                                   "given kind of quantity; print the SI value and the common "
                                   "alternative spellings.")
    u.add_argument("value", help="the figure as printed, quoted")
    u.add_argument("--kind", required=True,
                   help="arw, vrw, gyro_bias_instability, accel_bias_instability, rrw, "
                        "accel_random_walk, gyro_turn_on_bias, accel_turn_on_bias, "
                        "gyro_quantization, accel_quantization, gyro_rate_ramp, "
                        "accel_rate_ramp, scale_factor, correlation_time, ...")
    u.add_argument("--json", action="store_true", help="print JSON instead of text")
    u.set_defaults(func=_cmd_units)
    d = sub.add_parser("datasheets", help="the bundled datasheet library: list, or show one",
                       description="List the bundled IMU datasheets, or show one with its "
                                   "printed and SI values and consistency warnings.")
    d.add_argument("action", nargs="?", choices=("show",), help="show one datasheet")
    d.add_argument("name", nargs="?", help="datasheet name (with 'show')")
    d.add_argument("--json", action="store_true", help="print JSON")
    d.set_defaults(func=_cmd_datasheets)
    sv = sub.add_parser("serve", help="run the web service (HTTP API + report pages)",
                        description="Run the imunoise web service: upload recordings, get "
                                    "analyses, reports and Q over HTTP (OpenAPI at /docs).")
    sv.add_argument("--host", default="127.0.0.1", help="bind address (default 127.0.0.1)")
    sv.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    sv.add_argument("--data-dir", help="where uploads, results and the database live "
                                       "(default $IMUNOISE_DATA_DIR or ./imunoise-data)")
    sv.add_argument("--workers", type=int, help="analysis worker processes (default 2)")
    sv.add_argument("--dask", metavar="ADDRESS", help="run analyses on this dask.distributed "
                                                      "scheduler ($IMUNOISE_DASK_SCHEDULER)")
    sv.add_argument("--max-queue", type=int, help="jobs queued or running before uploads get "
                                                  "503 ($IMUNOISE_MAX_QUEUE, default 64)")
    sv.add_argument("--job-timeout", type=float, help="seconds before a local job is killed "
                                                      "($IMUNOISE_JOB_TIMEOUT, default 3600; 0 = "
                                                      "none)")
    sv.add_argument("--max-attempts", type=int, help="runs of a job across restarts "
                                                     "($IMUNOISE_MAX_ATTEMPTS, default 3)")
    sv.add_argument("--max-upload-mb", type=float, help="largest request body, MiB "
                                                        "($IMUNOISE_MAX_UPLOAD_MB, default 1024)")
    sv.set_defaults(func=_cmd_serve)
    q = sub.add_parser("q", help="continuous and discrete process-noise matrices (F, G, Qc, "
                                 "Phi, Qd, P0) of an INS error-state filter",
                       description="Build the INS error-state model of a noise source and "
                                   "discretize it exactly (Van Loan) for the filter step dt.")
    src = q.add_mutually_exclusive_group(required=True)
    src.add_argument("--datasheet", metavar="NAME", help="a bundled datasheet (imunoise "
                                                         "datasheets) or a datasheet TOML")
    src.add_argument("--analysis", metavar="JSON", help="an imunoise analyze --json document")
    src.add_argument("--spec", metavar="TOML", help="a noise spec TOML (see README)")
    q.add_argument("--dt", type=float, required=True, help="filter step, s")
    q.add_argument("--layout", choices=("ins15", "ins21"), default="ins15")
    q.add_argument("--format", choices=("json", "yaml", "npz", "csv", "kalibr", "kfgins",
                                        "matlab"), default="json")
    q.add_argument("--out", help="output file (default stdout; required for npz)")
    q.add_argument("--latitude", type=float, default=45.0,
                   help="latitude of the static nominal state, deg (default 45)")
    q.add_argument("--ignore-ramp", action="store_true",
                   help="drop a rate-ramp term (not realisable in a filter) instead of refusing")
    q.set_defaults(func=_cmd_q)
    from imunoise import cli_navigate, cli_simulate

    cli_simulate.add_parser(sub)
    cli_navigate.add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except ImunoiseError as exc:
        print(f"imunoise: error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"imunoise: error: no such file: {exc.filename}", file=sys.stderr)
        return 2
    except (IsADirectoryError, PermissionError) as exc:
        print(f"imunoise: error: cannot read {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head & co.
        sys.stdout = open(os.devnull, "w")  # silences the flush at exit
        return 0
    except KeyboardInterrupt:
        print("imunoise: interrupted", file=sys.stderr)
        return 130
