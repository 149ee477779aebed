"""Text views of datasheets for the command line (an adapter over
:mod:`imunoise.specs.datasheet`)."""

from __future__ import annotations

import textwrap
from collections.abc import Iterable, Sequence
from typing import Any

from imunoise.specs.datasheet import Datasheet, to_noise_model

__all__ = ["format_list", "format_show", "summary_rows"]


def summary_rows(ds: Datasheet) -> list[dict[str, Any]]:
    """One row per printed figure: sensor, quantity, axes, printed text and SI value."""
    return [{"sensor": sh.sensor, "quantity": v.quantity, "axes": v.axes, "printed": v.printed,
             "label": v.label, "column": v.column, "conditions": v.conditions,
             "value_si": v.value_si, "si_unit": v.si_unit, "kind": v.kind, "status": v.status}
            for sh in (ds.gyro, ds.accel) for v in sh.values]


def _table_text(rows: Sequence[Sequence[str]]) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]


def format_list(datasheets: Iterable[Datasheet]) -> str:
    """Plain-text table of datasheets (name, manufacturer, model, grade, status, warnings)."""
    rows = [("NAME", "MANUFACTURER", "MODEL", "GRADE", "STATUS", "WARNINGS")]
    rows += [(d.name, d.manufacturer, d.model, d.grade, d.status, str(len(d.warnings)))
             for d in datasheets]
    return "\n".join(_table_text(rows))


def _opt(x: float | None) -> str:
    return "-" if x is None else f"{x:.4g}"


def format_show(ds: Datasheet) -> str:
    """Human-readable page of one datasheet: metadata, printed vs SI values, warnings, model."""
    lines = [f"{ds.model} ({ds.manufacturer}), grade {ds.grade}, status {ds.status}",
             f"document: {ds.document}", f"revision: {ds.revision}", f"source:   {ds.source}",
             f"file:     {ds.file}"]
    for sh in (ds.gyro, ds.accel):
        lines += ["", f"[{sh.sensor}]"]
        rows = [("QUANTITY", "AXES", "PRINTED", "COLUMN", "SI", "LABEL / CONDITIONS")]
        rows += [(v.quantity, v.axes, v.printed, v.column, f"{v.value_si:.6g} {v.si_unit}",
                  v.label + (f" ({v.conditions})" if v.conditions else "")
                  + ("" if v.status == ds.status else f" [{v.status}]")) for v in sh.values]
        lines += _table_text(rows)
        lines += [f"missing: {', '.join(sh.missing) or '-'}",
                  f"unread:  {', '.join(sh.unread) or '-'}"]
    model = to_noise_model(ds)
    lines += ["", "noise model (SI; N rad/√s or m/s/√s, B rad/s or m/s², K per √s):"]
    for s in ("gyro", "accel"):
        for axis, a in zip("xyz", getattr(model, s), strict=True):
            lines.append(f"  {s} {axis}: N={a.white:.4g} B={a.bias_instability:.4g} "
                         f"K={a.random_walk:.4g} turn-on={_opt(a.turn_on_bias)} "
                         f"SF={_opt(a.scale_factor)}")
    lines += ["", "warnings:" if ds.warnings else "warnings: none"]
    lines += [textwrap.fill(w, 100, initial_indent="  - ", subsequent_indent="    ")
              for w in ds.warnings]
    if ds.notes:
        lines += ["", "notes:", textwrap.fill(" ".join(ds.notes.split()), 100,
                                              initial_indent="  ", subsequent_indent="  ")]
    return "\n".join(lines)
