"""Tests of the navigation filter's GNSS position-error states (``NavConfig.gnss_error_tau_s``):
the layout, the GNSS position Jacobian against finite differences, the reset convention, the
exact Gauss-Markov discretisation against its closed form and Van Loan, the configuration
checks, and the consistency that motivates the states: on ``urban_block`` with the simulator's
30 s Gauss-Markov fix errors the filter is consistent with them and overconfident without."""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np
import pytest
from scipy.linalg import block_diag, expm
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from imunoise.constants import OMEGA_EARTH, WGS84_A, WGS84_E2
from imunoise.errors import InputError
from imunoise.nav import error_model as pn
from imunoise.nav import measurements as M
from imunoise.nav.filter import dynamics as _dynamics
from imunoise.nav.filter import ekf
from imunoise.noise.models import AxisNoise, GaussMarkov, NoiseModel
from imunoise.simulate import to_nav

TAU = 30.0
SIGMA = np.array([1.5, 1.2, 3.0])  # stationary 1σ N, E, D, m
EG = ("eg_n", "eg_e", "eg_d")


def model() -> NoiseModel:
    """Every kind of IMU error state: turn-on + RW + GM biases, scale factors."""
    g = AxisNoise("gyro", white=3e-5, turn_on_bias=1e-3, scale_factor=5e-4,
                  gauss_markov=(GaussMarkov(2e-5, 50.0),))
    a = AxisNoise("accel", white=2e-4, turn_on_bias=1e-2, random_walk=1e-5, scale_factor=3e-4,
                  gauss_markov=(GaussMarkov(1e-3, 30.0),))
    return NoiseModel.isotropic(g, a, "test")


def _radii(lat: float) -> tuple[float, float]:
    s = math.sin(lat)
    d = 1.0 - WGS84_E2 * s * s
    return WGS84_A * (1.0 - WGS84_E2) / d**1.5, WGS84_A / math.sqrt(d)


@pytest.fixture(scope="module", params=["ins15", "ins21"])
def lay(request: pytest.FixtureRequest) -> M.StateLayout:
    return M.state_layout(model(), request.param, 200.0, wheel_scale="per_wheel",
                          wheels=M.WHEEL_NAMES, gnss_error_tau=TAU, gnss_error_sigma=SIGMA)


# --------------------------------------------------------------------------- layout


def test_layout_appends_the_gm_states_last(lay: M.StateLayout) -> None:
    plain = M.state_layout(model(), lay.layout, 200.0, wheel_scale="per_wheel",
                           wheels=M.WHEEL_NAMES)
    assert plain.g0 == -1 and not set(EG) & set(plain.states)
    assert lay.states == (*plain.states, *EG) and lay.g0 == plain.n == lay.n - 3
    assert lay.states[lay.g0 - 1] == "eps_br"  # after the wheel-scale states
    k = slice(lay.g0 - 9, None)
    np.testing.assert_array_equal(lay.dec[k], -1.0 / TAU)
    np.testing.assert_allclose(lay.qs[k], 2.0 * SIGMA**2 / TAU, rtol=1e-15)  # σ² = qτ/2
    np.testing.assert_allclose(lay.p0[lay.g0:], SIGMA**2, rtol=1e-15)
    np.testing.assert_array_equal(lay.skind[k], 3)
    np.testing.assert_array_equal(lay.sax[k], [0, 1, 2])
    assert lay.gnss_tau == TAU and lay.index("eg_d") == lay.n - 1
    # the states before are untouched
    np.testing.assert_array_equal(lay.dec[: plain.n - 9], plain.dec)
    np.testing.assert_array_equal(lay.qs[: plain.n - 9], plain.qs)
    with pytest.raises(InputError, match="gnss_error_tau"):
        M.state_layout(model(), "ins15", 200.0, gnss_error_tau=-1.0)
    with pytest.raises(InputError, match="gnss_error_sigma"):
        M.state_layout(model(), "ins15", 200.0, gnss_error_tau=TAU, gnss_error_sigma=[1, -1, 1])


