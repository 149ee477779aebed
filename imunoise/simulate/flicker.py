"""Private engines of :mod:`imunoise.simulate.noise`: the flicker (1/f) engine and the streams.

The flicker engine (Kasdin–Walter filter, its exact AVAR, exact in-memory and bounded-memory
streaming convolution) is documented below; the end of the module holds the streaming
recursions of the other terms (white, averaged random walk, averaged Gauss-Markov with its exact
discretization :func:`gauss_markov_discrete`) and the compiled quantizer loop, all documented
in :mod:`imunoise.simulate.noise`.

Discrete model (Kasdin 1995, Proc. IEEE 83(5), the fractional-difference filter): white
innovations ``w_n`` of variance ``σ_w²`` through the filter ``H(z) = (1 − z⁻¹)^(−α/2)`` with
impulse response ``h_0 = 1``, ``h_k = h_(k−1) (k − 1 + α/2)/k``; here α = 1, so
``h_k = h_(k−1)(k − ½)/k = Γ(k + ½)/(√π k!) ≈ 1/√(πk)``. The sequence starts with no history:
``x_n = Σ_(k=0)^n h_k w_(n−k)``.

Innovation variance
-------------------
The two-sided PSD of ``x`` (sample interval τ_s, |f| ≤ 1/(2τ_s)) is
``S_x(f) = σ_w² τ_s / |1 − e^(−i2πfτ_s)| = σ_w² τ_s / (2 sin(π f τ_s))``, which tends to
``σ_w²/(2πf)`` for f τ_s ≪ 1. The project's two-sided bias-instability PSD is ``B²/(2πf)``
(IEEE Std 952-1997 C.1; the one-sided h₋₁ = B²/π), hence **σ_w² = B²**, independent of the sample
rate. The tests check it with a Welch estimate.

Exact Allan variance of the discrete sequence (:func:`flicker_avar_ratio`)
-------------------------------------------------------------------------
With the Allan transfer function of the m-sample average difference,
``|G|² = 4 sin⁴(πfmτ_s)/(m² sin²(πfτ_s))`` and u = πfτ_s,
``AVAR(m) = 2 ∫₀^(1/2τ_s) S_x |G|²/2 df = (2B²/(π m²)) I(m)``,
``I(m) = ∫₀^(π/2) sin⁴(mu)/sin³(u) du``. The integrand is a trigonometric polynomial:
``sin²(mu)/sin u = Σ_(k=1)^m sin((2k−1)u)`` and ``(sin mu/sin u)² = Σ_(|j|<m)(m−|j|) cos 2ju``,
and ``∫₀^(π/2) sin(pu) du = 1/p`` for odd p. With the odd harmonic sums
``f(n) = Σ_(i=1)^n 1/(2i−1) = (ψ(n + ½) − ψ(½))/2`` this gives
``I(m) = Σ_(i=1)^(2m−1) w_i f(i)``, ``w_i = 3i − 2m`` (i ≤ m), ``2m − i`` (i ≥ m), and by
summation by parts (``A(n) = Σ f(i) = (n + ½) f(n) − n/2``,
``C(n) = Σ i f(i) = (n(n+1)/2 + 1/8) f(n) − n²/8``) the closed form
``I(m) = 4C(m) − 4m A(m) + 2m A(2m−1) − C(2m−1)``. I(1) = 1 (AVAR = 2B²/π, the m = 1 value
also given by Σ of the squared coefficients of (1 − z⁻¹)^(1/2), = 4/π), I(2) = 16/5, and
I(m)/m² → ln 2, so AVAR → (2 ln2/π) B², the IEEE floor.

Streaming convolution with bounded memory (:class:`FlickerStream`)
-------------------------------------------------------------------
Output segment b (M = :data:`SEGMENT` samples) is ``near + far``:

* near: lags 0 … M−1, exact, by overlap-save FFT convolution of the last 2M inputs with
  h_0 … h_(M−1) (FFT length 2M, the M wanted outputs have no circular wrap);
* far: lags ≥ M by a sum of exponentials (SOE). ``h_k`` is a Hausdorff moment sequence:
  ``h_k = (1/π)∫₀¹ t^(k−½)(1−t)^(−½) dt``; with t = e^(−s), s = eˣ,
  ``h_k = (1/π)∫ e^(−ks) g(s) s dx``, ``g(s) = e^(−s/2)(1 − e^(−s))^(−½)``. The trapezoidal rule
  in x (step 0.5, exponentially convergent) gives poles ``a_j = e^(−s_j)`` and weights
  ``c_j = (0.5/π) s_j g(s_j)``; nodes with s_j > 36/M (whose e^(−s_j M) < 3e-16) are dropped and
  those below e^(−36) are lumped into one pole matching their mass and first moment. Then
  ``far_n = Σ_j c_j a_j^M z_j[n − M]`` with the first-order recursions
  ``z_j[n] = a_j z_j[n−1] + w_n`` (run as z += w − (1 − a_j) z, (1 − a_j) from expm1).

Accuracy: the SOE kernel has relative error |δ_k|/h_k ≤ :data:`SOE_RELATIVE_ERROR` for every
lag M ≤ k ≤ 10¹³ (checked on a dense grid by the tests), so the far-field error
``Σ_(k≥M) δ_k w_(n−k)`` has an rms ≤ SOE_RELATIVE_ERROR × rms of the output. Memory: 2M inputs,
one output segment and 63 recursion states per channel, whatever the length of the run;
time: linear (one FFT pair per segment and 63 recursions per sample).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numba import njit
from scipy import fft as sfft
from scipy.signal import lfilter
from scipy.special import digamma

from imunoise.noise.gauss_markov import GaussMarkov
from imunoise.serialize import jsonable
from imunoise.validate import check_float

__all__ = [
    "SEGMENT", "SOE_RELATIVE_ERROR", "FlickerStream", "FlickerTerm", "GaussMarkovStep",
    "GaussMarkovStream", "RandomWalkStream", "WhiteStream", "flicker_avar_ratio", "flicker_fft",
    "gauss_markov_discrete", "kasdin_kernel", "kernel_asymptotic", "quantize", "soe_kernel",
]

#: Output segment of the streaming engine, samples (also the exact near-field lag range).
SEGMENT: int = 8192
#: Bound on the relative error of the SOE kernel, |δ_k| / h_k, for SEGMENT <= k <= 1e13
#: (the measured maximum is 1.2e-8; the tests recompute it).
SOE_RELATIVE_ERROR: float = 2e-8
_SOE_STEP = 0.5
_SOE_LOW = -36.0
_SOE_HIGH_ARG = 36.0


def kasdin_kernel(n: int) -> np.ndarray:
    """Kasdin–Walter impulse response h_0 … h_(n−1) for α = 1, shape (n,).

    ``h_0 = 1``, ``h_k = h_(k−1)(k − ½)/k`` (a running product: relative error ~√k·1e-16).
    """
    k = np.arange(1, n, dtype=np.float64)
    h = np.empty(n)
    if n:
        h[0] = 1.0
        h[1:] = np.cumprod((k - 0.5) / k)
    return h


def kernel_asymptotic(k: np.ndarray) -> np.ndarray:
    """h_k = Γ(k + ½)/(√π Γ(k + 1)) for k ≥ 100 by its asymptotic series (error < 3e-16).

    ``Γ(k+½)/Γ(k+1) = k^(−½)(1 − 1/(8k) + 1/(128k²) + 5/(1024k³) − 21/(32768k⁴)
    − 399/(262144k⁵) + …)``; the first omitted term is 869/(4194304 k⁶) (2e-16 at k = 100).
    """
    x = 1.0 / np.asarray(k, dtype=np.float64)
    s = 1.0 + x * (-1.0 / 8.0 + x * (1.0 / 128.0 + x * (5.0 / 1024.0 + x * (
        -21.0 / 32768.0 - x * 399.0 / 262144.0))))
    out: np.ndarray = s * np.sqrt(x / math.pi)
    return out


@lru_cache(maxsize=8)
def _soe(segment: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Poles s_j, weights c_j and (1 − a_j) of the SOE for lags >= ``segment``."""
    x_high = math.log(_SOE_HIGH_ARG / segment)
    xs = x_high - _SOE_STEP * np.arange(int((x_high - _SOE_LOW + 60.0) / _SOE_STEP) + 1)
    xs = xs[::-1]
    s = np.exp(xs)
    c = _SOE_STEP / math.pi * s * np.exp(-0.5 * s) / np.sqrt(-np.expm1(-s))
    low = xs < _SOE_LOW
    mass = float(np.sum(c[low]))
    s_lump = float(np.sum(c[low] * s[low])) / mass
    s_all = np.concatenate(([s_lump], s[~low]))
    c_all = np.concatenate(([mass], c[~low]))
    d = -np.expm1(-s_all)
    for a in (s_all, c_all, d):
        a.flags.writeable = False
    return s_all, c_all, d


