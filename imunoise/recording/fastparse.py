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
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["parse_block"]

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
    out = np.empty((rows, n_columns))
    d = _BLANK_SEP if delimiter is None else delimiter.encode()[0]
    got = _parse(buf, n_columns, d, _POW10, out)
    if got != rows:
        return None
    return out
