"""Data tables behind :mod:`imunoise.specs.units`: unit spellings, kinds, lexing tables (private).

Everything here is plain data read by the parser in :mod:`imunoise.specs.units`, which re-exports
the public names (:data:`KINDS`, :data:`UNIT_SPELLINGS`, :data:`UREG`, :class:`KindInfo`):

* :data:`_DEFINITIONS`, the one source of the unit factors, in pint's definition syntax
  (``name = <factor> * <units> = alias``, prefixes ``milli- = 1e-3 = m-``).
  :mod:`imunoise.specs.units` derives its own unit table from these lines and evaluates unit
  expressions with it, without pint; :data:`UREG`, a pint registry holding the same lines, is
  built (and pint imported) only when it is first accessed (a module ``__getattr__``);
* :data:`_BASE_TABLE` and what is derived from it: the accepted unit words and their prefixes;
* :data:`_KIND_TABLE` → :data:`KINDS`: dimension, SI unit, display units and text of each kind;
* the character maps, regular expressions and qualifier words of the lexer.
"""

from __future__ import annotations

import math
import re
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING

from imunoise.constants import DEG, HOUR, MINUTE, STANDARD_GRAVITY

# ------------------------------------------------------------------------------- registry

# The units, in pint's definition syntax: "name = <number> [* or / <unit> [** <int>]]... = alias",
# "prefix- = <number> = symbol-", a base unit "name = [dimension]". The one source of every
# factor: imunoise.specs.units builds its evaluator's table from these lines, UREG is pint's.
_DEFINITIONS = (
    "second = [time] = s = sec", "meter = [length] = m = metre", "radian = [angle] = rad",
    "nano- = 1e-9 = n-", "micro- = 1e-6 = u-", "milli- = 1e-3 = m-", "centi- = 1e-2 = c-",
    "kilo- = 1e3 = k-", "mega- = 1e6 = M-",
    f"minute = {MINUTE!r} * second = min", f"hour = {HOUR!r} * second = h = hr",
    "day = 24 * hour", "hertz = 1 / second = Hz", f"degree = {DEG!r} * radian = deg",
    "arcminute = degree / 60 = arcmin", "arcsecond = arcminute / 60 = arcsec",
    f"revolution = {2.0 * math.pi!r} * radian = rev", "foot = 0.3048 * meter = ft",
    f"standard_gravity = {STANDARD_GRAVITY!r} * meter / second ** 2 = g = g_n = gee",
    "gal = 0.01 * meter / second ** 2 = Gal", "dps = degree / second", "dph = degree / hour",
    "rpm = revolution / minute", "fps = foot / second", "ppm = 1e-6", "ppb = 1e-9",
    "percent = 0.01", "permille = 1e-3",
)


if TYPE_CHECKING:
    import pint

    #: The pint registry of :data:`_DEFINITIONS`: SI base units plus ``[angle]`` (radian) as a
    #: base dimension; ``g`` is standard gravity (the registry has no gram). Built on first
    #: access by :func:`__getattr__` (importing pint then); the package itself never uses it.
    UREG: pint.UnitRegistry

_REGISTRY_LOCK = threading.Lock()


def _build_registry() -> pint.UnitRegistry:
    """A new empty pint registry holding exactly the units of :data:`_DEFINITIONS`.

    Returns
    -------
    pint.UnitRegistry
        The registry; pint is imported here, and only here.
    """
    import pint

    reg: pint.UnitRegistry = pint.UnitRegistry(None)
    for line in _DEFINITIONS:
        reg.define(line)
    return reg


if not TYPE_CHECKING:  # hidden from type checkers, for which UREG is declared above: a
    # module __getattr__ would make any misspelt attribute of this module valid to them

    def __getattr__(name: str) -> pint.UnitRegistry:
        """Build :data:`UREG` on first access (PEP 562): importing this module needs no pint.

        Parameters
        ----------
        name : str
            The attribute looked up: ``"UREG"``; any other name raises.

        Returns
        -------
        pint.UnitRegistry
            The module's registry, built once and then kept as the module attribute ``UREG``.

        Raises
        ------
        AttributeError
            For any other name.
        """
        if name != "UREG":
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
        with _REGISTRY_LOCK:
            reg: pint.UnitRegistry | None = globals().get("UREG")
            if reg is None:
                reg = _build_registry()
                globals()["UREG"] = reg
        return reg


