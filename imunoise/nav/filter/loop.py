"""Compiled loop of the navigation filter (private; the model is documented in :mod:`.ekf`).

:func:`run` is the whole filter over the IMU epochs, one numba function (``cache=True``):
corrected-increment mechanization (:func:`imunoise.nav.mechanization.mech_step`), covariance steps
(:mod:`._dynamics`), the measurement updates (:mod:`._meas`) with closed-loop resets, the
heading reset from the GNSS course, and the decimated output. With GNSS position-error states
(``icfg[I_G0] >= 0``: the last three states) their driving PSD follows the σ of the most recent
fix (``qs = −2 dec · fraction · σ²``) and they are discretised exactly (``propagate_gm``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from imunoise.nav.filter import kernels as _meas
from imunoise.nav.filter.dynamics import (
    S_ACCEPTED,
    S_NUMERICAL,
    S_REJECTED,
    fill_fns,
    kf_update,
    nav_block,
    propagate_gm,
)
from imunoise.nav.mechanization import mech_step

__all__ = ["N_FCFG", "N_ICFG", "N_KINDS", "S_ACCEPTED", "S_NUMERICAL", "S_REJECTED", "run"]

# float configuration slots (fcfg)
F_WHEEL_SIG, F_NHC_SY, F_NHC_SZ, F_ZUPT_SIG, F_ZARU_SIG = 0, 1, 2, 3, 4
F_WHEELBASE, F_TRACK, F_HEAD_VMIN, F_HEAD_MARGIN, F_OMEGA, F_STEER_VMIN = 5, 6, 7, 8, 9, 10
F_STATIC_V = 11
F_GNSS_FRAC, F_GNSS_WHITE = 12, 13  # correlated fraction of the fix variance; white fraction in R
N_FCFG = 14
# integer configuration slots (icfg)
I_COV_EVERY, I_NHC_EVERY, I_ZUPT_EVERY, I_WHEEL_MODE, I_NHC, I_ZUPT = 0, 1, 2, 3, 4, 5
I_GVEL, I_PENDING, I_EARTH = 6, 7, 8
I_G0 = 9  # first GNSS position-error state (−1: none)
N_ICFG = 10
# wheel modes
W_NONE, W_REAR, W_FOUR, W_FOUR_STEER = 0, 1, 2, 3
# measurement kinds (update log)
K_GNSS_POS, K_GNSS_VEL, K_WHEELS, K_NHC, K_ZUPT, K_ZARU = 0, 1, 2, 3, 4, 5
N_KINDS = 6


# --------------------------------------------------------------------------- the loop


@njit(cache=True)
def _inject_keep_means(pos: np.ndarray, v: np.ndarray, q: np.ndarray, sens: np.ndarray,
                       dx: np.ndarray, skind: np.ndarray, sax: np.ndarray, sa0: int, sg0: int,
                       gidx: np.ndarray, gax: np.ndarray, zacc: np.ndarray, zacc_t: float,
                       acc_w: np.ndarray, span: float) -> None:  # pragma: no cover
    """``_meas.inject``, then re-correct the open interval sums for the new gyro bias.

    The ZARU window sum ``zacc`` (over ``zacc_t`` s) and the wheel interval sum ``acc_w`` (over
    ``span`` s) hold gyro increments corrected with the bias estimate of their time; an update
    that moves the total gyro bias by Δb must move them by −Δb·duration, or the next ZARU /
    wheel residual "confirms" the bias of the previous update (a wheel update at standstill
    then locks a wrong bias and every later ZARU is rejected). Scale-factor changes (ins21)
    are second order here and not re-applied.
    """
    b0 = np.zeros(3)
    for j in range(gidx.shape[0]):
        b0[gax[j]] += sens[gidx[j] - 9]
    _meas.inject(pos, v, q, sens, dx, skind, sax, sa0, sg0)
    for j in range(gidx.shape[0]):
        b0[gax[j]] -= sens[gidx[j] - 9]
    for i in range(3):  # b0 now holds −Δb
        zacc[i] += b0[i] * zacc_t
        acc_w[i] += b0[i] * span


@njit(cache=True)
def _record(io: int, tk: float, pos: np.ndarray, v: np.ndarray, q: np.ndarray,
            sens: np.ndarray, P: np.ndarray, aidx: np.ndarray, aax: np.ndarray,
            gidx: np.ndarray, gax: np.ndarray, g0: int, flag: int, out_t: np.ndarray,
            out_nav: np.ndarray, out_sens: np.ndarray, out_pd: np.ndarray,
            out_blk: np.ndarray, out_bvar: np.ndarray,
            out_flag: np.ndarray) -> None:  # pragma: no cover - compiled
    out_t[io] = tk
    out_nav[io, 0:3] = pos
    out_nav[io, 3:6] = v
    out_nav[io, 6:10] = q
    out_sens[io] = sens
    n = P.shape[0]
    for i in range(n):
        out_pd[io, i] = P[i, i]
    for b in range(3):
        for i in range(3):
            for j in range(3):
                out_blk[io, b, i, j] = P[3 * b + i, 3 * b + j]
    if g0 >= 0:  # the GNSS position-error block
        for i in range(3):
            for j in range(3):
                out_blk[io, 3, i, j] = P[g0 + i, g0 + j]
    out_bvar[io, :] = 0.0
    for j in range(aidx.shape[0]):
        for m in range(aidx.shape[0]):
            if aax[j] == aax[m]:
                out_bvar[io, aax[j]] += P[aidx[j], aidx[m]]
    for j in range(gidx.shape[0]):
        for m in range(gidx.shape[0]):
            if gax[j] == gax[m]:
                out_bvar[io, 3 + gax[j]] += P[gidx[j], gidx[m]]
    out_flag[io] = flag


@njit(cache=True)
def _wrap(a: float) -> float:  # pragma: no cover - compiled
    return math.pi - (math.pi - a) % (2.0 * math.pi)


@njit(cache=True)
def _rotate_yaw(P: np.ndarray, v: np.ndarray, q: np.ndarray,
                d: float) -> None:  # pragma: no cover - compiled
    """Turn attitude and velocity by d (rad) about Down; rotate the v and ψ blocks of P."""
    c, s = math.cos(d), math.sin(d)
    _meas.qmul_left(math.cos(0.5 * d), 0.0, 0.0, math.sin(0.5 * d), q)
    v0, v1 = v[0], v[1]
    v[0], v[1] = c * v0 - s * v1, s * v0 + c * v1
    n = P.shape[0]
    for b in (3, 6):
        for j in range(n):
            a0, a1 = P[b, j], P[b + 1, j]
            P[b, j], P[b + 1, j] = c * a0 - s * a1, s * a0 + c * a1
        for i in range(n):
            a0, a1 = P[i, b], P[i, b + 1]
            P[i, b], P[i, b + 1] = c * a0 - s * a1, s * a0 + c * a1


@njit(cache=True)
def run(t: np.ndarray, dth: np.ndarray, dvl: np.ndarray, k0: int, pos: np.ndarray,
        v: np.ndarray, q: np.ndarray, sens: np.ndarray, P: np.ndarray, aidx: np.ndarray,
        aax: np.ndarray, gidx: np.ndarray, gax: np.ndarray, dec: np.ndarray,
        skind: np.ndarray, sax: np.ndarray, sa0: int, sg0: int, qs: np.ndarray,
        qa: np.ndarray, qg: np.ndarray, wst: np.ndarray, g_t: np.ndarray, g_lla: np.ndarray,
        g_var: np.ndarray, g_v: np.ndarray, g_vvar: np.ndarray, g_hasv: int, g_start: int,
        w_t: np.ndarray, w_dt: np.ndarray, w_spd: np.ndarray, w_steer: np.ndarray,
        w_used: np.ndarray, w_start: int, static: np.ndarray, lev_g: np.ndarray,
        lev_w: np.ndarray, lev_nhc: np.ndarray, fcfg: np.ndarray, icfg: np.ndarray,
        chi2: np.ndarray, out_k: np.ndarray, n_log: int) -> tuple[Any, ...]:  # pragma: no cover
    """The filter loop (see :mod:`imunoise.nav.filter.ekf`); the nominal and P are updated in
    place."""
    n = P.shape[0]
    ns = n - 9
    N = t.shape[0]
    no = out_k.shape[0]
    out_t = np.empty(no)
    out_nav = np.empty((no, 10))
    out_sens = np.empty((no, ns))
    out_pd = np.empty((no, n))
    out_blk = np.zeros((no, 4, 3, 3))
    out_bvar = np.empty((no, 6))
    out_flag = np.zeros(no, dtype=np.int8)
    log_t = np.empty(n_log)
    log_kind = np.empty(n_log, dtype=np.int8)
    log_nis = np.empty(n_log)
    log_dof = np.empty(n_log, dtype=np.int8)
    log_st = np.empty(n_log, dtype=np.int8)
    nlog = 0
    skipped = np.zeros(N_KINDS, dtype=np.int64)
    t_heading = math.nan
    # work arrays
    C = np.empty((3, 3))
    F9 = np.empty((9, 9))
    Fns = np.empty((9, ns))
    Pnn = np.empty((9, 9))
    Pns = np.empty((9, ns))
    T = np.empty((n, n))
    Qvv = np.empty((3, 3))
    Qpp = np.empty((3, 3))
    H = np.zeros((4, n))
    z = np.zeros(4)
    r = np.zeros(4)
    Rd = np.zeros(4)
    dx = np.zeros(n)
    PHt = np.zeros((n, 4))
    S = np.zeros((4, 4))
    Lc = np.zeros((4, 4))
    K = np.zeros((n, 4))
    A = np.empty((n, n))
    D = np.zeros((3, n))
    zero3 = np.zeros(3)
    prev_dth = np.zeros(3)
    prev_dv = np.zeros(3)
    dth_c = np.zeros(3)
    dv_c = np.zeros(3)
    ba = np.zeros(3)
    bg = np.zeros(3)
    cov_dth = np.zeros(3)
    cov_dv = np.zeros(3)
    f_m = np.zeros(3)
    w_m = np.zeros(3)
    acc_cv = np.zeros(3)
    acc_w = np.zeros(3)
    cv_prev = np.zeros(3)
    cv = np.zeros(3)
    zacc = np.zeros(3)
    w_ib = np.zeros(3)
    w_eb = np.zeros(3)
    w_ie = np.zeros(3)
    dW = np.zeros(3)
    u = np.zeros(3)
    wm = np.zeros(3)
    cvm = np.zeros(3)
    cov_dt = 0.0
    cov_count = 0
    zacc_t = 0.0
    W = fcfg[F_OMEGA]
    earth = icfg[I_EARTH] != 0
    pending = icfg[I_PENDING] != 0
    wmode = icfg[I_WHEEL_MODE]
    g0 = icfg[I_G0]
    n_ex = 3 if g0 >= 0 else 0
    qsl = qs.copy()  # the GNSS error states' entries follow the latest fix
    phd = np.empty(ns)
    qdd = np.empty(ns)
    g_white = fcfg[F_GNSS_WHITE] if g0 >= 0 else 1.0
    n_g, n_w = g_t.shape[0], w_t.shape[0]
    ig, iw, io = g_start, w_start, 0
    acc_t0 = t[k0]
    _meas.quat_to_dcm(q, C)
    for i in range(3):
        cv_prev[i] = C[0, i] * v[0] + C[1, i] * v[1] + C[2, i] * v[2]
    if pending:
        for j in range(n):
            P[8, j] = 0.0
            P[j, 8] = 0.0
    if no > 0 and out_k[0] == k0:
        _record(0, t[k0], pos, v, q, sens, P, aidx, aax, gidx, gax, g0, 0 if pending else 1,
                out_t, out_nav, out_sens, out_pd, out_blk, out_bvar, out_flag)
        io = 1
    for k in range(k0 + 1, N):
        dt = t[k] - t[k - 1]
        half = 0.5 * dt
        tk = t[k]
        # ---- corrected increments and mechanization
        ba[:] = 0.0
        bg[:] = 0.0
        for j in range(aidx.shape[0]):
            ba[aax[j]] += sens[aidx[j] - 9]
        for j in range(gidx.shape[0]):
            bg[gax[j]] += sens[gidx[j] - 9]
        for i in range(3):
            sa = sens[sa0 - 9 + i] if sa0 >= 0 else 0.0
            sg = sens[sg0 - 9 + i] if sg0 >= 0 else 0.0
            dv_c[i] = (dvl[k, i] - ba[i] * dt) / (1.0 + sa)
            dth_c[i] = (dth[k, i] - bg[i] * dt) / (1.0 + sg)
        if k == k0 + 1:
            mech_step(pos, v, q, dth_c, dv_c, zero3, zero3, dt, earth)
        else:
            mech_step(pos, v, q, dth_c, dv_c, prev_dth, prev_dv, dt, earth)
        prev_dth[:] = dth_c
        prev_dv[:] = dv_c
        for j in range(ns):
            if dec[j] != 0.0:
                sens[j] *= math.exp(dec[j] * dt)
        # ---- accumulators (covariance step, wheel interval means, ZARU window)
        cov_dt += dt
        cov_count += 1
        for i in range(3):
            cov_dth[i] += dth_c[i]
            cov_dv[i] += dv_c[i]
            w_ib[i] = dth_c[i] / dt
        _meas.quat_to_dcm(q, C)
        _meas.earth_terms(pos[0], pos[2], W, w_ie, dW)
        for i in range(3):
            cv[i] = C[0, i] * v[0] + C[1, i] * v[1] + C[2, i] * v[2]
            acc_cv[i] += 0.5 * dt * (cv_prev[i] + cv[i])
            cie = C[0, i] * w_ie[0] + C[1, i] * w_ie[1] + C[2, i] * w_ie[2]
            acc_w[i] += dth_c[i] - dt * cie
            w_eb[i] = w_ib[i] - cie
        # static: the detector's flag, and the nominal speed consistent with standstill
        # (|v̂| ≤ threshold + 3σ_v; an IMU-only detector cannot tell constant velocity)
        st = static[k] != 0
        if st:
            sv = math.sqrt(max(P[3, 3] + P[4, 4] + P[5, 5], 0.0))
            speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            st = speed <= fcfg[F_STATIC_V] + 3.0 * sv
        if st:
            for i in range(3):
                zacc[i] += dth_c[i]
            zacc_t += dt
        else:
            zacc[:] = 0.0
            zacc_t = 0.0
        # ---- what is due at this epoch
        g_due = ig < n_g and g_t[ig] <= tk + half
        w_due = iw < n_w and w_t[iw] <= tk + half
        nhc_due = icfg[I_NHC] != 0 and not st and (k - k0) % icfg[I_NHC_EVERY] == 0
        zupt_due = icfg[I_ZUPT] != 0 and st and (k - k0) % icfg[I_ZUPT_EVERY] == 0
        if cov_count >= icfg[I_COV_EVERY] or g_due or w_due or nhc_due or zupt_due:
            for i in range(3):
                f_m[i] = cov_dv[i] / cov_dt
                w_m[i] = cov_dth[i] / cov_dt
            nav_block(pos[0], pos[2], v, C, f_m, W, F9)
            fill_fns(C, f_m, w_m, aidx, aax, gidx, gax, sa0, sg0, Fns)
            for i in range(3):
                for j in range(3):
                    a = 0.0
                    b = 0.0
                    for m in range(3):
                        a += C[i, m] * qa[m] * C[j, m]
                        b += C[i, m] * qg[m] * C[j, m]
                    Qvv[i, j] = a
                    Qpp[i, j] = b
            propagate_gm(P, F9, Fns, dec, cov_dt, Qvv, Qpp, qsl, Pnn, Pns, T, n_ex, phd, qdd)
            if pending:
                for j in range(n):
                    P[8, j] = 0.0
                    P[j, 8] = 0.0
            cov_dt = 0.0
            cov_count = 0
            cov_dth[:] = 0.0
            cov_dv[:] = 0.0
        # ---- wheel speeds: mean over (t_j − Δt_j, t_j]
        if w_due:
            j = iw
            if acc_t0 > w_t[j] - w_dt[j] + half or wmode == W_NONE:
                skipped[K_WHEELS] += 1
            else:
                span = tk - acc_t0
                for i in range(3):
                    cvm[i] = acc_cv[i] / span
                    wm[i] = acc_w[i] / span
                th = 0.0
                if wmode == W_FOUR_STEER:
                    th = w_steer[j]
                elif wmode == W_FOUR:
                    rb0 = 0.5 * (lev_w[2, 0] + lev_w[3, 0])
                    rb1 = 0.5 * (lev_w[2, 1] + lev_w[3, 1])
                    rb2 = 0.5 * (lev_w[2, 2] + lev_w[3, 2])
                    vb = cvm[0] + wm[1] * rb2 - wm[2] * rb1
                    if abs(vb) > fcfg[F_STEER_VMIN]:
                        th = math.atan(fcfg[F_WHEELBASE] * (-wm[2]) / vb)
                    _ = rb0
                thl, thr = _meas.ackermann(th, fcfg[F_WHEELBASE], fcfg[F_TRACK])
                m = 0
                for wi in range(4):
                    if w_used[wi] == 0:
                        continue
                    if wi == 0:
                        u[0], u[1], u[2] = math.cos(thl), -math.sin(thl), 0.0
                    elif wi == 1:
                        u[0], u[1], u[2] = math.cos(thr), -math.sin(thr), 0.0
                    else:
                        u[0], u[1], u[2] = 1.0, 0.0, 0.0
                    ei = wst[wi]
                    eps = sens[ei - 9] if ei >= 0 else 0.0
                    zp = _meas.wheel_row(pos, v, C, w_ib, wm, cvm, lev_w[wi], u, W, gidx, gax,
                                         sg0, ei, eps, H, m, D)
                    r[m] = zp - w_spd[j, wi]
                    Rd[m] = fcfg[F_WHEEL_SIG] ** 2
                    m += 1
                nis, stt = kf_update(P, H, r, Rd, m, chi2[m], dx, PHt, S, Lc, K, A)
                if stt == S_ACCEPTED:
                    _inject_keep_means(pos, v, q, sens, dx, skind, sax, sa0, sg0, gidx, gax,
                                       zacc, zacc_t, acc_w, tk - acc_t0)
                    _meas.quat_to_dcm(q, C)
                if nlog < n_log:
                    log_t[nlog], log_kind[nlog], log_nis[nlog] = tk, K_WHEELS, nis
                    log_dof[nlog], log_st[nlog] = m, stt
                    nlog += 1
            iw += 1
            while iw < n_w and w_t[iw] <= tk + half:  # faster than the IMU: not usable
                skipped[K_WHEELS] += 1
                iw += 1
            acc_cv[:] = 0.0
            acc_w[:] = 0.0
            acc_t0 = tk
        # ---- non-holonomic constraint at the chosen vehicle point
        if nhc_due:
            for i in range(3):
                cvm[i] = C[0, i] * v[0] + C[1, i] * v[1] + C[2, i] * v[2]
                w_eb[i] = w_ib[i] - (C[0, i] * w_ie[0] + C[1, i] * w_ie[1] + C[2, i] * w_ie[2])
            for m in range(2):
                u[0], u[1], u[2] = 0.0, 1.0 - m, float(m)
                zp = _meas.wheel_row(pos, v, C, w_ib, w_eb, cvm, lev_nhc, u, W, gidx, gax, sg0,
                                     -1, 0.0, H, m, D)
                r[m] = zp
                Rd[m] = fcfg[F_NHC_SY] ** 2 if m == 0 else fcfg[F_NHC_SZ] ** 2
            nis, stt = kf_update(P, H, r, Rd, 2, chi2[2], dx, PHt, S, Lc, K, A)
            if stt == S_ACCEPTED:
                _inject_keep_means(pos, v, q, sens, dx, skind, sax, sa0, sg0, gidx, gax,
                                   zacc, zacc_t, acc_w, tk - acc_t0)
                _meas.quat_to_dcm(q, C)
            if nlog < n_log:
                log_t[nlog], log_kind[nlog], log_nis[nlog] = tk, K_NHC, nis
                log_dof[nlog], log_st[nlog] = 2, stt
                nlog += 1
        # ---- ZUPT and ZARU when static
        if zupt_due:
            _meas.zupt(v, z, H)
            for i in range(3):
                r[i] = z[i]
                Rd[i] = fcfg[F_ZUPT_SIG] ** 2
            nis, stt = kf_update(P, H, r, Rd, 3, chi2[3], dx, PHt, S, Lc, K, A)
            if stt == S_ACCEPTED:
                _inject_keep_means(pos, v, q, sens, dx, skind, sax, sa0, sg0, gidx, gax,
                                   zacc, zacc_t, acc_w, tk - acc_t0)
                _meas.quat_to_dcm(q, C)
            if nlog < n_log:
                log_t[nlog], log_kind[nlog], log_nis[nlog] = tk, K_ZUPT, nis
                log_dof[nlog], log_st[nlog] = 3, stt
                nlog += 1
            if zacc_t > 0.0:
                for i in range(3):
                    wm[i] = zacc[i] / zacc_t
                _meas.zaru(pos, C, wm, W, gidx, gax, sg0, z, H, D)
                for i in range(3):
                    r[i] = z[i]
                    Rd[i] = qg[i] / zacc_t + fcfg[F_ZARU_SIG] ** 2
                nis, stt = kf_update(P, H, r, Rd, 3, chi2[3], dx, PHt, S, Lc, K, A)
                if stt == S_ACCEPTED:
                    _inject_keep_means(pos, v, q, sens, dx, skind, sax, sa0, sg0, gidx, gax,
                                       zacc, zacc_t, acc_w, tk - acc_t0)
                    _meas.quat_to_dcm(q, C)
                if nlog < n_log:
                    log_t[nlog], log_kind[nlog], log_nis[nlog] = tk, K_ZARU, nis
                    log_dof[nlog], log_st[nlog] = 3, stt
                    nlog += 1
            zacc[:] = 0.0
            zacc_t = 0.0
        # ---- GNSS position (and velocity) of the antenna
        if g_due:
            j = ig
            if pending:
                gh = math.hypot(g_v[j, 0], g_v[j, 1])
                ok = g_hasv != 0 and not st and gh >= fcfg[F_HEAD_VMIN]
                if ok:
                    for i in range(3):
                        w_eb[i] = w_ib[i] - (C[0, i] * w_ie[0] + C[1, i] * w_ie[1]
                                             + C[2, i] * w_ie[2])
                    a0 = w_eb[1] * lev_g[2] - w_eb[2] * lev_g[1]
                    a1 = w_eb[2] * lev_g[0] - w_eb[0] * lev_g[2]
                    a2 = w_eb[0] * lev_g[1] - w_eb[1] * lev_g[0]
                    van = v[0] + C[0, 0] * a0 + C[0, 1] * a1 + C[0, 2] * a2
                    vae = v[1] + C[1, 0] * a0 + C[1, 1] * a1 + C[1, 2] * a2
                    ok = math.hypot(van, vae) > 0.3 * fcfg[F_HEAD_VMIN]
                if ok:
                    d = _wrap(math.atan2(g_v[j, 1], g_v[j, 0]) - math.atan2(vae, van))
                    _rotate_yaw(P, v, q, d)
                    _meas.quat_to_dcm(q, C)
                    # position and velocity from the fix (lever arm with the new attitude)
                    rmh, rnh = _meas.radii_h(g_lla[j, 0], g_lla[j, 2])
                    for i in range(3):
                        z[i] = C[i, 0] * lev_g[0] + C[i, 1] * lev_g[1] + C[i, 2] * lev_g[2]
                        if g0 >= 0:  # the fix minus the receiver-error estimate
                            z[i] += sens[g0 - 9 + i]
                    pos[0] = g_lla[j, 0] - z[0] / rmh
                    pos[1] = g_lla[j, 1] - z[1] / (rnh * math.cos(g_lla[j, 0]))
                    pos[2] = g_lla[j, 2] + z[2]
                    for i in range(3):
                        v[i] = g_v[j, i] - (C[i, 0] * a0 + C[i, 1] * a1 + C[i, 2] * a2)
                    for i in (0, 1, 2, 3, 4, 5, 8):
                        for jj in range(n):
                            P[i, jj] = 0.0
                            P[jj, i] = 0.0
                    for i in range(3):
                        P[i, i] = g_var[j, i]
                        P[3 + i, 3 + i] = g_vvar[j, i]
                    if g0 >= 0:
                        # δr = −δe_g + white: P_r· = −P_g·, P_rr = P_gg + white part of R
                        for i in range(3):
                            for jj in range(3, n):
                                P[i, jj] = -P[g0 + i, jj]
                                P[jj, i] = P[i, jj]
                        for i in range(3):
                            for jj in range(3):
                                P[i, jj] = P[g0 + i, g0 + jj]
                            P[i, i] += g_white * g_var[j, i]
                    sv2 = 0.5 * (g_vvar[j, 0] + g_vvar[j, 1])
                    P[8, 8] = sv2 / (gh * gh) + fcfg[F_HEAD_MARGIN] ** 2
                    pending = False
                    t_heading = tk
                else:
                    skipped[K_GNSS_POS] += 1
                    if g_hasv != 0 and icfg[I_GVEL] != 0:
                        skipped[K_GNSS_VEL] += 1
            else:
                _meas.gnss_pos(pos, C, lev_g, sens, g0, z, H)
                rmh, rnh = _meas.radii_h(pos[0], pos[2])
                cl = math.cos(pos[0])
                dtg = g_t[j] - tk  # extrapolate the prediction to the fix time
                z[0] += v[0] * dtg / rmh
                z[1] += v[1] * dtg / (rnh * cl)
                z[2] -= v[2] * dtg
                r[0] = (z[0] - g_lla[j, 0]) * rmh
                r[1] = _wrap(z[1] - g_lla[j, 1]) * rnh * cl
                r[2] = -(z[2] - g_lla[j, 2])
                for i in range(3):
                    Rd[i] = g_white * g_var[j, i]
                nis, stt = kf_update(P, H, r, Rd, 3, chi2[3], dx, PHt, S, Lc, K, A)
                if stt == S_ACCEPTED:
                    _inject_keep_means(pos, v, q, sens, dx, skind, sax, sa0, sg0, gidx, gax,
                                       zacc, zacc_t, acc_w, tk - acc_t0)
                    _meas.quat_to_dcm(q, C)
                if nlog < n_log:
                    log_t[nlog], log_kind[nlog], log_nis[nlog] = tk, K_GNSS_POS, nis
                    log_dof[nlog], log_st[nlog] = 3, stt
                    nlog += 1
                if g_hasv != 0 and icfg[I_GVEL] != 0:
                    _meas.gnss_vel(pos, v, C, w_ib, lev_g, W, gidx, gax, sg0, z, H, D)
                    for i in range(3):
                        r[i] = z[i] - g_v[j, i]
                        Rd[i] = g_vvar[j, i]
                    nis, stt = kf_update(P, H, r, Rd, 3, chi2[3], dx, PHt, S, Lc, K, A)
                    if stt == S_ACCEPTED:
                        _inject_keep_means(pos, v, q, sens, dx, skind, sax, sa0, sg0, gidx, gax,
                                           zacc, zacc_t, acc_w, tk - acc_t0)
                        _meas.quat_to_dcm(q, C)
                    if nlog < n_log:
                        log_t[nlog], log_kind[nlog], log_nis[nlog] = tk, K_GNSS_VEL, nis
                        log_dof[nlog], log_st[nlog] = 3, stt
                        nlog += 1
            if g0 >= 0:  # the correlated part's stationary variance: this fix's σ²
                for i in range(3):
                    qsl[g0 - 9 + i] = -2.0 * dec[g0 - 9 + i] * fcfg[F_GNSS_FRAC] * g_var[j, i]
            ig += 1
            while ig < n_g and g_t[ig] <= tk + half:  # faster than the IMU: not usable
                skipped[K_GNSS_POS] += 1
                ig += 1
        # ---- end of the epoch
        for i in range(3):
            cv_prev[i] = C[0, i] * v[0] + C[1, i] * v[1] + C[2, i] * v[2]
        if io < no and k == out_k[io]:
            flag = (0 if pending else 1) + (2 if st else 0)
            _record(io, tk, pos, v, q, sens, P, aidx, aax, gidx, gax, g0, flag, out_t, out_nav,
                    out_sens, out_pd, out_blk, out_bvar, out_flag)
            io += 1
    return (out_t, out_nav, out_sens, out_pd, out_blk, out_bvar, out_flag, log_t[:nlog],
            log_kind[:nlog], log_nis[:nlog], log_dof[:nlog], log_st[:nlog], skipped, t_heading)
