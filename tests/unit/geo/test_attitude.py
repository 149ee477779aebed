"""Tests of imunoise.geo.attitude against independent implementations (scipy's Rotation and
matrix exponential, finite differences, vectors built from physical descriptions) and exact
round trips, including gimbal lock and 180° rotations."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from numpy.typing import ArrayLike
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from imunoise.constants import DEG, DEG_PER_HOUR, OMEGA_EARTH, STANDARD_GRAVITY
from imunoise.errors import InputError
from imunoise.geo import attitude as at
from imunoise.geo import earth

EPS = float(np.finfo(np.float64).eps)
RNG = np.random.default_rng(20240611)
N = 2000


def random_rpy(n: int = N, max_pitch: float = 0.5 * np.pi) -> np.ndarray:
    return RNG.uniform(-1, 1, (n, 3)) * np.array([np.pi, max_pitch, np.pi])


def ortho_err(C: np.ndarray) -> float:
    return float(np.abs(np.swapaxes(C, -1, -2) @ C - np.eye(3)).max())


def wrap(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * a))


# --------------------------------------------------------------------------- elementary


def test_elementary_rotations_act_right_handed() -> None:
    ex, ey, ez = np.eye(3)
    assert np.allclose(at.rot_z(np.pi / 2) @ ex, ey, atol=1e-16)
    assert np.allclose(at.rot_x(np.pi / 2) @ ey, ez, atol=1e-16)
    assert np.allclose(at.rot_y(np.pi / 2) @ ez, ex, atol=1e-16)
    a = RNG.uniform(-10, 10, (4, 5))
    for f, axis in ((at.rot_x, "x"), (at.rot_y, "y"), (at.rot_z, "z")):
        C = f(a)
        assert C.shape == (4, 5, 3, 3) and C.dtype == np.float64
        assert ortho_err(C) < 4 * EPS and np.allclose(np.linalg.det(C), 1.0, atol=4 * EPS)
        ref = Rotation.from_euler(axis, a.ravel()[:, None]).as_matrix().reshape(4, 5, 3, 3)
        assert np.allclose(C, ref, rtol=0, atol=4 * EPS)


def test_skew_and_vee() -> None:
    v, u = RNG.normal(size=(50, 3)), RNG.normal(size=(50, 3))
    S = at.skew(v)
    assert np.allclose((S @ u[..., None])[..., 0], np.cross(v, u), atol=8 * EPS)
    assert np.array_equal(np.swapaxes(S, -1, -2), -S)
    assert np.array_equal(at.vee(S), v)


# --------------------------------------------------------------------------- roll-pitch-yaw


def test_rpy_to_dcm_matches_scipy_and_product() -> None:
    r = random_rpy()
    C = at.rpy_to_dcm(r)
    assert ortho_err(C) < 8 * EPS and np.allclose(np.linalg.det(C), 1.0, atol=8 * EPS)
    # intrinsic z-y'-x'' with angles (yaw, pitch, roll) equals the extrinsic x, y, z of eq. 2-4
    ref = Rotation.from_euler("ZYX", r[:, ::-1]).as_matrix()
    assert np.allclose(C, ref, rtol=0, atol=8 * EPS)
    prod = at.rot_z(r[:, 2]) @ at.rot_y(r[:, 1]) @ at.rot_x(r[:, 0])
    assert np.allclose(C, prod, rtol=0, atol=8 * EPS)


def test_dcm_to_rpy_round_trip() -> None:
    r = random_rpy(max_pitch=0.5 * np.pi * (1 - 1e-6))
    back = at.dcm_to_rpy(at.rpy_to_dcm(r))
    err = np.abs(wrap(back - r))
    # roll and yaw come from matrix entries of size cos(pitch) that carry ~eps absolute error
    assert np.all(err[:, 1] <= 8 * EPS)
    assert np.all(err[:, [0, 2]].max(axis=1) <= 16 * EPS / np.cos(r[:, 1]))


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("delta", [1e-3, 1e-6, 1e-9, 1e-12, 1e-14, 1e-15, 5e-16, 0.0])
def test_near_gimbal_lock_reproduces_dcm(sign: float, delta: float) -> None:
    r = random_rpy(200)
    r[:, 1] = sign * (0.5 * np.pi - delta)
    C = at.rpy_to_dcm(r)
    back = at.dcm_to_rpy(C)
    # yaw is solved given the recovered roll: the matrix is reproduced to rounding; in the
    # lock branch (|cos pitch| ≤ 1e-15, roll := 0) the neglected part is ≤ |cos pitch|·π ≤ 14 eps
    assert np.abs(at.rpy_to_dcm(back) - C).max() <= 16 * EPS
    assert np.allclose(back[:, 1], r[:, 1], rtol=0, atol=4 * EPS)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_gimbal_lock_convention(sign: float) -> None:
    roll, yaw = 0.7, -2.0
    C = at.rot_z(yaw) @ at.rot_y(sign * np.pi / 2) @ at.rot_x(roll)
    C[2, 1:] = 0.0  # exactly locked (cos(π/2) leaves 6e-17)
    C[2, 0] = -sign
    out = at.dcm_to_rpy(C)
    # documented choice: roll = 0; yaw carries yaw − roll (pitch +90°) or yaw + roll (−90°)
    assert out[0] == 0.0 and out[1] == sign * np.pi / 2
    assert abs(wrap(out[2] - (yaw - sign * roll))) < 8 * EPS


# --------------------------------------------------------------------------- quaternions


def test_quaternion_matches_scipy() -> None:
    q = at.quat_normalize(RNG.normal(size=(N, 4)))
    C = at.quat_to_dcm(q)
    ref = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()  # scipy: scalar last, active
    assert np.allclose(C, ref, rtol=0, atol=8 * EPS)
    # C(q) maps body to reference: v_n = q ⊗ [0, v_b] ⊗ q*
    v = RNG.normal(size=(N, 3))
    pure = np.concatenate([np.zeros((N, 1)), v], axis=1)
    rot = at.quat_multiply(at.quat_multiply(q, pure), at.quat_conjugate(q))
    assert np.allclose(rot[:, 1:], (C @ v[..., None])[..., 0], atol=1e-14)


def test_hamilton_product() -> None:
    i, j, k = np.eye(4)[1:]
    assert np.array_equal(at.quat_multiply(i, j), k)  # Hamilton: ij = k
    assert np.array_equal(at.quat_multiply(j, i), -k)
    p = at.quat_normalize(RNG.normal(size=(N, 4)))
    q = at.quat_normalize(RNG.normal(size=(N, 4)))
    lhs = at.quat_to_dcm(at.quat_multiply(p, q))
    assert np.allclose(lhs, at.quat_to_dcm(p) @ at.quat_to_dcm(q), rtol=0, atol=1e-14)
    # broadcasting: one p against many q
    assert at.quat_multiply(p[0], q).shape == (N, 4)


def shepperd_cases() -> np.ndarray:
    axes = np.vstack([np.eye(3), at.quat_normalize(np.c_[np.zeros(50), RNG.normal(size=(50, 3))])
                      [:, 1:]])
    angles = np.array([0.0, 1e-9, 0.3, 2.0, np.pi - 1e-7, np.pi])
    return (axes[:, None, :] * angles[None, :, None]).reshape(-1, 3)


def test_dcm_quat_round_trip_all_branches() -> None:
    phi = shepperd_cases()  # includes 180° about x, y, z: the non-trace Shepperd branches
    C = np.array([expm(at.skew(p)) for p in phi])
    q = at.dcm_to_quat(C)
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0, atol=4 * EPS) and np.all(q[:, 0] >= 0)
    assert np.abs(at.quat_to_dcm(q) - C).max() <= 1e-14  # expm itself is good to ~1e-15
    ref = Rotation.from_matrix(C).as_quat()[:, [3, 0, 1, 2]]
    ref *= np.where(ref[:, :1] < 0, -1.0, 1.0)
    same = np.minimum(np.abs(q - ref).max(axis=1), np.abs(q + ref).max(axis=1))  # ± at 180°
    assert same.max() <= 1e-14


def test_rpy_quat_consistency() -> None:
    r = random_rpy(max_pitch=0.49 * np.pi)
    q = at.rpy_to_quat(r)
    assert np.allclose(q, at.dcm_to_quat(at.rpy_to_dcm(r)), rtol=0, atol=1e-15)
    assert np.allclose(wrap(at.quat_to_rpy(q) - r), 0.0, atol=1e-13)


# --------------------------------------------------------------------------- rotation vectors


def test_rodrigues_matches_matrix_exponential() -> None:
    phi = np.vstack([shepperd_cases(), RNG.normal(size=(300, 3)) * 3.0,
                     at.quat_normalize(np.c_[np.zeros(8), RNG.normal(size=(8, 3))])[:, 1:]
                     * np.array([1e-12, 1e-8, 5e-5, 9.99e-5, 1.001e-4, 2e-4, 1e-3, 7.0])[:, None]])
    C = at.rotvec_to_dcm(phi)
    # each entry sums I, a[phi×] and b[phi×]² terms of size ≤ 2, each rounded: ≤ ~16 eps
    assert ortho_err(C) <= 16 * EPS
    # Padé scaling-and-squaring exponential, independent of eq. 19: its own rounding grows with
    # |phi| (squarings), a few tens of eps up to π; compare there
    t = np.linalg.norm(phi, axis=1)
    ref = np.array([expm(at.skew(p)) for p in phi[t <= np.pi]])
    assert np.abs(C[t <= np.pi] - ref).max() <= 1e-14
    # all angles: scipy's quaternion route (also independent), rounding-level agreement
    assert np.abs(C - Rotation.from_rotvec(phi).as_matrix()).max() <= 8 * EPS
    assert np.abs(at.quat_to_dcm(at.rotvec_to_quat(phi)) - C).max() <= 8 * EPS


def test_rotvec_round_trips() -> None:
    phi = shepperd_cases()
    phi = phi[np.linalg.norm(phi, axis=1) < np.pi - 1e-8]  # at exactly π, ±phi are one rotation
    back = at.dcm_to_rotvec(at.rotvec_to_dcm(phi))
    # near π the axis is fixed by the off-diagonal sum, cond ~ 1/(π − θ) = 1e7 at the edge
    assert np.abs(back - phi).max() <= 1e-8
    small = phi[np.linalg.norm(phi, axis=1) < 1.0]
    assert np.allclose(at.quat_to_rotvec(at.rotvec_to_quat(small)), small, rtol=1e-15,
                       atol=1e-16)
    assert np.allclose(np.linalg.norm(at.dcm_to_rotvec(at.rot_x(np.pi)), axis=-1), np.pi)


# --------------------------------------------------------------------------- Euler rates


def test_euler_rate_matrices_vs_finite_differences() -> None:
    r = random_rpy(300, max_pitch=0.45 * np.pi)
    rate = RNG.normal(size=r.shape)
    h = 1e-6
    C = at.rpy_to_dcm(r)
    dC = (at.rpy_to_dcm(r + h * rate) - at.rpy_to_dcm(r - h * rate)) / (2 * h)
    w_n = at.vee(dC @ np.swapaxes(C, -1, -2))  # Ċ Cᵀ = [ω_n×]
    w_b = at.vee(np.swapaxes(C, -1, -2) @ dC)  # Cᵀ Ċ = [ω_b×]
    # central difference: truncation h²|C'''| ~ 1e-12, rounding eps/h ~ 2e-10 (× |rate| ≤ 4)
    tol = 1e-8 / np.cos(r[:, 1])
    mv = lambda M, v: (M @ v[..., None])[..., 0]  # noqa: E731
    assert np.all(np.abs(mv(at.euler_rate_matrix_n(r), rate) - w_n).max(-1) <= tol)
    assert np.all(np.abs(mv(at.euler_rate_matrix_b_inv(r), w_b) - rate).max(-1) <= tol)
    assert np.all(np.abs(mv(at.euler_rate_matrix_n_inv(r), w_n) - rate).max(-1) <= tol)
    eye = at.euler_rate_matrix_n_inv(r) @ at.euler_rate_matrix_n(r)
    assert np.allclose(eye, np.eye(3), atol=1e-13)


# --------------------------------------------------------------------------- frames


def frame(x: ArrayLike, y: ArrayLike) -> np.ndarray:
    """DCM whose columns are the body x, y and z = x × y axes in the reference frame."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    return np.column_stack([x, y, np.cross(x, y)])


