"""In-motion alignment (issue 11 item 3) on simulated drives without a static start.

A drive that accelerates from t = 0 (γ_v = 0.5/s towards 30 km/h: ≈ 4 m/s² at first) made
the static alignment level on the accelerating window and end kilometres off. With
``align_mode = "auto"`` the filter must see that the first ``align_s`` are not static and
align in motion from the GNSS course and the specific force; a drive that starts in reverse
must not get a heading flipped by 180° (wheel sign, or without wheels the forward specific
force against the GNSS acceleration); a static start keeps the static alignment.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np
import pytest

from imunoise.errors import InputError
from imunoise.nav import config, evaluate
from imunoise.nav.filter import ekf
from imunoise.simulate import drive as drv
from imunoise.simulate import scenario as scn
from imunoise.simulate import to_nav
from tests.integration.test_nav_consistency import _HEAD, CONSISTENCY, MEMS, _model, _segments


def _text(*segs: str) -> str:
    head = (_HEAD.replace("static_start_s = 30", "static_start_s = 0")
            .replace("gamma_v_per_s = 0.3", "gamma_v_per_s = 0.5"))
    assert "static_start_s = 0" in head and "gamma_v_per_s = 0.5" in head
    return head % "[]" + _segments(*segs)


#: Accelerating from rest at t = 0 (≈ 4 m/s²), a left turn, a faster straight (≈ 95 s).
MOVING = _text("duration_s = 30; speed_kmh = 30",
               "turn_deg = 90; speed_kmh = 20; steer_deg = 12",
               "duration_s = 40; speed_kmh = 50")
#: Reversing from rest at t = 0 (to 10 km/h backwards), stopping, then driving off (≈ 70 s).
REVERSE = _text("duration_s = 20; speed_kmh = -10", "duration_s = 10; speed_kmh = 0.0",
                "duration_s = 40; speed_kmh = 40")


@lru_cache(maxsize=4)
def _drive(text: str) -> drv.Drive:
    return drv.simulate_drive(scn.loads_scenario(text, "nav_motion.toml"), _model(MEMS), 1)


def _run(text: str, wheels: bool, **kw: Any) -> tuple[ekf.NavResult, evaluate.TrajectoryErrors]:
    d = _drive(text)
    inp = to_nav.inputs_from_drive(d)
    cfg = config.config_from_drive(d, **({"static_speed_threshold": 0.1, "nhc": False,
                                          "wheel_sigma": 0.02,
                                          "wheel_config": "rear" if wheels else "none"} | kw))
    r = ekf.run(inp.imu, _model(MEMS), cfg, inp.gnss, inp.wheels if wheels else None)
    return r, evaluate.compare(r, to_nav.truth_from_drive(d))


def _horizontal(r: ekf.NavResult, e: evaluate.TrajectoryErrors) -> tuple[np.ndarray, np.ndarray]:
    err = np.hypot(e.err_ned[:, 0], e.err_ned[:, 1])
    sig = np.hypot(r.sigma_pos[:, 0], r.sigma_pos[:, 1])
    return err, sig


@pytest.mark.parametrize("wheels", [False, True])
def test_moving_start_aligns_in_motion(wheels: bool) -> None:
    r, e = _run(MOVING, wheels)
    assert r.init_method == "motion_gnss"
    assert any("in-motion alignment" in w for w in r.warnings)
    assert r.init_time < 3.0  # the first fixes above 1 m/s
    err, sig = _horizontal(r, e)
    assert np.max(err) < 20.0  # no runaway (the static alignment: ≈ 100 m)
    k = int(np.searchsorted(r.time, 60.0))
    assert err[k] < 5.0 * sig[k], (err[k], sig[k])
    late = r.time >= 60.0
    assert np.all(err[late] < 5.0 * sig[late])
    assert r.consistent


def test_moving_start_static_alignment_fails() -> None:
    """The failure the in-motion alignment removes: levelling on the accelerating window."""
    r, e = _run(MOVING, False, align_mode="static")
    assert r.init_method.startswith("static")
    err, _ = _horizontal(r, e)
    assert np.nanmax(err) > 50.0  # vs < 20 m aligned in motion


@pytest.mark.parametrize("wheels", [False, True])
def test_reverse_start_keeps_heading(wheels: bool) -> None:
    # the non-holonomic constraint holds in reverse too; without it (and without wheels) the
    # heading at 2-3 m/s drifts by its σ (≈ 8° at the stop), which is not what is tested here
    r, e = _run(REVERSE, wheels, nhc=True)
    assert r.init_method == "motion_gnss"
    yaw_err = np.degrees(np.abs(e.err_rpy[:, 2]))
    assert np.all(yaw_err < 10.0), float(np.max(yaw_err))
    how = "wheel speeds" if wheels else "forward specific force"
    assert any(f"(reverse: {how}" in w for w in r.warnings), r.warnings
    err, _ = _horizontal(r, e)
    assert np.max(err) < 20.0


def test_static_start_keeps_static_alignment() -> None:
    d = drv.simulate_drive(scn.loads_scenario(CONSISTENCY, "nav_test.toml"), _model(MEMS), 1)
    inp = to_nav.inputs_from_drive(d)
    cfg = config.config_from_drive(d, static_speed_threshold=0.1, nhc=False)
    r = ekf.run(inp.imu, _model(MEMS), cfg, inp.gnss, inp.wheels)
    assert r.init_method.startswith("static")
    assert not any("in-motion" in w for w in r.warnings)
    forced = ekf.run(inp.imu, _model(MEMS), ekf.NavConfig(**(vars(cfg) | {
        "align_mode": "motion"})), inp.gnss, inp.wheels)
    assert forced.init_method == "motion_gnss"
    assert forced.init_time > 30.0  # waits for the first fix above 1 m/s


def test_align_mode_checked() -> None:
    with pytest.raises(InputError, match="align_mode"):
        ekf.NavConfig(align_mode="moving")
    with pytest.raises(InputError, match="motion_align_speed_min"):
        ekf.NavConfig(motion_align_speed_min=0.0)
    assert math.isclose(ekf.NavConfig().motion_align_speed_min, 1.0)
