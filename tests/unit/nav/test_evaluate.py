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
