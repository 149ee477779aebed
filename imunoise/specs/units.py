"""Datasheet quantity strings → SI: ``"0.15 °/√hr"`` read as an ARW is 4.363e-5 rad/√s.

Vendors print the same figure in many spellings (``°/√h``, ``deg/rt-hr``, ``°/s/√Hz``,
``mdps/√Hz``, ``deg/hr^0.5`` ...). :func:`parse` reads a number with its unit exactly as printed,
checks that its dimension fits the requested *kind* (:data:`KINDS`: ARW, VRW, bias instability
...) and returns the SI value. The conversions everyone gets wrong (IEEE Std 952-1997 Annex C):

* ``ARW [°/√h] = 60 · N [°/s/√Hz]``, ``VRW [m/s/√h] = 60 · N [m/s²/√Hz]``: ``√h = 60 √s``
  and ``1/√Hz = √s``.
* ``g``, ``mg``, ``µg`` are multiples of standard gravity (1 g = 9.80665 m/s² exactly), never
  grams; ``Gal`` is 1e-2 m/s².
* Judge by dimension, not by the datasheet label: "bias stability 60 µg/√Hz" is a white-noise
  density, and an odd unit such as ``mg·s/h`` is still an acceleration.

The text is normalised at token level (unicode spellings, ``√X`` / ``sqrt(X)`` / ``rt-X``,
``^0.5`` / ``**0.5`` / superscripts, ``per``, ``·``) into a fully parenthesised expression in
pint syntax (``"(degree) / ((hour) ** 0.5)"``, :attr:`Quantity.pint_unit`) over a dedicated set
of units in which the angle is a base dimension (so °/h and 1/h differ) and which has no gram,
gallon or Planck constant to trip over. Qualifiers (``rms``, ``1σ``, ``typ``, ``(max.)``, ``±``,
``@ 100 Hz`` ...) are recorded, never applied: "3σ" or "p-p" is not rescaled.

That expression is evaluated without pint by :mod:`imunoise.specs.unit_eval`, a linear-time
evaluator over a unit table derived from the definition lines of
:mod:`imunoise.specs.unit_tables` (the one source of the factors), which repeats pint's
arithmetic step by step, so every factor is bit for bit the one pint computes. pint is imported only
when :data:`UREG`, the pint registry of the same definitions kept for user code, is first used.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

from imunoise.specs import unit_tables
from imunoise.specs.unit_eval import UnitError
from imunoise.specs.unit_eval import evaluate as _evaluate
from imunoise.specs.unit_tables import (
    _BASE,
    _CASELESS,
    _CHAR_MAP,
    _DIM_NOUNS,
    _KIND_DIMS,
    _LEADING,
    _LEADING_NAMES,
    _NUMBER,
    _PREFIX_NAMES,
    _PREFIXES,
    _QUALIFIERS,
    _SIMPLE,
    _SQRT_WORDS,
    _SUPERSCRIPTS,
    _SYMBOLS,
    _UNIT_NUMBER,
    _UNSUPPORTED,
    KINDS,
    UNIT_SPELLINGS,
    KindInfo,
    _Dims,
    _dims_text,
)

if TYPE_CHECKING:
    import pint

    #: The pint registry of the unit definitions (re-exported from
    #: :mod:`imunoise.specs.unit_tables`, built and pint imported on first access).
    UREG: pint.UnitRegistry

__all__ = ["KINDS", "UNIT_SPELLINGS", "UREG", "KindInfo", "Quantity", "Spelling", "UnitError",
           "UnitReading", "alternatives", "describe", "format_value", "from_si", "parse",
           "read_unit", "to_si"]


KindInfo.__module__ = __name__  # documented (and pickled) as imunoise.specs.units.KindInfo
UnitError.__module__ = __name__  # (defined with the evaluator, which raises it too)

#: Deepest nesting of ``( )``, ``√`` and ``^`` a unit text may have (deeper: a UnitError).
_MAX_DEPTH = 64


if not TYPE_CHECKING:  # hidden from type checkers, for which UREG is declared above: a
    # module __getattr__ would make any misspelt attribute of this module valid to them

    def __getattr__(name: str) -> pint.UnitRegistry:
        """:data:`UREG`, built on first access (PEP 562): importing this module needs no pint.

        Parameters
        ----------
        name : str
            The attribute looked up: ``"UREG"``; any other name raises.

        Returns
        -------
        pint.UnitRegistry
            ``imunoise.specs.unit_tables.UREG``, built once.

        Raises
        ------
        AttributeError
            For any other name.
        """
        if name != "UREG":
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
        reg = unit_tables.UREG
        globals()["UREG"] = reg
        return reg


# ------------------------------------------------------------------------------ results


@dataclass(frozen=True)
class Quantity:
    """A datasheet figure read from text.

    Attributes
    ----------
    value_si : float
        The value in :attr:`si_unit`.
    kind : str
        The kind it was read as (a key of :data:`KINDS`).
    si_unit : str
        SI unit of ``value_si``, e.g. ``"rad/s/√Hz"``.
    text : str
        The text as given.
    number : float
        The printed number (in the printed unit).
    unit_text : str
        The unit as printed, qualifiers removed; ``""`` for a plain number.
    qualifiers : tuple of str
        Recorded, never applied: ``"rms"``, ``"1σ"``, ``"typ"``, ``"max"``, ``"nom"``,
        ``"p-p"``, ``"±"``, ``"<"``, ``"≤"``, ``"≈"``, ``"@ <condition>"``.
    pint_unit : str
        The pint expression (over :data:`UREG`) the unit was read as.
    """

    value_si: float
    kind: str
    si_unit: str
    text: str
    number: float
    unit_text: str
    qualifiers: tuple[str, ...]
    pint_unit: str

    def __str__(self) -> str:
        return f"{self.value_si:.10g} {self.si_unit}"


@dataclass(frozen=True)
class Spelling:
    """One display spelling of a value: ``value`` [``unit``] (``unit`` ``""``: plain number)."""

    unit: str
    value: float

    def __str__(self) -> str:
        return f"{self.value:.6g} {self.unit}".rstrip()


# ------------------------------------------------------------------------------- lexing


@dataclass(frozen=True)
class _Tok:
    kind: str  # name num op lp rp sqrt sup minus period comma
    text: str
    start: int
    end: int
    value: float = 0.0


def _simple_number(text: str) -> float | None:
    """``"2"``, ``"-0.5"``, ``"1/2"`` → float, else None."""
    m = _SIMPLE.fullmatch(text)
    if m is None:
        return None
    value = float(m.group(2)) / (float(m.group(3)) if m.group(3) else 1.0)
    return -value if m.group(1) == "-" else value


def _lex(s: str, start: int, stop: int, ctx: str) -> list[_Tok]:
    """Tokens of the unit text ``s[start:stop]`` (positions index ``s``)."""
    toks: list[_Tok] = []
    i = start
    while i < stop:
        ch = s[i]
        if ch.isspace():
            i += 1
            continue
        j = i + 1
        if (ch.isdigit() and ch.isascii()) or (ch == "." and s[i + 1:i + 2].isdigit()):
            m = _UNIT_NUMBER.match(s, i, stop)
            assert m is not None
            j = m.end()
            toks.append(_Tok("num", m.group(), i, j, float(m.group())))
        elif ch in "%‰":
            toks.append(_Tok("name", ch, i, j))
        elif ch.isalpha() or ch in "°℃℉":  # words: "rt-hr", "milli-g", "g_n", "s2", "m°"
            while j < stop:
                c = s[j]
                if c.isalpha() or (c.isdigit() and c.isascii()) or c in "_°":
                    j += 1
                elif c == "-" and s[j + 1:j + 2].isalpha() and s[j - 1].isalpha():
                    j += 2
                else:
                    break
            k = s.rfind("-", i, j)  # "°/s-rms", "mg-rms": a qualifier glued on with a hyphen
            if k > i and s[k + 1:j].lower() in _QUALIFIERS and s[i:j].lower() not in _QUALIFIERS:
                toks.append(_Tok("name", s[i:k], i, k))
                i = k + 1
            per = s[i:j].lower() == "per"
            toks.append(_Tok("op" if per else "name", "/" if per else s[i:j], i, j))
        elif ch in _SUPERSCRIPTS:
            while j < stop and s[j] in _SUPERSCRIPTS:
                j += 1
            value = _simple_number("".join(_SUPERSCRIPTS[c] for c in s[i:j]))
            if value is None:
                raise UnitError(f"cannot read the superscript exponent {s[i:j]!r} in {ctx!r}")
            toks.append(_Tok("sup", s[i:j], i, j, value))
        elif s[i:i + 2] == "**":
            j = i + 2
            toks.append(_Tok("op", "^", i, j))
        elif ch in _SYMBOLS:
            toks.append(_Tok(_SYMBOLS[ch], ch, i, j))
        else:
            raise UnitError(f"unexpected character {ch!r} (U+{ord(ch):04X}) in {ctx!r}")
        i = j
    return toks


def _strip_qualifiers(toks: list[_Tok]) -> tuple[list[_Tok], list[str]]:
    """Remove ``rms``, ``1σ``, ``(typ.)``, ``pk-pk`` ... from the tokens; return them."""
    gone = [False] * len(toks)
    quals: list[str] = []
    for i, t in enumerate(toks):
        qual = _QUALIFIERS.get(t.text.lower()) if t.kind == "name" else None
        if qual is None:
            continue
        gone[i] = True
        j = i - 1 - (i >= 1 and toks[i - 1].kind == "minus")
        if qual == "σ" and j >= 0 and toks[j].kind == "num":  # "1σ", "1 sigma", "1-sigma"
            qual = f"{toks[j].value:g}σ"
            gone[j:i] = [True] * (i - j)
        quals.append(qual)
        if i + 1 < len(toks) and toks[i + 1].kind == "period":  # "typ."
            gone[i + 1] = True
    for i, t in enumerate(toks):  # commas separating qualifiers
        if t.kind == "comma" and any(0 <= j < len(toks) and gone[j] for j in (i - 1, i + 1)):
            gone[i] = True
    changed = True
    while changed:  # parenthesised groups left empty: "(typ.)", "(1σ, rms)"
        changed, stack = False, list[int]()
        for i, t in enumerate(toks):
            if not gone[i] and t.kind == "lp":
                stack.append(i)
            elif not gone[i] and t.kind == "rp" and stack:
                j = stack.pop()
                if all(gone[j + 1:i]):
                    gone[j] = gone[i] = changed = True
    return [t for t, g in zip(toks, gone, strict=True) if not g], quals


# ------------------------------------------------------------------------------ parsing


@lru_cache(maxsize=512)
def _resolve(word: str) -> str | None:
    """A unit word → pint expression (``"mg"`` → ``"millistandard_gravity"``, ``"rtHz"`` →
    ``"(hertz) ** 0.5"``, ``"s2"`` → ``"(second) ** 2"``), or None if unknown."""
    if len(word) > 40:  # no unit word is that long; bounds the recursion over "rtrt...Hz"
        return None
    if word in _BASE:
        return _BASE[word][0]
    for prefix, symbol in _PREFIXES:  # "mdps", "µg", "milli-g", "microradians"
        rest = word[len(prefix):]
        rest = rest[1:] if rest.startswith("-") else rest
        if word.startswith(prefix) and rest in _BASE and symbol in _BASE[rest][1]:
            return _PREFIX_NAMES[symbol] + _BASE[rest][0]
    if word.lower() in _CASELESS:
        return _BASE[_CASELESS[word.lower()]][0]
    for sw in _SQRT_WORDS:  # "rtHz", "rt-hr", "sqrtHz"
        rest = word[len(sw):].lstrip("-_")
        if word.lower().startswith(sw) and rest and (inner := _resolve(rest)) is not None:
            return f"({inner}) ** 0.5"
    m = re.fullmatch(r"(.*[^\d_])([1-9])", word)  # "m/s2" with a lost superscript
    if m is not None and (inner := _resolve(m.group(1))) is not None:
        return f"({inner}) ** {m.group(2)}"
    return None


class _Parser:
    """Recursive descent over unit tokens → a fully parenthesised pint expression.

    ``expr := factor (("*" | "/" | juxtaposition) factor)*`` (left-associative);
    ``factor := ("√" | "sqrt" | "rt") factor | (name | num | "(" expr ")") ("^" exp | sup)*``;
    ``exp := "(" exp ")" | ["-"] num ["/" num]``, so ``Hz^1/2`` is ``Hz^(1/2)``. Nesting
    deeper than :data:`_MAX_DEPTH` levels, a zero denominator and an exponent out of the float
    range are refused (a UnitError, never a RecursionError or ZeroDivisionError).
    """

    def __init__(self, toks: list[_Tok], ctx: str) -> None:
        self.toks, self.i, self.ctx = toks, 0, ctx
        self.depth = 0
        self.names: list[tuple[str, str]] = []  # (as printed, pint)

    def fail(self, why: str) -> UnitError:
        return UnitError(f"cannot read the unit of {self.ctx!r}: {why}")

    def enter(self) -> None:
        self.depth += 1
        if self.depth > _MAX_DEPTH:
            raise self.fail(f"the unit is nested more than {_MAX_DEPTH} levels deep")

    def peek(self, ahead: int = 0) -> _Tok | None:
        j = self.i + ahead
        return self.toks[j] if j < len(self.toks) else None

    def take(self, after: str) -> _Tok:
        t = self.peek()
        if t is None:
            raise self.fail(f"something is missing after {after!r}")
        self.i += 1
        return t

    def close(self) -> None:
        if self.take("(").kind != "rp":
            raise self.fail("unbalanced parenthesis")

    def parse(self) -> str:
        expr = self.expr()
        if (t := self.peek()) is not None:
            raise self.fail(f"unexpected {t.text!r}" if t.kind != "rp" else
                            "unbalanced parenthesis")
        return expr

    def expr(self) -> str:
        lead = self.peek()  # "0.15 /√h" reads as 1/√h
        left = "1" if lead is not None and lead.text == "/" else self.factor("")
        while (t := self.peek()) is not None and t.kind != "rp":
            if t.kind == "op" and t.text in "*/":
                self.i += 1
                left = f"({left}) {t.text} ({self.factor(t.text)})"
            elif t.kind in ("name", "num", "lp", "sqrt"):
                left = f"({left}) * ({self.factor('')})"
            else:
                raise self.fail(f"unexpected {t.text!r}")
        return left

    def factor(self, after: str) -> str:
        self.enter()
        base = self._factor(after)
        self.depth -= 1
        return base

    def _factor(self, after: str) -> str:
        t = self.take(after)
        if t.kind == "sqrt" or (t.kind == "name" and t.text.lower() in _SQRT_WORDS):
            return f"({self.factor(t.text)}) ** 0.5"
        if t.kind == "name":
            base = self.name(t.text, self.ctx[t.start:t.end])
        elif t.kind == "num":
            base = repr(t.value)
        elif t.kind == "lp":
            base = f"({self.expr()})"
            self.close()
        else:
            raise self.fail(f"unexpected {t.text!r}" + (f" after {after!r}" if after else ""))
        while (op := self.peek()) is not None and (op.kind == "sup" or op.text == "^"):
            self.i += 1
            base = f"({base}) ** {op.value if op.kind == 'sup' else self.exponent()!r}"
        return base

    def exponent(self) -> float:
        self.enter()
        value = self._exponent()
        self.depth -= 1
        if not math.isfinite(value):
            raise self.fail(f"the exponent {value!r} is out of range")
        return value

    def _exponent(self) -> float:
        t = self.take("^")
        if t.kind == "lp":
            value = self.exponent()
            self.close()
            return value
        sign = 1.0
        if t.kind == "minus":
            sign, t = -1.0, self.take("-")
        if t.kind == "sup":
            return sign * t.value
        if t.kind != "num":
            raise self.fail(f"expected an exponent after '^', got {t.text!r}")
        value, slash, den = t.value, self.peek(), self.peek(1)
        if slash is not None and slash.text == "/" and den is not None and den.kind == "num":
            self.i += 2
            if den.value == 0.0:
                raise self.fail(f"the exponent {t.text}/{den.text} divides by zero")
            value /= den.value
        return sign * value

    def name(self, word: str, printed: str) -> str:
        pint_name = _resolve(word)
        if pint_name is not None:
            self.names.append((printed, pint_name))
            return pint_name
        if word.lower() in _UNSUPPORTED:
            raise self.fail(f"{printed!r} is {_UNSUPPORTED[word.lower()]}")
        guess = next((g for g in (word.lower(), word.lstrip("°")) if g != word and _resolve(g)),
                     None)
        raise self.fail(
            f"unknown unit {printed!r}" + (f"; did you mean {guess!r}?" if guess else "")
            + " (accepted units include °, deg, rad, dps, mdps, dph, g, mg, µg, Gal, mGal, m, "
            "s, sec, min, h, hr, Hz, ppm, % with √, sqrt(), rt-, ^, **, superscripts and 'per'; "
            "see imunoise.specs.units.UNIT_SPELLINGS)")


# ----------------------------------------------------------------------------- the API


def _kind(kind: str) -> KindInfo:
    info = KINDS.get(kind.strip().lower().replace("-", "_").replace(" ", "_")) \
        if isinstance(kind, str) else None
    if info is None:
        raise UnitError(f"unknown kind {kind!r}; kinds are: {', '.join(KINDS)}")
    return info


def _mismatch(text: str, info: KindInfo, found: _Dims, names: list[tuple[str, str]]) -> str:
    """The wrong-dimension message: what was expected, what the value is, which kinds fit."""
    want = _KIND_DIMS[info.name]
    noun = _DIM_NOUNS.get(found)
    examples = ", ".join(u for u in info.display_units[:3] if u)
    msg = (f"{text.strip()!r} is "
           + (f"{noun} ({_dims_text(found)}); " if noun else f"in {_dims_text(found)}; ")
           + f"{info.name} ({info.description.split(':')[0]}) is {_DIM_NOUNS[want]} "
           f"({info.si_unit}), e.g. {examples}")
    gravity = [w for w, p in names if "standard_gravity" in p or "gal" in p]
    if gravity and want[0]:
        msg += f"; {gravity[0]!r} is standard gravity (an acceleration), never grams"
    if want[0] and not found[0] and found == (0, *want[1:]):
        msg += "; the angle unit (° or rad) seems to be missing"
    fits = [k for k, d in _KIND_DIMS.items() if d == found]
    if not fits:
        return msg + " — no kind has that dimension"
    msg += f" — did you mean {', '.join(fits[:-1])}{' or ' if len(fits) > 1 else ''}{fits[-1]}?"
    if info.name.endswith("bias_instability") and fits[0] in ("arw", "vrw"):
        msg += " (some datasheets print a white-noise density as 'bias stability')"
    return msg


def parse(text: str, kind: str) -> Quantity:
    """Read a datasheet figure, e.g. ``"0.15 °/√hr"``, as a *kind* and convert it to SI.

    Parameters
    ----------
    text : str
        A non-negative number then its unit as printed, optionally with qualifiers:
        ``"0.003 °/sec/√Hz rms"``, ``"±0.2 °/s (typ.)"``, ``"0.008 °/sec per √Hz, 1σ"``.
    kind : str
        A key of :data:`KINDS` (``"arw"``, ``"vrw"``, ``"gyro_bias_instability"`` ...): it fixes
        the expected dimension and the SI unit of the result (case and ``-`` are forgiven).

    Returns
    -------
    Quantity
        ``value_si`` in ``KINDS[kind].si_unit``, plus what was printed.

    Raises
    ------
    UnitError
        Empty text, no number, a negative or non-finite number, an unknown unit (named), bad
        syntax, an unknown kind (kinds listed), or a dimension that does not fit the kind (the
        message says what the value is and which kinds it does fit).
    """
    info = _kind(kind)
    if not isinstance(text, str) or not text.strip():
        raise UnitError(f"empty quantity text {text!r} for {info.name}; expected e.g. "
                        f"{info.example!r}")
    s = text.translate(_CHAR_MAP)
    quals: list[str] = []
    pos = 0
    while (m := _LEADING.match(s, pos)) is not None:  # "±", "<", "typ." before the number
        word = m.group(1).lower().rstrip(".")
        quals.append(_LEADING_NAMES.get(word, word))
        pos = m.end()
    m = _NUMBER.match(s, pos)
    if m is None:
        raise UnitError(f"no number at the start of {text!r}; expected '<number> <unit>', "
                        f"e.g. {info.example!r}")
    number = float(m.group("num").replace(",", ""))  # "±2,000 °/s": thousands grouping
    if m.group("pow") or m.group("suppow"):  # "1.5×10⁻⁴", "1.5 x 10^-4"
        power = m.group("pow") or "".join(_SUPERSCRIPTS[c] for c in m.group("suppow"))
        number *= 10.0 ** int(power)
    if m.group("sign") == "-":
        raise UnitError(f"{text!r} is negative; a datasheet figure is a magnitude")
    if not math.isfinite(number):
        raise UnitError(f"the number in {text!r} is not finite")
    if re.match(r",\d", s[m.end():]):
        raise UnitError(f"ambiguous number in {text!r}: write the decimal separator as '.' "
                        "(a thousands separator groups exactly three digits)")
    if re.match(r"\s*(?:-|to\b)\s*[\d.]", s[m.end():]):
        raise UnitError(f"{text!r} looks like a range; give one number")
    start, stop = m.end(), len(s)
    spans = [(start, stop)]
    condition = None
    if (at := s.find("@", start)) >= 0:  # a condition: "@ 100 Hz", "(@ 25 °C)"
        lp, rp = s.rfind("(", start, at), s.find(")", at)
        if lp <= s.rfind(")", start, at) or rp < 0:
            cut = (at, stop)
        else:  # inside a group: "(@ 25 °C)" goes, "(1σ @ 25 °C)" keeps "(1σ )"
            cut = (lp, rp + 1) if not s[lp + 1:at].strip() else (at, rp)
        condition = " ".join(s[cut[0]:cut[1]].strip("()").split())
        spans = [(start, cut[0]), (cut[1], stop)]
    toks = [t for a, b in spans for t in _lex(s, a, b, text)]
    toks, unit_quals = _strip_qualifiers(toks)
    quals += unit_quals + ([condition] if condition else [])
    parser = _Parser(toks, text)
    expr = parser.parse() if toks else "1"
    factor, dims = _evaluate(expr)
    if dims != _KIND_DIMS[info.name]:
        if not toks:
            raise UnitError(f"{text!r} has no unit; {info.name} needs one, e.g. "
                            f"{info.example!r}")
        raise UnitError(_mismatch(text, info, dims, parser.names))
    value = number * factor
    if not math.isfinite(value):
        raise UnitError(f"{text!r} overflows in SI ({info.si_unit})")
    unit_text = text[toks[0].start:toks[0].end] if toks else ""
    for prev, t in itertools.pairwise(toks):  # as printed, qualifiers cut out
        gap = text[prev.end:t.start]
        if gap and not gap.isspace():
            gap = " " if gap[0].isspace() and gap[-1].isspace() else ""
        unit_text += gap + text[t.start:t.end]
    return Quantity(value, info.name, info.si_unit, text, number, unit_text, tuple(quals), expr)


@dataclass(frozen=True)
class UnitReading:
    """A plain unit read by :func:`read_unit`.

    Attributes
    ----------
    factor : float
        SI value of one unit (``mrad/s`` → 0.001 rad/s).
    dims : tuple of float
        Exponents of (angle, length, time).
    what : str
        What the unit measures, for messages (``"an angular rate (rad·s^-1)"``).
    """

    factor: float
    dims: tuple[float, float, float]
    what: str


def read_unit(text: str) -> UnitReading:
    """A plain unit (no number, no qualifier) read with the table of :func:`parse`.

    ``"mrad/s"`` → ``UnitReading(0.001, (1, 0, -1), "an angular rate (rad·s^-1)")``. Raises
    :class:`UnitError` for empty or over-long (> 100 characters) text, an unknown unit (named),
    bad syntax, or a qualifier such as ``rms``.
    """
    if not isinstance(text, str) or not text.strip() or len(text) > 100:
        raise UnitError(f"a unit is a text of 1 to 100 characters, got {str(text)[:40]!r}")
    s = text.translate(_CHAR_MAP)
    toks, quals = _strip_qualifiers(_lex(s, 0, len(s), text))
    if quals:
        raise UnitError(f"the unit {text!r} carries the qualifier(s) {', '.join(quals)}")
    factor, dims = _evaluate(_Parser(toks, text).parse())
    noun = _DIM_NOUNS.get(dims)
    return UnitReading(factor, dims,
                       f"{noun} ({_dims_text(dims)})" if noun else f"in {_dims_text(dims)}")


def to_si(text: str, kind: str) -> float:
    """The SI value of a datasheet figure: ``parse(text, kind).value_si``.

    Parameters
    ----------
    text : str
        Number and unit as printed, e.g. ``"0.15 °/√hr"``.
    kind : str
        A key of :data:`KINDS`.

    Returns
    -------
    float
        The value in ``KINDS[kind].si_unit`` (e.g. rad/s/√Hz for ``"arw"``).
    """
    return parse(text, kind).value_si


@lru_cache(maxsize=256)
def _unit_factor(unit_label: str, kind: str) -> float:
    """SI value of one ``unit_label`` of ``kind`` (the label's dimension is checked)."""
    return parse(f"1 {unit_label}", kind).value_si


def from_si(value_si: float, kind: str, unit_label: str) -> float:
    """Convert an SI value of *kind* into the display unit ``unit_label``.

    Parameters
    ----------
    value_si : float
        Value in ``KINDS[kind].si_unit``.
    kind : str
        A key of :data:`KINDS`.
    unit_label : str
        Any unit :func:`parse` accepts for that kind, e.g. ``"°/√h"`` or ``"deg/rt-hr"``.

    Returns
    -------
    float
        The value in ``unit_label``.
    """
    value = float(value_si)
    if not math.isfinite(value) or not isinstance(unit_label, str):
        raise UnitError(f"need a finite value_si and a unit label string, got {value_si!r} and "
                        f"{unit_label!r}")
    return value / _unit_factor(unit_label, _kind(kind).name)


def format_value(value_si: float, kind: str, unit_label: str, digits: int = 6) -> str:
    """An SI value of *kind* as display text in ``unit_label``, e.g. ``"0.15 °/√h"``.

    Parameters
    ----------
    value_si : float
        Value in ``KINDS[kind].si_unit``.
    kind : str
        A key of :data:`KINDS`.
    unit_label : str
        The display unit (any unit :func:`parse` accepts for that kind).
    digits : int, optional
        Significant digits (``g`` format), default 6.

    Returns
    -------
    str
        ``"<number> <unit_label>"`` (just the number for an empty label).
    """
    return f"{from_si(value_si, kind, unit_label):.{int(digits)}g} {unit_label}".rstrip()


def alternatives(value_si: float, kind: str) -> tuple[Spelling, ...]:
    """The common spellings of an SI value of *kind*, in ``KINDS[kind].display_units``.

    Parameters
    ----------
    value_si : float
        Value in ``KINDS[kind].si_unit``.
    kind : str
        A key of :data:`KINDS`.

    Returns
    -------
    tuple of Spelling
        E.g. for ``"arw"``: °/√h, °/s/√Hz, °/h/√Hz, mdps/√Hz and rad/s/√Hz.
    """
    info = _kind(kind)
    return tuple(Spelling(u, from_si(value_si, info.name, u)) for u in info.display_units)


def describe(text: str, kind: str) -> str:
    """Finished multi-line text: *text* read as *kind*, in SI and in the usual spellings.

    Parameters
    ----------
    text : str
        Number and unit as printed.
    kind : str
        A key of :data:`KINDS`.

    Returns
    -------
    str
        Lines without a trailing newline (what ``imunoise units TEXT --kind KIND`` prints).
    """
    q = parse(text, kind)
    title, _, note = KINDS[q.kind].description.partition(": ")
    si_unit = q.si_unit if q.si_unit != "1" else "(dimensionless)"
    lines = [f"{text.strip()}  read as {q.kind} ({title})", f"  SI: {q.value_si:.10g} {si_unit}"]
    lines += [f"  = {sp.value:.6g} {sp.unit or '(plain number)'}"
              for sp in alternatives(q.value_si, q.kind)]
    if q.qualifiers:
        lines.append(f"  qualifiers (recorded, not applied): {', '.join(q.qualifiers)}")
    return "\n".join([*lines, f"  note: {note}"])
