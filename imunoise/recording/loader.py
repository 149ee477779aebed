"""Loading static IMU recordings into validated, SI-unit, read-only :class:`Recording` objects.

This is an edge module: it reads files. Everything downstream works on :class:`Recording`.

Accepted formats
----------------
* Text: CSV, TSV, ``;``- or ``|``-separated, or runs of whitespace (the delimiter is detected from
  the first lines), optionally gzip-compressed (``rec.csv.gz``; detected by magic bytes). ``#``
  starts a comment (whole line or trailing). Blank lines are skipped. A UTF-8 BOM is ignored.
  The first non-comment line is a header when none of its fields is a number; a ``# a,b,c``
  comment line right before the data (``np.savetxt(header=...)`` style) is used as header when
  there is no other one. Without a header columns are named ``c0, c1, ...``.
* ``.npy``: a 1-D array (one column), a 2-D array (columns ``c0...``) or a structured array
  (its fields are the columns).
* ``.npz``: one 2-D (or 1-D) array under any key, optionally with a ``names`` and a ``units``
  1-D string array of one entry per column; or several equal-length 1-D arrays, used as columns
  in file order and named by their keys. Files are read with ``allow_pickle=False``.
* ROS bags (:mod:`imunoise.recording.rosbag`): a ROS1 ``.bag`` (starts with ``#ROSBAG V2.0``),
  a ROS2 bag directory (``metadata.yaml`` + ``.db3``/``.mcap``), or one ``.mcap`` (magic
  ``\\x89MCAP0\\r\\n``) or sqlite3 ``.db3`` file, recognised by content. One
  ``sensor_msgs/msg/Imu`` topic (``topic=``; needed when there are several) gives the channels
  ``gyro_x, gyro_y, gyro_z`` [rad/s] (``angular_velocity``) and ``accel_x, accel_y, accel_z``
  [m/s²] (``linear_acceleration``), timed by ``header.stamp`` as exact integer nanoseconds
  (the receive time, with a warning, when every stamp is zero). ``columns`` selects among the
  six; the unit, kind and time-column options do not apply to a bag and are refused.

Header fields carry units in brackets or parentheses (``gyro_x [deg/s]``, ``ax (m/s^2)``) or as a
known unit suffix after the last underscore (``wx_dps``, ``time_ns``, ``acc_x_mg``); the bare
name is kept (a suffix stays part of the name if stripping it would make two names equal).

Name rules (case-insensitive; ``. - / : space`` count as ``_``; a ``prefix_`` such as
``imu_`` or ``field.`` is allowed before the pattern):

* time: ``t, time, timestamp(s), time_stamp, stamp, sec(s), seconds, elapsed`` (+ unit suffix);
* gyro: ``gyro, gyr, gyros, gyroscope, omega, angular_velocity, angular_rate, ang_vel`` with an
  optional axis ``[_]x|y|z``, or ``g, w, rate`` with a required axis (``gx, wx, rate_x``);
* accel: ``accel, acc, accelerometer, acceleration, linear_acceleration, lin_acc,
  specific_force`` with optional axis, or ``a, f`` with a required axis (``ax, a_x, fx``);
* otherwise the unit decides (an angular-rate unit means gyro, an acceleration unit accel),
  else ``"other"``. ``kinds={name: kind}`` overrides all of this.

Units: the header unit, else ``units={name: unit}``, else ``gyro_unit`` / ``accel_unit`` by
kind. A unit given by option for a column whose header has one must agree with it (the same
factor to SI, e.g. ``dps`` and ``deg/s``); a disagreeing one is an error naming the column, both
units, the file and the option, never silently ignored or applied. A gyro or accel channel
without a unit is an error (no silent rad/s vs deg/s guess); gyro units are any angular rate and
accel units any acceleration the datasheet unit table reads (``mrad/s``, ``mGal`` ...; see
:mod:`imunoise.recording.units`). An ``"other"`` channel keeps its values and its unit string
(``"1"`` when none). Time: the same order, then ``time_unit``, which is one of s, ms, us, ns;
integer ms/us/ns timestamps are kept exact (int64) before scaling. A time column without any
unit is read as s, unless it holds only integers: then the unit is inferred from the stamps
(see :func:`integer_time_unit`: Unix-epoch magnitude, else the one unit whose median interval
gives 1 Hz to 100 kHz) with a warning naming the choice, and ambiguous or implausible integer
stamps are an error asking for ``time_unit``.

Read budgets: every reader stays within a :class:`~imunoise.recording.limits.ReadLimits`
(``limits=``; generous defaults, :data:`~imunoise.recording.limits.DEFAULT_LIMITS`, for the
command line; a server passes tighter ones): decompressed bytes, rows, columns, line, token,
header-field, blank-run and header lengths are counted while the file is streamed, and the
declared size of an array is checked before its data are read. A file over budget raises
:class:`~imunoise.errors.LimitExceededError` naming the file, the line, the limit and its value.
``.npy`` headers are read by a strict parser of the format numpy.save writes (no expressions,
no object dtypes).

Checks (text positions are 1-based file line numbers, arrays give 0-based row indices):
NaN/inf, too few samples, non-increasing timestamps and gaps (intervals > GAP_FACTOR x the median
interval; see ``gaps``) raise; a ``rate`` more than 1 % off the timestamps, constant channels and
saturation (a run of ``min(10, max(2, ceil(N / 100)))`` samples at the exact max or min) warn.
Warnings go to :attr:`Recording.warnings` and are also issued as :class:`RecordingWarning`.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import warnings as _warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from numbers import Integral, Real
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np

from imunoise.errors import (
    InputError,
    InsufficientDataError,
    RecordingError,
    UnsupportedFormatError,
)
from imunoise.recording import checks as _checks
from imunoise.recording import rosbag as _rosbag
from imunoise.recording import text as _textio
from imunoise.recording.limits import DEFAULT_LIMITS, ReadLimits
from imunoise.recording.rosbag import TopicInfo, list_topics
from imunoise.recording.units import (
    ACCEL_UNITS,
    GYRO_UNITS,
    KINDS,
    SI_UNITS,
    TIME_UNITS,
    agree,
    parse_unit,
    supported,
    unit_family,
)

if TYPE_CHECKING:
    from imunoise.recording.chunked import ChunkedRecording

__all__ = ["ACCEL_UNITS", "DEFAULT_LIMITS", "GAP_FACTOR", "GYRO_UNITS", "KINDS", "SI_UNITS",
           "TIME_UNITS", "ReadLimits", "Recording", "RecordingWarning", "TopicInfo",
           "example_path", "from_array", "infer_kind", "integer_time_unit", "list_topics",
           "load", "parse_unit"]

#: An interval longer than GAP_FACTOR x the median interval is a gap (dropped samples).
GAP_FACTOR: float = 1.5
_AXIS = r"_?[xyz]"
_GYRO_RE = re.compile(r"(?:^|_)(?:(?:gyro|gyr|gyros|gyroscope|omega|angular_velocity|angular_rate"
                      rf"|ang_vel|angvel)(?:{_AXIS})?|(?:g|w|rate){_AXIS})$")
_ACCEL_RE = re.compile(r"(?:^|_)(?:(?:accel|acc|accelerometer|acceleration|linear_acceleration"
                       rf"|lin_acc|specific_force)(?:{_AXIS})?|(?:a|f){_AXIS})$")
#: Plausible IMU sample rates for inferring the unit of integer stamps, Hz: [low, high).
STAMP_RATE_RANGE: tuple[float, float] = (1.0, 1e5)
#: Unix time of 2000-01-01 and 2100-01-01 UTC, s: integer stamps of this magnitude in some unit
#: are taken as Unix time in that unit.
_EPOCH_RANGE_S: tuple[float, float] = (946_684_800.0, 4_102_444_800.0)
_TICKS: tuple[tuple[str, int], ...] = (("s", 1), ("ms", 10**3), ("us", 10**6), ("ns", 10**9))
_UNIT_WORDS = {"s": "seconds", "ms": "milliseconds", "us": "microseconds", "ns": "nanoseconds"}
_TIME_RE = re.compile(r"(?:^|_)(?:t|time|times|timestamp|timestamps|time_stamp|stamp|sec|secs"
                      r"|seconds|elapsed)(?:_(?:s|ms|us|ns))?$")


class RecordingWarning(UserWarning):
    """Issued (and stored in :attr:`Recording.warnings`) for a suspicious but usable recording."""


@dataclass(frozen=True, eq=False)
class Recording:
    """A static IMU recording in SI units, validated and read-only.

    Attributes
    ----------
    rate_hz : float
        Sample rate, Hz (given, or 1 / median interval of the timestamps).
    names, kinds, units : tuple of str, one per channel
        Channel names, kinds (``"gyro"``, ``"accel"``, ``"other"``) and SI units (``"rad/s"``,
        ``"m/s^2"``, or the unit given for an ``"other"`` channel, ``"1"`` when none).
    data : ndarray, float64, shape (N, k)
        Samples, C-contiguous and read-only (a read-only view of the array given).
    time : ndarray, float64, shape (N,), or None
        Sample times, s, from the first sample; None when the source had no time column.
    warnings : tuple of str
        Everything suspicious found while loading.
    source : str
        File name (or ``"<array>"``).
    segments : tuple of (start, stop)
        Half-open row ranges of gap-free pieces; ``((0, N),)`` unless loaded with
        ``gaps="split"``. Per-segment statistics must not average across segment borders.
    """

    rate_hz: float
    names: tuple[str, ...]
    kinds: tuple[str, ...]
    units: tuple[str, ...]
    data: np.ndarray
    time: np.ndarray | None = None
    warnings: tuple[str, ...] = ()
    source: str = "<array>"
    segments: tuple[tuple[int, int], ...] = field(default=())

    def __post_init__(self) -> None:
        data = np.ascontiguousarray(self.data, dtype=np.float64)
        if data.ndim != 2:
            raise InputError(f"Recording.data must be 2-D (N, k), got shape {data.shape}")
        view = data.view()
        view.flags.writeable = False
        object.__setattr__(self, "data", view)
        n, k = data.shape
        for attr in ("names", "kinds", "units"):
            value = tuple(getattr(self, attr))
            if len(value) != k:
                raise InputError(f"Recording.{attr} has {len(value)} entries for {k} channels")
            object.__setattr__(self, attr, value)
        bad = [kd for kd in self.kinds if kd not in KINDS]
        if bad:
            raise InputError(f"Recording.kinds: unknown kind {bad[0]!r}; use one of {KINDS}")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise InputError(f"Recording.rate_hz must be finite and > 0, got {self.rate_hz}")
        if self.time is not None:
            t = np.ascontiguousarray(self.time, dtype=np.float64).view()
            if t.shape != (n,):
                raise InputError(f"Recording.time must have shape ({n},), got {t.shape}")
            t.flags.writeable = False
            object.__setattr__(self, "time", t)
        segs = tuple((int(a), int(b)) for a, b in self.segments) or ((0, n),)
        if any(not 0 <= a < b <= n for a, b in segs) or any(
                s[1] > nxt[0] for s, nxt in itertools.pairwise(segs)):
            raise InputError(f"Recording.segments {segs} are not ordered ranges within [0, {n}]")
        object.__setattr__(self, "segments", segs)
        object.__setattr__(self, "warnings", tuple(self.warnings))

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.data.shape[0])

    @property
    def n_channels(self) -> int:
        """Number of channels k."""
        return int(self.data.shape[1])

    def to_dict(self) -> dict[str, Any]:
        """Metadata (no samples) as JSON-ready builtins."""
        return {"rate_hz": self.rate_hz, "n_samples": self.n_samples, "names": list(self.names),
                "kinds": list(self.kinds), "units": list(self.units),
                "warnings": list(self.warnings), "segments": [list(s) for s in self.segments],
                "source": self.source}

    def __repr__(self) -> str:
        return (f"Recording(source={self.source!r}, rate_hz={self.rate_hz:g}, "
                f"n_samples={self.n_samples}, names={self.names}, kinds={self.kinds}, "
                f"units={self.units}, segments={len(self.segments)}, "
                f"warnings={len(self.warnings)})")


def _norm_name(name: str) -> str:
    n = re.sub(r"[\s.\-/:]+", "_", name.strip().lower()).strip("_%")
    return re.sub(r"_+", "_", n)


def infer_kind(name: str) -> str:
    """Channel kind by the module's name rules: ``"gyro"``, ``"accel"`` or ``"other"``."""
    n = _norm_name(name)
    return "gyro" if _GYRO_RE.search(n) else "accel" if _ACCEL_RE.search(n) else "other"


