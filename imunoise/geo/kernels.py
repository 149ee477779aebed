"""The compiled WGS84 geodesy kernels: radii of curvature, normal gravity and its gradient,
Earth rate, transport rate, ECEF → geodetic latitude/height, gravity in ECEF.

The one implementation of these formulas in the package: the NED mechanization and the filter
(:mod:`imunoise.nav`), the INS error model (:mod:`imunoise.nav.error_model`), the trajectory
generator (:mod:`imunoise.simulate.tricycle`) and the array functions of :mod:`.earth` all call
these kernels. Scalar ``@njit`` code with no allocation (tuples out), so that compiled loops
can call them; angles in rad, heights and radii in m, rates in rad/s, gravity in m/s².

* Radii (Groves 2013 eqs. 2.105-2.106): meridian
  ``R_M = a(1 − e²)/(1 − e² sin²L)^{3/2}``, prime vertical ``R_N = a/√(1 − e² sin²L)``.
* Normal gravity: Somigliana's closed form on the ellipsoid
  ``γ0 = γ_e (1 + k sin²L)/√(1 − e² sin²L)`` times the NIMA TR8350.2 eq. 4-3 height series
  ``1 − (2/a)(1 + f + m − 2f sin²L) h + 3h²/a²`` (m = ω² a² b / GM), with its exact
  derivatives in L and h (used by the error model's gravity terms).
* Earth rate in NED ``(Ω cos L, 0, −Ω sin L)``; transport rate
  ``(v_E/(R_N+h), −v_N/(R_M+h), −v_E tan L/(R_N+h))`` (Groves eq. 5.44).
* ECEF → (L, h): the fixed point ``z_n = z + e² R_N(z_n/ρ) (z_n/ρ)`` to 4 ulp (as
  :func:`imunoise.geo.earth.ecef_to_lla`'s iterative method).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, vectorize

from imunoise.constants import (
    OMEGA_EARTH,
    WGS84_A,
    WGS84_E2,
    WGS84_F,
    WGS84_GAMMA_E,
    WGS84_GM,
    WGS84_SOMIGLIANA_K,
)

__all__ = ["M_NIMA", "earth_rate_n", "gravity_and_gradient", "gravity_and_gradient_u",
           "gravity_ecef", "lat_h", "meridian_radius_u", "normal_gravity", "normal_gravity_u",
           "prime_vertical_radius_u", "radii", "radii_h", "transport_rate_n",
           "transport_rate_sc"]

_A, _E2, _F, _W = WGS84_A, WGS84_E2, WGS84_F, OMEGA_EARTH
_GE, _K = WGS84_GAMMA_E, WGS84_SOMIGLIANA_K
#: NIMA TR8350.2 m = ω² a² b / GM (dimensionless).
M_NIMA = _W**2 * _A**2 * _A * (1.0 - _F) / WGS84_GM
_EPS = 2.220446049250313e-16


@njit(cache=True)
def radii(lat: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """(R_M, R_N), m: meridian and prime-vertical radii of curvature at ``lat`` (rad)."""
    s = math.sin(lat)
    d = 1.0 - _E2 * s * s
    return _A * (1.0 - _E2) / d**1.5, _A / math.sqrt(d)


@njit(cache=True)
def radii_h(lat: float, h: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """(R_M + h, R_N + h), m, at ``lat`` (rad) and height ``h`` (m)."""
    rm, rn = radii(lat)
    return rm + h, rn + h


@njit(cache=True)
def normal_gravity(lat: float, h: float) -> float:  # pragma: no cover - compiled
    """Normal gravity magnitude g, m/s², at ``lat`` (rad), ``h`` (m) (NED vector (0, 0, g))."""
    s = math.sin(lat)
    d = 1.0 - _E2 * s * s
    g0 = _GE * (1.0 + _K * s * s) / math.sqrt(d)
    lin = 2.0 / _A * (1.0 + _F + M_NIMA - 2.0 * _F * s * s)
    return g0 * (1.0 - lin * h + 3.0 * h * h / (_A * _A))


@njit(cache=True)
def gravity_and_gradient(lat: float, h: float
                         ) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """Normal gravity g (m/s²), ∂g/∂L (m/s²/rad) and ∂g/∂h (1/s²) at ``lat`` (rad), ``h`` (m)."""
    s, c = math.sin(lat), math.cos(lat)
    d = 1.0 - _E2 * s * s
    g0 = _GE * (1.0 + _K * s * s) / math.sqrt(d)
    dg0 = _GE * s * c * (2.0 * _K / math.sqrt(d) + (1.0 + _K * s * s) * _E2 / d**1.5)
    lin = 2.0 / _A * (1.0 + _F + M_NIMA - 2.0 * _F * s * s)
    br = 1.0 - lin * h + 3.0 * h * h / (_A * _A)
    return g0 * br, dg0 * br + g0 * (8.0 * _F * s * c / _A) * h, g0 * (-lin + 6.0 * h / (_A * _A))


@njit(cache=True)
def earth_rate_n(lat: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """ω_ie in NED, ``(Ω cos L, 0, −Ω sin L)``, rad/s, at ``lat`` (rad)."""
    return _W * math.cos(lat), 0.0, -_W * math.sin(lat)


@njit(cache=True)
def transport_rate_n(lat: float, h: float, v_n: np.ndarray
                     ) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """ω_en in NED, ``(v_E/(R_N+h), −v_N/(R_M+h), −v_E tan L/(R_N+h))``, rad/s (v_n: NED m/s)."""
    rmh, rnh = radii_h(lat, h)
    return transport_rate_sc(math.sin(lat), math.cos(lat), rmh, rnh, v_n[0], v_n[1])


@njit(cache=True)
def transport_rate_sc(s: float, c: float, rmh: float, rnh: float, vn: float,
                      ve: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """:func:`transport_rate_n` from sin L, cos L, R_M + h, R_N + h (m) and v_N, v_E (m/s)."""
    return ve / rnh, -vn / rmh, -ve * s / (c * rnh)


@njit(cache=True)
def lat_h(x: float, y: float, z: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """Geodetic latitude (rad) and height (m) of the ECEF point (x, y, z), m."""
    xi = math.hypot(x, y)
    zn = z
    tol = 4.0 * _EPS * (abs(z) + _A)
    for _ in range(64):
        rho = math.hypot(xi, zn)
        s = zn / rho if rho > 0.0 else 0.0
        new = z + _E2 * (_A / math.sqrt(1.0 - _E2 * s * s)) * s
        done = abs(new - zn) <= tol
        zn = new
        if done:
            break
    lat = math.atan2(zn, xi)
    s, c = math.sin(lat), math.cos(lat)
    h = xi * c + z * s - _A * math.sqrt(1.0 - _E2 * s * s)
    return lat, h


@njit(cache=True)
def gravity_ecef(x: float, y: float, z: float,
                 out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Normal gravity vector (ECEF, m/s²) at the ECEF point (x, y, z), m, into ``out[0:3]``:
    magnitude :func:`normal_gravity` along minus the ellipsoid normal."""
    lat, h = lat_h(x, y, z)
    g = normal_gravity(lat, h)
    c = math.cos(lat)
    lon = math.atan2(y, x)
    out[0] = -g * c * math.cos(lon)
    out[1] = -g * c * math.sin(lon)
    out[2] = -g * math.sin(lat)


