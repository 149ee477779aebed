"""Tests of the one NEES implementation (imunoise.nav.evaluate.nees): the quadratic form against
a direct solve, NaN exactly where a block is not positive definite (including a batch where
only some blocks fail), and the errors it is fed (evaluate.errors) against their definitions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from imunoise.errors import InputError
from imunoise.geo import attitude
from imunoise.nav import evaluate


def _blocks(n: int, k: int = 3, seed: int = 4) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, k, k))
    P = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(k)
    return rng.normal(size=(n, k)), P


def test_nees_is_the_quadratic_form() -> None:
    e, P = _blocks(50)
    want = np.array([ek @ np.linalg.solve(Pk, ek) for ek, Pk in zip(e, P, strict=True)])
    np.testing.assert_allclose(evaluate.nees(e, P), want, rtol=1e-12)
    e2, P2 = _blocks(20, k=2)
    np.testing.assert_allclose(evaluate.nees(e2, P2),
                               [a @ np.linalg.solve(b, a) for a, b in zip(e2, P2, strict=True)],
                               rtol=1e-12)


def test_nees_is_nan_where_the_block_is_not_positive_definite() -> None:
    e, P = _blocks(6)
    P[1, 2, :] = P[1, :, 2] = 0.0  # a heading row held at zero
    P[3] = np.diag([1.0, -1.0, 1.0])  # indefinite: passes the diagonal screen, fails Cholesky
    P[3, 1, 1] = 1.0
    P[3, 0, 1] = P[3, 1, 0] = 2.0
    e[4, 0] = np.nan
    out = evaluate.nees(e, P)
    assert np.isnan(out[[1, 3, 4]]).all() and np.isfinite(out[[0, 2, 5]]).all()
    np.testing.assert_allclose(out[5], e[5] @ np.linalg.solve(P[5], e[5]), rtol=1e-12)
    with pytest.raises(InputError, match="e, P"):
        evaluate.nees(e, P[:, :2, :2])


def test_errors_follow_their_definitions() -> None:
    class Result:  # the fields evaluate.errors reads
        time = np.arange(3.0)
        lla = np.array([[0.7, 0.1, 100.0]] * 3)
        v_ned = np.array([[1.0, 2.0, 3.0]] * 3)
        rpy = np.array([[0.1, -0.2, 3.1]] * 3)

    truth_rpy = np.array([[0.1, -0.2, -3.1]] * 3)  # yaw 0.0832 rad further, across ±π
    e = evaluate.errors(Result(), Result.lla + np.array([1e-7, 0.0, 0.5]), Result.v_ned - 0.5,
                        truth_rpy)
    assert set(e) == {"pos", "vel", "att", "rpy"}
    assert e["pos"][0, 0] < 0.0 and e["pos"][0, 2] == pytest.approx(0.5, abs=1e-6)
    np.testing.assert_allclose(e["vel"], 0.5)
    np.testing.assert_allclose(e["rpy"][:, 2], 3.1 - (-3.1) - 2 * np.pi, rtol=1e-12)
    c_hat, c_true = attitude.rpy_to_dcm(Result.rpy[0]), attitude.rpy_to_dcm(truth_rpy[0])
    np.testing.assert_allclose(e["att"][0], Rotation.from_matrix(c_hat @ c_true.T).as_rotvec(),
                               atol=1e-12)
    assert set(evaluate.errors(Result(), truth_v_ned=Result.v_ned)) == {"vel"}
    with pytest.raises(InputError, match="truth_lla"):
        evaluate.errors(Result(), np.zeros((2, 3)))


# ------------------------------------------------------------ truth with position only

_SHORT = """
name = "eval_short"
static_start_s = 4
static_end_s = 1
[origin]
lat_deg = 45.0
lon_deg = 7.0
h_m = 250.0
heading_deg = 30.0
[imu]
rate_hz = 100
[gnss]
rate_hz = 5
[wheels]
rate_hz = 10
wheels = ["BL", "BR"]
[[segment]]
duration_s = 3
speed_kmh = 20
[[segment]]
turn_deg = 30
speed_kmh = 15
steer_deg = 10
"""


@pytest.fixture(scope="module")
def short_run() -> tuple[object, object]:
    from imunoise.nav import config
    from imunoise.nav.filter import ekf
    from imunoise.simulate import drive as drv
    from imunoise.simulate import scenario as scn
    from imunoise.simulate import to_nav

    d = drv.simulate_drive(scn.loads_scenario(_SHORT, "short.toml"),
                           drv.load_noise_model("adis16465-1"), 7)
    i = to_nav.inputs_from_drive(d)
    res = ekf.run(i.imu, drv.load_noise_model("adis16465-1"),
                  config.config_from_drive(d, align_s=3.0), i.gnss, i.wheels)
    return res, to_nav.truth_from_drive(d)


def test_position_only_truth_gives_position_errors_and_nan_for_the_rest(
        short_run: tuple[object, object]) -> None:
    import dataclasses

    res, full = short_run
    nan = np.full(full.v_ned.shape, np.nan)            # type: ignore[attr-defined]
    pos_only = dataclasses.replace(full, v_enu=nan, v_ned=nan, rpy_enu=nan, rpy_ned=nan)
    assert full.present == ("position", "velocity", "attitude")   # type: ignore[attr-defined]
    assert pos_only.present == ("position",)
    a, b = evaluate.compare(res, full), evaluate.compare(res, pos_only)
    np.testing.assert_array_equal(b.err_ned, a.err_ned)
    np.testing.assert_array_equal(b.nees_pos, a.nees_pos)
    assert not b.has_velocity and not b.has_attitude and a.has_velocity and a.has_attitude
    for name in ("err_v_ned", "err_rpy", "err_psi", "nees_vel", "nees_att"):
        assert np.all(np.isnan(getattr(b, name))), name
    sa, sb = evaluate.summarize(a), evaluate.summarize(b)
    assert (sb.horizontal_rms, sb.vertical_max, sb.nees_mean["pos"]) == \
        (sa.horizontal_rms, sa.vertical_max, sa.nees_mean["pos"])
    assert np.isnan(sb.velocity_rms) and all(np.isnan(sb.rpy_rms))
    assert np.isnan(sb.nees_mean["vel"]) and np.isnan(sb.nees_mean["att"])
    assert sb.to_dict()["velocity_rms"] is None
    text = "\n".join(evaluate.format_summary(sb))
    assert text.count(evaluate.NOT_IN_TRUTH) == 6          # velocity, r/p/y, NEES vel/att
    assert "nan" not in text and "pos mean" in text
    full_text = "\n".join(evaluate.format_summary(sa))
    assert evaluate.NOT_IN_TRUTH not in full_text and "velocity    RMS" in full_text
    # velocity without attitude: velocity errors kept, attitude NaN
    v_only = dataclasses.replace(full, rpy_enu=nan, rpy_ned=nan)
    c = evaluate.compare(res, v_only)
    np.testing.assert_array_equal(c.err_v_ned, a.err_v_ned)
    assert c.has_velocity and not c.has_attitude and np.all(np.isnan(c.nees_att))
