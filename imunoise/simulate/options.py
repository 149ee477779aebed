"""Validated option bundles of the simulated drive sensors (private; see ``sensors``).

:class:`ImuOptions`, :class:`GnssOptions` and :class:`WheelOptions` hold the keyword options of
``imu_from_truth``, ``gnss_from_truth`` and ``wheels_from_truth`` of
:mod:`imunoise.simulate.sensors` (SI units), validated once at
construction so that a scenario file is refused before a long trajectory is computed. Each
``kwargs()`` returns the keyword arguments of its function; ``to_dict()`` the JSON form.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

from imunoise.errors import InputError
from imunoise.simulate.noise import BIAS_INSTABILITY_MODES

__all__ = ["BIAS_INSTABILITY_MODES", "IMU_OUTPUTS", "WHEEL_NAMES", "GnssOptions", "ImuOptions",
           "WheelOptions", "check_bool", "check_number"]

#: Output kinds of the simulated IMU.
IMU_OUTPUTS: tuple[str, ...] = ("rate", "increment")
#: Wheel names in the order of ``Truth.wheel_speed``: front-left, front-right, back-left,
#: back-right.
WHEEL_NAMES: tuple[str, ...] = ("FL", "FR", "BL", "BR")


def check_number(name: str, value: Any, *, positive: bool = False,
                 nonnegative: bool = False) -> float:
    """``value`` as a finite float (bools refused), optionally > 0 or >= 0; InputError names it."""
    if isinstance(value, bool) or (not isinstance(value, int | float)
                                   and not hasattr(value, "__float__")):
        raise InputError(f"{name}: expected a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name}: must be a finite number, got {value!r}")
    if positive and v <= 0.0:
        raise InputError(f"{name}: must be > 0, got {value!r}")
    if nonnegative and v < 0.0:
        raise InputError(f"{name}: must be >= 0, got {value!r}")
    return v


def check_bool(name: str, value: Any) -> bool:
    """``value`` if it is a bool; InputError naming ``name`` otherwise."""
    if not isinstance(value, bool):
        raise InputError(f"{name}: expected true or false, got {value!r}")
    return value


def _vector(name: str, value: Any, n: int) -> tuple[float, ...]:
    if isinstance(value, str | bytes):
        raise InputError(f"{name}: expected {n} numbers, got {value!r}")
    try:
        items = tuple(value)
    except TypeError:
        raise InputError(f"{name}: expected {n} numbers, got {value!r}") from None
    if len(items) != n:
        raise InputError(f"{name}: expected {n} numbers, got {len(items)}: {value!r}")
    return tuple(check_number(f"{name}[{i}]", v) for i, v in enumerate(items))


def _outages(value: Any) -> tuple[tuple[float, float], ...]:
    if isinstance(value, str | bytes):
        raise InputError(f"outages: expected a list of [t0, t1] pairs (s), got {value!r}")
    try:
        items = tuple(value)
    except TypeError:
        raise InputError(f"outages: expected a list of [t0, t1] pairs (s), got {value!r}") from None
    out = []
    for i, w in enumerate(items):
        t0, t1 = _vector(f"outages[{i}]", w, 2)
        if t1 < t0:
            raise InputError(f"outages[{i}]: end {t1:g} s is before the start {t0:g} s")
        out.append((t0, t1))
    return tuple(out)


@dataclass(frozen=True)
class ImuOptions:
    """Options of :func:`~imunoise.simulate.sensors.imu_from_truth`.

    Parameters
    ----------
    output : {"rate", "increment"}
        Mean rates (rad/s, m/s²) or increments (rad, m/s) per sample interval.
    quantize : bool
        Apply the model's quantization term Q as a real integrating quantizer.
    scale_factor : bool
        Draw and apply the model's scale-factor errors.
    bias_instability : {"auto", "flicker", "model"}
        How B is realised by the noise generator.
    """

    output: str = "rate"
    quantize: bool = True
    scale_factor: bool = True
    bias_instability: Literal["auto", "flicker", "model"] = "auto"

    def __post_init__(self) -> None:
        if self.output not in IMU_OUTPUTS:
            raise InputError(f"output: expected one of {IMU_OUTPUTS}, got {self.output!r}")
        check_bool("quantize", self.quantize)
        check_bool("scale_factor", self.scale_factor)
        if self.bias_instability not in BIAS_INSTABILITY_MODES:
            raise InputError(f"bias_instability: expected one of {BIAS_INSTABILITY_MODES}, got "
                             f"{self.bias_instability!r}")

    def kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``imu_from_truth``."""
        return asdict(self)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return asdict(self)