def example_path() -> Path:
    """Path of the bundled example recording ``imunoise/data/example_static.csv``.

    Written by ``examples/make_example_recording.py``: 100 Hz static 6-axis MEMS IMU.
    """
    return Path(str(resources.files("imunoise").joinpath("data", "example_static.csv")))


@overload
def load(path: str | os.PathLike[str], *, rate: float | None = None,
         time_column: str | int | None = None, time_unit: str | None = None,
         columns: Sequence[str | int] | None = None, gyro_unit: str | None = None,
         accel_unit: str | None = None, units: Mapping[str, str] | None = None,
         kinds: Mapping[str, str] | None = None, gaps: str = "refuse",
         min_samples: int = 16, limits: ReadLimits | None = None,
         topic: str | None = None, stream: Literal[False] = False,
         memory_limit: int = ..., spool_dir: str | os.PathLike[str] | None = None) -> Recording:
    ...


@overload
def load(path: str | os.PathLike[str], *, rate: float | None = None,
         time_column: str | int | None = None, time_unit: str | None = None,
         columns: Sequence[str | int] | None = None, gyro_unit: str | None = None,
         accel_unit: str | None = None, units: Mapping[str, str] | None = None,
         kinds: Mapping[str, str] | None = None, gaps: str = "refuse",
         min_samples: int = 16, limits: ReadLimits | None = None,
         topic: str | None = None, stream: bool | str,
         memory_limit: int = ..., spool_dir: str | os.PathLike[str] | None = None
         ) -> Recording | ChunkedRecording:
    ...


