"""Compiled kernels of the Allan family (numba).

Every kernel works on one channel's *phase* ``x`` (a contiguous float64 array of ``n`` points,
the time integral of the rate samples) and a vector of averaging factors ``ms``. They return the
raw sums of squared differences; :mod:`imunoise.stats.deviations` turns them into variances.
Definitions follow NIST SP1065 (Riley 2008): eqs. of §5.2 for AVAR, OAVAR, MVAR, HVAR, OHVAR
and TOTVAR. Work over the averaging factors is spread over the machine's cores with ``prange``;
each pass reads the phase once and allocates nothing of size ``n``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = [
    "phase_detrended",
    "phase_from_rate",
    "sums_for_m",
]

# Bit flags selecting which sums to compute in one fused pass per averaging factor.
F_AVAR = 1  # non-overlapping Allan
F_OAVAR = 2  # overlapping Allan
F_MVAR = 4  # modified Allan (and TVAR)
F_HVAR = 8  # non-overlapping Hadamard
F_OHVAR = 16  # overlapping Hadamard
F_TOTVAR = 32  # total variance (SP1065, doubly reflected)
N_SUMS = 6

# Re-synchronise the running MVAR inner sum at least every this many steps (bounds round-off).
_RESYNC_MVAR = 1 << 16


@njit(cache=True)
def phase_from_rate(y: np.ndarray, tau0: float) -> np.ndarray:  # pragma: no cover - compiled
    """Phase (n+1,) from one channel of rate samples y (n,), mean removed first.

    ``x[0] = 0``, ``x[i+1] = x[i] + tau0 (y[i] - mean(y))``. Removing the mean (a constant rate
    offset, i.e. a linear phase) changes none of the statistics but keeps the phase small, so
    second differences keep their precision on long recordings with a large offset (gravity).
    Mean and running sum use compensated (Kahan) summation.
    """
    n = y.shape[0]
    s = 0.0
    c = 0.0
    for i in range(n):
        v = y[i] - c
        t = s + v
        c = (t - s) - v
        s = t
    mean = s / n
    x = np.empty(n + 1)
    x[0] = 0.0
    s = 0.0
    c = 0.0
    for i in range(n):
        v = (y[i] - mean) * tau0 - c
        t = s + v
        c = (t - s) - v
        s = t
        x[i + 1] = s
    return x


@njit(cache=True)
def phase_detrended(x: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Copy of a phase series with the line through its end points removed.

    A linear phase (a constant frequency offset) changes none of the statistics; removing it
    keeps the numbers small for the differencing kernels.
    """
    n = x.shape[0]
    out = np.empty(n)
    x0 = x[0]
    slope = (x[n - 1] - x0) / (n - 1) if n > 1 else 0.0
    for i in range(n):
        out[i] = (x[i] - x0) - slope * i
    return out


@njit(cache=True, inline="always")
def _refl(x: np.ndarray, j: int, n: int) -> float:  # pragma: no cover - compiled
    """SP1065 even (uninverted) reflection of the phase about both end points."""
    if j < 0:
        return float(2.0 * x[0] - x[-j])
    if j > n - 1:
        return float(2.0 * x[n - 1] - x[2 * (n - 1) - j])
    return float(x[j])


@njit(cache=True, fastmath=True)
def _inner(x: np.ndarray, j: int, m: int) -> float:  # pragma: no cover - compiled
    """MVAR inner sum of the m second differences starting at j, computed exactly."""
    acc = 0.0
    for i in range(j, j + m):
        acc += x[i + 2 * m] - 2.0 * x[i + m] + x[i]
    return acc


