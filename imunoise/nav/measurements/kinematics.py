"""Compiled kinematics shared by the measurement units (numba, ``cache=True``; private).

Conventions of :mod:`imunoise.nav.measurements.layout` (NED / body FRD, errors estimated −
true, sensor-error states residual errors of the corrected measurements). Scalar code; the
caller passes the output arrays.

* :func:`omega_rows`: ∂ω̂_ib/∂δx (3, n) through the gyro-error states.
* :func:`body_point`: velocity of a body point w.r.t. the Earth in body axes (eq. 43 before
  the projection on a wheel's rolling direction) and its Jacobian blocks; the wheel-speed and
  NHC units and the GNSS velocity's lever-arm term are built from it.
* :func:`add_gyro_rows`: adds the δω_ib part of a row through the gyro-error states.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["add_gyro_rows", "body_point", "omega_rows"]


@njit(cache=True)
def omega_rows(D: np.ndarray, gidx: np.ndarray, gax: np.ndarray, sg0: int,
               w_ib: np.ndarray) -> None:  # pragma: no cover - compiled
    """D (3, n) = ∂ω̂_ib/∂δx: 1 at every gyro-error state of its axis, ω_i at the scale states."""
    D[:, :] = 0.0
    for j in range(gidx.shape[0]):
        D[gax[j], gidx[j]] += 1.0
    if sg0 >= 0:
        for i in range(3):
            D[i, sg0 + i] = w_ib[i]


@njit(cache=True)
def body_point(C: np.ndarray, v: np.ndarray, w_eb: np.ndarray, r: np.ndarray,
               w_ie: np.ndarray, dW: np.ndarray, w: np.ndarray, Jv: np.ndarray,
               Jpsi: np.ndarray, JN: np.ndarray, Jw: np.ndarray) -> None:  # pragma: no cover
    """Velocity of the body point r w.r.t. the Earth in body axes and its Jacobian blocks.

    ``w = C_bn v_n + ω_eb_b × r`` (the wheel-centre velocity before projection on u_W), with
    ``ω̂_eb = ω̂_ib − Ĉ_bn ω_ie(L̂)``. First-order error (module docstring conventions):
    ``δw = C_bn δv + (C_bn[v×] + [r×]C_bn[ω_ie×]) δψ + [r×]C_bn ∂ω_ie/∂N δN − [r×] δω_ib``:
    Jv = C_bn, Jpsi, JN (3,) (per metre of δN) and Jw = −[r×] (per rad/s of δω_ib).
    """
    # C_bn v and ω × r
    for i in range(3):
        w[i] = C[0, i] * v[0] + C[1, i] * v[1] + C[2, i] * v[2]
    w[0] += w_eb[1] * r[2] - w_eb[2] * r[1]
    w[1] += w_eb[2] * r[0] - w_eb[0] * r[2]
    w[2] += w_eb[0] * r[1] - w_eb[1] * r[0]
    # Jv = C_bn
    for i in range(3):
        for j in range(3):
            Jv[i, j] = C[j, i]
    # C_bn [v×] and C_bn [ω_ie×]
    vx = ((0.0, -v[2], v[1]), (v[2], 0.0, -v[0]), (-v[1], v[0], 0.0))
    ox = ((0.0, -w_ie[2], w_ie[1]), (w_ie[2], 0.0, -w_ie[0]), (-w_ie[1], w_ie[0], 0.0))
    M = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            a = 0.0
            b = 0.0
            for k in range(3):
                a += C[k, i] * vx[k][j]
                b += C[k, i] * ox[k][j]
            Jpsi[i, j] = a
            M[i, j] = b
    # + [r×] M ; JN = [r×] C_bn dW ; Jw = −[r×]
    cdw = np.empty(3)
    for i in range(3):
        cdw[i] = C[0, i] * dW[0] + C[1, i] * dW[1] + C[2, i] * dW[2]
    rx = ((0.0, -r[2], r[1]), (r[2], 0.0, -r[0]), (-r[1], r[0], 0.0))
    for i in range(3):
        s = 0.0
        for k in range(3):
            s += rx[i][k] * cdw[k]
            Jw[i, k] = -rx[i][k]
        JN[i] = s
        for j in range(3):
            a = 0.0
            for k in range(3):
                a += rx[i][k] * M[k, j]
            Jpsi[i, j] += a


@njit(cache=True)
def add_gyro_rows(H: np.ndarray, row: int, u0: float, u1: float, u2: float, Jw: np.ndarray,
                D: np.ndarray) -> None:  # pragma: no cover - compiled
    """H[row] += (uᵀ Jw) D (the δω_ib part through the gyro-error states)."""
    a0 = u0 * Jw[0, 0] + u1 * Jw[1, 0] + u2 * Jw[2, 0]
    a1 = u0 * Jw[0, 1] + u1 * Jw[1, 1] + u2 * Jw[2, 1]
    a2 = u0 * Jw[0, 2] + u1 * Jw[1, 2] + u2 * Jw[2, 2]
    for j in range(9, D.shape[1]):
        H[row, j] += a0 * D[0, j] + a1 * D[1, j] + a2 * D[2, j]
