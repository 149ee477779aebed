"""The comparison report of several recordings: one self-contained HTML file (Plotly).

:func:`render_comparison` takes the analyses of several recordings (a rack of IMUs of one
model, say) and draws, per sensor kind and axis, every recording's fit statistic (the
deviation the noise terms were fitted to, OADEV by default) with its confidence band on one
log-log plot; a table lists the five-term fit's N, B, K of every recording and channel with
their ±1σ in datasheet units (gyro °/√h, °/h, °/h/√h; accel m/s/√h, µg, m/s/h/√h, the units of
:data:`imunoise.report.html.DISPLAY`; other channels in SI), and a second table their spread
across the recordings (mean, sample standard deviation, min, max). Recordings whose analysis
failed can be listed with their error.

An analysis is an :class:`imunoise.pipeline.Analysis` or its JSON document
(``Analysis.to_dict()``, the stored ``analysis.json`` of the service): both are read through
the document, so the CLI (which holds the analyses) and the service (which holds the stored
documents) draw the same report. Axes are matched by position: the first gyro channel of every
recording is one axis, the second another, and so on. Every user-supplied string is
HTML-escaped; the figure specifications are embedded as JSON (:mod:`imunoise.report.page`).
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from imunoise import __version__
from imunoise.errors import InputError
from imunoise.report import page
from imunoise.report.html import DISPLAY

__all__ = ["TERMS", "ComparisonRow", "Spread", "comparison_rows", "comparison_specs",
           "render_comparison", "spread_rows"]

#: The terms compared: white noise N, bias instability B, random walk K.
TERMS = ("N", "B", "K")

_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b",
           "#e377c2", "#7f7f7f", "#bcbd22"]


@dataclass(frozen=True)
class ComparisonRow:
    """One recording's channel: its five-term N, B, K and their standard errors.

    ``values`` and ``stds`` map "N", "B", "K" to SI values (channel unit U: N U/√Hz, B U,
    K U/√s); ``factors`` and ``display_units`` give the datasheet unit of each
    (``display = value * factor``; SI, factor 1, for a channel that is neither gyro nor accel).
    """

    label: str
    channel: str
    kind: str
    axis: int
    unit: str
    values: Mapping[str, float]
    stds: Mapping[str, float]
    factors: Mapping[str, float]
    display_units: Mapping[str, str]

    def display(self, term: str) -> tuple[float, float]:
        """``(value, std)`` of ``term`` in its datasheet unit."""
        f = self.factors[term]
        return self.values[term] * f, self.stds[term] * f


@dataclass(frozen=True)
class Spread:
    """One axis and term across the recordings, in the datasheet unit ``unit``.

    ``std`` is the sample standard deviation (n − 1; None for one recording).
    """

    kind: str
    axis: int
    channels: tuple[str, ...]
    term: str
    unit: str
    n: int
    mean: float
    std: float | None
    min: float
    max: float


def _document(an: Any) -> Mapping[str, Any]:
    if isinstance(an, Mapping):
        return an
    to_dict = getattr(an, "to_dict", None)
    if to_dict is None:
        raise InputError(f"expected an Analysis or its JSON document, got {type(an).__name__}")
    doc: Mapping[str, Any] = to_dict()
    return doc


def _documents(analyses: Sequence[Any], labels: Sequence[str]) -> list[Mapping[str, Any]]:
    if len(analyses) != len(labels):
        raise InputError(f"labels: {len(labels)} labels for {len(analyses)} analyses")
    return [_document(a) for a in analyses]


def _axes(doc: Mapping[str, Any]) -> list[tuple[str, str, int, Mapping[str, Any]]]:
    """``(name, kind, axis, block)`` of the document's channels (axis: position in kind)."""
    seen: dict[str, int] = {}
    out = []
    for name, block in dict(doc.get("channels", {})).items():
        kind = str(block.get("kind", "other"))
        kind = kind if kind in ("gyro", "accel") else "other"
        out.append((str(name), kind, seen.get(kind, 0), block))
        seen[kind] = seen.get(kind, 0) + 1
    return out


def _units(kind: str, unit: str) -> tuple[dict[str, float], dict[str, str]]:
    si = {"N": f"{unit}/√Hz", "B": unit, "K": f"{unit}/√s"}
    factors, labels = {}, {}
    for term in TERMS:
        disp = DISPLAY.get(kind, {}).get(term)
        factors[term] = 1.0 if disp is None else disp.factor
        labels[term] = si[term] if disp is None else disp.label
    return factors, labels


