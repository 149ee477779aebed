"""Channel units of :mod:`imunoise.recording`: :func:`parse_unit` over the datasheet unit table.

A gyro or accel channel unit is read with the one unit table of the package, the datasheet
parser's (:func:`imunoise.specs.units.read_unit`), and checked by *dimension*: any angular rate
(``rad/s``, ``deg/s``, ``°/s``, ``dps``, ``mdps``, ``mrad/s``, ``µrad/s``, ``deg/h``, ``dph``,
``rad/h``, ``rpm`` ...) fits a gyro channel, any acceleration (``m/s^2``, ``m/s²``, ``m/s2``,
``g``, ``mg``, ``µg``, ``ug``, ``Gal``, ``mGal`` ...) an accel channel; ``g`` is standard gravity,
9.80665 m/s², never grams. A few compact spellings the loader has always read and the datasheet
grammar reads otherwise or not at all (:data:`LEGACY_SPELLINGS`: ``ms^-2`` is m·s⁻² here, not
per square millisecond; ``mps2``, ``degps``, ``radps``, any letter case of the old spellings) are
mapped to a table spelling first. Time columns keep their own short list, :data:`TIME_UNITS`
(s, ms, us, ns: the loader keeps integer timestamps exact in those ticks).

:mod:`imunoise.recording` re-exports the public names (:data:`KINDS`, :data:`SI_UNITS`,
:data:`GYRO_UNITS`, :data:`ACCEL_UNITS`, :data:`TIME_UNITS`, :func:`parse_unit`).
"""

from __future__ import annotations

import math
import re
from types import MappingProxyType

from imunoise.errors import InputError, RecordingError
from imunoise.specs.units import UnitError, UnitReading, read_unit

__all__ = ["ACCEL_UNITS", "DIMS", "GYRO_UNITS", "KINDS", "LEGACY_SPELLINGS", "SI_UNITS",
           "TIME_UNITS", "agree", "channel_factor", "norm_unit", "parse_unit", "same_unit",
           "supported", "unit_family"]

#: Channel kinds.
KINDS: tuple[str, ...] = ("gyro", "accel", "other")
#: SI unit string of each physical kind.
SI_UNITS: dict[str, str] = {"gyro": "rad/s", "accel": "m/s^2"}
#: (angle, length, time) exponents a unit of each kind must have.
DIMS: dict[str, tuple[float, float, float]] = {
    "gyro": (1.0, 0.0, -1.0), "accel": (0.0, 1.0, -2.0), "time": (0.0, 0.0, 1.0)}
#: Time units (normalised spelling -> factor to s); SI prefixes.
TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
#: Spellings the loader read before it used the datasheet table (in :func:`norm_unit` form) ->
#: the table spelling they mean. Checked first, so their meaning never changes.
LEGACY_SPELLINGS: MappingProxyType[str, str] = MappingProxyType({
    **{u: u for u in ("rad/s", "deg/s", "dps", "mdps", "mdeg/s", "deg/h", "dph", "rad/h",
                      "m/s^2", "m/s2", "m/s/s", "g", "mg", "ug")},
    "ms^-2": "m*s^-2", "mps2": "m/s^2",
})


def norm_unit(unit: str) -> str:
    """A unit string in the loader's old normal spelling (``"°/sec"`` -> ``"deg/s"``)."""
    u = unit.strip().replace("µ", "u").replace("μ", "u").replace("°", "deg").replace("²", "^2")
    u = u.lower().replace(" ", "").replace("**", "^").replace("·", "*")
    u = re.sub(r"degrees?", "deg", u)
    u = re.sub(r"(?<=/)(sec|second)$", "s", u)
    u = re.sub(r"(?<=/)(hr|hour)$", "h", u)
    u = {"micro-g": "ug", "microg": "ug", "milli-g": "mg", "m*s^-2": "ms^-2", "ms-2": "ms^-2",
         "degps": "deg/s", "degph": "deg/h", "radps": "rad/s", "sec": "s", "usec": "us",
         "msec": "ms", "nsec": "ns"}.get(u, u)
    return u


def _table(unit: str) -> UnitReading:
    """Factor to SI, dimension and description of a channel unit; raises UnitError."""
    legacy = LEGACY_SPELLINGS.get(norm_unit(unit)) if len(unit) <= 100 else None
    return read_unit(legacy if legacy is not None else unit)


def supported(kind: str) -> str:
    """The units of a kind, for messages."""
    return {"gyro": "any angular rate, e.g. rad/s, deg/s (°/s, dps), mdps, mrad/s, µrad/s, "
                    "deg/h (°/h, dph), rad/h, rpm",
            "accel": "any acceleration, e.g. m/s^2 (m/s², m/s2), g, mg, µg (ug), Gal, mGal "
                     "(g is standard gravity, 9.80665 m/s²)",
            "time": "s, ms, us (µs), ns"}[kind]


def unit_family(unit: str) -> str | None:
    """``"gyro"``, ``"accel"`` or ``"time"`` when ``unit`` has that dimension, else None."""
    if norm_unit(unit) in TIME_UNITS:
        return "time"
    try:
        dims = _table(unit).dims
    except UnitError:
        return None
    return next((k for k, d in DIMS.items() if d == dims), None)


def channel_factor(unit: str, kind: str) -> float:
    """Factor to SI of a ``"gyro"``, ``"accel"`` or ``"time"`` unit (see :func:`parse_unit`)."""
    return parse_unit(unit, kind)[1]


