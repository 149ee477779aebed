"""Measurement unit ``nhc``: the non-holonomic constraint of a land vehicle.

Model: the lateral and vertical body velocity of a vehicle point r (``NavConfig.nhc_lever_arm_b``,
default the rear-axle centre from the wheel lever arms, else the IMU) is zero,
``ẑ = u_yᵀ(C_bn v_n + ω_eb_b × r)``, ``u_zᵀ(…)`` with u_y = body y, u_z = body z (the
wheel-speed expression of :func:`.wheel_speed.wheel_row` without a scale state; IMU axes
assumed aligned with the vehicle), z = 0, ``r = ẑ`` (m/s), ``R = diag(σ_y², σ_z²)`` (2 rows).
ω̂_eb uses the epoch's ω_ie (``CTX_WIE``) and the interval's corrected rate.

Schedule: every ``round(rate / nhc_rate_hz)`` IMU epochs while moving (order 20). NavConfig:
``nhc``, ``nhc_sigma``, ``nhc_lever_arm_b``, ``nhc_rate_hz``. Parameters ``par``: r (3, m
FRD), σ_y, σ_z (m/s). No table.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from imunoise.nav.measurements import protocol as _p
from imunoise.nav.measurements.kinds.wheel_speed import wheel_row
from imunoise.nav.measurements.layout import LAY_SG0, NavState, StateLayout, gyro_states, vec3

__all__ = ["UNIT", "nhc", "params", "predict", "prepare"]


@njit(_p.PREDICT_SIG, cache=True)
def predict(pos: np.ndarray, v: np.ndarray, C: np.ndarray, sens: np.ndarray, qs: np.ndarray,
            ctx: np.ndarray, lay: np.ndarray, par: np.ndarray, data: np.ndarray, j: int,
            zhat: np.ndarray, r: np.ndarray, H: np.ndarray,
            R: np.ndarray) -> int:  # pragma: no cover - compiled
    """The protocol function (module docstring): 2 rows, m/s."""
    gidx, gax = gyro_states(lay)
    sg0 = lay[LAY_SG0]
    cvm = np.empty(3)
    w_eb = np.empty(3)
    u = np.empty(3)
    D = np.empty((3, H.shape[1]))
    w_ib = ctx[_p.CTX_WIB:_p.CTX_WIB + 3]
    for i in range(3):
        cvm[i] = C[0, i] * v[0] + C[1, i] * v[1] + C[2, i] * v[2]
        w_eb[i] = w_ib[i] - (C[0, i] * ctx[_p.CTX_WIE] + C[1, i] * ctx[_p.CTX_WIE + 1]
                             + C[2, i] * ctx[_p.CTX_WIE + 2])
    lever = par[0:3]
    for m in range(2):
        u[0], u[1], u[2] = 0.0, 1.0 - m, float(m)
        zp = wheel_row(pos, v, C, w_ib, w_eb, cvm, lever, u, ctx[_p.CTX_OMEGA], gidx, gax, sg0,
                       -1, 0.0, H, m, D)
        zhat[m] = zp
        r[m] = zp
        R[m] = par[3] ** 2 if m == 0 else par[4] ** 2
    return 2


def params(lever_arm_b: Any, sigma: Any = (0.05, 0.3)) -> np.ndarray:
    """The unit's parameter vector: the constrained point (3,), m, body FRD, and the 1σ of the
    lateral and vertical constraint (2,), m/s."""
    s = np.array(sigma, dtype=np.float64).ravel()
    return np.concatenate([vec3("lever_arm_b", lever_arm_b), s[:2]])


def prepare(ctx: _p.RunContext) -> _p.UnitData | None:
    """Parameters of a run (None with ``nhc=False``)."""
    cfg = ctx.config
    if not cfg.nhc:
        return None
    return _p.UnitData(params(ctx.lever_nhc, cfg.nhc_sigma),
                       every=max(1, round(ctx.rate / cfg.nhc_rate_hz)))


UNIT = _p.MeasurementUnit(
    name="nhc", predict=predict, prepare=prepare, max_rows=2, dof=2,
    schedule=_p.Schedule(by="epochs", when="moving"), order=20,
    config=("nhc", "nhc_sigma", "nhc_lever_arm_b", "nhc_rate_hz"),
    description="zero lateral and vertical body velocity of a vehicle point, m/s")


def nhc(state: NavState, layout: StateLayout, lever_arm_b: Any,
        earth_rotation: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Lateral and vertical body velocity (FRD y, z; m/s) of a vehicle point and H (2, n)
    (the unit itself)."""
    ctx = _p.epoch_context(state, earth_rotation=earth_rotation)
    inn = _p.evaluate(UNIT, state, layout, params(lever_arm_b), ctx=ctx)
    return inn.zhat, inn.H
