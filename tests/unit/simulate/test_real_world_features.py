"""The "real world" features of a simulated drive: IMU mounting, IMU stamp delay, optimistic
receiver σ, GNSS outlier bursts, a moving start, and their scenario keys and drive.json
declarations.

Deterministic checks compare with an independent computation at float64 precision; the
statistical one (the reported σ) is a two-sided chi-square test with a false-alarm
probability of 1e-6.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import stats

from imunoise.constants import DEG
from imunoise.geo import attitude, earth
from imunoise.nav import config as navcfg
from imunoise.nav.inputs import ImuInput
from imunoise.nav.mounting import Mounting, apply_mounting, axes_matrix
from imunoise.simulate import drive as drv
from imunoise.simulate import scenario as scn
from imunoise.simulate import sensors, to_nav
from imunoise.simulate.reference import integrate_strapdown
from imunoise.simulate.trajectory import Scenario, Segment, Truth, simulate_trajectory
from imunoise.simulate.vibration import Vibration

RATE = 200.0
ALPHA = 1e-6
AXES = "x-back,y-right,z-up"
RPY = (1.5 * DEG, -3.0 * DEG, 2.0 * DEG)


@pytest.fixture(scope="module")
def truth() -> Truth:
    segs = (Segment(10.0, 10.0, 0.0), Segment(6.0, 8.0, 20 * DEG), Segment(8.0, 12.0, 0.0),
            Segment(5.0, 0.0, 0.0))
    return simulate_trajectory(Scenario(segs, heading=0.3, imu_rate_hz=RATE, static_start=5.0,
                                        static_end=2.0))


# ----------------------------------------------------------------------------- mounting

def test_mounting_applied_then_undone_returns_the_body_samples(truth: Truth) -> None:
    body = sensors.imu_from_truth(truth, None, np.random.default_rng(0))
    for output in ("rate", "increment"):
        ref = body if output == "rate" else sensors.imu_from_truth(
            truth, None, np.random.default_rng(0), output="increment")
        imu = sensors.imu_from_truth(truth, None, np.random.default_rng(0), output=output,
                                     mounting_axes=AXES, mounting_rpy=RPY)
        # the declaration the filter gets: nav.mounting's Mounting, built independently
        m = Mounting(axes=AXES, rpy=RPY)
        back = apply_mounting(ImuInput(imu.time, imu.gyro, imu.accel, kind=output), m)
        np.testing.assert_allclose(back.gyro, ref.gyro, rtol=0, atol=1e-12)
        np.testing.assert_allclose(back.accel, ref.accel, rtol=0, atol=1e-12)
        scale = 1.0 if output == "rate" else 1.0 / RATE
        assert np.max(np.abs(imu.accel - ref.accel)) > scale   # the samples did change
    # the sensor axes: at rest, x-back/y-right/z-up: x_s = −x_b, y_s = −y_b, z_s = z_b
    imu = sensors.imu_from_truth(truth, None, np.random.default_rng(0), mounting_axes=AXES)
    np.testing.assert_allclose(imu.accel, body.accel * [-1.0, -1.0, 1.0], rtol=0, atol=1e-15)
    assert imu.accel[0, 2] > 9.7
    # the tilt follows C_bs = R(rpy) P(axes), Rz Ry Rx: C_bs v_s = v_b
    C = attitude.rpy_to_dcm(np.array(RPY)) @ axes_matrix(AXES)
    imu = sensors.imu_from_truth(truth, None, np.random.default_rng(0), mounting_axes=AXES,
                                 mounting_rpy=RPY)
    np.testing.assert_allclose(imu.accel @ C.T, body.accel, rtol=0, atol=1e-12)
    np.testing.assert_allclose(imu.options.C_bs, C, rtol=0, atol=1e-15)


def test_mounting_is_in_the_imu_axes_before_the_sensor_errors(truth: Truth) -> None:
    from imunoise.noise.models import AxisNoise, NoiseModel

    g = AxisNoise("gyro", white=1e-4, turn_on_bias=1e-3)
    a = AxisNoise("accel", white=1e-3, turn_on_bias=1e-2)
    model = NoiseModel.isotropic(g, a, source="t")
    plain = sensors.imu_from_truth(truth, model, np.random.default_rng(4))
    mounted = sensors.imu_from_truth(truth, model, np.random.default_rng(4), mounting_axes=AXES,
                                     mounting_rpy=RPY)
    # same draws (the noise belongs to the IMU's own axes): mounted − C_bsᵀ·truth = plain −
    # truth, channel by channel
    C = mounted.options.C_bs
    ideal = sensors.imu_from_truth(truth, None, np.random.default_rng(4))
    np.testing.assert_allclose(mounted.accel - ideal.accel @ C, plain.accel - ideal.accel,
                               rtol=0, atol=1e-9)
    assert mounted.constants is not None and plain.constants is not None
    np.testing.assert_array_equal(mounted.constants.turn_on_bias, plain.constants.turn_on_bias)


# ----------------------------------------------------------------------------- time stamps

def test_stamp_delay_shifts_only_the_stamps(truth: Truth) -> None:
    ref = sensors.imu_from_truth(truth, None, np.random.default_rng(0))
    imu = sensors.imu_from_truth(truth, None, np.random.default_rng(0), stamp_delay=0.1)
    np.testing.assert_allclose(imu.time, truth.time + 0.1, rtol=0, atol=1e-12)  # late stamps
    np.testing.assert_array_equal(imu.gyro, ref.gyro)       # the sample of true t is unchanged
    np.testing.assert_array_equal(imu.accel, ref.accel)
    # nav.mounting's convention, t_true = t_file + imu_time_offset_s: the offset is −0.1
    m = imu.options.mounting()
    assert m.imu_time_offset_s == -0.1
    back = apply_mounting(ImuInput(imu.time, imu.gyro, imu.accel), m)
    np.testing.assert_allclose(back.time, truth.time, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- GNSS

def test_reported_sigma_is_half_the_true_error_sigma(truth: Truth) -> None:
    g = sensors.gnss_from_truth(truth, np.random.default_rng(21), rate_hz=RATE,
                                sigma_horizontal=1.0, sigma_vertical=2.0, sigma_velocity=0.1,
                                reported_sigma_scale=0.5)
    n = g.time.size
    assert n > 5000
    np.testing.assert_array_equal(g.sigma_enu, np.tile([0.5, 0.5, 1.0], (n, 1)))
    assert g.sigma_v is not None and g.v_enu is not None
    np.testing.assert_array_equal(g.sigma_v, np.full((n, 3), 0.05))
    lo, hi = stats.chi2.ppf([ALPHA / 2, 1 - ALPHA / 2], n)
    for i in range(3):                  # the errors have 2 × the reported σ: χ²_n of e/(2σ_rep)
        x = np.sum((g.error_enu[:, i] / (2.0 * g.sigma_enu[:, i])) ** 2)
        assert lo < x < hi, (i, x / n)
        # ... and not the reported σ itself (x would be ≈ 4n)
        assert np.sum((g.error_enu[:, i] / g.sigma_enu[:, i]) ** 2) > hi
        xv = np.sum(((g.v_enu[:, i] - g.true_v_enu[:, i]) / (2.0 * g.sigma_v[:, i])) ** 2)
        assert lo < xv < hi


def test_outliers_lie_inside_the_window_only(truth: Truth) -> None:
    kw = {"rate_hz": 10.0, "sigma_horizontal": 1.0, "correlation_time": 5.0}
    base = sensors.gnss_from_truth(truth, np.random.default_rng(5), **kw)
    g = sensors.gnss_from_truth(truth, np.random.default_rng(5), outlier_windows=[(12.0, 17.0)],
                                outlier_m=20.0, **kw)
    inside = (g.time >= 12.0) & (g.time <= 17.0)
    np.testing.assert_array_equal(g.outlier, inside)
    assert inside.sum() == 51                                   # 10 Hz, closed window
    extra = g.error_enu - base.error_enu                        # the other errors are the same
    np.testing.assert_array_equal(extra[~inside], 0.0)
    np.testing.assert_allclose(np.hypot(extra[inside, 0], extra[inside, 1]), 20.0, rtol=1e-12)
    np.testing.assert_array_equal(extra[:, 2], 0.0)             # horizontal only
    az = np.arctan2(extra[inside, 1], extra[inside, 0])
    assert np.ptp(np.cos(az)) > 1.0 and np.ptp(np.sin(az)) > 1.0   # random directions
    # the fixes themselves: 20 m off the truth (plus the ordinary error) inside only
    r_meas = earth.lla_to_ecef(g.lat, g.lon, g.h)
    off = np.linalg.norm(r_meas - g.true_r_e, axis=1)
    assert np.all(off[inside] > 20.0 - 5.0) and np.all(off[~inside] < 6.0)
    assert g.to_dict()["n_outliers"] == 51


# ----------------------------------------------------------------------------- moving start

def test_moving_start_drives_from_t0() -> None:
    v0 = 50 / 3.6
    segs = (Segment(20.0, v0, 0.0), Segment(8.0, v0, 10 * DEG), Segment(10.0, 5.0, 0.0))
    sc = Scenario(segs, heading=1.0, imu_rate_hz=RATE, static_start=0.0, static_end=5.0,
                  initial_speed=v0)
    tr = simulate_trajectory(sc)
    assert tr.speed[0] == v0 and tr.breaks[0] != 0             # no jump at t_0: steady state
    np.testing.assert_allclose(tr.v_enu[0], v0 * np.array([math.cos(1.0), math.sin(1.0), 0]),
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(tr.speed[: 20 * 200], v0, rtol=0, atol=1e-9)   # constant
    # truth and IMU consistent from the first sample (row 0: the interval before t_0, driving)
    C_e0 = earth.rot_enu_to_ecef(*sc.origin_lla[:2])
    res = integrate_strapdown(tr.delta_theta_b, tr.delta_v_b, RATE, tr.r_e[0],
                              C_e0 @ tr.v_enu[0], C_e0 @ tr.C_0b[0], breaks=tr.breaks)
    # the 1 cm / 600 s criterion of test_trajectory, scaled by (43/600)²
    assert np.max(np.linalg.norm(res.r_e - tr.r_e, axis=1)) < 0.01 * (43.0 / 600.0) ** 2
    with pytest.raises(Exception, match="initial_speed: a moving start"):
        Scenario(segs, static_start=1.0, initial_speed=v0)


# ----------------------------------------------------------------------------- scenario keys

SCEN = """
name = "rw"
static_start_s = 0
static_end_s = 2
initial_speed_kmh = 36
[origin]
lat_deg = 45.0
lon_deg = 7.0
[imu]
rate_hz = 100
stamp_delay_s = 0.1
mounting_axes = "x-back,y-right,z-up"
mounting_rpy_deg = [1.5, -3.0, 2.0]
[imu.vibration]
rpm = [[0, 1500], [5, 2500]]
harmonics = [1.0, 0.3]
accel_mps2 = [0.1, 0.1, 0.3]
gyro_deg_per_s = [0.1, 0.1, 0.05]
road_accel_mps2 = [0.05, 0.05, 0.1]
road_band_hz = [3, 60]
road_tones = 16
[gnss]
rate_hz = 1
reported_sigma_scale = 0.5
outlier_windows = [[3.0, 5.0]]
outlier_m = 20
[[segment]]
duration_s = 8
speed_kmh = 36
"""


def test_scenario_keys_reach_the_sensors() -> None:
    cfg = scn.loads_scenario(SCEN, "rw.toml")
    assert cfg.scenario.initial_speed == pytest.approx(10.0) and cfg.scenario.static_start == 0
    imu = cfg.imu
    assert imu.stamp_delay == 0.1 and imu.mounting_axes == AXES
    assert imu.mounting_rpy == pytest.approx(RPY)
    assert isinstance(imu.vibration, Vibration)
    assert imu.vibration.rpm == ((0.0, 1500.0), (5.0, 2500.0))
    assert imu.vibration.gyro == pytest.approx((0.1 * DEG, 0.1 * DEG, 0.05 * DEG))
    assert cfg.gnss.reported_sigma_scale == 0.5 and cfg.gnss.outlier_windows == ((3.0, 5.0),)
    d = drv.simulate_drive(cfg, None, 1)
    assert d.gnss is not None and int(d.gnss.outlier.sum()) == 3
    np.testing.assert_allclose(d.imu.time, d.truth.time + 0.1, rtol=0, atol=1e-12)
    # the vibration is there (ideal IMU: sample − C_bsᵀ truth is the vibration alone) and does
    # not bias the truth: its mean over the 8 s drive is below 5 % of its RMS (the bound
    # Σ 2A/(ωT) of its tones; exactly zero over whole periods, test_vibration)
    ideal = np.hstack([d.truth.delta_theta_b, d.truth.delta_v_b]) * d.truth.rate_hz
    C = imu.C_bs
    vib = np.hstack([d.imu.gyro @ C.T, d.imu.accel @ C.T]) - ideal
    rms = np.sqrt(np.mean(vib ** 2, axis=0))
    assert rms[5] > 0.1 and np.all(np.abs(vib.mean(axis=0)) < 0.05 * rms)
    # drive.json's declarations, turned into a nav TOML, give back the same Mounting
    meta = d.to_dict()
    assert meta["nav"]["gnss_sigma_scale"] == 2.0
    run = navcfg.loads_run_config(drv.nav_toml(meta), "nav.toml")
    assert run.nav.gnss_sigma_scale == 2.0
    assert run.mounting.imu_time_offset_s == -0.1
    np.testing.assert_allclose(run.mounting.C_bs, C, rtol=0, atol=1e-14)
    np.testing.assert_allclose(to_nav.mounting_from_drive(d).C_bs, C, rtol=0, atol=0)
    # a drive without declarations needs nothing (identity, scale 1)
    plain = dataclasses.replace(cfg, imu=dataclasses.replace(cfg.imu, stamp_delay=0.0,
                                                             mounting_axes=None,
                                                             mounting_rpy=None))
    assert drv.nav_declarations(plain)["mounting"]["C_bs"] == np.eye(3).tolist()


HOSTILE = [
    ('mounting_axes = "x-back,y-right,z-up"', 'mounting_axes = "x-forward,y-left,z-down"',
     "rw.toml: imu.mounting_axes: .*left-handed"),
    ('mounting_rpy_deg = [1.5, -3.0, 2.0]', 'mounting_rpy_deg = [1.5, -3.0]',
     r"rw.toml: imu.mounting_rpy_deg: expected a list of 3 numbers"),
    ('stamp_delay_s = 0.1', 'stamp_delay_s = "late"',
     "rw.toml: imu.stamp_delay_s: expected a number, got 'late'"),
    ('rpm = [[0, 1500], [5, 2500]]', 'rpm = [[0, 1500], [0, 2500]]',
     r"rw.toml: imu.vibration.rpm\[1\]: times must increase"),
    ('road_tones = 16', 'road_tones = 16\nroad_colour = 1',
     "rw.toml: imu.vibration.road_colour: unknown key"),
    ('accel_mps2 = [0.1, 0.1, 0.3]', 'accel_mps2 = [0.1, -0.1, 0.3]',
     "rw.toml: imu.vibration.accel_mps2: amplitudes must be >= 0"),
    ('road_band_hz = [3, 60]', 'road_band_hz = [60, 3]',
     "rw.toml: imu.vibration.road_band_hz: expected 0 < f_lo < f_hi"),
    ('reported_sigma_scale = 0.5', 'reported_sigma_scale = 0',
     "rw.toml: gnss.reported_sigma_scale: must be > 0"),
    ('outlier_m = 20', 'outlier_m = -20', "rw.toml: gnss.outlier_m: must be >= 0"),
    ('outlier_m = 20', '', "rw.toml: gnss.outlier_m: outlier_windows are given"),
    ('outlier_windows = [[3.0, 5.0]]', 'outlier_windows = [[5.0, 3.0]]',
     r"rw.toml: gnss.outlier_windows\[0\]: expected 0 <= t0 <= t1"),
    ('static_start_s = 0', 'static_start_s = 5',
     "rw.toml: initial_speed_kmh: a moving start needs static_start_s = 0"),
    ('initial_speed_kmh = 36', 'initial_speed_kmh = 36\ninitial_speed_mps = 10',
     "rw.toml: initial_speed_kmh: give at most one"),
]


@pytest.mark.parametrize(("old", "new", "match"), HOSTILE)
def test_scenario_errors_name_the_file_and_the_field(old: str, new: str, match: str) -> None:
    assert old in SCEN
    with pytest.raises(scn.ScenarioError, match=match):
        scn.loads_scenario(SCEN.replace(old, new), "rw.toml")
