"""Options and helpers shared by the ``imunoise`` commands: the recording-loader options,
the noise-model source options (datasheet, analysis JSON, spec TOML), tau grids, JSON
output.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from imunoise.errors import ImunoiseError

__all__ = ["TIME_UNITS", "add_loader_options", "add_stat_options", "dumps", "fmt",
           "load_from_args", "model_from_args", "parse_taus", "progress_printer", "read_toml",
           "write_json"]

TIME_UNITS = ("s", "ms", "us", "ns")


def add_loader_options(p: argparse.ArgumentParser) -> None:
    """Add the recording-loader options shared by every command that reads a recording."""
    g = p.add_argument_group("recording loader options")
    g.add_argument("--rate", type=float, help="sample rate, Hz (default: from the time column)")
    g.add_argument("--time-column", help="time column name or index (default: auto-detect)")
    g.add_argument("--time-unit", choices=TIME_UNITS,
                   help="unit of the time column when the header gives none (default s; "
                        "integer stamps: inferred from their magnitude and spacing, with a "
                        "warning); must agree with the header's unit")
    g.add_argument("--columns", help="channels to use, NAME,NAME,.. or indices "
                                     "(default: every non-time column)")
    g.add_argument("--gyro-unit", help="unit of every gyro channel without one in the header: "
                                       "any angular rate (rad/s, deg/s, dps, mdps, mrad/s, "
                                       "deg/h, ...); must agree with a header unit")
    g.add_argument("--accel-unit", help="unit of every accelerometer channel without one in the "
                                        "header: any acceleration (m/s^2, g, mg, ug, mGal, "
                                        "...); must agree with a header unit")
    g.add_argument("--units", help="per-channel units, NAME=UNIT,.. (must agree with a header "
                                   "unit)")
    g.add_argument("--kinds", help="per-channel kinds, NAME=gyro|accel|other,..")
    g.add_argument("--gaps", choices=("refuse", "split", "fill"), default="refuse",
                   help="what to do with dropped samples: refuse (default), split into "
                        "gap-free segments, or fill by interpolation")
    g.add_argument("--topic", help="ROS bags: the sensor_msgs/msg/Imu topic to read (needed "
                                   "when the bag has several)")


#: ``--stream`` choices and what :func:`imunoise.recording.load` is given for each.
STREAM_CHOICES: dict[str, bool | str] = {"auto": "auto", "yes": True, "no": False}


def load_from_args(args: argparse.Namespace) -> Any:
    """Load the recording named by ``args.recording`` (or the bundled example).

    A command that can analyse a recording larger than memory has a ``--stream`` option
    (``args.stream``); the others always get an in-memory :class:`~imunoise.recording.Recording`.
    """
    from imunoise import recording
    from imunoise.recording.options import index_or_name, parse_columns, parse_pairs

    path = args.recording if args.recording else recording.example_path()
    columns = parse_columns(args.columns, "--columns")
    time_column = index_or_name(args.time_column, "--time-column") if args.time_column else None
    with warnings.catch_warnings():
        # the loader also emits its findings as RecordingWarning; the CLI prints rec.warnings
        warnings.simplefilter("ignore", recording.RecordingWarning)
        return recording.load(
            path, rate=args.rate, time_column=time_column, time_unit=args.time_unit,
            columns=columns, gyro_unit=args.gyro_unit, accel_unit=args.accel_unit,
            units=parse_pairs(args.units, "--units") or None,
            kinds=parse_pairs(args.kinds, "--kinds") or None,
            gaps=args.gaps, topic=getattr(args, "topic", None) or None,
            stream=STREAM_CHOICES[getattr(args, "stream", None) or "no"],
        )


def parse_taus(text: str) -> str | int | np.ndarray:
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


def fmt(v: float) -> str:
    return f"{v:11.4e}" if np.isfinite(v) else f"{'-':>11}"


def dumps(doc: Any) -> str:
    """JSON text with compact matrices (see :func:`imunoise.exports.dumps_compact`)."""
    from imunoise.exports import dumps_compact

    return dumps_compact(doc)


def write_json(doc: dict[str, Any], target: str) -> None:
    text = dumps(doc)
    if target == "-":
        print(text)
    else:
        Path(target).write_text(text + "\n", encoding="utf-8")
        print(f"imunoise: wrote {target}", file=sys.stderr)


def progress_printer(label: str) -> Any:
    def progress(frac: float) -> None:
        print(f"imunoise: {label} {100 * frac:5.1f} %", file=sys.stderr, flush=True)
    return progress


def read_toml(path: str, what: str) -> dict[str, Any]:
    import tomllib

    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ImunoiseError(f"{path}: not a valid TOML {what}: {exc}") from None


def read_json(path: str) -> Any:
    """A JSON document from a file; an error naming the file and line otherwise."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ImunoiseError(f"{path}: not a JSON document (line {exc.lineno}: "
                            f"{exc.msg})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ImunoiseError(f"{path}: cannot read: {exc}") from None


def model_from_args(args: argparse.Namespace) -> Any:
    from imunoise.specs import sources

    if args.datasheet:
        return sources.from_datasheet(args.datasheet)
    if args.analysis:
        return sources.from_analysis(read_json(args.analysis), label=args.analysis)
    return sources.from_spec(read_toml(args.spec, "spec"), label=args.spec)


def add_stat_options(p: argparse.ArgumentParser, default_stats: str) -> None:
    p.add_argument("--stats", default=default_stats,
                   help="comma-separated statistics: adev, oadev, mdev, tdev, hdev, ohdev, "
                        f"totdev (default {default_stats})")
    p.add_argument("--taus", default="octave",
                   help="octave (default), decade (1-2-4), all, N points per decade, or "
                        "seconds t1,t2,..")
    p.add_argument("--confidence", type=float, default=0.683,
                   help="two-sided confidence level of the intervals (default 0.683)")
    p.add_argument("--edf", choices=("greenhall", "sampled", "spectral"), default=None,
                   help="EDF model of the intervals (default: the mode's): greenhall (as "
                        "Stable32), sampled (Greenhall's sums for exactly sampled phase) or "
                        "spectral (exact for rate data with the identified noise profile)")
    p.add_argument("--mode", choices=("imu", "stable32"), default="imu",
                   help="interval model: imu (default; honest for IMU rate data: spectral EDF, "
                        "exact distribution at few terms, noise type only where the data "
                        "resolve it) or stable32 (reproduces Stable32's tables)")
    p.add_argument("--json", metavar="OUT", help="also write the result as JSON (- = stdout)")
