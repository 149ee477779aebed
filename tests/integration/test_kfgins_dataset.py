"""End to end: a simulated drive written in the KF-GINS layout (header-less FRD IMU increments,
7-column GNSS, truth.nav, kf-gins.yaml) runs with ONE command, ``imunoise navigate
--kfgins-config kf-gins.yaml --truth truth.nav --nav-out out.nav --json``, and

(a) gives the trajectory of the same drive through imunoise's own CSV layout (``imu.csv`` with
    ``dtheta_*``/``dv_*`` increments in FLU, ``gnss.csv``; read by :mod:`imunoise.nav.io`, run
    in ``body_frame="flu"`` with the FLU lever arm) to the text precision of the written
    outputs. Why that bound: both layouts are written with the shortest round-trip decimal
    (``repr``), so both readers return the same float64 values (FRD = diag(1, −1, −1) FLU is
    an exact negation; degrees → radians by the same factor), and the filter converts FLU to
    its internal FRD by the same exact negation; the two runs are the same computation. What
    is left is the rounding of the output text: ``traj.csv`` writes lat/lon with 14
    significant digits (≤ 0.5e-12 deg at |lat|, |lon| < 100°), h and v with 12 (≤ 5e-12
    relative; the compiled formatter may add one unit of the last digit, so the bound is 1.5
    units + 1 ulp), the ``.nav`` ``%.9f`` (≤ 5e-10 absolute). Measured (seed 3): largest
    |traj.csv − CSV-layout run| = 0.34 of that bound (i.e. half a unit: rounding only).
(b) is consistent with the truth: at the last epoch the position, velocity and attitude errors
    against truth.nav are inside the filter's own 3σ (NEES ≤ χ²₃(0.9973) = 14.16), as
    tests/integration/test_nav_drive.py checks its final epoch. Measured: NEES 9.3 (position),
    4.5 (velocity), 2.8 (attitude).

The drive: the ``parking`` scenario (2.4 min, 200 Hz, ADIS16465-1), white GNSS errors (KF-GINS
has no GNSS error states), on GPS seconds of week from 456 300 s (the Leador data set's).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.stats import chi2

from imunoise.constants import DEG
from imunoise.nav import evaluate, io, kfgins
from imunoise.nav.filter import ekf
from imunoise.simulate import drive as drv
from imunoise.simulate import scenario as scn
from imunoise.simulate import to_nav

SOW0 = 456300.0
RATE = 200.0
CORR_H = 1.0
FLU_TO_FRD = np.array([1.0, -1.0, -1.0])


def _rows(path: Path, data: np.ndarray, header: str = "", sep: str = " ") -> Path:
    lines = [header] if header else []
    lines += [sep.join(repr(float(x)) for x in r) for r in data]
    path.write_text("\n".join(lines) + "\n")
    return path


def _noise_block(model: Any) -> dict[str, list[float]]:
    """The KF-GINS imunoise block (its units) of the simulator's model: arw/vrw the white
    densities; one GM bias per axis with T = 1 h whose driving PSD 2σ²/T equals the model's
    bias-drift PSD (K² + Σ 2σ_i²/τ_i); the turn-on bias as initb*std (the mapping of
    benchmarks/kfgins_io.py ``noise_params``)."""
    out: dict[str, list[float]] = {k: [] for k in (
        "arw", "vrw", "gbstd", "abstd", "gsstd", "asstd", "initbgstd", "initbastd")}
    t_s = CORR_H * 3600.0
    for kind, axes in (("g", model.gyro), ("a", model.accel)):
        for ax in axes:
            ft = ax.filter_terms(sample_rate=RATE)
            q = ft.random_walk ** 2 + sum(2.0 * g.sigma ** 2 / g.tau_c for g in ft.gauss_markov)
            gm = math.sqrt(q * t_s / 2.0)
            sf = (ft.scale_factor or 1e-5) * 1e6
            if kind == "g":
                out["arw"].append(ft.white / DEG * 60.0)
                out["gbstd"].append(gm / DEG * 3600.0)
                out["initbgstd"].append((ft.turn_on_bias or 0.0) / DEG * 3600.0)
                out["gsstd"].append(sf)
            else:
                out["vrw"].append(ft.white * 60.0)
                out["abstd"].append(gm / 1e-5)
                out["initbastd"].append((ft.turn_on_bias or 0.0) / 1e-5)
                out["asstd"].append(sf)
    return out


def _text_bound(x: np.ndarray, digits: int) -> np.ndarray:
    """Largest text rounding of ``x`` written with ``digits`` significant digits by
    imunoise's compiled formatter: ½ unit of the last digit, + 1 unit in rare cases
    (:mod:`imunoise.recording.writer`), + 1 ulp of the float64 read back."""
    a = np.abs(x)
    unit = 10.0 ** (np.floor(np.log10(np.where(a > 0, a, 1e-300))) - (digits - 1))
    return 1.5 * unit + np.spacing(a) + 1e-300


def _vec(v: Any) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    d0 = tmp_path_factory.mktemp("kfgins")
    model = drv.load_noise_model("adis16465-1")
    cfg_d = scn.load_scenario("parking")
    cfg_d = dataclasses.replace(cfg_d, gnss=dataclasses.replace(cfg_d.gnss,
                                                                correlation_time=0.0))
    d = drv.simulate_drive(cfg_d, model, seed=3)
    inp = to_nav.inputs_from_drive(d)
    assert inp.gnss is not None
    t = inp.imu.time + SOW0
    dt = 1.0 / RATE
    assert np.allclose(np.diff(inp.imu.time), dt, rtol=0, atol=1e-9)
    if inp.imu.kind == "rate":   # rates are means over (t_{k-1}, t_k]: increments = rate·dt
        dth, dv = inp.imu.gyro * dt, inp.imu.accel * dt
    else:
        dth, dv = np.asarray(inp.imu.gyro), np.asarray(inp.imu.accel)
    ds = d0 / "dataset"
    ds.mkdir()
    _rows(ds / "imu.txt", np.column_stack([t, dth * FLU_TO_FRD, dv * FLU_TO_FRD]), sep=", ")
    _rows(d0 / "imu.csv", np.column_stack([t, dth, dv]),
          "time [s],dtheta_x [rad],dtheta_y [rad],dtheta_z [rad],dv_x [m/s],dv_y [m/s],"
          "dv_z [m/s]", sep=",")
    g = inp.gnss
    tg = g.time + SOW0
    lat, lon = np.degrees(g.lla[:, 0]), np.degrees(g.lla[:, 1])
    _rows(ds / "gnss.txt", np.column_stack([tg, lat, lon, g.lla[:, 2], g.sigma_enu[:, 1],
                                            g.sigma_enu[:, 0], g.sigma_enu[:, 2]]), sep="\t")
    _rows(d0 / "gnss.csv", np.column_stack([tg, lat, lon, g.lla[:, 2], g.sigma_enu]),
          "time [s],lat [deg],lon [deg],h [m],sigma_e [m],sigma_n [m],sigma_u [m]", sep=",")
    truth = to_nav.truth_from_drive(d)
    every = round(RATE / 10)
    k = np.arange(0, truth.time.size, every)
    if k[-1] != truth.time.size - 1:
        k = np.append(k, truth.time.size - 1)     # the last output epoch is the last sample
    tr = truth.at(truth.time[k])
    nav = np.column_stack([np.zeros(tr.time.size), tr.time + SOW0, np.degrees(tr.lla[:, :2]),
                           tr.lla[:, 2], tr.v_ned, np.degrees(tr.rpy_ned)])
    (ds / "truth.nav").write_text("".join("".join(f"{x:<15.9f} " for x in r) + "\n"
                                          for r in nav))
    tr0 = truth.at([inp.imu.time[0]])
    lever_flu = np.asarray(d.config.gnss.lever_arm_b, dtype=np.float64)   # antenna, FLU
    n = _noise_block(model)
    yaml = "\n".join([
        "# KF-GINS configuration of a simulated drive (imunoise tests)",
        'imupath: "./dataset/imu.txt"', 'gnsspath: "./dataset/gnss.txt"',
        'outputpath: "./dataset"', "imudatalen: 7", f"imudatarate: {round(RATE)}",
        f"starttime: {float(t[0])!r}", "endtime: -1",
        f"initpos: {_vec([*np.degrees(tr0.lla[0, :2]), tr0.lla[0, 2]])}",
        f"initvel: {_vec(tr0.v_ned[0])}", f"initatt: {_vec(np.degrees(tr0.rpy_ned[0]))}",
        "initgyrbias: [0, 0, 0]", "initaccbias: [0, 0, 0]", "initgyrscale: [0, 0, 0]",
        "initaccscale: [0, 0, 0]",
        "initposstd: [0.5, 0.5, 0.5]", "initvelstd: [0.05, 0.05, 0.05]",
        "initattstd: [0.5, 0.5, 1.0]",
        f"initbgstd: {_vec(n['initbgstd'])}", f"initbastd: {_vec(n['initbastd'])}",
        "imunoise:", f"  arw: {_vec(n['arw'])}", f"  vrw: {_vec(n['vrw'])}",
        f"  gbstd: {_vec(n['gbstd'])}", f"  abstd: {_vec(n['abstd'])}",
        f"  gsstd: {_vec(n['gsstd'])}", f"  asstd: {_vec(n['asstd'])}",
        f"  corrtime: {CORR_H!r}",
        f"antlever: {_vec(lever_flu * FLU_TO_FRD)}", ""])
    (ds / "kf-gins.yaml").write_text(yaml)
    return {"root": d0, "yaml": ds / "kf-gins.yaml", "truth": ds / "truth.nav",
            "lever_flu": lever_flu}


def test_kfgins_dataset_one_command(dataset: dict[str, Any], tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str],
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    from imunoise.cli import main

    # run from elsewhere: "./dataset/..." resolves against the YAML directory's parent
    monkeypatch.chdir(tmp_path)
    out, nav = tmp_path / "traj.csv", tmp_path / "out.nav"
    pos, geo, kml = tmp_path / "out.pos", tmp_path / "out.geojson", tmp_path / "out.kml"
    code = main(["navigate", "--kfgins-config", str(dataset["yaml"]), "--out", str(out),
                 "--truth", str(dataset["truth"]), "--nav-out", str(nav), "--json",
                 "--pos-out", str(pos), "--geojson-out", str(geo), "--kml-out", str(kml),
                 "--track-every", "10", "--gps-week", "2200"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    doc = json.loads(cap.out)
    assert doc["config"]["body_frame"] == "frd" and doc["config"]["layout"] == "ins21"
    assert doc["result"]["init_method"] == "given" and doc["result"]["consistent"]
    assert doc["outputs"]["KF-GINS .nav"] == str(nav)

    # (a) the same drive through imunoise's own CSV layout (FLU), same model/initial state
    kf = kfgins.read_config(dataset["yaml"])
    cfg_flu = kf.nav_config(body_frame="flu",
                            gnss_lever_arm_b=tuple(float(x) for x in dataset["lever_flu"]))
    ref_chunks = list(ekf.run_stream(io.iter_imu(dataset["root"] / "imu.csv"),
                                     kf.noise_model(), cfg_flu,
                                     io.read_gnss(dataset["root"] / "gnss.csv"), None,
                                     kf.initial_state()))
    t_ref = np.concatenate([c.time for c in ref_chunks])
    lla = np.concatenate([c.lla for c in ref_chunks])
    v = np.concatenate([c.v_ned for c in ref_chunks])
    rpy = np.concatenate([c.rpy for c in ref_chunks])
    body = [ln for ln in out.read_text().splitlines() if not ln.startswith("#")]
    names = [c.split(" [")[0] for c in body[0].split(",")]
    vals = np.array([[float(x) for x in ln.split(",")] for ln in body[1:]])
    traj = {nm: vals[:, j] for j, nm in enumerate(names)}
    np.testing.assert_array_equal(traj["time"], t_ref)       # times written as repr
    worst = 0.0
    for name, ref, digits in (("lat", np.degrees(lla[:, 0]), 14),
                              ("lon", np.degrees(lla[:, 1]), 14), ("h", lla[:, 2], 12),
                              ("v_n", v[:, 0], 12), ("v_e", v[:, 1], 12),
                              ("v_d", v[:, 2], 12)):
        ratio = np.abs(traj[name] - ref) / _text_bound(ref, digits)
        assert np.all(ratio <= 1.0), (name, float(ratio.max()))
        worst = max(worst, float(ratio.max()))
    print("largest |traj.csv - CSV-layout run| / text bound:", worst)
    back = kfgins.read_nav(nav)                                 # out.nav: %.9f
    np.testing.assert_allclose(back.time, t_ref, rtol=0, atol=5e-10)
    np.testing.assert_allclose(np.degrees(back.lla[:, :2]), np.degrees(lla[:, :2]), rtol=0,
                               atol=5e-10)
    np.testing.assert_allclose(back.v_ned, v, rtol=0, atol=5e-10)
    d_rpy = np.degrees(back.rpy_ned - rpy)
    assert float(np.max(np.abs((d_rpy + 180.0) % 360.0 - 180.0))) <= 5e-10
    assert kfgins.read_nav_week(nav) == 2200
    g = io.read_gnss(pos)                                       # RTKLIB week tow, %.6f tow
    np.testing.assert_allclose(g.time, t_ref, rtol=0, atol=5e-7)
    np.testing.assert_allclose(np.degrees(g.lla[:, :2]), np.degrees(lla[:, :2]), rtol=0,
                               atol=5e-10)                      # %14.9f deg
    coords = json.loads(geo.read_text())["geometry"]["coordinates"]
    assert len(coords) == len(range(0, t_ref.size, 10)) + ((t_ref.size - 1) % 10 != 0)
    np.testing.assert_allclose(coords[-1][:2], np.degrees(lla[-1, [1, 0]]), rtol=0,
                               atol=5e-10)                      # [lon, lat], the last epoch
    assert kml.read_text().count("\n") > len(coords)

    # (b) against truth.nav: the last epoch inside the filter's own 3σ (3-dof NEES)
    truth = io.read_truth(dataset["truth"])                     # .nav found by content
    err = evaluate.compare(ref_chunks[-1], truth)
    lim = float(chi2.ppf(0.9973, 3))
    last = (float(err.nees_pos[-1]), float(err.nees_vel[-1]), float(err.nees_att[-1]))
    print("final NEES pos, vel, att:", last, "limit", lim)
    assert all(x <= lim for x in last), last
    assert doc["errors"] is not None and doc["errors"]["n_epochs"] == t_ref.size
