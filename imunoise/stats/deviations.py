"""The Allan family of deviations with confidence intervals, for many channels at once.

Public entry points:

* :func:`deviation` — one statistic (``adev``, ``oadev``, ``mdev``, ``tdev``, ``hdev``,
  ``ohdev``, ``totdev``) for data of shape (N,) or (N, k), returning :class:`AllanResult`;
* :func:`deviations` — several statistics in one fused pass over the data (what the CLI and the
  benchmark use), returning :class:`AllanSet`.

Definitions (NIST SP1065, Riley 2008, §5.2), with phase ``x`` (N+1 points for N rate samples,
``x[i+1] = x[i] + τ0 y[i]``, NIST SP1065 §1 (rate data): IMU samples are averages over the sample
interval, i.e. the "fractional frequency" case of the time-and-frequency literature), averaging
factor ``m`` and ``τ = m τ0``:

* AVAR (non-overlapping)  ``Σ_j (x[(j+2)m] − 2x[(j+1)m] + x[jm])² / (2τ² M)``;
* OAVAR  ``Σ_i (x[i+2m] − 2x[i+m] + x[i])² / (2τ² (N_x − 2m))``;
* MVAR  ``Σ_j (Σ_{i=j}^{j+m−1} (x[i+2m] − 2x[i+m] + x[i]))² / (2 m² τ² (N_x − 3m + 1))``;
* TVAR  ``τ²/3 · MVAR`` (TDEV is in the unit of the phase, e.g. rad for a gyro);
* HVAR / OHVAR  third differences ``x[i+3m] − 3x[i+2m] + 3x[i+m] − x[i]`` over ``6τ²``;
* TOTVAR  ``Σ_{i=1}^{N_x−2} (x*[i−m] − 2x[i] + x*[i+m])² / (2τ² (N_x − 2))`` with ``x*`` the
  phase extended by even reflection about both end points (SP1065 eq. for TOTVAR, p. 23-24).

Confidence intervals: chi-square with Greenhall's EDF (ADEV/OADEV/MDEV/TDEV/HDEV/OHDEV) or the
SP1065 TOTVAR EDF, at the noise exponent identified per τ and channel by the lag-1
autocorrelation method (B1-ratio fallback at long τ; see :mod:`imunoise.stats.edf`).

Tau grids (``taus=``): ``"octave"`` m = 1, 2, 4, ...; ``"decade"`` m = 1, 2, 4 per decade
(1, 2, 4, 10, 20, 40, 100, ...: Stable32's decade grid); ``"all"`` every m; an integer n:
n log-spaced points per decade (rounded to whole samples, de-duplicated); or an array of τ in
seconds (rounded to whole samples, de-duplicated). Only averaging factors for which the statistic
has at least one term are kept.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from imunoise.errors import InputError, InsufficientDataError
from imunoise.stats import edf as C
from imunoise.stats import kernels as K
from imunoise.stats.noise_id import IMU_ACF_MIN_POINTS, IMU_B1_MIN_AVERAGES, identify_noise

__all__ = [
    "EDF_MODELS",
    "MODES",
    "STATS",
    "AllanResult",
    "AllanSet",
    "averaging_factors",
    "deviation",
    "deviations",
    "deviations_from_phases",
]

#: Supported statistics, in display order.
STATS: tuple[str, ...] = ("adev", "oadev", "mdev", "tdev", "hdev", "ohdev", "totdev")

_DATA_TYPES = {"rate": "rate", "freq": "rate", "frequency": "rate", "phase": "phase"}


@dataclass(frozen=True)
class _StatSpec:
    column: int  # column of the kernel sums
    flag: int  # kernel flag
    d: int  # difference order (2 Allan, 3 Hadamard)
    overlapping: bool
    modified: bool
    dmax: int  # differencing limit for noise identification


_SPECS: dict[str, _StatSpec] = {
    "adev": _StatSpec(0, K.F_AVAR, 2, False, False, 2),
    "oadev": _StatSpec(1, K.F_OAVAR, 2, True, False, 2),
    "mdev": _StatSpec(2, K.F_MVAR, 2, True, True, 2),
    "tdev": _StatSpec(2, K.F_MVAR, 2, True, True, 2),
    "hdev": _StatSpec(3, K.F_HVAR, 3, False, False, 3),
    "ohdev": _StatSpec(4, K.F_OHVAR, 3, True, False, 3),
    "totdev": _StatSpec(5, K.F_TOTVAR, 2, True, False, 2),
}


@dataclass(frozen=True)
class AllanResult:
    """One deviation statistic for k channels at n averaging times.

    Attributes
    ----------
    stat : str
        The statistic (one of :data:`STATS`).
    taus : numpy.ndarray
        Averaging times τ = m/rate, s, shape (n,).
    m : numpy.ndarray
        Averaging factors (whole samples), int64, shape (n,).
    deviation : numpy.ndarray
        The deviation, shape (n, k), in the unit of the data (for ``tdev``: data unit × s).
    ci_low, ci_high : numpy.ndarray
        Two-sided chi-square confidence interval of the deviation at ``confidence``, (n, k).
    edf : numpy.ndarray
        Equivalent degrees of freedom used for the interval, (n, k).
    alpha : numpy.ndarray
        Identified power-law exponent of S_y(f) ∝ f^α (2 white PM ... −2 RW FM, −3/−4 drift
        like), int64, (n, k).
    n_terms : numpy.ndarray
        Number of terms (squared differences) in the estimate, int64, (n,).
    rate_hz : float
        Sample rate, Hz.
    data_type : str
        ``"rate"`` or ``"phase"``.
    confidence : float
        Two-sided confidence level of the interval.
    noise_id : tuple of tuple of str
        How α was identified, per τ and channel: ``"acf"``, ``"b1"``, ``"b1+rn"`` or
        ``"carried"`` (copied from the nearest identified τ).
    edf_model : str
        ``"greenhall"`` or ``"sampled"`` (see :func:`deviations`).
    mode : str
        ``"imu"`` or ``"stable32"``: the interval model (see :func:`deviations`).
    """

    stat: str
    taus: np.ndarray
    m: np.ndarray
    deviation: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    edf: np.ndarray
    alpha: np.ndarray
    n_terms: np.ndarray
    rate_hz: float
    data_type: str
    confidence: float
    noise_id: tuple[tuple[str, ...], ...] = field(default=())
    edf_model: str = "greenhall"
    mode: str = "imu"

    @property
    def n_channels(self) -> int:
        """Number of channels k."""
        return int(self.deviation.shape[1])

    def channel(self, j: int) -> dict[str, list[float]]:
        """The CLI/HTTP JSON block of channel ``j``: tau, deviation, ci_low, ci_high, edf, alpha."""
        return {
            "tau": self.taus.tolist(),
            "deviation": self.deviation[:, j].tolist(),
            "ci_low": self.ci_low[:, j].tolist(),
            "ci_high": self.ci_high[:, j].tolist(),
            "edf": self.edf[:, j].tolist(),
            "alpha": [int(a) for a in self.alpha[:, j]],
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (lists; arrays of shape (n, k) as lists of rows)."""
        return {
            "stat": self.stat,
            "rate_hz": self.rate_hz,
            "data_type": self.data_type,
            "confidence": self.confidence,
            "taus": self.taus.tolist(),
            "m": self.m.tolist(),
            "n_terms": self.n_terms.tolist(),
            "deviation": self.deviation.tolist(),
            "ci_low": self.ci_low.tolist(),
            "ci_high": self.ci_high.tolist(),
            "edf": self.edf.tolist(),
            "alpha": self.alpha.tolist(),
            "noise_id": [list(row) for row in self.noise_id],
            "edf_model": self.edf_model,
            "mode": self.mode,
        }


