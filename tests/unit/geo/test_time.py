"""Tests of imunoise.geo.time: published anchors (GPS epoch, rollovers, GPS − UTC, J2000, MJD 0),
the leap-second table against the system's IERS leap-seconds.list, each leap-second boundary,
round trips, and the calendar encodings against Python's datetime (an independent calendar)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest

from imunoise.errors import InputError
from imunoise.geo import time as gt

WEEK = 604_800


def unix(iso: str) -> int:
    """Unix time of a UTC ISO string by the standard library (independent of the module)."""
    return int((datetime.fromisoformat(iso).replace(tzinfo=UTC)
                - datetime(1970, 1, 1, tzinfo=UTC)).total_seconds())


TABLE = [(unix(d), n) for d, n in gt.LEAP_SECONDS]


# --------------------------------------------------------------------------- published anchors


def test_gps_epoch() -> None:
    assert unix("1980-01-06T00:00:00") == 315_964_800 == gt.GPS_EPOCH_UNIX
    assert gt.gps_to_utc(0, 0.0) == 315_964_800.0
    t = gt.utc_to_gps(315_964_800.0)
    assert int(t.week) == 0 and float(t.sow) == 0.0
    assert gt.iso_from_utc(315_964_800) == "1980-01-06T00:00:00Z"
    assert gt.utc_from_iso("1980-01-06T00:00:00Z") == 315_964_800.0
    assert gt.leap_seconds(315_964_800) == 0.0  # GPS = UTC at the epoch (TAI − UTC = 19 s)


@pytest.mark.parametrize(("iso", "gps_utc"), [
    ("2017-01-01T00:00:00", 18), ("2026-03-01T12:00:00", 18), ("2016-12-31T23:59:59", 17),
    ("2015-07-01T00:00:00", 17), ("2015-06-30T12:00:00", 16), ("2012-07-01T00:00:00", 16),
    ("2012-06-30T23:59:59", 15), ("1999-08-22T00:00:00", 13), ("1980-01-06T00:00:00", 0),
])
def test_gps_minus_utc_anchors(iso: str, gps_utc: int) -> None:
    assert gt.leap_seconds(unix(iso)) == gps_utc
    assert gt.tai_minus_utc(unix(iso)) == gps_utc + 19


def test_tai_minus_utc_ends() -> None:
    assert gt.tai_minus_utc(unix("1972-01-01T00:00:00")) == 10.0
    assert gt.tai_minus_utc(unix("2017-01-01T00:00:00")) == 37.0
    assert gt.LEAP_TABLE_VALID_UNTIL_UNIX == unix("2027-01-01T00:00:00")


@pytest.mark.parametrize(("week", "iso_gps_midnight", "at_midnight", "at_utc_midnight"), [
    (1024, "1999-08-22T00:00:00", 13, 13), (2048, "2019-04-07T00:00:00", 18, 18),
    # GPS week 1930 begins on Sunday 2017-01-01 GPS time, 17 s before the leap second of
    # 2016-12-31T23:59:60 UTC: GPS − UTC is still 17 s at GPS midnight, 18 s at UTC midnight
    (1930, "2017-01-01T00:00:00", 17, 18),
])
def test_rollover_weeks(week: int, iso_gps_midnight: str, at_midnight: int,
                        at_utc_midnight: int) -> None:
    # week N sow 0 is midnight GPS time, i.e. GPS − UTC seconds earlier on the UTC clock
    assert gt.gps_to_utc(week, 0.0) == unix(iso_gps_midnight) - at_midnight
    assert int(gt.full_week(week % 1024, unix(iso_gps_midnight))) == week
    t = gt.utc_to_gps(unix(iso_gps_midnight))
    assert (int(t.week), float(t.sow)) == (week, float(at_utc_midnight))


# --------------------------------------------------------------------------- the table itself


def test_table_matches_system_leap_seconds_list() -> None:
    path = Path("/usr/share/zoneinfo/leap-seconds.list")  # tzdata copy of the IERS file
    if not path.exists():
        pytest.skip(f"{path} not present")
    ntp_unix = 2_208_988_800  # 1900-01-01 → 1970-01-01, s
    rows = [ln.split()[:2] for ln in path.read_text().splitlines()
            if ln.strip() and not ln.startswith("#")]
    system = [(int(a) - ntp_unix, int(b)) for a, b in rows]
    assert system[:len(TABLE)] == TABLE
    assert len(system) == len(TABLE), "the IERS list has a newer leap second: update the table"


def test_table_is_sorted_and_unit_steps() -> None:
    u = np.array([a for a, _ in TABLE])
    n = np.array([b for _, b in TABLE])
    assert np.all(np.diff(u) > 0) and np.all(np.diff(n) == 1)
    days = [datetime.fromtimestamp(a, UTC) for a, _ in TABLE]
    # steps only at the ends of June and December
    assert all(d.day == 1 and d.month in (1, 7) and d.hour == 0 for d in days)


@pytest.mark.parametrize("k", range(1, len(TABLE)))
def test_leap_second_boundaries(k: int) -> None:
    u_k, n_k = TABLE[k]
    assert gt.tai_minus_utc(u_k - 1) == n_k - 1
    assert gt.tai_minus_utc(u_k - 1e-3) == n_k - 1
    assert gt.tai_minus_utc(u_k) == n_k
    assert gt.tai_minus_utc(u_k + 1) == n_k
    if u_k < gt.GPS_EPOCH_UNIX:
        return
    before, at = gt.utc_to_gps(u_k - 1.0), gt.utc_to_gps(float(u_k))
    assert float(at.seconds - before.seconds) == 2.0  # 23:59:59 → 00:00:00 spans 23:59:60
    g0 = before.seconds + 1.0  # GPS instant of 23:59:60.0
    w, s = g0 // WEEK, g0 % WEEK
    inside = gt.gps_in_leap_second(w, s + np.array([-0.5, 0.0, 0.5, 0.999, 1.0]))
    assert inside.tolist() == [False, True, True, True, False]
    # hold rule: Unix time stands at the next midnight through the inserted second
    assert gt.gps_to_utc(w, s + np.array([-0.5, 0.0, 0.5, 1.0, 1.5])).tolist() == \
        [u_k - 0.5, u_k, u_k, u_k, u_k + 0.5]
    label = datetime.fromtimestamp(u_k - 1, UTC).strftime("%Y-%m-%dT%H:%M")
    assert gt.iso_from_gps(w, s + 0.25, decimals=2) == f"{label}:60.25Z"
    assert gt.iso_from_gps(w, s + 1.0) == gt.iso_from_utc(u_k)
    assert gt.utc_from_iso(f"{label}:60.9Z") == float(u_k)


# --------------------------------------------------------------------------- round trips


def test_utc_gps_round_trip_is_exact() -> None:
    rng = np.random.default_rng(7)
    u = rng.uniform(gt.GPS_EPOCH_UNIX, unix("2030-01-01T00:00:00"), 20_000)
    u = np.concatenate([u, np.array([a for a, _ in TABLE if a >= gt.GPS_EPOCH_UNIX], float)])
    t = gt.utc_to_gps(u)
    assert t.week.shape == u.shape and np.all((t.sow >= 0) & (t.sow < WEEK))
    assert np.array_equal(gt.gps_to_utc(t.week, t.sow), u)  # sow is u − integer: no rounding


def test_gps_utc_gps_round_trip() -> None:
    rng = np.random.default_rng(8)
    w = rng.integers(0, 2600, 20_000)
    s = rng.uniform(0, WEEK, w.size)
    keep = ~gt.gps_in_leap_second(w, s)  # inside a leap second the round trip holds (tested)
    w, s = w[keep], s[keep]
    u = gt.gps_to_utc(w, s)
    back = gt.utc_to_gps(u)
    assert np.array_equal(back.week, w)
    # one rounding of the Unix time: at most half an ulp of u (2^-23 s near 2026)
    assert np.all(np.abs(back.sow - s) <= 0.5 * np.spacing(u))


def test_gps_reference_independent() -> None:
    # GPS time as a calendar without leap seconds, from datetime, plus the table
    rng = np.random.default_rng(9)
    for u in rng.integers(gt.GPS_EPOCH_UNIX, unix("2029-12-31T00:00:00"), 200):
        n = max(b for a, b in TABLE if a <= u) - 19
        gps_dt = datetime.fromtimestamp(int(u), UTC) + timedelta(seconds=n)
        g = (gps_dt - datetime(1980, 1, 6, tzinfo=UTC)).total_seconds()
        t = gt.utc_to_gps(float(u))
        assert (int(t.week), float(t.sow)) == (g // WEEK, g % WEEK)
        assert int(gt.week_day(t.week, t.sow)) == 10 * int(t.week) + gps_dt.isoweekday() % 7


@pytest.mark.parametrize(("week", "sow", "expect"), [
    (1, -1.0, (0, 604_799.0)), (0, 604_800.0, (1, 0.0)), (0, 3 * WEEK + 5.0, (3, 5.0)),
    (5, -2 * WEEK - 0.5, (2, 604_799.5)), (1, -1e-20, (1, 0.0)), (7, 0.0, (7, 0.0)),
])
def test_normalisation(week: int, sow: float, expect: tuple[int, float]) -> None:
    t = gt.gps_normalize(week, sow)
    assert (int(t.week), float(t.sow)) == expect
    assert gt.gps_to_utc(week, sow) == gt.gps_to_utc(*expect)
    assert t.to_dict() == {"week": expect[0], "sow": expect[1]}


def test_gps_time_arrays_read_only() -> None:
    t = gt.utc_to_gps(np.array([[4e8, 5e8], [6e8, 7e8]]))
    assert t.week.shape == (2, 2) and t.sow.shape == (2, 2)
    with pytest.raises(ValueError, match="read-only"):
        t.sow[0, 0] = 1.0


# --------------------------------------------------------------------------- 10-bit weeks


@pytest.mark.parametrize("rollover", [1024, 2048])
@pytest.mark.parametrize("offset_weeks", [-511, -200, -1, 0, 1, 100, 511])
def test_full_week_near_rollovers(rollover: int, offset_weeks: int) -> None:
    weeks = rollover + np.arange(-30, 31)
    ref = gt.gps_to_utc(weeks + offset_weeks, 3.5 * 86_400)  # a clock off by offset_weeks
    assert np.array_equal(gt.full_week(weeks % 1024, ref), weeks)


def test_full_week_rules() -> None:
    epoch = float(gt.GPS_EPOCH_UNIX)
    assert int(gt.full_week(1000, epoch)) == 1000  # k >= 0: never a negative week
    # tie at exactly 512 weeks goes to the later week
    assert int(gt.full_week(0, gt.gps_to_utc(512, 0.0))) == 1024
    assert int(gt.full_week(0, gt.gps_to_utc(511, 604_799.0))) == 0
    assert int(gt.full_week(5, unix("2026-06-01T00:00:00"))) == 2053


# --------------------------------------------------------------------------- Julian dates


def test_julian_dates() -> None:
    assert gt.unix_to_jd(unix("2000-01-01T12:00:00")) == 2_451_545.0  # J2000.0 on the UTC clock
    assert gt.unix_to_mjd(unix("1858-11-17T00:00:00")) == 0.0
    assert gt.mjd_to_unix(0.0) == unix("1858-11-17T00:00:00")
    assert gt.unix_to_jd(0.0) == 2_440_587.5 and gt.unix_to_mjd(0.0) == 40_587.0
    assert gt.mjd_to_tjd(gt.unix_to_mjd(unix("1968-05-24T00:00:00"))) == 0.0
    assert gt.tjd_to_mjd(0.0) == 40_000.0
    rng = np.random.default_rng(3)
    u = rng.uniform(-4e9, 4e9, 1000)
    jd, mjd = gt.unix_to_jd(u), gt.unix_to_mjd(u)
    # JD − MJD = 2400000.5 d to the rounding of a JD (ulp 4.7e-10 d)
    assert np.allclose(jd - mjd, 2_400_000.5, rtol=0, atol=2 * np.spacing(2.5e6))
    # round trips: one ulp of the day count in seconds (JD ≈ 2.4e6 d → 4e-5 s)
    assert np.allclose(gt.jd_to_unix(jd), u, rtol=0, atol=86_400 * np.spacing(jd).max())
    assert np.allclose(gt.mjd_to_unix(mjd), u, rtol=0, atol=86_400 * 2 * np.spacing(9e4))


# --------------------------------------------------------------------------- encodings


def test_week_day_and_yyddd() -> None:
    assert int(gt.week_day(0, 0.0)) == 0  # 1980-01-06 was a Sunday
    assert int(gt.week_day(1930, 3 * 86_400 + 5.0)) == 19303
    assert int(gt.week_day(2048, 604_799.9)) == 20486
    assert int(gt.week_day(1, -1.0)) == 6
    assert gt.yyddd(unix("2017-01-01T00:00:00")) == "17001"
    assert gt.yyddd(unix("2016-12-31T23:59:59")) == "16366"
    assert gt.yyddd(unix("2000-02-29T12:00:00")) == "00060"
    assert gt.yyddd(unix("1999-12-31T00:00:00")) == "99365"
    rng = np.random.default_rng(4)
    u = rng.integers(-2_000_000_000, 4_000_000_000, 300)
    out = gt.yyddd(u.reshape(3, 100))
    assert isinstance(out, np.ndarray) and out.shape == (3, 100)
    assert out.ravel().tolist() == [datetime.fromtimestamp(int(x), UTC).strftime("%y%j")
                                    for x in u]


def test_iso_parsing_and_formatting() -> None:
    u17 = float(unix("2017-01-01T00:00:00"))
    assert gt.utc_from_iso("2017-01-01T00:00:00Z") == u17
    assert gt.utc_from_iso("2017-01-01T01:00:00+01:00") == u17
    assert gt.utc_from_iso("2016-12-31T19:00:00-05:00") == u17
    assert gt.utc_from_iso("2017-01-01T00:00:00") == u17  # naive = UTC, not local time
    assert gt.utc_from_iso("2017-01-01") == u17
    assert gt.utc_from_iso("2017-01-01 00:00:00.25Z") == u17 + 0.25
    assert gt.utc_from_iso("2016-12-31T23:59:60Z") == u17  # hold rule
    assert np.array_equal(gt.utc_from_iso(["2017-01-01T00:00:00Z", "1970-01-01T00:00:01Z"]),
                          [u17, 1.0])
    assert gt.iso_from_utc(u17 + 0.5, decimals=3) == "2017-01-01T00:00:00.500Z"
    assert gt.iso_from_utc(-1.0) == "1969-12-31T23:59:59Z"
    assert gt.iso_from_utc(np.array([u17, 0.0])).tolist() == ["2017-01-01T00:00:00Z",
                                                              "1970-01-01T00:00:00Z"]
    rng = np.random.default_rng(5)
    u = np.round(rng.uniform(-1e9, 3e9, 500), 6)
    back = np.array([gt.utc_from_iso(s) for s in gt.iso_from_utc(u, decimals=6)])
    # 6 printed decimals: |error| ≤ 0.5 µs plus the ulp of u (≤ 4.8e-7 s below 4.3e9)
    assert np.all(np.abs(back - u) <= 0.5e-6 + np.spacing(u))


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize(("call", "name"), [
    (lambda: gt.gps_to_utc(-1, 0.0), "week"),
    (lambda: gt.gps_to_utc(1.5, 0.0), "week"),
    (lambda: gt.gps_to_utc(np.nan, 0.0), "week"),
    (lambda: gt.gps_to_utc("3", 0.0), "week"),
    (lambda: gt.gps_to_utc(True, 0.0), "week"),
    (lambda: gt.gps_to_utc(0, np.nan), "sow"),
    (lambda: gt.gps_to_utc(0, np.inf), "sow"),
    (lambda: gt.gps_to_utc(0, -1.0), "sow"),
    (lambda: gt.utc_to_gps(0.0), "unix_utc"),
    (lambda: gt.utc_to_gps([4e8, np.nan]), "unix_utc"),
    (lambda: gt.tai_minus_utc(0.0), "unix_utc"),
    (lambda: gt.leap_seconds(unix("1971-12-31T23:59:59")), "unix_utc"),
    (lambda: gt.full_week(1024, 1e9), "week10"),
    (lambda: gt.full_week(-1, 1e9), "week10"),
    (lambda: gt.full_week(3, np.nan), "near_unix"),
    (lambda: gt.unix_to_jd(np.inf), "unix"),
    (lambda: gt.mjd_to_unix("x"), "mjd"),
    (lambda: gt.yyddd(np.nan), "unix"),
    (lambda: gt.iso_from_utc(1.0, decimals=10), "decimals"),
    (lambda: gt.iso_from_utc(1e12), "unix"),
    (lambda: gt.utc_from_iso(5), "iso"),  # type: ignore[arg-type]
    (lambda: gt.utc_from_iso("not a date"), "iso"),
    (lambda: gt.utc_from_iso("2016-12-30T23:59:60Z"), "iso"),
    (lambda: gt.utc_from_iso("2016-12-31T23:59:61Z"), "iso"),
])
def test_errors_name_parameter(call: object, name: str) -> None:
    with pytest.raises(InputError, match=rf"^{name}:"):
        call()  # type: ignore[operator]
