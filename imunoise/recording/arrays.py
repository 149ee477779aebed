"""Private helpers of :mod:`imunoise.recording`: the ``.npy`` / ``.npz`` source readers.

:func:`numpy_reader` turns the bytes of a NumPy file (read with ``allow_pickle=False``) into an
:class:`ArrayReader`, a :class:`~imunoise.recording.text.Reader` over in-memory columns. The
accepted
layouts are described in :mod:`imunoise.recording`; :func:`imunoise.recording.text.open_source`
picks
this reader by magic bytes.
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Callable

import numpy as np

from imunoise.errors import RecordingError
from imunoise.recording.text import Reader

__all__ = ["ArrayReader", "numpy_reader"]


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


def numpy_reader(data: bytes, label: str) -> ArrayReader:
    """A reader over the columns of a ``.npy`` / ``.npz`` file given as bytes."""
    try:
        obj = np.load(io.BytesIO(data), allow_pickle=False)
        if isinstance(obj, np.ndarray):
            return _npy_columns(obj, label)
        with obj:
            arrays = {k: obj[k] for k in obj.files}
    except ValueError as exc:
        if "pickle" in str(exc):
            raise RecordingError(f"{label} contains pickled Python objects (object arrays); "
                                 "refusing to load them (allow_pickle=False): save plain numeric "
                                 "arrays instead") from exc
        raise RecordingError(f"{label}: not a readable .npy/.npz file: {exc}") from exc
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise RecordingError(f"{label}: not a readable .npy/.npz file: {exc}") from exc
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
