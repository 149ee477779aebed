"""End to end: the GNSS fixes of a simulated drive written as imunoise CSV, RTKLIB ``.pos`` (llh
and x/y/z-ecef), NMEA (GGA + GST + RMC) and u-blox UBX NAV-PVT, each read by
:func:`imunoise.nav.io.read_gnss` and run through the filter: the trajectories agree with the
CSV-input run to a bound derived from each format's rounding.

Time base: the drive is put on GPS seconds of week starting 60 s before a GPS week rollover
(``t = sow0 + t_sim``, sow0 = 604 740 s): the IMU, wheel and CSV files carry those times, the
RTKLIB file writes ``week tow`` (and its hms/UTC forms), NMEA UTC times of day with the RMC date
(UTC midnight falls inside the drive, 18 s after the GPS week start), UBX iTOW (it wraps to 0).
Every reader must return the same times as the CSV (asserted exactly), across the rollover.

The bound. For small perturbations the filter is linear: the rounding δ_k of the fixes (the
test knows them: the read fix minus the CSV fix, in N/E/U metres and m/s) moves a state by
e_i(t) = Σ_{t_k ≤ t} W_k,i δ_k, with W_k,i the (Kalman) weight of fix k in state i at t. The
weights satisfy Σ_k W_k R_k W_kᵀ ⪯ P(t) (the measurement-noise share of the filter's own
covariance; the other shares are ⪰ 0), so by Cauchy–Schwarz
    |e_i(t)| ≤ √P_ii(t) · √S(t),   S(t) = Σ_{t_k ≤ t} δ_kᵀ R_k⁻¹ δ_k,
with R_k the fix covariance (σ 3 m, 3 m, 5 m and 0.2 m/s here; the σ are written exactly by
every format, so R_k is the same in both runs). It holds for every output epoch and axis of
the position (√P from ``sigma_pos``) and the velocity (``sigma_vel``) when every fix enters
through a Kalman update: the run starts from a given initial state (no GNSS-based alignment or
heading) with white fix errors (``gnss_error_tau_s = 0``, no Gauss–Markov states that turn
fix-to-fix differences into information). The per-fix rounding: RTKLIB ``%14.9f`` deg (≤ 5.6e-5
m N, 3.9e-5 m E), ``%10.4f`` m, ``%10.5f`` m/s; NMEA 5-decimal minutes (≤ 9.3 mm N, 6.6 mm E),
altitude 1 mm; UBX 1e-7 deg (≤ 5.6 mm N, 3.9 mm E), 1 mm, 1 mm/s. Measured (2 cores, seed 3):
largest |Δ| / bound = 0.10 (position) and 0.04 (velocity) for RTKLIB (largest 3-D position
difference 4.5e-6 m), 0.12 / 0.04 for NMEA (8.0e-4 m), 0.43 / 0.10 for UBX (5.5e-3 m).
"""

from __future__ import annotations

import dataclasses
import json
import math
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pynmeagps import NMEAMessage
from pyubx2 import UBXMessage

from imunoise.constants import DEG, WGS84_A, WGS84_E2
from imunoise.nav import config, io
from imunoise.nav.filter import ekf
from imunoise.nav.inputs import GnssInput, ImuInput, WheelInput
from imunoise.simulate import drive as drv
from imunoise.simulate import scenario as scn
from imunoise.simulate import to_nav

GPS0 = datetime(1980, 1, 6)
SUNDAY = datetime(2026, 6, 7)          # GPS week 2422 starts here (GPST)
WEEK0 = 2421
SOW0 = 604_740                          # the drive starts 60 s before the rollover
LEAP = 18                               # GPS − UTC, s
SEP = 47.5                              # geoid separation written in GGA, m
Q_SINGLE = 5


