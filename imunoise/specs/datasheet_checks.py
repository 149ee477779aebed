"""Consistency checks of :mod:`imunoise.specs.datasheet` (private): disagreements between figures.

:func:`check_sensor` compares the printed figures of one sensor of a sheet: duplicates of one
quantity, noise density × 60 vs ARW/VRW, output noise vs density over the stated bandwidth, and an
Allan floor implausibly far above the white noise. It reads only the attributes of the
:class:`~imunoise.specs.datasheet.PrintedValue` / :class:`~imunoise.specs.datasheet.SensorSheet` it
is given
and takes the thresholds as arguments, so this module never imports :mod:`imunoise.specs.datasheet`
at run time (which imports it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

from imunoise.constants import DEG, MICRO_G, MILLI_G
from imunoise.noise.models import FLICKER_FLOOR

if TYPE_CHECKING:
    from imunoise.specs.datasheet import PrintedValue, SensorSheet

__all__ = ["check_sensor", "g3"]


def g3(x: float) -> str:
    """``x`` with 3 significant digits (``%.3g``)."""
    return f"{x:.3g}"


def _disp(sensor: str, what: str, si: float) -> str:
    """A SI figure for a message: ``white`` in °/√h or m/s/√h (eqs. 133-138), ``density`` in
    °/s/√Hz or µg/√Hz, ``rate`` in °/s or mg."""
    if sensor == "gyro":
        return {"white": f"{g3(si / DEG * 60)} °/√h", "density": f"{g3(si / DEG)} °/s/√Hz",
                "rate": f"{g3(si / DEG)} °/s"}[what]
    return {"white": f"{g3(si * 60)} m/s/√h", "rate": f"{g3(si / MILLI_G)} mg",
            "density": f"{g3(si / MICRO_G)} µg/√Hz ({g3(si)} m/s²/√Hz)"}[what]


def _pct(ratio: float) -> str:
    return f"{round(abs(ratio - 1.0) * 100)} % {'higher' if ratio > 1 else 'lower'}"


def _shown(v: PrintedValue) -> str:
    return repr(v.printed) + (f" (read as {v.parse_as!r})" if v.parse_as else "")


def _tag(v: PrintedValue) -> str:
    return "" if v.axes == "xyz" else f" [{v.axes}]"


def check_sensor(model: str, sheet: SensorSheet, *, duplicate_tolerance: float,
                 conversion_tolerance: float, plausibility_factor: float,
                 neb_factors: Mapping[str, float]) -> list[str]:
    """Human-readable disagreements between the figures of one sensor.

    The checks and thresholds are those of :mod:`imunoise.specs.datasheet` (its module docstring and
    :data:`~imunoise.specs.datasheet.DUPLICATE_TOLERANCE`, ``CONVERSION_TOLERANCE``,
    ``PLAUSIBILITY_FACTOR``, ``NEB_FACTORS``), passed in by the caller.
    """
    s, out, head = sheet.sensor, [], f"{model} {sheet.sensor}"
    vals = [v for v in sheet.values if v.value_si > 0.0]

    def get(quantity: str) -> list[PrintedValue]:
        return [v for v in vals if v.quantity == quantity]

    for i, a in enumerate(vals):
        for b in vals[i + 1:]:
            same_col = a.column == b.column or "unspecified" in (a.column, b.column)
            if (a.quantity != b.quantity or not set(a.axes) & set(b.axes) or not same_col
                    or a.bandwidth_hz != b.bandwidth_hz):
                continue
            r = b.value_si / a.value_si
            if abs(r - 1.0) > duplicate_tolerance:
                ctx = [f"{v.column}; {v.conditions or v.label}" for v in (a, b)]
                out.append(f"{head}: two figures for {a.quantity.replace('_', ' ')}"
                           f"{_tag(a)}: {_shown(a)} ({ctx[0]}) vs {_shown(b)} ({ctx[1]}): "
                           f"the second is {_pct(r)}")
    rw_key = "arw" if s == "gyro" else "vrw"
    for nd in get("noise_density"):
        for rw in get(rw_key):
            r = nd.value_si / rw.value_si
            if set(nd.axes) & set(rw.axes) and abs(r - 1) > conversion_tolerance:
                out.append(f"{head}{_tag(nd)}: {nd.label.lower()} "
                           f"{_disp(s, 'density', nd.value_si)} × 60 = "
                           f"{_disp(s, 'white', nd.value_si)} vs printed {rw_key.upper()} "
                           f"{_disp(s, 'white', rw.value_si)} ({_pct(r)})")
    lo, hi = 1 / (1 + conversion_tolerance), math.sqrt(math.pi / 2) * (1 + conversion_tolerance)
    for on in get("output_noise"):
        bw = on.bandwidth_hz
        for nd in get("noise_density") if bw else ():
            if not bw or not set(on.axes) & set(nd.axes):
                continue
            r = on.value_si / (nd.value_si * math.sqrt(bw))
            kf = neb_factors.get(on.filter_shape)
            if kf is None:
                bad, assumed = not lo <= r <= hi, "filter not stated: √k from 1 (brick-wall) " \
                    "to 1.25 (single-pole)"
            else:
                bad = abs(r / math.sqrt(kf) - 1) > conversion_tolerance
                assumed = f"{on.filter_shape} filter, √k = {g3(math.sqrt(kf))}"
            if bad:
                out.append(f"{head}{_tag(on)}: output noise {_disp(s, 'rate', on.value_si)} rms "
                           f"over {g3(bw)} Hz [{on.column}] vs {nd.label.lower()} "
                           f"{_disp(s, 'density', nd.value_si)} [{nd.column}]: σ/(ND·√BW) = "
                           f"{g3(r)}, implied noise-equivalent-bandwidth factor k = {g3(r * r)} "
                           f"({assumed})")
    for b in get("bias_instability"):
        floor = b.value_si * (FLICKER_FLOOR if b.definition == "psd-coefficient" else 1.0)
        for w in get(rw_key) or get("noise_density"):
            if set(b.axes) & set(w.axes) and floor > plausibility_factor * w.value_si:
                out.append(f"{head}{_tag(b)}: bias instability {_shown(b)} puts the Allan "
                           f"floor at {_disp(s, 'rate', floor)}, {g3(floor / w.value_si)} × the "
                           f"white-noise Allan deviation at τ = 1 s implied by {_shown(w)} "
                           f"({_disp(s, 'rate', w.value_si)}); implausible - check the unit")
                break
    return out
