"""Recordings larger than memory: :class:`ChunkedRecording` and :func:`open_chunked`.

A :class:`ChunkedRecording` carries the metadata of a :class:`~imunoise.recording.Recording`
(rate, names, kinds, SI units, warnings, source, segments, ``n_samples``) but no ``data``: its
samples are read on demand, in order, by :meth:`ChunkedRecording.chunks` as read-only
float64 (r, k) blocks in SI units, as often as needed. Memory stays bounded by the chunk size.

:func:`open_chunked` takes the options of :func:`~imunoise.recording.load` and applies the same
checks with the same messages (column, unit and time-column rules, NaN/inf naming the channel
and its first line or row, too few samples, non-increasing timestamps, gaps refused or split,
the rate warning, constant and saturated channels), in streaming passes:

* ``.npy`` (plain 2-D, 1-D or structured, C or Fortran order): the header is read by the strict
  parser of :mod:`imunoise.recording.npyformat` and checked against the read budgets; each
  chunk maps just its byte range of the file, copies the chosen columns (converted to float64
  SI) and unmaps it, so the resident memory does not grow with the file.
* text (CSV/TSV/whitespace, optionally gzip): parsed once, block by block, by the reader of
  :mod:`imunoise.recording.text` (same budgets, same error lines); the SI samples are spooled to
  a temporary file (``8 N k`` bytes, in ``spool_dir`` or the system temporary directory) that
  the chunks then map. The spool is removed by :meth:`ChunkedRecording.close`, on leaving a
  ``with`` block, or when the object is garbage collected, and at once on any error.
* A time column is spooled too (8 bytes a row) and checked in passes over it: its median
  interval is an exact order statistic found with bounded memory (a subsample brackets it, a
  counting pass confirms the bracket, the values in it are collected — or, when too many,
  the value is bisected on its bit pattern by counting passes). ``gaps="fill"`` is refused (it
  would insert samples); use ``gaps="split"``.
* ``.npz``, gzip-compressed ``.npy`` and ROS bags are read whole: they are refused here with a
  message saying so (``load(..., stream="auto")`` loads them in memory).
"""

from __future__ import annotations

import gzip
import itertools
import math
import mmap
import os
import shutil
import tempfile
import warnings as _warnings
import weakref
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numba import njit

from imunoise.errors import InputError, RecordingError, UnsupportedFormatError
from imunoise.recording import loader as _ld
from imunoise.recording import rosbag as _rosbag
from imunoise.recording import text as _textio
from imunoise.recording.limits import DEFAULT_LIMITS, ReadLimits
from imunoise.recording.npyformat import NpyHeader, check_header, read_header

__all__ = ["DEFAULT_CHUNK_ROWS", "DEFAULT_MEMORY_LIMIT", "ChunkedRecording", "estimate_bytes",
           "from_npy", "from_recording", "open_chunked", "streamable", "write_npy"]

#: Rows per chunk by default (6 channels: 12 MiB of float64).
DEFAULT_CHUNK_ROWS: int = 1 << 18
#: ``load(..., stream="auto")`` streams when the float64 samples would exceed this, B.
DEFAULT_MEMORY_LIMIT: int = 512 << 20
#: Most values the exact median collects at once (32 MiB of float64).
_MEDIAN_CAP: int = 1 << 22
#: Size of the subsample that brackets the median.
_MEDIAN_SAMPLE: int = 1 << 20
_EXACT_INT_LIMIT = 2.0**53


# --------------------------------------------------------------------------------------------
# stores: where the samples of a ChunkedRecording come from


class _Store:
    """Rows of a recording's SI samples (and optionally its time), read by row range."""

    n: int
    k: int

    def read(self, a: int, b: int) -> np.ndarray:  # pragma: no cover - interface
        """SI samples of rows a..b, float64 (b − a, k), a fresh array."""
        raise NotImplementedError

    def time(self, a: int, b: int) -> np.ndarray | None:
        """Times of rows a..b, s from the first sample, or None without a time column."""
        return None

    def close(self) -> None:
        """Release temporary files."""


def _map_copy(fh: BinaryIO, start: int, count: int, dtype: np.dtype) -> np.ndarray:
    """``count`` items of ``dtype`` at byte ``start`` of the file, copied out of a mapping of
    just that range (the mapping is closed before returning)."""
    if count <= 0:
        return np.empty(0, dtype=dtype)
    nbytes = count * dtype.itemsize
    aligned = start - start % mmap.ALLOCATIONGRANULARITY
    mm = mmap.mmap(fh.fileno(), length=start - aligned + nbytes, offset=aligned,
                   access=mmap.ACCESS_READ)
    try:
        view = np.frombuffer(mm, dtype=dtype, count=count, offset=start - aligned)
        out = view.copy()
        del view
    finally:
        mm.close()
    return out


