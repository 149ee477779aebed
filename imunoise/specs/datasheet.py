"""The datasheet library: IMU noise figures exactly as the manufacturers print them.

One TOML file per IMU model (variants of one family in one file) in the top-level ``datasheets/``
folder, installed as the package ``imunoise.datasheets`` and read with :mod:`importlib.resources`.
:func:`load` takes a bundled name (``"adis16465-1"``) or the path of a user file of the same
schema; :func:`to_noise_model` turns a sheet into a :class:`~imunoise.noise.models.NoiseModel` (SI).

Schema (unknown keys, wrong types, unparsable values and values of the wrong dimension raise
:class:`DatasheetError` naming the file and the field)::

    [datasheet]             # required: manufacturer, model, grade, document, revision, status,
    model = "ADIS16470"     # source; optional notes. grade consumer|industrial|tactical|navigation
    status = "primary"      # primary | page1 (first page only) | secondary | unverified
    [gyro]                  # and [accel]: every quantity is given, missing or unread
    missing = ["rrw"]       # the document does not print it
    unread = ["quantization"]   # it may, but the figure was not read (or not verified)
    [gyro.arw]              # one entry; several (per axis or condition): [[gyro.arw]]
    value = "0.34 °/√hr"    # required: the text exactly as printed
    label = "Angular Random Walk"   # required: the datasheet's parameter name
    column = "typ"          # required: typ | nom | max | min | unspecified (none printed)
    conditions = "1σ"       # optional: conditions, axes ("xy", "z" ...; default "xyz"), note,
                            # parse_as (parser text for a bare number under a header unit or a
                            # range), sigma_level (a k-σ bound), status and source (override);
                            # output_noise: bandwidth ("100 Hz"), filter (brick-wall | two-pole |
                            # single-pole | unspecified); bias_instability: definition
                            # (allan-minimum | psd-coefficient | unspecified)
    [[variant]]             # optional: name (required), notes, grade, [variant.gyro.<quantity>]
    name = "ADIS16465-1"    # and [variant.accel] tables replacing the family's entries/lists

Quantities (:data:`QUANTITY_KINDS`, each with its :mod:`imunoise.specs.units` kind): gyro ``arw
noise_density output_noise bias_instability rrw turn_on_bias scale_factor range bandwidth
quantization correlation_time``; accel the same with ``vrw`` and ``accel_random_walk``.

Checks (``Datasheet.warnings``): density × 60 vs ARW/VRW (eqs. 133-138) and output noise vs
density (σ = ND·√(k·BW); noise-equivalent-bandwidth factor k = 1 brick-wall, π/(2√2) ≈ 1.11
two-pole Butterworth, π/2 ≈ 1.57 single-pole) above :data:`CONVERSION_TOLERANCE` (10 %); two
figures of one quantity above :data:`DUPLICATE_TOLERANCE` (1 %); an Allan floor above
:data:`PLAUSIBILITY_FACTOR` × the white-noise Allan deviation at τ = 1 s (a unit error).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, NoReturn

from imunoise.errors import InputError
from imunoise.noise.models import FLICKER_FLOOR, AxisNoise, NoiseModel
from imunoise.specs import units
from imunoise.specs.datasheet_checks import check_sensor, g3

__all__ = [
    "COLUMNS", "CONVERSION_TOLERANCE", "DUPLICATE_TOLERANCE", "GRADES", "NEB_FACTORS",
    "PLAUSIBILITY_FACTOR", "QUANTITY_KINDS", "STATUSES", "Datasheet", "DatasheetError",
    "PrintedValue", "SensorSheet", "all_datasheets", "load", "load_file", "names",
    "to_noise_model",
]

GRADES = ("consumer", "industrial", "tactical", "navigation")
STATUSES = ("primary", "page1", "secondary", "unverified")
COLUMNS = ("typ", "nom", "max", "min", "unspecified")
DEFINITIONS = ("allan-minimum", "psd-coefficient", "unspecified")
#: Noise-equivalent bandwidth / −3 dB bandwidth of common filter shapes.
NEB_FACTORS: dict[str, float] = {
    "brick-wall": 1.0, "two-pole": math.pi / (2.0 * math.sqrt(2.0)), "single-pole": math.pi / 2.0,
}
FILTERS = (*NEB_FACTORS, "unspecified")
#: Relative disagreement above which two figures related by a conversion are reported.
CONVERSION_TOLERANCE = 0.10
#: Relative disagreement above which two figures of the same quantity are reported.
DUPLICATE_TOLERANCE = 0.01
#: Bias-instability floor / white-noise ADEV at τ = 1 s above which a unit error is suspected.
PLAUSIBILITY_FACTOR = 10.0

_COMMON = ("noise_density", "output_noise", "bias_instability", "turn_on_bias", "scale_factor",
           "range", "bandwidth", "quantization", "correlation_time")
#: Quantity -> imunoise.specs.units kind, per sensor.
QUANTITY_KINDS: dict[str, dict[str, str]] = {
    s: {q: k for q, k in zip((white, rw, *_COMMON), (
        white, rw, white, f"{s}_noise", f"{s}_bias_instability", f"{s}_turn_on_bias",
        "scale_factor", f"{s}_range", "bandwidth", f"{s}_quantization", "correlation_time"),
        strict=True)}
    for s, white, rw in (("gyro", "arw", "rrw"), ("accel", "vrw", "accel_random_walk"))
}
_META_REQUIRED = ("manufacturer", "model", "grade", "document", "revision", "status", "source")
_ENTRY_KEYS = {"value", "label", "column", "conditions", "axes", "parse_as", "bandwidth", "filter",
               "sigma_level", "definition", "status", "source", "note"}
_PACKAGE = "imunoise.datasheets"


class DatasheetError(InputError):
    """A datasheet file or name is invalid; the message names the file and the field."""


@dataclass(frozen=True)
class PrintedValue:
    """One figure as printed (``printed``, ``label``, ``column``, ``conditions``) and in SI.

    ``value_si`` is the printed magnitude in ``si_unit`` (a ``±`` bound or a k-σ bound as printed;
    :attr:`one_sigma_si` divides by ``sigma_level``). ``kind`` is the :mod:`imunoise.specs.units`
    kind.
    """

    quantity: str
    printed: str
    label: str
    column: str
    conditions: str
    value_si: float
    si_unit: str
    kind: str
    axes: str = "xyz"
    qualifiers: tuple[str, ...] = ()
    parse_as: str | None = None
    bandwidth_hz: float | None = None
    filter_shape: str = "unspecified"
    sigma_level: float = 1.0
    definition: str = "unspecified"
    status: str = ""
    source: str = ""
    note: str = ""

    @property
    def one_sigma_si(self) -> float:
        """The figure divided by its σ level (SI)."""
        return self.value_si / self.sigma_level

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {**dataclasses.asdict(self), "qualifiers": list(self.qualifiers)}


@dataclass(frozen=True)
class SensorSheet:
    """The printed figures of one sensor (``"gyro"`` or ``"accel"``) and what is not given."""

    sensor: str
    values: tuple[PrintedValue, ...] = ()
    missing: tuple[str, ...] = ()
    unread: tuple[str, ...] = ()

    def get(self, quantity: str) -> tuple[PrintedValue, ...]:
        """All entries of ``quantity`` in file order (empty when missing or unread)."""
        return tuple(v for v in self.values if v.quantity == quantity)

    def pick(self, quantity: str, axis: str, columns: Sequence[str]) -> PrintedValue | None:
        """First entry covering ``axis`` in the first of ``columns`` that has one, else None."""
        for col in columns:
            for v in self.values:
                if v.quantity == quantity and v.column == col and axis in v.axes:
                    return v
        return None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {"sensor": self.sensor, "values": [v.to_dict() for v in self.values],
                "missing": list(self.missing), "unread": list(self.unread)}


@dataclass(frozen=True)
class Datasheet:
    """One IMU model (or variant) of the library: metadata, both sensors, consistency warnings."""

    name: str
    manufacturer: str
    model: str
    grade: str
    document: str
    revision: str
    status: str
    source: str
    notes: str
    gyro: SensorSheet
    accel: SensorSheet
    warnings: tuple[str, ...] = ()
    family: str = ""
    file: str = ""

    def summary_dict(self) -> dict[str, Any]:
        """The short JSON object of ``imunoise datasheets list --json``."""
        return {"name": self.name, "manufacturer": self.manufacturer, "model": self.model,
                "grade": self.grade, "status": self.status, "document": self.document,
                "revision": self.revision, "warnings": len(self.warnings)}

    def to_dict(self) -> dict[str, Any]:
        """Full JSON-ready dictionary (printed and SI values side by side)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d.update(gyro=self.gyro.to_dict(), accel=self.accel.to_dict(),
                 warnings=list(self.warnings))
        return d


