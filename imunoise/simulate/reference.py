"""Reference strapdown integrator in ECEF (Groves 2013 §5.2, ECEF frame): a verification tool.

:func:`integrate_strapdown` turns ideal IMU increments back into position, velocity and
attitude, as accurately as practical, so that :mod:`imunoise.simulate.trajectory` can be checked
end to end (the truth of a drive must be reproduced from its own IMU increments).

Method (4th order globally)
---------------------------
* Within each smooth piece of the input (between ``breaks``), the angular rate ω_ib_b(t) and
  the specific force f_b(t) on interval k are reconstructed by the unique quartic polynomial
  whose averages over five neighbouring intervals (centred on k where possible, shifted
  one-sided at the ends of a piece) equal the measured averages Δθ/τ_s, Δv/τ_s
  (area-preserving reconstruction). It reproduces each interval's increment exactly and
  the rates to O(τ_s⁵); pieces shorter than five intervals use all their intervals.
* The ECEF mechanization ``ṙ = v``, ``v̇ = C_eb f − 2 ω_ie × v + g(r)``,
  ``Ċ_eb = C_eb [ω×] − [ω_ie×] C_eb`` (eq. 181 without biases and noise; g is normal gravity,
  gravitation + centrifugal, along minus the ellipsoid normal as
  :func:`imunoise.geo.earth.gravity_ecef`) is integrated with classical RK4, ``substeps``
  steps per IMU interval, the attitude as a unit quaternion renormalized after each step.
  Local error O(h⁵), global error O(τ_s⁴).

Speed: ~1 µs per RK4 stage; 10 min at 200 Hz takes well under a second once compiled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from imunoise.constants import OMEGA_EARTH
from imunoise.errors import InputError
from imunoise.geo.kernels import gravity_ecef as gravity_ecef_nb
from imunoise.validate import shaped as _array

__all__ = ["StrapdownResult", "integrate_strapdown"]

Array = np.ndarray
_NPTS = 5  # stencil size of the area-preserving reconstruction (quartic)


@dataclass(frozen=True)
class StrapdownResult:
    """Navigation solution at the N input epochs (read-only arrays).

    Attributes
    ----------
    time : (N,) s
        t_k = k τ_s.
    r_e : (N, 3) m
        ECEF position.
    v_e : (N, 3) m/s
        ECEF velocity relative to the Earth (time derivative of r_e).
    C_eb : (N, 3, 3)
        Body → ECEF rotation.
    """

    time: Array
    r_e: Array
    v_e: Array
    C_eb: Array

    def __post_init__(self) -> None:
        for name in ("time", "r_e", "v_e", "C_eb"):
            a = np.ascontiguousarray(getattr(self, name))
            a.flags.writeable = False
            object.__setattr__(self, name, a)


def _weights(nsub: int) -> Array:
    """W[n, off, j, m]: value at node s_j = j/(2 nsub) of interval ``off`` of an n-interval
    stencil, as a combination of the n interval averages (area-preserving polynomial)."""
    nodes = np.arange(2 * nsub + 1) / (2 * nsub)
    W = np.zeros((_NPTS + 1, _NPTS, 2 * nsub + 1, _NPTS))
    for n in range(1, _NPTS + 1):
        j = np.arange(n)
        V = nodes[:, None] ** j[None, :]
        for off in range(n):
            lo = np.arange(n)[:, None] - off  # interval m spans [m − off, m − off + 1] in s
            A = ((lo + 1.0) ** (j + 1) - lo ** (j + 1.0)) / (j + 1.0)
            W[n, off, :, :n] = V @ np.linalg.inv(A)
    return W


def _stencils(n: int, breaks: Array) -> tuple[Array, Array]:
    """First row and size of the stencil of every row k (rows of one smooth piece only)."""
    k = np.arange(n)
    b = np.unique(breaks)
    p = np.searchsorted(b, k, side="left")  # breaks b < k: row k lies after them
    if b.size:
        lo = np.where(p > 0, b[np.maximum(p - 1, 0)] + 1, 0)
        hi = np.where(p < b.size, b[np.minimum(p, b.size - 1)], n - 1)
    else:
        lo, hi = np.zeros(n, dtype=np.int64), np.full(n, n - 1, dtype=np.int64)
    size = np.minimum(_NPTS, hi - lo + 1)
    start = np.clip(k - _NPTS // 2, lo, hi - size + 1)
    return start.astype(np.int64), size.astype(np.int64)


@njit(cache=True)
def _qmul(a0: float, a1: float, a2: float, a3: float, b0: float, b1: float, b2: float,
          b3: float) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit(cache=True)
def _deriv(y: np.ndarray, w: np.ndarray, f: np.ndarray, wie: float, dy: np.ndarray,
           ge: np.ndarray) -> None:  # pragma: no cover - compiled
    # y = [r(3), v(3), q(4)], q scalar first, C_eb = C(q)
    q0, q1, q2, q3 = y[6], y[7], y[8], y[9]
    c00 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    c01 = 2.0 * (q1 * q2 - q0 * q3)
    c02 = 2.0 * (q1 * q3 + q0 * q2)
    c10 = 2.0 * (q1 * q2 + q0 * q3)
    c11 = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    c12 = 2.0 * (q2 * q3 - q0 * q1)
    c20 = 2.0 * (q1 * q3 - q0 * q2)
    c21 = 2.0 * (q2 * q3 + q0 * q1)
    c22 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    gravity_ecef_nb(y[0], y[1], y[2], ge)
    dy[0], dy[1], dy[2] = y[3], y[4], y[5]
    dy[3] = c00 * f[0] + c01 * f[1] + c02 * f[2] + 2.0 * wie * y[4] + ge[0]
    dy[4] = c10 * f[0] + c11 * f[1] + c12 * f[2] - 2.0 * wie * y[3] + ge[1]
    dy[5] = c20 * f[0] + c21 * f[1] + c22 * f[2] + ge[2]
    a0, a1, a2, a3 = _qmul(q0, q1, q2, q3, 0.0, w[0], w[1], w[2])
    b0, b1, b2, b3 = _qmul(0.0, 0.0, 0.0, wie, q0, q1, q2, q3)
    dy[6], dy[7], dy[8], dy[9] = 0.5 * (a0 - b0), 0.5 * (a1 - b1), 0.5 * (a2 - b2), 0.5 * (a3 - b3)


@njit(cache=True)
def _integrate(dth: np.ndarray, dv: np.ndarray, tau: float, W: np.ndarray, start: np.ndarray,
               size: np.ndarray, y0: np.ndarray, wie: float,
               nsub: int) -> np.ndarray:  # pragma: no cover - compiled
    n = dth.shape[0]
    out = np.empty((n, 10))
    y = y0.copy()
    out[0, :] = y
    nn = 2 * nsub + 1
    wn = np.empty((nn, 3))
    fn = np.empty((nn, 3))
    yt = np.empty(10)
    k1 = np.empty(10)
    k2 = np.empty(10)
    k3 = np.empty(10)
    k4 = np.empty(10)
    ge = np.empty(3)
    h = tau / nsub
    for k in range(1, n):
        st, sz = start[k], size[k]
        off = k - st
        for j in range(nn):
            for a in range(3):
                sw, sf = 0.0, 0.0
                for m in range(sz):
                    c = W[sz, off, j, m]
                    sw += c * dth[st + m, a]
                    sf += c * dv[st + m, a]
                wn[j, a] = sw / tau
                fn[j, a] = sf / tau
        for s in range(nsub):
            j0 = 2 * s
            _deriv(y, wn[j0], fn[j0], wie, k1, ge)
            for i in range(10):
                yt[i] = y[i] + 0.5 * h * k1[i]
            _deriv(yt, wn[j0 + 1], fn[j0 + 1], wie, k2, ge)
            for i in range(10):
                yt[i] = y[i] + 0.5 * h * k2[i]
            _deriv(yt, wn[j0 + 1], fn[j0 + 1], wie, k3, ge)
            for i in range(10):
                yt[i] = y[i] + h * k3[i]
            _deriv(yt, wn[j0 + 2], fn[j0 + 2], wie, k4, ge)
            for i in range(10):
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            qn = math.sqrt(y[6] ** 2 + y[7] ** 2 + y[8] ** 2 + y[9] ** 2)
            for i in range(6, 10):
                y[i] /= qn
        out[k, :] = y
    return out


def _quat(C: Array) -> Array:
    """Unit quaternion (scalar first) of a rotation matrix (Shepperd's branch choice)."""
    t = np.trace(C)
    d = np.array([t, C[0, 0], C[1, 1], C[2, 2]])
    i = int(np.argmax(d))
    if i == 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [0.25 * s, (C[2, 1] - C[1, 2]) / s, (C[0, 2] - C[2, 0]) / s, (C[1, 0] - C[0, 1]) / s]
    elif i == 1:
        s = 2.0 * math.sqrt(1.0 + 2.0 * C[0, 0] - t)
        q = [(C[2, 1] - C[1, 2]) / s, 0.25 * s, (C[0, 1] + C[1, 0]) / s, (C[0, 2] + C[2, 0]) / s]
    elif i == 2:
        s = 2.0 * math.sqrt(1.0 + 2.0 * C[1, 1] - t)
        q = [(C[0, 2] - C[2, 0]) / s, (C[0, 1] + C[1, 0]) / s, 0.25 * s, (C[1, 2] + C[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + 2.0 * C[2, 2] - t)
        q = [(C[1, 0] - C[0, 1]) / s, (C[0, 2] + C[2, 0]) / s, (C[1, 2] + C[2, 1]) / s, 0.25 * s]
    qa = np.array(q, dtype=np.float64)
    out: Array = qa / float(np.linalg.norm(qa))
    return out


def _dcm(q: Array) -> Array:
    q0, q1, q2, q3 = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    C = np.empty((q.shape[0], 3, 3))
    C[:, 0, 0] = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    C[:, 0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    C[:, 0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    C[:, 1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    C[:, 1, 1] = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    C[:, 1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    C[:, 2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    C[:, 2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    C[:, 2, 2] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    return C




def integrate_strapdown(delta_theta_b: Any, delta_v_b: Any, rate_hz: float, r_e0: Any,
                        v_e0: Any, C_eb0: Any, earth_rotation: bool = True, *,
                        breaks: Any = None, substeps: int = 2) -> StrapdownResult:
    """Integrate IMU increments with the ECEF mechanization (eq. 181); 4th-order accurate.

    Parameters
    ----------
    delta_theta_b : array_like, (N, 3)
        Gyro increments ∫ω_ib_b dt, rad; row k covers (t_k − τ_s, t_k], t_k = k τ_s (the
        :class:`~imunoise.simulate.trajectory.Truth` layout). Row 0 ends at the initial epoch:
        it is not integrated, only used as a neighbour of the reconstruction.
    delta_v_b : array_like, (N, 3)
        Accelerometer increments ∫f_b dt, m/s; same layout.
    rate_hz : float
        1/τ_s, Hz (> 0).
    r_e0 : array_like, (3,)
        ECEF position at t_0, m.
    v_e0 : array_like, (3,)
        ECEF velocity relative to the Earth at t_0, m/s.
    C_eb0 : array_like, (3, 3)
        Body → ECEF rotation at t_0 (orthonormal to 1e-9).
    earth_rotation : bool
        Include Earth rotation (Coriolis and −Ω_ie C_eb); False treats ECEF as inertial.
    breaks : array_like of int, optional
        Epoch indices k at which the rates may be discontinuous (``Truth.breaks``): the
        reconstruction never mixes rows ≤ k with rows > k. Default: none (smooth input).
    substeps : int
        RK4 steps per IMU interval (≥ 1). Default 2.

    Returns
    -------
    StrapdownResult
        Position, velocity and attitude at the N epochs t_k (row 0 = the initial state).
    """
    dth = _array("delta_theta_b", delta_theta_b, (-1, 3))
    dv = _array("delta_v_b", delta_v_b, (-1, 3))
    if dv.shape != dth.shape:
        raise InputError(f"delta_v_b: shape {dv.shape} differs from delta_theta_b {dth.shape}")
    n = dth.shape[0]
    if n < 1:
        raise InputError("delta_theta_b: need at least one row")
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, int | float | np.integer |
                                                  np.floating):
        raise InputError(f"rate_hz: expected a number, got {rate_hz!r}")
    rate = float(rate_hz)
    if not (math.isfinite(rate) and rate > 0.0):
        raise InputError(f"rate_hz: must be a finite number > 0, got {rate!r}")
    r0 = _array("r_e0", r_e0, (3,))
    v0 = _array("v_e0", v_e0, (3,))
    C0 = _array("C_eb0", C_eb0, (3, 3))
    if np.max(np.abs(C0.T @ C0 - np.eye(3))) > 1e-9 or np.linalg.det(C0) <= 0.0:
        raise InputError("C_eb0: must be a rotation matrix (orthonormal to 1e-9, det +1)")
    if not isinstance(earth_rotation, bool):
        raise InputError(f"earth_rotation: expected True or False, got {earth_rotation!r}")
    if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer) or substeps < 1:
        raise InputError(f"substeps: expected an integer >= 1, got {substeps!r}")
    if breaks is None:
        b = np.zeros(0, dtype=np.int64)
    else:
        b_arr = np.asarray(breaks)
        if b_arr.dtype.kind not in "iu" or b_arr.ndim > 1:
            raise InputError("breaks: expected a 1-D array of integer epoch indices")
        b = b_arr.astype(np.int64).ravel()
        if b.size and (b.min() < 0 or b.max() >= n):
            raise InputError(f"breaks: indices must lie in [0, {n - 1}]")
    start, size = _stencils(n, b)
    W = _weights(int(substeps))
    y0 = np.concatenate([r0, v0, _quat(C0)])
    wie = OMEGA_EARTH if earth_rotation else 0.0
    out = _integrate(dth, dv, 1.0 / rate, W, start, size, y0, wie, int(substeps))
    return StrapdownResult(time=np.arange(n) / rate, r_e=out[:, 0:3], v_e=out[:, 3:6],
                           C_eb=_dcm(out[:, 6:10]))