def load(path: str | os.PathLike[str], *, rate: float | None = None,
         time_column: str | int | None = None, time_unit: str | None = None,
         columns: Sequence[str | int] | None = None, gyro_unit: str | None = None,
         accel_unit: str | None = None, units: Mapping[str, str] | None = None,
         kinds: Mapping[str, str] | None = None, gaps: str = "refuse",
         min_samples: int = 16, limits: ReadLimits | None = None,
         topic: str | None = None, stream: bool | str = False,
         memory_limit: int = 512 << 20, spool_dir: str | os.PathLike[str] | None = None
         ) -> Recording | ChunkedRecording:
    """Load a static IMU recording, convert it to SI and validate it.

    Parameters
    ----------
    path : str or PathLike
        Text (CSV/TSV/whitespace, optionally ``.gz``), ``.npy``, ``.npz``, or a ROS bag (ROS1
        ``.bag``, ROS2 bag directory, ``.mcap``, ``.db3``; see module doc).
    rate : float, optional
        Sample rate, Hz. Default: 1 / median interval of the time column. When both are present
        and disagree by more than 1 %, ``rate`` is used and a warning is issued.
    time_column : str or int, optional
        Time column name or 0-based index. Default: the first column with a time-like name.
    time_unit : {"s", "ms", "us", "ns"}, optional
        Unit of the time column when neither ``units`` nor the header gives one (default s, or
        inferred for integer stamps: see :func:`integer_time_unit`); given and disagreeing
        with the header's unit, an error.
    columns : sequence of str or int, optional
        Channels to load, by name or 0-based file column index. Default: all but the time column.
    gyro_unit, accel_unit : str, optional
        Unit of every gyro / accel channel without a unit in ``units`` or in the header; a
        channel whose header unit disagrees with it is an error.
    units : mapping of str to str, optional
        ``{column name: unit}``; beats ``gyro_unit`` / ``accel_unit``, must agree with the
        column's header unit when it has one. May include the time column.
    kinds : mapping of str to str, optional
        ``{channel name: "gyro" | "accel" | "other"}``; beats the name rules.
    gaps : {"refuse", "split", "fill"}
        What to do with intervals > 1.5 x the median interval: raise; keep the samples and set
        :attr:`Recording.segments` to the gap-free pieces; or insert linearly interpolated
        samples evenly spaced inside each gap (``round(gap / dt) - 1`` per gap; refused when
        that would more than double the recording).
    min_samples : int
        Fewer samples raise :class:`InsufficientDataError`.
    limits : ReadLimits, optional
        Read budgets (decompressed bytes, rows, columns, line/token/field lengths, blank runs,
        header size), enforced while the file is streamed; default
        :data:`~imunoise.recording.limits.DEFAULT_LIMITS` (generous, for the command line).
        For a bag: ``max_bytes`` and ``max_rows`` (messages), checked against the bag's
        declared sizes before reading and counted while reading.
    topic : str, optional
        ROS bags only: the ``sensor_msgs/msg/Imu`` topic to read; needed when the bag has
        several (the error lists them with their message counts).
    stream : bool or "auto"
        False (default): read everything into a :class:`Recording`. True: return a
        :class:`~imunoise.recording.chunked.ChunkedRecording` (a ``.npy`` or text file, checked
        in streaming passes with the same rules and messages; its samples are read chunk by
        chunk; ROS bags, ``.npz`` and gzip-compressed ``.npy`` are refused: they are read
        whole). ``"auto"``: a ChunkedRecording when the float64 samples would exceed
        ``memory_limit`` (:func:`~imunoise.recording.chunked.estimate_bytes`) and the format
        streams, else a Recording.
    memory_limit : int
        Bytes of float64 samples above which ``stream="auto"`` streams, B (default 512 MiB).
    spool_dir : str or PathLike, optional
        Streaming only: directory of the temporary spool (text samples, time column).

    Returns
    -------
    Recording or ChunkedRecording
        Channels in rad/s and m/s², time in s from the first sample.

    Raises
    ------
    RecordingError
        Any problem with the file or the options (an option contradicting the header's unit
        too); the message names file, line/row (bag: message and topic), column. For a bag:
        no ``sensor_msgs/msg/Imu`` topic, several without ``topic``, an unknown ``topic``
        (the message lists the bag's topics), a truncated or damaged file.
        :class:`LimitExceededError` (a subclass) when a budget of ``limits`` is passed.
    InsufficientDataError
        Fewer than ``min_samples`` samples.
    """
    label = Path(os.fspath(path)).name
    if stream not in (False, True, "auto"):
        raise RecordingError(f"{label}: stream must be False, True or 'auto', got {stream!r}")
    if stream:
        from imunoise.recording import chunked as _chunked

        if stream is True or (gaps != "fill" and _chunked.streamable(path)
                              and _chunked.estimate_bytes(path) > memory_limit):
            return _chunked.open_chunked(
                path, rate=rate, time_column=time_column, time_unit=time_unit, columns=columns,
                gyro_unit=gyro_unit, accel_unit=accel_unit, units=units, kinds=kinds, gaps=gaps,
                min_samples=min_samples, limits=limits, topic=topic, spool_dir=spool_dir)
    _check_options(label, rate, gaps, min_samples, gyro_unit, accel_unit, time_unit, kinds)
    if limits is not None and not isinstance(limits, ReadLimits):
        raise RecordingError(f"{label}: limits must be a ReadLimits, got {type(limits).__name__}")
    if topic is not None and (not isinstance(topic, str) or not topic):
        raise RecordingError(f"{label}: topic must be a non-empty topic name, got {topic!r}")
    bag = _rosbag.detect(path)
    if bag is not None:
        given = {"time_column": time_column, "time_unit": time_unit, "gyro_unit": gyro_unit,
                 "accel_unit": accel_unit, "units": units, "kinds": kinds}
        return _load_bag(Path(os.fspath(path)), label, bag, topic, rate, columns, gaps,
                         min_samples, limits or DEFAULT_LIMITS,
                         [k for k, v in given.items() if v is not None])
    if Path(os.fspath(path)).suffix.lower() in _rosbag.SUFFIXES and os.path.isfile(path):
        raise UnsupportedFormatError(
            f"{label} is not a ROS bag: it does not start like a ROS1 bag ('#ROSBAG V2.0'), an "
            "MCAP file ('\\x89MCAP0\\r\\n') or an sqlite3 database ('SQLite format 3')")
    if topic is not None:
        raise RecordingError(f"{label}: topic={topic!r} applies only to ROS bags (.bag, .mcap, "
                             ".db3, a ROS2 bag directory); this is not one")
    reader = _textio.open_source(Path(os.fspath(path)), label, limits or DEFAULT_LIMITS)
    try:
        return _load(reader, label, rate, time_column, time_unit, columns, gyro_unit, accel_unit,
                     units, kinds, gaps, min_samples)
    finally:
        reader.close()