def test_config_fields_default_off_and_are_checked() -> None:
    cfg = ekf.NavConfig()
    assert cfg.gnss_error_tau_s == 0.0 and cfg.gnss_error_fraction == 1.0
    assert cfg.to_dict()["gnss_error_tau_s"] == 0.0
    bad_tau: tuple[Any, ...] = (-1.0, math.nan, math.inf, True, "30")
    for bad in bad_tau:
        with pytest.raises(InputError, match=r"NavConfig\.gnss_error_tau_s"):
            ekf.NavConfig(gnss_error_tau_s=bad)
    for bad in (0.0, -0.1, 1.5, math.nan):
        with pytest.raises(InputError, match=r"NavConfig\.gnss_error_fraction"):
            ekf.NavConfig(gnss_error_fraction=bad)
    ekf.NavConfig(gnss_error_tau_s=30, gnss_error_fraction=0.5)  # integers and (0, 1] accepted


# --------------------------------------------------------------------------- measurement


def _nominals(lay: M.StateLayout, count: int = 4) -> list[M.NavState]:
    rng = np.random.default_rng(21)
    out = []
    for _ in range(count):
        C = Rotation.from_euler("ZYX", rng.uniform([-180, -20, -20], [180, 20, 20]),
                                degrees=True).as_matrix()
        x, y, z, w = Rotation.from_matrix(C).as_quat()
        sens = rng.normal(0, 1e-3, lay.n - 9)
        sens[lay.g0 - 9:] = rng.normal(0.0, SIGMA)  # a GNSS error estimate of metres
        out.append(M.NavState([rng.uniform(-1.2, 1.2), rng.uniform(-3, 3),
                               rng.uniform(0, 2000)], rng.normal(0, 10, 3), [w, x, y, z],
                              sens, rng.normal(0, 0.2, 3)))
    return out


def _perturbed(s: M.NavState, j: int, eps: float) -> M.NavState:
    """The estimate whose error is eps in state j (estimated − true: x̂ = x + δx), written out
    from the definitions: δN = (R_M+h)δL, δE = (R_N+h)cos L δλ, δD = −δh, Ĉ = exp([δψ×])C,
    ê_g = e_g + δe_g; the other states do not enter the GNSS position."""
    lla, sens = np.array(s.lla), np.array(s.sens)
    q = np.array(s.q_nb)
    rm, rn = _radii(float(lla[0]))
    if j == 0:
        lla[0] += eps / (rm + lla[2])
    elif j == 1:
        lla[1] += eps / ((rn + lla[2]) * math.cos(lla[0]))
    elif j == 2:
        lla[2] -= eps
    elif 6 <= j < 9:
        dpsi = np.zeros(3)
        dpsi[j - 6] = eps
        C = Rotation.from_rotvec(dpsi).as_matrix() @ s.C_nb
        x, y, z, w = Rotation.from_matrix(C).as_quat()
        q = np.array([w, x, y, z])
    elif j >= 9:
        sens[j - 9] += eps
    return M.NavState(lla, s.v_ned, q, sens, s.omega_ib_b)


LEVER = np.array([0.3, -0.2, -1.1])


