"""IMU noise with known parameters: per-term generators, a real quantizer, a streaming generator.

Conventions
-----------
* A sample k of a rate sensor is the **average** of the continuous signal over its interval
  [k τ_s, (k+1) τ_s), τ_s = 1/rate_hz (rate data, NIST SP1065 §1). Every term is generated in this
  averaged form exactly where a closed form exists (white, random walk, Gauss-Markov, ramp), so
  the Allan variance of the samples equals the :class:`~imunoise.noise.models.AxisNoise` table
  exactly
  at τ = m τ_s. Flicker is the discrete Kasdin–Walter sequence (no closed averaged form); its
  exact AVAR is :func:`flicker_avar` (→ the IEEE floor (2 ln2/π)B² as m grows).
* Units and parameters are those of :class:`~imunoise.noise.models.AxisNoise` (rad/s for a gyro,
  m/s² for an accelerometer); PSDs are two-sided (:mod:`imunoise.noise.models`).
* Randomness only through an explicit :class:`numpy.random.Generator`; a zero coefficient gives
  zeros and draws nothing.

Terms (1-D output, shape (n,))
------------------------------
* :func:`white` — σ = N·√rate_hz (σ² = N²/Δt for the two-sided PSD N², IEEE Std 952-1997 C.1).
* :func:`flicker` — true 1/f noise (Kasdin 1995, fractional-difference filter, α = 1) with
  innovation variance B² (derivation in :mod:`imunoise.simulate.flicker`); exact zero-padded
  FFT convolution in memory. :class:`NoiseGenerator` streams it with bounded memory.
* :func:`random_walk` — averaged Wiener process of intensity K² starting at 0: per interval the
  end-point increment Δ and the interval average ā of b(t) − b(t_k) are jointly Gaussian with
  Var Δ = K²τ_s, Var ā = K²τ_s/3, Cov = K²τ_s/2; y_k = b_k + ā_k, b_(k+1) = b_k + Δ_k.
* :func:`gauss_markov` — averaged first-order GM (form 2, eq. 114), stationary start
  x_0 ~ N(0, σ²); exact discretization of (state, interval average), see
  :func:`gauss_markov_discrete`.
* :func:`ramp` — R (t0 + (k + ½) τ_s), the interval average of R t.
* :func:`turn_on_bias` — one N(0, σ²) draw per axis.

Quantization is not additive noise here: :class:`Quantizer` quantizes the total signal (truth +
noise) like the sensor's angle/velocity accumulator, and :func:`round_to_lsb` models the output
register resolution.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from imunoise.errors import InputError
from imunoise.noise.gauss_markov import GaussMarkov
from imunoise.noise.models import AxisNoise
from imunoise.simulate import flicker as _flicker
from imunoise.simulate.flicker import GaussMarkovStep, gauss_markov_discrete
from imunoise.validate import check_float, check_taus

__all__ = [
    "BIAS_INSTABILITY_MODES", "GaussMarkovStep", "NoiseGenerator", "Quantizer", "flicker",
    "flicker_avar", "gauss_markov", "gauss_markov_discrete", "ramp", "random_walk",
    "round_to_lsb", "turn_on_bias", "white",
]

#: How :class:`NoiseGenerator` realises the bias instability B.
BIAS_INSTABILITY_MODES: tuple[str, ...] = ("auto", "flicker", "model")


# ------------------------------------------------------------------------------ validation

def _count(name: str, n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer):
        raise InputError(f"{name}: expected an integer number of samples, got {n!r}")
    if n < 0:
        raise InputError(f"{name}: must be >= 0, got {n}")
    return int(n)


def _rate(rate_hz: Any) -> float:
    return check_float("rate_hz", rate_hz, positive=True)


def _gen(rng: Any) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    return rng


def _real(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise InputError(f"{name}: expected a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{name}: must be finite, got {v!r}")
    return v


def _nonneg_array(name: str, value: Any) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected real numbers, got {value!r}") from None
    if not np.all(np.isfinite(a)) or np.any(a < 0.0):
        raise InputError(f"{name}: must be finite and >= 0, got {value!r}")
    return a


# ------------------------------------------------------------------------ per-term functions

def white(n: int, rate_hz: float, density: float, rng: np.random.Generator) -> np.ndarray:
    """Averaged white noise of density N: i.i.d. N(0, N²·rate_hz) samples, unit, (n,).

    Parameters
    ----------
    n : int
        Number of samples, >= 0.
    rate_hz : float
        Sample rate, Hz.
    density : float
        N, unit/√Hz (two-sided PSD N²; ARW rad/s/√Hz, VRW m/s²/√Hz).
    rng : numpy.random.Generator
        Random source.
    """
    n, rate, nd = _count("n", n), _rate(rate_hz), check_float("density", density)
    if nd == 0.0:
        return np.zeros(n)
    return _flicker.WhiteStream(nd * math.sqrt(rate), _gen(rng)).next(n)


def flicker(n: int, rate_hz: float, coefficient: float, rng: np.random.Generator) -> np.ndarray:
    """True flicker (1/f, bias instability) noise of coefficient B, in memory, unit, (n,).

    Kasdin–Walter sequence: n unit innovations (``rng.standard_normal(n)``) scaled by B
    (innovation variance B², so that the two-sided PSD tends to B²/(2πf) and the AVAR to the
    floor (2 ln2/π)B²; exact AVAR: :func:`flicker_avar`), filtered by h_0 = 1,
    h_k = h_(k−1)(k − ½)/k with an exact zero-padded FFT linear convolution (memory O(n); use
    :class:`NoiseGenerator` for long runs). The sequence has no history before sample 0.

    Parameters
    ----------
    n : int
        Number of samples, >= 0.
    rate_hz : float
        Sample rate, Hz (validated; the discrete sequence does not depend on it).
    coefficient : float
        B, unit (rad/s or m/s²).
    rng : numpy.random.Generator
        Random source.
    """
    n, _ = _count("n", n), _rate(rate_hz)
    b = check_float("coefficient", coefficient)
    if b == 0.0:
        return np.zeros(n)
    out: np.ndarray = b * _flicker.flicker_fft(_gen(rng).standard_normal(n))
    return out


def flicker_avar(taus: Any, rate_hz: float, coefficient: float) -> np.ndarray:
    """Exact AVAR of the Kasdin–Walter flicker sequence at τ = m/rate_hz, unit², (n,).

    ``AVAR(m) = (2B²/(π m²)) ∫₀^(π/2) sin⁴(mu)/sin³(u) du``: the discrete PSD
    B²τ_s/(2 sin(πfτ_s)) integrated against the Allan transfer function
    4 sin⁴(πfmτ_s)/(m² sin²(πfτ_s)), in closed form (module docstring of
    :mod:`imunoise.simulate.flicker`); the stationary limit (the effect of the empty history is
    O(m/N) in an N-sample record). It exceeds the floor (2 ln2/π)B² by 44.3 % at m = 1, 15.4 %
    at m = 2, 5.0 % at m = 4, 1.05 % at m = 10 and 0.017 % at m = 100.

    Parameters
    ----------
    taus : array_like
        Averaging times, s, (n,); whole multiples of 1/rate_hz.
    rate_hz : float
        Sample rate, Hz.
    coefficient : float
        B, unit.
    """
    rate = _rate(rate_hz)
    b = check_float("coefficient", coefficient)
    t = check_taus(taus)
    m = np.round(t * rate)
    if np.any(m < 1) or np.any(np.abs(t * rate - m) > 1e-6 * m):
        raise InputError(f"taus: every τ must be a whole number >= 1 of sample intervals "
                         f"1/rate_hz = {1.0 / rate:g} s")
    out: np.ndarray = b**2 * _flicker.flicker_avar_ratio(m)
    return out


def random_walk(n: int, rate_hz: float, coefficient: float,
                rng: np.random.Generator) -> np.ndarray:
    """Averaged Wiener process of intensity K² (rate random walk), starting at 0, unit, (n,).

    Exact joint Gaussian of the interval's end-point increment and average (module docstring);
    AVAR = K²τ/3 exactly at τ = m τ_s.

    Parameters
    ----------
    n : int
        Number of samples, >= 0.
    rate_hz : float
        Sample rate, Hz.
    coefficient : float
        K, unit/√s (driving PSD K²).
    rng : numpy.random.Generator
        Random source (two normals per sample).
    """
    n, rate, k = _count("n", n), _rate(rate_hz), check_float("coefficient", coefficient)
    if k == 0.0:
        return np.zeros(n)
    return _flicker.RandomWalkStream(k, 1.0 / rate, _gen(rng)).next(n)


def gauss_markov(n: int, rate_hz: float, sigma: float, tau_c: float,
                 rng: np.random.Generator) -> np.ndarray:
    """Averaged first-order Gauss-Markov noise (form 2, eq. 114), stationary start, unit, (n,).

    x_0 ~ N(0, σ²) (one draw), then the exact recursion of :func:`gauss_markov_discrete`
    (two normals per sample). AVAR = the GM formula of :mod:`imunoise.noise.models` exactly.

    Parameters
    ----------
    n : int
        Number of samples, >= 0.
    rate_hz : float
        Sample rate, Hz.
    sigma : float
        Stationary standard deviation, unit.
    tau_c : float
        Correlation time, s, > 0.
    rng : numpy.random.Generator
        Random source.
    """
    n, rate = _count("n", n), _rate(rate_hz)
    gm = GaussMarkov(check_float("sigma", sigma), check_float("tau_c", tau_c, positive=True))
    if gm.sigma == 0.0:
        return np.zeros(n)
    return _flicker.GaussMarkovStream(gm, 1.0 / rate, _gen(rng)).next(n)


def ramp(n: int, rate_hz: float, slope: float, t0: float = 0.0) -> np.ndarray:
    """Interval averages of the rate ramp R t: ``R (t0 + (k + ½)/rate_hz)``, unit, (n,).

    Parameters
    ----------
    n : int
        Number of samples, >= 0.
    rate_hz : float
        Sample rate, Hz.
    slope : float
        R, unit/s.
    t0 : float
        Time of the start of sample 0, s.
    """
    n, rate = _count("n", n), _rate(rate_hz)
    r, t = _real("slope", slope), _real("t0", t0)
    out: np.ndarray = r * (t + (np.arange(n, dtype=np.float64) + 0.5) / rate)
    return out


def turn_on_bias(sigma: Any, rng: np.random.Generator) -> np.ndarray:
    """One turn-on (run-to-run) bias draw N(0, σ²) per axis, unit, shape of ``sigma``.

    Parameters
    ----------
    sigma : array_like
        1-σ turn-on bias per axis, unit, >= 0.
    rng : numpy.random.Generator
        Random source (one normal per element).
    """
    s = _nonneg_array("sigma", sigma)
    out: np.ndarray = s * _gen(rng).standard_normal(s.shape)
    return out


# ------------------------------------------------------------------------------ quantizer

class Quantizer:
    """Angle/velocity quantizer applied to the total rate signal (truth + noise).

    Each channel integrates its rate into an accumulator (τ_s·x per sample, in units of the
    quantum S), outputs the whole number of quanta crossed in the interval (the floor of the
    accumulated value; the fractional residual is carried to the next sample and across
    :meth:`apply` calls) as the rate count·S/τ_s. The quantized accumulated angle (velocity)
    therefore never differs from the true one by S or more (by less than S minus the initial
    residual); for a signal crossing many quanta with enough dither the phase error is
    uniform white with variance S²/12 = Q², so AVAR = 3Q²/τ² (white PM, IEEE Std 952 C.1.1).

    Parameters
    ----------
    quantum : array_like
        The quantum S per channel, unit·s (rad, m/s), shape (k,), >= 0; 0 passes the channel
        through. S = Q·√12 for the AxisNoise quantization Q.
    rate_hz : float
        Sample rate, Hz.
    residual : array_like, optional
        Initial accumulator residual per channel, in quanta, [0, 1), shape (k,); default 0.
    """

    def __init__(self, quantum: Any, rate_hz: float, *, residual: Any = None) -> None:
        step = np.atleast_1d(_nonneg_array("quantum", quantum))
        if step.ndim != 1:
            raise InputError(f"quantum: expected shape (k,), got {step.shape}")
        self.step: np.ndarray = step.copy()
        self.step.flags.writeable = False
        self.rate_hz: float = _rate(rate_hz)
        r = np.zeros(step.size) if residual is None else _nonneg_array("residual", residual)
        r = np.broadcast_to(r, step.shape).astype(np.float64) if r.ndim == 0 else r.copy()
        if r.shape != step.shape or np.any(r >= 1.0):
            raise InputError(f"residual: expected {step.size} values in [0, 1), got {residual!r}")
        self._resid = np.ascontiguousarray(r)

    @property
    def n_channels(self) -> int:
        """Number of channels k."""
        return int(self.step.size)

    @property
    def residual(self) -> np.ndarray:
        """Current accumulator residual per channel, in quanta, [0, 1), (k,) (a copy)."""
        return self._resid.copy()

    def apply(self, x: Any) -> np.ndarray:
        """Quantize the next n samples ``x`` (unit, (n, k)); returns the rates, (n, k)."""
        a = np.asarray(x, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != self.step.size:
            raise InputError(f"x: expected shape (n, {self.step.size}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise InputError("x: contains NaN or infinite values")
        out = np.empty_like(a)
        _flicker.quantize(np.ascontiguousarray(a), 1.0 / self.rate_hz,
                          np.ascontiguousarray(self.step), self._resid, out)
        return out


def round_to_lsb(x: Any, lsb: Any) -> np.ndarray:
    """Round ``x`` to the nearest multiple of the output-register resolution ``lsb``.

    Plain rounding (half to even); ``lsb`` broadcasts against ``x`` (e.g. (k,) per channel of an
    (n, k) array); 0 leaves the value unchanged. Same unit as ``x``.
    """
    a = np.asarray(x, dtype=np.float64)
    q = _nonneg_array("lsb", lsb)
    try:
        np.broadcast_shapes(a.shape, q.shape)
    except ValueError:
        raise InputError(f"lsb: shape {q.shape} does not broadcast against x {a.shape}") from None
    safe = np.where(q > 0.0, q, 1.0)
    out: np.ndarray = np.where(q > 0.0, np.round(a / safe) * safe, a)
    return out


# -------------------------------------------------------------------------- the generator

class NoiseGenerator:
    """Streaming additive noise of k sensor axes (white, flicker, GM, random walk, ramp, bias).

    Channel j gets the sum of the terms of ``axes[j]``: white N, bias instability B, the GM
    terms, random walk K, ramp R and (``turn_on``) a turn-on bias drawn once. Quantization is
    not included: apply a :class:`Quantizer` to the total signal.

    Bias instability (``bias_instability``):

    * ``"auto"`` — B as true flicker when the axis has no ``gauss_markov`` terms; with GM terms
      those terms are taken to realise B (as :meth:`AxisNoise.filter_terms` does) and B is not
      simulated again;
    * ``"flicker"`` — B as true flicker plus the given GM terms;
    * ``"model"`` — only GM terms: the given ones, or B mapped to GM terms exactly as
      :meth:`AxisNoise.filter_terms` does (what a Kalman filter model realises).

    Determinism: at construction ``rng.spawn(k)`` gives one child per channel and each child
    ``spawn(4 + n_gm)`` one generator per term (slots: turn-on, white, flicker, random walk,
    GM 0, 1, ...). Noise is drawn in internal blocks of ``block`` samples, so the concatenated
    output of :meth:`take` is identical for any chunking of the same total (it does not depend
    on ``block`` either: every term's draws and recursions run sample-sequentially, and the
    flicker engine works on its own fixed segments). Memory is bounded: one block per channel
    plus a fixed flicker state (:attr:`state_nbytes`; ~0.26 MB per flicker channel).

    Parameters
    ----------
    axes : sequence of AxisNoise
        One model per channel (k >= 1).
    rate_hz : float
        Sample rate, Hz.
    rng : numpy.random.Generator
        Parent generator (its spawn counter advances by k).
    block : int
        Internal block, samples (>= 1).
    bias_instability : {"auto", "flicker", "model"}
        How B is realised (above).
    turn_on : bool
        Add each axis's turn-on bias (``AxisNoise.turn_on_bias``, 1σ) drawn once.

    Attributes
    ----------
    axes : tuple of AxisNoise
        The models given.
    simulated_axes : tuple of AxisNoise
        What is simulated per channel: B only where it is true flicker, the GM terms used
        (given or mapped), no quantization; :meth:`theoretical_avar` is its AVAR.
    rate_hz : float
        Sample rate, Hz.
    block : int
        Internal block, samples.
    """

    def __init__(self, axes: Sequence[AxisNoise], rate_hz: float, rng: np.random.Generator, *,
                 block: int = 65536,
                 bias_instability: Literal["auto", "flicker", "model"] = "auto",
                 turn_on: bool = True) -> None:
        if isinstance(axes, AxisNoise) or not isinstance(axes, Sequence) or isinstance(axes, str):
            raise InputError(f"axes: expected a sequence of AxisNoise, got {type(axes).__name__}")
        if len(axes) == 0:
            raise InputError("axes: at least one AxisNoise is needed")
        for i, a in enumerate(axes):
            if not isinstance(a, AxisNoise):
                raise InputError(f"axes[{i}]: expected AxisNoise, got {type(a).__name__}")
        self.rate_hz: float = _rate(rate_hz)
        _gen(rng)
        if isinstance(block, bool) or not isinstance(block, int | np.integer) or block < 1:
            raise InputError(f"block: expected an integer >= 1, got {block!r}")
        if bias_instability not in BIAS_INSTABILITY_MODES:
            raise InputError(f"bias_instability: expected one of {BIAS_INSTABILITY_MODES}, "
                             f"got {bias_instability!r}")
        if not isinstance(turn_on, bool | np.bool_):
            raise InputError(f"turn_on: expected a bool, got {turn_on!r}")
        self.axes: tuple[AxisNoise, ...] = tuple(axes)
        self.block: int = int(block)
        self.bias_instability: str = bias_instability
        tau_s = 1.0 / self.rate_hz
        self._terms: list[list[Any]] = []
        sim: list[AxisNoise] = []
        bias = np.zeros(len(axes))
        for j, (a, child) in enumerate(zip(self.axes, rng.spawn(len(axes)), strict=True)):
            use_flicker = a.bias_instability > 0.0 and (
                bias_instability == "flicker" or (bias_instability == "auto"
                                                  and not a.gauss_markov))
            gms = a.gauss_markov
            if bias_instability == "model":
                gms = a.filter_terms(sample_rate=self.rate_hz, ramp="ignore").gauss_markov
            slots = child.spawn(4 + len(gms))
            if turn_on and a.turn_on_bias:
                bias[j] = float(turn_on_bias(a.turn_on_bias, slots[0]))
            terms: list[Any] = []
            if a.white > 0.0:
                terms.append(_flicker.WhiteStream(a.white * math.sqrt(self.rate_hz), slots[1]))
            if use_flicker:
                terms.append(_flicker.FlickerTerm(a.bias_instability, slots[2]))
            if a.random_walk > 0.0:
                terms.append(_flicker.RandomWalkStream(a.random_walk, tau_s, slots[3]))
            terms.extend(_flicker.GaussMarkovStream(g, tau_s, slots[4 + i])
                         for i, g in enumerate(gms) if g.sigma > 0.0)
            self._terms.append(terms)
            sim.append(AxisNoise(a.kind, white=a.white,
                                 bias_instability=a.bias_instability if use_flicker else 0.0,
                                 random_walk=a.random_walk, ramp=a.ramp, gauss_markov=gms,
                                 turn_on_bias=a.turn_on_bias if turn_on else None))
        self.simulated_axes: tuple[AxisNoise, ...] = tuple(sim)
        self._bias = bias
        self._bias.flags.writeable = False
        self._slope = np.array([a.ramp for a in self.axes])
        self._buf = np.empty((0, len(axes)))
        self._pos = 0
        self._made = 0  # samples generated into blocks
        self._emitted = 0

    @property
    def n_channels(self) -> int:
        """Number of channels k."""
        return len(self.axes)

    @property
    def samples_emitted(self) -> int:
        """Samples returned by :meth:`take` so far."""
        return self._emitted

    @property
    def turn_on_biases(self) -> np.ndarray:
        """The turn-on bias drawn per channel, unit, (k,) (zeros without ``turn_on``)."""
        return self._bias

    @property
    def state_nbytes(self) -> int:
        """Bytes of array state held (block buffer and flicker engines): independent of n."""
        total = self._buf.nbytes
        for terms in self._terms:
            total += sum(t.stream.state_nbytes for t in terms
                         if isinstance(t, _flicker.FlickerTerm))
        return int(total)

    def theoretical_avar(self, taus: Any) -> np.ndarray:
        """Expected AVAR of the generated noise at τ = m/rate_hz, unit², (n, k).

        The :meth:`AxisNoise.avar` table of :attr:`simulated_axes` with the flicker floor
        replaced by the exact :func:`flicker_avar` (the ramp as R²τ²/2; turn-on bias: none).
        """
        t = check_taus(taus)
        out = np.empty((t.size, self.n_channels))
        for j, a in enumerate(self.simulated_axes):
            c = a.term_avar(t)
            out[:, j] = c.total
            if a.bias_instability > 0.0:
                out[:, j] += flicker_avar(t, self.rate_hz, a.bias_instability) - c.bias_instability
        return out

    def _next_block(self) -> None:
        m = self.block
        buf = np.empty((m, self.n_channels))
        t = (np.arange(self._made, self._made + m, dtype=np.float64) + 0.5) / self.rate_hz
        for j, terms in enumerate(self._terms):
            col = np.full(m, self._bias[j])
            if self._slope[j] != 0.0:
                col += self._slope[j] * t
            for term in terms:
                col += term.next(m)
            buf[:, j] = col
        self._buf = buf
        self._pos = 0
        self._made += m

    def take(self, n: int) -> np.ndarray:
        """The next n samples of every channel, unit, (n, k)."""
        n = _count("n", n)
        out = np.empty((n, self.n_channels))
        done = 0
        while done < n:
            if self._pos >= self._buf.shape[0]:
                self._next_block()
            k = min(n - done, self._buf.shape[0] - self._pos)
            out[done:done + k] = self._buf[self._pos:self._pos + k]
            self._pos += k
            done += k
        self._emitted += n
        return out
