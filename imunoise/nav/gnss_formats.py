"""GNSS receiver solution files: RTKLIB ``.pos``, NMEA 0183 and u-blox UBX NAV-PVT.

Each reader returns a :class:`GnssFile` whose ``gnss`` is the filter's
:class:`~imunoise.nav.inputs.GnssInput` (the same object :func:`imunoise.nav.io.read_gnss`
returns for imunoise's own CSV): WGS84 lat/lon (rad) and ellipsoidal height (m), the 1σ of
East, North, Up (m), optionally the antenna velocity w.r.t. the Earth in the local ENU frame
(m/s) with its 1σ, and the fix quality codes of :data:`imunoise.nav.inputs.GNSS_QUALITY`
(RTKLIB's ``Q``: 1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 6 PPP; 0 unknown, 7 dead
reckoning, never used by the filter). Files may be gzip-compressed.

Time base
---------
imunoise's navigation files share one time base, the IMU file's. The readers put the fixes on
``time_base``:

``"gps_sow"`` (default)
    GPS seconds of week, as KF-GINS's data sets and RTKLIB's ``week tow`` form use them: the
    seconds of week of the first fix's GPS week ``week0``; later weeks continue the count
    (``t = (week − week0)·604800 + sow``), so a week rollover inside a file never makes time
    go backwards (a fix 1 s after the rollover has t = 604 800 s + 1 s).
``"gps"``
    Seconds since the GPS epoch 1980-01-06T00:00:00 (``week·604800 + sow``; float64 resolves
    1.2e-7 s at today's values).

Times in UTC (RTKLIB ``UTC``, NMEA) are converted to GPS time with the leap seconds of
:mod:`imunoise.geo.time` (GPS − UTC = 18 s since 2017); RTKLIB's ``JST`` is UTC + 9 h.
``NavConfig``/``--gnss-time-offset`` still applies on top (``t_true = t_file + offset``). The
times must increase strictly (after the conversion); a fix that does not is an error naming its
line (or byte offset).

Formats
-------
RTKLIB ``.pos`` (:func:`read_rtklib_pos`)
    ``%`` header lines, among them the column line, e.g. ``%  GPST  latitude(deg)
    longitude(deg)  height(m)  Q  ns  sdn(m)  sde(m)  sdu(m)  sdne(m)  sdeu(m)  sdun(m)
    age(s)  ratio`` (``latitude(d'")`` for the ``ddd mm ss.sssss`` form, three fields each), or
    ``x-ecef(m) y-ecef(m) z-ecef(m) Q ns sdx(m) sdy(m) sdz(m) sdxy(m) sdyz(m) sdzx(m) ...``;
    optional velocity ``vn(m/s) ve(m/s) vu(m/s) sdvn sdve sdvu [sdvne sdveu sdvun]`` (or
    ``vx vy vz sdvx sdvy sdvz [sdvxy sdvyz sdvzx]``, ECEF). The time system word of the column
    line (``GPST``, ``UTC`` or ``JST``) says how the times are written; each row's time is
    ``YYYY/MM/DD HH:MM:SS.sss`` or ``week tow``. Fields are separated by blanks (or commas);
    columns are found by name, extra columns are ignored. ``sdn, sde, sdu`` are the σ of
    North, East, Up; RTKLIB's off-diagonal terms ``sdne ...`` (signed square roots of the
    covariances) are not used in the llh form (:class:`GnssInput` holds per-axis σ only). The
    ECEF form's position and 3 × 3 covariance ``P`` (diagonal ``sdx² ...``, off-diagonal
    ``sign(sdxy)·sdxy² ...``) are converted to geodetic (:func:`imunoise.geo.earth.ecef_to_lla`)
    and ``C_e_enuᵀ P C_e_enu`` (:func:`imunoise.geo.earth.rot_enu_to_ecef`), whose diagonal
    gives σ_E, σ_N, σ_U; the velocity likewise. ``Q`` (0 … 7) is the quality code as it is.
    A σ printed as 0 (below the 1e-4 m / 1e-5 m/s resolution) is read as that resolution.
    Heights: the legend ``(lat/lon/height=WGS84/ellipsoidal ...)`` (RTKLIB's default) or
    ``WGS84/geodetic`` (above the geoid: needs ``Heights(gnss="msl", geoid=...)``, whose geoid
    is applied); a ``Tokyo`` datum or the baseline ``e/n/u-baseline`` form is refused.
NMEA 0183 (:func:`read_nmea`, parsed with ``pynmeagps.NMEAReader.parse``)
    ``GGA`` gives each fix: position, fix quality (4 RTK fixed → 1, 5 float → 2, 2 DGPS → 4,
    1 GPS and 3 PPS → 5, 9 SBAS (NovAtel) → 3, 6 estimated → 7; 0 invalid, 7 manual input
    and 8 simulator fixes are dropped and counted in a warning) and the altitude above MSL
    plus the geoid separation field: ``h = alt + sep`` (ellipsoidal). With an empty ``sep``
    the geoid of ``Heights(gnss="msl")`` is used, otherwise it is an error. ``GST`` (same UTC
    time) gives σ_N = σ of latitude, σ_E = σ of longitude, σ_U = σ of altitude (m). A fix
    without a GST takes ``default_sigma = (horizontal, vertical)`` (m), which is then required:
    HDOP is not turned into a σ, because σ = UERE·HDOP needs a range error (UERE) that the file
    does not give and that varies by an order of magnitude between fix types. NMEA times are
    UTC times of day; the date comes from ``RMC`` or ``ZDA`` (carried across midnight by the
    times of day) and is required. Velocity: ``RMC``/``VTG`` give the speed over ground and the
    true course only, i.e. the horizontal velocity without its accuracy and without any vertical
    component; :class:`GnssInput` takes a full 3-D velocity with a σ per axis, and inventing
    those σ (and v_U = 0 with a "large" σ) would feed the filter a measurement nobody made, so
    the ``gnss`` of an NMEA file has **no velocity**; the horizontal velocity is returned
    separately as :attr:`GnssFile.v_en` (v_E = sog·sin(cog), v_N = sog·cos(cog), m/s; NaN
    where no RMC/VTG gave it). Sentences with a bad checksum are skipped and counted in a
    warning; other sentence types are ignored.
u-blox UBX NAV-PVT (:func:`read_ubx`, parsed with ``pyubx2.UBXReader.parse``)
    ``lat``, ``lon``, ``height`` (above the ellipsoid), ``velN, velE, velD`` (v_U = −velD),
    ``hAcc``, ``vAcc``, ``sAcc``. The u-blox interface description calls ``hAcc`` the
    "horizontal accuracy estimate" without defining it as a 2-D (radial) RMS; it is read as the
    1σ of each horizontal axis, σ_E = σ_N = hAcc (not hAcc/√2: if hAcc were the radial RMS
    this overstates σ by at most √2, the safe side for the filter), σ_U = vAcc, and every
    velocity axis σ = sAcc (the speed accuracy estimate). Values of 0 (below the 1 mm,
    1 mm/s resolution) are read as the resolution. Quality: ``fixType`` 3 (3D) or 4 (GNSS + dead
    reckoning) with ``flags.carrSoln`` 2 → 1 (fix), 1 → 2 (float), else ``diffSoln`` → 4
    (DGNSS, also SBAS: NAV-PVT does not tell them apart), else 5 (single); ``fixType`` 1 (dead
    reckoning only) → 7. Dropped and counted: no fix / time only (``fixType`` 0, 5), 2D fixes
    (the height is assumed, not measured), ``gnssFixOk = 0`` and ``invalidLlh``. Time: ``iTOW``
    (GPS time of week, ms) — NAV-PVT carries no week: rollovers are found from ``iTOW``
    decreasing by more than half a week; for ``time_base="gps"`` the week is taken from a
    NAV-TIMEGPS message (``towValid`` and ``weekValid``) with the same ``iTOW``, or from the
    NAV-PVT UTC date and time when ``validDate``, ``validTime`` and ``fullyResolved`` are set.
    Frames with a bad checksum are skipped and counted (byte offsets in the warning).

Errors are :class:`~imunoise.nav.table.NavFileError` (an :class:`~imunoise.errors.InputError`)
naming the file, the line (or byte offset), the field and what was expected; a file without a
single usable fix is an error. Dropped records and skipped lines are reported as
:class:`GnssFormatWarning` (and in :attr:`GnssFile.skipped`), never silently.
"""

