"""Tests of the IMU mounting rotation and the clock offsets (imunoise.nav.mounting) and their
nav TOML form: a drive simulated with the IMU mounted x-back, y-right, z-up and tilted 6.6°,
its samples rotated and its stamps 0.125 s late, gives back the body-frame samples and the
unmounted filter run once the mounting is declared; left-handed axes are refused by name."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from imunoise.constants import DEG
from imunoise.errors import InputError
from imunoise.geo import attitude
from imunoise.nav import config
from imunoise.nav.filter import ekf
from imunoise.nav.inputs import GnssInput, ImuInput
from imunoise.nav.mounting import Mounting, apply_gnss_offset, apply_mounting, axes_matrix
from imunoise.simulate import drive as drv
from imunoise.simulate import scenario as scn
from imunoise.simulate import to_nav

TILT = 6.6 * DEG
LATE = 0.125           # the file stamps are 0.125 s late: t_file = t_true + 0.125


def _mounted() -> Mounting:
    return Mounting(axes="x-back,y-right,z-up", rpy=(0.0, TILT, 0.0),
                    imu_time_offset_s=-LATE, gnss_time_offset_s=-LATE)


@pytest.fixture(scope="module")
def parking() -> dict[str, Any]:
    d = drv.simulate_drive(scn.load_scenario("parking"), drv.load_noise_model("adis16465-1"), 5)
    inputs = to_nav.inputs_from_drive(d)
    model = drv.load_noise_model("adis16465-1")
    cfg = config.config_from_drive(d)
    ref = ekf.run(inputs.imu, model, cfg, inputs.gnss, inputs.wheels)
    return {"drive": d, "inputs": inputs, "model": model, "cfg": cfg, "ref": ref}


def _as_mounted(imu: ImuInput, m: Mounting) -> ImuInput:
    """What the mounted IMU writes: v_s = C_bsᵀ v_b, stamps late by LATE."""
    C = m.C_bs
    return ImuInput(imu.time + LATE, imu.gyro @ C, imu.accel @ C, kind=imu.kind)


# ----------------------------------------------------------------------------- rotation

def test_axis_strings_and_frames() -> None:
    C = axes_matrix("x-back,y-right,z-up")
    np.testing.assert_array_equal(C, np.diag([-1.0, -1.0, 1.0]))   # FLU: back, right, up
    np.testing.assert_array_equal(axes_matrix("bru"), C)
    np.testing.assert_array_equal(axes_matrix("z-up, x-rear, y-right"), C)
    np.testing.assert_array_equal(axes_matrix("flu"), np.eye(3))
    np.testing.assert_array_equal(axes_matrix("frd", "frd"), np.eye(3))
    np.testing.assert_array_equal(axes_matrix("frd"), attitude.C_FRD_FLU)
    m = Mounting(axes="x-right,y-forward,z-up")           # columns: IMU axes in the body
    np.testing.assert_array_equal(m.C_bs, [[0, 1, 0], [-1, 0, 0], [0, 0, 1]])
    np.testing.assert_allclose(m.matrix_to("frd"), attitude.C_FRD_FLU @ m.C_bs)
    # axes then tilt: C_bs = R(rpy) P; rpy alone equals rpy_to_dcm
    full = _mounted()
    np.testing.assert_allclose(full.C_bs, attitude.rpy_to_dcm([0.0, TILT, 0.0]) @ C,
                               atol=1e-15)
    np.testing.assert_allclose(full.C_bs @ full.C_bs.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(full.C_bs) == pytest.approx(1.0, abs=1e-15)
    r = Mounting(rpy=(0.1, -0.2, 0.3))
    np.testing.assert_array_equal(r.C_bs, attitude.rpy_to_dcm([0.1, -0.2, 0.3]))
    np.testing.assert_array_equal(Mounting(matrix=r.C_bs).C_bs, r.C_bs)
    assert Mounting().is_identity and not full.is_identity
    assert "x-back,y-right,z-up" in full.describe()


@pytest.mark.parametrize("axes", ["x-forward,y-left,z-down", "fld", "x-back,y-right,z-down"])
def test_left_handed_axes_are_refused_by_name(axes: str) -> None:
    with pytest.raises(InputError, match=rf"axes '{axes}'.*left-handed"):
        Mounting(axes=axes)
    toml = f'[mounting]\naxes = "{axes}"\n'
    with pytest.raises(config.ConfigError, match=rf"nav\.toml: mounting\.axes: .*{axes}.*"
                                                 "left-handed"):
        config.loads_run_config(toml, "nav.toml")


@pytest.mark.parametrize(("kw", "match"), [
    ({"axes": "x-back,y-back,z-up"}, "same vehicle axis"),
    ({"axes": "x-back,y-right"}, "axis z is not given"),
    ({"axes": "x-sideways,y-right,z-up"}, "cannot read"),
    ({"axes": "bxu"}, "three letters"),
    ({"matrix": np.diag([1.0, 1.0, -1.0])}, "reflection"),
    ({"matrix": [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}, "not orthonormal"),
    ({"matrix": np.eye(3), "rpy": (0, 0, 0)}, "not both"),
    ({"rpy": (0.0, math.nan, 0.0)}, "Mounting.rpy"),
    ({"imu_time_offset_s": math.inf}, "Mounting.imu_time_offset_s"),
    ({"body_frame": "enu"}, "Mounting.body_frame"),
])
def test_bad_mountings_name_the_field(kw: dict[str, Any], match: str) -> None:
    with pytest.raises(InputError, match=match):
        Mounting(**kw)


# ------------------------------------------------------------------- samples and the filter

def test_apply_mounting_gives_back_the_body_samples(parking: dict[str, Any]) -> None:
    imu = parking["inputs"].imu
    m = _mounted()
    raw = _as_mounted(imu, m)
    assert np.max(np.abs(raw.accel - imu.accel)) > 1.0            # really rotated
    back = apply_mounting(raw, m)
    np.testing.assert_allclose(back.gyro, imu.gyro, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back.accel, imu.accel, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back.time, imu.time, rtol=0, atol=1e-13)
    assert back.kind == imu.kind
    # increments rotate the same way; FRD target = C_FRD_FLU applied
    inc = ImuInput(raw.time, raw.gyro * 0.005, raw.accel * 0.005, kind="increment")
    b2 = apply_mounting(inc, m, body_frame="frd")
    assert b2.kind == "increment"
    np.testing.assert_allclose(b2.accel, imu.accel * 0.005 @ attitude.C_FRD_FLU, atol=1e-12)
    assert apply_mounting(imu, Mounting()) is imu
    # a mounting whose C_bs is not symmetric (the x-back/z-up tilt is): C_bs, not C_bsᵀ
    g = Mounting(axes="x-right,y-forward,z-up", rpy=(0.02, TILT, -0.03))
    assert np.max(np.abs(g.C_bs - g.C_bs.T)) > 0.5
    raw_g = ImuInput(imu.time, imu.gyro @ g.C_bs, imu.accel @ g.C_bs)
    back_g = apply_mounting(raw_g, g)
    np.testing.assert_allclose(back_g.gyro, imu.gyro, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back_g.accel, imu.accel, rtol=0, atol=1e-12)


def test_time_offset_is_removed_exactly_on_gps_seconds_of_week() -> None:
    t = 5.0e5 + np.arange(2000) / 200.0            # GPS seconds of week, 200 Hz
    imu = ImuInput(t + LATE, np.zeros((t.size, 3)), np.zeros((t.size, 3)))
    out = apply_mounting(imu, Mounting(imu_time_offset_s=-LATE))
    np.testing.assert_array_equal(out.time, t)
    g = GnssInput(t[::200] + LATE, np.tile([0.7, 0.1, 100.0], (10, 1)), np.ones((10, 3)))
    out_g = apply_gnss_offset(g, Mounting(gnss_time_offset_s=-LATE))
    assert out_g is not None
    np.testing.assert_array_equal(out_g.time, t[::200])
    assert apply_gnss_offset(None, Mounting()) is None


def test_mounted_and_late_drive_runs_like_the_original(parking: dict[str, Any]) -> None:
    inputs, ref = parking["inputs"], parking["ref"]
    m = _mounted()
    raw_imu = _as_mounted(inputs.imu, m)
    raw_gnss = GnssInput(inputs.gnss.time + LATE, inputs.gnss.lla, inputs.gnss.sigma_enu,
                         inputs.gnss.v_enu, inputs.gnss.sigma_v)
    imu = apply_mounting(raw_imu, m)
    gnss = apply_gnss_offset(raw_gnss, m)
    res = ekf.run(imu, parking["model"], parking["cfg"], gnss, inputs.wheels)
    assert res.time.shape == ref.time.shape
    np.testing.assert_allclose(res.time, ref.time, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.lla[:, :2], ref.lla[:, :2], rtol=0, atol=1e-12)  # ~6 µm
    np.testing.assert_allclose(res.lla[:, 2], ref.lla[:, 2], rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.v_ned, ref.v_ned, rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.rpy, ref.rpy, rtol=0, atol=1e-8)
    # the raw axes without the mounting are a different (wrong) run
    bad = ekf.run(raw_imu, parking["model"], parking["cfg"], raw_gnss, inputs.wheels)
    n = min(bad.time.size, ref.time.size)
    assert np.max(np.abs(bad.rpy[:n] - ref.rpy[:n])) > 0.1


# ----------------------------------------------------------------------------- TOML

def test_run_config_reads_mounting_and_offsets(tmp_path: Any) -> None:
    text = """
