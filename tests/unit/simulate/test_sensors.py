"""Sensor readings of a simulated drive: IMU, GNSS, wheel speeds, steering angle.

Statistical checks use chi-square or normal bounds with a stated false-alarm probability per
assertion (ALPHA, or 5.7e-7 for a 5-σ normal bound); deterministic checks compare with an
independent computation from the truth at the precision of float64.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from scipy import stats

from imunoise.constants import DEG
from imunoise.errors import InputError
from imunoise.geo import earth
from imunoise.noise.models import AxisNoise, NoiseModel
from imunoise.simulate import sensors
from imunoise.simulate.trajectory import Scenario, Segment, Truth, simulate_trajectory

#: False-alarm probability of each two-sided chi-square test.
ALPHA = 1e-6
RATE = 200.0


def _chi2_ok(sum_sq: float, dof: int, sigma: float) -> bool:
    """Two-sided test that ``sum_sq / sigma²`` is a chi-square(dof) draw (false alarm ALPHA)."""
    x = sum_sq / sigma**2
    return bool(stats.chi2.ppf(ALPHA / 2, dof) < x < stats.chi2.ppf(1 - ALPHA / 2, dof))


@pytest.fixture(scope="module")
def truth() -> Truth:
    """60 s static, forward with turns, a stop and a reverse at full lock: 95 s at 200 Hz."""
    segs = (Segment(10.0, 10.0, 0.0), Segment(6.0, 8.0, 20 * DEG), Segment(8.0, 12.0, 0.0),
            Segment(6.0, 0.0, -35 * DEG), Segment(8.0, -2.0, -35 * DEG),
            Segment(7.0, 5.0, 10 * DEG))
    sc = Scenario(segs, heading=0.7, imu_rate_hz=RATE, static_start=40.0, static_end=10.0)
    return simulate_trajectory(sc)


# ------------------------------------------------------------------------------------- IMU

def test_ideal_imu_is_the_interval_mean(truth: Truth) -> None:
    imu = sensors.imu_from_truth(truth, None, np.random.default_rng(0))
    # eq. 122: the sample is the interval mean Δθ/τ_s, computed as Δθ · rate (exactly)
    np.testing.assert_array_equal(imu.gyro, truth.delta_theta_b * truth.rate_hz)
    np.testing.assert_array_equal(imu.accel, truth.delta_v_b * truth.rate_hz)
    np.testing.assert_array_equal(imu.time, truth.time)
    assert imu.constants is None and imu.source == "ideal" and imu.units == ("rad/s", "m/s^2")
    inc = sensors.imu_from_truth(truth, None, np.random.default_rng(0), output="increment")
    np.testing.assert_array_equal(inc.gyro, truth.delta_theta_b)
    np.testing.assert_array_equal(inc.accel, truth.delta_v_b)
    assert inc.units == ("rad", "m/s") and inc.columns[0] == "dtheta_x"
    assert not imu.gyro.flags.writeable


def _model(**kw: Any) -> NoiseModel:
    g = {k[2:]: v for k, v in kw.items() if k.startswith("g_")}
    a = {k[2:]: v for k, v in kw.items() if k.startswith("a_")}
    return NoiseModel.isotropic(AxisNoise("gyro", **g), AxisNoise("accel", **a), source="test")


def test_static_mean_is_the_turn_on_bias(truth: Truth) -> None:
    n_w, a_w = 0.003 * DEG, 1e-3                      # rad/s/√Hz, m/s²/√Hz
    model = _model(g_white=n_w, g_turn_on_bias=0.2 * DEG, a_white=a_w, a_turn_on_bias=0.02)
    imu = sensors.imu_from_truth(truth, model, np.random.default_rng(3))
    assert imu.constants is not None
    b0 = imu.constants.turn_on_bias
    assert np.all(b0 != 0.0) and np.all(imu.constants.scale_factor == 0.0)
    static = truth.time < 39.0                        # the static start (40 s), at rest
    n = int(static.sum())
    err = np.column_stack([imu.gyro - truth.delta_theta_b * RATE,
                           imu.accel - truth.delta_v_b * RATE])[static]
    # mean of n white samples of σ = N √rate has σ_mean = N √(rate / n); 5σ: false alarm 5.7e-7
    sig = np.repeat([n_w, a_w], 3) * math.sqrt(RATE / n)
    assert np.all(np.abs(err.mean(axis=0) - b0) < 5.0 * sig)
    # and the biases are drawn with their σ: |b0| < 5σ
    assert np.all(np.abs(b0) < 5.0 * np.repeat([0.2 * DEG, 0.02], 3))
    d = imu.constants.to_dict()
    assert d["turn_on_bias"]["gyro_x"] == b0[0] and set(d) == {"turn_on_bias", "scale_factor"}


def test_scale_factor_multiplies_the_truth(truth: Truth) -> None:
    model = _model(g_scale_factor=1e-3, a_scale_factor=2e-3)
    imu = sensors.imu_from_truth(truth, model, np.random.default_rng(5))
    assert imu.constants is not None
    s = imu.constants.scale_factor
    assert np.all(s != 0.0)
    np.testing.assert_allclose(imu.gyro, truth.delta_theta_b * RATE * (1 + s[:3]), rtol=1e-15,
                               atol=0)
    np.testing.assert_allclose(imu.accel, truth.delta_v_b * RATE * (1 + s[3:]), rtol=1e-15,
                               atol=0)
    off = sensors.imu_from_truth(truth, model, np.random.default_rng(5), scale_factor=False)
    np.testing.assert_array_equal(off.gyro, truth.delta_theta_b * RATE)


def test_quantizer_keeps_the_integral_within_one_quantum(truth: Truth) -> None:
    q_g, q_a = 1e-5, 1e-4                               # Q: rad, m/s
    model = _model(g_quantization=q_g, a_quantization=q_a)
    imu = sensors.imu_from_truth(truth, model, np.random.default_rng(1), output="increment")
    step = np.repeat([q_g, q_a], 3) * math.sqrt(12.0)   # quantum S = Q √12
    out = np.column_stack([imu.gyro, imu.accel])
    k = np.rint(out / step)
    np.testing.assert_allclose(out, k * step, rtol=1e-12, atol=0)  # whole quanta
    true = np.column_stack([truth.delta_theta_b, truth.delta_v_b])
    # defining property of the integrating quantizer: 0 <= Σtrue − Σout < S (plus rounding)
    lag = np.cumsum(true, axis=0) - np.cumsum(out, axis=0)
    assert np.all(lag > -1e-9 * step) and np.all(lag < step * (1 + 1e-9))
    raw = sensors.imu_from_truth(truth, model, np.random.default_rng(1), quantize=False)
    np.testing.assert_array_equal(raw.gyro, truth.delta_theta_b * RATE)


def test_imu_seed_determinism_and_increments(truth: Truth) -> None:
    model = _model(g_white=1e-4, g_bias_instability=1e-5, a_white=1e-3, a_random_walk=1e-5)
    a = sensors.imu_from_truth(truth, model, np.random.default_rng(9))
    b = sensors.imu_from_truth(truth, model, np.random.default_rng(9))
    c = sensors.imu_from_truth(truth, model, np.random.default_rng(10))
    np.testing.assert_array_equal(a.gyro, b.gyro)
    assert not np.array_equal(a.gyro, c.gyro)
    inc = sensors.imu_from_truth(truth, model, np.random.default_rng(9), output="increment")
    np.testing.assert_allclose(inc.gyro, a.gyro / RATE, rtol=1e-15, atol=0)
    with pytest.raises(InputError, match="output"):
        sensors.imu_from_truth(truth, model, np.random.default_rng(9), output="phase")
    with pytest.raises(InputError, match="rng"):
        sensors.imu_from_truth(truth, model, 9)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------ GNSS

def _enu_error(g: sensors.GnssData) -> np.ndarray:
    """Measured − true antenna position in the local ENU frame at the antenna (independent)."""
    r = earth.lla_to_ecef(g.lat, g.lon, g.h)
    c = earth.rot_enu_to_ecef(g.true_lla[:, 0], g.true_lla[:, 1])
    out: np.ndarray = np.einsum("kji,kj->ki", c, r - g.true_r_e)
    return out


def test_gnss_white_noise_statistics(truth: Truth) -> None:
    sh, sv, svel = 0.7, 1.3, 0.08
    g = sensors.gnss_from_truth(truth, np.random.default_rng(11), rate_hz=100.0,
                                sigma_horizontal=sh, sigma_vertical=sv, sigma_velocity=svel)
    err = _enu_error(g)
    # the ECEF offset and the round trip through lat/lon/h are exact to ~1e-8 m
    np.testing.assert_allclose(err, g.error_enu, rtol=0, atol=1e-7)
    m = err.shape[0]
    assert m == truth.n // 2 + (truth.n % 2)          # every second IMU epoch
    for j, s in enumerate((sh, sh, sv)):               # known zero mean: chi-square(m)
        assert _chi2_ok(float(np.sum(err[:, j] ** 2)), m, s), j
    assert g.v_enu is not None and g.sigma_v is not None
    verr = g.v_enu - g.true_v_enu
    for j in range(3):
        assert _chi2_ok(float(np.sum(verr[:, j] ** 2)), m, svel), j
    np.testing.assert_array_equal(g.sigma_enu, np.tile([sh, sh, sv], (m, 1)))
    np.testing.assert_array_equal(g.sigma_v, np.full((m, 3), svel))
    # white: lag-1 correlation within 5/√m of 0 (false alarm 5.7e-7)
    r1 = np.corrcoef(err[:-1, 0], err[1:, 0])[0, 1]
    assert abs(r1) < 5.0 / math.sqrt(m)


def test_gnss_gauss_markov_correlation(truth: Truth) -> None:
    tau_c = 0.5
    g = sensors.gnss_from_truth(truth, np.random.default_rng(12), rate_hz=100.0,
                                correlation_time=tau_c, velocity=False)
    assert g.v_enu is None and g.sigma_v is None
    m = g.time.size
    phi = math.exp(-0.01 / tau_c)
    for j in range(3):
        e = g.error_enu[:, j]
        r1 = float(np.sum(e[:-1] * e[1:]) / np.sum(e * e))
        # AR(1) lag-1 estimator: std ≈ √((1 − φ²)/m); 5σ (false alarm 5.7e-7)
        assert abs(r1 - phi) < 5.0 * math.sqrt((1 - phi**2) / m), (j, r1, phi)


def test_gnss_outages_and_fix_times(truth: Truth) -> None:
    windows = ((10.0, 20.5), (50.25, 50.25), (80.0, 1e9))
    g = sensors.gnss_from_truth(truth, np.random.default_rng(0), rate_hz=4.0, outages=windows)
    grid = np.arange(0, truth.n, 50) / RATE
    inside = np.zeros(grid.size, dtype=bool)
    for a, b in windows:
        inside |= (grid >= a) & (grid <= b)
    np.testing.assert_allclose(g.time, grid[~inside], rtol=0, atol=1e-12)
    for a, b in windows:
        assert not np.any((g.time >= a) & (g.time <= b))
    np.testing.assert_array_equal(g.index, np.rint(g.time * RATE).astype(int))
    with pytest.raises(InputError, match="rate_hz: 3 Hz must divide the IMU rate 200 Hz"):
        sensors.gnss_from_truth(truth, np.random.default_rng(0), rate_hz=3.0)
    with pytest.raises(InputError, match=r"outages\[0\]: end"):
        sensors.gnss_from_truth(truth, np.random.default_rng(0), outages=[(5.0, 4.0)])
    with pytest.raises(InputError, match="sigma_vertical: must be >= 0"):
        sensors.gnss_from_truth(truth, np.random.default_rng(0), sigma_vertical=-1.0)


def test_gnss_lever_arm_is_exact(truth: Truth) -> None:
    arm = np.array([0.4, -0.3, 1.2])
    g = sensors.gnss_from_truth(truth, np.random.default_rng(0), rate_hz=200.0,
                                sigma_horizontal=0.0, sigma_vertical=0.0, sigma_velocity=0.0,
                                lever_arm_b=arm)
    lat0, lon0, _ = truth.scenario.origin_lla
    c_e0 = earth.rot_enu_to_ecef(lat0, lon0)
    want = truth.r_e + (truth.C_0b @ arm) @ c_e0.T     # r_P + C_e0 C_0b r
    got = earth.lla_to_ecef(g.lat, g.lon, g.h)
    # ecef_to_lla round trip: < 2e-9 m at the surface (nav.earth docstring); 1e-8 m margin
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-8)
    # velocity: central differences of the antenna position in frame 0, rotated into the local
    # ENU at the antenna. Their error is τ²/6 |d³p/dt³|, estimated from the third differences
    # of p next to each epoch (x2 margin), plus 1e-7 m/s for rounding (|p| ~ 100 m).
    p0 = truth.p_enu + truth.C_0b @ arm
    v0 = (p0[2:] - p0[:-2]) * (RATE / 2.0)
    c_ea = earth.rot_enu_to_ecef(g.true_lla[1:-1, 0], g.true_lla[1:-1, 1])
    v_loc = np.einsum("kji,kj->ki", c_ea, v0 @ c_e0.T)
    d3 = np.abs(np.diff(p0, 3, axis=0)).max(axis=1) * RATE**3      # at epochs k + 1.5
    jerk = np.maximum(np.concatenate([[d3[0]], d3]), np.concatenate([d3, [d3[-1]]]))
    tol = 2.0 * jerk[: truth.n - 2] / (6.0 * RATE**2) + 1e-7
    smooth = np.ones(truth.n - 2, dtype=bool)
    for b in truth.breaks:                             # rates jump at reference changes
        smooth[max(b - 4, 0):b + 3] = False
    err = np.abs(g.true_v_enu[1:-1] - v_loc).max(axis=1)
    assert np.all(err[smooth] < tol[smooth]), float(np.max(err[smooth] / tol[smooth]))
    assert g.v_enu is not None
    np.testing.assert_array_equal(g.v_enu, g.true_v_enu)
    # zero lever arm: the antenna is P, whose local ENU velocity the truth holds
    g0 = sensors.gnss_from_truth(truth, np.random.default_rng(0), rate_hz=200.0,
                                 sigma_horizontal=0.0, sigma_vertical=0.0, sigma_velocity=0.0)
    np.testing.assert_allclose(g0.true_v_enu, truth.v_enu_local, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------- wheels

def test_wheel_speeds_are_interval_means(truth: Truth) -> None:
    w = sensors.wheels_from_truth(truth, np.random.default_rng(0), rate_hz=20.0, sigma=0.0)
    m = 10
    d = truth.wheel_distance
    idx = np.arange(m, truth.n, m)
    np.testing.assert_array_equal(w.speed, (d[idx] - d[idx - m]) / (m / RATE))
    np.testing.assert_array_equal(w.speed, w.true_speed)
    np.testing.assert_array_equal(w.time, truth.time[idx])
    # independent: trapezoid mean of the instantaneous wheel speeds; its error per IMU step is
    # ≤ τ²/12 max|v''| = max|Δ²v|/12; ×2 margin, plus the RK4 distance error (≪ 1e-9 m/s)
    v = truth.wheel_speed
    trap = np.add.reduceat(0.5 * (v[1:] + v[:-1]), np.arange(0, truth.n - 1, m), axis=0)[
        : idx.size] / m
    tol = 2.0 * np.max(np.abs(np.diff(v, 2, axis=0))) / 12.0 + 1e-9
    smooth = np.ones(idx.size, dtype=bool)
    for b in truth.breaks:                             # steps of the rate inside the interval
        smooth[(idx - m < b) & (b <= idx)] = False
    np.testing.assert_allclose(w.speed[smooth], trap[smooth], rtol=0, atol=tol)
    assert np.any(w.speed < -0.5)                      # the reverse is there
    assert w.ticks is None and w.wheels == ("FL", "FR", "BL", "BR")


def test_tick_quantization_bounds(truth: Truth) -> None:
    n_t, dt = 48, 0.02
    eps = (0.01, -0.02, 0.003, 0.0)
    w = sensors.wheels_from_truth(truth, np.random.default_rng(0), rate_hz=50.0, sigma=0.0,
                                  ticks_per_rev=n_t, radius_scale_error=eps)
    r0 = truth.scenario.vehicle.wheel_radius
    tick = 2.0 * math.pi * r0 / n_t                    # distance per tick at the nominal radius
    idx = np.arange(4, truth.n, 4)
    indicated = truth.wheel_distance[idx] / (1.0 + np.array(eps))   # d / (1 + ε)
    counted = np.cumsum(w.speed * dt, axis=0)          # Σ speed·Δt: the reported distance
    err = indicated - counted
    # defining property: the counter lags the indicated distance by less than one tick
    assert np.all(err > -1e-9) and np.all(err < tick * (1 + 1e-12))
    # each interval: at most one tick of error on Δd
    per = w.speed * dt - w.true_speed * dt / (1.0 + np.array(eps))
    assert np.all(np.abs(per) < tick * (1 + 1e-12))
    assert w.ticks is not None
    np.testing.assert_array_equal(np.diff(w.ticks, axis=0),
                                  np.rint(w.speed[1:] * dt / tick).astype(np.int64))


def test_radius_scale_error_scales_speeds(truth: Truth) -> None:
    eps = np.array([0.02, -0.01, 0.005, -0.03])
    w0 = sensors.wheels_from_truth(truth, np.random.default_rng(0), sigma=0.0)
    w1 = sensors.wheels_from_truth(truth, np.random.default_rng(0), sigma=0.0,
                                   radius_scale_error=eps)
    # true radius (1 + ε) R0, the sensor assumes R0: v_reported = v / (1 + ε)
    np.testing.assert_allclose(w1.speed, w0.speed / (1.0 + eps), rtol=1e-14, atol=1e-15)
    with pytest.raises(InputError, match=r"radius_scale_error\[2\]: must be > -1"):
        sensors.wheels_from_truth(truth, np.random.default_rng(0),
                                  radius_scale_error=(0, 0, -1.0, 0))


def test_wheel_noise_subset_unsigned_and_steering(truth: Truth) -> None:
    sigma = 0.05
    w = sensors.wheels_from_truth(truth, np.random.default_rng(4), rate_hz=100.0, sigma=sigma,
                                  wheels=("BR", "bl"))
    assert w.wheels == ("BR", "BL") and w.speed.shape[1] == 2
    err = w.speed - w.true_speed
    assert _chi2_ok(float(np.sum(err**2)), err.size, sigma)
    full = sensors.wheels_from_truth(truth, np.random.default_rng(4), rate_hz=100.0, sigma=0.0)
    np.testing.assert_array_equal(w.true_speed, full.true_speed[:, [3, 2]])
    # unsigned: magnitude; equal to |signed| where the wheel does not reverse in the interval
    u = sensors.wheels_from_truth(truth, np.random.default_rng(4), rate_hz=100.0, sigma=0.0,
                                  signed=False)
    assert np.all(u.speed >= 0.0)
    np.testing.assert_allclose(u.speed, np.abs(full.speed), rtol=1e-12, atol=1e-9)
    # steering: exact without errors; rounded to the LSB; noise with its σ
    idx = np.arange(2, truth.n, 2)
    np.testing.assert_array_equal(full.steer, truth.steer[idx])
    lsb = 0.1 * DEG
    q = sensors.wheels_from_truth(truth, np.random.default_rng(4), rate_hz=100.0, steer_lsb=lsb)
    np.testing.assert_allclose(q.steer, np.round(q.steer / lsb) * lsb, rtol=0, atol=1e-15)
    assert np.all(np.abs(q.steer - truth.steer[idx]) <= lsb / 2 * (1 + 1e-12))
    s = sensors.wheels_from_truth(truth, np.random.default_rng(4), rate_hz=100.0,
                                  steer_sigma=0.01)
    e = s.steer - s.true_steer
    assert _chi2_ok(float(np.sum(e**2)), e.size, 0.01)
    assert np.abs(truth.steer).max() > 34.9 * DEG        # the full lock is exercised


@pytest.mark.parametrize(("kw", "msg"), [
    ({"rate_hz": 30.0}, "rate_hz: 30 Hz must divide the IMU rate"),
    ({"rate_hz": -1.0}, "rate_hz: must be > 0"),
    ({"sigma": float("nan")}, "sigma: must be a finite number"),
    ({"ticks_per_rev": 4.5}, "ticks_per_rev: expected an integer"),
    ({"wheels": ("FL", "XX")}, "wheels: expected distinct names"),
    ({"wheels": ("FL", "FL")}, "wheels: expected distinct names"),
    ({"steer_lsb": True}, "steer_lsb: expected a number"),
    ({"signed": 1}, "signed: expected true or false"),
])
def test_wheel_options_are_checked(truth: Truth, kw: dict[str, Any], msg: str) -> None:
    with pytest.raises(InputError, match=msg):
        sensors.wheels_from_truth(truth, np.random.default_rng(0), **kw)