from __future__ import annotations

import gzip
import math
import os
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import date as _date
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any

import numpy as np

from imunoise.errors import InputError
from imunoise.geo import earth
from imunoise.geo import time as gtime
from imunoise.geo.geoid import Heights
from imunoise.nav.inputs import (
    Q_DEAD_RECKONING,
    Q_DGPS,
    Q_FIX,
    Q_FLOAT,
    Q_SBAS,
    Q_SINGLE,
    GnssInput,
)
from imunoise.nav.table import NavFileError

__all__ = ["FORMATS", "NMEA_QUALITY", "TIME_BASES", "GnssFile", "GnssFormatWarning",
           "detect_format", "read_nmea", "read_receiver_file", "read_rtklib_pos", "read_ubx"]

#: Accepted ``fmt`` values of :func:`imunoise.nav.io.read_gnss` (``"auto"``: by content).
FORMATS: tuple[str, ...] = ("auto", "csv", "rtklib", "nmea", "ubx")
#: Accepted ``time_base`` values (module docstring).
TIME_BASES: tuple[str, ...] = ("gps_sow", "gps")
#: NMEA GGA fix quality → :data:`~imunoise.nav.inputs.GNSS_QUALITY` code (others are dropped).
NMEA_QUALITY: dict[int, int] = {1: Q_SINGLE, 2: Q_DGPS, 3: Q_SINGLE, 4: Q_FIX, 5: Q_FLOAT,
                                6: Q_DEAD_RECKONING, 9: Q_SBAS}

_WEEK = gtime.SECONDS_PER_WEEK
_NS = 10**9
_WEEK_NS = _WEEK * _NS
_DAY0 = _date(1970, 1, 1).toordinal()
_KNOT = 1852.0 / 3600.0   # m/s per knot
_HEAD = 1 << 16           # bytes looked at by detect_format


class GnssFormatWarning(UserWarning):
    """Records of a receiver file that were skipped or dropped (counted, with the first place)."""


@dataclass(frozen=True, eq=False)
class GnssFile:
    """A receiver solution file read for the filter (see the module docstring).

    Attributes
    ----------
    gnss : GnssInput
        The fixes on ``time_base`` (s), lat/lon rad, ellipsoidal h m, σ ENU m, velocity ENU m/s
        (or None), quality codes.
    format : {"rtklib", "nmea", "ubx"}
    time_system : {"GPST", "UTC", "JST"}
        The time scale the file writes its stamps in (UBX ``iTOW``: GPST).
    time_base : {"gps_sow", "gps"}
    week0 : int or None
        Full GPS week of the first fix (the origin of ``"gps_sow"``); None when the file does
        not say (UBX without NAV-TIMEGPS or a valid UTC date).
    where : tuple of str
        The place of each fix in the file (``"line 12"``, ``"byte 4096"``).
    skipped : tuple of (reason, count, first place)
        Records dropped or lines skipped, by reason.
    v_en : (M, 2) ndarray or None
        NMEA only: the RMC/VTG horizontal velocity [v_E, v_N], m/s, NaN where none (not in
        ``gnss``: see the module docstring).
    source : str
        File name.
    """

    gnss: GnssInput
    format: str
    time_system: str
    time_base: str
    week0: int | None
    where: tuple[str, ...]
    skipped: tuple[tuple[str, int, str], ...] = ()
    v_en: np.ndarray | None = None
    source: str = "<gnss>"

    def __post_init__(self) -> None:
        if self.v_en is not None:
            self.v_en.flags.writeable = False

    @property
    def warnings(self) -> tuple[str, ...]:
        """One message per :attr:`skipped` reason."""
        return tuple(f"{self.source}: skipped {n} {why} (first at {first})"
                     for why, n, first in self.skipped)


# --------------------------------------------------------------------------- common


@dataclass
class _Fixes:
    """Accumulated fixes of a reader (SI; time as full week + integer ns of week)."""

    label: str
    week: list[int] = field(default_factory=list)
    sow_ns: list[int] = field(default_factory=list)
    lla: list[tuple[float, float, float]] = field(default_factory=list)
    sigma: list[tuple[float, float, float]] = field(default_factory=list)
    vel: list[tuple[float, float, float]] = field(default_factory=list)
    sigma_v: list[tuple[float, float, float]] = field(default_factory=list)
    quality: list[int] = field(default_factory=list)
    where: list[str] = field(default_factory=list)
    skipped: dict[str, list[Any]] = field(default_factory=dict)

    def skip(self, why: str, where: str) -> None:
        s = self.skipped.setdefault(why, [0, where])
        s[0] += 1


def _check_base(time_base: str) -> str:
    if time_base not in TIME_BASES:
        raise InputError(f"time_base: expected one of {', '.join(map(repr, TIME_BASES))}, got "
                         f"{time_base!r}")
    return time_base


def _load(path: str | os.PathLike[str]) -> tuple[bytes, str]:
    """The file's bytes (gunzipped when gzip-compressed) and its name for messages."""
    p = Path(os.fspath(path))
    try:
        data = p.read_bytes()
        if data[:2] == b"\x1f\x8b":
            data = gzip.decompress(data)
    except FileNotFoundError:
        raise NavFileError(f"{p.name}: no such file ({p})") from None
    except (OSError, EOFError) as exc:
        raise NavFileError(f"{p.name}: cannot read ({exc})") from None
    return data, p.name


def _ns(text: str) -> tuple[int, int]:
    """(whole seconds, nanoseconds) of a non-negative decimal text; ValueError otherwise."""
    try:
        d = Decimal(text)
    except InvalidOperation:
        raise ValueError(text) from None
    if not d.is_finite() or d < 0:
        raise ValueError(text)
    whole = int(d)
    return whole, int((d - whole) * _NS)


