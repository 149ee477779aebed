"""Tests of the NED strapdown mechanization (imunoise.nav.strapdown and its kernels).

Central checks: (1) on a simulated 10-minute drive the attitude, velocity and position errors
are *explained* by the algorithm's leading truncation term, ``(dt⁴/24) ω × ω̈`` per step of the
two-sample coning correction, accumulated along the truth (a prediction made from the truth
alone, never from the code under test); (2) a classical coning motion shows the expected orders
(no correction: drift ∝ dt², two-sample: ∝ dt⁴) and the analytic drift rates; (3) a static body
stays put for an hour; (4) the kernel geodesy equals imunoise.geo.earth.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from numba import njit

from imunoise.constants import DEG, HOUR
from imunoise.errors import InputError
from imunoise.geo import attitude, earth
from imunoise.nav import mechanization as _mech
from imunoise.nav.strapdown import (
    Increments,
    NavState,
    Trajectory,
    frd_from_flu,
    from_rates,
    integrate,
)
from imunoise.simulate.to_nav import initial_from_truth
from imunoise.simulate.trajectory import Scenario, Segment, Truth, simulate_trajectory

RATE = 200.0
TAU = 1.0 / RATE

# 560 s of driving (+ 30 s standstill before, 10 s after = 10 min): accelerations, braking,
# turns both ways (up to 0.5 rad steer), stops, reverse, fast straights and bends.
DRIVE = tuple(Segment(float(d), float(v), float(s)) for d, v, s in (
    (20, 12, 0), (10, 12, 0.2), (15, 20, 0), (10, 20, -0.06), (10, 5, 0.4), (10, 5, -0.4),
    (15, 0, 0), (8, -3, 0.3), (6, 0, 0), (30, 25, 0), (20, 25, 0.03), (15, 10, -0.25),
    (20, 15, 0.1), (25, 15, 0), (12, 8, 0.35), (12, 8, -0.35), (30, 18, 0), (20, 18, -0.05),
    (10, 0, 0), (40, 22, 0), (25, 22, 0.04), (20, 6, 0.5), (15, 12, 0), (30, 16, -0.08),
    (25, 10, 0.15), (40, 20, 0), (30, 0, 0), (37, 14, -0.02)))


def _rotvec(R: np.ndarray) -> np.ndarray:
    """Small rotation vectors (..., 3) of R ≈ I + [v×] (first order; |v| ≪ 1e-3 here)."""
    return 0.5 * np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                           R[..., 1, 0] - R[..., 0, 1]], axis=-1)


def _nmax(x: np.ndarray) -> float:
    return float(np.max(np.linalg.norm(x, axis=-1)))


# --------------------------------------------------------------------------- kernel geodesy


def test_kernel_geodesy_matches_earth() -> None:
    lat = np.linspace(-89.0, 89.0, 179) * DEG
    rng = np.random.default_rng(7)
    for h in (-400.0, 0.0, 1234.5, 1e4):
        for la in lat:
            v = rng.normal(0.0, 30.0, 3)
            rm, rn = _mech.radii(la)
            assert rm == pytest.approx(float(earth.meridian_radius(la)), rel=1e-12, abs=0)
            assert rn == pytest.approx(float(earth.prime_vertical_radius(la)), rel=1e-12, abs=0)
            assert _mech.gravity_n(la, h) == pytest.approx(
                float(earth.normal_gravity(la, h)), rel=1e-12, abs=0)
            np.testing.assert_allclose(_mech.earth_rate_n(la), earth.earth_rate_ned(la),
                                       rtol=0, atol=1e-12 * 7.3e-5)
            np.testing.assert_allclose(_mech.transport_rate_n(la, h, v),
                                       earth.transport_rate_ned(la, h, v), rtol=1e-12,
                                       atol=1e-12 * np.abs(v).max() / 6.3e6)


# --------------------------------------------------------------------------- static


def _static(hours: float, lat: float = 45.0 * DEG, h: float = 100.0,
            yaw: float = 30.0 * DEG) -> tuple[np.ndarray, np.ndarray, np.ndarray, NavState]:
    """Exact increments of a level body at rest, heading ``yaw``: ω_ib_b = C_bn ω_ie,
    f_b = C_bn (0, 0, −g) (normal gravity includes the centrifugal term)."""
    n = round(hours * HOUR * RATE) + 1
    s0 = NavState.from_rpy(0.0, [lat, 0.3, h], np.zeros(3), [0.0, 0.0, yaw])
    w_b = s0.C_nb.T @ earth.earth_rate_ned(lat)
    f_b = s0.C_nb.T @ np.array([0.0, 0.0, -float(earth.normal_gravity(lat, h))])
    t = np.arange(n) * TAU
    return t, np.tile(w_b * TAU, (n, 1)), np.tile(f_b * TAU, (n, 1)), s0


def test_static_level_body_stays_put_for_an_hour() -> None:
    t, dth, dv, s0 = _static(1.0)
    tr = integrate(t, dth, dv, s0)
    dr = earth.lla_to_ned(*tr.lla[-1], *s0.lla)
    psi = _rotvec(tr.C_nb[-1] @ s0.C_nb.T)
    print(f"\nstatic 1 h at 45°N: |dr| = {np.linalg.norm(dr):.2e} m, "
          f"|v| = {np.abs(tr.v_ned).max():.2e} m/s, |dpsi| = {np.linalg.norm(psi):.2e} rad")
    # consistent gravity / Earth rate / Coriolis leave only rounding (~1e-15 per step over
    # 720k steps); any sign or frame slip would tilt the body at ~ω_ie and drift by km
    assert np.linalg.norm(dr) < 1e-3
    assert np.abs(tr.v_ned).max() < 1e-6
    assert np.linalg.norm(psi) < 1e-9
    # the check is sensitive: ignoring Earth rotation in the mechanization with the same gyro
    # data makes the attitude turn at ω_ie relative to NED and the position run away
    bad = integrate(t[: 60 * int(RATE)], dth[: 60 * int(RATE)], dv[: 60 * int(RATE)], s0,
                    earth_rotation=False)
    assert np.linalg.norm(earth.lla_to_ned(*bad.lla[-1], *s0.lla)) > 1.0


@njit(cache=True)
def _filter_like_loop(pos: np.ndarray, v: np.ndarray, q: np.ndarray, dth: np.ndarray,
                      dv: np.ndarray, dt: float) -> None:  # pragma: no cover - compiled
    """How the navigation filter calls the kernel: from its own numba loop."""
    prev_th, prev_v = dth[0], dv[0]
    for k in range(1, dth.shape[0]):
        _mech.mech_step(pos, v, q, dth[k], dv[k], prev_th, prev_v, dt, True)
        prev_th, prev_v = dth[k], dv[k]


def test_kernel_speed_and_call_from_numba() -> None:
    t, dth, dv, s0 = _static(1.0)  # 720k steps
    pos, v, q = s0.lla.copy(), s0.v_ned.copy(), s0.q_nb.copy()
    _filter_like_loop(pos.copy(), v.copy(), q.copy(), dth[:3], dv[:3], TAU)  # compile
    t0 = time.perf_counter()
    _filter_like_loop(pos, v, q, dth, dv, TAU)
    el = time.perf_counter() - t0
    print(f"\nmech_step: {el / (len(t) - 1) * 1e6:.3f} µs/step ({len(t) - 1} steps, numba loop)")
    tr = integrate(t, dth, dv, s0)
    # the same kernel inlined into another compiled loop: LLVM may order a few operations
    # differently (rounding, 1e-16 relative per step); over 1 h the unstable vertical channel
    # (time constant √(R/2g) ≈ 570 s) amplifies a systematic 1e-15 m/s² by τ² cosh(6.3) ≈ 1e8 s²
    print(f"integrate vs filter-like loop: {np.abs(pos - tr.lla[-1])}, "
          f"{np.abs(v - tr.v_ned[-1])}")
    np.testing.assert_allclose(pos[:2], tr.lla[-1, :2], rtol=0, atol=1e-14)
    np.testing.assert_allclose(pos[2], tr.lla[-1, 2], rtol=0, atol=1e-6)
    np.testing.assert_allclose(v, tr.v_ned[-1], rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- simulated drive


@pytest.fixture(scope="module", params=[True, False], ids=["earth", "no_earth"])
def drive(request: pytest.FixtureRequest) -> Truth:
    sc = Scenario(DRIVE, static_start=30.0, static_end=10.0, earth_rotation=request.param)
    assert sc.duration == pytest.approx(600.0)
    return simulate_trajectory(sc)


def _predicted_errors(tr: Truth, dth: np.ndarray, dv: np.ndarray, with_breaks: bool
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Attitude, velocity and position errors predicted from the truth (N, 3 each).

    Attitude: per step the two-sample coning term misses ``e = (dt⁴/24) ω × ω̈`` (exact for a
    linear rate; the leading term of a quadratic one), so ``δψ_k = δψ_{k−1} − C_nb e_k``
    (Ĉ = (I + [δψ×])C). ω = interval-mean rate, ω̈ its second difference (left out within 2
    epochs of a reference change, where ω̈ is not defined). Without ``breaks`` the first step
    after a change also takes its two-sample terms across the jump: the difference between
    the previous-interval and next-interval forms is added there (coning and sculling).
    Velocity: the tilt acting on the specific force, ``δv̇ = δψ × f_n``; position: ∫δv.
    """
    C = attitude.enu_flu_to_ned_frd(tr.C_nb)
    w = dth / TAU
    wdd = np.zeros_like(w)
    wdd[1:-1] = (w[2:] - 2.0 * w[1:-1] + w[:-2]) / TAU**2
    near = np.zeros(tr.n, dtype=bool)
    for b in tr.breaks:
        near[max(b - 1, 0):b + 3] = True
    wdd[near] = 0.0
    e_att = TAU**4 / 24.0 * np.cross(w, wdd)
    e_vel = np.zeros_like(e_att)
    if not with_breaks:
        for b in tr.breaks:
            k = b + 1
            e_att[k] += (np.cross(dth[k], dth[k + 1]) - np.cross(dth[k - 1], dth[k])) / 12.0
            e_vel[k] = (np.cross(dv[k], dth[k + 1]) + np.cross(dth[k], dv[k + 1])
                        - np.cross(dth[k - 1], dv[k]) - np.cross(dv[k - 1], dth[k])) / 12.0
    psi = np.cumsum(-np.einsum("nij,nj->ni", C, e_att), axis=0)
    f_n = np.einsum("nij,nj->ni", C, frd_from_flu(tr.f_b))
    vel = np.zeros_like(psi)
    vel[1:] = np.cumsum(np.cross(psi, f_n), axis=0)[:-1] * TAU
    vel -= np.cumsum(np.einsum("nij,nj->ni", C, e_vel), axis=0)
    pos = np.zeros_like(psi)
    pos[1:] = np.cumsum(0.5 * (vel[1:] + vel[:-1]), axis=0) * TAU
    return psi, vel, pos


