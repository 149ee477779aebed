"""The KF-GINS data layout (imunoise.nav.kfgins) and the trajectory writers
(imunoise.nav.trajectory_formats): readers against hand-written files and closed forms, the
YAML subset against hand-computed SI values, the writers through imunoise's own readers."""

from __future__ import annotations

import json
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from imunoise.constants import DEG
from imunoise.errors import InputError
from imunoise.geo import attitude
from imunoise.nav import io, kfgins
from imunoise.nav import trajectory_formats as tf
from imunoise.nav.filter import ekf
from imunoise.nav.table import NavFileError
from tests.nav_helpers import static_imu

LAT, LON, H = 30.4447873701, 114.4718632047, 20.899


# ------------------------------------------------------------------------------ readers

def test_imu_file_values_delimiters_chunks_and_endtime(tmp_path: Path) -> None:
    p = tmp_path / "imu.txt"
    p.write_text("100.000, 1e-4, -2e-4\t3e-4  0.01,-0.02, -0.049\n"
                 "\n"
                 "100.005 2e-4 -3e-4 4e-4 0.011 -0.021 -0.05\n"
                 "100.010\t3e-4\t-4e-4\t5e-4\t0.012\t-0.022\t-0.051\n"
                 "100.015,4e-4,-5e-4,6e-4,0.013,-0.023,-0.052\n")
    imu = kfgins.read_imu(p)
    assert imu.kind == "increment"
    np.testing.assert_array_equal(imu.time, [100.0, 100.005, 100.01, 100.015])
    np.testing.assert_array_equal(imu.gyro[0], [1e-4, -2e-4, 3e-4])      # FRD, as written
    np.testing.assert_array_equal(imu.accel[3], [0.013, -0.023, -0.052])
    chunks = list(kfgins.iter_imu(p, rows=2))
    assert [c.time.size for c in chunks] == [2, 2]
    np.testing.assert_array_equal(np.concatenate([c.gyro for c in chunks]), imu.gyro)
    cut = kfgins.read_imu(p, end_time=100.01)
    np.testing.assert_array_equal(cut.time, [100.0, 100.005, 100.01])
    with pytest.raises(NavFileError, match="at least 2"):
        kfgins.read_imu(p, end_time=100.001)


@pytest.mark.parametrize(("line", "msg"), [
    ("100.010 1 2 x 4 5 6", r"imu\.txt line 3, column 4: expected a number, got 'x'"),
    ("100.010 1 2 3 4 5", r"imu\.txt line 3: 6 columns, expected 7"),
    ("100.000 1 2 3 4 5 6", r"imu\.txt line 3, column 1: time 100 s is not after the previous "
                            r"row's 100\.005 s \(line 2\)"),
    ("100.010 1 2 3 4 5 nan", r"imu\.txt line 3, column 7: non-finite"),
])
def test_imu_file_errors_name_file_line_column(tmp_path: Path, line: str, msg: str) -> None:
    p = tmp_path / "imu.txt"
    p.write_text("100.000 1 2 3 4 5 6\n100.005 1 2 3 4 5 6\n" + line + "\n")
    with pytest.raises(NavFileError, match=msg):
        kfgins.read_imu(p)


def test_imu_header_line_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "imu.txt"
    p.write_text("time dtheta_x dtheta_y dtheta_z dvel_x dvel_y dvel_z\n100 1 2 3 4 5 6\n")
    with pytest.raises(NavFileError, match=r"imu\.txt line 1, column 1: expected a number"):
        kfgins.read_imu(p)


