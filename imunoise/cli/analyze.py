"""``imunoise analyze``: Allan family and noise terms of every channel, JSON, Kalibr, report.

Several recordings (``imunoise analyze A B C ...``, or one with ``--out-dir``): see
:mod:`imunoise.cli.analyze_many`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from imunoise.cli import analyze_many
from imunoise.cli._common import (
    STREAM_CHOICES,
    add_loader_options,
    add_stat_options,
    load_from_args,
    parse_taus,
    progress_printer,
    write_json,
)

__all__ = ["add_parser"]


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


def _many(args: argparse.Namespace) -> bool:
    """Whether the command analyses a batch: several recordings, or a batch option given."""
    return (len(args.recording) > 1 or bool(args.out_dir) or bool(args.dask_scheduler)
            or args.each_kalibr or args.each_report)


def _cmd_analyze(args: argparse.Namespace) -> int:
    if _many(args):
        from imunoise.cli import analyze_many

        return analyze_many.run(args)
    args.recording = args.recording[0] if args.recording else None
    rec = load_from_args(args)
    try:
        return _analyze_one(args, rec)
    finally:
        rec_close = getattr(rec, "close", None)  # a streamed recording's spool files
        if rec_close is not None:
            rec_close()


def _analyze_one(args: argparse.Namespace, rec: Any) -> int:
    from imunoise import pipeline as analysis

    stats = [s.strip().lower() for s in args.stats.split(",") if s.strip()]
    big = rec.n_samples * rec.n_channels > 2_000_000
    an = analysis.analyze(rec, stats, taus=parse_taus(args.taus), confidence=args.confidence,
                          fit_stat=args.fit_stat, edf=args.edf,
                          mode=getattr(args, "mode", None),
                          progress=progress_printer("analyze") if big else None)
    if args.json:
        write_json(an.to_dict(), args.json)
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


def add_parser(sub: Any) -> None:
    """Add the ``analyze`` command to the subparsers ``sub``."""
    z = sub.add_parser("analyze", help="characterize a static recording: Allan family and "
                                       "noise terms (five-term fit, read-out, filter model)",
                       description="Load, compute the Allan family and fit the noise terms of "
                                   "every channel.")
    z.add_argument("recording", nargs="*",
                   help="recording file(s) (CSV/TSV/text, .npy, .npz, or a ROS bag: .bag, "
                        ".mcap, .db3 or a ROS2 bag directory, see --topic; default: bundled "
                        "example); several: each analysed with the same options, a summary "
                        "table, --report the comparison report")
    add_loader_options(z)
    add_stat_options(z, "oadev")
    z.add_argument("--fit-stat", default="oadev", choices=("oadev", "adev", "totdev"),
                   help="the statistic the noise terms are fitted to (default oadev)")
    z.add_argument("--kalibr", metavar="IMU_YAML", help="also write Kalibr's imu.yaml")
    z.add_argument("--report", metavar="HTML", help="also write the interactive HTML report "
                                                    "(several recordings: the comparison "
                                                    "report)")
    z.add_argument("--datasheet", metavar="NAME",
                   help="overlay this datasheet's figures in the report for comparison")
    z.add_argument("--stream", choices=tuple(STREAM_CHOICES), default="auto",
                   help="read the recording in chunks with bounded memory: auto (default: when "
                        "its float64 samples would exceed 512 MiB and the format streams: "
                        ".npy and text), yes, no")
    analyze_many.add_options(z)
    z.set_defaults(func=_cmd_analyze)
