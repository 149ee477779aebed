"""Measurement unit ``gnss_pos``: the GNSS antenna position fix, and the GNSS-course heading.

Model: the antenna at ``r + C_nb l_b`` (lever arm ``NavConfig.gnss_lever_arm_b``), plus the
estimate ê_g of the GNSS position-error states when the layout has them (``z = p_antenna +
e_g + v``, see :mod:`imunoise.nav.filter.ekf`). The prediction ẑ = [lat, lon, h] (rad, rad, m)
is extrapolated by v·(t_fix − t_k) to the fix time (≤ half an IMU interval; that velocity
dependence is not in H). The residual is in NED metres, ``r = diag(R_M + h, (R_N + h) cos L,
−1)(ẑ − z)`` (longitude wrapped), ``H = [I, 0, −[(C l)×], 0 …, I]`` (the last I on the GNSS
error states), ``R = w·diag(σ²_fix)`` with w = 1, or the white fraction
``max(1 − gnss_error_fraction, GNSS_WHITE_FLOOR)`` with GNSS error states, whose driving PSD
the unit sets from each fix (``q = 2·fraction·σ²/τ``).

Heading initialisation (:func:`heading_init`, the unit's ``init`` hook): while the heading is
unknown (static alignment without gyro-compassing) this runs instead of the update, at every
fix; at the first fix with a horizontal course speed ≥ ``heading_speed_min`` while moving it
turns attitude and velocity so that the predicted antenna course equals the GNSS course, resets
position and velocity from the fix and sets the yaw variance to ``σ_v²/|v|² + (1°)²``. It is an
initialisation step, not a measurement update (no gate, no Kalman gain), and is a hook of
this unit because it consumes the same fixes at the same epochs; the loop knows only "a unit
that needs the heading may initialise it".

Robustness (the loop's generic path): Huber-type down-weighting (``robust``), recovery of
the position and velocity covariance after ``NavConfig.reject_streak`` consecutive rejections
(``recovery = ("pos", "vel")``), and its innovations decide the run's consistency verdict
(``monitor``). The fix σ reach the unit already scaled by ``NavConfig.gnss_sigma_scale``;
``prepare`` raises them to the fix quality's floor (``NavConfig.gnss_sigma_floor_m``, σ =
max(σ·scale, floor[quality])) and marks the dead-reckoning fixes (quality 7): ``predict``
returns SKIPPED for them (counted) and their course velocity is zeroed so that the heading
initialisation does not use them either.

Schedule: at the fix time stamps, after the other built-in kinds (order 50). NavConfig:
``gnss_lever_arm_b``, ``gnss_error_tau_s``, ``gnss_error_fraction``, ``heading_speed_min``.
Parameters ``par``: lever (3, m FRD), R factor w, fraction, the three GNSS-error ``dec``
(−1/τ, 1/s), course-velocity flag, heading speed minimum (m/s), heading margin (rad). Table:
t (s), lat, lon (rad), h (m), σ²_N, σ²_E, σ²_D (m²), course velocity N, E, D (m/s) and its
variance (m²/s²), and optionally a skip flag (nonzero: not used; ``prepare`` adds it).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from imunoise.constants import DEG
from imunoise.geo.kernels import radii_h
from imunoise.nav.filter import kernels as _k
from imunoise.nav.inputs import Q_DEAD_RECKONING
from imunoise.nav.measurements import protocol as _p
from imunoise.nav.measurements.layout import LAY_G0, NavState, StateLayout, vec3

__all__ = ["GNSS_WHITE_FLOOR", "HEADING_RESET_MARGIN", "N_PAR", "UNIT", "floored_variance",
           "gnss_position", "heading_init", "params", "predict", "prepare", "wrap"]

#: Fraction of each fix's variance always kept white in R when the GNSS error states carry the
#: rest (with ``gnss_error_fraction`` = 1 it keeps S positive definite; it adds 1e-4 of the fix
#: variance, a 5e-5 relative change of its σ).
GNSS_WHITE_FLOOR = 1e-4
#: Extra 1σ added to the heading after the GNSS-course reset, rad.
HEADING_RESET_MARGIN = 1.0 * DEG

# parameter slots
P_LEVER, P_WHITE, P_FRAC, P_DEC, P_HASV, P_VMIN, P_MARGIN = 0, 3, 4, 5, 8, 9, 10
N_PAR = 11
# table columns (C_SKIP: optional 14th column, nonzero = skip the fix; added by prepare)
C_T, C_LLA, C_VAR, C_V, C_VVAR, C_SKIP = 0, 1, 4, 7, 10, 13
N_COL = 13


@njit(cache=True)
def wrap(a: float) -> float:  # pragma: no cover - compiled
    """Angle ``a`` (rad) wrapped to (−π, π]."""
    return math.pi - (math.pi - a) % (2.0 * math.pi)


@njit(_p.PREDICT_SIG, cache=True)
def predict(pos: np.ndarray, v: np.ndarray, C: np.ndarray, sens: np.ndarray, qs: np.ndarray,
            ctx: np.ndarray, lay: np.ndarray, par: np.ndarray, data: np.ndarray, j: int,
            zhat: np.ndarray, r: np.ndarray, H: np.ndarray,
            R: np.ndarray) -> int:  # pragma: no cover - compiled
    """The protocol function (module docstring): 3 rows, residual in NED metres.

    Antenna fix: ẑ = [lat, lon, h] of ``r + C l + ê_g`` (rad, rad, m); H (3, n) per metre NED.
    The lever arm is carried to geodetic coordinates with the radii at the IMU point (its
    curvature terms are of relative size l/R ≈ 1.6e-7 per metre of lever arm and are left out
    of H). H = [I, 0, −[(C l)×], 0 ..., I] in NED metres (the geodetic innovation is scaled to
    metres with diag(R_M + h, (R_N + h) cos L, −1)). With GNSS position-error states (``g0`` ≥
    0, N, E, D m) their estimate ê_g (``sens[g0 − 9:]``) moves the prediction (the fix is the
    antenna plus the receiver's error, ``δe_g = ê_g − e_g``: the last I of H), and their
    stationary variance follows this fix: q = −2 dec·fraction·σ².
    """
    if data.shape[1] > C_SKIP and data[j, C_SKIP] != 0.0:
        return _p.SKIPPED  # a dead-reckoning fix (quality 7)
    g0 = lay[LAY_G0]
    if g0 >= 0:
        for i in range(3):
            qs[g0 - 9 + i] = -2.0 * par[P_DEC + i] * par[P_FRAC] * data[j, C_VAR + i]
    rmh, rnh = radii_h(pos[0], pos[2])
    ln0 = C[0, 0] * par[P_LEVER] + C[0, 1] * par[P_LEVER + 1] + C[0, 2] * par[P_LEVER + 2]
    ln1 = C[1, 0] * par[P_LEVER] + C[1, 1] * par[P_LEVER + 1] + C[1, 2] * par[P_LEVER + 2]
    ln2 = C[2, 0] * par[P_LEVER] + C[2, 1] * par[P_LEVER + 1] + C[2, 2] * par[P_LEVER + 2]
    e0 = e1 = e2 = 0.0
    if g0 >= 0:
        e0, e1, e2 = sens[g0 - 9], sens[g0 - 8], sens[g0 - 7]
    zhat[0] = pos[0] + (ln0 + e0) / rmh
    zhat[1] = pos[1] + (ln1 + e1) / (rnh * math.cos(pos[0]))
    zhat[2] = pos[2] - (ln2 + e2)
    H[0:3, :] = 0.0
    for i in range(3):
        H[i, i] = 1.0
        if g0 >= 0:
            H[i, g0 + i] = 1.0
    # −[(C l)×]
    H[0, 7], H[0, 8] = ln2, -ln1
    H[1, 6], H[1, 8] = -ln2, ln0
    H[2, 6], H[2, 7] = ln1, -ln0
    cl = math.cos(pos[0])
    dtg = data[j, C_T] - ctx[_p.CTX_T]  # extrapolate the prediction to the fix time
    zhat[0] += v[0] * dtg / rmh
    zhat[1] += v[1] * dtg / (rnh * cl)
    zhat[2] -= v[2] * dtg
    r[0] = (zhat[0] - data[j, C_LLA]) * rmh
    r[1] = wrap(zhat[1] - data[j, C_LLA + 1]) * rnh * cl
    r[2] = -(zhat[2] - data[j, C_LLA + 2])
    for i in range(3):
        R[i] = par[P_WHITE] * data[j, C_VAR + i]
    return 3


@njit(_p.INIT_SIG, cache=True)
def heading_init(pos: np.ndarray, v: np.ndarray, q: np.ndarray, C: np.ndarray,
                 sens: np.ndarray, qs: np.ndarray, P: np.ndarray, ctx: np.ndarray,
                 lay: np.ndarray, par: np.ndarray, data: np.ndarray,
                 j: int) -> int:  # pragma: no cover - compiled
    """The GNSS-course heading initialisation at fix ``j`` (module docstring); 1 when done."""
    g0 = lay[LAY_G0]
    if g0 >= 0:  # the GNSS error states' PSD follows this fix (as in predict)
        for i in range(3):
            qs[g0 - 9 + i] = -2.0 * par[P_DEC + i] * par[P_FRAC] * data[j, C_VAR + i]
    lev = par[P_LEVER:P_LEVER + 3]
    vmin = par[P_VMIN]
    st = ctx[_p.CTX_STATIC] != 0.0
    gv0, gv1, gv2 = data[j, C_V], data[j, C_V + 1], data[j, C_V + 2]
    gh = math.hypot(gv0, gv1)
    if not (par[P_HASV] != 0.0 and not st and gh >= vmin):
        return 0
    w_eb = np.empty(3)
    for i in range(3):
        w_eb[i] = ctx[_p.CTX_WIB + i] - (C[0, i] * ctx[_p.CTX_WIE] + C[1, i]
                                         * ctx[_p.CTX_WIE + 1] + C[2, i] * ctx[_p.CTX_WIE + 2])
    a0 = w_eb[1] * lev[2] - w_eb[2] * lev[1]
    a1 = w_eb[2] * lev[0] - w_eb[0] * lev[2]
    a2 = w_eb[0] * lev[1] - w_eb[1] * lev[0]
    van = v[0] + C[0, 0] * a0 + C[0, 1] * a1 + C[0, 2] * a2
    vae = v[1] + C[1, 0] * a0 + C[1, 1] * a1 + C[1, 2] * a2
    if not math.hypot(van, vae) > 0.3 * vmin:
        return 0
    d = wrap(math.atan2(gv1, gv0) - math.atan2(vae, van))
    # turn attitude and velocity by d about Down; rotate the v and ψ blocks of P
    c, s = math.cos(d), math.sin(d)
    _k.qmul_left(math.cos(0.5 * d), 0.0, 0.0, math.sin(0.5 * d), q)
    v0, v1 = v[0], v[1]
    v[0], v[1] = c * v0 - s * v1, s * v0 + c * v1
    n = P.shape[0]
    for b in (3, 6):
        for jj in range(n):
            p0, p1 = P[b, jj], P[b + 1, jj]
            P[b, jj], P[b + 1, jj] = c * p0 - s * p1, s * p0 + c * p1
        for i in range(n):
            p0, p1 = P[i, b], P[i, b + 1]
            P[i, b], P[i, b + 1] = c * p0 - s * p1, s * p0 + c * p1
    _k.quat_to_dcm(q, C)
    # position and velocity from the fix (lever arm with the new attitude)
    lat, lon, h = data[j, C_LLA], data[j, C_LLA + 1], data[j, C_LLA + 2]
    rmh, rnh = radii_h(lat, h)
    z = np.empty(3)
    for i in range(3):
        z[i] = C[i, 0] * lev[0] + C[i, 1] * lev[1] + C[i, 2] * lev[2]
        if g0 >= 0:  # the fix minus the receiver-error estimate
            z[i] += sens[g0 - 9 + i]
    pos[0] = lat - z[0] / rmh
    pos[1] = lon - z[1] / (rnh * math.cos(lat))
    pos[2] = h + z[2]
    v[0] = gv0 - (C[0, 0] * a0 + C[0, 1] * a1 + C[0, 2] * a2)
    v[1] = gv1 - (C[1, 0] * a0 + C[1, 1] * a1 + C[1, 2] * a2)
    v[2] = gv2 - (C[2, 0] * a0 + C[2, 1] * a1 + C[2, 2] * a2)
    for i in (0, 1, 2, 3, 4, 5, 8):
        for jj in range(n):
            P[i, jj] = 0.0
            P[jj, i] = 0.0
    for i in range(3):
        P[i, i] = data[j, C_VAR + i]
        P[3 + i, 3 + i] = data[j, C_VVAR + i]
    if g0 >= 0:
        # δr = −δe_g + white: P_r· = −P_g·, P_rr = P_gg + white part of R
        for i in range(3):
            for jj in range(3, n):
                P[i, jj] = -P[g0 + i, jj]
                P[jj, i] = P[i, jj]
        for i in range(3):
            for jj in range(3):
                P[i, jj] = P[g0 + i, g0 + jj]
            P[i, i] += par[P_WHITE] * data[j, C_VAR + i]
    sv2 = 0.5 * (data[j, C_VVAR] + data[j, C_VVAR + 1])
    P[8, 8] = sv2 / (gh * gh) + par[P_MARGIN] ** 2
    return 1


def params(lever_arm_b: Any, *, white: float = 1.0, fraction: float = 1.0,
           dec: Any = (0.0, 0.0, 0.0), has_course: bool = False,
           heading_speed_min: float = 3.0,
           heading_margin: float = HEADING_RESET_MARGIN) -> np.ndarray:
    """The unit's parameter vector.

    Parameters
    ----------
    lever_arm_b : (3,) m
        Antenna from the IMU, body FRD.
    white : float
        Factor of the fix variance in R (1; with GNSS error states their white fraction).
    fraction : float
        ``gnss_error_fraction`` (the correlated part's share of σ²_fix).
    dec : (3,) 1/s
        −1/τ of the GNSS error states (N, E, D).
    has_course : bool
        The table's course velocity is usable (heading initialisation).
    heading_speed_min : float
        Course speed from which the heading is initialised, m/s.
    heading_margin : float
        Extra 1σ of the initialised heading, rad.
    """
    p = np.zeros(N_PAR)
    p[P_LEVER:P_LEVER + 3] = vec3("lever_arm_b", lever_arm_b)
    p[P_WHITE], p[P_FRAC] = white, fraction
    p[P_DEC:P_DEC + 3] = vec3("dec", dec)
    p[P_HASV], p[P_VMIN], p[P_MARGIN] = float(has_course), heading_speed_min, heading_margin
    return p


def table(time: Any, lla: Any, var: Any, course_v: Any = None,
          course_vvar: Any = None) -> np.ndarray:
    """The data table (M, 13) from fix times (s), antenna lla (rad, rad, m), NED variances
    (m²) and optionally the course velocity (NED m/s) and its variance (default 0 and 1)."""
    t = np.asarray(time, dtype=np.float64)
    out = np.zeros((t.size, N_COL))
    out[:, C_T] = t
    out[:, C_LLA:C_LLA + 3] = lla
    out[:, C_VAR:C_VAR + 3] = var
    out[:, C_V:C_V + 3] = 0.0 if course_v is None else course_v
    out[:, C_VVAR:C_VVAR + 3] = 1.0 if course_vvar is None else course_vvar
    return out


def prepare(ctx: _p.RunContext) -> _p.UnitData | None:
    """Parameters and table of a run (None without GNSS fixes)."""
    g = ctx.gnss
    if g is None:
        return None
    cfg, lay = ctx.config, ctx.layout
    g0 = lay.g0
    white = max(1.0 - cfg.gnss_error_fraction, GNSS_WHITE_FLOOR) if g0 >= 0 else 1.0
    dec = lay.dec[g0 - 9:g0 - 6] if g0 >= 0 else np.zeros(3)
    par = params(ctx.lever_gnss, white=white, fraction=cfg.gnss_error_fraction, dec=dec,
                 has_course=g.has_course, heading_speed_min=cfg.heading_speed_min)
    var, skip = floored_variance(g.var, g.quality, cfg.gnss_sigma_floor_m)
    course_v = g.course_v
    if skip.any():  # a dead-reckoning fix neither updates nor initialises the heading
        course_v = np.where(skip[:, None], 0.0, course_v)
    tab = np.column_stack([table(g.time, g.lla, var, course_v, g.course_vvar),
                           skip.astype(np.float64)])
    return _p.UnitData(par, tab, start=_p.first_row(g.time, ctx))


def floored_variance(var: np.ndarray, quality: np.ndarray | None,
                     floor: Any) -> tuple[np.ndarray, np.ndarray]:
    """The fix variances (M, 3) N, E, D (m², already × ``gnss_sigma_scale``²) raised to the
    quality's σ floor (horizontal on N and E, vertical on D; ``NavConfig.gnss_sigma_floor_m``)
    and the (M,) bool mask of the dead-reckoning fixes (quality 7), which are skipped."""
    var = np.asarray(var, dtype=np.float64)
    if quality is None:
        return var, np.zeros(var.shape[0], dtype=bool)
    q = np.asarray(quality, dtype=np.int64)
    hv = floor.position_table()[q]  # (M, 2) m
    fl = np.column_stack([hv[:, 0], hv[:, 0], hv[:, 1]])
    return np.maximum(var, fl * fl), q == Q_DEAD_RECKONING


UNIT = _p.MeasurementUnit(
    name="gnss_pos", predict=predict, prepare=prepare, max_rows=3, dof=3,
    schedule=_p.Schedule(by="table", needs_heading=True), init=heading_init, order=50,
    config=("gnss_lever_arm_b", "gnss_error_tau_s", "gnss_error_fraction",
            "heading_speed_min", "gnss_sigma_scale", "huber_alpha", "reject_streak",
            "gnss_sigma_floor_m"),
    description="GNSS antenna position fix (lat, lon, h), residual in NED m",
    robust=True, recovery=("pos", "vel"), monitor=True)


def gnss_position(state: NavState, layout: StateLayout,
                  lever_arm_b: Any) -> tuple[np.ndarray, np.ndarray]:
    """Predicted antenna fix [lat, lon, h] (rad, rad, m) and H (3, n) per metre of NED error.

    ``lever_arm_b``: antenna relative to the IMU, body FRD, m. With GNSS error states
    (``layout.g0 >= 0``) the prediction is the antenna moved by their estimate ê_g (NED m,
    ``state.sens``) and H has +I in their columns. The unit itself, at the fix time.
    """
    par = params(lever_arm_b)
    inn = _p.evaluate(UNIT, state, layout, par, table(np.zeros(1), [state.lla], np.ones((1, 3))),
                      0)
    return inn.zhat, inn.H
