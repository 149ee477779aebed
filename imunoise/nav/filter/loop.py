"""Compiled loop of the navigation filter (private; the model is documented in :mod:`.ekf`).

:func:`run` is the filter over the IMU epochs, one numba function (``cache=True``) holding only
what must be compiled per IMU epoch: the corrected-increment mechanization
(:func:`imunoise.nav.mechanization.mech_step`), the covariance steps (:mod:`.dynamics`; with
GNSS position-error states their driving PSD follows the latest fix and they are discretised
exactly, ``propagate_gm``), the epoch context the measurement units read (interval sums of
C_bn v and ω̂_eb, the static window, ω_ie; slots of
:mod:`imunoise.nav.measurements.protocol`), the scheduling of the units, the gated Joseph
update with the closed-loop reset, and the decimated output.

The measurements are not here: they are the registered units of
:mod:`imunoise.nav.measurements`, passed in as a tuple of first-class functions (all compiled
with :data:`~imunoise.nav.measurements.protocol.PREDICT_SIG`) with a tuple of data tables and
one of parameter vectors, and called by index (``units[u](...)``). The loop is typed on the
signature only, so a unit registered later runs without recompiling it. The tuples always
have :data:`~imunoise.nav.measurements.protocol.MAX_UNITS` entries (padded with
:func:`noop_predict` / :func:`noop_init`): one compiled loop whatever the number of kinds.

Scheduling (``sched`` rows, columns ``S_*``): a table unit is due at the epoch nearest to each
time stamp of its table (``t_row ≤ t_k + Δt/2``; more rows within the interval are counted as
skipped), an epoch unit every ``S_EVERY`` epochs (always / static / moving). The covariance is
propagated every ``cov_every`` epochs and before any due unit. Due units run in ``order``.
While the heading is unknown (``pending``) units that need it are not called: the first one
with an ``init`` hook (the GNSS position unit's GNSS-course heading initialisation) may end
that state, which consumes that epoch's heading-dependent samples; otherwise they are counted
as skipped. An initialisation step, not a measurement update: it is a hook of the unit whose
samples it uses rather than code of the loop.

The generic update path (every kind, driven by the unit's schedule row and the ``hub``,
``rec`` arrays built by :func:`imunoise.nav.filter.ekf.run` from the unit and ``NavConfig``):

1. Gate and robust weighting: ``kf_update`` with the Huber point ``h = hub[u, m]`` as its
   gate (``h = thr[u, m]`` when the unit is not robust: exactly the hard gate). An innovation
   with ``h < NIS ≤ thr`` is then updated with R inflated by ``NIS/h`` (status
   ``S_DOWNWEIGHTED``, the factor in the log's scale column).
2. Recovery: a unit with ``S_STREAK`` = N > 0 counts its consecutive gate rejections; the
   N-th inflates P on the states ``rec[u]`` marks (:func:`~.dynamics.inflate_for`: until this
   innovation's NIS is at its expectation m) and applies that innovation without a gate
   (status ``S_RECOVERED``, λ in the scale column); an accepted update ends a streak.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from imunoise.nav.filter.dynamics import (
    S_ACCEPTED,
    S_DOWNWEIGHTED,
    S_NUMERICAL,
    S_RECOVERED,
    S_REJECTED,
    fill_fns,
    inflate_for,
    kf_update,
    nav_block,
    propagate_gm,
)
from imunoise.nav.filter.kernels import earth_terms, inject, quat_to_dcm
from imunoise.nav.measurements import protocol as _p
from imunoise.nav.measurements.layout import (
    LAY_G0,
    LAY_SA0,
    LAY_SG0,
    accel_states,
    gyro_states,
    sensor_kinds,
)
from imunoise.nav.mechanization import mech_step

__all__ = ["N_SCHED", "S_ACCEPTED", "S_DOWNWEIGHTED", "S_NUMERICAL", "S_RECOVERED", "S_REJECTED",
           "WHEN_ALWAYS", "WHEN_MOVING", "WHEN_STATIC", "noop_init", "noop_predict", "run"]

# schedule columns (one row per unit)
S_ACTIVE, S_BY_EPOCHS, S_EVERY, S_WHEN, S_START = 0, 1, 2, 3, 4
S_HEADING, S_INIT, S_INTERVAL, S_WINDOW, S_MAX_ROWS, S_STREAK = 5, 6, 7, 8, 9, 10
N_SCHED = 11
WHEN_ALWAYS, WHEN_STATIC, WHEN_MOVING = 0, 1, 2


@njit(_p.PREDICT_SIG, cache=True)
def noop_predict(pos: np.ndarray, v: np.ndarray, C: np.ndarray, sens: np.ndarray,
                 qs: np.ndarray, ctx: np.ndarray, lay: np.ndarray, par: np.ndarray,
                 data: np.ndarray, j: int, zhat: np.ndarray, r: np.ndarray, H: np.ndarray,
                 R: np.ndarray) -> int:  # pragma: no cover - compiled
    """Padding of the unit tuple (never scheduled)."""
    return _p.NO_UPDATE


@njit(_p.INIT_SIG, cache=True)
def noop_init(pos: np.ndarray, v: np.ndarray, q: np.ndarray, C: np.ndarray, sens: np.ndarray,
              qs: np.ndarray, P: np.ndarray, ctx: np.ndarray, lay: np.ndarray,
              par: np.ndarray, data: np.ndarray, j: int) -> int:  # pragma: no cover - compiled
    """The init hook of units without one (never called: S_INIT = 0)."""
    return 0


@njit(cache=True)
def _inject_keep_means(pos: np.ndarray, v: np.ndarray, q: np.ndarray, sens: np.ndarray,
                       dx: np.ndarray, skind: np.ndarray, sax: np.ndarray, sa0: int, sg0: int,
                       gidx: np.ndarray, gax: np.ndarray,
                       ctx: np.ndarray) -> None:  # pragma: no cover - compiled
    """``inject``, then re-correct the open interval sums for the new gyro bias.

    The static-window sum ``CTX_ZW`` (over ``CTX_ZT`` s) and the interval sum ``CTX_IW`` (since
    ``CTX_IT0``) hold gyro increments corrected with the bias estimate of their time; an update
    that moves the total gyro bias by Δb must move them by −Δb·duration, or the next ZARU /
    wheel residual "confirms" the bias of the previous update (a wheel update at standstill
    then locks a wrong bias and every later ZARU is rejected). Scale-factor changes (ins21)
    are second order here and not re-applied.
    """
    b0 = np.zeros(3)
    for j in range(gidx.shape[0]):
        b0[gax[j]] += sens[gidx[j] - 9]
    inject(pos, v, q, sens, dx, skind, sax, sa0, sg0)
    for j in range(gidx.shape[0]):
        b0[gax[j]] -= sens[gidx[j] - 9]
    zt = ctx[_p.CTX_ZT]
    span = ctx[_p.CTX_T] - ctx[_p.CTX_IT0]
    for i in range(3):  # b0 now holds −Δb
        ctx[_p.CTX_ZW + i] += b0[i] * zt
        ctx[_p.CTX_IW + i] += b0[i] * span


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
def run(t: np.ndarray, dth: np.ndarray, dvl: np.ndarray, k0: int, pos: np.ndarray,
        v: np.ndarray, q: np.ndarray, sens: np.ndarray, P: np.ndarray, lay: np.ndarray,
        dec: np.ndarray, qs: np.ndarray, qa: np.ndarray, qg: np.ndarray, static: np.ndarray,
        units: Any, inits: Any, tables: Any, params: Any, sched: np.ndarray,
        order: np.ndarray, thr: np.ndarray, hub: np.ndarray, rec: np.ndarray, cov_every: int,
        pending: bool, earth: bool, omega: float, static_v: float, out_k: np.ndarray,
        n_log: int) -> tuple[Any, ...]:  # pragma: no cover - compiled
    """The filter loop (module docstring and :mod:`imunoise.nav.filter.ekf`).

    Parameters
    ----------
    t : (N,) s
        IMU epochs; ``dth``/``dvl`` (N, 3) the raw increments (rad, m/s, body FRD).
    k0 : int
        Initial epoch; ``pos``, ``v``, ``q``, ``sens`` (nominal) and ``P`` (n, n) are its
        state, updated in place.
    lay : int64
        Packed layout (:func:`imunoise.nav.measurements.layout.pack_layout`).
    dec, qs : (n − 9,)
        −1/τ (1/s) and driving PSD of the sensor states.
    qa, qg : (3,)
        Accel (m²/s³) and gyro (rad²/s) white-noise PSDs.
    static : (N,) int8
        Static detector flag.
    units, inits, tables, params : tuples of MAX_UNITS
        The units' predict functions, init hooks, data tables and parameter vectors.
    sched : (U, N_SCHED) int64
        Schedule of the U registered units (columns ``S_*``); ``order`` (U,) their order.
    thr : (U, m_max + 1)
        χ² gate thresholds per unit and row count.
    hub : (U, m_max + 1)
        Huber points of the robust weighting per unit and row count (= ``thr``: off).
    rec : (U, n)
        1.0 on the states a unit's recovery inflates (``sched[u, S_STREAK]`` > 0).
    cov_every : int
        IMU epochs per covariance step.
    pending : bool
        Heading unknown at the start.
    earth : bool
        Earth rotation in the mechanization; ``omega`` the Earth rate used (rad/s).
    static_v : float
        Static speed threshold, m/s (the nominal must also be this slow, plus 3σ_v).
    out_k : (N_out,) int64
        Output epochs; ``n_log`` the capacity of the update log.

    Returns
    -------
    tuple
        Output arrays (time, nominal, sensor states, diag P, 3 × 3 blocks, bias variances,
        flags), the update log (time, kind, NIS, rows, status, scale: the R factor of a
        down-weighted update, λ of a recovery, else 1), skipped counts per unit, the
        heading time (NaN: none) and the index of a unit that returned more rows than its
        ``max_rows`` (−1: none; the loop stops there).
    """
    n = P.shape[0]
    ns = n - 9
    N = t.shape[0]
    no = out_k.shape[0]
    nu = sched.shape[0]
    mmax = thr.shape[1] - 1
    aidx, aax = accel_states(lay)
    gidx, gax = gyro_states(lay)
    skind, sax = sensor_kinds(lay)
    sa0, sg0, g0 = lay[LAY_SA0], lay[LAY_SG0], lay[LAY_G0]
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
    log_w = np.empty(n_log)
    nlog = 0
    streak = np.zeros(nu, dtype=np.int64)
    skipped = np.zeros(nu, dtype=np.int64)
    t_heading = math.nan
    bad = -1  # a unit that returned more rows than its max_rows
    # work arrays
    C = np.empty((3, 3))
    F9 = np.empty((9, 9))
    Fns = np.empty((9, ns))
    Pnn = np.empty((9, 9))
    Pns = np.empty((9, ns))
    T = np.empty((n, n))
    Qvv = np.empty((3, 3))
    Qpp = np.empty((3, 3))
    H = np.zeros((mmax, n))
    zhat = np.zeros(mmax)
    r = np.zeros(mmax)
    Rd = np.zeros(mmax)
    dx = np.zeros(n)
    PHt = np.zeros((n, mmax))
    S = np.zeros((mmax, mmax))
    Lc = np.zeros((mmax, mmax))
    K = np.zeros((n, mmax))
    A = np.empty((n, n))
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
    cv_prev = np.zeros(3)
    cv = np.zeros(3)
    w_ib = np.zeros(3)
    w_ie = np.zeros(3)
    dW = np.zeros(3)
    ctx = np.zeros(_p.N_CTX)
    cov_dt = 0.0
    cov_count = 0
    W = omega
    ctx[_p.CTX_OMEGA] = W
    n_ex = 3 if g0 >= 0 else 0
    qsl = qs.copy()  # units may adapt the PSD of their states (the GNSS errors: latest fix)
    phd = np.empty(ns)
    qdd = np.empty(ns)
    # schedule state: kind (0 inactive, 1 table, 2 epochs), the next row and its time stamp of
    # every table unit, the epochs left until the next call of every epoch unit
    due = np.zeros(nu, dtype=np.bool_)
    kind = np.zeros(nu, dtype=np.int64)
    ptr = np.zeros(nu, dtype=np.int64)
    next_t = np.full(nu, np.inf)
    left = np.zeros(nu, dtype=np.int64)
    for u in range(nu):
        if sched[u, S_ACTIVE] == 0:
            continue
        if sched[u, S_BY_EPOCHS] == 0:
            kind[u] = 1
            tab = tables[u]
            ptr[u] = sched[u, S_START]
            if ptr[u] < tab.shape[0]:
                next_t[u] = tab[ptr[u], 0]
        else:
            kind[u] = 2
            left[u] = sched[u, S_EVERY]
    ctx[_p.CTX_IT0] = t[k0]
    quat_to_dcm(q, C)
    for i in range(3):
        cv_prev[i] = C[0, i] * v[0] + C[1, i] * v[1] + C[2, i] * v[2]
    if pending:
        for j in range(n):
            P[8, j] = 0.0
            P[j, 8] = 0.0
    io = 0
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
        # ---- accumulators (covariance step) and the epoch context of the units
        cov_dt += dt
        cov_count += 1
        for i in range(3):
            cov_dth[i] += dth_c[i]
            cov_dv[i] += dv_c[i]
            w_ib[i] = dth_c[i] / dt
        quat_to_dcm(q, C)
        earth_terms(pos[0], pos[2], W, w_ie, dW)
        for i in range(3):
            cv[i] = C[0, i] * v[0] + C[1, i] * v[1] + C[2, i] * v[2]
            ctx[_p.CTX_ICV + i] += 0.5 * dt * (cv_prev[i] + cv[i])
            cie = C[0, i] * w_ie[0] + C[1, i] * w_ie[1] + C[2, i] * w_ie[2]
            ctx[_p.CTX_IW + i] += dth_c[i] - dt * cie
            ctx[_p.CTX_WIB + i] = w_ib[i]
            ctx[_p.CTX_WIE + i] = w_ie[i]
            ctx[_p.CTX_DW + i] = dW[i]
        # static: the detector's flag, and the nominal speed consistent with standstill
        # (|v̂| ≤ threshold + 3σ_v; an IMU-only detector cannot tell constant velocity)
        st = static[k] != 0
        if st:
            sv = math.sqrt(max(P[3, 3] + P[4, 4] + P[5, 5], 0.0))
            speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            st = speed <= static_v + 3.0 * sv
        if st:
            for i in range(3):
                ctx[_p.CTX_ZW + i] += dth_c[i]
            ctx[_p.CTX_ZT] += dt
        else:
            for i in range(3):
                ctx[_p.CTX_ZW + i] = 0.0
            ctx[_p.CTX_ZT] = 0.0
        ctx[_p.CTX_T], ctx[_p.CTX_DT], ctx[_p.CTX_HALF] = tk, dt, half
        ctx[_p.CTX_STATIC] = 1.0 if st else 0.0
        # ---- what is due at this epoch
        any_due = False
        for u in range(nu):
            d = False
            if kind[u] == 1:  # a table: its next time stamp within half an interval
                d = next_t[u] <= tk + half
            elif kind[u] == 2:  # every S_EVERY epochs ((k − k0) % every == 0), if static/moving
                left[u] -= 1
                if left[u] == 0:
                    left[u] = sched[u, S_EVERY]
                    wh = sched[u, S_WHEN]
                    d = wh == WHEN_ALWAYS or (wh == WHEN_STATIC) == st
            due[u] = d
            any_due = any_due or d
        if cov_count >= cov_every or any_due:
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
        # ---- the due units, in order
        heading_now = False
        for oi in range(nu):
            u = order[oi]
            if not due[u]:
                continue
            j = ptr[u] if kind[u] == 1 else -1
            if sched[u, S_HEADING] != 0 and (pending or heading_now):
                if pending and sched[u, S_INIT] != 0:
                    if inits[u](pos, v, q, C, sens, qsl, P, ctx, lay, params[u], tables[u],
                                j) != 0:
                        pending = False
                        heading_now = True  # this epoch's heading-dependent samples used
                        t_heading = tk
                if not heading_now:
                    skipped[u] += 1
            else:
                m = units[u](pos, v, C, sens, qsl, ctx, lay, params[u], tables[u], j, zhat, r,
                             H, Rd)
                if m == _p.SKIPPED:
                    skipped[u] += 1
                elif m > 0:
                    if m > sched[u, S_MAX_ROWS]:  # broke the protocol: stop, report it
                        bad = u
                        break
                    w = 1.0
                    nis, stt = kf_update(P, H, r, Rd, m, hub[u, m], dx, PHt, S, Lc, K, A)
                    if stt == S_REJECTED and nis <= thr[u, m]:  # robust: R × NIS/h
                        w = nis / hub[u, m]
                        for i in range(m):
                            Rd[i] *= w
                        kf_update(P, H, r, Rd, m, math.inf, dx, PHt, S, Lc, K, A)
                        stt = S_DOWNWEIGHTED
                    if stt == S_REJECTED and sched[u, S_STREAK] > 0:
                        streak[u] += 1
                        if streak[u] >= sched[u, S_STREAK]:  # recover: inflate, then apply
                            w = inflate_for(P, H, r, Rd, m, rec[u], float(m), PHt, S, Lc)
                            _, st2 = kf_update(P, H, r, Rd, m, math.inf, dx, PHt, S, Lc, K,
                                               A)
                            if st2 == S_ACCEPTED:
                                stt = S_RECOVERED
                    if stt != S_REJECTED and stt != S_NUMERICAL:
                        streak[u] = 0
                        _inject_keep_means(pos, v, q, sens, dx, skind, sax, sa0, sg0, gidx,
                                           gax, ctx)
                        quat_to_dcm(q, C)
                    if nlog < n_log:
                        log_t[nlog], log_kind[nlog], log_nis[nlog] = tk, u, nis
                        log_dof[nlog], log_st[nlog], log_w[nlog] = m, stt, w
                        nlog += 1
            if j >= 0:  # next row; more rows in this interval: faster than the IMU, unusable
                tab = tables[u]
                jj = j + 1
                while jj < tab.shape[0] and tab[jj, 0] <= tk + half:
                    skipped[u] += 1
                    jj += 1
                ptr[u] = jj
                next_t[u] = tab[jj, 0] if jj < tab.shape[0] else np.inf
            if sched[u, S_INTERVAL] != 0:
                for i in range(3):
                    ctx[_p.CTX_ICV + i] = 0.0
                    ctx[_p.CTX_IW + i] = 0.0
                ctx[_p.CTX_IT0] = tk
            if sched[u, S_WINDOW] != 0:
                for i in range(3):
                    ctx[_p.CTX_ZW + i] = 0.0
                ctx[_p.CTX_ZT] = 0.0
        if bad >= 0:
            break
        # ---- end of the epoch
        for i in range(3):
            cv_prev[i] = C[0, i] * v[0] + C[1, i] * v[1] + C[2, i] * v[2]
        if io < no and k == out_k[io]:
            flag = (0 if pending else 1) + (2 if st else 0)
            _record(io, tk, pos, v, q, sens, P, aidx, aax, gidx, gax, g0, flag, out_t, out_nav,
                    out_sens, out_pd, out_blk, out_bvar, out_flag)
            io += 1
    return (out_t, out_nav, out_sens, out_pd, out_blk, out_bvar, out_flag, log_t[:nlog],
            log_kind[:nlog], log_nis[:nlog], log_dof[:nlog], log_st[:nlog], log_w[:nlog],
            skipped, t_heading, bad)
