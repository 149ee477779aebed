"""imunoise.specs.units: datasheet strings → SI, checked against hand computations (seed digest
§1.3)."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from imunoise.constants import (
    DEG,
    DEG_PER_HOUR,
    HOUR,
    MICRO_G,
    MILLI_DEG_PER_S,
    MILLI_G,
    MINUTE,
    STANDARD_GRAVITY,
)
from imunoise.errors import ImunoiseError, InputError
from imunoise.specs import units
from imunoise.specs.units import KINDS, UnitError, alternatives, format_value, from_si, parse, to_si

SQRT_H = math.sqrt(HOUR)  # √h = 60 √s; 1/√Hz = √s

# (printed text, kind, SI value computed by hand from the named constants)
TABLE = [
    # angle random walk → rad/s/√Hz (= rad/√s); ARW[°/√h] = 60·N[°/s/√Hz] (eqs. 133-134)
    ("0.15 °/√hr", "arw", 0.15 * DEG / 60),
    ("0.15 deg/sqrt(h)", "arw", 0.15 * DEG / 60),
    ("2 °/√h", "arw", 2 * DEG / 60),
    ("0.3 deg/rt-hr", "arw", 0.3 * DEG / 60),
    ("0.3 deg/hr^0.5", "arw", 0.3 * DEG / 60),
    ("0.3 deg/√(h)", "arw", 0.3 * DEG / 60),
    ("0.3 deg/hr**0.5", "arw", 0.3 * DEG / 60),
    ("0.3 deg/hr^1/2", "arw", 0.3 * DEG / 60),
    ("0.3 deg/hr^(1/2)", "arw", 0.3 * DEG / 60),
    ("0.3 °/h^½", "arw", 0.3 * DEG / 60),
    ("0.3 °·h^-0.5", "arw", 0.3 * DEG / 60),
    ("0.3 DEG/RT-HR", "arw", 0.3 * DEG / 60),
    ("0.3 degrees per root-hour", "arw", 0.3 * DEG / 60),
    ("0.003 °/sec/√Hz rms", "arw", 0.003 * DEG),
    ("0.003 °/s rms/√Hz", "arw", 0.003 * DEG),
    ("0.008 °/sec per √Hz", "arw", 0.008 * DEG),
    ("0.01 º/s/√Hz", "arw", 0.01 * DEG),
    ("0.01 ˚/s/√Hz", "arw", 0.01 * DEG),
    ("0.0035 °/s /√Hz", "arw", 0.0035 * DEG),
    ("0.1 deg/s/rtHz", "arw", 0.1 * DEG),
    ("0.1 °/√s", "arw", 0.1 * DEG),
    ("5 mdps/√Hz", "arw", 5 * MILLI_DEG_PER_S),
    ("3 °/h/√Hz", "arw", 3 * DEG_PER_HOUR),
    ("1.7e-4 rad/s/√Hz", "arw", 1.7e-4),
    ("1.7×10⁻⁴ rad/s/√Hz", "arw", 1.7e-4),
    ("1.7 x 10^-4 rad/√s", "arw", 1.7e-4),
    # velocity random walk → m/s²/√Hz; VRW[m/s/√h] = 60·N[m/s²/√Hz] (eqs. 136-138)
    ("100 µg/√Hz", "vrw", 100 * MICRO_G),
    ("60 μg/√Hz", "vrw", 60 * MICRO_G),
    ("60 ug/sqrt(Hz)", "vrw", 60 * MICRO_G),
    ("0.23 mg/√Hz", "vrw", 0.23 * MILLI_G),
    ("0.037 m/sec/√Hr", "vrw", 0.037 / 60),
    ("0.037 m/s/√h", "vrw", 0.037 / 60),
    ("0.02 m/s^2/sqrt(Hz)", "vrw", 0.02),
    ("0.02 m/s²/√Hz", "vrw", 0.02),
    ("0.02 m/s2/rtHz", "vrw", 0.02),
    ("0.1 ft/s/√h", "vrw", 0.1 * 0.3048 / 60),
    ("0.065 fps/sqrt(hr)", "vrw", 0.065 * 0.3048 / 60),
    ("0.8 (mm/s²)/√Hz", "vrw", 0.8e-3),
    ("25 µGal/√Hz", "vrw", 25e-8),
    # bias instability, turn-on bias, noise, range
    ("8 °/hr", "gyro_bias_instability", 8 * DEG / HOUR),
    ("8 deg/h", "gyro_bias_instability", 8 * DEG_PER_HOUR),
    ("0.5 dph", "gyro_bias_instability", 0.5 * DEG_PER_HOUR),
    ("< 10 °/h (typ.)", "gyro_bias_instability", 10 * DEG_PER_HOUR),
    ("13 µg", "accel_bias_instability", 13 * MICRO_G),
    ("0.25 mg", "accel_bias_instability", 0.25 * MILLI_G),
    ("15 mGal", "accel_bias_instability", 15e-5),
    ("0.05 mg·s/h", "accel_bias_instability", 0.05 * MILLI_G / HOUR),
    ("±0.2 °/s (typ, 1σ)", "gyro_turn_on_bias", 0.2 * DEG),
    ("3 mdps", "gyro_turn_on_bias", 3 * MILLI_DEG_PER_S),
    ("±3 mg", "accel_turn_on_bias", 3 * MILLI_G),
    ("0.1 °/s rms", "gyro_noise", 0.1 * DEG),
    ("0.1 °/s rms @ 100 Hz", "gyro_noise", 0.1 * DEG),
    ("0.028 º/s-rms", "gyro_noise", 0.028 * DEG),
    ("8 mg-rms", "accel_noise", 8 * MILLI_G),
    ("1.8 mg(RMS)", "accel_noise", 1.8 * MILLI_G),
    ("1.5 mg rms", "accel_noise", 1.5 * MILLI_G),
    ("2 milli-g", "accel_noise", 2 * MILLI_G),
    ("±2000 °/s", "gyro_range", 2000 * DEG),
    ("2000 dps", "gyro_range", 2000 * DEG),
    ("±2,000°/s", "gyro_range", 2000 * DEG),
    ("60 rpm", "gyro_range", 2 * math.pi),
    ("±16 g", "accel_range", 16 * STANDARD_GRAVITY),
    ("16 G", "accel_range", 16 * STANDARD_GRAVITY),
    ("150 m/s²", "accel_range", 150.0),
    # rate / acceleration random walk
    ("0.02 °/h/√h", "rrw", 0.02 * DEG / HOUR / 60),
    ("0.02 °/h/√hr", "rrw", 0.02 * DEG_PER_HOUR / SQRT_H),
    ("1e-5 °/s/√s", "rrw", 1e-5 * DEG),
    ("1e-5 °/s²/√Hz", "rrw", 1e-5 * DEG),
    ("3 µg/√h", "accel_random_walk", 3 * MICRO_G / 60),
    ("2e-6 m/s³/√Hz", "accel_random_walk", 2e-6),
    # quantization and ramps
    ("0.5 µrad", "gyro_quantization", 0.5e-6),
    ("1 arcsec", "gyro_quantization", DEG / 3600),
    ("2 mm/s", "accel_quantization", 2e-3),
    ("4 °/h²", "gyro_rate_ramp", 4 * DEG / HOUR**2),
    ("10 µg/h", "accel_rate_ramp", 10 * MICRO_G / HOUR),
    # dimensionless, time, frequency
    ("300 ppm", "scale_factor", 3e-4),
    ("0.5 %", "scale_factor", 5e-3),
    ("0.5 percent", "scale_factor", 5e-3),
    ("0.001", "scale_factor", 1e-3),
    ("50 ppb", "scale_factor", 5e-8),
    ("3 permille", "scale_factor", 3e-3),
    ("3 ‰", "scale_factor", 3e-3),
    ("2 pct", "scale_factor", 2e-2),
    ("2 rad/h", "gyro_bias_instability", 2 / 3600),
    ("0.002 Gal", "accel_bias_instability", 2e-5),
    ("0.5 mdph", "gyro_bias_instability", 0.5e-3 * DEG / HOUR),
    ("1000 s", "correlation_time", 1000.0),
    ("10 min", "correlation_time", 10 * MINUTE),
    ("1.5 hr", "correlation_time", 1.5 * HOUR),
    ("200 ms", "correlation_time", 0.2),
    ("100 Hz", "bandwidth", 100.0),
    ("1.2 kHz", "bandwidth", 1200.0),
]


@pytest.mark.parametrize(("text", "kind", "expected"), TABLE)
def test_printed_strings_to_si(text: str, kind: str, expected: float) -> None:
    assert to_si(text, kind) == pytest.approx(expected, rel=1e-12, abs=0.0)


def test_table_is_large_and_covers_every_kind() -> None:
    assert len(TABLE) >= 40
    assert {kind for _, kind, _ in TABLE} == set(KINDS)


def test_key_conversions_of_the_seed_digest() -> None:
    # ARW 1 °/√h = (π/180)/60 rad/s/√Hz, i.e. ARW[°/√h] = 60 · N[°/s/√Hz] (eqs. 133-134)
    assert to_si("1 °/√h", "arw") == pytest.approx((math.pi / 180) / 60, rel=1e-12)
    assert to_si("1 °/s/√Hz", "arw") == pytest.approx(60 * to_si("1 °/√h", "arw"), rel=1e-12)
    # VRW 1 m/s/√h = 1/60 m/s²/√Hz (eqs. 136-138)
    assert to_si("1 m/s/√h", "vrw") == pytest.approx(1 / 60, rel=1e-12)
    assert to_si("1 m/s²/√Hz", "vrw") == pytest.approx(60 * to_si("1 m/s/√h", "vrw"), rel=1e-12)
    # standard gravity, never the notes' 1 mg ≈ 1e-2 m/s², never grams
    assert to_si("1 mg", "accel_bias_instability") == pytest.approx(9.80665e-3, rel=1e-15)
    assert to_si("100 µg/√Hz", "vrw") == pytest.approx(9.80665e-4, rel=1e-12)
    assert to_si("1 g", "accel_range") == pytest.approx(9.80665, rel=1e-15)
    assert to_si("8 °/h", "gyro_bias_instability") == pytest.approx(8 * math.pi / 180 / 3600)
    assert to_si("0.02 °/h/√h", "rrw") == pytest.approx(0.02 * (math.pi / 180) / 3600 / 60)
    assert to_si("15 mGal", "accel_bias_instability") == pytest.approx(1.5e-4, rel=1e-12)
    assert to_si("300 ppm", "scale_factor") == pytest.approx(3e-4, rel=1e-12)


def test_registry_definitions() -> None:
    ureg = units.UREG
    assert ureg.Quantity(1, "mg").to_base_units().magnitude == pytest.approx(MILLI_G)
    assert ureg.Quantity(5, "mdps").to("radian / second").magnitude == pytest.approx(5e-3 * DEG)
    assert ureg.Quantity(1, "mGal").to_base_units().magnitude == pytest.approx(1e-5)
    # the angle is a dimension of its own: °/h and 1/h differ
    assert ureg.Quantity(1, "degree / hour").dimensionality != ureg.Quantity(1, "1 / hour") \
        .dimensionality


# ------------------------------------------------------- every unit of the tables, by hand
# Literal numbers only (not imunoise.constants, which the tables are built from): a factor of
# the tables multiplied by 10 fails one of the tests below. The key sets are derived from the
# tables, so a unit added without a hand value fails too.

_PI = 3.141592653589793
_D = _PI / 180.0  # rad per degree
_G0 = 9.80665  # m/s² per g (standard gravity, exact by definition)
_FT = 0.3048  # m per international foot (exact)

#: pint unit name → (SI factor, (angle, length, time) exponents), computed by hand.
HAND_UNITS: dict[str, tuple[float, tuple[float, float, float]]] = {
    "degree": (_PI / 180.0, (1, 0, 0)),
    "radian": (1.0, (1, 0, 0)),
    "arcsecond": (_PI / 180.0 / 3600.0, (1, 0, 0)),
    "arcminute": (_PI / 180.0 / 60.0, (1, 0, 0)),
    "revolution": (2.0 * _PI, (1, 0, 0)),
    "second": (1.0, (0, 0, 1)),
    "minute": (60.0, (0, 0, 1)),
    "hour": (3600.0, (0, 0, 1)),
    "day": (86400.0, (0, 0, 1)),
    "hertz": (1.0, (0, 0, -1)),
    "meter": (1.0, (0, 1, 0)),
    "foot": (0.3048, (0, 1, 0)),
    "fps": (0.3048, (0, 1, -1)),
    "standard_gravity": (9.80665, (0, 1, -2)),
    "gal": (0.01, (0, 1, -2)),  # 1 Gal = 1 cm/s²
    "dps": (_PI / 180.0, (1, 0, -1)),
    "dph": (_PI / 180.0 / 3600.0, (1, 0, -1)),
    "rpm": (2.0 * _PI / 60.0, (1, 0, -1)),
    "ppm": (1e-6, (0, 0, 0)),
    "ppb": (1e-9, (0, 0, 0)),
    "percent": (1e-2, (0, 0, 0)),
    "permille": (1e-3, (0, 0, 0)),
}
#: Metric prefix symbol → factor.
HAND_PREFIXES = {"n": 1e-9, "u": 1e-6, "m": 1e-3, "c": 1e-2, "k": 1e3, "M": 1e6}


def _defined_names() -> tuple[set[str], set[str]]:
    """Unit names and prefix symbols defined in the registry's definition lines."""
    from imunoise.specs import unit_tables

    names, prefixes = set(), set()
    for line in unit_tables._DEFINITIONS:
        fields = [f.strip() for f in line.split("=")]
        if fields[0].endswith("-"):  # "milli- = 1e-3 = m-"
            prefixes.add(fields[-1].rstrip("-"))
        else:  # "second = [time] = s = sec", "ppb = 1e-9"
            names.add(fields[0])
    return names, prefixes