@dataclass(frozen=True)
class AllanSet:
    """Several statistics computed together; index it by statistic name."""

    results: tuple[AllanResult, ...]

    @property
    def stats(self) -> tuple[str, ...]:
        """Names of the statistics held, in order."""
        return tuple(r.stat for r in self.results)

    def __getitem__(self, stat: str) -> AllanResult:
        for r in self.results:
            if r.stat == stat:
                return r
        raise KeyError(stat)

    def __iter__(self) -> Any:
        return iter(self.results)

    def __len__(self) -> int:
        return len(self.results)


# --------------------------------------------------------------------------------------------
# averaging factors


def _max_m(stat: str, n_phase: int) -> int:
    """Largest averaging factor for which ``stat`` has at least one term."""
    if stat in ("adev", "oadev", "totdev"):
        return (n_phase - 1) // 2
    if stat in ("mdev", "tdev"):
        return n_phase // 3
    return (n_phase - 1) // 3  # hdev, ohdev


def _n_terms(stat: str, n_phase: int, m: np.ndarray) -> np.ndarray:
    return np.asarray(_n_terms_any(stat, n_phase, m))


def _n_terms_any(stat: str, n_phase: int, m: np.ndarray) -> Any:
    if stat == "adev":
        return (n_phase - 1) // m - 1
    if stat == "oadev":
        return n_phase - 2 * m
    if stat in ("mdev", "tdev"):
        return n_phase - 3 * m + 1
    if stat == "hdev":
        return (n_phase - 1) // m - 2
    if stat == "ohdev":
        return n_phase - 3 * m
    return np.full_like(m, n_phase - 2)  # totdev


