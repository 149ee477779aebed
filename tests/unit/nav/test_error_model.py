"""Tests of imunoise.nav.error_model: Van Loan vs closed forms, F vs a finite-difference Jacobian of
a nonlinear NED mechanisation, discrete values, ADEV figures reproduced, P0 and layout rules."""

from __future__ import annotations

import json
import math
from collections.abc import Callable

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from imunoise.constants import DEG, DEG_PER_HOUR, OMEGA_EARTH, WGS84_A, WGS84_E2
from imunoise.errors import InputError
from imunoise.nav.error_model import (
    ErrorStateModel,
    Nominal,
    build,
    discrete,
    discretize,
    error_dynamics,
    normal_gravity,
    van_loan,
)
from imunoise.noise.models import FLICKER_FLOOR, AxisNoise, GaussMarkov, NoiseModel
from imunoise.stats.deviations import deviation

N_G = 0.15 * DEG / 60  # ARW 0.15 deg/√h → rad/s/√Hz (eq. 134)
N_A = 0.05 / 60  # VRW 0.05 m/s/√h → m/s²/√Hz (eq. 138)


def mixed_model() -> NoiseModel:
    """Axes exercising every bias-state rule (RW+GM, GM only, two GMs, RW+turn-on)."""
    g_x = AxisNoise("gyro", white=N_G, random_walk=1e-6, turn_on_bias=1e-3,
                    gauss_markov=(GaussMarkov(1e-5, 50.0),))
    g_y = AxisNoise("gyro", white=N_G, gauss_markov=(GaussMarkov(1e-5, 50.0),
                                                     GaussMarkov(2e-5, 500.0)))
    a_x = AxisNoise("accel", white=N_A, gauss_markov=(GaussMarkov(1e-3, 30.0),),
                    scale_factor=5e-4)
    a_y = AxisNoise("accel", white=N_A, random_walk=1e-5, turn_on_bias=1e-2, scale_factor=5e-4)
    return NoiseModel((g_x, g_y, g_x), (a_x, a_y, a_x), source="test mixed")


def moving_nominal() -> Nominal:
    C = Rotation.from_euler("ZYX", [30.0, 5.0, -10.0], degrees=True).as_matrix()
    return Nominal(latitude=0.6, height=500.0, v_n=[15.0, -8.0, 0.5], C_nb=C,
                   f_b=[0.5, -0.3, -9.7], omega_ib_b=[0.02, -0.01, 0.05])


# --------------------------------------------------------------------------- Van Loan