# pint unit, metric prefixes it takes (n u m c k M), accepted spellings. The text is normalised
# first: micro sign and Greek mu → "u"; "º", "˚" → "°"; "·", "×" → "*".
_BASE_TABLE = (
    ("degree", "um", "° deg degs degree degrees"), ("radian", "num", "rad radian radians"),
    ("arcsecond", "", "arcsec asec"), ("arcminute", "", "arcmin"),
    ("revolution", "", "rev revolution revolutions"),
    ("second", "num", "s sec secs second seconds"), ("minute", "", "min mins minute minutes"),
    ("hour", "", "h hr hrs hour hours"), ("day", "", "day days"), ("hertz", "mkM", "Hz hertz"),
    ("meter", "numck", "m meter meters metre metres"), ("foot", "", "ft foot feet"),
    ("fps", "", "fps"),
    ("standard_gravity", "num", "g G gee g0 g_0 gn g_n"), ("gal", "um", "Gal gal"),
    ("dps", "um", "dps"), ("dph", "m", "dph"), ("rpm", "", "rpm"), ("ppm", "", "ppm"),
    ("ppb", "", "ppb"), ("percent", "", "% percent pct"), ("permille", "", "‰ permille"),
)
_PREFIX_NAMES = {"n": "nano", "u": "micro", "m": "milli", "c": "centi", "k": "kilo", "M": "mega"}
_BASE: dict[str, tuple[str, str]] = {
    alias: (name, prefixes) for name, prefixes, aliases in _BASE_TABLE for alias in aliases.split()
}
_CASELESS = {a.lower(): a for a in _BASE if len(a) >= 2}  # "Hr", "SEC", "DEG", "HZ" ...
_PREFIXES = tuple((w, s) for s, w in _PREFIX_NAMES.items()) + tuple(
    (s, s) for s in _PREFIX_NAMES)  # ("micro", "u") ... then ("u", "u") ...
_SQRT_WORDS = ("sqrt", "root", "rt")
_UNSUPPORTED = {
    **dict.fromkeys(("°c", "°f", "℃", "℉", "degc", "degf", "k"),
                    "a temperature (a temperature coefficient has no kind here)"),
    **dict.fromkeys(("lsb", "lsbs", "bit", "bits", "count", "counts", "digit", "digits"),
                    "a raw output count; divide by the sensitivity first"),
    **dict.fromkeys(("v", "mv", "uv", "vrms", "mvrms"),
                    "an electrical unit; divide by the sensitivity first"),
}

#: Accepted unit spellings per pint unit name (multi-letter ones in any letter case too), with
#: the prefixed forms (µ may be written µ, μ or u; word prefixes milli-, micro- ... also work).
UNIT_SPELLINGS: Mapping[str, tuple[str, ...]] = MappingProxyType({
    name: tuple(aliases.split()) + tuple((p if p != "u" else "µ") + a for p in prefixes
                                         for a in aliases.split() if (len(a) <= 3 and a.isalpha())
                                         or a == "°")
    for name, prefixes, aliases in _BASE_TABLE
})

# --------------------------------------------------------------------------------- kinds

_Dims = tuple[float, float, float]  # exponents of angle, length, time


@dataclass(frozen=True)
class KindInfo:
    """What a kind of datasheet figure is, and how it is spelled.

    Attributes
    ----------
    name : str
        The key in :data:`KINDS`, e.g. ``"arw"``.
    si_unit : str
        SI unit of :attr:`Quantity.value_si`, e.g. ``"rad/s/√Hz"``.
    description : str
        ``"title: details"``, citing IEEE Std 952-1997 Annex C where it applies.
    spellings : tuple of str
        Typical datasheet spellings of the unit (all accepted by :func:`parse`).
    display_units : tuple of str
        The labels :func:`alternatives` converts to, the usual one first.
    example : str
        A typical printed value, e.g. ``"0.15 °/√h"``.
    """

    name: str
    si_unit: str
    description: str
    spellings: tuple[str, ...]
    display_units: tuple[str, ...]
    example: str


