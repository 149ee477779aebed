"""Tests of imunoise.nav.measurements: every unit's H against central finite differences of its
residual and of the predicted measurement (the estimate perturbed by each error state according
to its definition, written out here independently of the filter), R and the return codes of
every unit, the χ² gate at 0.99 and 1.01 of its threshold, the protocol's checks, the
closed-loop reset against the definitions, the Ackermann angles against eq. 39, and eq. 43
against the simulator's exact wheel speeds."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from imunoise.constants import DEG, WGS84_A, WGS84_E2
from imunoise.errors import InputError
from imunoise.geo import attitude
from imunoise.nav import measurements as M
from imunoise.nav.filter import dynamics
from imunoise.nav.measurements import protocol
from imunoise.nav.measurements.kinds import (
    gnss_position,
    gnss_velocity,
    nhc,
    wheel_speed,
    zaru,
    zupt,
)
from imunoise.noise.models import AxisNoise, GaussMarkov, NoiseModel
from imunoise.simulate.trajectory import Scenario, Segment, Vehicle, simulate_trajectory


def model() -> NoiseModel:
    g = AxisNoise("gyro", white=3e-5, turn_on_bias=1e-3, scale_factor=5e-4,
                  gauss_markov=(GaussMarkov(2e-5, 50.0),))
    a = AxisNoise("accel", white=2e-4, turn_on_bias=1e-2, random_walk=1e-5, scale_factor=3e-4,
                  gauss_markov=(GaussMarkov(1e-3, 30.0),))
    return NoiseModel.isotropic(g, a, "test")


def _radii(lat: float) -> tuple[float, float]:
    s = math.sin(lat)
    d = 1.0 - WGS84_E2 * s * s
    return WGS84_A * (1.0 - WGS84_E2) / d**1.5, WGS84_A / math.sqrt(d)


def _quat(C: np.ndarray) -> np.ndarray:
    x, y, z, w = Rotation.from_matrix(C).as_quat()
    return np.array([w, x, y, z])


def perturb(s: M.NavState, lay: M.StateLayout, dx: np.ndarray) -> M.NavState:
    """The estimate whose error w.r.t. the true state ``s`` is ``dx`` (to first order).

    Definitions (module docstring of imunoise.nav.measurements): δN = (R_M+h)(L̂ − L), δE =
    (R_N+h)cos L (λ̂ − λ), δD = −(ĥ − h); δv = v̂ − v; Ĉ = exp([δψ×]) C; accel/gyro states:
    residual errors of the corrected output, so the estimate is true − (1 + s)δ and the
    corrected gyro rate ω̂ = ω + δb_g + diag(ω)δs_g + Σδgm; wheel scale ε̂ = ε + δε; GNSS
    position error ê_g = e_g + δe_g.
    """
    lat, lon, h = s.lla
    rm, rn = _radii(lat)
    lla = np.array([lat + dx[0] / (rm + h), lon + dx[1] / ((rn + h) * math.cos(lat)), h - dx[2]])
    C = Rotation.from_rotvec(dx[6:9]).as_matrix() @ s.C_nb
    sens = np.array(s.sens, dtype=float)
    w = np.array(s.omega_ib_b, dtype=float)
    for k in range(lay.n - 9):
        d = dx[9 + k]
        kind, ax = int(lay.skind[k]), int(lay.sax[k])
        if kind >= 2:
            sens[k] += d
            continue
        s0 = lay.sa0 if kind == 0 else lay.sg0
        sens[k] -= (1.0 + (s.sens[s0 - 9 + ax] if s0 >= 0 else 0.0)) * d
        if kind == 1:
            is_scale = s0 >= 0 and s0 - 9 <= k < s0 - 6
            w[ax] += (s.omega_ib_b[ax] if is_scale else 1.0) * d
    return M.NavState(lla, s.v_ned + dx[3:6], _quat(C), sens, w)


# perturbation sizes per state group: large enough for rounding (lat ulp ≈ 7e-10 m), small
# enough that the O(ε²) terms of the central difference stay below 1e-9 relative
_EPS = {"dr": 1e-2, "dv": 1e-4, "dp": 1e-6, "ba": 1e-6, "bg": 1e-7, "sa": 1e-6, "sg": 1e-6,
        "ep": 1e-6, "eg": 1e-2}


def fd_jacobian(f, s: M.NavState, lay: M.StateLayout,  # type: ignore[no-untyped-def]
                scale: float = 1.0) -> np.ndarray:
    cols = []
    for j, name in enumerate(lay.states):
        e = np.zeros(lay.n)
        eps = _EPS[name[:2]] * scale
        e[j] = eps
        cols.append((np.atleast_1d(f(perturb(s, lay, e))) - np.atleast_1d(
            f(perturb(s, lay, -e)))) / (2.0 * eps))
    return np.column_stack(cols)


def assert_jacobian(H: np.ndarray, Hfd: np.ndarray, rtol: float = 1e-6) -> None:
    """Every entry within rtol of the largest entry of its row (the brief's 1e-6 relative)."""
    H = np.atleast_2d(H)
    scale = np.max(np.abs(H), axis=1, keepdims=True)
    err = np.abs(H - Hfd) / scale
    assert err.max() <= rtol, (err.max(), np.unravel_index(np.argmax(err), err.shape))


def nominals(lay: M.StateLayout, count: int = 3) -> list[M.NavState]:
    rng = np.random.default_rng(11)
    out = []
    for i in range(count):
        C = Rotation.from_euler("ZYX", rng.uniform([-180, -20, -20], [180, 20, 20]),
                                degrees=True).as_matrix()
        out.append(M.NavState([rng.uniform(-1.2, 1.2), rng.uniform(-3, 3), rng.uniform(0, 2000)],
                              rng.normal(0, 10, 3), _quat(C), rng.normal(0, 1e-3, lay.n - 9),
                              rng.normal(0, 0.2, 3)))
        del i
    return out


@pytest.fixture(scope="module", params=["ins15", "ins21", "ins15+gnss_errors"])
def lay(request: pytest.FixtureRequest) -> M.StateLayout:
    core, _, extra = str(request.param).partition("+")
    return M.state_layout(model(), core, 200.0, wheel_scale="per_wheel", wheels=M.WHEEL_NAMES,
                          gnss_error_tau=30.0 if extra else 0.0,
                          gnss_error_sigma=(1.0, 1.5, 2.0))


LEVER = np.array([0.3, -0.2, -1.1])


def test_gnss_position_jacobian(lay: M.StateLayout) -> None:
    for s in nominals(lay):
        z0, H = M.gnss_position(s, lay, LEVER)
        rm, rn = _radii(float(s.lla[0]))
        D = np.diag([rm + s.lla[2], (rn + s.lla[2]) * math.cos(s.lla[0]), -1.0])
        # geodetic coordinates resolve 7e-10 m: perturb 1000 times more (the O(ε²) relative
        # terms of the rotation, ε²/6 ≈ 2e-7 at 1e-3 rad, stay below the tolerance); H leaves
        # out the lever arm's curvature terms, of relative size |l|/R ≈ 2e-7 (docs)
        Hfd = fd_jacobian(lambda x, D=D, z0=z0: D @ (M.gnss_position(x, lay, LEVER)[0] - z0),
                          s, lay, scale=1e3)
        assert_jacobian(H, Hfd, rtol=1e-6)
        rm, rn = _radii(float(s.lla[0]))
        ln = s.C_nb @ LEVER + (s.sens[lay.g0 - 9:][:3] if lay.g0 >= 0 else 0.0)  # + ê_g
        np.testing.assert_allclose(z0, [s.lla[0] + ln[0] / (rm + s.lla[2]),
                                        s.lla[1] + ln[1] / ((rn + s.lla[2]) * math.cos(s.lla[0])),
                                        s.lla[2] - ln[2]], rtol=0, atol=1e-12)


def test_gnss_velocity_jacobian(lay: M.StateLayout) -> None:
    for s in nominals(lay):
        z0, H = M.gnss_velocity(s, lay, LEVER)
        assert_jacobian(H, fd_jacobian(lambda x: M.gnss_velocity(x, lay, LEVER)[0], s, lay))
        w_ie = 7.292115e-5 * np.array([math.cos(s.lla[0]), 0.0, -math.sin(s.lla[0])])
        w_eb = s.omega_ib_b - s.C_nb.T @ w_ie
        np.testing.assert_allclose(z0, s.v_ned + s.C_nb @ np.cross(w_eb, LEVER), atol=1e-12)


@pytest.mark.parametrize("wheel", M.WHEEL_NAMES)
def test_wheel_speed_jacobian(lay: M.StateLayout, wheel: str) -> None:
    arm = {"FL": [1.2, -0.8, 0.3], "FR": [1.2, 0.8, 0.3], "BL": [-1.5, -0.8, 0.3],
           "BR": [-1.5, 0.8, 0.3]}[wheel]
    u = M.wheel_direction(wheel, 0.3, 2.7, 1.6)
    for s in nominals(lay):
        z0, H = M.wheel_speed(s, lay, arm, u, wheel)
        assert_jacobian(H, fd_jacobian(lambda x: M.wheel_speed(x, lay, arm, u, wheel)[0], s, lay))
        w_ie = 7.292115e-5 * np.array([math.cos(s.lla[0]), 0.0, -math.sin(s.lla[0])])
        w_eb = s.omega_ib_b - s.C_nb.T @ w_ie
        eps = s.sens[lay.wst[M.WHEEL_NAMES.index(wheel)] - 9]
        want = u @ (s.C_nb.T @ s.v_ned + np.cross(w_eb, arm)) / (1.0 + eps)
        assert z0 == pytest.approx(want, rel=1e-13)


def test_nhc_zupt_zaru_jacobians(lay: M.StateLayout) -> None:
    arm = [-1.5, 0.0, 0.3]
    for s in nominals(lay):
        _, H = M.nhc(s, lay, arm)
        assert_jacobian(H, fd_jacobian(lambda x: M.nhc(x, lay, arm)[0], s, lay))
        _, H = M.zupt(s, lay)
        assert_jacobian(H, fd_jacobian(lambda x: M.zupt(x, lay)[0], s, lay))
        _, H = M.zaru(s, lay)
        assert_jacobian(H, fd_jacobian(lambda x: M.zaru(x, lay)[0], s, lay))


def test_inject_moves_the_nominal_by_the_definitions(lay: M.StateLayout) -> None:
    """Feedback: the injected nominal is the 'true' state of an estimate with error dx."""
    rng = np.random.default_rng(5)
    for s in nominals(lay):
        dx = rng.normal(0.0, 1.0, lay.n) * np.r_[[2.0] * 3, [0.1] * 3, [1e-2] * 3,
                                                [1e-3] * (lay.n - 9)]
        t = M.inject(s, lay, dx)
        rm, rn = _radii(float(s.lla[0]))
        h = float(s.lla[2])
        # lat/lon hold positions to ulp(1 rad)·R ≈ 1.4e-9 m: atol 1e-8 m
        np.testing.assert_allclose((s.lla[0] - t.lla[0]) * (rm + h), dx[0], atol=1e-8)
        np.testing.assert_allclose((s.lla[1] - t.lla[1]) * (rn + h) * math.cos(s.lla[0]), dx[1],
                                   atol=1e-8)
        assert -(s.lla[2] - t.lla[2]) == pytest.approx(dx[2], rel=1e-12)
        np.testing.assert_allclose(s.v_ned - t.v_ned, dx[3:6], rtol=1e-12)
        # Ĉ C_newᵀ is exactly exp([δψ×])
        np.testing.assert_allclose(attitude.dcm_to_rotvec(s.C_nb @ t.C_nb.T), dx[6:9],
                                   rtol=1e-9, atol=1e-15)
        for k in range(lay.n - 9):
            kind, ax = int(lay.skind[k]), int(lay.sax[k])
            if kind >= 2:
                assert s.sens[k] - t.sens[k] == pytest.approx(dx[9 + k], rel=1e-12)
                continue
            s0 = lay.sa0 if kind == 0 else lay.sg0
            f = 1.0 + (s.sens[s0 - 9 + ax] if s0 >= 0 else 0.0)
            assert (t.sens[k] - s.sens[k]) / f == pytest.approx(dx[9 + k], rel=1e-12)


def test_inject_then_perturb_is_identity_to_second_order(lay: M.StateLayout) -> None:
    s = nominals(lay, 1)[0]
    dx = np.r_[[1.0] * 3, [0.01] * 3, [1e-4] * 3, [1e-6] * (lay.n - 9)]
    back = perturb(M.inject(s, lay, dx), lay, dx)
    np.testing.assert_allclose(back.lla[:2], s.lla[:2], rtol=0, atol=1e-13)  # (1e-6)² rad
    np.testing.assert_allclose(back.v_ned, s.v_ned, atol=1e-12)
    np.testing.assert_allclose(back.C_nb, s.C_nb, atol=1e-8)  # second order in δψ = 1e-4


def test_ackermann_matches_eq39_and_is_continuous() -> None:
    d_fb, d_lr = 2.7, 1.6
    th = np.linspace(-40, 40, 81) * DEG
    th_l, th_r = M.ackermann_angles(th, d_fb, d_lr)
    k = d_lr / (2 * d_fb)
    np.testing.assert_allclose(np.tan(th_l), np.sin(th) / (np.cos(th) - k * np.sin(th)),
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.tan(th_r), np.sin(th) / (np.cos(th) + k * np.sin(th)),
                               rtol=1e-12, atol=1e-15)
    # geometric meaning: every wheel's normal passes through the same turning centre
    r_b = d_fb / np.tan(th[th != 0])
    np.testing.assert_allclose(d_fb / np.tan(th_l[th != 0]), r_b - d_lr / 2, rtol=1e-10)
    np.testing.assert_allclose(d_fb / np.tan(th_r[th != 0]), r_b + d_lr / 2, rtol=1e-10)
    # eq. 189 series (3rd order) close to the exact angle for small θ_S
    small = np.abs(th) <= 5 * DEG
    series = th + k * th**2 + k**2 * th**3
    assert np.max(np.abs(series[small] - th_l[small])) < 1e-5


def test_eq43_reproduces_the_simulated_wheel_speeds() -> None:
    """Without suspension motion (zero roll/pitch gradients) body and road frames coincide and
    eq. 43 at the IMU point must give the simulator's wheel-centre speeds to rounding."""
    veh = Vehicle(roll_gradient=0.0, pitch_gradient=0.0)
    sc = Scenario((Segment(8.0, 10.0, 0.0), Segment(6.0, 8.0, 20 * DEG),
                   Segment(6.0, 6.0, -25 * DEG)), vehicle=veh, static_start=1.0,
                  static_end=1.0, heading=0.3)
    tr = simulate_trajectory(sc)
    lay = M.state_layout(model(), "ins15", 200.0)
    F = np.diag([1.0, -1.0, -1.0])  # FLU → FRD
    arm_f = -np.array(veh.lever_arm_b)  # F from the IMU (level body), FLU
    arms = {w: arm_f + np.array(d) for w, d in (("FL", [0, 0.8, 0]), ("FR", [0, -0.8, 0]),
                                                 ("BL", [-2.7, 0.8, 0]), ("BR", [-2.7, -0.8, 0]))}
    for k in range(100, tr.n, 400):
        C = attitude.enu_flu_to_ned_frd(tr.C_nb[k])
        v_ned = attitude.C_NED_ENU @ tr.v_enu_local[k]
        s = M.NavState(tr.lla[k], v_ned, _quat(C), np.zeros(lay.n - 9), F @ tr.omega_ib_b[k])
        for j, w in enumerate(M.WHEEL_NAMES):
            u = M.wheel_direction(w, float(tr.steer[k]), veh.wheelbase, veh.track)
            z, _ = M.wheel_speed(s, lay, F @ arms[w], u)
            # rounding: truth from RK4 states and ECEF conversions (~1e-9 m/s)
            assert z == pytest.approx(tr.wheel_speed[k, j], abs=1e-7), (k, w)


def test_bad_inputs_name_the_field() -> None:
    lay = M.state_layout(model(), "ins15", 200.0)
    s = nominals(lay, 1)[0]
    with pytest.raises(InputError, match=r"NavState\.q_nb"):
        M.NavState(s.lla, s.v_ned, [1.0, 1.0, 0.0, 0.0], s.sens)
    with pytest.raises(InputError, match=r"state\.sens"):
        M.gnss_position(dataclasses.replace(s, sens=np.zeros(3)), lay, LEVER)
    with pytest.raises(InputError, match="lever_arm_b"):
        M.gnss_position(s, lay, [1.0, 2.0])
    with pytest.raises(InputError, match="wheel_scale"):
        M.state_layout(model(), "ins15", wheel_scale="both")
    with pytest.raises(InputError, match="wheel"):
        M.wheel_direction("XX", 0.0, 2.7, 1.6)
    with pytest.raises(InputError, match="dx"):
        M.inject(s, lay, np.zeros(3))


# --------------------------------------------------------------------------- the units themselves


def residual_jacobian(unit: protocol.MeasurementUnit, s: M.NavState, lay: M.StateLayout,
                      par: np.ndarray, table: np.ndarray | None = None, row: int = -1,
                      scale: float = 1.0, **ctx_kw: object) -> tuple[protocol.Innovation,
                                                                     np.ndarray]:
    """The unit at ``s`` and the central finite difference of its residual r (navlie-style:
    the measurement z of the table fixed, the state perturbed by each error state; the epoch
    context, interval means included, follows the perturbed state: a point measurement)."""
    def r(x: M.NavState) -> np.ndarray:
        ctx = protocol.epoch_context(x, time=0.0, **ctx_kw)  # type: ignore[arg-type]
        return protocol.evaluate(unit, x, lay, par, table, row, ctx=ctx).r
    inn = protocol.evaluate(unit, s, lay, par, table, row,
                            ctx=protocol.epoch_context(s, time=0.0, **ctx_kw))  # type: ignore
    return inn, fd_jacobian(r, s, lay, scale)


def test_gnss_position_unit_residual_and_R(lay: M.StateLayout) -> None:
    """r = diag(R_M+h, (R_N+h)cos L, −1)(ẑ − z) in NED metres, H = ∂r/∂δx, R = w σ²_fix."""
    var = np.array([0.5, 0.8, 2.0])
    for s in nominals(lay):
        z0, _ = M.gnss_position(s, lay, LEVER)
        fix = z0 + np.array([2.0 / 6.4e6, -1.0 / 6.4e6, 0.7])  # z a few metres off ẑ
        tab = gnss_position.table([0.0], [fix], [var])
        par = gnss_position.params(LEVER, white=0.25)
        inn, Hfd = residual_jacobian(gnss_position.UNIT, s, lay, par, tab, 0, scale=1e3)
        assert inn.m == 3
        assert_jacobian(inn.H, Hfd, rtol=1e-6)
        np.testing.assert_allclose(inn.R, 0.25 * var, rtol=1e-15)
        rm, rn = _radii(float(s.lla[0]))
        h = float(s.lla[2])
        want = [(z0[0] - fix[0]) * (rm + h), (z0[1] - fix[1]) * (rn + h) * math.cos(s.lla[0]),
                -(z0[2] - fix[2])]
        np.testing.assert_allclose(inn.r, want, rtol=1e-9)
        if lay.g0 >= 0:  # the fix's σ sets the GNSS error states' driving PSD 2·fraction·σ²/τ
            qs = np.zeros(lay.n - 9)
            par_g = gnss_position.params(LEVER, fraction=0.5, dec=lay.dec[lay.g0 - 9:][:3])
            protocol.evaluate(gnss_position.UNIT, s, lay, par_g, tab, 0, qs=qs)
            np.testing.assert_allclose(qs[lay.g0 - 9:], 2.0 * 0.5 * var / 30.0, rtol=1e-15)


def test_gnss_position_residual_wraps_the_longitude(lay: M.StateLayout) -> None:
    s = dataclasses.replace(nominals(lay, 1)[0], lla=np.array([0.5, math.pi - 1e-7, 100.0]))
    z0, _ = M.gnss_position(s, lay, np.zeros(3))
    fix = np.array([z0[0], -math.pi + 1e-7, z0[2]])  # 2e-7 rad further east, across ±180°
    inn = protocol.evaluate(gnss_position.UNIT, s, lay, gnss_position.params(np.zeros(3)),
                            gnss_position.table([0.0], [fix], [np.ones(3)]), 0)
    _, rn = _radii(0.5)
    want = (z0[1] - (fix[1] + 2.0 * math.pi)) * (rn + 100.0) * math.cos(0.5)  # ≈ −1.1 m
    assert inn.r[1] == pytest.approx(want, rel=1e-6) and -1.2 < want < -1.0


def test_gnss_velocity_unit_residual_and_R(lay: M.StateLayout) -> None:
    row = np.array([[0.0, 1.0, -2.0, 0.3, 0.01, 0.02, 0.04]])
    for s in nominals(lay):
        inn, Hfd = residual_jacobian(gnss_velocity.UNIT, s, lay, gnss_velocity.params(LEVER),
                                     row, 0)
        assert inn.m == 3
        assert_jacobian(inn.H, Hfd)
        np.testing.assert_allclose(inn.r, inn.zhat - row[0, 1:4], rtol=1e-15)
        np.testing.assert_array_equal(inn.R, row[0, 4:7])


ARMS = np.array([[1.2, -0.8, 0.3], [1.2, 0.8, 0.3], [-1.5, -0.8, 0.3], [-1.5, 0.8, 0.3]])


@pytest.mark.parametrize("mode", ["rear", "four_steer"])
def test_wheel_unit_residual_and_R(lay: M.StateLayout, mode: str) -> None:
    """Interval means equal to the instantaneous values: the unit is eq. 43 per wheel used, its
    H the FD of the residual (θ_S from the steering sensor; "four" takes it from the mean yaw
    rate, whose state dependence is not in H by design)."""
    used = [0, 0, 1, 1] if mode == "rear" else [1, 1, 1, 1]
    par = wheel_speed.params(ARMS, used, sigma=0.07, wheelbase=2.7, track=1.6, mode=mode)
    row = np.array([[0.0, 0.1, 5.0, 5.1, 4.9, 5.2, 0.25]])
    for s in nominals(lay):
        inn, Hfd = residual_jacobian(wheel_speed.UNIT, s, lay, par, row, 0)
        assert inn.m == sum(used)
        assert_jacobian(inn.H, Hfd)
        np.testing.assert_array_equal(inn.R, np.full(inn.m, 0.07**2))
        wheels = [w for w, u in zip(M.WHEEL_NAMES, used, strict=True) if u]
        for i, w in enumerate(wheels):  # the same as the point model of the old API
            u = M.wheel_direction(w, 0.25, 2.7, 1.6)
            z, _ = M.wheel_speed(s, lay, ARMS[M.WHEEL_NAMES.index(w)], u, w)
            assert inn.zhat[i] == pytest.approx(z, rel=1e-12, abs=1e-12)
            assert inn.r[i] == pytest.approx(z - row[0, 2 + M.WHEEL_NAMES.index(w)], abs=1e-12)


def test_wheel_unit_uses_the_interval_means_and_skips() -> None:
    lay = M.state_layout(model(), "ins15", 200.0)
    s = nominals(lay, 1)[0]
    par = wheel_speed.params(ARMS, [0, 0, 1, 1], sigma=0.1, wheelbase=2.7, track=1.6,
                             mode="rear")
    row = np.array([[10.0, 0.1, 0.0, 0.0, 3.0, 3.0, 0.0]])
    cv, web = np.array([4.0, 0.1, -0.2]), np.array([0.0, 0.01, 0.3])
    ctx = protocol.epoch_context(s, time=10.0, interval_s=0.1, cv_mean=cv, w_eb_mean=web)
    inn = protocol.evaluate(wheel_speed.UNIT, s, lay, par, row, 0, ctx=ctx)
    for i, w in enumerate((2, 3)):  # uᵀ(mean C_bn v + mean ω_eb × r), u = body x
        assert inn.zhat[i] == pytest.approx(cv[0] + np.cross(web, ARMS[w])[0], rel=1e-12)
    # the interval opened after the sample's start (the filter started inside it): skipped
    late = protocol.epoch_context(s, time=10.0, interval_s=0.05)
    assert protocol.evaluate(wheel_speed.UNIT, s, lay, par, row, 0, ctx=late).m == \
        protocol.SKIPPED
    none = wheel_speed.params(ARMS, [0, 0, 0, 0], sigma=0.1, wheelbase=2.7, track=1.6,
                              mode="none")
    assert protocol.evaluate(wheel_speed.UNIT, s, lay, none, row, 0, ctx=ctx).m == \
        protocol.SKIPPED


def test_nhc_zupt_zaru_units_residual_and_R(lay: M.StateLayout) -> None:
    arm = [-1.5, 0.0, 0.3]
    for s in nominals(lay):
        inn, Hfd = residual_jacobian(nhc.UNIT, s, lay, nhc.params(arm, (0.04, 0.2)))
        assert inn.m == 2
        assert_jacobian(inn.H, Hfd)
        np.testing.assert_allclose(inn.R, [0.04**2, 0.2**2], rtol=1e-15)
        np.testing.assert_array_equal(inn.r, inn.zhat)
        inn, Hfd = residual_jacobian(zupt.UNIT, s, lay, zupt.params(0.03))
        assert inn.m == 3
        assert_jacobian(inn.H, Hfd)
        np.testing.assert_array_equal(inn.r, s.v_ned)
        np.testing.assert_allclose(inn.R, np.full(3, 0.03**2), rtol=1e-15)
        inn, Hfd = residual_jacobian(zaru.UNIT, s, lay, zaru.params(lay.qg, 1e-5), window_s=2.0)
        assert inn.m == 3
        assert_jacobian(inn.H, Hfd)
        np.testing.assert_allclose(inn.R, np.asarray(lay.qg) / 2.0 + 1e-10, rtol=1e-12)
    empty = protocol.epoch_context(s, window_s=0.0)
    assert protocol.evaluate(zaru.UNIT, s, lay, zaru.params(lay.qg), ctx=empty).m == \
        protocol.NO_UPDATE


def test_units_describe_their_schedule() -> None:
    units = {u.name: u for u in M.units()}
    assert tuple(units)[:6] == ("gnss_pos", "gnss_vel", "wheels", "nhc", "zupt", "zaru")
    assert units["zupt"].schedule.when == units["zaru"].schedule.when == "static"
    assert units["nhc"].schedule == protocol.Schedule(by="epochs", when="moving")
    assert units["wheels"].schedule.consumes_interval and units["zaru"].schedule.consumes_window
    assert units["gnss_pos"].init is not None and units["gnss_pos"].schedule.needs_heading
    assert [u.name for u in sorted(M.units()[:6], key=lambda u: u.order)] == [
        "wheels", "nhc", "zupt", "zaru", "gnss_pos", "gnss_vel"]
    assert "zupt_sigma" in units["zupt"].config and units["wheels"].max_rows == 4


# --------------------------------------------------------------------------- the gate


@pytest.mark.parametrize("m", [1, 3, 2, 5, 7, 12, 32])
def test_gate_accepts_099_and_rejects_101_of_the_threshold(m: int) -> None:
    """NIS = 0.99·χ²_m(1 − α) accepted, 1.01·χ²_m(1 − α) rejected, for every row count up to
    MAX_ROWS (a variable-size measurement gates with its own m)."""
    rng = np.random.default_rng(m)
    n = 15
    A = rng.normal(size=(n, n))
    P = A @ A.T
    H = rng.normal(size=(m, n))
    R = rng.uniform(0.5, 2.0, m)
    S = H @ P @ H.T + np.diag(R)
    thr = dynamics.gate_thresholds(1e-4, protocol.MAX_ROWS)
    assert thr[m] == pytest.approx(chi2.ppf(1 - 1e-4, m), rel=1e-12)
    d = rng.normal(size=m)
    for c, want in ((0.99, dynamics.S_ACCEPTED), (1.01, dynamics.S_REJECTED)):
        r = d * math.sqrt(c * thr[m] / float(d @ np.linalg.solve(S, d)))
        P2, dx = P.copy(), np.zeros(n)
        nis, st = dynamics.kf_update(P2, H, r, R, m, thr[m], dx, np.zeros((n, m)),
                                     np.zeros((m, m)), np.zeros((m, m)), np.zeros((n, m)),
                                     np.zeros((n, n)))
        assert nis == pytest.approx(c * thr[m], rel=1e-9) and st == want, (c, nis, thr[m])
        assert (st == dynamics.S_ACCEPTED) == bool(dx.any())
    assert np.all(np.isinf(dynamics.gate_thresholds(0.0, 4)[1:]))


# --------------------------------------------------------------------------- protocol checks


def test_protocol_rejects_bad_units_and_data() -> None:
    from numba import njit

    @njit
    def loose(x):  # type: ignore[no-untyped-def]
        return 0

    with pytest.raises(InputError, match="predict"):
        protocol.MeasurementUnit("x", loose, lambda ctx: None, 1)
    with pytest.raises(InputError, match="max_rows"):
        protocol.MeasurementUnit("x", zupt.predict, lambda ctx: None, 0)
    with pytest.raises(InputError, match="name"):
        protocol.MeasurementUnit("not a name", zupt.predict, lambda ctx: None, 3)
    with pytest.raises(InputError, match="init"):
        protocol.MeasurementUnit("x", zupt.predict, lambda ctx: None, 3,
                                 init=gnss_position.heading_init)
    with pytest.raises(InputError, match=r"Schedule\.when"):
        protocol.Schedule(by="epochs", when="sometimes")
    with pytest.raises(InputError, match=r"UnitData\.table"):
        protocol.UnitData([1.0], [[1.0, 0.0], [0.5, 0.0]])
    with pytest.raises(InputError, match=r"UnitData\.every"):
        protocol.UnitData([1.0], every=0)
    with pytest.raises(InputError, match="already registered"):
        M.register(zupt.UNIT)
    with pytest.raises(InputError, match="built-in"):
        M.unregister("zupt")
    with pytest.raises(InputError, match="no measurement unit"):
        M.get("baro")
