"""Receiver solution readers (:mod:`imunoise.nav.gnss_formats`): RTKLIB ``.pos``, NMEA 0183 and
u-blox UBX NAV-PVT into :class:`GnssInput`, format detection and the ``read_gnss`` dispatch.

Every file is written by the test: RTKLIB text with RTKLIB's own printf layouts (``%14.9f`` lat,
``%10.4f`` height, ``%8.4f`` σ, ``%10.5f`` velocity ...), NMEA sentences by
``pynmeagps.NMEAMessage`` and UBX frames by ``pyubx2.UBXMessage`` (real checksums). Expected
values are the printed values and independent closed forms: GPS time from ``datetime``
arithmetic with GPS − UTC = 18 s (IERS Bulletin C, since 2017-01-01), ECEF from the WGS84
closed form, ENU axes written out.
"""

from __future__ import annotations

import gzip
import math
import warnings
from datetime import date, datetime, timedelta
from datetime import time as dtime
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pynmeagps import NMEAMessage
from pyubx2 import UBXMessage

from imunoise.errors import InputError
from imunoise.geo.geoid import Geoid, Heights
from imunoise.nav import gnss_formats as gf
from imunoise.nav import io
from imunoise.nav.table import NavFileError

GPS0 = datetime(1980, 1, 6)
LEAP = 18                         # GPS − UTC, s, since 2017-01-01
WGS84_A, WGS84_F = 6378137.0, 1.0 / 298.257223563
E2 = WGS84_F * (2.0 - WGS84_F)
SUNDAY = datetime(2026, 6, 7)     # a GPS week starts at 2026-06-07T00:00:00 GPST
WEEK = 2422                       # ... the week 2422: (SUNDAY - GPS0).days / 7


def gps_seconds(t_gpst: datetime) -> float:
    """Seconds since the GPS epoch of a GPST calendar time."""
    w, s = gps_week_sow(t_gpst)
    return w * 604800 + s


def gps_week_sow(t_gpst: datetime) -> tuple[int, float]:
    """Full GPS week and seconds of week of a GPST calendar time (datetime arithmetic)."""
    d = t_gpst - GPS0
    whole = d.days * 86400 + d.seconds
    return whole // 604800, whole % 604800 + d.microseconds / 1e6


def test_the_test_calendar() -> None:
    assert SUNDAY.weekday() == 6 and gps_week_sow(SUNDAY) == (WEEK, 0.0)


# --------------------------------------------------------------------------- RTKLIB writers

LEGEND_LLH = ("% (lat/lon/height=WGS84/{h},Q=1:fix,2:float,3:sbas,4:dgps,5:single,6:ppp,"
              "ns=# of satellites)")
COLS_LLH = ("%  {ts:<21s}  latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)   "
            "sdu(m)  sdne(m)  sdeu(m)  sdun(m) age(s)  ratio")
COLS_DMS = ("%  {ts:<21s} latitude(d'\")  longitude(d'\")  height(m)   Q  ns   sdn(m)   sde(m)   "
            "sdu(m)  sdne(m)  sdeu(m)  sdue(m) age(s)  ratio")
COLS_VEL = ("    vn(m/s)    ve(m/s)    vu(m/s)      sdvn     sdve     sdvu    sdvne    sdveu"
            "    sdvun")
COLS_XYZ = ("%  {ts:<21s}    x-ecef(m)      y-ecef(m)      z-ecef(m)   Q  ns   sdx(m)   sdy(m)   "
            "sdz(m)  sdxy(m)  sdyz(m)  sdzx(m) age(s)  ratio")
COLS_XYZ_VEL = ("    vx(m/s)    vy(m/s)    vz(m/s)      sdvx     sdvy     sdvz    sdvxy    sdvyz"
                "    sdvzx")


def header(cols: str, system: str = "GPST", legend: str | None = LEGEND_LLH,
           height: str = "ellipsoidal") -> list[str]:
    out = ["% program   : RTKPOST ver.2.4.3 b34", "% inp file  : rover.obs",
           "% pos mode  : Kinematic"]
    if legend:
        out.append(legend.format(h=height))
    out.append(cols.format(ts=system))
    return out


def stamp(t: datetime, system: str, form: str) -> str:
    """RTKLIB's time field of the GPST instant ``t`` in ``system`` (GPST, UTC, JST)."""
    shifted = t - timedelta(seconds=LEAP if system != "GPST" else 0) + timedelta(
        hours=9 if system == "JST" else 0)
    if form == "hms":
        return shifted.strftime("%Y/%m/%d %H:%M:%S.") + f"{shifted.microsecond // 1000:03d}"
    d = shifted - GPS0          # RTKLIB: time2gpst of the shifted time
    whole = d.days * 86400 + d.seconds
    return f"{whole // 604800:4d} {whole % 604800 + d.microseconds / 1e6:10.3f}"


def dms(deg: float) -> str:
    """RTKLIB's deg2dms + ``%4.0f %02.0f %08.5f`` (sign on the degrees, ``-0`` kept)."""
    sign = -1.0 if deg < 0 else 1.0
    a = abs(deg)
    d = math.floor(a)
    m = math.floor((a - d) * 60.0)
    s = (a - d - m / 60.0) * 3600.0
    return f"{sign * d:4.0f} {m:02.0f} {s:08.5f}"


def llh_row(t: datetime, lat: float, lon: float, h: float, q: int, sd: tuple[float, ...],
            system: str = "GPST", form: str = "hms", vel: tuple[float, ...] | None = None,
            angle: str = "deg") -> str:
    pos = (f"{lat:14.9f} {lon:14.9f}" if angle == "deg" else f"{dms(lat)} {dms(lon)}")
    row = (f"{stamp(t, system, form)} {pos} {h:10.4f} {q:3d} {11:3d} "
           + " ".join(f"{x:8.4f}" for x in sd) + f" {1.0:6.2f} {999.9:6.1f}")
    if vel is not None:
        row += (f" {vel[0]:10.5f} {vel[1]:10.5f} {vel[2]:10.5f} {vel[3]:9.5f} "
                + " ".join(f"{x:8.5f}" for x in vel[4:]))
    return row