def test_frame_constants() -> None:
    east, north, up = np.eye(3)
    assert np.array_equal(at.C_NED_ENU @ east, [0, 1, 0])
    assert np.array_equal(at.C_NED_ENU @ north, [1, 0, 0])
    assert np.array_equal(at.C_NED_ENU @ up, [0, 0, -1])
    assert np.array_equal(at.C_FRD_FLU @ [0, 1, 0], [0, -1, 0])  # left → −right
    assert np.array_equal(at.C_FRD_FLU @ [0, 0, 1], [0, 0, -1])  # up → −down


def test_facing_north_nose_up_10_deg() -> None:
    c, s = np.cos(10 * DEG), np.sin(10 * DEG)
    C_enu_flu = frame([0, c, s], [-1, 0, 0])  # nose North and up; left = West
    C_ned_frd = frame([c, 0, -s], [0, 1, 0])  # nose North and up (−Down); right = East
    assert np.allclose(at.dcm_to_rpy(C_enu_flu), [0, -10 * DEG, 90 * DEG], atol=1e-15)
    assert np.allclose(at.dcm_to_rpy(C_ned_frd), [0, 10 * DEG, 0], atol=1e-15)
    assert np.allclose(at.enu_flu_to_ned_frd(C_enu_flu), C_ned_frd, atol=1e-16)
    assert np.allclose(at.ned_frd_to_enu_flu(C_ned_frd), C_enu_flu, atol=1e-16)
    assert np.allclose(at.rpy_enu_flu_to_ned_frd([0, -10 * DEG, 90 * DEG]), [0, 10 * DEG, 0])