def _utc_to_gps(label: str, unix_s: Sequence[int], where: Sequence[str],
                leap60: Sequence[bool]) -> tuple[list[int], list[int]]:
    """GPS (week, whole seconds of week) of integer UTC Unix seconds (``leap60``: the stamp is
    23:59:60, given as the second before plus one)."""
    u = np.array(unix_s, dtype=np.float64) - np.array(leap60, dtype=np.float64)
    bad = np.flatnonzero(u < gtime.GPS_EPOCH_UNIX)
    if bad.size:
        raise NavFileError(f"{label} {where[int(bad[0])]}: UTC time before the GPS epoch "
                           "1980-01-06; the date is wrong")
    g = gtime.utc_to_gps(u)
    weeks = [int(w) for w in g.week]
    sows = [round(float(s)) + int(lp) for s, lp in zip(g.sow, leap60, strict=True)]
    for i, s in enumerate(sows):
        if s >= _WEEK:
            weeks[i], sows[i] = weeks[i] + 1, s - _WEEK
    return weeks, sows


def _times(fx: _Fixes, time_base: str, week_known: bool) -> tuple[np.ndarray, int | None]:
    """Fix times on ``time_base`` (s), checked strictly increasing; the first fix's week."""
    if not week_known and time_base == "gps":
        raise NavFileError(f"{fx.label}: time_base 'gps' needs the GPS week, which the file does "
                           "not give (UBX: no NAV-TIMEGPS with towValid/weekValid and no NAV-PVT "
                           "with a valid, fully resolved UTC date); use time_base 'gps_sow'")
    w0 = fx.week[0] if time_base == "gps_sow" else 0
    t = np.array([((w - w0) * _WEEK_NS + s) / _NS for w, s in zip(fx.week, fx.sow_ns,
                                                                    strict=True)])
    d = np.diff(t)
    bad = np.flatnonzero(~(d > 0.0))
    if bad.size:
        i = int(bad[0]) + 1
        raise NavFileError(f"{fx.label} {fx.where[i]}: time {t[i]:.10g} s ({time_base}) is not "
                           f"after the previous fix's {t[i - 1]:.10g} s ({fx.where[i - 1]}); "
                           f"fix times must increase strictly ({bad.size} such fix(es))")
    return t, (fx.week[0] if week_known else None)


def _finish(fx: _Fixes, fmt: str, time_system: str, time_base: str, *, has_vel: bool,
            week_known: bool = True, v_en: np.ndarray | None = None) -> GnssFile:
    skipped = tuple((why, int(n), str(first)) for why, (n, first) in fx.skipped.items())
    if not fx.lla:
        reasons = "; ".join(f"{n} {why}" for why, n, _ in skipped) or "no fix records at all"
        raise NavFileError(f"{fx.label}: no usable GNSS fix in this {fmt} file ({reasons})")
    t, week0 = _times(fx, time_base, week_known)
    lla = np.array(fx.lla, dtype=np.float64)
    v = sv = None
    if has_vel:
        v, sv = np.array(fx.vel, dtype=np.float64), np.array(fx.sigma_v, dtype=np.float64)
    try:
        gnss = GnssInput(t, lla, np.array(fx.sigma, dtype=np.float64), v, sv,
                         np.array(fx.quality, dtype=np.int64))
    except InputError as exc:  # pragma: no cover - the readers check every field first
        raise NavFileError(f"{fx.label}: {exc}") from None
    out = GnssFile(gnss, fmt, time_system, time_base, week0, tuple(fx.where), skipped, v_en,
                   fx.label)
    for w in out.warnings:
        warnings.warn(w, GnssFormatWarning, stacklevel=3)
    return out


def _geoid_heights(label: str, heights: Heights | None, why: str) -> Heights:
    if heights is not None and not isinstance(heights, Heights):
        raise InputError(f"heights: expected a Heights or None, got {type(heights).__name__}")
    if heights is None or heights.gnss != "msl" or heights.geoid is None:
        raise NavFileError(f"{label}: {why}; give Heights(gnss='msl', geoid=...) (the nav "
                           "config's [heights]) to convert them to ellipsoidal heights")
    return heights


# --------------------------------------------------------------------------- detection

_NMEA_START = re.compile(rb"^\$(?:G[A-Z]|BD)[A-Z]{3},")
_POS_ROW = re.compile(rb"^\d{4}/\d{1,2}/\d{1,2}[\s,]+\d{1,2}:\d{2}:\d{2}")


def _fletcher_ok(frame: bytes) -> bool:
    """True when the UBX frame's 8-bit Fletcher checksum (over class … payload) matches."""
    body = np.frombuffer(frame, dtype=np.uint8, count=len(frame) - 4, offset=2).astype(np.int64)
    n = body.size
    ck_a = int(body.sum()) & 0xFF
    ck_b = int(np.dot(np.arange(n, 0, -1, dtype=np.int64), body)) & 0xFF
    return frame[-2] == ck_a and frame[-1] == ck_b


def _has_ubx_frame(data: bytes) -> bool:
    i = data.find(b"\xb5\x62")
    while 0 <= i and i + 8 <= len(data):
        end = i + 8 + (data[i + 4] | data[i + 5] << 8)
        if end <= len(data) and _fletcher_ok(data[i:end]):
            return True
        i = data.find(b"\xb5\x62", i + 2)
    return False


def detect_format(path: str | os.PathLike[str]) -> str:
    """The format of a GNSS file by its content: ``"ubx"`` (a UBX frame, sync ``\\xb5\\x62``,
    with a valid checksum in the first 64 KiB), ``"rtklib"`` (the first non-blank line starts
    with ``%``, or is an RTKLIB ``YYYY/MM/DD HH:MM:SS`` row), ``"nmea"`` (a line starting
    ``$G..``/``$BD..`` with a 3-letter sentence type among the first 50 lines), else ``"csv"``
    (imunoise's own layout; also for a file that cannot be opened, so that the CSV reader names
    the problem). gzip is looked into."""
    p = Path(os.fspath(path))
    try:
        with open(p, "rb") as fh:
            head = fh.read(_HEAD)
        if head[:2] == b"\x1f\x8b":
            with gzip.open(p, "rb") as gz:
                head = gz.read(_HEAD)
    except (OSError, EOFError):
        return "csv"  # the CSV reader reports the file (missing, unreadable) in its words
    if b"\xb5\x62" in head and _has_ubx_frame(head):
        return "ubx"
    lines = [ln.strip() for ln in head.splitlines()]
    lines = [ln for ln in lines if ln][:50]
    if lines and (lines[0].startswith(b"%") or _POS_ROW.match(lines[0])):
        return "rtklib"  # a '%' header, or RTKLIB rows written without one
    if any(_NMEA_START.match(ln) for ln in lines):
        return "nmea"
    return "csv"


# --------------------------------------------------------------------------- RTKLIB .pos

