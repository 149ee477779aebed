"""Continuous-time stochastic error models of one IMU axis: theoretical AVAR, ADEV and PSD.

An :class:`AxisNoise` holds the IEEE Std 952-1997 (Annex C) terms of one gyro or accelerometer
axis in SI units, plus first-order Gauss-Markov (GM) terms, the turn-on (run-to-run) bias and the
scale-factor error. A :class:`NoiseModel` is three gyro and three accelerometer axes.

PSD convention (used by :meth:`AxisNoise.psd` and every docstring here)
-------------------------------------------------------------------------
``S(f)`` is the **two-sided** power spectral density of the rate error (rad/s or m/s²), defined
for −∞ < f < ∞, even in f; the methods return its value at |f|. The one-sided PSD of eq. 67 is
``2 S(f)`` for f > 0. This is the convention in which

* white noise of density ``N`` (the datasheet's "noise density", ARW/VRW, IEEE Std 952-1997 C.1) has
  ``S = N²``, integrates to an angle (velocity) variance ``N² T`` after T seconds and has a
  per-sample standard deviation ``N/√Δt`` (eq. 130-138, "the classic trap");
* a process ``ẋ = −x/T_c + w`` with ``E[w(t)w(s)] = q δ(t−s)`` has ``S_w = q`` (eqs. 114-117);
* the Allan variance is ``AVAR(τ) = 4 ∫₀^∞ S(f) sin⁴(πfτ)/(πfτ)² df`` (IEEE Std 952-1997,
  eq. C.2), exactly as the tests check numerically for every term.

Terms (eq. 128 plus the quantization and ramp terms of IEEE Std 952-1997, C.1):

===================  ==========================  ===============================  ==============
term                 parameter (SI)              S(f)                             AVAR(τ)
===================  ==========================  ===============================  ==============
quantization         Q, unit·s (rad, m/s)        (2πf)² Q² τ_s, |f| < 1/(2τ_s)    3Q²/τ²
white (ARW/VRW)      N, unit/√Hz                 N²                               N²/τ
bias instability     B, unit                     B²/(2πf) (f ≤ f0, eq. 141)       (2 ln2/π) B²
random walk (RRW)    K, unit/√s                  K²/(2πf)²                        K²τ/3
ramp                 R, unit/s                   R²/(2πf)³ (formal)               R²τ²/2
Gauss-Markov         σ, T_c (q = 2σ²/T_c)        q/((2πf)² + 1/T_c²)              see below
===================  ==========================  ===============================  ==============

GM: ``AVAR = (q T_c²/τ)[1 − (T_c/2τ)(3 − 4e^(−τ/T_c) + e^(−2τ/T_c))]``. Quantization samples
the angle every τ_s = 1/sample_rate; its AVAR is exact at τ = m τ_s. The ramp PSD is formal: a
ramp is deterministic (or a random constant slope), its AVAR integral diverges at f → 0 and
``R²τ²/2`` comes from the time domain. Bias instability (flicker, S ∝ 1/f) has no finite
state-space realisation (its PSD is not rational): :func:`bias_instability_gm` approximates it by GM
terms for a filter, and :meth:`AxisNoise.filter_terms` returns the terms a filter can realise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from scipy.special import sici

from imunoise.errors import InputError
from imunoise.noise.gauss_markov import (
    DEFAULT_BIAS_INSTABILITY_TAU,
    FLICKER_FLOOR,
    GM_PEAK_ADEV,
    GM_PEAK_TAU,
    GaussMarkov,
    bias_instability_gm,
    gauss_markov_avar,
)
from imunoise.serialize import JsonMixin, jsonable
from imunoise.validate import check_float, check_taus

__all__ = [
    "DEFAULT_BIAS_INSTABILITY_TAU", "FLICKER_FLOOR", "GM_PEAK_ADEV", "GM_PEAK_TAU", "KINDS",
    "AxisNoise", "FilterTerms", "GaussMarkov", "NoiseModel", "TermCurves", "bias_instability_gm",
    "gauss_markov_avar",
]

#: Axis kinds and the SI unit of their rate output.
KINDS: dict[str, str] = {"gyro": "rad/s", "accel": "m/s^2", "other": "1"}

@dataclass(frozen=True)
class TermCurves:
    """Allan variance of each term of an :class:`AxisNoise`, unit², each of shape (n,).

    ``gauss_markov`` holds one array per GM term, in the order of the model.
    """

    taus: np.ndarray
    quantization: np.ndarray
    white: np.ndarray
    bias_instability: np.ndarray
    random_walk: np.ndarray
    ramp: np.ndarray
    gauss_markov: tuple[np.ndarray, ...] = ()

    @property
    def total(self) -> np.ndarray:
        """Sum of all terms (the terms are independent), unit², (n,)."""
        tot: np.ndarray = self.quantization + self.white + self.bias_instability
        tot = tot + self.random_walk + self.ramp
        for g in self.gauss_markov:
            tot = tot + g
        return np.asarray(tot)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (lists, SI)."""
        return {**jsonable(self), "total": self.total.tolist()}


