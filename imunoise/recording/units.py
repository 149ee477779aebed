"""Unit tables of :mod:`imunoise.recording` and :func:`parse_unit` (private).

Channel kinds, the SI unit of each physical kind, the accepted gyro / accel / time unit spellings
with their factors to SI, and the parser that maps a unit string of a kind to ``(si_unit,
factor)``. :mod:`imunoise.recording` re-exports the public names (:data:`KINDS`,
:data:`SI_UNITS`, :data:`GYRO_UNITS`, :data:`ACCEL_UNITS`, :data:`TIME_UNITS`,
:func:`parse_unit`).
"""

from __future__ import annotations

import re

from imunoise.constants import (
    DEG_PER_HOUR,
    DEG_PER_S,
    HOUR,
    MICRO_G,
    MILLI_DEG_PER_S,
    MILLI_G,
    G,
)
from imunoise.errors import InputError

__all__ = ["ACCEL_UNITS", "GYRO_UNITS", "KINDS", "SI_UNITS", "TIME_UNITS", "norm_unit",
           "parse_unit", "supported", "unit_family"]

#: Channel kinds.
KINDS: tuple[str, ...] = ("gyro", "accel", "other")
#: SI unit string of each physical kind.
SI_UNITS: dict[str, str] = {"gyro": "rad/s", "accel": "m/s^2"}
#: Angular-rate units (normalised spelling -> factor to rad/s).
GYRO_UNITS: dict[str, float] = {
    "rad/s": 1.0, "deg/s": DEG_PER_S, "dps": DEG_PER_S, "mdps": MILLI_DEG_PER_S,
    "mdeg/s": MILLI_DEG_PER_S, "deg/h": DEG_PER_HOUR, "dph": DEG_PER_HOUR, "rad/h": 1.0 / HOUR,
}
#: Acceleration units (normalised spelling -> factor to m/s²).
ACCEL_UNITS: dict[str, float] = {
    "m/s^2": 1.0, "m/s2": 1.0, "ms^-2": 1.0, "m/s/s": 1.0, "mps2": 1.0,
    "g": G, "mg": MILLI_G, "ug": MICRO_G,
}
#: Time units (normalised spelling -> factor to s); SI prefixes.
TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


def norm_unit(unit: str) -> str:
    """A unit string in the spelling of the unit tables (``"°/sec"`` -> ``"deg/s"``)."""
    u = unit.strip().replace("µ", "u").replace("μ", "u").replace("°", "deg").replace("²", "^2")
    u = u.lower().replace(" ", "").replace("**", "^").replace("·", "*")
    u = re.sub(r"degrees?", "deg", u)
    u = re.sub(r"(?<=/)(sec|second)$", "s", u)
    u = re.sub(r"(?<=/)(hr|hour)$", "h", u)
    u = {"micro-g": "ug", "microg": "ug", "milli-g": "mg", "m*s^-2": "ms^-2", "ms-2": "ms^-2",
         "degps": "deg/s", "degph": "deg/h", "radps": "rad/s", "sec": "s", "usec": "us",
         "msec": "ms", "nsec": "ns"}.get(u, u)
    return u


def supported(kind: str) -> str:
    """The supported units of a kind, for messages."""
    return {"gyro": "rad/s, deg/s (°/s, dps), mdps, deg/h (°/h, dph), rad/h",
            "accel": "m/s^2 (m/s², m/s2), g, mg, ug (µg, micro-g)",
            "time": "s, ms, us (µs), ns"}[kind]


def unit_family(unit: str) -> str | None:
    """``"gyro"``, ``"accel"`` or ``"time"`` when a table knows ``unit``, else None."""
    u = norm_unit(unit)
    return ("gyro" if u in GYRO_UNITS else "accel" if u in ACCEL_UNITS
            else "time" if u in TIME_UNITS else None)


def parse_unit(unit: str, kind: str) -> tuple[str, float]:
    """The SI unit and the factor to it for a unit string of a channel kind.

    Parameters
    ----------
    unit : str
        Unit as written (``"deg/s"``, ``"°/h"``, ``"m/s²"``, ``"mg"``, ``"µg"``, ``"ns"`` ...).
    kind : {"gyro", "accel", "other", "time"}
        ``"other"`` accepts any unit and keeps it (factor 1).

    Returns
    -------
    si_unit : str
        ``"rad/s"``, ``"m/s^2"``, ``"s"``, or ``unit`` itself for ``"other"``.
    factor : float
        Multiply values in ``unit`` by this to get ``si_unit``.

    Raises
    ------
    InputError
        Unknown unit (the message lists the supported ones) or a unit of another kind.
    """
    if kind == "other":
        return (unit.strip() or "1"), 1.0
    tables = {"gyro": GYRO_UNITS, "accel": ACCEL_UNITS, "time": TIME_UNITS}
    if kind not in tables:
        raise InputError(f"unknown kind {kind!r}; use one of {(*KINDS, 'time')}")
    u = norm_unit(unit)
    if u in tables[kind]:
        return SI_UNITS.get(kind, "s"), tables[kind][u]
    family = unit_family(unit)
    what = {"gyro": "an angular-rate", "accel": "an acceleration", "time": "a time"}
    if family is not None:
        raise InputError(f"unit {unit!r} is {what[family]} unit, not valid for a {kind} channel "
                         f"(supported: {supported(kind)})")
    raise InputError(f"unknown {kind} unit {unit!r}; supported: {supported(kind)}")