def _si_factor(pint_expr: str) -> tuple[float, tuple[float, float, float]]:
    q = units.UREG.Quantity(units.UREG.parse_expression(pint_expr))
    dims = q.dimensionality
    return (float(q.to_base_units().magnitude),
            tuple(float(dims.get(f"[{d}]", 0.0)) for d in ("angle", "length", "time")))


def test_every_unit_has_a_hand_value() -> None:
    from imunoise.specs import unit_tables

    defined, prefixes = _defined_names()
    assert set(HAND_UNITS) == defined == {row[0] for row in unit_tables._BASE_TABLE}
    assert set(HAND_PREFIXES) == prefixes == set(unit_tables._PREFIX_NAMES)
    assert set(units.UNIT_SPELLINGS) == set(HAND_UNITS)


@pytest.mark.parametrize("name", sorted(HAND_UNITS))
def test_unit_definition_against_hand_value(name: str) -> None:
    factor, dims = HAND_UNITS[name]
    got, got_dims = _si_factor(name)
    assert got == pytest.approx(factor, rel=1e-14, abs=0.0)  # measured 0 (a few ulps allowed)
    assert got_dims == dims


@pytest.mark.parametrize("name", sorted(HAND_UNITS))
def test_every_spelling_and_prefixed_form_against_hand_value(name: str) -> None:
    """Each accepted spelling ("dph", "mdph", "µg", "‰", "pct" ...) as the parser resolves it."""
    from imunoise.specs import unit_tables

    row = next(r for r in unit_tables._BASE_TABLE if r[0] == name)
    plain, prefixes = row[2].split(), row[1]
    factor, dims = HAND_UNITS[name]
    for spelling in units.UNIT_SPELLINGS[name]:
        if spelling in plain:
            want = factor
        else:  # a metric prefix ("µ" written for micro) on a plain spelling of this row
            p = "u" if spelling[0] == "µ" else spelling[0]
            assert p in prefixes and spelling[1:] in plain, spelling
            want = HAND_PREFIXES[p] * factor
        expr = units._resolve(spelling.replace("µ", "u"))
        assert expr is not None, spelling
        got, got_dims = _si_factor(expr)
        # measured 0 (a few ulps allowed)
        assert got == pytest.approx(want, rel=1e-14, abs=0.0), spelling
        assert got_dims == dims, spelling