def test_gnss_file_7_and_13_columns(tmp_path: Path) -> None:
    p = tmp_path / "gnss.txt"
    p.write_text(f"1.0 {LAT} {LON} {H} 0.01 0.02 0.03\n2.0 {LAT} {LON} {H} 0.04 0.05 0.06\n")
    g = kfgins.read_gnss(p)
    np.testing.assert_allclose(g.lla[0], [LAT * math.pi / 180, LON * math.pi / 180, H],
                               rtol=2.3e-16, atol=0)              # 1 ulp of the deg → rad
    np.testing.assert_array_equal(g.sigma_enu, [[0.02, 0.01, 0.03], [0.05, 0.04, 0.06]])
    assert g.v_enu is None and g.quality is None
    p.write_text(f"1.0 {LAT} {LON} {H} 0.01 0.02 0.03 1.5 -2.5 0.5 0.1 0.2 0.3\n")
    g = kfgins.read_gnss(p)
    np.testing.assert_array_equal(g.v_enu, [[-2.5, 1.5, -0.5]])        # [ve, vn, −vd]
    np.testing.assert_array_equal(g.sigma_v, [[0.2, 0.1, 0.3]])
    p.write_text(f"1.0 {LAT} {LON} {H} 0.01 0.0 0.03\n")
    with pytest.raises(NavFileError, match=r"gnss\.txt line 1, column 6: a std must be > 0"):
        kfgins.read_gnss(p)
    p.write_text(f"1.0 {LAT} {LON} {H} 0.01 0.02 0.03\n2.0 {LAT} {LON} {H} 0.01 0.02 0.03 1\n")
    with pytest.raises(NavFileError, match=r"gnss\.txt line 2: 8 columns, expected 7"):
        kfgins.read_gnss(p)


def test_odo_file(tmp_path: Path) -> None:
    p = tmp_path / "ODO.txt"
    p.write_text("10.0, 1.25\n10.1, 1.5\n")
    o = kfgins.read_odo(p)
    np.testing.assert_array_equal(o.time, [10.0, 10.1])
    np.testing.assert_array_equal(o.speed, [1.25, 1.5])
    p.write_text("10.0 1.25 3\n")
    with pytest.raises(NavFileError, match=r"ODO\.txt line 1: 3 columns, expected 2"):
        kfgins.read_odo(p)


def _nav_line(week: float, t: float, rpy_deg: tuple[float, float, float],
              v: tuple[float, float, float] = (1.0, 2.0, 3.0)) -> str:
    vals = [week, t, LAT, LON, H, *v, *rpy_deg]
    return "".join(f"{x:<15.9f} " for x in vals) + "\n"


@pytest.mark.parametrize("rpy_deg", [(0.0, 0.0, 90.0), (5.0, 0.0, 0.0), (0.0, 10.0, 0.0),
                                     (3.0, -7.0, 200.0)])