@dataclass(frozen=True)
class GnssOptions:
    """Options of :func:`~imunoise.simulate.sensors.gnss_from_truth` (SI).

    Parameters
    ----------
    enabled : bool
        Simulate the receiver at all (used by drives; the function ignores it).
    rate_hz : float
        Fix rate, Hz, > 0; the IMU rate must be an integer multiple of it.
    sigma_horizontal, sigma_vertical : float
        1-σ position error per horizontal axis (East and North each) and Up, m, >= 0.
    sigma_velocity : float
        1-σ velocity error per ENU axis, m/s, >= 0.
    correlation_time : float
        0: white position errors; > 0: first-order Gauss-Markov errors with this τ_c, s.
    lever_arm_b : tuple of 3 float
        Antenna phase centre relative to the IMU point P, body frame (x fwd, y left, z up), m.
    outages : tuple of (t0, t1)
        Closed time windows [t0, t1], s, without fixes.
    velocity : bool
        Output the velocity solution.
    """

    enabled: bool = True
    rate_hz: float = 1.0
    sigma_horizontal: float = 0.5
    sigma_vertical: float = 1.0
    sigma_velocity: float = 0.05
    correlation_time: float = 0.0
    lever_arm_b: tuple[float, float, float] = (0.0, 0.0, 0.0)
    outages: tuple[tuple[float, float], ...] = field(default=())
    velocity: bool = True

    def __post_init__(self) -> None:
        check_bool("enabled", self.enabled)
        check_bool("velocity", self.velocity)
        object.__setattr__(self, "rate_hz", check_number("rate_hz", self.rate_hz, positive=True))
        for name in ("sigma_horizontal", "sigma_vertical", "sigma_velocity", "correlation_time"):
            object.__setattr__(self, name,
                               check_number(name, getattr(self, name), nonnegative=True))
        object.__setattr__(self, "lever_arm_b", _vector("lever_arm_b", self.lever_arm_b, 3))
        object.__setattr__(self, "outages", _outages(self.outages))

    def kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``gnss_from_truth`` (without ``enabled``)."""
        d = asdict(self)
        d.pop("enabled")
        return d

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI)."""
        d = asdict(self)
        d["lever_arm_b"] = list(self.lever_arm_b)
        d["outages"] = [list(w) for w in self.outages]
        return d


@dataclass(frozen=True)
class WheelOptions:
    """Options of :func:`~imunoise.simulate.sensors.wheels_from_truth` (SI).

    Parameters
    ----------
    enabled : bool
        Simulate the wheel-speed and steering-angle sensors (used by drives).
    rate_hz : float
        Output rate, Hz, > 0; the IMU rate must be an integer multiple of it.
    sigma : float
        1-σ white noise added to each wheel speed sample, m/s, >= 0.
    ticks_per_rev : int
        Encoder teeth per wheel revolution N (0: no tick quantization).
    radius_scale_error : tuple of 4 float
        ε per wheel (FL, FR, BL, BR): true rolling radius = (1 + ε) × the nominal radius the
        sensor assumes; each > −1.
    steer_sigma : float
        1-σ white noise of the steering-angle reading, rad, >= 0.
    steer_lsb : float
        Resolution of the steering-angle reading, rad (0: none), >= 0.
    signed : bool
        Direction-aware sensors (True) or speed magnitude only (False).
    wheels : tuple of str
        Wheels output, a subset of ("FL", "FR", "BL", "BR") in any order.
    """

    enabled: bool = True
    rate_hz: float = 10.0
    sigma: float = 0.02
    ticks_per_rev: int = 0
    radius_scale_error: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    steer_sigma: float = 0.0
    steer_lsb: float = 0.0
    signed: bool = True
    wheels: tuple[str, ...] = WHEEL_NAMES

    def __post_init__(self) -> None:
        check_bool("enabled", self.enabled)
        check_bool("signed", self.signed)
        object.__setattr__(self, "rate_hz", check_number("rate_hz", self.rate_hz, positive=True))
        for name in ("sigma", "steer_sigma", "steer_lsb"):
            object.__setattr__(self, name,
                               check_number(name, getattr(self, name), nonnegative=True))
        n = self.ticks_per_rev
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise InputError(f"ticks_per_rev: expected an integer >= 0, got {n!r}")
        eps = _vector("radius_scale_error", self.radius_scale_error, 4)
        for i, e in enumerate(eps):
            if e <= -1.0:
                raise InputError(f"radius_scale_error[{i}]: must be > -1 (a positive radius), "
                                 f"got {e!r}")
        object.__setattr__(self, "radius_scale_error", eps)
        w = self.wheels
        if isinstance(w, str) or not all(isinstance(x, str) for x in w):
            raise InputError(f"wheels: expected a list of names from {WHEEL_NAMES}, got {w!r}")
        names = tuple(x.upper() for x in w)
        bad = [x for x in names if x not in WHEEL_NAMES]
        if bad or not names or len(set(names)) != len(names):
            raise InputError(f"wheels: expected distinct names from {WHEEL_NAMES}, got {w!r}")
        object.__setattr__(self, "wheels", names)

    def kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``wheels_from_truth`` (without ``enabled``)."""
        d = asdict(self)
        d.pop("enabled")
        return d

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI)."""
        d = asdict(self)
        d["radius_scale_error"] = list(self.radius_scale_error)
        d["wheels"] = list(self.wheels)
        return d