def test_facing_east_and_right_side_down() -> None:
    c, s = np.cos(5 * DEG), np.sin(5 * DEG)
    # facing East, level: ENU yaw 0 ↔ NED yaw +90°
    assert np.allclose(at.dcm_to_rpy(frame([1, 0, 0], [0, 1, 0])), 0.0, atol=1e-16)
    assert np.allclose(at.dcm_to_rpy(frame([0, 1, 0], [-1, 0, 0])), [0, 0, 90 * DEG])
    assert np.allclose(at.rpy_enu_flu_to_ned_frd([0, 0, 0]), [0, 0, 90 * DEG])
    # facing North, right side 5° down: left side (West) rises in ENU, right (East) sinks in NED
    r_enu = at.dcm_to_rpy(frame([0, 1, 0], [-c, 0, s]))
    r_ned = at.dcm_to_rpy(frame([1, 0, 0], [0, c, s]))
    assert np.allclose(r_enu, [5 * DEG, 0, 90 * DEG]) and np.allclose(r_ned, [5 * DEG, 0, 0])
    assert np.allclose(at.rpy_enu_flu_to_ned_frd(r_enu), r_ned)


def test_rpy_frame_conversion_equals_dcm_route() -> None:
    r = random_rpy(max_pitch=0.49 * np.pi)
    r_ned = at.rpy_enu_flu_to_ned_frd(r)
    assert np.allclose(at.rpy_to_dcm(r_ned), at.enu_flu_to_ned_frd(at.rpy_to_dcm(r)),
                       rtol=0, atol=1e-15)
    assert np.allclose(wrap(at.rpy_ned_frd_to_enu_flu(r_ned) - r), 0.0, atol=1e-15)
    assert np.all((r_ned[:, 2] > -np.pi) & (r_ned[:, 2] <= np.pi))