@pytest.fixture(scope="module")
def drive() -> dict[str, Any]:
    model = drv.load_noise_model("adis16465-1")
    d = drv.simulate_drive(scn.load_scenario("parking"), model, seed=3)
    inp = to_nav.inputs_from_drive(d)
    assert inp.gnss is not None and inp.wheels is not None
    imu = ImuInput(inp.imu.time + SOW0, inp.imu.gyro, inp.imu.accel, kind=inp.imu.kind)
    w = WheelInput(inp.wheels.time + SOW0, inp.wheels.speed, inp.wheels.steer)
    g = inp.gnss
    assert np.array_equal(g.time, np.round(g.time))   # whole seconds: every format holds them
    # white fix errors (no Gauss-Markov fix-error states): the bound of the module docstring
    cfg = dataclasses.replace(config.config_from_drive(d), gnss_error_tau_s=0.0)
    # a given initial state (the truth at t = 0): every fix enters through a Kalman update
    tr0 = to_nav.truth_from_drive(d).at([0.0])
    init = ekf.InitialState(SOW0, tr0.lla[0], tr0.v_ned[0], tr0.rpy_ned[0],
                            sigma_nav=[0.5] * 3 + [0.05] * 3 + [0.5 * DEG] * 2 + [1.0 * DEG])
    return {"model": model, "cfg": cfg, "imu": imu, "wheels": w, "init": init,
            "time": g.time + SOW0, "lla": np.array(g.lla), "sigma": np.array(g.sigma_enu),
            "v": np.array(g.v_enu), "sv": np.array(g.sigma_v)}


def gpst(sow: float) -> datetime:
    return GPS0 + timedelta(weeks=WEEK0, seconds=sow)


def write_csv(path: Path, d: dict[str, Any], velocity: bool) -> Path:
    cols = ["time [s]", "lat [deg]", "lon [deg]", "h [m]", "sigma_e [m]", "sigma_n [m]",
            "sigma_u [m]", "quality [1]"]
    data = [d["time"], np.degrees(d["lla"][:, 0]), np.degrees(d["lla"][:, 1]), d["lla"][:, 2],
            d["sigma"], np.full(d["time"].size, Q_SINGLE)]
    if velocity:
        cols += ["v_e [m/s]", "v_n [m/s]", "v_u [m/s]", "sigma_ve [m/s]", "sigma_vn [m/s]",
                 "sigma_vu [m/s]"]
        data += [d["v"], d["sv"]]
    rows = np.column_stack(data)
    path.write_text(",".join(cols) + "\n" + "\n".join(",".join(repr(float(x)) for x in r)
                                                      for r in rows) + "\n")
    return path