# name, (angle, length, time) exponents, SI unit, example, display units, more spellings, text
_KIND_TABLE: tuple[tuple[str, _Dims, str, str, str, str, str], ...] = (
    ("arw", (1, 0, -0.5), "rad/s/√Hz", "0.15 °/√h", "°/√h °/s/√Hz °/h/√Hz mdps/√Hz rad/s/√Hz",
     "°/√hr deg/sqrt(h) deg/rt-hr deg/hr^0.5 rad/√s", "angle random walk: white rate noise "
     "density N (IEEE Std 952-1997 C.1); ARW[°/√h] = 60·N[°/s/√Hz]; rad/s/√Hz = rad/√s"),
    ("vrw", (0, 1, -1.5), "m/s²/√Hz", "60 µg/√Hz", "m/s/√h m/s²/√Hz µg/√Hz mg/√Hz",
     "m/s/√hr ug/sqrt(Hz) m/s^2/sqrt(Hz) ft/s/√h", "velocity random walk: white acceleration "
     "noise density (IEEE Std 952-1997 C.1); VRW[m/s/√h] = 60·N[m/s²/√Hz]"),
    ("gyro_bias_instability", (1, 0, -1), "rad/s", "8 °/h", "°/h °/s rad/s", "°/hr deg/hr dph",
     "gyro bias instability: in-run bias stability B, the Allan flicker floor 0.664·B "
     "(IEEE Std 952-1997 C.1)"),
    ("accel_bias_instability", (0, 1, -2), "m/s²", "13 µg", "µg mg m/s²", "ug mGal mg·s/h",
     "accel bias instability: in-run bias stability B, the Allan flicker floor 0.664·B "
     "(IEEE Std 952-1997 C.1)"),
    ("rrw", (1, 0, -1.5), "rad/s²/√Hz", "0.02 °/h/√h", "°/h/√h °/s/√s rad/s²/√Hz",
     "°/h/√hr °/s²/√Hz °/h²/√Hz", "rate random walk: K of the random-walk gyro bias "
     "(IEEE Std 952-1997 C.1); rad/s²/√Hz = rad/s/√s"),
    ("accel_random_walk", (0, 1, -2.5), "m/s³/√Hz", "3 µg/√h", "µg/√h µg/√s m/s²/√h m/s³/√Hz",
     "m/s/h/√h", "acceleration random walk: K of the random-walk accelerometer bias "
     "(IEEE Std 952-1997 C.1)"),
    ("gyro_turn_on_bias", (1, 0, -1), "rad/s", "0.2 °/s", "°/h °/s mdps rad/s", "dps",
     "gyro turn-on bias: run-to-run bias σ, the initial bias covariance"),
    ("accel_turn_on_bias", (0, 1, -2), "m/s²", "3 mg", "mg µg m/s²", "mGal",
     "accel turn-on bias: run-to-run bias σ, the initial bias covariance"),
    ("gyro_quantization", (1, 0, 0), "rad", "0.1 µrad", "° arcsec µrad rad", "deg",
     "gyro quantization: angle quantization Q (Allan slope −1)"),
    ("accel_quantization", (0, 1, -1), "m/s", "0.01 m/s", "m/s mm/s", "m/sec",
     "accel quantization: velocity quantization Q (Allan slope −1)"),
    ("gyro_rate_ramp", (1, 0, -2), "rad/s²", "1 °/h²", "°/h² °/s² rad/s²", "°/h/h",
     "gyro rate ramp: R (Allan slope +1)"),
    ("accel_rate_ramp", (0, 1, -3), "m/s³", "10 µg/h", "µg/h µg/s m/s³", "mg/h",
     "accel rate ramp: acceleration ramp R (Allan slope +1)"),
    ("scale_factor", (0, 0, 0), "1", "300 ppm", " ppm %", "ppb",
     "scale factor: scale-factor error or nonlinearity (dimensionless)"),
    ("correlation_time", (0, 0, 1), "s", "100 s", "s min h", "sec hr",
     "correlation time: τ_c = 1/β of a first-order Gauss-Markov process ẋ = −βx + w"),
    ("gyro_noise", (1, 0, -1), "rad/s", "0.1 °/s rms", "°/s mdps rad/s", "dps",
     "gyro noise: rms output rate noise over the sensor bandwidth (√(∫ one-sided PSD df))"),
    ("accel_noise", (0, 1, -2), "m/s²", "1.5 mg rms", "mg µg m/s²", "ug",
     "accel noise: rms output noise over the sensor bandwidth (√(∫ one-sided PSD df))"),
    ("bandwidth", (0, 0, -1), "Hz", "100 Hz", "Hz", "kHz",
     "bandwidth: sensor bandwidth or sampling rate"),
    ("gyro_range", (1, 0, -1), "rad/s", "±2000 °/s", "°/s rad/s", "dps rpm",
     "gyro range: measurement range (full scale)"),
    ("accel_range", (0, 1, -2), "m/s²", "±16 g", "g m/s²", "G",
     "accel range: measurement range (full scale)"),
)
#: Every kind :func:`parse` accepts, in a stable order.
KINDS: Mapping[str, KindInfo] = MappingProxyType({
    n: KindInfo(n, si, text, tuple(disp.split()) + tuple(more.split()), tuple(disp.split(" ")),
                ex) for n, _, si, ex, disp, more, text in _KIND_TABLE})
