"""Shared pieces of the exporters: the result type, the error, unit constants and checks."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

from imunoise.errors import InputError

#: One milligal, m/s² (KF-GINS's accelerometer bias unit).
MILLI_GAL: float = 1e-5
#: One part per million.
PPM: float = 1e-6


@dataclass(frozen=True)
class SensorDensities:
    """Continuous white-noise and random-walk densities of one sensor's axes.

    Attributes
    ----------
    white : sequence of float
        N per axis: rad/s/√Hz (gyro) or m/s²/√Hz (accel).
    random_walk : sequence of float
        K per axis: rad/s²/√Hz (gyro) or m/s³/√Hz (accel).
    """

    white: Sequence[float]
    random_walk: Sequence[float]


def _fmt(v: float) -> str:
    return f"{v:.6e}"


class ExportError(InputError):
    """A model cannot be written in a form the target program accepts (names the figure)."""


@dataclass(frozen=True)
class Export:
    """A document for another program and what had to be assumed to write it.

    Attributes
    ----------
    text : str
        The document (UTF-8 text; the warnings are in it as comments too).
    warnings : tuple of str
        Each assumption or substitution, in words (also printed by the CLI).
    """

    text: str
    warnings: tuple[str, ...] = ()


#: A random walk the data do not resolve (five-term fit K = 0) is written to Kalibr as this many
#: standard errors of the fit, K_std: its one-sided ~97.7 % upper bound (Kalibr refuses 0).
KALIBR_K_BOUND_SIGMAS: float = 2.0
#: Scale-factor σ written to KF-GINS when the source states none, ppm. KF-GINS's example
#: configuration uses 300 ppm for a tactical-grade IMU; MEMS datasheets state 0.1 % to a few %,
#: so 1000 ppm is a deliberately loose prior (the filter can still estimate the scale factor).
KFGINS_DEFAULT_SCALE_PPM: float = 1000.0
#: KF-GINS's single correlation time when the model has no Gauss-Markov term, h (the value of
#: its example configuration); a random walk K is then written as the GM of the same driving
#: PSD, σ = K·√(τ/2).
KFGINS_DEFAULT_CORRTIME_H: float = 4.0

_ROSTOPIC = re.compile(r"^[~/]?[A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z][A-Za-z0-9_]*)*$")


def check_rostopic(topic: str, what: str = "rostopic") -> str:
    """A ROS graph resource name (``/imu0``, ``imu/data``), else :class:`ExportError`."""
    if not isinstance(topic, str) or len(topic) > 200 or not _ROSTOPIC.match(topic):
        raise ExportError(f"{what}: {topic!r} is not a ROS topic name (letters, digits, '_' "
                          "and '/' separators, each part starting with a letter, e.g. "
                          "/imu0 or /imu/data)")
    return topic


def _check_rate(rate_hz: float, what: str = "update_rate") -> float:
    if not (isinstance(rate_hz, (int, float)) and not isinstance(rate_hz, bool)
            and math.isfinite(rate_hz) and rate_hz > 0):
        raise ExportError(f"{what}: the IMU rate must be a finite number of Hz > 0 (Kalibr "
                          f"refuses update_rate <= 0), got {rate_hz!r}")
    return float(rate_hz)


def _comment(text: str) -> str:
    """One comment line's text: control characters (a newline would end the comment and
    start a line the consumer parses) become spaces."""
    return "".join(" " if ord(c) < 32 or ord(c) == 127 else c for c in str(text))