def comparison_rows(analyses: Sequence[Any], labels: Sequence[str]) -> tuple[ComparisonRow, ...]:
    """The N, B, K of every recording (``labels[i]`` names ``analyses[i]``) and channel.

    Parameters
    ----------
    analyses : sequence of Analysis or mapping
        Analyses (:func:`imunoise.pipeline.analyze`) or their JSON documents.
    labels : sequence of str
        One display name per analysis.
    """
    rows = []
    for label, doc in zip(labels, _documents(analyses, labels), strict=True):
        for name, kind, axis, block in _axes(doc):
            noise = block.get("noise")
            if not noise:
                continue
            unit = str(block.get("unit", ""))
            factors, units = _units(kind, unit)
            rows.append(ComparisonRow(
                label=str(label), channel=name, kind=kind, axis=axis, unit=unit,
                values={t: float(noise[t]) for t in TERMS},
                stds={t: float(noise[f"{t}_std"]) for t in TERMS},
                factors=factors, display_units=units))
    return tuple(rows)


def spread_rows(rows: Sequence[ComparisonRow]) -> tuple[Spread, ...]:
    """Per sensor kind, axis and term: the spread of the fitted values across recordings
    (datasheet units), in the order the axes first appear."""
    groups: dict[tuple[str, int], list[ComparisonRow]] = {}
    for r in rows:
        groups.setdefault((r.kind, r.axis), []).append(r)
    out = []
    for (kind, axis), members in groups.items():
        channels = tuple(dict.fromkeys(r.channel for r in members))
        for term in TERMS:
            vals = [r.display(term)[0] for r in members]
            vals = [v for v in vals if math.isfinite(v)]
            if not vals:
                continue
            n = len(vals)
            mean = math.fsum(vals) / n
            std = (math.sqrt(math.fsum((v - mean) ** 2 for v in vals) / (n - 1))
                   if n > 1 else None)
            out.append(Spread(kind, axis, channels, term, members[0].display_units[term], n,
                              mean, std, min(vals), max(vals)))
    return tuple(out)


def _finite(values: Any) -> list[float | None]:
    out: list[float | None] = []
    for v in values:
        fv = None if v is None else float(v)
        out.append(fv if fv is not None and math.isfinite(fv) and fv > 0 else None)
    return out


def comparison_specs(analyses: Sequence[Any], labels: Sequence[str]) -> list[dict[str, Any]]:
    """Plotly figure dicts, one per sensor kind and axis (``kind`` "gyro_axis1", ...): per
    recording its fit statistic's deviation (``meta`` "measured") and interval band
    (``meta`` "ci"), the trace's ``legendgroup`` the recording's label."""
    docs = _documents(analyses, labels)
    figs: dict[tuple[str, int], dict[str, Any]] = {}
    for i, (label, doc) in enumerate(zip(labels, docs, strict=True)):
        stat = str(doc.get("fit_stat", "oadev"))
        col = _COLORS[i % len(_COLORS)]
        for name, kind, axis, block in _axes(doc):
            res = dict(block.get("stats", {})).get(stat)
            if res is None:
                continue
            fig = figs.setdefault((kind, axis), {
                "kind": f"{kind}_axis{axis + 1}", "data": [], "channels": [], "stats": [],
                "unit": str(block.get("unit", "")),
                "confidence": doc.get("confidence")})
            fig["channels"].append(name)
            fig["stats"].append(stat.upper())
            taus = _finite(res["tau"])
            lo, hi = _finite(res["ci_low"]), _finite(res["ci_high"])
            fig["data"].append({
                "type": "scatter", "mode": "lines", "x": taus + taus[::-1],
                "y": hi + lo[::-1], "name": f"{label} interval", "fill": "toself",
                "line": {"width": 0}, "fillcolor": col, "opacity": 0.15, "hoverinfo": "skip",
                "legendgroup": str(label), "showlegend": False, "meta": "ci"})
            fig["data"].append({
                "type": "scatter", "mode": "lines+markers", "x": taus,
                "y": _finite(res["deviation"]), "name": f"{label}: {name} {stat.upper()}",
                "line": {"color": col}, "legendgroup": str(label), "meta": "measured"})
    out = []
    for (kind, axis), fig in figs.items():
        channels = "/".join(dict.fromkeys(fig["channels"]))
        stats = "/".join(dict.fromkeys(fig["stats"]))
        conf = fig["confidence"]
        ci = f" with {100 * float(conf):.1f} % intervals" if conf is not None else ""
        out.append({
            "kind": fig["kind"], "data": fig["data"],
            "layout": {
                "title": {"text": f"{kind} axis {axis + 1} ({channels}): {stats}{ci}, "
                                  f"{len(fig['channels'])} recordings"},
                "xaxis": {"type": "log", "title": {"text": "τ [s]"}, "exponentformat": "power"},
                "yaxis": {"type": "log", "title": {"text": f"deviation [{fig['unit']}]"},
                          "exponentformat": "power"},
                "hovermode": "closest", "legend": {"groupclick": "togglegroup"},
            }})
    return out


