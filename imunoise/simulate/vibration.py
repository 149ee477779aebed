"""Engine and road vibration at the IMU: an additive, zero-mean disturbance of ω_ib_b and f_b.

A running engine shakes the car body at its firing frequency and its harmonics; the road adds
a broadband component. :class:`Vibration` describes both, per body axis (x forward, y left,
z up, the simulator's body frame), and :func:`vibration_means` gives their **interval means**
over the IMU sample intervals (t_k − τ_s, t_k], the form in which an integrating (rate) IMU
sees them, so that a vibration above the Nyquist frequency is attenuated and aliased as in a
real sensor rather than sampled at points.

Engine
------
The engine turns at ``rpm(t)`` (a constant, or piecewise linear between (t, rpm) breakpoints,
held constant outside them). Its phase is ``Φ(t) = 2π ∫₀ᵗ rpm(s)/60 ds`` (exact: the integral
of a piecewise-linear function is piecewise quadratic) and the firing phase ``order · Φ``
(``order`` = 2 for a four-stroke four-cylinder engine: two firings per revolution, 27-100 Hz at
800-3000 rpm). Harmonic j (j = 1 … len(harmonics)) of axis i is::

    a_ij(t) = harmonics[j−1] · A_i · sin(j · order · Φ(t) + φ_ij)

with A_i the fundamental amplitude of the axis (``accel`` m/s², ``gyro`` rad/s) and φ_ij a
random phase (uniform on [0, 2π), drawn once). The interval mean over (t_k − τ, t_k] of
``A sin(ω t + φ)`` is exactly ``A sin(ω t_m + φ) · sinc(ω τ / 2)`` with t_m = t_k − τ/2 the
interval mid-point and ``sinc(x) = sin(x)/x``. It is used with ω the instantaneous frequency
at t_m: exact for a constant rpm; with a varying rpm the phase is quadratic within the
interval and the neglected term is ≤ A·|α|τ²/24 (α = j·order·2π·d(rpm/60)/dt: for 1000 rpm/s
at 200 Hz, < 2e-4·A).

Road
----
Broadband road noise is a random-phase multisine (Schroeder 1970; Pintelon & Schoukens 2012,
*System Identification*, §3): ``road_tones`` sinusoids with frequencies drawn uniformly in
``road_band_hz`` (shared by the axes) and independent uniform phases per axis, each of
amplitude ``√(2/M)·RMS_i`` so that the RMS of axis i is ``road_accel`` / ``road_gyro``[i]
(per axis). Its amplitude distribution is close to Gaussian and its spectrum flat over the
band (as lines), and its interval means are exact by the same sinc formula.

Zero mean
---------
Every component is a sinusoid: its integral over any time span is bounded by 2A/ω, it never
grows, so the vibration does not bias the truth (the mean over whole periods is exactly zero;
the sum of the interval means over a span is the integral over the span). The displacement
and rotation it implies (A/ω², A/ω: micrometres and microradians) are not added to the truth
pose, nor are the second-order rectification effects of a vibrating strapdown (sculling,
coning: ≈ ½·θ·a, below 1e-5 m/s² for the amplitudes of a car).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from imunoise.errors import InputError
from imunoise.validate import check_number, number_tuple

__all__ = ["Vibration", "interval_mean_sin", "rpm_phase", "vibration_means"]

#: Rows per block in :func:`vibration_means` (bounds the memory of the multisine).
_BLOCK = 16384


def _rpm(value: Any) -> float | tuple[tuple[float, float], ...]:
    if not isinstance(value, tuple | list | np.ndarray):
        return check_number("rpm", value, nonnegative=True)
    pts = [number_tuple(f"rpm[{i}]", p, 2) for i, p in enumerate(value)]
    if not pts:
        raise InputError("rpm: expected a number or a list of [t_s, rpm] pairs, got []")
    for i, (t, r) in enumerate(pts):
        if r < 0.0:
            raise InputError(f"rpm[{i}]: the rpm must be >= 0, got {r!r}")
        if i and t <= pts[i - 1][0]:
            raise InputError(f"rpm[{i}]: times must increase, got {t!r} s after "
                             f"{pts[i - 1][0]!r} s")
    return tuple((float(t), float(r)) for t, r in pts)


@dataclass(frozen=True)
class Vibration:
    """Engine + road vibration at the IMU, body axes (see the module docstring; SI).

    Parameters
    ----------
    rpm : float or sequence of (t_s, rpm)
        Engine speed, rev/min: a constant, or breakpoints (increasing times) interpolated
        linearly and held constant outside.
    order : float
        Firing order: firing frequency = order × rpm / 60 (2: four-stroke four-cylinder).
    harmonics : sequence of float
        Relative amplitude of harmonic j = 1, 2, … of the firing frequency (the first is
        usually 1).
    accel, gyro : (3,) m/s², rad/s
        Fundamental amplitude A_i per body axis (x forward, y left, z up).
    road_accel, road_gyro : (3,) m/s², rad/s
        RMS of the broadband road noise per body axis (0: none).
    road_band_hz : (2,) Hz
        Band [f_lo, f_hi] of the road noise, 0 < f_lo < f_hi.
    road_tones : int
        Sinusoids of the road multisine (>= 1).
    """

    rpm: Any = 2000.0
    order: float = 2.0
    harmonics: Any = (1.0,)
    accel: Any = (0.0, 0.0, 0.0)
    gyro: Any = (0.0, 0.0, 0.0)
    road_accel: Any = (0.0, 0.0, 0.0)
    road_gyro: Any = (0.0, 0.0, 0.0)
    road_band_hz: Any = (5.0, 150.0)
    road_tones: int = 64

    def __post_init__(self) -> None:
        object.__setattr__(self, "rpm", _rpm(self.rpm))
        object.__setattr__(self, "order", check_number("order", self.order, positive=True))
        h = self.harmonics
        if isinstance(h, str | bytes) or not isinstance(h, Sequence | np.ndarray) or not len(h):
            raise InputError(f"harmonics: expected a non-empty list of numbers, got {h!r}")
        object.__setattr__(self, "harmonics",
                           number_tuple("harmonics", h, len(h), nonnegative=True))
        for name in ("accel", "gyro", "road_accel", "road_gyro"):
            object.__setattr__(self, name,
                               number_tuple(name, getattr(self, name), 3, nonnegative=True))
        lo, hi = number_tuple("road_band_hz", self.road_band_hz, 2)
        if not 0.0 < lo < hi:
            raise InputError(f"road_band_hz: expected 0 < f_lo < f_hi, got [{lo!r}, {hi!r}]")
        object.__setattr__(self, "road_band_hz", (lo, hi))
        n = self.road_tones
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise InputError(f"road_tones: expected an integer >= 1, got {n!r}")
        object.__setattr__(self, "road_tones", int(n))

    @property
    def has_road(self) -> bool:
        """Any road-noise RMS > 0."""
        return any(self.road_accel) or any(self.road_gyro)

    def firing_hz(self, t: Any) -> np.ndarray:
        """Firing frequency order × rpm(t) / 60 at the times ``t``, Hz."""
        out: np.ndarray = self.order * _rpm_at(self.rpm, np.asarray(t, dtype=np.float64)) / 60.0
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI)."""
        rpm: Any = self.rpm if isinstance(self.rpm, float) else [list(p) for p in self.rpm]
        return {"rpm": rpm, "order": self.order, "harmonics": list(self.harmonics),
                "accel_mps2": list(self.accel), "gyro_radps": list(self.gyro),
                "road_accel_mps2": list(self.road_accel), "road_gyro_radps": list(self.road_gyro),
                "road_band_hz": list(self.road_band_hz), "road_tones": self.road_tones}


