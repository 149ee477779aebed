"""Trajectory writers besides ``traj.csv``: KF-GINS ``.nav``, RTKLIB ``.pos``, GeoJSON, KML.

An edge module (it writes files). Every writer streams like
:class:`imunoise.nav.io.TrajectoryWriter`: :meth:`~_Writer.write` each
:class:`~imunoise.nav.filter.ekf.NavResult` chunk in time order, then :meth:`~_Writer.close`
(renames ``path + ".part"`` to ``path``) or :meth:`~_Writer.abort` (removes it); memory: one
chunk. Positions are those of the IMU point (the filter's output), WGS84, ellipsoidal height.

KF-GINS ``.nav`` (:class:`NavWriter`; KF-GINS ``src/kf_gins.cpp`` ``writeNavResult``)
    11 values a line, each printed ``"%-15.9lf "`` (left-aligned, 9 decimals, one blank after):
    ``week time lat[deg] lon[deg] h[m] vn ve vd [m/s] roll pitch yaw [deg]`` (NED velocity,
    ZYX Euler angles of the FRD body w.r.t. NED; KF-GINS writes week 0). ``week``: 0, or
    the GPS week of time 0 when known; the time is then the seconds of that week (times of
    ≥ 604800 s continue into the next week: week + 1, time − 604800). Read back by
    :func:`imunoise.nav.kfgins.read_nav`. Rounding: 5e-10° (≤ 5.6e-5 m) in lat/lon, 5e-10 m/s,
    5e-10°.
RTKLIB ``.pos`` (:class:`PosWriter`; the form :func:`imunoise.nav.gnss_formats.read_rtklib_pos`
reads)
    ``%`` header lines (program, the legend ``(lat/lon/height=WGS84/ellipsoidal,Q=...)``, the
    column line ``%  GPST  latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)
    sdu(m)  sdne(m)  sdeu(m)  sdun(m) age(s)  ratio    vn(m/s)    ve(m/s)    vu(m/s)
    sdvn     sdve     sdvu    sdvne    sdveu    sdvun``), then ``week tow`` (GPST; week 0
    when unknown) and the llh solution: lat/lon ``%14.9f`` deg, h ``%10.4f`` m, Q, ns 0,
    the 1σ ``%8.4f`` m (sdn, sde, sdu from the filter's NED position covariance; the
    off-diagonal terms ``sdne, sdeu, sdun`` are RTKLIB's signed square roots
    ``sign(c)·√|c|`` of the N-E, E-U, U-N covariances, U = −D), age 0, ratio 0, the ENU-order
    velocity ``vn ve vu`` (``%10.5f`` m/s) and its 1σ / signed roots (``%9.5f``). ``tow`` is
    written with 6 decimals (1 µs). Q: 7 (RTKLIB ``SOLQ_DR``, dead reckoning: an INS solution,
    which imunoise's filter never takes as a GNSS fix) where the epoch is valid
    (``NavResult.valid``), 0 (none) elsewhere.
GeoJSON (:class:`GeoJsonWriter`; RFC 7946)
    One ``Feature`` whose ``geometry`` is a ``LineString`` of ``[lon, lat, h]`` positions
    (degrees, 9 decimals ≈ 0.1 mm; h = height above the WGS84 ellipsoid, m, 4 decimals: RFC
    7946 §4), WGS84 (RFC 7946 has no CRS member: WGS84 is implied), every ``every``-th output
    epoch plus the last; ``properties``: source, t0/t1 (s), number of positions. At least two
    positions are needed (RFC 7946 §3.1.4).
KML 2.2 (:class:`KmlWriter`; OGC 07-147r2)
    A ``Placemark`` with a ``LineString`` of ``lon,lat`` tuples (decimated as GeoJSON).
    ``altitudeMode`` is ``clampToGround`` and no height is written: KML's ``absolute`` heights
    are above mean sea level, which the filter's ellipsoidal h is not.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from imunoise.errors import InputError

__all__ = ["FORMATS", "GeoJsonWriter", "KmlWriter", "NavWriter", "PosWriter", "open_writer"]

_WEEK = 604800.0
#: RTKLIB quality written for a valid INS epoch (SOLQ_DR) and an invalid one (SOLQ_NONE).
Q_VALID, Q_INVALID = 7, 0
#: Output format → writer class (``imunoise navigate --nav-out / --pos-out / --geojson-out /
#: --kml-out``).
FORMATS: dict[str, type[_Writer]] = {}

POS_COLUMNS = ("%  GPST          latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   "
               "sde(m)   sdu(m)  sdne(m)  sdeu(m)  sdun(m) age(s)  ratio    vn(m/s)    ve(m/s)"
               "    vu(m/s)      sdvn     sdve     sdvu    sdvne    sdveu    sdvun")


class PartFile:
    """An output file written as ``NAME.part`` and renamed into place once complete, so a
    reader never sees half a file and a failed run leaves none (the trajectory writers)."""

    #: What the file is, in error messages ("the trajectory", "the .nav file").
    description = "the output file"

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.tmp = self.path.with_name(self.path.name + ".part")
        self._fh: Any = None

    def _into_place(self) -> Path:
        """Close the ``.part`` file and rename it to :attr:`path`."""
        try:
            self._fh.close()
            os.replace(self.tmp, self.path)
        except OSError as exc:
            self.abort()
            raise InputError(f"{self.path}: cannot write {self.description} ({exc})") from None
        self._fh = None
        return self.path

    def abort(self) -> None:
        """Drop the partial file."""
        if self._fh is not None:
            try:
                self._fh.close()
            except OSError:
                pass
            self._fh = None
        self.tmp.unlink(missing_ok=True)


class _Writer(PartFile):
    """A streamed output file (``path + ".part"`` renamed on :meth:`close`)."""

    kind = ""

    def __init__(self, path: str | os.PathLike[str], *, source: str = "") -> None:
        super().__init__(path)
        self.description = f"the {self.kind} file"
        self.source = source
        self.n_rows = 0

    def _put(self, text: str) -> None:
        try:
            if self._fh is None:
                self._fh = open(self.tmp, "w", encoding="ascii", newline="\n")  # closed later
            self._fh.write(text)
        except OSError as exc:
            self.abort()
            raise InputError(f"{self.path}: cannot write {self.description} ({exc})") from None

    def write(self, result: Any) -> None:
        """Append the epochs of ``result`` (a NavResult chunk, in time order)."""
        from imunoise.nav.filter.ekf import NavResult

        if not isinstance(result, NavResult):
            raise InputError(f"result: expected a NavResult, got {type(result).__name__}")
        if result.time.size == 0:
            return
        self._rows(result)

    def _rows(self, result: Any) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _finish(self) -> None:
        """Text written at :meth:`close` (footer)."""

    def close(self) -> Path:
        """Finish the file (rename it into place); returns its path."""
        if self._fh is None or self.n_rows == 0:
            self.abort()
            raise InputError(f"{self.path}: no output epoch was written")
        self._finish()
        return self._into_place()


def _week_sow(t: np.ndarray, week: int) -> tuple[np.ndarray, np.ndarray]:
    """(week, seconds of week) of times ``t`` (s of ``week``, continued past 604800 s)."""
    k = np.floor(t / _WEEK)
    return week + k, t - k * _WEEK


def _check_week(week: int | None) -> int:
    if week is None:
        return 0
    if isinstance(week, bool) or not isinstance(week, int | np.integer) or week < 0:
        raise InputError(f"week: expected a GPS week (an integer >= 0) or None, got {week!r}")
    return int(week)


class NavWriter(_Writer):
    """KF-GINS ``.nav`` (module docstring). ``week``: GPS week of time 0 (None: 0, as
    KF-GINS writes)."""

    kind = "KF-GINS .nav"

    def __init__(self, path: str | os.PathLike[str], *, week: int | None = None,
                 source: str = "") -> None:
        super().__init__(path, source=source)
        self.week = _check_week(week)
        self.known = week is not None

    def _rows(self, result: Any) -> None:
        t = np.asarray(result.time, dtype=np.float64)
        if self.known:
            w, sow = _week_sow(t, self.week)
        else:
            w, sow = np.zeros_like(t), t
        lla = np.asarray(result.lla)
        data = np.column_stack([w, sow, np.degrees(lla[:, 0]), np.degrees(lla[:, 1]),
                                lla[:, 2], np.asarray(result.v_ned),
                                np.degrees(np.asarray(result.rpy))])
        row = "%-15.9f " * 11 + "\n"
        self._put((row * data.shape[0]) % tuple(data.ravel().tolist()))
        self.n_rows += data.shape[0]


def _signed_root(c: np.ndarray) -> np.ndarray:
    return np.asarray(np.sign(c) * np.sqrt(np.abs(c)))


class PosWriter(_Writer):
    """RTKLIB ``.pos`` llh solution (module docstring). ``week``: GPS week of time 0 (None:
    week 0 is written, the times are then seconds of an unknown week)."""

    kind = "RTKLIB .pos"

    def __init__(self, path: str | os.PathLike[str], *, week: int | None = None,
                 source: str = "") -> None:
        super().__init__(path, source=source)
        self.week = _check_week(week)

    def _rows(self, result: Any) -> None:
        if self.n_rows == 0:
            self._put("% program   : imunoise navigate (INS/GNSS, position of the IMU point)\n"
                      + (f"% inp file  : {self.source}\n" if self.source else "")
                      + "% (lat/lon/height=WGS84/ellipsoidal,Q=1:fix,2:float,3:sbas,4:dgps,"
                        "5:single,6:ppp,7:dr; Q=7: valid INS epoch, 0: not valid)\n"
                      + POS_COLUMNS + "\n")
        t = np.asarray(result.time, dtype=np.float64)
        w, sow = _week_sow(t, self.week)
        lla = np.asarray(result.lla)
        # NED covariances → RTKLIB's N, E, U order (U = −D)
        M = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0]])
        P = M @ np.asarray(result.P_pos) @ M
        Pv = M @ np.asarray(result.P_vel) @ M
        v = np.asarray(result.v_ned) @ M
        valid = np.asarray(result.valid if result.valid is not None else result.heading_valid,
                           dtype=bool)
        q = np.where(valid, Q_VALID, Q_INVALID)
        sd = np.sqrt(np.maximum(np.diagonal(P, axis1=1, axis2=2), 0.0))
        sdv = np.sqrt(np.maximum(np.diagonal(Pv, axis1=1, axis2=2), 0.0))
        off = _signed_root(np.column_stack([P[:, 0, 1], P[:, 1, 2], P[:, 2, 0]]))
        offv = _signed_root(np.column_stack([Pv[:, 0, 1], Pv[:, 1, 2], Pv[:, 2, 0]]))
        lines = []
        for i in range(t.size):
            lines.append(
                f"{int(w[i]):4d} {sow[i]:13.6f} {math.degrees(lla[i, 0]):14.9f} "
                f"{math.degrees(lla[i, 1]):14.9f} {lla[i, 2]:10.4f} {int(q[i]):3d} {0:3d} "
                f"{sd[i, 0]:8.4f} {sd[i, 1]:8.4f} {sd[i, 2]:8.4f} {off[i, 0]:8.4f} "
                f"{off[i, 1]:8.4f} {off[i, 2]:8.4f} {0.0:6.2f} {0.0:6.1f} {v[i, 0]:10.5f} "
                f"{v[i, 1]:10.5f} {v[i, 2]:10.5f} {sdv[i, 0]:9.5f} {sdv[i, 1]:8.5f} "
                f"{sdv[i, 2]:8.5f} {offv[i, 0]:8.5f} {offv[i, 1]:8.5f} {offv[i, 2]:8.5f}\n")
        self._put("".join(lines))
        self.n_rows += t.size


class _Track(_Writer):
    """Decimated polyline of the positions (every ``every``-th epoch plus the last)."""

    def __init__(self, path: str | os.PathLike[str], *, every: int = 1,
                 source: str = "") -> None:
        super().__init__(path, source=source)
        if isinstance(every, bool) or not isinstance(every, int | np.integer) or every < 1:
            raise InputError(f"every: expected an integer >= 1, got {every!r}")
        self.every = int(every)
        self._seen = 0
        self._last: np.ndarray | None = None    # the latest epoch not yet written
        self._last_t = math.nan
        self.t0 = math.nan
        self.t1 = math.nan

    def _rows(self, result: Any) -> None:
        t = np.asarray(result.time, dtype=np.float64)
        lla = np.asarray(result.lla)
        if math.isnan(self.t0):
            self.t0 = float(t[0])
        self.t1 = float(t[-1])
        idx = np.arange(self._seen, self._seen + t.size)
        keep = idx % self.every == 0
        if np.any(keep):
            self._emit(lla[keep])
            self.n_rows += int(np.count_nonzero(keep))
        self._seen += t.size
        # the last epoch of the run is written at close unless it was kept
        self._last = None if keep[-1] else np.array(lla[-1])

    def _finish(self) -> None:
        if self._last is not None:
            self._emit(self._last[None, :])
            self.n_rows += 1
        if self.n_rows < 2:
            self.abort()
            raise InputError(f"{self.path}: a {self.kind} line needs at least 2 positions, got "
                             f"{self.n_rows} (lower the decimation 'every')")
        self._footer()

    def _emit(self, lla: np.ndarray) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _footer(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError


class GeoJsonWriter(_Track):
    """RFC 7946 GeoJSON ``Feature`` with a ``LineString`` (module docstring)."""

    kind = "GeoJSON"

    def _emit(self, lla: np.ndarray) -> None:
        pts = ",".join(f"[{math.degrees(lo):.9f},{math.degrees(la):.9f},{h:.4f}]"
                       for la, lo, h in lla.tolist())
        if self.n_rows == 0:
            self._put('{"type":"Feature","geometry":{"type":"LineString","coordinates":['
                      + pts)
        else:
            self._put("," + pts)

    def _footer(self) -> None:
        props = {"source": self.source, "t0_s": self.t0, "t1_s": self.t1,
                 "positions": self.n_rows, "every": self.every,
                 "height": "WGS84 ellipsoidal (m)", "point": "IMU"}
        self._put("]},\"properties\":" + json.dumps(props) + "}\n")


class KmlWriter(_Track):
    """KML 2.2 ``Placemark`` with a ``LineString`` (module docstring)."""

    kind = "KML"

    def _emit(self, lla: np.ndarray) -> None:
        pts = "\n".join(f"{math.degrees(lo):.9f},{math.degrees(la):.9f}"
                        for la, lo, _ in lla.tolist())
        if self.n_rows == 0:
            name = (self.source or "imunoise trajectory").replace("&", "&amp;").replace(
                "<", "&lt;").replace(">", "&gt;")
            self._put('<?xml version="1.0" encoding="UTF-8"?>\n'
                      '<kml xmlns="http://www.opengis.net/kml/2.2">\n<Document>\n<Placemark>\n'
                      f"<name>{name}</name>\n<LineString>\n<tessellate>1</tessellate>\n"
                      "<altitudeMode>clampToGround</altitudeMode>\n<coordinates>\n" + pts)
        else:
            self._put("\n" + pts)

    def _footer(self) -> None:
        self._put("\n</coordinates>\n</LineString>\n</Placemark>\n</Document>\n</kml>\n")


FORMATS.update({"nav": NavWriter, "pos": PosWriter, "geojson": GeoJsonWriter,
                "kml": KmlWriter})


def open_writer(fmt: str, path: str | os.PathLike[str], *, week: int | None = None,
                every: int = 1, source: str = "") -> _Writer:
    """The writer of ``fmt`` (a key of :data:`FORMATS`) for ``path``: ``week`` applies to
    ``nav``/``pos``, ``every`` to ``geojson``/``kml``."""
    if fmt in ("nav", "pos"):
        return FORMATS[fmt](path, week=week, source=source)  # type: ignore[call-arg]
    if fmt in ("geojson", "kml"):
        return FORMATS[fmt](path, every=every, source=source)  # type: ignore[call-arg]
    raise InputError(f"fmt: expected one of {', '.join(FORMATS)}, got {fmt!r}")