#: Every spelling and display unit of every kind → its SI value, by hand ("" = plain number).
HAND_SPELLINGS: dict[str, float] = {
    "": 1.0,
    # angle random walk, rad/s/√Hz = rad/√s; √h = 60 √s
    "°/√h": _D / 60.0, "°/√hr": _D / 60.0, "deg/sqrt(h)": _D / 60.0, "deg/rt-hr": _D / 60.0,
    "deg/hr^0.5": _D / 60.0, "°/s/√Hz": _D, "°/h/√Hz": _D / 3600.0, "mdps/√Hz": 1e-3 * _D,
    "rad/s/√Hz": 1.0, "rad/√s": 1.0,
    # velocity random walk, m/s²/√Hz
    "m/s/√h": 1.0 / 60.0, "m/s/√hr": 1.0 / 60.0, "m/s²/√Hz": 1.0, "m/s^2/sqrt(Hz)": 1.0,
    "µg/√Hz": 1e-6 * _G0, "ug/sqrt(Hz)": 1e-6 * _G0, "mg/√Hz": 1e-3 * _G0,
    "ft/s/√h": _FT / 60.0,
    # angular rates, rad/s
    "°/h": _D / 3600.0, "°/hr": _D / 3600.0, "deg/hr": _D / 3600.0, "dph": _D / 3600.0,
    "°/s": _D, "dps": _D, "mdps": 1e-3 * _D, "rad/s": 1.0, "rpm": 2.0 * _PI / 60.0,
    # accelerations, m/s²
    "g": _G0, "G": _G0, "mg": 1e-3 * _G0, "µg": 1e-6 * _G0, "ug": 1e-6 * _G0,
    "m/s²": 1.0, "mGal": 1e-5, "mg·s/h": 1e-3 * _G0 / 3600.0,
    # rate random walk, rad/s²/√Hz = rad/s/√s
    "°/h/√h": _D / 3600.0 / 60.0, "°/h/√hr": _D / 3600.0 / 60.0, "°/s/√s": _D,
    "rad/s²/√Hz": 1.0, "°/s²/√Hz": _D, "°/h²/√Hz": _D / 3600.0**2,
    # acceleration random walk, m/s³/√Hz
    "µg/√h": 1e-6 * _G0 / 60.0, "µg/√s": 1e-6 * _G0, "m/s²/√h": 1.0 / 60.0, "m/s³/√Hz": 1.0,
    "m/s/h/√h": 1.0 / 3600.0 / 60.0,
    # angles (rad), velocities (m/s), ramps
    "°": _D, "deg": _D, "arcsec": _D / 3600.0, "µrad": 1e-6, "rad": 1.0,
    "m/s": 1.0, "mm/s": 1e-3, "m/sec": 1.0,
    "°/h²": _D / 3600.0**2, "°/h/h": _D / 3600.0**2, "°/s²": _D, "rad/s²": 1.0,
    "µg/h": 1e-6 * _G0 / 3600.0, "µg/s": 1e-6 * _G0, "m/s³": 1.0, "mg/h": 1e-3 * _G0 / 3600.0,
    # dimensionless, time, frequency
    "ppm": 1e-6, "ppb": 1e-9, "%": 1e-2,
    "s": 1.0, "sec": 1.0, "min": 60.0, "h": 3600.0, "hr": 3600.0,
    "Hz": 1.0, "kHz": 1e3,
}


