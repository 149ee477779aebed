"""Navigation file edges: IMU / GNSS / wheel-speed / truth readers and the trajectory writer.

This is an edge module (it reads and writes files); everything else in :mod:`imunoise.nav`
works on the in-memory inputs it returns (:class:`~imunoise.nav.filter.ekf.ImuInput`,
:class:`~imunoise.nav.filter.ekf.GnssInput`, :class:`~imunoise.nav.filter.ekf.WheelInput`,
:class:`TruthTable`).
The readers take exactly the files :func:`imunoise.simulate.drive.write_drive` writes, and any
user file in the same form.

Common file form
----------------
Text, comma (or tab, ``;``, ``|``, whitespace) separated, optionally gzip-compressed; ``#``
starts a comment line (or a trailing comment); then ONE header line of ``name [unit]`` fields
(unit in brackets or parentheses), then the data. Column names are matched case-insensitively;
columns in any order; extra columns are ignored. Every value column needs a unit (in the header,
or given with ``units={name: unit}`` where a reader accepts it) and is converted to SI through
:mod:`imunoise.specs.units` (``deg/s``, ``dps``, ``deg/h``, ``g``, ``mg``, ``deg``, ``mrad``,
``km/h`` ... are understood; a unit of the wrong dimension is an error). Time is in s (``ms``,
``us``, ``ns`` accepted), on one common time base across the files (not re-zeroed), strictly
increasing. Errors are :class:`~imunoise.nav.table.NavFileError` (an
:class:`~imunoise.errors.InputError`) naming the file, the 1-based line (counting comments) and
the column: a missing column, a missing or wrong unit, a non-number, NaN/inf, a time that does
not increase, an impossible value.

``imu.csv`` (:func:`read_imu`)
    ``time [s], gyro_x, gyro_y, gyro_z [rad/s], accel_x, accel_y, accel_z [m/s^2]`` (rates:
    mean over the sample interval (t_{k−1}, t_k]), or ``time [s], dtheta_x, dtheta_y,
    dtheta_z [rad], dv_x, dv_y, dv_z [m/s]`` (increments over the interval). The body frame
    (FLU: x forward, y left, z up, as the simulator writes; or FRD) is a configuration matter
    (``body_frame`` of the nav config), not part of the file.
``gnss.csv`` (:func:`read_gnss`)
    ``time [s], lat [deg], lon [deg], h [m], sigma_e [m], sigma_n [m], sigma_u [m]``; optional
    velocity ``v_e, v_n, v_u [m/s]`` with ``sigma_ve, sigma_vn, sigma_vu [m/s]`` (all six or
    none). Antenna position (WGS84 geodetic, ellipsoidal height), its 1-σ per ENU axis (> 0),
    antenna velocity w.r.t. the Earth in the local ENU frame. Optional fix quality
    ``quality`` (also ``Q`` as RTKLIB writes it, or ``fix_quality``), unit ``[1]`` or none:
    integer codes 0 … 7 (RTKLIB ``Q``: 1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 6 PPP; 0
    unknown, 7 dead reckoning; :data:`imunoise.nav.inputs.GNSS_QUALITY`), which select the
    σ floors ``NavConfig.gnss_sigma_floor_m``. Receiver solution files (RTKLIB ``.pos``, NMEA
    0183, u-blox UBX NAV-PVT) are read by :mod:`imunoise.nav.gnss_formats` through the same
    :func:`read_gnss` (``fmt``, ``time_base``).
``wheels.csv`` (:func:`read_wheels`)
    ``time [s]`` and any non-empty subset of ``v_fl, v_fr, v_bl, v_br [m/s]`` (wheel-centre
    speeds along the rolling direction, mean over (t_{j−1}, t_j]), optional ``steer [rad]``
    (θ_S, virtual front centre wheel, positive left). An ABSENT wheel column becomes a NaN
    column of :attr:`WheelInput.speed` (K, 4) (order FL, FR, BL, BR): that wheel is not
    measured. A NaN *value* in a present column is an error (drop the column instead).
``truth.csv`` (:func:`read_truth`)
    (A KF-GINS ``.nav`` file, 11 header-less columns, is recognised by content and read by
    :func:`imunoise.nav.kfgins.read_nav`.) ``time [s]`` and the position of the IMU point:
    ``lat [deg], lon [deg], h [m]`` (also
    named ``latitude, longitude, height`` as RTKLIB writes them) or WGS84 ECEF ``x_ecef,
    y_ecef, z_ecef [m]`` (also ``x-ecef``, ``ecef_x`` ...). Optional, each group all or
    none: velocity ``v_e, v_n, v_u [m/s]`` (local ENU), attitude ``roll, pitch, yaw`` (ENU/FLU
    ``C_nb = Rz(yaw) Ry(pitch) Rx(roll)`` w.r.t. the local ENU frame, yaw counter-clockwise
    from East), ``e, n, u [m]`` (frame 0), ``speed [m/s]``, ``steer [rad]``. The simulator
    writes all of them; an RTK position file (time + position) is a truth too: velocity and
    attitude are then NaN (:attr:`TruthTable.has_velocity`, :attr:`TruthTable.has_attitude`)
    and :mod:`imunoise.nav.evaluate` reports position errors only.

Heights
    ``h`` of the GNSS and truth files is WGS84 ellipsoidal unless the reader is given
    :class:`~imunoise.geo.geoid.Heights` saying ``"msl"`` for that file: then
    ``h = H + N(lat, lon)`` with its geoid. :func:`write_trajectory` writes ellipsoidal h, or
    MSL ``H = h − N`` with ``Heights(output="msl")``, and says which in its header.
``traj.csv`` (:func:`write_trajectory`, :data:`TRAJ_COLUMNS`)
    See :func:`write_trajectory`.

In memory: :func:`imunoise.simulate.to_nav.truth_from_drive` gives the :class:`TruthTable` of a
simulated
:class:`~imunoise.simulate.drive.Drive` without a file; :func:`wheels_present` names the
measured wheels of a ``WheelInput.speed`` array.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from imunoise.errors import InputError
from imunoise.geo import attitude, earth
from imunoise.geo.geoid import Heights
from imunoise.nav.inputs import Q_DEAD_RECKONING
from imunoise.nav.table import (
    Column,
    NavFileError,
    Table,
    header_names,
    iter_table,
    read_table,
)
from imunoise.nav.trajectory_formats import PartFile

__all__ = [
    "TRAJ_COLUMNS",
    "TRAJ_ERROR_COLUMNS",
    "WHEEL_COLUMNS",
    "NavFileError",
    "TrajectoryWriter",
    "TruthTable",
    "iter_imu",
    "read_gnss",
    "read_imu",
    "read_truth",
    "read_wheels",
    "wheels_present",
    "write_trajectory",
]

_AX = ("x", "y", "z")
_RATE_COLS = (*(f"gyro_{a}" for a in _AX), *(f"accel_{a}" for a in _AX))
_INC_COLS = (*(f"dtheta_{a}" for a in _AX), *(f"dv_{a}" for a in _AX))
#: Wheel-speed column names, in the order of ``WheelInput.speed`` (FL, FR, BL, BR).
WHEEL_COLUMNS: tuple[str, ...] = ("v_fl", "v_fr", "v_bl", "v_br")

_T_NE = attitude.C_NED_ENU   # v_ned = C_NED_ENU v_enu


def _ro(*arrays: np.ndarray | None) -> None:
    for a in arrays:
        if a is not None:
            a.flags.writeable = False


# ------------------------------------------------------------------------------------ IMU

def read_imu(path: str | os.PathLike[str], *, kind: str | None = None,
             units: Mapping[str, str] | None = None) -> Any:
    """Read an IMU file (see the module docstring) into an
    :class:`~imunoise.nav.filter.ekf.ImuInput`.

    Parameters
    ----------
    path : path
        ``imu.csv`` (or ``.csv.gz``).
    kind : {"rate", "increment"}, optional
        Which columns to read; default: ``gyro_*``/``accel_*`` when present (rates), else
        ``dtheta_*``/``dv_*`` (increments).
    units : mapping, optional
        ``{column: unit}`` overriding (or supplying) the header units, e.g.
        ``{"gyro_x": "deg/s", ...}``.

    Returns
    -------
    ImuInput
        ``time`` (N,) s, ``gyro`` (N, 3) rad/s or rad, ``accel`` (N, 3) m/s² or m/s (input
        body frame), ``kind``.

    Raises
    ------
    NavFileError
        See the module docstring; also fewer than 2 samples.
    """
    from imunoise.nav.filter.ekf import ImuInput

    chans, cols, kind = _imu_columns(path, kind)
    t = read_table(path, cols, unit_overrides=units)
    if t.n_rows < 2:
        raise NavFileError(f"{t.label}: {t.n_rows} IMU sample; at least 2 are needed")
    gyro = np.column_stack([t.columns[n] for n in chans[:3]])
    accel = np.column_stack([t.columns[n] for n in chans[3:]])
    time = t.columns["time"]
    _ro(time, gyro, accel)
    return ImuInput(time, gyro, accel, kind=kind)


def _imu_columns(path: str | os.PathLike[str],
                 kind: str | None) -> tuple[tuple[str, ...], list[Column], str]:
    """The channel names, the columns to read and the kind of an IMU file."""
    if kind not in (None, "rate", "increment"):
        raise InputError(f"kind: expected 'rate', 'increment' or None, got {kind!r}")
    if kind is None:
        names = header_names(path)
        present = {n.strip().lower() for n in names}
        if "gyro_x" in present or "accel_x" in present:
            kind = "rate"
        elif "dtheta_x" in present or "dv_x" in present:
            kind = "increment"
        else:
            raise NavFileError(f"{Path(os.fspath(path)).name}: no IMU columns: expected "
                               "gyro_x..z [rad/s] and accel_x..z [m/s^2] (rates) or "
                               "dtheta_x..z [rad] and dv_x..z [m/s] (increments); columns: "
                               f"{', '.join(names)}")
    chans = _RATE_COLS if kind == "rate" else _INC_COLS
    qty = ("rate", "accel") if kind == "rate" else ("angle", "speed")
    cols = [Column("time", "time"), *(Column(n, qty[0] if i < 3 else qty[1])
                                      for i, n in enumerate(chans))]
    return chans, cols, kind


def iter_imu(path: str | os.PathLike[str], *, kind: str | None = None,
             units: Mapping[str, str] | None = None, rows: int = 16384) -> Iterator[Any]:
    """:func:`read_imu` in chunks of about ``rows`` samples (bounded memory; every chunk an
    :class:`~imunoise.nav.filter.ekf.ImuInput` of ≥ 2 samples, times increasing across
    chunks), for :func:`imunoise.nav.filter.ekf.run_stream`. Same checks and messages as
    :func:`read_imu`; the file is parsed block by block as the chunks are consumed."""
    from imunoise.nav.filter.ekf import ImuInput

    chans, cols, kind = _imu_columns(path, kind)
    held: Any = None  # one chunk of look-ahead: a 1-sample tail is merged into it
    n_all = 0
    label = Path(os.fspath(path)).name
    for t in iter_table(path, cols, unit_overrides=units, rows=max(int(rows), 2)):
        time = t.columns["time"]
        gyro = np.column_stack([t.columns[n] for n in chans[:3]])
        accel = np.column_stack([t.columns[n] for n in chans[3:]])
        n_all += time.size
        if held is not None and (time.size < 2 or held[0].size < 2):
            held = (np.concatenate([held[0], time]), np.concatenate([held[1], gyro]),
                    np.concatenate([held[2], accel]))
            continue
        if held is not None:
            yield ImuInput(held[0], held[1], held[2], kind=kind)
        held = (time, gyro, accel)
    if n_all < 2:
        raise NavFileError(f"{label}: {n_all} IMU sample; at least 2 are needed")
    if held is not None:
        yield ImuInput(held[0], held[1], held[2], kind=kind)


# ----------------------------------------------------------------------------------- GNSS

_GNSS_POS = (Column("time", "time"), Column("lat", "angle"), Column("lon", "angle"),
             Column("h", "length"), Column("sigma_e", "length"), Column("sigma_n", "length"),
             Column("sigma_u", "length"))
_GNSS_VEL = ("v_e", "v_n", "v_u", "sigma_ve", "sigma_vn", "sigma_vu")


def _positive(t: Table, names: tuple[str, ...]) -> None:
    for n in names:
        v = t.columns[n]
        bad = np.flatnonzero(~(v > 0.0))
        if bad.size:
            raise t.fail(int(bad[0]), n, f"a 1-sigma must be > 0, got {float(v[bad[0]]):g}")


def read_gnss(path: str | os.PathLike[str], *, heights: Heights | None = None,
              fmt: str = "auto", time_base: str | None = None,
              default_sigma: Sequence[float] | None = None) -> Any:
    """Read a GNSS fix file (see the module docstring) into a
    :class:`~imunoise.nav.filter.ekf.GnssInput`.

    Besides imunoise's CSV this reads receiver solution files (:mod:`imunoise.nav.gnss_formats`:
    RTKLIB ``.pos``, NMEA 0183 GGA/GST/RMC/VTG/ZDA, u-blox UBX NAV-PVT), found by content or
    named by ``fmt``; their skipped records are issued as
    :class:`~imunoise.nav.gnss_formats.GnssFormatWarning`.

    Parameters
    ----------
    path : path
        ``gnss.csv`` (or ``.csv.gz``), or a receiver file (optionally gzip-compressed).
    heights : Heights, optional
        ``heights.gnss == "msl"``: the file's ``h`` is above mean sea level; it is converted to
        ellipsoidal, ``h = H + N(lat, lon)`` with ``heights.geoid`` (RTKLIB: for ``geodetic``
        heights or a file without a height legend; NMEA: for GGA fixes without a geoid
        separation; UBX: not used, NAV-PVT carries the ellipsoidal height).
    fmt : {"auto", "csv", "rtklib", "nmea", "ubx"}
        ``"auto"`` (default): :func:`~imunoise.nav.gnss_formats.detect_format` (UBX sync bytes,
        a leading ``%`` RTKLIB header, ``$G...`` NMEA sentences, else the CSV).
    time_base : {"gps_sow", "gps"}, optional
        Receiver files only (default ``"gps_sow"``, GPS seconds of week continued across week
        rollovers; ``"gps"``: seconds since 1980-01-06): the time base of the IMU file. The CSV
        is already on that base; giving ``time_base`` for it is an error.
    default_sigma : (horizontal, vertical), m, optional
        NMEA only: the 1σ of fixes without a GST sentence.

    Returns
    -------
    GnssInput
        ``time`` (M,) s, ``lla`` (M, 3) [lat rad, lon rad, h m], ``sigma_enu`` (M, 3) m,
        ``v_enu`` (M, 3) m/s or None, ``sigma_v`` (M, 3) m/s or None, ``quality`` (M,) int
        or None (the ``quality`` / ``Q`` / ``fix_quality`` column).

    Raises
    ------
    NavFileError
        See the module docstring; also |lat| > 90°, a 1-σ ≤ 0, an incomplete velocity
        group (some of ``v_e, v_n, v_u, sigma_ve, sigma_vn, sigma_vu`` but not all), and a
        quality that is not an integer in 0 … 7; for receiver files see
        :mod:`imunoise.nav.gnss_formats`.
    InputError
        An unknown ``fmt`` or ``time_base``; ``time_base`` or ``default_sigma`` given for a
        format that does not use them.
    """
    from imunoise.nav import gnss_formats as gf
    from imunoise.nav.filter.ekf import GnssInput

    if fmt not in gf.FORMATS:
        raise InputError(f"fmt: expected one of {', '.join(map(repr, gf.FORMATS))}, got {fmt!r}")
    if time_base is not None and time_base not in gf.TIME_BASES:
        raise InputError(f"time_base: expected one of {', '.join(map(repr, gf.TIME_BASES))}, "
                         f"got {time_base!r}")
    kind = gf.detect_format(path) if fmt == "auto" else fmt
    if kind != "csv":
        if default_sigma is not None and kind != "nmea":
            raise InputError(f"default_sigma: only NMEA files use it (fixes without GST); "
                             f"{Path(os.fspath(path)).name} is a {kind} file")
        return gf.read_receiver_file(path, kind, time_base=time_base or "gps_sow",
                                     heights=heights, default_sigma=default_sigma).gnss
    if time_base is not None:
        raise InputError(f"time_base: {Path(os.fspath(path)).name} is an imunoise CSV, whose "
                         "times are already on the IMU file's time base; time_base applies to "
                         "RTKLIB, NMEA and UBX files")
    if default_sigma is not None:
        raise InputError(f"default_sigma: only NMEA files use it (fixes without GST); "
                         f"{Path(os.fspath(path)).name} is an imunoise CSV")
    cols = [*_GNSS_POS, *(Column(n, "speed", required=False) for n in _GNSS_VEL),
            Column("quality", "count", required=False, aliases=("q", "fix_quality"))]
    t = read_table(path, cols)
    have = [n for n in _GNSS_VEL if n in t.columns]
    if have and len(have) != len(_GNSS_VEL):
        missing = [n for n in _GNSS_VEL if n not in t.columns]
        raise NavFileError(f"{t.label}: incomplete velocity columns: has {', '.join(have)} but "
                           f"not {', '.join(missing)} (give all six or none)")
    lat = t.columns["lat"]
    bad = np.flatnonzero(np.abs(lat) > 0.5 * math.pi)
    if bad.size:
        raise t.fail(int(bad[0]), "lat", f"latitude {math.degrees(lat[bad[0]]):g}° is outside "
                     "[-90°, 90°]")
    sig = ("sigma_e", "sigma_n", "sigma_u")
    _positive(t, sig + (("sigma_ve", "sigma_vn", "sigma_vu") if have else ()))
    lla = np.column_stack([lat, t.columns["lon"], t.columns["h"]])
    msl = _height_datum(heights, "gnss")
    if msl is not None:
        lla = _msl_to_ellipsoidal(t, lla, msl)
    sigma = np.column_stack([t.columns[n] for n in sig])
    v = sv = None
    if have:
        v = np.column_stack([t.columns[n] for n in _GNSS_VEL[:3]])
        sv = np.column_stack([t.columns[n] for n in _GNSS_VEL[3:]])
    quality = None
    if "quality" in t.columns:
        qv = t.columns["quality"]
        bad = np.flatnonzero((qv != np.round(qv)) | (qv < 0) | (qv > Q_DEAD_RECKONING))
        if bad.size:
            raise t.fail(int(bad[0]), "quality", f"fix quality {float(qv[bad[0]]):g} is not an "
                         f"integer in 0 … {Q_DEAD_RECKONING} (RTKLIB Q: 1 fix, 2 float, 3 SBAS, "
                         "4 DGPS, 5 single, 6 PPP; 0 unknown, 7 dead reckoning)")
        quality = qv.astype(np.int64)
    time = t.columns["time"]
    _ro(time, lla, sigma, v, sv, quality)
    return GnssInput(time, lla, sigma, v, sv, quality)


# --------------------------------------------------------------------------------- wheels

def read_wheels(path: str | os.PathLike[str]) -> Any:
    """Read a wheel-speed file (module docstring) into a
    :class:`~imunoise.nav.filter.ekf.WheelInput`.

    Returns
    -------
    WheelInput
        ``time`` (K,) s, ``speed`` (K, 4) m/s in the order FL, FR, BL, BR (NaN columns for
        wheels absent from the file), ``steer`` (K,) rad or None.

    Raises
    ------
    NavFileError
        See the module docstring; also a file with none of the four wheel columns.
    """
    from imunoise.nav.filter.ekf import WheelInput

    cols = [Column("time", "time"), *(Column(n, "speed", required=False) for n in WHEEL_COLUMNS),
            Column("steer", "angle", required=False)]
    t = read_table(path, cols)
    if not any(n in t.columns for n in WHEEL_COLUMNS):
        raise NavFileError(f"{t.label}: no wheel-speed column: expected some of "
                           f"{', '.join(f'{n} [m/s]' for n in WHEEL_COLUMNS)}; columns: "
                           f"{', '.join(t.present)}")
    speed = np.full((t.n_rows, 4), np.nan)
    for i, n in enumerate(WHEEL_COLUMNS):
        if n in t.columns:
            speed[:, i] = t.columns[n]
    steer = t.columns.get("steer")
    time = t.columns["time"]
    _ro(time, speed, steer)
    return WheelInput(time, speed, steer)


def wheels_present(speed: np.ndarray) -> tuple[str, ...]:
    """Names (FL, FR, BL, BR) of the measured wheels: the non-NaN columns of ``speed`` (K, 4)."""
    s = np.asarray(speed, dtype=np.float64)
    return tuple(w for w, c in zip(("FL", "FR", "BL", "BR"), s.T, strict=True)
                 if c.size and not np.all(np.isnan(c)))


# ---------------------------------------------------------------------------------- truth

@dataclass(frozen=True)
class TruthTable:
    """Trajectory truth read from ``truth.csv`` (SI, read-only arrays, N rows).

    Attributes
    ----------
    time : ndarray, (N,)
        s.
    lla : ndarray, (N, 3)
        IMU point P: [lat rad, lon rad, h m] (WGS84).
    v_enu : ndarray, (N, 3)
        Velocity of P w.r.t. the Earth in the local ENU frame, m/s; all NaN when the file has
        no velocity (:attr:`has_velocity`).
    rpy_enu : ndarray, (N, 3)
        Roll, pitch, yaw of the FLU body w.r.t. local ENU (``Rz Ry Rx``), rad, as in the file;
        all NaN when the file has no attitude (:attr:`has_attitude`).
    v_ned : ndarray, (N, 3)
        The same velocity in NED, m/s.
    rpy_ned : ndarray, (N, 3)
        Roll, pitch, yaw of the FRD body w.r.t. local NED (``Rz Ry Rx``), rad (the filter's
        output convention; :func:`imunoise.geo.attitude.rpy_enu_flu_to_ned_frd`).
    p_enu : ndarray (N, 3) or None
        Position of P in frame 0 (ENU at the scenario origin), m, when in the file.
    origin_lla : ndarray (3,) or None
        Frame 0 origin [lat rad, lon rad, h m], recovered from row 0 (``lla`` and ``p_enu``).
    speed, steer : ndarray (N,) or None
        v_S (m/s) and θ_S (rad) of the virtual front centre wheel.
    source : str
        File name.
    """

    time: np.ndarray
    lla: np.ndarray
    v_enu: np.ndarray
    rpy_enu: np.ndarray
    v_ned: np.ndarray
    rpy_ned: np.ndarray
    p_enu: np.ndarray | None = None
    origin_lla: np.ndarray | None = None
    speed: np.ndarray | None = None
    steer: np.ndarray | None = None
    source: str = "<truth>"

    def __post_init__(self) -> None:
        _ro(self.time, self.lla, self.v_enu, self.rpy_enu, self.v_ned, self.rpy_ned, self.p_enu,
            self.origin_lla, self.speed, self.steer)

    @property
    def n_rows(self) -> int:
        """Number of rows N."""
        return int(self.time.size)

    @property
    def has_velocity(self) -> bool:
        """True when the truth carries velocity (``v_enu``/``v_ned`` are not NaN)."""
        return bool(np.all(np.isfinite(self.v_ned)))

    @property
    def has_attitude(self) -> bool:
        """True when the truth carries attitude (``rpy_enu``/``rpy_ned`` are not NaN)."""
        return bool(np.all(np.isfinite(self.rpy_ned)))

    @property
    def present(self) -> tuple[str, ...]:
        """Which of "position", "velocity", "attitude" the truth carries."""
        return ("position", *(("velocity",) if self.has_velocity else ()),
                *(("attitude",) if self.has_attitude else ()))

    def to_dict(self) -> dict[str, Any]:
        """Metadata (no samples), JSON-ready."""
        return {"source": self.source, "n_rows": self.n_rows, "present": list(self.present),
                "t0_s": float(self.time[0]), "t1_s": float(self.time[-1]),
                "origin_lla": None if self.origin_lla is None else [
                    math.degrees(self.origin_lla[0]), math.degrees(self.origin_lla[1]),
                    float(self.origin_lla[2])]}

    def at(self, time: Any) -> TruthTable:
        """The truth at the epochs ``time`` (s): exact rows where they match, else linear.

        Angles are interpolated on the unwrapped series; the result's attitudes are wrapped
        again. Epochs outside [time[0], time[-1]] (by more than 1 µs) raise InputError.
        """
        t = np.asarray(time, dtype=np.float64).reshape(-1)
        if t.size == 0:
            raise InputError("time: no epochs")
        tol = 1e-6
        if t[0] < self.time[0] - tol or t[-1] > self.time[-1] + tol:
            raise InputError(f"time: epochs {t[0]:.6g}..{t[-1]:.6g} s reach outside the truth "
                             f"({self.source}: {self.time[0]:.6g}..{self.time[-1]:.6g} s)")
        idx = np.clip(np.searchsorted(self.time, t), 0, self.time.size - 1)
        idx_lo = np.clip(idx - 1, 0, None)
        near = np.where(np.abs(self.time[idx_lo] - t) < np.abs(self.time[idx] - t), idx_lo, idx)
        if np.all(np.abs(self.time[near] - t) <= 1e-9 * max(1.0, abs(float(t[-1])))):
            def pick(a: np.ndarray | None) -> np.ndarray | None:
                return None if a is None else a[near].copy()
            rpy_enu = self.rpy_enu[near].copy()
            rpy_ned = self.rpy_ned[near].copy()
        else:
            def pick(a: np.ndarray | None) -> np.ndarray | None:
                if a is None:
                    return None
                if a.ndim == 1:
                    return np.asarray(np.interp(t, self.time, a))
                return np.column_stack([np.interp(t, self.time, a[:, j])
                                        for j in range(a.shape[1])])

            def ang(a: np.ndarray) -> np.ndarray:
                u = np.unwrap(a, axis=0)
                out = np.column_stack([np.interp(t, self.time, u[:, j]) for j in range(3)])
                out[:, [0, 2]] = np.angle(np.exp(1j * out[:, [0, 2]]))
                return out

            rpy_enu, rpy_ned = ang(self.rpy_enu), ang(self.rpy_ned)
        lla = pick(self.lla)
        assert lla is not None
        v_enu = pick(self.v_enu)
        v_ned = pick(self.v_ned)
        assert v_enu is not None and v_ned is not None
        return TruthTable(t.copy(), lla, v_enu, rpy_enu, v_ned, rpy_ned, pick(self.p_enu),
                          self.origin_lla, pick(self.speed), pick(self.steer), self.source)


def _origin(lla0: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """Frame-0 origin from one row: ``r_0 = r_P − C_e0(lat_0, lon_0) p_enu`` (fixed point)."""
    r_p = earth.lla_to_ecef(lla0[0], lla0[1], lla0[2])
    o = np.array(lla0, dtype=np.float64)
    for _ in range(4):                   # converges to rounding in 2-3 steps (|p| ≪ R)
        c = earth.rot_enu_to_ecef(o[0], o[1])
        o = earth.ecef_to_lla(r_p - c @ p0)
    return np.asarray(o, dtype=np.float64)


_ECEF_ALIASES = {a: (f"{a}-ecef", f"ecef_{a}", f"ecef-{a}") for a in _AX}


def _height_datum(heights: Heights | None, which: str) -> Heights | None:
    if heights is None:
        return None
    if not isinstance(heights, Heights):
        raise InputError(f"heights: expected a Heights or None, got {type(heights).__name__}")
    return heights if getattr(heights, which) == "msl" else None


def _msl_to_ellipsoidal(t: Table, lla: np.ndarray, heights: Heights) -> np.ndarray:
    assert heights.geoid is not None      # Heights refuses "msl" without a geoid
    try:
        lla[:, 2] = heights.geoid.to_ellipsoidal(lla[:, 0], lla[:, 1], lla[:, 2])
    except InputError as exc:
        raise NavFileError(f"{t.label}: MSL heights: {exc}") from None
    return lla


def _groups(t: Table, *groups: tuple[str, ...]) -> None:
    for g in groups:
        have = [n for n in g if n in t.columns]
        if have and len(have) != len(g):
            missing = [n for n in g if n not in t.columns]
            raise NavFileError(f"{t.label}: incomplete columns: has {', '.join(have)} but not "
                               f"{', '.join(missing)} (give all {len(g)} or none)")


def read_truth(path: str | os.PathLike[str], *, heights: Heights | None = None) -> TruthTable:
    """Read a truth file (see the module docstring) into a :class:`TruthTable`.

    Parameters
    ----------
    path : path
        ``truth.csv`` of the simulator, or any file with time and position (lat/lon/h or ECEF)
        and optionally velocity and attitude.
    heights : Heights, optional
        ``heights.truth == "msl"``: the file's ``h`` is above mean sea level and is converted
        to ellipsoidal with ``heights.geoid`` (ECEF positions need no conversion; MSL with
        ECEF columns is an error).

    Returns
    -------
    TruthTable
        Velocity/attitude NaN when absent (:attr:`TruthTable.present`).

    Raises
    ------
    NavFileError
        See the module docstring; also no position columns, an incomplete group (e.g.
        ``v_e`` without ``v_u``), |lat| > 90°.
    """
    msl = _height_datum(heights, "truth")
    from imunoise.nav import kfgins

    if kfgins.is_nav_file(path):     # hook: a KF-GINS .nav (11 header-less columns)
        tt = kfgins.read_nav(path)
        if msl is not None:
            assert msl.geoid is not None
            lla = np.array(tt.lla)
            try:
                lla[:, 2] = msl.geoid.to_ellipsoidal(lla[:, 0], lla[:, 1], lla[:, 2])
            except InputError as exc:
                raise NavFileError(f"{tt.source}: MSL heights: {exc}") from None
            tt = TruthTable(tt.time, lla, tt.v_enu, tt.rpy_enu, tt.v_ned, tt.rpy_ned,
                            source=tt.source)
        return tt
    names = {n.strip().lower().replace(" ", "_").replace("-", "_")
             for n in header_names(path)}
    geodetic = bool(names & {"lat", "latitude"})
    ecef = not geodetic and bool(names & {"x_ecef", "ecef_x"})
    pos = ([Column("x", "length", aliases=_ECEF_ALIASES["x"]),
            Column("y", "length", aliases=_ECEF_ALIASES["y"]),
            Column("z", "length", aliases=_ECEF_ALIASES["z"])] if ecef else
           [Column("lat", "angle", aliases=("latitude",)),
            Column("lon", "angle", aliases=("longitude",)),
            Column("h", "length", aliases=("height",))])
    opt = [Column(n, "speed", False) for n in ("v_e", "v_n", "v_u")] + \
          [Column(n, "angle", False) for n in ("roll", "pitch", "yaw")] + \
          [Column("e", "length", False), Column("n", "length", False),
           Column("u", "length", False), Column("speed", "speed", False),
           Column("steer", "angle", False)]
    t = read_table(path, [Column("time", "time"), *pos, *opt])
    _groups(t, ("v_e", "v_n", "v_u"), ("roll", "pitch", "yaw"), ("e", "n", "u"))
    c = t.columns
    if ecef:
        if msl is not None:
            raise NavFileError(f"{t.label}: heights.truth = 'msl' but the file gives ECEF "
                               "positions (x_ecef, y_ecef, z_ecef), which are geometric")
        lla = np.asarray(earth.ecef_to_lla(np.column_stack([c["x"], c["y"], c["z"]])),
                         dtype=np.float64)
    else:
        lla = np.column_stack([c["lat"], c["lon"], c["h"]])
        bad = np.flatnonzero(np.abs(lla[:, 0]) > 0.5 * math.pi)
        if bad.size:
            raise t.fail(int(bad[0]), "lat", "latitude outside [-90°, 90°]")
        if msl is not None:
            lla = _msl_to_ellipsoidal(t, lla, msl)
    n = t.n_rows
    nan3 = np.full((n, 3), np.nan)
    if "v_e" in c:
        v_enu = np.column_stack([c["v_e"], c["v_n"], c["v_u"]])
        v_ned = v_enu @ _T_NE.T
    else:
        v_enu, v_ned = nan3, nan3.copy()
    if "roll" in c:
        rpy_enu = np.column_stack([c["roll"], c["pitch"], c["yaw"]])
        rpy_ned = attitude.rpy_enu_flu_to_ned_frd(rpy_enu)
    else:
        rpy_enu, rpy_ned = nan3.copy(), nan3.copy()
    p_enu = origin = None
    if "e" in c:
        p_enu = np.column_stack([c["e"], c["n"], c["u"]])
        origin = _origin(lla[0], p_enu[0])
    return TruthTable(c["time"], lla, v_enu, rpy_enu, v_ned, rpy_ned, p_enu, origin,
                      c.get("speed"), c.get("steer"), t.label)


# ---------------------------------------------------------------------------- trajectory

#: traj.csv columns always written (see :func:`write_trajectory`).
TRAJ_COLUMNS: tuple[str, ...] = (
    "time [s]", "lat [deg]", "lon [deg]", "h [m]", "e [m]", "n [m]", "u [m]",
    "v_n [m/s]", "v_e [m/s]", "v_d [m/s]", "roll [deg]", "pitch [deg]", "yaw [deg]",
    "sigma_n [m]", "sigma_e [m]", "sigma_d [m]", "sigma_vn [m/s]", "sigma_ve [m/s]",
    "sigma_vd [m/s]", "sigma_roll [deg]", "sigma_pitch [deg]", "sigma_yaw [deg]",
    "ba_x [m/s^2]", "ba_y [m/s^2]", "ba_z [m/s^2]", "bg_x [rad/s]", "bg_y [rad/s]",
    "bg_z [rad/s]", "heading_valid [1]", "static [1]", "valid [1]")
#: Columns added with a truth (estimate − truth; NEES dimensionless).
TRAJ_ERROR_COLUMNS: tuple[str, ...] = (
    "err_n [m]", "err_e [m]", "err_d [m]", "err_vn [m/s]", "err_ve [m/s]", "err_vd [m/s]",
    "err_roll [deg]", "err_pitch [deg]", "err_yaw [deg]", "nees_pos [1]", "nees_vel [1]",
    "nees_att [1]")
_DIGITS = 12
_ANGLE_DIGITS = 14
_SIGMA_DIGITS = 6


def _rpy_sigma(rpy: np.ndarray, P_att: np.ndarray) -> np.ndarray:
    """1σ of roll, pitch, yaw (N, 3) rad from the δψ covariance (N, 3, 3).

    ``Ĉ = (I + [δψ×])C`` perturbs the Euler angles by ``δΘ = nG(Θ)⁻¹ δψ`` (eqs. 5-6 of the
    notes: the n-frame rate relation), so ``P_Θ = G⁻¹ P_att G⁻ᵀ``; NaN at |pitch| = 90°.
    """
    cp = np.cos(rpy[:, 1])
    ok = np.abs(cp) > 1e-9
    out = np.full(rpy.shape, np.nan)
    if np.any(ok):
        g_inv = attitude.euler_rate_matrix_n_inv(rpy[ok])
        p = g_inv @ P_att[ok] @ np.swapaxes(g_inv, -1, -2)
        out[ok] = np.sqrt(np.maximum(np.diagonal(p, axis1=-2, axis2=-1), 0.0))
    return out


def write_trajectory(path: str | os.PathLike[str], result: Any, truth: TruthTable | None = None,
                     *, origin_lla: Any = None, comments: tuple[str, ...] = (),
                     errors: Any = None, heights: Heights | None = None) -> Path:
    """Write a filter result as ``traj.csv``.

    Columns (:data:`TRAJ_COLUMNS`, in this order): ``time [s]``, written at full precision (the
    shortest decimal that reads back to the same float64, Python ``repr``: up to 17
    significant digits, so GPS seconds of week at 200 Hz stay distinct and exact); the IMU
    point ``lat [deg], lon [deg], h [m]`` (WGS84, 14 significant digits for lat/lon, 6 for
    the ``sigma_*`` columns, 12 otherwise; ``h`` ellipsoidal, or above mean sea level
    ``H = h − N`` with ``heights.output == "msl"``, as the header states); ``e, n, u
    [m]``, its position in the ENU tangent frame at the origin (``origin_lla``, else the
    truth's frame-0 origin when ``truth`` has one — so that e/n/u compare with truth.csv's —
    else the first output position); ``v_n, v_e, v_d [m/s]`` (NED, w.r.t. the Earth);
    ``roll, pitch, yaw [deg]`` (FRD body w.r.t. NED, ``C_nb = Rz(yaw) Ry(pitch) Rx(roll)``,
    yaw clockwise from North); ``sigma_n, sigma_e, sigma_d [m]``, ``sigma_vn, sigma_ve,
    sigma_vd [m/s]`` (1σ of the NED position and velocity errors); ``sigma_roll,
    sigma_pitch, sigma_yaw [deg]`` (1σ of the Euler angles, ``G⁻¹ P_att G⁻ᵀ``, see
    :func:`_rpy_sigma`); ``ba_x, ba_y, ba_z [m/s^2]`` and ``bg_x, bg_y, bg_z [rad/s]``, the
    estimated total accelerometer and gyro biases in the INPUT body frame (subtracted from the
    raw samples); ``heading_valid [1]``, ``static [1]`` and ``valid [1]`` (0/1 flags;
    ``valid``: the solution is consistent with its covariance at that epoch,
    :attr:`NavResult.valid`). Then, with ``ins21``:
    ``sa_x, sa_y, sa_z, sg_x, sg_y, sg_z [1]`` (scale-factor errors); with tyre-radius scale
    states: one ``eps_* [1]`` column per state (``NavResult.wheel_scale_states``). With a
    truth, :data:`TRAJ_ERROR_COLUMNS` follow: ``err_n, err_e, err_d [m]``, ``err_vn, err_ve,
    err_vd [m/s]``, ``err_roll, err_pitch, err_yaw [deg]`` (estimate − truth at the output
    epochs, :func:`imunoise.nav.evaluate.compare`) and ``nees_pos, nees_vel, nees_att [1]``
    (written as ``nan`` where undefined, e.g. before the heading is initialised, or where the
    truth has no velocity / attitude).

    ``#`` comment lines first (frames, origin, ``comments``), then the header, then the rows.
    The file is written to ``path + ".part"`` and renamed, so a failed run leaves no half file.
    ``errors``: the :func:`imunoise.nav.evaluate.compare` of ``result`` and ``truth`` when the
    caller has it already (it is computed otherwise).

    Returns
    -------
    Path
        The written file.
    """
    w = TrajectoryWriter(path, truth, origin_lla=origin_lla, comments=comments,
                         heights=heights)
    try:
        w.write(result, errors)
    except BaseException:
        w.abort()
        raise
    return w.close()


class TrajectoryWriter(PartFile):
    """``traj.csv`` written chunk by chunk (:func:`write_trajectory`'s format and checks):
    :meth:`write` each :class:`~imunoise.nav.filter.ekf.NavResult` chunk in time order (the
    header follows from the first one), then :meth:`close` (renames ``path + ".part"`` to
    ``path``) or :meth:`abort` (removes it). Memory: one chunk at a time."""

    description = "the trajectory"

    def __init__(self, path: str | os.PathLike[str], truth: TruthTable | None = None, *,
                 origin_lla: Any = None, comments: tuple[str, ...] = (),
                 heights: Heights | None = None) -> None:
        if truth is not None and not isinstance(truth, TruthTable):
            raise InputError(f"truth: expected a TruthTable or None, got "
                             f"{type(truth).__name__}")
        self.origin: np.ndarray | None = None
        self.what = ""
        if origin_lla is not None:
            o = np.asarray(origin_lla, dtype=np.float64)
            if o.shape != (3,) or not np.all(np.isfinite(o)) or abs(o[0]) > 0.5 * math.pi:
                raise InputError(f"origin_lla: expected [lat rad, lon rad, h m], got "
                                 f"{origin_lla!r}")
            self.origin, self.what = o, "given origin"
        elif truth is not None and truth.origin_lla is not None:
            self.origin = np.asarray(truth.origin_lla)
            self.what = f"frame-0 origin of {truth.source}"
        self.truth = truth
        self.comments = comments
        self.msl = _height_datum(heights, "output")
        PartFile.__init__(self, path)
        self._cols: list[str] | None = None

    def _open(self, result: Any) -> None:
        if self.origin is None:
            self.origin, self.what = np.asarray(result.lla[0]), "first output position"
        o = self.origin
        height_text = "ellipsoidal h (m)"
        if self.msl is not None:
            assert self.msl.geoid is not None
            height_text = (f"h = height above mean sea level H = h_ellipsoidal - N (m), geoid "
                           f"{self.msl.geoid.source}")
        cols = list(TRAJ_COLUMNS)
        if result.s_a is not None and result.s_g is not None:
            cols += [f"s{s}_{a} [1]" for s in "ag" for a in _AX]
        if result.wheel_scale is not None:
            cols += [f"{n} [1]" for n in result.wheel_scale_states]
        if self.truth is not None:
            cols += list(TRAJ_ERROR_COLUMNS)
        self._cols = cols
        self._digits = [_ANGLE_DIGITS if c in ("lat [deg]", "lon [deg]") else
                        _SIGMA_DIGITS if c.startswith("sigma_") else _DIGITS
                        for c in cols]
        head = ["imunoise navigate trajectory of the IMU point",
                "time (s): full float64 precision (shortest round-trip decimal)",
                f"position WGS84 lat/lon (deg), {height_text}; e/n/u (m) in the ENU tangent "
                f"frame at the {self.what} [{math.degrees(o[0]):.10f} deg, "
                f"{math.degrees(o[1]):.10f} deg, {o[2]:.4f} m]",
                "velocity NED (m/s); attitude FRD body w.r.t. NED, C_nb = Rz(yaw) Ry(pitch) "
                "Rx(roll), yaw clockwise from North (deg)",
                f"biases: estimated totals in the input body frame ({result.body_frame}); "
                f"layout {result.layout}; nan: undefined (e.g. NEES before the heading is "
                f"known)",
                *self.comments]
        try:
            self._fh = open(self.tmp, "wb")  # closed in close() / abort()
            self._fh.write("".join(f"# {c}\n" for c in head).encode("utf-8"))
            self._fh.write((",".join(cols) + "\n").encode("utf-8"))
        except OSError as exc:
            self.abort()
            raise InputError(f"{self.path}: cannot write the trajectory ({exc})") from None

    def write(self, result: Any, errors: Any = None) -> None:
        """Append the rows of ``result`` (a NavResult chunk); ``errors``: its
        :func:`imunoise.nav.evaluate.compare` with the truth (computed when not given)."""
        from imunoise.nav import evaluate
        from imunoise.nav.filter.ekf import NavResult

        if not isinstance(result, NavResult):
            raise InputError(f"result: expected a NavResult, got {type(result).__name__}")
        if result.time.size == 0:
            return
        if self._fh is None:
            self._open(result)
        assert self.origin is not None and self._cols is not None
        o = self.origin
        lla = np.asarray(result.lla)
        enu = earth.lla_to_enu(lla[:, 0], lla[:, 1], lla[:, 2], o[0], o[1], o[2])
        rpy = np.asarray(result.rpy)
        h_out = lla[:, 2:3]
        if self.msl is not None:
            assert self.msl.geoid is not None
            h_out = self.msl.geoid.to_msl(lla[:, 0], lla[:, 1], lla[:, 2])[:, None]
        parts: list[np.ndarray] = [
            np.asarray(result.time)[:, None], np.degrees(lla[:, :2]), h_out, enu,
            np.asarray(result.v_ned), np.degrees(rpy), np.asarray(result.sigma_pos),
            np.asarray(result.sigma_vel),
            np.degrees(_rpy_sigma(rpy, np.asarray(result.P_att))),
            np.asarray(result.b_a), np.asarray(result.b_g),
            np.asarray(result.heading_valid, dtype=np.float64)[:, None],
            np.asarray(result.static, dtype=np.float64)[:, None],
            np.asarray(result.valid if result.valid is not None else result.heading_valid,
                       dtype=np.float64)[:, None]]
        if result.s_a is not None and result.s_g is not None:
            parts += [np.asarray(result.s_a), np.asarray(result.s_g)]
        if result.wheel_scale is not None:
            parts.append(np.asarray(result.wheel_scale))
        if self.truth is not None:
            err = errors if errors is not None else evaluate.compare(result, self.truth)
            if (not isinstance(err, evaluate.TrajectoryErrors)
                    or err.time.shape != result.time.shape):
                raise InputError("errors: expected the TrajectoryErrors of this result")
            parts += [err.err_ned, err.err_v_ned, np.degrees(err.err_rpy),
                      err.nees_pos[:, None], err.nees_vel[:, None], err.nees_att[:, None]]
        data = np.ascontiguousarray(np.column_stack(parts), dtype=np.float64)
        if data.shape[1] != len(self._cols):
            raise InputError(f"result: {data.shape[1]} columns, the file has "
                             f"{len(self._cols)} (chunks of different runs?)")
        digits = self._digits
        try:
            # runs of rows with / without NaN (NEES before the heading is known): the fast
            # compiled formatter for finite rows, Python formatting for the others
            bad = ~np.all(np.isfinite(data), axis=1)
            cuts = [0, *(np.flatnonzero(np.diff(bad.astype(np.int8))) + 1).tolist(),
                    data.shape[0]]
            for a, b in itertools.pairwise(cuts):
                for i in range(a, b, 65536):
                    block = data[i:min(b, i + 65536)]
                    self._fh.write(_format_rows(block, digits, bool(bad[a])))
        except OSError as exc:
            self.abort()
            raise InputError(f"{self.path}: cannot write the trajectory ({exc})") from None

    def close(self) -> Path:
        """Finish the file (rename it into place); returns its path."""
        if self._fh is None:
            raise InputError(f"{self.path}: no output epoch was written")
        return self._into_place()


def _format_rows(block: np.ndarray, digits: list[int], has_nan: bool) -> bytes:
    """CSV rows of a block: column 0 (time) as ``repr`` (round-trips exactly), the others
    through the compiled ``%.{d}g`` formatter (or :func:`_format_with_nan`)."""
    from imunoise.recording import writer as _csv

    rest = block[:, 1:]
    if has_nan:
        body = _format_with_nan(rest, digits[1:])
        lines = body.decode("ascii").split("\n")
        out = "\n".join(f"{t!r},{r}" for t, r in zip(block[:, 0].tolist(), lines,
                                                       strict=False))
        return (out + "\n").encode("ascii")
    d = np.asarray(digits[1:], dtype=np.int64)
    body_u8 = _csv.format_rows(np.ascontiguousarray(rest, dtype=np.float64), d)
    times = ("\n".join(map(repr, block[:, 0].tolist())) + "\n").encode("ascii")
    return _csv.join_lines(np.frombuffer(times, dtype=np.uint8), body_u8).tobytes()


def _format_with_nan(block: np.ndarray, digits: list[int]) -> bytes:
    """CSV rows of a block holding NaN: finite values as ``%.{d}g``, NaN as ``nan``."""
    fmt = [f"%.{d}g" for d in digits]
    lines = [",".join("nan" if not math.isfinite(x) else f % x for f, x in zip(fmt, row,
                                                                           strict=True))
             for row in block.tolist()]
    return ("\n".join(lines) + "\n").encode("ascii")