def write(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def read_quiet(fn: Any, *args: Any, **kw: Any) -> tuple[gf.GnssFile, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", gf.GnssFormatWarning)
        out = fn(*args, **kw)
    return out, [str(w.message) for w in caught if w.category is gf.GnssFormatWarning]


# --------------------------------------------------------------------------- RTKLIB tests

FIXES = [  # GPST time, lat, lon, h, Q, (sdn, sde, sdu, sdne, sdeu, sdun), velocity
    (datetime(2026, 6, 1, 12, 0, 0), 45.0628123456789, 7.6624123456789, 340.12345, 1,
     (0.0121, 0.0153, 0.0304, 0.0011, -0.0021, 0.0031),
     (1.23456, -2.34567, 0.04567, 0.012, 0.011, 0.021, 0.001, -0.002, 0.003)),
    (datetime(2026, 6, 1, 12, 0, 0, 200000), -33.8688197, -151.2092955, -12.3456, 2,
     (0.31, 0.29, 0.65, 0.0, 0.0, 0.0),
     (-0.5, 0.25, -0.125, 0.05, 0.04, 0.09, 0.0, 0.0, 0.0)),
    (datetime(2026, 6, 1, 12, 0, 1), 0.0000000012, 179.999999999, 0.0, 5,
     (2.5, 2.1, 5.3, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.2, 0.2, 0.3, 0.0, 0.0, 0.0)),
]


def _expected_sow(t: datetime) -> float:
    w, s = gps_week_sow(t)
    return (w - gps_week_sow(FIXES[0][0])[0]) * 604800 + s


@pytest.mark.parametrize(("system", "form"), [("GPST", "hms"), ("GPST", "tow"), ("UTC", "hms"),
                                              ("UTC", "tow"), ("JST", "hms")])
def test_rtklib_llh_round_trip(tmp_path: Path, system: str, form: str) -> None:
    """Printed values back exactly; UTC/JST stamps + 18 s leap seconds give the same GPS
    times as the GPST file; sdn/sde/sdu → sigma_n/e/u; vn/ve/vu → v_e/v_n/v_u."""
    lines = header(COLS_LLH + COLS_VEL, system)
    lines += [llh_row(t, la, lo, h, q, sd, system, form, vel)
              for t, la, lo, h, q, sd, vel in FIXES]
    f = gf.read_rtklib_pos(write(tmp_path / "a.pos", lines))
    g = f.gnss
    assert f.format == "rtklib" and f.time_system == system and f.time_base == "gps_sow"
    assert f.week0 == 2421 and f.where == ("line 6", "line 7", "line 8") and not f.skipped
    np.testing.assert_array_equal(g.time, [_expected_sow(x[0]) for x in FIXES])
    for i, (_, la, lo, h, q, sd, vel) in enumerate(FIXES):
        assert g.lla[i, 0] == math.radians(float(f"{la:.9f}"))
        assert g.lla[i, 1] == math.radians(float(f"{lo:.9f}"))
        assert g.lla[i, 2] == float(f"{h:.4f}")
        assert tuple(g.sigma_enu[i]) == tuple(max(float(f"{x:.4f}"), 1e-4)
                                              for x in (sd[1], sd[0], sd[2]))
        assert tuple(g.v_enu[i]) == tuple(float(f"{x:.5f}") for x in (vel[1], vel[0], vel[2]))
        assert tuple(g.sigma_v[i]) == tuple(float(f"{x:.5f}") for x in (vel[4], vel[3], vel[5]))
        assert g.quality[i] == q
    # the 'gps' base: seconds since the GPS epoch
    f2 = gf.read_rtklib_pos(tmp_path / "a.pos", time_base="gps")
    np.testing.assert_array_equal(f2.gnss.time, [gps_seconds(x[0]) for x in FIXES])


def test_rtklib_without_velocity_and_week_rollover(tmp_path: Path) -> None:
    """tow form across the GPS week start: time continues at 604800 s, never backwards."""
    ts = [SUNDAY - timedelta(seconds=1.5), SUNDAY - timedelta(seconds=0.5), SUNDAY,
          SUNDAY + timedelta(seconds=0.5)]
    lines = header(COLS_LLH) + [llh_row(t, 45.0, 7.0, 300.0, 1, (0.01,) * 6, form="tow")
                                for t in ts]
    g = gf.read_rtklib_pos(write(tmp_path / "r.pos", lines)).gnss
    assert lines[-2].split()[:2] == [str(WEEK), "0.000"]
    np.testing.assert_array_equal(g.time, [604798.5, 604799.5, 604800.0, 604800.5])
    assert g.v_enu is None and g.sigma_v is None
    # a UTC file over the same rollover: the UTC week changes 18 s later, the GPS time does not
    lines = header(COLS_LLH, "UTC") + [llh_row(t, 45.0, 7.0, 300.0, 1, (0.01,) * 6, "UTC",
                                               form=form) for t, form in zip(ts, ["hms", "tow"] * 2,
                                                                             strict=True)]
    np.testing.assert_array_equal(gf.read_rtklib_pos(write(tmp_path / "u.pos", lines)).gnss.time,
                                  [604798.5, 604799.5, 604800.0, 604800.5])


def test_rtklib_dms_form(tmp_path: Path) -> None:
    pts = [(45.0628123456, 7.6624123456), (-0.5125, -0.0001234), (-33.8688197, 151.2092955)]
    lines = header(COLS_DMS) + [llh_row(FIXES[0][0] + timedelta(seconds=i), la, lo, 10.0, 4,
                                        (0.5,) * 6, angle="dms") for i, (la, lo) in enumerate(pts)]
    g = gf.read_rtklib_pos(write(tmp_path / "d.pos", lines)).gnss
    for i, (la, lo) in enumerate(pts):
        for j, v in enumerate((la, lo)):
            d, m, s = dms(v).split()
            want = (-1 if d.startswith("-") else 1) * (abs(float(d)) + float(m) / 60
                                                       + float(s) / 3600)
            assert math.degrees(g.lla[i, j]) == pytest.approx(want, abs=1e-13)
            assert abs(want - v) <= 0.5e-5 / 3600 + 1e-15  # the printed 1e-5" resolution
    assert list(g.quality) == [4, 4, 4]


def _ecef(lat: float, lon: float, h: float) -> np.ndarray:
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    n = WGS84_A / math.sqrt(1.0 - E2 * sl * sl)
    return np.array([(n + h) * cl * co, (n + h) * cl * so, (n * (1.0 - E2) + h) * sl])


def _enu_axes(lat: float, lon: float) -> np.ndarray:
    """Columns E, N, U in ECEF (written out)."""
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    return np.array([[-so, -sl * co, cl * co], [co, -sl * so, cl * so], [0.0, cl, sl]])


def _sq(c: float) -> float:
    return math.copysign(math.sqrt(abs(c)), c)


def test_rtklib_xyz_form_converts_position_and_covariance(tmp_path: Path) -> None:
    """x/y/z-ecef with the ECEF covariance (signed √ off-diagonals) → geodetic + ENU σ."""
    cases = [(45.0628, 7.6624, 340.123, (0.012, 0.015, 0.031, 0.4), (1.2, -0.7, 0.05),
              (0.02, 0.03, 0.05)),
             (-33.8688, 151.2093, 25.0, (2.5, 1.5, 4.0, -0.3), (0.0, 0.0, 0.0), (0.2, 0.2, 0.3))]
    lines = header(COLS_XYZ + COLS_XYZ_VEL, legend="% (x/y/z-ecef=WGS84,Q=1:fix,2:float)")
    want = []
    for i, (la, lo, h, (se, sn, su, rho), v_enu, sv) in enumerate(cases):
        lat, lon = math.radians(la), math.radians(lo)
        r = _ecef(lat, lon, h)
        C = _enu_axes(lat, lon)
        P_enu = np.diag([se**2, sn**2, su**2])
        P_enu[0, 1] = P_enu[1, 0] = rho * se * sn
        P = C @ P_enu @ C.T
        v = C @ np.array(v_enu)
        Pv = C @ np.diag(np.square(sv)) @ C.T
        sd = [math.sqrt(P[0, 0]), math.sqrt(P[1, 1]), math.sqrt(P[2, 2]), _sq(P[0, 1]),
              _sq(P[1, 2]), _sq(P[2, 0])]
        sdv = [math.sqrt(Pv[0, 0]), math.sqrt(Pv[1, 1]), math.sqrt(Pv[2, 2]), _sq(Pv[0, 1]),
               _sq(Pv[1, 2]), _sq(Pv[2, 0])]
        t = stamp(FIXES[0][0] + timedelta(seconds=i), "GPST", "hms")
        lines.append(f"{t} {r[0]:14.4f} {r[1]:14.4f} {r[2]:14.4f} {6:3d} {9:3d} "
                     + " ".join(f"{x:8.4f}" for x in sd) + f" {0.0:6.2f} {0.0:6.1f} "
                     + " ".join(f"{x:10.5f}" for x in v) + " "
                     + " ".join(f"{x:8.5f}" for x in sdv))
        # what the printed (rounded) values give, by the same closed forms
        pr = [float(x) for x in lines[-1].split()[2:5]]
        prs = [float(x) for x in lines[-1].split()[7:13]]
        prv = [float(x) for x in lines[-1].split()[15:18]]
        prsv = [float(x) for x in lines[-1].split()[18:24]]
        want.append((pr, prs, prv, prsv, (la, lo, h), (se, sn, su), v_enu, sv))
    g = gf.read_rtklib_pos(write(tmp_path / "x.pos", lines)).gnss
    for i, (pr, prs, prv, prsv, (la, _lo, h), sig, v_enu, sv) in enumerate(want):
        # position: the printed ECEF is within 0.5e-4 m per axis of the true point
        back = _ecef(g.lla[i, 0], g.lla[i, 1], g.lla[i, 2])
        np.testing.assert_allclose(back, pr, rtol=0, atol=1e-8)   # the reader inverts exactly
        assert abs(g.lla[i, 2] - h) <= math.sqrt(3) * 0.5e-4
        assert abs(math.radians(la) - g.lla[i, 0]) * WGS84_A <= math.sqrt(3) * 0.5e-4
        C = _enu_axes(g.lla[i, 0], g.lla[i, 1])
        P = np.diag(np.square(prs[:3]))
        for (a, b), c in zip(((0, 1), (1, 2), (2, 0)), prs[3:], strict=True):
            P[a, b] = P[b, a] = math.copysign(c * c, c)
        np.testing.assert_allclose(g.sigma_enu[i], np.sqrt(np.diag(C.T @ P @ C)), rtol=1e-12)
        # ... and within the 0.5e-4 m print rounding of the σ written: |δvar| ≤ ‖δP‖_F
        dvar = math.sqrt(sum((2 * abs(x) * 0.5e-4 + 0.25e-8) ** 2 for x in prs) * 2)
        assert np.all(np.abs(g.sigma_enu[i] ** 2 - np.square(sig)) <= dvar)
        np.testing.assert_allclose(g.v_enu[i], C.T @ np.array(prv), rtol=0, atol=1e-12)
        assert np.all(np.abs(g.v_enu[i] - v_enu) <= math.sqrt(3) * 0.5e-5 + 1e-12)
        Pv = np.diag(np.square(prsv[:3]))
        for (a, b), c in zip(((0, 1), (1, 2), (2, 0)), prsv[3:], strict=True):
            Pv[a, b] = Pv[b, a] = math.copysign(c * c, c)
        np.testing.assert_allclose(g.sigma_v[i], np.sqrt(np.diag(C.T @ Pv @ C)), rtol=1e-12)
        dvar = math.sqrt(sum((2 * abs(x) * 0.5e-5 + 0.25e-10) ** 2 for x in prsv) * 2)
        assert np.all(np.abs(g.sigma_v[i] ** 2 - np.square(sv)) <= dvar)
    assert list(g.quality) == [6, 6]


def test_rtklib_height_datums(tmp_path: Path) -> None:
    rows = [llh_row(FIXES[0][0], 45.0, 7.0, 300.0, 1, (0.01,) * 6)]
    p = write(tmp_path / "g.pos", header(COLS_LLH, height="geodetic") + rows)
    with pytest.raises(NavFileError, match=r"g\.pos: line 4: the heights are geodetic.*msl"):
        gf.read_rtklib_pos(p)
    hh = Heights(gnss="msl", geoid=Geoid(constant_m=47.5))
    assert gf.read_rtklib_pos(p, heights=hh).gnss.lla[0, 2] == 347.5
    p = write(tmp_path / "e.pos", header(COLS_LLH) + rows)
    with pytest.raises(NavFileError, match=r"line 4: the header says ellipsoidal heights"):
        gf.read_rtklib_pos(p, heights=hh)
    p = write(tmp_path / "n.pos", header(COLS_LLH, legend=None) + rows)  # no legend: as asked
    assert gf.read_rtklib_pos(p, heights=hh).gnss.lla[0, 2] == 347.5
    assert gf.read_rtklib_pos(p).gnss.lla[0, 2] == 300.0
    p = write(tmp_path / "t.pos", header(COLS_LLH, legend=LEGEND_LLH.replace("WGS84", "Tokyo"))
              + rows)
    with pytest.raises(NavFileError, match=r"line 4: datum 'Tokyo' is not supported"):
        gf.read_rtklib_pos(p)


@pytest.mark.parametrize(("cols", "row", "match"), [
    (COLS_LLH.replace("sdu(m)", "sdz(m)"), None,
     r"line 5 \(column line\): missing column\(s\) sdu; expected '%  GPST  latitude\(deg\) "
     r"longitude\(deg\) height\(m\) Q ns sdn\(m\) sde\(m\) sdu\(m\)"),
    (COLS_LLH.replace("{ts:<21s}", "GLST"), None,
     r"line 5 \(column line\): time system 'GLST' is not supported; expected GPST, UTC or JST"),
    (COLS_LLH + "    vn(m/s)    ve(m/s)", None,
     r"incomplete velocity columns: has vn, ve but not vu, sdvn, sdve, sdvu"),
    ("%  GPST  e-baseline(m) n-baseline(m) u-baseline(m) Q ns", None, "baseline form"),
    (COLS_LLH, "2026/06/01 12:00:00.000 45.1 7.2 300.0 1 9 0.01 0.01",
     r"line 6: 9 fields, expected at least 10 for the columns GPST latitude\(deg\)"),
    (COLS_LLH, "2026/06/01 12:00:00.000 45.1 7.2 300.0 8 9 0.01 0.01 0.02",
     r"line 6, column 'Q': expected an integer quality 0 … 7"),
    (COLS_LLH, "2026/06/01 12:00:00.000 45.1 x7.2 300.0 1 9 0.01 0.01 0.02",
     r"line 6, column 'longitude': expected a number, got 'x7.2'"),
    (COLS_LLH, "2026/06/31 12:00:00.000 45.1 7.2 300.0 1 9 0.01 0.01 0.02",
     r"line 6, column 'time': expected 'YYYY/MM/DD HH:MM:SS.sss' or GPS 'week tow'"),
    (COLS_LLH, "2026/06/01 12:00:00.000 95.1 7.2 300.0 1 9 0.01 0.01 0.02",
     r"line 6, column 'latitude': 95.1° is outside"),
    (COLS_LLH, "2026/06/01 12:00:00.000 45.1 7.2 300.0 1 9 0.01 -0.01 0.02",
     r"line 6, column 'sde': a 1-sigma must be >= 0"),
])
def test_rtklib_errors_name_line_and_column(tmp_path: Path, cols: str, row: str | None,
                                            match: str) -> None:
    lines = header(cols, legend=None)
    lines.insert(0, "% obs start : 2026/06/01 12:00:00.0 GPST")
    lines.append(row or llh_row(FIXES[0][0], 45.0, 7.0, 300.0, 1, (0.01,) * 6))
    with pytest.raises(NavFileError, match=match):
        gf.read_rtklib_pos(write(tmp_path / "bad.pos", lines))


def test_rtklib_non_increasing_time_and_no_column_line(tmp_path: Path) -> None:
    t = FIXES[0][0]
    rows = [llh_row(t, 45.0, 7.0, 300.0, 1, (0.01,) * 6),
            llh_row(t + timedelta(seconds=1), 45.0, 7.0, 300.0, 1, (0.01,) * 6),
            llh_row(t + timedelta(seconds=1), 45.0, 7.0, 300.0, 1, (0.01,) * 6)]
    with pytest.raises(NavFileError, match=r"s\.pos line 8: time 129601 s \(gps_sow\) is not "
                                           r"after the previous fix's 129601 s \(line 7\)"):
        gf.read_rtklib_pos(write(tmp_path / "s.pos", header(COLS_LLH) + rows))
    with pytest.raises(NavFileError, match=r"c\.pos: no RTKLIB column line.*latitude\(deg\)"):
        gf.read_rtklib_pos(write(tmp_path / "c.pos", ["% program : RTKPOST"]))
    with pytest.raises(NavFileError, match=r"line 2: data before the RTKLIB column line"):
        gf.read_rtklib_pos(write(tmp_path / "d.pos", ["% program : RTKPOST", rows[0]]))
    with pytest.raises(NavFileError, match=r"h\.pos: no usable GNSS fix in this rtklib file"):
        gf.read_rtklib_pos(write(tmp_path / "h.pos", header(COLS_LLH)))


# --------------------------------------------------------------------------- NMEA writers

DAY = date(2026, 6, 1)


def nmea(talker: str, msg: str, **kw: Any) -> str:
    return str(NMEAMessage(talker, msg, 0, **kw).serialize().decode()).strip()


def gga(t: dtime, lat: float, lon: float, q: int, alt: float = 290.123,
        sep: Any = 47.5) -> str:
    return nmea("GN", "GGA", time=t, lat=lat, NS="N" if lat >= 0 else "S", lon=lon,
                EW="E" if lon >= 0 else "W", quality=q, numSV=12, HDOP=0.8, alt=alt,
                altUnit="M", sep=sep, sepUnit="M", diffAge="", diffStation="")


def gst(t: dtime, s_lat: float, s_lon: float, s_alt: float) -> str:
    return nmea("GN", "GST", time=t, rangeRms=0.5, stdMajor=max(s_lat, s_lon),
                stdMinor=min(s_lat, s_lon), orient=0.0, stdLat=s_lat, stdLong=s_lon,
                stdAlt=s_alt)


def rmc(t: dtime, d: date, spd: float, cog: float) -> str:
    return nmea("GN", "RMC", time=t, status="A", lat=45.0, NS="N", lon=7.0, EW="E", spd=spd,
                cog=cog, date=d, mv="", mvEW="", posMode="R")


def vtg(cog: float, knots: float) -> str:
    return nmea("GN", "VTG", cogt=cog, cogtUnit="T", cogm="", cogmUnit="M", sogn=knots,
                sognUnit="N", sogk=knots * 1.852, sogkUnit="K", posMode="R")


def dmm(v: float, lon: bool) -> float:
    """The degrees that the 5-decimal ``(d)ddmm.mmmmm`` field of ``v`` says."""
    a = abs(v)
    d = math.floor(a)
    m = float(f"{(a - d) * 60:.5f}")
    return math.copysign(d + m / 60.0, v)


def test_nmea_round_trip(tmp_path: Path) -> None:
    """GGA + GST + RMC/VTG: quality mapping, h = alt + sep, σ_N/E/U = GST lat/lon/alt, UTC
    times of day + the RMC date + 18 leap seconds, the horizontal velocity in v_en."""
    t0 = dtime(12, 0, 0)
    epochs = [  # (time, GGA quality, lat, lon, alt, sep, GST σ lat/lon/alt, (cog, knots))
        (dtime(12, 0, 0), 4, 45.06281234, 7.66241234, 290.123, 47.5, (0.012, 0.015, 0.031),
         (90.0, 10.0)),
        (dtime(12, 0, 0, 500000), 5, 45.06282, 7.66242, 290.2, 47.5, (0.21, 0.25, 0.55),
         (180.0, 2.0)),
        (dtime(12, 0, 1), 2, -33.8688197, -151.2092955, -3.5, -22.25, (0.9, 1.1, 2.0),
         (30.0, 4.5)),
        (dtime(12, 0, 1, 500000), 1, 45.0, 7.0, 0.0, 0.0, (2.5, 3.5, 6.0), None),
        (dtime(12, 0, 2), 9, 45.0, 7.0, 1.0, 2.0, (1.0, 1.0, 2.0), None),
        (dtime(12, 0, 2, 500000), 6, 45.0, 7.0, 1.0, 2.0, (1.0, 1.0, 2.0), None),
    ]
    lines = []
    for i, (t, q, la, lo, alt, sep, s, cv) in enumerate(epochs):
        lines.append(gga(t, la, lo, q, alt, sep))
        lines.append(gst(t, *s))
        if i == 0:
            lines.append(rmc(t, DAY, cv[1], cv[0]))  # type: ignore[index]
        elif cv is not None:
            lines.append(vtg(*cv))
        lines.append(nmea("GN", "GSA", opMode="A", navMode=3))
    f = gf.read_nmea(write(tmp_path / "a.nmea", lines))
    g = f.gnss
    assert f.format == "nmea" and f.time_system == "UTC" and not f.skipped
    assert g.v_enu is None and g.sigma_v is None       # NMEA has no 3-D velocity with σ
    w0, s0 = gps_week_sow(datetime.combine(DAY, t0) + timedelta(seconds=LEAP))
    assert f.week0 == w0 == 2421
    np.testing.assert_array_equal(g.time, s0 + np.arange(6) * 0.5)
    assert list(g.quality) == [1, 2, 4, 5, 3, 7]
    for i, (_, _, la, lo, alt, sep, s, cv) in enumerate(epochs):
        assert math.degrees(g.lla[i, 0]) == pytest.approx(dmm(la, False), abs=1e-10)
        assert math.degrees(g.lla[i, 1]) == pytest.approx(dmm(lo, True), abs=1e-10)
        assert g.lla[i, 2] == alt + sep
        assert tuple(g.sigma_enu[i]) == (s[1], s[0], s[2])
        if cv is None:
            assert np.all(np.isnan(f.v_en[i]))  # type: ignore[index]
        else:
            v = cv[1] * 1852 / 3600
            want = np.array([v * math.sin(math.radians(cv[0])), v * math.cos(math.radians(cv[0]))])
            np.testing.assert_allclose(f.v_en[i], want, rtol=0, atol=1e-12)  # type: ignore[index]


def test_nmea_dates_midnight_zda_and_gps_base(tmp_path: Path) -> None:
    """The date of fixes before the first RMC, across midnight, and from ZDA."""
    ts = [dtime(23, 59, 58), dtime(23, 59, 59), dtime(0, 0, 0), dtime(0, 0, 1)]
    lines = [gga(ts[0], 45.0, 7.0, 4), gga(ts[1], 45.0, 7.0, 4),
             rmc(ts[1], DAY, 0.0, 0.0),                     # the date arrives with fix 2
             gga(ts[2], 45.0, 7.0, 4), gga(ts[3], 45.0, 7.0, 4)]
    f = gf.read_nmea(write(tmp_path / "m.nmea", lines), default_sigma=(0.02, 0.05),
                     time_base="gps")
    utc = [datetime.combine(DAY, ts[0]) + timedelta(seconds=k) for k in range(4)]
    want = [gps_seconds(u + timedelta(seconds=LEAP)) for u in utc]
    np.testing.assert_array_equal(f.gnss.time, want)
    np.testing.assert_array_equal(f.gnss.sigma_enu, [[0.02, 0.02, 0.05]] * 4)
    zl = [nmea("GP", "ZDA", time=ts[2], day=2, month=6, year=2026, ltzh="00", ltzn="00"),
          gga(ts[2], 45.0, 7.0, 4), gga(ts[3], 45.0, 7.0, 4)]
    f = gf.read_nmea(write(tmp_path / "z.nmea", zl), default_sigma=(0.02, 0.05),
                     time_base="gps")
    np.testing.assert_array_equal(f.gnss.time, want[2:])


def test_nmea_bad_checksums_invalid_fixes_are_counted(tmp_path: Path) -> None:
    good = [gga(dtime(12, 0, k), 45.0, 7.0, 4) for k in range(5)]
    bad = good[1][:-2] + ("00" if good[1][-2:] != "00" else "01")
    lines = [rmc(dtime(12, 0, 0), DAY, 0.0, 0.0), good[0], bad, good[2],
             gga(dtime(12, 0, 3), 45.0, 7.0, 0), "garbage line", good[4]]
    f, msgs = read_quiet(gf.read_nmea, write(tmp_path / "c.nmea", lines),
                         default_sigma=(1.0, 2.0))
    assert f.gnss.time.size == 3 and f.where == ("line 2", "line 4", "line 7")
    assert sorted(f.skipped) == [("GGA fixes of quality 0 (invalid)", 1, "line 5"),
                                 ("lines that are not NMEA sentences", 1, "line 6"),
                                 ("sentences with a bad checksum", 1, "line 3")]
    assert "c.nmea: skipped 1 sentences with a bad checksum (first at line 3)" in msgs
    assert len(msgs) == 3


def test_nmea_errors(tmp_path: Path) -> None:
    t = dtime(12, 0, 0)
    p = write(tmp_path / "n.nmea", [rmc(t, DAY, 0, 0), gga(t, 45.0, 7.0, 4)])
    with pytest.raises(NavFileError, match=r"n\.nmea line 2: the GGA fix at 12:00:00 UTC has no "
                                           r"GST sentence.*--gnss-sigma"):
        gf.read_nmea(p)
    p = write(tmp_path / "d.nmea", [gga(t, 45.0, 7.0, 4), gst(t, 1, 1, 1)])
    with pytest.raises(NavFileError, match=r"d\.nmea: no RMC or ZDA sentence gives the date"):
        gf.read_nmea(p)
    p = write(tmp_path / "s.nmea", [rmc(t, DAY, 0, 0), gga(t, 45.0, 7.0, 4, sep="")])
    with pytest.raises(NavFileError, match=r"line 2: GGA field 'sep' \(geoid separation\) is "
                                           r"empty in 1 fix\(es\)"):
        gf.read_nmea(p, default_sigma=(1, 2))
    g = gf.read_nmea(p, default_sigma=(1, 2),
                     heights=Heights(gnss="msl", geoid=Geoid(constant_m=40.0))).gnss
    assert g.lla[0, 2] == 290.123 + 40.0
    p = write(tmp_path / "r.nmea", [rmc(t, DAY, 0, 0), gga(t, 45.0, 7.0, 4),
                                    gga(t, 45.0, 7.0, 4)])
    with pytest.raises(NavFileError, match=r"r\.nmea line 3: time .* is not after the previous "
                                           r"fix's .* \(line 2\)"):
        gf.read_nmea(p, default_sigma=(1, 2))
    p = write(tmp_path / "q.nmea", [rmc(t, DAY, 0, 0), gga(t, 45.0, 7.0, 0)])
    with pytest.raises(NavFileError, match=r"q\.nmea: no usable GNSS fix in this nmea file \(1 "
                                           r"GGA fixes of quality 0"):
        read_quiet(gf.read_nmea, p, default_sigma=(1, 2))
    with pytest.raises(InputError, match="default_sigma"):
        gf.read_nmea(p, default_sigma=(1.0, -2.0))
    p = write(tmp_path / "z.nmea", [rmc(t, DAY, 0, 0), gga(t, 45.0, 7.0, 4), gst(t, 0.1, 0, 1)])
    with pytest.raises(NavFileError, match=r"line 3, GST field 'stdLong': a 1-sigma must be > 0"):
        gf.read_nmea(p)


# --------------------------------------------------------------------------- UBX writers


def pvt(itow_ms: int, lat: float, lon: float, height_mm: int, *, fix: int = 3, carr: int = 0,
        diff: int = 0, ok: int = 1, hacc: int = 15, vacc: int = 25,
        vel: tuple[int, int, int] = (1234, -567, 89), sacc: int = 30,
        utc: datetime | None = None) -> bytes:
    kw: dict[str, Any] = {}
    if utc is not None:
        kw = dict(year=utc.year, month=utc.month, day=utc.day, hour=utc.hour, min=utc.minute,
                  second=utc.second, nano=utc.microsecond * 1000, validDate=1, validTime=1,
                  fullyResolved=1)
    m = UBXMessage("NAV", "NAV-PVT", 0, iTOW=itow_ms, fixType=fix, gnssFixOk=ok,
                   diffSoln=diff, carrSoln=carr, numSV=12, lat=lat, lon=lon,
                   height=height_mm, hMSL=height_mm - 47500, hAcc=hacc, vAcc=vacc,
                   velN=vel[0], velE=vel[1], velD=vel[2], sAcc=sacc, **kw)
    return bytes(m.serialize())


def test_ubx_round_trip_quality_and_rollover(tmp_path: Path) -> None:
    """NAV-PVT fields back (1e-7 deg, mm, mm/s), the quality mapping, iTOW across the week
    rollover, NMEA/other UBX frames in between skipped, dropped epochs counted."""
    recs = [  # iTOW ms, lat, lon, h mm, fix, carrSoln, diffSoln, gnssFixOk → quality
        (604_798_000, 45.0628123, 7.6624123, 340_123, 3, 2, 1, 1, 1),
        (604_798_500, -33.8688197, -151.2092955, -12_345, 3, 1, 1, 1, 2),
        (604_799_000, 45.0, 7.0, 0, 4, 0, 1, 1, 4),
        (604_799_500, 45.0, 7.0, 1, 3, 0, 0, 1, 5),
        (0, 45.0, 7.0, 2, 1, 0, 0, 0, 7),                   # dead reckoning only
        (500, 45.0, 7.0, 3, 2, 0, 0, 1, None),              # 2D: dropped
        (1000, 45.0, 7.0, 4, 3, 0, 0, 0, None),             # gnssFixOk 0: dropped
        (1500, 45.0, 7.0, 5, 0, 0, 0, 0, None),             # no fix: dropped
    ]
    blob = b""
    for i, (t, la, lo, h, fx, cs, df, ok, _) in enumerate(recs):
        blob += pvt(t, la, lo, h, fix=fx, carr=cs, diff=df, ok=ok, hacc=100 + i, vacc=200 + i,
                    vel=(10 * i, -20 * i, 30 * i), sacc=40 + i)
        blob += b"$GNTXT,01,01,02,u-blox*4F\r\n"             # NMEA between frames
        blob += bytes(UBXMessage("NAV", "NAV-CLOCK", 0, iTOW=t, clkB=1, clkD=2).serialize())
    p = tmp_path / "a.ubx"
    p.write_bytes(blob)
    f, msgs = read_quiet(gf.read_ubx, p)
    g = f.gnss
    assert f.format == "ubx" and f.time_system == "GPST" and f.week0 is None
    np.testing.assert_array_equal(g.time, [604798.0, 604798.5, 604799.0, 604799.5, 604800.0])
    kept = [r for r in recs if r[-1] is not None]
    assert list(g.quality) == [r[-1] for r in kept]
    for i, (_, la, lo, h, *_rest) in enumerate(kept):
        assert math.degrees(g.lla[i, 0]) == pytest.approx(round(la * 1e7) / 1e7, abs=1e-12)
        assert math.degrees(g.lla[i, 1]) == pytest.approx(round(lo * 1e7) / 1e7, abs=1e-12)
        assert g.lla[i, 2] == h / 1000
        assert tuple(g.sigma_enu[i]) == ((100 + i) / 1000, (100 + i) / 1000, (200 + i) / 1000)
        assert tuple(g.v_enu[i]) == (-20 * i / 1000, 10 * i / 1000, -30 * i / 1000)
        assert tuple(g.sigma_v[i]) == ((40 + i) / 1000,) * 3
    assert len(msgs) == 3 and any("2D fixes" in m for m in msgs)
    with pytest.raises(NavFileError, match=r"a\.ubx: time_base 'gps' needs the GPS week"):
        read_quiet(gf.read_ubx, p, time_base="gps")


def test_ubx_gps_base_from_timegps_or_utc_fields(tmp_path: Path) -> None:
    t_gps = SUNDAY - timedelta(seconds=1)                   # last second of week 2421
    w, s = gps_week_sow(t_gps)
    utc = t_gps - timedelta(seconds=LEAP)
    a = pvt(int(s * 1000), 45.0, 7.0, 0, utc=utc) + pvt(0, 45.0, 7.0, 0)
    p = tmp_path / "u.ubx"
    p.write_bytes(a)
    f = gf.read_ubx(p, time_base="gps")
    assert f.week0 == w == WEEK - 1
    np.testing.assert_array_equal(f.gnss.time, [w * 604800 + s, WEEK * 604800.0])
    tg = bytes(UBXMessage("NAV", "NAV-TIMEGPS", 0, iTOW=0, week=WEEK, leapS=18, towValid=1,
                          weekValid=1, leapSValid=1).serialize())
    p.write_bytes(pvt(int(s * 1000), 45.0, 7.0, 0) + tg + pvt(0, 45.0, 7.0, 0))
    np.testing.assert_array_equal(gf.read_ubx(p, time_base="gps").gnss.time,
                                  [w * 604800 + s, WEEK * 604800.0])


def test_ubx_bad_checksum_is_counted_with_its_byte_offset(tmp_path: Path) -> None:
    frames = [pvt(1000 * k, 45.0, 7.0, 0) for k in range(4)]
    bad = bytearray(frames[2])
    bad[-1] ^= 0x01
    blob = frames[0] + frames[1] + bytes(bad) + frames[3] + frames[0][:30]
    p = tmp_path / "b.ubx"
    p.write_bytes(blob)
    f, msgs = read_quiet(gf.read_ubx, p)
    np.testing.assert_array_equal(f.gnss.time, [0.0, 1.0, 3.0])
    n = len(frames[0])
    assert f.where == ("byte 0", f"byte {n}", f"byte {3 * n}")
    assert dict((w, (c, at)) for w, c, at in f.skipped) == {
        "UBX frames with a bad checksum (or sync bytes inside other data)": (1, f"byte {2 * n}"),
        "truncated UBX frame at the end of the file": (1, f"byte {4 * n}")}
    assert f"skipped 1 UBX frames with a bad checksum (or sync bytes inside other data) (first " \
           f"at byte {2 * n})" in msgs[0]
    p.write_bytes(frames[1] + frames[0])
    with pytest.raises(NavFileError, match=rf"b\.ubx byte {n}: time 0 s \(gps_sow\) is not after "
                                           r"the previous fix's 1 s \(byte 0\)"):
        gf.read_ubx(p)


# --------------------------------------------------------------------------- detection


def test_detect_and_dispatch(tmp_path: Path) -> None:
    t = dtime(12, 0, 0)
    pos = write(tmp_path / "a.pos", [*header(COLS_LLH),
                                     llh_row(FIXES[0][0], 45.0, 7.0, 300.0, 1, (0.01,) * 6)])
    nm = write(tmp_path / "a.txt", [rmc(t, DAY, 0, 0), gga(t, 45.0, 7.0, 4), gst(t, 1, 2, 3)])
    ub = tmp_path / "a.bin"
    ub.write_bytes(b"$GNTXT,01,01,02,u-blox*4F\r\n" + pvt(1000, 45.0, 7.0, 0))
    csv = write(tmp_path / "g.csv", ["time [s],lat [deg],lon [deg],h [m],sigma_e [m],"
                                     "sigma_n [m],sigma_u [m]", "1,45,7,300,1,1,2"])
    gz = tmp_path / "a.pos.gz"
    gz.write_bytes(gzip.compress(pos.read_bytes()))
    for p, kind in ((pos, "rtklib"), (nm, "nmea"), (ub, "ubx"), (csv, "csv"), (gz, "rtklib")):
        assert gf.detect_format(p) == kind
        g = io.read_gnss(p)
        assert g.lla[0, 0] == pytest.approx(math.radians(45.0), abs=1e-12)
    assert io.read_gnss(pos, fmt="rtklib").time[0] == 129600.0
    assert io.read_gnss(pos, time_base="gps").time[0] == 2421 * 604800 + 129600.0
    with pytest.raises(NavFileError, match="missing column 'time'"):
        io.read_gnss(pos, fmt="csv")
    with pytest.raises(NavFileError, match="data before the RTKLIB column line"):
        io.read_gnss(csv, fmt="rtklib")
    with pytest.raises(InputError, match=r"fmt: expected one of 'auto', 'csv', 'rtklib', "
                                         r"'nmea', 'ubx', got 'sbf'"):
        io.read_gnss(pos, fmt="sbf")
    with pytest.raises(InputError, match=r"time_base: g\.csv is an imunoise CSV"):
        io.read_gnss(csv, time_base="gps_sow")
    with pytest.raises(InputError, match="time_base: expected one of 'gps_sow', 'gps'"):
        io.read_gnss(pos, time_base="unix")
    with pytest.raises(InputError, match="default_sigma: only NMEA"):
        io.read_gnss(pos, default_sigma=(1, 2))
    nohead = write(tmp_path / "nohead.pos", [llh_row(FIXES[0][0], 45.0, 7.0, 300.0, 1,
                                                      (0.01,) * 6)])
    assert gf.detect_format(nohead) == "rtklib"
    with pytest.raises(NavFileError, match=r"nohead\.pos line 1: data before the RTKLIB column"):
        io.read_gnss(nohead)
    for fmt in ("rtklib", "nmea", "ubx"):
        with pytest.raises(NavFileError, match=r"none\.pos: no such file"):
            io.read_gnss(tmp_path / "none.pos", fmt=fmt)


def test_rtklib_utc_leap_second_stamp(tmp_path: Path) -> None:
    """A UTC file across the leap second at the end of 2016: 23:59:60 is a real instant, GPS −
    UTC is 17 s before it and 18 s after (IERS Bulletin C 52)."""
    rows = [f"2016/12/31 23:59:{s} 45.0 7.0 300.0 1 9 0.01 0.01 0.02" for s in
            ("59.500", "60.000", "60.500")] + ["2017/01/01 00:00:00.000 45.0 7.0 300.0 1 9 "
                                               "0.01 0.01 0.02"]
    g = gf.read_rtklib_pos(write(tmp_path / "l.pos", header(COLS_LLH, "UTC") + rows),
                           time_base="gps").gnss
    t0 = gps_seconds(datetime(2016, 12, 31, 23, 59, 59, 500000) + timedelta(seconds=17))
    np.testing.assert_allclose(g.time - t0, [0.0, 0.5, 1.0, 1.5], rtol=0, atol=1e-6)
    bad = ["2016/12/31 23:59:60.000 45.0 7.0 300.0 1 9 0.01 0.01 0.02"]
    with pytest.raises(NavFileError, match=r"line 6, column 'time'"):
        gf.read_rtklib_pos(write(tmp_path / "b.pos", header(COLS_LLH) + bad))
