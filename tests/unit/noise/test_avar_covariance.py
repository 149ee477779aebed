"""imunoise.noise.avar_covariance: the covariance of overlapping AVAR estimates across τ against
Greenhall's EDF (an independent implementation of its diagonal), a brute-force lag sum and a
Monte Carlo of simulated noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imunoise.noise.avar_covariance import OavarCovariance, _g_terms, oavar_covariance
from imunoise.simulate import noise as sim
from imunoise.stats.edf import greenhall_edf

LN = 2.0 * math.log(2.0) / math.pi
#: (Stable32 alpha, squared coefficients [Q², N², B², K², R²]) of the four pure noises.
PURE = [(2, [1e-6, 0, 0, 0, 0]), (0, [0, 4e-6, 0, 0, 0]), (-1, [0, 0, 9e-8, 0, 0]),
        (-2, [0, 0, 0, 1.6e-9, 0])]


def _avar(c2: np.ndarray, tau: np.ndarray) -> np.ndarray:
    return np.asarray(3 * c2[0] / tau**2 + c2[1] / tau + LN * c2[2] + c2[3] * tau / 3)


@pytest.mark.parametrize(("alpha", "c2"), PURE)
def test_diagonal_is_greenhall_edf(alpha: int, c2: list[float]) -> None:
    """Var(v̂) = 2 v²/edf with Greenhall's EDF for exactly sampled phase (edf="sampled"), at the
    octaves m = 1 ... 2¹⁹ of 2²⁰ samples. Greenhall's large-J limit is accurate to ~1e-3
    (module docstring of imunoise.stats.edf); his sum stops at |t| ≤ d + 1, dropping the
    flicker-FM tail beyond, which we sum (R ∝ ℓ⁻²): edf 0.44 % lower there."""
    n_phase, tau0 = 2**20 + 1, 0.01
    ms = 2 ** np.arange(20)
    c = np.array(c2)
    cov = oavar_covariance(ms, n_phase, tau0, c)
    edf = 2.0 * _avar(c, ms * tau0) ** 2 / np.diag(cov)
    ref = np.array([greenhall_edf(alpha, 2, int(m), n_phase, overlapping=True, modified=False,
                                  sampled=True) for m in ms])
    err = np.abs(edf / ref - 1.0)
    # measured: white PM 4e-16, white FM 3.1e-4 (m = 64, Greenhall's limit), RW FM 3e-9,
    # flicker FM 4.4e-3 (the tail)
    assert np.max(err) < (6e-3 if alpha == -1 else 1e-3), np.max(err)
    if alpha == -1:
        assert np.all(edf <= ref * (1 + 1e-3))  # the tail only adds variance


def _brute_force(mi: int, mj: int, n_phase: int, tau0: float) -> np.ndarray:
    """Σ_t Σ_s R^p_ij(s − t) R^q_ij(s − t) over every lag for the unit terms p, q of [Q², N², B²,
    K²], (4, 4), R from the generalised autocovariance directly.

    The white-FM and random-walk parts of R vanish exactly beyond the stencil (|ℓ| > 2(m_i +
    m_j): the two second differences annihilate polynomials of degree < 4) and are set to 0
    there, where float64 leaves only cancellation noise; the flicker part is summed as is."""
    ni, nj = n_phase - 2 * mi, n_phase - 2 * mj
    lags = np.arange(-(ni - 1), nj, dtype=np.float64)
    r = np.zeros((lags.size, 4))
    for a, ca in zip((0, mi, 2 * mi), (1.0, -2.0, 1.0), strict=True):
        for b, cb in zip((0, mj, 2 * mj), (1.0, -2.0, 1.0), strict=True):
            r += ca * cb * _g_terms(lags + b - a, tau0)
    r[np.abs(lags) > 2 * (mi + mj), 1::2] = 0.0
    count = np.maximum(0.0, np.minimum(ni, nj - lags) - np.maximum(0.0, -lags))
    t = np.einsum("n,np,nq->pq", count, r, r)
    return np.asarray(2.0 * t / (4.0 * (mi * tau0) ** 2 * (mj * tau0) ** 2 * ni * nj))


@pytest.mark.parametrize(("n_phase", "pairs"), [
    (4097, [(1, 1), (1, 2), (2, 16), (4, 64), (64, 64), (128, 1024)]),
    (2**16 + 1, [(256, 256), (256, 512), (1024, 4096), (8192, 16384), (16384, 16384)]),
])
def test_against_brute_force_lag_sum(n_phase: int, pairs: list[tuple[int, int]]) -> None:
    """Every branch (exact core, Gauss-Legendre core, asymptotic flicker tail, white-PM spikes)
    against the plain sum over every lag, for each noise alone and for the mixture, on
    diagonal and cross pairs. Short record for small m (where float64 can still sum the
    flicker tail directly), 2¹⁶ samples for the quadrature branch (m ≥ 256)."""
    tau0 = 0.01
    mix = np.array([3e-7, 4e-6, 9e-8, 1.6e-9, 0.0])
    models = [*(np.where(np.arange(5) == k, mix, 0.0) for k in range(4)), mix]
    ms = np.array(sorted({m for p in pairs for m in p}))
    cov = OavarCovariance(ms, n_phase, tau0)
    worst = 0.0
    for mi, mj in pairs:
        i, j = int(np.searchsorted(ms, mi)), int(np.searchsorted(ms, mj))
        t = _brute_force(mi, mj, n_phase, tau0)
        for c2 in models:
            ref = float(c2[:4] @ t @ c2[:4])
            worst = max(worst, abs(cov(c2)[i, j] / ref - 1.0))
    # measured: short record 6.6e-9, long record 1.9e-5 (the Euler-Maclaurin O(1/m²) of the
    # quadrature at m = 256)
    assert worst < 1e-4, worst


def test_monte_carlo_covariance_of_octaves() -> None:
    """Simulated white + flicker + random-walk rate noise (2¹² samples, 1500 records): the
    empirical covariance of the overlapping AVAR at m = 1 ... 1024 against the matrix. Each
    element of an empirical covariance of R records has a standard error ≈
    sqrt((Σ_ii Σ_jj + Σ_ij²)/R) (Gaussian approximation); the bound is 4.5 of those on every
    element (55 elements)."""
    n, rate, records = 4096, 100.0, 1500
    N, B, K = 2e-3, 3e-4, 4e-4
    rng = np.random.default_rng(31)
    y = np.stack([sim.white(n, rate, N, rng) + sim.flicker(n, rate, B, rng)
                  + sim.random_walk(n, rate, K, rng) for _ in range(records)])
    x = np.concatenate([np.zeros((records, 1)), np.cumsum(y, axis=1) / rate], axis=1)
    ms = 2 ** np.arange(11)
    v = np.stack([np.mean((x[:, 2 * m:] - 2 * x[:, m:-m] + x[:, :-2 * m]) ** 2, axis=1)
                  / (2 * (m / rate) ** 2) for m in ms], axis=1)
    emp = np.cov(v, rowvar=False)
    c2 = np.array([0.0, N**2, B**2, K**2, 0.0])
    # the Kasdin flicker sequence's AVAR is not the flat floor at small m (+44 % at m = 1):
    # compare the flat-floor model where the flicker share of the variance is small
    cov = oavar_covariance(ms, n + 1, 1.0 / rate, c2)
    d = np.sqrt(np.diag(cov))
    se = np.sqrt((np.outer(d**2, d**2) + cov**2) / records)
    z = (emp - cov) / se
    assert np.max(np.abs(z)) < 4.5, np.max(np.abs(z))  # measured 2.7
    # neighbouring octaves are correlated (0.46 ... 0.53 here): what the fit must not ignore
    rho = cov / np.outer(d, d)
    assert 0.4 < np.min(np.diag(rho, 1)) and np.max(np.diag(rho, 1)) < 0.6
