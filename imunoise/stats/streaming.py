"""The Allan family of data larger than memory, from a source of row chunks.

:func:`deviations_chunked` gives what :func:`imunoise.stats.deviations.deviations` gives for the
same samples, with memory bounded by one channel's phase (8 bytes a sample) plus the chunk
buffers, in three steps:

1. one pass over the chunks accumulates, per gap-free segment and channel, the compensated
   (Kahan) sum of the samples (rate data: for the mean; phase data: the first and last value
   instead);
2. a second pass builds every channel's phase, ``x[0] = 0``, ``x[i+1] = x[i] + τ0 (y[i] − ȳ)``
   with a compensated running sum whose state (sum and compensation) is carried from chunk to
   chunk, so the phase is the one the in-memory path builds; each channel's phase goes to its
   own temporary file (8 (N + segments) bytes per channel on disk);
3. per channel, its phase (one segment at a time) is read back and handed to
   :func:`~imunoise.stats.deviations.deviations_from_phases`, the engine of the in-memory path
   (sums per averaging factor, noise identification, EDF), so α and the EDF come out the same.

The temporary files live in a directory made in ``tmp_dir`` (default the system temporary
directory) and are removed when the computation ends, also on error.

Agreement with the in-memory path: the phase is built by the same recurrence in the same order;
a different compiled reduction order (the in-memory kernels may vectorise) changes the phase by
round-off only, well below 1e-12 relative in every statistic (the tests check 1e-12).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from imunoise.errors import InputError, InsufficientDataError
from imunoise.stats.deviations import AllanSet, deviations_from_phases

__all__ = ["ChunkSource", "deviations_chunked", "phase_files"]

#: A source of row chunks: called with no argument, returns a fresh iterator over float64
#: (r, k) arrays that together hold the N rows in order.
ChunkSource = Callable[[], Iterable[np.ndarray]]

#: Share of the progress reported by the two passes over the chunks (the rest: the statistics).
_PASS_SHARE = 0.3


@njit(cache=True, nogil=True)
def _kahan_rows(block: np.ndarray, s: np.ndarray, c: np.ndarray) -> None:  # pragma: no cover
    """Carry compensated sums of each column of ``block`` (r, k) in ``s``, ``c`` (k,)."""
    r, k = block.shape
    for j in range(k):
        sj = s[j]
        cj = c[j]
        for i in range(r):
            v = block[i, j] - cj
            t = sj + v
            cj = (t - sj) - v
            sj = t
        s[j] = sj
        c[j] = cj


@njit(cache=True, nogil=True)
def _phase_rows(block: np.ndarray, mean: np.ndarray, tau0: float, s: np.ndarray,
                c: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Continue each channel's compensated running sum of τ0 (y − mean) over ``block``
    (r, k); ``out`` (k, r) receives the phase points x[i+1] of the block's rows."""
    r, k = block.shape
    for j in range(k):
        sj = s[j]
        cj = c[j]
        mj = mean[j]
        for i in range(r):
            v = (block[i, j] - mj) * tau0 - cj
            t = sj + v
            cj = (t - sj) - v
            sj = t
            out[j, i] = sj
        s[j] = sj
        c[j] = cj


