"""The acceptance drive of the robustness issue: ``scenarios/real_world.toml`` at default
filter settings.

Issue: "A simulated drive with a vibration spectrum like a running engine, a 0.1 s IMU time
offset, a tilted x-back mounting, optimistic receiver σ (true errors 2× the reported σ), a 5 s
burst of 20 m outliers and a moving start runs at default settings (plus the mounting/offset/
σ-scale it declares) with no lock-out, position NEES within [1, 10], and a 15 s outage error
within 2× the filter's own 1σ."

The main path is the command line, as a user runs it: ``imunoise simulate drive --scenario
real_world`` (seed 0, the CLI default) writes the files, and ``imunoise navigate`` runs with
``--drive-json drive.json`` (the geometry) plus a nav TOML holding only what drive.json's
``"nav"`` block declares (``gnss_sigma_scale`` and the ``[mounting]`` axes / rpy_deg /
imu_time_offset_s; :func:`imunoise.simulate.drive.nav_toml`). Every bound is the issue's
acceptance number unless stated; the value measured when the test was written (seed 0) is in
the comment beside it. A second test runs the same drive in memory for the per-update log.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from imunoise.nav import config, evaluate
from imunoise.nav.filter import ekf
from imunoise.nav.mounting import apply_mounting
from imunoise.simulate import drive as drv
from imunoise.simulate import scenario as scn
from imunoise.simulate import to_nav

SCENARIO = "real_world"
#: The issue's position-NEES band (3 dof, mean over the valid epochs after the alignment).
NEES_BAND = (1.0, 10.0)
#: The issue: the horizontal error at the end of each 15 s outage within 2× the filter's own
#: horizontal 1σ σ_h = √(σ_N² + σ_E²) (for a consistent filter with σ_N = σ_E, 2|e|²/σ_h² ~ χ²₂,
#: so |e| > 2σ_h has probability e⁻⁴ ≈ 1.8 % per outage).
OUTAGE_FACTOR = 2.0
#: "Not absorbed": the horizontal error during the burst (and 5 s after) stays below 3 m — the
#: outliers are 20 m; the true receiver error is 1 m per axis.
BURST_MAX_ERR_M = 3.0


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    """Columns of an imunoise CSV (``#`` comments, then ``name [unit]`` header) by name."""
    with open(path, encoding="utf-8") as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    names = [c.split("[")[0].strip() for c in lines[0].strip().split(",")]
    data = np.genfromtxt(lines[1:], delimiter=",", dtype=np.float64, ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Simulate with ``imunoise simulate drive`` and navigate with ``imunoise navigate``."""
    import contextlib
    import io

    from imunoise.cli import main

    tmp = tmp_path_factory.mktemp("real_world")
    out = tmp / "drive"
    with contextlib.redirect_stderr(io.StringIO()):
        assert main(["simulate", "drive", "--scenario", SCENARIO, "--out", str(out)]) == 0
    meta = json.loads((out / "drive.json").read_text(encoding="utf-8"))
    nav_toml = tmp / "nav.toml"
    nav_toml.write_text(drv.nav_toml(meta), encoding="utf-8")
    argv = ["navigate", "--imu", str(out / "imu.csv"), "--gnss", str(out / "gnss.csv"),
            "--wheels", str(out / "wheels.csv"), "--datasheet", "adis16465-1",
            "--drive-json", str(out / "drive.json"), "--config", str(nav_toml),
            "--truth", str(out / "truth.csv"), "--out", str(tmp / "traj.csv"), "--json"]
    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        status = main(argv)
    return {"status": status, "stderr": err.getvalue(), "doc": json.loads(buf.getvalue()),
            "meta": meta, "traj": _read_csv(tmp / "traj.csv"), "nav_toml": nav_toml}


def test_drive_json_declares_what_the_filter_needs(cli_run: dict[str, Any]) -> None:
    nav = cli_run["meta"]["nav"]
    assert nav["gnss_sigma_scale"] == 2.0                       # reported σ = true / 2
    m = nav["mounting"]
    assert m["axes"] == "x-back,y-right,z-up" and m["rpy_deg"] == pytest.approx([1.5, -3, 2])
    assert m["imu_time_offset_s"] == -0.1                      # stamps 0.1 s late
    # navigate used exactly that mounting (its JSON echoes the Mounting it applied)
    used = cli_run["doc"]["mounting"]
    np.testing.assert_allclose(used["C_bs"], m["C_bs"], atol=1e-15)
    assert used["imu_time_offset_s"] == -0.1
    assert cli_run["doc"]["config"]["gnss_sigma_scale"] == 2.0
    # the filter's defaults otherwise: nothing but the declarations in the nav TOML
    keys = {ln.split("=")[0].strip() for ln in cli_run["nav_toml"].read_text().splitlines()
            if "=" in ln}
    assert keys == {"gnss_sigma_scale", "axes", "rpy_deg", "imu_time_offset_s",
                    "gnss_time_offset_s"}


def test_no_lock_out(cli_run: dict[str, Any]) -> None:
    assert cli_run["status"] == 0, cli_run["stderr"]              # not exit 3 (inconsistent)
    res = cli_run["doc"]["result"]
    assert res["consistent"] and res["failure_reason"] is None   # the verdict
    assert res["init_method"] == "motion_gnss"                   # the moving start
    stats = {s["kind"]: s for s in res["stats"]}
    pos = stats["gnss_pos"]
    cfg = scn.load_scenario(SCENARIO)
    (b0, b1), = cfg.gnss.outlier_windows
    n_burst = int(math.floor(b1) - math.ceil(b0) + 1)          # 1 Hz fixes in [100, 105]: 6
    assert pos["n_recoveries"] == 0                              # measured 0: never locked out
    # most fixes accepted outside the burst (measured: 286 accepted of 292, the 6 rejected
    # are the burst's); bound: at most 2 % of the other fixes lost
    n_fix = pos["n_accepted"] + pos["n_rejected"]
    assert pos["n_accepted"] >= 0.98 * (n_fix - n_burst)
    assert stats["gnss_vel"]["n_recoveries"] == 0
    # valid epochs: only the burst's rejection streak may flag epochs (measured 40 of 3404,
    # 1.2 %); bound 5 %
    valid = cli_run["traj"]["valid"]
    assert np.mean(valid == 1) >= 0.95


def test_position_nees_in_band(cli_run: dict[str, Any]) -> None:
    tr = cli_run["traj"]
    t_init = cli_run["doc"]["result"]["init_time_s"]
    sel = (tr["valid"] == 1) & np.isfinite(tr["nees_pos"]) & (tr["time"] > t_init)
    assert sel.mean() > 0.95
    m = float(np.mean(tr["nees_pos"][sel]))
    assert NEES_BAND[0] <= m <= NEES_BAND[1], m                 # measured 1.29 (seed 0)


def test_outage_errors_within_twice_sigma(cli_run: dict[str, Any]) -> None:
    tr = cli_run["traj"]
    cfg = scn.load_scenario(SCENARIO)
    assert len(cfg.gnss.outages) == 3
    for t0, t1 in cfg.gnss.outages:
        assert t1 - t0 == 15.0
        k = int(np.argmin(np.abs(tr["time"] - t1)))
        assert abs(tr["time"][k] - t1) < 0.06
        err = math.hypot(tr["err_n"][k], tr["err_e"][k])
        sig = math.hypot(tr["sigma_n"][k], tr["sigma_e"][k])
        # measured (seed 0): 1.71 m vs σ_h 1.12 m, 0.64 vs 1.00, 0.64 vs 0.87
        assert err <= OUTAGE_FACTOR * sig, (t0, t1, err, sig)


def test_burst_is_rejected_not_absorbed(cli_run: dict[str, Any]) -> None:
    tr = cli_run["traj"]
    cfg = scn.load_scenario(SCENARIO)
    (b0, b1), = cfg.gnss.outlier_windows
    sel = (tr["time"] >= b0) & (tr["time"] <= b1 + 5.0)
    err = np.hypot(tr["err_n"][sel], tr["err_e"][sel])
    assert err.max() < BURST_MAX_ERR_M, err.max()               # measured 1.43 m
    pos = {s["kind"]: s for s in cli_run["doc"]["result"]["stats"]}["gnss_pos"]
    n_burst = int(math.floor(b1) - math.ceil(b0) + 1)
    assert pos["n_rejected"] + pos["n_downweighted"] >= n_burst  # measured 6 rejected


# ----------------------------------------------------------------------------- in memory

@pytest.fixture(scope="module")
def memory_run() -> tuple[drv.Drive, ekf.NavResult]:
    cfg = scn.load_scenario(SCENARIO)
    model = drv.load_noise_model(str(cfg.noise))
    d = drv.simulate_drive(cfg, model, 0)
    inp = to_nav.inputs_from_drive(d)
    imu = apply_mounting(inp.imu, to_nav.mounting_from_drive(d))
    nc = config.config_from_drive(d, gnss_sigma_scale=drv.nav_declarations(cfg)
                                  ["gnss_sigma_scale"])
    return d, ekf.run(imu, model, nc, inp.gnss, inp.wheels)


def test_update_log_rejects_the_burst_only(memory_run: tuple[drv.Drive, ekf.NavResult]) -> None:
    d, r = memory_run
    assert d.gnss is not None
    kinds = [s.kind for s in r.stats]
    k_pos = kinds.index("gnss_pos")
    t = np.asarray(r.update_time)
    st = np.asarray(r.update_status)
    pos = np.asarray(r.update_kind) == k_pos
    burst_t = np.asarray(d.gnss.time)[np.asarray(d.gnss.outlier)]
    in_burst = pos & np.isin(np.round(t, 6), np.round(burst_t, 6))
    assert in_burst.sum() == burst_t.size == 6
    # every outlier rejected (measured NIS 724-4239 against a gate of 21.1) ...
    assert np.all(st[in_burst] == 0)
    # ... and every other fix applied (measured: all 286, 6 of them down-weighted)
    assert np.all(np.isin(st[pos & ~in_burst], (1, 2)))
    assert not np.any(st == 3)                                   # no recovery of any kind
    assert r.consistent


def test_in_memory_run_matches_the_acceptance(memory_run: tuple[drv.Drive, ekf.NavResult]
                                              ) -> None:
    d, r = memory_run
    e = evaluate.compare(r, to_nav.truth_from_drive(d))
    assert r.valid is not None
    sel = e.valid & np.asarray(r.valid) & np.isfinite(e.nees_pos)
    m = float(np.mean(e.nees_pos[sel]))
    assert NEES_BAND[0] <= m <= NEES_BAND[1], m                 # measured 1.29 (seed 0)
    for _, t1 in d.config.gnss.outages:
        k = int(np.argmin(np.abs(r.time - t1)))
        err = math.hypot(*e.err_ned[k, :2])
        assert err <= OUTAGE_FACTOR * math.hypot(*r.sigma_pos[k, :2]), (t1, err)