def _rpm_at(rpm: float | tuple[tuple[float, float], ...], t: np.ndarray) -> np.ndarray:
    if isinstance(rpm, float):
        return np.full(t.shape, rpm)
    tp = np.array([p[0] for p in rpm])
    rp = np.array([p[1] for p in rpm])
    return np.asarray(np.interp(t, tp, rp), dtype=np.float64)


def rpm_phase(rpm: float | Sequence[tuple[float, float]], t: Any) -> np.ndarray:
    """Engine rotation phase Φ(t) = 2π ∫₀ᵗ rpm(s)/60 ds, rad, at the times ``t`` (exact).

    ``rpm`` is a constant or (t, rpm) breakpoints (linear between, constant outside; t may be
    negative, the integral is signed).
    """
    r = _rpm(rpm if isinstance(rpm, int | float) else tuple(rpm))
    t = np.asarray(t, dtype=np.float64)
    if isinstance(r, float):
        lin: np.ndarray = 2.0 * math.pi * r / 60.0 * t
        return lin
    # cumulative integral at the breakpoints, then within the piece holding t
    tp = np.array([p[0] for p in r])
    rp = np.array([p[1] for p in r])
    # extend by the constant ends to cover every t and 0
    lo = min(float(np.min(t)) if t.size else 0.0, 0.0, float(tp[0])) - 1.0
    hi = max(float(np.max(t)) if t.size else 0.0, 0.0, float(tp[-1])) + 1.0
    tk = np.concatenate([[lo], tp, [hi]])
    rk = np.concatenate([[rp[0]], rp, [rp[-1]]])
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (rk[1:] + rk[:-1]) * np.diff(tk))])

    def integral(x: np.ndarray) -> np.ndarray:
        i = np.clip(np.searchsorted(tk, x, side="right") - 1, 0, tk.size - 2)
        dt = x - tk[i]
        slope = (rk[i + 1] - rk[i]) / (tk[i + 1] - tk[i])
        out: np.ndarray = cum[i] + rk[i] * dt + 0.5 * slope * dt * dt
        return out

    phase: np.ndarray = 2.0 * math.pi / 60.0 * (integral(t) - integral(np.zeros(1))[0])
    return phase


