"""Updates that never lock out, and honest failure (issue 11), on simulated drives.

The drive is the city drive of :mod:`tests.integration.test_nav_consistency` (ADIS16465-1,
model-matched errors, 1 Hz GNSS, rear wheels). Disturbances:

* a 5 s burst of 20 m GNSS position outliers (random directions) at t = 100-105 s: shorter
  than the rejection streak (``NavConfig.reject_streak`` = 10), it must be rejected and leave
  no trace (no recovery, no lock-out);
* a 2 s shock of +8 m/s² on the forward accelerometer at t = 150-152 s (a pothole, a
  saturating sensor): 16 m/s of velocity error and 30 m of position error within 2 s while P
  stays small. With the hard gate alone (the behaviour before issue 11: ``huber_alpha = 0``,
  ``reject_streak = 0``) every later GNSS, Doppler and wheel update is rejected and the error
  grows to kilometres (a lock-out; a 3 s stretch of fixes 30 m off, by contrast, is simply
  rejected and does not lock the filter out, which is why the lock-out is made with the IMU);
  with the recovery the filter must be back within 3σ soon after the streak.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.stats import chi2

from imunoise.nav import config, evaluate
from imunoise.nav.filter import ekf
from imunoise.simulate import drive as drv
from imunoise.simulate import to_nav
from tests.integration.test_nav_consistency import CONSISTENCY, MEMS, _model, _scenario

BURST_T0, BURST_T1 = 100.0, 105.0
SHOCK_T0, SHOCK_T1 = 150.0, 152.0
RE = 6.371e6


@lru_cache(maxsize=4)
def _drive(seed: int = 0, text: str = CONSISTENCY) -> drv.Drive:
    return drv.simulate_drive(_scenario(text), _model(MEMS), seed)


def _cfg(d: drv.Drive, **kw: Any) -> ekf.NavConfig:
    base = {"static_speed_threshold": 0.1, "nhc": False, "wheel_sigma": 0.02,
            "wheel_config": "rear"}
    return config.config_from_drive(d, **(base | kw))


def _disturbed(d: drv.Drive) -> tuple[ekf.ImuInput, ekf.GnssInput, Any]:
    inp = to_nav.inputs_from_drive(d)
    g = inp.gnss
    assert g is not None
    lla = np.array(g.lla)
    t = np.asarray(g.time)
    sel = (t >= BURST_T0) & (t < BURST_T1)
    u = np.random.default_rng(1).normal(size=(int(sel.sum()), 3))
    u *= 20.0 / np.linalg.norm(u, axis=1, keepdims=True)
    lla[sel, 0] += u[:, 0] / RE
    lla[sel, 1] += u[:, 1] / (RE * np.cos(lla[sel, 0]))
    lla[sel, 2] += u[:, 2]
    gnss = ekf.GnssInput(g.time, lla, g.sigma_enu, g.v_enu, g.sigma_v)
    acc = np.array(inp.imu.accel)
    ti = np.asarray(inp.imu.time)
    acc[(ti > SHOCK_T0) & (ti <= SHOCK_T1), 0] += 8.0
    imu = ekf.ImuInput(inp.imu.time, inp.imu.gyro, acc, kind=inp.imu.kind)
    return imu, gnss, inp.wheels


@pytest.fixture(scope="module")
def disturbed() -> tuple[drv.Drive, Any, Any]:
    d = _drive()
    imu, gnss, wheels = _disturbed(d)
    truth = to_nav.truth_from_drive(d)
    new = ekf.run(imu, _model(MEMS), _cfg(d), gnss, wheels)
    old = ekf.run(imu, _model(MEMS), _cfg(d, huber_alpha=0.0, reject_streak=0), gnss, wheels)
    return d, (new, evaluate.compare(new, truth)), (old, evaluate.compare(old, truth))


def _gnss_log(res: ekf.NavResult) -> tuple[np.ndarray, np.ndarray]:
    sel = res.update_kind == ekf.KINDS.index("gnss_pos")
    return res.update_time[sel], res.update_status[sel]


def test_the_hard_gate_alone_locks_out(disturbed: Any) -> None:
    """The disturbance really locks the filter out without the recovery (the property)."""
    _, _, (old, e_old) = disturbed
    t, st = _gnss_log(old)
    after = t > SHOCK_T1 + 20.0
    assert np.mean(st[after] == 0) > 0.9
    assert old.stat("gnss_pos").n_recoveries == 0
    err = np.linalg.norm(e_old.err_ned, axis=1)
    assert err[-1] > 500.0
    # ... and the verdict says so
    assert not old.consistent and "GNSS position innovations" in str(old.failure_reason)


def test_no_lock_out_after_a_burst_and_a_shock(disturbed: Any) -> None:
    _, (new, e), _ = disturbed
    t, st = _gnss_log(new)
    # the outlier burst is rejected, and nothing recovers during it
    burst = (t >= BURST_T0) & (t < BURST_T1)
    assert np.all(st[burst] == 0)
    rec_t = t[st == 3]
    assert rec_t.size >= 1 and np.all(rec_t > SHOCK_T0)
    assert new.stat("gnss_pos").n_recoveries == rec_t.size
    # right after the burst the fixes are accepted again (accepted or down-weighted)
    nxt = (t >= BURST_T1) & (t < SHOCK_T0)
    assert np.mean((st[nxt] == 1) | (st[nxt] == 2)) > 0.95
    # the shock: a recovery within the streak of 10 fixes (+ slack), then normal again
    t_rec = float(rec_t[0])
    assert t_rec <= SHOCK_T1 + 15.0
    later = t > t_rec + 5.0
    assert np.mean((st[later] == 1) | (st[later] == 2)) > 0.95
    assert any(f"recovery at t = {t_rec:.2f} s" in w for w in new.warnings)
    # position error back within 3σ (per component) 10 s after the recovery, and stays there
    ok = new.time > t_rec + 10.0
    z = np.abs(e.err_ned[ok]) / new.sigma_pos[ok]
    assert np.max(z) < 3.0, float(np.max(z))
    # the solution was flagged invalid during the excursion, valid and consistent after it
    exc = (new.time > SHOCK_T1 + 3.0) & (new.time < t_rec - 1.0)
    assert exc.any() and not new.valid[exc].any()
    assert new.valid[ok].mean() > 0.98
    assert new.consistent and new.failure_reason is None


def test_optimistic_receiver_sigma_with_gnss_sigma_scale() -> None:
    """True fix errors 2× the reported σ: gnss_sigma_scale = 2 gives a position NEES in its χ²
    band (the time-averaged NEES of 3 runs); the raw σ do not."""
    lo, hi = chi2.ppf([0.005, 0.995], 3 * 3) / 3
    means = {}
    for scale in (1.0, 2.0):
        vals = []
        for seed in (0, 1, 2):
            d = _drive(seed)
            inp = to_nav.inputs_from_drive(d)
            g = inp.gnss
            assert g is not None
            gnss = ekf.GnssInput(g.time, g.lla, np.asarray(g.sigma_enu) / 2.0, g.v_enu,
                                 np.asarray(g.sigma_v) / 2.0)
            res = ekf.run(inp.imu, _model(MEMS), _cfg(d, gnss_sigma_scale=scale), gnss,
                          inp.wheels)
            e = evaluate.compare(res, to_nav.truth_from_drive(d))
            vals.append(e.nees_pos[e.valid])
        avg = np.mean(vals, axis=0)      # the 3-run average NEES per epoch (χ²₉/3)
        means[scale] = float(np.mean(avg))
        if scale == 2.0:
            inside = np.mean((avg >= lo) & (avg <= hi))
            assert inside > 0.8, (inside, means)
    # (σ/2 × 2 is exactly the simulated σ: the runs are those of a model-matched filter, whose
    # time-averaged position NEES on this drive is ≈ 2 for seeds 0-2; the raw σ give ≈ 11)
    assert 1.0 < means[2.0] < 4.5, means
    assert means[1.0] > 3.0 * means[2.0], means


def _diverged_drive() -> drv.Drive:
    d = _drive()
    acc = np.array(d.imu.accel)
    acc[:, 1] = -acc[:, 1]           # the IMU's y axis with the wrong sign
    return dataclasses.replace(d, imu=dataclasses.replace(d.imu, accel=acc))


def test_a_diverged_run_is_flagged_inconsistent() -> None:
    d = _diverged_drive()
    inp = to_nav.inputs_from_drive(d)
    res = ekf.run(inp.imu, _model(MEMS), _cfg(d), inp.gnss, inp.wheels)
    assert not res.consistent
    assert res.failure_reason is not None
    assert "GNSS position innovations" in res.failure_reason
    assert "diverged" in res.failure_reason and "t = " in res.failure_reason
    assert res.valid is not None and res.valid.mean() < 0.9
    assert any(w.startswith("inconsistent:") for w in res.warnings)


def test_navigate_cli_exits_3_on_an_inconsistent_solution(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from imunoise.cli import main

    files = drv.write_drive(_diverged_drive(), tmp_path / "drive", truth_rate_hz=10.0)
    argv = ["navigate", "--imu", str(files["imu.csv"]), "--gnss", str(files["gnss.csv"]),
            "--wheels", str(files["wheels.csv"]), "--datasheet", MEMS,
            "--drive-json", str(files["drive.json"]), "--out", str(tmp_path / "traj.csv")]
    assert main(argv) == 3
    cap = capsys.readouterr()
    assert "INCONSISTENT" in cap.out and "GNSS position innovations" in cap.err
    assert (tmp_path / "traj.csv").exists()
    assert main([*argv, "--allow-inconsistent"]) == 0
    assert "inconsistent solution" in capsys.readouterr().err