class _NpyFile:
    """The columns of a ``.npy`` file, read by row range through short-lived mappings."""

    def __init__(self, path: Path, head: NpyHeader, label: str) -> None:
        self.path, self.head, self.label = path, head, label
        dt = head.dtype
        if dt.names:
            if len(head.shape) != 1:
                raise RecordingError(f"{label}: a structured .npy must be 1-D, got shape "
                                     f"{head.shape}")
            self.fields = list(dt.names)
            kinds = [dt.fields[f][0] for f in dt.names]  # type: ignore[index]
        elif len(head.shape) == 1:
            self.fields = ["c0"]
            kinds = [dt]
        elif len(head.shape) == 2:
            self.fields = [f"c{j}" for j in range(head.shape[1])]
            kinds = [dt] * head.shape[1]
        else:
            raise RecordingError(f"{label}: expected a 1-D or 2-D array, got shape {head.shape}")
        self.has_header = bool(dt.names)
        for name, d in zip(self.fields, kinds, strict=True):
            if d.kind not in "biuf" or d.shape:
                raise RecordingError(f"{label}: column {name!r} has non-numeric dtype {d}")
        self.col_dtypes = kinds
        self.n = head.shape[0]
        self._fh: BinaryIO = open(path, "rb")

    def close(self) -> None:
        self._fh.close()

    def columns(self, a: int, b: int, cols: Sequence[int]) -> list[np.ndarray]:
        """Raw values (their own dtype) of file columns ``cols`` over rows a..b."""
        h = self.head
        r = b - a
        if h.dtype.names:
            rec = _map_copy(self._fh, h.header_bytes + a * h.dtype.itemsize, r, h.dtype)
            return [np.ascontiguousarray(rec[self.fields[j]]) for j in cols]
        item = h.dtype.itemsize
        if len(h.shape) == 1:
            return [_map_copy(self._fh, h.header_bytes + a * item, r, h.dtype) for _ in cols]
        width = h.shape[1]
        if h.fortran_order:
            return [_map_copy(self._fh, h.header_bytes + (j * self.n + a) * item, r, h.dtype)
                    for j in cols]
        block = _map_copy(self._fh, h.header_bytes + a * width * item, r * width, h.dtype)
        block = block.reshape(r, width)
        return [np.ascontiguousarray(block[:, j]) for j in cols]


class _NpyStore(_Store):
    def __init__(self, npy: _NpyFile, chans: list[int], factors: list[float],
                 time: _TimeFile | None) -> None:
        self.npy, self.chans, self.factors, self._time = npy, chans, factors, time
        self.n, self.k = npy.n, len(chans)

    def read(self, a: int, b: int) -> np.ndarray:
        out = np.empty((b - a, self.k))
        for i, col in enumerate(self.npy.columns(a, b, self.chans)):
            out[:, i] = col
            if self.factors[i] != 1.0:
                out[:, i] *= self.factors[i]
        return out

    def time(self, a: int, b: int) -> np.ndarray | None:
        return None if self._time is None else self._time.read(a, b)

    def close(self) -> None:
        self.npy.close()
        if self._time is not None:
            self._time.close()


class _RawFile:
    """A temporary binary file of float64 (or int64) rows of width ``k``, written once."""

    def __init__(self, path: Path, k: int, dtype: Any = np.float64) -> None:
        self.path, self.k, self.dtype = path, k, np.dtype(dtype)
        self._w: BinaryIO | None = open(path, "wb")
        self._r: BinaryIO | None = None
        self.n = 0

    def append(self, block: np.ndarray) -> None:
        assert self._w is not None
        np.ascontiguousarray(block, dtype=self.dtype).tofile(self._w)
        self.n += block.shape[0]

    def finish(self) -> None:
        if self._w is not None:
            self._w.close()
            self._w = None

    def read(self, a: int, b: int) -> np.ndarray:
        self.finish()
        if self._r is None:
            self._r = open(self.path, "rb")
        flat = _map_copy(self._r, a * self.k * self.dtype.itemsize, (b - a) * self.k,
                         self.dtype)
        return flat.reshape(b - a, self.k) if self.k > 1 else flat

    def close(self) -> None:
        self.finish()
        if self._r is not None:
            self._r.close()
            self._r = None


class _TimeFile(_RawFile):
    def __init__(self, path: Path) -> None:
        super().__init__(path, 1)


class _SpoolStore(_Store):
    def __init__(self, data: _RawFile, time: _TimeFile | None) -> None:
        self.data, self._time = data, time
        self.n, self.k = data.n, data.k

    def read(self, a: int, b: int) -> np.ndarray:
        return self.data.read(a, b).reshape(b - a, self.k)

    def time(self, a: int, b: int) -> np.ndarray | None:
        return None if self._time is None else self._time.read(a, b)

    def close(self) -> None:
        self.data.close()
        if self._time is not None:
            self._time.close()


class _ArrayStore(_Store):
    def __init__(self, data: np.ndarray, time: np.ndarray | None) -> None:
        self._data, self._t = data, time
        self.n, self.k = data.shape

    def read(self, a: int, b: int) -> np.ndarray:
        return np.array(self._data[a:b], dtype=np.float64)

    def time(self, a: int, b: int) -> np.ndarray | None:
        return None if self._t is None else np.array(self._t[a:b])


def _cleanup(store: _Store, tmpdir: str | None) -> None:
    try:
        store.close()
    finally:
        if tmpdir is not None:
            shutil.rmtree(tmpdir, ignore_errors=True)


# --------------------------------------------------------------------------------------------
# the recording


