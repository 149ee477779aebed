"""The documentation runs: every ```python block of README.md and every script in examples/.

README blocks
-------------
Every fenced code block whose info string is ``python`` (or ``py``, ``python3``) is run. The
README is read when the tests are collected, so the test always checks the README as it is
now. The blocks of one ``## `` section run in order in ONE fresh interpreter (a later block may
use names defined by an earlier block of the same section); every section gets its own
subprocess (``sys.executable``, a new temporary directory as working directory, the checkout
first on ``PYTHONPATH``), so sections never depend on each other and the test runs the same on
any machine. A failure names the README line that raised (the blocks are compiled with the
README's own line numbers, so the traceback points into README.md too) and the section.

An import of one of imunoise's deprecated paths (``imunoise.allan`` ...) is an error in a README
block: the README shows the current API.

**Skipping a block.** A block that cannot run as written (it needs a running server, a file of
the reader's ...) is skipped only when the line right before its opening fence is the HTML
comment ``<!-- no-test -->`` (invisible when the README is rendered; a reason may follow:
``<!-- no-test: needs a server -->``). Nothing else skips a block.

examples/
---------
Every ``examples/*.py`` is run in a fresh interpreter with a temporary working directory. The
scripts listed in :data:`EXAMPLES` get small arguments and a check of what they wrote; any other
script is run without arguments and must exit 0 (add it to :data:`EXAMPLES` to check more).
``make_example_recording.py`` is also run with its defaults (into the temporary directory) and
must reproduce the bundled ``imunoise/data/example_static.csv`` byte for byte.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from imunoise import recording

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
EXAMPLES_DIR = ROOT / "examples"
#: Fence info strings that mark a block as Python to run.
PYTHON_INFO = ("python", "py", "python3")
_NO_TEST = re.compile(r"<!--\s*no-test\b[^>]*-->")
#: Seconds one README section or example may take before the subprocess is killed (a hang
#: guard, not a performance check).
RUN_TIMEOUT_S = 1800


@dataclass(frozen=True)
class Block:
    """One fenced Python block: its code and where it is in the README."""

    section: str
    first_line: int  # README line of the first code line (1-based)
    last_line: int
    code: str
    skipped: bool


def readme_blocks(text: str) -> list[Block]:
    """The Python blocks of a Markdown text, in order (code dedented by the fence's indent)."""
    lines = text.splitlines()
    blocks: list[Block] = []
    section = "(top)"
    i = 0
    while i < len(lines):
        line = lines[i]
        stripped = line.lstrip()
        if stripped.startswith("## "):
            section = stripped[3:].strip()
        fence = re.match(r"(`{3,}|~{3,})\s*([^\s`]*)", stripped)
        if fence is None:
            i += 1
            continue
        marker, info = fence.group(1), fence.group(2).lower()
        indent = len(line) - len(stripped)
        start = i + 1
        j = start
        while j < len(lines) and not (lines[j].strip().startswith(marker)
                                      and lines[j].strip().strip(marker[0]) == ""):
            j += 1
        if j == len(lines):
            raise AssertionError(f"README.md line {i + 1}: the code fence {marker} is never "
                                 "closed")
        if info in PYTHON_INFO:
            code = "\n".join(ln[indent:] if len(ln) - len(ln.lstrip()) >= indent
                             else ln.lstrip() for ln in lines[start:j])
            skipped = i > 0 and _NO_TEST.fullmatch(lines[i - 1].strip()) is not None
            blocks.append(Block(section, start + 1, j, code, skipped))
        i = j + 1
    return blocks


def _sections() -> list[tuple[str, list[Block]]]:
    out: dict[str, list[Block]] = {}
    for b in readme_blocks(README.read_text(encoding="utf-8")):
        out.setdefault(b.section, []).append(b)
    return list(out.items())


#: Runs the blocks given as JSON on stdin in one namespace; on an error prints the README line.
_RUNNER = r"""
import json, sys, traceback, warnings
warnings.filterwarnings("error", message=r"imunoise\..* is deprecated", category=DeprecationWarning)
readme, blocks = json.load(sys.stdin)
namespace = {"__name__": "__main__"}
for first, last, code in blocks:
    try:
        exec(compile("\n" * (first - 1) + code, readme, "exec"), namespace)
    except BaseException as exc:
        tb = traceback.extract_tb(exc.__traceback__)
        line = next((f.lineno for f in reversed(tb) if f.filename == readme), first)
        traceback.print_exc()
        print(f"README-FAILURE: README.md line {line} (block of lines {first}-{last}): "
              f"{type(exc).__name__}: {exc}", file=sys.stderr)
        sys.exit(1)
    print(f"README-OK: block of lines {first}-{last}", flush=True)
"""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    env.setdefault("MPLBACKEND", "Agg")
    return env


def test_readme_has_python_examples() -> None:
    """The extraction sees the README's Python blocks (a renamed fence would hide them)."""
    blocks = readme_blocks(README.read_text(encoding="utf-8"))
    assert blocks, "README.md has no ```python block: nothing of the Python API is shown"


def test_block_extraction_and_the_skip_marker() -> None:
    text = "\n".join([
        "# t", "```python", "a = 1", "```", "## One", "text", "```py", "b = a", "```",
        "<!-- no-test: needs a server -->", "```python", "import nowhere", "```",
        "```sh", "echo no", "```", "## Two", "* item:", "  ```python", "  c = 3", "  ```",
        "<!-- no-test -->", "", "```python", "d = 4", "```",
        "```python", "if d:", "    e = 5", "```",
    ])
    got = [(b.section, b.first_line, b.last_line, b.code, b.skipped) for b in readme_blocks(text)]
    assert got == [("(top)", 3, 3, "a = 1", False), ("One", 8, 8, "b = a", False),
                   ("One", 12, 12, "import nowhere", True), ("Two", 20, 20, "c = 3", False),
                   ("Two", 25, 25, "d = 4", False),  # a blank line breaks the marker
                   ("Two", 28, 29, "if d:\n    e = 5", False)]
    with pytest.raises(AssertionError, match="line 2: the code fence ``` is never closed"):
        readme_blocks("x\n```python\nnever closed\n")


def run_blocks(readme: Path, blocks: list[Block], cwd: Path) -> tuple[bool, str]:
    """Run ``blocks`` of ``readme`` in order in one fresh interpreter in ``cwd``.

    Returns (ok, message): the message names the README line that failed, and ends with the
    subprocess's stderr.
    """
    payload = json.dumps([str(readme), [[b.first_line, b.last_line, b.code] for b in blocks]])
    proc = subprocess.run([sys.executable, "-c", _RUNNER], input=payload, capture_output=True,
                          text=True, cwd=cwd, env=_env(), timeout=RUN_TIMEOUT_S)
    ran = proc.stdout.count("README-OK:")
    if proc.returncode == 0 and ran == len(blocks):
        return True, ""
    failure = [ln[len("README-FAILURE: "):] for ln in proc.stderr.splitlines()
               if ln.startswith("README-FAILURE:")]
    head = failure[0] if failure else f"exit status {proc.returncode} after {ran} block(s)"
    return False, f"{head}\n--- stderr (end) ---\n{proc.stderr[-4000:]}"


@pytest.mark.parametrize(("section", "blocks"), _sections(), ids=[s for s, _ in _sections()])
def test_readme_python_blocks_run(section: str, blocks: list[Block], tmp_path: Path) -> None:
    todo = [b for b in blocks if not b.skipped]
    if not todo:
        pytest.skip(f"every Python block of README section {section!r} is marked no-test")
    ok, message = run_blocks(README, todo, tmp_path)
    assert ok, (f"README section {section!r}: {message}\n(the blocks run in an empty "
                "directory; mark a block that cannot run with <!-- no-test --> on the line "
                "before its fence)")


def test_a_failing_block_is_reported_at_its_readme_line(tmp_path: Path) -> None:
    """The runner itself: blocks share names, run in order, and a failure names its line."""
    readme = tmp_path / "README.md"
    readme.write_text("# x\n## S\n```python\na = 1\n```\ntext\n```python\nb = a + 1\n"
                      "assert b == 2\nopen('static.csv')\n```\n", encoding="utf-8")
    blocks = readme_blocks(readme.read_text(encoding="utf-8"))
    ok, message = run_blocks(readme, blocks, tmp_path)
    assert not ok
    assert message.startswith("README.md line 10 (block of lines 8-10): FileNotFoundError"), \
        message
    assert f'File "{readme}", line 10' in message  # the traceback points into the README
    ok, message = run_blocks(readme, blocks[:1], tmp_path)
    assert ok, message
    readme.write_text("```python\nfrom imunoise import allan\n```\n", encoding="utf-8")
    ok, message = run_blocks(readme, readme_blocks(readme.read_text()), tmp_path)
    assert not ok and "line 2" in message and "deprecated" in message, message


# ------------------------------------------------------------------------------ examples/


def _check_small_recording(tmp: Path, stdout: str) -> None:
    out = tmp / "small.csv"
    assert f"wrote {out}" in stdout, stdout
    assert out.read_text(encoding="ascii").startswith("# imunoise example: synthetic static")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a clean recording: no loader warning
        rec = recording.load(out)
    assert rec.n_samples == 1000 and rec.rate_hz == pytest.approx(50.0, rel=1e-9)
    assert rec.names == ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")
    assert rec.kinds == ("gyro",) * 3 + ("accel",) * 3
    assert rec.units == ("rad/s",) * 3 + ("m/s^2",) * 3
    assert rec.data[:, 5].mean() == pytest.approx(9.80665 + 0.031, abs=0.02)  # z up: +g + bias
    assert np.abs(rec.data[:, :3].mean(axis=0)).max() < 0.01  # deg/s on file, rad/s loaded


#: Script → runs of (arguments, check(tmp_path, stdout)); ``{tmp}`` in an argument is the
#: temporary directory.
EXAMPLES: dict[str, list[tuple[list[str], Callable[[Path, str], None]]]] = {
    "make_example_recording.py": [
        (["--out", "{tmp}/small.csv", "--duration", "20", "--rate", "50", "--seed", "7"],
         _check_small_recording),
        (["--out", "{tmp}/default.csv"],
         lambda tmp, out: _same_bytes(tmp / "default.csv", recording.example_path())),
    ],
}


def _same_bytes(made: Path, bundled: Path) -> None:
    assert made.read_bytes() == bundled.read_bytes(), (
        f"examples/make_example_recording.py with its defaults no longer reproduces {bundled}; "
        "regenerate the bundled file (python examples/make_example_recording.py) or fix the "
        "script")


def _scripts() -> list[str]:
    return sorted(p.name for p in EXAMPLES_DIR.glob("*.py"))


def test_examples_exist() -> None:
    assert _scripts(), f"no example scripts in {EXAMPLES_DIR}"
    stale = sorted(set(EXAMPLES) - set(_scripts()))
    assert not stale, f"EXAMPLES lists scripts that are gone: {stale}"


@pytest.mark.parametrize("script", _scripts())
def test_example_script_runs(script: str, tmp_path: Path) -> None:
    runs = EXAMPLES.get(script, [([], lambda tmp, out: None)])
    for args, check in runs:
        argv = [a.replace("{tmp}", str(tmp_path)) for a in args]
        proc = subprocess.run([sys.executable, str(EXAMPLES_DIR / script), *argv],
                              capture_output=True, text=True, cwd=tmp_path, env=_env(),
                              timeout=RUN_TIMEOUT_S)
        assert proc.returncode == 0, (f"examples/{script} {' '.join(args)}: exit "
                                      f"{proc.returncode}\n{proc.stderr[-4000:]}")
        check(tmp_path, proc.stdout)