def _positive(x: object) -> bool:
    return (isinstance(x, Real) and not isinstance(x, bool) and math.isfinite(float(x))
            and float(x) > 0)


def _check_options(label: str, rate: float | None, gaps: str, min_samples: int,
                   gyro_unit: str | None, accel_unit: str | None, time_unit: str | None,
                   kinds: Mapping[str, str] | None) -> None:
    if rate is not None and not _positive(rate):
        raise RecordingError(f"{label}: rate must be a finite number > 0 Hz, got {rate!r}")
    if gaps not in ("refuse", "split", "fill"):
        raise RecordingError(f"{label}: gaps must be 'refuse', 'split' or 'fill', got {gaps!r}")
    if not isinstance(min_samples, Integral) or min_samples < 1:
        raise RecordingError(f"{label}: min_samples must be an integer >= 1, got {min_samples!r}")
    for opt, unit, kind in (("gyro_unit", gyro_unit, "gyro"), ("accel_unit", accel_unit, "accel"),
                            ("time_unit", time_unit, "time")):
        if unit is not None:
            try:
                parse_unit(unit, kind)
            except InputError as exc:
                raise RecordingError(f"{label}: {opt}: {exc}") from exc
    for name, kind in (kinds or {}).items():
        if kind not in KINDS:
            raise RecordingError(f"{label}: kinds[{name!r}] = {kind!r}; use one of {KINDS}")