@dataclass(frozen=True, eq=False)
class ChunkedRecording:
    """A static IMU recording in SI units, validated, whose samples are read chunk by chunk.

    The same metadata as :class:`~imunoise.recording.Recording` (and :meth:`to_dict`), without
    ``data``/``time`` arrays: :meth:`chunks` yields the samples.

    Attributes
    ----------
    rate_hz : float
        Sample rate, Hz.
    names, kinds, units : tuple of str, one per channel
        As :class:`~imunoise.recording.Recording` (SI units ``rad/s``, ``m/s^2``, ...).
    n_samples : int
        Number of samples N.
    warnings : tuple of str
        Everything suspicious found while checking.
    source : str
        File name.
    segments : tuple of (start, stop)
        Half-open gap-free row ranges; ``((0, N),)`` unless opened with ``gaps="split"``.
    """

    rate_hz: float
    names: tuple[str, ...]
    kinds: tuple[str, ...]
    units: tuple[str, ...]
    n_samples: int
    _store: _Store = field(repr=False)
    warnings: tuple[str, ...] = ()
    source: str = "<chunks>"
    segments: tuple[tuple[int, int], ...] = ()
    _tmpdir: str | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        for attr in ("names", "kinds", "units", "warnings"):
            object.__setattr__(self, attr, tuple(getattr(self, attr)))
        n = int(self.n_samples)
        if len(self.names) != self._store.k or len(self.kinds) != self._store.k or \
                len(self.units) != self._store.k:
            raise InputError(f"ChunkedRecording: names/kinds/units need {self._store.k} entries")
        bad = [kd for kd in self.kinds if kd not in _ld.KINDS]
        if bad:
            raise InputError(f"ChunkedRecording.kinds: unknown kind {bad[0]!r}")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise InputError(f"ChunkedRecording.rate_hz must be finite and > 0, got "
                             f"{self.rate_hz}")
        segs = tuple((int(a), int(b)) for a, b in self.segments) or ((0, n),)
        if any(not 0 <= a < b <= n for a, b in segs) or any(
                s[1] > nxt[0] for s, nxt in itertools.pairwise(segs)):
            raise InputError(f"ChunkedRecording.segments {segs} are not ordered ranges within "
                             f"[0, {n}]")
        object.__setattr__(self, "segments", segs)
        object.__setattr__(self, "n_samples", n)
        object.__setattr__(self, "_finalizer",
                           weakref.finalize(self, _cleanup, self._store, self._tmpdir))

    @property
    def n_channels(self) -> int:
        """Number of channels k."""
        return int(self._store.k)

    @property
    def has_time(self) -> bool:
        """Whether the source had a time column (:meth:`time_chunks` yields it)."""
        return self._store.time(0, 0) is not None

    def chunks(self, rows: int = DEFAULT_CHUNK_ROWS, start: int = 0,
               stop: int | None = None) -> Iterator[np.ndarray]:
        """The samples of rows ``start..stop`` in order, ``rows`` at a time (the last chunk may
        be shorter): read-only C-contiguous float64 arrays (r, k) in SI units, fresh each time
        (a new call starts over)."""
        rows = _check_rows(rows)
        end = self.n_samples if stop is None else min(int(stop), self.n_samples)
        for a in range(int(start), end, rows):
            block = self._store.read(a, min(a + rows, end))
            block.flags.writeable = False
            yield block

    def time_chunks(self, rows: int = DEFAULT_CHUNK_ROWS) -> Iterator[np.ndarray]:
        """Sample times (s from the first sample), float64 (r,) chunks; nothing without a time
        column."""
        rows = _check_rows(rows)
        for a in range(0, self.n_samples, rows):
            t = self._store.time(a, min(a + rows, self.n_samples))
            if t is None:
                return
            yield t.reshape(-1)

    def to_recording(self) -> _ld.Recording:
        """The whole recording in memory (a :class:`~imunoise.recording.Recording`)."""
        data = np.empty((self.n_samples, self.n_channels))
        row = 0
        for c in self.chunks():
            data[row:row + c.shape[0]] = c
            row += c.shape[0]
        time = None
        if self.has_time:
            time = np.concatenate(list(self.time_chunks()))
        return _ld.Recording(rate_hz=self.rate_hz, names=self.names, kinds=self.kinds,
                             units=self.units, data=data, time=time, warnings=self.warnings,
                             source=self.source, segments=self.segments)

    def to_dict(self) -> dict[str, Any]:
        """Metadata (no samples) as JSON-ready builtins (the same keys as a Recording's)."""
        return {"rate_hz": self.rate_hz, "n_samples": self.n_samples, "names": list(self.names),
                "kinds": list(self.kinds), "units": list(self.units),
                "warnings": list(self.warnings), "segments": [list(s) for s in self.segments],
                "source": self.source}

    def close(self) -> None:
        """Close the file and remove the temporary spool (idempotent)."""
        self._finalizer()  # type: ignore[attr-defined]

    def __enter__(self) -> ChunkedRecording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return (f"ChunkedRecording(source={self.source!r}, rate_hz={self.rate_hz:g}, "
                f"n_samples={self.n_samples}, names={self.names}, kinds={self.kinds}, "
                f"units={self.units}, segments={len(self.segments)}, "
                f"warnings={len(self.warnings)})")


def _check_rows(rows: int) -> int:
    if isinstance(rows, bool) or not isinstance(rows, (int, np.integer)) or rows < 1:
        raise InputError(f"rows: expected an integer >= 1 (rows per chunk), got {rows!r}")
    return int(rows)


def from_recording(rec: _ld.Recording) -> ChunkedRecording:
    """A :class:`ChunkedRecording` over an in-memory :class:`~imunoise.recording.Recording`
    (no copy; for tests and for code that takes either)."""
    return ChunkedRecording(rate_hz=rec.rate_hz, names=rec.names, kinds=rec.kinds,
                            units=rec.units, n_samples=rec.n_samples,
                            _store=_ArrayStore(rec.data, rec.time), warnings=rec.warnings,
                            source=rec.source, segments=rec.segments)


