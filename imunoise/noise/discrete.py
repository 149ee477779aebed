"""Discrete per-sensor noise values at a sample step dt (SI): what a simulator or filter draws.

For each gyro and accelerometer axis, :func:`discrete` returns the realisable terms of
:meth:`imunoise.noise.models.AxisNoise.filter_terms` sampled every ``dt`` seconds: the white-noise
std
per sample ``N/√dt``, the bias random-walk step std ``K√dt`` and every Gauss-Markov term as
``x_k+1 = φ x_k + u_k``. :mod:`imunoise.nav.error_model` re-exports these names and builds the
full error-state model on the same filter terms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal

import numpy as np

from imunoise.errors import InputError
from imunoise.noise.models import FilterTerms, NoiseModel
from imunoise.serialize import JsonMixin

__all__ = ["AxisDiscrete", "DiscreteGM", "SensorDiscrete", "discrete"]

#: Filter terms of the accel axes and of the gyro axes (x, y, z each).
SensorTerms = tuple[tuple[FilterTerms, ...], tuple[FilterTerms, ...]]


def check_dt(dt: Any) -> float:
    if isinstance(dt, bool) or not isinstance(dt, int | float | np.floating):
        raise InputError(f"dt: expected a number of seconds, got {dt!r}")
    dtf = float(dt)
    if not (math.isfinite(dtf) and dtf > 0.0):
        raise InputError(f"dt: must be finite and > 0 s, got {dtf!r}")
    return dtf


@lru_cache(maxsize=64)
def sensor_terms(model: NoiseModel, sample_rate: float | None, ramp: str) -> SensorTerms:
    """Filter terms (accel, gyro) of every axis; ``ramp`` is checked first (cached)."""
    if ramp not in ("error", "ignore"):
        raise InputError(f"ramp: expected 'error' or 'ignore', got {ramp!r}")
    rmode: Literal["error", "ignore"] = "ignore" if ramp == "ignore" else "error"
    return (tuple(a.filter_terms(sample_rate, ramp=rmode) for a in model.accel),
            tuple(a.filter_terms(sample_rate, ramp=rmode) for a in model.gyro))


@dataclass(frozen=True)
class DiscreteGM(JsonMixin):
    """A GM term sampled every dt: ``x_k+1 = φ x_k + u_k``, ``var u_k = q_d``.

    Attributes: sigma (unit), tau_c (s), phi = e^(−dt/τ_c), q_d = σ²(1 − φ²) (unit²).
    """

    sigma: float
    tau_c: float
    phi: float
    q_d: float


@dataclass(frozen=True)
class AxisDiscrete(JsonMixin):
    """Discrete noise figures of one axis at step dt (unit = rad/s or m/s²).

    Attributes
    ----------
    white : float
        N as realised (incl. the quantization equivalent), unit/√Hz.
    bias_instability : float
        B of the model, unit (realised by ``gauss_markov``).
    random_walk : float
        K, unit/√s.
    turn_on_bias, scale_factor : float or None
        1-σ run-to-run bias (unit) and scale-factor error (1); None where absent.
    sigma_d : float
        White-noise std per sample, ``N/√dt`` (σ² = N²/Δt for the two-sided PSD N²), unit.
    sigma_bd : float
        Bias random-walk step std, ``K√dt``, unit.
    gauss_markov : tuple of DiscreteGM
        The realised GM terms.
    """

    white: float
    bias_instability: float
    random_walk: float
    turn_on_bias: float | None
    scale_factor: float | None
    sigma_d: float
    sigma_bd: float
    gauss_markov: tuple[DiscreteGM, ...] = ()


@dataclass(frozen=True)
class SensorDiscrete:
    """Per-sensor discrete noise values at step ``dt`` (s): gyro (rad/s) and accel (m/s²)."""

    dt: float
    gyro: tuple[AxisDiscrete, AxisDiscrete, AxisDiscrete]
    accel: tuple[AxisDiscrete, AxisDiscrete, AxisDiscrete]

    @property
    def gyro_isotropic(self) -> AxisDiscrete | None:
        """The common gyro axis when the three are equal, else None."""
        return self.gyro[0] if self.gyro[1] == self.gyro[0] == self.gyro[2] else None

    @property
    def accel_isotropic(self) -> AxisDiscrete | None:
        """The common accel axis when the three are equal, else None."""
        return self.accel[0] if self.accel[1] == self.accel[0] == self.accel[2] else None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI): per sensor ``isotropic`` (bool) and ``axes`` (x, y, z)."""
        return {"dt": self.dt,
                "gyro": {"isotropic": self.gyro_isotropic is not None,
                         "axes": [a.to_dict() for a in self.gyro]},
                "accel": {"isotropic": self.accel_isotropic is not None,
                          "axes": [a.to_dict() for a in self.accel]}}


def _axis_discrete(t: FilterTerms, b: float, dt: float) -> AxisDiscrete:
    gms = [DiscreteGM(g.sigma, g.tau_c, math.exp(-dt / g.tau_c),
                      -(g.sigma**2) * math.expm1(-2.0 * dt / g.tau_c)) for g in t.gauss_markov]
    return AxisDiscrete(t.white, b, t.random_walk, t.turn_on_bias, t.scale_factor,
                        t.white / math.sqrt(dt), t.random_walk * math.sqrt(dt), tuple(gms))


def discrete(model: NoiseModel, dt: float, sample_rate: float | None = None,
             ramp: str = "error") -> SensorDiscrete:
    """Discrete per-sample noise values of each axis at step ``dt`` (s).

    ``sample_rate`` (Hz, default 1/dt) is used for the quantization equivalent. ``sigma_d`` is
    exact for samples that average the rate over dt (eq. 122).
    """
    dtf = check_dt(dt)
    terms = sensor_terms(model, 1.0 / dtf if sample_rate is None else sample_rate, ramp)
    return sensor_discrete(model, terms, dtf)


def sensor_discrete(model: NoiseModel, terms: SensorTerms, dt: float) -> SensorDiscrete:
    acc = tuple(_axis_discrete(t, a.bias_instability, dt) for t, a in zip(
        terms[0], model.accel, strict=True))
    gyr = tuple(_axis_discrete(t, a.bias_instability, dt) for t, a in zip(
        terms[1], model.gyro, strict=True))
    return SensorDiscrete(dt, (gyr[0], gyr[1], gyr[2]), (acc[0], acc[1], acc[2]))