def test_every_kind_spelling_has_a_hand_value() -> None:
    listed = {sp for info in KINDS.values() for sp in (*info.spellings, *info.display_units)}
    assert set(HAND_SPELLINGS) == listed


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_kind_spelling_against_hand_value(kind: str) -> None:
    info = KINDS[kind]
    for sp in dict.fromkeys((*info.spellings, *info.display_units)):
        got = to_si(f"1 {sp}".rstrip(), kind)
        # measured 0 (a few ulps allowed)
        assert got == pytest.approx(HAND_SPELLINGS[sp], rel=1e-14, abs=0.0), (kind, sp)


# ------------------------------------------------------------------- what parse() records


@pytest.mark.parametrize(("text", "kind", "unit_text", "qualifiers", "number"), [
    ("0.003 °/sec/√Hz rms", "arw", "°/sec/√Hz", ("rms",), 0.003),
    ("0.15 °/√h (typ.)", "arw", "°/√h", ("typ",), 0.15),
    ("0.15 °/√h 1σ", "arw", "°/√h", ("1σ",), 0.15),
    ("0.15 °/√h, 1 sigma", "arw", "°/√h", ("1σ",), 0.15),
    ("0.15 °/√h (1-sigma)", "arw", "°/√h", ("1σ",), 0.15),
    ("±0.2 °/s (typ, 1σ)", "gyro_turn_on_bias", "°/s", ("±", "typ", "1σ"), 0.2),
    ("typ. 0.2 °/s", "gyro_turn_on_bias", "°/s", ("typ",), 0.2),
    ("0.003 °/s rms/√Hz", "arw", "°/s/√Hz", ("rms",), 0.003),
    ("0.1 °/s rms @ 100 Hz", "gyro_noise", "°/s", ("rms", "@ 100 Hz"), 0.1),
    ("0.1 °/s (@ 25 °C) max", "gyro_noise", "°/s", ("max", "@ 25 °C"), 0.1),
    ("0.0035 °/s /√Hz", "arw", "°/s /√Hz", (), 0.0035),
    ("60 μg/√Hz", "vrw", "μg/√Hz", (), 60.0),
    ("1.5×10⁻⁴ rad/s/√Hz", "arw", "rad/s/√Hz", (), 1.5e-4),
    ("0.3 °/√h 3σ p-p", "arw", "°/√h", ("3σ", "p-p"), 0.3),
    ("0.028 º/s-rms", "gyro_noise", "º/s", ("rms",), 0.028),
    ("±2,000°/s", "gyro_range", "°/s", ("±",), 2000.0),
    ("0.001", "scale_factor", "", (), 0.001),
])
def test_parse_records_what_was_printed(text: str, kind: str, unit_text: str,
                                        qualifiers: tuple[str, ...], number: float) -> None:
    q = parse(text, kind)
    assert q.text == text
    assert q.unit_text == unit_text
    assert q.qualifiers == qualifiers
    assert q.number == pytest.approx(number, rel=1e-15)
    assert q.kind == kind and q.si_unit == KINDS[kind].si_unit
    assert q.value_si == to_si(text, kind)