def same_unit(a: str, b: str, kind: str) -> bool:
    """Whether two spellings of a unit of ``kind`` mean the same (equal factors to SI).

    For ``"other"`` (and for text the table cannot read) the stripped spellings must be equal.
    """
    if kind in DIMS:
        try:
            fa, fb = channel_factor(a, kind), channel_factor(b, kind)
        except InputError:
            return a.strip() == b.strip()
        return math.isclose(fa, fb, rel_tol=1e-12, abs_tol=0.0)
    return a.strip() == b.strip()


def parse_unit(unit: str, kind: str) -> tuple[str, float]:
    """The SI unit and the factor to it for a unit string of a channel kind.

    Parameters
    ----------
    unit : str
        Unit as written (``"deg/s"``, ``"°/h"``, ``"mrad/s"``, ``"m/s²"``, ``"mg"``, ``"µg"``,
        ``"mGal"``, ``"ns"`` ...).
    kind : {"gyro", "accel", "other", "time"}
        ``"gyro"`` takes any angular rate, ``"accel"`` any acceleration (by dimension, from the
        datasheet unit table); ``"time"`` takes s, ms, us, ns; ``"other"`` accepts any unit and
        keeps it (factor 1).

    Returns
    -------
    si_unit : str
        ``"rad/s"``, ``"m/s^2"``, ``"s"``, or ``unit`` itself for ``"other"``.
    factor : float
        Multiply values in ``unit`` by this to get ``si_unit``.

    Raises
    ------
    InputError
        Unknown unit (the message says why and lists examples of the kind) or a unit of another
        dimension (the message says what it measures and which channel kinds it would fit).
    """
    if kind == "other":
        return (unit.strip() or "1"), 1.0
    if kind not in DIMS:
        raise InputError(f"unknown kind {kind!r}; use one of {(*KINDS, 'time')}")
    if kind == "time" and norm_unit(unit) in TIME_UNITS:
        return "s", TIME_UNITS[norm_unit(unit)]
    try:
        reading = _table(unit)
        factor, dims, what = reading.factor, reading.dims, reading.what
    except UnitError as exc:
        why = str(exc).split(": ", 1)[1] if str(exc).startswith("cannot read") else str(exc)
        why = "" if kind == "time" else f" ({why})"
        raise InputError(f"unknown {kind} unit {unit!r}{why}; supported: "
                         f"{supported(kind)}") from None
    if dims == DIMS[kind] and kind != "time":
        return SI_UNITS[kind], factor
    if dims == DIMS[kind]:
        raise InputError(f"time unit {unit!r} is not supported for a time column: only s, "
                         "ms, us (µs), ns (integer timestamps are kept exact in those ticks)")
    fits = [f"{'an' if k == 'accel' else 'a'} {k} {'column' if k == 'time' else 'channel'}"
            for k, d in DIMS.items() if d == dims]
    where = (f"it would fit {' or '.join(fits)}" if fits else
             "it fits no channel kind (a gyro channel takes an angular rate, an accel channel "
             "an acceleration; an 'other' channel, kinds={name: 'other'}, keeps any unit)")
    target = {"gyro": "a gyro channel", "accel": "an accel channel", "time": "a time column"}
    raise InputError(f"unit {unit!r} is {what}, not valid for {target[kind]}: {where}; "
                     f"supported: {supported(kind)}")


_CLI_OPTION = {"units": "--units", "gyro_unit": "--gyro-unit", "accel_unit": "--accel-unit",
               "time_unit": "--time-unit"}


def agree(label: str, column: str, kind: str, header: str, option: str | None, opt: str,
          source: str = "the file's header") -> None:
    """Raise :class:`RecordingError` unless the unit ``option`` given by the loader option
    ``opt`` (None: not given) means the same as ``header``, the unit the file gives ``column``.

    Same meaning is the same factor to SI (``dps`` = ``deg/s``); for an ``"other"`` channel,
    or a unit the table cannot read, the same spelling. The message names the file, the
    column, both units and the option (with its CLI spelling).
    """
    if option is None or same_unit(header, option, kind):
        return
    if opt == "units":
        given = f"units={{{column!r}: {option!r}}} ({_CLI_OPTION[opt]} {column}={option})"
    else:
        given = f"{opt}={option!r} ({_CLI_OPTION[opt]} {option})"
    try:
        sizes = (f" (factors to SI {parse_unit(option, kind)[1]:.6g} and "
                 f"{parse_unit(header, kind)[1]:.6g})")
    except InputError:
        sizes = ""
    hint = ("; to give channels without a unit in the header theirs, use units=NAME=UNIT "
            "(--units)" if opt in ("gyro_unit", "accel_unit") else "")
    raise RecordingError(
        f"{label}: column {column!r}: the option {given} contradicts the unit {header!r} in "
        f"{source}{sizes}; a unit given by option must agree with the file (drop the option, "
        f"or correct the file if {option!r} is right){hint}")


#: The angular-rate spellings of the loader's former own table -> factor to rad/s (kept for
#: compatibility; the factors come from the datasheet table, and any angular rate works).
GYRO_UNITS: MappingProxyType[str, float] = MappingProxyType({
    u: parse_unit(u, "gyro")[1] for u in ("rad/s", "deg/s", "dps", "mdps", "mdeg/s", "deg/h",
                                          "dph", "rad/h")})
#: The acceleration spellings of the loader's former own table -> factor to m/s² (kept for
#: compatibility; the factors come from the datasheet table, and any acceleration works).
ACCEL_UNITS: MappingProxyType[str, float] = MappingProxyType({
    u: parse_unit(u, "accel")[1] for u in ("m/s^2", "m/s2", "ms^-2", "m/s/s", "mps2", "g", "mg",
                                           "ug")})