@dataclass(frozen=True)
class FilterTerms:
    """An axis model as a Kalman filter can realise it (all SI).

    Attributes
    ----------
    kind : str
        ``"gyro"``, ``"accel"`` or ``"other"``.
    white : float
        White-noise density incl. the quantization equivalent, unit/√Hz (two-sided PSD white²).
    random_walk : float
        Bias random-walk density K, unit/√s (driving PSD K²); 0 when absent.
    gauss_markov : tuple of GaussMarkov
        GM terms (given ones, or bias instability mapped by :func:`bias_instability_gm`).
    turn_on_bias : float or None
        1-σ run-to-run bias, unit (initial covariance only).
    scale_factor : float or None
        1-σ scale-factor error, dimensionless.
    notes : tuple of str
        What was approximated or dropped, in words.
    """

    kind: str
    white: float
    random_walk: float
    gauss_markov: tuple[GaussMarkov, ...]
    turn_on_bias: float | None
    scale_factor: float | None
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI)."""
        return {"kind": self.kind, "unit": KINDS[self.kind], **jsonable(self)}


@dataclass(frozen=True)
class AxisNoise:
    """Continuous-time error model of one sensor axis (IEEE Std 952-1997 terms, SI units).

    Parameters
    ----------
    kind : str
        ``"gyro"`` (unit = rad/s), ``"accel"`` (unit = m/s²) or ``"other"``.
    quantization : float
        Q, unit·s (rad for a gyro, m/s for an accel): rms of the angle/velocity quantum (S/√12).
    white : float
        N, unit/√Hz (ARW rad/s/√Hz = rad/√s, VRW m/s²/√Hz); two-sided PSD N².
    bias_instability : float
        B, unit (flicker coefficient; the IEEE ADEV floor is 0.664 B).
    random_walk : float
        K, unit/√s (RRW rad/s²/√Hz = rad/s/√s; accel m/s³/√Hz); PSD K²/(2πf)².
    ramp : float
        R, unit/s (rate ramp).
    gauss_markov : tuple of GaussMarkov
        Correlated-noise terms (σ in the unit, τ_c in s).
    bias_instability_tau : float, optional
        τ of the ADEV floor, s (used by :meth:`filter_terms` to place the GM of B).
    turn_on_bias : float, optional
        1-σ run-to-run bias, unit (no PSD: initial covariance only).
    scale_factor : float, optional
        1-σ scale-factor error, dimensionless (initial covariance of the ``ins21`` states).
    """

    kind: str
    quantization: float = 0.0
    white: float = 0.0
    bias_instability: float = 0.0
    random_walk: float = 0.0
    ramp: float = 0.0
    gauss_markov: tuple[GaussMarkov, ...] = field(default=())
    bias_instability_tau: float | None = None
    turn_on_bias: float | None = None
    scale_factor: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InputError(f"AxisNoise.kind: expected one of {sorted(KINDS)}, got {self.kind!r}")
        for name in ("quantization", "white", "bias_instability", "random_walk", "ramp"):
            object.__setattr__(self, name, check_float(f"AxisNoise.{name}", getattr(self, name)))
        for name in ("bias_instability_tau", "turn_on_bias", "scale_factor"):
            v = getattr(self, name)
            if v is not None:
                pos = name == "bias_instability_tau"
                object.__setattr__(self, name, check_float(f"AxisNoise.{name}", v, positive=pos))
        gms = self.gauss_markov
        if isinstance(gms, GaussMarkov):
            gms = (gms,)
        try:
            gms = tuple(gms)
        except TypeError:
            raise InputError("AxisNoise.gauss_markov: expected a sequence of GaussMarkov") from None
        for g in gms:
            if not isinstance(g, GaussMarkov):
                raise InputError(f"AxisNoise.gauss_markov: expected GaussMarkov, got {g!r}")
        object.__setattr__(self, "gauss_markov", gms)

    @property
    def unit(self) -> str:
        """SI unit of the axis output (rad/s, m/s^2 or 1)."""
        return KINDS[self.kind]

    def term_avar(self, taus: Any, flicker_cutoff: float | None = None) -> TermCurves:
        """Allan variance of each term at ``taus`` (s, shape (n,)), unit².

        Parameters
        ----------
        taus : array_like
            Averaging times, s, shape (n,).
        flicker_cutoff : float, optional
            f0 of eq. 141, Hz. None: the flat floor (2 ln2/π)B² (the f0τ → ∞ limit); given: the
            full IEEE C.1.3 form ``(2B²/π)[ln2 − sin³x(sin x + 4x cos x)/(2x²) + Ci(2x) −
            Ci(4x)]`` with x = π f0 τ.
        """
        t = check_taus(taus)
        if flicker_cutoff is None:
            bi = np.full_like(t, 2.0 * math.log(2.0) / math.pi * self.bias_instability**2)
        else:
            f0 = check_float("flicker_cutoff", flicker_cutoff, positive=True)
            x = math.pi * f0 * t
            s = np.sin(x)
            ci2, ci4 = sici(2.0 * x)[1], sici(4.0 * x)[1]
            bracket = math.log(2.0) - s**3 * (s + 4.0 * x * np.cos(x)) / (2.0 * x**2) + ci2 - ci4
            bi = 2.0 * self.bias_instability**2 / math.pi * bracket
        return TermCurves(
            taus=t,
            quantization=3.0 * self.quantization**2 / t**2,
            white=self.white**2 / t,
            bias_instability=bi,
            random_walk=self.random_walk**2 * t / 3.0,
            ramp=self.ramp**2 * t**2 / 2.0,
            gauss_markov=tuple(gauss_markov_avar(g.sigma, g.tau_c, t) for g in self.gauss_markov),
        )

    def avar(self, taus: Any, flicker_cutoff: float | None = None) -> np.ndarray:
        """Total Allan variance at ``taus`` (s), unit², shape (n,) (see :meth:`term_avar`)."""
        return self.term_avar(taus, flicker_cutoff).total

    def adev(self, taus: Any, flicker_cutoff: float | None = None) -> np.ndarray:
        """Total Allan deviation at ``taus`` (s), unit, shape (n,)."""
        out: np.ndarray = np.sqrt(self.avar(taus, flicker_cutoff))
        return out

    def psd(
        self, f: Any, sample_rate: float | None = None, flicker_cutoff: float | None = None
    ) -> np.ndarray:
        """Two-sided PSD of the rate error at frequencies ``f`` (Hz, > 0), unit²/Hz, (n,).

        Sum of ``(2πf)² Q² τ_s`` (|f| < 1/(2τ_s)), ``N²``, ``B²/(2πf)`` (0 above
        ``flicker_cutoff`` when given, eq. 141), ``K²/(2πf)²``, ``R²/(2πf)³`` (formal) and
        ``q/((2πf)² + 1/T_c²)`` per GM (eqs. 115, 128). Two-sided: the one-sided PSD of eq. 67 is
        twice this, and ``AVAR = 4∫₀^∞ S(f) sin⁴(πfτ)/(πfτ)² df``.

        Parameters
        ----------
        f : array_like
            Frequencies, Hz, > 0, shape (n,) (any shape is kept).
        sample_rate : float, optional
            1/τ_s, Hz; required when the quantization term is non-zero.
        flicker_cutoff : float, optional
            f0 of eq. 141, Hz (None: no cut-off).
        """
        fr = check_taus(f, "f", any_shape=True)
        w = 2.0 * math.pi * fr
        s = np.full_like(fr, self.white**2)
        if self.quantization > 0.0:
            if sample_rate is None:
                raise InputError("sample_rate: required for the quantization term of the PSD")
            fs = check_float("sample_rate", sample_rate, positive=True)
            s += np.where(fr < fs / 2.0, w**2 * self.quantization**2 / fs, 0.0)
        bi = self.bias_instability**2 / w
        if flicker_cutoff is not None:
            f0 = check_float("flicker_cutoff", flicker_cutoff, positive=True)
            bi = np.where(fr <= f0, bi, 0.0)
        s += bi + self.random_walk**2 / w**2 + self.ramp**2 / w**3
        for g in self.gauss_markov:
            s += g.q / (w**2 + 1.0 / g.tau_c**2)
        return s

    def filter_terms(
        self,
        sample_rate: float | None = None,
        tau_floor: float | None = None,
        ramp: Literal["error", "ignore"] = "error",
        n_terms: int = 1,
    ) -> FilterTerms:
        """The model as a Kalman filter can realise it (white, GM list, random walk).

        * White: ``N_f² = N² + 2Q²·sample_rate``. Quantization is treated as extra white noise
          with the same per-sample variance as the differenced angle quantum,
          ``σ² = 2Q²/τ_s²`` (σ² = N²/Δt for a two-sided PSD N²). This is an approximation: true
          quantization noise is blue (its integral stays bounded at ~Q), the white equivalent
          grows like N_f²t, so the filter is conservative over long times.
        * GM: the given ``gauss_markov`` terms; if there are none and B > 0, B mapped by
          :func:`bias_instability_gm` at ``tau_floor`` (default: ``bias_instability_tau``, then
          :data:`DEFAULT_BIAS_INSTABILITY_TAU`). If GM terms are given, B is assumed to be
          already represented by them and is not mapped again (noted).
        * Random walk: K (never B).
        * Ramp: a filter cannot realise a deterministic ramp with these states (it would need a
          drift-rate state with initial covariance R²); ``ramp="error"`` raises InputError when
          R > 0, ``ramp="ignore"`` drops it with a note.

        Parameters
        ----------
        sample_rate : float, optional
            IMU sample rate, Hz; required when Q > 0.
        tau_floor : float, optional
            τ of the bias-instability floor, s.
        ramp : {"error", "ignore"}
            Handling of a non-zero ramp R.
        n_terms : int
            GM terms used for B (see :func:`bias_instability_gm`).
        """
        notes: list[str] = []
        white2 = self.white**2
        if self.quantization > 0.0:
            if sample_rate is None:
                raise InputError(
                    "sample_rate: required to turn the quantization term into white noise"
                )
            fs = check_float("sample_rate", sample_rate, positive=True)
            white2 += 2.0 * self.quantization**2 * fs
            notes.append(f"quantization Q={self.quantization:.6g} as white noise at {fs:g} Hz")
        if self.ramp > 0.0:
            if ramp == "error":
                raise InputError(
                    f"ramp: R={self.ramp:.6g} {self.unit}/s cannot be realised by the filter "
                    "states (calibrate it out, or pass ramp='ignore')"
                )
            if ramp != "ignore":
                raise InputError(f"ramp: expected 'error' or 'ignore', got {ramp!r}")
            notes.append(f"ramp R={self.ramp:.6g} ignored")
        gms = self.gauss_markov
        if not gms and self.bias_instability > 0.0:
            tf = tau_floor if tau_floor is not None else self.bias_instability_tau
            gms = bias_instability_gm(self.bias_instability, tf, n_terms=n_terms)
            used = DEFAULT_BIAS_INSTABILITY_TAU if tf is None else tf
            notes.append(f"bias instability B={self.bias_instability:.6g} as {len(gms)} GM "
                         f"term(s) at the floor tau={used:g} s")
        elif gms and self.bias_instability > 0.0:
            notes.append("bias instability assumed represented by the given GM terms")
        return FilterTerms(self.kind, math.sqrt(white2), self.random_walk, gms,
                           self.turn_on_bias, self.scale_factor, tuple(notes))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI; the unit of the axis in ``unit``)."""
        return {"kind": self.kind, "unit": self.unit, **jsonable(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> AxisNoise:
        """Inverse of :meth:`to_dict` (``unit`` and GM ``q`` are ignored)."""
        try:
            gms = tuple(GaussMarkov(g["sigma"], g["tau_c"]) for g in d.get("gauss_markov", ()))
            keys = ("quantization", "white", "bias_instability", "random_walk", "ramp",
                    "bias_instability_tau", "turn_on_bias", "scale_factor")
            kw = {k: d[k] for k in keys if k in d}
            return cls(kind=d["kind"], gauss_markov=gms, **kw)
        except (KeyError, TypeError) as exc:
            raise InputError(f"AxisNoise: malformed dictionary ({exc!r})") from None


def _three(name: str, axes: Any, kind: str) -> tuple[AxisNoise, AxisNoise, AxisNoise]:
    try:
        t = tuple(axes)
    except TypeError:
        raise InputError(f"NoiseModel.{name}: expected 3 AxisNoise") from None
    if len(t) != 3 or not all(isinstance(a, AxisNoise) for a in t):
        raise InputError(f"NoiseModel.{name}: expected 3 AxisNoise (x, y, z)")
    for i, a in enumerate(t):
        if a.kind != kind:
            raise InputError(f"NoiseModel.{name}[{i}]: kind must be {kind!r}, got {a.kind!r}")
    return (t[0], t[1], t[2])


@dataclass(frozen=True)
class NoiseModel(JsonMixin):
    """Error models of a six-axis IMU: gyro and accelerometer (x, y, z of the body frame).

    Parameters
    ----------
    gyro : tuple of 3 AxisNoise
        Gyro axes (kind ``"gyro"``, rad/s).
    accel : tuple of 3 AxisNoise
        Accelerometer axes (kind ``"accel"``, m/s²).
    source : str
        Where the model came from, e.g. ``"datasheet adis16465"``, ``"analysis rec.csv"``.
    """

    gyro: tuple[AxisNoise, AxisNoise, AxisNoise]
    accel: tuple[AxisNoise, AxisNoise, AxisNoise]
    source: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "gyro", _three("gyro", self.gyro, "gyro"))
        object.__setattr__(self, "accel", _three("accel", self.accel, "accel"))
        if not isinstance(self.source, str):
            raise InputError(f"NoiseModel.source: expected a string, got {self.source!r}")

    @classmethod
    def isotropic(cls, gyro: AxisNoise, accel: AxisNoise, source: str = "") -> NoiseModel:
        """The same model on the three axes of each sensor."""
        return cls((gyro, gyro, gyro), (accel, accel, accel), source)

    @property
    def is_isotropic(self) -> bool:
        """True when the three axes of each sensor are equal."""
        return all(a == s[0] for s in (self.gyro, self.accel) for a in s)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> NoiseModel:
        """Inverse of :meth:`to_dict`."""
        try:
            g = [AxisNoise.from_dict(a) for a in d["gyro"]]
            a = [AxisNoise.from_dict(x) for x in d["accel"]]
        except (KeyError, TypeError) as exc:
            raise InputError(f"NoiseModel: malformed dictionary ({exc!r})") from None
        return cls(tuple(g), tuple(a), str(d.get("source", "")))  # type: ignore[arg-type]
