"""Tests of the tricycle trajectory generator and the reference strapdown integrator.

The central proof: integrating the ideal IMU increments of a 10-minute 200 Hz drive with the
independent ECEF reference mechanization reproduces the truth to < 1 cm. Everything else is
checked against closed forms of the model (tricycle, Ackermann, first-order lags, steady
suspension) or against finite differences with a truncation bound estimated from the data
(5th differences), never against numbers produced by the code under test.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from imunoise.constants import DEG, OMEGA_EARTH, WGS84_A, WGS84_F, WGS84_GAMMA_E
from imunoise.errors import InputError
from imunoise.geo import earth, kernels
from imunoise.simulate.reference import integrate_strapdown
from imunoise.simulate.trajectory import Scenario, Segment, Truth, Vehicle, simulate_trajectory

EPS = float(np.finfo(float).eps)
GAMMA_POLE = 9.8321849378  # WGS84 normal gravity at the pole, m/s² (NIMA TR8350.2 table 3.4)
RATE = 200.0
TAU = 1.0 / RATE

# A 10-minute drive: accelerations, turns both ways, braking, stops, reverse, a fast bend.
DRIVE = (
    Segment(15, 10.0, 0.0), Segment(10, 10.0, 0.15), Segment(10, 15.0, 0.0),
    Segment(8, 15.0, -0.1), Segment(12, 0.0, 0.0), Segment(6, 0.0, 0.0),
    Segment(8, -3.0, 0.3), Segment(5, 0.0, -0.2), Segment(20, 20.0, 0.0),
    Segment(15, 20.0, 0.05), Segment(12, 8.0, -0.3), Segment(10, 8.0, 0.3),
    Segment(25, 25.0, 0.0), Segment(10, 25.0, -0.04), Segment(15, 5.0, 0.0),
    Segment(20, 12.0, 0.2), Segment(30, 14.0, -0.02), Segment(15, 0.0, 0.0),
    Segment(10, 6.0, 0.5), Segment(10, 6.0, -0.5), Segment(40, 18.0, 0.01),
    Segment(20, 18.0, -0.08), Segment(30, 10.0, 0.0), Segment(15, 0.0, 0.0),
    Segment(12, -2.0, -0.25), Segment(8, 0.0, 0.0), Segment(40, 22.0, 0.0),
    Segment(25, 22.0, 0.03), Segment(30, 16.0, -0.06), Segment(74, 0.0, 0.0),
)
DRIVE_STATIC = (30.0, 10.0)


@pytest.fixture(scope="module")
def drive() -> Truth:
    """The 10-minute drive at the default settings (one RK4 step per IMU step)."""
    sc = Scenario(DRIVE, static_start=DRIVE_STATIC[0], static_end=DRIVE_STATIC[1])
    assert sc.duration == pytest.approx(600.0)
    return simulate_trajectory(sc)


@pytest.fixture(scope="module")
def drive_fine() -> Truth:
    """The same drive with 8 RK4 substeps: its samples lie on a smooth curve to O(h⁴)/8⁴.

    Finite-difference and quadrature checks compare derivatives of the samples with the
    analytic outputs; with one substep the O(h⁴) offset of the RK4 samples from the exact
    solution (backward error analysis: the samples solve a modified ODE) can exceed the FD
    truncation where the latter is small. 8 substeps shrink that offset 4096-fold.
    """
    sc = Scenario(DRIVE, static_start=DRIVE_STATIC[0], static_end=DRIVE_STATIC[1])
    return simulate_trajectory(sc, substeps=8)


def _c_e0(tr: Truth) -> np.ndarray:
    return earth.rot_enu_to_ecef(tr.scenario.origin_lla[0], tr.scenario.origin_lla[1])


def _rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vector of rotation matrices (..., 3, 3) (angles well below π)."""
    v = 0.5 * np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                        R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    s = np.linalg.norm(v, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    ang = np.arctan2(s, c)
    scale = np.where(s > 0, ang / np.where(s > 0, s, 1.0), 1.0)
    return v * scale[..., None]


HALF = 10  # half-width of the sample windows of the finite-difference checks


def _interior(tr: Truth, margin: int = HALF + 2) -> np.ndarray:
    """Epoch indices at least ``margin`` epochs away from the breaks and the ends."""
    k = np.arange(margin, tr.n - margin)
    if tr.breaks.size:
        d = np.min(np.abs(k[:, None] - tr.breaks[None, :]), axis=1)
        k = k[d >= margin]
    return k


def _windows(x: np.ndarray, k: np.ndarray) -> np.ndarray:
    """x[k + j] for j = −HALF..HALF, shape (len(k), 2 HALF + 1, ...)."""
    return np.stack([x[k + j] for j in range(-HALF, HALF + 1)], axis=1)


def _fd4(w: np.ndarray, h: float, scale: object = None) -> tuple[np.ndarray, np.ndarray]:
    """4th-order centred derivative at the window centre of samples w (n, 2 HALF + 1, d), and
    a bound on its error.

    Truncation error of the 5-point formula: h⁴/30 · x⁽⁵⁾; |x⁽⁵⁾| is estimated by the largest
    5th difference / h⁵ in the window (so that a zero crossing of x⁽⁵⁾ at the centre does not
    shrink the bound), times 2 for the remaining variation. Rounding: 16 ulp of ``scale`` (the
    size of the quantities the samples were computed from; default the largest vector norm
    in the window) divided by h (Σ|c|/12 = 1.5 for the formula, a few ulp per sample).
    """
    c = HALF
    d = (w[:, c - 2] - 8.0 * w[:, c - 1] + 8.0 * w[:, c + 1] - w[:, c + 2]) / (12.0 * h)
    d5 = np.max(np.abs(np.diff(w, 5, axis=1)), axis=1)
    if scale is None:
        scale = np.max(np.linalg.norm(w, axis=-1), axis=1)[:, None]
    bound = 2.0 * h**4 / 30.0 * d5 / h**5 + 16.0 * EPS * np.asarray(scale) / h
    return d, bound


# --------------------------------------------------------------------------- kernel geodesy


def test_kernel_geodesy_matches_geo_earth() -> None:
    lat = np.deg2rad(np.array([-89.9, -60.0, -30.0, 0.0, 12.5, 45.0628, 70.0, 89.9]))
    lon = np.deg2rad(np.array([0.0, -120.0, 35.0, 7.6624, 179.0, -45.0, 90.0, 10.0]))
    for h in (-400.0, 0.0, 290.0, 5000.0):
        r = earth.lla_to_ecef(lat, lon, h)
        lla = earth.ecef_to_lla(r)
        g_ref = earth.gravity_ecef(r)
        for i in range(lat.size):
            la, hh = kernels.lat_h(*r[i])
            assert abs(la - lla[i, 0]) <= 1e-12
            # the height is a difference of ~6.4e6 m terms: 1e-8 m is ~10 ulp of |r_e|
            assert abs(hh - lla[i, 2]) <= 1e-8
            if h == 0.0:  # Somigliana's γ_e/γ_p form (NIMA TR8350.2 eq. 4-1), written apart
                s2, c2 = math.sin(lat[i]) ** 2, math.cos(lat[i]) ** 2
                a, b = WGS84_A, WGS84_A * (1.0 - WGS84_F)
                ref = (a * WGS84_GAMMA_E * c2 + b * GAMMA_POLE * s2) / math.sqrt(
                    a * a * c2 + b * b * s2)
                # measured: 3e-15 m/s²; the published γ_p has 11 digits (1e-10)
                assert abs(kernels.normal_gravity(lat[i], 0.0) - ref) <= 2e-10
            out = np.empty(3)
            kernels.gravity_ecef(*r[i], out)
            assert np.max(np.abs(out - g_ref[i])) <= 1e-12


# --------------------------------------------------------------------------- the proof


def test_strapdown_reproduces_truth(drive: Truth) -> None:
    tr = drive
    C_e0 = _c_e0(tr)
    t0 = time.perf_counter()
    res = integrate_strapdown(tr.delta_theta_b, tr.delta_v_b, tr.rate_hz, tr.r_e[0],
                              C_e0 @ tr.v_enu[0], C_e0 @ tr.C_0b[0], breaks=tr.breaks)
    elapsed = time.perf_counter() - t0
    e_r = np.linalg.norm(res.r_e - tr.r_e, axis=1)
    e_v = np.linalg.norm(res.v_e - tr.v_enu @ C_e0.T, axis=1)
    e_a = np.linalg.norm(_rotvec(np.swapaxes(res.C_eb, 1, 2) @ C_e0 @ tr.C_0b), axis=1)
    dist = np.sum(np.linalg.norm(np.diff(tr.p_enu, axis=0), axis=1))
    print(f"\nstrapdown vs truth, {tr.time[-1]:.0f} s, {dist / 1e3:.2f} km, "
          f"{elapsed:.2f} s: position {e_r[-1]:.3e} m (max {e_r.max():.3e}), "
          f"velocity max {e_v.max():.3e} m/s, attitude max {e_a.max():.3e} rad")
    assert tr.time[-1] == pytest.approx(600.0)
    assert np.all(np.abs(tr.rpy_0[:, :2]).max(axis=0) > 1e-3)  # the suspension is active
    assert np.abs(tr.speed).max() > 20.0 and tr.speed.min() < -1.0
    # The acceptance criterion of the issue: < 1 cm after 10 minutes (and on the way).
    assert e_r.max() < 0.01
    # A tilt error ε gives ~½ g ε T² of position: 1 cm in 600 s needs ε < 5.7e-9 rad.
    assert e_a.max() < 5.7e-9
    # A velocity error of 1e-4 m/s held for the last 100 s alone would cost 1 cm.
    assert e_v.max() < 1e-4


def test_strapdown_without_earth_rotation() -> None:
    # no static start: the car pulls away at t_0, so epoch 0 is a break (row 0 is at rest)
    sc = Scenario(DRIVE[:6], static_start=0, static_end=5, earth_rotation=False)
    tr = simulate_trajectory(sc)
    assert tr.breaks[0] == 0
    assert np.array_equal(tr.omega_ib_b, tr.omega_0b_b)
    np.testing.assert_allclose(tr.delta_v_b[0] / TAU, tr.f_b[0] - tr.C_0b[0].T @ tr.a_enu[0],
                               rtol=0, atol=1e-12)  # at rest: f_b without the acceleration
    assert np.linalg.norm(tr.a_enu[0]) > 1.0
    C_e0 = _c_e0(tr)
    res = integrate_strapdown(tr.delta_theta_b, tr.delta_v_b, RATE, tr.r_e[0],
                              np.zeros(3), C_e0 @ tr.C_0b[0], earth_rotation=False,
                              breaks=tr.breaks)
    # 66 s: the same 1 cm / 600 s criterion, scaled by (66/600)² (errors grow ∝ T² at worst)
    assert sc.duration == pytest.approx(66.0)
    assert np.max(np.linalg.norm(res.r_e - tr.r_e, axis=1)) < 0.01 * (66.0 / 600.0) ** 2


def test_strapdown_static_closed_form() -> None:
    # A body at rest on the Earth: constant increments; the position must stay put. The only
    # error is RK4's (tiny) and rounding: 1e-6 m over 60 s.
    lat, lon, h = 0.7, 0.2, 100.0
    r0 = earth.lla_to_ecef(lat, lon, h)
    C_eb = earth.rot_enu_to_ecef(lat, lon)  # body axes = ENU
    n = 12001
    f_b = -C_eb.T @ earth.gravity_ecef(r0)
    w_b = C_eb.T @ earth.earth_rate_ecef()
    res = integrate_strapdown(np.tile(w_b * TAU, (n, 1)), np.tile(f_b * TAU, (n, 1)), RATE,
                              r0, np.zeros(3), C_eb)
    assert np.max(np.abs(res.r_e - r0)) < 1e-6
    assert np.max(np.abs(res.v_e)) < 1e-7
    # attitude: C_eb constant (the body turns with the Earth)
    assert np.max(np.abs(res.C_eb - C_eb)) < 1e-10


# --------------------------------------------------------------------------- tricycle kinematics


def test_no_slip_closed_forms(drive: Truth) -> None:
    tr, v = drive, drive.scenario.vehicle
    d, lr = v.wheelbase, v.track
    # tricycle closed form: ψ̇ = v_S sin θ_S / d_FB = v_B tan θ_S / d_FB, v_B = v_S cos θ_S
    np.testing.assert_allclose(tr.yaw_rate, tr.speed * np.sin(tr.steer) / d, rtol=0,
                               atol=1e-13)
    assert np.max(np.abs(tr.slip)) <= 1e-12
    bl, br = tr.wheel_speed[:, 2], tr.wheel_speed[:, 3]
    np.testing.assert_allclose((br - bl) / lr, tr.yaw_rate, rtol=0, atol=1e-12)  # eq. 27
    v_b = 0.5 * (bl + br)  # eq. 29
    np.testing.assert_allclose(v_b, tr.speed * np.cos(tr.steer), rtol=0, atol=1e-12)
    moving = np.abs(v_b) > 0.1
    th_s = np.arctan(2.0 * (d / lr) * (br - bl)[moving] / (br + bl)[moving])  # eq. 32
    np.testing.assert_allclose(th_s, tr.steer[moving], rtol=0, atol=1e-12)
    # eq. 35 (atan form) for the Ackermann angles
    s, c = np.sin(tr.steer), np.cos(tr.steer)
    np.testing.assert_allclose(tr.steer_lr[:, 0], np.arctan(2 * d * s / (2 * d * c - lr * s)),
                               rtol=0, atol=1e-13)
    np.testing.assert_allclose(tr.steer_lr[:, 1], np.arctan(2 * d * s / (2 * d * c + lr * s)),
                               rtol=0, atol=1e-13)
    # eq. 25: one instantaneous centre: wheel speed / distance from the centre is ψ̇ for all
    # wheels. Centre on the rear-axle line at lateral offset ρ = d / tan θ_S from B.
    turning = moving & (np.abs(tr.steer) > 1e-3)
    rho = d / np.tan(tr.steer[turning])
    for j, (x, y) in enumerate(((d, lr / 2), (d, -lr / 2), (0.0, lr / 2), (0.0, -lr / 2))):
        dist = np.hypot(x, rho - y) * np.sign(rho)
        np.testing.assert_allclose(tr.wheel_speed[turning, j] / dist, tr.yaw_rate[turning],
                                   rtol=1e-10, atol=1e-12)


def test_front_wheels_roll_along_ackermann_directions(drive_fine: Truth) -> None:
    # eq. 35 angles make the front-wheel velocities parallel to u_L / u_R. Checked from the
    # positions of F alone (independent of the wheel code): k_W = ṙ_F + ψ̇ ẑ × r_FW in frame 0.
    tr, lr = drive_fine, drive_fine.scenario.vehicle.track
    k = _interior(tr)
    vF, bF = _fd4(_windows(tr.p_F_enu[:, :2], k), TAU)
    psi = tr.rpy_0[k, 2]
    for j, side in ((0, 1.0), (1, -1.0)):
        ang = psi + tr.steer_lr[k, j]
        off = side * lr / 2 * np.stack([-np.sin(psi), np.cos(psi)], axis=1)
        kw = vF + tr.yaw_rate[k, None] * np.stack([-off[:, 1], off[:, 0]], axis=1)
        cross = np.cos(ang) * kw[:, 1] - np.sin(ang) * kw[:, 0]
        # |cross| error ≤ |δk_x| + |δk_y| ≤ bound_x + bound_y; 1e-14 for the trig rounding
        assert np.all(np.abs(cross) <= bF.sum(axis=1) + 1e-14)
        # while the front wheels move: the velocity is a substantial multiple of the bound
        assert np.median(np.linalg.norm(kw, axis=1) / (bF.sum(axis=1) + 1e-14)) > 1e3


def test_yaw_rate_and_wheel_distance_consistent(drive_fine: Truth) -> None:
    tr = drive_fine
    k = _interior(tr)
    psi = np.unwrap(tr.rpy_0[:, 2])
    d, b = _fd4(_windows(psi[:, None], k), TAU)
    assert np.all(np.abs(d[:, 0] - tr.yaw_rate[k]) <= b[:, 0])
    d, b = _fd4(_windows(tr.wheel_distance, k), TAU)
    assert np.all(np.abs(d - tr.wheel_speed[k]) <= b)


def test_slip_with_velocity_memory() -> None:
    veh = Vehicle(c_m=0.3)
    sc = Scenario((Segment(10, 12.0, 0.0), Segment(10, 12.0, 0.2), Segment(10, 12.0, -0.2)),
                  vehicle=veh, static_start=2, static_end=0)
    tr = simulate_trajectory(sc, substeps=8)
    # the memory h lags ṙ_F: the front wheels slide in turns; at the end of each 10 s turn
    # (steady) the front slip exceeds 1 mrad. The rear axle never slides sideways (α_B = 0
    # by the yaw law).
    for t_end in (22.0, 32.0):
        k = round(t_end * RATE) - 1
        assert np.all(np.abs(tr.slip[k, :2]) > 1e-3)
    assert np.max(np.abs(tr.slip[: int(12 * RATE), :])) <= 1e-12  # straight: no slip
    assert np.max(np.abs(tr.slip[:, 2:])) <= 1e-12
    # the yaw law with slip: ψ̇ = lateral road-frame velocity of F / d_FB
    k = _interior(tr)
    vF, bF = _fd4(_windows(tr.p_F_enu[:, :2], k), TAU)
    psi = tr.rpy_0[k, 2]
    lat = -np.sin(psi) * vF[:, 0] + np.cos(psi) * vF[:, 1]
    assert np.all(np.abs(lat / veh.wheelbase - tr.yaw_rate[k])
                  <= (bF.sum(axis=1) + 1e-14) / veh.wheelbase)
    # and F does not move along u_S: the velocity direction differs from ψ + θ_S in turns
    k_turn = round(21.0 * RATE)
    heading_F = np.arctan2(*tr.p_F_enu[k_turn + 1, 1::-1] - tr.p_F_enu[k_turn - 1, 1::-1])
    assert abs(heading_F - (tr.rpy_0[k_turn, 2] + tr.steer[k_turn])) > 1e-3


def test_reverse() -> None:
    sc = Scenario((Segment(10, -3.0, 0.3),), static_start=1, static_end=0)
    tr = simulate_trajectory(sc)
    assert tr.speed[-1] < -2.9 and np.all(tr.wheel_speed[-1] < 0)
    assert tr.yaw_rate[-1] < 0  # reversing with the wheels turned left turns clockwise
    assert np.max(np.abs(tr.slip)) <= 1e-12
    # P moves backwards along body x
    v_b = np.einsum("nji,nj->ni", tr.C_0b, tr.v_enu)
    assert v_b[-1, 0] < -2.0


# --------------------------------------------------------------------------- finite differences


def test_velocity_acceleration_rotation_by_finite_differences(drive_fine: Truth) -> None:
    tr = drive_fine
    k = _interior(tr)
    for x, xd in ((tr.p_enu, tr.v_enu), (tr.v_enu, tr.a_enu)):
        d, b = _fd4(_windows(x, k), TAU)
        assert np.all(np.abs(d - xd[k]) <= b)
    # ω_0b in body axes = d/dt log(C_0b(t_k)ᵀ C_0b(t)) at t_k. Rounding scale 4: the entries
    # of C_0b (O(1)) carry a few ulp each, and the rotation vector of a product of two ~4×.
    C = tr.C_0b
    w = np.stack([_rotvec(np.swapaxes(C[k], 1, 2) @ C[k + j]) for j in range(-HALF, HALF + 1)],
                 axis=1)
    d, b = _fd4(w, TAU, scale=4.0)
    assert np.all(np.abs(d - tr.omega_0b_b[k]) <= b)
    # the bounds are meaningful: a 1e-4 relative error in ω would be caught
    assert np.mean(np.abs(1.0001 * tr.omega_0b_b[k] - d) > b) > 0.1
    d, b = _fd4(_windows(tr.p_enu, k), TAU)
    assert np.mean(np.abs(1.0001 * tr.v_enu[k] - d) > b) > 0.5


def test_lla_velocity_is_local_enu_velocity(drive_fine: Truth) -> None:
    tr = drive_fine
    k = _interior(tr)
    lat, h = tr.lla[k, 0], tr.lla[k, 2]
    # rounding scales: lat/lon come out of atan2 (O(1) rad), h is a difference of ~|r_e| terms
    scale = np.array([1.0, 1.0, np.linalg.norm(tr.r_e[0])])
    d, b = _fd4(_windows(np.unwrap(tr.lla, axis=0), k), TAU, scale=scale)
    rn, rm = earth.prime_vertical_radius(lat), earth.meridian_radius(lat)
    east = (rn + h) * np.cos(lat) * d[:, 1]
    north = (rm + h) * d[:, 0]
    assert np.all(np.abs(east - tr.v_enu_local[k, 0]) <= (rn + h) * np.cos(lat) * b[:, 1])
    assert np.all(np.abs(north - tr.v_enu_local[k, 1]) <= (rm + h) * b[:, 0])
    assert np.all(np.abs(d[:, 2] - tr.v_enu_local[k, 2]) <= b[:, 2])
    np.testing.assert_allclose(np.linalg.norm(tr.v_enu_local, axis=1),
                               np.linalg.norm(tr.v_enu, axis=1), rtol=1e-12, atol=1e-12)
    # local attitude: C_nb maps through the local ENU frame at P; rpy are its Rz Ry Rx angles
    C_el = earth.rot_enu_to_ecef(tr.lla[:, 0], tr.lla[:, 1])
    C_nb = np.swapaxes(C_el, 1, 2) @ _c_e0(tr) @ tr.C_0b
    np.testing.assert_allclose(tr.C_nb, C_nb, atol=1e-13)
    R = _rotvec(np.einsum("nij,njk->nik", np.swapaxes(tr.C_nb, 1, 2), _rpy_matrix(tr.rpy)))
    assert np.max(np.abs(R)) < 1e-12
    R = _rotvec(np.einsum("nij,njk->nik", np.swapaxes(tr.C_0b, 1, 2), _rpy_matrix(tr.rpy_0)))
    assert np.max(np.abs(R)) < 1e-12
    # the local ENU frame at P differs from frame 0 by the tilt d/R and the meridian
    # convergence (d_east/R) tan(lat): together at most d/(R cos lat), R > 6.3e6 m
    dist = np.linalg.norm(tr.p_enu[:, :2], axis=1)
    tilt = _rotvec(np.swapaxes(tr.C_nb, 1, 2) @ tr.C_0b)
    lat0 = tr.scenario.origin_lla[0]
    assert np.all(np.linalg.norm(tilt, axis=1) <= dist / (6.3e6 * math.cos(lat0)) + 1e-12)


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    def rx(a: np.ndarray) -> np.ndarray:
        c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
        return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1),
                         np.stack([z, s, c], -1)], -2)

    def ry(a: np.ndarray) -> np.ndarray:
        c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
        return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1),
                         np.stack([-s, z, c], -1)], -2)

    def rz(a: np.ndarray) -> np.ndarray:
        c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
        return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1),
                         np.stack([z, z, o], -1)], -2)

    return rz(rpy[:, 2]) @ ry(rpy[:, 1]) @ rx(rpy[:, 0])