# --------------------------------------------------------------------------- leveling


def test_level_recovers_roll_pitch_exactly() -> None:
    r = random_rpy(max_pitch=0.499 * np.pi)
    C = at.rpy_to_dcm(r)
    f_flu = (np.swapaxes(C, -1, -2) @ np.array([0, 0, STANDARD_GRAVITY]))  # at rest, z up
    assert np.abs(at.level(f_flu) - r[:, :2]).max() <= 8 * EPS / np.cos(r[:, 1]).min()
    f_frd = (np.swapaxes(C, -1, -2) @ np.array([0, 0, -STANDARD_GRAVITY]))  # C as C_ned_frd
    assert np.abs(at.level_frd(f_frd) - r[:, :2]).max() <= 8 * EPS / np.cos(r[:, 1]).min()
    # the two conventions describe the same physical tilt
    lv = at.level_frd(f_flu @ at.C_FRD_FLU)
    assert np.allclose(lv, at.rpy_enu_flu_to_ned_frd(np.c_[at.level(f_flu), 0 * r[:, 0]])[:, :2])


def static_rates(r: np.ndarray, lat: float, ned: bool = False) -> tuple[np.ndarray, np.ndarray]:
    C = at.rpy_to_dcm(r)
    Ct = np.swapaxes(C, -1, -2)
    w = earth.earth_rate_ned(lat) if ned else earth.earth_rate_enu(lat)
    g = np.array([0, 0, -STANDARD_GRAVITY if ned else STANDARD_GRAVITY])
    return Ct @ g, Ct @ w


