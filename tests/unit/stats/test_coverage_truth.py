"""The exact estimator expectations of tests/coverage_truth.py (the TRUE values of the coverage
Monte Carlo) against closed forms, the simulator's own formulas and a brute-force covariance."""

from __future__ import annotations

import numpy as np
import pytest

from imunoise.simulate.noise import flicker_avar
from tests import coverage_truth as T

MS = [1, 2, 3, 5, 8, 13, 32]


@pytest.mark.parametrize("stat", ["adev", "oadev", "hdev", "ohdev"])
def test_white_is_sigma2_over_m(stat: str) -> None:
    # discrete white FM: AVAR = HVAR = σ²/m exactly, for every term
    got = T.expected_variance(T.white_process(), stat, 1000, MS)
    assert got == pytest.approx(1.0 / np.array(MS), rel=1e-13)


def test_white_mvar_closed_form() -> None:
    # MVAR = E[z²]/(2m⁴) with z = Σ_k b[k] y[k], b the 3m − 1 rate taps of the m-fold moving
    # sum of x[i+2m] − 2x[i+m] + x[i]: b = (1, 2, ..., m, m−2, m−4, ..., −m+2, −m, ..., −1)
    # up to sign, Σ b² = m(m² + 1), so MVAR = (m² + 1)/(2m³) (→ AVAR/2 = 1/(2m), SP1065)
    m = np.array(MS, dtype=float)
    got = T.expected_variance(T.white_process(), "mdev", 2000, MS)
    assert got == pytest.approx((m**2 + 1.0) / (2.0 * m**3), rel=1e-12)


def test_discrete_random_walk_closed_form() -> None:
    # y_k = Σ_{l<=k} w_l: ȳ2 − ȳ1 = Σ_l w_l tri(l)/m, Σ tri² = (2m² + 1)m/3 → (2m² + 1)/(6m)
    m = np.array(MS, dtype=float)
    got = T.expected_variance(T.discrete_random_walk_process(), "oadev", 500, MS)
    assert got == pytest.approx((2.0 * m**2 + 1.0) / (6.0 * m), rel=1e-12)


def test_averaged_wiener_is_k2_tau_over_3() -> None:
    # interval averages of a Wiener process, K = 1: AVAR = K² τ / 3 exactly
    m = np.array(MS, dtype=float)
    got = T.expected_variance(T.random_walk_process(), "oadev", 500, MS)
    assert got == pytest.approx(m / 3.0, rel=1e-12)


def test_kasdin_flicker_tends_to_the_simulators_stationary_avar() -> None:
    ms = [1, 2, 10, 100]
    got = T.expected_variance(T.flicker_process(), "oadev", 100_000, ms)
    ref = flicker_avar(np.array(ms, dtype=float), 1.0, 1.0)
    # the record has no history: the finite-N expectation differs by O(m/N) only
    assert got == pytest.approx(ref, rel=2e-4)
    assert not np.allclose(got, ref, rtol=1e-9)  # ... but it is not the stationary value


@pytest.mark.parametrize("proc", [T.white_process(), T.flicker_process(),
                                  T.random_walk_process(), T.discrete_random_walk_process(),
                                  T.gauss_markov_process(0.9)], ids=lambda p: p.name)
@pytest.mark.parametrize("stat", T.TRUTH_STATS)
def test_matches_brute_force_covariance(proc: T.Process, stat: str) -> None:
    n = 48
    ms = [1, 2, 3, 5, 8]
    fast = T.expected_variance(proc, stat, n, ms)
    slow = T.brute_force_variance(proc, stat, n, ms)
    assert fast == pytest.approx(slow, rel=1e-10)


def test_simulated_records_have_the_true_mean() -> None:
    # the generators produce the processes the truth describes: the mean of the OAVAR
    # estimate (formed here from the phase directly) over 400 records lies within 5 standard
    # errors of the exact expectation
    rng = np.random.default_rng(3)
    n, k = 1024, 400
    phi = float(np.exp(-1.0 / 8.0))
    for proc, p in [(T.white_process(), None), (T.flicker_process(), None),
                    (T.discrete_random_walk_process(), None),
                    (T.random_walk_process(), None), (T.gauss_markov_process(phi), phi)]:
        y = T.simulate(proc, n, k, rng, p)
        x = np.concatenate((np.zeros((1, k)), np.cumsum(y, axis=0)))
        for m in (1, 4, 16):
            z = x[2 * m:] - 2.0 * x[m:-m] + x[: -2 * m]
            v = np.mean(z**2, axis=0) / (2.0 * m * m)
            true = T.expected_variance(proc, "oadev", n, [m])[0]
            se = v.std(ddof=1) / np.sqrt(k)
            assert abs(v.mean() - true) < 5.0 * se, (proc.name, m)