def test_nav_file_velocity_and_attitude_conversion(tmp_path: Path,
                                                   rpy_deg: tuple[float, float, float]) -> None:
    p = tmp_path / "truth.nav"
    p.write_text(_nav_line(2200, 456300.0, rpy_deg) + _nav_line(2200, 456300.005, rpy_deg))
    tt = kfgins.read_nav(p)
    np.testing.assert_array_equal(tt.time, [456300.0, 456300.005])
    np.testing.assert_array_equal(tt.v_ned[0], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(tt.v_enu[0], [2.0, 1.0, -3.0])         # ve, vn, −vd
    r, pt, y = (x * DEG for x in rpy_deg)
    np.testing.assert_allclose(tt.rpy_ned[0], [r, pt, y if y < math.pi else y - 2 * math.pi],
                               rtol=0, atol=1e-15)
    # closed forms: the FLU forward axis of the same heading/pitch, resolved in ENU, is
    # (sin ψ cos θ, cos ψ cos θ, sin θ); the ENU Euler angles are [roll, −pitch, π/2 − yaw]
    C = np.asarray(attitude.rpy_to_dcm(tt.rpy_enu[0]))
    np.testing.assert_allclose(C @ [1.0, 0, 0], [math.sin(y) * math.cos(pt),
                                                 math.cos(y) * math.cos(pt), math.sin(pt)],
                               atol=1e-15)
    want_yaw = math.remainder(math.pi / 2 - y, 2 * math.pi)
    np.testing.assert_allclose(tt.rpy_enu[0], [r, -pt, want_yaw], atol=1e-14)
    if rpy_deg == (0.0, 0.0, 90.0):       # heading East: ENU yaw 0, FLU left axis = North
        np.testing.assert_allclose(tt.rpy_enu[0], [0.0, 0.0, 0.0], atol=1e-15)
        np.testing.assert_allclose(C @ [0, 1.0, 0], [0.0, 1.0, 0.0], atol=1e-15)
    if rpy_deg == (5.0, 0.0, 0.0):        # heading North, right side down: FLU y-up tilts
        np.testing.assert_allclose(C @ [0, 0, 1.0], [math.sin(r), 0.0, math.cos(r)], atol=1e-15)
    tc = io.read_truth(p)                 # found by content
    np.testing.assert_array_equal(tc.rpy_enu, tt.rpy_enu)
    assert kfgins.read_nav_week(p) == 2200


def test_nav_file_errors(tmp_path: Path) -> None:
    p = tmp_path / "truth.nav"
    p.write_text(_nav_line(0, 2.0, (0, 0, 0)) + _nav_line(0, 1.0, (0, 0, 0)))
    with pytest.raises(NavFileError, match=r"truth\.nav line 2, column 2: time 1 s is not after"):
        kfgins.read_nav(p)
    p.write_text(_nav_line(0, 1.0, (0, 0, 0)) + "0 2 30 114 20 1 2 3 0 0\n")
    with pytest.raises(NavFileError, match=r"truth\.nav line 2: 10 columns, expected 11"):
        kfgins.read_nav(p)
    p.write_text(_nav_line(0.5, 1.0, (0, 0, 0)))
    with pytest.raises(NavFileError, match=r"truth\.nav line 1, column 1: expected a GPS week"):
        kfgins.read_nav(p)
    # a week rollover inside the file: time continues (604799.5 → 604800.5)
    p.write_text(_nav_line(2200, 604799.5, (0, 0, 0)) + _nav_line(2201, 0.5, (0, 0, 0)))
    np.testing.assert_array_equal(kfgins.read_nav(p).time, [604799.5, 604800.5])


# ------------------------------------------------------------------------------- config

YAML = """\
# KF-GINS configuration file (the stock dataset/kf-gins.yaml form)
imupath: "{imu}"     # comment after a value
gnsspath: '{gnss}'
outputpath: "./out"

imudatalen: 7
imudatarate: 200

starttime: 456300
endtime: -1

initpos: [ 30.4447873701, 114.4718632047, 20.899 ]
initvel: [ 0.0, 0.0, 0.0 ]
initatt: [ 0.85421502, -2.03480295, 185.70235133 ]

initgyrbias: [ 0, 0, 0 ]
initaccbias: [ 0, 0, 0 ]
initgyrscale: [ 0, 0, 0 ]
initaccscale: [ 0, 0, 0 ]

initposstd: [ 0.05, 0.05, 0.05 ]
initvelstd: [ 0.05, 0.05, 0.05 ]
initattstd: [ 0.1, 0.1, 0.5 ]

imunoise:
  arw: [0.003, 0.003, 0.003]   # deg/sqrt(h)
  vrw: [0.03, 0.03, 0.03]
  gbstd: [0.027, 0.027, 0.027]
  abstd: [15.0, 15.0, 15.0]
  gsstd: [300.0, 300.0, 300.0]
  asstd: [300.0, 300.0, 300.0]
  corrtime: 4.0

antlever: [ -0.073, 0.302, 0.087 ]
"""


def _dataset(root: Path, imu: str = "imu.txt", gnss: str = "gnss.txt",
             yaml_text: str = YAML) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    (root / "imu.txt").write_text("456300 0 0 0 0 0 -0.049\n456300.005 0 0 0 0 0 -0.049\n")
    (root / "gnss.txt").write_text(f"456300 {LAT} {LON} {H} 0.01 0.02 0.03\n")
    y = root / "kf-gins.yaml"
    y.write_text(yaml_text.format(imu=imu, gnss=gnss))
    return y


def test_config_units_back_to_si(tmp_path: Path) -> None:
    y = _dataset(tmp_path)
    c = kfgins.read_config(tmp_path)                   # the directory form
    assert c.source == y and c.imu_path == tmp_path / "imu.txt"
    assert c.imu_rate_hz == 200 and c.start_time == 456300 and c.end_time is None
    assert c.output_path == "./out" and c.imu_columns == 7
    np.testing.assert_allclose(c.lla, [30.4447873701 * math.pi / 180,
                                       114.4718632047 * math.pi / 180, 20.899], rtol=1e-15)
    np.testing.assert_allclose(c.rpy_ned, np.array([0.85421502, -2.03480295, 185.70235133])
                               * math.pi / 180, rtol=1e-15)
    np.testing.assert_allclose(c.sigma_att, [0.1 * math.pi / 180] * 2 + [0.5 * math.pi / 180])
    # hand-computed: 0.003 deg/√h = 0.003 · (π/180) rad / 60 √s = 8.7266e-7 rad/√s
    np.testing.assert_allclose(c.arw, 8.726646259971648e-07, rtol=1e-14)
    np.testing.assert_allclose(c.vrw, 0.03 / 60, rtol=1e-15)                 # 5e-4 m/s/√s
    np.testing.assert_allclose(c.gbstd, 1.3089969389957472e-07, rtol=1e-14)  # 0.027 deg/h
    np.testing.assert_allclose(c.abstd, 1.5e-4, rtol=1e-14)                  # 15 mGal
    np.testing.assert_allclose(c.gsstd, 3e-4, rtol=1e-14)                    # 300 ppm
    assert c.corr_time == 4.0 * 3600
    np.testing.assert_array_equal(c.lever_arm_frd, [-0.073, 0.302, 0.087])
    np.testing.assert_array_equal(c.sigma_gyro_bias, c.gbstd)              # default: gbstd
    m = c.noise_model()
    g = m.gyro[0]
    assert g.white == c.arw[0] and g.turn_on_bias is None and g.scale_factor == 3e-4
    assert g.gauss_markov[0].sigma == c.gbstd[0] and g.gauss_markov[0].tau_c == 14400.0
    assert m.accel[2].gauss_markov[0].sigma == pytest.approx(1.5e-4, rel=1e-15)
    assert m.accel[2].white == pytest.approx(5e-4, rel=1e-15)
    init = c.initial_state()
    assert init.time == 456300
    np.testing.assert_allclose(init.sigma_nav, [0.05] * 6 + [0.1 * DEG] * 2 + [0.5 * DEG])
    cfg = c.nav_config()
    assert cfg.body_frame == "frd" and cfg.layout == "ins21" and not cfg.use_gnss_velocity
    assert cfg.gnss_lever_arm_b == (-0.073, 0.302, 0.087) and not cfg.nhc and not cfg.zupt


def test_config_optional_std_and_initial_bias(tmp_path: Path) -> None:
    text = YAML.replace("initgyrbias: [ 0, 0, 0 ]", "initgyrbias: [ 36, 0, 0 ]").replace(
        "antlever:", "initbgstd: [ 0.5, 0.5, 0.5 ]\nantlever:")
    _dataset(tmp_path, yaml_text=text)
    c = kfgins.read_config(tmp_path / "kf-gins.yaml")
    np.testing.assert_allclose(c.gyro_bias, [36 * math.pi / 180 / 3600, 0, 0], rtol=1e-15)
    np.testing.assert_allclose(c.sigma_gyro_bias, 0.5 * math.pi / 180 / 3600, rtol=1e-15)
    g = c.noise_model().gyro[0]
    assert g.turn_on_bias == pytest.approx(0.5 * math.pi / 180 / 3600, rel=1e-15)
    assert any("random-constant" in n for n in c.notes)
    imu = kfgins.read_imu(c.imu_path)
    comp = c.compensate(imu)          # Δθ − b_g Δt, Δt = 1/200 s: the first sample's, then the
    # stamp difference (456300.005 − 456300 is 0.005 within the stamps' ulp 5.8e-11 s: 1.2e-8)
    np.testing.assert_allclose(comp.gyro[:, 0], -36 * math.pi / 180 / 3600 * 0.005, rtol=1.2e-8)


@pytest.mark.parametrize("key", ["initvelstd", "imupath", "antlever"])
def test_config_missing_key_is_named(tmp_path: Path, key: str) -> None:
    text = "\n".join(ln for ln in YAML.splitlines() if not ln.startswith(key + ":")) + "\n"
    _dataset(tmp_path, yaml_text=text)
    with pytest.raises(InputError, match=rf"kf-gins\.yaml: missing key '{key}'"):
        kfgins.read_config(tmp_path)


def test_config_missing_nested_key_and_bad_values(tmp_path: Path) -> None:
    _dataset(tmp_path, yaml_text=YAML.replace("  corrtime: 4.0\n", ""))
    with pytest.raises(InputError, match=r"missing key 'imunoise\.corrtime'"):
        kfgins.read_config(tmp_path)
    _dataset(tmp_path, yaml_text=YAML.replace("initvel: [ 0.0, 0.0, 0.0 ]", "initvel: [0, 0]"))
    with pytest.raises(InputError, match=r"kf-gins\.yaml line 13, key 'initvel': expected a "
                                         r"list of 3 numbers"):
        kfgins.read_config(tmp_path)
    _dataset(tmp_path, yaml_text=YAML.replace("imudatalen: 7", "imudatalen 7"))
    with pytest.raises(InputError, match=r"kf-gins\.yaml line 6: expected 'key: value'"):
        kfgins.read_config(tmp_path)


def test_config_relative_paths(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # the stock layout: <root>/dataset/kf-gins.yaml with "./dataset/imu.txt", written for
    # KF-GINS run from <root>
    root = tmp_path / "KF-GINS"
    _dataset(root / "dataset", imu="./dataset/imu.txt", gnss="./dataset/gnss.txt")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    c = kfgins.read_config(root / "dataset")                 # (3) the YAML dir's parent
    assert c.imu_path.resolve() == (root / "dataset" / "imu.txt").resolve()
    # (1) the cwd first, as KF-GINS: a cwd with its own dataset/imu.txt wins over the parent
    _dataset(elsewhere / "dataset")
    c = kfgins.read_config(root / "dataset")
    assert c.imu_path == elsewhere / "dataset" / "imu.txt"
    os.remove(elsewhere / "dataset" / "imu.txt")
    # (2) relative to the YAML's directory, with the cwd somewhere else
    _dataset(tmp_path / "d2")
    monkeypatch.chdir(elsewhere)
    assert kfgins.read_config(tmp_path / "d2").gnss_path == tmp_path / "d2" / "gnss.txt"
    os.remove(tmp_path / "d2" / "gnss.txt")
    with pytest.raises(InputError, match=r"kf-gins\.yaml line 3, key 'gnsspath': file "
                                         r"'gnss\.txt' not found relative to the current "
                                         r"directory"):
        kfgins.read_config(tmp_path / "d2")


# -------------------------------------------------------------------- FRD and the writers

@pytest.fixture(scope="module")
def static_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A noise-free static FRD IMU written as a KF-GINS file, run with the KF-GINS config."""
    d = tmp_path_factory.mktemp("kf")
    lla = np.array([LAT * DEG, LON * DEG, H])
    C = np.asarray(attitude.rpy_to_dcm([0.0, 0.0, 90 * DEG]))
    imu = static_imu(C, lla, np.zeros(3), np.zeros(3), seconds=10.0, rate=200.0)
    dt = 1.0 / 200.0
    rows = np.column_stack([imu.time + 1000.0, imu.gyro * dt, imu.accel * dt])
    (d / "imu.txt").write_text("".join(" ".join(repr(float(x)) for x in r) + "\n"
                                       for r in rows))
    (d / "gnss.txt").write_text("".join(f"{1000.0 + k} {LAT!r} {LON!r} {H!r} 0.5 0.5 1.0\n"
                                        for k in range(11)))
    text = YAML.format(imu="imu.txt", gnss="gnss.txt").replace(
        "starttime: 456300", "starttime: 1000").replace(
        "initpos: [ 30.4447873701, 114.4718632047, 20.899 ]", f"initpos: [{LAT}, {LON}, {H}]"
    ).replace("initatt: [ 0.85421502, -2.03480295, 185.70235133 ]", "initatt: [0, 0, 90]"
              ).replace("antlever: [ -0.073, 0.302, 0.087 ]", "antlever: [0, 0, 0]")
    (d / "kf-gins.yaml").write_text(text)
    c = kfgins.read_config(d / "kf-gins.yaml")
    res = ekf.run(kfgins.read_imu(c.imu_path), c.noise_model(), c.nav_config(),
                  kfgins.read_gnss(c.gnss_path), None, c.initial_state())
    flu = ekf.run(kfgins.read_imu(c.imu_path), c.noise_model(),
                  c.nav_config(body_frame="flu"), None, None, c.initial_state())
    return {"dir": d, "res": res, "flu": flu}


def test_frd_file_runs_in_the_frd_frame(static_run: dict[str, Any]) -> None:
    """At rest the FRD accelerometers read −g on z (down): with body_frame 'frd' the filter
    stays at rest; read as FLU the same file is a 2 g fall (the check a wrong flip fails)."""
    res, flu = static_run["res"], static_run["flu"]
    assert float(np.max(np.abs(res.v_ned))) < 1e-3         # measured ≈ 1e-8 m/s
    assert float(np.max(np.abs(flu.v_ned[-1]))) > 100.0    # ≈ 2 g · 10 s ≈ 196 m/s


def test_nav_writer_round_trip(static_run: dict[str, Any], tmp_path: Path) -> None:
    res = static_run["res"]
    w = tf.NavWriter(tmp_path / "out.nav")
    w.write(res)
    w.close()
    line = (tmp_path / "out.nav").read_text().splitlines()[0]
    assert len(line) == 11 * 16 and line.startswith("0.000000000     ")   # "%-15.9lf " × 11
    back = kfgins.read_nav(tmp_path / "out.nav")
    np.testing.assert_allclose(back.time, res.time, rtol=0, atol=5e-10)
    np.testing.assert_allclose(np.degrees(back.lla[:, :2]), np.degrees(res.lla[:, :2]),
                               rtol=0, atol=5e-10)            # %.9f: half the last digit
    np.testing.assert_allclose(back.lla[:, 2], res.lla[:, 2], rtol=0, atol=5e-10)
    np.testing.assert_allclose(back.v_ned, res.v_ned, rtol=0, atol=5e-10)
    d = np.degrees(back.rpy_ned - res.rpy)
    assert float(np.max(np.abs((d + 180) % 360 - 180))) <= 5e-10
    w = tf.NavWriter(tmp_path / "wk.nav", week=2200)
    w.write(res)
    w.close()
    assert kfgins.read_nav_week(tmp_path / "wk.nav") == 2200


def test_pos_writer_round_trip_through_the_rtklib_reader(static_run: dict[str, Any],
                                                        tmp_path: Path) -> None:
    res = static_run["res"]
    w = tf.PosWriter(tmp_path / "out.pos", week=2200)
    w.write(res)
    w.close()
    text = (tmp_path / "out.pos").read_text()
    assert tf.POS_COLUMNS.startswith("%  GPST          latitude(deg) longitude(deg)  height(m)"
                                     "   Q  ns   sdn(m)   sde(m)   sdu(m)  sdne(m)  sdeu(m)  "
                                     "sdun(m) age(s)  ratio")
    assert tf.POS_COLUMNS in text
    g = io.read_gnss(tmp_path / "out.pos")         # detected as RTKLIB by its '%' header
    np.testing.assert_allclose(g.time, res.time, rtol=0, atol=5e-7)   # tow %.6f
    np.testing.assert_allclose(np.degrees(g.lla[:, :2]), np.degrees(res.lla[:, :2]), rtol=0,
                               atol=5e-10)                            # %14.9f deg
    np.testing.assert_allclose(g.lla[:, 2], res.lla[:, 2], rtol=0, atol=5e-5)   # %10.4f
    want = res.sigma_pos[:, [1, 0, 2]]                                # E, N, U
    np.testing.assert_allclose(g.sigma_enu, np.maximum(want, 1e-4), rtol=0, atol=5e-5)
    assert g.v_enu is not None
    np.testing.assert_allclose(g.v_enu, np.column_stack([res.v_ned[:, 1], res.v_ned[:, 0],
                                                         -res.v_ned[:, 2]]), rtol=0,
                               atol=5e-6)                             # %10.5f
    assert set(g.quality.tolist()) <= {tf.Q_VALID, tf.Q_INVALID}
    assert tf.Q_VALID in g.quality


@pytest.mark.parametrize("every", [1, 3])
def test_geojson_and_kml_writers(static_run: dict[str, Any], tmp_path: Path,
                                 every: int) -> None:
    res = static_run["res"]
    n = res.time.size
    idx = list(range(0, n, every))
    if idx[-1] != n - 1:
        idx.append(n - 1)
    w = tf.GeoJsonWriter(tmp_path / "t.geojson", every=every, source="imu.txt")
    w.write(res)
    w.close()
    doc = json.loads((tmp_path / "t.geojson").read_text())
    assert doc["type"] == "Feature" and doc["geometry"]["type"] == "LineString"
    coords = np.array(doc["geometry"]["coordinates"])
    assert coords.shape == (len(idx), 3)
    # RFC 7946 §3.1.1: [longitude, latitude, height above the WGS84 ellipsoid]
    np.testing.assert_allclose(coords[:, 0], np.degrees(res.lla[idx, 1]), rtol=0, atol=5e-10)
    np.testing.assert_allclose(coords[:, 1], np.degrees(res.lla[idx, 0]), rtol=0, atol=5e-10)
    np.testing.assert_allclose(coords[:, 2], res.lla[idx, 2], rtol=0, atol=5e-5)
    assert doc["properties"]["positions"] == len(idx)
    k = tf.KmlWriter(tmp_path / "t.kml", every=every)
    k.write(res)
    k.close()
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    root = ET.parse(tmp_path / "t.kml").getroot()
    text = root.find(".//k:Placemark/k:LineString/k:coordinates", ns)
    assert text is not None and text.text is not None
    pts = np.array([[float(x) for x in t.split(",")] for t in text.text.split()])
    np.testing.assert_allclose(pts, coords[:, :2], rtol=0, atol=1e-9)


def test_track_needs_two_positions_and_abort_leaves_nothing(static_run: dict[str, Any],
                                                            tmp_path: Path) -> None:
    w = tf.GeoJsonWriter(tmp_path / "t.geojson")
    with pytest.raises(InputError, match="no output epoch"):
        w.close()
    w = tf.PosWriter(tmp_path / "x.pos")
    w.write(static_run["res"])
    w.abort()
    assert not list(tmp_path.iterdir())