def test_specific_force_and_rate_assembly(drive: Truth) -> None:
    tr = drive
    C_e0 = _c_e0(tr)
    w_ie = earth.earth_rate_enu(tr.scenario.origin_lla[0])
    g0 = earth.gravity_ecef(tr.r_e) @ C_e0  # nav.earth gravity, rotated into frame 0
    f0 = tr.a_enu + 2.0 * np.cross(w_ie, tr.v_enu) - g0
    np.testing.assert_allclose(tr.f_b, np.einsum("nji,nj->ni", tr.C_0b, f0), rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(tr.omega_ib_b, tr.omega_0b_b + tr.C_0b.transpose(0, 2, 1) @ w_ie,
                               rtol=0, atol=1e-15)
    # the lever arm: r_P = r_F + C_0b r_FP
    arm = np.asarray(tr.scenario.vehicle.lever_arm_b)
    np.testing.assert_allclose(tr.p_enu, tr.p_F_enu + tr.C_0b @ arm, rtol=0, atol=1e-10)
    assert np.all(tr.p_F_enu[:, 2] == 0.0)


def test_increments_converge_at_fourth_order(drive: Truth, drive_fine: Truth) -> None:
    sc = drive.scenario
    half = simulate_trajectory(sc, substeps=2)
    for name in ("delta_theta_b", "delta_v_b"):
        e1 = np.linalg.norm(getattr(drive, name) - getattr(drive_fine, name))
        e2 = np.linalg.norm(getattr(half, name) - getattr(drive_fine, name))
        # RK4: halving the step divides the error by 2⁴ = 16 (the reference's own error is
        # 8⁴ = 4096 times smaller than e1, so it shifts the ratio by < 1%); ±25% for the
        # next-order terms
        assert 12.0 < e1 / e2 < 20.0


def test_increments_match_quadrature(drive: Truth, drive_fine: Truth) -> None:
    tr = drive_fine
    k = _interior(tr)
    for inst, inc, inc1 in ((tr.omega_ib_b, tr.delta_theta_b, drive.delta_theta_b),
                            (tr.f_b, tr.delta_v_b, drive.delta_v_b)):
        # Simpson over (t_{k−1}, t_{k+1}] vs the sum of two increments. Allowed difference:
        # Simpson's error (2h)⁵/2880 y⁽⁴⁾, y⁽⁴⁾ from the largest 4th difference in the window,
        # times 2; the RK4 error of the 8-substep increments, (|I₁ − I₈| / (8⁴ − 1)) times 2
        # (4th order, test above); rounding, 64 ulp of the largest |y| times 2h.
        simpson = TAU / 3.0 * (inst[k - 1] + 4.0 * inst[k] + inst[k + 1])
        two = inc[k] + inc[k + 1]
        d4 = np.max(np.abs(np.diff(_windows(inst, k), 4, axis=1)), axis=1)
        rk = 2.0 * np.abs(inc1[k] + inc1[k + 1] - two) / 4095.0
        scale = np.max(np.linalg.norm(_windows(inst, k), axis=-1), axis=1)[:, None]
        bound = 2.0 * (2 * TAU) ** 5 / 2880.0 * d4 / TAU**4 + rk + 64 * EPS * 2 * TAU * scale
        assert np.all(np.abs(two - simpson) <= bound)
        # an off-by-one interval would be caught almost everywhere
        shifted = TAU / 3.0 * (inst[k] + 4.0 * inst[k + 1] + inst[k + 2])
        assert np.mean(np.abs(two - shifted) > bound) > 0.8


# --------------------------------------------------------------------------- suspension


def test_suspension_signs_and_steady_state() -> None:
    veh = Vehicle()
    steer = 0.2
    segs = (Segment(30, 10.0, 0.0), Segment(30, 10.0, steer), Segment(30, 10.0, 0.0),
            Segment(30, 10.0, -steer), Segment(30, 10.0, 0.0), Segment(10, 0.0, 0.0))
    sc = Scenario(segs, vehicle=veh, static_start=2, static_end=0)
    tr = simulate_trajectory(sc)
    n = lambda t: round(t * RATE)  # noqa: E731
    left, mid, right, end_straight = n(2 + 60) - 1, n(2 + 90) - 1, n(2 + 120) - 1, n(152) - 1
    z_b = tr.C_0b[:, :, 2]  # body up axis in frame 0
    psi = tr.rpy_0[:, 2]
    left_road = np.stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)], axis=1)
    # outward roll: in a left turn the body leans right (its up axis tilts to the right)
    assert tr.yaw_rate[left] > 0 and tr.rpy_0[left, 0] > 0
    assert np.dot(z_b[left], left_road[left]) < -1e-3
    assert tr.yaw_rate[right] < 0 and tr.rpy_0[right, 0] < 0
    assert np.dot(z_b[right], left_road[right]) > 1e-3
    # steady state of the suspension in a settled turn (closed form; the lags have decayed by
    # e^(−γ t) < 1e-6 after 30 s, so rtol 1e-6):
    # F moves on a circle: road-frame acceleration a = ψ̇ v_S [−sin θ_S, cos θ_S]
    for k, s in ((left, steer), (right, -steer)):
        vs = 10.0
        psid = vs * math.sin(s) / veh.wheelbase
        assert tr.rpy_0[k, 0] == pytest.approx(veh.roll_gradient * psid * vs * math.cos(s),
                                               rel=1e-6)
        assert tr.rpy_0[k, 1] == pytest.approx(veh.pitch_gradient * psid * vs * math.sin(s),
                                               rel=1e-6)
    # settled after the straight: the roll decays to < 1e-6 rad
    assert abs(tr.rpy_0[mid, 0]) < 1e-6 and abs(tr.rpy_0[end_straight, 0]) < 1e-6
    # braking: nose down (positive pitch, body x tilts down); accelerating: nose up
    brake = slice(n(152.5), n(153.5))
    assert np.all(tr.accel_road[brake, 0] < -1.0) and np.all(tr.rpy_0[brake, 1] > 0)
    assert np.all(tr.C_0b[brake, 2, 0] < 0)
    accel = slice(n(2.5), n(3.5))  # the pitch needs a few tenths of a second to build up
    assert np.all(tr.accel_road[accel, 0] > 1.0) and np.all(tr.rpy_0[accel, 1] < 0)
    # no roll or pitch while standing
    assert np.all(tr.rpy_0[: n(2), :2] == 0.0)