_SPLIT = re.compile(r"[\s,]+")
_DATE = re.compile(r"^(\d{4})/(\d{1,2})/(\d{1,2})$")
_HMS = re.compile(r"^(\d{1,2}):(\d{1,2}):(\d{1,2}(?:\.\d*)?)$")
_RTK_SYSTEMS = {"gpst": "GPST", "utc": "UTC", "jst": "JST"}
_LLH_REQ = ("latitude", "longitude", "height", "q", "sdn", "sde", "sdu")
_LLH_VEL = ("vn", "ve", "vu", "sdvn", "sdve", "sdvu")
_XYZ_REQ = ("x-ecef", "y-ecef", "z-ecef", "q", "sdx", "sdy", "sdz")
_XYZ_VEL = ("vx", "vy", "vz", "sdvx", "sdvy", "sdvz")
_LLH_LINE = ("%  GPST  latitude(deg) longitude(deg) height(m) Q ns sdn(m) sde(m) sdu(m) sdne(m) "
             "sdeu(m) sdun(m) age(s) ratio [vn(m/s) ve(m/s) vu(m/s) sdvn sdve sdvu sdvne sdveu "
             "sdvun]")
_XYZ_LINE = ("%  GPST  x-ecef(m) y-ecef(m) z-ecef(m) Q ns sdx(m) sdy(m) sdz(m) sdxy(m) sdyz(m) "
             "sdzx(m) age(s) ratio [vx(m/s) vy(m/s) vz(m/s) sdvx sdvy sdvz sdvxy sdvyz sdvzx]")
_SD_RES, _SDV_RES = 1e-4, 1e-5   # RTKLIB's printed resolution of σ (m) and velocity σ (m/s)


def _key(tok: str) -> str:
    return tok.strip().lower().split("(")[0]


@dataclass(frozen=True)
class _PosLayout:
    form: str                      # "llh", "dms" or "xyz"
    system: str                    # GPST / UTC / JST
    index: dict[str, int]          # column key → first data-field index
    n_fields: int                  # data fields needed for the required columns
    velocity: bool
    names: tuple[str, ...]         # header names (for messages)


def _pos_layout(label: str, line_no: int, text: str) -> _PosLayout:
    toks = [t for t in _SPLIT.split(text.lstrip("%").strip()) if t]
    keys = [_key(t) for t in toks]
    where = f"{label} line {line_no} (column line)"
    if "e-baseline" in keys or "n-baseline" in keys:
        raise NavFileError(f"{where}: the e/n/u-baseline form is relative to the base station; "
                           "write the solution as lat/lon/height or x/y/z-ecef (RTKLIB "
                           "out-solformat llh or xyz)")
    form = "xyz" if "x-ecef" in keys else "llh"
    first = next((i for i, k in enumerate(keys) if k in ("latitude", "x-ecef")), None)
    systems = [_RTK_SYSTEMS.get(k) for k in keys[:first]] if first is not None else []
    if first is None or not any(systems):
        other = keys[0] if keys else ""
        if first is not None and other and other not in _RTK_SYSTEMS:
            raise NavFileError(f"{where}: time system {toks[0]!r} is not supported; expected "
                               "GPST, UTC or JST before the position columns")
        raise NavFileError(f"{where}: expected the RTKLIB column line {_LLH_LINE!r} or "
                           f"{_XYZ_LINE!r} (time system GPST, UTC or JST); got {text.strip()!r}")
    system = next(s for s in systems if s)
    index: dict[str, int] = {}
    j = 2                          # the time takes two fields: date time, or week tow
    for tok, k in zip(toks[first:], keys[first:], strict=True):
        index.setdefault(k, j)
        wide = k in ("latitude", "longitude") and "deg" not in tok.lower()
        if k in ("latitude", "longitude"):
            form = "llh" if not wide else "dms"
        j += 3 if wide else 1
    req, vel = (_XYZ_REQ, _XYZ_VEL) if form == "xyz" else (_LLH_REQ, _LLH_VEL)
    missing = [k for k in req if k not in index]
    if missing:
        raise NavFileError(f"{where}: missing column(s) {', '.join(missing)}; expected "
                           f"{_XYZ_LINE if form == 'xyz' else _LLH_LINE!r}; got "
                           f"{text.strip()!r}")
    have_v = [k for k in vel if k in index]
    if have_v and len(have_v) != len(vel):
        raise NavFileError(f"{where}: incomplete velocity columns: has {', '.join(have_v)} but "
                           f"not {', '.join(k for k in vel if k not in index)} (all six or none)")
    used = [*req, *(vel if have_v else ())]
    if form == "dms":
        n_fields = max(index[k] + (3 if k in ("latitude", "longitude") else 1) for k in used)
    else:
        n_fields = max(index[k] + 1 for k in used)
    for k, unit in (("height", "(m)"), ("x-ecef", "(m)")):
        if k in index:
            tok = toks[keys.index(k)]
            if "(" in tok and unit not in tok.lower():
                raise NavFileError(f"{where}: column {tok!r}: expected the unit {unit}")
    return _PosLayout(form, system, index, n_fields, bool(have_v), tuple(toks))


def _legend(label: str, lines: list[tuple[int, str]]) -> tuple[str | None, int]:
    """Height datum of the header legend ``(lat/lon/height=WGS84/ellipsoidal,...)``."""
    for no, text in lines:
        m = re.search(r"height\s*=\s*([A-Za-z0-9]+)\s*/\s*([A-Za-z]+)", text)
        if m:
            if m.group(1).upper() != "WGS84":
                raise NavFileError(f"{label} line {no}: datum {m.group(1)!r} is not supported; "
                                   "expected WGS84 (RTKLIB out-datum wgs84)")
            return m.group(2).lower(), no
    return None, 0


