"""``imunoise datasheets [show NAME]``: the bundled datasheet library."""

from __future__ import annotations

import argparse
from typing import Any

from imunoise.cli._common import dumps
from imunoise.errors import ImunoiseError

__all__ = ["add_parser"]


def _cmd_datasheets(args: argparse.Namespace) -> int:
    from imunoise.specs import datasheet, datasheet_text

    if args.action is None:
        if args.name:
            raise ImunoiseError(f"datasheets: unexpected {args.name!r}; use "
                                f"'imunoise datasheets show {args.name}'")
        sheets = datasheet.all_datasheets()
        if args.json:
            print(dumps([d.summary_dict() for d in sheets]))
        else:
            print(datasheet_text.format_list(sheets))
        return 0
    if not args.name:
        raise ImunoiseError("datasheets show: give a datasheet NAME (see 'imunoise datasheets')")
    ds = datasheet.load(args.name)
    if args.json:
        doc = ds.to_dict()
        doc["noise_model"] = datasheet.to_noise_model(ds).to_dict()
        print(dumps(doc))
    else:
        print(datasheet_text.format_show(ds))
    return 0


def add_parser(sub: Any) -> None:
    """Add the ``datasheets`` command to the subparsers ``sub``."""
    d = sub.add_parser("datasheets", help="the bundled datasheet library: list, or show one",
                       description="List the bundled IMU datasheets, or show one with its "
                                   "printed and SI values and consistency warnings.")
    d.add_argument("action", nargs="?", choices=("show",), help="show one datasheet")
    d.add_argument("name", nargs="?", help="datasheet name (with 'show')")
    d.add_argument("--json", action="store_true", help="print JSON")
    d.set_defaults(func=_cmd_datasheets)