_KIND_DIMS: dict[str, _Dims] = {row[0]: row[1] for row in _KIND_TABLE}
_DIM_NOUNS: dict[_Dims, str] = {
    (1, 0, 0): "an angle", (1, 0, -1): "an angular rate", (1, 0, -2): "an angular acceleration",
    (1, 0, -0.5): "an angle per √time", (1, 0, -1.5): "an angular rate per √time",
    (0, 1, -2): "an acceleration", (0, 1, -1): "a velocity", (0, 1, 0): "a length",
    (0, 1, -1.5): "a velocity per √time (= acceleration per √Hz)",
    (0, 1, -2.5): "an acceleration per √time", (0, 1, -3): "a jerk (acceleration ramp)",
    (0, 0, 0): "a plain number", (0, 0, 1): "a time", (0, 0, -1): "a frequency",
}


def _dims_text(dims: _Dims) -> str:
    """``(1, 0, -0.5)`` → ``"rad·s^-0.5"``."""
    return "·".join(sym + ("" if e == 1 else f"^{e:g}")
                    for sym, e in zip(("rad", "m", "s"), dims, strict=True) if e) or "1"


# ------------------------------------------------------------------------------- lexing

_CHAR_MAP = str.maketrans({  # one character to one character: positions are kept
    "º": "°", "˚": "°", "\u00b5": "u", "\u03bc": "u", "·": "*", "⋅": "*", "∙": "*", "×": "*",
    "•": "*", "∕": "/", "⁄": "/", "÷": "/", "−": "-", "–": "-", "‐": "-", "‑": "-",
    "\u00a0": " ", "\u2002": " ", "\u2003": " ", "\u2007": " ", "\u2009": " ", "\u202f": " ",
    "\t": " ", "％": "%", "₀": "0", "ₙ": "n", "（": "(", "）": ")", "［": "[", "］": "]",
})
_SUPERSCRIPTS = {"⁰": "0", "¹": "1", "²": "2", "³": "3", "⁴": "4", "⁵": "5", "⁶": "6",
                 "⁷": "7", "⁸": "8", "⁹": "9", "⁻": "-", "⁺": "+", "ᐟ": "/", "½": "1/2"}
_LEADING = re.compile(r"\s*(\+/-|\+-|±|<=|>=|≤|≥|<|>|~|≈|(?i:typ|typical|max|nom)\.?(?=\s))")
_LEADING_NAMES = {"+/-": "±", "+-": "±", "<=": "≤", ">=": "≥", "~": "≈", "typical": "typ"}
_NUMBER = re.compile(
    r"\s*(?P<sign>[+-]?)(?P<num>(?:[1-9]\d{0,2}(?:,\d{3})+(?![\d,])(?:\.\d*)?|\d+(?:\.\d*)?"
    r"|\.\d+)(?:[eE][+-]?\d+)?)"
    r"(?:\s*[*x]\s*10\s*(?:(?:\^|\*\*)\s*\(?\s*(?P<pow>[+-]?\d+)\s*\)?"
    r"|(?P<suppow>[⁻⁺]?[⁰¹²³⁴⁵⁶⁷⁸⁹]+)))?")
_UNIT_NUMBER = re.compile(r"\d+(?:\.\d*)?|\.\d+")
_SIMPLE = re.compile(r"([+-]?)(\d+(?:\.\d*)?|\.\d+)(?:/(\d+))?")
_SYMBOLS = {"*": "op", "/": "op", "^": "op", "(": "lp", "[": "lp", ")": "rp", "]": "rp",
            "√": "sqrt", "-": "minus", ".": "period", ",": "comma"}
_QUALIFIERS = {"rms": "rms", "typ": "typ", "typical": "typ", "max": "max", "maximum": "max",
               "nom": "nom", "nominal": "nom", "approx": "≈", "pk-pk": "p-p", "p-p": "p-p",
               "peak-to-peak": "p-p", "ptp": "p-p", "σ": "σ", "sigma": "σ", "sig": "σ"}

