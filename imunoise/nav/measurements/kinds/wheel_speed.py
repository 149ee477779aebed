"""Measurement unit ``wheels``: the wheel speeds (wheel-centre velocity along its rolling
direction, Groves 2013 §6.3), and the Ackermann angles.

Model: ``v_W = u_Wᵀ(C_bn v_n + ω_eb_b × r_PW)/(1 + ε_W)`` per wheel used (lever arm r_PW from
the IMU, rolling direction u_W, tyre-radius scale error ε_W when estimated). A sample is the
mean over its interval (t − Δt, t]: the loop accumulates the interval sums of C_bn v_n and
ω̂_eb_b (``CTX_ICV``, ``CTX_IW``; this unit consumes the interval) and the unit predicts the
mean; H is evaluated at the end epoch (:func:`wheel_row`). u_W of the front wheels from θ_S by
the exact Ackermann relation (eq. 35): ``"four_steer"`` takes θ_S from the steering sensor,
``"four"`` from the mean yaw rate and rear-axle speed (``tan θ_S = d_FB ω_z/v_B``, 0 below
:data:`STEER_SPEED_MIN`; its dependence on the state is not in H), ``"rear"`` uses BL and BR
only. ``r = ẑ − z`` (m/s), ``R = σ²_wheel I``; 2 or 4 rows. Samples whose interval starts
before the filter (or with ``wheel_config="none"``) are skipped (counted).

Schedule: at the sample time stamps, first in the epoch (order 10). NavConfig:
``wheel_config``, ``wheel_sigma``, ``wheel_lever_arms_b``, ``wheelbase``, ``track``,
``estimate_wheel_scale`` (through the layout). Parameters ``par``: σ (m/s), wheelbase, track
(m), steer speed minimum (m/s), mode (index of :data:`WHEEL_CONFIGS`), used flags (4), lever
arms FL, FR, BL, BR (4 × 3 m FRD). Table: t (s), Δt (s), speeds FL, FR, BL, BR (m/s), θ_S
(rad).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, types

from imunoise.errors import InputError
from imunoise.nav.filter import kernels as _k
from imunoise.nav.measurements import protocol as _p
from imunoise.nav.measurements.kinematics import add_gyro_rows, body_point, omega_rows
from imunoise.nav.measurements.layout import (
    LAY_SG0,
    LAY_WST,
    WHEEL_NAMES,
    NavState,
    StateLayout,
    check_state,
    gyro_states,
    vec3,
)

__all__ = ["N_PAR", "STEER_SPEED_MIN", "UNIT", "WHEEL_CONFIGS", "ackermann",
           "ackermann_angles", "params", "predict", "prepare", "wheel_direction", "wheel_row",
           "wheel_speed"]

#: Wheel configurations (``NavConfig.wheel_config``), in the order of the mode codes.
WHEEL_CONFIGS: tuple[str, ...] = ("none", "rear", "four", "four_steer")
W_NONE, W_REAR, W_FOUR, W_FOUR_STEER = 0, 1, 2, 3
#: Below this rear-axle speed the "four" configuration takes θ_S = 0, m/s.
STEER_SPEED_MIN = 0.5

# parameter slots
P_SIG, P_WB, P_TR, P_VMIN, P_MODE, P_USED, P_LEV = 0, 1, 2, 3, 4, 5, 9
N_PAR = 21
# table columns
C_T, C_DT, C_SPD, C_STEER = 0, 1, 2, 6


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


_F1 = types.float64[::1]
_F2 = types.float64[:, ::1]
_I1 = types.int64[::1]
_I8, _F8 = types.int64, types.float64
#: The one signature of :func:`wheel_row` (C-order float64 / int64 arrays): explicit, so that
#: callers passing literal ints (the first row 0, ``eps_idx`` −1) do not compile copies of it.
_ROW_SIG = _F8(_F1, _F1, _F2, _F1, _F1, _F1, _F1, _F1, _F8, _I1, _I1, _I8, _I8, _F8, _F2, _I8,
               _F2)


@njit(_ROW_SIG, cache=True)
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
    _k.earth_terms(pos[0], pos[2], omega, w_ie, dW)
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
    add_gyro_rows(H, row, k * u[0], k * u[1], k * u[2], Jw, D)
    if eps_idx >= 0:
        H[row, eps_idx] += -zp * k
    return float(zp)


@njit(_p.PREDICT_SIG, cache=True)
def predict(pos: np.ndarray, v: np.ndarray, C: np.ndarray, sens: np.ndarray, qs: np.ndarray,
            ctx: np.ndarray, lay: np.ndarray, par: np.ndarray, data: np.ndarray, j: int,
            zhat: np.ndarray, r: np.ndarray, H: np.ndarray,
            R: np.ndarray) -> int:  # pragma: no cover - compiled
    """The protocol function (module docstring): one row per wheel used, m/s."""
    mode = int(par[P_MODE])
    acc_t0 = ctx[_p.CTX_IT0]
    if acc_t0 > data[j, C_T] - data[j, C_DT] + ctx[_p.CTX_HALF] or mode == W_NONE:
        return _p.SKIPPED
    gidx, gax = gyro_states(lay)
    sg0 = lay[LAY_SG0]
    span = ctx[_p.CTX_T] - acc_t0
    cvm = np.empty(3)
    wm = np.empty(3)
    u = np.empty(3)
    D = np.empty((3, H.shape[1]))
    for i in range(3):
        cvm[i] = ctx[_p.CTX_ICV + i] / span
        wm[i] = ctx[_p.CTX_IW + i] / span
    th = 0.0
    if mode == W_FOUR_STEER:
        th = data[j, C_STEER]
    elif mode == W_FOUR:
        rb1 = 0.5 * (par[P_LEV + 7] + par[P_LEV + 10])
        rb2 = 0.5 * (par[P_LEV + 8] + par[P_LEV + 11])
        vb = cvm[0] + wm[1] * rb2 - wm[2] * rb1
        if abs(vb) > par[P_VMIN]:
            th = math.atan(par[P_WB] * (-wm[2]) / vb)
    thl, thr = ackermann(th, par[P_WB], par[P_TR])
    w_ib = ctx[_p.CTX_WIB:_p.CTX_WIB + 3]
    m = 0
    for wi in range(4):
        if par[P_USED + wi] == 0.0:
            continue
        if wi == 0:
            u[0], u[1], u[2] = math.cos(thl), -math.sin(thl), 0.0
        elif wi == 1:
            u[0], u[1], u[2] = math.cos(thr), -math.sin(thr), 0.0
        else:
            u[0], u[1], u[2] = 1.0, 0.0, 0.0
        ei = lay[LAY_WST + wi]
        eps = sens[ei - 9] if ei >= 0 else 0.0
        zp = wheel_row(pos, v, C, w_ib, wm, cvm, par[P_LEV + 3 * wi:P_LEV + 3 * wi + 3], u,
                       ctx[_p.CTX_OMEGA], gidx, gax, sg0, ei, eps, H, m, D)
        zhat[m] = zp
        r[m] = zp - data[j, C_SPD + wi]
        R[m] = par[P_SIG] ** 2
        m += 1
    return m


def params(lever_arms_b: Any, used: Any, *, sigma: float, wheelbase: float, track: float,
           mode: str = "four_steer", steer_speed_min: float = STEER_SPEED_MIN) -> np.ndarray:
    """The unit's parameter vector.

    Parameters
    ----------
    lever_arms_b : (4, 3) m
        Wheel centres FL, FR, BL, BR from the IMU, body FRD.
    used : (4,) bool
        Wheels whose speeds are measurements.
    sigma : float
        1σ of one wheel-speed sample, m/s.
    wheelbase, track : float
        d_FB and d_LR, m (Ackermann angles).
    mode : {"none", "rear", "four", "four_steer"}
        Where θ_S comes from (module docstring).
    steer_speed_min : float
        "four": rear-axle speed below which θ_S = 0, m/s.
    """
    if mode not in WHEEL_CONFIGS:
        raise InputError(f"mode: expected one of {WHEEL_CONFIGS}, got {mode!r}")
    arms = np.array(lever_arms_b, dtype=np.float64)
    if arms.shape != (4, 3) or not np.all(np.isfinite(arms)):
        raise InputError(f"lever_arms_b: expected 4 x 3 finite numbers (m), got shape "
                         f"{arms.shape}")
    p = np.zeros(N_PAR)
    p[P_SIG], p[P_WB], p[P_TR], p[P_VMIN] = sigma, wheelbase, track, steer_speed_min
    p[P_MODE] = WHEEL_CONFIGS.index(mode)
    p[P_USED:P_USED + 4] = np.asarray(used, dtype=bool)
    p[P_LEV:P_LEV + 12] = arms.ravel()
    return p


def prepare(ctx: _p.RunContext) -> _p.UnitData | None:
    """Parameters and table of a run (None without wheel speeds; with wheel speeds but
    ``wheel_config="none"`` every sample is counted as skipped)."""
    w = ctx.wheels
    if w is None:
        return None
    cfg = ctx.config
    par = params(ctx.lever_wheels, w.used, sigma=cfg.wheel_sigma, wheelbase=ctx.wheelbase,
                 track=ctx.track, mode=cfg.wheel_config)
    tab = np.column_stack([w.time, w.interval, w.speed, w.steer])
    start = (int(np.searchsorted(w.time - w.interval, ctx.t0 - ctx.half, side="left"))
             if w.time.size else 0)
    return _p.UnitData(par, tab, start=start)


UNIT = _p.MeasurementUnit(
    name="wheels", predict=predict, prepare=prepare, max_rows=4, dof=0,
    schedule=_p.Schedule(by="table", consumes_interval=True), order=10,
    config=("wheel_config", "wheel_sigma", "wheel_lever_arms_b", "wheelbase", "track",
            "estimate_wheel_scale"),
    description="wheel speeds, mean over each sample's interval, m/s")


def wheel_speed(state: NavState, layout: StateLayout, lever_arm_b: Any, u_b: Any,
                wheel: str | None = None,
                earth_rotation: bool = True) -> tuple[float, np.ndarray]:
    """Predicted speed of one wheel (eq. 43, m/s) and its H row (n,), at one instant.

    The unit's row function :func:`wheel_row` with the interval means equal to the
    instantaneous values (a point measurement).

    Parameters
    ----------
    state : NavState
    layout : StateLayout
    lever_arm_b : (3,)
        Wheel centre relative to the IMU, body FRD, m.
    u_b : (3,)
        Rolling direction of the wheel, body FRD (unit; :func:`wheel_direction`).
    wheel : str, optional
        Wheel name (FL, FR, BL, BR) whose scale state applies (None: no scale state).
    earth_rotation : bool
        Earth rate Ω or 0.
    """
    check_state(state, layout)
    idx = -1
    if wheel is not None:
        if wheel not in WHEEL_NAMES:
            raise InputError(f"wheel: expected one of {WHEEL_NAMES}, got {wheel!r}")
        idx = int(layout.wst[WHEEL_NAMES.index(wheel)])
    H = np.zeros((1, layout.n))
    z = point_speed(state, layout, vec3("lever_arm_b", lever_arm_b), vec3("u_b", u_b), idx,
                    earth_rotation, H, 0)
    return z, H[0]


def point_speed(state: NavState, layout: StateLayout, r: np.ndarray, u: np.ndarray,
                eps_idx: int, earth_rotation: bool, H: np.ndarray, row: int) -> float:
    """``uᵀ(C_bn v + ω_eb × r)/(1 + ε)`` at one instant (m/s) and H[row] (:func:`wheel_row`)."""
    ctx = _p.epoch_context(state, earth_rotation=earth_rotation)
    C = state.C_nb
    w_ib = np.array(state.omega_ib_b)
    w_eb = ctx[_p.CTX_IW:_p.CTX_IW + 3].copy()
    cv = ctx[_p.CTX_ICV:_p.CTX_ICV + 3].copy()
    eps = float(state.sens[eps_idx - 9]) if eps_idx >= 0 else 0.0
    D = np.zeros((3, layout.n))
    gidx, gax = np.array(layout.gidx), np.array(layout.gax)
    return float(wheel_row(np.array(state.lla), np.array(state.v_ned), C, w_ib, w_eb, cv,
                           np.ascontiguousarray(r, dtype=np.float64),
                           np.ascontiguousarray(u, dtype=np.float64), ctx[_p.CTX_OMEGA], gidx,
                           gax, layout.sg0, eps_idx, eps, H, row, D))


def ackermann_angles(theta_s: Any, wheelbase: float, track: float) -> tuple[Any, Any]:
    """Front-wheel angles (θ_L, θ_R), rad, of the centre angle θ_S (exact eq. 35, atan2 form).

    ``theta_s`` rad (positive left, any shape); ``wheelbase`` d_FB and ``track`` d_LR in m.
    """
    th = np.asarray(theta_s, dtype=np.float64)
    for name, val in (("wheelbase", wheelbase), ("track", track)):
        if not (isinstance(val, int | float) and math.isfinite(val) and val > 0):
            raise InputError(f"{name}: must be a finite number > 0 m, got {val!r}")
    k = track / (2.0 * wheelbase)
    s, c = np.sin(th), np.cos(th)
    return np.arctan2(s, c - k * s), np.arctan2(s, c + k * s)


def wheel_direction(wheel: str, theta_s: float, wheelbase: float,
                    track: float) -> np.ndarray:
    """Rolling direction u_W (3,) of ``wheel`` in body FRD for the centre angle θ_S (rad).

    Front wheels ``[cos θ, −sin θ, 0]`` (θ_L, θ_R of :func:`ackermann_angles`; the notes' FLU
    ``[cos θ, sin θ, 0]``, eq. 36), rear wheels ``[1, 0, 0]`` (eq. 44).
    """
    if wheel not in WHEEL_NAMES:
        raise InputError(f"wheel: expected one of {WHEEL_NAMES}, got {wheel!r}")
    if wheel in ("BL", "BR"):
        return np.array([1.0, 0.0, 0.0])
    th_l, th_r = ackermann_angles(theta_s, wheelbase, track)
    th = float(th_l if wheel == "FL" else th_r)
    return np.array([math.cos(th), -math.sin(th), 0.0])