def averaging_factors(taus: str | int | Sequence[float] | np.ndarray, rate: float,
                      m_max: int) -> np.ndarray:
    """Averaging factors m (int64, sorted, unique, 1 ≤ m ≤ m_max) for a tau specification.

    Parameters
    ----------
    taus : {"octave", "decade", "all"}, int or array_like
        The grid (see the module docstring); an array holds τ values in seconds.
    rate : float
        Sample rate, Hz.
    m_max : int
        Largest admissible averaging factor.
    """
    if m_max < 1:
        raise InsufficientDataError("data: too few samples for any averaging time")
    if isinstance(taus, str):
        kind = taus.strip().lower()
        if kind == "octave":
            ms = 2 ** np.arange(int(np.floor(np.log2(m_max))) + 1, dtype=np.int64)
        elif kind == "decade":
            decades = int(np.floor(np.log10(m_max))) + 1
            ms = (np.array([1, 2, 4], dtype=np.int64)[None, :]
                  * (10 ** np.arange(decades, dtype=np.int64))[:, None]).ravel()
        elif kind == "all":
            ms = np.arange(1, m_max + 1, dtype=np.int64)
        else:
            try:
                return averaging_factors(int(kind), rate, m_max)
            except ValueError:
                raise InputError(
                    f"taus: expected 'octave', 'decade', 'all', a number of points per decade "
                    f"or an array of seconds, got {taus!r}"
                ) from None
    elif isinstance(taus, (int, np.integer)) and not isinstance(taus, bool):
        per_decade = int(taus)
        if per_decade < 1:
            raise InputError(f"taus: points per decade must be >= 1, got {per_decade}")
        top = np.log10(m_max)
        exps = np.arange(0.0, top + 1e-12, 1.0 / per_decade)
        ms = np.unique(np.round(10.0**exps).astype(np.int64))
    else:
        try:
            t = np.asarray(taus, dtype=float).ravel()
        except (TypeError, ValueError):
            raise InputError(f"taus: expected an array of seconds, got {taus!r}") from None
        if t.size == 0:
            raise InputError("taus: the array of averaging times is empty")
        if not np.all(np.isfinite(t)) or np.any(t <= 0):
            raise InputError("taus: averaging times must be finite and > 0 seconds")
        ms = np.round(t * rate).astype(np.int64)
        if np.any(ms < 1):
            bad = float(t[ms < 1][0])
            raise InputError(
                f"taus: {bad:g} s is shorter than half the sample interval ({0.5 / rate:g} s)"
            )
    ms = np.unique(ms[(ms >= 1) & (ms <= m_max)])
    if ms.size == 0:
        raise InsufficientDataError(
            f"taus: no requested averaging time is defined for this data "
            f"(the longest possible is {m_max / rate:g} s)"
        )
    return ms


