"""The phase build of the Allan engine (:func:`imunoise.stats.kernels.phase_from_rate`): blocks of
:data:`~imunoise.stats.kernels.PHASE_BLOCK` samples integrated with compensated sums and joined by
compensated offsets; the parallel variant gives the same numbers bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imunoise.stats import kernels as K

B = K.PHASE_BLOCK


def _exact(y: np.ndarray, tau0: float, mean: float | None = None) -> np.ndarray:
    """Phase in extended precision (80-bit long double), mean removed with an exact sum."""
    mu = math.fsum(y) / len(y) if mean is None else mean
    d = (y.astype(np.longdouble) - np.longdouble(mu)) * np.longdouble(tau0)
    return np.concatenate([[np.longdouble(0.0)], np.cumsum(d)])


@pytest.mark.parametrize("n", [1, 2, 3, B - 1, B, B + 1, 4 * B, 4 * B + 7, 9 * B - 3])
def test_serial_and_parallel_agree_bit_for_bit_at_every_block_layout(n: int) -> None:
    # n around the block size and the four-block groups (full groups, a short last group)
    y = 9.81 + 1e-3 * np.random.default_rng(n).normal(size=n)
    a = K.phase_from_rate(y, 0.01)
    b = K.phase_from_rate_parallel(y, 0.01)
    assert a.shape == (n + 1,) and a[0] == 0.0
    np.testing.assert_array_equal(a, b)
    # x[i+1] - x[i] = tau0 (y[i] - mean): the mean left in is the mean's rounding only
    resid_rate = a[-1] / 0.01 / n
    assert abs(resid_rate) < 1e-12


@pytest.mark.parametrize("n", [B + 1, 5 * B + 3])
def test_phase_is_exact_to_rounding_after_the_mean(n: int) -> None:
    """Against the long-double phase built with the kernel's own mean (an error in the mean is a
    linear phase, which no statistic sees): within a few ulp of the phase's magnitude (measured
    ≤ 1.2 ulp; the plain, uncompensated running sum is off by ~100 ulp here)."""
    rng = np.random.default_rng(7)
    y = 9.81 + 1e-3 * rng.normal(size=n) + 1e-5 * np.cumsum(rng.normal(size=n))
    x = K.phase_from_rate(y, 0.01)
    mean = float(np.float64(y.mean()))
    # the kernel's mean, recovered from its own end point: x[n] = tau0 (Σy - n·mean_k)
    mean_k = (math.fsum(y) - x[-1] / 0.01) / n
    ref = _exact(y, 0.01, mean_k)
    ulp = np.spacing(np.max(np.abs(x)))
    err = float(np.max(np.abs(x - ref)))
    assert err <= 4.0 * ulp, (err / ulp, mean)
    naive = np.concatenate([[0.0], np.cumsum((y - mean_k) * 0.01)])
    assert float(np.max(np.abs(naive - ref))) > err  # the compensation is doing its work


def test_second_differences_keep_their_precision_under_a_large_offset() -> None:
    """OAVAR sums from the phase agree with long double to 1e-15 at m = 1, 16, 1024 (measured
    ≤ 5e-17) for gravity-sized offset and 1e-3 noise, 2^20 + 5 samples (16 blocks + a tail)."""
    n = (1 << 20) + 5
    y = 9.81 + 1e-3 * np.random.default_rng(3).normal(size=n)
    x = K.phase_from_rate_parallel(y, 0.01)
    ref = _exact(y, 0.01)
    for m in (1, 16, 1024):
        d = (x[2 * m:] - 2 * x[m:-m] + x[:-2 * m]).astype(np.longdouble)
        r = ref[2 * m:] - 2 * ref[m:-m] + ref[:-2 * m]
        assert abs(float(np.sum(d**2) / np.sum(r**2)) - 1.0) < 1e-15, m
