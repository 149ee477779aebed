"""imunoise.specs.units without pint: the unit evaluator cross-checked against pint, bit for bit.

The evaluator (``unit_eval.evaluate`` over ``unit_eval.UNITS``, derived from
``unit_tables._DEFINITIONS``) must give exactly what pint gives over a registry of the same
definitions: the same SI factor to the last bit and the same (angle, length, time) exponents, for
every unit name it knows and for every expression the parser writes for the spellings of the
tables and of the bundled datasheets. pint is only a test-time reference here; importing and using
:mod:`imunoise.specs.units` must not import it.
"""

from __future__ import annotations

import itertools
import subprocess
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pytest

from imunoise.specs import datasheet, unit_eval, unit_tables, units
from imunoise.specs.units import KINDS, UNIT_SPELLINGS, UnitError

DATASHEETS = sorted((Path(__file__).resolve().parents[3] / "datasheets").glob("*.toml"))

# Spellings the parser turns into composite expressions: products, quotients, powers, roots,
# superscripts, numbers inside the unit, prefixes on words, repeated units that cancel.
COMPOSITES = (
    "°/√h", "°/√hr", "deg/sqrt(h)", "deg/rt-hr", "deg/hr^0.5", "deg/√(h)", "deg/hr**0.5",
    "deg/hr^1/2", "deg/hr^(1/2)", "°/h^½", "°·h^-0.5", "DEG/RT-HR", "degrees per root-hour",
    "°/sec/√Hz", "°/s/√Hz", "°/h/√Hz", "mdps/√Hz", "rad/s/√Hz", "rad/√s", "µg/√Hz", "ug/sqrt(Hz)",
    "mg/√Hz", "m/sec/√Hr", "m/s/√h", "m/s²/√Hz", "m/s^2/sqrt(Hz)", "ft/s/√h", "m/s/h/√h",
    "µg/√h", "µg/√s", "m/s²/√h", "m/s³/√Hz", "°/h/√h", "°/h/√hr", "°/s/√s", "°/s²/√Hz",
    "°/h²/√Hz", "rad/s²/√Hz", "mg·s/h", "°/h/h", "µg/h", "µg/s", "m/s³", "mg/h", "m/s2", "m/s/s",
    "m*s^-2", "s^-1", "1/s", "/s", "1/h", "Hz^-1", "√Hz", "1/√Hz", "Hz^-0.5", "s^0.5", "√(s)",
    "(°/s)/√Hz", "(°/s)^2/Hz", "(°/h)²/Hz", "°²/h", "(m/s²)²/Hz", "√(°²/h)", "°/(h·√Hz)",
    "m/s/√(Hz)", "(m/s)/h", "ft/s", "ft/s²", "fps", "fps/s", "rpm", "rpm/s", "rev/min", "rev/s",
    "arcsec", "arcsec/s", "arcmin/√h", "mrad/s", "µrad/s", "nrad", "µrad/√s", "mdeg/s", "mdph",
    "km/h", "cm/s²", "mm/s", "nm", "µm/s", "kHz", "MHz", "mHz", "ms", "µs", "ns", "min", "day",
    "days", "mGal", "µGal", "Gal/√Hz", "ng", "ng/√Hz", "milli-g", "micro-g", "microradians",
    "millidegrees/s", "g_0", "gn", "G", "gee", "ppm", "ppb", "%", "‰", "pct", "permille",
    "ppm/g", "ppm/g²", "%/g", "°/s/g", "°/h/g", "deg/s/√Hz/g", "µg/g", "h/h", "s·Hz", "°·s/s",
    "°/s·h/h", "°/(s*h)*h", "°/s*√h/√h", "(°/s)^(1/3)", "°/h^(2/3)", "s^(-1/2)", "s^-1/2",
    "°/s²", "°/h²", "°/s^1.5", "m/s^2.5", "°/60s", "°/(60 s)", "°/h/60", "100 °/h", "°/s/1000",
    "1/(2 h)", "°/s/100 Hz", "0.5 °/h", "10 µg", "2.5 mg", ".5 °/s",
)


def _expr_of(unit_text: str) -> str:
    """The expression the parser writes for a unit text (as :func:`units.read_unit` reads it)."""
    s = unit_text.translate(unit_tables._CHAR_MAP)
    toks, quals = units._strip_qualifiers(units._lex(s, 0, len(s), unit_text))
    assert not quals, unit_text
    return units._Parser(toks, unit_text).parse()


@pytest.fixture(scope="module")
def reg() -> Any:
    """A pint registry of the same definition lines (the reference)."""
    return unit_tables._build_registry()