def test_printed_unit_is_named_in_errors() -> None:
    with pytest.raises(UnitError, match="'μg' is standard gravity"):
        to_si("60 μg", "gyro_noise")
    with pytest.raises(UnitError, match="unknown unit 'μfoo'"):
        to_si("60 μfoo", "gyro_noise")


def test_qualifiers_are_not_applied() -> None:
    assert to_si("0.3 °/√h 3σ", "arw") == to_si("0.3 °/√h", "arw")


def test_kind_spelling_is_forgiven() -> None:
    assert parse("8 °/h", "Gyro-Bias-Instability").kind == "gyro_bias_instability"


def test_results_are_frozen() -> None:
    q = parse("8 °/h", "gyro_bias_instability")
    with pytest.raises(dataclasses.FrozenInstanceError):
        q.value_si = 0.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        alternatives(1.0, "arw")[0].value = 0.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        KINDS["arw"].si_unit = "x"  # type: ignore[misc]


# ----------------------------------------------------------------------------------- errors


@pytest.mark.parametrize(("text", "kind", "says"), [
    ("8 °/hr", "arw", ["angular rate", "angle per √time", "gyro_bias_instability"]),
    ("0.15 °/√h", "gyro_bias_instability", ["angle per √time", "did you mean arw?"]),
    ("100 µg/√Hz", "accel_bias_instability", ["did you mean vrw?", "bias stability"]),
    ("13 µg", "vrw", ["an acceleration", "accel_bias_instability"]),
    ("0.037 m/s/√h", "arw", ["did you mean vrw?"]),
    ("0.02 °/h/√h", "arw", ["did you mean rrw?"]),
    ("5 mg", "gyro_bias_instability", ["standard gravity", "never grams",
                                       "accel_bias_instability"]),
    ("2 g", "gyro_range", ["standard gravity", "accel_range"]),
    ("0.15 /√h", "arw", ["angle unit", "missing"]),
    ("10 min", "bandwidth", ["a time", "correlation_time"]),
    ("300 ppm", "accel_noise", ["plain number", "scale_factor"]),
    ("1 °/s/g", "gyro_bias_instability", ["no kind has that dimension"]),
])
def test_wrong_dimension_says_what_it_is_and_suggests(text: str, kind: str,
                                                      says: list[str]) -> None:
    with pytest.raises(UnitError) as err:
        to_si(text, kind)
    for piece in says:
        assert piece in str(err.value)
    assert kind in str(err.value)