# ----------------------------------------------------------------------------------- parsing

def _parse_value(text: str, kind: str, where: str, fld: str) -> tuple[float, tuple[str, ...]]:
    """SI magnitude and qualifiers of a printed figure (:func:`imunoise.specs.units.parse`)."""
    try:
        q = units.parse(text, kind)
    except units.UnitError as exc:
        _fail(where, fld, str(exc) if text in str(exc) else f"{text!r}: {exc}")
    return q.value_si, tuple(q.qualifiers)


def _fail(where: str, fld: str, msg: str) -> NoReturn:
    raise DatasheetError(f"{where}: {fld}: {msg}")


def _keys(table: Any, allowed: Iterable[str], required: Iterable[str], where: str,
          fld: str) -> dict[str, Any]:
    """``table`` checked to be a TOML table with only ``allowed`` keys and all ``required``."""
    if not isinstance(table, dict):
        _fail(where, fld, f"expected a table, got {type(table).__name__} {table!r}")
    allowed = set(allowed)
    unknown = sorted(set(table) - allowed)
    if unknown:
        _fail(where, fld, f"unknown key(s) {', '.join(map(repr, unknown))}; "
                          f"allowed: {', '.join(sorted(allowed))}")
    absent = [k for k in required if k not in table]
    if absent:
        _fail(where, fld, f"missing required key(s) {', '.join(map(repr, absent))}")
    return table


