"""Noise terms from an Allan curve: IEEE-952 five-term fit, slope read-out, filter model.

Three answers to "what are this sensor's noise terms?", reported side by side:

(a) :func:`fit_five_term` — generalised least squares of the Allan *variance* on the
    IEEE Std 952-1997 (Annex C) terms ``3Q²/τ² + N²/τ + (2 ln2/π) B² + K²τ/3 + R²τ²/2``,
    with the covariance of the AVAR estimates across τ that the model implies
    (:mod:`imunoise.noise.avar_covariance`); standard errors from the GLS normal equations;
(b) :func:`readout` — the slope read-out that MATLAB, Kalibr and the ROS Allan tools print:
    N on the −½ line at τ = 1 s, K on the +½ line at τ = 3 s, B = min(ADEV)/0.664, Q on the −1
    line at τ = √3 s, R on the +1 line at τ = √2 s (IEEE Std 952-1997 Annex C slopes;
    El-Sheimy et al. 2008, IEEE Trans. IM 57(1));
(c) :func:`fit_filter_model` — what a Kalman filter can realise: white noise + up to three
    first-order Gauss-Markov terms + random walk (+ quantization), chosen by the Akaike
    information criterion among the structures whose curve stays inside the measured intervals.

Units: for a channel in unit U (rad/s or m/s²) N is in U/√Hz, B in U, K in U/√s, Q in U·s,
R in U/s; GM σ in U and τ_c in s.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy import optimize, stats

from imunoise.errors import InputError
from imunoise.noise.avar_covariance import OavarCovariance
from imunoise.noise.gauss_markov import gm_shape_and_slope
from imunoise.noise.models import FLICKER_FLOOR, gauss_markov_avar
from imunoise.stats.deviations import AllanResult

__all__ = [
    "ADMISSION_CONFIDENCE",
    "ADMISSION_FRACTION",
    "BI_FLOOR",
    "NEGATIVE_Z",
    "FilterModelFit",
    "FitQuality",
    "FiveTermFit",
    "Readout",
    "fit_filter_model",
    "fit_five_term",
    "readout",
]

#: IEEE flat level of bias instability: ADEV floor = BI_FLOOR · B = sqrt(2 ln 2/π) · B.
BI_FLOOR: float = FLICKER_FLOOR
_LN2 = math.log(2.0)


@dataclass(frozen=True)
class FitQuality:
    """How well a model curve follows the measured one.

    Attributes
    ----------
    max_log10_error : float
        max |log10(model ADEV / measured ADEV)| over the fitted points.
    fraction_inside_ci : float
        Fraction of the fitted points whose model ADEV lies inside the measured interval.
    n_points : int
        Number of points used.
    fraction_inside_ci95 : float or None
        Fraction inside the 95 % intervals of the same EDF (the admission test of the
        filter model: a correct model lies inside 68 % intervals only ~68 % of the time).
    """

    max_log10_error: float
    fraction_inside_ci: float
    n_points: int
    fraction_inside_ci95: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return asdict(self)


@dataclass(frozen=True)
class FiveTermFit:
    """IEEE-952 five-term fit (a) with standard errors (same units as the module docstring).

    A coefficient the data do not resolve (squared estimate ≤ 0, reported as 0, or below one
    standard error of it) gets as standard error its 1σ upper bound less its value,
    ``sqrt(c²₊ + std(c²)) − c₊``; a resolved one the delta-method ``std(c²)/(2c)``.
    """

    Q: float
    N: float
    B: float
    K: float
    R: float
    Q_std: float
    N_std: float
    B_std: float
    K_std: float
    R_std: float
    quality: FitQuality
    #: ``"gls"`` — weighted with the model's full AVAR covariance across τ (calibrated standard
    #: errors); ``"independent"`` — the fallback that treats the points as independent (for
    #: ADEV, TOTDEV, pooled segments): its standard errors are too small.
    weighting: str = "gls"

    def adev(self, taus: np.ndarray) -> np.ndarray:
        """ADEV of the fitted five-term model at ``taus`` (s)."""
        coef = np.array([self.Q, self.N, self.B, self.K, self.R]) ** 2
        return np.asarray(np.sqrt(_basis(np.asarray(taus, dtype=float)) @ coef))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        d = asdict(self)
        d["quality"] = self.quality.to_dict()
        return d


@dataclass(frozen=True)
class Readout:
    """Slope read-out (b); ``None`` where the curve shows no such slope region."""

    N: float | None
    B: float | None
    K: float | None
    Q: float | None
    R: float | None
    tau_B: float | None  # τ of the ADEV minimum, s

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return asdict(self)


@dataclass(frozen=True)
class FilterModelFit:
    """Filter-realisable model (c): white + GM terms + random walk (+ quantization)."""

    white: float
    gauss_markov: tuple[tuple[float, float], ...]  # (sigma U, tau_c s)
    random_walk: float
    quantization: float
    quality: FitQuality
    aic: float
    candidates: tuple[str, ...] = field(default=())

    def adev(self, taus: np.ndarray) -> np.ndarray:
        """ADEV of this model at ``taus`` (s)."""
        t = np.asarray(taus, dtype=float)
        return np.asarray(np.sqrt(_model_avar(t, self.quantization, self.white,
                                              self.random_walk, self.gauss_markov)))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary in the ``imunoise analyze`` schema."""
        return {
            "white": self.white,
            "gauss_markov": [{"sigma": s, "tau_c": t} for s, t in self.gauss_markov],
            "random_walk": self.random_walk,
            "quantization": self.quantization,
            "fit_quality": self.quality.to_dict(),
            "aic": self.aic,
            "candidates": list(self.candidates),
        }


