"""Compiled kernels of the Allan family (numba).

Every kernel works on one channel's *phase* ``x`` (a contiguous float64 array of ``n`` points,
the time integral of the rate samples) and a vector of averaging factors ``ms``. They return the
raw sums of squared differences; :mod:`imunoise.stats.deviations` turns them into variances.
Definitions follow NIST SP1065 (Riley 2008): eqs. of §5.2 for AVAR, OAVAR, MVAR, HVAR, OHVAR
and TOTVAR. Work over the averaging factors is spread over the machine's cores with ``prange``;
each pass reads the phase once and allocates nothing of size ``n``.

Each statistic pays only for itself (:func:`sums_for_m` with its ``flags``): OAVAR (and TOTVAR,
whose interior terms are the OAVAR terms) asked alone runs one cache-blocked sweep over the
phase for all averaging factors (:func:`oavar_sums`); MVAR and OHVAR asked alone each run their
own branch-free loop over contiguous views of the phase (which LLVM vectorises); only when second-
and third-difference statistics are asked together do they share the fused pass. The sums of a
statistic alone agree with the fused pass to a few ulp (≤ 1e-14 relative measured; the tests
require 1e-12), the fused pass itself is unchanged bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = [
    "oavar_sums",
    "phase_detrended",
    "phase_from_rate",
    "phase_from_rate_parallel",
    "phases_all",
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


#: Samples per block of the phase build: blocks are summed and integrated independently (in
#: parallel for one channel), then joined by their compensated offsets.
PHASE_BLOCK = 1 << 16


@njit(cache=True, inline="always")
def _block_sum(y: np.ndarray, lo: int, hi: int) -> float:  # pragma: no cover - compiled
    """Plain sum of y[lo:hi] in four interleaved lanes (only the mean uses it: an error in the
    mean adds a linear phase, which no statistic sees)."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    i = lo
    while i + 4 <= hi:
        s0 += y[i]
        s1 += y[i + 1]
        s2 += y[i + 2]
        s3 += y[i + 3]
        i += 4
    while i < hi:
        s0 += y[i]
        i += 1
    return (s0 + s1) + (s2 + s3)


@njit(cache=True, inline="always")
def _block_prefix(y: np.ndarray, lo: int, hi: int, mean: float, tau0: float,
                  x: np.ndarray) -> tuple[float, float]:  # pragma: no cover - compiled
    """x[i+1] = compensated running sum of tau0 (y - mean) from lo; returns the block's (sum,
    compensation)."""
    s = 0.0
    c = 0.0
    for i in range(lo, hi):
        v = (y[i] - mean) * tau0 - c
        t = s + v
        c = (t - s) - v
        s = t
        x[i + 1] = s
    return s, c


@njit(cache=True, inline="always")
def _group_prefix(y: np.ndarray, g: int, nb: int, n: int, mean: float, tau0: float,
                  x: np.ndarray, tot: np.ndarray, comp: np.ndarray) -> None:  # pragma: no cover
    """:func:`_block_prefix` of the four blocks 4g..4g+3 interleaved (four independent
    dependency chains keep the core busy; each block's operations are exactly those of
    :func:`_block_prefix`)."""
    b0 = 4 * g
    if b0 + 4 > nb or (b0 + 4) * PHASE_BLOCK > n:  # a short group: block by block
        for b in range(b0, min(nb, b0 + 4)):
            tot[b], comp[b] = _block_prefix(y, b * PHASE_BLOCK, min(n, (b + 1) * PHASE_BLOCK),
                                            mean, tau0, x)
        return
    o0 = b0 * PHASE_BLOCK
    o1 = o0 + PHASE_BLOCK
    o2 = o1 + PHASE_BLOCK
    o3 = o2 + PHASE_BLOCK
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    c0 = 0.0
    c1 = 0.0
    c2 = 0.0
    c3 = 0.0
    for i in range(PHASE_BLOCK):
        v0 = (y[o0 + i] - mean) * tau0 - c0
        v1 = (y[o1 + i] - mean) * tau0 - c1
        v2 = (y[o2 + i] - mean) * tau0 - c2
        v3 = (y[o3 + i] - mean) * tau0 - c3
        t0 = s0 + v0
        t1 = s1 + v1
        t2 = s2 + v2
        t3 = s3 + v3
        c0 = (t0 - s0) - v0
        c1 = (t1 - s1) - v1
        c2 = (t2 - s2) - v2
        c3 = (t3 - s3) - v3
        s0 = t0
        s1 = t1
        s2 = t2
        s3 = t3
        x[o0 + i + 1] = s0
        x[o1 + i + 1] = s1
        x[o2 + i + 1] = s2
        x[o3 + i + 1] = s3
    tot[b0] = s0
    tot[b0 + 1] = s1
    tot[b0 + 2] = s2
    tot[b0 + 3] = s3
    comp[b0] = c0
    comp[b0 + 1] = c1
    comp[b0 + 2] = c2
    comp[b0 + 3] = c3


