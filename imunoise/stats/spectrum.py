"""One-sided power spectral densities (Welch 1967), their log-grid band averages, and the white
noise density read from the flat part of the amplitude spectral density.

Convention (see the package docstring, :mod:`imunoise`): the noise models of imunoise use the
**two-sided** PSD S(f) (white noise of density N has S = N²). The spectra of this module are
**one-sided** (f ≥ 0, unit²/Hz), as instruments and datasheets print them: a one-sided PSD is
2S, a one-sided ASD is √2·N for white noise. Every result names its sidedness
(:attr:`Spectrum.sidedness`), and :class:`DensityEstimate` gives N in imunoise's two-sided
convention (IEEE Std 952-1997 Annex C: the white-noise PSD S = N² gives σ²_Allan(τ) = N²/τ)
and the one-sided ASD value √2·N beside it.

Estimator (Welch 1967; Percival & Walden 1993, §6.17): the record (or each gap-free segment of
it) is cut into frames of ``segment`` samples stepping ``segment − round(overlap·segment)``;
each frame has its mean removed, is multiplied by the window w and transformed; the one-sided
periodogram ``2|X_k|²/(rate·Σw²)`` (not doubled at the Nyquist bin) is averaged over all frames.
The DC bin is dropped (the frame means are removed). The equivalent noise bandwidth of a bin is
``ENBW = rate·Σw²/(Σw)²`` Hz (Hann: 1.5·rate/segment), so a sine of amplitude A shows a peak
``PSD_peak·ENBW = A²/2``.

Degrees of freedom (Percival & Walden 1993, eq. 292b): K frames of one segment, step D, give per
bin ``ν = 2K / (1 + 2 Σ_{j=1}^{K−1} (1 − j/K) ρ²(jD))`` with
``ρ(m) = Σ_n w_n w_{n+m} / Σ_n w_n²``; for Hann at 50 % overlap ρ(D) = 1/6 (ρ² = 1/36), so
ν ≈ 1.89 K for large K. Gap-free segments are independent: their ν add. The Nyquist bin (real)
has half of it. A band average of M adjacent bins has
``ν_band = ν M² / (M + 2 Σ_{k=1}^{M−1} (M − k) c_k)`` with c_k the squared correlation of
periodogram bins k apart, ``c_k = |Σ w_n² e^{−2πikn/L}|² / (Σ w_n²)²`` (Hann: c_1 = 4/9,
c_2 = 1/36, c_k = 0 for k ≥ 3): the dof are summed over the band, corrected for the window's
bin-to-bin correlation (for the boxcar window the plain sum).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from imunoise.errors import InputError
from imunoise.stats import chi2

__all__ = ["DensityEstimate", "Spectrum", "default_segment", "log_bins", "welch",
           "welch_chunks", "white_density"]

#: Shortest default Welch segment, samples.
MIN_SEGMENT = 256
#: The white-density band stays below this fraction of the sample rate (anti-alias roll-off).
ROLL_OFF_FRACTION = 0.4
#: Frame buffer of :func:`welch_chunks`, B: above it the channels are done in groups.
WELCH_BUFFER_BYTES: int = 128 << 20
#: |log-log slope| of the ASD's PSD regarded as flat (white noise: 0; flicker: −1).
FLAT_SLOPE = 0.25


@dataclass(frozen=True)
class Spectrum:
    """A one-sided PSD of every channel (Welch), or its log-grid band average.

    Attributes
    ----------
    frequencies : ndarray, (F,)
        Bin (or band-centre: mean of the bins' frequencies) frequencies, Hz, > 0.
    psd : ndarray, (F, C)
        One-sided PSD, unit²/Hz (unit: the channel's, e.g. rad/s → (rad/s)²/Hz).
    dof : ndarray, (F,)
        Equivalent degrees of freedom of each value (χ²_ν/ν distributed for Gaussian noise).
    rate : float
        Sample rate of the data, Hz.
    window : str
        The window (a :func:`scipy.signal.get_window` name).
    overlap : float
        Fraction of a segment shared by consecutive frames, 0 ≤ overlap < 1.
    segment : int
        Samples per frame.
    enbw : float
        Equivalent noise bandwidth of one bin, Hz (``rate·Σw²/(Σw)²``).
    n_averaged : int
        Frames averaged (over all gap-free segments).
    bins_per_value : ndarray, (F,)
        Welch bins averaged into each value (1 before :func:`log_bins`).
    sidedness : str
        ``"one-sided"``.
    """

    frequencies: np.ndarray
    psd: np.ndarray
    dof: np.ndarray
    rate: float
    window: str
    overlap: float
    segment: int
    enbw: float
    n_averaged: int
    bins_per_value: np.ndarray
    sidedness: str = "one-sided"

    @property
    def asd(self) -> np.ndarray:
        """One-sided amplitude spectral density √PSD, unit/√Hz, shape (F, C)."""
        out: np.ndarray = np.sqrt(self.psd)
        return out


@dataclass(frozen=True)
class DensityEstimate:
    """The white-noise density of one channel read from the flat part of its spectrum.

    Attributes
    ----------
    N : float
        Two-sided density (imunoise's convention), unit/√Hz: σ²_Allan(τ) = N²/τ.
    asd_one_sided : float
        The one-sided ASD level √2·N, unit/√Hz (what a datasheet's "noise density" usually is).
    interval : tuple of float
        (low, high) interval of N, unit/√Hz, from χ²_ν with ν the band's total dof.
    confidence : float
        Confidence of ``interval``.
    band : tuple of float
        (f_lo, f_hi) of the bins averaged, Hz.
    dof : float
        Total equivalent dof of the band average.
    slope : float
        Least-squares log-log slope of the PSD over the band (0 for white noise).
    method : str
        How the band was chosen.
    """

    N: float
    asd_one_sided: float
    interval: tuple[float, float]
    confidence: float
    band: tuple[float, float]
    dof: float
    slope: float
    method: str


def default_segment(n: int) -> int:
    """The default Welch segment for ``n`` gap-free samples: the largest power of two ≤ n/8
    (eight frames without overlap, ~15 with 50 %), but at least :data:`MIN_SEGMENT` and at
    most n. Its lowest frequency rate/segment reaches 8/duration."""
    if n < 2:
        raise InputError(f"x: need at least 2 samples for a spectrum, got {n}")
    seg = 1 << max(0, math.floor(math.log2(max(n / 8.0, 1.0))))
    return int(min(n, max(MIN_SEGMENT, seg)))


def _window(name: str, length: int) -> np.ndarray:
    from scipy.signal import get_window

    try:
        w = np.asarray(get_window(name, length, fftbins=True), dtype=np.float64)
    except (ValueError, TypeError) as exc:
        raise InputError(f"window: expected a scipy.signal window name (e.g. 'hann'), got "
                         f"{name!r} ({exc})") from None
    if not np.all(np.isfinite(w)) or not np.any(w != 0):
        raise InputError(f"window: {name!r} gives no usable weights")
    return w


def _overlap_rho2(w: np.ndarray, lag: int) -> float:
    """ρ²(lag) of Percival & Walden eq. 292b: squared overlap correlation of the window."""
    if lag >= w.size:
        return 0.0
    return float((np.dot(w[:w.size - lag], w[lag:]) / np.dot(w, w)) ** 2)


def _welch_dof(w: np.ndarray, frames: int, step: int) -> float:
    """ν of one bin from ``frames`` frames stepping ``step`` samples (P&W eq. 292b)."""
    if frames <= 0:
        return 0.0
    s = 0.0
    for j in range(1, frames):
        r2 = _overlap_rho2(w, j * step)
        if r2 == 0.0:
            break
        s += (1.0 - j / frames) * r2
    return 2.0 * frames / (1.0 + 2.0 * s)


def _bin_correlation(w: np.ndarray, kmax: int) -> np.ndarray:
    """c_k, k = 1..kmax: squared correlation of periodogram bins k apart (Gaussian noise)."""
    w2 = w * w
    # Σ w_n² e^{−2πikn/L} for k = 1..kmax is bin k of the DFT of w²: one FFT (L/2 complex
    # values) instead of a (kmax, L) matrix of exponentials (1 GiB for L = 2^23)
    if kmax <= w.size // 2:
        z = np.fft.rfft(w2)[1:kmax + 1]
    else:  # a short window: bins beyond Nyquist, periodic in k
        z = np.fft.fft(w2)[np.arange(1, kmax + 1) % w.size]
    out: np.ndarray = np.abs(z) ** 2 / float(np.sum(w2)) ** 2
    return out


def _segments(segments: Sequence[tuple[int, int]] | None, n: int) -> list[tuple[int, int]]:
    if segments is None:
        return [(0, n)]
    out = []
    for seg in segments:
        try:
            a, b = (int(v) for v in seg)
        except (TypeError, ValueError):
            raise InputError(f"segments: expected (start, stop) row pairs, got {seg!r}") from None
        if not 0 <= a < b <= n:
            raise InputError(f"segments: ({a}, {b}) is not a row range inside 0..{n}")
        out.append((a, b))
    if not out:
        raise InputError("segments: empty list")
    return out


def welch(x: Any, rate: float, *, segment: int | None = None, overlap: float = 0.5,
          window: str = "hann",
          segments: Sequence[tuple[int, int]] | None = None) -> Spectrum:
    """One-sided Welch PSD of every channel.

    Parameters
    ----------
    x : array_like, (N,) or (N, C)
        Samples (rate data, any unit U), float.
    rate : float
        Sample rate, Hz, > 0.
    segment : int, optional
        Samples per frame (default :func:`default_segment` of the longest gap-free segment).
    overlap : float
        Overlap of consecutive frames, fraction in [0, 1) (default 0.5).
    window : str
        A :func:`scipy.signal.get_window` name (default ``"hann"``, periodic).
    segments : sequence of (start, stop), optional
        Gap-free row ranges (:attr:`imunoise.recording.Recording.segments`); no frame spans a
        gap, segments shorter than a frame are skipped, the frames of all segments are averaged.

    Returns
    -------
    Spectrum
        Frequencies rate/segment … rate/2 (DC dropped), one-sided PSD U²/Hz, shape (F, C).

    Raises
    ------
    InputError
        Naming ``x``, ``rate``, ``segment``, ``overlap``, ``window`` or ``segments``.
    """
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[1] < 1:
        raise InputError(f"x: expected shape (N,) or (N, C), got {np.shape(x)}")
    if not np.all(np.isfinite(a)):
        raise InputError("x: contains NaN or infinite values")
    plan = _plan(a.shape[0], rate, segment, overlap, window, segments)
    seg, step, w, nf = plan.segment, plan.step, plan.w, plan.nf
    acc = np.zeros((nf, a.shape[1]))
    for s0, s1 in plan.segs:
        k = (s1 - s0 - seg) // step + 1 if s1 - s0 >= seg else 0
        for i in range(max(k, 0)):
            fr = a[s0 + i * step:s0 + i * step + seg]
            fr = (fr - fr.mean(axis=0)) * w[:, None]
            acc += np.abs(np.fft.rfft(fr, axis=0)[1:nf + 1]) ** 2
    return _finish(plan, acc)


@dataclass(frozen=True)
class _Plan:
    fs: float
    overlap: float
    window: str
    segs: list[tuple[int, int]]
    segment: int
    step: int
    w: np.ndarray
    nf: int


def _plan(n: int, rate: Any, segment: int | None, overlap: float, window: str,
          segments: Sequence[tuple[int, int]] | None) -> _Plan:
    """Checked options of :func:`welch` for ``n`` samples."""
    try:
        fs = float(rate)
    except (TypeError, ValueError):
        raise InputError(f"rate: expected a positive number of Hz, got {rate!r}") from None
    if not (math.isfinite(fs) and fs > 0):
        raise InputError(f"rate: expected a positive number of Hz, got {rate!r}")
    try:
        ov = float(overlap)
    except (TypeError, ValueError):
        raise InputError(f"overlap: expected a fraction in [0, 1), got {overlap!r}") from None
    if not 0.0 <= ov < 1.0:
        raise InputError(f"overlap: expected a fraction in [0, 1), got {overlap!r}")
    segs = _segments(segments, n)
    longest = max(b - s for s, b in segs)
    if segment is None:
        seg = default_segment(longest)
    else:
        if isinstance(segment, bool) or not isinstance(segment, (int, np.integer)):
            raise InputError(f"segment: expected an integer number of samples, got {segment!r}")
        seg = int(segment)
        if seg < 4:
            raise InputError(f"segment: expected at least 4 samples, got {seg}")
        if seg > longest:
            raise InputError(f"segment: {seg} samples is longer than the longest gap-free "
                             f"segment ({longest} samples)")
    if not isinstance(window, str):
        raise InputError(f"window: expected a window name, got {window!r}")
    w = _window(window, seg)
    step = seg - round(ov * seg)
    if step < 1:
        raise InputError(f"overlap: {overlap!r} leaves no step between frames of {seg}")
    return _Plan(fs, ov, window, segs, seg, step, w, seg // 2)


def _finish(plan: _Plan, acc: np.ndarray) -> Spectrum:
    """The spectrum from the summed squared magnitudes ``acc`` (nf, C) of every frame."""
    fs, seg, step, w, nf = plan.fs, plan.segment, plan.step, plan.w, plan.nf
    scale = 2.0 / (fs * float(np.dot(w, w)))
    frames_total = 0
    nu = 0.0
    for s0, s1 in plan.segs:
        k = (s1 - s0 - seg) // step + 1 if s1 - s0 >= seg else 0
        if k <= 0:
            continue
        frames_total += k
        nu += _welch_dof(w, k, step)
    psd = acc * (scale / frames_total)
    dof = np.full(nf, nu)
    if seg % 2 == 0:  # the Nyquist bin is real: not doubled, half the dof
        psd[-1] *= 0.5
        dof[-1] *= 0.5
    f = np.arange(1, nf + 1) * (fs / seg)
    enbw = fs * float(np.dot(w, w)) / float(np.sum(w)) ** 2
    return Spectrum(frequencies=f, psd=psd, dof=dof, rate=fs, window=plan.window,
                    overlap=plan.overlap, segment=seg, enbw=enbw, n_averaged=frames_total,
                    bins_per_value=np.ones(nf, dtype=np.int64))


def welch_chunks(chunks: Callable[[], Iterable[np.ndarray]], n_rows: int, n_channels: int,
                 rate: float, *, segment: int | None = None, overlap: float = 0.5,
                 window: str = "hann", segments: Sequence[tuple[int, int]] | None = None,
                 max_buffer_bytes: int = WELCH_BUFFER_BYTES) -> Spectrum:
    """:func:`welch` of samples delivered in row chunks, with bounded memory.

    Parameters
    ----------
    chunks : callable
        Returns a fresh iterator over the (N, C) samples in row order as float64 (r, C)
        blocks of any sizes (rate data, unit U).
    n_rows, n_channels : int
        N and C.
    rate, segment, overlap, window, segments
        As for :func:`welch`.
    max_buffer_bytes : int
        Memory for a frame and its transform, B (about 5 x 8 x ``segment`` bytes a channel):
        when every channel's does not fit, the channels are done in groups, one pass over the
        chunks each.

    Returns
    -------
    Spectrum
        The same frames as :func:`welch`, computed by the same operations and averaged in the
        same order: identical to :func:`welch` when all channels fit in one group; in groups
        the frame means are summed in another order, which changes the values by the
        round-off of the data only (1e-12 relative unless a channel's spectrum spans more
        than ~12 decades, as a pure drift's does).

    Memory: ``max_buffer_bytes``, at least one channel's frame and its transform.
    """
    n, k = int(n_rows), int(n_channels)
    if k < 1 or n < 1:
        raise InputError(f"x: expected shape (N, C) with N, C >= 1, got ({n}, {k})")
    plan = _plan(n, rate, segment, overlap, window, segments)
    # a frame and the temporaries of its transform take about 5 frames of memory
    group = max(1, min(k, int(max_buffer_bytes) // (5 * 8 * plan.segment)))
    acc = np.zeros((plan.nf, k))
    for c0 in range(0, k, group):
        cols = list(range(c0, min(k, c0 + group)))
        acc[:, cols] = _welch_pass(chunks, n, k, cols, plan)
    return _finish(plan, acc)


def _row_order_mean(a: np.ndarray) -> np.ndarray:
    """Column means of (n, c) ``a`` summed row by row in order (numpy's axis-0 order for
    c >= 2 columns)."""
    out: np.ndarray = np.cumsum(a, axis=0)[-1] / a.shape[0]  # a running sum: in order
    return out


def _welch_pass(chunks: Callable[[], Iterable[np.ndarray]], n: int, k: int, cols: list[int],
                plan: _Plan) -> np.ndarray:
    """Summed |FFT|² of every frame of channels ``cols``, (nf, len(cols)), in one pass."""
    seg, step, w, nf = plan.segment, plan.step, plan.w, plan.nf
    keep = seg - step
    g = len(cols)
    acc = np.zeros((nf, g))
    buf = np.empty((seg, g))  # the frame, laid out as welch's (bit-identical when g = C)
    starts = [s0 + i * step for s0, s1 in plan.segs
              for i in range(((s1 - s0 - seg) // step + 1) if s1 - s0 >= seg else 0)]
    fi = 0  # next frame
    fill = 0  # rows of the next frame in buf (from its start)
    row = 0
    for c in chunks():
        blk = np.asarray(c, dtype=np.float64)
        if blk.ndim == 1:
            blk = blk[:, None]
        if blk.ndim != 2 or blk.shape[1] != k:
            raise InputError(f"chunks: expected (r, {k}) blocks, got shape {np.shape(c)}")
        if not np.all(np.isfinite(blk)):
            raise InputError("x: contains NaN or infinite values")
        r = blk.shape[0]
        while fi < len(starts):
            first = starts[fi]
            need_from = first + fill  # next row of the frame to copy
            if need_from >= row + r:
                break
            take = min(first + seg, row + r) - need_from
            part = blk[need_from - row:need_from - row + take]
            buf[fill:fill + take] = part if g == k else part[:, cols]
            fill += take
            if fill < seg:
                break
            # numpy sums an axis-0 mean of C >= 2 columns row by row (welch's order), that of
            # one column pairwise: a lone column of a multi-channel recording is summed in
            # welch's order here, so that every grouping gives welch's numbers
            mean = _row_order_mean(buf) if g == 1 < k else buf.mean(axis=0)
            fr = (buf - mean) * w[:, None]
            acc += np.abs(np.fft.rfft(fr, axis=0)[1:nf + 1]) ** 2
            del fr
            fi += 1
            if fi < len(starts) and starts[fi] == first + step and keep > 0:
                buf[:keep] = buf[step:].copy()
                fill = keep
            else:
                fill = 0
        row += r
    if row != n:
        raise InputError(f"chunks: {row} rows delivered, {n} announced")
    return acc


def _band_dof(dof: np.ndarray, c: np.ndarray) -> float:
    """Equivalent dof of the plain mean of adjacent bins with dofs ``dof`` (approximately
    equal) and bin correlations ``c``."""
    m = dof.size
    if m == 1:
        return float(dof[0])
    ks = np.arange(1, min(m, c.size + 1))
    corr = float(np.sum((m - ks) * c[ks - 1]))
    return float(np.mean(dof)) * m * m / (m + 2.0 * corr)


def _check_spectrum(spectrum: Any) -> Spectrum:
    if not isinstance(spectrum, Spectrum):
        raise InputError(f"spectrum: expected a Spectrum, got {type(spectrum).__name__}")
    return spectrum


def log_bins(spectrum: Spectrum, per_decade: int = 10) -> Spectrum:
    """Band averages of a Welch spectrum on a logarithmic frequency grid.

    Bands are ``[10^(i/per_decade), 10^((i+1)/per_decade))`` Hz; each non-empty band gives the
    plain mean of its bins' PSD and frequency, and the dof of that mean (the bins' dof summed,
    corrected for the window's bin-to-bin correlation; see the module docstring). Low
    frequencies, where a band holds one bin, are kept as they are.

    Parameters
    ----------
    spectrum : Spectrum
        From :func:`welch` (not already binned).
    per_decade : int
        Bands per decade of frequency (≥ 1).
    """
    sp = _check_spectrum(spectrum)
    if isinstance(per_decade, bool) or not isinstance(per_decade, (int, np.integer)) or \
            per_decade < 1:
        raise InputError(f"per_decade: expected a positive integer, got {per_decade!r}")
    if np.any(sp.bins_per_value != 1):
        raise InputError("spectrum: already band-averaged (log_bins of a log_bins result)")
    f = sp.frequencies
    idx = np.floor(np.log10(f) * per_decade + 1e-9).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, idx[1:] != idx[:-1]])
    stops = np.r_[starts[1:], f.size]
    c = _bin_correlation(_window(sp.window, sp.segment), 8)
    c[c < 1e-12] = 0.0
    fo, po, do, mo = [], [], [], []
    for a, b in zip(starts, stops, strict=True):
        fo.append(float(np.mean(f[a:b])))
        po.append(np.mean(sp.psd[a:b], axis=0))
        do.append(_band_dof(sp.dof[a:b], c))
        mo.append(b - a)
    return Spectrum(frequencies=np.asarray(fo), psd=np.asarray(po), dof=np.asarray(do),
                    rate=sp.rate, window=sp.window, overlap=sp.overlap, segment=sp.segment,
                    enbw=sp.enbw, n_averaged=sp.n_averaged,
                    bins_per_value=np.asarray(mo, dtype=np.int64),
                    sidedness=sp.sidedness)


def _slope(f: np.ndarray, p: np.ndarray) -> float:
    lf, lp = np.log10(f), np.log10(np.maximum(p, np.finfo(float).tiny))
    if f.size < 2:
        return 0.0
    return float(np.polyfit(lf, lp, 1)[0])


def white_density(spectrum: Spectrum, channel: int = 0, *, confidence: float = 0.683,
                  band: tuple[float, float] | None = None,
                  per_decade: int = 10) -> DensityEstimate:
    """White-noise density N of one channel from the flat part of its one-sided spectrum.

    Band rule (unless ``band`` is given): on the log-grid band averages (``per_decade``) below
    f_max = :data:`ROLL_OFF_FRACTION`·rate (clear of an anti-alias filter's roll-off), the
    one-decade windows [f_hi/10, f_hi] are tried from f_hi = f_max downwards, one band at a
    time; the first (highest) whose least-squares log-log PSD slope is within ±
    :data:`FLAT_SLOPE` is used (white noise has slope 0; the flicker/bias-instability and
    random-walk regions below the corner have −1 and −2, quantization +2). When the spectrum
    spans less than a decade below f_max, that whole span is the window; when no decade is
    flat, the flattest one is used and ``method`` says so.

    The estimate is the mean one-sided PSD P̄ of the Welch bins inside the band, with ν its
    equivalent dof (:func:`log_bins`' rule); ``N = √(P̄/2)`` (two-sided, IEEE Std 952-1997
    Annex C: S = N², σ²_Allan = N²/τ; one-sided PSD 2N²), and the interval from
    ``ν P̄/P ~ χ²_ν``: ``N ∈ [√(νP̄/(2χ²_ν(1+c)/2)), √(νP̄/(2χ²_ν(1−c)/2))]``.

    Parameters
    ----------
    spectrum : Spectrum
        From :func:`welch` (not band-averaged), one-sided.
    channel : int
        Column of ``spectrum.psd``.
    confidence : float
        Two-sided confidence of the interval, 0 < c < 1.
    band : (float, float), optional
        (f_lo, f_hi), Hz: use this band instead of the rule.
    per_decade : int
        Grid of the slope test.
    """
    sp = _check_spectrum(spectrum)
    if np.any(sp.bins_per_value != 1):
        raise InputError("spectrum: expected a Welch spectrum, not its log_bins band averages")
    if isinstance(channel, bool) or not isinstance(channel, (int, np.integer)) or \
            not 0 <= channel < sp.psd.shape[1]:
        raise InputError(f"channel: expected 0..{sp.psd.shape[1] - 1}, got {channel!r}")
    if not 0.0 < float(confidence) < 1.0:
        raise InputError(f"confidence: expected 0 < confidence < 1, got {confidence!r}")
    f = sp.frequencies
    p = sp.psd[:, channel]
    if band is not None:
        try:
            lo, hi = (float(v) for v in band)
        except (TypeError, ValueError):
            raise InputError(f"band: expected (f_lo, f_hi) in Hz, got {band!r}") from None
        if not 0 <= lo < hi:
            raise InputError(f"band: expected 0 ≤ f_lo < f_hi Hz, got {band!r}")
        method = "given band"
    else:
        lb = log_bins(sp, per_decade)
        fb, pb = lb.frequencies, lb.psd[:, channel]
        fmax = ROLL_OFF_FRACTION * sp.rate
        keep = fb <= fmax
        fb, pb = fb[keep], pb[keep]
        if fb.size < 2:
            raise InputError(f"spectrum: fewer than 2 frequencies below {fmax:g} Hz "
                             f"(segment {sp.segment} at {sp.rate:g} Hz is too short)")
        if fb[-1] / fb[0] <= 10.0:
            lo, hi = float(fb[0]), float(fb[-1])
            method = (f"the whole span below {ROLL_OFF_FRACTION:g}·rate (less than a decade; "
                      f"slope {_slope(fb, pb):+.2f})")
        else:
            best: tuple[float, float, float] | None = None
            method = ""
            for top in range(fb.size - 1, 0, -1):
                if fb[top] / 10.0 < fb[0] * (1.0 - 1e-9):
                    break  # the window would no longer span a full decade
                sel = (fb <= fb[top]) & (fb >= fb[top] / 10.0 * (1.0 - 1e-9))
                sl = _slope(fb[sel], pb[sel])
                if best is None or abs(sl) < abs(best[2]):
                    best = (float(fb[sel][0]), float(fb[top]), sl)
                if abs(sl) <= FLAT_SLOPE:
                    lo, hi = float(fb[sel][0]), float(fb[top])
                    method = (f"highest decade below {ROLL_OFF_FRACTION:g}·rate with "
                              f"|log-log slope| ≤ {FLAT_SLOPE:g}")
                    break
            if not method:
                assert best is not None
                lo, hi = best[0], best[1]
                method = (f"flattest decade below {ROLL_OFF_FRACTION:g}·rate (no decade has "
                          f"|slope| ≤ {FLAT_SLOPE:g}: the white level is not resolved)")
        # the band centres → the bins they average (none above f_max)
        lo, hi = lo * 10 ** (-0.5 / per_decade), min(hi * 10 ** (0.5 / per_decade), fmax)
    sel = (f >= lo) & (f <= hi)
    if not np.any(sel):
        raise InputError(f"band: no frequency bin in [{lo:g}, {hi:g}] Hz")
    c = _bin_correlation(_window(sp.window, sp.segment), 8)
    c[c < 1e-12] = 0.0
    pbar = float(np.mean(p[sel]))
    nu = _band_dof(sp.dof[sel], c)
    q_hi = chi2.ppf((1.0 + float(confidence)) / 2.0, nu)
    q_lo = chi2.ppf((1.0 - float(confidence)) / 2.0, nu)
    n = math.sqrt(pbar / 2.0)
    interval = (math.sqrt(nu * pbar / (2.0 * q_hi)), math.sqrt(nu * pbar / (2.0 * q_lo)))
    fs_sel = f[sel]
    return DensityEstimate(N=n, asd_one_sided=math.sqrt(2.0) * n, interval=interval,
                           confidence=float(confidence),
                           band=(float(fs_sel[0]), float(fs_sel[-1])), dof=nu,
                           slope=_slope(fs_sel, p[sel]) if fs_sel.size > 1 else 0.0,
                           method=method)