def read_rtklib_pos(path: str | os.PathLike[str], *, time_base: str = "gps_sow",
                    heights: Heights | None = None) -> GnssFile:
    """Read an RTKLIB solution file (``.pos``; module docstring) into a :class:`GnssFile`.

    Parameters
    ----------
    path : path
        The file (text, optionally gzip-compressed).
    time_base : {"gps_sow", "gps"}
        Time base of the returned fix times (module docstring).
    heights : Heights, optional
        Needed for ``WGS84/geodetic`` heights (``gnss="msl"`` with a geoid); without a legend
        ``heights.gnss == "msl"`` converts the heights as for the CSV.

    Raises
    ------
    NavFileError
        No or a wrong column line (the message names the expected columns), an unsupported
        time system or datum, a field that is not a number or a time, |lat| > 90°, Q not in
        0 … 7, a negative σ, non-increasing times, no fix at all.
    """
    base = _check_base(time_base)
    data, label = _load(path)
    text = data.decode("utf-8", errors="replace")
    header: list[tuple[int, str]] = []
    layout: _PosLayout | None = None
    fx = _Fixes(label)
    rows: list[tuple[int, list[str]]] = []
    for no, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s:
            continue
        if s.startswith("%"):
            if layout is None:
                header.append((no, s))
                low = s.lower()
                if "latitude(" in low or "x-ecef(" in low or "e-baseline(" in low or (
                        re.search(r"(?:^|\s)q(?:\s|$)", low) and " ns" in low):
                    layout = _pos_layout(label, no, s)
            continue
        if layout is None:
            raise NavFileError(f"{label} line {no}: data before the RTKLIB column line; expected "
                               f"a header line {_LLH_LINE!r} or {_XYZ_LINE!r}")
        rows.append((no, [t for t in _SPLIT.split(s) if t]))
    if layout is None:
        raise NavFileError(f"{label}: no RTKLIB column line (a '%' line naming the columns); "
                           f"expected {_LLH_LINE!r} or {_XYZ_LINE!r}")
    datum, legend_line = _legend(label, header)
    msl = None
    if datum == "geodetic":
        msl = _geoid_heights(label, heights, f"line {legend_line}: the heights are geodetic "
                             "(above the geoid, RTKLIB out-height geodetic)")
    elif datum is None and heights is not None and heights.gnss == "msl":
        msl = _geoid_heights(label, heights, "MSL heights")
    elif datum is not None and datum != "ellipsoidal":
        raise NavFileError(f"{label} line {legend_line}: height type {datum!r} is not "
                           "supported; expected ellipsoidal or geodetic")
    elif heights is not None and heights.gnss == "msl":
        raise NavFileError(f"{label} line {legend_line}: the header says ellipsoidal heights "
                           "but heights.gnss is 'msl'; remove the msl setting for this file")
    ix, form = layout.index, layout.form
    utc = layout.system != "GPST"
    unix: list[int] = []
    leap: list[bool] = []
    frac: list[int] = []
    xyz: list[tuple[float, ...]] = []
    cov: list[tuple[float, ...]] = []
    for no, f in rows:
        where = f"line {no}"
        if len(f) < layout.n_fields:
            raise NavFileError(f"{label} {where}: {len(f)} fields, expected at least "
                               f"{layout.n_fields} for the columns {' '.join(layout.names)} "
                               "(the time takes two fields)")

        def num(k: str, off: int = 0, f: list[str] = f, where: str = where) -> float:
            tok = f[ix[k] + off]
            try:
                v = float(tok)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise NavFileError(f"{label} {where}, column {k!r}: expected a number, got "
                                   f"{tok!r}") from None
            return v

        week, whole, ns, is60 = _pos_time(label, where, f[0], f[1], layout.system)
        q = num("q")
        if q != round(q) or not 0 <= q <= Q_DEAD_RECKONING:
            raise NavFileError(f"{label} {where}, column 'Q': expected an integer quality 0 … 7 "
                               f"(1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 6 PPP), got {q:g}")
        if form == "xyz":
            xyz.append((num("x-ecef"), num("y-ecef"), num("z-ecef")))
            sd = [num(k) for k in ("sdx", "sdy", "sdz")]
            off = [num(k) if k in ix and ix[k] < len(f) else 0.0 for k in ("sdxy", "sdyz",
                                                                          "sdzx")]
            row: list[float] = [*sd, *off]
            if layout.velocity:
                row += [num(k) for k in _XYZ_VEL]
                row += [num(k) if k in ix and ix[k] < len(f) else 0.0
                        for k in ("sdvxy", "sdvyz", "sdvzx")]
            named = list(zip(("sdx", "sdy", "sdz"), sd, strict=True))
            if layout.velocity:
                named += [(k, num(k)) for k in ("sdvx", "sdvy", "sdvz")]
            for k, v in named:
                if v < 0:
                    raise NavFileError(f"{label} {where}, column {k!r}: a 1-sigma must be >= 0, "
                                       f"got {v:g}")
            cov.append(tuple(row))
            fx.lla.append((0.0, 0.0, 0.0))
            fx.sigma.append((0.0, 0.0, 0.0))
        else:
            if form == "dms":
                lat = _dms(label, where, "latitude", f, ix["latitude"])
                lon = _dms(label, where, "longitude", f, ix["longitude"])
            else:
                lat, lon = num("latitude"), num("longitude")
            if abs(lat) > 90.0:
                raise NavFileError(f"{label} {where}, column 'latitude': {lat:g}° is outside "
                                   "[-90°, 90°]")
            fx.lla.append((math.radians(lat), math.radians(lon), num("height")))
            sd = [num(k) for k in ("sde", "sdn", "sdu")]
            for k, v in zip(("sde", "sdn", "sdu"), sd, strict=True):
                if v < 0:
                    raise NavFileError(f"{label} {where}, column {k!r}: a 1-sigma must be >= 0, "
                                       f"got {v:g}")
            fx.sigma.append((max(sd[0], _SD_RES), max(sd[1], _SD_RES), max(sd[2], _SD_RES)))
            if layout.velocity:
                sv = [num(k) for k in ("sdve", "sdvn", "sdvu")]
                if min(sv) < 0:
                    raise NavFileError(f"{label} {where}, column 'sdv*': a 1-sigma must be >= "
                                       f"0, got {min(sv):g}")
                fx.vel.append((num("ve"), num("vn"), num("vu")))
                fx.sigma_v.append((max(sv[0], _SDV_RES), max(sv[1], _SDV_RES),
                                   max(sv[2], _SDV_RES)))
        fx.quality.append(int(q))
        fx.where.append(where)
        if utc:
            unix.append(whole)
            leap.append(is60)
            frac.append(ns)
        else:
            fx.week.append(week)
            fx.sow_ns.append(whole * _NS + ns)
    if utc:
        weeks, sows = _utc_to_gps(label, unix, fx.where, leap)
        fx.week = weeks
        fx.sow_ns = [s * _NS + n for s, n in zip(sows, frac, strict=True)]
    if form == "xyz" and xyz:
        _xyz_to_enu(fx, np.array(xyz), np.array(cov), layout.velocity)
    if msl is not None and fx.lla:
        assert msl.geoid is not None
        a = np.array(fx.lla)
        a[:, 2] = msl.geoid.to_ellipsoidal(a[:, 0], a[:, 1], a[:, 2])
        fx.lla = [tuple(r) for r in a]
    return _finish(fx, "rtklib", layout.system, base, has_vel=layout.velocity)


def _pos_time(label: str, where: str, a: str, b: str,
              system: str) -> tuple[int, int, int, bool]:
    """(GPS week (GPST only), whole seconds, ns, second 60) of a row's two time fields: for
    GPST whole seconds of week; for UTC/JST whole Unix UTC seconds."""
    try:
        md, mt = _DATE.match(a), _HMS.match(b)
        if md and mt:
            y, mo, d = (int(x) for x in md.groups())
            hh, mm = int(mt.group(1)), int(mt.group(2))
            sec, ns = _ns(mt.group(3))
            if hh > 23 or mm > 59 or sec > (59 if system == "GPST" else 60):
                raise ValueError(b)  # GPST has no leap seconds: no second 60
            days = _date(y, mo, d).toordinal() - _DAY0
            is60 = sec == 60
            s = days * 86_400 + hh * 3600 + mm * 60 + sec
            if system == "GPST":
                g = s - gtime.GPS_EPOCH_UNIX
                if g < 0:
                    raise ValueError(a)
                return g // _WEEK, g % _WEEK, ns, False
            return 0, s - (9 * 3600 if system == "JST" else 0), ns, is60
        if "/" in a or ":" in b:
            raise ValueError(a)
        week = int(a)
        sow, ns = _ns(b)
        if week < 0 or sow >= _WEEK:
            raise ValueError(b)
    except ValueError:
        raise NavFileError(f"{label} {where}, column 'time': expected 'YYYY/MM/DD HH:MM:SS.sss' "
                           f"or GPS 'week tow' (s of week < 604800), got {a!r} {b!r}") from None
    if system == "GPST":
        return week, sow, ns, False
    # RTKLIB writes UTC (JST) week/tow as the week and seconds of week of the shifted time
    s = gtime.GPS_EPOCH_UNIX + week * _WEEK + sow
    return 0, s - (9 * 3600 if system == "JST" else 0), ns, False