def write_pos_llh(path: Path, d: dict[str, Any]) -> Path:
    lines = ["% program   : RTKPOST ver.2.4.3 b34",
             "% (lat/lon/height=WGS84/ellipsoidal,Q=1:fix,2:float,3:sbas,4:dgps,5:single,6:ppp)",
             "%  GPST          latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)"
             "   sdu(m)  sdne(m)  sdeu(m)  sdun(m) age(s)  ratio    vn(m/s)    ve(m/s)    vu(m/s)"
             "      sdvn     sdve     sdvu    sdvne    sdveu    sdvun"]
    for t, (la, lo, h), (se, sn, su), (ve, vn, vu), (sve, svn, svu) in zip(
            d["time"], d["lla"], d["sigma"], d["v"], d["sv"], strict=True):
        dd = gpst(float(t)) - GPS0
        whole = dd.days * 86400 + dd.seconds
        lines.append(f"{whole // 604800:4d} {whole % 604800:10.3f} {math.degrees(la):14.9f} "
                     f"{math.degrees(lo):14.9f} {h:10.4f} {Q_SINGLE:3d} {9:3d} {sn:8.4f} "
                     f"{se:8.4f} {su:8.4f} {0:8.4f} {0:8.4f} {0:8.4f} {0:6.2f} {0:6.1f} "
                     f"{vn:10.5f} {ve:10.5f} {vu:10.5f} {svn:9.5f} {sve:8.5f} {svu:8.5f} "
                     f"{0:8.5f} {0:8.5f} {0:8.5f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _axes(lat: float, lon: float) -> np.ndarray:
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    return np.array([[-so, -sl * co, cl * co], [co, -sl * so, cl * so], [0.0, cl, sl]])


def _sq(c: float) -> float:
    return math.copysign(math.sqrt(abs(c)), c)


def write_pos_xyz(path: Path, d: dict[str, Any]) -> Path:
    lines = ["% (x/y/z-ecef=WGS84,Q=1:fix,2:float,3:sbas,4:dgps,5:single,6:ppp)",
             "%  UTC                      x-ecef(m)      y-ecef(m)      z-ecef(m)   Q  ns   "
             "sdx(m)   sdy(m)   sdz(m)  sdxy(m)  sdyz(m)  sdzx(m) age(s)  ratio    vx(m/s)    "
             "vy(m/s)    vz(m/s)      sdvx     sdvy     sdvz    sdvxy    sdvyz    sdvzx"]
    for t, (la, lo, h), sig, v, sv in zip(d["time"], d["lla"], d["sigma"], d["v"], d["sv"],
                                          strict=True):
        n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * math.sin(la) ** 2)
        r = [(n + h) * math.cos(la) * math.cos(lo), (n + h) * math.cos(la) * math.sin(lo),
             (n * (1.0 - WGS84_E2) + h) * math.sin(la)]
        C = _axes(la, lo)
        P, Pv = C @ np.diag(np.square(sig)) @ C.T, C @ np.diag(np.square(sv)) @ C.T
        sd = [math.sqrt(P[i, i]) for i in range(3)] + [_sq(P[0, 1]), _sq(P[1, 2]), _sq(P[2, 0])]
        sdv = [math.sqrt(Pv[i, i]) for i in range(3)] + [_sq(Pv[0, 1]), _sq(Pv[1, 2]),
                                                         _sq(Pv[2, 0])]
        vx = C @ v
        u = gpst(float(t)) - timedelta(seconds=LEAP)
        lines.append(u.strftime("%Y/%m/%d %H:%M:%S.000") + " "
                     + " ".join(f"{x:14.4f}" for x in r) + f" {Q_SINGLE:3d} {9:3d} "
                     + " ".join(f"{x:8.4f}" for x in sd) + f" {0:6.2f} {0:6.1f} "
                     + " ".join(f"{x:10.5f}" for x in vx) + " "
                     + " ".join(f"{x:8.5f}" for x in sdv))
    path.write_text("\n".join(lines) + "\n")
    return path


def write_nmea(path: Path, d: dict[str, Any]) -> Path:
    lines = []
    for t, (la, lo, h), (se, sn, su), (ve, vn, _) in zip(d["time"], d["lla"], d["sigma"], d["v"],
                                                         strict=True):
        u = gpst(float(t)) - timedelta(seconds=LEAP)
        lat, lon = math.degrees(la), math.degrees(lo)
        pos = {"lat": lat, "NS": "N" if lat >= 0 else "S", "lon": lon,
               "EW": "E" if lon >= 0 else "W"}
        lines.append(NMEAMessage("GN", "GGA", 0, time=u.time(), **pos, quality=1, numSV=9,
                                 HDOP=1.2, alt=round(h - SEP, 3), altUnit="M", sep=SEP,
                                 sepUnit="M", diffAge="", diffStation="").serialize())
        lines.append(NMEAMessage("GN", "GST", 0, time=u.time(), rangeRms=1.0, stdMajor=sn,
                                 stdMinor=se, orient=0.0, stdLat=sn, stdLong=se,
                                 stdAlt=su).serialize())
        lines.append(NMEAMessage("GN", "RMC", 0, time=u.time(), status="A", **pos,
                                 spd=round(math.hypot(ve, vn) / (1852 / 3600), 3),
                                 cog=round(math.degrees(math.atan2(ve, vn)) % 360, 2),
                                 date=u.date(), mv="", mvEW="", posMode="A").serialize())
    path.write_bytes(b"".join(lines))
    return path