def _num(v: float | None) -> str:
    if v is None or not math.isfinite(v):
        return "–"
    return f"{v:.4g}"


def render_comparison(analyses: Sequence[Any], labels: Sequence[str], title: str | None = None,
                      failures: Sequence[tuple[str, str]] = ()) -> str:
    """The self-contained HTML comparison report of several recordings' analyses.

    Parameters
    ----------
    analyses : sequence of Analysis or mapping
        The analyses (or their JSON documents) to compare.
    labels : sequence of str
        One display name per analysis (escaped here).
    title : str, optional
        The page's title (default: "IMU noise comparison: n recordings").
    failures : sequence of (str, str)
        Recordings whose analysis failed: ``(name, error)``, listed with their error.
    """
    esc = html.escape
    rows = comparison_rows(analyses, labels)
    heading = title or f"IMU noise comparison: {len(analyses)} recordings"
    docs = _documents(analyses, labels)
    parts = [*page.head(heading), f"<h1>{esc(heading)}</h1>",
             f"<p>{len(analyses)} recordings compared; imunoise {esc(__version__)}. Noise "
             "terms: the five-term fit, ± 1 standard error, in datasheet units.</p>",
             "<h2>Recordings</h2><table><tr><th>recording</th><th>source</th><th>rate [Hz]</th>"
             "<th>samples</th><th>duration [s]</th><th>fit statistic</th><th>warnings</th>"
             "</tr>"]
    for label, doc in zip(labels, docs, strict=True):
        rate = float(doc.get("rate_hz") or 0.0)
        n = int(doc.get("n_samples") or 0)
        warns = len(doc.get("warnings", ())) + sum(
            len(dict(b.get("noise") or {}).get("warnings", ()))
            for b in dict(doc.get("channels", {})).values())
        parts.append(f"<tr><td>{esc(str(label))}</td><td>{esc(str(doc.get('source', '')))}</td>"
                     f"<td>{rate:g}</td><td>{n}</td><td>{_num(n / rate if rate else None)}</td>"
                     f"<td>{esc(str(doc.get('fit_stat', '')).upper())}</td><td>{warns}</td></tr>")
    parts.append("</table>")
    if failures:
        parts.append("<h2>Failed recordings</h2><ul>")
        parts += [f"<li class=\"w\">{esc(name)}: {esc(err)}</li>" for name, err in failures]
        parts.append("</ul>")
    for i, fig in enumerate(comparison_specs(analyses, labels)):
        parts += [f"<h2>{esc(fig['layout']['title']['text'])}</h2>",
                  *page.figure(i, fig["kind"], fig)]
    parts.append("<h2>Noise terms per recording</h2><table class=\"terms\"><tr>"
                 "<th>recording</th><th>channel</th><th>kind</th>"
                 + "".join(f"<th>{t}</th><th>± σ</th><th>unit</th>" for t in TERMS) + "</tr>")
    for r in sorted(rows, key=lambda r: ({"gyro": 0, "accel": 1}.get(r.kind, 2), r.axis)):
        cells = "".join(f"<td>{_num(r.display(t)[0])}</td><td>{_num(r.display(t)[1])}</td>"
                        f"<td>{esc(r.display_units[t])}</td>" for t in TERMS)
        parts.append(f"<tr><td>{esc(r.label)}</td><td>{esc(r.channel)}</td>"
                     f"<td>{esc(r.kind)}</td>{cells}</tr>")
    parts.append("</table><h2>Spread across recordings</h2><table class=\"spread\"><tr>"
                 "<th>kind</th><th>axis</th><th>channels</th><th>term</th><th>n</th>"
                 "<th>mean</th><th>std</th><th>std/mean</th><th>min</th><th>max</th>"
                 "<th>unit</th></tr>")
    for s in spread_rows(rows):
        rel = None if s.std is None or s.mean == 0 else s.std / abs(s.mean)
        parts.append(f"<tr><td>{esc(s.kind)}</td><td>{s.axis + 1}</td>"
                     f"<td>{esc('/'.join(s.channels))}</td><td>{s.term}</td><td>{s.n}</td>"
                     f"<td>{_num(s.mean)}</td><td>{_num(s.std)}</td><td>{_num(rel)}</td>"
                     f"<td>{_num(s.min)}</td><td>{_num(s.max)}</td><td>{esc(s.unit)}</td></tr>")
    parts.append("</table>")
    return page.close(parts)
