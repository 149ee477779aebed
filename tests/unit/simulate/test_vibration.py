"""Engine and road vibration (imunoise.simulate.vibration): closed-form checks.

The interval mean of a sinusoid is compared with its analytic integral, the vibration with the
sum of its drawn components integrated analytically, the zero mean over whole periods to
rounding; the statistical check (road RMS) has a deterministic bound (the cross terms of a
multisine average out as 1/(Δω T)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from imunoise.errors import InputError
from imunoise.simulate.vibration import (
    Vibration,
    interval_mean_sin,
    rpm_phase,
    vibration_means,
)

RATE = 200.0
TAU = 1.0 / RATE


def _analytic_mean(a: float, w: float, phi: float, t0: float, t1: float) -> float:
    """(1/(t1 − t0)) ∫ a sin(w t + φ) dt, the closed form."""
    return a * (math.cos(w * t0 + phi) - math.cos(w * t1 + phi)) / (w * (t1 - t0))


@pytest.mark.parametrize("f_hz", [3.0, 57.3, 99.0, 150.0, 200.0, 260.0, 401.7])
def test_interval_mean_of_a_sinusoid_is_the_analytic_integral(f_hz: float) -> None:
    w, a, phi = 2 * math.pi * f_hz, 0.7, 0.4
    tk = np.arange(1, 200) * TAU + 12.345          # interval ends
    got = interval_mean_sin(a, w, w * (tk - TAU / 2) + phi, TAU)
    want = np.array([_analytic_mean(a, w, phi, t - TAU, t) for t in tk])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    if f_hz == 200.0:                               # one whole period per sample: zero
        assert np.max(np.abs(got)) < 1e-12
    if f_hz == 150.0:                               # above Nyquist: attenuated by the sinc
        assert np.max(np.abs(got)) <= a * abs(math.sin(math.pi * 150 / 200)
                                              / (math.pi * 150 / 200)) + 1e-12


def test_engine_vibration_is_the_analytic_interval_mean() -> None:
    vib = Vibration(rpm=2400.0, order=2.0, harmonics=(1.0, 0.4, 0.15),
                    accel=(0.1, 0.2, 0.3), gyro=(0.01, 0.02, 0.005))
    t = np.arange(0, 2001) * TAU
    g, a, drawn = vibration_means(vib, t, RATE, np.random.default_rng(3))
    phases = np.array(drawn["engine_phases_rad"])             # (harmonics, 6)
    amp = np.array([*vib.gyro, *vib.accel])
    f = 2.0 * 2400.0 / 60.0                                    # 80 Hz firing frequency
    want = np.zeros((t.size, 6))
    for j, rel in enumerate(vib.harmonics, start=1):
        w = 2 * math.pi * j * f
        for i in range(6):
            want[:, i] += [_analytic_mean(rel * amp[i], w, phases[j - 1, i], tk - TAU, tk)
                           for tk in t]
    np.testing.assert_allclose(np.hstack([g, a]), want, rtol=0, atol=1e-12)
    # the 3rd harmonic (240 Hz) is above the 100 Hz Nyquist frequency: it aliases to 40 Hz


def test_vibration_is_zero_mean_over_whole_periods() -> None:
    # 3000 rpm, order 2: 100 Hz firing, harmonics 200 and 300 Hz; 1 s holds whole periods of
    # every one, so the sum of the interval means (∝ the integral over the span) is 0
    vib = Vibration(rpm=3000.0, harmonics=(1.0, 0.5, 0.2), accel=(0.3, 0.3, 0.6),
                    gyro=(0.01, 0.01, 0.01))
    t = 5.0 + np.arange(1, 201) * TAU
    g, a, _ = vibration_means(vib, t, RATE, np.random.default_rng(0))
    assert np.max(np.abs(np.hstack([g, a]).sum(axis=0))) < 1e-12
    assert np.max(np.abs(a)) > 0.1                              # not trivially zero


def test_road_noise_is_zero_mean_and_has_its_rms() -> None:
    rms = (0.1, 0.2, 0.3)
    vib = Vibration(road_accel=rms, road_gyro=(0.01, 0.02, 0.03), road_band_hz=(5.0, 40.0),
                    road_tones=64)
    rate = 1000.0                                   # band ≪ Nyquist: the sinc is ≈ 1
    t = np.arange(1, 120001) / rate                 # 120 s
    g, a, drawn = vibration_means(vib, t, rate, np.random.default_rng(7))
    f = np.array(drawn["road_freqs_hz"])
    assert f.size == 64 and f.min() >= 5.0 and f.max() <= 40.0
    # mean: |Σ_j a_j ∫ sin| / T ≤ Σ_j 2 a_j / (ω_j T)
    T = t[-1]
    for col, r in zip(a.T, rms, strict=True):
        bound = np.sum(2 * math.sqrt(2 / 64) * r / (2 * math.pi * f)) / T
        assert abs(col.mean()) <= bound
    # RMS: Σ a_j²/2 = RMS² up to the sinc (≥ 0.997 at 40 Hz) and the cross terms (≲ 1 / (Δω T)
    # with the frequencies a few 0.1 Hz apart: a few %)
    np.testing.assert_allclose(np.sqrt(np.mean(a**2, axis=0)), rms, rtol=0.05)
    np.testing.assert_allclose(np.sqrt(np.mean(g**2, axis=0)), (0.01, 0.02, 0.03), rtol=0.05)


def test_rpm_profile_phase_is_the_exact_integral() -> None:
    pts = ((0.0, 1000.0), (10.0, 3000.0), (20.0, 3000.0), (25.0, 800.0))
    t = np.array([-2.0, 0.0, 5.0, 10.0, 15.0, 22.5, 25.0, 30.0])
    rev = rpm_phase(pts, t) / (2 * math.pi) * 60.0          # ∫ rpm dt (rev·60)
    # trapezoids of the piecewise-linear rpm, constant outside
    want = [-2 * 1000.0, 0.0, 5 * (1000 + 2000) / 2, 10 * 2000.0, 20000 + 5 * 3000,
            20000 + 30000 + 2.5 * (3000 + 1900) / 2, 20000 + 30000 + 5 * 1900,
            20000 + 30000 + 9500 + 5 * 800]
    np.testing.assert_allclose(rev, want, rtol=1e-13, atol=1e-9)
    vib = Vibration(rpm=pts, order=2.0)
    np.testing.assert_allclose(vib.firing_hz([5.0, 30.0]), [2 * 2000 / 60, 2 * 800 / 60])


def test_vibration_rejects_bad_values() -> None:
    with pytest.raises(InputError, match=r"rpm\[1\]: times must increase"):
        Vibration(rpm=((0.0, 1000.0), (0.0, 2000.0)))
    with pytest.raises(InputError, match=r"accel\[2\]: must be >= 0"):
        Vibration(accel=(0.1, 0.1, -0.1))
    with pytest.raises(InputError, match="road_band_hz"):
        Vibration(road_band_hz=(50.0, 10.0))
    with pytest.raises(InputError, match="road_tones"):
        Vibration(road_tones=0)
    with pytest.raises(InputError, match="order"):
        Vibration(order=0.0)