def write_ubx(path: Path, d: dict[str, Any]) -> Path:
    out = b""
    for t, (la, lo, h), (se, _, su), (ve, vn, vu), sv in zip(d["time"], d["lla"], d["sigma"],
                                                              d["v"], d["sv"], strict=True):
        assert sv[0] == sv[1] == sv[2]       # one sAcc for the three axes
        itow = round(float(t) * 1000) % (604800 * 1000)
        out += UBXMessage("NAV", "NAV-PVT", 0, iTOW=itow, fixType=3, gnssFixOk=1, numSV=9,
                          lat=math.degrees(la), lon=math.degrees(lo), height=round(h * 1000),
                          hMSL=round((h - SEP) * 1000), hAcc=round(se * 1000),
                          vAcc=round(su * 1000), velN=round(vn * 1000), velE=round(ve * 1000),
                          velD=round(-vu * 1000), sAcc=round(sv[0] * 1000)).serialize()
    path.write_bytes(out)
    return path


def _run(d: dict[str, Any], gnss: GnssInput) -> Any:
    return ekf.run(d["imu"], d["model"], d["cfg"], gnss, d["wheels"], d["init"])


def _enu_m(lla: np.ndarray, dlla: np.ndarray) -> np.ndarray:
    """Small lat/lon/h differences (rad, rad, m) at ``lla`` as North, East, Up metres."""
    s2 = np.sin(lla[:, 0]) ** 2
    rn = WGS84_A / np.sqrt(1 - WGS84_E2 * s2)
    rm = rn * (1 - WGS84_E2) / (1 - WGS84_E2 * s2)
    return np.column_stack([dlla[:, 0] * (rm + lla[:, 2]),
                            dlla[:, 1] * (rn + lla[:, 2]) * np.cos(lla[:, 0]), dlla[:, 2]])


def _check(name: str, r: Any, ref: Any, g: GnssInput, gref: GnssInput) -> tuple[float, float]:
    """|Δ| of position (NED m) and velocity (m/s) of run ``r`` against ``ref``, per output
    epoch and axis, within √P_ii(t) · √S(t), S(t) = Σ_{t_k ≤ t} δ_kᵀ R_k⁻¹ δ_k over the fixes'
    rounding δ_k (module docstring); returns the largest |Δ| / bound of each."""
    assert np.array_equal(r.time, ref.time)
    d_fix = _enu_m(gref.lla, g.lla - gref.lla)                 # N, E, U rounding, m
    assert np.array_equal(g.sigma_enu, gref.sigma_enu)        # the σ were written exactly
    terms = np.sum(np.square(d_fix[:, [1, 0, 2]] / gref.sigma_enu), axis=1)
    if gref.v_enu is not None:
        assert g.v_enu is not None and np.array_equal(g.sigma_v, gref.sigma_v)
        terms = terms + np.sum(np.square((g.v_enu - gref.v_enu) / gref.sigma_v), axis=1)
    S = np.concatenate([[0.0], np.cumsum(terms)])[np.searchsorted(gref.time, r.time, "right")]
    dpos = np.abs(_enu_m(ref.lla, r.lla - ref.lla) * [1.0, 1.0, -1.0])   # NED
    dvel = np.abs(r.v_ned - ref.v_ned)
    bp = ref.sigma_pos * np.sqrt(S)[:, None]
    bv = ref.sigma_vel * np.sqrt(S)[:, None]
    assert np.all(dpos <= bp), (name, float(np.max(dpos - bp)))
    assert np.all(dvel <= bv), (name, float(np.max(dvel - bv)))
    return float(np.max(dpos / np.where(bp > 0, bp, 1))), float(np.max(dvel / np.where(
        bv > 0, bv, 1)))