# --------------------------------------------------------------------------------------------
# validation


def _as_matrix(data: Any) -> np.ndarray:
    arr = np.asarray(data)
    if arr.dtype.kind not in "iuf":
        raise InputError(
            f"data: expected a real numeric array (float or int), got dtype {arr.dtype}"
        )
    if arr.ndim == 1:
        arr = arr[:, None]
    elif arr.ndim != 2:
        raise InputError(f"data: expected shape (N,) or (N, k), got {arr.shape}")
    if arr.shape[1] == 0:
        raise InputError("data: no channels (shape has k = 0)")
    if arr.shape[0] == 0:
        raise InsufficientDataError("data: empty (N = 0 samples)")
    return np.asarray(arr, dtype=np.float64)


def _check_common(rate: Any, data_type: str, confidence: Any) -> tuple[float, str, float]:
    try:
        r = float(rate)
    except (TypeError, ValueError):
        raise InputError(f"rate: expected a sample rate in Hz, got {rate!r}") from None
    if not np.isfinite(r) or r <= 0:
        raise InputError(f"rate: must be a finite sample rate > 0 Hz, got {rate!r}")
    if not isinstance(data_type, str) or data_type.lower() not in _DATA_TYPES:
        raise InputError(f"data_type: expected 'rate' or 'phase', got {data_type!r}")
    try:
        c = float(confidence)
    except (TypeError, ValueError):
        raise InputError(f"confidence: expected a probability, got {confidence!r}") from None
    if not 0.0 < c < 1.0:
        raise InputError(f"confidence: must lie strictly between 0 and 1, got {confidence!r}")
    return r, _DATA_TYPES[data_type.lower()], c


def _check_stats(stats: Iterable[str]) -> tuple[str, ...]:
    if isinstance(stats, str):
        stats = [stats]
    out: list[str] = []
    for s in stats:
        name = str(s).strip().lower()
        if name not in _SPECS:
            raise InputError(f"stat: unknown statistic {s!r}; expected one of {', '.join(STATS)}")
        if name not in out:
            out.append(name)
    if not out:
        raise InputError("stat: no statistic requested")
    return tuple(out)


def _channel_phase(col: np.ndarray, tau0: float, data_type: str, j: int) -> np.ndarray:
    if data_type == "rate":
        x = K.phase_from_rate_parallel(col, tau0)  # (bit for bit phase_from_rate)
    else:
        x = K.phase_detrended(col)
    return _checked_phase(x, col, j)


