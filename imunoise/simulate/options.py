"""Validated option bundles of the simulated drive sensors (private; see ``sensors``).

:class:`ImuOptions`, :class:`GnssOptions` and :class:`WheelOptions` hold the keyword options of
``imu_from_truth``, ``gnss_from_truth`` and ``wheels_from_truth`` of
:mod:`imunoise.simulate.sensors` (SI units), validated once at
construction so that a scenario file is refused before a long trajectory is computed. Each
``kwargs()`` returns the keyword arguments of its function; ``to_dict()`` the JSON form.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from imunoise.errors import InputError
from imunoise.nav.mounting import Mounting
from imunoise.simulate.noise import BIAS_INSTABILITY_MODES
from imunoise.simulate.vibration import Vibration
from imunoise.validate import check_number, number_tuple

__all__ = ["BIAS_INSTABILITY_MODES", "IMU_OUTPUTS", "WHEEL_NAMES", "GnssOptions", "ImuOptions",
           "Vibration", "WheelOptions", "check_bool", "check_number"]

#: Output kinds of the simulated IMU.
IMU_OUTPUTS: tuple[str, ...] = ("rate", "increment")
#: Wheel names in the order of ``Truth.wheel_speed``: front-left, front-right, back-left,
#: back-right.
WHEEL_NAMES: tuple[str, ...] = ("FL", "FR", "BL", "BR")


def check_bool(name: str, value: Any) -> bool:
    """``value`` if it is a bool; InputError naming ``name`` otherwise."""
    if not isinstance(value, bool):
        raise InputError(f"{name}: expected true or false, got {value!r}")
    return value


def _vector(name: str, value: Any, n: int) -> tuple[float, ...]:
    return number_tuple(name, value, n)


def _outages(value: Any, name: str = "outages") -> tuple[tuple[float, float], ...]:
    if isinstance(value, str | bytes):
        raise InputError(f"{name}: expected a list of [t0, t1] pairs (s), got {value!r}")
    try:
        items = tuple(value)
    except TypeError:
        raise InputError(f"{name}: expected a list of [t0, t1] pairs (s), got {value!r}") from None
    out = []
    for i, w in enumerate(items):
        t0, t1 = _vector(f"{name}[{i}]", w, 2)
        if t1 < t0:
            raise InputError(f"{name}[{i}]: end {t1:g} s is before the start {t0:g} s")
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
    stamp_delay : float
        The IMU's time stamps are late by this, s: a sample of the truth at t is stamped
        ``t + stamp_delay`` (< 0: early). A filter undoes it with the
        :class:`~imunoise.nav.mounting.Mounting` offset ``imu_time_offset_s = −stamp_delay``
        (``t_true = t_file + offset``).
    mounting_axes : str, optional
        Where the IMU x, y, z axes point in the vehicle, e.g. ``"x-back,y-right,z-up"``
        (:func:`imunoise.nav.mounting.axes_matrix`); None: along the body axes.
    mounting_rpy : (3,) rad, optional
        Tilt of the IMU case w.r.t. the body after the axis permutation (``C_bs = R(rpy)
        P(axes)``, :class:`~imunoise.nav.mounting.Mounting`'s convention; ``Rz Ry Rx``).
    vibration : Vibration, optional
        Engine and road vibration added (body axes, interval means) before the rotation.
    """

    output: str = "rate"
    quantize: bool = True
    scale_factor: bool = True
    bias_instability: Literal["auto", "flicker", "model"] = "auto"
    stamp_delay: float = 0.0
    mounting_axes: str | None = None
    mounting_rpy: Any = None
    vibration: Vibration | None = None

    def __post_init__(self) -> None:
        if self.output not in IMU_OUTPUTS:
            raise InputError(f"output: expected one of {IMU_OUTPUTS}, got {self.output!r}")
        check_bool("quantize", self.quantize)
        check_bool("scale_factor", self.scale_factor)
        if self.bias_instability not in BIAS_INSTABILITY_MODES:
            raise InputError(f"bias_instability: expected one of {BIAS_INSTABILITY_MODES}, got "
                             f"{self.bias_instability!r}")
        object.__setattr__(self, "stamp_delay", check_number("stamp_delay", self.stamp_delay))
        if self.mounting_rpy is not None:
            object.__setattr__(self, "mounting_rpy", _vector("mounting_rpy", self.mounting_rpy,
                                                             3))
        if self.mounting_axes is not None and not isinstance(self.mounting_axes, str):
            raise InputError(f"mounting_axes: expected a string such as 'x-back,y-right,z-up', "
                             f"got {self.mounting_axes!r}")
        self.mounting()                      # validates the axes (InputError naming them)
        if self.vibration is not None and not isinstance(self.vibration, Vibration):
            raise InputError(f"vibration: expected a Vibration or None, got "
                             f"{type(self.vibration).__name__}")

    def mounting(self) -> Mounting:
        """The :class:`~imunoise.nav.mounting.Mounting` that undoes this IMU's rotation and time
        stamps (``imu_time_offset_s = −stamp_delay``; body frame FLU)."""
        try:
            return Mounting(rpy=self.mounting_rpy, axes=self.mounting_axes,
                            imu_time_offset_s=-self.stamp_delay)
        except InputError as exc:
            msg = str(exc)
            for pre, name in (("Mounting.axes: ", "mounting_axes: "),
                              ("Mounting.rpy: ", "mounting_rpy: ")):
                if msg.startswith(pre):
                    raise InputError(name + msg[len(pre):]) from None
            raise

    @property
    def C_bs(self) -> np.ndarray:
        """The IMU → body (FLU) rotation, ``v_b = C_bs v_s`` (identity without a mounting)."""
        return np.array(self.mounting().C_bs)

    def kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``imu_from_truth``."""
        return {f: getattr(self, f) for f in ("output", "quantize", "scale_factor",
                                              "bias_instability", "stamp_delay",
                                              "mounting_axes", "mounting_rpy", "vibration")}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI; ``C_bs`` the IMU → body rotation)."""
        d = self.kwargs()
        d["mounting_rpy"] = None if self.mounting_rpy is None else list(self.mounting_rpy)
        d["vibration"] = None if self.vibration is None else self.vibration.to_dict()
        d["C_bs"] = self.C_bs.tolist()
        return d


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
    reported_sigma_scale : float
        The σ the receiver reports (the file's ``sigma_*`` columns) are this factor times the
        true error σ above, > 0 (default 1; 0.5: an optimistic receiver whose errors are 2× its
        σ, undone by a filter's ``gnss_sigma_scale = 2``).
    outlier_windows : tuple of (t0, t1)
        Closed windows [t0, t1], s, in which every fix gets an extra horizontal error of
        ``outlier_m`` in a random direction (uniform azimuth, drawn per fix).
    outlier_m : float
        Magnitude of that extra error, m (>= 0).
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
    reported_sigma_scale: float = 1.0
    outlier_windows: tuple[tuple[float, float], ...] = field(default=())
    outlier_m: float = 0.0

    def __post_init__(self) -> None:
        check_bool("enabled", self.enabled)
        check_bool("velocity", self.velocity)
        object.__setattr__(self, "rate_hz", check_number("rate_hz", self.rate_hz, positive=True))
        for name in ("sigma_horizontal", "sigma_vertical", "sigma_velocity", "correlation_time"):
            object.__setattr__(self, name,
                               check_number(name, getattr(self, name), nonnegative=True))
        object.__setattr__(self, "lever_arm_b", _vector("lever_arm_b", self.lever_arm_b, 3))
        object.__setattr__(self, "outages", _outages(self.outages))
        object.__setattr__(self, "reported_sigma_scale",
                           check_number("reported_sigma_scale", self.reported_sigma_scale,
                                        positive=True))
        object.__setattr__(self, "outlier_windows",
                           _outages(self.outlier_windows, "outlier_windows"))
        object.__setattr__(self, "outlier_m",
                           check_number("outlier_m", self.outlier_m, nonnegative=True))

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
        d["outlier_windows"] = [list(w) for w in self.outlier_windows]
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
