"""Compiled measurement models and the closed-loop reset of the navigation filter (private).

Conventions of :mod:`imunoise.nav.filter.ekf` (NED / body FRD, errors estimated − true, sensor-error
states residual errors of the corrected measurements, φ-angle ``Ĉ_nb = (I + [δψ×]) C_nb``).
Every model writes its *predicted* measurement ``ẑ`` and the Jacobian ``H = ∂ẑ/∂δx`` (rows of
an (m, n) array): the filter forms ``r = ẑ − z = H δx − v`` and estimates ``δx̂ = K r``.
``tests/test_nav_measurements.py`` checks every H against central finite differences.

State layout arrays (built by :func:`imunoise.nav.measurements.state_layout`):
``gidx``/``gax`` the states adding to the gyro error and their axes, ``sg0`` the first gyro
scale-factor state (−1 without), ``skind``/``sax`` the kind (0 accel, 1 gyro, 2 wheel scale) and
axis of every sensor state (index k − 9).

Scalar code, no allocation inside the models (the caller passes work arrays).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from imunoise.constants import WGS84_A, WGS84_E2
from imunoise.geo.kernels import radii_h

__all__ = ["ackermann", "body_point", "gnss_pos", "gnss_vel", "inject", "omega_rows",
           "quat_to_dcm", "rotvec_quat", "wheel_row", "zaru", "zupt"]

_A, _E2 = WGS84_A, WGS84_E2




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
def rotvec_quat(x: float, y: float, z: float
                ) -> tuple[float, float, float, float]:  # pragma: no cover - compiled
    """Unit quaternion of the rotation vector (x, y, z), rad (Taylor series below 1e-2 rad)."""
    t2 = x * x + y * y + z * z
    if t2 < 1e-4:
        c = 1.0 - t2 / 8.0 + t2 * t2 / 384.0
        s = 0.5 - t2 / 48.0 + t2 * t2 / 3840.0
    else:
        t = math.sqrt(t2)
        c = math.cos(0.5 * t)
        s = math.sin(0.5 * t) / t
    return c, s * x, s * y, s * z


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
def ackermann(theta_s: float, wheelbase: float,
              track: float) -> tuple[float, float]:  # pragma: no cover - compiled
    """Exact Ackermann front-wheel angles (θ_L, θ_R), rad, of the centre angle θ_S (eqs. 35, 39).

    ``tan θ_L = sin θ_S/(cos θ_S − k sin θ_S)``, ``tan θ_R = sin θ_S/(cos θ_S + k sin θ_S)``,
    ``k = d_LR/(2 d_FB)``, in the atan2 form (continuous through θ_S = 0, positive left).
    """
    kv = track / (2.0 * wheelbase)
    s, c = math.sin(theta_s), math.cos(theta_s)
    return math.atan2(s, c - kv * s), math.atan2(s, c + kv * s)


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

    ``w = C_bn v_n + ω_eb_b × r`` (eq. 43 of the notes before projection on u_W), with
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
def earth_terms(lat: float, h: float, omega: float, w_ie: np.ndarray,
                dW: np.ndarray) -> None:  # pragma: no cover - compiled
    """ω_ie in NED (rad/s) and its derivative per metre of δN (∂ω_ie/∂L / (R_M + h))."""
    s, c = math.sin(lat), math.cos(lat)
    rmh, _ = radii_h(lat, h)
    w_ie[0], w_ie[1], w_ie[2] = omega * c, 0.0, -omega * s
    dW[0], dW[1], dW[2] = -omega * s / rmh, 0.0, -omega * c / rmh


@njit(cache=True)
def _add_sensor(H: np.ndarray, row: int, u0: float, u1: float, u2: float, Jw: np.ndarray,
                D: np.ndarray) -> None:  # pragma: no cover - compiled
    """H[row] += (uᵀ Jw) D (the δω_ib part through the gyro-error states)."""
    a0 = u0 * Jw[0, 0] + u1 * Jw[1, 0] + u2 * Jw[2, 0]
    a1 = u0 * Jw[0, 1] + u1 * Jw[1, 1] + u2 * Jw[2, 1]
    a2 = u0 * Jw[0, 2] + u1 * Jw[1, 2] + u2 * Jw[2, 2]
    for j in range(9, D.shape[1]):
        H[row, j] += a0 * D[0, j] + a1 * D[1, j] + a2 * D[2, j]


@njit(cache=True)
def gnss_pos(pos: np.ndarray, C: np.ndarray, lever: np.ndarray, sens: np.ndarray, g0: int,
             z: np.ndarray, H: np.ndarray) -> None:  # pragma: no cover - compiled
    """Antenna fix: ẑ = [lat, lon, h] of ``r + C l + ê_g`` (rad, rad, m); H (3, n) per metre NED.

    The lever arm is carried to geodetic coordinates with the radii at the IMU point (its
    curvature terms are of relative size l/R ≈ 1.6e-7 per metre of lever arm and are left out
    of H). H = [I, 0, −[(C l)×], 0 ..., I] in NED metres (the filter scales the geodetic
    innovation to metres with diag(R_M + h, (R_N + h) cos L, −1)). ``g0`` ≥ 0: the GNSS
    position-error states (N, E, D m) start there; their estimate ê_g (``sens[g0 − 9:]``)
    moves the prediction (the fix is the antenna plus the receiver's error, ``δe_g = ê_g −
    e_g``: the last I of H); −1: none.
    """
    rmh, rnh = radii_h(pos[0], pos[2])
    ln0 = C[0, 0] * lever[0] + C[0, 1] * lever[1] + C[0, 2] * lever[2]
    ln1 = C[1, 0] * lever[0] + C[1, 1] * lever[1] + C[1, 2] * lever[2]
    ln2 = C[2, 0] * lever[0] + C[2, 1] * lever[1] + C[2, 2] * lever[2]
    e0 = e1 = e2 = 0.0
    if g0 >= 0:
        e0, e1, e2 = sens[g0 - 9], sens[g0 - 8], sens[g0 - 7]
    z[0] = pos[0] + (ln0 + e0) / rmh
    z[1] = pos[1] + (ln1 + e1) / (rnh * math.cos(pos[0]))
    z[2] = pos[2] - (ln2 + e2)
    H[0:3, :] = 0.0
    for i in range(3):
        H[i, i] = 1.0
        if g0 >= 0:
            H[i, g0 + i] = 1.0
    # −[(C l)×]
    H[0, 7], H[0, 8] = ln2, -ln1
    H[1, 6], H[1, 8] = -ln2, ln0
    H[2, 6], H[2, 7] = ln1, -ln0


@njit(cache=True)
def gnss_vel(pos: np.ndarray, v: np.ndarray, C: np.ndarray, w_ib: np.ndarray,
             lever: np.ndarray, omega: float, gidx: np.ndarray, gax: np.ndarray, sg0: int,
             z: np.ndarray, H: np.ndarray, D: np.ndarray) -> None:  # pragma: no cover
    """Antenna velocity w.r.t. the Earth in NED: ẑ = v + C (ω_eb × l); H (3, n).

    ``δẑ = δv − [(C(ω_eb × l))×]δψ − C[l×]δω_eb`` with ``δω_eb = δω_ib − C_bn[ω_ie×]δψ −
    C_bn ∂ω_ie/∂N δN``.
    """
    w_ie = np.empty(3)
    dW = np.empty(3)
    earth_terms(pos[0], pos[2], omega, w_ie, dW)
    w_eb = np.empty(3)
    for i in range(3):
        w_eb[i] = w_ib[i] - (C[0, i] * w_ie[0] + C[1, i] * w_ie[1] + C[2, i] * w_ie[2])
    zero = np.zeros(3)
    wb = np.empty(3)
    Jv = np.empty((3, 3))
    Jpsi = np.empty((3, 3))
    JN = np.empty(3)
    Jw = np.empty((3, 3))
    # body-point machinery with v = 0 gives ω_eb × l and its ψ, N, ω blocks in body axes
    body_point(C, zero, w_eb, lever, w_ie, dW, wb, Jv, Jpsi, JN, Jw)
    omega_rows(D, gidx, gax, sg0, w_ib)
    H[0:3, :] = 0.0
    for i in range(3):
        a = C[i, 0] * wb[0] + C[i, 1] * wb[1] + C[i, 2] * wb[2]
        z[i] = v[i] + a
        H[i, 3 + i] = 1.0
    # a = C wb: ψ block −[a×] + C Jpsi ; N column C JN ; ω block C Jw
    a0 = C[0, 0] * wb[0] + C[0, 1] * wb[1] + C[0, 2] * wb[2]
    a1 = C[1, 0] * wb[0] + C[1, 1] * wb[1] + C[1, 2] * wb[2]
    a2 = C[2, 0] * wb[0] + C[2, 1] * wb[1] + C[2, 2] * wb[2]
    H[0, 7] += a2
    H[0, 8] += -a1
    H[1, 6] += -a2
    H[1, 8] += a0
    H[2, 6] += a1
    H[2, 7] += -a0
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                s += C[i, k] * Jpsi[k, j]
            H[i, 6 + j] += s
        H[i, 0] += C[i, 0] * JN[0] + C[i, 1] * JN[1] + C[i, 2] * JN[2]
        _add_sensor(H, i, C[i, 0], C[i, 1], C[i, 2], Jw, D)


@njit(cache=True)
def wheel_row(pos: np.ndarray, v: np.ndarray, C: np.ndarray, w_ib: np.ndarray,
              w_eb_mean: np.ndarray, cv_mean: np.ndarray, r: np.ndarray, u: np.ndarray,
              omega: float, gidx: np.ndarray, gax: np.ndarray, sg0: int, eps_idx: int,
              eps: float, H: np.ndarray, row: int, D: np.ndarray) -> float:  # pragma: no cover
    """One wheel speed (eq. 43): returns ẑ = uᵀ(mean C_bn v + mean ω_eb × r)/(1 + ε); H[row].

    ``cv_mean``/``w_eb_mean`` (3,) are the interval means of C_bn v_n and ω̂_eb_b (pass the
    instantaneous values for a point measurement). The Jacobian is evaluated at the current
    nominal (the end of the interval): δẑ = uᵀ δw /(1 + ε) − ẑ/(1 + ε) δε (ε: tyre-radius scale
    error of the wheel, state ``eps_idx``; −1 without).
    """
    w_ie = np.empty(3)
    dW = np.empty(3)
    earth_terms(pos[0], pos[2], omega, w_ie, dW)
    w_eb = np.empty(3)
    for i in range(3):
        w_eb[i] = w_ib[i] - (C[0, i] * w_ie[0] + C[1, i] * w_ie[1] + C[2, i] * w_ie[2])
    wb = np.empty(3)
    Jv = np.empty((3, 3))
    Jpsi = np.empty((3, 3))
    JN = np.empty(3)
    Jw = np.empty((3, 3))
    body_point(C, v, w_eb, r, w_ie, dW, wb, Jv, Jpsi, JN, Jw)
    omega_rows(D, gidx, gax, sg0, w_ib)
    m0 = cv_mean[0] + w_eb_mean[1] * r[2] - w_eb_mean[2] * r[1]
    m1 = cv_mean[1] + w_eb_mean[2] * r[0] - w_eb_mean[0] * r[2]
    m2 = cv_mean[2] + w_eb_mean[0] * r[1] - w_eb_mean[1] * r[0]
    k = 1.0 / (1.0 + eps)
    zp = (u[0] * m0 + u[1] * m1 + u[2] * m2) * k
    H[row, :] = 0.0
    for j in range(3):
        H[row, 3 + j] = k * (u[0] * Jv[0, j] + u[1] * Jv[1, j] + u[2] * Jv[2, j])
        H[row, 6 + j] = k * (u[0] * Jpsi[0, j] + u[1] * Jpsi[1, j] + u[2] * Jpsi[2, j])
    H[row, 0] = k * (u[0] * JN[0] + u[1] * JN[1] + u[2] * JN[2])
    _add_sensor(H, row, k * u[0], k * u[1], k * u[2], Jw, D)
    if eps_idx >= 0:
        H[row, eps_idx] += -zp * k
    return float(zp)


@njit(cache=True)
def zupt(v: np.ndarray, z: np.ndarray, H: np.ndarray) -> None:  # pragma: no cover - compiled
    """Zero velocity: ẑ = v_n (m/s), H = [0, I, 0 ...]."""
    H[0:3, :] = 0.0
    for i in range(3):
        z[i] = v[i]
        H[i, 3 + i] = 1.0


@njit(cache=True)
def zaru(pos: np.ndarray, C: np.ndarray, w_ib_mean: np.ndarray, omega: float,
         gidx: np.ndarray, gax: np.ndarray, sg0: int, z: np.ndarray, H: np.ndarray,
         D: np.ndarray) -> None:  # pragma: no cover - compiled
    """Zero angular rate w.r.t. the Earth: ẑ = ω̂_eb_b = ω̂_ib − C_bn ω_ie (rad/s), H (3, n).

    ``δẑ = δω_ib − C_bn[ω_ie×]δψ − C_bn ∂ω_ie/∂N δN``.
    """
    w_ie = np.empty(3)
    dW = np.empty(3)
    earth_terms(pos[0], pos[2], omega, w_ie, dW)
    omega_rows(D, gidx, gax, sg0, w_ib_mean)
    H[0:3, :] = 0.0
    for i in range(3):
        z[i] = w_ib_mean[i] - (C[0, i] * w_ie[0] + C[1, i] * w_ie[1] + C[2, i] * w_ie[2])
        # −C_bn [ω_ie×]: row i = −Σ_k C[k, i] [ω_ie×][k, :]
        H[i, 6] = -(C[1, i] * w_ie[2] - C[2, i] * w_ie[1])
        H[i, 7] = -(-C[0, i] * w_ie[2] + C[2, i] * w_ie[0])
        H[i, 8] = -(C[0, i] * w_ie[1] - C[1, i] * w_ie[0])
        H[i, 0] = -(C[0, i] * dW[0] + C[1, i] * dW[1] + C[2, i] * dW[2])
        for j in range(9, H.shape[1]):
            H[i, j] = D[i, j]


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
    fa = np.ones(3)
    fg = np.ones(3)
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