def _dms(label: str, where: str, name: str, f: list[str], j: int) -> float:
    """Degrees of RTKLIB's ``ddd mm ss.sssss`` (the sign on the degrees, also ``-0``)."""
    try:
        d, m, s = (float(x) for x in f[j:j + 3])
        if not (0 <= m < 60 and 0 <= s < 60) or d != round(d):
            raise ValueError
    except ValueError:
        raise NavFileError(f"{label} {where}, column {name!r}: expected 'ddd mm ss.sssss' "
                           f"(degrees, minutes, seconds), got {' '.join(f[j:j + 3])!r}") from None
    sign = -1.0 if f[j].strip().startswith("-") else 1.0
    return sign * (abs(d) + m / 60.0 + s / 3600.0)


def _sym(c: np.ndarray) -> np.ndarray:
    """(N, 3, 3) covariances of RTKLIB's [sdx, sdy, sdz, sdxy, sdyz, sdzx] (N, 6) (signed √)."""
    sq = np.sign(c) * c * c
    P = np.empty((c.shape[0], 3, 3))
    P[:, 0, 0], P[:, 1, 1], P[:, 2, 2] = sq[:, 0], sq[:, 1], sq[:, 2]
    P[:, 0, 1] = P[:, 1, 0] = sq[:, 3]
    P[:, 1, 2] = P[:, 2, 1] = sq[:, 4]
    P[:, 0, 2] = P[:, 2, 0] = sq[:, 5]
    return P


def _xyz_to_enu(fx: _Fixes, xyz: np.ndarray, cov: np.ndarray, velocity: bool) -> None:
    """ECEF position/covariance (and velocity) → geodetic + ENU σ (module docstring)."""
    lla = earth.ecef_to_lla(xyz)
    C = earth.rot_enu_to_ecef(lla[:, 0], lla[:, 1])      # (N, 3, 3): columns E, N, U
    Ct = np.swapaxes(C, 1, 2)
    Q = Ct @ _sym(cov[:, :6]) @ C
    sig = np.sqrt(np.maximum(np.diagonal(Q, axis1=1, axis2=2), _SD_RES**2))
    fx.lla = [tuple(r) for r in lla]
    fx.sigma = [tuple(r) for r in sig]
    if velocity:
        v = np.einsum("nij,nj->ni", Ct, cov[:, 6:9])
        Qv = Ct @ _sym(np.concatenate([cov[:, 9:12], cov[:, 12:15]], axis=1)) @ C
        sv = np.sqrt(np.maximum(np.diagonal(Qv, axis1=1, axis2=2), _SDV_RES**2))
        fx.vel = [tuple(r) for r in v]
        fx.sigma_v = [tuple(r) for r in sv]


# --------------------------------------------------------------------------- NMEA

_NMEA_USED = (b"GGA", b"RMC", b"VTG", b"GST", b"ZDA")
_NMEA_ID = re.compile(rb"^\$[A-Z]{2}([A-Z]{3}),")


def _tod_us(t: Any) -> int | None:
    """Microseconds of the day of a pynmeagps time (None when the field is empty)."""
    if not hasattr(t, "hour"):
        return None
    return int(((t.hour * 60 + t.minute) * 60 + t.second) * 1_000_000 + t.microsecond)


def _f(v: Any) -> float | None:
    return float(v) if isinstance(v, int | float) and math.isfinite(float(v)) else None