@pytest.mark.parametrize("with_breaks", [True, False], ids=["breaks", "no_breaks"])
def test_drive_errors_are_the_algorithm_truncation(drive: Truth, with_breaks: bool) -> None:
    tr = drive
    dth, dv = frd_from_flu(tr.delta_theta_b), frd_from_flu(tr.delta_v_b)
    s0 = initial_from_truth(tr, 0)
    er = tr.scenario.earth_rotation
    nav = integrate(tr.time, dth, dv, s0, earth_rotation=er,
                    breaks=tr.breaks if with_breaks else None)
    dr = earth.lla_to_ned(*nav.lla.T, *tr.lla.T)  # estimate − truth, metres in the true NED
    dvel = nav.v_ned - tr.v_enu_local @ attitude.C_NED_ENU.T
    dpsi = _rotvec(nav.C_nb @ np.swapaxes(attitude.enu_flu_to_ned_frd(tr.C_nb), 1, 2))
    p_psi, p_vel, p_pos = _predicted_errors(tr, dth, dv, with_breaks)
    print(f"\ndrive 10 min, earth_rotation={er}, breaks={with_breaks}: "
          f"max |dr| = {_nmax(dr) * 1e3:.2f} mm (final {np.linalg.norm(dr[-1]) * 1e3:.2f} mm), "
          f"max |dv| = {_nmax(dvel):.2e} m/s, max |dpsi| = {_nmax(dpsi):.2e} rad; predicted "
          f"{_nmax(p_pos) * 1e3:.2f} mm, {_nmax(p_vel):.2e} m/s, {_nmax(p_psi):.2e} rad; "
          f"misfit {_nmax(dr - p_pos) / _nmax(p_pos):.1%}, {_nmax(dvel - p_vel) / _nmax(p_vel):.1%}"
          f", {_nmax(dpsi - p_psi) / _nmax(p_psi):.1%}")
    # Tolerance: the prediction keeps only the leading truncation term. Neglected: the next
    # order of the coning error (relative ≈ dt × the fastest mode, the suspension's
    # √γ_ω (1 + ζ) ≈ 13 1/s: ≈ 6 %), the sculling truncation (same order, enters velocity and
    # position only), the Schuler feedback (g/R)δr (≈ 2 % here) and first-order error
    # composition: ≈ 10-15 % together (measured: ≤ 5 % attitude, ≤ 12 % velocity/position);
    # 20 %. The prediction itself is ≈ 1.7 cm / 6e-5 m/s / 7e-8 rad, so these also bound the
    # errors: third order in dt, below the brief's "a few cm" after 10 min at 200 Hz.
    assert _nmax(dpsi - p_psi) <= 0.2 * _nmax(p_psi)
    assert _nmax(dvel - p_vel) <= 0.2 * _nmax(p_vel)
    assert _nmax(dr - p_pos) <= 0.2 * _nmax(p_pos)
    assert _nmax(dr) <= 1.2 * _nmax(p_pos) < 0.03  # the brief's "a few cm" upper limit


