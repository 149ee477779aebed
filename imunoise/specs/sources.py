"""Noise models from the three sources users have: a datasheet, an analysis, a spec.

* :func:`from_datasheet` — a bundled datasheet name or a datasheet TOML path;
* :func:`from_analysis` — the ``imunoise analyze --json`` document (a mapping);
* :func:`from_spec` — a user-written spec (the parsed TOML mapping), values written as printed
  (``arw = "0.15 °/√h"``) and read through :mod:`imunoise.specs.units`.

Spec schema (``[gyro]`` and ``[accel]`` tables, every key optional)::

    name = "my IMU"                         # optional
    [gyro]
    arw = "0.15 °/√h"                       # or noise_density = "0.003 °/s/√Hz"
    bias_instability = "2 °/h"
    bias_instability_tau = "100 s"          # τ of the Allan floor (for the GM mapping)
    rrw = "0.5 °/h/√h"
    turn_on_bias = "0.2 °/s"
    quantization = "1 µrad"
    rate_ramp = "0.01 °/h/h"                # not realisable in a filter: refused by `q`
    scale_factor = "300 ppm"
    gauss_markov = [{ sigma = "5 °/h", tau_c = "100 s" }]
    [accel]
    vrw = "0.012 m/s/√h"                    # or noise_density = "23 µg/√Hz"
    bias_instability = "3.6 µg"
    random_walk = "0.001 m/s²/√h"           # acceleration random walk
    ...

A spec describes all three axes of a sensor alike.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from imunoise.errors import InputError
from imunoise.noise import models
from imunoise.specs import units

__all__ = ["SPEC_KEYS", "from_analysis", "from_datasheet", "from_spec"]

#: spec key -> (AxisNoise field, units kind) per sensor.
SPEC_KEYS: dict[str, dict[str, tuple[str, str]]] = {
    "gyro": {
        "arw": ("white", "arw"),
        "noise_density": ("white", "arw"),
        "bias_instability": ("bias_instability", "gyro_bias_instability"),
        "bias_instability_tau": ("bias_instability_tau", "correlation_time"),
        "rrw": ("random_walk", "rrw"),
        "turn_on_bias": ("turn_on_bias", "gyro_turn_on_bias"),
        "quantization": ("quantization", "gyro_quantization"),
        "rate_ramp": ("ramp", "gyro_rate_ramp"),
        "scale_factor": ("scale_factor", "scale_factor"),
    },
    "accel": {
        "vrw": ("white", "vrw"),
        "noise_density": ("white", "vrw"),
        "bias_instability": ("bias_instability", "accel_bias_instability"),
        "bias_instability_tau": ("bias_instability_tau", "correlation_time"),
        "random_walk": ("random_walk", "accel_random_walk"),
        "turn_on_bias": ("turn_on_bias", "accel_turn_on_bias"),
        "quantization": ("quantization", "accel_quantization"),
        "rate_ramp": ("ramp", "accel_rate_ramp"),
        "scale_factor": ("scale_factor", "scale_factor"),
    },
}
_GM_KIND = {"gyro": "gyro_bias_instability", "accel": "accel_bias_instability"}


def _value(text: Any, kind: str, where: str) -> float:
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise InputError(f"{where}: expected a value with its unit as a string, e.g. "
                         f"{units.KINDS[kind].example!r}, got {text!r}")
    if not isinstance(text, str):
        if kind == "scale_factor":
            return float(text)
        raise InputError(f"{where}: {text!r} has no unit; write it as printed, e.g. "
                         f"{units.KINDS[kind].example!r}")
    try:
        return units.to_si(text, kind)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def _spec_axis(sensor: str, table: Any, label: str) -> models.AxisNoise:
    if not isinstance(table, Mapping):
        raise InputError(f"{label}: [{sensor}] must be a table, got {type(table).__name__}")
    kw: dict[str, Any] = {}
    keys = SPEC_KEYS[sensor]
    for key, raw in table.items():
        where = f"{label}: [{sensor}].{key}"
        if key == "gauss_markov":
            if not isinstance(raw, list):
                raise InputError(f"{where}: expected a list of {{sigma, tau_c}} tables")
            gms = []
            for i, item in enumerate(raw):
                if not isinstance(item, Mapping) or set(item) != {"sigma", "tau_c"}:
                    raise InputError(f"{where}[{i}]: expected {{sigma = \"..\", "
                                     f"tau_c = \"..\"}}, got {item!r}")
                gms.append(models.GaussMarkov(
                    sigma=_value(item["sigma"], _GM_KIND[sensor], f"{where}[{i}].sigma"),
                    tau_c=_value(item["tau_c"], "correlation_time", f"{where}[{i}].tau_c")))
            kw["gauss_markov"] = tuple(gms)
            continue
        if key not in keys:
            raise InputError(f"{where}: unknown key; expected one of "
                             f"{', '.join([*keys, 'gauss_markov'])}")
        field, kind = keys[key]
        if field in kw:
            raise InputError(f"{where}: gives {field} a second time")
        kw[field] = _value(raw, kind, where)
    try:
        return models.AxisNoise(sensor, **kw)
    except InputError as exc:
        raise InputError(f"{label}: [{sensor}]: {exc}") from None


def from_spec(doc: Mapping[str, Any], label: str = "spec") -> models.NoiseModel:
    """A noise model from a parsed spec TOML (see the module docstring)."""
    unknown = set(doc) - {"name", "gyro", "accel", "notes"}
    if unknown:
        raise InputError(f"{label}: unknown top-level key(s) {sorted(unknown)}; expected "
                         f"name, notes, [gyro], [accel]")
    if "gyro" not in doc and "accel" not in doc:
        raise InputError(f"{label}: needs a [gyro] and/or an [accel] table")
    gyro = _spec_axis("gyro", doc.get("gyro", {}), label)
    accel = _spec_axis("accel", doc.get("accel", {}), label)
    name = doc.get("name", label)
    return models.NoiseModel.isotropic(gyro, accel, source=f"spec {name}")


def from_datasheet(name_or_path: str, **kw: Any) -> models.NoiseModel:
    """A noise model from a bundled datasheet name or a datasheet TOML path."""
    from imunoise.specs import datasheet

    return datasheet.to_noise_model(datasheet.load(name_or_path), **kw)


def _axis_order(names: list[str]) -> list[int]:
    """Channel indices ordered x, y, z by their name suffix (else as given)."""
    def key(i: int) -> tuple[int, int]:
        n = names[i].lower().rstrip("_ ")
        return ("xyz".find(n[-1]) if n and n[-1] in "xyz" else 3, i)
    return sorted(range(len(names)), key=key)


def from_analysis(doc: Mapping[str, Any], label: str = "analysis") -> models.NoiseModel:
    """A noise model from an ``imunoise analyze --json`` document.

    Per gyro/accel channel the filter model (white, Gauss-Markov terms, random walk,
    quantization) is used; B of the five-term fit is kept for reference only where the filter
    model has GM terms (which then realise it). A sensor needs 3 channels (x, y, z by name
    suffix) or 1 (applied to all axes). An analysis has no turn-on bias: it is left unknown.
    """
    chans = doc.get("channels")
    if not isinstance(chans, Mapping):
        raise InputError(f"{label}: not an imunoise analyze document (no 'channels')")
    axes: dict[str, list[models.AxisNoise]] = {}
    for sensor in ("gyro", "accel"):
        names = [n for n, c in chans.items() if isinstance(c, Mapping) and c.get("kind") == sensor]
        built = []
        for i in _axis_order(names):
            name = names[i]
            noise = chans[name].get("noise")
            if not isinstance(noise, Mapping) or "model" not in noise:
                raise InputError(f"{label}: channel {name!r} has no 'noise' block; write the "
                                 f"document with imunoise analyze --json")
            mdl = noise["model"]
            try:
                gms = tuple(models.GaussMarkov(float(g["sigma"]), float(g["tau_c"]))
                            for g in mdl.get("gauss_markov", []))
                built.append(models.AxisNoise(
                    sensor, white=float(mdl["white"]), random_walk=float(mdl["random_walk"]),
                    quantization=float(mdl.get("quantization", 0.0)), gauss_markov=gms,
                    bias_instability=float(noise.get("B", 0.0)) if gms else 0.0))
            except (KeyError, TypeError, ValueError) as exc:
                raise InputError(f"{label}: channel {name!r}: bad 'noise.model' block "
                                 f"({exc})") from None
        if len(built) == 1:
            built = built * 3
        if built and len(built) != 3:
            raise InputError(f"{label}: {len(built)} {sensor} channels; need 3 (x, y, z) or 1")
        axes[sensor] = built
    if not axes["gyro"] and not axes["accel"]:
        raise InputError(f"{label}: no gyro or accel channel")
    empty = {s: [models.AxisNoise(s)] * 3 for s in ("gyro", "accel")}
    g = axes["gyro"] or empty["gyro"]
    a = axes["accel"] or empty["accel"]
    return models.NoiseModel(gyro=(g[0], g[1], g[2]), accel=(a[0], a[1], a[2]),
                             source=f"analysis {doc.get('source', label)}")