@pytest.mark.parametrize("ned", [False, True])
def test_gyrocompass_exact_earth_rate(ned: bool) -> None:
    lat = 45 * DEG
    r = random_rpy(500, max_pitch=0.3 * np.pi) * np.array([0.3, 1, 1])
    f, w = static_rates(r, lat, ned)
    res = at.gyrocompass(f, w, frame="ned_frd" if ned else "enu_flu")
    # yaw from components of size Ω cos L with relative rounding ~eps: a few eps absolute
    assert np.abs(wrap(res.rpy - r)).max() <= 1e-13
    assert np.allclose(res.lat, lat, atol=1e-13)
    assert np.allclose(res.omega_h, OMEGA_EARTH * np.cos(lat), rtol=1e-13)
    assert res.yaw_sigma.shape == (500,) and np.all(res.yaw_sigma == 0.0) and res.usable.all()


def test_gyrocompass_accuracy_matches_perturbation() -> None:
    lat = 45 * DEG
    r = random_rpy(200, max_pitch=0.3 * np.pi) * np.array([0.3, 1, 1])
    f, w = static_rates(r, lat)
    Ct = np.swapaxes(at.rpy_to_dcm(r), -1, -2)
    sg = 0.01 * DEG_PER_HOUR
    east_bias, north_bias = Ct @ np.array([sg, 0, 0]), Ct @ np.array([0, sg, 0])
    res = at.gyrocompass(f, w + east_bias, gyro_bias_sigma=sg, lat=lat)
    dpsi = np.abs(wrap(res.rpy[:, 2] - r[:, 2]))
    # exact change atan(x), x = σ/(Ω cos L) = 9.4e-4; prediction x: relative gap x²/3 = 3e-7
    assert np.allclose(dpsi / res.yaw_sigma, 1.0, rtol=1e-6, atol=0)
    assert np.allclose(res.yaw_sigma, sg / (OMEGA_EARTH * np.cos(lat)), rtol=1e-15)
    # a north bias only scales the horizontal rate: no heading change
    res_n = at.gyrocompass(f, w + north_bias)
    assert np.abs(wrap(res_n.rpy[:, 2] - r[:, 2])).max() <= 1e-12
    # an east accelerometer bias tilts the leveling about North by δf/g and leaks the vertical
    # Earth rate into East: heading error tan L · δf/g. Measured as the vertical component of
    # the attitude-error rotation Ĉ Cᵀ (the Euler yaw number also moves with the tilt
    # parametrization); first order in the 1e-4 rad tilt: relative deviation O(1e-4)
    sa = 1e-4 * STANDARD_GRAVITY
    for bias, expect in (([sa, 0, 0], 1.0), ([0, sa, 0], 0.0)):
        res_a = at.gyrocompass(f + Ct @ np.array(bias), w, accel_bias_sigma=sa, lat=lat)
        err = at.dcm_to_rotvec(at.rpy_to_dcm(res_a.rpy) @ Ct)  # Ĉ Cᵀ, ENU components
        assert np.allclose(np.abs(err[:, 2]) / res_a.yaw_sigma, expect, rtol=1e-3, atol=1e-9)


