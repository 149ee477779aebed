"""imunoise.noise.discretize: Van Loan's exact discretisation against identities it must satisfy
and an independent quadrature; the approximations' orders of accuracy."""

from __future__ import annotations

import numpy as np
import pytest

from imunoise.errors import InputError
from imunoise.noise.discretize import discretize, van_loan

N_STATES, N_NOISE = 15, 6


def _system(seed: int = 20240611) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Random stable F (15×15, spectral abscissa −0.1/s), random G (15×6), positive definite
    Qc (6×6), and a step dt with ‖F dt‖ of order 1 (so that every term of e^(F dt) matters)."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(N_STATES, N_STATES))
    F = a - (np.max(np.linalg.eigvals(a).real) + 0.1) * np.eye(N_STATES)
    G = rng.normal(size=(N_STATES, N_NOISE))
    b = rng.normal(size=(N_NOISE, N_NOISE))
    Qc = b @ b.T + 0.5 * np.eye(N_NOISE)
    dt = 1.0 / np.linalg.norm(F, 2)
    return F, G, Qc, dt


def _expm_eig(F: np.ndarray, t: float) -> np.ndarray:
    """e^(F t) from the eigendecomposition of F (independent of scipy's Padé expm)."""
    lam, v = np.linalg.eig(F)
    return np.real((v * np.exp(lam * t)) @ np.linalg.inv(v))


def test_van_loan_phi_and_lyapunov_identity() -> None:
    F, G, Qc, dt = _system()
    Q = G @ Qc @ G.T
    Phi, Qd = van_loan(F, G, Qc, dt)
    # Φ = e^(F dt); measured relative error 3.4e-15
    phi_ref = _expm_eig(F, dt)
    assert np.linalg.norm(Phi - phi_ref) / np.linalg.norm(phi_ref) < 1e-12
    # Qd = ∫₀^dt e^(Fs) Q e^(Fᵀs) ds ⇔ F Qd + Qd Fᵀ = Φ Q Φᵀ − Q (d/ds of the integrand, integrated;
    # unique since F is stable). Measured relative residual 2.2e-15.
    rhs = Phi @ Q @ Phi.T - Q
    resid = F @ Qd + Qd @ F.T - rhs
    assert np.linalg.norm(resid) / np.linalg.norm(rhs) < 1e-10
    # symmetric exactly (a filter relies on it) and positive definite (Qc > 0, G of full rank)
    assert np.array_equal(Qd, Qd.T)
    assert np.min(np.linalg.eigvalsh(Qd)) > 0.0


def test_van_loan_qd_against_gauss_legendre_quadrature() -> None:
    """The integral itself, by 40-point Gauss-Legendre with e^(Fs) from the eigendecomposition:
    the integrand is entire and ‖F dt‖ = 1, so the rule is exact to round-off."""
    F, G, Qc, dt = _system()
    Q = G @ Qc @ G.T
    nodes, weights = np.polynomial.legendre.leggauss(40)
    s = 0.5 * dt * (nodes + 1.0)
    ref = np.zeros_like(Q)
    for si, wi in zip(s, 0.5 * dt * weights, strict=True):
        e = _expm_eig(F, float(si))
        ref += wi * (e @ Q @ e.T)
    _, Qd = van_loan(F, G, Qc, dt)
    # measured relative difference 1.8e-15
    assert np.linalg.norm(Qd - ref) / np.linalg.norm(ref) < 1e-10


def test_van_loan_scalar_closed_form() -> None:
    """ẋ = −x/T + w: Φ = e^(−dt/T), Qd = (q T/2)(1 − e^(−2dt/T)) (first-order GM)."""
    T, q, dt = 7.0, 0.3, 0.9
    Phi, Qd = van_loan([[-1.0 / T]], [[1.0]], [q], dt)
    assert Phi[0, 0] == pytest.approx(np.exp(-dt / T), rel=1e-14)  # measured 0
    assert Qd[0, 0] == pytest.approx(0.5 * q * T * (1.0 - np.exp(-2.0 * dt / T)),
                                     rel=1e-13)  # measured 0


@pytest.mark.parametrize(("method", "order"), [("first_order", 2), ("trapezoidal", 3)])
def test_approximations_have_their_documented_order(method: str, order: int) -> None:
    """Halving dt divides the error of an O(dt^p) approximation by 2^p (p = 2 first order,
    3 trapezoidal) as dt → 0, up to a relative O(‖F‖dt) = O(1e-3) next-order term at
    dt = 1e-3/‖F‖: measured ratios 3.9995 (Φ and Qd) and 7.9993 / 7.9985."""
    F, G, Qc, dt0 = _system()
    errs = []
    for dt in (1e-3 * dt0, 0.5e-3 * dt0):
        phi_ex, qd_ex = van_loan(F, G, Qc, dt)
        phi, qd = discretize(F, G, Qc, dt, method=method)
        errs.append((np.linalg.norm(phi - phi_ex), np.linalg.norm(qd - qd_ex)))
    for k in range(2):
        ratio = errs[0][k] / errs[1][k]
        assert ratio == pytest.approx(2.0**order, rel=2e-3), (method, k, ratio)  # measured ≤ 1.9e-4


def test_discretize_default_is_van_loan_and_bad_inputs() -> None:
    F, G, Qc, dt = _system()
    a = discretize(F, G, Qc, dt)
    b = van_loan(F, G, Qc, dt)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    with pytest.raises(InputError, match="method"):
        discretize(F, G, Qc, dt, method="euler")
    with pytest.raises(InputError, match="F"):
        van_loan(np.ones((3, 2)), G, Qc, dt)
    with pytest.raises(InputError, match="G"):
        van_loan(F, np.ones((4, 2)), Qc, dt)
    with pytest.raises(InputError, match="Qc"):
        van_loan(F, G, np.ones(3), dt)
    with pytest.raises(InputError, match="dt"):
        van_loan(F, G, Qc, -1.0)
