"""The batch job: several recordings analysed with the same options, then compared.

``POST /batches`` validates every uploaded file as ``POST /recordings`` does and stores each as
an ordinary recording (a *member*: every ``/recordings/{id}`` route works on it) with its own
job row, plus one row of kind ``"batch"`` whose *plan* lists the members and the analysis
options. Only the batch's job is run by the executors (the members' jobs are never dispatched
on their own, :meth:`imunoise.service.store.Store.queued_jobs`); it analyses every member —
recording each member's progress and outcome in the member's job — and then writes the batch's
result files:

* ``report.html`` — the comparison report (:func:`imunoise.report.compare_html.
  render_comparison`) of the members whose analysis succeeded, the failed ones listed;
* ``summary.json`` — per member its id, name, status and error, and the five-term N, B, K of
  every channel (SI and datasheet units).

A member that fails does not fail the batch; a batch whose every member failed fails, naming
them. Locally (:func:`run_local`) the members run one after another in the job's worker
process; on dask (:class:`imunoise.service.jobs.DaskExecutor`) every member is one task of
:func:`imunoise.service.worker.remote_member`, which ``imunoise analyze A B ...
--dask-scheduler`` runs too. :class:`AnalysisOptions` are the options of ``imunoise analyze``
that every member shares.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from imunoise.errors import ImunoiseError, InputError

__all__ = ["ANALYSIS_FIELDS", "BATCH_RESULT_FILES", "AnalysisOptions", "analysis_files",
           "compare_files", "finish", "member_summary", "run_local", "unique_labels"]

#: The analysis option fields of ``POST /batches`` and what each is (the command line's
#: ``imunoise analyze`` option of the same name).
ANALYSIS_FIELDS: dict[str, str] = {
    "stats": "comma-separated statistics: adev, oadev, mdev, tdev, hdev, ohdev, totdev",
    "taus": "octave, decade, all, N points per decade, or seconds t1,t2,..",
    "confidence": "two-sided confidence level of the intervals, 0 < c < 1",
    "fit_stat": "the statistic the noise terms are fitted to: oadev, adev or totdev",
    "edf": "EDF model of the intervals: greenhall, sampled or spectral (default: the "
           "mode's)",
    "mode": "interval model: imu or stable32 (default imu)",
}
#: The result files of a batch job.
BATCH_RESULT_FILES = ("report.html", "summary.json")

_STATS = ("adev", "oadev", "mdev", "tdev", "hdev", "ohdev", "totdev")


def _modes() -> tuple[str, ...]:
    """The interval models of :func:`imunoise.stats.deviations.deviations`."""
    from imunoise.stats import deviations

    return tuple(deviations.MODES)


def _edf_models() -> tuple[str, ...]:
    """The EDF models of :func:`imunoise.stats.deviations.deviations`."""
    from imunoise.stats import deviations

    return tuple(deviations.EDF_MODELS)


@dataclass(frozen=True)
class AnalysisOptions:
    """The options of :func:`imunoise.pipeline.analyze` a batch applies to every member.

    Attributes
    ----------
    stats : tuple of str
        Statistics to compute (the fit statistic is added).
    taus : str
        The averaging times as on the command line (``octave``, ``decade``, ``all``, points
        per decade, or seconds ``t1,t2,..``).
    confidence : float
        Two-sided confidence level of the intervals, in (0, 1).
    fit_stat : str
        ``oadev``, ``adev`` or ``totdev``.
    edf : str or None
        An EDF model of :func:`imunoise.stats.deviations.deviations` (``greenhall``,
        ``sampled``, ``spectral``); None: the library's default (the mode's).
    mode : str or None
        The interval model (``imu`` or ``stable32``); None: the library's default.
    """

    stats: tuple[str, ...] = ("oadev",)
    taus: str = "octave"
    confidence: float = 0.683
    fit_stat: str = "oadev"
    edf: str | None = None
    mode: str | None = None

    def __post_init__(self) -> None:
        for s in self.stats:
            if s not in _STATS:
                raise InputError(f"stats: unknown statistic {s!r}; expected "
                                 f"{', '.join(_STATS)}")
        if not self.stats:
            raise InputError(f"stats: expected {ANALYSIS_FIELDS['stats']}, got none")
        self.tau_grid()  # (raises naming the field)
        if not (math.isfinite(self.confidence) and 0.0 < self.confidence < 1.0):
            raise InputError(f"confidence: expected a level 0 < c < 1, got {self.confidence!r}")
        if self.fit_stat not in ("oadev", "adev", "totdev"):
            raise InputError(f"fit_stat: expected oadev, adev or totdev, got {self.fit_stat!r}")
        edfs = _edf_models()
        if self.edf is not None and self.edf not in edfs:
            raise InputError(f"edf: expected {', '.join(edfs)}, got {self.edf!r}")
        modes = _modes()
        if self.mode is not None and self.mode not in modes:
            raise InputError(f"mode: expected {' or '.join(modes)}, got {self.mode!r}")

    @classmethod
    def from_fields(cls, fields: Mapping[str, str]) -> AnalysisOptions:
        """The options of the text fields ``fields`` (names of :data:`ANALYSIS_FIELDS`;
        missing or empty: the default); InputError naming the field otherwise."""
        kw: dict[str, Any] = {}
        if fields.get("stats", "").strip():
            kw["stats"] = tuple(s.strip().lower() for s in fields["stats"].split(",")
                                if s.strip())
        if fields.get("taus", "").strip():
            kw["taus"] = fields["taus"].strip().lower()
        if fields.get("confidence", "").strip():
            try:
                kw["confidence"] = float(fields["confidence"])
            except ValueError:
                raise InputError(f"confidence: expected a level 0 < c < 1, got "
                                 f"{fields['confidence']!r}") from None
        for key in ("fit_stat", "edf", "mode"):
            if fields.get(key, "").strip():
                kw[key] = fields[key].strip().lower()
        return cls(**kw)

    def tau_grid(self) -> str | int | np.ndarray:
        """The ``taus`` argument of :func:`imunoise.pipeline.analyze` (s for a list)."""
        t = self.taus.strip().lower()
        if t in ("octave", "decade", "all"):
            return t
        if t.isdigit():
            if int(t) < 1:
                raise InputError(f"taus: points per decade must be >= 1, got {self.taus!r}")
            return int(t)
        try:
            values = np.array([float(v) for v in re.split(r"[\s,]+", t) if v])
        except ValueError:
            values = np.array([])
        if values.size == 0 or not np.all(np.isfinite(values)) or np.any(values <= 0):
            raise InputError(f"taus: expected {ANALYSIS_FIELDS['taus']}, got {self.taus!r}")
        return values

    def to_json(self) -> dict[str, Any]:
        """The options as a JSON object (stored with the batch, shipped to dask)."""
        return {"stats": list(self.stats), "taus": self.taus, "confidence": self.confidence,
                "fit_stat": self.fit_stat, "edf": self.edf, "mode": self.mode}

    @classmethod
    def from_json(cls, doc: Mapping[str, Any] | None) -> AnalysisOptions:
        """The options of :meth:`to_json`'s output (None or {}: the defaults)."""
        doc = dict(doc or {})
        if "stats" in doc:
            doc["stats"] = tuple(doc["stats"])
        return cls(**{k: v for k, v in doc.items() if k in ANALYSIS_FIELDS})

    def analyze(self, rec: Any, progress: Callable[[float], None] | None = None) -> Any:
        """:func:`imunoise.pipeline.analyze` of ``rec`` with these options."""
        from imunoise import pipeline

        extra: dict[str, Any] = {}  # (None: the library's default, not passed)
        if self.edf is not None:
            extra["edf"] = self.edf
        if self.mode is not None:
            extra["mode"] = self.mode
        return pipeline.analyze(rec, self.stats, taus=self.tau_grid(),
                                confidence=self.confidence, fit_stat=self.fit_stat,
                                progress=progress, **extra)