def _string(table: Mapping[str, Any], key: str, where: str, fld: str, *, default: str | None = None,
            choices: Sequence[str] | None = None) -> str:
    if key not in table and default is not None:
        return default
    v = table.get(key)
    if not isinstance(v, str) or (default is None and not v.strip()):
        _fail(where, f"{fld}.{key}", f"expected a non-empty string, got {v!r}"
              + (" (write the value as printed, e.g. '0.34 °/√hr')" if key == "value" else ""))
    if choices is not None and v not in choices:
        _fail(where, f"{fld}.{key}", f"{v!r} is not one of {', '.join(choices)}")
    return v


def _entry(raw: Any, sensor: str, quantity: str, where: str, fld: str,
           file_status: str) -> PrintedValue:
    t = _keys(raw, _ENTRY_KEYS, ("value", "label", "column"), where, fld)
    if ("bandwidth" in t or "filter" in t) and quantity != "output_noise":
        _fail(where, fld, "'bandwidth' and 'filter' apply to output_noise only")
    if "definition" in t and quantity != "bias_instability":
        _fail(where, fld, "'definition' applies to bias_instability only")
    axes = _string(t, "axes", where, fld, default="xyz")
    if not re.fullmatch(r"[xyz]{1,3}", axes) or len(set(axes)) != len(axes):
        _fail(where, f"{fld}.axes", f"expected letters from 'xyz' without repeats, got {axes!r}")
    sigma = t.get("sigma_level", 1.0)
    if isinstance(sigma, bool) or not isinstance(sigma, int | float) or not sigma >= 1.0:
        _fail(where, f"{fld}.sigma_level", f"expected a number >= 1, got {sigma!r}")
    printed = _string(t, "value", where, fld)
    parse_as = _string(t, "parse_as", where, fld) if "parse_as" in t else None
    kind = QUANTITY_KINDS[sensor][quantity]
    value_si, quals = _parse_value(parse_as or printed, kind, where, fld)
    bw = None
    if "bandwidth" in t:
        bw = _parse_value(_string(t, "bandwidth", where, fld), "bandwidth", where,
                          f"{fld}.bandwidth")[0]
        if bw <= 0.0:
            _fail(where, f"{fld}.bandwidth", "must be > 0")
    return PrintedValue(
        quantity=quantity, printed=printed, label=_string(t, "label", where, fld),
        column=_string(t, "column", where, fld, choices=COLUMNS),
        conditions=_string(t, "conditions", where, fld, default=""), value_si=value_si,
        si_unit=units.KINDS[kind].si_unit, kind=kind, axes="".join(sorted(axes)), qualifiers=quals,
        parse_as=parse_as, bandwidth_hz=bw,
        filter_shape=_string(t, "filter", where, fld, default="unspecified", choices=FILTERS),
        sigma_level=float(sigma),
        definition=_string(t, "definition", where, fld, default="unspecified",
                           choices=DEFINITIONS),
        status=_string(t, "status", where, fld, default=file_status, choices=STATUSES),
        source=_string(t, "source", where, fld, default=""),
        note=_string(t, "note", where, fld, default=""))