body_frame = "flu"
align_s = 20
[mounting]
axes = "x-back,y-right,z-up"
rpy_deg = [0.0, 6.6, 0.0]
imu_time_offset_s = -0.125
gnss_time_offset_s = 0.05
"""
    p = tmp_path / "nav.toml"
    p.write_text(text, encoding="utf-8")
    rc = config.load_run_config(p)
    assert rc.nav.align_s == 20.0 and rc.initial is None
    np.testing.assert_allclose(rc.mounting.C_bs, _mounted().C_bs, atol=1e-15)
    assert rc.mounting.imu_time_offset_s == -0.125
    assert rc.mounting.gnss_time_offset_s == 0.05
    assert rc.heights.gnss == "ellipsoidal"
    frd = config.loads_run_config('body_frame = "frd"\n[mounting]\naxes = "bld"\n', "x.toml")
    assert frd.mounting.body_frame == "frd"
    np.testing.assert_array_equal(frd.mounting.C_bs, np.diag([-1.0, -1.0, 1.0]))
    mat = config.loads_run_config("[mounting]\nmatrix = [[-1, 0, 0], [0, -1, 0], [0, 0, 1]]\n")
    np.testing.assert_array_equal(mat.mounting.C_bs, np.diag([-1.0, -1.0, 1.0]))
    plain = config.loads_run_config("align_s = 3\n")
    assert plain.mounting.is_identity
    # load_config keeps working, and refuses what it would ignore
    assert config.load_config(_w(tmp_path, "align_s = 3\n"))[0].align_s == 3.0
    with pytest.raises(config.ConfigError, match=r"mounting.*load_run_config"):
        config.load_config(p)


def _w(tmp_path: Any, text: str) -> Any:
    p = tmp_path / "plain.toml"
    p.write_text(text, encoding="utf-8")
    return p


@pytest.mark.parametrize(("text", "match"), [
    ("[mounting]\naxis = 'bru'\n", r"x\.toml: mounting\.axis: unknown key \(did you mean "
                                   "'axes'"),
    ("[mounting]\nrpy_deg = [0, 1]\n", r"mounting\.rpy_deg: expected a list of 3"),
    ("[mounting]\nmatrix = [[1, 0, 0], [0, 1, 0]]\n", r"mounting\.matrix: expected 3 rows"),
    ("[mounting]\nmatrix = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\naxes = 'flu'\n",
     r"mounting\.matrix: give matrix alone"),
    ("[mounting]\nimu_time_offset_s = 'late'\n", r"mounting\.imu_time_offset_s: expected a "
                                                 "number"),
    ("[mounting]\naxes = 3\n", r"mounting\.axes: expected a string"),
    ("mounting = 3\n", r"x\.toml: mounting: expected a table"),
])
def test_mounting_toml_errors_name_file_and_key(text: str, match: str) -> None:
    with pytest.raises(config.ConfigError, match=match):
        config.loads_run_config(text, "x.toml")