@dataclass(frozen=True)
class _Columns:
    """What the header and the options decide before any data row is read (shared by the
    in-memory and the streamed reader, :mod:`imunoise.recording.chunked`)."""

    names: list[str]
    tcol: int | None
    chans: list[int]
    kinds: list[str]
    units: list[str]
    factors: list[float]
    t_factor: float
    infer: bool  # integer stamps without any unit: infer it

    @property
    def used(self) -> list[int]:
        """File columns to read: the time column (if any) first, then the channels."""
        return ([self.tcol] if self.tcol is not None else []) + self.chans

    @property
    def tname(self) -> str:
        """Name of the time column (the first column's when there is none)."""
        return self.names[self.tcol or 0]


def _load(reader: _textio.Reader, label: str, rate: float | None, time_column: str | int | None,
          time_unit: str | None, columns: Sequence[str | int] | None, gyro_unit: str | None,
          accel_unit: str | None, units: Mapping[str, str] | None,
          kinds: Mapping[str, str] | None, gaps: str, min_samples: int) -> Recording:
    plan = _plan_columns(reader, label, rate, time_column, time_unit, columns, gyro_unit,
                         accel_unit, units, kinds)
    names, tcol, chans = plan.names, plan.tcol, plan.chans
    ch_kinds, ch_units, factors = plan.kinds, plan.units, plan.factors
    t_factor, infer = plan.t_factor, plan.infer
    used = plan.used
    t_raw, data, exact, line_of = reader.read(
        used, 0 if tcol is not None and (t_factor < 1 or infer) else None, lambda j: names[j],
        split_first=tcol is not None)

    def where(row: int) -> str:
        return f"{reader.word} {line_of(row)}"

    if data.shape[0] == 0:
        raise RecordingError(f"{label} has no data rows")
    warns: list[str] = []
    if (gyro_unit and "gyro" not in ch_kinds) or (accel_unit and "accel" not in ch_kinds):
        warns.append(_no_kind_warning(label, names, chans, ch_kinds))
    if t_raw is not None:
        _checks.check_finite(t_raw[:, None], [names[tcol or 0]], label, where, "time column")
        if infer:
            found = integer_time_unit(exact if exact is not None else t_raw, label,
                                      names[tcol or 0])
            if found is not None:
                t_factor = parse_unit(found[0], "time")[1]
                warns.append(found[1])
    _checks.check_finite(data, [names[j] for j in chans], label, where)
    _check_count(data.shape[0], min_samples, label)
    for i, f in enumerate(factors):
        if f != 1.0:
            data[:, i] *= f
    time = None
    segments: tuple[tuple[int, int], ...] = ()
    if t_raw is not None:
        if exact is not None:
            raw = (exact - exact[0]).astype(np.float64)
        else:
            raw = t_raw - t_raw[0]
        rate, time, data, segments = _check_time(raw, float(round(1.0 / t_factor)), data, rate,
                                                 gaps, label, where, names[tcol or 0], warns)
    return _finish(data, float(rate or 0), [names[j] for j in chans], ch_kinds, ch_units, time,
                   warns, label, segments, 4)


def _no_kind_warning(label: str, names: list[str], chans: list[int], ch_kinds: list[str]) -> str:
    return (f"{label}: a gyro_unit/accel_unit was given but no channel is of that kind "
            f"(kinds: {dict(zip([names[j] for j in chans], ch_kinds, strict=True))}); "
            "set kinds= if the names are not recognised")


def _plan_columns(reader: _textio.Reader, label: str, rate: float | None,
                  time_column: str | int | None, time_unit: str | None,
                  columns: Sequence[str | int] | None, gyro_unit: str | None,
                  accel_unit: str | None, units: Mapping[str, str] | None,
                  kinds: Mapping[str, str] | None) -> _Columns:
    """The time column, channels, kinds, units and SI factors decided by header and options."""
    names, header_units = _textio.split_name_unit(reader.fields)
    fields = reader.fields

    def res(ref: str | int, what: str) -> int:
        return _textio.resolve(ref, names, fields, label, what)

    tcol: int | None = None
    if time_column is not None:
        tcol = res(time_column, "time column")
    elif reader.has_header:
        tcol = next((j for j, nm in enumerate(fields) if _TIME_RE.search(_norm_name(nm))
                     or _TIME_RE.search(_norm_name(names[j]))), None)
    if columns is not None:
        chans = [res(c, "column") for c in columns]
        if len(set(chans)) != len(chans):
            raise RecordingError(f"{label}: a channel is selected twice in columns={columns!r}")
        if tcol is not None and tcol in chans:
            raise RecordingError(f"{label}: column {names[tcol]!r} is the time column; it cannot "
                                 "also be a channel (pass time_column= to pick another)")
    else:
        chans = [j for j in range(len(names)) if j != tcol]
    if not chans:
        raise RecordingError(f"{label}: no channel columns besides the time column")
    unit_of = {res(k, "column in units"): v for k, v in (units or {}).items()}
    kind_of = {res(k, "channel in kinds"): v for k, v in (kinds or {}).items()}
    ch_kinds, ch_units, factors = [], [], []
    for j in chans:
        header = header_units[j]
        given = header if header is not None else unit_of.get(j)
        kind = kind_of.get(j) or infer_kind(names[j])
        if kind == "other" and j not in kind_of and given is not None:
            family = unit_family(given)
            kind = family if family in ("gyro", "accel") else "other"
        if given is None:
            given = {"gyro": gyro_unit, "accel": accel_unit}.get(kind)
        if given is None and kind != "other":
            raise RecordingError(
                f"{label}: channel {names[j]!r} (kind {kind}) has no unit; give it in the header "
                f"(e.g. '{names[j]} [{'deg/s' if kind == 'gyro' else 'm/s^2'}]'), with "
                f"{kind}_unit=..., or with units={{{names[j]!r}: ...}} "
                f"(supported: {supported(kind)})")
        try:
            si, factor = parse_unit(given or "", kind)
        except InputError as exc:
            origin = " (unit from the file's header)" if header is not None else ""
            raise RecordingError(f"{label}: channel {names[j]!r}{origin}: {exc}") from exc
        if header is not None:  # an option must agree with the file, never silently lose
            agree(label, names[j], kind, header, unit_of.get(j), "units")
            agree(label, names[j], kind, header,
                   {"gyro": gyro_unit, "accel": accel_unit}.get(kind), f"{kind}_unit")
        ch_kinds.append(kind)
        ch_units.append(si)
        factors.append(factor)
    if tcol is None and rate is None:
        raise RecordingError(f"{label}: no time column found and no rate given; pass rate= (Hz) "
                             f"or time_column= (columns: {', '.join(names)})")
    t_header = header_units[tcol] if tcol is not None else None
    t_unit = t_header if t_header is not None else unit_of.get(tcol) if tcol is not None else None
    infer = tcol is not None and t_unit is None and time_unit is None  # no unit given anywhere
    try:
        t_factor = parse_unit(t_unit or time_unit or "s", "time")[1]
    except InputError as exc:
        what = f"time column {names[tcol or 0]!r}" if t_unit else "time_unit"
        raise RecordingError(f"{label}: {what}: {exc}") from exc
    if tcol is not None and t_unit is not None:
        source = ("the file's header" if t_header is not None
                  else f"units={{{names[tcol]!r}: {t_unit!r}}}")
        if t_header is not None:
            agree(label, names[tcol], "time", t_header, unit_of.get(tcol), "units")
        agree(label, names[tcol], "time", t_unit, time_unit, "time_unit", source)
    return _Columns(names, tcol, chans, ch_kinds, ch_units, factors, t_factor, infer)