_Raw = tuple[dict[str, list[PrintedValue]], list[str], list[str]]


def _sensor(raw: Any, sensor: str, where: str, fld: str, status: str) -> _Raw:
    """Entries, missing and unread of one [gyro]/[accel] table (no completeness check yet)."""
    quantities = QUANTITY_KINDS[sensor]
    t = _keys(raw, (*quantities, "missing", "unread"), (), where, fld)
    lists: dict[str, list[str]] = {}
    for key in ("missing", "unread"):
        lst = t.get(key, [])
        if not isinstance(lst, list) or not all(isinstance(q, str) for q in lst):
            _fail(where, f"{fld}.{key}", f"expected a list of quantity names, got {lst!r}")
        for q in lst:
            if q not in quantities:
                _fail(where, f"{fld}.{key}", f"{q!r} is not one of the {sensor} quantities "
                                             f"({', '.join(quantities)})")
        lists[key] = list(dict.fromkeys(lst))
    entries: dict[str, list[PrintedValue]] = {}
    for q in quantities:
        if q not in t:
            continue
        raws = t[q] if isinstance(t[q], list) else [t[q]]
        if not raws:
            _fail(where, f"{fld}.{q}", "empty list of entries")
        entries[q] = [_entry(r, sensor, q, where, f"{fld}.{q}" + (f"[{i}]" if len(raws) > 1
                             else ""), status) for i, r in enumerate(raws)]
    both = [q for q in entries if q in lists["missing"] or q in lists["unread"]]
    both += [q for q in lists["missing"] if q in lists["unread"]]
    if both:
        _fail(where, fld, f"{', '.join(map(repr, both))} given and listed as missing/unread")
    return entries, lists["missing"], lists["unread"]


def _merge(base: _Raw, over: _Raw | None, sensor: str, where: str, fld: str) -> SensorSheet:
    """A variant's entries and lists over the family's; every quantity must be accounted for."""
    state = {q: k for k, lst in (("missing", base[1]), ("unread", base[2])) for q in lst}
    entries = {**base[0], **(over[0] if over else {})}
    if over:
        state |= {q: k for k, lst in (("missing", over[1]), ("unread", over[2])) for q in lst}
        for q in (*over[1], *over[2]):
            entries.pop(q, None)
    for q in entries:
        state.pop(q, None)
    order = QUANTITY_KINDS[sensor]
    absent = [q for q in order if q not in entries and q not in state]
    if absent:
        _fail(where, fld, f"{', '.join(map(repr, absent))} neither given nor listed: a figure "
                          "the document does not print goes in missing = [...], one not read "
                          "in unread = [...]")
    return SensorSheet(sensor, tuple(v for q in order for v in entries.get(q, [])),
                       tuple(q for q in order if state.get(q) == "missing"),
                       tuple(q for q in order if state.get(q) == "unread"))


