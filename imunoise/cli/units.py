"""``imunoise units``: a datasheet figure as printed, in SI."""

from __future__ import annotations

import argparse
import json
from typing import Any

__all__ = ["add_parser"]


def _cmd_units(args: argparse.Namespace) -> int:
    from imunoise.specs import units

    if args.json:
        q = units.parse(args.value, args.kind)
        doc = {"text": q.text, "kind": q.kind, "value_si": q.value_si, "si_unit": q.si_unit,
               "number": q.number, "unit_text": q.unit_text, "qualifiers": list(q.qualifiers),
               "alternatives": [{"unit": a.unit, "value": a.value}
                                for a in units.alternatives(q.value_si, q.kind)]}
        print(json.dumps(doc, indent=1, allow_nan=False, ensure_ascii=False))
    else:
        print(units.describe(args.value, args.kind))
    return 0


def add_parser(sub: Any) -> None:
    """Add the ``units`` command to the subparsers ``sub``."""
    u = sub.add_parser("units", help="read a datasheet figure as printed and convert it to SI",
                       description="Parse a value with its unit as vendors print it "
                                   "(e.g. \"0.15 deg/sqrt(hr)\", \"100 µg/√Hz rms\") for a "
                                   "given kind of quantity; print the SI value and the common "
                                   "alternative spellings.")
    u.add_argument("value", help="the figure as printed, quoted")
    u.add_argument("--kind", required=True,
                   help="arw, vrw, gyro_bias_instability, accel_bias_instability, rrw, "
                        "accel_random_walk, gyro_turn_on_bias, accel_turn_on_bias, "
                        "gyro_quantization, accel_quantization, gyro_rate_ramp, "
                        "accel_rate_ramp, scale_factor, correlation_time, ...")
    u.add_argument("--json", action="store_true", help="print JSON instead of text")
    u.set_defaults(func=_cmd_units)
