"""The unit-expression evaluator: SI factor and dimension of a unit expression, without pint.

:class:`imunoise.specs.units` turns a datasheet's unit text into a fully parenthesised
expression in pint syntax (``"((degree) / (second)) / ((hertz) ** 0.5)"``); :func:`evaluate`
computes its SI factor and its exponents of angle, length and time. It is a linear-time
operator-precedence loop (explicit stacks, no recursion, bounded nesting) over a unit table
derived from the definition lines of :mod:`imunoise.specs.unit_tables` (the one source of the
factors).

The expression is evaluated the way pint would evaluate it over a registry of those
definitions, step by step: numbers stay Python ints or floats as written, a unit name is the
quantity 1·name, the arithmetic on magnitudes and on ordered unit exponents is pint's
(PlainQuantity, UnitsContainer), and the SI factor is pint's root-units factor (scales of the
units met while expanding the definitions, gathered by value into a numerator and a
denominator, cancelled, then multiplied out in that order). Same float operations in the same
order, hence the same bits (tests/unit/specs/test_unit_evaluator.py compares every unit,
prefix and datasheet spelling with pint).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

from imunoise.errors import InputError
from imunoise.specs.unit_tables import _DEFINITIONS, _Dims

__all__ = ["MAX_EXPR_DEPTH", "UNITS", "UNIT_NAMES", "UnitError", "evaluate"]


class UnitError(InputError):
    """A quantity text cannot be read, or its dimension does not fit the requested kind."""


#: Deepest parenthesis nesting of an expression :func:`evaluate` takes: the parser's expression
#: of a unit text nests one level per factor of a product and up to three per text level.
MAX_EXPR_DEPTH = 512

_Num = int | float


@dataclass(frozen=True, slots=True)
class _UnitDef:
    """A unit of the evaluator's table: ``scale`` times ``reference`` (pint's UnitDefinition).

    Attributes
    ----------
    scale : int, float or None
        The factor to ``reference`` (``60.0`` for a minute); None for a base unit.
    reference : tuple of (str, int or float)
        Unit names (keys of :data:`UNITS`) and exponents, in definition order; for a base unit
        its dimension, ``(("[time]", 1),)``; ``()`` for a plain number such as ``ppm``.
    """

    scale: _Num | None
    reference: tuple[tuple[str, _Num], ...]


@dataclass(frozen=True, slots=True)
class _Q:
    """A magnitude times units: pint's Quantity, its units an ordered ``{name: exponent}``."""

    m: _Num
    units: dict[str, _Num]


_EXPR_TOKEN = re.compile(  # one token after optional blanks; no nested quantifiers
    r"\s*(?:(?P<num>(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)|(?P<op>\*\*|[-+*/()]))")
_PRIORITY = {"**": 3, "u-": 2, "u+": 2, "*": 1, "/": 1}  # pint's (and Python's) precedence
_NAMED_NUMBERS = {"inf": math.inf, "infinity": math.inf, "nan": math.nan}  # as pint reads them


def _combine(a: dict[str, _Num], b: dict[str, _Num], sign: int) -> dict[str, _Num]:
    """Unit exponents ``a`` times (``sign`` 1) or over (-1) ``b``, cancelled ones dropped."""
    new = dict(a)
    for key, e in b.items():
        v = new.get(key, 0) + e if sign > 0 else new.get(key, 0) - e
        if v == 0:
            new.pop(key, None)
        else:
            new[key] = v
    return new


def _mul(a: _Num | _Q, b: _Num | _Q) -> _Num | _Q:
    """``a * b`` as pint computes it (magnitudes multiplied, exponents added)."""
    if isinstance(a, _Q):
        if isinstance(b, _Q):
            return _Q(a.m * b.m, _combine(a.units, b.units, 1))
        return _Q(a.m * b, dict(a.units))
    if isinstance(b, _Q):
        return _Q(b.m * a, dict(b.units))
    return a * b


def _div(a: _Num | _Q, b: _Num | _Q) -> _Num | _Q:
    """``a / b`` as pint computes it: a quantity over anything divides as floats if an int is
    involved (``Quantity.__truediv__``), a number over a quantity as Python does."""
    if isinstance(a, _Q):
        if isinstance(b, _Q):
            m = (float(a.m) / float(b.m) if isinstance(a.m, int) or isinstance(b.m, int) else
                 a.m / b.m)
            return _Q(m, _combine(a.units, b.units, -1))
        return _Q(float(a.m) / float(b) if isinstance(a.m, int) else a.m / b, dict(a.units))
    if isinstance(b, _Q):
        return _Q(a / b.m, {k: e * -1 for k, e in b.units.items()})
    return a / b


def _pow(a: _Num | _Q, b: _Num | _Q) -> _Num | _Q:
    """``a ** b`` as pint computes it (``** 1`` is the identity, ``** 0`` drops the units)."""
    if isinstance(b, _Q):
        raise ValueError("an exponent must be a plain number")
    if not isinstance(a, _Q):
        r: _Num = a ** b
        return r
    if b == 1:
        return a
    if b == 0:
        return _Q(a.m ** 0, {})
    m: _Num = a.m ** b
    return _Q(m, {k: e * b for k, e in a.units.items()})