# ----------------------------------------------------------------- ufuncs for numpy arrays


@vectorize(["float64(float64)"], cache=True)
def meridian_radius_u(lat: float) -> float:  # pragma: no cover - compiled
    """R_M (m) of ``lat`` (rad), elementwise."""
    return radii(lat)[0]


@vectorize(["float64(float64)"], cache=True)
def prime_vertical_radius_u(lat: float) -> float:  # pragma: no cover - compiled
    """R_N (m) of ``lat`` (rad), elementwise."""
    return radii(lat)[1]


@vectorize(["float64(float64, float64)"], cache=True)
def normal_gravity_u(lat: float, h: float) -> float:  # pragma: no cover - compiled
    """:func:`normal_gravity`, elementwise."""
    return normal_gravity(lat, h)


def gravity_and_gradient_u(lat: np.ndarray, h: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`gravity_and_gradient` over broadcast float64 arrays."""
    lat_b, h_b = np.broadcast_arrays(np.asarray(lat, np.float64), np.asarray(h, np.float64))
    g = np.empty(lat_b.shape)
    dl = np.empty(lat_b.shape)
    dh = np.empty(lat_b.shape)
    _gg_fill(lat_b.ravel(), h_b.ravel(), g.reshape(-1), dl.reshape(-1), dh.reshape(-1))
    return g, dl, dh


@njit(cache=True)
def _gg_fill(lat: np.ndarray, h: np.ndarray, g: np.ndarray, dl: np.ndarray,
             dh: np.ndarray) -> None:  # pragma: no cover - compiled
    for i in range(lat.shape[0]):
        g[i], dl[i], dh[i] = gravity_and_gradient(lat[i], h[i])