def analysis_files(rec: Any, options: AnalysisOptions | None = None, *,
                   report: bool = True, kalibr: bool = True, overlay: Any = None,
                   progress: Callable[[float], None] | None = None) -> dict[str, bytes]:
    """One recording's analysis as the service's result files (name → bytes).

    ``analysis.json`` always; ``report.html`` (with ``overlay``, an
    :class:`imunoise.report.Overlay`) when ``report``; ``kalibr.yaml`` when ``kalibr`` and the
    recording has gyro and accel channels. With the default options these are the files of
    an ordinary recording's analysis job (:func:`imunoise.service.worker.analyze_files`).
    """
    from imunoise import pipeline
    from imunoise import report as reports

    an = (options or AnalysisOptions()).analyze(rec, progress)
    files = {"analysis.json": json.dumps(an.to_dict(), allow_nan=False,
                                         ensure_ascii=False).encode("utf-8")}
    if report:
        files["report.html"] = reports.render(an, overlay=overlay).encode("utf-8")
    if kalibr:
        try:
            files["kalibr.yaml"] = pipeline.kalibr_yaml(an).encode("utf-8")
        except ImunoiseError:
            pass  # no gyro/accel channel: no imu.yaml
    return files


def unique_labels(names: Sequence[str]) -> list[str]:
    """``names`` with repeats made unique: the second "a.csv" is "a.csv (2)", and so on."""
    seen: set[str] = set()
    out = []
    for name in names:
        label, k = name, 1
        while label in seen:
            k += 1
            label = f"{name} ({k})"
        seen.add(label)
        out.append(label)
    return out