def test_gnss_position_jacobian_includes_the_error_states(lay: M.StateLayout) -> None:
    """H = ∂ẑ/∂δx by central differences of the predicted fix, in NED metres; the GNSS error
    columns are +I. ε: position and GNSS error 10 m (lat resolution 7e-10 m, ẑ exactly linear
    in them), attitude 1e-3 rad (O(ε²) relative terms ε²/6 ≈ 2e-7), the rest 1e-3."""
    for s in _nominals(lay):
        z0, H = M.gnss_position(s, lay, LEVER)
        rm, rn = _radii(float(s.lla[0]))
        D = np.diag([rm + s.lla[2], (rn + s.lla[2]) * math.cos(s.lla[0]), -1.0])
        Hfd = np.zeros_like(H)
        for j in range(lay.n):
            eps = 1e-3 if 3 <= j < lay.g0 else 10.0
            zp = M.gnss_position(_perturbed(s, j, eps), lay, LEVER)[0]
            zm = M.gnss_position(_perturbed(s, j, -eps), lay, LEVER)[0]
            Hfd[:, j] = D @ (zp - zm) / (2.0 * eps)
        # the docs' 1e-6 relative (H leaves out the lever arm's curvature, |l|/R ≈ 2e-7)
        np.testing.assert_allclose(H, Hfd, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(H[:, lay.g0:], np.eye(3))
        # the prediction: antenna r + C l moved by ê_g (NED → geodetic with the IMU's radii)
        ln = s.C_nb @ LEVER + s.sens[lay.g0 - 9:]
        np.testing.assert_allclose(z0, [s.lla[0] + ln[0] / (rm + s.lla[2]),
                                        s.lla[1] + ln[1] / ((rn + s.lla[2]) * math.cos(s.lla[0])),
                                        s.lla[2] - ln[2]], rtol=0, atol=1e-12)


def test_reset_subtracts_the_estimated_error(lay: M.StateLayout) -> None:
    """Closed loop: ê_g ← ê_g − δê_g (estimated − true), nothing else moves."""
    s = _nominals(lay, 1)[0]
    dx = np.zeros(lay.n)
    dx[lay.g0:] = [0.4, -0.7, 1.3]
    t = M.inject(s, lay, dx)
    np.testing.assert_allclose(t.sens[lay.g0 - 9:], s.sens[lay.g0 - 9:] - dx[lay.g0:],
                               rtol=1e-15)
    np.testing.assert_array_equal(t.sens[: lay.g0 - 9], s.sens[: lay.g0 - 9])
    np.testing.assert_array_equal(t.lla, s.lla)
    np.testing.assert_array_equal(t.q_nb, s.q_nb)


# --------------------------------------------------------------------------- discretisation


def _step(lay: M.StateLayout, P: np.ndarray, nom: pn.Nominal, dt: float,
          n_exact: int) -> np.ndarray:
    n, ns = lay.n, lay.n - 9
    F9, Fns = np.zeros((9, 9)), np.zeros((9, ns))
    C = np.asarray(nom.C_nb)
    _dynamics.nav_block(nom.latitude, nom.height, np.asarray(nom.v_n), C, np.asarray(nom.f_b),
                        OMEGA_EARTH, F9)
    _dynamics.fill_fns(C, np.asarray(nom.f_b), np.asarray(nom.omega_ib_b), lay.aidx, lay.aax,
                       lay.gidx, lay.gax, lay.sa0, lay.sg0, Fns)
    P2 = P.copy()
    _dynamics.propagate_gm(P2, F9, Fns, lay.dec, dt, C @ np.diag(lay.qa) @ C.T,
                           C @ np.diag(lay.qg) @ C.T, lay.qs, np.empty((9, 9)),
                           np.empty((9, ns)), np.empty((n, n)), n_exact, np.empty(ns),
                           np.empty(ns))
    return P2


@pytest.mark.parametrize("layout", ["ins15", "ins21"])
@pytest.mark.parametrize("dt", [0.02, 1.0])
def test_gm_block_is_discretised_exactly(layout: str, dt: float) -> None:
    """P ← ΦPΦᵀ + Qd with Φ = blockdiag(Φ_trap, e^(−Δt/τ)I), Qd = blockdiag(Qd_trap,
    σ²(1 − e^(−2Δt/τ))I): the process_noise trapezoidal step for every other state (the
    GNSS errors do not enter their dynamics) and the closed form for the GM block."""
    m = model()
    lay = M.state_layout(m, layout, 200.0, gnss_error_tau=TAU, gnss_error_sigma=SIGMA)
    nom = pn.Nominal(latitude=0.79, height=290.0, v_n=[10.0, 5.0, 0.3],
                     C_nb=Rotation.from_euler("ZYX", [30.0, 2.0, -1.0], degrees=True).as_matrix(),
                     f_b=[1.0, 2.0, -9.7], omega_ib_b=[0.01, -0.02, 0.2])
    Fp, Gp, Qc = pn.error_dynamics(m, layout, nom, sample_rate=200.0)
    Phi_t, Qd_t = pn.discretize(Fp, Gp, Qc, dt, "trapezoidal")
    phi = math.exp(-dt / TAU)
    Phi = block_diag(Phi_t, phi * np.eye(3))
    Qd = block_diag(Qd_t, np.diag(SIGMA**2 * (1.0 - phi**2)))
    A = np.random.default_rng(4).normal(size=(lay.n, lay.n))
    P = A @ A.T * 1e-2
    ref = Phi @ P @ Phi.T + Qd
    got = _step(lay, P, nom, dt, 3)
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-15 * np.abs(ref).max())
    assert np.array_equal(got, got.T)