def _checked_phase(x: np.ndarray, col: np.ndarray, j: int) -> np.ndarray:
    """``x``, the phase of channel ``j`` built from ``col``; InputError if it is not finite."""
    if not np.isfinite(x[-1]) or not np.isfinite(x[len(x) // 2]):
        bad = np.flatnonzero(~np.isfinite(col))
        where = f"first at sample {int(bad[0])}" if bad.size else "overflow"
        raise InputError(f"data: channel {j} contains NaN or infinite values ({where})")
    return x


# --------------------------------------------------------------------------------------------
# the computation


#: EDF models: "greenhall" (Greenhall & Riley as Stable32), "sampled" (Greenhall's sums for
#: exactly sampled phase) or "spectral" (exact for rate data with the identified α(τ) profile).
EDF_MODELS: tuple[str, ...] = ("greenhall", "sampled", "spectral")
#: Interval models: "imu" (honest for IMU rate data, the default) or "stable32" (as Stable32).
MODES: tuple[str, ...] = ("imu", "stable32")


def _resolve_model(mode: Any, edf: Any, data_type: str) -> tuple[str, str]:
    """(mode, EDF model) after validation; ``edf=None`` is the mode's default for the data."""
    if not isinstance(mode, str) or mode.strip().lower() not in MODES:
        raise InputError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
    md = mode.strip().lower()
    if edf is None:
        if md == "stable32" or data_type == "phase":
            return md, "greenhall"
        return md, "spectral"
    if not isinstance(edf, str) or edf.strip().lower() not in EDF_MODELS:
        raise InputError(f"edf: expected one of {', '.join(EDF_MODELS)} or None, got {edf!r}")
    return md, edf.strip().lower()


def _edf(stat: str, alpha: int, m: int, n_phase: int, model: str = "greenhall") -> float:
    spec = _SPECS[stat]
    if stat == "totdev":
        return C.totdev_edf(alpha, m, n_phase)
    # Greenhall's EDF needs alpha + 2d > 1; steeper (drift-like) noise is treated as the
    # steepest admissible exponent (documented fallback: RW FM for the Allan family).
    a = max(alpha, 2 - 2 * spec.d)
    return C.greenhall_edf(a, spec.d, m, n_phase, overlapping=spec.overlapping,
                           modified=spec.modified, sampled=model == "sampled")


def _segments(segments: Sequence[tuple[int, int]] | None, n: int) -> list[tuple[int, int]]:
    if segments is None:
        return [(0, n)]
    out = []
    for seg in segments:
        try:
            a, b = int(seg[0]), int(seg[1])
        except (TypeError, ValueError, IndexError):
            raise InputError(f"segments: expected (start, stop) row pairs, got {seg!r}") from None
        if not 0 <= a < b <= n:
            raise InputError(f"segments: ({a}, {b}) is not a row range inside 0..{n}")
        out.append((a, b))
    if not out:
        raise InputError("segments: empty list")
    return out


def _seg_terms(stat: str, n_phase: int, ms: np.ndarray) -> np.ndarray:
    """Number of terms per m in one segment (0 where the segment is too short)."""
    nt = _n_terms(stat, n_phase, ms)
    nt = np.where(ms <= _max_m(stat, n_phase), nt, 0)
    return np.asarray(np.maximum(nt, 0), dtype=np.int64)


def deviations(data: Any, rate: float, stats: Iterable[str] = ("oadev",),
               taus: str | int | Sequence[float] | np.ndarray = "octave",
               data_type: str = "rate", confidence: float = 0.683,
               progress: Callable[[float], None] | None = None,
               segments: Sequence[tuple[int, int]] | None = None,
               edf: str | None = None, mode: str = "imu") -> AllanSet:
    """Several deviation statistics of (N,) or (N, k) data, with confidence intervals.

    Parameters
    ----------
    data : array_like
        Samples, shape (N,) or (N, k), any unit (the deviations come out in the same unit).
        For ``data_type="rate"`` these are rate samples (angular rate rad/s, specific force
        m/s², ...), each the average over one sample interval; for ``"phase"`` the integral.
    rate : float
        Sample rate, Hz.
    stats : iterable of str
        Statistics among :data:`STATS`.
    taus : {"octave", "decade", "all"}, int or array_like of float
        Tau grid; an array holds τ in seconds.
    data_type : {"rate", "phase"}
        ``"freq"``/``"frequency"`` are accepted as aliases of ``"rate"``.
    confidence : float
        Two-sided confidence level of the intervals (0.683 is ±1σ, as Stable32).
    progress : callable, optional
        Called with the completed fraction (0..1) after each channel.
    segments : sequence of (start, stop), optional
        Gap-free row ranges of a recording with gaps. The statistics are then pooled: the sums
        of squared differences and their counts are added over the segments (no difference
        spans a gap), the EDFs of independent segments add, and the noise is identified on the
        longest segment. The tau grid is that of the longest segment.
    edf : {"greenhall", "sampled", "spectral"} or None
        EDF model of the intervals; None (default) is the mode's. ``"greenhall"`` is Greenhall
        & Riley's algorithm as Stable32 applies it: for ADEV/OADEV/HDEV/OHDEV at small m it
        models the phase points as τ0-averages. ``"sampled"`` treats them as exact samples of
        the integrated rate, which is what IMU rate data are: for white FM (ARW/VRW) at m = 1
        it gives ~15 % fewer degrees of freedom (664 instead of 782 for N = 1000; the exact
        value 2M²/(3M − 1) = 666 for M = 999 terms) — checked by Monte Carlo in the tests.
        MDEV/TDEV/TOTDEV and the PM noises are the same in both. ``"spectral"``
        (:func:`imunoise.stats.edf.spectral_edf`) is exact for rate data whose spectrum the
        identified α(τ) profile describes: one power law, or one that changes with τ (a
        Gauss-Markov process, the crossings of ARW, bias instability and RRW), where a single
        power law per τ gives up to 30 % too many degrees of freedom (TOTDEV keeps the SP1065
        formula).
    mode : {"imu", "stable32"}
        ``"imu"`` (default): intervals that hold their confidence for IMU data —
        for ``data_type="rate"`` the ``"spectral"`` EDF, and for every data type the robust
        noise identification of :func:`imunoise.stats.noise_id.identify_noise` (lag-1 ACF only
        with >= 256 points of x[::m], B1/R(n) only with >= 128 averages, otherwise the
        verdict of the nearest reliably identified τ, method ``"carried"``). For
        ``data_type="phase"`` the EDF stays Greenhall's (his model, τ0-averaged phase, is
        the phase-data case); only the identification changes. The Monte Carlo coverage test
        (tests/integration/test_interval_coverage.py) checks the rate case at every octave τ.
        ``"stable32"``: Stable32 1.60's tables bit for bit (Greenhall EDF; lag-1 ACF down to 30
        points, B1 down to 10 averages).

    Returns
    -------
    AllanSet
    """
    rate_hz, dtype, conf = _check_common(rate, data_type, confidence)
    _check_stats(stats)
    _resolve_model(mode, edf, dtype)
    x_all = _as_matrix(data)
    n, k = x_all.shape
    segs = _segments(segments, n)
    tau0 = 1.0 / rate_hz
    # one segment (no gaps): every channel's phase at once, channels in parallel (bit-identical
    # to the per-channel phase; costs one phase-sized array per channel, ~ the input's size)
    phases = K.phases_all(x_all, tau0, dtype == "rate") if len(segs) == 1 and k > 1 else None

    def phase_of(j: int, si: int) -> np.ndarray:
        if phases is not None:
            return _checked_phase(phases[j], x_all[:, j], j)
        a, b = segs[si]
        return _channel_phase(x_all[a:b, j], tau0, dtype, j)

    return deviations_from_phases(phase_of, n, k, rate_hz, stats, taus, dtype, conf,
                                  progress=progress, segments=segs, edf=edf, mode=mode)


def deviations_from_phases(phase_of: Callable[[int, int], np.ndarray], n_rows: int,
                           n_channels: int, rate: float, stats: Iterable[str] = ("oadev",),
                           taus: str | int | Sequence[float] | np.ndarray = "octave",
                           data_type: str = "rate", confidence: float = 0.683,
                           progress: Callable[[float], None] | None = None,
                           segments: Sequence[tuple[int, int]] | None = None,
                           edf: str | None = None, mode: str = "imu") -> AllanSet:
    """:func:`deviations` of data that are handed over one channel's phase at a time.

    The engine behind :func:`deviations` and the larger-than-memory path
    (:mod:`imunoise.stats.streaming`): only one channel's phase needs to be in memory at once.

    Parameters
    ----------
    phase_of : callable (j, si) -> ndarray
        The phase of channel ``j`` over segment ``si`` (float64, shape (b − a + 1,) for rate
        data, (b − a,) for phase data, finite), built as :func:`deviations` builds it (the
        compiled compensated running sum of :mod:`imunoise.stats.kernels`) so that both paths
        agree bit for bit. Called once per channel and segment, channels in order.
    n_rows, n_channels : int
        Number of samples N and of channels k of the data.
    rate, stats, taus, data_type, confidence, progress, segments, edf, mode
        As for :func:`deviations`.
    """
    rate_hz, dtype, conf = _check_common(rate, data_type, confidence)
    names = _check_stats(stats)
    mode_name, edf_model = _resolve_model(mode, edf, dtype)
    id_kw: dict[str, Any] = {}
    if mode_name == "imu":
        id_kw = {"acf_min_points": IMU_ACF_MIN_POINTS, "b1_min_averages": IMU_B1_MIN_AVERAGES,
                 "anchor": True}
    n, k = int(n_rows), int(n_channels)
    if k < 1:
        raise InputError("data: no channels (shape has k = 0)")
    if n < 1:
        raise InsufficientDataError("data: empty (N = 0 samples)")
    segs = _segments(segments, n)
    extra = 1 if dtype == "rate" else 0
    seg_phase = [b - a + extra for a, b in segs]
    longest = int(np.argmax(seg_phase))
    n_long = seg_phase[longest]
    if n_long < 3:
        raise InsufficientDataError(
            f"data: {segs[longest][1] - segs[longest][0]} sample(s) are too few; "
            f"at least {3 - extra} are needed"
        )
    tau0 = 1.0 / rate_hz
    ms_by_stat: dict[str, np.ndarray] = {}
    for s in names:
        try:
            ms_by_stat[s] = averaging_factors(taus, rate_hz, _max_m(s, n_long))
        except InsufficientDataError as exc:
            raise InsufficientDataError(f"{exc} (statistic {s}, {n} samples)") from None
    all_ms = np.unique(np.concatenate(list(ms_by_stat.values())))
    flags = 0
    for s in names:
        flags |= _SPECS[s].flag
    dmaxes = sorted({_SPECS[s].dmax for s in names})
    id_ms = {dm: np.unique(np.concatenate([ms_by_stat[s] for s in names
                                           if _SPECS[s].dmax == dm])) for dm in dmaxes}

    sums = np.zeros((k, all_ms.size, K.N_SUMS))
    alphas: dict[int, np.ndarray] = {dm: np.empty((id_ms[dm].size, k), np.int64) for dm in dmaxes}
    methods: dict[int, list[tuple[str, ...]]] = {dm: [] for dm in dmaxes}
    order = np.argsort(-all_ms)  # largest m first: balances the parallel work
    for j in range(k):
        for si in range(len(segs)):
            x = phase_of(j, si)
            # the kernels return NaN (counted as 0) where a statistic is undefined
            sel = order[all_ms[order] <= (seg_phase[si] - 1) // 2]
            if sel.size:
                part = K.sums_for_m(x, all_ms[sel], flags)
                sums[j, sel] += np.nan_to_num(part, nan=0.0)
            if si == longest:
                lag1_cache: dict[tuple[int, int], tuple[float, float]] = {}
                for dm in dmaxes:
                    nid = identify_noise(x, id_ms[dm], dm, cache=lag1_cache, **id_kw)
                    alphas[dm][:, j] = nid.alpha
                    methods[dm].append(tuple(nid.method))
            del x
        if progress is not None:
            progress((j + 1) / k)

    results = []
    for s in names:
        spec = _SPECS[s]
        ms = ms_by_stat[s]
        idx = np.searchsorted(all_ms, ms)
        raw = sums[:, idx, spec.column].T  # (n_m, k)
        tau = ms * tau0
        seg_nt = [_seg_terms(s, npts, ms) for npts in seg_phase]
        nt = np.sum(seg_nt, axis=0)
        if s in ("mdev", "tdev"):
            var = raw / (2.0 * (ms**2 * tau**2 * nt)[:, None])
            if s == "tdev":
                var = var * (tau**2 / 3.0)[:, None]
        elif s in ("hdev", "ohdev"):
            var = raw / (6.0 * (tau**2 * nt)[:, None])
        else:
            var = raw / (2.0 * (tau**2 * nt)[:, None])
        dev = np.sqrt(np.maximum(var, 0.0))
        id_idx = np.searchsorted(id_ms[spec.dmax], ms)
        alpha = alphas[spec.dmax][id_idx, :]
        dof = np.zeros_like(dev)
        if edf_model == "spectral" and s in C.SPECTRAL_STATS:
            floor = 2 - 2 * spec.d  # steeper (drift-like) noise: the steepest admissible
            prof_m = tuple(int(v) for v in id_ms[spec.dmax])
            profiles = [tuple(max(int(a), floor) for a in alphas[spec.dmax][:, j])
                        for j in range(k)]
            for i, mm in enumerate(ms):
                for j in range(k):
                    for si, npts in enumerate(seg_phase):
                        if seg_nt[si][i] > 0:
                            dof[i, j] += C.spectral_edf(s, int(mm), npts, prof_m, profiles[j])
        else:
            cache: dict[tuple[int, int, int], float] = {}
            for i, mm in enumerate(ms):
                for j in range(k):
                    for si, npts in enumerate(seg_phase):
                        if seg_nt[si][i] <= 0:
                            continue
                        key = (int(mm), int(alpha[i, j]), npts)
                        if key not in cache:
                            cache[key] = _edf(s, key[1], key[0], npts, edf_model)
                        dof[i, j] += cache[key]
        ci = C.chi2_interval(dev, dof, conf)
        ci_low = np.asarray(ci.low, dtype=float)
        ci_high = np.asarray(ci.high, dtype=float)
        if edf_model == "spectral" and s in C.SPECTRAL_STATS:
            # few effective terms: the exact distribution of the estimate, not chi-square(edf)
            for i, mm in enumerate(ms):
                segs_i = tuple(npts for si, npts in enumerate(seg_phase) if seg_nt[si][i] > 0)
                for jj in np.flatnonzero(dof[i] < C.SMALL_EDF):
                    q_lo, q_hi = C.spectral_quantiles(s, int(mm), segs_i, prof_m,
                                                      profiles[int(jj)], conf)
                    ci_low[i, jj] = dev[i, jj] / np.sqrt(q_hi)
                    ci_high[i, jj] = dev[i, jj] / np.sqrt(q_lo)
        noise_id = tuple(tuple(methods[spec.dmax][j][ii] for j in range(k)) for ii in id_idx)
        results.append(AllanResult(
            stat=s, taus=tau, m=ms.astype(np.int64), deviation=dev,
            ci_low=ci_low, ci_high=ci_high,
            edf=dof, alpha=alpha.astype(np.int64), n_terms=nt.astype(np.int64),
            rate_hz=rate_hz, data_type=dtype, confidence=conf, noise_id=noise_id,
            edf_model=edf_model, mode=mode_name,
        ))
    return AllanSet(tuple(results))


def deviation(data: Any, rate: float, stat: str = "oadev",
              taus: str | int | Sequence[float] | np.ndarray = "octave",
              data_type: str = "rate", confidence: float = 0.683,
              segments: Sequence[tuple[int, int]] | None = None,
              edf: str | None = None, mode: str = "imu") -> AllanResult:
    """One deviation statistic of (N,) or (N, k) data, with confidence intervals.

    Parameters
    ----------
    data : array_like
        Samples, shape (N,) or (N, k); a 1-D input gives k = 1 (nothing is squeezed).
    rate : float
        Sample rate, Hz.
    stat : str
        One of ``adev``, ``oadev``, ``mdev``, ``tdev``, ``hdev``, ``ohdev``, ``totdev``.
    taus : {"octave", "decade", "all"}, int or array_like of float
        Tau grid (see the module docstring); an array holds τ in seconds.
    data_type : {"rate", "phase"}
        IMU samples are ``"rate"`` (averages over the sample interval).
    confidence : float
        Two-sided confidence level of the chi-square interval.
    segments : sequence of (start, stop), optional
        Gap-free row ranges; the statistic is pooled over them (see :func:`deviations`).
    edf : {"greenhall", "sampled", "spectral"} or None
        EDF model of the intervals; None is the mode's default (see :func:`deviations`).
    mode : {"imu", "stable32"}
        Interval model: ``"imu"`` (default, honest for IMU rate data) or ``"stable32"``
        (Stable32's tables); see :func:`deviations`.

    Returns
    -------
    AllanResult
    """
    if not isinstance(stat, str):
        raise InputError(f"stat: expected a statistic name, got {stat!r}")
    return deviations(data, rate, (stat,), taus, data_type, confidence,
                      segments=segments, edf=edf, mode=mode)[stat.strip().lower()]