@pytest.mark.parametrize(("text", "kind", "says"), [
    ("", "arw", "empty"),
    ("   ", "arw", "empty"),
    ("°/√h", "arw", "no number"),
    ("about 0.15 °/√h", "arw", "no number"),
    ("0.15", "arw", "has no unit"),
    ("5 furlong/s", "gyro_noise", "unknown unit 'furlong'"),
    ("3 H", "correlation_time", "did you mean 'h'"),
    ("5 kg", "accel_noise", "unknown unit 'kg'"),
    ("5 °/s", "nonsense", "kinds are: arw, vrw"),
    ("-3 mg", "accel_noise", "negative"),
    ("0,15 °/√h", "arw", "decimal separator"),
    ("2,0001 °/s", "gyro_range", "decimal separator"),
    ("10-15 µg", "accel_bias_instability", "range"),
    ("10 to 15 µg", "accel_bias_instability", "range"),
    ("1e999 °/h", "gyro_noise", "not finite"),
    ("3 °/√h)", "arw", "unbalanced parenthesis"),
    ("3 °/(√h", "arw", "missing after '('"),
    ("3 °/", "arw", "missing after '/'"),
    ("3 °/h^", "arw", "missing after '^'"),
    ("3 °/h^x", "arw", "expected an exponent"),
    ("3 ° $", "arw", "unexpected character '$'"),
    ("1 ppm/°C", "scale_factor", "temperature"),
    ("3 LSB", "gyro_noise", "raw output count"),
    ("1 °/h^1000", "gyro_noise", "no kind"),
])
def test_clear_errors(text: str, kind: str, says: str) -> None:
    with pytest.raises(UnitError) as err:
        parse(text, kind)
    assert says in str(err.value)
    assert isinstance(err.value, InputError) and isinstance(err.value, ImunoiseError)
    assert isinstance(err.value, ValueError)
    assert err.value.__cause__ is None  # never a chained pint traceback


