"""GNSS fix quality (issue 11 item 3): ``GnssInput.quality`` (RTKLIB Q codes), the ``quality`` /
``Q`` / ``fix_quality`` column of ``gnss.csv``, the per-quality σ floors
``NavConfig.gnss_sigma_floor_m`` (σ = max(σ·scale, floor[Q])) applied by the GNSS units'
``prepare``, dead-reckoning fixes (Q = 7) skipped, and the ``[gnss_sigma_floor]`` TOML table.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from imunoise.errors import InputError
from imunoise.nav import config, io
from imunoise.nav.filter import ekf, session
from imunoise.nav.inputs import GnssInput, GnssSigmaFloor
from imunoise.nav.measurements.kinds import gnss_position, gnss_velocity
from imunoise.simulate import drive as drv
from imunoise.simulate import scenario as scn
from imunoise.simulate import to_nav

_HDR = ("time [s],lat [deg],lon [deg],h [m],sigma_e [m],sigma_n [m],sigma_u [m],"
        "v_e [m/s],v_n [m/s],v_u [m/s],sigma_ve [m/s],sigma_vn [m/s],sigma_vu [m/s]")


def _gnss_csv(tmp_path: Path, qname: str, qs: list[Any], unit: str = "") -> Path:
    lines = [f"{_HDR},{qname}{unit}"]
    for i, q in enumerate(qs):
        lines.append(f"{i}.0,45.0,7.6,290.0,0.01,0.01,0.02,1.0,0.0,0.0,0.01,0.01,0.02,{q}")
    p = tmp_path / "gnss.csv"
    p.write_text("\n".join(lines) + "\n")
    return p


# ----------------------------------------------------------------------------- file, input

@pytest.mark.parametrize(("qname", "unit"), [("quality", " [1]"), ("Q", ""),
                                             ("fix_quality", "")])
def test_read_gnss_quality_column(tmp_path: Path, qname: str, unit: str) -> None:
    g = io.read_gnss(_gnss_csv(tmp_path, qname, [1, 2, 5, 0, 7], unit))
    assert g.quality is not None and g.quality.dtype == np.int64
    assert g.quality.tolist() == [1, 2, 5, 0, 7]
    assert not g.quality.flags.writeable


def test_read_gnss_without_quality_column_has_none(tmp_path: Path) -> None:
    p = tmp_path / "gnss.csv"
    p.write_text("time [s],lat [deg],lon [deg],h [m],sigma_e [m],sigma_n [m],sigma_u [m]\n"
                 "0,45,7.6,290,1,1,2\n1,45,7.6,290,1,1,2\n")
    assert io.read_gnss(p).quality is None


@pytest.mark.parametrize(("bad", "line"), [(8, 4), (1.5, 4), (-1, 4)])
def test_read_gnss_bad_quality_names_the_column(tmp_path: Path, bad: Any, line: int) -> None:
    with pytest.raises(io.NavFileError, match=rf"gnss.csv line {line}, column 'quality'"):
        io.read_gnss(_gnss_csv(tmp_path, "quality", [1, 1, bad, 1], " [1]"))


def test_read_gnss_quality_with_a_unit_is_refused(tmp_path: Path) -> None:
    with pytest.raises(io.NavFileError, match=r"column 'quality'.*dimensionless"):
        io.read_gnss(_gnss_csv(tmp_path, "quality", [1, 1], " [m]"))


def _gi(quality: Any, m: int = 3) -> GnssInput:
    lla = np.tile([0.78, 0.13, 290.0], (m, 1))
    return GnssInput(np.arange(m, dtype=float), lla, np.ones((m, 3)), quality=quality)


@pytest.mark.parametrize("bad", [[1, 2], [[1, 2, 3]], [1, 2, 8], [1, -1, 2], [1, 1.5, 2],
                                 [True, False, True], ["a", "b", "c"], [1, np.nan, 2]])
def test_gnss_input_refuses_bad_quality_naming_the_field(bad: Any) -> None:
    with pytest.raises(InputError, match=r"^GnssInput\.quality: "):
        _gi(bad)


def test_gnss_input_quality_is_read_only_int() -> None:
    q = _gi([1.0, 5.0, 7.0]).quality
    assert q.dtype == np.int64 and q.tolist() == [1, 5, 7] and not q.flags.writeable
    assert _gi(None).quality is None


# ----------------------------------------------------------------------------- NavConfig, TOML

def test_navconfig_floor_default_and_validation() -> None:
    f = ekf.NavConfig().gnss_sigma_floor_m
    assert f == GnssSigmaFloor()
    assert f.fix == (0.02, 0.04) and f.single == (2.5, 5.0) and f.velocity == 0.05
    np.testing.assert_array_equal(f.position_table()[[0, 7]], 0.0)  # unknown, DR: none
    c = ekf.NavConfig(gnss_sigma_floor_m={"fix": (0.01, 0.02)})
    assert c.gnss_sigma_floor_m.fix == (0.01, 0.02) and c.gnss_sigma_floor_m.ppp == (0.1, 0.2)
    for bad, where in (({"fix": (-0.1, 0.1)}, "fix"), ({"velocity": -1.0}, "velocity"),
                       ({"fixed": (1, 1)}, ""), ({"single": (1.0,)}, "single"),
                       ({"ppp": (np.inf, 1)}, "ppp")):
        with pytest.raises(InputError, match=rf"^NavConfig\.gnss_sigma_floor_m\.?{where}"):
            ekf.NavConfig(gnss_sigma_floor_m=bad)
    with pytest.raises(InputError, match=r"^NavConfig\.gnss_sigma_floor_m: expected"):
        ekf.NavConfig(gnss_sigma_floor_m=3.0)


def test_toml_gnss_sigma_floor_table() -> None:
    c, _ = config.loads_config("[gnss_sigma_floor]\nfix_m = [0.01, 0.03]\nfloat_m = [0, 0]\n"
                               "velocity_mps = 0.1\n")
    f = c.gnss_sigma_floor_m
    assert f.fix == (0.01, 0.03) and f.rtk_float == (0.0, 0.0) and f.velocity == 0.1
    assert f.single == GnssSigmaFloor().single
    base = ekf.NavConfig(gnss_sigma_floor_m={"ppp": (0.5, 0.5)})
    c2, _ = config.loads_config("[gnss_sigma_floor]\nfix_m = [0.01, 0.03]\n", base=base)
    assert c2.gnss_sigma_floor_m.ppp == (0.5, 0.5) and c2.gnss_sigma_floor_m.fix == (0.01, 0.03)
    for text, msg in (("[gnss_sigma_floor]\nfixed_m = [1, 1]\n", "gnss_sigma_floor.fixed_m: "
                       "unknown key"),
                      ("[gnss_sigma_floor]\nsingle_m = [-1, 1]\n", r"single_m\[0\]: must be"),
                      ("[gnss_sigma_floor]\nppp_m = 1\n", "ppp_m: expected a list of 2"),
                      ("gnss_sigma_floor = 2\n", "expected a table"),
                      ("[gnss_sigma_floor]\nvelocity_mps = true\n", "expected a number")):
        with pytest.raises(config.ConfigError, match=msg):
            config.loads_config(text)


# ----------------------------------------------------------------------------- a filter run

@pytest.fixture(scope="module")
def parking() -> dict[str, Any]:
    model = drv.load_noise_model("adis16465-1")
    d = drv.simulate_drive(scn.load_scenario("parking"), model, seed=1)
    inp = to_nav.inputs_from_drive(d)
    tr = to_nav.truth_from_drive(d)
    k = int(np.searchsorted(tr.time, inp.imu.time[0]))
    init = ekf.InitialState(float(inp.imu.time[0]), tr.lla[k], tr.v_ned[k], tr.rpy_ned[k],
                            sigma_nav=[1.0, 1.0, 2.0, 0.1, 0.1, 0.1, 0.01, 0.01, 0.05])
    return {"model": model, "inputs": inp, "cfg": config.config_from_drive(d), "init": init}


def _run(p: dict[str, Any], gnss: GnssInput, monkeypatch: pytest.MonkeyPatch,
         **cfg: Any) -> tuple[Any, Any]:
    """The run and the RunContext its units were prepared with."""
    seen: dict[str, Any] = {}
    plan = session._plan

    def spy(units: Any, rc: Any, n: int) -> Any:
        seen["rc"] = rc
        return plan(units, rc, n)

    monkeypatch.setattr(session, "_plan", spy)
    c = dataclasses.replace(p["cfg"], **cfg)
    res = ekf.run(p["inputs"].imu, p["model"], c, gnss, p["inputs"].wheels, p["init"])
    return res, seen["rc"]


def _stats(res: Any, kind: str) -> Any:
    return next(s for s in res.stats if s.kind == kind)


def test_floors_in_prepare_and_the_run(parking: dict[str, Any],
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    g0 = parking["inputs"].gnss
    m = g0.time.size
    q = np.array([1, 2, 3, 4, 5, 6, 0] * m)[:m]
    dr = np.zeros(m, dtype=bool)
    dr[m // 2::7] = True  # every 7th fix of the second half: dead reckoning
    q[dr] = 7
    small = np.full((m, 3), 1e-3)  # the receiver's (optimistic) σ: 1 mm, 1 mm/s
    scale = 1.5
    g = dataclasses.replace(g0, quality=q, sigma_enu=small, sigma_v=small)
    res, rc = _run(parking, g, monkeypatch, gnss_sigma_scale=scale)

    # --- prepare's tables against the hand-computed σ (N, E, D; horizontal/vertical floors)
    floors = {0: (0.0, 0.0), 1: (0.02, 0.04), 2: (0.3, 0.6), 3: (1.0, 2.0), 4: (1.0, 2.0),
              5: (2.5, 5.0), 6: (0.1, 0.2), 7: (0.0, 0.0)}
    want = np.array([[max(1e-3 * scale, floors[int(c)][i]) for i in (0, 0, 1)] for c in q])
    tab = gnss_position.prepare(rc).table
    C = gnss_position
    np.testing.assert_allclose(np.sqrt(tab[:, C.C_VAR:C.C_VAR + 3]), want, rtol=1e-12)
    np.testing.assert_array_equal(tab[:, C.C_SKIP] != 0.0, dr)
    np.testing.assert_array_equal(tab[dr, C.C_V:C.C_V + 3], 0.0)  # no heading from DR fixes
    vtab = gnss_velocity.prepare(rc).table
    wv = np.where(np.isin(q, [2, 3, 4, 5, 6]), 0.05, 1e-3 * scale)
    np.testing.assert_allclose(np.sqrt(vtab[:, 4:7]), np.repeat(wv[:, None], 3, 1),
                               rtol=1e-12)
    np.testing.assert_array_equal(vtab[:, 7] != 0.0, dr)

    # --- the run: the dead-reckoning fixes are skipped (counted), the others used
    base, _ = _run(parking, dataclasses.replace(g, quality=np.where(dr, 0, q)), monkeypatch,
                   gnss_sigma_scale=scale)
    start = gnss_position.prepare(rc).start
    n_dr = int(dr[start:].sum())
    assert n_dr >= 5
    for kind in ("gnss_pos", "gnss_vel"):
        s, b = _stats(res, kind), _stats(base, kind)
        assert s.n_skipped - b.n_skipped == n_dr
        used = s.n_accepted + s.n_rejected + s.n_numerical + s.n_recoveries
        used_b = b.n_accepted + b.n_rejected + b.n_numerical + b.n_recoveries
        assert used_b - used == n_dr

    # --- all single-point fixes: the 2.5 m / 5 m floor, not the reported 1.5 mm, sets σ_pos
    single = dataclasses.replace(g, quality=np.full(m, 5))
    r5, _ = _run(parking, single, monkeypatch, gnss_sigma_scale=scale)
    r0, _ = _run(parking, dataclasses.replace(g, quality=None), monkeypatch,
                 gnss_sigma_scale=scale)
    h5 = np.hypot(r5.sigma_pos[-1, 0], r5.sigma_pos[-1, 1])
    h0 = np.hypot(r0.sigma_pos[-1, 0], r0.sigma_pos[-1, 1])
    assert h0 < 0.05 < 0.15 < h5 < 2.5 * np.sqrt(2.0)
    assert _stats(r5, "gnss_pos").n_rejected == 0  # the floored σ cover the 3 m / 5 m errors
    assert _stats(r0, "gnss_pos").n_rejected > _stats(r0, "gnss_pos").n_accepted
    assert _stats(r5, "gnss_pos").nis_mean < 10.0 < 1e3 < _stats(r0, "gnss_pos").nis_mean