def from_npy(path: str | os.PathLike[str], *, rate_hz: float, names: Sequence[str],
             kinds: Sequence[str], units: Sequence[str], warnings: Sequence[str] = (),
             segments: Sequence[Sequence[int]] = (), source: str | None = None,
             n_samples: int | None = None) -> ChunkedRecording:
    """A :class:`ChunkedRecording` over a plain (N, k) float64 SI ``.npy`` written by
    :func:`write_npy`, with its metadata (the keys of :meth:`ChunkedRecording.to_dict`, e.g.
    ``from_npy(p, **json.loads(meta))``); the samples are not checked again.

    Raises
    ------
    RecordingError
        Not such a ``.npy`` (header, dtype, shape or size), or metadata that do not match it.
    """
    p = Path(os.fspath(path))
    label = p.name
    with open(p, "rb") as fh:
        head = read_header(fh, label)
    check_header(head, label, DEFAULT_LIMITS, p.stat().st_size)
    if head.dtype != np.dtype("<f8") or len(head.shape) != 2 or head.fortran_order:
        raise RecordingError(f"{label}: expected a C-order (N, k) float64 .npy as write_npy "
                             f"writes, got {head.dtype} {head.shape}")
    if n_samples is not None and int(n_samples) != head.shape[0]:
        raise RecordingError(f"{label}: {head.shape[0]} rows, the metadata say {n_samples}")
    npy = _NpyFile(p, head, label)
    k = head.shape[1]
    try:
        return ChunkedRecording(rate_hz=float(rate_hz), names=tuple(names), kinds=tuple(kinds),
                                units=tuple(units), n_samples=head.shape[0],
                                _store=_NpyStore(npy, list(range(k)), [1.0] * k, None),
                                warnings=tuple(warnings), source=source or label,
                                segments=tuple((int(a), int(b)) for a, b in segments))
    except InputError as exc:
        npy.close()
        raise RecordingError(f"{label}: {exc}") from None


