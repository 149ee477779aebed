"""Calibration of the IEEE-952 five-term fit by Monte Carlo: simulated white + flicker (bias
instability) + random-walk rate noise with known N, B, K, fitted on its OADEV.

Over S seeds (independent records) the normalised errors z = (K̂ − K)/σ̂_K must have a spread
consistent with 1 and the estimates no bias beyond their sampling error. Bounds:

* spread: for z ~ N(0, 1), (S − 1)·s²_z ~ χ²(S − 1); two-sided at 1e-3 per side. The
  estimates are close to Gaussian at these z (K̂² ≈ 7 of its standard errors from 0), so the
  bound is the theory's, not a tuned one;
* bias: |mean(K̂)/K − 1| < 4 standard errors of the mean (the sample std of K̂ / √S).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from imunoise.noise import fit
from imunoise.simulate import noise as sim
from imunoise.stats import deviations as allan

SEEDS = 40
RATE, N_SAMPLES = 100.0, 2**20
N, B, K = 2e-3, 3e-4, 4e-5  # U/√Hz, U, U/√s: white/flicker corner ~60 s, floor/K ~600 s


def _fits() -> np.ndarray:
    rows = []
    for seed in range(SEEDS):
        rng = np.random.default_rng(7000 + seed)
        y = (sim.white(N_SAMPLES, RATE, N, rng) + sim.flicker(N_SAMPLES, RATE, B, rng)
             + sim.random_walk(N_SAMPLES, RATE, K, rng))
        ft = fit.fit_five_term(allan.deviation(y, RATE, "oadev"))
        rows.append((ft.N, ft.B, ft.K, ft.N_std, ft.B_std, ft.K_std))
    return np.array(rows)


@pytest.fixture(scope="module")
def fits() -> np.ndarray:
    return _fits()


def _spread_bounds(s: int, p: float = 1e-3) -> tuple[float, float]:
    lo, hi = stats.chi2.ppf([p, 1.0 - p], s - 1) / (s - 1)
    return float(np.sqrt(lo)), float(np.sqrt(hi))


@pytest.mark.slow
def test_spread_of_normalised_errors_is_one(fits: np.ndarray) -> None:
    lo, hi = _spread_bounds(SEEDS)  # [0.665, 1.359] at 40 seeds
    spreads = {}
    for i, (name, truth) in enumerate((("N", N), ("B", B), ("K", K))):
        z = (fits[:, i] - truth) / fits[:, i + 3]
        spreads[name] = float(np.std(z, ddof=1))
    # measured (these 40 seeds): N 0.96, B 0.96, K 0.89; the independent-points fit of before
    # gave N 1.42, B 1.48, K 1.41 (σ_K 1.4× too small): this test fails on it
    for name, s in spreads.items():
        assert lo < s < hi, (name, s, (lo, hi))


@pytest.mark.slow
def test_mean_bias_within_sampling_error(fits: np.ndarray) -> None:
    for i, (name, truth) in enumerate((("N", N), ("K", K), ("B", B))):
        col = fits[:, (0, 2, 1)[i]]
        bias = float(np.mean(col) / truth - 1.0)
        se = float(np.std(col, ddof=1) / truth / np.sqrt(SEEDS))
        # measured (these 40 seeds): N +0.00 % (se 0.02 %), K −2.0 % (se 2.3 %), B +0.2 %
        # (se 2.2 %); before: K −7.5 % (2.9 se), B +3.4 %, N −0.04 % (2 se)
        assert abs(bias) < 4.0 * se, (name, bias, se)
