"""``imunoise analyze A B C ...``: several recordings with the same options, and a comparison.

Every recording is loaded with the same loader options and analysed with the same analysis
options (:class:`imunoise.service.batchjob.AnalysisOptions`), in parallel: over this machine's
cores with a process pool (``--jobs``), or on a dask.distributed cluster
(``--dask-scheduler ADDRESS``: each recording is loaded here and analysed by
:func:`imunoise.service.worker.remote_member`, the job function of the service's batch
members). Per recording, into ``--out-dir``: ``<stem>.json`` (the ``--json`` document of a
single analysis), with ``--each-kalibr`` ``<stem>.kalibr.yaml`` and with ``--each-report``
``<stem>.html``; stems that collide get ``-2``, ``-3``, ... A summary table (recording,
channel, N, B, K ± 1σ in datasheet units) is printed; ``--report`` writes the comparison
report (:func:`imunoise.report.compare_html.render_comparison`) and ``--json`` a summary
document. A recording that fails is reported by name with its error, the others are kept; the
exit status is then 1.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from imunoise.errors import ImunoiseError

__all__ = ["Outcome", "output_stems", "run"]

#: The loader options of the command line (the attributes of ``add_loader_options``).
LOADER_ATTRS = ("rate", "time_column", "time_unit", "columns", "gyro_unit", "accel_unit",
                "units", "kinds", "gaps", "topic")


def _outcome(label: str, stem: str, files: dict[str, bytes], error: str | None) -> Outcome:
    # (the loader's messages begin with the file's name; the label names it already)
    if error is not None:
        error = error.removeprefix(f"{label}: ").removeprefix(f"{Path(label).name}: ")
    return Outcome(label, stem, files, error)


@dataclass(frozen=True)
class Outcome:
    """One recording's result: its label and output stem, and either its result files
    (name → bytes: ``analysis.json``, optionally ``report.html`` and ``kalibr.yaml``) or its
    error message."""

    label: str
    stem: str
    files: dict[str, bytes] = field(default_factory=dict)
    error: str | None = None

    @property
    def document(self) -> dict[str, Any]:
        """The analysis document (``analysis.json``)."""
        doc: dict[str, Any] = json.loads(self.files["analysis.json"])
        return doc


def output_stems(paths: Sequence[str]) -> list[str]:
    """File-name stems of ``paths`` (``a/imu.csv.gz`` → ``imu``), unique: a repeated stem gets
    ``-2``, ``-3``, ... (never one that another path has as its own stem)."""
    bases = []
    for p in paths:
        name = Path(p.rstrip("/\\")).name or "recording"
        if name.lower().endswith(".gz"):
            name = name[:-3]
        stem = Path(name).stem if Path(name).suffix else name
        bases.append(re.sub(r"[^\w.+-]", "_", stem) or "recording")
    taken = set(bases)
    seen: set[str] = set()
    out = []
    for stem in bases:
        candidate, k = stem, 1
        while candidate in seen or (candidate != stem and candidate in taken):
            k += 1
            candidate = f"{stem}-{k}"
        seen.add(candidate)
        out.append(candidate)
    return out


def _loader_args(args: argparse.Namespace, path: str) -> argparse.Namespace:
    return argparse.Namespace(recording=path, **{a: getattr(args, a, None)
                                                 for a in LOADER_ATTRS})


def _describe(exc: BaseException) -> str:
    if isinstance(exc, ImunoiseError):
        return str(exc)
    if isinstance(exc, FileNotFoundError):
        return f"no such file: {exc.filename}"
    if isinstance(exc, OSError):
        return f"cannot read {exc.filename}: {exc.strerror}"
    return f"internal error: {type(exc).__name__}: {exc}"


def _analyze_one(loader: argparse.Namespace, options: dict[str, Any], report: bool,
                 kalibr: bool, datasheet: str | None) -> tuple[dict[str, bytes], str | None]:
    """Load and analyse one recording (in a pool process): (files, None) or ({}, error)."""
    from imunoise.cli._common import load_from_args
    from imunoise.service.batchjob import AnalysisOptions, analysis_files

    try:
        from imunoise.report import overlay_from_datasheet

        overlay = overlay_from_datasheet(datasheet) if (report and datasheet) else None
        rec = load_from_args(loader)
        return analysis_files(rec, AnalysisOptions.from_json(options), report=report,
                              kalibr=kalibr, overlay=overlay), None
    except Exception as exc:
        return {}, _describe(exc)


def _options(args: argparse.Namespace) -> Any:
    from imunoise.service.batchjob import AnalysisOptions

    stats = tuple(s.strip().lower() for s in args.stats.split(",") if s.strip())
    try:
        return AnalysisOptions(stats=stats, taus=args.taus, confidence=args.confidence,
                               fit_stat=args.fit_stat, edf=getattr(args, "edf", None),
                               mode=getattr(args, "mode", None))
    except ImunoiseError as exc:
        key, _, rest = str(exc).partition(": ")
        raise ImunoiseError(f"--{key.replace('_', '-')}: {rest}") from None


def _default_jobs() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _progress(k: int, n: int, o: Outcome) -> None:
    what = "analysed" if o.error is None else f"failed: {o.error}"
    print(f"imunoise: [{k}/{n}] {o.label}: {what}", file=sys.stderr, flush=True)


def _run_pool(args: argparse.Namespace, paths: list[str], labels: list[str],
              stems: list[str], options: dict[str, Any]) -> list[Outcome]:
    jobs = max(1, min(len(paths), args.jobs or _default_jobs()))
    call = [(_loader_args(args, p), options, args.each_report, args.each_kalibr,
             args.datasheet) for p in paths]
    outcomes: list[Outcome | None] = [None] * len(paths)
    if jobs == 1:
        for i, a in enumerate(call):
            files, err = _analyze_one(*a)
            outcomes[i] = _outcome(labels[i], stems[i], files, err)
            _progress(i + 1, len(paths), outcomes[i])  # type: ignore[arg-type]
        return [o for o in outcomes if o is not None]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        futs = {pool.submit(_analyze_one, *a): i for i, a in enumerate(call)}
        for k, fut in enumerate(as_completed(futs), start=1):
            i = futs[fut]
            try:
                files, err = fut.result()
            except Exception as exc:  # the process died (killed, out of memory)
                files, err = {}, f"the worker process failed: {_describe(exc)}"
            outcomes[i] = _outcome(labels[i], stems[i], files, err)
            _progress(k, len(paths), outcomes[i])  # type: ignore[arg-type]
    return [o for o in outcomes if o is not None]


def _run_dask(args: argparse.Namespace, paths: list[str], labels: list[str],
              stems: list[str], options: dict[str, Any]) -> list[Outcome]:
    import warnings

    from imunoise import recording
    from imunoise.cli._common import load_from_args
    from imunoise.service.worker import remote_member, validated_bytes

    try:
        from distributed import Client
    except ImportError:
        raise ImunoiseError("--dask-scheduler needs the 'distributed' package "
                            "(pip install distributed)") from None
    try:
        client = Client(args.dask_scheduler, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ImunoiseError(f"--dask-scheduler {args.dask_scheduler}: cannot connect: "
                            f"{exc}") from None
    outcomes: list[Outcome | None] = [None] * len(paths)
    done = 0
    try:
        futs = {}
        for i, p in enumerate(paths):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", recording.RecordingWarning)
                    npz = validated_bytes(load_from_args(_loader_args(args, p)))
            except Exception as exc:  # a file that does not load: reported, the rest go on
                outcomes[i] = _outcome(labels[i], stems[i], {}, _describe(exc))
                done += 1
                _progress(done, len(paths), outcomes[i])  # type: ignore[arg-type]
                continue
            fut = client.submit(remote_member, labels[i], npz, options,
                                report=args.each_report, kalibr=args.each_kalibr,
                                datasheet=args.datasheet, pure=False, retries=0)
            futs[fut] = i
        for fut, i in futs.items():  # (in order; the tasks run at once on the cluster)
            try:
                out = fut.result()
            except Exception as exc:  # the task died with its worker
                out = {"status": "failed", "error": f"dask task failed: "
                                                    f"{type(exc).__name__}: {exc}"}
            if out.get("status") == "succeeded":
                outcomes[i] = _outcome(labels[i], stems[i], dict(out["files"]), None)
            else:
                outcomes[i] = _outcome(labels[i], stems[i], {}, str(out.get("error")))
            done += 1
            _progress(done, len(paths), outcomes[i])  # type: ignore[arg-type]
    finally:
        client.close()
    return [o for o in outcomes if o is not None]


def _write(path: Path, data: bytes | str) -> None:
    if isinstance(data, str):
        path.write_text(data, encoding="utf-8")
    else:
        path.write_bytes(data)


def _fmt(v: float, s: float, unit: str) -> str:
    return f"{v:.4g} ± {s:.2g} {unit}"


def _print_table(outcomes: Sequence[Outcome], fit_stat: str, out: Any) -> None:
    from imunoise.report.compare_html import TERMS, comparison_rows

    ok = [o for o in outcomes if o.error is None]
    print(f"# {len(outcomes)} recordings: {len(ok)} analysed, {len(outcomes) - len(ok)} "
          f"failed; five-term fit to {fit_stat.upper()}, ± 1 standard error, datasheet units",
          file=out)
    rows = comparison_rows([o.document for o in ok], [o.label for o in ok])
    table: list[tuple[str, ...]] = [("recording", "channel", *TERMS)]
    table += [(r.label, r.channel, *(_fmt(*r.display(t), r.display_units[t]) for t in TERMS))
              for r in rows]
    widths = [max(len(row[c]) for row in table) for c in range(len(table[0]))]
    for row in table:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip(),
              file=out)
    for o in outcomes:
        if o.error is not None:
            print(f"# failed: {o.label}: {o.error}", file=out)


def run(args: argparse.Namespace) -> int:
    """``imunoise analyze`` of several recordings (``args.recording`` a list of paths)."""
    from imunoise.cli._common import dumps, write_json
    from imunoise.service.batchjob import member_summary, unique_labels

    paths = [str(p) for p in args.recording]
    if not paths:
        from imunoise import recording

        paths = [str(recording.example_path())]
    if args.kalibr:
        raise ImunoiseError("--kalibr IMU_YAML writes one file: with several recordings use "
                            "--out-dir DIR --each-kalibr (DIR/<stem>.kalibr.yaml)")
    if (args.each_kalibr or args.each_report) and not args.out_dir:
        raise ImunoiseError("--each-kalibr and --each-report write into --out-dir DIR: give "
                            "--out-dir")
    if args.jobs is not None and args.jobs < 1:
        raise ImunoiseError(f"--jobs: expected a number of processes >= 1, got {args.jobs}")
    options = _options(args)
    out_dir = Path(args.out_dir) if args.out_dir else None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    labels = unique_labels(paths)
    stems = output_stems(paths)
    runner = _run_dask if args.dask_scheduler else _run_pool
    outcomes = runner(args, paths, labels, stems, options.to_json())
    written: dict[str, dict[str, str]] = {}
    if out_dir is not None:
        for o in outcomes:
            if o.error is not None:
                continue
            names = {"analysis.json": f"{o.stem}.json", "report.html": f"{o.stem}.html",
                     "kalibr.yaml": f"{o.stem}.kalibr.yaml"}
            written[o.label] = {}
            for key, data in o.files.items():
                target = out_dir / names[key]
                # the analysis document as ``imunoise analyze --json`` writes it
                _write(target, dumps(o.document) + "\n" if key == "analysis.json" else data)
                written[o.label][key] = str(target)
            if args.each_kalibr and "kalibr.yaml" not in o.files:
                print(f"imunoise: {o.label}: no Kalibr imu.yaml (it needs gyro and accel "
                      "channels)", file=sys.stderr)
        print(f"imunoise: wrote {sum(len(w) for w in written.values())} files into {out_dir}",
              file=sys.stderr)
    ok = [o for o in outcomes if o.error is None]
    failures = [(o.label, o.error) for o in outcomes if o.error is not None]
    if args.report:
        from imunoise.report.compare_html import render_comparison

        Path(args.report).write_text(render_comparison(
            [o.document for o in ok], [o.label for o in ok], failures=failures),
            encoding="utf-8")
        print(f"imunoise: wrote {args.report}", file=sys.stderr)
    if args.json:
        write_json({"fit_stat": options.fit_stat, "options": options.to_json(),
                    "n_recordings": len(outcomes), "n_failed": len(failures),
                    "recordings": [{"recording": o.label, "path": p, "stem": o.stem,
                                    "status": "failed" if o.error else "succeeded",
                                    "error": o.error, "files": written.get(o.label, {}),
                                    "channels": (member_summary(o.document) if o.error is None
                                                 else None)}
                                   for o, p in zip(outcomes, paths, strict=True)]}, args.json)
    if args.json != "-":
        _print_table(outcomes, options.fit_stat, sys.stdout)
    for label, err in failures:
        print(f"imunoise: error: {label}: {err}", file=sys.stderr)
    return 1 if failures else 0


def add_options(z: argparse.ArgumentParser) -> None:
    """The options of ``imunoise analyze`` for several recordings."""
    g = z.add_argument_group("several recordings (imunoise analyze A B C ...)")
    g.add_argument("--out-dir", metavar="DIR",
                   help="write each recording's analysis as DIR/<stem>.json (stems that "
                        "collide get -2, -3, ...); also with one recording")
    g.add_argument("--each-kalibr", action="store_true",
                   help="also write each recording's Kalibr imu.yaml as DIR/<stem>.kalibr.yaml")
    g.add_argument("--each-report", action="store_true",
                   help="also write each recording's HTML report as DIR/<stem>.html")
    g.add_argument("--jobs", type=int, metavar="N",
                   help="recordings analysed at once, one process each (default: the "
                        "number of CPUs)")
    g.add_argument("--dask-scheduler", metavar="ADDRESS",
                   help="analyse on this dask.distributed scheduler instead (the files are "
                        "loaded here and shipped)")