def _check_count(n: int, min_samples: int, label: str) -> None:
    if n < min_samples:
        raise InsufficientDataError(f"{label}: {n} sample(s); at least min_samples={min_samples}"
                                    " are needed")


def integer_time_unit(stamps: np.ndarray, label: str, name: str) -> tuple[str, str] | None:
    """The unit of a time column of integer stamps given without a unit, and the warning.

    The stamps are Unix time in unit ``u`` when the first one, read in ``u``, falls between
    2000 and 2100 (ns ≈ 1.7e18, µs ≈ 1.7e15, ms ≈ 1.7e12, s ≈ 1.7e9); that unit is taken when
    its median interval gives a rate within :data:`STAMP_RATE_RANGE` (1 Hz to 100 kHz). Other
    stamps (time since boot, since the start) take the one unit of s, ms, us, ns whose median
    interval gives such a rate, when the first stamp in it is no later than 2100.

    Parameters
    ----------
    stamps : ndarray, shape (N,)
        The time column as read: int64 (exact) or float64.
    label, name : str
        File and column name, for the messages.

    Returns
    -------
    (unit, warning) or None
        None when the values are not all integers (the column is then read as seconds), or
        when fewer than two samples or a non-positive median interval leave nothing to infer
        from (the time checks report that).

    Raises
    ------
    RecordingError
        Integer stamps for which no unit or more than one unit is plausible; the message names
        the file, the column, the candidates and asks for ``time_unit``.
    """
    if stamps.dtype.kind in "iu":
        ints = stamps.astype(np.int64)
    else:
        if not stamps.size or float(np.max(np.abs(stamps))) >= 2.0**53 \
                or not np.array_equal(stamps, np.floor(stamps)):
            return None
        ints = stamps.astype(np.int64)
    if ints.size < 2:
        return None
    return _integer_unit(float(np.median(np.diff(ints))), int(ints[0]), label, name)


def _integer_unit(step: float, first_stamp: int, label: str,
                  name: str) -> tuple[str, str] | None:
    """:func:`integer_time_unit` from the median interval and the first stamp (ticks)."""
    if not step > 0:
        return None
    lo, hi = STAMP_RATE_RANGE
    first = abs(float(first_stamp))
    rates = {u: ticks / step for u, ticks in _TICKS}
    epoch = [u for u, ticks in _TICKS if _EPOCH_RANGE_S[0] <= first / ticks <= _EPOCH_RANGE_S[1]]
    plausible = [u for u, _ in _TICKS if lo <= rates[u] < hi
                 and first / dict(_TICKS)[u] <= _EPOCH_RANGE_S[1]]
    shown = f"{step:.0f}" if step.is_integer() else f"{step:g}"
    ask = (f"; pass time_unit= (s, ms, us or ns; CLI --time-unit) or give the unit in the "
           f"header (e.g. '{name} [ns]')")
    head = f"{label}: time column {name!r} holds integer stamps without a unit"
    if epoch:
        unit = epoch[0]
        if unit not in plausible:
            raise RecordingError(
                f"{head}: they look like Unix time in {_UNIT_WORDS[unit]} (first "
                f"{int(first_stamp)}), but the median interval {shown} {unit} would be "
                f"{rates[unit]:.6g} Hz, outside {lo:g} Hz .. {hi:g} Hz for an IMU{ask}")
        why = f"Unix time in {_UNIT_WORDS[unit]}"
    elif len(plausible) == 1:
        unit = plausible[0]
        why = "the only unit with a plausible IMU rate"
    else:
        cands = ", ".join(f"{u}: {rates[u]:.6g} Hz" for u in (plausible or [u for u, _ in _TICKS]))
        what = ("ambiguous: more than one unit gives a plausible IMU rate" if plausible else
                f"no unit gives a plausible IMU rate ({lo:g} Hz .. {hi:g} Hz)")
        raise RecordingError(f"{head}; their unit is {what} (median interval {shown} -> "
                             f"{cands}){ask}")
    return unit, (f"{label}: time column {name!r} holds integer stamps; read as "
                  f"{_UNIT_WORDS[unit]} (median interval {shown} {unit} = {rates[unit]:.6g} Hz; "
                  f"{why}); pass time_unit= to override")