class TestVanLoanClosedForms:
    @pytest.mark.parametrize("dt", [1e-3, 0.01, 1.0])
    def test_random_walk(self, dt: float) -> None:
        K = 3e-6
        Phi, Qd = van_loan([[0.0]], [[1.0]], [K**2], dt)
        assert Phi[0, 0] == 1.0
        assert Qd[0, 0] == pytest.approx(K**2 * dt, rel=1e-12)

    @pytest.mark.parametrize("dt", [1e-3, 0.01, 1.0, 100.0])
    def test_gauss_markov(self, dt: float) -> None:
        gm = GaussMarkov(2e-5, 40.0)
        Phi, Qd = van_loan([[-1.0 / gm.tau_c]], [[1.0]], [gm.q], dt)
        assert Phi[0, 0] == pytest.approx(math.exp(-dt / gm.tau_c), rel=1e-13)
        assert Qd[0, 0] == pytest.approx(gm.sigma**2 * -math.expm1(-2 * dt / gm.tau_c),
                                         rel=1e-10)

    @pytest.mark.parametrize("dt", [0.01, 0.5])
    def test_white_noise_through_one_integrator(self, dt: float) -> None:
        N = 2e-3  # white acceleration → velocity → position
        Phi, Qd = van_loan([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [N**2], dt)
        np.testing.assert_allclose(Phi, [[1.0, dt], [0.0, 1.0]], rtol=1e-14)
        ref = N**2 * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        np.testing.assert_allclose(Qd, ref, rtol=1e-10)

    @pytest.mark.parametrize("dt", [0.01, 0.5])
    def test_white_noise_through_two_integrators(self, dt: float) -> None:
        N = 2e-3  # white jerk → acceleration → velocity → position
        F = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]
        Phi, Qd = van_loan(F, [[0.0], [0.0], [1.0]], np.array([[N**2]]), dt)
        ref_phi = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        np.testing.assert_allclose(Phi, ref_phi, rtol=1e-14)
        ref = N**2 * np.array([[dt**5 / 20, dt**4 / 8, dt**3 / 6],
                               [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                               [dt**3 / 6, dt**2 / 2, dt]])
        np.testing.assert_allclose(Qd, ref, rtol=1e-9)

    def test_bias_state_entries_of_built_model(self) -> None:
        dt = 0.01
        esm = build(mixed_model(), "ins15", dt, moving_nominal())
        # gyro y bias is GM 1 (no K, no turn-on): Qd = σ²(1 − e^(−2dt/T)), Φ = e^(−dt/T)
        k = esm.index("bg_y")
        assert esm.Phi[k, k] == pytest.approx(math.exp(-dt / 50.0), rel=1e-12)
        assert esm.Qd[k, k] == pytest.approx(1e-10 * -math.expm1(-2 * dt / 50.0), rel=1e-9)
        k = esm.index("bg_gm2_y")
        assert esm.Qd[k, k] == pytest.approx(4e-10 * -math.expm1(-2 * dt / 500.0), rel=1e-9)
        # gyro x bias is a random walk: Qd = K² dt
        k = esm.index("bg_x")
        assert esm.Phi[k, k] == 1.0
        assert esm.Qd[k, k] == pytest.approx(1e-12 * dt, rel=1e-9)


class TestDiscretePair:
    @pytest.mark.parametrize("layout", ["ins15", "ins21"])
    def test_consistency_identity(self, layout: str) -> None:
        m, nom = mixed_model(), moving_nominal()
        dt = 0.05
        F, G, Qc = error_dynamics(m, layout, nom)
        Phi1, Qd1 = van_loan(F, G, Qc, dt)
        Phi2, Qd2 = van_loan(F, G, Qc, 2 * dt)
        np.testing.assert_allclose(Phi2, Phi1 @ Phi1, rtol=1e-10, atol=1e-15)
        scale = np.sqrt(np.outer(np.diag(Qd2), np.diag(Qd2)))
        err = np.abs(Qd2 - (Phi1 @ Qd1 @ Phi1.T + Qd1))
        assert np.all(err <= 1e-9 * scale + 1e-30)

    @pytest.mark.parametrize("layout", ["ins15", "ins21"])
    @pytest.mark.parametrize("dt", [0.001, 0.01, 1.0, 10.0])
    def test_qd_symmetric_positive_semidefinite(self, layout: str, dt: float) -> None:
        esm = build(mixed_model(), layout, dt, moving_nominal())
        Qd = esm.Qd
        np.testing.assert_array_equal(Qd, Qd.T)
        assert np.all(np.diag(Qd) >= 0)
        live = np.diag(Qd) > 0  # the scale-factor states (no driving noise) stay 0
        assert [s for s, x in zip(esm.states, live, strict=True) if not x] == (
            [f"s{k}_{a}" for k in "ag" for a in "xyz"] if layout == "ins21" else [])
        assert np.all(np.abs(Qd[~live]) <= 1e-12 * np.abs(Qd).max())
        d = np.sqrt(np.diag(Qd)[live])
        corr = Qd[np.ix_(live, live)] / np.outer(d, d)  # scale-free: the correlation matrix
        assert np.linalg.eigvalsh(corr).min() > -1e-9

    @pytest.mark.parametrize("method", ["first_order", "trapezoidal"])
    def test_approximate_discretisation_order(self, method: str) -> None:
        F, G, Qc = error_dynamics(mixed_model(), "ins21", moving_nominal())
        errs = []
        for dt in (0.04, 0.02, 0.01):
            Phi, Qd = van_loan(F, G, Qc, dt)
            Pa, Qa = discretize(F, G, Qc, dt, method)
            # errors relative to the leading terms (Φ − I ~ F dt, Qd ~ G Qc Gᵀ dt)
            errs.append((np.abs(Pa - Phi).max() / np.abs(Phi - np.eye(len(F))).max(),
                         np.abs(Qa - Qd).max() / np.abs(Qd).max()))
        e = np.array(errs)
        ratio = e[:-1] / e[1:]  # halving dt: the relative error falls 2× per extra order
        expected = 2.0 if method == "first_order" else 4.0  # O(dt²), O(dt³) absolute
        np.testing.assert_allclose(ratio, expected, rtol=0.05)
        if method == "first_order":
            assert e.max() < 0.05

    def test_methods_and_errors(self) -> None:
        F, G, Qc = error_dynamics(mixed_model())
        np.testing.assert_allclose(discretize(F, G, Qc, 0.01)[1], van_loan(F, G, Qc, 0.01)[1])
        with pytest.raises(InputError, match="method"):
            discretize(F, G, Qc, 0.01, "euler")
        with pytest.raises(InputError, match="dt"):
            van_loan(F, G, Qc, 0.0)
        with pytest.raises(InputError, match="Qc"):
            van_loan(F, G, np.ones(3), 0.01)
        with pytest.raises(InputError, match="G"):
            van_loan(F, G[:3], Qc, 0.01)
        with pytest.raises(InputError, match="F"):
            van_loan(F[:3], G, Qc, 0.01)


# ----------------------------------------------------------- F vs finite differences


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _radii(L: float) -> tuple[float, float]:
    d = 1.0 - WGS84_E2 * math.sin(L) ** 2
    return WGS84_A * (1 - WGS84_E2) / d**1.5, WGS84_A / math.sqrt(d)


def _mechanisation(L: float, h: float, v: np.ndarray, C: np.ndarray, f: np.ndarray
                   ) -> tuple[float, float, float, np.ndarray, np.ndarray]:
    """Nonlinear NED strapdown equations (Groves 2013 §5.4): L̇, λ̇, ḣ, v̇ and ω_in."""
    rm, rn = _radii(L)
    w_ie = OMEGA_EARTH * np.array([math.cos(L), 0.0, -math.sin(L)])
    w_en = np.array([v[1] / (rn + h), -v[0] / (rm + h), -v[1] * math.tan(L) / (rn + h)])
    v_dot = C @ f - np.cross(2 * w_ie + w_en, v) + np.array([0.0, 0.0, normal_gravity(L, h)])
    return v[0] / (rm + h), v[1] / ((rn + h) * math.cos(L)), -v[2], v_dot, w_ie + w_en


def _error_rate(nom: Nominal, dx: np.ndarray, sensor: Callable[[np.ndarray], tuple[
        np.ndarray, np.ndarray, np.ndarray]], t: float = 1e-2) -> np.ndarray:
    """d/dt at 0 of (estimate ⊖ truth) when the estimate starts at truth ⊕ dx.

    Both trajectories follow the nonlinear equations with their own sensor inputs; position
    differences are propagated as offsets (no cancellation against the absolute latitude), the
    attitude error is the rotation vector of Ĉ Cᵀ, and the time derivative is a central
    difference along the first-order paths.
    """
    L, h, v, C, f, w = nom.latitude, nom.height, nom.v_n, nom.C_nb, nom.f_b, nom.omega_ib_b
    rm, rn = _radii(L)
    dL0, dlam0, dh0 = dx[0] / (rm + h), dx[1] / ((rn + h) * math.cos(L)), -dx[2]
    Ch = Rotation.from_rotvec(dx[6:9]).as_matrix() @ C
    df, dw, sdot = sensor(dx)
    Ld, lamd, hd, vd, win = _mechanisation(L, h, v, C, f)
    Ldh, lamdh, hdh, vdh, winh = _mechanisation(L + dL0, h + dh0, v + dx[3:6], Ch, f + df)

    def err(tt: float) -> np.ndarray:
        dL, dlam, dh = dL0 + tt * (Ldh - Ld), dlam0 + tt * (lamdh - lamd), dh0 + tt * (hdh - hd)
        Lt, ht = L + tt * Ld, h + tt * hd
        rmt, rnt = _radii(Lt)
        dr = [dL * (rmt + ht), dlam * (rnt + ht) * math.cos(Lt), -dh]
        Ct = expm(-_skew(win) * tt) @ C @ expm(_skew(w) * tt)
        Cht = expm(-_skew(winh) * tt) @ Ch @ expm(_skew(w + dw) * tt)
        psi = Rotation.from_matrix(Cht @ Ct.T).as_rotvec()
        return np.concatenate([dr, dx[3:6] + tt * (vdh - vd), psi, dx[9:] + tt * sdot])

    d1 = (err(t) - err(-t)) / (2 * t)
    d2 = (err(t / 2) - err(-t / 2)) / t
    out: np.ndarray = (4 * d2 - d1) / 3  # Richardson: cancels the O(t²) error of d1
    return out


@pytest.mark.parametrize("layout", ["ins15", "ins21"])
def test_F_matches_finite_difference_jacobian(layout: str) -> None:
    m, nom = mixed_model(), moving_nominal()
    esm = build(m, layout, 0.01, nom)
    F, n = esm.F, len(esm.states)
    names = esm.states
    gm_tau = {"bg_gm1_x": 50.0, "bg_gm1_z": 50.0, "bg_gm2_y": 500.0, "bg_y": 50.0,
              "ba_x": 30.0, "ba_z": 30.0}

    def sensor(dx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # the error model of the module docstring, written independently from the names
        df, dw = np.zeros(3), np.zeros(3)
        sdot = np.zeros(n - 9)
        for k in range(9, n):
            nm = names[k]
            ax = "xyz".index(nm[-1])
            if nm.startswith("ba"):
                df[ax] += dx[k]
            elif nm.startswith("bg"):
                dw[ax] += dx[k]
            elif nm.startswith("sa"):
                df[ax] += nom.f_b[ax] * dx[k]
            elif nm.startswith("sg"):
                dw[ax] += nom.omega_ib_b[ax] * dx[k]
            if nm in gm_tau:
                sdot[k - 9] = -dx[k] / gm_tau[nm]
        return df, dw, sdot

    eps = np.r_[[100.0] * 3, [1.0] * 3, [1e-4] * 3, [1e-4] * (n - 9)]
    J = np.zeros((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = eps[j]
        J[:, j] = (_error_rate(nom, e, sensor) - _error_rate(nom, -e, sensor)) / (2 * eps[j])
    np.testing.assert_allclose(J, F, rtol=1e-6, atol=1e-10)
    # the tiny Earth-rate / transport-rate / radius-derivative terms are right as well
    nz = F[:9, :9] != 0
    np.testing.assert_allclose(J[:9, :9][nz], F[:9, :9][nz], rtol=5e-3)


def test_static_level_entries() -> None:
    esm = build(NoiseModel.isotropic(AxisNoise("gyro", white=N_G), AxisNoise("accel", white=N_A)))
    F, g = esm.F, normal_gravity(45 * DEG, 0.0)
    np.testing.assert_allclose(esm.nominal.f_b, [0.0, 0.0, -g])
    assert F[3, 7] == pytest.approx(-g) and F[4, 6] == pytest.approx(g)  # tilt → horizontal
    assert F[5, 2] == pytest.approx(2 * g / 6.37e6, rel=5e-3)  # vertical-channel instability
    # attitude error rotates with the Earth rate: F_ψψ = −[ω_ie×]
    w = OMEGA_EARTH * np.array([math.cos(45 * DEG), 0.0, -math.sin(45 * DEG)])
    np.testing.assert_allclose(F[6:9, 6:9], -_skew(w), atol=1e-18)
    np.testing.assert_array_equal(F[0:3, 3:6], np.eye(3))
    np.testing.assert_array_equal(esm.G[3:6, 0:3], np.eye(3))


# ------------------------------------------------------------- figures and discrete values


def test_theoretical_adev_reproduces_figures() -> None:
    """Datasheet figures → build() → the axis model in F/Qc → ADEV gives the figures back."""
    N, B, tf, K = 0.01 * DEG / 60, 0.5 * DEG_PER_HOUR, 1000.0, 1e-9
    gyro = AxisNoise("gyro", white=N, bias_instability=B, bias_instability_tau=tf, random_walk=K,
                     turn_on_bias=10 * DEG_PER_HOUR)
    esm = build(NoiseModel.isotropic(gyro, AxisNoise("accel", white=N_A)), "ins15", 0.01)
    # read the gyro-x error model back out of the matrices
    white = math.sqrt(esm.Qc[esm.noises.index("wg_x"), esm.noises.index("wg_x")])
    kb = esm.index("bg_x")
    assert esm.F[kb, kb] == 0.0  # random-walk bias (K > 0)
    k_rw = math.sqrt(esm.Qc[kb - 3, kb - 3])
    kg = esm.index("bg_gm1_x")
    tau_c = -1.0 / esm.F[kg, kg]
    gm = GaussMarkov(math.sqrt(esm.Qc[kg - 3, kg - 3] * tau_c / 2), tau_c)
    assert esm.P0[kg, kg] == pytest.approx(gm.sigma**2)
    model = AxisNoise("gyro", white=white, random_walk=k_rw, gauss_markov=(gm,))
    assert model.adev([1.0])[0] == pytest.approx(N, rel=0.01)  # −½ line at τ = 1 s
    taus = np.geomspace(10.0, 1e5, 4001)
    adev = model.adev(taus)
    floor = adev[np.argmin(np.abs(taus - tf))]
    assert floor == pytest.approx(FLICKER_FLOOR * B, rel=0.05)  # 0.664 B at the floor τ
    assert np.max(adev[(taus > tf / 3) & (taus < 3 * tf)]) == pytest.approx(floor, rel=0.05)
    tau_l = 1e8  # +½ line extrapolated back to τ = 3 s
    k_read = model.adev([tau_l])[0] * math.sqrt(3.0 / tau_l)
    assert k_read == pytest.approx(K, rel=0.05)


def test_discrete_values() -> None:
    m = mixed_model()
    dt = 0.005
    sd = discrete(m, dt)
    gx = sd.gyro[0]
    assert gx.sigma_d == pytest.approx(N_G / math.sqrt(dt))  # σ² = N²/Δt, seed digest §1.3
    assert gx.sigma_bd == pytest.approx(1e-6 * math.sqrt(dt))
    assert gx.turn_on_bias == 1e-3 and sd.gyro[1].turn_on_bias is None
    (g1,) = gx.gauss_markov
    assert g1.phi == pytest.approx(math.exp(-dt / 50.0))
    assert g1.q_d == pytest.approx(g1.sigma**2 * (1 - g1.phi**2))
    assert sd.gyro_isotropic is None and sd.accel_isotropic is None
    iso = discrete(NoiseModel.isotropic(m.gyro[0], m.accel[0]), dt)
    assert iso.gyro_isotropic == iso.gyro[2]
    json.dumps(sd.to_dict())
    assert build(m, dt=dt).sensors == sd


def test_discrete_values_simulated_adev() -> None:
    """Simulating with sigma_d, sigma_bd, φ, q_d reproduces the model ADEV (OADEV within CI)."""
    ax = AxisNoise("gyro", white=3e-4, random_walk=2e-5, gauss_markov=(GaussMarkov(1e-4, 5.0),))
    dt, n = 0.01, 200_000
    sd = discrete(NoiseModel.isotropic(ax, AxisNoise("accel")), dt).gyro[0]
    rng = np.random.default_rng(12345)
    white = sd.sigma_d * rng.standard_normal(n)
    bias = np.cumsum(sd.sigma_bd * rng.standard_normal(n))
    (g,) = sd.gauss_markov
    u = math.sqrt(g.q_d) * rng.standard_normal(n)
    x = np.empty(n)
    x[0] = g.sigma * rng.standard_normal()
    for i in range(1, n):
        x[i] = g.phi * x[i - 1] + u[i]
    res = deviation(white + bias + x, 1.0 / dt, "oadev", taus=[0.01, 0.1, 1.0, 5.0, 20.0])
    theory = ax.adev(res.taus)
    rel_ci = (res.ci_high[:, 0] - res.ci_low[:, 0]) / res.deviation[:, 0]
    assert np.all(np.abs(res.deviation[:, 0] / theory - 1) < 1.5 * rel_ci + 0.02)


# ----------------------------------------------------------------- layout and P0 rules


def test_states_noises_and_p0_rules() -> None:
    esm = build(mixed_model(), "ins21", 0.01, moving_nominal())
    assert esm.states[:21] == (
        "dr_n", "dr_e", "dr_d", "dv_n", "dv_e", "dv_d", "dpsi_n", "dpsi_e", "dpsi_d",
        "ba_x", "ba_y", "ba_z", "bg_x", "bg_y", "bg_z",
        "sa_x", "sa_y", "sa_z", "sg_x", "sg_y", "sg_z")
    assert esm.states[21:] == ("bg_gm1_x", "bg_gm1_z", "bg_gm2_y")
    assert len(esm.noises) == len(esm.states) - 3
    assert esm.noises[:6] == ("wa_x", "wa_y", "wa_z", "wg_x", "wg_y", "wg_z")
    p0 = dict(zip(esm.states, np.diag(esm.P0), strict=True))
    assert all(p0[s] == 0.0 for s in esm.states[:9])
    assert p0["ba_x"] == pytest.approx(1e-6)  # GM bias: σ²
    assert p0["ba_y"] == pytest.approx(1e-4)  # turn-on²
    assert p0["bg_x"] == pytest.approx(1e-6)  # turn-on²; its GM is an extra state
    assert p0["bg_y"] == pytest.approx(1e-10) and p0["bg_gm2_y"] == pytest.approx(4e-10)
    assert p0["sa_x"] == pytest.approx(2.5e-7) and p0["sg_x"] == 0.0
    assert any(w.startswith("sg_x") for w in esm.warnings)
    qc = dict(zip(esm.noises, np.diag(esm.Qc), strict=True))
    assert qc["wg_x"] == pytest.approx(N_G**2) and qc["wbg_x"] == pytest.approx(1e-12)
    assert qc["wba_x"] == pytest.approx(GaussMarkov(1e-3, 30.0).q)
    assert qc["wsa_x"] == 0.0 and qc["wbg_gm2_y"] == pytest.approx(GaussMarkov(2e-5, 500.0).q)
    # every extra GM state feeds the attitude error like the bias of its axis
    k = esm.index("bg_gm2_y")
    np.testing.assert_array_equal(esm.F[6:9, k], esm.nominal.C_nb[:, 1])
    assert esm.F[k, k] == pytest.approx(-1 / 500.0)


def test_rw_bias_without_turn_on_warns() -> None:
    g = AxisNoise("gyro", white=N_G, random_walk=1e-6)
    esm = build(NoiseModel.isotropic(g, AxisNoise("accel", white=N_A)))
    assert esm.P0[esm.index("bg_x"), esm.index("bg_x")] == 0.0
    assert any("bg_x" in w and "random-walk" in w for w in esm.warnings)
    assert any("ba_x" in w and "unexcited" in w for w in esm.warnings)


def test_error_state_model_object() -> None:
    esm = build(mixed_model(), "ins15", 0.01, moving_nominal())
    assert isinstance(esm, ErrorStateModel)
    d = json.loads(json.dumps(esm.to_dict()))
    assert d["states"] == list(esm.states) and len(d["Qd"]) == len(esm.states)
    assert d["source"] == "test mixed"
    with pytest.raises(ValueError):
        esm.Qd[0, 0] = 1.0
    with pytest.raises(InputError, match="state"):
        esm.index("nope")


def test_quantization_and_ramp_through_build() -> None:
    g = AxisNoise("gyro", white=N_G, quantization=1e-7)
    m = NoiseModel.isotropic(g, AxisNoise("accel", white=N_A))
    esm = build(m, dt=0.01)  # sample rate defaults to 1/dt
    assert esm.sensors.gyro[0].white == pytest.approx(math.sqrt(N_G**2 + 2e-14 * 100))
    esm2 = build(m, dt=0.01, sample_rate=1000.0)
    assert esm2.sensors.gyro[0].white == pytest.approx(math.sqrt(N_G**2 + 2e-14 * 1000))
    with pytest.raises(InputError, match="sample_rate"):
        error_dynamics(m)
    mr = NoiseModel.isotropic(AxisNoise("gyro", white=N_G, ramp=1e-9), AxisNoise("accel"))
    with pytest.raises(InputError, match="ramp"):
        build(mr)
    assert any("ramp" in w for w in build(mr, ramp="ignore").warnings)


def test_bad_inputs() -> None:
    m = mixed_model()
    with pytest.raises(InputError, match="layout"):
        build(m, "ins9")
    with pytest.raises(InputError, match="dt"):
        build(m, dt=-1.0)
    with pytest.raises(InputError, match="model"):
        build("model")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="ramp"):
        build(m, ramp="drop")
    with pytest.raises(InputError, match="latitude"):
        Nominal(latitude=math.pi / 2)
    with pytest.raises(InputError, match="C_nb"):
        Nominal(C_nb=2 * np.eye(3))
    with pytest.raises(InputError, match="C_nb"):
        Nominal(C_nb=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InputError, match="v_n"):
        Nominal(v_n=[1.0, 2.0])
    with pytest.raises(InputError, match="gravity"):
        Nominal(gravity=-9.8)


def test_normal_gravity_and_nominal_defaults() -> None:
    assert normal_gravity(0.0, 0.0) == pytest.approx(9.7803253359, abs=1e-10)
    assert normal_gravity(math.pi / 2 - 1e-12, 0.0) == pytest.approx(9.8321849378, abs=1e-8)
    assert normal_gravity(45 * DEG, 0.0) == pytest.approx(9.80620, abs=1e-5)
    assert normal_gravity(45 * DEG, 1000.0) == pytest.approx(9.80620 - 3.086e-3, abs=2e-5)
    nom = Nominal(gravity=9.80665)
    np.testing.assert_allclose(nom.f_b, [0.0, 0.0, -9.80665])
    # defaults keep a moving, tilted body fixed in n: f_b and ω_ib_b from the kinematics
    C = Rotation.from_euler("ZYX", [90.0, 0.0, 20.0], degrees=True).as_matrix()
    nom = Nominal(v_n=[10.0, 0.0, 0.0], C_nb=C)
    _, _, _, v_dot, w_in = _mechanisation(nom.latitude, nom.height, nom.v_n, C, nom.f_b)
    np.testing.assert_allclose(v_dot, 0.0, atol=1e-12)
    np.testing.assert_allclose(C @ nom.omega_ib_b, w_in, atol=1e-18)
    json.dumps(nom.to_dict())