def _apply(op: str, values: list[_Num | _Q]) -> None:
    """Replace the operand(s) on top of ``values`` by the result of ``op``."""
    if op in ("u-", "u+"):
        if op == "u-":
            values.append(_mul(values.pop(), -1))  # pint negates as x * -1
        return
    b, a = values.pop(), values.pop()
    values.append(_mul(a, b) if op == "*" else _div(a, b) if op == "/" else _pow(a, b))


def _compute(expr: str, names: Mapping[str, str]) -> _Num | _Q:
    """The value of a unit expression: numbers, unit ``names``, ``( )``, ``**``, ``*``, ``/``.

    An operator-precedence (shunting-yard) loop with explicit stacks: linear in ``len(expr)``,
    no recursion. ``names`` maps each accepted name to its key in :data:`UNITS`. Raises
    ValueError (the reason) for bad syntax, an unknown name, or nesting deeper than
    :data:`MAX_EXPR_DEPTH`, and the arithmetic errors of Python floats.
    """
    values: list[_Num | _Q] = []
    ops: list[str] = []  # "(", "**", "*", "/", "u-", "u+"
    depth, pos, want_operand = 0, 0, True
    while (m := _EXPR_TOKEN.match(expr, pos)) is not None:
        kind, pos = m.lastgroup, m.end()
        text = m.group(kind or 0)
        at = pos - len(text)
        if want_operand:
            if kind == "num":
                values.append(int(text) if text.isdigit() else float(text))
            elif kind == "name":
                number = _NAMED_NUMBERS.get(text.lower())
                if number is None and text not in names:
                    raise ValueError(f"unknown unit {text!r}")
                values.append(_Q(1, {names[text]: 1}) if number is None else number)
            elif text == "(":
                depth += 1
                if depth > MAX_EXPR_DEPTH:
                    raise ValueError(f"nested more than {MAX_EXPR_DEPTH} levels deep")
                ops.append(text)
                continue
            elif text in "+-":
                ops.append("u" + text)
                continue
            else:
                raise ValueError(f"expected a unit or a number at {at}, "
                                 f"got {text!r}")
            want_operand = False
        elif text == ")":
            while ops and ops[-1] != "(":
                _apply(ops.pop(), values)
            if not ops:
                raise ValueError("unbalanced parenthesis")
            ops.pop()
            depth -= 1
        elif text in ("**", "*", "/"):
            prio = _PRIORITY[text]
            while ops and ops[-1] != "(" and (_PRIORITY[ops[-1]] > prio or (
                    _PRIORITY[ops[-1]] == prio and text != "**")):  # ** is right-associative
                _apply(ops.pop(), values)
            ops.append(text)
            want_operand = True
        else:
            raise ValueError(f"expected an operator at {at}, got {text!r}")
    if expr[pos:].strip():
        raise ValueError(f"unexpected {expr[pos:].strip()[:20]!r} at {pos}")
    if want_operand:
        raise ValueError("the expression is empty" if not values and not ops else
                         "the expression ends early")
    while ops:
        op = ops.pop()
        if op == "(":
            raise ValueError("unbalanced parenthesis")
        _apply(op, values)
    return values[0]


def _root_factor(units: dict[str, _Num]) -> _Num:
    """The SI factor of unit exponents ``units`` (pint's ``_get_root_units``, step by step)."""
    num: dict[_Num, _Num] = {}  # scale → exponent, keyed by value as pint does
    den: dict[_Num, _Num] = {}

    def gather(ref: Mapping[str, _Num] | tuple[tuple[str, _Num], ...], exp: _Num) -> None:
        for key, e in ref.items() if isinstance(ref, Mapping) else ref:
            exp2 = exp * e
            unit = UNITS[key]
            if unit.scale is None:  # a base unit
                continue
            if exp2 < 0:
                den[unit.scale] = den.get(unit.scale, 0) - exp2
            else:
                num[unit.scale] = num.get(unit.scale, 0) + exp2
            gather(unit.reference, exp2)  # depth: that of the definitions (acyclic, shallow)

    gather(units, 1)
    for _ in range(len(num) + 1):  # pint's cancellation; one round settles finite exponents
        if not any(k in den for k in num):
            break
        for k, e in num.items():
            if k in den and e >= den[k]:
                num[k] -= den[k]
                del den[k]
        for k, e in den.items():
            if k in num and e >= num[k]:
                den[k] -= num[k]
                del num[k]
    else:
        raise ValueError("exponents that do not compare")
    factor: _Num = 1
    for k, e in num.items():
        if e != 0:
            factor *= k ** e
    for k, e in den.items():
        if e != 0:
            factor *= k ** -e
    return factor