def _parse_document(text: str, where: str) -> tuple[Datasheet, ...]:
    """All datasheets (one per variant) of one TOML text; ``where`` names it in errors."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DatasheetError(f"{where}: TOML syntax error: {exc}") from None
    _keys(doc, ("datasheet", "gyro", "accel", "variant"), ("datasheet",), where, "top level")
    meta = _keys(doc["datasheet"], (*_META_REQUIRED, "notes"), _META_REQUIRED, where,
                 "[datasheet]")
    m = {k: _string(meta, k, where, "[datasheet]") for k in _META_REQUIRED}
    m["notes"] = _string(meta, "notes", where, "[datasheet]", default="")
    _string(meta, "grade", where, "[datasheet]", choices=GRADES)
    status = _string(meta, "status", where, "[datasheet]", choices=STATUSES)
    base = {s: _sensor(doc.get(s, {}), s, where, f"[{s}]", status) for s in ("gyro", "accel")}
    variants = doc.get("variant", [])
    if not isinstance(variants, list) or (not variants and "variant" in doc):
        _fail(where, "[[variant]]", "expected a non-empty array of tables")
    out: list[Datasheet] = []
    for i, raw in enumerate(variants or [None]):
        over: dict[str, _Raw | None] = {"gyro": None, "accel": None}
        meta_v = dict(m)
        fld = "[datasheet]"
        if raw is not None:
            v = _keys(raw, ("name", "notes", "grade", "gyro", "accel"), ("name",), where,
                      f"[[variant]][{i}]")
            fld = f"[variant {_string(v, 'name', where, f'[[variant]][{i}]')}]"
            meta_v["model"] = v["name"]
            meta_v["grade"] = _string(v, "grade", where, fld, default=m["grade"], choices=GRADES)
            meta_v["notes"] = "\n".join(x for x in (m["notes"], _string(
                v, "notes", where, fld, default="")) if x)
            for s in ("gyro", "accel"):
                if s in v:
                    over[s] = _sensor(v[s], s, where, f"{fld}[{s}]", status)
        sheets = {s: _merge(base[s], over[s], s, where, f"{fld}[{s}]" if raw is not None
                            else f"[{s}]") for s in ("gyro", "accel")}
        name = meta_v["model"].strip().lower()
        if any(d.name == name for d in out):
            _fail(where, fld, f"variant name {meta_v['model']!r} appears twice")
        out.append(Datasheet(
            name=name, **{k: meta_v[k] for k in (*_META_REQUIRED, "notes")},
            gyro=sheets["gyro"], accel=sheets["accel"], family=m["model"], file=where,
            warnings=tuple(w for s in ("gyro", "accel")
                           for w in _check_sensor(meta_v["model"], sheets[s]))))
    return tuple(out)


# ------------------------------------------------------------------------ consistency checks

def _check_sensor(model: str, sheet: SensorSheet) -> list[str]:
    """Human-readable disagreements between the figures of one sensor (see module docstring)."""
    return check_sensor(model, sheet, duplicate_tolerance=DUPLICATE_TOLERANCE,
                        conversion_tolerance=CONVERSION_TOLERANCE,
                        plausibility_factor=PLAUSIBILITY_FACTOR, neb_factors=NEB_FACTORS)


# ------------------------------------------------------------------------- library access

def load_file(path: str | os.PathLike[str]) -> tuple[Datasheet, ...]:
    """Every datasheet (one per variant) of a TOML file of the library schema."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasheetError(f"{p}: cannot read the datasheet file ({exc})") from None
    return _parse_document(text, str(p))


@lru_cache(maxsize=1)
def _library() -> tuple[dict[str, Datasheet], dict[str, tuple[str, ...]]]:
    by_name: dict[str, Datasheet] = {}
    families: dict[str, tuple[str, ...]] = {}
    root = resources.files(_PACKAGE)
    for entry in sorted(root.iterdir(), key=lambda e: e.name):
        if not entry.name.endswith(".toml"):
            continue
        where = f"datasheets/{entry.name}"
        sheets = _parse_document(entry.read_text(encoding="utf-8"), where)
        for ds in sheets:
            if ds.name in by_name:
                _fail(where, "[datasheet]", f"name {ds.name!r} already in {by_name[ds.name].file}")
            by_name[ds.name] = ds
        families[sheets[0].family.lower()] = tuple(d.name for d in sheets)
    return by_name, families


def names() -> tuple[str, ...]:
    """Lower-case names of the bundled datasheets, variants included (``"adis16465-1"``)."""
    return tuple(sorted(_library()[0]))


def all_datasheets() -> tuple[Datasheet, ...]:
    """Every bundled datasheet, in :func:`names` order."""
    lib = _library()[0]
    return tuple(lib[n] for n in sorted(lib))


def load(name_or_path: str | os.PathLike[str], *, variant: str | None = None) -> Datasheet:
    """A bundled datasheet by name, or the datasheet of a user TOML file.

    Parameters
    ----------
    name_or_path : str or path-like
        A name of :func:`names` (case-insensitive; a single-variant family name such as
        ``"adis16495"`` works too), or a path (path-like, or a string ending in ``.toml`` or
        holding a path separator) to a file of the same schema.
    variant : str, optional
        For a user file with several variants: which one.

    Raises
    ------
    DatasheetError
        Unknown name (with suggestions), a family of several variants, an invalid file.
    """
    if isinstance(name_or_path, os.PathLike) or (isinstance(name_or_path, str) and (
            name_or_path.endswith(".toml") or "/" in name_or_path or os.sep in name_or_path)):
        sheets = load_file(name_or_path)
        if variant is not None:
            sheets = tuple(d for d in sheets if d.name == variant.strip().lower())
            if not sheets:
                raise DatasheetError(f"{name_or_path}: no variant named {variant!r}")
        if len(sheets) > 1:
            raise DatasheetError(f"{name_or_path}: the file has variants "
                                 f"{', '.join(d.name for d in sheets)}; pass variant=...")
        return sheets[0]
    if not isinstance(name_or_path, str):
        raise DatasheetError(f"load: expected a datasheet name or path, got {name_or_path!r}")
    by_name, families = _library()
    key = name_or_path.strip().lower()
    if key in by_name:
        return by_name[key]
    if key in families:
        if len(families[key]) == 1:
            return by_name[families[key][0]]
        raise DatasheetError(f"datasheet {name_or_path!r}: a family with variants "
                             f"{', '.join(families[key])}; load one of them")
    close = difflib.get_close_matches(key, [*by_name, *families], n=4, cutoff=0.5)
    hint = f"; did you mean {', '.join(close)}?" if close else "; see names()"
    raise DatasheetError(f"datasheet {name_or_path!r}: unknown name{hint}")