# --------------------------------------------------------------------------------------------


def _basis(taus: np.ndarray) -> np.ndarray:
    """IEEE-952 AVAR basis for the squared coefficients [Q², N², B², K², R²], shape (n, 5)."""
    t = taus[:, None]
    return np.hstack([3.0 / t**2, 1.0 / t, np.full_like(t, 2.0 * _LN2 / math.pi), t / 3.0,
                      t**2 / 2.0])


def gm_avar(taus: np.ndarray, sigma: float, tau_c: float) -> np.ndarray:
    """AVAR of a first-order Gauss-Markov term (see
    :func:`imunoise.noise.models.gauss_markov_avar`)."""
    return np.asarray(gauss_markov_avar(sigma, tau_c, taus), dtype=float)


def _model_avar(taus: np.ndarray, Q: float, N: float, K: float,
                gms: tuple[tuple[float, float], ...]) -> np.ndarray:
    v = 3.0 * Q**2 / taus**2 + N**2 / taus + K**2 * taus / 3.0
    for s, tc in gms:
        v = v + gm_avar(taus, s, tc)
    return np.asarray(v)


def _channel(res: AllanResult, channel: int) -> tuple[np.ndarray, ...]:
    if not isinstance(res, AllanResult):
        raise InputError(f"res: expected an AllanResult, got {type(res).__name__}")
    if res.stat not in ("adev", "oadev", "totdev"):
        raise InputError(f"res: the noise-term fits need an Allan deviation (adev, oadev or "
                         f"totdev), got {res.stat}")
    if not 0 <= channel < res.n_channels:
        raise InputError(f"channel: {channel} is not in 0..{res.n_channels - 1}")
    dev = res.deviation[:, channel]
    lo = res.ci_low[:, channel]
    hi = res.ci_high[:, channel]
    edf = res.edf[:, channel]
    ok = np.isfinite(dev) & (dev > 0) & np.isfinite(lo) & np.isfinite(hi) & (edf > 0)
    if np.count_nonzero(ok) < 3:
        raise InputError("res: fewer than 3 usable (finite, non-zero) deviations to fit")
    return res.taus[ok], dev[ok], lo[ok], hi[ok], edf[ok]


def _quality(model_dev: np.ndarray, dev: np.ndarray, lo: np.ndarray,
             hi: np.ndarray) -> FitQuality:
    err = np.abs(np.log10(model_dev / dev))
    inside = (model_dev >= lo) & (model_dev <= hi)
    return FitQuality(float(np.max(err)), float(np.mean(inside)), int(dev.size))


#: Reweighting passes of the diagonal (start / fallback) fit (it converges in a handful).
_IRLS_ITERATIONS = 30
#: Most generalised-least-squares passes (covariance re-evaluated at the current model).
_GLS_ITERATIONS = 6
#: A squared coefficient this many standard errors below zero is removed as unsupported.
NEGATIVE_Z: float = 3.0
#: Eigenvalues of the AVAR covariance below this fraction of the largest are dropped.
_EIG_FLOOR = 1e-13


