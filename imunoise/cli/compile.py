"""The ``imunoise compile`` command: compile every numba kernel into the cache, once per install.

``imunoise compile [--jobs N] [--json]``

imunoise's kernels are numba functions compiled on first use and cached on disk
(:mod:`imunoise._numba_cache`: a directory keyed by the package's source). An empty cache
costs the first run of a command the compilation — about 50 s of CPU for ``imunoise
navigate``, ~35 s for the filter loop alone — so the install instructions run this command
once after ``pip install``: the first real run then only loads the kernels (a few seconds).

What it runs is not a list of signatures to keep in step with the code but the commands
themselves, on small inputs in a temporary directory, so that it compiles exactly the
specialisations a real run uses (the test ``tests/integration/test_compile_command.py``
checks that a navigate run on a different drive afterwards compiles nothing):

* part ``a`` (a second process, ``python -m imunoise compile --part a``, when ``--jobs`` ≥ 2):
  the filter loop with its explicit signature (:mod:`imunoise.nav.filter.warm`, the long
  pole: ~50 s), then ``imunoise simulate drive`` of the bundled ``real_world`` and ``parking``
  scenarios (vibration, outliers, a moving start, reversing);
* part ``b`` (this process): ``imunoise simulate static`` and ``imunoise analyze`` of it and
  of the bundled example (the Allan and noise-identification kernels), then, once part ``a``
  has written the drives, ``imunoise navigate`` on both (every measurement unit, the in-motion
  and the static alignment, the smoother, ``--truth``).

A file ``compiled.ok`` in the cache directory records a complete pass; a later call returns at
once. Exit status 0, or 1 with the failing step named.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["MARKER", "add_parser", "compile_all", "is_compiled"]

#: File in the numba cache directory that marks a complete ``imunoise compile``.
MARKER = "compiled.ok"
#: Lines part ``a`` prints when the filter loop is in the cache / the drives are written.
_LOOP_DONE = "loop-compiled"
_DRIVES_DONE = "drives:"
#: Longest wait for part ``a``, s.
_TIMEOUT_S = 900.0


def _cache_dir() -> Path | None:
    d = os.environ.get("NUMBA_CACHE_DIR")
    return Path(d) if d else None


def is_compiled() -> bool:
    """Has ``imunoise compile`` completed for the package source installed now?"""
    d = _cache_dir()
    return d is not None and (d / MARKER).is_file()


def _run(argv: Sequence[str]) -> None:
    """One ``imunoise`` command in this process, its output swallowed; raises on failure."""
    from imunoise.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    if rc != 0:
        tail = (err.getvalue().strip().splitlines() or ["(no message)"])[-1]
        raise RuntimeError(f"'imunoise {' '.join(argv[:2])}' exited {rc}: {tail}")


def _compile_loop() -> None:
    import warnings

    from numba.core.errors import NumbaExperimentalFeatureWarning

    from imunoise.nav.filter import loop, warm

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)
        loop.run.compile(warm.loop_signature())


def _part_a(tmp: Path, report: Callable[[str], None]) -> list[list[str]]:
    """The filter loop, then the drives ``_part_b`` navigates (their command lines)."""
    _compile_loop()
    report(_LOOP_DONE)
    runs = [_drive(tmp, "real_world"), _drive(tmp, "parking")]
    return runs


def _drive(tmp: Path, scenario: str) -> list[str]:
    from imunoise.simulate.drive import nav_toml

    d = tmp / scenario
    _run(["simulate", "drive", "--scenario", scenario, "--datasheet", "adis16465-1",
          "--out", str(d)])
    cfg = d / "nav.toml"  # the mounting, clock offsets and σ scale the drive declares
    cfg.write_text(nav_toml(json.loads((d / "drive.json").read_text(encoding="utf-8"))),
                   encoding="utf-8")
    return ["navigate", "--imu", str(d / "imu.csv"), "--gnss", str(d / "gnss.csv"),
            "--wheels", str(d / "wheels.csv"), "--drive-json", str(d / "drive.json"),
            "--config", str(cfg), "--datasheet", "adis16465-1", "--truth",
            str(d / "truth.csv"), "--allow-inconsistent"]


def _part_b(tmp: Path, wait_drives: Callable[[], list[list[str]]]) -> None:
    """The Allan/noise kernels, then (once part ``a`` has the loop and the drives) navigate."""
    rec = tmp / "static.csv"
    _run(["simulate", "static", "--datasheet", "adis16465-1", "--duration", "120s",
          "--rate", "100", "--out", str(rec)])
    _run(["analyze", str(rec)])
    _run(["analyze"])  # the bundled example (other column names and units)
    runs = wait_drives()
    _run([*runs[0], "--smooth", "--out", str(tmp / "traj1.csv")])
    _run([*runs[1], "--out", str(tmp / "traj2.csv")])


def compile_all(jobs: int = 2) -> float:
    """Compile every kernel into the cache (module docstring); returns the wall time, s.

    Parameters
    ----------
    jobs : int
        Processes to use (1 or 2; 2 needs a second core to gain anything).
    """
    os.environ["IMUNOISE_NO_WARM"] = "1"  # this command schedules the loop itself
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="imunoise-compile-") as tmp_s:
        tmp = Path(tmp_s)
        if jobs < 2:
            runs = _part_a(tmp, lambda _line: None)
            _part_b(tmp, lambda: runs)
        else:
            proc = subprocess.Popen(
                [sys.executable, "-m", "imunoise", "compile", "--part", "a", "--tmp", str(tmp)],
                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                env=dict(os.environ), text=True)

            def wait_drives() -> list[list[str]]:
                assert proc.stdout is not None
                for line in proc.stdout:  # until part a has written the drives
                    if line.startswith(_DRIVES_DONE):
                        return [r.split("\t") for r in json.loads(line[len(_DRIVES_DONE):])]
                proc.wait()
                err = proc.stderr.read() if proc.stderr is not None else ""
                msg = (err.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
                raise RuntimeError(f"part a (the filter loop, simulate drive): {msg}")

            try:
                _part_b(tmp, wait_drives)
                _out, err = proc.communicate(timeout=_TIMEOUT_S)
            except BaseException:
                proc.kill()
                proc.wait()
                raise
            if proc.returncode != 0:
                msg = (err.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
                raise RuntimeError(f"part a (the filter loop, simulate drive): {msg}")
    d = _cache_dir()
    if d is not None:
        (d / MARKER).write_text(f"imunoise compile: complete in {time.perf_counter() - t0:.1f} "
                                "s\n", encoding="utf-8")
    return time.perf_counter() - t0


def _cmd(args: argparse.Namespace) -> int:
    if args.part == "a":
        return _cmd_part_a(args.tmp or tempfile.gettempdir())
    d = _cache_dir()
    if is_compiled():
        doc = {"cache": str(d), "compiled": True, "seconds": 0.0, "already": True}
    else:
        if not args.json:
            print(f"imunoise compile: compiling the numba kernels into {d} (about a minute "
                  "on 2 cores; once per install)", file=sys.stderr)
        try:
            wall = compile_all(max(1, min(int(args.jobs), 2)))
        except RuntimeError as exc:
            print(f"imunoise: error: compile: {exc}", file=sys.stderr)
            return 1
        doc = {"cache": str(d), "compiled": True, "seconds": round(wall, 1), "already": False}
    if args.json:
        print(json.dumps(doc))
    else:
        print(f"imunoise compile: {'already compiled' if doc['already'] else 'done'}: "
              f"{doc['cache']}" + ("" if doc["already"] else f" ({doc['seconds']} s)"))
    return 0


def add_parser(sub: Any) -> None:
    """Add the ``compile`` command to the subparsers ``sub``."""
    c = sub.add_parser("compile", help="compile every numba kernel now (once per install)",
                       description="Compile imunoise's numba kernels into the on-disk cache "
                                   "by running the commands on small inputs, so that the "
                                   "first real run does not pay for it (run once after pip "
                                   "install).")
    c.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                   help="processes to use, 1 or 2 (default: 2 when there are 2 cores)")
    c.add_argument("--json", action="store_true", help="print the result as JSON")
    c.add_argument("--part", choices=("a",), help=argparse.SUPPRESS)  # the second process
    c.add_argument("--tmp", help=argparse.SUPPRESS)
    c.set_defaults(func=_cmd, part=None)


def _cmd_part_a(tmp: str) -> int:
    """Part ``a`` in the second process (``python -m imunoise compile --part a --tmp DIR``)."""
    os.environ["IMUNOISE_NO_WARM"] = "1"

    def report(line: str) -> None:
        print(line, flush=True)

    try:
        runs = _part_a(Path(tmp), report)
    except RuntimeError as exc:
        print(str(exc), file=sys.stderr)
        return 1
    print(_DRIVES_DONE + json.dumps(["\t".join(r) for r in runs]), flush=True)
    return 0