def test_initial_from_truth_frames(drive: Truth) -> None:
    tr = drive
    k = int(np.argmax(np.linalg.norm(tr.v_enu_local, axis=1)))  # a moving epoch
    s = initial_from_truth(tr, k)
    assert s.time == tr.time[k]
    np.testing.assert_array_equal(s.lla, tr.lla[k])
    ve, vn, vu = tr.v_enu_local[k]
    np.testing.assert_allclose(s.v_ned, [vn, ve, -vu], rtol=0, atol=0)
    # independent route: the NED/FRD rpy of the ENU/FLU rpy (roll, −pitch, π/2 − yaw)
    np.testing.assert_allclose(s.rpy, attitude.rpy_enu_flu_to_ned_frd(tr.rpy[k]), atol=1e-12)
    # body x is the same physical axis in FLU and FRD
    np.testing.assert_allclose(s.C_nb[:, 0], attitude.C_NED_ENU @ tr.C_nb[k][:, 0], atol=1e-15)
    with pytest.raises(InputError, match="k"):
        initial_from_truth(tr, tr.n)


# --------------------------------------------------------------------------- coning


def _coning_error(rate: float, corrected: bool, beta: float = 0.1, f_hz: float = 5.0,
                  duration: float = 10.0) -> tuple[float, float]:
    """Cone-axis attitude error after ``duration`` of classical coning, and its analytic value.

    Truth: q(t) = [cos β/2, sin β/2 cos Ωt, sin β/2 sin Ωt, 0], body rate
    ω_b = Ω (−sin β sin Ωt, sin β cos Ωt, −(1 − cos β)) (from 2 q* ⊗ q̇). Gyro increments are
    integrated in closed form, accelerometer increments (f_b = −C_bn g_n, so that the body
    stays at rest) by 8-point Gauss-Legendre quadrature per interval. With x = Ωh and
    A = Ω sin β, the per-step cone-axis (body z) coning term is (A²/Ω²)(x − sin x)/2 and the
    two-sample estimate (1/12) α_prev × α gives (A²/3Ω²) sin²(x/2) sin x; the uncorrected
    algorithm misses the first (drift ∝ h²), the corrected one their difference ≈ A² Ω³ h⁴/60.
    The n-frame drift is cos β times the body-z one (the body z axis cones at β).
    """
    h = 1.0 / rate
    W = 2.0 * math.pi * f_hz
    A = W * math.sin(beta)
    n = round(duration * rate) + 1
    t = np.arange(n) * h
    c, s = math.cos(beta / 2.0), math.sin(beta / 2.0)

    def quat(tt: np.ndarray) -> np.ndarray:
        return np.stack([np.full_like(tt, c), s * np.cos(W * tt), s * np.sin(W * tt),
                         np.zeros_like(tt)], axis=-1)

    t0 = t - h  # row k covers (t_k − h, t_k]; row 0 the interval before t_0
    dth = np.stack([(A / W) * (np.cos(W * t) - np.cos(W * t0)),
                    (A / W) * (np.sin(W * t) - np.sin(W * t0)),
                    np.full(n, -W * (1.0 - math.cos(beta)) * h)], axis=-1)
    lat = 45.0 * DEG
    g_n = np.array([0.0, 0.0, float(earth.normal_gravity(lat, 0.0))])
    xg, wg = np.polynomial.legendre.leggauss(8)
    dv = np.zeros((n, 3))
    for xi, wi in zip(xg, wg, strict=True):
        C = attitude.quat_to_dcm(quat(t0 + 0.5 * h * (xi + 1.0)))
        dv -= 0.5 * h * wi * np.einsum("nji,j->ni", C, g_n)
    pth, pdv = np.zeros_like(dth), np.zeros_like(dv)
    pdv[1:] = dv[:-1]
    if corrected:
        pth[1:] = dth[:-1]  # zero previous gyro increments switch the coning term off
    out = _mech.run(np.array([lat, 0.0, 0.0]), np.zeros(3), quat(np.zeros(1))[0], dth, dv,
                    pth, pdv, np.full(n, h), False)
    R = attitude.quat_to_dcm(out[-1, 6:10]) @ attitude.quat_to_dcm(quat(t[-1:]))[0].T
    x = W * h
    missed = (x - math.sin(x)) / 2.0
    if corrected:
        missed -= math.sin(x / 2.0) ** 2 * math.sin(x) / 3.0
    expected = -(A / W) ** 2 * missed / h * math.cos(beta) * duration
    return float(_rotvec(R)[2]), expected