def read_nmea(path: str | os.PathLike[str], *, time_base: str = "gps_sow",
              default_sigma: Sequence[float] | None = None,
              heights: Heights | None = None) -> GnssFile:
    """Read an NMEA 0183 log (GGA, GST, RMC, VTG, ZDA; module docstring) into a
    :class:`GnssFile`.

    Parameters
    ----------
    path : path
        The log (text, optionally gzip-compressed), one sentence per line.
    time_base : {"gps_sow", "gps"}
        Time base of the returned fix times.
    default_sigma : (horizontal, vertical), m, optional
        1σ of East/North and of Up for fixes without a GST sentence (required when some fix
        has none).
    heights : Heights, optional
        Its geoid (``gnss="msl"``) converts GGA altitudes whose geoid separation is empty.

    Returns
    -------
    GnssFile
        ``gnss`` without velocity; ``v_en`` the RMC/VTG horizontal velocity.

    Raises
    ------
    NavFileError
        No date (no RMC/ZDA), a fix without σ (no GST and no ``default_sigma``), an empty
        geoid separation without a geoid, a GST σ ≤ 0, non-increasing times, no valid fix.
    """
    from pynmeagps import NMEAReader
    from pynmeagps.exceptions import NMEAMessageError, NMEAParseError, NMEATypeError

    base = _check_base(time_base)
    dsig = None
    if default_sigma is not None:
        try:
            dsig = tuple(float(x) for x in default_sigma)
        except (TypeError, ValueError):
            dsig = ()
        if len(dsig) != 2 or not all(math.isfinite(x) and x > 0 for x in dsig):
            raise InputError(f"default_sigma: expected (horizontal, vertical) 1-sigma > 0 m, "
                             f"got {default_sigma!r}")
    data, label = _load(path)
    fx = _Fixes(label)
    recs: list[tuple[int, str, Any]] = []           # (line, sentence, message)
    for no, raw in enumerate(data.splitlines(), start=1):
        s = raw.strip()
        if not s:
            continue
        m = _NMEA_ID.match(s)
        if not m:
            fx.skip("lines that are not NMEA sentences", f"line {no}")
            continue
        if m.group(1) not in _NMEA_USED:
            continue
        try:
            msg = NMEAReader.parse(s + b"\r\n", validate=1)
        except (NMEAParseError, NMEAMessageError, NMEATypeError, ValueError) as exc:
            why = ("sentences with a bad checksum" if "checksum" in str(exc).lower()
                   else "sentences that pynmeagps cannot parse")
            fx.skip(why, f"line {no}")
            continue
        if msg is None:  # pragma: no cover - the five sentence types are known to pynmeagps
            continue
        recs.append((no, m.group(1).decode(), msg))
    days = _nmea_days(label, recs)
    gst: dict[tuple[int, int], tuple[float, float, float, int]] = {}
    hvel: dict[tuple[int, int], tuple[float, float]] = {}
    key: tuple[int, int] | None = None
    for i, (no, kind, msg) in enumerate(recs):
        tod = _tod_us(getattr(msg, "time", None)) if kind != "VTG" else None
        if tod is not None and days[i] is not None:
            key = (int(days[i]), tod)  # type: ignore[arg-type]
        if kind == "GST" and key is not None and tod is not None:
            sd = [_f(msg.stdLat), _f(msg.stdLong), _f(msg.stdAlt)]
            if all(v is not None for v in sd):
                for name, v in zip(("stdLat", "stdLong", "stdAlt"), sd, strict=True):
                    if v is not None and v <= 0:
                        raise NavFileError(f"{label} line {no}, GST field {name!r}: a 1-sigma "
                                           f"must be > 0 m, got {v:g}")
                gst[key] = (sd[0], sd[1], sd[2], no)  # type: ignore[assignment]
        elif kind == "RMC" and key is not None and msg.status == "A":
            hv = _course(_f(msg.spd), _f(msg.cog))
            if hv is not None:
                hvel[key] = hv
        elif kind == "VTG" and key is not None and key not in hvel and msg.posMode != "N":
            sog = _f(msg.sogn)
            if sog is None and _f(msg.sogk) is not None:
                sog = float(msg.sogk) / 1.852
            hv = _course(sog, _f(msg.cogt))
            if hv is not None:
                hvel[key] = hv
    unix: list[int] = []
    frac: list[int] = []
    v_en: list[tuple[float, float]] = []
    geo_rows: list[int] = []
    for i, (no, kind, msg) in enumerate(recs):
        if kind != "GGA":
            continue
        where = f"line {no}"
        tod = _tod_us(msg.time)
        q = msg.quality
        if tod is None or not isinstance(q, int):
            fx.skip("GGA sentences without a time or a quality", where)
            continue
        if q == 0:
            fx.skip("GGA fixes of quality 0 (invalid)", where)
            continue
        if q not in NMEA_QUALITY:
            fx.skip(f"GGA fixes of quality {q} (7 manual input, 8 simulator, or unknown: not "
                    "measurements)", where)
            continue
        lat, lon, alt = _f(msg.lat), _f(msg.lon), _f(msg.alt)
        if lat is None or lon is None or alt is None:
            fx.skip("GGA sentences without a position", where)
            continue
        if abs(lat) > 90.0:
            raise NavFileError(f"{label} {where}, GGA field 'lat': {lat:g}° is outside "
                               "[-90°, 90°]")
        if msg.altUnit not in ("M", ""):
            raise NavFileError(f"{label} {where}, GGA field 'altUnit': expected 'M' (metres), "
                               f"got {msg.altUnit!r}")
        k = (int(days[i]), tod)  # type: ignore[arg-type]
        if k in gst:
            s_n, s_e, s_u, _ = gst[k]
            sig = (s_e, s_n, s_u)
        elif dsig is not None:
            sig = (dsig[0], dsig[0], dsig[1])
        else:
            raise NavFileError(f"{label} {where}: the GGA fix at {msg.time} UTC has no GST "
                               "sentence (σ of latitude, longitude, altitude); give "
                               "default_sigma=(horizontal, vertical) m (imunoise navigate "
                               "--gnss-sigma H V): HDOP alone does not give a σ")
        sep = _f(msg.sep)
        if sep is None:
            geo_rows.append(len(fx.lla))
            sep = 0.0
        fx.lla.append((math.radians(lat), math.radians(lon), alt + sep))
        fx.sigma.append(sig)
        fx.quality.append(NMEA_QUALITY[q])
        fx.where.append(where)
        unix.append(k[0] * 86_400 + tod // 1_000_000)
        frac.append((tod % 1_000_000) * 1000)
        v_en.append(hvel.get(k, (math.nan, math.nan)))
    if geo_rows:
        h = _geoid_heights(label, heights, f"{fx.where[geo_rows[0]]}: GGA field 'sep' (geoid "
                           f"separation) is empty in {len(geo_rows)} fix(es): the altitude is "
                           "above MSL")
        assert h.geoid is not None
        a = np.array(fx.lla)
        a[geo_rows, 2] = h.geoid.to_ellipsoidal(a[geo_rows, 0], a[geo_rows, 1], a[geo_rows, 2])
        fx.lla = [tuple(r) for r in a]
    if fx.lla:
        weeks, sows = _utc_to_gps(label, unix, fx.where, [False] * len(unix))
        fx.week = weeks
        fx.sow_ns = [s * _NS + n for s, n in zip(sows, frac, strict=True)]
    ven = np.array(v_en, dtype=np.float64).reshape(-1, 2)
    return _finish(fx, "nmea", "UTC", base, has_vel=False, v_en=ven)


def _course(sog_knots: float | None, cog_deg: float | None) -> tuple[float, float] | None:
    """(v_E, v_N) m/s of a speed over ground (knots) and true course (deg from North)."""
    if sog_knots is None:
        return None
    v = sog_knots * _KNOT
    if cog_deg is None:
        return (0.0, 0.0) if v == 0.0 else None
    c = math.radians(cog_deg)
    return v * math.sin(c), v * math.cos(c)


def _nmea_days(label: str, recs: list[tuple[int, str, Any]]) -> list[int | None]:
    """UTC day number (days since 1970-01-01) of every record with a time of day: from the
    RMC/ZDA dates, carried forward (and back from the first date) across midnight."""
    n = len(recs)
    tods = [None if k == "VTG" else _tod_us(getattr(m, "time", None)) for _, k, m in recs]
    dates: list[int | None] = [None] * n
    for i, (_, kind, msg) in enumerate(recs):
        try:
            if kind == "RMC" and hasattr(msg.date, "toordinal"):
                dates[i] = msg.date.toordinal() - _DAY0
            elif kind == "ZDA" and all(isinstance(x, int) for x in (msg.year, msg.month,
                                                                    msg.day)):
                dates[i] = _date(msg.year, msg.month, msg.day).toordinal() - _DAY0
        except ValueError:
            raise NavFileError(f"{label} line {recs[i][0]}, {kind} date: not a calendar date"
                               ) from None
    first = next((i for i in range(n) if dates[i] is not None and tods[i] is not None), None)
    days: list[int | None] = [None] * n
    if first is None:
        if any(k == "GGA" for _, k, _ in recs):
            raise NavFileError(f"{label}: no RMC or ZDA sentence gives the date; NMEA GGA times "
                               "are UTC times of day and need the date (RMC field 'date' or "
                               "ZDA day/month/year)")
        return days
    half = 43_200 * 1_000_000
    day, tod0 = dates[first], tods[first]
    for i in range(first, n):
        t = tods[i]
        if t is None:
            continue
        if dates[i] is not None:
            day, tod0 = dates[i], t
        elif t < tod0 - half:  # type: ignore[operator]
            day, tod0 = day + 1, t  # type: ignore[operator]
        else:
            tod0 = t
        days[i] = day
    day, tod0 = dates[first], tods[first]
    for i in range(first - 1, -1, -1):
        t = tods[i]
        if t is None:
            continue
        if t > tod0 + half:  # type: ignore[operator]
            day = day - 1  # type: ignore[operator]
        tod0 = t
        days[i] = day
    return days


# --------------------------------------------------------------------------- UBX

_PVT, _TIMEGPS = (0x01, 0x07), (0x01, 0x20)


def read_ubx(path: str | os.PathLike[str], *, time_base: str = "gps_sow") -> GnssFile:
    """Read the NAV-PVT solutions of a u-blox UBX log (module docstring) into a
    :class:`GnssFile`.

    Other UBX messages, NMEA and RTCM data in the log are skipped.

    Parameters
    ----------
    path : path
        The binary log (optionally gzip-compressed).
    time_base : {"gps_sow", "gps"}
        Time base of the returned fix times (``"gps"`` needs the week: module docstring).

    Raises
    ------
    NavFileError
        A NAV-PVT frame pyubx2 cannot parse, non-increasing times, no usable fix, or
        ``"gps"`` without a week.
    """
    from pyubx2 import UBXReader
    from pyubx2.exceptions import UBXMessageError, UBXParseError, UBXTypeError

    base = _check_base(time_base)
    data, label = _load(path)
    fx = _Fixes(label)
    itow: list[int] = []
    week_ref: list[tuple[int, int]] = []        # (fix index, full week of that fix)
    timegps: dict[int, int] = {}                # iTOW ms → full week (NAV-TIMEGPS)
    n, i = len(data), data.find(b"\xb5\x62")
    while 0 <= i:
        if i + 8 > n or i + 8 + (data[i + 4] | data[i + 5] << 8) > n:
            fx.skip("truncated UBX frame at the end of the file", f"byte {i}")
            break
        end = i + 8 + (data[i + 4] | data[i + 5] << 8)
        frame = data[i:end]
        cid = (data[i + 2], data[i + 3])
        if cid not in (_PVT, _TIMEGPS):
            if _fletcher_ok(frame):
                i = data.find(b"\xb5\x62", end)
            else:
                fx.skip("UBX frames with a bad checksum (or sync bytes inside other data)",
                        f"byte {i}")
                i = data.find(b"\xb5\x62", i + 2)
            continue
        try:
            msg = UBXReader.parse(frame, validate=1)
        except (UBXParseError, UBXMessageError, UBXTypeError) as exc:
            if "checksum" in str(exc).lower():
                fx.skip("UBX frames with a bad checksum (or sync bytes inside other data)",
                        f"byte {i}")
                i = data.find(b"\xb5\x62", i + 2)
                continue
            name = "NAV-PVT" if cid == _PVT else "NAV-TIMEGPS"
            raise NavFileError(f"{label} byte {i}: UBX {name} frame of {end - i} bytes cannot "
                               f"be parsed ({exc})") from None
        where = f"byte {i}"
        i = data.find(b"\xb5\x62", end)
        if cid == _TIMEGPS:
            if msg.towValid and msg.weekValid:
                timegps[int(msg.iTOW)] = int(msg.week)
            continue
        _pvt(fx, msg, where, itow, week_ref)
    # continuous weeks from iTOW (a decrease by more than half a week is a rollover)
    rel = [0] * len(itow)
    for k in range(1, len(itow)):
        rel[k] = rel[k - 1] + (1 if itow[k] < itow[k - 1] - _WEEK * 500 else 0)
    refs = [(k, w) for k, w in week_ref]
    refs += [(k, timegps[t]) for k, t in enumerate(itow) if t in timegps]
    refs.sort()
    w0 = refs[0][1] - rel[refs[0][0]] if refs else 0
    fx.week = [w0 + r for r in rel]
    fx.sow_ns = [t * 1_000_000 for t in itow]
    return _finish(fx, "ubx", "GPST", base, has_vel=True, week_known=bool(refs))


def _pvt(fx: _Fixes, m: Any, where: str, itow: list[int],
         week_ref: list[tuple[int, int]]) -> None:
    """One NAV-PVT: a fix appended to ``fx`` (or a counted drop)."""
    ft = int(m.fixType)
    if ft in (0, 5):
        fx.skip("NAV-PVT without a position fix (fixType 0 no fix / 5 time only)", where)
        return
    if ft == 2:
        fx.skip("NAV-PVT 2D fixes (the height is assumed, not measured)", where)
        return
    if not m.gnssFixOk and ft != 1:
        fx.skip("NAV-PVT with gnssFixOk = 0 (outside the receiver's masks)", where)
        return
    if getattr(m, "invalidLlh", 0):
        fx.skip("NAV-PVT with invalidLlh = 1", where)
        return
    if ft == 1:
        q = Q_DEAD_RECKONING
    elif m.carrSoln == 2:
        q = Q_FIX
    elif m.carrSoln == 1:
        q = Q_FLOAT
    elif m.diffSoln:
        q = Q_DGPS
    else:
        q = Q_SINGLE
    lat, lon = float(m.lat), float(m.lon)
    if abs(lat) > 90.0:
        raise NavFileError(f"{fx.label} {where}, NAV-PVT field 'lat': {lat:g}° is outside "
                           "[-90°, 90°]")
    fx.lla.append((math.radians(lat), math.radians(lon), m.height / 1000.0))
    sh = max(int(m.hAcc), 1) / 1000.0
    fx.sigma.append((sh, sh, max(int(m.vAcc), 1) / 1000.0))
    fx.vel.append((m.velE / 1000.0, m.velN / 1000.0, -m.velD / 1000.0))
    ss = max(int(m.sAcc), 1) / 1000.0
    fx.sigma_v.append((ss, ss, ss))
    fx.quality.append(q)
    fx.where.append(where)
    t = int(m.iTOW)
    if not 0 <= t < _WEEK * 1000:
        raise NavFileError(f"{fx.label} {where}, NAV-PVT field 'iTOW': expected a GPS time of "
                           f"week in [0, 604800000) ms, got {t}")
    if m.validDate and m.validTime and m.fullyResolved:
        try:
            s = (_date(m.year, m.month, m.day).toordinal() - _DAY0) * 86_400 + \
                (m.hour * 60 + m.min) * 60 + m.second
        except ValueError:
            s = None
        if s is not None and s >= gtime.GPS_EPOCH_UNIX:
            g = gtime.utc_to_gps(float(s))
            gps = float(g.week) * _WEEK + float(g.sow) + m.nano * 1e-9
            week_ref.append((len(itow), round((gps - t / 1000.0) / _WEEK)))
    itow.append(t)


# --------------------------------------------------------------------------- dispatch


def read_receiver_file(path: str | os.PathLike[str], fmt: str, *, time_base: str = "gps_sow",
                       heights: Heights | None = None,
                       default_sigma: Sequence[float] | None = None) -> GnssFile:
    """Read a receiver file of format ``fmt`` (``"rtklib"``, ``"nmea"`` or ``"ubx"``).

    ``default_sigma`` is used by NMEA only and ``heights`` by RTKLIB and NMEA (UBX carries the
    ellipsoidal height itself).
    """
    if fmt == "rtklib":
        return read_rtklib_pos(path, time_base=time_base, heights=heights)
    if fmt == "nmea":
        return read_nmea(path, time_base=time_base, default_sigma=default_sigma,
                         heights=heights)
    if fmt == "ubx":
        return read_ubx(path, time_base=time_base)
    raise InputError(f"fmt: expected 'rtklib', 'nmea' or 'ubx', got {fmt!r}")
