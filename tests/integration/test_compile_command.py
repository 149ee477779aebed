"""``imunoise compile`` (issue 11, item 8): after it, a first run compiles nothing.

In a fresh process with an empty cache: ``imunoise compile`` runs, then ``imunoise navigate``
on a drive the command did not use (``highway_tunnel``: a static start with gyro-compassing
refused and the heading from the GNSS course, a tunnel outage, another datasheet, the
smoother) counts numba's compile events (``numba.core.event`` "numba:compile", numba's own
instrumentation): it must be 0, i.e. the command compiled every specialisation such a run
uses. A second ``imunoise compile`` finds the marker and returns at once.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

COUNT = r"""
import sys
from numba.core import event as ev
ctx = ev.install_recorder("numba:compile")
rec = ctx.__enter__()
from imunoise.cli.main import main
rc = main(sys.argv[1:])
ctx.__exit__(None, None, None)
names = sorted({getattr(e.data["dispatcher"], "py_func", e.data["dispatcher"]).__qualname__
                for _, e in rec.buffer if e.is_start})
print("RC", rc)
print("COMPILED", len(names), " ".join(names))
"""


def _imunoise(args: list[str], env: dict[str, str], cwd: Path, timeout: float = 900
              ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "imunoise", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_after_compile_a_first_navigate_compiles_nothing(tmp_path: Path) -> None:
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"))
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("IMUNOISE_NO_WARM", None)
    r = _imunoise(["compile", "--json"], env, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    doc = json.loads(r.stdout)
    assert doc["compiled"] is True and doc["already"] is False
    assert (Path(doc["cache"]) / "compiled.ok").is_file()
    assert Path(doc["cache"]).is_relative_to(tmp_path / "cache")

    drive = tmp_path / "ht"
    r = _imunoise(["simulate", "drive", "--scenario", "highway_tunnel", "--datasheet",
                   "adis16448", "--out", str(drive)], env, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    argv = ["navigate", "--imu", str(drive / "imu.csv"), "--gnss", str(drive / "gnss.csv"),
            "--wheels", str(drive / "wheels.csv"), "--drive-json", str(drive / "drive.json"),
            "--datasheet", "adis16448", "--truth", str(drive / "truth.csv"), "--smooth",
            "--layout", "ins21", "--out", str(tmp_path / "traj.csv")]
    p = subprocess.run([sys.executable, "-c", COUNT, *argv], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    lines = dict(line.split(" ", 1) for line in p.stdout.splitlines()
                 if line.startswith(("RC", "COMPILED")))
    assert lines["RC"].strip() == "0", p.stderr[-3000:]
    assert lines["COMPILED"].split()[0] == "0", f"compiled on the first run: {lines}"
    assert "compiling the numba kernels" not in p.stderr  # no cold-cache note either

    again = _imunoise(["compile", "--json"], env, tmp_path, timeout=60)
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["already"] is True