# --------------------------------------------------------------------------- noise model

def _si(v: PrintedValue | None) -> float | None:
    return None if v is None else v.one_sigma_si


def to_noise_model(ds: Datasheet, *,
                   column_preference: Sequence[str] = ("typ", "nom", "max")) -> NoiseModel:
    """The datasheet's additive-noise model (SI) for every axis.

    N from the ARW/VRW (the noise density when no ARW/VRW is printed), B from the in-run bias
    instability (divided by 0.664 when the figure is the Allan minimum, the convention assumed
    unless ``definition = "psd-coefficient"``), K from the rate/acceleration random walk, Q from
    the quantization, plus the turn-on bias and scale factor; every figure divided by its
    ``sigma_level``. Per axis, the first entry in the first column of ``column_preference`` is
    used; entries printed without a column ("unspecified") come last. Missing terms are 0 (None
    for turn-on bias and scale factor). The choices are spelled out in ``NoiseModel.source``.
    """
    cols = tuple(column_preference)
    bad = [c for c in cols if c not in COLUMNS]
    if bad or not cols:
        raise InputError(f"column_preference: expected columns from {COLUMNS}, got {cols!r}")
    if "unspecified" not in cols:
        cols += ("unspecified",)
    models: dict[str, list[AxisNoise]] = {}
    parts: list[str] = []
    for s, sheet in (("gyro", ds.gyro), ("accel", ds.accel)):
        rw_white, rw_k = ("arw", "rrw") if s == "gyro" else ("vrw", "accel_random_walk")
        models[s] = []
        used: dict[str, dict[str, list[str]]] = {}
        for axis in "xyz":
            pick = {q: sheet.pick(q, axis, cols) for q in (
                rw_white, "noise_density", "bias_instability", rw_k, "quantization",
                "turn_on_bias", "scale_factor")}
            white = pick[rw_white] or pick["noise_density"]
            b = pick["bias_instability"]
            bias = 0.0 if b is None else b.one_sigma_si / (
                1.0 if b.definition == "psd-coefficient" else FLICKER_FLOOR)
            models[s].append(AxisNoise(
                s, white=_si(white) or 0.0, bias_instability=bias,
                random_walk=_si(pick[rw_k]) or 0.0, quantization=_si(pick["quantization"]) or 0.0,
                turn_on_bias=_si(pick["turn_on_bias"]), scale_factor=_si(pick["scale_factor"])))
            for term, v in (("N", white), ("B", b), ("K", pick[rw_k]),
                            ("turn-on", pick["turn_on_bias"]), ("SF", pick["scale_factor"])):
                how = "none" if v is None else f"{v.quantity} {v.printed!r} [{v.column}]" + (
                    f"/{g3(v.sigma_level)}" if v.sigma_level != 1 else "") + (
                    "/0.664" if term == "B" and v.definition != "psd-coefficient" else "")
                used.setdefault(term, {}).setdefault(how, []).append(axis)
        parts.append(f"{s}: " + "; ".join(
            f"{term} " + ", ".join(h if len(used[term]) == 1 else f"{''.join(ax)}: {h}"
                                   for h, ax in used[term].items()) for term in used))
    src = (f"datasheet {ds.name} ({ds.manufacturer} {ds.model}, {ds.revision}, status "
           f"{ds.status}); columns {'>'.join(cols)}; " + " | ".join(parts))
    return NoiseModel(tuple(models["gyro"]), tuple(models["accel"]), src)  # type: ignore[arg-type]