def interval_mean_sin(amplitude: Any, omega: Any, phase_mid: Any, tau: float) -> np.ndarray:
    """Mean of ``A sin(ω t + φ)`` over an interval of length τ whose mid-point has phase
    ``ω t_m + φ = phase_mid``: ``A sin(phase_mid) · sinc(ω τ / 2)`` (exact; broadcasting)."""
    x = 0.5 * np.asarray(omega, dtype=np.float64) * tau
    sinc = np.sinc(x / math.pi)                  # numpy's sinc is sin(πu)/(πu)
    out: np.ndarray = np.asarray(amplitude) * np.sin(phase_mid) * sinc
    return out


def vibration_means(vib: Vibration, time: Any, rate_hz: float,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Interval means of the vibration over (t_k − τ_s, t_k] at the epochs ``time``.

    Parameters
    ----------
    vib : Vibration
    time : (N,) s
        Interval end times t_k (the IMU epochs; true time).
    rate_hz : float
        IMU rate 1/τ_s.
    rng : numpy.random.Generator
        Source of the phases and road frequencies (drawn once; the same draws whatever N).

    Returns
    -------
    gyro, accel : (N, 3) rad/s, m/s²
        Body-frame interval means, to add to the true ω_ib_b and f_b samples.
    drawn : dict
        The drawn engine phases (rad, [harmonic][axis 0-5: gyro x y z, accel x y z]) and
        road frequencies (Hz), JSON-ready.
    """
    if not isinstance(vib, Vibration):
        raise InputError(f"vibration: expected a Vibration, got {type(vib).__name__}")
    rate = check_number("rate_hz", rate_hz, positive=True)
    tau = 1.0 / rate
    t = np.asarray(time, dtype=np.float64)
    n = t.size
    amp = np.array([*vib.gyro, *vib.accel])                  # (6,) gyro xyz, accel xyz
    nh = len(vib.harmonics)
    phases = rng.uniform(0.0, 2.0 * math.pi, size=(nh, 6))
    m = vib.road_tones
    freqs = np.sort(rng.uniform(vib.road_band_hz[0], vib.road_band_hz[1], size=m))
    road_phases = rng.uniform(0.0, 2.0 * math.pi, size=(m, 6))
    out = np.zeros((n, 6))
    if np.any(amp > 0.0) and any(vib.harmonics):
        t_mid = t - 0.5 * tau
        fire = vib.order * rpm_phase(vib.rpm, t_mid)         # firing phase at t_m
        w_fire = 2.0 * math.pi * vib.firing_hz(t_mid)        # its rate, rad/s
        for j, rel in enumerate(vib.harmonics, start=1):
            if rel == 0.0:
                continue
            ph = j * fire[:, None] + phases[j - 1][None, :]
            out += interval_mean_sin(rel * amp[None, :], j * w_fire[:, None], ph, tau)
    road_rms = np.array([*vib.road_gyro, *vib.road_accel])
    if np.any(road_rms > 0.0):
        a = math.sqrt(2.0 / m) * road_rms                     # (6,) amplitude of each tone
        w = 2.0 * math.pi * freqs                              # (M,)
        sinc = np.sinc(0.5 * w * tau / math.pi)                # (M,)
        # Σ_j a sinc_j sin(w_j t_m + φ_ij) = sin(w t_m) @ (a sinc cos φ) + cos(w t_m) @ (… sin φ)
        cos_c = (sinc[:, None] * np.cos(road_phases)) * a[None, :]   # (M, 6)
        sin_c = (sinc[:, None] * np.sin(road_phases)) * a[None, :]
        for i in range(0, n, _BLOCK):
            tm = t[i:i + _BLOCK] - 0.5 * tau
            arg = tm[:, None] * w[None, :]
            out[i:i + _BLOCK] += np.sin(arg) @ cos_c + np.cos(arg) @ sin_c
    drawn = {"engine_phases_rad": phases.tolist(), "road_freqs_hz": freqs.tolist()}
    return np.ascontiguousarray(out[:, :3]), np.ascontiguousarray(out[:, 3:]), drawn
