"""WGS84 geodesy: radii, LLA ↔ ECEF, local-level frames, normal gravity, Earth and transport rates.

Conventions: SI (angles rad, lengths m). Geodetic latitude ``lat`` (|lat| ≤ π/2), longitude
``lon`` (any finite value), ellipsoidal height ``h``; ECEF vectors ``r_e``; local-level vectors in
ENU (East, North, Up) or NED. The radii are named explicitly because the literature swaps the
names (Groves 2013 §2.4): :func:`prime_vertical_radius` R_N (eq. 183; Groves 2013 calls it R_E),
:func:`meridian_radius` R_M (eq. 187; Groves calls it R_N). ``C_e_enu = rot_enu_to_ecef(lat,
lon)`` maps ENU vectors to ECEF (eq. 188). Every function takes scalars or arrays and broadcasts
over leading dimensions; vectors have a trailing axis of 3, matrices a trailing (3, 3). Results
are float64 ndarrays: shape ``()`` for a scalar quantity of scalar inputs (radii, gravity
magnitude), ``(3,)`` / ``(3, 3)`` for one vector / matrix. Non-finite or non-real input,
|lat| > π/2 or an unknown method raise :class:`~imunoise.errors.InputError` naming the parameter.

ECEF → LLA accuracy (``tests/test_nav_earth.py``; latitudes to ±89.9999°, h −10 km … 10 000 km):
``"iterative"`` (Newton-accelerated RTKLIB iteration) recovers lat to 4e-16 rad and h to the
rounding of the ECEF coordinates themselves (≤ 3 eps·|r_e|: 1.9e-9 m at the surface, 3.7e-9 m at
10 000 km); 3 steps at the surface. Bowring's closed form (eqs. 185-186) has a latitude error of
1.4e-13 rad (0.9 µm) for |h| ≤ 10 km, 1.5e-11 rad at ±100 km, 2.3e-9 rad at ±1000 km and
8.3e-9 rad (0.14 m) at 10 000 km; it is meant for near-surface points (it degrades deep inside
the Earth: 3.5e-6 rad at h = −5000 km). Both compute h by projection onto the normal, which is
stationary in lat, so h is rounding-level accurate for both.

Limits: longitude and the ENU/NED frames are undefined at the poles (x = y = 0 gives lon = 0,
lat = ±π/2) and the transport rate is singular there (tan lat). Near the Earth's centre the
evolute of the meridian ellipse (size a e² ≈ 43 km) holds points through which several normals
pass: geodetic coordinates are not unique there, the iteration may stop at its 64-step cap
unconverged and Bowring clamps lat to ±π/2. Results stay finite with no division by zero (the
centre itself gives [0, 0, −a]); the round trip is verified for |r_e| ≥ 50 km (iterative).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from imunoise import constants as _c
from imunoise.errors import InputError
from imunoise.geo import kernels as _k

__all__ = [
    "ECEF_TO_LLA_METHODS",
    "earth_rate_ecef",
    "earth_rate_enu",
    "earth_rate_ned",
    "ecef_to_enu",
    "ecef_to_lla",
    "ecef_to_ned",
    "enu_to_ecef",
    "enu_to_lla",
    "gravity_and_gradient",
    "gravity_ecef",
    "gravity_enu",
    "gravity_ned",
    "lla_to_ecef",
    "lla_to_enu",
    "lla_to_ned",
    "meridian_radius",
    "ned_to_ecef",
    "ned_to_lla",
    "normal_gravity",
    "prime_vertical_radius",
    "rot_enu_to_ecef",
    "rot_ned_to_ecef",
    "transport_rate_enu",
    "transport_rate_ned",
]

Array = NDArray[np.float64]

#: Methods accepted by :func:`ecef_to_lla`.
ECEF_TO_LLA_METHODS: tuple[str, ...] = ("iterative", "bowring")

_A, _E2, _F, _W = _c.WGS84_A, _c.WGS84_E2, _c.WGS84_F, _c.OMEGA_EARTH
_GE, _K = _c.WGS84_GAMMA_E, _c.WGS84_SOMIGLIANA_K  # Somigliana γ_e (m/s²) and k
_B = _A * (1.0 - _F)  # semi-minor axis b = a(1 − f)
_EP2 = _E2 / (1.0 - _E2)  # second eccentricity squared e'² = e²/(1 − e²)
#: NIMA TR8350.2 m = ω² a² b / GM (dimensionless), in the height series of normal gravity.
_WGS84_M = _W**2 * _A**2 * _A * (1.0 - _F) / _c.WGS84_GM
_MAX_ITER = 64  # Newton: 3 steps at the surface, ≤ 7 beyond 50 km from the centre
_EPS = float(np.finfo(np.float64).eps)


# --------------------------------------------------------------------------- private kernels


def _real(name: str, x: ArrayLike, lat: bool = False) -> Array:
    a = np.asarray(x)
    if a.dtype.kind not in "iuf":
        raise InputError(f"{name}: expected real numbers, got {x!r}")
    a = a.astype(np.float64)
    ok = np.isfinite(a) & (np.abs(a) <= np.pi / 2) if lat else np.isfinite(a)
    if not ok.all():
        what = "a finite latitude in [-pi/2, pi/2] rad" if lat else "finite"
        raise InputError(f"{name}: must be {what}, got {float(a[~ok].ravel()[0])!r}")
    return a


def _lat(name: str, x: ArrayLike) -> Array:
    return _real(name, x, lat=True)


def _vec3(name: str, x: ArrayLike) -> Array:
    a = _real(name, x)
    if a.ndim == 0 or a.shape[-1] != 3:
        raise InputError(f"{name}: expected a trailing axis of length 3, got shape {a.shape}")
    return a




def _lla2ecef(lat: Array, lon: Array, h: Array) -> Array:
    s, c = np.sin(lat), np.cos(lat)
    rn = _k.prime_vertical_radius_u(lat)
    return np.stack([(rn + h) * c * np.cos(lon), (rn + h) * c * np.sin(lon),
                     (rn * (1.0 - _E2) + h) * s], axis=-1)  # eq. 182


def _c_enu(lat: Array, lon: Array) -> Array:
    sp, cp, sl, cl = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    z = np.zeros_like(sp)
    rows = ((-sl, -sp * cl, cp * cl), (cl, -sp * sl, cp * sl), (z, cp, sp))  # eq. 188
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def _c_ned(lat: Array, lon: Array) -> Array:
    C = _c_enu(lat, lon)  # NED columns: North, East, −Up
    return np.stack([C[..., 1], C[..., 0], -C[..., 2]], axis=-1)


def _lat_iterative(xi: Array, z: Array) -> Array:
    # RTKLIB's fixed point zn ← z + e² R_N(s) s, s = zn/hypot(ξ, zn) (manual appendix E.2),
    # accelerated by Newton on F(zn) = zn − z − e² R_N s; the normal through the point meets the
    # z-axis at z − zn, so tan(lat) = zn/ξ. A plain fixed-point step where F' ≈ 0 (evolute).
    zn = z.copy()
    tol = 4.0 * _EPS * (np.abs(z) + _A)
    for _ in range(_MAX_ITER):
        rho = np.hypot(xi, zn)
        ok = rho > 0.0
        s = np.divide(zn, rho, out=np.zeros_like(zn), where=ok)
        c = np.divide(xi, rho, out=np.ones_like(zn), where=ok)
        d = 1.0 - _E2 * s * s
        rn = _A / np.sqrt(d)
        f = zn - z - _E2 * rn * s
        fp = 1.0 - np.divide(_E2 * rn * c * c, d * rho, out=np.zeros_like(zn), where=ok)
        step = np.divide(f, fp, out=f.copy(), where=np.abs(fp) > 0.05)
        zn = zn - step
        if np.all(np.abs(step) <= tol):
            break
    return np.arctan2(zn, xi)


def _lat_bowring(xi: Array, z: Array) -> Array:
    # eqs. 185-186: ζ = atan2(a z, b ξ), lat = atan2(z + e'² b sin³ζ, ξ − e² a cos³ζ). The notes
    # print the first coefficient as e² a²/b, which equals e'² b. sin/cos ζ without trig.
    u, v = _A * z, _B * xi
    q = np.hypot(u, v)
    sz = np.divide(u, q, out=np.zeros_like(u), where=q > 0.0)
    cz = np.divide(v, q, out=np.ones_like(v), where=q > 0.0)
    # Inside the evolute (≈ 43 km of the centre) the denominator can turn ≤ 0: clamp to 0,
    # which keeps lat in [−π/2, π/2].
    den = np.maximum(xi - _E2 * _A * cz**3, 0.0)
    return np.asarray(np.arctan2(z + _EP2 * _B * sz**3, den))


def gravity_and_gradient(lat: ArrayLike, h: ArrayLike) -> tuple[Array, Array, Array]:
    """Normal gravity g (m/s²), ∂g/∂lat (m/s²/rad) and ∂g/∂h (1/s²); no input checks.

    Somigliana's closed form times the NIMA TR8350.2 eq. 4-3 height series: the compiled
    :func:`imunoise.geo.kernels.gravity_and_gradient`, elementwise over broadcast arrays.
    """
    return _k.gravity_and_gradient_u(np.asarray(lat, np.float64), np.asarray(h, np.float64))


# --------------------------------------------------------------------------- radii, LLA ↔ ECEF


def prime_vertical_radius(lat: ArrayLike) -> Array:
    """Prime-vertical radius of curvature R_N = a/√(1 − e² sin²lat), m, of ``lat`` (rad) (eq. 183).

    Groves (2013) calls it R_E; it is the length of the normal from the surface to the z-axis.
    """
    return np.asarray(_k.prime_vertical_radius_u(_lat("lat", lat)))


def meridian_radius(lat: ArrayLike) -> Array:
    """Meridian radius of curvature R_M = a(1 − e²)/(1 − e² sin²lat)^1.5, m (eq. 187).

    Groves (2013) calls it R_N. ``lat``: geodetic latitude, rad, any shape; returns that shape.
    """
    return np.asarray(_k.meridian_radius_u(_lat("lat", lat)))


def lla_to_ecef(lat: ArrayLike, lon: ArrayLike, h: ArrayLike) -> Array:
    """ECEF position (..., 3), m, of geodetic ``lat``, ``lon`` (rad), ``h`` (m) (eq. 182)."""
    la, lo, hh = np.broadcast_arrays(_lat("lat", lat), _real("lon", lon), _real("h", h))
    return _lla2ecef(la, lo, hh)


def ecef_to_lla(r_e: ArrayLike, method: str = "iterative") -> Array:
    """Geodetic ``[lat, lon, h]`` (rad, rad, m), shape (..., 3), of ECEF positions ``r_e`` (..., 3).

    Parameters
    ----------
    r_e : array_like, (..., 3)
        ECEF position, m.
    method : {"iterative", "bowring"}
        ``"iterative"``: the RTKLIB (manual appendix E.2) fixed point on the z-axis crossing of
        the normal, Newton-accelerated, run to the rounding level (≤ 64 steps; 3 at the surface).
        ``"bowring"``: Bowring's closed form (eqs. 185-186), no iteration; see the module
        docstring for its measured accuracy.

    Notes
    -----
    lon = atan2(y, x); h is the projection ``ξ cos lat + z sin lat − a sqrt(1 − e² sin²lat)``,
    which equals eq. 186's ``ξ / cos lat − R_N`` but is regular at the poles. Limits near the
    poles and the Earth's centre: see the module docstring.
    """
    r = _vec3("r_e", r_e)
    if method not in ECEF_TO_LLA_METHODS:
        raise InputError(f"method: expected one of {ECEF_TO_LLA_METHODS}, got {method!r}")
    x, y, z = r.reshape(-1, 3).T  # ≥ 1-D inside (0-d numpy results would be scalars)
    xi = np.hypot(x, y)
    lat = _lat_iterative(xi, z) if method == "iterative" else _lat_bowring(xi, z)
    s, c = np.sin(lat), np.cos(lat)
    h = xi * c + z * s - _A * np.sqrt(1.0 - _E2 * s * s)
    return np.stack([lat, np.arctan2(y, x), h], axis=-1).reshape(r.shape)


# --------------------------------------------------------------------------- local-level frames


def rot_enu_to_ecef(lat: ArrayLike, lon: ArrayLike) -> Array:
    """``C_e_enu`` (..., 3, 3) mapping ENU vectors at (lat, lon) (rad) to ECEF (eq. 188).

    Its columns are the East, North and Up unit vectors in ECEF.
    """
    la, lo = np.broadcast_arrays(_lat("lat", lat), _real("lon", lon))
    return _c_enu(la, lo)


def rot_ned_to_ecef(lat: ArrayLike, lon: ArrayLike) -> Array:
    """``C_e_ned`` (..., 3, 3) mapping NED vectors to ECEF: columns North, East, Down."""
    la, lo = np.broadcast_arrays(_lat("lat", lat), _real("lon", lon))
    return _c_ned(la, lo)


def _to_local(frame: str, r_e: ArrayLike, lat0: ArrayLike, lon0: ArrayLike,
              h0: ArrayLike) -> Array:
    r = _vec3("r_e", r_e)
    la, lo, hh = np.broadcast_arrays(_lat("lat0", lat0), _real("lon0", lon0), _real("h0", h0))
    C = _c_enu(la, lo) if frame == "enu" else _c_ned(la, lo)
    d = r - _lla2ecef(la, lo, hh)
    return np.asarray((np.swapaxes(C, -1, -2) @ d[..., None])[..., 0])


def _from_local(frame: str, p: ArrayLike, lat0: ArrayLike, lon0: ArrayLike,
                h0: ArrayLike) -> Array:
    v = _vec3(f"p_{frame}", p)
    la, lo, hh = np.broadcast_arrays(_lat("lat0", lat0), _real("lon0", lon0), _real("h0", h0))
    C = _c_enu(la, lo) if frame == "enu" else _c_ned(la, lo)
    return np.asarray(_lla2ecef(la, lo, hh) + (C @ v[..., None])[..., 0])


def ecef_to_enu(r_e: ArrayLike, lat0: ArrayLike, lon0: ArrayLike, h0: ArrayLike) -> Array:
    """ENU displacement ``C_e_enuᵀ(r_e − r_e0)`` (..., 3), m, from the origin (lat0, lon0, h0)."""
    return _to_local("enu", r_e, lat0, lon0, h0)


def enu_to_ecef(p_enu: ArrayLike, lat0: ArrayLike, lon0: ArrayLike, h0: ArrayLike) -> Array:
    """ECEF position (..., 3), m, of the ENU displacement ``p_enu`` (..., 3) from the origin."""
    return _from_local("enu", p_enu, lat0, lon0, h0)


def ecef_to_ned(r_e: ArrayLike, lat0: ArrayLike, lon0: ArrayLike, h0: ArrayLike) -> Array:
    """NED displacement (..., 3), m, of ECEF ``r_e`` (..., 3) from the origin (lat0, lon0, h0)."""
    return _to_local("ned", r_e, lat0, lon0, h0)


def ned_to_ecef(p_ned: ArrayLike, lat0: ArrayLike, lon0: ArrayLike, h0: ArrayLike) -> Array:
    """ECEF position (..., 3), m, of the NED displacement ``p_ned`` (..., 3) from the origin."""
    return _from_local("ned", p_ned, lat0, lon0, h0)


def lla_to_enu(lat: ArrayLike, lon: ArrayLike, h: ArrayLike, lat0: ArrayLike, lon0: ArrayLike,
               h0: ArrayLike) -> Array:
    """ENU displacement (..., 3), m, of geodetic (lat, lon, h) from the origin (lat0, lon0, h0)."""
    return ecef_to_enu(lla_to_ecef(lat, lon, h), lat0, lon0, h0)


def enu_to_lla(p_enu: ArrayLike, lat0: ArrayLike, lon0: ArrayLike, h0: ArrayLike) -> Array:
    """Geodetic ``[lat, lon, h]`` (..., 3) of an ENU displacement from the origin (iterative)."""
    return ecef_to_lla(enu_to_ecef(p_enu, lat0, lon0, h0))


def lla_to_ned(lat: ArrayLike, lon: ArrayLike, h: ArrayLike, lat0: ArrayLike, lon0: ArrayLike,
               h0: ArrayLike) -> Array:
    """NED displacement (..., 3), m, of geodetic (lat, lon, h) from the origin (lat0, lon0, h0)."""
    return ecef_to_ned(lla_to_ecef(lat, lon, h), lat0, lon0, h0)


def ned_to_lla(p_ned: ArrayLike, lat0: ArrayLike, lon0: ArrayLike, h0: ArrayLike) -> Array:
    """Geodetic ``[lat, lon, h]`` (..., 3) of a NED displacement from the origin (iterative)."""
    return ecef_to_lla(ned_to_ecef(p_ned, lat0, lon0, h0))


# --------------------------------------------------------------------------- gravity


def normal_gravity(lat: ArrayLike, h: ArrayLike) -> Array:
    """WGS84 normal gravity magnitude, m/s², at geodetic ``lat`` (rad) and height ``h`` (m).

    Somigliana's closed form with the NIMA TR8350.2 eq. 4-3 second-order height series
    (gravitation plus the centrifugal acceleration of Earth rotation). The series is meant for
    near-Earth heights (its truncation grows like (h/a)³). Inputs broadcast; the result has
    their shape. Identical to :func:`imunoise.nav.error_model.normal_gravity`.
    """
    la, hh = np.broadcast_arrays(_lat("lat", lat), _real("h", h))
    return gravity_and_gradient(la, hh)[0]


def gravity_enu(lat: ArrayLike, h: ArrayLike) -> Array:
    """Normal gravity vector in ENU, ``[0, 0, −g]`` (..., 3), m/s².

    Taken along the ellipsoid normal: the small north component of the height-dependent field
    (plumb-line curvature, ≈ −8.1e-9 · h · sin(2 lat) m/s² with h in m: 8 µm/s² at 1 km, 45°)
    is neglected.
    """
    g = normal_gravity(lat, h)
    return np.stack([np.zeros_like(g), np.zeros_like(g), -g], axis=-1)


def gravity_ned(lat: ArrayLike, h: ArrayLike) -> Array:
    """Normal gravity vector in NED, ``[0, 0, +g]`` (..., 3), m/s² (same approximation as ENU)."""
    g = normal_gravity(lat, h)
    return np.stack([np.zeros_like(g), np.zeros_like(g), g], axis=-1)


def gravity_ecef(r_e: ArrayLike) -> Array:
    """Normal gravity vector (..., 3), m/s², at ECEF points ``r_e`` (..., 3), m.

    Gravitation plus the centrifugal acceleration of Earth rotation (Groves 2013 §2.4.7): the
    :func:`normal_gravity` magnitude at ``ecef_to_lla(r_e)`` along minus the ellipsoid normal
    (the plumb-line curvature of :func:`gravity_enu` is neglected).
    """
    lla = ecef_to_lla(r_e)
    lat, lon = lla[..., 0], lla[..., 1]
    g = gravity_and_gradient(lat, lla[..., 2])[0]
    c = np.cos(lat)
    up = np.stack([c * np.cos(lon), c * np.sin(lon), np.sin(lat)], axis=-1)
    return np.asarray(-g[..., None] * up)


# --------------------------------------------------------------------------- rates


def earth_rate_ecef() -> Array:
    """Earth rotation vector ω_ie in ECEF, ``[0, 0, Ω]`` (3,), rad/s (Ω = OMEGA_EARTH)."""
    return np.array([0.0, 0.0, _W])


def earth_rate_enu(lat: ArrayLike) -> Array:
    """Earth rotation ω_ie in ENU, ``[0, Ω cos lat, Ω sin lat]`` (..., 3), rad/s."""
    la = _lat("lat", lat)
    return np.stack([np.zeros_like(la), _W * np.cos(la), _W * np.sin(la)], -1)


def earth_rate_ned(lat: ArrayLike) -> Array:
    """Earth rotation ω_ie in NED, ``[Ω cos lat, 0, −Ω sin lat]`` (..., 3), rad/s."""
    la = _lat("lat", lat)
    return np.stack([_W * np.cos(la), np.zeros_like(la), -_W * np.sin(la)], -1)


def _transport(lat: ArrayLike, h: ArrayLike, v: ArrayLike, name: str,
               order: tuple[int, int]) -> tuple[Array, Array, Array]:
    vv = _vec3(name, v)
    la, hh, vn, ve = np.broadcast_arrays(_lat("lat", lat), _real("h", h), vv[..., order[0]],
                                         vv[..., order[1]])
    s = np.sin(la)
    rmh = _k.meridian_radius_u(la) + hh
    rnh = _k.prime_vertical_radius_u(la) + hh
    if np.any(rmh <= 0.0):
        raise InputError("h: the transport rate needs R_M + h > 0 (h above the curvature "
                         f"centres), got h = {float(hh[rmh <= 0.0].ravel()[0])!r} m")
    return -vn / rmh, ve / rnh, ve * s / (np.cos(la) * rnh)


def transport_rate_enu(lat: ArrayLike, h: ArrayLike, v_enu: ArrayLike) -> Array:
    """Transport rate ω_en in ENU (..., 3), rad/s, for Earth-relative velocity ``v_enu`` (m/s).

    ``[−v_N/(R_M + h), v_E/(R_N + h), v_E tan(lat)/(R_N + h)]``: the rotation rate of the ENU
    frame carried over the ellipsoid (singular at the poles through tan lat); ``h`` in m.
    """
    wx, wy, wz = _transport(lat, h, v_enu, "v_enu", (1, 0))
    return np.stack([wx, wy, wz], axis=-1)


def transport_rate_ned(lat: ArrayLike, h: ArrayLike, v_ned: ArrayLike) -> Array:
    """Transport rate ω_en in NED (..., 3), rad/s, for Earth-relative velocity ``v_ned`` (m/s).

    ``[v_E/(R_N + h), −v_N/(R_M + h), −v_E tan(lat)/(R_N + h)]``.
    """
    wx, wy, wz = _transport(lat, h, v_ned, "v_ned", (0, 1))
    return np.stack([wy, wx, -wz], axis=-1)