def member_summary(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The per-channel five-term N, B, K of an analysis document: SI values with their
    standard errors, and the same in datasheet units (``display``)."""
    from imunoise.report.compare_html import TERMS, comparison_rows

    out: dict[str, Any] = {}
    for row in comparison_rows([doc], ["-"]):
        block: dict[str, Any] = {"kind": row.kind, "unit": row.unit}
        display: dict[str, Any] = {}
        for t in TERMS:
            block[t], block[f"{t}_std"] = row.values[t], row.stds[t]
            v, s = row.display(t)
            display[t] = {"value": v, "std": s, "unit": row.display_units[t]}
        block["display"] = display
        out[row.channel] = block
    return out


def compare_files(name: str, members: Sequence[Mapping[str, Any]]) -> dict[str, bytes]:
    """The batch's result files from its members' outcomes.

    Parameters
    ----------
    name : str
        The batch's display name (the report's title).
    members : sequence of mapping
        Per member ``{"id", "name", "status", "error", "analysis"}`` (``analysis``: its
        document when it succeeded, else None).

    Raises
    ------
    InputError
        No member succeeded (the message names each member and its error).
    """
    from imunoise.report.compare_html import render_comparison

    ok = [m for m in members if m.get("analysis") is not None]
    failures = [(str(m["name"]), str(m.get("error") or m.get("status"))) for m in members
                if m.get("analysis") is None]
    if not ok:
        raise InputError("every recording of the batch failed: " + "; ".join(
            f"{n}: {e}" for n, e in failures))
    labels = [str(m["name"]) for m in ok]
    html = render_comparison([m["analysis"] for m in ok], labels,
                             title=f"IMU noise comparison: {name}", failures=failures)
    summary = {"name": name, "n_members": len(members), "n_succeeded": len(ok),
               "n_failed": len(failures),
               "members": [{"id": m["id"], "name": m["name"], "status": m["status"],
                            "error": m.get("error"),
                            "channels": (member_summary(m["analysis"]) if m.get("analysis")
                                         is not None else None)} for m in members]}
    return {"report.html": html.encode("utf-8"),
            "summary.json": json.dumps(summary, allow_nan=False,
                                       ensure_ascii=False).encode("utf-8")}


def finish(store: Any, batch_id: str) -> None:
    """Write the batch's result files from its members' stored analyses (all files or
    none); InputError when no member succeeded."""
    from imunoise.service.worker import write_results

    plan = store.recording_options(batch_id)
    members = []
    for m in plan.get("members", []):
        job = store.get_job(m["job_id"])
        doc = None
        status = "deleted" if job is None else str(job["status"])
        if status == "succeeded":
            try:
                doc = json.loads((store.result_dir(m["id"]) / "analysis.json")
                                 .read_text(encoding="utf-8"))
            except FileNotFoundError:
                status = "deleted"
        members.append({"id": m["id"], "name": m["name"], "status": status,
                        "error": None if job is None else job["error"], "analysis": doc})
    files = compare_files(str(plan.get("name", "batch")), members)
    write_results(store, batch_id, files, BATCH_RESULT_FILES)


def run_local(store: Any, batch_id: str, progress: Callable[[float], None]) -> None:
    """A batch job in a local worker process: every member whose job is still queued is
    analysed in turn (its job started, its result files written, its outcome recorded: a
    failing member fails alone), then :func:`finish`."""
    from imunoise.service.worker import (
        _describe_error,
        _throttled,
        load_validated,
        write_results,
    )

    plan = store.recording_options(batch_id)
    options = AnalysisOptions.from_json(plan.get("analysis"))
    members = list(plan.get("members", []))
    for k, m in enumerate(members):
        if not store.start_job(m["job_id"]):
            continue  # finished in an earlier attempt (or deleted): its result stands
        job_id = m["job_id"]

        def member_progress(frac: float, k: int = k, job_id: str = job_id) -> None:
            progress((k + frac) / len(members))
            try:
                store.set_progress(job_id, frac)
            except Exception:  # best effort
                pass

        try:
            rec = load_validated(store.data_path(m["id"]))
            try:
                files = analysis_files(rec, options, progress=_throttled(member_progress))
            finally:
                close = getattr(rec, "close", None)  # a member stored streamed
                if close is not None:
                    close()
            write_results(store, m["id"], files)
        except Exception as exc:
            store.finish_job(job_id, "failed", _describe_error(exc))
            continue
        store.finish_job(job_id, "succeeded")
    finish(store, batch_id)
