"""Private helper of :mod:`imunoise.nav.io`: named, unit-converted columns of a text table.

A navigation input file is a CSV (any delimiter :mod:`imunoise.recording.text` detects, optionally
gzip-compressed) with ``#`` comment lines, one header line of ``name [unit]`` fields and the
data rows. :func:`read_table` finds the requested columns by name (case-insensitive; the unit
in brackets or parentheses, as in :mod:`imunoise.recording`), converts them to SI through
:mod:`imunoise.specs.units` and refuses NaN/inf, missing columns and non-increasing time with a
message naming the file, the line and the column. Line numbers are 1-based and count every
physical line of the file (comments and blanks included).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from imunoise.errors import InputError, RecordingError
from imunoise.recording import text as _textio
from imunoise.recording.units import parse_unit
from imunoise.specs import units

__all__ = ["QUANTITIES", "Column", "NavFileError", "Table", "header_names", "iter_table",
           "read_table"]


class NavFileError(RecordingError):
    """A navigation input file cannot be read; the message names file, line and column."""


#: Physical quantity → (:mod:`imunoise.specs.units` kind of the same dimension, description, example
#: unit). ``"length"`` and ``"time"`` use the small tables below.
QUANTITIES: dict[str, tuple[str, str, str]] = {
    "time": ("time", "a time", "s"),
    "rate": ("gyro_turn_on_bias", "an angular rate", "rad/s"),
    "accel": ("accel_turn_on_bias", "an acceleration", "m/s^2"),
    "angle": ("gyro_quantization", "an angle", "rad"),
    "speed": ("accel_quantization", "a speed", "m/s"),
    "length": ("length", "a length", "m"),
    "count": ("count", "a dimensionless integer", "1"),
}
#: Units accepted for a ``"count"`` column (which may also have no unit at all).
_COUNT_UNITS = ("1", "-", "")
_LENGTHS: dict[str, float] = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "km": 1e3}


@dataclass(frozen=True)
class Column:
    """A requested column: its name, physical quantity, and whether it must be present.

    ``aliases``: other header names accepted for it (e.g. RTKLIB's ``latitude``, ``x-ecef``);
    the first of ``name``, ``*aliases`` found in the header is read, under ``name``.
    """

    name: str
    quantity: str
    required: bool = True
    aliases: tuple[str, ...] = ()


@dataclass(frozen=True)
class Table:
    """Columns of a file in SI (float64 (N,) arrays) and the row → file line map.

    Attributes
    ----------
    label : str
        File name used in messages.
    columns : dict of str to ndarray
        Requested columns found in the file, by requested name, in SI.
    units : dict of str to str
        The unit each found column was written in.
    present : tuple of str
        Names of every column in the file header (bare names, as written).
    n_rows : int
        Number of data rows.
    line_of : callable
        0-based data row → 1-based file line number.
    """

    label: str
    columns: dict[str, np.ndarray]
    units: dict[str, str]
    present: tuple[str, ...]
    n_rows: int
    line_of: Callable[[int], int]

    def where(self, row: int, name: str | None = None) -> str:
        """``"file line L"`` (and ``", column 'name'"``) of a 0-based data row."""
        col = f", column {name!r}" if name else ""
        return f"{self.label} line {self.line_of(int(row))}{col}"

    def fail(self, row: int, name: str | None, msg: str) -> NavFileError:
        """The error for data row ``row`` (0-based) and column ``name``."""
        return NavFileError(f"{self.where(row, name)}: {msg}")


def _factor(quantity: str, unit: str) -> float:
    """Factor from ``unit`` to SI for ``quantity``; InputError with the reason otherwise."""
    kind, what, example = QUANTITIES[quantity]
    if quantity == "time":
        return parse_unit(unit, "time")[1]
    if quantity == "count":
        if unit.strip() not in _COUNT_UNITS:
            raise InputError(f"unit {unit!r} is not {what} unit (write '[1]' or no unit)")
        return 1.0
    if quantity == "length":
        u = unit.strip().lower()
        if u not in _LENGTHS:
            raise InputError(f"unit {unit!r} is not {what} unit (supported: "
                             f"{', '.join(_LENGTHS)})")
        return _LENGTHS[u]
    try:
        return float(units.to_si(f"1 {unit}", kind))
    except InputError:
        raise InputError(f"unit {unit!r} is not {what} unit (e.g. {example})") from None


def _key(name: str) -> str:
    return name.strip().lower().replace(" ", "_").replace("-", "_")


def header_names(path: str | os.PathLike[str]) -> tuple[str, ...]:
    """Bare column names of a file's header (the data are not parsed)."""
    p = Path(os.fspath(path))
    try:
        reader = _textio.open_source(p, p.name)
    except NavFileError:
        raise
    except RecordingError as exc:
        raise NavFileError(str(exc)) from None
    try:
        if not reader.has_header:
            raise NavFileError(f"{p.name}: no header line; the first non-comment line must "
                               f"name the columns, e.g. 'time [s],...'")
        return tuple(_textio.split_name_unit(reader.fields)[0])
    finally:
        reader.close()


def read_table(path: str | os.PathLike[str], columns: Sequence[Column], *,
               unit_overrides: Mapping[str, str] | None = None,
               time_column: str = "time") -> Table:
    """Read the requested columns of a navigation text file (see the module docstring).

    Parameters
    ----------
    path : path
        The file (text, optionally ``.gz``).
    columns : sequence of Column
        The columns wanted; the first must be the time column ``time_column``.
    unit_overrides : mapping, optional
        ``{column name: unit}``: beats the header unit (for files without units).
    time_column : str
        Name of the time column: strictly increasing values are required.

    Raises
    ------
    NavFileError
        Unreadable file, no header, a missing required column, a column without a unit or with
        a unit of the wrong dimension, a non-number, NaN/inf, or a non-increasing time.
    """
    p = Path(os.fspath(path))
    try:
        return _read_table(p, columns, unit_overrides, time_column)
    except NavFileError:
        raise
    except RecordingError as exc:    # the text reader's own messages (file, line, column)
        raise NavFileError(str(exc)) from None


def _open(p: Path, columns: Sequence[Column], unit_overrides: Mapping[str, str] | None
          ) -> tuple[Any, list[str], list[tuple[Column, int, str, float]]]:
    """Open ``p``, check its header against ``columns``: (reader, names, found columns with
    their file index, unit and SI factor). The reader is closed on an error."""
    label = p.name
    reader = _textio.open_source(p, label)
    try:
        if not reader.has_header:
            raise NavFileError(f"{label}: no header line; the first non-comment line must name "
                               f"the columns, e.g. 'time [s],...'")
        table = getattr(reader, "_table", None)
        header_line = getattr(table, "header_line", None)
        hdr = f"{label} line {header_line} (header)" if header_line else f"{label} (header)"
        names, header_units = _textio.split_name_unit(reader.fields)
        index: dict[str, int] = {}
        for j, nm in enumerate(names):
            index.setdefault(_key(nm), j)
        overrides = {_key(k): v for k, v in (unit_overrides or {}).items()}
        unknown = sorted(set(overrides) - {_key(c.name) for c in columns})
        if unknown:
            raise NavFileError(f"{label}: units given for {unknown[0]!r}, which is not a column "
                               f"this reader uses ({', '.join(c.name for c in columns)})")
        found: list[tuple[Column, int, str, float]] = []
        for c in columns:
            jj = next((index[_key(a)] for a in (c.name, *c.aliases) if _key(a) in index),
                      None)
            if jj is None:
                if c.required:
                    raise NavFileError(f"{hdr}: missing column {c.name!r} "
                                       f"(e.g. '{c.name} [{QUANTITIES[c.quantity][2]}]'); "
                                       f"columns: {', '.join(repr(n) for n in names)}")
                continue
            j = jj
            unit = overrides.get(_key(c.name)) or header_units[j]
            if unit is None and c.quantity == "count":
                unit = "1"
            if unit is None:
                raise NavFileError(f"{hdr}, column {names[j]!r}: no unit; write it as "
                                   f"'{names[j]} [{QUANTITIES[c.quantity][2]}]'")
            try:
                factor = _factor(c.quantity, unit)
            except InputError as exc:
                raise NavFileError(f"{hdr}, column {names[j]!r}: {exc}") from None
            found.append((c, j, unit, factor))
    except BaseException:
        reader.close()
        raise
    return reader, names, found


def _read_table(p: Path, columns: Sequence[Column], unit_overrides: Mapping[str, str] | None,
                time_column: str) -> Table:
    label = p.name
    reader, names, found = _open(p, columns, unit_overrides)
    try:
        cols = [j for _, j, _, _ in found]
        _, values, _, line_of = reader.read(cols, None, lambda j: names[j], split_first=False)
    finally:
        reader.close()
    if values.shape[0] == 0:
        raise NavFileError(f"{label}: no data rows")
    return _to_si(label, names, found, values, line_of, time_column, None)


def _to_si(label: str, names: list[str], found: list[tuple[Column, int, str, float]],
           values: np.ndarray, line_of: Callable[[int], int], time_column: str,
           prev: tuple[float, int] | None) -> Table:
    """The Table of parsed rows: finite values in SI, strictly increasing time (also after
    ``prev``: the time and line of the previous block's last row)."""
    n = values.shape[0]
    out: dict[str, np.ndarray] = {}
    used_units: dict[str, str] = {}
    tbl = Table(label, out, used_units, tuple(names), n, line_of)
    for i, (c, j, unit, factor) in enumerate(found):
        v = np.ascontiguousarray(values[:, i])
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise tbl.fail(int(bad[0]), names[j], f"non-finite value {float(v[bad[0]])} "
                           f"({bad.size} in this column)")
        if factor != 1.0:
            v = v * factor
        out[c.name] = v
        used_units[c.name] = unit
    t = out.get(time_column)
    if t is not None and prev is not None and n and not t[0] > prev[0]:
        raise tbl.fail(0, time_column, f"time {float(t[0]):.10g} s is not after the previous "
                       f"row's {prev[0]:.10g} s ({label} line {prev[1]}); times must increase "
                       f"strictly")
    if t is not None and n > 1:
        dt = np.diff(t)
        bad = np.flatnonzero(~(dt > 0.0))
        if bad.size:
            i = int(bad[0]) + 1
            raise tbl.fail(i, time_column, f"time {float(t[i]):.10g} s is not after the "
                           f"previous row's {float(t[i - 1]):.10g} s ({tbl.where(i - 1)}); "
                           f"times must increase strictly ({bad.size} such row(s))")
    return tbl


def iter_table(path: str | os.PathLike[str], columns: Sequence[Column], *,
               unit_overrides: Mapping[str, str] | None = None, time_column: str = "time",
               rows: int = 65536) -> Iterator[Table]:
    """:func:`read_table` block by block, in bounded memory: Tables of about ``rows`` rows
    (at least 1; the file is parsed in blocks of ``CHUNK_BYTES`` of text), with the same
    checks and messages (line numbers of the file; time increasing across blocks too).
    ``.npy``/``.npz`` files are read whole (one Table)."""
    p = Path(os.fspath(path))
    label = p.name
    try:
        reader, names, found = _open(p, columns, unit_overrides)
    except NavFileError:
        raise
    except RecordingError as exc:
        raise NavFileError(str(exc)) from None
    tab = getattr(reader, "_table", None)
    if tab is None:
        reader.close()
        yield read_table(p, columns, unit_overrides=unit_overrides, time_column=time_column)
        return
    # blocks of about ``rows`` lines (~100 bytes each), not the 16 MB of a whole-file read
    tab.block_bytes = min(_textio.CHUNK_BYTES, max(1 << 16, 128 * int(rows)))
    cols = [j for _, j, _, _ in found]
    prev: tuple[float, int] | None = None
    pend: list[np.ndarray] = []
    lmap = _textio.LineMap()
    n_all = 0

    def emit() -> Table:
        nonlocal pend, lmap, prev
        vals = pend[0] if len(pend) == 1 else np.concatenate(pend)
        tbl = _to_si(label, names, found, vals, lmap.line, time_column, prev)
        if time_column in tbl.columns:
            prev = (float(tbl.columns[time_column][-1]), tbl.line_of(tbl.n_rows - 1))
        pend, lmap = [], _textio.LineMap()
        return tbl

    try:
        for block, line_rows in tab.iter_blocks(cols, None, lambda j: names[j]):
            v = block.values
            start = 0
            while start < v.shape[0]:  # cut big blocks into ~rows pieces
                have = sum(x.shape[0] for x in pend)
                take = min(v.shape[0] - start, max(rows - have, 1))
                piece = v[start:start + take]
                lines = (line_rows + start if isinstance(line_rows, int)
                         else line_rows[start:start + take])
                pend.append(piece)
                lmap.add(lines, piece.shape[0])
                n_all += piece.shape[0]
                start += take
                if have + take >= rows:
                    yield emit()
        if pend:
            yield emit()
    except RecordingError as exc:
        if isinstance(exc, NavFileError):
            raise
        raise NavFileError(str(exc)) from None
    finally:
        reader.close()
    if n_all == 0:
        raise NavFileError(f"{label}: no data rows")