@njit(cache=True, nogil=True)
def _detrend_rows(block: np.ndarray, x0: np.ndarray, slope: np.ndarray, i0: int,
                  out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Phase data: ``out[j, i] = (x − x0) − slope (i0 + i)`` (the line through the segment's
    end points removed, as the in-memory path does)."""
    r, k = block.shape
    for j in range(k):
        for i in range(r):
            out[j, i] = (block[i, j] - x0[j]) - slope[j] * (i0 + i)


def _pieces(chunks: ChunkSource, n: int, k: int,
            segs: Sequence[tuple[int, int]]) -> Iterator[tuple[int, int, np.ndarray]]:
    """(segment index, row offset within the segment, rows) of every chunk, cut at segment
    borders; rows outside every segment are skipped. Checks shapes and finiteness."""
    row = 0
    si = 0
    for c in chunks():
        a = np.asarray(c, dtype=np.float64)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2 or a.shape[1] != k:
            raise InputError(f"chunks: expected (r, {k}) blocks, got shape {np.shape(c)} at "
                             f"row {row}")
        r = a.shape[0]
        if row + r > n:
            raise InputError(f"chunks: more than the {n} rows announced")
        lo = row
        while si < len(segs) and lo < row + r:
            s0, s1 = segs[si]
            if lo < s0:
                lo = min(s0, row + r)
                continue
            hi = min(s1, row + r)
            if hi > lo:
                yield si, lo - s0, a[lo - row:hi - row]
            lo = hi
            if hi == s1:
                si += 1
        row += r
    if row != n:
        raise InputError(f"chunks: {row} rows delivered, {n} announced")


def _check_finite(piece: np.ndarray, row0: int, first_bad: np.ndarray) -> None:
    if not np.isfinite(piece).all():
        for j in range(piece.shape[1]):
            bad = np.flatnonzero(~np.isfinite(piece[:, j]))
            if bad.size and (first_bad[j] < 0 or row0 + bad[0] < first_bad[j]):
                first_bad[j] = row0 + int(bad[0])


def phase_files(chunks: ChunkSource, n_rows: int, n_channels: int, rate: float,
                directory: str | os.PathLike[str], data_type: str = "rate",
                segments: Sequence[tuple[int, int]] | None = None,
                progress: Callable[[float], None] | None = None) -> list[Path]:
    """Write each channel's phase (the in-memory path's, per segment) to its own file.

    Parameters
    ----------
    chunks : callable
        :data:`ChunkSource` of the (N, k) samples (rate samples in any unit U, or phase).
    n_rows, n_channels : int
        N and k.
    rate : float
        Sample rate, Hz (τ0 = 1/rate s).
    directory : str or PathLike
        Where the files ``phase_<j>.f64`` go.
    data_type : {"rate", "phase"}
        Rate samples (the phase is their compensated running sum, U·s) or phase (detrended).
    segments : sequence of (start, stop), optional
        Gap-free row ranges; each gets its own phase (rate: b − a + 1 points starting at 0).
    progress : callable, optional
        Completed fraction of the two passes, 0..1.

    Returns
    -------
    list of Path
        One file per channel: float64, the segments' phases one after the other.

    Raises
    ------
    InputError
        NaN or infinite samples (naming the channel and the first sample, as
        :func:`~imunoise.stats.deviations.deviations`), or chunks that do not match.
    """
    n, k = int(n_rows), int(n_channels)
    segs = [(0, n)] if segments is None else [(int(a), int(b)) for a, b in segments]
    rate_data = data_type == "rate"
    tau0 = 1.0 / float(rate)
    ns = len(segs)
    # pass 1: compensated sums (rate) or end points (phase)
    s = np.zeros((ns, k))
    c = np.zeros((ns, k))
    first = np.zeros((ns, k))
    last = np.zeros((ns, k))
    first_bad = np.full(k, -1, dtype=np.int64)
    total = sum(b - a for a, b in segs)
    done = 0
    for si, off, piece in _pieces(chunks, n, k, segs):
        _check_finite(piece, segs[si][0] + off, first_bad)
        if rate_data:
            _kahan_rows(np.ascontiguousarray(piece), s[si], c[si])
        else:
            if off == 0:
                first[si] = piece[0]
            last[si] = piece[-1]
        done += piece.shape[0]
        if progress is not None:
            progress(0.5 * done / max(total, 1))
    bad = np.flatnonzero(first_bad >= 0)
    if bad.size:
        j = int(bad[0])
        raise InputError(f"data: channel {j} contains NaN or infinite values (first at sample "
                         f"{int(first_bad[j])})")
    lengths = np.array([b - a for a, b in segs], dtype=np.float64)
    mean = s / lengths[:, None]
    slope = np.where(lengths[:, None] > 1, (last - first) / np.maximum(lengths[:, None] - 1, 1),
                     0.0)
    # pass 2: the phases, compensated state carried across chunks
    paths = [Path(directory) / f"phase_{j}.f64" for j in range(k)]
    files = [open(p, "wb") for p in paths]
    try:
        run_s = np.zeros(k)
        run_c = np.zeros(k)
        buf = np.empty((k, 0))
        done = 0
        for si, off, piece in _pieces(chunks, n, k, segs):
            r = piece.shape[0]
            if buf.shape[1] < r:
                buf = np.empty((k, r))
            out = buf[:, :r]
            blk = np.ascontiguousarray(piece)
            if rate_data:
                if off == 0:  # a segment starts: its phase starts at 0
                    run_s[:] = 0.0
                    run_c[:] = 0.0
                    for f in files:
                        np.zeros(1).tofile(f)
                _phase_rows(blk, mean[si], tau0, run_s, run_c, out)
            else:
                _detrend_rows(blk, first[si], slope[si], off, out)
            for j, f in enumerate(files):
                np.ascontiguousarray(out[j]).tofile(f)
            done += r
            if progress is not None:
                progress(0.5 + 0.5 * done / max(total, 1))
    finally:
        for f in files:
            f.close()
    return paths


def deviations_chunked(chunks: ChunkSource, n_rows: int, n_channels: int, rate: float,
                       stats: Iterable[str] = ("oadev",),
                       taus: str | int | Sequence[float] | np.ndarray = "octave",
                       data_type: str = "rate", confidence: float = 0.683,
                       progress: Callable[[float], None] | None = None,
                       segments: Sequence[tuple[int, int]] | None = None,
                       tmp_dir: str | os.PathLike[str] | None = None,
                       **kwargs: Any) -> AllanSet:
    """:func:`~imunoise.stats.deviations.deviations` of samples delivered in row chunks.

    Parameters
    ----------
    chunks : callable
        :data:`ChunkSource`: returns a fresh iterator over the (N, k) samples in row order as
        float64 (r, k) blocks of any sizes (it is called twice).
    n_rows, n_channels : int
        Number of samples N and of channels k.
    rate, stats, taus, data_type, confidence, segments
        As for :func:`~imunoise.stats.deviations.deviations` (samples in any unit U, rate Hz,
        τ s).
    progress : callable, optional
        Completed fraction 0..1 (the passes over the chunks 0..0.3, then per channel).
    tmp_dir : str or PathLike, optional
        Where the temporary phase files go (k × 8 (N + segments) bytes); default the system
        temporary directory. They are removed before returning, also on error.
    **kwargs
        Passed on to :func:`~imunoise.stats.deviations.deviations_from_phases` (``edf=``,
        ``mode=``, ...).

    Returns
    -------
    AllanSet
        Equal to the in-memory result to round-off (≤ 1e-12 relative), α and EDF identical.

    Memory: one channel's phase at a time (8 (N + 1) bytes for one segment) plus the chunk
    buffers and what :func:`~imunoise.stats.noise_id.identify_noise` allocates.
    """
    n, k = int(n_rows), int(n_channels)
    if k < 1:
        raise InputError("data: no channels (shape has k = 0)")
    if n < 1:
        raise InsufficientDataError("data: empty (N = 0 samples)")
    dtype = str(data_type).lower()
    dtype = "rate" if dtype in ("rate", "freq", "frequency") else dtype
    if dtype not in ("rate", "phase"):
        raise InputError(f"data_type: expected 'rate' or 'phase', got {data_type!r}")
    try:
        r = float(rate)
    except (TypeError, ValueError):
        raise InputError(f"rate: expected a sample rate in Hz, got {rate!r}") from None
    if not np.isfinite(r) or r <= 0:
        raise InputError(f"rate: must be a finite sample rate > 0 Hz, got {rate!r}")
    segs = [(0, n)] if segments is None else [(int(a), int(b)) for a, b in segments]
    for a, b in segs:
        if not 0 <= a < b <= n:
            raise InputError(f"segments: ({a}, {b}) is not a row range inside 0..{n}")
    extra = 1 if dtype == "rate" else 0
    offsets = np.cumsum([0] + [b - a + extra for a, b in segs])

    def report(share: float, base: float) -> Callable[[float], None]:
        def f(x: float) -> None:
            if progress is not None:
                progress(base + share * x)
        return f

    tmp = tempfile.mkdtemp(prefix="imunoise-phase-", dir=tmp_dir)
    try:
        paths = phase_files(chunks, n, k, r, tmp, dtype, segs, report(_PASS_SHARE, 0.0))

        def phase_of(j: int, si: int) -> np.ndarray:
            count = int(offsets[si + 1] - offsets[si])
            x = np.fromfile(paths[j], dtype=np.float64, count=count,
                            offset=int(offsets[si]) * 8)
            if si == len(segs) - 1:  # the channel is done: its file is no longer needed
                paths[j].unlink(missing_ok=True)
            return x

        return deviations_from_phases(
            phase_of, n_rows=n, n_channels=k, rate=r, stats=stats, taus=taus,
            data_type=dtype, confidence=confidence,
            progress=report(1.0 - _PASS_SHARE, _PASS_SHARE), segments=segs, **kwargs)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
