"""Geoid undulation and height datums: ellipsoidal h and mean-sea-level (orthometric) H.

``h = H + N``: the WGS84 ellipsoidal height ``h`` (what :mod:`imunoise` uses inside) is the
height above mean sea level ``H`` (what many receivers output, NMEA GGA's "altitude") plus the
geoid undulation ``N`` (the height of the geoid above the ellipsoid, −107 … +86 m on Earth).

No global geoid model is bundled (the published EGM96/EGM2008 grids or their spherical-harmonic
coefficients are not part of this package): give ``N`` as a constant
(:class:`Geoid` ``(constant_m=47.3)``, good to a few decimetres over a ~10 km area), or as a
regular latitude/longitude grid read from a text file (:func:`read_geoid_grid`, e.g. exported
from GeographicLib's ``GeoidEval`` or a national geoid model), interpolated bilinearly.

Grid file: ``#`` comment lines, an optional header line (e.g. ``lat [deg], lon [deg], N [m]``),
then rows ``lat_deg, lon_deg, N_m`` (comma, tab or blank separated, any row order) covering
every node of a regular grid. A grid spanning 360° of longitude wraps around.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from imunoise.errors import InputError

__all__ = ["HEIGHT_DATUMS", "Geoid", "Heights", "read_geoid_grid"]

#: Height datums a file may use: WGS84 ellipsoidal h, or mean sea level H = h − N.
HEIGHT_DATUMS: tuple[str, ...] = ("ellipsoidal", "msl")


def _ro(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Geoid:
    """A geoid undulation model N(lat, lon), m: a constant, or a regular grid.

    Parameters
    ----------
    constant_m : float, optional
        N everywhere, m.
    lat_deg : (I,), optional
        Grid latitudes, strictly increasing, deg.
    lon_deg : (J,), optional
        Grid longitudes, strictly increasing, deg.
    grid_m : (I, J), optional
        N at the nodes, m.
    source : str
        Where it comes from (for headers and messages).
    """

    constant_m: float | None = None
    lat_deg: Any = None
    lon_deg: Any = None
    grid_m: Any = None
    source: str = ""

    def __post_init__(self) -> None:
        grid = (self.lat_deg, self.lon_deg, self.grid_m)
        if self.constant_m is not None:
            if any(g is not None for g in grid):
                raise InputError("Geoid: give constant_m or a grid (lat_deg, lon_deg, grid_m), "
                                 "not both")
            v = self.constant_m
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating) \
                    or not math.isfinite(float(v)) or abs(float(v)) > 200.0:
                raise InputError(f"Geoid.constant_m: expected a finite undulation within "
                                 f"±200 m, got {v!r}")
            object.__setattr__(self, "constant_m", float(v))
            if not self.source:
                object.__setattr__(self, "source", f"constant N = {float(v):g} m")
            return
        if any(g is None for g in grid):
            raise InputError("Geoid: give constant_m, or all of lat_deg, lon_deg, grid_m")
        lat = np.array(self.lat_deg, dtype=np.float64)
        lon = np.array(self.lon_deg, dtype=np.float64)
        n = np.array(self.grid_m, dtype=np.float64)
        for name, a in (("lat_deg", lat), ("lon_deg", lon)):
            if a.ndim != 1 or a.size < 2 or not np.all(np.isfinite(a)) \
                    or np.any(np.diff(a) <= 0):
                raise InputError(f"Geoid.{name}: expected >= 2 finite, strictly increasing "
                                 "values")
        if n.shape != (lat.size, lon.size) or not np.all(np.isfinite(n)):
            raise InputError(f"Geoid.grid_m: expected finite values of shape "
                             f"({lat.size}, {lon.size}), got {n.shape}")
        if lat[0] < -90.0 or lat[-1] > 90.0:
            raise InputError("Geoid.lat_deg: latitudes must be within [-90, 90]")
        object.__setattr__(self, "lat_deg", _ro(lat))
        object.__setattr__(self, "lon_deg", _ro(lon))
        object.__setattr__(self, "grid_m", _ro(n))
        if not self.source:
            object.__setattr__(self, "source", f"{lat.size} x {lon.size} grid")

    @property
    def wraps(self) -> bool:
        """True when the grid spans 360° of longitude (the last column may repeat the first)."""
        if self.lon_deg is None:
            return False
        step = float(np.min(np.diff(self.lon_deg)))
        return bool(self.lon_deg[-1] - self.lon_deg[0] >= 360.0 - step * (1 + 1e-9))

    def undulation(self, lat: Any, lon: Any) -> np.ndarray:
        """N (m) at ``lat``, ``lon`` (rad, broadcast); bilinear on a grid.

        Raises InputError for a point outside the grid (naming it and the grid's extent).
        """
        la = np.degrees(np.asarray(lat, dtype=np.float64))
        lo = np.degrees(np.asarray(lon, dtype=np.float64))
        la, lo = np.broadcast_arrays(la, lo)
        if self.constant_m is not None:
            return np.full(la.shape, self.constant_m)
        glat, glon, g = self.lat_deg, self.lon_deg, self.grid_m
        if self.wraps:
            lo = glon[0] + np.mod(lo - glon[0], 360.0)
            if glon[-1] < glon[0] + 360.0:      # append the wrap-around column
                glon = np.append(glon, glon[0] + 360.0)
                g = np.column_stack([g, g[:, 0]])
        else:
            lo = np.where(lo < glon[0], lo + 360.0, lo)
            lo = np.where(lo > glon[-1], lo - 360.0, lo)
        tol = 1e-9
        out = (la < glat[0] - tol) | (la > glat[-1] + tol) | (lo < glon[0] - tol) \
            | (lo > glon[-1] + tol)
        if np.any(out):
            k = np.flatnonzero(out.ravel())[0]
            raise InputError(f"geoid {self.source}: point lat {la.ravel()[k]:.6f}°, lon "
                             f"{lo.ravel()[k]:.6f}° is outside the grid (lat {glat[0]:g}..."
                             f"{glat[-1]:g}°, lon {glon[0]:g}...{glon[-1]:g}°)")
        i = np.clip(np.searchsorted(glat, la, side="right") - 1, 0, glat.size - 2)
        j = np.clip(np.searchsorted(glon, lo, side="right") - 1, 0, glon.size - 2)
        u = (la - glat[i]) / (glat[i + 1] - glat[i])
        v = (lo - glon[j]) / (glon[j + 1] - glon[j])
        res: np.ndarray = ((1 - u) * (1 - v) * g[i, j] + u * (1 - v) * g[i + 1, j]
                           + (1 - u) * v * g[i, j + 1] + u * v * g[i + 1, j + 1])
        return res

    def to_ellipsoidal(self, lat: Any, lon: Any, H: Any) -> np.ndarray:
        """``h = H + N(lat, lon)`` (m; lat/lon rad)."""
        out: np.ndarray = np.asarray(H, dtype=np.float64) + self.undulation(lat, lon)
        return out

    def to_msl(self, lat: Any, lon: Any, h: Any) -> np.ndarray:
        """``H = h − N(lat, lon)`` (m; lat/lon rad)."""
        out: np.ndarray = np.asarray(h, dtype=np.float64) - self.undulation(lat, lon)
        return out


def read_geoid_grid(path: str | os.PathLike[str]) -> Geoid:
    """A grid :class:`Geoid` from a text file (module docstring); errors name the file/line."""
    p = Path(os.fspath(path))
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: cannot read the geoid grid ({exc})") from None
    rows: list[tuple[float, float, float]] = []
    header_seen = False
    for no, raw in enumerate(lines, 1):
        s = raw.split("#", 1)[0].strip()
        if not s:
            continue
        f = s.replace(",", " ").replace(";", " ").split()
        try:
            vals = [float(x) for x in f]
        except ValueError:
            if rows or header_seen:
                raise InputError(f"{p.name} line {no}: expected 'lat_deg, lon_deg, N_m', got "
                                 f"{raw.strip()!r}") from None
            header_seen = True
            continue
        if len(vals) != 3 or not all(math.isfinite(x) for x in vals):
            raise InputError(f"{p.name} line {no}: expected 3 finite numbers (lat_deg, "
                             f"lon_deg, N_m), got {raw.strip()!r}")
        rows.append((vals[0], vals[1], vals[2]))
    if not rows:
        raise InputError(f"{p.name}: no grid rows")
    a = np.array(rows)
    lat, lon = np.unique(a[:, 0]), np.unique(a[:, 1])
    if lat.size * lon.size != a.shape[0]:
        raise InputError(f"{p.name}: {a.shape[0]} rows do not form a full grid of {lat.size} "
                         f"latitudes x {lon.size} longitudes (each node exactly once)")
    grid = np.full((lat.size, lon.size), np.nan)
    grid[np.searchsorted(lat, a[:, 0]), np.searchsorted(lon, a[:, 1])] = a[:, 2]
    if np.any(np.isnan(grid)):
        raise InputError(f"{p.name}: a grid node is given twice (and another is missing)")
    for name, ax in (("latitudes", lat), ("longitudes", lon)):
        d = np.diff(ax)
        if d.size and np.max(np.abs(d - d[0])) > 1e-9 * max(1.0, abs(d[0])):
            raise InputError(f"{p.name}: the {name} are not equally spaced")
    try:
        return Geoid(lat_deg=lat, lon_deg=lon, grid_m=grid, source=p.name)
    except InputError as exc:
        raise InputError(f"{p.name}: {exc}") from None


@dataclass(frozen=True)
class Heights:
    """Height datum of the GNSS file, the truth file and the written trajectory.

    Parameters
    ----------
    gnss, truth, output : {"ellipsoidal", "msl"}
        Datum of the GNSS file's ``h``, of the truth file's ``h``, and of ``traj.csv``'s
        ``h`` (default ellipsoidal everywhere, the WGS84 height the filter uses).
    geoid : Geoid, optional
        N(lat, lon); required when any datum is ``"msl"``.
    """

    gnss: str = "ellipsoidal"
    truth: str = "ellipsoidal"
    output: str = "ellipsoidal"
    geoid: Geoid | None = None

    def __post_init__(self) -> None:
        for name in ("gnss", "truth", "output"):
            v = getattr(self, name)
            if v not in HEIGHT_DATUMS:
                raise InputError(f"Heights.{name}: expected one of "
                                 f"{', '.join(map(repr, HEIGHT_DATUMS))}, got {v!r}")
        if self.geoid is not None and not isinstance(self.geoid, Geoid):
            raise InputError(f"Heights.geoid: expected a Geoid, got {type(self.geoid).__name__}")
        if self.geoid is None and "msl" in (self.gnss, self.truth, self.output):
            which = [n for n in ("gnss", "truth", "output") if getattr(self, n) == "msl"]
            raise InputError(f"Heights.geoid: {', '.join(which)} heights are MSL: a geoid "
                             "undulation is needed (a constant N or a grid file)")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"gnss": self.gnss, "truth": self.truth, "output": self.output,
                "geoid": None if self.geoid is None else self.geoid.source}