def soe_kernel(k: np.ndarray, segment: int = SEGMENT) -> np.ndarray:
    """The SOE approximation Σ_j c_j e^(−s_j k) of h_k (for the accuracy tests), shape of k."""
    s, c, _ = _soe(segment)
    kk = np.asarray(k, dtype=np.float64)
    out: np.ndarray = np.exp(-np.multiply.outer(kk, s)) @ c
    return out


@lru_cache(maxsize=8)
def _near_kernel_fft(segment: int) -> np.ndarray:
    spec: np.ndarray = sfft.rfft(kasdin_kernel(segment), 2 * segment)
    spec.flags.writeable = False
    return spec


@njit(cache=True, fastmath={"reassoc"})
def _far_field(w: np.ndarray, d: np.ndarray, ceff: np.ndarray, z: np.ndarray,
               out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Run z_j ← a_j z_j + w_i (a_j = 1 − d_j) over w and write out_i = Σ_j ceff_j z_j."""
    p = d.shape[0]
    for i in range(w.shape[0]):
        wi = w[i]
        acc = 0.0
        for j in range(p):
            zj = z[j] + (wi - d[j] * z[j])
            z[j] = zj
            acc += ceff[j] * zj
        out[i] = acc


def flicker_fft(z: np.ndarray) -> np.ndarray:
    """Exact Kasdin–Walter filtering of a whole innovation sequence z (n,), in memory.

    Linear convolution with h_0 … h_(n−1) by a zero-padded FFT of length >= 2n − 1 (no circular
    wrap); memory O(n).
    """
    n = z.shape[0]
    if n == 0:
        return np.zeros(0)
    nfft = sfft.next_fast_len(2 * n - 1, real=True)
    spec = sfft.rfft(z, nfft) * sfft.rfft(kasdin_kernel(n), nfft)
    out: np.ndarray = sfft.irfft(spec, nfft)[:n]
    return out


class FlickerStream:
    """Streaming Kasdin–Walter filter with bounded memory (see the module docstring).

    Parameters
    ----------
    source : callable
        ``source(m)`` returns the next m unit-variance innovations, float64 (m,).
    scale : float
        Factor applied to the output (the innovation standard deviation B), unit.
    segment : int
        Segment length M, samples (>= 64).
    """

    def __init__(self, source: Callable[[int], np.ndarray], scale: float,
                 segment: int = SEGMENT) -> None:
        self._source = source
        self._scale = float(scale)
        self._m = int(segment)
        s, c, d = _soe(self._m)
        self._d = d
        self._ceff = c * np.exp(-s * self._m)
        self._z = np.zeros(s.size)
        self._window = np.zeros(2 * self._m)  # [previous inputs | current inputs]
        self._out = np.zeros(self._m)
        self._far = np.zeros(self._m)
        self._pos = self._m  # output segment exhausted

    @property
    def state_nbytes(self) -> int:
        """Bytes held by the state (constant: does not grow with the samples produced)."""
        return sum(a.nbytes for a in (self._z, self._window, self._out, self._far, self._d,
                                      self._ceff))

    def _next_segment(self) -> None:
        m = self._m
        w = self._window
        w[:m] = w[m:]
        w[m:] = self._source(m)
        near = sfft.irfft(sfft.rfft(w) * _near_kernel_fft(m), 2 * m)[m:]
        _far_field(w[:m], self._d, self._ceff, self._z, self._far)
        np.add(near, self._far, out=self._out)
        self._out *= self._scale
        self._pos = 0

    def take(self, n: int) -> np.ndarray:
        """The next n output samples, float64 (n,)."""
        out = np.empty(n)
        done = 0
        while done < n:
            if self._pos >= self._m:
                self._next_segment()
            k = min(n - done, self._m - self._pos)
            out[done:done + k] = self._out[self._pos:self._pos + k]
            self._pos += k
            done += k
        return out


def flicker_avar_ratio(m: np.ndarray) -> np.ndarray:
    """Exact AVAR of the unit (B = 1) Kasdin–Walter sequence at m samples, shape of m.

    ``(2/(π m²)) I(m)`` with the closed form of I(m) in the module docstring (digamma based,
    relative error ~1e-15 · ln m).
    """
    mm = np.asarray(m, dtype=np.float64)

    def f(n: np.ndarray) -> np.ndarray:
        r: np.ndarray = 0.5 * (digamma(n + 0.5) - digamma(0.5))
        return r

    def a_sum(n: np.ndarray) -> np.ndarray:
        r: np.ndarray = (n + 0.5) * f(n) - 0.5 * n
        return r

    def c_sum(n: np.ndarray) -> np.ndarray:
        r: np.ndarray = (0.5 * n * (n + 1.0) + 0.125) * f(n) - 0.125 * n**2
        return r

    n2 = 2.0 * mm - 1.0
    i_m = 4.0 * c_sum(mm) - 4.0 * mm * a_sum(mm) + 2.0 * mm * a_sum(n2) - c_sum(n2)
    out: np.ndarray = 2.0 * i_m / (math.pi * mm**2)
    return out


# --------------------------------------------- streaming recursions of the other terms

class WhiteStream:
    """i.i.d. N(0, sigma²) samples (sigma = N·√rate_hz, unit); ``next(m)`` gives (m,)."""

    def __init__(self, sigma: float, rng: np.random.Generator) -> None:
        self.sigma, self.rng = sigma, rng

    def next(self, m: int) -> np.ndarray:
        out: np.ndarray = self.sigma * self.rng.standard_normal(m)
        return out


class FlickerTerm:
    """Flicker of coefficient B (unit) from its own generator via :class:`FlickerStream`."""

    def __init__(self, coefficient: float, rng: np.random.Generator) -> None:
        self.stream = FlickerStream(rng.standard_normal, coefficient)

    def next(self, m: int) -> np.ndarray:
        return self.stream.take(m)


class RandomWalkStream:
    """Averaged Wiener process of intensity K² (unit/√s), sample interval tau_s (s), b_0 = 0.

    Per sample two normals z: Δ = K√τ_s z₁, ā = K√τ_s (z₁/2 + z₂/√12) (the Cholesky factor of
    [[1, ½], [½, ⅓]] K²τ_s); output b_k + ā_k, then b_(k+1) = b_k + Δ_k.
    """

    def __init__(self, coefficient: float, tau_s: float, rng: np.random.Generator) -> None:
        self.scale = coefficient * math.sqrt(tau_s)
        self.rng = rng
        self.b = 0.0

    def next(self, m: int) -> np.ndarray:
        z = self.rng.standard_normal((m, 2))
        inc = self.scale * z[:, 0]
        avg = self.scale * (0.5 * z[:, 0] + z[:, 1] / math.sqrt(12.0))
        b = np.cumsum(np.concatenate(([self.b], inc)))
        self.b = float(b[-1])
        out: np.ndarray = b[:-1] + avg
        return out


@dataclass(frozen=True)
class GaussMarkovStep:
    """Exact discretization of an averaged first-order GM over one sample interval.

    With u = τ_s/τ_c, φ = e^(−u): ``x_(k+1) = φ x_k + e_k``, ``ā_k = gain·x_k + v_k`` with
    ``gain = (1 − φ)/u`` and (e_k, v_k) zero-mean Gaussian, independent of x_k, of covariance
    ``cov`` (unit²): ``Var e = σ²(1 − e^(−2u))``, ``Cov(e, v) = σ²(1 − φ)²/u``,
    ``Var v = (2σ²/u²)[u − 2(1 − φ) + (1 − e^(−2u))/2]``. Derivation (form 2, eq. 114,
    q = 2σ²/τ_c): ``e = ∫₀^τs e^(−(τs−s)/τc) w ds``, ``v = (1/τ_s)∫₀^τs w(s)(1 − e^(−(τs−s)/τc))τ_c
    ds``; Itô isometry gives the three integrals. The stationary variance of ā_k is
    ``gain²σ² + Var v = 2σ²(u − 1 + e^(−u))/u²`` and its lag-1 autocovariance is
    ``σ²(1 − φ)²/u²`` (both the continuous-time averages of the GM process).

    Attributes
    ----------
    phi : float
        State transition e^(−τ_s/τ_c).
    gain : float
        Weight of x_k in the interval average, (1 − φ)/u.
    cov : numpy.ndarray
        Covariance of (e_k, v_k), unit², (2, 2), read-only.
    """

    phi: float
    gain: float
    cov: np.ndarray

    @property
    def average_variance(self) -> float:
        """Stationary variance of the interval average ā_k, unit²."""
        return float(self.gain**2 * (self.cov[0, 0] / (1.0 - self.phi**2)) + self.cov[1, 1])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        d: dict[str, Any] = jsonable(self)
        return d


def gauss_markov_discrete(sigma: float, tau_c: float, rate_hz: float) -> GaussMarkovStep:
    """Exact (state, interval-average) discretization of a GM term (see GaussMarkovStep).

    Parameters
    ----------
    sigma : float
        Stationary standard deviation, unit (rad/s or m/s²), >= 0.
    tau_c : float
        Correlation time, s, > 0.
    rate_hz : float
        Sample rate, Hz, > 0.
    """
    s2 = check_float("sigma", sigma) ** 2
    rate = check_float("rate_hz", rate_hz, positive=True)
    u = 1.0 / (rate * check_float("tau_c", tau_c, positive=True))
    em, e2 = -math.expm1(-u), -math.expm1(-2.0 * u)
    if u < 0.5:  # u − 2(1 − e^−u) + (1 − e^−2u)/2 = Σ_{n≥3} (−1)^n (2 − 2^(n−1)) u^n / n!
        g = math.fsum((-1) ** n * (2.0 - 2.0 ** (n - 1)) * u**n / math.factorial(n)
                      for n in range(3, 26))
    else:
        g = u - 2.0 * em + 0.5 * e2
    cross = s2 * em**2 / u
    cov = np.array([[s2 * e2, cross], [cross, 2.0 * s2 * g / u**2]])
    cov.flags.writeable = False
    return GaussMarkovStep(phi=math.exp(-u), gain=em / u, cov=cov)


class GaussMarkovStream:
    """Averaged GM term (:func:`gauss_markov_discrete`), stationary start x_0 ~ N(0, σ²)."""

    def __init__(self, gm: GaussMarkov, tau_s: float, rng: np.random.Generator) -> None:
        step = gauss_markov_discrete(gm.sigma, gm.tau_c, 1.0 / tau_s)
        c = step.cov
        self.phi, self.gain = step.phi, step.gain
        self.l11 = math.sqrt(c[0, 0])
        self.l21 = c[0, 1] / self.l11
        self.l22 = math.sqrt(max(c[1, 1] - self.l21**2, 0.0))
        self.rng = rng
        self.x = gm.sigma * float(rng.standard_normal())  # stationary start

    def next(self, m: int) -> np.ndarray:
        z = self.rng.standard_normal((m, 2))
        nxt = lfilter([1.0], [1.0, -self.phi], self.l11 * z[:, 0], zi=[self.phi * self.x])[0]
        xs = np.concatenate(([self.x], nxt[:-1]))
        self.x = float(nxt[-1])
        out: np.ndarray = self.gain * xs + (self.l21 * z[:, 0] + self.l22 * z[:, 1])
        return out


@njit(cache=True)
def quantize(x: np.ndarray, tau_s: float, step: np.ndarray, resid: np.ndarray,
              out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Quantize rates x (n, k) in place into out: count·S/τ_s, residual (quanta) carried."""
    n, k = x.shape
    for j in range(k):
        s = step[j]
        if s == 0.0:
            for i in range(n):
                out[i, j] = x[i, j]
            continue
        per = tau_s / s
        back = s / tau_s
        r = resid[j]
        for i in range(n):
            acc = r + x[i, j] * per
            c = np.floor(acc)
            r = acc - c
            if r >= 1.0:
                c += 1.0
                r -= 1.0
            out[i, j] = c * back
        resid[j] = r