# --------------------------------------------------------------------------- static periods


def test_static_start_and_end() -> None:
    v0, t_stop = 10.0, 40.0
    sc = Scenario((Segment(20, v0, 0.0), Segment(t_stop, 0.0, 0.0)), static_start=10,
                  static_end=0, heading=0.7)
    tr = simulate_trajectory(sc)
    still = slice(0, int(10 * RATE))  # epoch 2000 starts the drive (a right limit)
    assert np.all(tr.speed[still] == 0.0) and np.all(tr.wheel_speed[still] == 0.0)
    assert np.all(tr.v_enu[still] == 0.0)
    g = earth.normal_gravity(tr.lla[still, 0], tr.lla[still, 2])
    up_b = np.einsum("nji,j->ni", tr.C_nb[still], np.array([0.0, 0.0, 1.0]))
    # specific force of a body at rest: +g along the local up, in body axes
    np.testing.assert_allclose(tr.f_b[still], g[:, None] * up_b, rtol=0, atol=1e-12)
    assert tr.f_b[0, 2] == pytest.approx(9.806, abs=0.002)
    w_ie = earth.earth_rate_enu(sc.origin_lla[0])
    np.testing.assert_allclose(tr.omega_ib_b[still], tr.C_0b[still].transpose(0, 2, 1) @ w_ie,
                               rtol=0, atol=1e-17)
    assert np.linalg.norm(tr.omega_ib_b[0]) == pytest.approx(OMEGA_EARTH, rel=1e-12)
    np.testing.assert_allclose(tr.delta_theta_b[: 5], TAU * tr.omega_ib_b[: 5], atol=1e-19)
    np.testing.assert_allclose(tr.delta_v_b[: 5], TAU * tr.f_b[: 5], atol=1e-15)
    # the stop: v_S decays as the first-order lag's closed form v(t) = v_1 e^(−γ_v t)
    k1 = int(30 * RATE)
    vt = tr.speed[k1] * np.exp(-sc.vehicle.gamma_v * (tr.time[k1:] - tr.time[k1]))
    np.testing.assert_allclose(tr.speed[k1:], vt, rtol=1e-9, atol=1e-15)
    assert tr.speed[-1] < v0 * math.exp(-sc.vehicle.gamma_v * t_stop) * 1.01