def test_receiver_formats_navigate_like_the_csv(tmp_path: Path, drive: dict[str, Any]) -> None:
    d = drive
    g_v = io.read_gnss(write_csv(tmp_path / "gnss.csv", d, True))
    g_p = io.read_gnss(write_csv(tmp_path / "gnss_novel.csv", d, False))
    ref_v, ref_p = _run(d, g_v), _run(d, g_p)
    assert ref_v.consistent and ref_p.consistent
    files = {"rtklib": write_pos_llh(tmp_path / "sol.pos", d),
             "nmea": write_nmea(tmp_path / "sol.nmea", d),
             "ubx": write_ubx(tmp_path / "sol.ubx", d)}
    out = {}
    for name, p in files.items():
        g = io.read_gnss(p)                       # format found by content
        np.testing.assert_array_equal(g.time, d["time"])   # across the rollover, leap seconds
        assert g.time[-1] > 604800 and list(np.unique(g.quality)) == [Q_SINGLE]
        r = _run(d, g)
        gref, ref = (g_p, ref_p) if name == "nmea" else (g_v, ref_v)
        out[name] = _check(name, r, ref, g, gref)
        print(name, out[name], _diff_m(r, ref))
    # the RTKLIB x/y/z-ecef form in UTC hms: the same times, the positions within the 1e-4 m
    # print of each ECEF axis (√3 · 0.5e-4 m), the σ within the rounding of the covariance
    gx = io.read_gnss(write_pos_xyz(tmp_path / "xyz.pos", d))
    np.testing.assert_array_equal(gx.time, d["time"])
    assert np.max(np.linalg.norm(_enu_m(g_v.lla, gx.lla - g_v.lla), axis=1)) <= 0.5e-4 * 3**0.5
    # |δσ²| ≤ ‖δP‖_F ≤ 3 (2 · 5 m · 0.5e-4 m + 0.25e-8 m²) (every |sd| ≤ 5 m), |δσ| ≤ |δσ²|/(2σ)
    dvar = 3 * (2 * 5.0 * 0.5e-4 + 0.25e-8)
    assert np.all(np.abs(gx.sigma_enu - g_v.sigma_enu) <= dvar / (2 * g_v.sigma_enu - dvar))


def test_navigate_cli_reads_an_nmea_log(tmp_path: Path, drive: dict[str, Any],
                                        capsys: pytest.CaptureFixture[str]) -> None:
    """``imunoise navigate --gnss-format nmea --gnss-time-base gps_sow --gnss-sigma H V`` with
    the IMU on the drive's own time (``--gnss-time-offset`` −sow0), a bad-checksum sentence and
    fixes without GST: the skipped line is reported, the run uses every other fix."""
    from imunoise.cli import main

    d = dict(drive)
    files = drv.write_drive(drv.simulate_drive(scn.load_scenario("parking"),
                                               drv.load_noise_model("adis16465-1"), seed=3),
                            tmp_path / "d")
    lines = write_nmea(tmp_path / "s.nmea", d).read_bytes().splitlines(keepends=True)
    lines = [ln for ln in lines if b"GST," not in ln[:7]]          # no GST: --gnss-sigma
    k = next(i for i, ln in enumerate(lines) if ln.startswith(b"$GNGGA"))
    lines[k] = lines[k][:-4] + (b"00" if lines[k][-4:-2] != b"00" else b"01") + b"\r\n"
    (tmp_path / "s.nmea").write_bytes(b"".join(lines))
    out = tmp_path / "traj.csv"
    args = ["navigate", "--imu", str(files["imu.csv"]), "--gnss", str(tmp_path / "s.nmea"),
            "--wheels", str(files["wheels.csv"]), "--datasheet", "adis16465-1",
            "--drive-json", str(files["drive.json"]), "--out", str(out), "--json",
            "--gnss-time-offset", str(-SOW0)]
    assert main([*args, "--gnss-format", "csv"]) == 2
    assert "s.nmea" in capsys.readouterr().err
    assert main([*args, "--gnss-format", "nmea"]) == 2
    assert "has no GST sentence" in capsys.readouterr().err
    code = main([*args, "--gnss-format", "nmea", "--gnss-time-base", "gps_sow",
                 "--gnss-sigma", "3", "5"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    assert (f"imunoise: warning: s.nmea: skipped 1 sentences with a bad checksum (first at line "
            f"{k + 1})") in cap.err
    doc = json.loads(cap.out)
    assert doc["gnss_fixes"] == d["time"].size - 1 and out.exists()


def _diff_m(a: Any, b: Any) -> tuple[float, float]:
    d = _enu_m(b.lla, a.lla - b.lla)
    return (float(np.max(np.linalg.norm(d, axis=1))),
            float(np.max(np.linalg.norm(a.v_ned - b.v_ned, axis=1))))
