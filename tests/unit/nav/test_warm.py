"""The background compilation of the filter loop (issue 11, item 8).

It only helps if the subprocess compiles exactly the specialisation a run calls: the
explicit signature must be the one numba infers from a real run's arguments (else the run
compiles the loop again, and the cold start is not shortened).
"""

from __future__ import annotations

import numpy as np

from imunoise.nav.filter import ekf, loop, warm
from imunoise.nav.inputs import GnssInput
from imunoise.simulate.drive import load_noise_model
from tests.nav_helpers import static_imu


def test_the_explicit_signature_is_the_one_a_run_uses() -> None:
    lla = np.array([0.78, 0.13, 200.0])
    imu = static_imu(np.eye(3), lla, np.zeros(3), np.zeros(3), seconds=25.0)
    gnss = GnssInput(np.arange(0.0, 26.0), np.tile(lla, (26, 1)), np.full((26, 3), 0.5))
    model = load_noise_model("adis16465-1")
    ekf.run(imu, model, ekf.NavConfig(body_frame="frd"), gnss)
    used = [tuple(s) for s in loop.run.signatures]
    assert tuple(warm.loop_signature()) in used
    assert len(used) == 1  # one specialisation for every run


def test_start_is_a_no_op_when_the_loop_is_cached() -> None:
    assert warm.cached()  # the run above (or an earlier one) cached it
    warm.start()
    assert warm._proc is None
    warm.wait()