def write_npy(rec: ChunkedRecording | _ld.Recording, path: str | os.PathLike[str],
              rows: int = DEFAULT_CHUNK_ROWS) -> None:
    """Write the SI samples of a recording as a plain (N, k) float64 ``.npy``, chunk by chunk,
    atomically (a temporary file in the same directory, renamed when complete).

    The file reads back with :func:`numpy.load` and with :func:`open_chunked` (columns
    ``c0 ...``; the metadata are not in it: keep :meth:`ChunkedRecording.to_dict` beside it).
    """
    target = Path(os.fspath(path))
    chunked = rec if isinstance(rec, ChunkedRecording) else from_recording(rec)
    header = {"descr": "<f8", "fortran_order": False,
              "shape": (chunked.n_samples, chunked.n_channels)}
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.lib.format.write_array_header_2_0(fh, header)  # type: ignore[no-untyped-call,unused-ignore]
            for c in chunked.chunks(rows):
                np.ascontiguousarray(c, dtype="<f8").tofile(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# --------------------------------------------------------------------------------------------
# opening a file


def _magic(path: Path, label: str) -> tuple[bytes, bool]:
    try:
        with open(path, "rb") as fh:
            magic = fh.read(8)
    except FileNotFoundError as exc:
        raise RecordingError(f"{label}: no such file ({path})") from exc
    except OSError as exc:
        raise RecordingError(f"{label}: cannot open: {exc}") from exc
    gz = magic.startswith(b"\x1f\x8b")
    if gz:
        try:
            with gzip.open(path, "rb") as fh:
                magic = fh.read(8)
        except (OSError, EOFError) as exc:
            raise RecordingError(f"{label}: corrupt gzip file: {exc}") from exc
    return magic, gz


def streamable(path: str | os.PathLike[str]) -> bool:
    """Whether :func:`open_chunked` streams ``path`` (an uncompressed ``.npy`` or a text file,
    gzip or not); False for ROS bags, ``.npz``, gzip-compressed ``.npy`` and missing files."""
    p = Path(os.fspath(path))
    if not p.is_file() or _rosbag.detect(p) is not None:
        return False
    try:
        magic, gz = _magic(p, p.name)
    except RecordingError:
        return False
    return not (magic.startswith(b"PK\x03\x04") or (gz and magic.startswith(b"\x93NUMPY")))


def estimate_bytes(path: str | os.PathLike[str], n_channels: int | None = None) -> int:
    """The float64 size the samples of ``path`` would take in memory, B (an estimate for text:
    its size, times 4 when gzip-compressed; exact for a ``.npy``: rows x columns x 8)."""
    p = Path(os.fspath(path))
    if p.is_dir():
        return 0
    magic, gz = _magic(p, p.name)
    size = p.stat().st_size
    if magic.startswith(b"\x93NUMPY") and not gz:
        with open(p, "rb") as fh:
            head = read_header(fh, p.name)
        rows = head.shape[0] if head.shape else 1
        cols = (len(head.dtype.names) if head.dtype.names else
                head.shape[1] if len(head.shape) > 1 else 1)
        return int(rows * (n_channels or cols) * 8)
    return size * (4 if gz else 1)


def open_chunked(path: str | os.PathLike[str], *, rate: float | None = None,
                 time_column: str | int | None = None, time_unit: str | None = None,
                 columns: Sequence[str | int] | None = None, gyro_unit: str | None = None,
                 accel_unit: str | None = None, units: Mapping[str, str] | None = None,
                 kinds: Mapping[str, str] | None = None, gaps: str = "refuse",
                 min_samples: int = 16, limits: ReadLimits | None = None,
                 topic: str | None = None, spool_dir: str | os.PathLike[str] | None = None,
                 chunk_rows: int = DEFAULT_CHUNK_ROWS) -> ChunkedRecording:
    """Open and check a recording for chunked reading, with bounded memory.

    Parameters
    ----------
    path, rate, time_column, time_unit, columns, gyro_unit, accel_unit, units, kinds, gaps,
    min_samples, limits, topic
        As for :func:`imunoise.recording.load` (``gaps="fill"`` is refused; ``topic`` only
        to say that bags are read whole).
    spool_dir : str or PathLike, optional
        Directory of the temporary spool of a text recording (8 N k bytes) and of its time
        column (8 N bytes); default the system temporary directory.
    chunk_rows : int
        Rows per block of the checking passes.

    Returns
    -------
    ChunkedRecording

    Raises
    ------
    RecordingError
        As :func:`~imunoise.recording.load`, with the same messages; also for a ROS bag, an
        ``.npz`` or a gzip-compressed ``.npy`` (read whole: use ``load``) and for
        ``gaps="fill"``.
    InsufficientDataError
        Fewer than ``min_samples`` samples.
    """
    p = Path(os.fspath(path))
    label = p.name
    _ld._check_options(label, rate, gaps, min_samples, gyro_unit, accel_unit, time_unit, kinds)
    if limits is not None and not isinstance(limits, ReadLimits):
        raise RecordingError(f"{label}: limits must be a ReadLimits, got {type(limits).__name__}")
    lim = limits or DEFAULT_LIMITS
    rows = _check_rows(chunk_rows)
    if _rosbag.detect(p) is not None:
        raise UnsupportedFormatError(
            f"{label}: ROS bags are loaded whole, not streamed; load it without stream= (or "
            "with stream='auto'), or export the IMU topic to a .npy or CSV file to stream it")
    if topic is not None:
        raise RecordingError(f"{label}: topic={topic!r} applies only to ROS bags (.bag, .mcap, "
                             ".db3, a ROS2 bag directory); this is not one")
    if gaps == "fill":
        raise RecordingError(f"{label}: gaps='fill' is not available for a streamed "
                             "recording (it inserts samples); use gaps='split', or load it in "
                             "memory")
    magic, gz = _magic(p, label)
    if magic.startswith(b"PK\x03\x04") or (gz and magic.startswith(b"\x93NUMPY")):
        what = "an .npz archive" if magic.startswith(b"PK") else "a gzip-compressed .npy"
        raise UnsupportedFormatError(
            f"{label} is {what}, which is read whole, not streamed; save the samples as a plain "
            ".npy (or text) to stream them, or load it without stream=")
    tmpdir = tempfile.mkdtemp(prefix="imunoise-stream-", dir=spool_dir)
    opened: list[Any] = []
    try:
        if magic.startswith(b"\x93NUMPY"):
            size = p.stat().st_size
            with open(p, "rb") as fh:
                head = read_header(fh, label)
            check_header(head, label, lim, size)
            npy = _NpyFile(p, head, label)
            opened.append(npy)
            src: _Source = _NpySource(npy, lim)
        else:
            reader = _textio.open_source(p, label, lim)
            opened.append(reader)
            if not isinstance(reader, _textio.TextReader):  # pragma: no cover - magic above
                raise UnsupportedFormatError(f"{label}: not a streamable format")
            src = _TextSource(reader)
        rec = _check_stream(src, Path(tmpdir), label, rate, time_column, time_unit, columns,
                            gyro_unit, accel_unit, units, kinds, gaps, min_samples, rows)
        opened.clear()  # the recording owns them now
        return rec
    except BaseException:
        for o in opened:
            o.close()
        shutil.rmtree(tmpdir, ignore_errors=True)
        raise


# --------------------------------------------------------------------------------------------
# sources of raw blocks for the checking pass


class _Source:
    fields: list[str]
    has_header: bool
    word: str

    def blocks(self, used: list[int], exact_col: int | None, colname: Callable[[int], str],
               rows: int) -> Iterator[tuple[np.ndarray, np.ndarray | None, int | np.ndarray]]:
        """(values (r, len(used)) float64, exact int64 time or None, first line or lines)."""
        raise NotImplementedError  # pragma: no cover

    def line(self, row: int) -> int:
        raise NotImplementedError  # pragma: no cover


class _NpySource(_Source):
    word = "row"

    def __init__(self, npy: _NpyFile, limits: ReadLimits) -> None:
        self.npy = npy
        self.fields = npy.fields
        self.has_header = npy.has_header
        _textio.check_fields(self.fields, npy.label, limits)

    def blocks(self, used: list[int], exact_col: int | None, colname: Callable[[int], str],
               rows: int) -> Iterator[tuple[np.ndarray, np.ndarray | None, int | np.ndarray]]:
        for a in range(0, self.npy.n, rows):
            b = min(a + rows, self.npy.n)
            cols = self.npy.columns(a, b, used)
            values = np.empty((b - a, len(used)))
            for i, c in enumerate(cols):
                values[:, i] = c
            exact = None
            if exact_col is not None and cols[exact_col].dtype.kind in "iu":
                exact = cols[exact_col].astype(np.int64)
            yield values, exact, a

    def line(self, row: int) -> int:
        return row


class _TextSource(_Source):
    word = "line"

    def __init__(self, reader: _textio.TextReader) -> None:
        self.reader = reader
        self.fields = reader.fields
        self.has_header = reader.has_header
        self.map = _textio.LineMap()

    def blocks(self, used: list[int], exact_col: int | None, colname: Callable[[int], str],
               rows: int) -> Iterator[tuple[np.ndarray, np.ndarray | None, int | np.ndarray]]:
        table = self.reader._table
        for block, lines in table.iter_blocks(used, exact_col, colname):
            self.map.add(lines, block.values.shape[0])
            yield block.values, block.exact, lines

    def line(self, row: int) -> int:
        return self.map.line(row)


# --------------------------------------------------------------------------------------------
# the checking pass


@njit(cache=True, nogil=True)
def _extremes(block: np.ndarray, mx: np.ndarray, mn: np.ndarray,
              runs: np.ndarray) -> None:  # pragma: no cover - compiled
    """Carry per channel: max, min, and for each the current run, longest run and count of
    samples at it (``runs[j] = [cur_max, best_max, n_max, cur_min, best_min, n_min]``)."""
    r, k = block.shape
    for j in range(k):
        for i in range(r):
            v = block[i, j]
            if not np.isfinite(v):
                runs[j, 0] = 0
                runs[j, 3] = 0
                continue
            if v > mx[j]:
                mx[j] = v
                runs[j, 0] = 0
                runs[j, 1] = 0
                runs[j, 2] = 0
            if v == mx[j]:
                runs[j, 0] += 1
                runs[j, 2] += 1
                if runs[j, 0] > runs[j, 1]:
                    runs[j, 1] = runs[j, 0]
            else:
                runs[j, 0] = 0
            if v < mn[j]:
                mn[j] = v
                runs[j, 3] = 0
                runs[j, 4] = 0
                runs[j, 5] = 0
            if v == mn[j]:
                runs[j, 3] += 1
                runs[j, 5] += 1
                if runs[j, 3] > runs[j, 4]:
                    runs[j, 4] = runs[j, 3]
            else:
                runs[j, 3] = 0


def _channel_warnings(mx: np.ndarray, mn: np.ndarray, runs: np.ndarray, names: Sequence[str],
                      label: str, n: int) -> list[str]:
    """:func:`imunoise.recording.checks.channel_warnings` from the carried extremes (the same
    rule and messages)."""
    from imunoise.recording import checks as _checks

    out = []
    need = min(_checks._SATURATION_RUN,
               max(2, math.ceil(_checks._SATURATION_FRACTION * n)))
    for i, nm in enumerate(names):
        lo, hi = float(mn[i]), float(mx[i])
        if lo == hi:
            out.append(f"{label}: channel {nm!r} is constant ({lo:g}): zero variance, a dead or "
                       "disconnected sensor?")
            continue
        for value, side, best, total in ((hi, "maximum", runs[i, 1], runs[i, 2]),
                                         (lo, "minimum", runs[i, 4], runs[i, 5])):
            if total < need:
                continue
            if best >= need:
                out.append(f"{label}: channel {nm!r} looks saturated: {int(best)} "
                           f"consecutive samples at its {side} {value:g} ({int(total)} in total)")
    return out


class _Bad:
    """First non-finite row and count of non-finite values per column."""

    def __init__(self, k: int) -> None:
        self.first = np.full(k, -1, dtype=np.int64)
        self.count = np.zeros(k, dtype=np.int64)

    def add(self, block: np.ndarray, row0: int) -> None:
        finite = np.isfinite(block)
        if finite.all():
            return
        for j in range(block.shape[1]):
            bad = np.flatnonzero(~finite[:, j])
            if bad.size:
                self.count[j] += bad.size
                if self.first[j] < 0:
                    self.first[j] = row0 + int(bad[0])

    def raise_first(self, names: list[str], label: str, where: Callable[[int], str],
                    what: str = "channel") -> None:
        for j, nm in enumerate(names):
            if self.count[j]:
                raise RecordingError(f"{label}: {what} {nm!r} has {int(self.count[j])} "
                                     f"non-finite value(s) (NaN/inf), the first at "
                                     f"{where(int(self.first[j]))}")


def _check_stream(src: _Source, tmp: Path, label: str, rate: float | None,
                  time_column: str | int | None, time_unit: str | None,
                  columns: Sequence[str | int] | None, gyro_unit: str | None,
                  accel_unit: str | None, units: Mapping[str, str] | None,
                  kinds: Mapping[str, str] | None, gaps: str, min_samples: int,
                  rows: int) -> ChunkedRecording:
    plan = _ld._plan_columns(src, label, rate, time_column, time_unit,  # type: ignore[arg-type]
                             columns, gyro_unit, accel_unit, units, kinds)
    names, tcol = plan.names, plan.tcol
    chan_names = [names[j] for j in plan.chans]
    k = len(plan.chans)
    t_factor = plan.t_factor
    has_t = tcol is not None
    exact_col = 0 if has_t and (t_factor < 1 or plan.infer) else None
    spool = isinstance(src, _TextSource)
    data_file = _RawFile(tmp / "data.f64", k) if spool else None
    t_file = _RawFile(tmp / "time_raw.f64", 1) if has_t else None
    i_file: _RawFile | None = (_RawFile(tmp / "time_raw.i64", 1, np.int64)
                               if exact_col is not None else None)
    any_exact = False
    ints_ok = True  # every block either exact or integral below 2**53
    t_integral = True  # float stamps all integers below 2**53 (integer_time_unit's test)
    bad_t = _Bad(1)
    bad = _Bad(k)
    mx = np.full(k, -np.inf)
    mn = np.full(k, np.inf)
    runs = np.zeros((k, 6), dtype=np.int64)
    factors = np.asarray(plan.factors)
    scale = bool(np.any(factors != 1.0))
    n = 0
    for values, exact, _lines in src.blocks(plan.used, exact_col, lambda j: names[j], rows):
        r = values.shape[0]
        if has_t:
            t = values[:, 0]
            ch = values[:, 1:]
            bad_t.add(t[:, None], n)
            assert t_file is not None
            t_file.append(t)
            if t.size and t_integral and not (np.max(np.abs(t)) < _EXACT_INT_LIMIT
                                              and np.array_equal(t, np.floor(t))):
                t_integral = False
            if i_file is not None:
                if exact is not None:
                    any_exact = True
                    i_file.append(exact)
                elif ints_ok and t.size and (np.max(np.abs(t)) < _EXACT_INT_LIMIT
                                             and np.array_equal(t, np.round(t))):
                    i_file.append(t.astype(np.int64))
                elif t.size:
                    ints_ok = False
        else:
            ch = values
        bad.add(ch, n)
        si = np.ascontiguousarray(ch)
        if scale:
            si = si * factors
        _extremes(si, mx, mn, runs)
        if data_file is not None:
            data_file.append(si)
        n += r

    def where(row: int) -> str:
        return f"{src.word} {src.line(row)}"

    if n == 0:
        raise RecordingError(f"{label} has no data rows")
    warns: list[str] = []
    if (gyro_unit and "gyro" not in plan.kinds) or (accel_unit and "accel" not in plan.kinds):
        warns.append(_ld._no_kind_warning(label, names, plan.chans, plan.kinds))
    use_exact = i_file is not None and any_exact and ints_ok
    if isinstance(src, _NpySource) and i_file is not None:
        use_exact = any_exact  # an integer column: exact for every block
    times: _TimeSeries | None = None
    if has_t:
        assert t_file is not None
        t_file.finish()
        if i_file is not None:
            i_file.finish()
        bad_t.raise_first([plan.tname], label, where, "time column")
        times = _TimeSeries(i_file if use_exact and i_file is not None else t_file, n, rows)
        if plan.infer and (use_exact or t_integral) and n >= 2:
            step = _median(times.int_diffs, n - 1, times.sample_int_diffs())
            found = _ld._integer_unit(step, times.first_int(), label, plan.tname)
            if found is not None:
                t_factor = _ld.parse_unit(found[0], "time")[1]
                warns.append(found[1])
    bad.raise_first(chan_names, label, where)
    _ld._check_count(n, min_samples, label)
    segments: tuple[tuple[int, int], ...] = ()
    time_file: _TimeFile | None = None
    if times is not None:
        time_file = _TimeFile(tmp / "time.f64")
        rate, segments = _stream_time(times, float(round(1.0 / t_factor)), rate, gaps, label,
                                      where, plan.tname, warns, time_file)
        time_file.finish()
        for f in (t_file, i_file):
            if f is not None:
                f.close()
                f.path.unlink(missing_ok=True)
    warns += _channel_warnings(mx, mn, runs, chan_names, label, n)
    for w in warns:
        _warnings.warn(w, _ld.RecordingWarning, stacklevel=4)
    store: _Store
    if data_file is not None:
        data_file.finish()
        store = _SpoolStore(data_file, time_file)
        if isinstance(src, _TextSource):
            src.reader.close()
    else:
        assert isinstance(src, _NpySource)
        store = _NpyStore(src.npy, plan.chans, list(plan.factors), time_file)
    return ChunkedRecording(rate_hz=float(rate or 0), names=tuple(chan_names),
                            kinds=tuple(plan.kinds), units=tuple(plan.units), n_samples=n,
                            _store=store, warnings=tuple(warns), source=label,
                            segments=segments, _tmpdir=str(tmp))


# --------------------------------------------------------------------------------------------
# the time column, streamed


class _TimeSeries:
    """The spooled raw time column (float64 as read, or exact int64), read in chunks."""

    def __init__(self, f: _RawFile, n: int, rows: int) -> None:
        self.f, self.n, self.rows = f, n, rows
        self.exact = f.dtype.kind == "i"
        self._first = f.read(0, 1).reshape(-1)[0]

    def first_int(self) -> int:
        return int(self._first)

    def raw(self) -> Iterator[tuple[int, np.ndarray]]:
        """(first row, time from the first sample in ticks, float64) per chunk."""
        for a in range(0, self.n, self.rows):
            v = self.f.read(a, min(a + self.rows, self.n)).reshape(-1)
            yield a, (v - self._first).astype(np.float64)

    def diffs(self, ticks: float) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
        """(index of the first interval, intervals dt in s, times t in s of rows a..b)."""
        prev: float | None = None
        for a, raw in self.raw():
            ext = raw if prev is None else np.concatenate(([prev], raw))
            dt = np.diff(ext) / ticks
            yield (a if prev is None else a - 1), dt, raw / ticks
            prev = float(raw[-1])

    def int_diffs(self) -> Iterator[np.ndarray]:
        """Intervals of the stamps as integers (float64; exact below 2**53)."""
        prev: int | None = None
        for a in range(0, self.n, self.rows):
            v = self.f.read(a, min(a + self.rows, self.n)).reshape(-1).astype(np.int64)
            ext = v if prev is None else np.concatenate(([prev], v))
            yield np.diff(ext).astype(np.float64)
            prev = int(v[-1])

    def sample_int_diffs(self) -> np.ndarray:
        step = max(1, (self.n - 1) // _MEDIAN_SAMPLE)
        return np.concatenate([d[::step] for d in self.int_diffs()])


def _median(chunks: Callable[[], Iterator[np.ndarray]], n: int, sample: np.ndarray) -> float:
    """``np.median`` of the ``n`` values yielded by ``chunks()`` (exact, bounded memory)."""
    if n % 2:
        return _kth(chunks, n, n // 2, sample)
    a = _kth(chunks, n, n // 2 - 1, sample)
    b = _kth(chunks, n, n // 2, sample)
    return float(np.mean(np.array([a, b])))


def _kth(chunks: Callable[[], Iterator[np.ndarray]], n: int, k: int,
         sample: np.ndarray) -> float:
    """The k-th smallest (0-based) of the ``n`` finite values of ``chunks()``."""
    s = np.sort(sample)
    p = int(k * s.size / n)
    d = max(16, s.size // 64)
    lo, hi = float(s[max(0, p - d)]), float(s[min(s.size - 1, p + d)])
    below = inside = 0
    for c in chunks():
        below += int(np.count_nonzero(c < lo))
        inside += int(np.count_nonzero((c >= lo) & (c <= hi)))
    if not below <= k < below + inside:  # the bracket missed (an unlucky sample): all values
        lo, hi = -math.inf, math.inf
        below, inside = 0, n
    if lo == hi:
        return lo
    if inside <= _MEDIAN_CAP:
        vals = np.concatenate([c[(c >= lo) & (c <= hi)] for c in chunks()])
        return float(np.partition(vals, k - below)[k - below])
    # too many values inside: bisect on the float64 bit pattern (monotone for ordered keys)
    lo_key, hi_key = _key(lo if math.isfinite(lo) else _min(chunks)), _key(
        hi if math.isfinite(hi) else _max(chunks))
    while lo_key < hi_key:
        mid = (lo_key + hi_key) // 2
        v = _unkey(mid)
        cnt = sum(int(np.count_nonzero(c <= v)) for c in chunks())
        if cnt >= k + 1:
            hi_key = mid
        else:
            lo_key = mid + 1
    return _unkey(lo_key)


def _min(chunks: Callable[[], Iterator[np.ndarray]]) -> float:
    return min(float(np.min(c)) for c in chunks() if c.size)


def _max(chunks: Callable[[], Iterator[np.ndarray]]) -> float:
    return max(float(np.max(c)) for c in chunks() if c.size)


def _key(v: float) -> int:
    """An integer key of a float64, ordered as the floats (sign-magnitude to two's order)."""
    b = int(np.array(v, dtype=np.float64).view(np.int64))
    return b if b >= 0 else -(b & 0x7FFFFFFFFFFFFFFF)


def _unkey(key: int) -> float:
    b = key if key >= 0 else (-key) | -0x8000000000000000
    return float(np.array(b, dtype=np.int64).view(np.float64))


def _stream_time(times: _TimeSeries, ticks: float, rate: float | None, gaps: str, label: str,
                 where: Callable[[int], str], tname: str, warns: list[str],
                 out: _TimeFile) -> tuple[float, tuple[tuple[int, int], ...]]:
    """:func:`imunoise.recording.loader._check_time` in passes over the time column: order,
    rate, gaps (refused or split); writes the times (s from the first sample) to ``out``."""
    n = times.n
    if n < 2:
        if rate is None:
            raise RecordingError(f"{label}: one sample cannot give a rate; pass rate=")
        for _, raw in times.raw():
            out.append(raw / ticks)
        return rate, ()
    n_bad = dup = 0
    first_bad = -1
    t_bad = (0.0, 0.0)
    every = max(1, (n - 1) // _MEDIAN_SAMPLE)
    sample = []
    t_prev = 0.0
    for i0, dt, t in times.diffs(ticks):
        # interval g of this chunk is interval i0 + g of the column (rows i0+g -> i0+g+1);
        # t holds the times of rows t0 .. (t0 = i0 + 1 after the first chunk)
        t0 = i0 + 1 if t.size == dt.size else i0
        out.append(t)
        neg = np.flatnonzero(dt <= 0)
        if neg.size:
            if first_bad < 0:
                first_bad = i0 + int(neg[0]) + 1
                before = first_bad - 1 - t0
                t_bad = (float(t[first_bad - t0]),
                         float(t[before]) if before >= 0 else t_prev)
            n_bad += neg.size
            dup += int(np.count_nonzero(dt[neg] == 0))
        sample.append(dt[::every])
        t_prev = float(t[-1])
    out.finish()
    if n_bad:
        raise _ld._order_error(label, where, tname, first_bad, t_bad[0], t_bad[1], n_bad, dup)

    def dts() -> Iterator[np.ndarray]:
        for _, dt, _t in times.diffs(ticks):
            yield dt

    step = _median(dts, n - 1, np.concatenate(sample))
    rate = _ld._rate_warnings(rate, step, label, warns)
    gap_i: list[np.ndarray] = []
    gap_dt: list[np.ndarray] = []
    best = (-1.0, 0, 0.0)  # (dt, gap index, t after it)
    for i0, dt, t in times.diffs(ticks):
        g = np.flatnonzero(dt > _ld.GAP_FACTOR * step)
        if g.size:
            gap_i.append(g + i0)
            gap_dt.append(dt[g])
            b = int(np.argmax(dt[g]))
            if dt[g[b]] > best[0]:
                t0 = i0 + 1 if t.size == dt.size else i0
                best = (float(dt[g[b]]), sum(x.size for x in gap_i) - g.size + b,
                        float(t[i0 + int(g[b]) + 1 - t0]))
    if not gap_i:
        return rate, ()
    gap = np.concatenate(gap_i)
    summary = _ld._gap_summary(gap, np.concatenate(gap_dt), best[2], best[1], step, where)
    if gaps == "refuse":
        raise _ld._gap_refusal(label, summary)
    segs = _ld._split_segments(gap, n)
    warns.append(f"{label}: {summary}; split into {len(segs)} segments")
    return rate, segs