def test_gyrocompass_grade_rule() -> None:
    f, w = static_rates(np.zeros(3), 45 * DEG)
    tactical = at.gyrocompass(f, w, gyro_bias_sigma=0.1 * DEG_PER_HOUR)
    mems = at.gyrocompass(f, w, gyro_bias_sigma=10 * DEG_PER_HOUR)
    assert bool(tactical.usable) and float(tactical.yaw_sigma) < 1 * DEG
    assert not bool(mems.usable) and float(mems.yaw_sigma) > 0.9  # rad: heading is noise
    pole = at.gyrocompass(f, w, gyro_bias_sigma=1e-9, lat=np.pi / 2)
    assert float(pole.yaw_sigma) > 1e6 and not bool(pole.usable)
    d = tactical.to_dict()
    assert d["frame"] == "enu_flu" and len(d["rpy"]) == 3
    with pytest.raises(ValueError, match="read-only"):
        tactical.rpy[0] = 1.0


# --------------------------------------------------------------------------- errors


def test_tolerances_accept_near_unit_inputs() -> None:
    # a filter's slightly drifted quaternion / DCM (1e-9 off) is accepted and renormalised
    q = at.rpy_to_quat([0.1, 0.2, 0.3]) * (1 + 1e-9)
    C = at.quat_to_dcm(q)
    assert ortho_err(C) < 4 * EPS
    assert np.allclose(at.dcm_to_rpy(C * (1 + 1e-9)), [0.1, 0.2, 0.3], atol=1e-8)

BAD_C = np.eye(3) * 1.01
REFLECT = np.diag([1.0, 1.0, -1.0])


@pytest.mark.parametrize(("call", "name"), [
    (lambda: at.rpy_to_dcm([1.0, 2.0]), "rpy"),
    (lambda: at.rpy_to_dcm([1.0, np.nan, 0.0]), "rpy"),
    (lambda: at.rpy_to_dcm("abc"), "rpy"),
    (lambda: at.rot_x(np.inf), "a"),
    (lambda: at.dcm_to_rpy(BAD_C), "C"),
    (lambda: at.dcm_to_quat(REFLECT), "C"),
    (lambda: at.dcm_to_rpy(np.eye(2)), "C"),
    (lambda: at.quat_to_dcm([0.0, 0.0, 0.0, 0.0]), "q"),
    (lambda: at.quat_to_dcm([2.0, 0.0, 0.0, 0.0]), "q"),
    (lambda: at.quat_to_rotvec([1.0, 0.0, 0.0]), "q"),
    (lambda: at.quat_normalize([0.0, 0.0, 0.0, 0.0]), "q"),
    (lambda: at.quat_multiply([1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]), "p"),
    (lambda: at.rotvec_to_dcm([np.nan, 0.0, 0.0]), "phi"),
    (lambda: at.euler_rate_matrix_b_inv([0.0, np.pi / 2, 0.0]), "rpy"),
    (lambda: at.euler_rate_matrix_n_inv([0.0, -np.pi / 2, 0.0]), "rpy"),
    (lambda: at.enu_flu_to_ned_frd(BAD_C), "C_enu_flu"),
    (lambda: at.ned_frd_to_enu_flu(REFLECT), "C_ned_frd"),
    (lambda: at.level([0.0, 0.0, 0.0]), "f_b"),
    (lambda: at.level_frd([0.0, 0.0]), "f_b"),
    (lambda: at.gyrocompass([0, 0, 9.8], [0, 0, np.nan]), "omega_ib_b"),
    (lambda: at.gyrocompass([0, 0, 9.8], [0, 1e-5, 0], frame="ned"), "frame"),
    (lambda: at.gyrocompass([0, 0, 9.8], [0, 1e-5, 0], gyro_bias_sigma=-1.0),
     "gyro_bias_sigma"),
    (lambda: at.gyrocompass([0, 0, 9.8], [0, 1e-5, 0], accel_bias_sigma=np.nan),
     "accel_bias_sigma"),
    (lambda: at.gyrocompass([0, 0, 9.8], [0, 1e-5, 0], lat=2.0), "lat"),
    (lambda: at.vee(np.zeros(3)), "S"),
])
def test_errors_name_parameter(call: Callable[[], object], name: str) -> None:
    with pytest.raises(InputError, match=rf"^{name}:"):
        call()
