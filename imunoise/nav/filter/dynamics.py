"""Compiled error dynamics, covariance step and Kalman update of the navigation filter (private).

Conventions of :mod:`imunoise.nav.filter.ekf` / :mod:`imunoise.nav.error_model`. numba,
``cache=True``.

* :func:`nav_block` re-implements ``process_noise._nav_matrices`` (the 9 × 9 navigation block of
  F, incl. the gravity gradients) and :func:`fill_fns` the sensor-coupling columns, so that F
  can be rebuilt at the current nominal every covariance step; ``tests/test_nav_ekf.py`` checks
  the result against :func:`imunoise.nav.error_model.error_dynamics` to 1e-12.
* :func:`propagate` is ``P ← Φ P Φᵀ + Qd`` with the trapezoidal rule of
  :func:`imunoise.nav.error_model.discretize` (``Φ = I + FΔt + ½(FΔt)²``,
  ``Qd = ½(Φ G Qc Gᵀ Φᵀ + G Qc Gᵀ)Δt``), evaluated block-wise: the sensor-error rows of F are
  diagonal (GM decay), so only the 9 navigation rows of Φ are dense. :func:`propagate_gm` is the
  same step with the last ``n_exact`` sensor states discretised exactly (first-order
  Gauss-Markov states with no coupling into the navigation rows: the GNSS position errors,
  ``Φ = e^(−Δt/τ)``, ``Qd = q τ/2 (1 − e^(−2Δt/τ))``).
* :func:`kf_update` is the Joseph form ``P ← (I − KH) P (I − KH)ᵀ + K R Kᵀ`` evaluated as
  ``A = P − K(HP)``, ``P ← A − (A Hᵀ)Kᵀ + K R Kᵀ`` (the same product, O(m n²) instead of
  O(n³)), with the χ² innovation gate.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from imunoise.constants import (
    WGS84_A,
    WGS84_E2,
    WGS84_F,
    WGS84_GAMMA_E,
    WGS84_SOMIGLIANA_K,
)
from imunoise.geo.kernels import gravity_and_gradient as grav_grad

__all__ = ["S_ACCEPTED", "S_NUMERICAL", "S_REJECTED", "fill_fns", "grav_grad", "kf_update",
           "nav_block", "propagate", "propagate_gm"]

_A, _E2, _F = WGS84_A, WGS84_E2, WGS84_F
_GE, _K = WGS84_GAMMA_E, WGS84_SOMIGLIANA_K
# update status
S_ACCEPTED, S_REJECTED, S_NUMERICAL = 1, 0, -1


# --------------------------------------------------------------------------- error dynamics




@njit(cache=True)
def nav_block(lat: float, h: float, v: np.ndarray, C: np.ndarray, f_b: np.ndarray, W: float,
              F9: np.ndarray) -> None:  # pragma: no cover - compiled
    """Fill F9 (9, 9): the navigation block of ``process_noise._nav_matrices`` (Earth rate W)."""
    vn, ve, vd = v[0], v[1], v[2]
    s, c = math.sin(lat), math.cos(lat)
    d = 1.0 - _E2 * s * s
    rn = _A / math.sqrt(d)
    rm = _A * (1.0 - _E2) / d**1.5
    rmh, rnh = rm + h, rn + h
    t = s / c
    drn = rn * _E2 * s * c / d
    drm = 3.0 * rm * _E2 * s * c / d
    _, dg_dlat, dg_dh = grav_grad(lat, h)
    ie0, ie2 = -W * s / rmh, -W * c / rmh
    x0 = -ve * drn / (rnh * rnh * rmh)
    y0 = vn * drm / rmh**3
    z0 = -ve * (1.0 / (c * c * rnh) - t * drn / (rnh * rnh)) / rmh
    x2, y2, z2 = ve / rnh**2, -vn / rmh**2, -ve * t / rnh**2
    a0, a1, a2 = 2.0 * ie0 + x0, y0, 2.0 * ie2 + z0
    wx, wy, wz = 2.0 * W * c + ve / rnh, -vn / rmh, -2.0 * W * s - ve * t / rnh
    ix, iy, iz = W * c + ve / rnh, -vn / rmh, -W * s - ve * t / rnh
    f0 = C[0, 0] * f_b[0] + C[0, 1] * f_b[1] + C[0, 2] * f_b[2]
    f1 = C[1, 0] * f_b[0] + C[1, 1] * f_b[1] + C[1, 2] * f_b[2]
    f2 = C[2, 0] * f_b[0] + C[2, 1] * f_b[1] + C[2, 2] * f_b[2]
    k = drn / (rnh * rmh)
    F9[:, :] = 0.0
    F9[0, 0], F9[0, 2], F9[0, 3] = -vd / rmh, vn / rmh, 1.0
    F9[1, 0] = t * ve / rmh - k * ve
    F9[1, 1] = -vd / rnh - t * vn / rmh + k * vn
    F9[1, 2], F9[1, 4] = ve / rnh, 1.0
    F9[2, 5] = 1.0
    F9[3, 0], F9[3, 2] = ve * a2 - vd * a1, ve * z2 - vd * y2
    F9[3, 3], F9[3, 4], F9[3, 5] = vd / rmh, -ve * t / rnh + wz, -wy
    F9[3, 7], F9[3, 8] = f2, -f1
    F9[4, 0], F9[4, 2] = vd * a0 - vn * a2, vd * x2 - vn * z2
    F9[4, 3], F9[4, 4], F9[4, 5] = -wz, (vd + vn * t) / rnh, wx
    F9[4, 6], F9[4, 8] = -f2, f0
    F9[5, 0], F9[5, 2] = vn * a1 - ve * a0 + dg_dlat / rmh, vn * y2 - ve * x2 - dg_dh
    F9[5, 3], F9[5, 4] = -vn / rmh + wy, -ve / rnh - wx
    F9[5, 6], F9[5, 7] = f1, -f0
    F9[6, 0], F9[6, 2], F9[6, 4], F9[6, 7], F9[6, 8] = -(ie0 + x0), -x2, -1.0 / rnh, iz, -iy
    F9[7, 0], F9[7, 2], F9[7, 3], F9[7, 6], F9[7, 8] = -y0, -y2, 1.0 / rmh, -iz, ix
    F9[8, 0], F9[8, 2], F9[8, 4], F9[8, 6], F9[8, 7] = -(ie2 + z0), -z2, t / rnh, iy, -ix


@njit(cache=True)
def fill_fns(C: np.ndarray, f_b: np.ndarray, w_ib: np.ndarray, aidx: np.ndarray,
             aax: np.ndarray, gidx: np.ndarray, gax: np.ndarray, sa0: int, sg0: int,
             Fns: np.ndarray) -> None:  # pragma: no cover - compiled
    """Fill Fns (9, n − 9): δv̇ = C δf, δψ̇ = C δω through the sensor-error states."""
    Fns[:, :] = 0.0
    for j in range(aidx.shape[0]):
        for i in range(3):
            Fns[3 + i, aidx[j] - 9] += C[i, aax[j]]
    for j in range(gidx.shape[0]):
        for i in range(3):
            Fns[6 + i, gidx[j] - 9] += C[i, gax[j]]
    if sa0 >= 0:
        for i in range(3):
            for a in range(3):
                Fns[3 + i, sa0 - 9 + a] = C[i, a] * f_b[a]
    if sg0 >= 0:
        for i in range(3):
            for a in range(3):
                Fns[6 + i, sg0 - 9 + a] = C[i, a] * w_ib[a]


@njit(cache=True)
def propagate(P: np.ndarray, F9: np.ndarray, Fns: np.ndarray, dec: np.ndarray, dt: float,
              Qvv: np.ndarray, Qpp: np.ndarray, qs: np.ndarray, Pnn: np.ndarray,
              Pns: np.ndarray, T: np.ndarray) -> None:  # pragma: no cover - compiled
    """``P ← Φ P Φᵀ + ½(Φ Q Φᵀ + Q)Δt`` with ``Φ = I + FΔt + ½(FΔt)²`` (block form).

    F = [[F9, Fns], [0, diag(dec)]]; Q = G Qc Gᵀ = blockdiag(0₃, Qvv, Qpp, diag(qs)) where
    Qvv = C diag(N_a²) Cᵀ, Qpp = C diag(N_g²) Cᵀ. Work arrays Pnn (9, 9) → Φnn, Pns (9, ns)
    → Φns, T (n, n).
    """
    ns = P.shape[0] - 9
    propagate_gm(P, F9, Fns, dec, dt, Qvv, Qpp, qs, Pnn, Pns, T, 0, np.empty(ns), np.empty(ns))


@njit(cache=True)
def propagate_gm(P: np.ndarray, F9: np.ndarray, Fns: np.ndarray, dec: np.ndarray, dt: float,
                 Qvv: np.ndarray, Qpp: np.ndarray, qs: np.ndarray, Pnn: np.ndarray,
                 Pns: np.ndarray, T: np.ndarray, n_exact: int, phd: np.ndarray,
                 qdd: np.ndarray) -> None:  # pragma: no cover - compiled
    """:func:`propagate` with the last ``n_exact`` sensor states discretised exactly.

    Those states must be first-order Gauss-Markov states ``ẋ = dec·x + w`` (PSD ``qs``) with
    zero columns in Fns (nothing in the navigation error dynamics depends on them), so that Φ
    is block-diagonal: their Φ entry is ``φ = e^(dec Δt)`` and their Qd entry
    ``qs (1 − φ²)/(−2 dec)`` (``qs Δt`` if dec = 0), with no cross terms. The others keep the
    trapezoidal rule (their entries are exactly those of :func:`propagate`). Work arrays phd,
    qdd (n − 9,): the diagonal Φ and Qd of the sensor states.
    """
    n = P.shape[0]
    ns = n - 9
    for k in range(ns):
        e = dec[k] * dt
        if k >= ns - n_exact:
            phd[k] = math.exp(e)
            qdd[k] = (qs[k] * -math.expm1(2.0 * e) / (-2.0 * dec[k]) if dec[k] != 0.0
                      else qs[k] * dt)
        else:
            phd[k] = 1.0 + e + 0.5 * e * e
            qdd[k] = 0.5 * (phd[k] * phd[k] + 1.0) * qs[k] * dt
    # Φnn = I + A + ½A², A = F9 dt
    for i in range(9):
        for j in range(9):
            s = 0.0
            for k in range(9):
                s += F9[i, k] * F9[k, j]
            Pnn[i, j] = F9[i, j] * dt + 0.5 * s * dt * dt
        Pnn[i, i] += 1.0
    # Φns = Ans + ½(Ann Ans + Ans diag(dec dt))
    for i in range(9):
        for j in range(ns):
            s = 0.0
            for k in range(9):
                s += F9[i, k] * Fns[k, j]
            Pns[i, j] = Fns[i, j] * dt + 0.5 * dt * dt * (s + Fns[i, j] * dec[j])
    # T = Φ P
    for i in range(9):
        for j in range(n):
            s = 0.0
            for k in range(9):
                s += Pnn[i, k] * P[k, j]
            for k in range(ns):
                a = Pns[i, k]
                if a != 0.0:
                    s += a * P[9 + k, j]
            T[i, j] = s
    for i in range(ns):
        ph = phd[i]
        for j in range(n):
            T[9 + i, j] = ph * P[9 + i, j]
    # P = T Φᵀ (upper triangle, mirrored)
    for i in range(n):
        for j in range(i, 9):
            s = 0.0
            for k in range(9):
                s += T[i, k] * Pnn[j, k]
            for k in range(ns):
                a = Pns[j, k]
                if a != 0.0:
                    s += T[i, 9 + k] * a
            P[i, j] = s
        for j in range(max(i, 9), n):
            P[i, j] = T[i, j] * phd[j - 9]
    for i in range(n):
        for j in range(i):
            P[i, j] = P[j, i]
    # Qd = ½(Φ Q Φᵀ + Q) dt
    for i in range(9):
        for j in range(i, 9):
            s = 0.0
            for a in range(3):
                for b in range(3):
                    s += Pnn[i, 3 + a] * Qvv[a, b] * Pnn[j, 3 + b]
                    s += Pnn[i, 6 + a] * Qpp[a, b] * Pnn[j, 6 + b]
            for k in range(ns):
                s += Pns[i, k] * qs[k] * Pns[j, k]
            if 3 <= i < 6 and 3 <= j < 6:
                s += Qvv[i - 3, j - 3]
            elif 6 <= i and 6 <= j:
                s += Qpp[i - 6, j - 6]
            P[i, j] += 0.5 * s * dt
            if j != i:
                P[j, i] = P[i, j]
        for k in range(ns - n_exact):  # the exact states have Pns[:, k] = 0: no cross term
            s = 0.5 * Pns[i, k] * qs[k] * phd[k] * dt
            P[i, 9 + k] += s
            P[9 + k, i] += s
    for k in range(ns):
        P[9 + k, 9 + k] += qdd[k]


# --------------------------------------------------------------------------- update


@njit(cache=True)
def kf_update(P: np.ndarray, H: np.ndarray, r: np.ndarray, Rd: np.ndarray, m: int,
              thr: float, dx: np.ndarray, PHt: np.ndarray, S: np.ndarray, L: np.ndarray,
              K: np.ndarray, A: np.ndarray) -> tuple[float, int]:  # pragma: no cover
    """One gated Kalman update with ``r = ẑ − z`` (m,), R = diag(Rd), H (m, n).

    Returns (NIS = rᵀS⁻¹r, status): S_ACCEPTED (P updated, dx = K r), S_REJECTED (NIS > thr:
    nothing changed, dx = 0) or S_NUMERICAL (S not positive definite: nothing changed).
    """
    n = P.shape[0]
    for i in range(n):
        dx[i] = 0.0
        for a in range(m):
            s = 0.0
            for j in range(n):
                h = H[a, j]
                if h != 0.0:
                    s += P[i, j] * h
            PHt[i, a] = s
    for a in range(m):
        for b in range(m):
            s = 0.0
            for j in range(n):
                h = H[a, j]
                if h != 0.0:
                    s += h * PHt[j, b]
            S[a, b] = s
        S[a, a] += Rd[a]
    # Cholesky S = L Lᵀ
    for i in range(m):
        for j in range(i + 1):
            s = S[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if not (s > 0.0):
                    return math.nan, S_NUMERICAL
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    # NIS via y = L⁻¹ r
    y = np.empty(m)
    nis = 0.0
    for i in range(m):
        s = r[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
        nis += y[i] * y[i]
    if not (nis <= thr):
        return nis, S_REJECTED
    # K = PHt S⁻¹ (row by row: S kᵢ = PHtᵢ)
    for i in range(n):
        for a in range(m):
            s = PHt[i, a]
            for k in range(a):
                s -= L[a, k] * y[k]
            y[a] = s / L[a, a]
        for a in range(m - 1, -1, -1):
            s = y[a]
            for k in range(a + 1, m):
                s -= L[k, a] * K[i, k]
            K[i, a] = s / L[a, a]
        s = 0.0
        for a in range(m):
            s += K[i, a] * r[a]
        dx[i] = s
    # Joseph: A = P − K (H P) = P − K PHtᵀ ; P = A − (A Hᵀ) Kᵀ + K R Kᵀ
    for i in range(n):
        for j in range(n):
            s = P[i, j]
            for a in range(m):
                s -= K[i, a] * PHt[j, a]
            A[i, j] = s
    for i in range(n):
        for a in range(m):
            s = 0.0
            for j in range(n):
                h = H[a, j]
                if h != 0.0:
                    s += A[i, j] * h
            PHt[i, a] = s  # reuse: A Hᵀ
    for i in range(n):
        for j in range(i, n):
            s = A[i, j]
            for a in range(m):
                s += -PHt[i, a] * K[j, a] + K[i, a] * Rd[a] * K[j, a]
            P[i, j] = s
    # symmetric in exact arithmetic: mirror the upper triangle
    for i in range(n):
        for j in range(i):
            P[i, j] = P[j, i]
    return nis, S_ACCEPTED
