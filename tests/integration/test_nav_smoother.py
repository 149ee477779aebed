"""The Rauch-Tung-Striebel smoother (issue 11, item 6) on the simulator's tunnel drive.

highway_tunnel (ADIS16465-1, seed 1), GNSS/INS only (no wheels, no NHC: the outage is then
bridged by the IMU alone, where smoothing matters most). Bounds and where they come from:

* the issue: during the 60 s GNSS outage the smoothed error must be *well below* the
  forward filter's: measured max horizontal error forward 9.35 m, smoothed 0.93 m (ratio
  10.1; seeds 2, 3: 9.1, 22.5 — ``benchmarks/smoother_bench.py``); bound: ratio ≥ 3.
* the smoothed covariance consistent: position NEES (3 dof) mean over the outage and over
  the whole valid run within [1, 10], the issue's band for the forward filter (measured:
  outage 4.1); a smoother that kept the forward σ (too large) would give ≪ 1, one
  that shrank it without moving the state ≫ 10.
* at the last epoch the smoother has no later data: the smoothed state equals the forward
  one (RTS boundary condition), to 1e-9 m.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from imunoise.nav import config, evaluate
from imunoise.nav.filter import ekf
from imunoise.simulate import drive as drv
from imunoise.simulate import scenario as scn
from imunoise.simulate import to_nav


@pytest.fixture(scope="module")
def tunnel() -> dict[str, Any]:
    model = drv.load_noise_model("adis16465-1")
    d = drv.simulate_drive(scn.load_scenario("highway_tunnel"), model, seed=1)
    inp = to_nav.inputs_from_drive(d)
    cfg = dataclasses.replace(config.config_from_drive(d), wheel_config="none", nhc=False)
    fwd = ekf.run(inp.imu, model, cfg, inp.gnss, None)
    smo = ekf.run(inp.imu, model, dataclasses.replace(cfg, smooth=True), inp.gnss, None)
    truth = to_nav.truth_from_drive(d)
    return {"fwd": fwd, "smo": smo, "ef": evaluate.compare(fwd, truth),
            "es": evaluate.compare(smo, truth), "gnss_t": np.asarray(inp.gnss.time)}


def _outage(t: np.ndarray) -> tuple[float, float]:
    i = int(np.argmax(np.diff(t)))
    assert t[i + 1] - t[i] > 30.0  # the scenario's tunnel
    return float(t[i]), float(t[i + 1])


def test_smoother_beats_the_forward_filter_in_the_outage(tunnel: dict[str, Any]) -> None:
    a, b = _outage(tunnel["gnss_t"])
    ef, es = tunnel["ef"], tunnel["es"]
    sel = (ef.time > a) & (ef.time < b)
    hf = np.hypot(ef.err_ned[sel, 0], ef.err_ned[sel, 1])
    hs = np.hypot(es.err_ned[sel, 0], es.err_ned[sel, 1])
    assert hf.max() > 3.0  # the forward filter really drifts (measured 9.35 m)
    assert hf.max() / hs.max() >= 3.0  # measured 10.1
    assert np.sqrt(np.mean(hs**2)) < np.sqrt(np.mean(hf**2)) / 3.0


def test_smoothed_covariance_is_consistent(tunnel: dict[str, Any]) -> None:
    a, b = _outage(tunnel["gnss_t"])
    es = tunnel["es"]
    ok = es.valid & np.isfinite(es.nees_pos)
    out = ok & (es.time > a) & (es.time < b)
    assert 1.0 <= float(np.mean(es.nees_pos[out])) <= 10.0  # measured 4.1
    assert 1.0 <= float(np.mean(es.nees_pos[ok])) <= 10.0
    # the smoothed σ is below the forward σ in the outage (later fixes inform it) — and far
    # below it: the RTS covariance recursion, not the forward P, is what is reported. Largest
    # horizontal 1σ in the tunnel: forward 11.26 m, smoothed 0.73 m (ratio 0.065); at the
    # middle 2.34 m vs 0.66 m (0.28: about the forward σ of half the outage, combined with the
    # backward information); bounds 0.25 and 0.5.
    sel = (tunnel["smo"].time > a) & (tunnel["smo"].time < b)
    sf = np.hypot(tunnel["fwd"].sigma_pos[sel, 0], tunnel["fwd"].sigma_pos[sel, 1])
    ss = np.hypot(tunnel["smo"].sigma_pos[sel, 0], tunnel["smo"].sigma_pos[sel, 1])
    assert np.all(ss <= sf + 1e-12)
    assert ss.max() <= 0.25 * sf.max()
    mid = int(np.argmin(np.abs(tunnel["smo"].time[sel] - 0.5 * (a + b))))
    assert ss[mid] <= 0.5 * sf[mid]
    # and it is the right size: horizontal error / σ over the outage, RMS 1.01 (consistent: 1)
    eh = np.hypot(es.err_ned[sel, 0], es.err_ned[sel, 1])
    assert 0.5 <= float(np.sqrt(np.mean((eh / ss) ** 2))) <= 2.0
    assert any("smoother: Rauch-Tung-Striebel" in w for w in tunnel["smo"].warnings)


def test_last_epoch_is_the_forward_one(tunnel: dict[str, Any]) -> None:
    f, s = tunnel["fwd"], tunnel["smo"]
    assert np.array_equal(f.time, s.time)
    assert np.abs(s.lla[-1, 2] - f.lla[-1, 2]) < 1e-9
    assert np.allclose(s.lla[-1, :2], f.lla[-1, :2], rtol=0, atol=1e-15)
    assert np.allclose(s.sigma_pos[-1], f.sigma_pos[-1], rtol=1e-9)
