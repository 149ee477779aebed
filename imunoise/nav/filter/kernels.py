"""Compiled state kernels of the navigation filter: quaternions, Earth-rate terms and the
closed-loop reset (numba, ``cache=True``).

Conventions of :mod:`imunoise.nav.filter.ekf` (NED / body FRD, errors estimated − true,
sensor-error states residual errors of the corrected measurements, φ-angle
``Ĉ_nb = (I + [δψ×]) C_nb``, scalar-first quaternions). The measurement models are the units of
:mod:`imunoise.nav.measurements` (one module each); the geodesy is :mod:`imunoise.geo.kernels`
(:func:`earth_terms` is a thin wrapper over its radii). Scalar code, no allocation except
:func:`inject`'s two scale vectors.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from imunoise.geo.kernels import radii_h
from imunoise.nav.mechanization import rotvec_quat

__all__ = ["earth_terms", "inject", "qmul_left", "quat_to_dcm", "rotvec_quat"]


@njit(cache=True)
def quat_to_dcm(q: np.ndarray, C: np.ndarray) -> None:  # pragma: no cover - compiled
    """Fill C (3, 3) with the DCM of the scalar-first unit quaternion q (body → reference)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    C[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    C[0, 1] = 2.0 * (x * y - w * z)
    C[0, 2] = 2.0 * (x * z + w * y)
    C[1, 0] = 2.0 * (x * y + w * z)
    C[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    C[1, 2] = 2.0 * (y * z - w * x)
    C[2, 0] = 2.0 * (x * z - w * y)
    C[2, 1] = 2.0 * (y * z + w * x)
    C[2, 2] = 1.0 - 2.0 * (x * x + y * y)




@njit(cache=True)
def qmul_left(p0: float, p1: float, p2: float, p3: float,
              q: np.ndarray) -> None:  # pragma: no cover - compiled
    """q ← p ⊗ q (Hamilton, scalar first), normalised, scalar part ≥ 0."""
    a0 = p0 * q[0] - p1 * q[1] - p2 * q[2] - p3 * q[3]
    a1 = p0 * q[1] + p1 * q[0] + p2 * q[3] - p3 * q[2]
    a2 = p0 * q[2] - p1 * q[3] + p2 * q[0] + p3 * q[1]
    a3 = p0 * q[3] + p1 * q[2] - p2 * q[1] + p3 * q[0]
    nq = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
    if a0 < 0.0:
        nq = -nq
    q[0], q[1], q[2], q[3] = a0 / nq, a1 / nq, a2 / nq, a3 / nq


@njit(cache=True)
def earth_terms(lat: float, h: float, omega: float, w_ie: np.ndarray,
                dW: np.ndarray) -> None:  # pragma: no cover - compiled
    """ω_ie in NED and its derivative per metre of δN (∂ω_ie/∂L / (R_M + h)).

    ``lat`` rad, ``h`` m, ``omega`` the Earth rate in use (rad/s; 0 without Earth rotation);
    outputs ``w_ie`` (3,) rad/s and ``dW`` (3,) rad/s per m.
    """
    s, c = math.sin(lat), math.cos(lat)
    rmh, _ = radii_h(lat, h)
    w_ie[0], w_ie[1], w_ie[2] = omega * c, 0.0, -omega * s
    dW[0], dW[1], dW[2] = -omega * s / rmh, 0.0, -omega * c / rmh


@njit(cache=True)
def inject(pos: np.ndarray, v: np.ndarray, q: np.ndarray, sens: np.ndarray, dx: np.ndarray,
           skind: np.ndarray, sax: np.ndarray, sa0: int, sg0: int) -> None:  # pragma: no cover
    """Closed-loop reset: move the nominal by the estimated error δx (estimated − true).

    Position ``L −= δN/(R_M+h)``, ``λ −= δE/((R_N+h) cos L)``, ``h += δD``; ``v −= δv``;
    attitude ``C ← exp(−[δψ×]) Ĉ`` (exact inverse of the rotation-vector form of the φ-angle
    error); accel/gyro errors (residual errors of the corrected measurements, corrected
    output ``(raw − b − Σgm)/(1 + s)``): ``b ← b + (1 + ŝ) δb`` for every bias/GM state and
    ``s ← s + (1 + ŝ) δs`` (exact; ŝ = 0 without scale states); wheel scale ``ε ← ε − δε``;
    GNSS position error ``ê_g ← ê_g − δê_g`` (kinds 2 and 3: plain estimated − true states).
    """
    rmh, rnh = radii_h(pos[0], pos[2])
    lat = pos[0]
    pos[0] = lat - dx[0] / rmh
    pos[1] = pos[1] - dx[1] / (rnh * math.cos(lat))
    pos[2] = pos[2] + dx[2]
    for i in range(3):
        v[i] -= dx[3 + i]
    p0, p1, p2, p3 = rotvec_quat(-dx[6], -dx[7], -dx[8])
    qmul_left(p0, p1, p2, p3, q)
    fa = np.empty(3)  # 1 + ŝ (np.empty + fill: no np.ones kernel to compile)
    fg = np.empty(3)
    for i in range(3):
        fa[i] = 1.0
        fg[i] = 1.0
    if sa0 >= 0:
        for i in range(3):
            fa[i] = 1.0 + sens[sa0 - 9 + i]
    if sg0 >= 0:
        for i in range(3):
            fg[i] = 1.0 + sens[sg0 - 9 + i]
    for k in range(sens.shape[0]):
        d = dx[9 + k]
        if skind[k] == 0:
            sens[k] += fa[sax[k]] * d
        elif skind[k] == 1:
            sens[k] += fg[sax[k]] * d
        else:
            sens[k] -= d
