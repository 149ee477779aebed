"""The χ² quantiles of :mod:`imunoise.stats.chi2` against SciPy's distribution object."""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2 as sp_chi2

from imunoise.stats import chi2


def test_ppf_and_median_equal_scipy_stats_bit_for_bit() -> None:
    k = np.arange(1, 60, dtype=float)
    for p in (1e-4, 0.01, 0.025, 0.5, 0.975, 0.99, 1 - 1e-4):
        assert np.array_equal(chi2.ppf(p, k), sp_chi2.ppf(p, k))
    assert np.array_equal(chi2.median(k), sp_chi2.median(k))
    assert chi2.ppf(0.95, 3) == float(sp_chi2.ppf(0.95, 3))
    # a closed form: χ²_2 is exponential with mean 2, ppf = −2 ln(1 − p)
    assert abs(chi2.ppf(0.9, 2) + 2.0 * np.log(0.1)) < 1e-13