def _pint(reg: Any, expr: str) -> tuple[float, tuple[float, float, float]]:
    """What the pint-based ``_evaluate`` computed: pint's SI factor and rounded exponents.

    pint caches root units and conversion factors by unit set (order-blind), so a cached factor
    may come from another order of the same units; the caches are emptied first so that each
    expression is evaluated as in a fresh process.
    """
    reg._cache = type(reg._cache)()
    q = reg.Quantity(reg.parse_expression(expr))
    dims = q.dimensionality
    a, ln, t = (round(dims.get(f"[{d}]", 0.0), 9) + 0.0 for d in ("angle", "length", "time"))
    return float(q.to_base_units().magnitude), (a, ln, t)


def _mismatches(reg: Any, exprs: Iterable[str]) -> list[str]:
    """Expressions where the evaluator and pint differ (factor bits or exponents)."""
    bad = []
    for expr in dict.fromkeys(exprs):
        got, want = unit_eval.evaluate(expr), _pint(reg, expr)
        if got[0].hex() != want[0].hex() or got[1] != want[1]:
            bad.append(f"{expr!r}: evaluator {got[0]!r} {got[1]}, pint {want[0]!r} {want[1]}")
    return bad


def _datasheet_exprs(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Every expression the parser writes while every bundled datasheet is loaded and used."""
    seen: list[str] = []
    evaluate = units._evaluate

    def recording(expr: str) -> tuple[float, tuple[float, float, float]]:
        seen.append(expr)
        return evaluate(expr)

    with monkeypatch.context() as m:
        m.setattr(units, "_evaluate", recording)
        m.setattr(units, "_unit_factor", units._unit_factor.__wrapped__)  # not from the cache
        for path in DATASHEETS:
            for ds in datasheet.load_file(path):
                datasheet.to_noise_model(ds)
    return seen


# -------------------------------------------------------------------- the table itself


def test_the_table_holds_pints_definitions(reg: Any) -> None:
    """Scale and reference of every unit, prefixed ones included, are pint's (value and type)."""
    assert len(unit_eval.UNITS) == 7 * len([ln for ln in unit_tables._DEFINITIONS
                                         if not ln.split("=")[0].strip().endswith("-")])
    for name, unit in unit_eval.UNITS.items():
        assert reg.get_name(name) == name
        pdef = reg._units[name]
        if unit.scale is None:
            assert pdef.is_base and dict(unit.reference) == {
                d: 1 for d in reg.get_dimensionality(name)}, name
            continue
        assert not pdef.is_base, name
        scale = pdef.converter.scale
        assert type(unit.scale) is type(scale) and unit.scale == scale, name
        assert list(unit.reference) == list(pdef.reference.items()), name


def test_every_accepted_name_is_one_pint_name(reg: Any) -> None:
    """pint reads each name the evaluator accepts as that unit, without ambiguity."""
    for name, key in unit_eval.UNIT_NAMES.items():
        assert len(reg.parse_unit_name(name)) == 1, name
        assert reg.get_name(name) == key, name


def test_prefixes_and_names_are_all_there() -> None:
    plain = {ln.split("=")[0].strip() for ln in unit_tables._DEFINITIONS}
    prefixes = {p[:-1] for p in plain if p.endswith("-")}
    assert prefixes == {"nano", "micro", "milli", "centi", "kilo", "mega"}
    assert prefixes == set(unit_tables._PREFIX_NAMES.values())
    names = plain - {p + "-" for p in prefixes}
    assert set(unit_eval.UNITS) == names | {p + n for p in prefixes for n in names}
    assert {row[0] for row in unit_tables._BASE_TABLE} <= names


# ------------------------------------------------------------------- against pint, bit for bit


def test_every_unit_name_matches_pint(reg: Any) -> None:
    """Every name, alias and prefixed name, alone and as the parser combines them."""
    names = list(unit_eval.UNIT_NAMES)
    exprs = names + [f"({n}) ** 0.5" for n in names] + [f"(1) / ({n})" for n in names] + [
        f"({n}) ** -1.5" for n in names] + [f"({n}) ** 2" for n in names]
    assert _mismatches(reg, exprs) == []


def test_prefixed_forms_match_pint_over_the_unprefixed_unit(reg: Any) -> None:
    exprs = [f"({p}{n}) / ({n})" for p in unit_tables._PREFIX_NAMES.values()
             for n in UNIT_SPELLINGS]
    exprs += [f"(({p}{n}) * (second)) / (({q}{n}) ** 0.5)" for p, q in itertools.product(
        unit_tables._PREFIX_NAMES.values(), repeat=2) for n in ("degree", "standard_gravity")]
    assert _mismatches(reg, exprs) == []


def test_every_listed_spelling_matches_pint(reg: Any) -> None:
    """Every spelling of UNIT_SPELLINGS and of KINDS, as the parser writes it."""
    texts = [sp for sps in UNIT_SPELLINGS.values() for sp in sps]
    texts += [sp for info in KINDS.values() for sp in info.spellings + info.display_units if sp]
    exprs = [_expr_of(t) for t in texts]
    for t in [sp for sps in UNIT_SPELLINGS.values() for sp in sps]:  # combined with others
        exprs += [_expr_of(f"{t}/√Hz"), _expr_of(f"1/{t}"), _expr_of(f"{t}²/h"),
                  _expr_of(f"√({t})"), _expr_of(f"{t}·s/h")]
    assert len(exprs) > 500
    assert _mismatches(reg, exprs) == []


def test_composite_spellings_match_pint(reg: Any) -> None:
    exprs = [_expr_of(t) for t in COMPOSITES]
    assert any("**" in e and "/" in e and "*" in e for e in exprs)
    assert _mismatches(reg, exprs) == []


def test_bundled_datasheet_units_match_pint(reg: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    assert len(DATASHEETS) >= 20
    exprs = _datasheet_exprs(monkeypatch)
    assert len(set(exprs)) >= 20
    assert _mismatches(reg, exprs) == []


def test_evaluate_is_what_parse_uses() -> None:
    q = units.parse("0.15 °/√hr", "arw")
    factor, dims = unit_eval.evaluate(q.pint_unit)
    assert q.value_si == 0.15 * factor and dims == (1.0, 0.0, -0.5)
    assert units.read_unit("mrad/s") == units.UnitReading(
        unit_eval.evaluate("(milliradian) / (second)")[0], (1.0, 0.0, -1.0),
        "an angular rate (rad·s^-1)")


# ---------------------------------------------------------------------------------- errors


@pytest.mark.parametrize(("expr", "says"), [
    ("", "empty"),
    ("   ", "empty"),
    ("(", "ends early"),
    ("()", "expected a unit or a number"),
    ("(second", "unbalanced parenthesis"),
    ("second)", "unbalanced parenthesis"),
    ("(second))", "unbalanced parenthesis"),
    ("second /", "ends early"),
    ("* second", "expected a unit or a number"),
    ("second second", "expected an operator"),
    ("second $", "unexpected '$'"),
    ("furlong", "unknown unit 'furlong'"),
    ("milligram", "unknown unit 'milligram'"),
    ("mg", "unknown unit 'mg'"),  # the parser writes millistandard_gravity
    ("microkilometer", "unknown unit"),
    ("(second) ** (meter)", "exponent must be a plain number"),
    ("(second) ** nan", "exponent is not finite"),
    ("(second) ** inf", "exponent is not finite"),
    ("(1) / (0)", "division by zero"),
    ("(second) / (0)", "division by zero"),
    ("(hour) ** 1000.0", "out of the float range"),
    ("((0 - 1) ** 0.5) * (second)", "expected an operator"),
    ("((-1) ** 0.5) * (second)", "not a real number"),
    ("(" * 10_000 + "second" + ")" * 10_000, "nested more than 512 levels deep"),
    ("-" * 10_000 + "second", None),  # fine: no recursion, negative magnitude
])
def test_bad_expressions_raise_unit_error(expr: str, says: str | None) -> None:
    unit_eval.evaluate.cache_clear()
    if says is None:
        assert unit_eval.evaluate(expr) == (1.0, (0.0, 0.0, 1.0))
        return
    with pytest.raises(UnitError) as err:
        unit_eval.evaluate(expr)
    shown = repr(expr) if len(expr) <= 200 else f"{expr[:160]!r}... ({len(expr)} characters)"
    assert str(err.value).startswith(f"cannot evaluate the unit expression {shown}: ")
    assert len(str(err.value)) < 400
    assert says in str(err.value)
    assert err.value.__cause__ is None and err.value.__suppress_context__


def test_deep_but_allowed_expressions_match_pint(reg: Any) -> None:
    """Up to a few hundred levels: still evaluated, and as pint evaluates them."""
    exprs = ["(" * 200 + "degree" + ")" * 200, "((" * 60 + "hour" + ") ** 0.5)" * 60,
             _expr_of("°" + "/s" * 100), _expr_of("(" * 60 + "°/h" + ")" * 60)]
    assert _mismatches(reg, exprs) == []


def test_evaluation_is_linear_time() -> None:
    """200 000 tokens in well under a second or so (no backtracking, no quadratic copies)."""
    n = 50_000
    expr = " * ".join(["(degree) / (second)"] * n)
    t0 = time.perf_counter()
    factor, dims = unit_eval.evaluate.__wrapped__(expr)
    elapsed = time.perf_counter() - t0
    assert dims == (n, 0.0, -n) and factor == 0.0  # (π/180)**50000 underflows, as in pint
    assert elapsed < 10.0
    with pytest.raises(UnitError, match=r"\(200001 characters\): Exceeds the limit"):
        unit_eval.evaluate.__wrapped__("1" * 100_000 + " " + "9" * 100_000)  # as int() refuses it


@pytest.mark.parametrize(("text", "kind", "says"), [
    ("1 " + "(" * 100 + "s" + ")" * 100, "correlation_time", "nested more than 64 levels deep"),
    ("1 " + "√" * 100 + "s", "correlation_time", "nested more than 64 levels deep"),
    ("1 s^" + "(" * 100 + "2" + ")" * 100, "correlation_time", "nested more than 64"),
    ("1 Hz^1/0", "bandwidth", "divides by zero"),
    ("1 Hz^" + "9" * 400, "bandwidth", "out of range"),
    ("1 Hz^" + "9" * 400 + "/" + "9" * 400, "bandwidth", "out of range"),
    ("1 " + "rt" * 600 + "Hz", "arw", "unknown unit"),
])
def test_absurd_unit_texts_raise_unit_error(text: str, kind: str, says: str) -> None:
    with pytest.raises(UnitError) as err:
        units.parse(text, kind)
    assert says in str(err.value)
    assert err.value.__cause__ is None


def test_nesting_up_to_the_limit_is_read() -> None:
    """63 parentheses around a unit are 64 levels: read; 64 parentheses are refused."""
    assert units.to_si("2 " + "(" * 63 + "h" + ")" * 63, "correlation_time") == 7200.0
    assert units.read_unit("√" * 63 + "Hz").dims == (0.0, 0.0, 0.0)  # s^-(2^-63), rounded
    with pytest.raises(UnitError, match="nested more than 64 levels deep"):
        units.to_si("2 " + "(" * 64 + "h" + ")" * 64, "correlation_time")
    with pytest.raises(UnitError, match="nested more than 64 levels deep"):
        units.read_unit("√" * 64 + "Hz")


# ------------------------------------------------------------------------------- pint is lazy


def _run(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    return out.stdout.strip()


def test_importing_and_parsing_needs_no_pint() -> None:
    code = ("import sys, imunoise.specs.units as u; u.parse('0.15 °/√hr', 'arw'); "
            "u.read_unit('mrad/s'); u.describe('60 µg/√Hz', 'vrw'); print('pint' in sys.modules)")
    assert _run(code) == "False"


def test_loading_every_datasheet_needs_no_pint() -> None:
    code = ("import sys\nfrom imunoise.specs import datasheet\n"
            "for ds in datasheet.all_datasheets():\n    datasheet.to_noise_model(ds)\n"
            "print(len(datasheet.all_datasheets()), 'pint' in sys.modules)")
    n, pint_loaded = _run(code).split()
    assert int(n) >= len(DATASHEETS) and pint_loaded == "False"


def test_ureg_is_built_on_first_access() -> None:
    code = ("import sys, imunoise.specs.units as u, imunoise.specs.unit_tables as t\n"
            "print('pint' in sys.modules, 'UREG' in vars(u), 'UREG' in vars(t))\n"
            "r = u.UREG\n"
            "print('pint' in sys.modules, r is u.UREG is t.UREG, 'UREG' in vars(t))\n"
            "print(r.Quantity(1, 'mg').to_base_units().magnitude)")
    assert _run(code).splitlines() == ["False False False", "True True True",
                                       repr(1e-3 * 9.80665)]


def test_ureg_access_and_other_names() -> None:
    assert units.UREG is unit_tables.UREG
    assert "UREG" in units.__all__
    with pytest.raises(AttributeError, match="has no attribute 'NOPE'"):
        units.NOPE  # type: ignore[attr-defined]  # noqa: B018
    with pytest.raises(AttributeError, match="has no attribute 'NOPE'"):
        unit_tables.NOPE  # type: ignore[attr-defined]  # noqa: B018