def test_coning_two_sample_correction_order() -> None:
    e = {(r, c): _coning_error(r, c) for r in (200.0, 400.0) for c in (False, True)}
    for (r, c), (got, want) in e.items():
        print(f"\nconing 5 Hz, β = 0.1 rad, 10 s at {r:g} Hz, corrected={c}: "
              f"{got:.4e} rad (analytic {want:.4e})")
        # analytic to 2 %: the cos β projection and the neglected ω_z-coupled terms are
        # O(β²/2) = 0.5 % of the drift (4× margin)
        assert got == pytest.approx(want, rel=0.02)
    unc = e[200.0, False][0] / e[400.0, False][0]
    cor = e[200.0, True][0] / e[400.0, True][0]
    # halving h: no correction → 2nd order (ratio 4), two-sample → 4th order (ratio 16);
    # ±10 % covers the O(x²) = 2.5 % next-order terms at x = Ωh = 0.16
    assert unc == pytest.approx(4.0, rel=0.1)
    assert cor == pytest.approx(16.0, rel=0.1)
    assert abs(e[200.0, True][0]) < abs(e[200.0, False][0]) / 100.0


# --------------------------------------------------------------------------- API


def test_from_rates_and_frd() -> None:
    rng = np.random.default_rng(3)
    g, a = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    inc = from_rates(g, a, 0.01)
    assert isinstance(inc, Increments)
    np.testing.assert_array_equal(inc.dtheta_b, g * 0.01)
    np.testing.assert_array_equal(inc.dv_b, a * 0.01)
    assert not inc.dv_b.flags.writeable
    dt = np.linspace(0.01, 0.02, 5)
    np.testing.assert_array_equal(from_rates(g, a, dt).dv_b, a * dt[:, None])
    np.testing.assert_array_equal(frd_from_flu(g), g * [1.0, -1.0, -1.0])
    np.testing.assert_array_equal(frd_from_flu([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])
    for kwargs, name in (({"dt": 0.0}, "dt"), ({"dt": np.ones(4)}, "dt"),
                         ({"accel_b": a[:4]}, "accel_b"), ({"gyro_b": g[:, :2]}, "gyro_b")):
        args = {"gyro_b": g, "accel_b": a, "dt": 0.01} | kwargs
        with pytest.raises(InputError, match=name):
            from_rates(**args)  # type: ignore[arg-type]


def test_navstate_and_trajectory() -> None:
    s = NavState.from_rpy(1.5, [0.7, 0.1, 20.0], [1.0, 2.0, 3.0], [0.1, -0.2, 2.5])
    np.testing.assert_allclose(s.rpy, [0.1, -0.2, 2.5], atol=1e-14)
    np.testing.assert_allclose(attitude.quat_to_dcm(s.q_nb), s.C_nb, atol=1e-15)
    assert not s.lla.flags.writeable
    assert s.to_dict()["time"] == 1.5
    with pytest.raises(InputError, match="C_nb"):
        NavState(0.0, np.zeros(3), np.zeros(3), 2.0 * np.eye(3))
    with pytest.raises(InputError, match="lla"):
        NavState(0.0, np.array([2.0, 0.0, 0.0]), np.zeros(3), np.eye(3))
    t, dth, dv, s0 = _static(10.0 / HOUR)
    tr = integrate(t, dth, dv, s0)
    assert isinstance(tr, Trajectory) and tr.n == len(t)
    assert not tr.q_nb.flags.writeable
    np.testing.assert_array_equal(tr.lla[0], s0.lla)
    np.testing.assert_allclose(tr.state(tr.n - 1).rpy, s0.rpy, atol=1e-12)
    np.testing.assert_allclose(tr.rpy, attitude.quat_to_rpy(tr.q_nb), atol=0)
    assert tr.to_dict()["n_epochs"] == tr.n


@pytest.mark.parametrize("change, name", [
    ({"time": np.arange(10.0)[::-1]}, "time"),
    ({"dtheta_b": np.zeros((9, 3))}, "dtheta_b"),
    ({"dv_b": np.full((10, 3), np.nan)}, "dv_b"),
    ({"initial": "state"}, "initial"),
    ({"breaks": [12]}, "breaks"),
    ({"breaks": [1.5]}, "breaks"),
])
def test_integrate_rejects_bad_input(change: dict[str, object], name: str) -> None:
    s0 = NavState(0.0, np.array([0.7, 0.0, 0.0]), np.zeros(3), np.eye(3))
    args: dict[str, object] = {"time": np.arange(10.0) * TAU, "dtheta_b": np.zeros((10, 3)),
                               "dv_b": np.zeros((10, 3)), "initial": s0}
    args |= {k: v for k, v in change.items() if k != "breaks"}
    with pytest.raises(InputError, match=name):
        integrate(args["time"], args["dtheta_b"], args["dv_b"], args["initial"],  # type: ignore[arg-type]
                  breaks=change.get("breaks"))  # type: ignore[arg-type]
    with pytest.raises(InputError, match="initial"):
        integrate(np.arange(10.0) + 1.0, np.zeros((10, 3)), np.zeros((10, 3)), s0)
