"""Compiled kernels of the tricycle trajectory generator (numba).

Everything here is the hot inner loop of :mod:`imunoise.simulate.trajectory`; the formulas,
frames and state layout are documented there. Gravity comes from the one compiled geodesy
module, :mod:`imunoise.geo.kernels` (``gravity_ecef``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from imunoise.geo.kernels import gravity_ecef as gravity_ecef_nb

__all__ = [
    "AUX",
    "NAUX",
    "NP",
    "NX",
    "P",
    "X",
    "euler_to_C",
    "rpy_of",
    "run",
]

# ----------------------------------------------------------------------------- layouts
#: State vector layout (name → index). 0-10: dynamic states; 11-20: integrals (reset each step).
X = {
    "x_F": 0, "y_F": 1, "psi": 2, "v_S": 3, "theta_S": 4, "h_x": 5, "h_y": 6,
    "phi": 7, "phi_dot": 8, "theta": 9, "theta_dot": 10,
    "int_omega": 11, "int_f": 14, "dist": 17,
}
NX = 21
NDYN = 11
#: Parameter vector layout.
P = {
    "d_FB": 0, "d_LR": 1, "gamma_v": 2, "gamma_theta": 3, "gamma_h": 4, "c_m": 5,
    "gamma_omega": 6, "zeta": 7, "k_roll": 8, "k_pitch": 9, "lever": 10, "w_ie": 13,
    "r_e0": 16, "C_e0": 19,
}
NP = 28
#: Auxiliary output layout (evaluated at each IMU epoch).
AUX = {
    "r_P": 0, "v_P": 3, "a_P": 6, "omega_0b": 9, "omega_ib_b": 12, "f_b": 15, "psi_dot": 18,
    "theta_L": 19, "theta_R": 20, "wheel_speed": 21, "slip": 25, "a_long": 29, "a_lat": 30,
    "omega_0b_b": 31, "rdot_F": 34,
}
NAUX = 36


# ----------------------------------------------------------------------------- geodesy








# ----------------------------------------------------------------------------- dynamics


@njit(cache=True)
def _rhs(x: np.ndarray, vbar: float, sbar: float, p: np.ndarray, dx: np.ndarray,
         aux: np.ndarray, ge: np.ndarray) -> None:  # pragma: no cover - compiled
    """State derivative ``dx`` (NX,) and epoch outputs ``aux`` (NAUX,) at state ``x``."""
    d_fb, d_lr = p[0], p[1]
    gv, gth, gh, cm, gw, zeta, kr, kp = p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9]
    psi, vs, ths, hx, hy = x[2], x[3], x[4], x[5], x[6]
    phi, phid, th, thd = x[7], x[8], x[9], x[10]
    cps, sps = math.cos(psi), math.sin(psi)
    # eq. 53: first-order lags of speed and steering
    vsd = gv * (vbar - vs)
    thsd = gth * (sbar - ths)
    # eq. 55 in the road plane, computed in road axes first (no cancellation against ψ):
    # w = Rz(ψ)ᵀ ṙ_F = (1 − c_m) u_S v_S + c_m Rz(ψ)ᵀ h, u_S = [cos θ_S, sin θ_S]
    cs, ss = math.cos(ths), math.sin(ths)
    hrx, hry = cps * hx + sps * hy, -sps * hx + cps * hy
    wx = (1.0 - cm) * cs * vs + cm * hrx
    wy = (1.0 - cm) * ss * vs + cm * hry
    rfx, rfy = cps * wx - sps * wy, sps * wx + cps * wy  # ṙ_F in frame 0
    psid = wy / d_fb  # eq. 57, yaw part, rear slip α_B = 0
    hxd = gh * (rfx - hx)  # eq. 54
    hyd = gh * (rfy - hy)
    # eq. 62 in road axes: (1 − c_m)[(ψ̇ + θ̇_S) v_S J u_S + v̇_S u_S] + c_m Rz(ψ)ᵀ ḣ
    q = (psid + thsd) * vs
    a_long = (1.0 - cm) * (-q * ss + vsd * cs) + cm * (cps * hxd + sps * hyd)
    a_lat = (1.0 - cm) * (q * cs + vsd * ss) + cm * (-sps * hxd + cps * hyd)
    afx, afy = cps * a_long - sps * a_lat, sps * a_long + cps * a_lat  # r̈_F in frame 0
    psidd = (a_lat - psid * wx) / d_fb  # time derivative of the yaw formula
    # suspension (damped second order about F)
    sw = math.sqrt(gw)
    phidd = -gw * (phi - kr * a_lat) - 2.0 * zeta * sw * phid
    thdd = -gw * (th + kp * a_long) - 2.0 * zeta * sw * thd
    # attitude C_0b = Rz(ψ) Ry(θ) Rx(φ) (eqs. 2-4)
    cph, sph, cth, sth = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th)
    c00, c01, c02 = cps * cth, cps * sth * sph - sps * cph, cps * sth * cph + sps * sph
    c10, c11, c12 = sps * cth, sps * sth * sph + cps * cph, sps * sth * cph - cps * sph
    c20, c21, c22 = -sth, cth * sph, cth * cph
    # eqs. 5-6: ω_0b = nG(Θ) Θ̇ (frame 0), and its derivative
    g1x, g1y, g1z = cth * cps, cth * sps, -sth
    g2x, g2y = -sps, cps
    wox = g1x * phid + g2x * thd
    woy = g1y * phid + g2y * thd
    woz = g1z * phid + psid
    d1x = -sth * thd * cps - cth * sps * psid
    d1y = -sth * thd * sps + cth * cps * psid
    d1z = -cth * thd
    wdx = g1x * phidd + g2x * thdd + d1x * phid - cps * psid * thd
    wdy = g1y * phidd + g2y * thdd + d1y * phid - sps * psid * thd
    wdz = g1z * phidd + psidd + d1z * phid
    # lever arm ρ = C_0b r_FP; eqs. 60-61
    lx, ly, lz = p[10], p[11], p[12]
    rhx = c00 * lx + c01 * ly + c02 * lz
    rhy = c10 * lx + c11 * ly + c12 * lz
    rhz = c20 * lx + c21 * ly + c22 * lz
    rpx, rpy, rpz = x[0] + rhx, x[1] + rhy, rhz
    vpx = rfx + (woy * rhz - woz * rhy)
    vpy = rfy + (woz * rhx - wox * rhz)
    vpz = wox * rhy - woy * rhx
    # ω × ρ and ω × (ω × ρ)
    ox, oy, oz = woy * rhz - woz * rhy, woz * rhx - wox * rhz, wox * rhy - woy * rhx
    apx = afx + (wdy * rhz - wdz * rhy) + (woy * oz - woz * oy)
    apy = afy + (wdz * rhx - wdx * rhz) + (woz * ox - wox * oz)
    apz = (wdx * rhy - wdy * rhx) + (wox * oy - woy * ox)
    # normal gravity at P's geodetic position, rotated into frame 0
    ce = p[19:28]
    rex = p[16] + ce[0] * rpx + ce[1] * rpy + ce[2] * rpz
    rey = p[17] + ce[3] * rpx + ce[4] * rpy + ce[5] * rpz
    rez = p[18] + ce[6] * rpx + ce[7] * rpy + ce[8] * rpz
    gravity_ecef_nb(rex, rey, rez, ge)
    g0x = ce[0] * ge[0] + ce[3] * ge[1] + ce[6] * ge[2]
    g0y = ce[1] * ge[0] + ce[4] * ge[1] + ce[7] * ge[2]
    g0z = ce[2] * ge[0] + ce[5] * ge[1] + ce[8] * ge[2]
    # specific force in frame 0: r̈_P + 2 ω_ie × ṙ_P − g_0 (Earth-fixed frame, eq. 181)
    ex, ey, ez = p[13], p[14], p[15]
    fx = apx + 2.0 * (ey * vpz - ez * vpy) - g0x
    fy = apy + 2.0 * (ez * vpx - ex * vpz) - g0y
    fz = apz + 2.0 * (ex * vpy - ey * vpx) - g0z
    fbx = c00 * fx + c10 * fy + c20 * fz
    fby = c01 * fx + c11 * fy + c21 * fz
    fbz = c02 * fx + c12 * fy + c22 * fz
    wix, wiy, wiz = wox + ex, woy + ey, woz + ez
    wbx = c00 * wix + c10 * wiy + c20 * wiz
    wby = c01 * wix + c11 * wiy + c21 * wiz
    wbz = c02 * wix + c12 * wiy + c22 * wiz
    # wheels (eqs. 35, 39, 43): centre velocities in the road frame, k_W = w + ψ̇ ẑ × r_FW
    kv = d_lr / (2.0 * d_fb)
    thl = math.atan2(ss, cs - kv * ss)
    thr = math.atan2(ss, cs + kv * ss)
    half = 0.5 * d_lr
    for j in range(4):
        rx = 0.0 if j < 2 else -d_fb
        ry = half if (j % 2) == 0 else -half
        kx = wx - psid * ry
        ky = wy + psid * rx
        if j == 0:
            ux, uy = math.cos(thl), math.sin(thl)
        elif j == 1:
            ux, uy = math.cos(thr), math.sin(thr)
        else:
            ux, uy = 1.0, 0.0
        dot = ux * kx + uy * ky
        cross = ux * ky - uy * kx
        dx[17 + j] = dot
        aux[21 + j] = dot
        # eqs. 45-50, measured from the rolling direction (−u_W when reversing)
        aux[25 + j] = math.atan2(cross if dot >= 0.0 else -cross, abs(dot))
    # derivatives
    dx[0], dx[1], dx[2], dx[3], dx[4] = rfx, rfy, psid, vsd, thsd
    dx[5], dx[6], dx[7], dx[8], dx[9], dx[10] = hxd, hyd, phid, phidd, thd, thdd
    dx[11], dx[12], dx[13] = wbx, wby, wbz
    dx[14], dx[15], dx[16] = fbx, fby, fbz
    # epoch outputs
    aux[0], aux[1], aux[2] = rpx, rpy, rpz
    aux[3], aux[4], aux[5] = vpx, vpy, vpz
    aux[6], aux[7], aux[8] = apx, apy, apz
    aux[9], aux[10], aux[11] = wox, woy, woz
    aux[12], aux[13], aux[14] = wbx, wby, wbz
    aux[15], aux[16], aux[17] = fbx, fby, fbz
    aux[18], aux[19], aux[20] = psid, thl, thr
    aux[29], aux[30] = a_long, a_lat
    aux[31] = c00 * wox + c10 * woy + c20 * woz
    aux[32] = c01 * wox + c11 * woy + c21 * woz
    aux[33] = c02 * wox + c12 * woy + c22 * woz
    aux[34], aux[35] = rfx, rfy


@njit(cache=True)
def run(x0: np.ndarray, vbar: np.ndarray, sbar: np.ndarray, p: np.ndarray, tau: float,
        nsub: int) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                            np.ndarray]:  # pragma: no cover - compiled
    """Integrate the tricycle with RK4 over ``M = len(vbar)`` IMU steps of ``tau`` seconds.

    ``nsub`` RK4 substeps per IMU step. References ``vbar[k]`` (m/s), ``sbar[k]`` (rad) hold on
    [t_k, t_k+1). Returns ``states (M+1, NDYN)`` at the epochs,
    ``inc (M+1, 6)`` [∫ω_ib_b, ∫f_b] over (t_k−1, t_k] (row 0 left zero for the caller),
    ``dist (M+1, 4)`` cumulative wheel distances and ``aux (M+1, NAUX)`` epoch outputs (at
    t_k with the reference of step k, the last epoch with the last reference).
    """
    m = vbar.shape[0]
    hs = tau / nsub
    states = np.empty((m + 1, NDYN))
    inc = np.zeros((m + 1, 6))
    dist = np.zeros((m + 1, 4))
    aux = np.empty((m + 1, NAUX))
    x = np.zeros(NX)
    x[:NDYN] = x0[:NDYN]
    xt = np.empty(NX)
    k1 = np.empty(NX)
    k2 = np.empty(NX)
    k3 = np.empty(NX)
    k4 = np.empty(NX)
    a = np.empty(NAUX)
    ge = np.empty(3)
    d0, d1, d2, d3 = 0.0, 0.0, 0.0, 0.0
    for k in range(m):
        vb, sb = vbar[k], sbar[k]
        states[k, :] = x[:NDYN]
        for i in range(NDYN, NX):
            x[i] = 0.0
        for s in range(nsub):
            _rhs(x, vb, sb, p, k1, a, ge)
            if s == 0:
                aux[k, :] = a
            for i in range(NX):
                xt[i] = x[i] + 0.5 * hs * k1[i]
            _rhs(xt, vb, sb, p, k2, a, ge)
            for i in range(NX):
                xt[i] = x[i] + 0.5 * hs * k2[i]
            _rhs(xt, vb, sb, p, k3, a, ge)
            for i in range(NX):
                xt[i] = x[i] + hs * k3[i]
            _rhs(xt, vb, sb, p, k4, a, ge)
            for i in range(NX):
                x[i] += hs / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            # keep ψ in [−π, π): its rounding stays at ulp(π) however many turns are driven
            if x[2] >= math.pi:
                x[2] -= 2.0 * math.pi
            elif x[2] < -math.pi:
                x[2] += 2.0 * math.pi
        for i in range(6):
            inc[k + 1, i] = x[NDYN + i]
        d0 += x[17]
        d1 += x[18]
        d2 += x[19]
        d3 += x[20]
        dist[k + 1, 0], dist[k + 1, 1], dist[k + 1, 2], dist[k + 1, 3] = d0, d1, d2, d3
    states[m, :] = x[:NDYN]
    last = m - 1 if m > 0 else 0
    _rhs(x, vbar[last] if m > 0 else 0.0, sbar[last] if m > 0 else 0.0, p, k1, a, ge)
    aux[m, :] = a
    return states, inc, dist, aux


# ----------------------------------------------------------------------------- numpy helpers


def euler_to_C(phi: np.ndarray, theta: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Rz(ψ) Ry(θ) Rx(φ), (N, 3, 3) (eqs. 2-4)."""
    cf, sf, ct, st, cp, sp = (np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta),
                              np.cos(psi), np.sin(psi))
    C = np.empty((*phi.shape, 3, 3))
    C[..., 0, 0], C[..., 0, 1] = cp * ct, cp * st * sf - sp * cf
    C[..., 0, 2] = cp * st * cf + sp * sf
    C[..., 1, 0], C[..., 1, 1] = sp * ct, sp * st * sf + cp * cf
    C[..., 1, 2] = sp * st * cf - cp * sf
    C[..., 2, 0], C[..., 2, 1], C[..., 2, 2] = -st, ct * sf, ct * cf
    return C


def rpy_of(C: np.ndarray) -> np.ndarray:
    """[roll, pitch, yaw] of C = Rz(yaw) Ry(pitch) Rx(roll), (N, 3)."""
    return np.stack([np.arctan2(C[..., 2, 1], C[..., 2, 2]),
                     np.arctan2(-C[..., 2, 0], np.hypot(C[..., 0, 0], C[..., 1, 0])),
                     np.arctan2(C[..., 1, 0], C[..., 0, 0])], axis=-1)
