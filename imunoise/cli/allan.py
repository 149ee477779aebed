"""``imunoise allan``: the Allan family of every channel, with confidence intervals."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from imunoise.cli._common import (
    add_loader_options,
    add_stat_options,
    fmt,
    load_from_args,
    parse_taus,
    write_json,
)

__all__ = ["add_parser"]


def _print_tables(rec: Any, aset: Any, out: Any) -> None:
    from imunoise.pipeline import stat_unit

    print(f"# {rec.source}: {rec.n_samples} samples x {rec.n_channels} channels "
          f"at {rec.rate_hz:g} Hz ({rec.n_samples / rec.rate_hz:g} s)", file=out)
    for w in rec.warnings:
        print(f"# warning: {w}", file=out)
    for j, name in enumerate(rec.names):
        for res in aset:
            unit = stat_unit(res.stat, rec.units[j])
            print(f"\n{name} ({rec.kinds[j]}) {res.stat.upper()} [{unit}], "
                  f"{res.confidence:g} confidence", file=out)
            print(f"{'tau [s]':>11} {'m':>9} {'deviation':>11} {'ci_low':>11} "
                  f"{'ci_high':>11} {'edf':>10} {'alpha':>5}", file=out)
            for i in range(res.taus.size):
                print(f"{fmt(res.taus[i])} {int(res.m[i]):9d} {fmt(res.deviation[i, j])} "
                      f"{fmt(res.ci_low[i, j])} {fmt(res.ci_high[i, j])} "
                      f"{res.edf[i, j]:10.4g} {int(res.alpha[i, j]):5d}", file=out)


def _cmd_allan(args: argparse.Namespace) -> int:
    from imunoise.pipeline import allan_document
    from imunoise.stats import deviations as allan

    rec = load_from_args(args)
    stats = [s.strip().lower() for s in args.stats.split(",") if s.strip()]
    taus = parse_taus(args.taus)
    big = rec.n_samples * rec.n_channels * len(stats) > 5_000_000
    progress = None
    if big:
        def progress(frac: float) -> None:
            print(f"imunoise: allan {100 * frac:5.1f} % of channels done", file=sys.stderr,
                  flush=True)
    segments = getattr(rec, "segments", ((0, rec.n_samples),))
    if len(segments) > 1:
        print(f"imunoise: {len(segments)} gap-free segments; statistics pooled over them",
              file=sys.stderr)
    aset = allan.deviations(rec.data, rec.rate_hz, stats, taus=taus,
                            confidence=args.confidence, progress=progress,
                            segments=segments if len(segments) > 1 else None, edf=args.edf,
                            mode=args.mode)
    if args.json:
        write_json(allan_document(rec, aset), args.json)
    if args.json != "-":
        _print_tables(rec, aset, sys.stdout)
    return 0


def add_parser(sub: Any) -> None:
    """Add the ``allan`` command to the subparsers ``sub``."""
    a = sub.add_parser("allan", help="Allan-family deviations with confidence intervals",
                       description="Allan-family deviations of every channel of a static "
                                   "recording, with chi-square confidence intervals.")
    a.add_argument("recording", nargs="?",
                   help="recording file (CSV/TSV/text, .npy, .npz; default: bundled example)")
    add_loader_options(a)
    add_stat_options(a, "oadev")
    a.set_defaults(func=_cmd_allan)