def test_gm_closed_form_equals_van_loan_and_composes() -> None:
    """The closed form is the exact discretisation of ė = −e/τ + w (PSD q = 2σ²/τ): Van Loan's
    matrix exponential gives the same Φ and Qd; steps compose exactly (1 s in 50 covariance
    steps = one 1 s step = the simulator's exact 1 s recursion), which the trapezoidal rule does
    not: with τ = 0.05 s its error over 0.02 s steps is ≈ (Δt/τ)³/6 ≈ 1 % per step."""
    tau, sig = 0.05, 2.0
    q = 2.0 * sig**2 / tau
    for dt in (0.02, 0.3):
        vl = expm(np.array([[1.0 / tau, q], [0.0, -1.0 / tau]]) * dt)  # [[−F, Q], [0, Fᵀ]]Δt
        phi_vl, qd_vl = vl[1, 1], vl[1, 1] * vl[0, 1]
        assert phi_vl == pytest.approx(math.exp(-dt / tau), rel=1e-13)
        assert qd_vl == pytest.approx(sig**2 * (1.0 - math.exp(-2.0 * dt / tau)), rel=1e-12)
    lay = M.state_layout(model(), "ins15", 200.0, gnss_error_tau=tau, gnss_error_sigma=[sig] * 3)
    nom = pn.Nominal(latitude=0.7, height=0.0, v_n=[0.0, 0.0, 0.0], C_nb=np.eye(3),
                     f_b=[0.0, 0.0, -9.8], omega_ib_b=[0.0, 0.0, 0.0])
    P = np.zeros((lay.n, lay.n))
    g = slice(lay.g0, None)
    P[g, g] = np.diag([4.0, 0.0, 1.0])
    one = _step(lay, P, nom, 0.3, 3)[g, g]
    many = P
    for _ in range(15):
        many = _step(lay, many, nom, 0.02, 3)
    want = np.diag(np.array([4.0, 0.0, 1.0]) * math.exp(-0.6 / tau)
                   + sig**2 * (1.0 - math.exp(-0.6 / tau)))  # φ²P + σ²(1 − φ²)
    np.testing.assert_allclose(one, want, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(many[g, g], want, rtol=1e-12, atol=1e-15)
    trap = P
    for _ in range(15):
        trap = _step(lay, trap, nom, 0.02, 0)
    assert abs(trap[lay.g0 + 1, lay.g0 + 1] / want[1, 1] - 1.0) > 1e-3


# --------------------------------------------------------------------------- simulated drives

#: GNSS error correlation time of the bundled urban_block scenario (its default), s.
SCENARIO_TAU = 30.0


@lru_cache(maxsize=1)
def _scenario() -> Any:
    from imunoise.simulate.scenario import load_scenario

    cfg = load_scenario("urban_block")
    assert cfg.gnss is not None and cfg.gnss.correlation_time == SCENARIO_TAU
    return cfg


@lru_cache(maxsize=1)
def _model() -> NoiseModel:
    from imunoise.simulate.drive import load_noise_model

    return load_noise_model("adis16465-1")


class DriveRun(NamedTuple):
    """One filter run on a simulated drive and what the tests compare it with."""

    result: ekf.NavResult
    truth: Any              # the TruthTable at result.time
    k_fix: np.ndarray       # output epochs at the fixes (heading known)
    e_fix: np.ndarray       # the drawn fix errors there, NED m (the truth of ê_g)


@lru_cache(maxsize=16)
def _drive_run(seed: int, tau: float) -> DriveRun:
    """urban_block (noise adis16465-1) with its bundled settings; one filter run."""
    from imunoise.nav import config
    from imunoise.simulate.drive import simulate_drive

    d = simulate_drive(_scenario(), _model(), seed)
    g, w = d.gnss, d.wheels
    assert g is not None and w is not None
    imu = ekf.ImuInput(d.imu.time, d.imu.gyro, d.imu.accel, kind=d.imu.output)
    gnss = ekf.GnssInput(g.time, np.column_stack([g.lat, g.lon, g.h]), g.sigma_enu, g.v_enu,
                         g.sigma_v)
    spd = np.full((w.time.size, 4), np.nan)
    for i, name in enumerate(w.wheels):
        spd[:, M.WHEEL_NAMES.index(name)] = w.speed[:, i]
    cfg = config.config_from_drive(d, gnss_error_tau_s=tau)
    res = ekf.run(imu, _model(), cfg, gnss, ekf.WheelInput(w.time, spd, w.steer))
    k = np.minimum(np.searchsorted(res.time, g.time - 1e-9), res.n - 1)
    ok = np.abs(res.time[k] - g.time) < 1e-9
    ok[ok] &= res.heading_valid[k[ok]]
    e = np.asarray(g.error_enu)[ok]
    return DriveRun(res, to_nav.truth_from_drive(d).at(res.time), k[ok],
                    np.column_stack([e[:, 1], e[:, 0], -e[:, 2]]))


def _nees3(e: np.ndarray, P: np.ndarray) -> np.ndarray:
    """eᵀP⁻¹e per row of e (N, 3) with P (N, 3, 3)."""
    out: np.ndarray = np.einsum("ki,ki->k", e, np.linalg.solve(P, e[..., None])[..., 0])
    return out


def test_drive_estimates_the_receiver_error() -> None:
    """One urban_block run with the states on: they are output, and ê_g follows the drawn fix
    errors. The filter's own prediction of the explained fraction is 1 − σ²_post/σ²_prior ≈
    0.8 per axis (σ 1.5 → 0.66 m horizontal, 3 → 1.25 m vertical), i.e. a correlation
    ρ ≈ 0.9; over ≈ 330 s with τ = 30 s (≈ 11 independent looks) the sample correlation's
    Fisher-z 3σ lower bound is ≈ 0.3, which a wrong sign convention (ρ < 0) cannot reach."""
    res, _, k, e_true = _drive_run(0, SCENARIO_TAU)
    assert res.states[-3:] == EG and res.gnss_error is not None
    assert res.sigma_gnss_error is not None and res.P_gnss_error is not None
    assert not res.gnss_error.flags.writeable
    np.testing.assert_allclose(res.sigma_gnss_error, np.sqrt(res.P_diag[:, -3:]), rtol=1e-15)
    np.testing.assert_array_equal(np.diagonal(res.P_gnss_error, axis1=1, axis2=2),
                                  res.P_diag[:, -3:])
    assert res.to_dict()["final"]["gnss_error"] == res.gnss_error[-1].tolist()
    assert k.size > 250
    corr = [float(np.corrcoef(res.gnss_error[k, i], e_true[:, i])[0, 1]) for i in range(3)]
    print(f"\nurban_block seed 0: corr(ê_g, e_g) N E D = {np.round(corr, 3)}, final σ = "
          f"{np.round(res.sigma_gnss_error[-1], 3)} m")
    assert min(corr) > 0.3, corr
    # off (the default): no such states and no output
    off = _drive_run(0, 0.0).result
    assert off.gnss_error is None and off.sigma_gnss_error is None and off.P_gnss_error is None
    assert off.states == res.states[:-3] and "gnss_error" not in off.to_dict()["final"]
    assert res.stat("gnss_pos").n_rejected == 0


#: Monte-Carlo runs of the NEES test (seeds 0 … M − 1).
M_RUNS = 8
#: Required fraction of the valid epochs whose M-run average NEES is inside the two-sided 95 %
#: band. A consistent filter's average leaves the band 5 % of the time, but the position error
#: is dominated by the GNSS error, correlated over τ = 30 s: the ≈ 330 s with a known heading
#: hold ≈ 11 independent looks, whose out-of-band count is ~Binomial(11, 0.05): P(≥ 3) =
#: 1.5 %. We allow 2 looks (≈ 20 % of the epochs) outside.
IN_BAND_MIN = 0.80
#: Without the states: the average NEES must exceed 3 × dof (9) in this fraction of the epochs.
#: For a consistent filter P(χ²_24/8 > 9) = P(χ²_24 > 72) ≈ 1e-6 per epoch.
OFF_ABOVE_MIN = 0.90


@pytest.mark.slow
def test_monte_carlo_position_nees_with_and_without_the_states() -> None:
    lo, hi = (float(x) for x in chi2.ppf([0.025, 0.975], 3 * M_RUNS) / M_RUNS)
    report = {}
    for label, tau in (("on", SCENARIO_TAU), ("off", 0.0)):
        runs = [_drive_run(s, tau) for s in range(M_RUNS)]
        valid = np.all([r.result.heading_valid for r in runs], axis=0)
        assert valid.mean() > 0.8  # the heading is set at the first fix above 3 m/s (≈ 62 s)
        a = np.array([ekf.nees(r.result, r.truth.lla, r.truth.v_ned, r.truth.rpy_ned, "pos")
                      for r in runs])
        avg = a[:, valid].mean(axis=0)
        assert np.all(np.isfinite(avg))
        report[label] = (float(np.mean((avg >= lo) & (avg <= hi))), float(np.mean(avg < lo)),
                         float(np.mean(avg > 9.0)), float(avg.mean()))
    # the GNSS error states themselves at the fix epochs (3-D NEES of ê_g − e_g)
    ng = []
    for s in range(M_RUNS):
        r, _, k, e_true = _drive_run(s, SCENARIO_TAU)
        assert r.gnss_error is not None and r.P_gnss_error is not None
        ng.append(_nees3(r.gnss_error[k] - e_true, r.P_gnss_error[k]))
    n = min(x.size for x in ng)
    avg_g = np.mean([x[-n:] for x in ng], axis=0)
    in_g = float(np.mean((avg_g >= lo) & (avg_g <= hi)))
    print(f"\nposition NEES, urban_block, M = {M_RUNS}, band [{lo:.2f}, {hi:.2f}]: " + "; ".join(
        f"{k}: {v[0]:.1%} inside, {v[1]:.1%} below, {v[2]:.1%} above 9, mean {v[3]:.2f}"
        for k, v in report.items()) + f"; GNSS-error NEES {in_g:.1%} inside, mean "
          f"{avg_g.mean():.2f}")
    assert report["on"][0] >= IN_BAND_MIN, report
    assert report["off"][2] >= OFF_ABOVE_MIN, report
    # the receiver-error estimate is consistent too (same band and criterion, at the fixes)
    assert in_g >= IN_BAND_MIN, in_g


def test_nav_toml_keys_and_drive_json_set_the_gnss_error_states() -> None:
    from imunoise.nav import config as navcfg
    from imunoise.simulate import drive as drv
    from imunoise.simulate import scenario as scn

    cfg, _ = navcfg.loads_config("gnss_error_tau_s = 45\ngnss_error_fraction = 0.8\n", "t.toml")
    assert cfg.gnss_error_tau_s == 45.0 and cfg.gnss_error_fraction == 0.8
    for bad, needle in [("gnss_error_fraction = 0", "gnss_error_fraction"),
                        ("gnss_error_fraction = 1.5", "gnss_error_fraction"),
                        ("gnss_error_tau_s = -1", "gnss_error_tau_s")]:
        with pytest.raises(InputError, match=needle):
            navcfg.loads_config(bad + "\n", "t.toml")
    # A simulated drive's own GNSS error correlation time (urban_block: 30 s) is taken over.
    config = scn.load_scenario("urban_block")
    assert config.gnss.correlation_time == 30.0
    d = drv.simulate_drive(config, None, 0)
    assert navcfg.config_from_drive(d).gnss_error_tau_s == 30.0