def _fit_points(res: AllanResult, channel: int) -> tuple[np.ndarray, ...]:
    """taus, avar, lo, hi, edf of the usable points and their averaging factors and terms."""
    taus, dev, lo, hi, edf = _channel(res, channel)
    d = res.deviation[:, channel]
    ok = (np.isfinite(d) & (d > 0) & np.isfinite(res.ci_low[:, channel])
          & np.isfinite(res.ci_high[:, channel]) & (res.edf[:, channel] > 0))
    return taus, dev**2, lo, hi, edf, res.m[ok], res.n_terms[ok]


def _nnls(basis: np.ndarray, avar: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Squared coefficients of the NNLS fit with per-point standard deviations ``s``."""
    a = basis / s[:, None]
    scale = np.linalg.norm(a, axis=0)
    scale[scale == 0] = 1.0
    x_scaled, _ = optimize.nnls(a / scale, avar / s)
    return np.asarray(x_scaled / scale)


def _diagonal_fit(basis: np.ndarray, avar: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  edf: np.ndarray) -> np.ndarray:
    """The independent-points fit: NNLS weighted by the χ² spread of the model's variance.

    First ``s = (hi² − lo²)/2``, then (iteratively reweighted) ``s = σ²_model(τ)·sqrt(2/edf)``:
    weights taken from the measured values would favour points that fall low and bias every
    coefficient down. The start of :func:`fit_five_term` and its fallback.
    """
    c2 = _nnls(basis, avar, np.maximum((hi**2 - lo**2) / 2.0, 1e-300))
    rel = np.sqrt(2.0 / edf)
    floor = 1e-12 * float(np.max(avar))
    for _ in range(_IRLS_ITERATIONS):
        prev = c2
        c2 = _nnls(basis, avar, np.maximum(rel * np.maximum(basis @ c2, floor), 1e-300))
        if np.allclose(c2, prev, rtol=1e-9, atol=0.0):
            break
    return c2


def _single_record(res: AllanResult, m: np.ndarray, n_terms: np.ndarray,
                   taus: np.ndarray) -> int | None:
    """Phase points of the one gap-free record behind an OADEV, or None (other statistics,
    pooled segments, or an AllanResult whose m, n_terms and taus do not describe one)."""
    if res.stat != "oadev" or m.size < 2:
        return None
    n_phase = n_terms + 2 * m
    if np.any(n_phase != n_phase[0]) or np.any(np.abs(taus * res.rate_hz - m) > 1e-6 * m):
        return None
    return int(n_phase[0])


def _whitener(cov: np.ndarray) -> np.ndarray:
    """W with Wᵀ W = cov⁻¹ on the well-determined subspace (eigen-decomposition)."""
    lam, vec = np.linalg.eigh(cov)
    keep = lam > _EIG_FLOOR * float(lam[-1])
    return np.asarray(vec[:, keep].T / np.sqrt(lam[keep])[:, None])


def _gls(basis: np.ndarray, avar: np.ndarray, white: np.ndarray,
         cols: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Unconstrained GLS on the columns ``cols``: squared coefficients (5,), covariance (5, 5)
    (NaN outside ``cols``)."""
    a = white @ basis[:, cols]
    b = white @ avar
    scale = np.linalg.norm(a, axis=0)
    scale[scale == 0] = 1.0
    x, *_ = np.linalg.lstsq(a / scale, b, rcond=None)
    c2 = np.zeros(5)
    c2[cols] = x / scale
    cov = np.full((5, 5), np.nan)
    cov[np.ix_(cols, cols)] = np.linalg.pinv((a / scale).T @ (a / scale)) / np.outer(scale, scale)
    return c2, cov


def _gls_fit(basis: np.ndarray, avar: np.ndarray, start: np.ndarray,
             covariance: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Iterated GLS: squared coefficients, their covariance on the kept terms and the full
    five-term covariance (for the bounds of removed terms)."""
    c2 = start
    model = basis @ np.clip(c2, 0.0, None)
    cov_c = full = np.full((5, 5), np.nan)
    for _ in range(_GLS_ITERATIONS):
        white = _whitener(covariance(np.clip(c2, 0.0, None)))
        cols = [0, 1, 2, 3, 4]
        c2, cov_c = _gls(basis, avar, white, cols)
        full = cov_c
        while len(cols) > 1:  # remove terms the data put significantly below zero
            z = {k: c2[k] / math.sqrt(max(cov_c[k, k], 1e-300)) for k in cols}
            worst = min(cols, key=lambda k: z[k])
            if z[worst] >= -NEGATIVE_Z:
                break
            cols.remove(worst)
            c2, cov_c = _gls(basis, avar, white, cols)
        new_model = basis @ np.clip(c2, 0.0, None)
        if np.allclose(new_model, model, rtol=1e-4, atol=0.0):
            break
        model = new_model
    return c2, cov_c, full


def fit_five_term(res: AllanResult, channel: int = 0) -> FiveTermFit:
    """IEEE-952 five-term generalised least squares on the Allan variance.

    Parameters
    ----------
    res : AllanResult
        An Allan deviation (``oadev`` recommended) with confidence intervals.
    channel : int
        Channel index.

    Returns
    -------
    FiveTermFit
        Q (U·s), N (U/√Hz), B (U), K (U/√s), R (U/s) and their standard errors.

    Notes
    -----
    The AVAR estimates at different τ are strongly correlated (an octave's differences share
    their data with the next one's) and far from equally precise. The squared coefficients
    ``c² = [Q², N², B², K², R²]`` are estimated by generalised least squares (Aitken; the
    GMWM of Guerrier et al. 2013, J. Am. Stat. Assoc. 108, 1021-1030, on the Haar wavelet
    variance AVAR/2) with the covariance matrix of the estimates that the current model implies
    (:class:`imunoise.noise.avar_covariance.OavarCovariance`: Isserlis' theorem on Greenhall's
    generalised autocovariances; its diagonal is Greenhall's EDF), re-evaluated until the model
    settles. The standard errors are the square roots of the diagonal of (Aᵀ Σ⁻¹ A)⁻¹, then by
    the delta method ``std(c) = std(c²)/(2c)``.

    The estimate is unconstrained (best linear unbiased): clipping the absent terms at zero,
    as a non-negative fit does, biases the others (an absent ramp R kept ≥ 0 takes the top
    of the curve from K: K came out 4-9 % low in a Monte Carlo). Only a term whose squared
    coefficient falls more than :data:`NEGATIVE_Z` standard errors below zero (the data
    exclude it, e.g. a curve the five-term model does not describe) is removed and the fit
    repeated. A squared coefficient < 0 is reported as 0, and a coefficient that is 0 or less
    than one standard error of its square gets the 1σ bound ``sqrt(c²₊ + std(c²)) − c₊`` as
    its standard error.

    Calibration (``tests/integration/test_fit_calibration.py``: white + flicker + random-walk
    noise, 2²⁰ samples at 100 Hz, N = 2e-3, B = 3e-4, K = 4e-5; a 200-seed run of the same):
    spread of (K̂ − K)/σ̂_K 0.999 (the former independent-points NNLS fit: 1.41-1.58, σ_K 1.4×
    too small), of N 0.99, of B 0.99; mean bias of K +0.0 ± 1.2 %, N +0.00 ± 0.01 %,
    B −1.7 ± 1.0 % (before: K −7.5 to −9 %, B +3 to +5 %, N −0.04 to −0.07 %). K² is unbiased;
    where K is poorly resolved, K = sqrt(K²) is not: at a relative std of K of 30 % (2¹⁹
    samples) K comes out 5.5 ± 2.5 % low (the square root's bias, −Var(K̂²)/(8K⁴)) and the
    spread of its normalised error is 1.19 (the delta method's std(c²)/(2c) is then only a
    first-order error).

    The full covariance needs one gap-free OADEV (``n_terms = n_phase − 2m`` at every
    point, as :func:`imunoise.stats.deviations.deviation` computes it). For ADEV, TOTDEV,
    pooled segments or hand-made results the points are treated as independent with the χ²
    spread ``sqrt(2/edf)·σ²_model(τ)`` (the standard errors are then too small: the points
    are correlated).
    """
    taus, avar, lo, hi, edf, m, n_terms = _fit_points(res, channel)
    basis = _basis(taus)
    start = _diagonal_fit(basis, avar, lo, hi, edf)
    n_phase = _single_record(res, m, n_terms, taus)
    if n_phase is not None:
        model_cov = OavarCovariance(m, n_phase, 1.0 / res.rate_hz)

        def covariance(c2: np.ndarray) -> np.ndarray:
            # + (1e-9 σ²)²: far below any estimate's spread; keeps a zero model invertible
            return np.asarray(model_cov(c2) + np.diag((1e-9 * avar) ** 2))

    else:
        rel = np.sqrt(2.0 / edf)
        floor = 1e-12 * float(np.max(avar))

        def covariance(c2: np.ndarray) -> np.ndarray:
            return np.diag((rel * np.maximum(basis @ c2, floor)) ** 2)

    c2, cov_c, full = _gls_fit(basis, avar, start, covariance)
    var_c2 = np.where(np.isfinite(np.diag(cov_c)), np.diag(cov_c), np.diag(full))
    var_c2 = np.clip(np.nan_to_num(var_c2, nan=0.0), 0.0, None)
    pos = np.clip(c2, 0.0, None)
    coef = np.sqrt(pos)
    sd_c2 = np.sqrt(var_c2)
    resolved = (pos > sd_c2) & (coef > 0)
    std = np.where(resolved, sd_c2 / (2.0 * np.where(coef > 0, coef, 1.0)),
                   np.sqrt(pos + sd_c2) - coef)
    model_dev = np.sqrt(np.maximum(basis @ pos, 1e-300))
    q = _quality(model_dev, np.sqrt(avar), lo, hi)
    Q, N, B, K, R = (float(v) for v in coef)
    sQ, sN, sB, sK, sR = (float(v) for v in std)
    return FiveTermFit(Q, N, B, K, R, sQ, sN, sB, sK, sR, q,
                       "gls" if n_phase is not None else "independent")


def _slopes(taus: np.ndarray, dev: np.ndarray) -> np.ndarray:
    lt, ld = np.log10(taus), np.log10(dev)
    return np.asarray(np.gradient(ld, lt)) if taus.size >= 2 else np.zeros_like(lt)


def _line_value(taus: np.ndarray, dev: np.ndarray, slope: float, at: float,
                tol: float = 0.2) -> float | None:
    """Value at τ = ``at`` of the line of the given log-log slope through the curve point whose
    local slope is closest to it (MATLAB / Kalibr read-out); None if no point is within tol."""
    sl = _slopes(taus, dev)
    i = int(np.argmin(np.abs(sl - slope)))
    if abs(sl[i] - slope) > tol:
        return None
    return float(dev[i] * (at / taus[i]) ** slope)


def readout(res: AllanResult, channel: int = 0, tolerance: float = 0.2) -> Readout:
    """The slope read-out (b) of an Allan deviation curve.

    N = value of the −½ line at τ = 1 s; K = value of the +½ line at τ = 3 s; B = minimum of the
    ADEV / 0.664; Q = value of the −1 line at τ = √3 s; R = value of the +1 line at τ = √2 s.
    Each line goes through the point whose local log-log slope is closest to the line's slope;
    if none is within ``tolerance`` the term is ``None`` (the curve does not show it).
    """
    taus, dev, _, _, _ = _channel(res, channel)
    i_min = int(np.argmin(dev))
    sl = _slopes(taus, dev)
    # a true floor: the minimum is not at an end of the curve and the slope changes sign there
    interior = 0 < i_min < dev.size - 1 or (abs(sl[i_min]) < tolerance)
    B = float(dev[i_min] / BI_FLOOR) if interior else None
    return Readout(
        N=_line_value(taus, dev, -0.5, 1.0, tolerance),
        B=B,
        K=_line_value(taus, dev, 0.5, 3.0, tolerance),
        Q=_line_value(taus, dev, -1.0, math.sqrt(3.0), tolerance),
        R=_line_value(taus, dev, 1.0, math.sqrt(2.0), tolerance),
        tau_B=float(taus[i_min]) if interior else None,
    )


# --------------------------------------------------------------------------------------------
# (c) the filter model


def model_avar_jacobian(taus: np.ndarray, p: np.ndarray, n_gm: int, use_rw: bool,
                        use_q: bool) -> tuple[np.ndarray, np.ndarray]:
    """The filter model's AVAR and its exact Jacobian in the log parameters of one structure.

    ``p`` = [ln N, (ln Q), (ln K), then ln σ, ln T_c per GM term]; the model AVAR is
    v = N²/τ + 3Q²/τ² + K²τ/3 + Σ 2σ² g(τ/T_c) (q T_c g with q = 2σ²/T_c, IEEE Std 952-1997
    C.1.6) with dv/d ln a = 2a ∂v/∂a and dv_gm/d ln T_c = −2σ² u g'(u), u = τ/T_c.

    Parameters
    ----------
    taus : numpy.ndarray
        Averaging times, s, shape (n,).
    p : numpy.ndarray
        Log parameters (ln of unit/√Hz, unit, unit/√s, unit, s), shape (1 + 2 n_gm + use_q +
        use_rw,).

    Returns
    -------
    (v, J) : AVAR, unit², shape (n,), and dv/dp, shape (n, p.size)
    """
    e = np.exp(p)
    cols = np.empty((taus.size, p.size))
    cols[:, 0] = 2.0 * e[0] ** 2 / taus
    k = 1
    if use_q:
        cols[:, k] = 6.0 * e[k] ** 2 / taus**2
        k += 1
    if use_rw:
        cols[:, k] = 2.0 * e[k] ** 2 * taus / 3.0
        k += 1
    v = 0.5 * cols[:, :k].sum(axis=1)
    for i in range(n_gm):
        s2, tc = e[k + 2 * i] ** 2, e[k + 2 * i + 1]
        u = taus / tc
        g, dg = gm_shape_and_slope(u)
        vg = 2.0 * s2 * g
        v = v + vg
        cols[:, k + 2 * i] = 2.0 * vg
        cols[:, k + 2 * i + 1] = -2.0 * s2 * u * dg
    return v, cols


def _fit_structure(taus: np.ndarray, dev: np.ndarray, w: np.ndarray, n_gm: int, use_rw: bool,
                   use_q: bool, start: FiveTermFit) -> tuple[np.ndarray, float] | None:
    """Least squares in log ADEV for one structure; returns (params, chi²) or None."""
    t_lo, t_hi = float(taus[0]), float(taus[-1])
    p0: list[float] = [math.log(max(start.N, dev[0] * math.sqrt(taus[0]) * 1e-3))]
    if use_q:
        p0.append(math.log(max(start.Q, dev[0] * taus[0] * 1e-3)))
    if use_rw:
        p0.append(math.log(max(start.K, dev[-1] / math.sqrt(taus[-1]) * 1e-2)))
    floor = float(np.min(dev))
    centres = np.exp(np.linspace(math.log(t_lo), math.log(t_hi), n_gm + 2)[1:-1])
    for tc in centres:
        p0 += [math.log(floor), math.log(tc / 1.89)]
    p0_arr = np.array(p0)
    lt = np.log(taus)
    ld = np.log(dev)

    last: list[Any] = [None, None]  # scipy asks for fun and jac at the same point

    def parts(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if last[0] is None or not np.array_equal(last[0], p):
            last[0], last[1] = p.copy(), model_avar_jacobian(taus, p, n_gm, use_rw, use_q)
        out: tuple[np.ndarray, np.ndarray] = last[1]
        return out

    def resid(p: np.ndarray) -> np.ndarray:
        v, _ = parts(p)
        return np.asarray((0.5 * np.log(np.maximum(v, 1e-300)) - ld) * w)

    def jac(p: np.ndarray) -> np.ndarray:
        v, cols = parts(p)
        return np.asarray(cols * (0.5 * w / np.maximum(v, 1e-300))[:, None])

    # amplitudes within ±13 decades of their start values (keeps exp() finite)
    lower = p0_arr - 30.0
    upper = p0_arr + 30.0
    k0 = 1 + int(use_q) + int(use_rw)
    for i in range(n_gm):  # keep correlation times within a decade of the data
        lower[k0 + 2 * i + 1] = math.log(t_lo / 10.0)
        upper[k0 + 2 * i + 1] = math.log(t_hi * 10.0)
    p0_arr = np.clip(p0_arr, lower + 1e-9, upper - 1e-9)
    try:
        sol = optimize.least_squares(resid, p0_arr, jac=jac, bounds=(lower, upper), method="trf",
                                     x_scale="jac", max_nfev=50 * (p0_arr.size + 1))
    except (ValueError, FloatingPointError):  # pragma: no cover - defensive
        return None
    del lt
    return sol.x, float(np.sum(sol.fun**2))


#: Confidence level of the intervals a filter model must stay inside.
ADMISSION_CONFIDENCE: float = 0.95
#: Fraction of the points that must lie inside those intervals.
ADMISSION_FRACTION: float = 0.95


def fit_filter_model(res: AllanResult, channel: int = 0, max_gm: int = 3) -> FilterModelFit:
    """Filter-realisable model (c): white + up to ``max_gm`` GM terms + random walk (+ Q).

    Every structure (0..max_gm GM terms, with/without random walk, with/without quantization) is
    fitted by least squares on log ADEV weighted by the measured log-interval width; the one
    with the smallest AIC (χ² + 2k) among the admissible ones is chosen (if none is, the
    smallest AIC overall). Admissible: the curve lies inside the 95 % chi-square intervals (from
    the measured EDF) at ≥ 95 % of the points. (The measured 68.3 % intervals would be the wrong
    test: even the true curve lies outside them at a third of the points.)

    Parameters
    ----------
    res : AllanResult
        An Allan deviation with confidence intervals.
    channel : int
        Channel index.
    max_gm : int
        Most GM terms to try (0..3).
    """
    if not 0 <= max_gm <= 3:
        raise InputError(f"max_gm: expected 0..3, got {max_gm}")
    taus, dev, lo, hi, edf = _channel(res, channel)
    half = np.maximum(0.5 * (np.log(hi) - np.log(lo)), 1e-6)
    w = 1.0 / half
    p_lo = 0.5 * (1.0 + ADMISSION_CONFIDENCE)
    lo95 = dev * np.sqrt(edf / stats.chi2.ppf(p_lo, edf))
    hi95 = dev * np.sqrt(edf / stats.chi2.ppf(1.0 - p_lo, edf))
    start = fit_five_term(res, channel)
    best: tuple[float, FilterModelFit] | None = None
    fallback: tuple[float, FilterModelFit] | None = None
    tried: list[str] = []
    for n_gm in range(max_gm + 1):
        for use_rw in (False, True):
            for use_q in (False, True):
                n_par = 1 + 2 * n_gm + int(use_rw) + int(use_q)
                if n_par >= taus.size:
                    continue
                out = _fit_structure(taus, dev, w, n_gm, use_rw, use_q, start)
                if out is None:
                    continue
                p, chi2 = out
                k = 0
                N = math.exp(p[k])
                k += 1
                Q = math.exp(p[k]) if use_q else 0.0
                k += int(use_q)
                K = math.exp(p[k]) if use_rw else 0.0
                k += int(use_rw)
                gms = tuple(sorted((math.exp(p[k + 2 * i]), math.exp(p[k + 2 * i + 1]))
                                   for i in range(n_gm)))
                model_dev = np.sqrt(_model_avar(taus, Q, N, K, gms))
                inside95 = float(np.mean((model_dev >= lo95) & (model_dev <= hi95)))
                q68 = _quality(model_dev, dev, lo, hi)
                qual = FitQuality(q68.max_log10_error, q68.fraction_inside_ci, q68.n_points,
                                  inside95)
                aic = chi2 + 2.0 * n_par
                label = f"wn+{n_gm}gm{'+rw' if use_rw else ''}{'+q' if use_q else ''}"
                tried.append(f"{label}: aic={aic:.2f}, inside68={qual.fraction_inside_ci:.2f}"
                             f", inside95={inside95:.2f}")
                cand = FilterModelFit(N, gms, K, Q, qual, aic)
                if inside95 >= ADMISSION_FRACTION and (best is None or aic < best[0]):
                    best = (aic, cand)
                if fallback is None or aic < fallback[0]:
                    fallback = (aic, cand)
    chosen = best if best is not None else fallback
    if chosen is None:  # pragma: no cover - the white-only structure always fits
        raise InputError("res: no model structure could be fitted")
    c = chosen[1]
    return FilterModelFit(c.white, c.gauss_markov, c.random_walk, c.quantization, c.quality,
                          c.aic, tuple(tried))
