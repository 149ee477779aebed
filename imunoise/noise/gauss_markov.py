"""First-order Gauss-Markov terms and the Gauss-Markov realisation of bias instability.

* :class:`GaussMarkov` — x' = −x/τ_c + w (Gelb 1974, ch. 3): stationary σ, τ_c;
* :func:`gauss_markov_avar` — its Allan variance
  ``(q T_c²/τ)[1 − (T_c/2τ)(3 − 4e^(−τ/T_c) + e^(−2τ/T_c))]`` with ``q = 2σ²/T_c``;
* :func:`bias_instability_gm` — bias instability (flicker, no finite state-space form, seed
  digest §1.2) as 1-3 GM terms whose ADEV sits on the IEEE floor 0.664·B.

Re-exported by :mod:`imunoise.noise.models`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from imunoise.errors import InputError
from imunoise.serialize import jsonable
from imunoise.validate import check_float, check_taus

__all__ = [
    "DEFAULT_BIAS_INSTABILITY_TAU", "FLICKER_FLOOR", "GM_PEAK_ADEV", "GM_PEAK_TAU",
    "GaussMarkov", "bias_instability_gm", "gauss_markov_avar", "gm_shape", "gm_shape_and_slope",
    "gm_shape_slope",
]

#: IEEE flat level of the bias-instability ADEV in units of B: sqrt(2 ln2 / π) ≈ 0.6643
#: (IEEE Std 952-1997, C.1.3).
FLICKER_FLOOR: float = math.sqrt(2.0 * math.log(2.0) / math.pi)

#: τ of a bias-instability floor assumed when neither the datasheet nor the caller gives one, s.
#: MEMS and tactical IMUs show the ADEV minimum at tens to a few hundred seconds; 100 s is the
#: usual round figure (a navigation-grade unit sits at ~1000 s: pass it explicitly).
DEFAULT_BIAS_INSTABILITY_TAU: float = 100.0


def _gm_g(u: np.ndarray) -> np.ndarray:
    """GM AVAR in units of q T_c as a function of u = τ/T_c (series below u = 1e-2)."""
    u = np.asarray(u, dtype=float)
    small = u < 1e-2
    series = u / 3.0 - u**2 / 4.0 + 7.0 * u**3 / 60.0 - u**4 / 24.0
    ul = np.where(small, 1.0, u)  # (the closed form is not evaluated where the series is used)
    closed = (1.0 - (3.0 - 4.0 * np.exp(-ul) + np.exp(-2.0 * ul)) / (2.0 * ul)) / ul
    return np.asarray(np.where(small, series, closed))


def gm_shape(u: np.ndarray) -> np.ndarray:
    """The GM AVAR shape g(u), u = τ/T_c, float64 array (AVAR = q T_c g(τ/T_c)), unvalidated:
    for inner loops (the fits) that have checked their τ once."""
    return _gm_g(u)


def gm_shape_slope(u: np.ndarray) -> np.ndarray:
    """dg/du of :func:`gm_shape`, float64 array like ``u`` (> 0; series below u = 1e-2)."""
    return gm_shape_and_slope(u)[1]


def gm_shape_and_slope(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """g(u) of :func:`gm_shape` and dg/du together (one pass, shared exponentials), for the
    fits' inner loop; float64 arrays like ``u`` (> 0)."""
    u = np.asarray(u, dtype=float)
    small = u < 1e-2
    if small.any():
        return _gm_g(u), _gm_dg_series_or_closed(u, small)
    e1 = np.exp(-u)
    e2 = e1 * e1
    inv = 1.0 / u
    a = 3.0 - 4.0 * e1 + e2
    g = (1.0 - 0.5 * a * inv) * inv
    dg = (-1.0 + a * inv - (2.0 * e1 - e2)) * inv * inv
    return g, dg


def _gm_dg_series_or_closed(u: np.ndarray, small: np.ndarray) -> np.ndarray:
    series = 1.0 / 3.0 - u / 2.0 + 7.0 * u**2 / 20.0 - u**3 / 6.0
    ul = np.where(small, 1.0, u)
    e1, e2 = np.exp(-ul), np.exp(-2.0 * ul)
    closed = (-1.0 / ul**2 + (3.0 - 4.0 * e1 + e2) / ul**3
              - (4.0 * e1 - 2.0 * e2) / (2.0 * ul**2))
    return np.asarray(np.where(small, series, closed))