@njit(cache=True, fastmath=True)
def _fused(x: np.ndarray, m: int, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """OAVAR, OHVAR, MVAR and TOTVAR sums for one m in a single pass over the phase.

    With ``e2(i) = x[i+2m] − 2x[i+m] + x[i]`` and ``e3(i) = e2(i+m) − e2(i)`` (the Hadamard
    third difference), one pass loads x[i], x[i+m], x[i+2m], x[i+3m] once and accumulates

    * OAVAR: Σ e2(i)², i < n − 2m;
    * OHVAR: Σ e3(i)², i < n − 3m;
    * MVAR: Σ_j inner(j)² with inner(j) = Σ_{i=j}^{j+m−1} e2(i); since
      inner(j+1) = inner(j) + e3(j) the inner sums are a running sum of e3, recomputed exactly
      every ``max(_RESYNC_MVAR, 16m)`` steps to bound round-off;
    * TOTVAR: its interior terms (no reflection, m ≤ i ≤ n−1−m) are exactly the OAVAR terms
      e2(i − m)², so only the 2(m − 1) reflected end terms are added (SP1065 reflection).

    Writes columns 1 (OAVAR), 2 (MVAR), 4 (OHVAR), 5 (TOTVAR) of ``out``; NaN where undefined.
    """
    n = x.shape[0]
    n2 = n - 2 * m
    n3 = n - 3 * m
    nt = n - 3 * m + 1
    s2 = 0.0
    s3 = 0.0
    smv = 0.0
    if nt > 0:
        inner = _inner(x, 0, m)
        period = _RESYNC_MVAR if _RESYNC_MVAR > 16 * m else 16 * m
        for i in range(n3):
            a = x[i]
            b = x[i + m]
            c = x[i + 2 * m]
            d = x[i + 3 * m]
            e2 = c - 2.0 * b + a
            e3 = d - 3.0 * c + 3.0 * b - a
            s2 += e2 * e2
            s3 += e3 * e3
            smv += inner * inner
            if (i + 1) % period == 0:
                inner = _inner(x, i + 1, m)
            else:
                inner += e3
        smv += inner * inner  # j = n - 3m
        start = n3 if n3 > 0 else 0
    else:
        start = 0
    for i in range(start, n2):
        e2 = x[i + 2 * m] - 2.0 * x[i + m] + x[i]
        s2 += e2 * e2
    out[1] = s2 if n2 > 0 else np.nan
    out[4] = s3 if n3 > 0 else np.nan
    out[2] = smv if nt > 0 else np.nan
    if n2 > 0 and n >= 3:
        st = s2
        for i in range(1, m):
            e = _refl(x, i - m, n) - 2.0 * x[i] + _refl(x, i + m, n)
            st += e * e
        for i in range(max(n - m, m), n - 1):
            e = _refl(x, i - m, n) - 2.0 * x[i] + _refl(x, i + m, n)
            st += e * e
        out[5] = st
    else:
        out[5] = np.nan


@njit(cache=True, fastmath=True)
def _sums_one(x: np.ndarray, m: int, flags: int, out: np.ndarray) -> None:  # pragma: no cover
    """All requested sums for one averaging factor m (one row of ``out``)."""
    n = x.shape[0]
    if flags & (F_OAVAR | F_OHVAR | F_MVAR | F_TOTVAR):
        _fused(x, m, out)
    if flags & F_AVAR:
        nd = (n - 1) // m - 1  # number of non-overlapping terms
        s = 0.0
        for j in range(nd):
            i = j * m
            e = x[i + 2 * m] - 2.0 * x[i + m] + x[i]
            s += e * e
        out[0] = s if nd > 0 else np.nan
    if flags & F_HVAR:
        nd = (n - 1) // m - 2
        s = 0.0
        for j in range(nd):
            i = j * m
            e = x[i + 3 * m] - 3.0 * x[i + 2 * m] + 3.0 * x[i + m] - x[i]
            s += e * e
        out[3] = s if nd > 0 else np.nan


@njit(cache=True, parallel=True)
def sums_for_m(x: np.ndarray, ms: np.ndarray, flags: int) -> np.ndarray:  # pragma: no cover
    """Raw sums of squared differences, shape (len(ms), N_SUMS), for one channel's phase.

    Columns: 0 AVAR, 1 OAVAR, 2 MVAR, 3 HVAR, 4 OHVAR, 5 TOTVAR; NaN where not requested or
    not defined. The averaging factors are processed in parallel, largest first so that the
    long MVAR re-synchronisations are balanced across threads.
    """
    k = ms.shape[0]
    out = np.full((k, N_SUMS), np.nan)
    for t in prange(k):
        _sums_one(x, ms[t], flags, out[t])
    return out
