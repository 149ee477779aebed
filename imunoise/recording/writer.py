"""Fast CSV number formatting for the drive files (private, numba).

:func:`format_rows` turns an (n, k) float64 block into the bytes of n comma-separated lines with
each value written like C's ``%.{digits}g`` (``digits`` significant digits, trailing zeros
stripped, exponent form below 1e-4 or from 10^digits on). Written values are within half a
unit of the last digit plus ~2 ulp of float64 of the exact value: the scaling by a power of ten
is done in float64 (one rounding, and the power itself is exact up to 10^22), so in about one
value in 10^4 the last digit differs from a correctly rounded printf — a difference of one unit
in the 12th digit, 1e-12 relative, far below anything the files are used for.

:func:`format_block` is the public entry of this module for :mod:`imunoise.simulate.drive`;
``digits=None`` switches to Python's shortest round-trip ``repr`` (lossless, ≈ 10x slower).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from imunoise.errors import InputError

__all__ = ["MAX_DIGITS", "format_block", "format_rows"]

#: Largest number of significant digits of the compiled formatter (int64 mantissa, float64
#: scaling: beyond 15 the digits would not be meaningful).
MAX_DIGITS = 15
_BYTES_PER_VALUE = MAX_DIGITS + 12   # sign, point, "0.000" lead, "e-308", separator


@njit(cache=True)
def _emit_int(out: np.ndarray, pos: int, v: int, width: int) -> int:  # pragma: no cover
    """Write the ``width`` decimal digits of ``v`` (zero padded) at ``out[pos]``."""
    for i in range(width - 1, -1, -1):
        out[pos + i] = 48 + v % 10
        v //= 10
    return pos + width


@njit(cache=True)
def _emit(out: np.ndarray, pos: int, x: float, digits: int,
          pow10: np.ndarray) -> int:  # pragma: no cover - compiled
    """Write ``x`` as ``%.{digits}g`` at ``out[pos]``; returns the new position."""
    if x == 0.0:
        out[pos] = 48
        return pos + 1
    if x < 0.0:
        out[pos] = 45
        pos += 1
        x = -x
    e = math.floor(math.log10(x))
    lo = pow10[digits - 1]
    hi = pow10[digits]
    m = 0
    for _ in range(3):                    # log10 may be off by one at powers of ten
        p = digits - 1 - e
        s = x
        q = p
        while q > 22:                      # extreme magnitudes: exact steps of 10^22
            s *= pow10[22]
            q -= 22
        while q < -22:
            s /= pow10[22]
            q += 22
        s = s * pow10[q] if q >= 0 else s / pow10[-q]
        m = int(s + 0.5)
        if m >= hi:
            e += 1
        elif m < lo:
            e -= 1
        else:
            break
    if m >= hi:                            # rounding carried into a new digit (9.99.. → 10)
        m //= 10
        e += 1
    # strip trailing zeros of the mantissa
    nd = digits
    while nd > 1 and m % 10 == 0:
        m //= 10
        nd -= 1
    if -4 <= e < digits:
        if e >= 0:
            if nd <= e + 1:                # integer value: digits then zeros
                pos = _emit_int(out, pos, m, nd)
                for _ in range(e + 1 - nd):
                    out[pos] = 48
                    pos += 1
                return pos
            ip = m // int(pow10[nd - e - 1])
            fp = m - ip * int(pow10[nd - e - 1])
            pos = _emit_int(out, pos, ip, e + 1)
            out[pos] = 46
            return _emit_int(out, pos + 1, fp, nd - e - 1)
        out[pos] = 48
        out[pos + 1] = 46
        pos += 2
        for _ in range(-e - 1):
            out[pos] = 48
            pos += 1
        return _emit_int(out, pos, m, nd)
    lead = m // int(pow10[nd - 1])
    out[pos] = 48 + lead
    pos += 1
    if nd > 1:
        out[pos] = 46
        pos = _emit_int(out, pos + 1, m - lead * int(pow10[nd - 1]), nd - 1)
    out[pos] = 101
    out[pos + 1] = 45 if e < 0 else 43
    pos += 2
    ae = -e if e < 0 else e
    return _emit_int(out, pos, ae, 3 if ae >= 100 else 2)


@njit(cache=True)
def format_rows(data: np.ndarray, digits: np.ndarray) -> np.ndarray:  # pragma: no cover
    """Bytes (uint8) of the CSV lines of ``data`` (n, k), ``digits[j]`` for column j."""
    n, k = data.shape
    out = np.empty(n * k * _BYTES_PER_VALUE, dtype=np.uint8)
    pow10 = np.empty(23)
    pow10[0] = 1.0
    for i in range(1, 23):
        pow10[i] = pow10[i - 1] * 10.0
    # an int64 from the start: a literal 0 would compile _emit twice (Literal[int](0), int64)
    pos = int(np.int64(0))
    for i in range(n):
        for j in range(k):
            pos = _emit(out, pos, data[i, j], digits[j], pow10)
            out[pos] = 44 if j < k - 1 else 10
            pos += 1
    return out[:pos]


def format_block(data: np.ndarray, digits: int | Sequence[int] | None) -> bytes:
    """CSV lines (bytes, ``\\n`` terminated) of a finite (n, k) float64 block.

    ``digits``: significant digits (1-15, ``%.{digits}g``-like, see the module docstring), one
    for all columns or one per column, or None for Python's shortest round-trip repr
    (lossless).
    """
    a = np.ascontiguousarray(data, dtype=np.float64)
    if digits is None:
        row = ",".join(["%r"] * a.shape[1]) + "\n"
        text: str = (row * a.shape[0]) % tuple(a.ravel().tolist())
        return text.encode("ascii")
    d = np.broadcast_to(np.asarray(digits, dtype=np.int64), (a.shape[1],)).copy()
    if np.any(d < 1) or np.any(d > MAX_DIGITS):
        raise InputError(f"digits: expected integers in [1, {MAX_DIGITS}] or None, got "
                         f"{digits!r}")
    return bytes(format_rows(a, d))