def _gm_dg(u: float) -> float:
    """Derivative of :func:`_gm_g` in u (root = ADEV peak)."""
    e1, e2 = math.exp(-u), math.exp(-2.0 * u)
    return -1.0 / u**2 + (3.0 - 4.0 * e1 + e2) / u**3 - (4.0 * e1 - 2.0 * e2) / (2.0 * u**2)


def _bisect_root(f: Any, lo: float, hi: float) -> float:
    """Root of ``f`` in [lo, hi] (a sign change) by bisection to the last bit of a double.

    Plain Python, so that importing this module does not load ``scipy.optimize`` (~16 MB of
    resident memory in every ``imunoise navigate`` run); the tests compare it with
    ``scipy.optimize.brentq``.
    """
    f_lo = f(lo)
    while True:
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            return lo if abs(f_lo) <= abs(f(hi)) else hi
        f_mid = f(mid)
        if f_mid == 0.0:
            return mid
        if (f_mid < 0.0) == (f_lo < 0.0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid


#: τ of the GM ADEV peak in units of T_c (≈ 1.8926), solved from the GM AVAR formula.
GM_PEAK_TAU: float = _bisect_root(_gm_dg, 1.0, 3.0)
#: GM ADEV peak in units of sqrt(q T_c) (≈ 0.43654; = 0.61736 σ since q T_c = 2σ²).
GM_PEAK_ADEV: float = math.sqrt(float(_gm_g(np.array([GM_PEAK_TAU]))[0]))
@dataclass(frozen=True)
class GaussMarkov:
    """First-order Gauss-Markov term, form 2 of eq. 114: ``ẋ = −x/τ_c + w``.

    Parameters
    ----------
    sigma : float
        Stationary standard deviation of x, unit of the axis (rad/s or m/s²).
    tau_c : float
        Correlation time τ_c = 1/β (eq. 84), s, > 0.
    """

    sigma: float
    tau_c: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "sigma", check_float("GaussMarkov.sigma", self.sigma))
        object.__setattr__(
            self, "tau_c", check_float("GaussMarkov.tau_c", self.tau_c, positive=True)
        )

    @property
    def q(self) -> float:
        """Two-sided PSD of the driving white noise w, ``2σ²/τ_c`` (eq. 116), unit²/s."""
        return 2.0 * self.sigma**2 / self.tau_c

    def to_dict(self) -> dict[str, float]:
        """JSON-ready dictionary (SI)."""
        return {**jsonable(self), "q": self.q}


def gauss_markov_avar(sigma: float, tau_c: float, taus: Any) -> np.ndarray:
    """Allan variance of a first-order GM process (IEEE Std 952-1997 C.1.6 form), unit², (n,).

    ``AVAR = (q T²/τ)[1 − (T/2τ)(3 − 4e^(−τ/T) + e^(−2τ/T))]`` with ``q = 2σ²/T``; it tends to
    the random walk ``qτ/3`` for τ ≪ T and to white noise ``qT²/τ`` for τ ≫ T.

    Parameters
    ----------
    sigma : float
        Stationary standard deviation, unit of the axis.
    tau_c : float
        Correlation time, s.
    taus : array_like
        Averaging times, s, shape (n,).
    """
    t = check_taus(taus)
    q = 2.0 * sigma**2 / tau_c
    return np.asarray(q * tau_c * _gm_g(t / tau_c))


