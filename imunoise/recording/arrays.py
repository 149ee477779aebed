"""Private helpers of :mod:`imunoise.recording`: the ``.npy`` / ``.npz`` source readers.

:func:`open_arrays` reads a NumPy file (plain or gzip-compressed) into an :class:`ArrayReader`,
a :class:`~imunoise.recording.text.Reader` over in-memory columns. The accepted layouts are
described in :mod:`imunoise.recording`; :func:`imunoise.recording.text.open_source` picks this
reader by magic bytes.

Every ``.npy`` (a file or an ``.npz`` member) is read by the strict header parser of
:mod:`imunoise.recording.npyformat`, never by NumPy's pickle-capable loader, within a
:class:`~imunoise.recording.limits.ReadLimits`: an ``.npz``'s zip directory is checked
(members, declared sizes) before anything is decompressed, each member's header before its data
are read, and the decompressed bytes are counted while reading, because a directory can lie.
"""

from __future__ import annotations

import gzip
import io
import os
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np

from imunoise.errors import LimitExceededError, RecordingError
from imunoise.recording.limits import BudgetStream, ReadLimits, format_bytes, refuse
from imunoise.recording.npyformat import read_npy
from imunoise.recording.text import Reader

__all__ = ["ArrayReader", "open_arrays"]


class ArrayReader(Reader):
    word = "row"

    def __init__(self, columns: list[np.ndarray], fields: list[str] | None, label: str) -> None:
        self._columns = columns
        self.has_header = fields is not None
        self.fields = fields or [f"c{j}" for j in range(len(columns))]
        for name, col in zip(self.fields, columns, strict=True):
            if col.dtype.kind not in "biuf":
                raise RecordingError(f"{label}: column {name!r} has non-numeric dtype {col.dtype}")

    def read(self, cols: list[int], exact_col: int | None, colname: Callable[[int], str],
             split_first: bool) -> tuple[np.ndarray | None, np.ndarray, np.ndarray | None,
                                         Callable[[int], int]]:
        first = self._columns[cols[0]].astype(np.float64) if split_first else None
        rest = cols[1:] if split_first else cols
        values = np.empty((len(self._columns[0]), len(rest)))
        for i, j in enumerate(rest):
            values[:, i] = self._columns[j]
        exact = None
        if exact_col is not None and self._columns[cols[exact_col]].dtype.kind in "iu":
            exact = self._columns[cols[exact_col]].astype(np.int64)
        return first, values, exact, int


def open_arrays(path: Path, label: str, gz: bool, npz: bool,
                limits: ReadLimits) -> ArrayReader:
    """A reader over the columns of a ``.npy`` / ``.npz`` file (gzip-compressed when ``gz``).

    Raises
    ------
    RecordingError
        Unreadable file, bad header, object dtype, bad layout; :class:`LimitExceededError` when
        a budget of ``limits`` is passed (checked before the data are read).
    """
    try:
        if not npz:
            with _Source(path, label, gz, limits) as (stream, size):
                return _npy_columns(read_npy(stream, label, limits, size), label)
        if gz:  # a zip needs random access: decompress (within max_bytes) into memory first
            with _Source(path, label, gz, limits) as (stream, _):
                source: BinaryIO | Path = io.BytesIO(stream.read())
        else:
            source = path
        with zipfile.ZipFile(source) as archive:
            arrays = _npz_members(archive, label, limits)
    except (RecordingError, LimitExceededError):
        raise
    except (OSError, EOFError, zlib.error, zipfile.BadZipFile, NotImplementedError) as exc:
        raise RecordingError(f"{label}: not a readable .npy/.npz file: "
                             f"{type(exc).__name__}: {_plain(exc)}") from None
    return _table(arrays, label)


def _plain(exc: BaseException) -> str:
    """An exception's message without file paths (the server's layout stays private)."""
    text = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
    return text[:200]


