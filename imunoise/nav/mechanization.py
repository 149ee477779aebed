"""Compiled kernels of the NED strapdown mechanization (private, numba; see :mod:`.strapdown`).

Frames and conventions are those of :mod:`imunoise.nav.error_model`: navigation frame n =
local-level North-East-Down, body b = x forward / y right / z down (FRD), ``q_nb`` the
scalar-first Hamilton quaternion of ``C_nb`` (body → NED), velocity w.r.t. the Earth in NED,
position ``[lat rad, lon rad, h m]`` (WGS84). All kernels are scalar code with no allocation, so
that a filter can call :func:`mech_step` inside its own ``@njit`` loop.

The geodesy (radii, normal gravity, Earth and transport rate) is :mod:`imunoise.geo.kernels`,
the one compiled implementation; ``gravity_n`` etc. are re-exported here under the names the
strapdown kernels use.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from imunoise.constants import OMEGA_EARTH
from imunoise.geo.kernels import earth_rate_n, radii, transport_rate_n, transport_rate_sc
from imunoise.geo.kernels import normal_gravity as gravity_n

__all__ = ["earth_rate_n", "gravity_n", "mech_step", "radii", "rotvec_quat", "run",
           "transport_rate_n"]

_W = OMEGA_EARTH
#: Below this squared angle (rad²) the trigonometric coefficients use their Taylor series.
_SMALL2 = 1e-4


# --------------------------------------------------------------------------- small algebra


@njit(cache=True)
def _cross(a0: float, a1: float, a2: float, b0: float, b1: float,
           b2: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _qmul(a0: float, a1: float, a2: float, a3: float, b0: float, b1: float, b2: float,
          b3: float) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit(cache=True)
def rotvec_quat(x: float, y: float, z: float
                 ) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    """Unit quaternion of the rotation vector (x, y, z), rad (series below 0.01 rad)."""
    t2 = x * x + y * y + z * z
    if t2 < _SMALL2:
        c = 1.0 - t2 / 8.0 + t2 * t2 / 384.0
        s = 0.5 - t2 / 48.0 + t2 * t2 / 3840.0  # sin(t/2)/t; next terms < 1e-17 relative
    else:
        t = math.sqrt(t2)
        c = math.cos(0.5 * t)
        s = math.sin(0.5 * t) / t
    return c, s * x, s * y, s * z


# --------------------------------------------------------------------------- one step


@njit(cache=True)
def mech_step(pos: np.ndarray, v_n: np.ndarray, q_nb: np.ndarray, dtheta: np.ndarray,
              dv: np.ndarray, dtheta_prev: np.ndarray, dv_prev: np.ndarray, dt: float,
              earth_rotation: bool) -> None:  # pragma: no cover - compiled
    """Advance position, velocity and attitude over one IMU interval, IN PLACE.

    ``pos`` (3,) [lat rad, lon rad, h m], ``v_n`` (3,) NED velocity w.r.t. the Earth (m/s),
    ``q_nb`` (4,) scalar-first quaternion of C_nb (FRD → NED); ``dtheta`` (3,) rad and ``dv``
    (3,) m/s are the (corrected) gyro and accelerometer increments of this interval in body
    FRD axes, ``dtheta_prev``/``dv_prev`` those of the previous interval (zeros at the first
    step: the two-sample terms then vanish), ``dt`` the interval length in s.
    ``earth_rotation=False`` sets ω_ie = 0 everywhere (gravity is kept). See
    :mod:`imunoise.nav.strapdown` for the algorithm.
    """
    lat0, lon0, h0 = pos[0], pos[1], pos[2]
    vn0, ve0, vd0 = v_n[0], v_n[1], v_n[2]
    a0, a1, a2 = dtheta[0], dtheta[1], dtheta[2]
    u0, u1, u2 = dv[0], dv[1], dv[2]
    p0, p1, p2 = dtheta_prev[0], dtheta_prev[1], dtheta_prev[2]
    w = _W if earth_rotation else 0.0

    # body rotation vector with the two-sample coning term (1/12) α_prev × α (Savage 1998, part 1)
    b0, b1, b2 = _cross(p0, p1, p2, a0, a1, a2)
    r0, r1, r2 = a0 + b0 / 12.0, a1 + b1 / 12.0, a2 + b2 / 12.0
    # velocity increment in b(k−1): rotation compensation, exact for constant rates,
    # ((1 − cos α)/α²) α×υ + ((1 − sin α/α)/α²) α×(α×υ), plus the two-sample sculling term
    # (1/12)(α_prev×υ + υ_prev×α) (Savage 1998, part 2)
    t2 = a0 * a0 + a1 * a1 + a2 * a2
    if t2 < _SMALL2:
        k1 = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
        k2 = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
    else:
        t = math.sqrt(t2)
        k1 = (1.0 - math.cos(t)) / t2
        k2 = (1.0 - math.sin(t) / t) / t2
    c0, c1, c2 = _cross(a0, a1, a2, u0, u1, u2)
    d0, d1, d2 = _cross(a0, a1, a2, c0, c1, c2)
    s0, s1, s2 = _cross(p0, p1, p2, u0, u1, u2)
    e0, e1, e2 = _cross(dv_prev[0], dv_prev[1], dv_prev[2], a0, a1, a2)
    x0 = u0 + k1 * c0 + k2 * d0 + (s0 + e0) / 12.0
    x1 = u1 + k1 * c1 + k2 * d1 + (s1 + e1) / 12.0
    x2 = u2 + k1 * c2 + k2 * d2 + (s2 + e2) / 12.0
    # ... resolved in n(k−1): C_nb(k−1) x; also the body rotation in n, C_nb(k−1) α
    q0, q1, q2, q3 = q_nb[0], q_nb[1], q_nb[2], q_nb[3]
    c00, c01, c02 = (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2.0 * (q1 * q2 - q0 * q3),
                     2.0 * (q1 * q3 + q0 * q2))
    c10, c11, c12 = (2.0 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3,
                     2.0 * (q2 * q3 - q0 * q1))
    c20, c21, c22 = (2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1),
                     q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3)
    f0, f1, f2 = (c00 * x0 + c01 * x1 + c02 * x2, c10 * x0 + c11 * x1 + c12 * x2,
                  c20 * x0 + c21 * x1 + c22 * x2)
    an0, an1, an2 = (c00 * a0 + c01 * a1 + c02 * a2, c10 * a0 + c11 * a1 + c12 * a2,
                     c20 * a0 + c21 * a1 + c22 * a2)

    # predictor: n-frame rotation (first order), gravity, Coriolis and transport rate at the
    # start of the interval (the mid-interval velocity must be right to second order: the
    # Coriolis term of a body at rest would otherwise see ½ ζ×f/dt of spurious velocity)
    sl, cl = math.sin(lat0), math.cos(lat0)
    cl0 = cl
    rm0, rn0 = radii(lat0)
    rm0h, rn0h = rm0 + h0, rn0 + h0
    wn, we, wd = transport_rate_sc(sl, cl, rm0h, rn0h, vn0, ve0)
    g = gravity_n(lat0, h0)
    m0, m1, m2 = _cross((w * cl + wn) * dt, we * dt, (-w * sl + wd) * dt, f0, f1, f2)
    o0, o1, o2 = 2.0 * w * cl + wn, we, -2.0 * w * sl + wd
    k0, kk1, kk2 = _cross(o0, o1, o2, vn0, ve0, vd0)
    vn1 = vn0 + f0 - 0.5 * m0 - k0 * dt
    ve1 = ve0 + f1 - 0.5 * m1 - kk1 * dt
    vd1 = vd0 + f2 - 0.5 * m2 + (g - kk2) * dt
    h1 = h0 - 0.5 * (vd0 + vd1) * dt
    lat1 = lat0 + 0.5 * (vn0 + vn1) / rm0h * dt

    # corrector: everything at the predicted mid-interval state (Groves 2013 §5.4, Savage)
    latm, hm = 0.5 * (lat0 + lat1), 0.5 * (h0 + h1)
    vnm, vem, vdm = 0.5 * (vn0 + vn1), 0.5 * (ve0 + ve1), 0.5 * (vd0 + vd1)
    sl, cl = math.sin(latm), math.cos(latm)
    rmm, rnm = radii(latm)
    wn, we, wd = transport_rate_sc(sl, cl, rmm + hm, rnm + hm, vnm, vem)
    g = gravity_n(latm, hm)
    z0, z1, z2 = (w * cl + wn) * dt, we * dt, (-w * sl + wd) * dt  # ζ = ω_in dt
    o0, o1, o2 = 2.0 * w * cl + wn, we, -2.0 * w * sl + wd  # 2 ω_ie + ω_en
    k0, kk1, kk2 = _cross(o0, o1, o2, vnm, vem, vdm)
    # n-frame rotation over the interval (constant rates): −½ ζ×f + (1/6) ζ×(ζ×f)
    # − (1/12) ζ×(Cα × f), the terms that complete the body side's exact second order (a body
    # at rest in n, Cα = ζ, then gets exactly f dt)
    m0, m1, m2 = _cross(z0, z1, z2, f0, f1, f2)
    n0_, n1_, n2_ = _cross(z0, z1, z2, m0, m1, m2)
    j0, j1, j2 = _cross(an0, an1, an2, f0, f1, f2)
    l0, l1, l2 = _cross(z0, z1, z2, j0, j1, j2)
    vn1 = vn0 + f0 - 0.5 * m0 + n0_ / 6.0 - l0 / 12.0 - k0 * dt
    ve1 = ve0 + f1 - 0.5 * m1 + n1_ / 6.0 - l1 / 12.0 - kk1 * dt
    vd1 = vd0 + f2 - 0.5 * m2 + n2_ / 6.0 - l2 / 12.0 + (g - kk2) * dt

    # position: trapezoidal velocity; R_M at the end extrapolated linearly from start and mid
    h1 = h0 - 0.5 * (vd0 + vd1) * dt
    rm1h = 2.0 * rmm - (rm0h - h0) + h1
    lat1 = lat0 + 0.5 * (vn0 / rm0h + vn1 / rm1h) * dt
    cl1 = math.cos(lat1)
    rn1h = radii(lat1)[1] + h1
    lon1 = lon0 + 0.5 * (ve0 / (rn0h * cl0) + ve1 / (rn1h * cl1)) * dt

    # attitude: C_nb(k) = exp(−[ζ×]) C_nb(k−1) exp([φ×])
    e0q, e1q, e2q, e3q = rotvec_quat(r0, r1, r2)
    n0, n1, n2, n3 = rotvec_quat(-z0, -z1, -z2)
    t0, t1, t2q, t3 = _qmul(q0, q1, q2, q3, e0q, e1q, e2q, e3q)
    y0, y1, y2, y3 = _qmul(n0, n1, n2, n3, t0, t1, t2q, t3)
    qn = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2 + y3 * y3)
    if y0 < 0.0:
        qn = -qn  # keep the scalar part ≥ 0 (same rotation)
    q_nb[0], q_nb[1], q_nb[2], q_nb[3] = y0 / qn, y1 / qn, y2 / qn, y3 / qn
    pos[0], pos[1], pos[2] = lat1, lon1, h1
    v_n[0], v_n[1], v_n[2] = vn1, ve1, vd1


@njit(cache=True)
def run(pos0: np.ndarray, v0: np.ndarray, q0: np.ndarray, dtheta: np.ndarray, dv: np.ndarray,
        dtheta_prev: np.ndarray, dv_prev: np.ndarray, dts: np.ndarray,
        earth_rotation: bool) -> np.ndarray:  # pragma: no cover - compiled
    """Integrate rows 1..N−1 of ``dtheta``/``dv`` (N, 3) with step lengths ``dts`` (N,).

    ``dtheta_prev``/``dv_prev`` (N, 3) are the "previous" increments that row k's two-sample
    terms use (normally row k − 1; see :func:`imunoise.nav.strapdown.integrate`). Returns
    (N, 10): [lat, lon, h, v_N, v_E, v_D, q0..q3] at every epoch; row 0 = the initial state.
    """
    n = dtheta.shape[0]
    out = np.empty((n, 10))
    pos, v, q = pos0.copy(), v0.copy(), q0.copy()
    out[0, 0:3], out[0, 3:6], out[0, 6:10] = pos, v, q
    for k in range(1, n):
        mech_step(pos, v, q, dtheta[k], dv[k], dtheta_prev[k], dv_prev[k], dts[k],
                  earth_rotation)
        out[k, 0:3], out[k, 3:6], out[k, 6:10] = pos, v, q
    return out
