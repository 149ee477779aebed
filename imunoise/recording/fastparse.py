"""Compiled parser of plain numeric text blocks (private to :mod:`imunoise.recording.text`).

:func:`parse_block` reads a block of lines of exactly ``n_columns`` decimal numbers separated by
one delimiter byte (or by runs of blanks) into float64, about 10x faster than
:func:`numpy.loadtxt`, and gives up (status ≠ 0) on anything else — a comment, a blank line, a
quote, ``nan``/``inf``, a wrong number of fields, a number with more than 15 significant
digits or a decimal exponent beyond ±22 — leaving the block to the general path, which parses
it or names the bad line. Every value it does return is the correctly rounded float64 of its
decimal text, as ``strtod`` gives: the mantissa w (≤ 15 digits) is exact in float64, so is
10^|e| for |e| ≤ 22, and one IEEE multiplication or division of two exact values rounds
correctly (Clinger 1990, "How to read floating point numbers accurately", PLDI; the "fast
path" of every modern ``strtod``). Runs without the GIL.

:func:`scan_lines` is the compiled line census of a block, run before parsing: the line count,
the data lines (not blank, not comment-only), the first line longer than a byte limit and the
first run of blank/comment lines longer than a byte limit (continued from the previous block),
in one linear pass and constant memory (plus, on request, one index per data line).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["SCAN_BLANK_RUN", "SCAN_LONG_LINE", "SCAN_OK", "parse_block", "scan_lines"]

_POW10 = np.array([10.0**i for i in range(23)])
_BLANK_SEP = -1


@njit(cache=True, nogil=True)
def _parse(buf: np.ndarray, n_columns: int, delim: int, pow10: np.ndarray,
           out: np.ndarray) -> int:  # pragma: no cover - compiled
    """Fill ``out`` (rows, n_columns); the number of rows, or −1 (not a plain block)."""
    n = buf.size
    i = 0
    row = 0
    rows = out.shape[0]
    while i < n:
        if row >= rows:
            return -1
        for col in range(n_columns):
            while i < n and (buf[i] == 32 or buf[i] == 9) and delim != 9:
                i += 1
            if i >= n:
                return -1
            neg = False
            c = buf[i]
            if c == 45 or c == 43:
                neg = c == 45
                i += 1
            w = 0
            nd = 0  # significant digits in w
            e10 = 0
            seen = False
            dot = False
            while i < n:  # digits, with at most one decimal point among them
                c = buf[i]
                if c == 46 and not dot:
                    dot = True
                    i += 1
                    continue
                if not 48 <= c <= 57:
                    break
                d = c - 48
                seen = True
                if nd > 0 or d != 0:
                    if nd >= 15:
                        return -1
                    w = w * 10 + d
                    nd += 1
                if dot:
                    e10 -= 1
                i += 1
            if not seen:
                return -1
            if i < n and (buf[i] == 101 or buf[i] == 69):
                i += 1
                eneg = False
                if i < n and (buf[i] == 45 or buf[i] == 43):
                    eneg = buf[i] == 45
                    i += 1
                ev = 0
                ne = 0
                while i < n and 48 <= buf[i] <= 57:
                    ev = ev * 10 + (buf[i] - 48)
                    ne += 1
                    if ne > 4:
                        return -1
                    i += 1
                if ne == 0:
                    return -1
                e10 += -ev if eneg else ev
            if w == 0:
                v = 0.0
            elif e10 >= 0:
                if e10 > 22:
                    return -1
                v = float(w) * pow10[e10]
            else:
                if e10 < -22:
                    return -1
                v = float(w) / pow10[-e10]
            out[row, col] = -v if neg else v
            # the separator (or the end of the line after the last field)
            i0 = i
            while i < n and (buf[i] == 32 or buf[i] == 9) and delim != 9:
                i += 1
            if col < n_columns - 1:
                if delim == _BLANK_SEP:
                    if i == i0 or i >= n or buf[i] == 10 or buf[i] == 13:
                        return -1
                    continue  # the blanks were the separator
                if i >= n or buf[i] != delim:
                    return -1
                i += 1
            else:
                if i < n and buf[i] == 13:
                    i += 1
                if i < n:
                    if buf[i] != 10:
                        return -1
                    i += 1
        row += 1
    return row


def parse_block(chunk: bytes, n_columns: int, delimiter: str | None) -> np.ndarray | None:
    """The (rows, n_columns) float64 values of a plain numeric block, or None (module
    docstring); ``delimiter`` one byte, None: runs of blanks."""
    if n_columns < 1 or (delimiter is not None and len(delimiter.encode()) != 1):
        return None
    buf = np.frombuffer(chunk, dtype=np.uint8)
    if buf.size == 0:
        return None
    rows = int(np.count_nonzero(buf == 10)) + (0 if chunk.endswith(b"\n") else 1)
    if buf.size < rows * 2 * n_columns - 1:
        return None  # some line is shorter than n_columns digits and separators: not plain
    out = np.empty((rows, n_columns))  # so at most 4 bytes of output per byte of text
    d = _BLANK_SEP if delimiter is None else delimiter.encode()[0]
    got = _parse(buf, n_columns, d, _POW10, out)
    if got != rows:
        return None
    return out


#: :func:`scan_lines` status: all lines within the limits.
SCAN_OK: int = 0
#: :func:`scan_lines` status: a line longer than ``max_line`` bytes.
SCAN_LONG_LINE: int = 1
#: :func:`scan_lines` status: a run of blank/comment lines longer than ``max_blank`` bytes.
SCAN_BLANK_RUN: int = 2


@njit(cache=True, nogil=True)
def _scan(buf: np.ndarray, max_line: int, max_blank: int, carry: int,
          out: np.ndarray) -> tuple[int, int, int, int, int]:  # pragma: no cover - compiled
    """(status, line, n_lines, n_data, run); fills ``out`` with data line indices if sized."""
    n = buf.size
    fill = out.size > 0
    line = 0
    n_data = 0
    run = carry
    start = 0
    i = 0
    while start < n:
        first = -1  # first byte of the line that is not a blank
        i = start
        while i < n and buf[i] != 10:
            if first < 0:
                c = buf[i]
                if not (c == 32 or c == 9 or c == 13 or c == 12 or c == 11):
                    first = c
            i += 1
        length = i - start
        if length > max_line:
            return 1, line, line + 1, n_data, run
        if first < 0 or first == 35:
            run += length + (1 if i < n else 0)
            if run > max_blank:
                return 2, line, line + 1, n_data, run
        else:
            run = 0
            if fill:
                out[n_data] = line
            n_data += 1
        line += 1
        start = i + 1
    return 0, line, line, n_data, run


def scan_lines(chunk: bytes, max_line: int, max_blank: int, carry: int = 0,
               indices: bool = False) -> tuple[int, int, int, int, int, np.ndarray | None]:
    """The line census of a text block.

    Parameters
    ----------
    chunk : bytes
        Whole lines (the last one may lack its newline).
    max_line : int
        Longest allowed line, bytes (newline excluded).
    max_blank : int
        Longest allowed run of blank or comment-only lines, bytes (newlines included).
    carry : int
        Bytes of the blank/comment run that ended the previous block.
    indices : bool
        Also return the 0-based indices (within ``chunk``) of the data lines.

    Returns
    -------
    status : int
        :data:`SCAN_OK`, :data:`SCAN_LONG_LINE` or :data:`SCAN_BLANK_RUN`.
    line : int
        0-based line (within ``chunk``) where the status applies (the line count when OK).
    n_lines, n_data : int
        Lines scanned and data lines among them.
    run : int
        Bytes of the blank/comment run at the end (the next block's ``carry``).
    data_lines : ndarray of int64 or None
        With ``indices`` and status OK.
    """
    buf = np.frombuffer(chunk, dtype=np.uint8)
    empty = np.empty(0, dtype=np.int64)
    status, line, n_lines, n_data, run = _scan(buf, max_line, max_blank, carry, empty)
    if not indices or status != SCAN_OK:
        return status, line, n_lines, n_data, run, None
    out = np.empty(max(n_data, 1), dtype=np.int64)
    _scan(buf, max_line, max_blank, carry, out)
    return status, line, n_lines, n_data, run, out[:n_data]