@njit(cache=True, inline="always")
def _mean_of_blocks(parts: np.ndarray, n: int) -> float:  # pragma: no cover - compiled
    s = 0.0
    c = 0.0
    for b in range(parts.shape[0]):
        v = parts[b] - c
        t = s + v
        c = (t - s) - v
        s = t
    return s / n


@njit(cache=True, inline="always")
def _offsets(tot: np.ndarray, comp: np.ndarray, hi_o: np.ndarray,
             lo_o: np.ndarray) -> None:  # pragma: no cover - compiled
    """Compensated running offsets (hi + lo parts) of the blocks from their (sum, comp)."""
    s = 0.0
    c = 0.0
    for b in range(tot.shape[0]):
        hi_o[b] = s
        lo_o[b] = -c
        v = (tot[b] - comp[b]) - c
        t = s + v
        c = (t - s) - v
        s = t


@njit(cache=True, inline="always")
def _shift_block(x: np.ndarray, lo: int, hi: int, o_hi: float,
                 o_lo: float) -> None:  # pragma: no cover - compiled
    for i in range(lo + 1, hi + 1):
        x[i] = o_hi + (x[i] + o_lo)


@njit(cache=True)
def phase_from_rate(y: np.ndarray, tau0: float) -> np.ndarray:  # pragma: no cover - compiled
    """Phase (n+1,) from one channel of rate samples y (n,), mean removed first.

    ``x[0] = 0``, ``x[i+1] = x[i] + tau0 (y[i] - mean(y))``. Removing the mean (a constant rate
    offset, i.e. a linear phase) changes none of the statistics but keeps the phase small, so
    second differences keep their precision on long recordings with a large offset (gravity).
    The running sum is compensated (Kahan) within blocks of :data:`PHASE_BLOCK` samples, which
    are joined by compensated offsets (two roundings per point: within ~1 ulp of the phase).
    :func:`phase_from_rate_parallel` computes the same numbers bit for bit with the blocks
    spread over the cores.
    """
    n = y.shape[0]
    nb = max(1, (n + PHASE_BLOCK - 1) // PHASE_BLOCK)
    parts = np.empty(nb)
    for b in range(nb):
        parts[b] = _block_sum(y, b * PHASE_BLOCK, min(n, (b + 1) * PHASE_BLOCK))
    mean = _mean_of_blocks(parts, n) if n > 0 else 0.0
    x = np.empty(n + 1)
    x[0] = 0.0
    tot = np.empty(nb)
    comp = np.empty(nb)
    for g in range((nb + 3) // 4):
        _group_prefix(y, g, nb, n, mean, tau0, x, tot, comp)
    hi_o = np.empty(nb)
    lo_o = np.empty(nb)
    _offsets(tot, comp, hi_o, lo_o)
    for b in range(1, nb):
        _shift_block(x, b * PHASE_BLOCK, min(n, (b + 1) * PHASE_BLOCK), hi_o[b], lo_o[b])
    return x


@njit(cache=True, parallel=True)
def phase_from_rate_parallel(y: np.ndarray, tau0: float) -> np.ndarray:  # pragma: no cover
    """:func:`phase_from_rate` (bit for bit) with its blocks spread over the cores: for one
    channel (for several, :func:`phases_all` runs the channels in parallel instead)."""
    n = y.shape[0]
    nb = max(1, (n + PHASE_BLOCK - 1) // PHASE_BLOCK)
    parts = np.empty(nb)
    for b in prange(nb):
        parts[b] = _block_sum(y, b * PHASE_BLOCK, min(n, (b + 1) * PHASE_BLOCK))
    mean = _mean_of_blocks(parts, n) if n > 0 else 0.0
    x = np.empty(n + 1)
    x[0] = 0.0
    tot = np.empty(nb)
    comp = np.empty(nb)
    for g in prange((nb + 3) // 4):
        _group_prefix(y, g, nb, n, mean, tau0, x, tot, comp)
    hi_o = np.empty(nb)
    lo_o = np.empty(nb)
    _offsets(tot, comp, hi_o, lo_o)
    for b in prange(1, nb):
        _shift_block(x, b * PHASE_BLOCK, min(n, (b + 1) * PHASE_BLOCK), hi_o[b], lo_o[b])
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


@njit(cache=True, parallel=True)
def phases_all(data: np.ndarray, tau0: float, rate_data: bool) -> np.ndarray:  # pragma: no cover
    """Phases of every channel of (n, k) samples at once, shape (k, n + 1) (or (k, n) for
    phase data), channels in parallel; row j is exactly :func:`phase_from_rate` (rate data)
    or :func:`phase_detrended` (phase data) of column j, each row contiguous."""
    n, k = data.shape
    out = np.empty((k, n + 1 if rate_data else n))
    for j in prange(k):
        if rate_data:
            out[j] = phase_from_rate(data[:, j], tau0)
        else:
            out[j] = phase_detrended(data[:, j])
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
def _oavar_sum(x: np.ndarray, m: int) -> float:  # pragma: no cover - compiled
    """OAVAR sum Σ e2(i)², i < n − 2m, alone (a branch-free loop the compiler vectorises)."""
    n2 = x.shape[0] - 2 * m
    if n2 <= 0:
        return 0.0
    # contiguous views instead of offset indexing: the loop then vectorises (3x faster)
    a = x[:n2]
    b = x[m:m + n2]
    c = x[2 * m:2 * m + n2]
    s = 0.0
    for i in range(n2):
        e = c[i] - 2.0 * b[i] + a[i]
        s += e * e
    return s


@njit(cache=True, fastmath=True)
def _ohvar_sum(x: np.ndarray, m: int) -> float:  # pragma: no cover - compiled
    """OHVAR sum Σ e3(i)², i < n − 3m, alone."""
    n3 = x.shape[0] - 3 * m
    if n3 <= 0:
        return 0.0
    a = x[:n3]
    b = x[m:m + n3]
    c = x[2 * m:2 * m + n3]
    d = x[3 * m:3 * m + n3]
    s = 0.0
    for i in range(n3):
        e = d[i] - 3.0 * c[i] + 3.0 * b[i] - a[i]
        s += e * e
    return s


# no re-association where a small running sum meets large phase values
_NO_REASSOC = {"nnan", "ninf", "nsz", "arcp", "contract", "afn"}


@njit(cache=True, fastmath=_NO_REASSOC)
def _mvar_sum(x: np.ndarray, m: int) -> float:  # pragma: no cover - compiled
    """MVAR sum Σ_j inner(j)², j ≤ n − 3m, alone: the running inner sum of :func:`_fused`."""
    n = x.shape[0]
    n3 = n - 3 * m
    inner = _inner(x, 0, m)
    period = _RESYNC_MVAR if _RESYNC_MVAR > 16 * m else 16 * m
    smv = 0.0
    n3p = n3 if n3 > 0 else 0
    xa = x[:n3p]
    xb = x[m:m + n3p]
    xc = x[2 * m:2 * m + n3p]
    xd = x[3 * m:3 * m + n3p]
    left = period
    for i in range(n3p):
        smv += inner * inner
        left -= 1
        if left == 0:  # (i + 1) % period == 0: re-synchronise exactly
            inner = _inner(x, i + 1, m)
            left = period
        else:
            inner += (xd[i] - xa[i]) - 3.0 * (xc[i] - xb[i])  # e3, small terms first
    return smv + inner * inner  # j = n - 3m


@njit(cache=True)
def _tot_ends(x: np.ndarray, m: int) -> float:  # pragma: no cover - compiled
    """The 2(m − 1) reflected end terms of TOTVAR (its interior terms are the OAVAR sum)."""
    n = x.shape[0]
    st = 0.0
    for i in range(1, m):
        e = _refl(x, i - m, n) - 2.0 * x[i] + _refl(x, i + m, n)
        st += e * e
    for i in range(max(n - m, m), n - 1):
        e = _refl(x, i - m, n) - 2.0 * x[i] + _refl(x, i + m, n)
        st += e * e
    return st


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
        n3p = n3 if n3 > 0 else 0
        xa = x[:n3p]  # contiguous views: cheaper addressing than x[i + k m]
        xb = x[m:m + n3p]
        xc = x[2 * m:2 * m + n3p]
        xd = x[3 * m:3 * m + n3p]
        left = period
        for i in range(n3p):
            a = xa[i]
            b = xb[i]
            c = xc[i]
            d = xd[i]
            e2 = c - 2.0 * b + a
            e3 = d - 3.0 * c + 3.0 * b - a
            s2 += e2 * e2
            s3 += e3 * e3
            smv += inner * inner
            left -= 1
            if left == 0:  # (i + 1) % period == 0
                inner = _inner(x, i + 1, m)
                left = period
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
    """The requested sums, and only those, for one averaging factor m (one row of ``out``).

    A statistic asked alone runs its own loop (OAVAR and TOTVAR share the second-difference
    sum, MVAR and OHVAR the third difference); only when second- and third-difference
    statistics are asked together do they share the fused pass of :func:`_fused`. Columns not
    computed stay as they were (NaN from :func:`sums_for_m`).
    """
    n = x.shape[0]
    two = flags & (F_OAVAR | F_TOTVAR)
    three = flags & (F_OHVAR | F_MVAR)
    if two and three:  # second and third differences both needed: one fused pass
        _fused(x, m, out)
    elif two:
        n2 = n - 2 * m
        s2 = _oavar_sum(x, m)
        out[1] = s2 if n2 > 0 else np.nan
        if flags & F_TOTVAR:
            out[5] = s2 + _tot_ends(x, m) if (n2 > 0 and n >= 3) else np.nan
    elif three:
        n3 = n - 3 * m
        if flags & F_OHVAR and flags & F_MVAR:
            _fused(x, m, out)
        elif flags & F_OHVAR:
            out[4] = _ohvar_sum(x, m) if n3 > 0 else np.nan
        else:
            out[2] = _mvar_sum(x, m) if n3 + 1 > 0 else np.nan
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


#: Phase points per block of the blocked OAVAR sweep: every averaging factor's three windows
#: of one block (≤ 24 distinct 16 kB windows on the octave grid) stay in L2 while the block is
#: swept for all m, so the phase is read from memory about once per distinct offset.
OAVAR_BLOCK = 2048


@njit(cache=True, parallel=True, fastmath=True)
def oavar_sums(x: np.ndarray, ms: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """OAVAR sums Σ_i (x[i+2m] − 2x[i+m] + x[i])² for every m of ``ms`` in one blocked sweep.

    Blocks of :data:`OAVAR_BLOCK` points of i run in parallel; each block is swept for all m
    (contiguous views, vectorised); the per-block partial sums are then added in block order
    (deterministic: independent of the thread count). 0 where m has no term (n − 2m ≤ 0).
    """
    n = x.shape[0]
    k = ms.shape[0]
    nblk = max(1, (n + OAVAR_BLOCK - 1) // OAVAR_BLOCK)
    part = np.zeros((nblk, k))
    for b in prange(nblk):
        i0 = b * OAVAR_BLOCK
        for t in range(k):
            m = ms[t]
            hi = min(i0 + OAVAR_BLOCK, n - 2 * m)
            if hi <= i0:
                continue
            u = x[i0:hi]
            v = x[i0 + m:hi + m]
            w = x[i0 + 2 * m:hi + 2 * m]
            acc = 0.0
            for i in range(hi - i0):
                e = w[i] - 2.0 * v[i] + u[i]
                acc += e * e
            part[b, t] = acc
    out = np.empty(k)
    for t in range(k):
        acc = 0.0
        for b in range(nblk):
            acc += part[b, t]
        out[t] = acc
    return out


@njit(cache=True)
def _tot_ends_all(x: np.ndarray, ms: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    out = np.empty(ms.shape[0])
    for t in range(ms.shape[0]):
        out[t] = _tot_ends(x, ms[t])
    return out


def sums_for_m(x: np.ndarray, ms: np.ndarray, flags: int) -> np.ndarray:
    """Raw sums of squared differences, shape (len(ms), N_SUMS), for one channel's phase.

    Columns: 0 AVAR, 1 OAVAR, 2 MVAR, 3 HVAR, 4 OHVAR, 5 TOTVAR; NaN where not requested or
    not defined. Second differences alone (OAVAR/TOTVAR, the default statistic) run the
    blocked sweep of :func:`oavar_sums` over all m at once; otherwise the averaging factors
    are processed in parallel (:func:`_sums_par`), largest first so that the long MVAR
    re-synchronisations are balanced across threads.

    Parameters
    ----------
    x : numpy.ndarray
        One channel's phase, float64, contiguous, shape (n,).
    ms : numpy.ndarray
        Averaging factors, int64, shape (k,).
    flags : int
        OR of the ``F_*`` flags.
    """
    two = flags & (F_OAVAR | F_TOTVAR)
    three = flags & (F_OHVAR | F_MVAR)
    if not two or three:
        return np.asarray(_sums_par(x, ms, flags))
    n = x.shape[0]
    ms = np.ascontiguousarray(ms, dtype=np.int64)
    out = np.asarray(_sums_par(x, ms, flags & (F_AVAR | F_HVAR)))  # NaN columns if neither
    s2 = oavar_sums(x, ms)
    ok = n - 2 * ms > 0
    out[:, 1] = np.where(ok, s2, np.nan)
    if flags & F_TOTVAR:
        out[:, 5] = np.where(ok & (n >= 3), s2 + _tot_ends_all(x, ms), np.nan)
    return out


@njit(cache=True, parallel=True)
def _sums_par(x: np.ndarray, ms: np.ndarray, flags: int) -> np.ndarray:  # pragma: no cover
    """:func:`sums_for_m` with every m in its own parallel task (:func:`_sums_one`)."""
    k = ms.shape[0]
    out = np.full((k, N_SUMS), np.nan)
    for t in prange(k):
        _sums_one(x, ms[t], flags, out[t])
    return out