def test_non_string_input() -> None:
    with pytest.raises(UnitError):
        parse(0.15, "arw")  # type: ignore[arg-type]
    with pytest.raises(UnitError, match="unknown kind"):
        parse("0.15 °/√h", 3)  # type: ignore[arg-type]


# ----------------------------------------------------------- kinds, spellings, alternatives


def test_kinds_table() -> None:
    for name, info in KINDS.items():
        assert info.name == name and info.si_unit and ": " in info.description
        for spelling in info.spellings + info.display_units:
            assert to_si(f"2 {spelling}", name) > 0.0, (name, spelling)
        assert to_si(info.example, name) > 0.0


def test_every_listed_unit_spelling_is_known() -> None:
    for spellings in units.UNIT_SPELLINGS.values():
        for spelling in spellings:
            try:
                parse(f"1 {spelling}", "arw")
            except UnitError as exc:
                assert "unknown unit" not in str(exc), spelling


def test_alternatives_of_an_arw() -> None:
    spell = {s.unit: s.value for s in alternatives(to_si("0.15 °/√h", "arw"), "arw")}
    assert set(spell) == {"°/√h", "°/s/√Hz", "°/h/√Hz", "mdps/√Hz", "rad/s/√Hz"}
    assert spell["°/√h"] == pytest.approx(0.15, rel=1e-12)
    assert spell["°/s/√Hz"] == pytest.approx(0.15 / 60, rel=1e-12)  # eq. 134
    assert spell["°/h/√Hz"] == pytest.approx(0.15 * 60, rel=1e-12)
    assert spell["mdps/√Hz"] == pytest.approx(2.5, rel=1e-12)