# --------------------------------------------------------------------------- API and validation


def test_truth_arrays_and_metadata(drive: Truth) -> None:
    tr = drive
    n = tr.n
    assert n == 120001 and tr.rate_hz == RATE
    np.testing.assert_allclose(tr.time, np.arange(n) * TAU)
    shapes = {"p_enu": (n, 3), "C_0b": (n, 3, 3), "steer_lr": (n, 2), "wheel_speed": (n, 4),
              "slip": (n, 4), "speed": (n,), "delta_v_b": (n, 3)}
    for name, shape in shapes.items():
        a = getattr(tr, name)
        assert a.shape == shape and not a.flags.writeable
    with pytest.raises(ValueError):
        tr.p_enu[0, 0] = 1.0
    d = json.loads(json.dumps(tr.to_dict()))
    assert d["n_epochs"] == n and d["scenario"]["imu_rate_hz"] == RATE
    assert len(d["scenario"]["segments"]) == len(DRIVE)
    assert d["breaks"] == [int(b) for b in tr.breaks]


@pytest.mark.parametrize(("make", "needle"), [
    (lambda: Segment(-1.0, 5.0, 0.0), "duration"),
    (lambda: Segment(float("nan"), 5.0, 0.0), "duration"),
    (lambda: Segment(1.0, float("nan"), 0.0), "speed"),
    (lambda: Segment(1.0, 5.0, 2.0), "steer"),
    (lambda: Scenario((Segment(1.0),), imu_rate_hz=0.0), "imu_rate_hz"),
    (lambda: Scenario((Segment(1.0),), imu_rate_hz=float("inf")), "imu_rate_hz"),
    (lambda: Scenario((Segment(1.0), Segment(1.0, 5.0, 0.9))), "segments[1].steer"),
    (lambda: Scenario((Segment(1.0023),)), "segments[0].duration"),
    (lambda: Scenario((Segment(1.0),), static_start=-1.0), "static_start"),
    (lambda: Scenario((Segment(1.0),), static_end=0.0001), "static_end"),
    (lambda: Scenario((Segment(1.0),), origin_lla=(2.0, 0.0, 0.0)), "origin_lla[0]"),
    (lambda: Scenario((1.0,)), "segments[0]"),  # type: ignore[arg-type]
    (lambda: Scenario((), static_start=0.0, static_end=0.0), "segments"),
    (lambda: Vehicle(c_m=1.0), "c_m"),
    (lambda: Vehicle(wheelbase=0.0), "wheelbase"),
    (lambda: Vehicle(zeta=float("nan")), "zeta"),
    (lambda: Vehicle(lever_arm_b=(1.0, 2.0)), "lever_arm_b"),  # type: ignore[arg-type]
    (lambda: Vehicle(max_steer=80 * DEG), "max_steer"),
    (lambda: simulate_trajectory(Scenario((Segment(1.0),), imu_rate_hz=5.0)), "imu_rate_hz"),
    (lambda: simulate_trajectory(Scenario((Segment(1.0),)), substeps=0), "substeps"),
])
def test_validation_names_the_field(make: object, needle: str) -> None:
    with pytest.raises(InputError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        make()  # type: ignore[operator]


def test_strapdown_validation() -> None:
    z, C = np.zeros((10, 3)), np.eye(3)
    r0 = earth.lla_to_ecef(0.5, 0.1, 0.0)
    with pytest.raises(InputError, match="rate_hz"):
        integrate_strapdown(z, z, -3.0, r0, np.zeros(3), C)
    with pytest.raises(InputError, match="C_eb0"):
        integrate_strapdown(z, z, 100.0, r0, np.zeros(3), 2 * C)
    with pytest.raises(InputError, match="delta_v_b"):
        integrate_strapdown(z, z[:5], 100.0, r0, np.zeros(3), C)
    with pytest.raises(InputError, match="delta_theta_b"):
        integrate_strapdown(np.full((10, 3), np.nan), z, 100.0, r0, np.zeros(3), C)
    with pytest.raises(InputError, match="breaks"):
        integrate_strapdown(z, z, 100.0, r0, np.zeros(3), C, breaks=[20])
