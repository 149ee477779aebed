"""Measurement unit ``gnss_vel``: the GNSS antenna velocity (Doppler).

Model: the antenna velocity w.r.t. the Earth in NED, ``ẑ = v_n + C_nb(ω_eb_b × l_b)`` with
``ω_eb = ω̂_ib − C_bn ω_ie`` (``ω̂_ib`` the corrected rate of the IMU interval); ``r = ẑ − z``
(m/s), ``R = diag(σ²_v)`` of the fix; ``δẑ = δv − [(C(ω_eb × l))×]δψ − C[l×]δω_eb`` with
``δω_eb = δω_ib − C_bn[ω_ie×]δψ − C_bn ∂ω_ie/∂N δN``. Not affected by the GNSS position-error
states.

Robust (Huber-type down-weighting) and recovering the velocity covariance after
``NavConfig.reject_streak`` consecutive rejections (the loop's generic path); σ_v scaled by
``NavConfig.gnss_sigma_scale``, then floored by the fix quality: σ_v ≥
``NavConfig.gnss_sigma_floor_m.velocity`` (0.05 m/s) for the qualities 2 … 6 (not RTK fixed,
not unknown); dead-reckoning fixes (quality 7) are skipped (counted).

Schedule: at the fix time stamps (its own table, the same times as ``gnss_pos``), after the
position (order 60); not while the heading is unknown. NavConfig: ``use_gnss_velocity``,
``gnss_lever_arm_b`` (used only when the fixes carry a velocity). Parameters ``par``: lever
(3, m FRD). Table: t (s), v N, E, D (m/s), σ²_v N, E, D (m²/s²), optionally a skip flag
(nonzero: not used; ``prepare`` adds it).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from imunoise.nav.filter import kernels as _k
from imunoise.nav.inputs import Q_DEAD_RECKONING
from imunoise.nav.measurements import protocol as _p
from imunoise.nav.measurements.kinematics import add_gyro_rows, body_point, omega_rows
from imunoise.nav.measurements.layout import (
    LAY_SG0,
    NavState,
    StateLayout,
    gyro_states,
    vec3,
)

__all__ = ["UNIT", "gnss_velocity", "params", "predict", "prepare"]


@njit(_p.PREDICT_SIG, cache=True)
def predict(pos: np.ndarray, v: np.ndarray, C: np.ndarray, sens: np.ndarray, qs: np.ndarray,
            ctx: np.ndarray, lay: np.ndarray, par: np.ndarray, data: np.ndarray, j: int,
            zhat: np.ndarray, r: np.ndarray, H: np.ndarray,
            R: np.ndarray) -> int:  # pragma: no cover - compiled
    """The protocol function (module docstring): 3 rows, m/s.

    Antenna velocity w.r.t. the Earth in NED: ẑ = v + C (ω_eb × l); H (3, n):
    ``δẑ = δv − [(C(ω_eb × l))×]δψ − C[l×]δω_eb`` with ``δω_eb = δω_ib − C_bn[ω_ie×]δψ −
    C_bn ∂ω_ie/∂N δN``.
    """
    if data.shape[1] > 7 and data[j, 7] != 0.0:
        return _p.SKIPPED  # a dead-reckoning fix (quality 7)
    gidx, gax = gyro_states(lay)
    D = np.empty((3, H.shape[1]))
    w_ib = ctx[_p.CTX_WIB:_p.CTX_WIB + 3]
    lever = par[0:3]
    w_ie = np.empty(3)
    dW = np.empty(3)
    _k.earth_terms(pos[0], pos[2], ctx[_p.CTX_OMEGA], w_ie, dW)
    w_eb = np.empty(3)
    for i in range(3):
        w_eb[i] = w_ib[i] - (C[0, i] * w_ie[0] + C[1, i] * w_ie[1] + C[2, i] * w_ie[2])
    zero = np.empty(3)  # v = 0 (np.empty + fill: no np.zeros kernel to compile)
    for i in range(3):
        zero[i] = 0.0
    wb = np.empty(3)
    Jv = np.empty((3, 3))
    Jpsi = np.empty((3, 3))
    JN = np.empty(3)
    Jw = np.empty((3, 3))
    # body-point machinery with v = 0 gives ω_eb × l and its ψ, N, ω blocks in body axes
    body_point(C, zero, w_eb, lever, w_ie, dW, wb, Jv, Jpsi, JN, Jw)
    omega_rows(D, gidx, gax, lay[LAY_SG0], w_ib)
    H[0:3, :] = 0.0
    for i in range(3):
        a = C[i, 0] * wb[0] + C[i, 1] * wb[1] + C[i, 2] * wb[2]
        zhat[i] = v[i] + a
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
        for jj in range(3):
            s = 0.0
            for k in range(3):
                s += C[i, k] * Jpsi[k, jj]
            H[i, 6 + jj] += s
        H[i, 0] += C[i, 0] * JN[0] + C[i, 1] * JN[1] + C[i, 2] * JN[2]
        add_gyro_rows(H, i, C[i, 0], C[i, 1], C[i, 2], Jw, D)
    for i in range(3):
        r[i] = zhat[i] - data[j, 1 + i]
        R[i] = data[j, 4 + i]
    return 3


def params(lever_arm_b: Any) -> np.ndarray:
    """The unit's parameter vector: the antenna lever arm (3,), m, body FRD."""
    return vec3("lever_arm_b", lever_arm_b)


def prepare(ctx: _p.RunContext) -> _p.UnitData | None:
    """Parameters and table of a run (None unless ``use_gnss_velocity`` and fix velocities)."""
    g = ctx.gnss
    if g is None or not (ctx.config.use_gnss_velocity and g.has_v):
        return None
    vvar = np.asarray(g.vvar, dtype=np.float64)
    skip = np.zeros(g.time.size)
    if g.quality is not None:
        q = np.asarray(g.quality, dtype=np.int64)
        fl = ctx.config.gnss_sigma_floor_m.velocity_table()[q]
        vvar = np.maximum(vvar, (fl * fl)[:, None])
        skip = (q == Q_DEAD_RECKONING).astype(np.float64)
    tab = np.column_stack([g.time, g.v, vvar, skip])
    return _p.UnitData(params(ctx.lever_gnss), tab, start=_p.first_row(g.time, ctx))


UNIT = _p.MeasurementUnit(
    name="gnss_vel", predict=predict, prepare=prepare, max_rows=3, dof=3,
    schedule=_p.Schedule(by="table", needs_heading=True), order=60,
    config=("use_gnss_velocity", "gnss_lever_arm_b", "gnss_sigma_scale", "huber_alpha",
            "reject_streak", "gnss_sigma_floor_m"),
    description="GNSS antenna velocity w.r.t. the Earth, NED m/s",
    robust=True, recovery=("vel",))


def gnss_velocity(state: NavState, layout: StateLayout, lever_arm_b: Any,
                  earth_rotation: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Predicted antenna velocity w.r.t. the Earth (NED, m/s) and H (3, n) (the unit itself)."""
    ctx = _p.epoch_context(state, earth_rotation=earth_rotation)
    row = np.zeros((1, 7))
    inn = _p.evaluate(UNIT, state, layout, params(lever_arm_b), row, 0, ctx=ctx)
    return inn.zhat, inn.H