def bias_instability_gm(
    B: float,
    tau_floor: float | None = None,
    n_terms: int = 1,
    tau_range: tuple[float, float] | None = None,
    tolerance: float = 0.05,
) -> tuple[GaussMarkov, ...]:
    """Gauss-Markov approximation of a bias-instability (flicker) floor for a filter.

    Flicker noise ``S = B²/(2πf)`` (eq. 128, 141) has no finite state-space form. Its ADEV is
    the flat floor ``FLICKER_FLOOR·B = sqrt(2 ln2/π) B ≈ 0.664 B`` (IEEE Std 952-1997, C.1.3).

    * ``n_terms = 1`` (default): one GM whose ADEV peak (at τ = ``GM_PEAK_TAU``·T_c ≈ 1.89 T_c,
      value ``GM_PEAK_ADEV``·sqrt(q T_c) ≈ 0.4365 sqrt(q T_c) = 0.6174 σ, both solved from the GM
      AVAR formula) touches the floor at ``tau_floor``: ``T_c = tau_floor/GM_PEAK_TAU``,
      ``σ = FLICKER_FLOOR·B/(√2·GM_PEAK_ADEV) ≈ 1.076 B``. The curve lies below the floor
      elsewhere (falling as τ^(+½) and τ^(−½) away from the peak).
    * ``n_terms = 2..4``: GM terms with ADEV peaks log-spaced over ``tau_range`` (T_c = peak
      τ/GM_PEAK_TAU) and σ's solved by least squares in log ADEV on a 50-per-decade grid over
      the range. The summed ADEV stays within ±2.5 % of the floor over the range when the range
      spans at most one decade per additional term (e.g. 3 terms over 2 decades: ±1.4 %);
      ``tolerance`` is checked and an InputError asks for more terms or a narrower range.
      Default range: one decade per additional term, log-centred on ``tau_floor``.

    B is never turned into a random-walk σ: a random walk has ADEV rising as τ^(+½) without
    bound, a flicker floor is flat, and using B as K is a classic error.

    Parameters
    ----------
    B : float
        Bias-instability coefficient, unit of the axis (rad/s or m/s²), >= 0.
    tau_floor : float, optional
        τ at which the ADEV floor sits (the datasheet's or the Allan plot's minimum), s;
        default :data:`DEFAULT_BIAS_INSTABILITY_TAU` (100 s).
    n_terms : int
        Number of GM terms, 1 to 4.
    tau_range : (float, float), optional
        (τ_min, τ_max) of the flat floor to reproduce, s; only with ``n_terms > 1``.
    tolerance : float
        Largest accepted relative ADEV error over ``tau_range`` (``n_terms > 1``).

    Returns
    -------
    tuple of GaussMarkov
        Empty when B == 0.
    """
    B = check_float("B", B)
    tolerance = check_float("tolerance", tolerance, positive=True)
    tf = DEFAULT_BIAS_INSTABILITY_TAU if tau_floor is None else tau_floor
    tf = check_float("tau_floor", tf, positive=True)
    if isinstance(n_terms, bool) or not isinstance(n_terms, int) or not 1 <= n_terms <= 4:
        raise InputError(f"n_terms: expected an integer 1..4, got {n_terms!r}")
    if B == 0.0:
        return ()
    floor = FLICKER_FLOOR * B
    if n_terms == 1:
        if tau_range is not None:
            raise InputError("tau_range: only meaningful with n_terms > 1 (use tau_floor)")
        sigma = floor / (math.sqrt(2.0) * GM_PEAK_ADEV)
        return (GaussMarkov(sigma, tf / GM_PEAK_TAU),)
    if tau_range is None:
        half = 10.0 ** ((n_terms - 1) / 2.0)
        lo, hi = tf / half, tf * half
    else:
        try:
            lo, hi = (float(v) for v in tau_range)
        except (TypeError, ValueError):
            raise InputError(f"tau_range: expected (tau_min, tau_max), got {tau_range!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
            raise InputError(f"tau_range: need 0 < tau_min < tau_max, got {tau_range!r}")
    peaks = np.geomspace(lo, hi, n_terms)
    tcs = peaks / GM_PEAK_TAU
    grid = np.geomspace(lo, hi, max(int(50 * math.log10(hi / lo)) + 1, 10))
    # AVAR of each GM per unit σ²: 2 g(τ/T_c) (q T_c = 2σ²), in units of the floor².
    H = np.stack([2.0 * _gm_g(grid / tc) for tc in tcs], axis=1) / floor**2

    def resid(x: np.ndarray) -> np.ndarray:
        r: np.ndarray = 0.5 * np.log(H @ np.exp(x))
        return r

    x0 = np.full(n_terms, math.log(floor**2 / (2.0 * GM_PEAK_ADEV**2 * n_terms)))
    from scipy.optimize import least_squares  # lazily: see _bisect_root

    sol = least_squares(resid, x0, xtol=1e-12, ftol=1e-12)
    err = float(np.max(np.abs(np.exp(resid(sol.x)) - 1.0)))
    if err > tolerance:
        raise InputError(
            f"tau_range: {n_terms} GM terms reproduce the flat floor over [{lo:g}, {hi:g}] s "
            f"only within {100 * err:.1f} % (> tolerance {100 * tolerance:.1f} %); use more "
            "terms or a narrower range"
        )
    return tuple(GaussMarkov(float(np.exp(xi / 2.0)), float(tc)) for xi, tc in zip(
        sol.x, tcs, strict=True))
