"""χ² quantiles without importing :mod:`scipy.stats` (0.8 s of start-up on the 2-core machine).

``ppf(p, k) = 2·P⁻¹(k/2, p)`` with P⁻¹ the inverse regularised lower incomplete gamma function
(:func:`scipy.special.gammaincinv`): the χ²_k distribution is Γ(k/2, scale 2) (Abramowitz &
Stegun 1964, 26.4.1). This is the expression ``scipy.stats.chi2.ppf`` evaluates, so the values
are the same bit for bit (``tests/unit/stats/test_chi2.py``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.special import gammaincinv

__all__ = ["median", "ppf"]


def ppf(p: Any, k: Any) -> Any:
    """The p-quantile of χ² with k degrees of freedom (array-like; float for scalars)."""
    out = 2.0 * gammaincinv(np.asarray(k, dtype=np.float64) / 2.0, np.asarray(p, np.float64))
    return float(out) if np.ndim(out) == 0 else out


def median(k: Any) -> Any:
    """The median of χ²_k (:func:`ppf` at 0.5)."""
    return ppf(0.5, k)