class _Source:
    """Context manager: (stream counting decompressed bytes, byte size or None when gz)."""

    def __init__(self, path: Path, label: str, gz: bool, limits: ReadLimits) -> None:
        raw: BinaryIO = gzip.open(path, "rb") if gz else open(path, "rb")  # type: ignore[assignment]
        size = None if gz else os.fstat(raw.fileno()).st_size
        self.stream = BudgetStream(raw, limits.max_bytes, label)
        self.size = size

    def __enter__(self) -> tuple[BinaryIO, int | None]:
        return self.stream, self.size  # type: ignore[return-value]

    def __exit__(self, *exc: object) -> None:
        self.stream.close()


def _npz_members(archive: zipfile.ZipFile, label: str,
                 limits: ReadLimits) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` in file order, keys without ``.npy``, within ``limits``."""
    infos = archive.infolist()
    if len(infos) > limits.max_columns + 2:
        raise refuse(label, f"{len(infos)} archive members, more than {limits.max_columns} "
                     "columns (+ 'names', 'units')", "max_columns", limits.max_columns)
    declared = sum(i.file_size for i in infos)
    if declared > limits.max_bytes:
        raise refuse(label, f"the archive directory declares {format_bytes(declared)} of "
                     f"decompressed data, more than {format_bytes(limits.max_bytes)}",
                     "max_bytes", limits.max_bytes)
    arrays: dict[str, np.ndarray] = {}
    used = 0
    for info in infos:
        key = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
        if len(key) > limits.max_field_chars:
            raise refuse(label, f"an archive member name of {len(key)} characters, more than "
                         f"{limits.max_field_chars}", "max_field_chars", limits.max_field_chars)
        where = f"{label} member {key!r}"
        if not info.filename.endswith(".npy") or info.is_dir():
            raise RecordingError(f"{where} is not a .npy array; an .npz holds only .npy "
                                 "members (as written by numpy.savez)")
        room = limits.max_bytes - used
        with archive.open(info) as member:
            stream = BudgetStream(member, room, label)  # type: ignore[arg-type]
            arrays[key] = read_npy(stream, where, limits, None, room)  # type: ignore[arg-type]
            used += stream.count
    return arrays


def _table(arrays: dict[str, np.ndarray], label: str) -> ArrayReader:
    layouts = ("one 2-D array (optionally with 'names' and 'units' string arrays, one entry per "
               "column), or several equal-length 1-D arrays used as columns in file order")
    meta = {k: arrays.pop(k) for k in ("names", "units") if k in arrays}
    if len(arrays) == 1 and (meta or next(iter(arrays.values())).ndim == 2):
        arr = next(iter(arrays.values()))
        reader = _npy_columns(arr, label)
        n = len(reader.fields)
        for key, val in meta.items():
            if val.dtype.kind not in "US" or val.shape != (n,):
                raise RecordingError(f"{label}: {key!r} must be a 1-D string array of {n} entries"
                                     f" (one per column), got dtype {val.dtype} shape {val.shape}")
        if "names" in meta:
            reader.fields = [str(x) for x in meta["names"].astype(str)]
            reader.has_header = True
        if "units" in meta:
            reader.fields = [f"{nm} [{u}]" if u else nm for nm, u in
                             zip(reader.fields, meta["units"].astype(str), strict=True)]
            reader.has_header = True
        return reader
    if meta:
        raise RecordingError(f"{label}: 'names'/'units' need exactly one data array; accepted "
                             f"layouts: {layouts}")
    if not arrays:
        raise RecordingError(f"{label} holds no arrays; accepted layouts: {layouts}")
    lengths = {k: v.shape for k, v in arrays.items()}
    if any(v.ndim != 1 for v in arrays.values()) or len({v.size for v in arrays.values()}) != 1:
        raise RecordingError(f"{label}: arrays {lengths} do not form a table; accepted layouts: "
                             f"{layouts}")
    return ArrayReader(list(arrays.values()), list(arrays), label)


def _npy_columns(arr: np.ndarray, label: str) -> ArrayReader:
    if arr.dtype.names:
        return ArrayReader([arr[f].reshape(-1) for f in arr.dtype.names], list(arr.dtype.names),
                            label)
    if arr.ndim == 1:
        return ArrayReader([arr], None, label)
    if arr.ndim == 2:
        return ArrayReader(list(arr.T), None, label)
    raise RecordingError(f"{label}: expected a 1-D or 2-D array, got shape {arr.shape}")