def _load_bag(path: Path, label: str, kind: str, topic: str | None, rate: float | None,
              columns: Sequence[str | int] | None, gaps: str, min_samples: int,
              limits: ReadLimits, refused: list[str]) -> Recording:
    """A :class:`Recording` of one ``sensor_msgs/msg/Imu`` topic of a bag (checked like any)."""
    if refused:
        raise RecordingError(
            f"{label}: {', '.join(refused)} do(es) not apply to a ROS bag: sensor_msgs/msg/Imu "
            "is in rad/s and m/s^2 (REP 103) and timed by header.stamp; use topic= and columns=")
    msgs = _rosbag.read_imu(path, topic=topic, limits=limits, label=label)
    names = list(_rosbag.CHANNELS)
    chans = list(range(len(names)))
    if columns is not None:
        chans = [_textio.resolve(c, names, names, label, "column") for c in columns]
        if len(set(chans)) != len(chans):
            raise RecordingError(f"{label}: a channel is selected twice in columns={columns!r}")
    data = np.ascontiguousarray(msgs.data[:, chans], dtype=np.float64)
    names = [names[j] for j in chans]
    kinds = ["gyro" if n.startswith("gyro") else "accel" for n in names]
    units = [SI_UNITS[k] for k in kinds]

    def where(row: int) -> str:
        return f"message {row} of topic {msgs.topic!r}"

    _checks.check_finite(data, names, label, where)
    _check_count(data.shape[0], min_samples, label)
    warns = list(msgs.warnings)
    stamps = msgs.stamps_ns
    tname = "header.stamp" if msgs.time_source == "header" else "receive time"
    rate_hz, time, data, segments = _check_time((stamps - stamps[0]).astype(np.float64), 1e9,
                                                data, rate, gaps, label, where, tname, warns)
    return _finish(data, float(rate_hz), names, kinds, units, time, warns, label, segments, 4)


def _check_time(raw: np.ndarray, ticks: float, data: np.ndarray, rate: float | None, gaps: str,
                label: str,
                where: Callable[[int], str], tname: str, warns: list[str]
                ) -> tuple[float, np.ndarray, np.ndarray, tuple[tuple[int, int], ...]]:
    """Monotonicity, rate, gaps; returns (rate, time, data, segments).

    ``raw`` is the time from the first sample in units of 1/``ticks`` s (differences of integer
    timestamps stay exact this way: 10_000_000 ns / 1e9 is exactly 0.01 s).
    """
    t = raw / ticks
    if t.size < 2:
        if rate is None:
            raise RecordingError(f"{label}: one sample cannot give a rate; pass rate=")
        return rate, t, data, ()
    dt = np.diff(raw) / ticks
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        dup = int(np.count_nonzero(dt[bad] == 0))
        raise _order_error(label, where, tname, i, float(t[i]), float(t[i - 1]), int(bad.size),
                           dup)
    step = float(np.median(dt))
    rate = _rate_warnings(rate, step, label, warns)
    gap = np.flatnonzero(dt > GAP_FACTOR * step)
    if not gap.size:
        return rate, t, data, ()
    big = int(np.argmax(dt[gap]))
    summary = _gap_summary(gap, dt[gap], float(t[gap[big] + 1]), big, step, where)
    if gaps == "refuse":
        raise _gap_refusal(label, summary)
    if gaps == "split":
        segs = _split_segments(gap, t.size)
        warns.append(f"{label}: {summary}; split into {len(segs)} segments")
        return rate, t, data, segs
    missing = np.rint(dt[gap] / step).astype(np.int64) - 1
    n_new = int(missing.sum())
    if n_new > t.size:
        raise RecordingError(f"{label}: {summary}; filling would insert {n_new} samples, more "
                             f"than the {t.size} recorded; use gaps='split'")
    pieces = [t[: gap[0] + 1]]
    for g, m, nxt in zip(gap, missing, [*gap[1:], t.size - 1], strict=True):
        frac = np.arange(1, m + 1) / (m + 1)
        pieces += [t[g] + frac * dt[g], t[g + 1: nxt + 1]]
    t_new = np.concatenate(pieces)
    filled = np.empty((t_new.size, data.shape[1]))
    for i in range(data.shape[1]):
        filled[:, i] = np.interp(t_new, t, data[:, i])
    warns.append(f"{label}: {summary}; inserted {n_new} linearly interpolated sample(s)")
    return rate, t_new, filled, ()


def _order_error(label: str, where: Callable[[int], str], tname: str, i: int, t_i: float,
                 t_prev: float, n_bad: int, dup: int) -> RecordingError:
    """The error for the first non-increasing timestamp (row ``i``, 0-based)."""
    return RecordingError(
        f"{label} {where(i)}: timestamp {t_i:.9g} s (from the first sample) is not after "
        f"the previous one ({where(i - 1)}, {t_prev:.9g} s); {n_bad} interval(s) of "
        f"{tname!r} are not increasing ({dup} duplicate, {n_bad - dup} backwards)")


def _rate_warnings(rate: float | None, step: float, label: str, warns: list[str]) -> float:
    """The sample rate from the option or the median interval ``step`` (s), with warnings."""
    est = 1.0 / step
    if rate is None:
        rate = est
    elif abs(rate * step - 1.0) > 0.01:
        warns.append(f"{label}: rate={rate:g} Hz disagrees with the timestamps (median interval "
                     f"{step:.6g} s, i.e. {est:.6g} Hz) by {abs(rate * step - 1) * 100:.1f} %; "
                     f"using rate={rate:g} Hz")
    if not 1e-3 <= est <= 1e6:
        warns.append(f"{label}: the timestamps give {est:.6g} Hz, implausible for an IMU; check "
                     "time_unit or the time column")
    return rate


