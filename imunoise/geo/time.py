"""GPS time, UTC, leap seconds, Julian dates and the date encodings of GNSS files
(IS-GPS-200 §20.3.3.5; leap seconds from IERS Bulletin C).

Time scales. *Unix time* ``unix_utc`` (float s) counts UTC seconds since 1970-01-01T00:00:00Z
with exactly 86 400 s per day: leap seconds are not counted, so a Unix time cannot represent the
inserted second 23:59:60. *GPS time* is continuous (no leap seconds), starts at the GPS epoch
1980-01-06T00:00:00 UTC and is written as a full week number (no 10-bit rollover; see
:func:`full_week`) plus seconds of week ``sow`` in [0, 604 800); weeks start at Saturday/Sunday
midnight, GPS time. ``GPS − UTC = (TAI − UTC) − 19 s`` (TAI − GPS = 19 s exactly).

Leap-second table (:data:`LEAP_SECONDS`): TAI − UTC from 1972-01-01 (10 s) to 2017-01-01 (37 s),
from IERS Bulletin C and the IERS/IETF ``leap-seconds.list`` (checked in the tests against the
system's tzdata copy when present). IERS Bulletin C 71 (Paris, 6 January 2026) announced no leap
second at the end of June 2026, so the table is known valid for every UTC instant before
:data:`LEAP_TABLE_VALID_UNTIL_UNIX` = 2027-01-01T00:00:00Z (the next possible insertion is at
the end of December 2026). Later times use the last value (37 s) — an extrapolation: update
the table when a Bulletin C announces a step. Before 1972-01-01 TAI − UTC was not an integer
number of seconds: :func:`tai_minus_utc` and :func:`leap_seconds` refuse such times.

Leap-second instants (the "hold" rule): :func:`gps_to_utc` maps every GPS instant inside an
inserted second (UTC 23:59:60.x) to the Unix time of the following midnight, so Unix time
stands still for one second and never runs backwards; :func:`utc_to_gps` of that midnight is
the end of the leap second. GPS → Unix → GPS is therefore the identity except inside leap
seconds (:func:`gps_in_leap_second`); :func:`iso_from_gps` prints them as 23:59:60 and
:func:`utc_from_iso` reads "23:59:60.x" (only on a real leap second) by the same hold rule.

Julian dates (:func:`unix_to_jd`, :func:`unix_to_mjd`, ...) are on the UTC scale: a day count of
the UTC calendar with 86 400 s days (JD 2440587.5 = Unix 0, MJD = JD − 2 400 000.5, MJD 0 =
1858-11-17T00:00Z, TJD = MJD − 40 000); during a leap second they stand still like Unix time.
They are not TT/TDB Julian dates (J2000.0 = JD 2451545.0 TT is 2000-01-01T11:58:55.816 UTC).

Precision: a float64 Unix time near 2026 resolves 2.4e-7 s and a JD 4e-5 s; keep week/sow (sow
resolves 1e-10 s) where that matters. Every function takes scalars or arrays and broadcasts;
numeric results are float64 (counts int64) ndarrays of the broadcast shape (``()`` for scalars).
Bad input raises :class:`~imunoise.errors.InputError` naming the parameter.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from imunoise.errors import InputError
from imunoise.serialize import JsonMixin
from imunoise.validate import real as _real
from imunoise.validate import whole as _int

__all__ = [
    "GPS_EPOCH_UNIX", "JD_UNIX_EPOCH", "LEAP_SECONDS", "LEAP_TABLE_VALID_UNTIL_UNIX",
    "MJD_UNIX_EPOCH", "SECONDS_PER_DAY", "SECONDS_PER_WEEK", "TAI_MINUS_GPS", "GpsTime",
    "full_week", "gps_in_leap_second", "gps_normalize", "gps_to_utc", "iso_from_gps",
    "iso_from_utc", "jd_to_unix", "leap_seconds", "mjd_to_tjd", "mjd_to_unix", "tai_minus_utc",
    "tjd_to_mjd", "unix_to_jd", "unix_to_mjd", "utc_from_iso", "utc_to_gps", "week_day", "yyddd",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

SECONDS_PER_DAY: int = 86_400
SECONDS_PER_WEEK: int = 604_800
#: Unix time of the GPS epoch 1980-01-06T00:00:00Z, s.
GPS_EPOCH_UNIX: int = 315_964_800
#: TAI − GPS time, s (constant by definition).
TAI_MINUS_GPS: int = 19
#: Julian date of the Unix epoch 1970-01-01T00:00Z, and the MJD of it.
JD_UNIX_EPOCH: float = 2_440_587.5
MJD_UNIX_EPOCH: float = 40_587.0
_MJD_JD: float = 2_400_000.5
_TJD_MJD: float = 40_000.0
_WEEK10 = 1024

#: (UTC date from which it holds, TAI − UTC in s): IERS Bulletin C / IERS leap-seconds.list.
LEAP_SECONDS: tuple[tuple[str, int], ...] = (
    ("1972-01-01", 10), ("1972-07-01", 11), ("1973-01-01", 12), ("1974-01-01", 13),
    ("1975-01-01", 14), ("1976-01-01", 15), ("1977-01-01", 16), ("1978-01-01", 17),
    ("1979-01-01", 18), ("1980-01-01", 19), ("1981-07-01", 20), ("1982-07-01", 21),
    ("1983-07-01", 22), ("1985-07-01", 23), ("1988-01-01", 24), ("1990-01-01", 25),
    ("1991-01-01", 26), ("1992-07-01", 27), ("1993-07-01", 28), ("1994-07-01", 29),
    ("1996-01-01", 30), ("1997-07-01", 31), ("1999-01-01", 32), ("2006-01-01", 33),
    ("2009-01-01", 34), ("2012-07-01", 35), ("2015-07-01", 36), ("2017-01-01", 37),
)
#: The table is known to hold for UTC before this Unix time (2027-01-01T00:00Z; Bulletin C 71).
LEAP_TABLE_VALID_UNTIL_UNIX: int = 1_798_761_600

_EPOCH = datetime(1970, 1, 1, tzinfo=UTC)
_LEAP_UNIX = np.array([int((datetime.fromisoformat(d).replace(tzinfo=UTC) - _EPOCH)
                           .total_seconds()) for d, _ in LEAP_SECONDS], dtype=np.int64)
_TAI_UTC = np.array([n for _, n in LEAP_SECONDS], dtype=np.int64)
_GPS_UTC = _TAI_UTC - TAI_MINUS_GPS
# GPS seconds (since the GPS epoch) at which each inserted second 23:59:60 starts
_LEAP_GPS_START = _LEAP_UNIX - GPS_EPOCH_UNIX + _GPS_UTC - 1


def _after_1972(name: str, u: Array) -> None:
    if np.any(u < _LEAP_UNIX[0]):
        raise InputError(f"{name}: the leap-second table starts at 1972-01-01T00:00:00Z (Unix "
                         f"{int(_LEAP_UNIX[0])}); before it TAI − UTC was not a whole number of "
                         f"seconds, got {float(u[u < _LEAP_UNIX[0]].ravel()[0])!r}")


# --------------------------------------------------------------------------- leap seconds


def tai_minus_utc(unix_utc: ArrayLike) -> Array:
    """TAI − UTC, s, in effect at Unix UTC time ``unix_utc`` (s, ≥ 1972-01-01) (IERS Bulletin C).

    A new value holds from the midnight that ends the inserted second; beyond
    :data:`LEAP_TABLE_VALID_UNTIL_UNIX` the last value is extrapolated.
    """
    u = _real("unix_utc", unix_utc)
    _after_1972("unix_utc", u)
    return _TAI_UTC[np.searchsorted(_LEAP_UNIX, u, side="right") - 1].astype(np.float64)


def leap_seconds(unix_utc: ArrayLike) -> Array:
    """GPS − UTC, s, in effect at ``unix_utc`` (s): TAI − UTC − 19 (18 s since 2017-01-01).

    Defined from 1972-01-01 (negative before 1980-01-01: GPS time extended backwards as TAI −
    19 s).
    """
    return tai_minus_utc(unix_utc) - TAI_MINUS_GPS


# --------------------------------------------------------------------------- GPS time


@dataclass(frozen=True, eq=False)
class GpsTime(JsonMixin):
    """A GPS time as full week number and seconds of week (read-only arrays, one shape).

    Attributes
    ----------
    week : int64 ndarray
        Full GPS week (weeks since 1980-01-06, no 10-bit rollover), ≥ 0.
    sow : float64 ndarray
        Seconds of week, s, in [0, 604 800).
    """

    week: IntArray
    sow: Array

    def __post_init__(self) -> None:
        w, s = np.broadcast_arrays(np.asarray(self.week, np.int64),
                                   np.asarray(self.sow, np.float64))
        for name, a in (("week", w), ("sow", s)):
            a = np.array(a)
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    @property
    def seconds(self) -> Array:
        """Continuous GPS seconds since the GPS epoch, s (float64: 2.4e-7 s resolution now)."""
        return np.asarray(self.week * float(SECONDS_PER_WEEK) + self.sow)

    def to_dict(self) -> dict[str, Any]:
        """``{"week": ..., "sow": ...}`` (numbers or nested lists)."""
        return {"week": self.week.tolist(), "sow": self.sow.tolist()}


def _normalize(week: IntArray, sow: Array) -> tuple[IntArray, Array]:
    carry = np.floor(sow / SECONDS_PER_WEEK).astype(np.int64)
    w, s = week + carry, sow - carry * float(SECONDS_PER_WEEK)
    over = s >= SECONDS_PER_WEEK  # rounding of a tiny negative sow
    w, s = np.where(over, w + 1, w), np.where(over, s - SECONDS_PER_WEEK, s)
    return np.asarray(w, np.int64), np.asarray(np.maximum(s, 0.0), np.float64)


def _gps_args(week: ArrayLike, sow: ArrayLike) -> tuple[IntArray, Array]:
    w, s = np.broadcast_arrays(_int("week", week), _real("sow", sow))
    w, s = _normalize(w, s)
    if np.any(w < 0):
        raise InputError(f"sow: week*604800 + sow must be >= 0 (not before the GPS epoch), got "
                         f"week {int(w[w < 0].ravel()[0])} after normalisation")
    return w, s


def gps_normalize(week: ArrayLike, sow: ArrayLike) -> GpsTime:
    """Normalise a GPS time so that ``sow`` lies in [0, 604 800).

    The rule: any finite ``sow`` is accepted and the instant is ``week·604800 + sow`` seconds
    after the GPS epoch (``sow = −1`` in week 1 is the last second of week 0; ``sow = 604800`` is
    sow 0 of the next week). ``week`` must be a whole number ≥ 0 and the instant not before the
    GPS epoch.
    """
    return GpsTime(*_gps_args(week, sow))


def _leap_index(week: IntArray, sow: Array) -> IntArray:
    # exact: the boundaries are whole GPS seconds and 0 <= sow < 604800 after normalisation
    g = week * SECONDS_PER_WEEK + np.floor(sow).astype(np.int64)
    return np.asarray(np.searchsorted(_LEAP_GPS_START, g, side="right") - 1, np.int64)


def gps_to_utc(week: ArrayLike, sow: ArrayLike) -> Array:
    """Unix UTC time, s, of the GPS time (``week``, ``sow``); normalised by :func:`gps_normalize`.

    ``week`` is the full week (resolve a broadcast 10-bit week with :func:`full_week` first).
    Inside an inserted leap second the result holds at the following midnight (module
    docstring).
    """
    w, s = _gps_args(week, sow)
    k = _leap_index(w, s)
    unix = (w * SECONDS_PER_WEEK + GPS_EPOCH_UNIX - _GPS_UTC[k]).astype(np.float64) + s
    return np.asarray(np.maximum(unix, _LEAP_UNIX[k]), np.float64)


def gps_in_leap_second(week: ArrayLike, sow: ArrayLike) -> NDArray[np.bool_]:
    """True where the GPS time lies inside an inserted UTC second 23:59:60 (bool ndarray)."""
    w, s = _gps_args(week, sow)
    k = _leap_index(w, s)
    into = (w * SECONDS_PER_WEEK - _LEAP_GPS_START[k]).astype(np.float64) + s
    return np.asarray(into < 1.0)


def utc_to_gps(unix_utc: ArrayLike) -> GpsTime:
    """GPS time (full week, sow in [0, 604 800)) of Unix UTC times ``unix_utc`` (s).

    ``unix_utc`` must not precede the GPS epoch (Unix 315 964 800). The sow is computed with one
    rounding from ``unix_utc``; a leap-second midnight maps to the end of the inserted second.
    """
    u = _real("unix_utc", unix_utc)
    if np.any(u < GPS_EPOCH_UNIX):
        raise InputError(f"unix_utc: must not precede the GPS epoch 1980-01-06T00:00:00Z (Unix "
                         f"{GPS_EPOCH_UNIX}), got {float(u[u < GPS_EPOCH_UNIX].ravel()[0])!r}")
    base = (GPS_EPOCH_UNIX - leap_seconds(u)).astype(np.int64)  # Unix time of GPS second 0
    week = np.floor((u - base) / SECONDS_PER_WEEK).astype(np.int64)
    sow = u - (base + week * SECONDS_PER_WEEK).astype(np.float64)  # exact subtraction
    return GpsTime(*_normalize(week, sow))


def full_week(week10: ArrayLike, near_unix: ArrayLike) -> IntArray:
    """Full GPS week of a 10-bit broadcast week ``week10`` (0…1023), nearest the reference time.

    ``near_unix`` (Unix UTC s) is any time within ±512 weeks (±9.8 years) of the true one, e.g.
    the receiver clock or the file date; rollovers happened at week 1024 (1999-08-22) and 2048
    (2019-04-07). The result is ``week10 + 1024 k``, k ≥ 0, nearest the reference week (a tie
    at exactly 512 weeks goes to the later week). Returns int64.
    """
    w10 = _int("week10", week10, 0, _WEEK10 - 1)
    u = _real("near_unix", near_unix)
    ls = np.where(u >= _LEAP_UNIX[0], leap_seconds(np.maximum(u, _LEAP_UNIX[0])), 0.0)
    wref = np.floor((u - GPS_EPOCH_UNIX + ls) / SECONDS_PER_WEEK)
    k = np.maximum(np.floor((wref - w10) / _WEEK10 + 0.5), 0.0).astype(np.int64)
    return np.asarray(w10 + _WEEK10 * k, np.int64)


def week_day(week: ArrayLike, sow: ArrayLike) -> IntArray:
    """WWWWD code ``10·week + day`` (int64) of a GPS time; day of week 0 = Sunday … 6 = Saturday.

    The day is that of GPS time (which runs 18 s ahead of UTC since 2017); normalised by
    :func:`gps_normalize`. ``f"{code:05d}"`` gives the IGS file-name form (e.g. ``"19300"``).
    """
    w, s = _gps_args(week, sow)
    return np.asarray(w * 10 + np.floor(s / SECONDS_PER_DAY).astype(np.int64), np.int64)


def yyddd(unix: ArrayLike) -> str | NDArray[np.str_]:
    """YYDDD code(s) of the UTC calendar date of ``unix`` (s): year mod 100, day of year 001…366.

    A str for a scalar input, else an ndarray of str. (For a GPS-time date pass
    ``unix + leap_seconds(unix)``.)
    """
    u = _real("unix", unix)
    d = np.floor(u / SECONDS_PER_DAY).astype(np.int64).astype("datetime64[D]")
    y = d.astype("datetime64[Y]")
    doy = (d - y.astype("datetime64[D]")).astype(np.int64) + 1
    yy = (y.astype(np.int64) + 1970) % 100
    out = np.char.add(np.char.zfill(yy.astype(str), 2), np.char.zfill(doy.astype(str), 3))
    return str(out) if out.ndim == 0 else out


# --------------------------------------------------------------------------- Julian dates


def unix_to_jd(unix: ArrayLike) -> Array:
    """Julian date (UTC scale), days, of Unix time ``unix`` (s): ``unix/86400 + 2440587.5``."""
    return np.asarray(_real("unix", unix) / SECONDS_PER_DAY + JD_UNIX_EPOCH)


def jd_to_unix(jd: ArrayLike) -> Array:
    """Unix time, s, of the Julian date ``jd`` (days, UTC scale)."""
    return np.asarray((_real("jd", jd) - JD_UNIX_EPOCH) * SECONDS_PER_DAY)


def unix_to_mjd(unix: ArrayLike) -> Array:
    """Modified Julian date MJD = JD − 2 400 000.5 (UTC scale), days, of ``unix`` (s)."""
    return np.asarray(_real("unix", unix) / SECONDS_PER_DAY + MJD_UNIX_EPOCH)


def mjd_to_unix(mjd: ArrayLike) -> Array:
    """Unix time, s, of the modified Julian date ``mjd`` (days; MJD 0 = 1858-11-17T00:00Z)."""
    return np.asarray((_real("mjd", mjd) - MJD_UNIX_EPOCH) * SECONDS_PER_DAY)


def mjd_to_tjd(mjd: ArrayLike) -> Array:
    """Truncated Julian date TJD = MJD − 40 000, days (TJD 0 = 1968-05-24T00:00Z)."""
    return np.asarray(_real("mjd", mjd) - _TJD_MJD)


def tjd_to_mjd(tjd: ArrayLike) -> Array:
    """Modified Julian date MJD = TJD + 40 000, days."""
    return np.asarray(_real("tjd", tjd) + _TJD_MJD)


# --------------------------------------------------------------------------- ISO 8601 strings

_SECONDS = re.compile(r"([T ]\d{2}:\d{2}):(\d{2})(?:[.,](\d+))?")


def _parse_one(s: object) -> float:
    if not isinstance(s, str):
        raise InputError(f"iso: expected an ISO 8601 string, got {s!r}")
    m = _SECONDS.search(s.strip())
    text, sec, frac = s.strip(), 0, Fraction(0)
    if m:  # parse seconds and fraction ourselves: full precision and 23:59:60
        sec = int(m.group(2))
        frac = Fraction(int(m.group(3)), 10 ** len(m.group(3))) if m.group(3) else Fraction(0)
        text = text[:m.start()] + m.group(1) + ":00" + text[m.end():]
    try:
        dt = datetime.fromisoformat(text)
    except ValueError as exc:
        raise InputError(f"iso: not an ISO 8601 date-time: {s!r} ({exc})") from None
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=UTC)  # naive strings are read as UTC, never local time
    whole = (dt - _EPOCH) // timedelta(microseconds=1)
    if sec >= 60:
        leap = whole // 1_000_000 + 60
        if sec > 60 or leap not in set(_LEAP_UNIX[1:].tolist()):
            raise InputError(f"iso: second {sec} is only valid as 23:59:60 UTC of a leap-second "
                             f"day of the table, got {s!r}")
        return float(leap)  # hold rule: the inserted second maps to the next midnight
    return float(Fraction(whole, 1_000_000) + sec + frac)


def utc_from_iso(iso: str | list[str] | tuple[str, ...]) -> float | Array:
    """Unix UTC time, s, of ISO 8601 string(s) such as ``"2017-01-01T00:00:00Z"``.

    Offsets (``+02:00``) are honoured; a string without an offset is read as UTC (never local
    time); a date alone is its midnight. Fractions of a second keep full float precision.
    ``23:59:60[.x]`` is accepted only on a leap-second day and maps to the following midnight
    (module docstring). A float for one string, an ndarray for a list or tuple.
    """
    if isinstance(iso, list | tuple):
        return np.array([_parse_one(s) for s in iso], dtype=np.float64)
    return _parse_one(iso)


def _format(ticks: int, decimals: int, leap: bool) -> str:
    sec, frac = divmod(ticks, 10**decimals)
    try:
        dt = _EPOCH + timedelta(seconds=sec - (1 if leap else 0))
    except OverflowError:
        raise InputError(f"unix: outside the years 1-9999, got {sec!r} s") from None
    text = (f"{dt.year:04d}-{dt.month:02d}-{dt.day:02d}T{dt.hour:02d}:{dt.minute:02d}:"
            + ("60" if leap else f"{dt.second:02d}"))
    return text + (f".{frac:0{decimals}d}" if decimals else "") + "Z"


def _decimals(decimals: int) -> int:
    if isinstance(decimals, bool) or not isinstance(decimals, int | np.integer) \
            or not 0 <= decimals <= 9:
        raise InputError(f"decimals: must be an integer in [0, 9], got {decimals!r}")
    return int(decimals)


def iso_from_utc(unix: ArrayLike, decimals: int = 0) -> str | NDArray[np.str_]:
    """ISO 8601 UTC string(s) ``"YYYY-MM-DDTHH:MM:SS[.f…]Z"`` of Unix time(s) ``unix`` (s).

    ``decimals`` (0…9) digits of the second, rounded half to even from the exact binary value.
    A Unix time never shows 23:59:60 (use :func:`iso_from_gps`). A str for a scalar input,
    else an ndarray of str.
    """
    d = _decimals(decimals)
    u = _real("unix", unix)
    out = np.array([_format(round(Fraction(float(x)) * 10**d), d, False) for x in u.ravel()])
    return str(out[0]) if u.ndim == 0 else out.reshape(u.shape)


def iso_from_gps(week: ArrayLike, sow: ArrayLike, decimals: int = 0) -> str | NDArray[np.str_]:
    """ISO 8601 UTC string(s) of GPS times, showing ``23:59:60.x`` inside inserted leap seconds.

    ``decimals`` digits are rounded down (truncated) so that a time never rounds into the next
    second label. A str for scalar inputs, else an ndarray of str.
    """
    d = _decimals(decimals)
    w, s = _gps_args(week, sow)
    leap = gps_in_leap_second(w, s)
    k = _leap_index(w, s)
    base = w * SECONDS_PER_WEEK + GPS_EPOCH_UNIX - _GPS_UTC[k]  # exact integers
    out = []
    for b, x, lp, j in zip(base.ravel(), s.ravel(), leap.ravel(), k.ravel(), strict=True):
        t = Fraction(int(b)) + Fraction(float(x))
        ticks = int(t * 10**d) if not lp else int(_LEAP_UNIX[j]) * 10**d + int(
            (t - int(_LEAP_UNIX[j]) + 1) * 10**d)
        out.append(_format(ticks, d, bool(lp)))
    arr = np.array(out)
    return str(arr[0]) if w.ndim == 0 else arr.reshape(w.shape)
