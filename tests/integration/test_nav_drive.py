"""Slow tests of the navigation filter on simulated data (moved from tests/unit/nav/test_ekf.py):
the static alignment's attitude errors against the bias model, and a drive started from a given
initial state while moving."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from scipy.stats import chi2

from imunoise.constants import DEG, OMEGA_EARTH
from imunoise.geo import attitude, earth
from imunoise.nav.filter import ekf
from imunoise.noise.models import AxisNoise, NoiseModel
from imunoise.simulate import to_nav
from tests.nav_helpers import static_imu


def test_static_alignment_errors_follow_the_bias_model() -> None:
    """Leveling and gyro-compassing absorb the biases exactly as the P0 correlation says:
    δψ_N = −(Cδf)_E/g, δψ_E = (Cδf)_N/g, δψ_D = −((Cδω)_E + Ω sin L δψ_N)/(Ω cos L)."""
    lla = np.array([0.8, 0.2, 250.0])
    C = attitude.rpy_to_dcm([2.0 * DEG, -3.0 * DEG, 120.0 * DEG])
    b_a, b_g = np.array([2e-3, -3e-3, 1e-3]), np.array([2e-8, -3e-8, 1e-8])
    good = NoiseModel.isotropic(AxisNoise("gyro", white=1e-10, turn_on_bias=3e-8),
                                AxisNoise("accel", white=1e-5, turn_on_bias=3e-3))
    imu = static_imu(C, lla, b_a, b_g)
    gnss = ekf.GnssInput([0.0, 10.0], np.tile(lla, (2, 1)), np.full((2, 3), 0.5))
    cfg = ekf.NavConfig(body_frame="frd", align_s=10.0, zupt=False, nhc=False)
    res = ekf.run(imu, good, cfg, gnss)
    assert res.init_method == "static_gyrocompass"
    est = attitude.rpy_to_dcm(res.rpy[0])
    dpsi = attitude.dcm_to_rotvec(est @ C.T)
    g = float(earth.normal_gravity(lla[0], lla[2]))
    cf, cw = C @ b_a, C @ b_g
    want_n, want_e = -cf[1] / g, cf[0] / g
    want_d = -(cw[1] + OMEGA_EARTH * math.sin(lla[0]) * want_n) / (OMEGA_EARTH * math.cos(lla[0]))
    # first order in b/g ≈ 4e-4 and b_g/Ω ≈ 5e-4: second-order terms ≲ 1e-6 rad
    np.testing.assert_allclose(dpsi, [want_n, want_e, want_d], atol=2e-6)
    # the heading 1σ of P0 is attitude.gyrocompass's prediction √((σ_g/(Ω cos L))² +
    # (tan L σ_a/g)²) (the white-noise term, 1e-10/√10 s/(Ω cos L) ≈ 6e-7, is negligible)
    want = math.hypot(3e-8 / (OMEGA_EARTH * math.cos(lla[0])), math.tan(lla[0]) * 3e-3 / g)
    assert res.sigma_att[0, 2] == pytest.approx(want, rel=1e-3)


@pytest.fixture(scope="module")
def drive_run() -> tuple[Any, None, None]:
    """The urban_block drive of tests/unit/nav/test_ekf.py (white GNSS errors, seed 7)."""
    from imunoise.simulate.drive import load_noise_model, simulate_drive
    from imunoise.simulate.scenario import load_scenario

    cfg_d = load_scenario("urban_block")
    cfg_d = dataclasses.replace(cfg_d, gnss=dataclasses.replace(cfg_d.gnss,
                                                                correlation_time=0.0))
    return simulate_drive(cfg_d, load_noise_model("adis16465-1"), 7), None, None


def test_drive_from_a_given_initial_state(drive_run: tuple[Any, None, None]) -> None:
    """Start at t = 100 s while moving, from the truth with the stated 1σ."""
    from imunoise.nav.config import config_from_drive

    drive, _, _ = drive_run
    d = drive
    t0 = 100.0
    tr0 = to_nav.truth_from_drive(d).at([t0])
    init = ekf.InitialState(t0, tr0.lla[0], tr0.v_ned[0], tr0.rpy_ned[0],
                            sigma_nav=[0.5] * 3 + [0.05] * 3 + [0.5 * DEG] * 2 + [1.0 * DEG])
    g = d.gnss
    gnss = ekf.GnssInput(g.time, np.column_stack([g.lat, g.lon, g.h]), g.sigma_enu, g.v_enu,
                         g.sigma_v)
    imu = ekf.ImuInput(d.imu.time, d.imu.gyro, d.imu.accel)
    w = d.wheels
    spd = np.full((w.time.size, 4), np.nan)
    for i, name in enumerate(w.wheels):
        spd[:, ("FL", "FR", "BL", "BR").index(name)] = w.speed[:, i]
    wheels = ekf.WheelInput(w.time, spd)
    # GNSS + NHC + ZUPT/ZARU; the wheels only tell standstill (an IMU-only detector cannot see
    # the simulator's exponentially creeping stops, see imunoise.nav.filter.align)
    res = ekf.run(imu, d.model, config_from_drive(d, wheel_config="none"), gnss, wheels,
                  initial=init)
    assert res.init_method == "given" and res.time[0] == pytest.approx(t0)
    assert res.static_detector == "wheels" and res.stat("zupt").n_accepted > 0
    truth = to_nav.truth_from_drive(d).at(res.time)
    e = earth.lla_to_ned(*res.lla[-1], *truth.lla[-1])[:2]
    assert float(e @ np.linalg.solve(res.P_pos[-1][:2, :2], e)) <= chi2.ppf(0.9973, 2)
    assert res.stat("wheels").n_accepted == 0 and res.stat("gnss_pos").n_accepted > 250
