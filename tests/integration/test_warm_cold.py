"""The cold-cache compilation split (issue 11, item 8), in a fresh process with an empty cache.

The second process compiles the loop; this one compiles the kernels the loop calls last. That
only saves time if both compile exactly the specialisations a run uses: here a run compiles
everything itself (``IMUNOISE_NO_WARM=1``, empty cache) and every explicit signature of
:mod:`imunoise.nav.filter.warm` must be among the ones numba inferred.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

SCRIPT = r"""
import warnings; warnings.simplefilter("ignore")
import numpy as np
from imunoise.nav.filter import ekf, loop, warm
from imunoise.nav.inputs import GnssInput
from imunoise.simulate.drive import load_noise_model
from tests.nav_helpers import static_imu
lla = np.array([0.78, 0.13, 200.0])
imu = static_imu(np.eye(3), lla, np.zeros(3), np.zeros(3), seconds=25.0)
gnss = GnssInput(np.arange(0.0, 26.0), np.tile(lla, (26, 1)), np.full((26, 3), 0.5))
ekf.run(imu, load_noise_model("adis16465-1"), ekf.NavConfig(body_frame="frd"), gnss)
bad = [fn.py_func.__name__ for fn, sig in warm.late_callees()
       if tuple(sig) not in [tuple(s) for s in fn.signatures]]
assert tuple(warm.loop_signature()) in [tuple(s) for s in loop.run.signatures], "loop"
assert not bad, bad
print("OK", len(warm.late_callees()))
"""


def test_explicit_signatures_are_what_a_cold_run_compiles(tmp_path: Path) -> None:
    env = dict(os.environ, IMUNOISE_NO_WARM="1", XDG_CACHE_HOME=str(tmp_path / "cache"))
    env.pop("NUMBA_CACHE_DIR", None)
    root = Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, "-c", SCRIPT], cwd=root, env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "OK 5"
