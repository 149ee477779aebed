"""Private helpers of :mod:`imunoise.recording`: the per-channel sample checks.

:func:`check_finite` refuses NaN/inf (naming the channel and its first bad line or row);
:func:`channel_warnings` flags constant channels and saturation (runs at the exact max or min).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from imunoise.errors import RecordingError

__all__ = ["channel_warnings", "check_finite"]

_SATURATION_RUN = 10
_SATURATION_FRACTION = 0.01


def check_finite(data: np.ndarray, names: list[str], label: str,
                  where: Callable[[int], str], what: str = "channel") -> None:
    """Raise :class:`RecordingError` naming the first channel with NaN/inf and its first row."""
    finite = np.isfinite(data)
    if finite.all():
        return
    for i, nm in enumerate(names):
        bad = np.flatnonzero(~finite[:, i])
        if bad.size:
            raise RecordingError(f"{label}: {what} {nm!r} has {bad.size} non-finite value(s) "
                                 f"(NaN/inf), the first at {where(int(bad[0]))}")


def channel_warnings(data: np.ndarray, names: Sequence[str], label: str) -> list[str]:
    """Warnings for constant channels and for runs at the exact max/min (saturation).

    A run of ``min(10, max(2, ceil(1 % of N)))`` consecutive samples at the channel's exact
    maximum or minimum counts as saturation.
    """
    out = []
    n = data.shape[0]
    need = min(_SATURATION_RUN, max(2, math.ceil(_SATURATION_FRACTION * n)))
    for i, nm in enumerate(names):
        col = data[:, i]
        lo, hi = float(col.min()), float(col.max())
        if lo == hi:
            out.append(f"{label}: channel {nm!r} is constant ({lo:g}): zero variance, a dead or "
                       "disconnected sensor?")
            continue
        for value, side in ((hi, "maximum"), (lo, "minimum")):
            at = np.flatnonzero(col == value)
            if at.size < need:
                continue
            breaks = np.flatnonzero(np.diff(at) != 1)
            runs = np.diff(np.concatenate(([-1], breaks, [at.size - 1])))
            if runs.max() >= need:
                out.append(f"{label}: channel {nm!r} looks saturated: {int(runs.max())} "
                           f"consecutive samples at its {side} {value:g} ({at.size} in total)")
    return out