def _gap_summary(gap: np.ndarray, dt_gap: np.ndarray, t_after_big: float, big: int,
                 step: float, where: Callable[[int], str]) -> str:
    """The description of the gaps: ``gap`` (interval indices), their lengths ``dt_gap`` (s),
    the index ``big`` (into ``gap``) of the largest and the time after it (s)."""
    g_big = int(gap[big])
    summary = (f"{gap.size} gap(s) (intervals > {GAP_FACTOR} x the median {step:.6g} s, i.e. "
               f"dropped samples); largest {dt_gap[big]:.6g} s before {where(g_big + 1)} "
               f"(t={t_after_big:.6g} s)")
    if gap.size > 1:
        summary += "; at " + ", ".join(f"{where(int(g) + 1)} ({d:.6g} s)"
                                       for g, d in zip(gap[:5], dt_gap[:5], strict=True)
                                       ) + (", ..." if gap.size > 5 else "")
    return summary


def _gap_refusal(label: str, summary: str) -> RecordingError:
    return RecordingError(f"{label}: {summary}. Pass gaps='split' (CLI --gaps split) to "
                          "pool statistics over the gap-free segments, or gaps='fill' "
                          "(--gaps fill) to insert linearly interpolated samples")


def _split_segments(gap: np.ndarray, n: int) -> tuple[tuple[int, int], ...]:
    cuts = [0, *(int(g) + 1 for g in gap), n]
    return tuple((a, b) for a, b in itertools.pairwise(cuts))


def _finish(data: np.ndarray, rate: float, names: list[str], kinds: list[str], units: list[str],
            time: np.ndarray | None, warns: list[str], label: str,
            segments: tuple[tuple[int, int], ...], stacklevel: int) -> Recording:
    warns = warns + _checks.channel_warnings(data, names, label)
    for w in warns:
        _warnings.warn(w, RecordingWarning, stacklevel=stacklevel)
    return Recording(rate_hz=rate, names=tuple(names), kinds=tuple(kinds), units=tuple(units),
                     data=data, time=time, warnings=tuple(warns), source=label,
                     segments=segments)


def from_array(data: np.ndarray | Sequence[Sequence[float]] | Sequence[float], rate: float,
               names: Sequence[str] | None = None,
               kinds: Sequence[str] | Mapping[str, str] | None = None,
               units: Sequence[str] | Mapping[str, str] | None = None, *,
               min_samples: int = 16, source: str = "<array>") -> Recording:
    """Build a validated :class:`Recording` from in-memory samples.

    Parameters
    ----------
    data : array_like, shape (N, k) or (N,)
        Samples; copied.
    rate : float
        Sample rate, Hz, finite and > 0.
    names : sequence of str, optional
        Channel names (unique); default ``c0, c1, ...``.
    kinds : sequence or mapping of str, optional
        Kind per channel; default from the name rules (``"other"`` when none matches).
    units : sequence or mapping of str, optional
        Unit per channel of ``data``, converted to SI; default SI (rad/s, m/s², ``"1"``).
    min_samples : int
        Fewer samples raise :class:`InsufficientDataError`.
    source : str
        Label stored in :attr:`Recording.source` and used in messages.

    Raises
    ------
    InputError
        Bad shape, names, kinds, units or rate, or NaN/inf values (the message names the
        channel and the first row).
    InsufficientDataError
        Fewer than ``min_samples`` samples.
    """
    try:
        arr = np.array(data, dtype=np.float64, order="C", copy=True)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{source}: data must be a numeric array: {exc}") from exc
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[1] == 0:
        raise InputError(f"{source}: data must have shape (N, k) or (N,), got {arr.shape}")
    k = arr.shape[1]
    if not _positive(rate):
        raise InputError(f"{source}: rate must be a finite number > 0 Hz, got {rate!r}")
    nms = [str(x) for x in names] if names is not None else [f"c{j}" for j in range(k)]
    if len(nms) != k or len(set(nms)) != k:
        raise InputError(f"{source}: names must be {k} unique strings, got {nms}")

    def per_channel(spec: Sequence[str] | Mapping[str, str] | None, what: str) -> list[str | None]:
        if spec is None:
            return [None] * k
        if isinstance(spec, Mapping):
            unknown = set(spec) - set(nms)
            if unknown:
                raise InputError(f"{source}: {what} for unknown channel(s) {sorted(unknown)}; "
                                 f"channels: {nms}")
            return [spec.get(n) for n in nms]
        if isinstance(spec, str) or len(spec) != k:
            raise InputError(f"{source}: {what} must have one entry per channel ({k})")
        return list(spec)

    kds = [kd or infer_kind(n) for kd, n in zip(per_channel(kinds, "kinds"), nms, strict=True)]
    bad = [kd for kd in kds if kd not in KINDS]
    if bad:
        raise InputError(f"{source}: unknown kind {bad[0]!r}; use one of {KINDS}")
    si_units = []
    for i, (u, kd, nm) in enumerate(zip(per_channel(units, "units"), kds, nms, strict=True)):
        try:
            si, factor = parse_unit(u if u is not None else SI_UNITS.get(kd, "1"), kd)
        except InputError as exc:
            raise InputError(f"{source}: channel {nm!r}: {exc}") from exc
        si_units.append(si)
        if factor != 1.0:
            arr[:, i] *= factor
    try:
        _checks.check_finite(arr, nms, source, lambda r: f"row {r}")
    except RecordingError as exc:
        raise InputError(str(exc)) from None
    _check_count(arr.shape[0], min_samples, source)
    return _finish(arr, float(rate), nms, kds, si_units, None, [], source, (), 3)