def test_alternatives_of_a_vrw_and_a_bias() -> None:
    spell = {s.unit: s.value for s in alternatives(to_si("0.06 m/s/√h", "vrw"), "vrw")}
    assert spell["m/s²/√Hz"] == pytest.approx(1e-3, rel=1e-12)
    assert spell["µg/√Hz"] == pytest.approx(1e-3 / MICRO_G, rel=1e-12)
    spell = {s.unit: s.value for s in alternatives(8 * DEG_PER_HOUR, "gyro_bias_instability")}
    assert spell["°/h"] == pytest.approx(8.0, rel=1e-12)
    assert spell["°/s"] == pytest.approx(8.0 / 3600, rel=1e-12)


@pytest.mark.parametrize("kind", list(KINDS))
def test_round_trip_through_alternatives(kind: str) -> None:
    value = to_si(KINDS[kind].example, kind)
    for sp in alternatives(value, kind):
        assert to_si(f"{sp.value!r} {sp.unit}", kind) == pytest.approx(value, rel=1e-12)
        assert from_si(value, kind, sp.unit) == sp.value


def test_format_value_and_from_si() -> None:
    value = to_si("0.15 deg/sqrt(hr)", "arw")
    assert format_value(value, "arw", "°/s/√Hz") == "0.0025 °/s/√Hz"
    assert format_value(value, "arw", "deg/rt-hr", digits=3) == "0.15 deg/rt-hr"
    assert format_value(3e-4, "scale_factor", "") == "0.0003"
    assert from_si(9.80665e-3, "accel_noise", "mg") == pytest.approx(1.0, rel=1e-15)
    with pytest.raises(UnitError, match="angular rate"):
        from_si(value, "arw", "°/h")
    with pytest.raises(UnitError, match="finite"):
        from_si(math.nan, "arw", "°/√h")


def test_describe_is_the_finished_text() -> None:
    text = units.describe("0.15 deg/sqrt(hr)", "arw")
    lines = text.splitlines()
    assert lines[0] == "0.15 deg/sqrt(hr)  read as arw (angle random walk)"
    assert lines[1] == "  SI: 4.36332313e-05 rad/s/√Hz"
    assert "  = 0.15 °/√h" in lines and "  = 0.0025 °/s/√Hz" in lines
    assert "  = 2.5 mdps/√Hz" in lines and lines[-1].startswith("  note: ")
    assert not text.endswith("\n")
    assert "qualifiers (recorded, not applied): rms" in units.describe("0.1 °/s rms",
                                                                          "gyro_noise")


# ----------------------------------------------------------------------------- properties

_PAIRS = [(kind, label) for kind, info in KINDS.items() for label in info.display_units]


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=1e-60, max_value=1e60, allow_nan=False, allow_infinity=False))
def test_every_alternative_spelling_reads_back(value: float) -> None:
    for kind in KINDS:
        for sp in alternatives(value, kind):
            assert to_si(f"{sp.value!r} {sp.unit}", kind) == pytest.approx(value, rel=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=1e-60, max_value=1e60), st.sampled_from(_PAIRS))
def test_printed_value_in_any_display_unit_converts_linearly(value: float,
                                                             pair: tuple[str, str]) -> None:
    kind, label = pair
    assert to_si(f"{value!r} {label}", kind) == pytest.approx(
        value * to_si(f"1 {label}", kind), rel=1e-12)