def _dimensions(units: dict[str, _Num]) -> dict[str, _Num]:
    """``{"[time]": -1, ...}`` of unit exponents (pint's ``_get_dimensionality``)."""
    acc: dict[str, _Num] = {}

    def gather(ref: Mapping[str, _Num] | tuple[tuple[str, _Num], ...], exp: _Num) -> None:
        for key, e in ref.items() if isinstance(ref, Mapping) else ref:
            exp2 = exp * e
            if key.startswith("["):
                acc[key] = acc.get(key, 0) + exp2
            else:
                gather(UNITS[key].reference, exp2)

    gather(units, 1)
    return acc


def _unit_table(definitions: tuple[str, ...]) -> tuple[dict[str, _UnitDef], dict[str, str]]:
    """The evaluator's units from pint definition lines, as pint's registry would hold them.

    ``"name = <expr> = alias ..."`` (``<expr>`` over earlier names, a number, or a
    ``[dimension]`` for a base unit) and ``"prefix- = <number> = symbol-"``; every prefix is
    then put before every unit name (``milli`` + ``standard_gravity``), as pint does on demand.

    Parameters
    ----------
    definitions : tuple of str
        :data:`imunoise.specs.unit_tables._DEFINITIONS`.

    Returns
    -------
    units : dict
        Unit name (prefixed names included) → :class:`_UnitDef`.
    names : dict
        Every accepted name (names, aliases, prefixed names) → its key in ``units``.
    """
    units: dict[str, _UnitDef] = {}
    names: dict[str, str] = {}
    prefixes: dict[str, _Num] = {}
    for line in definitions:
        name, value, *aliases = (field.strip() for field in line.split("="))
        if name.endswith("-"):
            scale = _compute(value, {})
            if isinstance(scale, _Q):
                raise ValueError(f"a prefix must be a number: {line!r}")
            prefixes[name[:-1]] = scale
            continue
        if re.fullmatch(r"\[[a-z_]+\]", value):
            units[name] = _UnitDef(None, ((value, 1),))
        else:
            q = _compute(value, names)
            units[name] = (_UnitDef(q.m, tuple(q.units.items())) if isinstance(q, _Q) else
                           _UnitDef(q, ()))
        for alias in (name, *aliases):
            if alias in names:
                raise ValueError(f"{alias!r} is defined twice")
            names[alias] = name
    plain = list(units)
    for prefix, scale in prefixes.items():
        for name in plain:
            if prefix + name in names:
                raise ValueError(f"{prefix + name!r} is both a unit and a prefixed unit")
            units[prefix + name] = _UnitDef(scale, ((name, 1),))
            names[prefix + name] = prefix + name
    return units, names


#: Every unit the evaluator knows (names, prefixed names) → its definition.
UNITS: Mapping[str, _UnitDef]
#: Every name an expression may use (names, aliases, prefixed names) → its key in UNITS.
UNIT_NAMES: Mapping[str, str]
UNITS, UNIT_NAMES = _unit_table(_DEFINITIONS)


def _reason(exc: Exception) -> str:
    if isinstance(exc, OverflowError):
        return "a factor is out of the float range"
    if isinstance(exc, ZeroDivisionError):
        return "division by zero"
    return str(exc)


@lru_cache(maxsize=1024)
def evaluate(expr: str) -> tuple[float, _Dims]:
    """SI factor and (angle, length, time) exponents of a unit expression of :class:`_Parser`.

    Parameters
    ----------
    expr : str
        An expression in pint syntax over the names of :data:`UNIT_NAMES`, e.g.
        ``"((degree) / (second)) / ((hertz) ** 0.5)"``.

    Returns
    -------
    factor : float
        The SI value of one unit of ``expr``, bit for bit the one pint computes over
        :data:`UREG` (``UREG.Quantity(UREG.parse_expression(expr)).to_base_units()``).
    dims : tuple of float
        Its exponents of angle, length and time, rounded to 9 decimals.

    Raises
    ------
    UnitError
        ``"cannot evaluate the unit expression ...: <reason>"`` for bad syntax, an unknown name,
        nesting deeper than :data:`MAX_EXPR_DEPTH`, an exponent that is not a finite number,
        a complex value, division by zero or float overflow.
    """
    try:
        value = _compute(expr, UNIT_NAMES)
        if isinstance(value, _Q):
            if not all(math.isfinite(e) for e in value.units.values()):
                raise ValueError("an exponent is not finite")
            si, dims = value.m * _root_factor(value.units), _dimensions(value.units)
        else:
            si, dims = value * 1, {}
        if not isinstance(si, (int, float)):
            raise ValueError(f"the factor {si!r} is not a real number")
        factor = float(si)
    except (ArithmeticError, TypeError, ValueError) as exc:
        shown = repr(expr) if len(expr) <= 200 else f"{expr[:160]!r}... ({len(expr)} characters)"
        raise UnitError(f"cannot evaluate the unit expression {shown}: {_reason(exc)}") from None
    a, ln, t = (round(dims.get(f"[{d}]", 0.0), 9) + 0.0 for d in ("angle", "length", "time"))
    return factor, (a, ln, t)
