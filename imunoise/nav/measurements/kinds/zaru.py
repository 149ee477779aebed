"""Measurement unit ``zaru``: zero angular rate w.r.t. the Earth while static.

Model: the mean ω̂_eb_b over the static window (``CTX_ZW``/``CTX_ZT``, restarted after this unit
and whenever the vehicle moves) is zero, ``ẑ = w̄_ib − C_bn ω_ie`` (rad/s), ``r = ẑ``,
``δẑ = δω_ib − C_bn[ω_ie×]δψ − C_bn ∂ω_ie/∂N δN``, ``R = N_g²/T_window + σ²_zaru`` per axis
(N_g² the gyro white PSD; the correlation of this noise with the process noise is
neglected). 3 rows; no update while the window is empty.

Schedule: with ZUPT, every ``round(rate / zupt_rate_hz)`` IMU epochs while static, right after
it (order 40). NavConfig: ``zupt``, ``zupt_rate_hz``, ``zaru_sigma`` (floored at 1e-12 rad/s).
Parameters ``par``: σ_zaru (rad/s), N_g² of x, y, z (rad²/s). No table.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from imunoise.nav.filter import kernels as _k
from imunoise.nav.measurements import protocol as _p
from imunoise.nav.measurements.kinematics import omega_rows
from imunoise.nav.measurements.layout import (
    LAY_SG0,
    NavState,
    StateLayout,
    gyro_states,
    vec3,
)

__all__ = ["UNIT", "params", "predict", "prepare", "zaru"]


@njit(_p.PREDICT_SIG, cache=True)
def predict(pos: np.ndarray, v: np.ndarray, C: np.ndarray, sens: np.ndarray, qs: np.ndarray,
            ctx: np.ndarray, lay: np.ndarray, par: np.ndarray, data: np.ndarray, j: int,
            zhat: np.ndarray, r: np.ndarray, H: np.ndarray,
            R: np.ndarray) -> int:  # pragma: no cover - compiled
    """The protocol function (module docstring): 3 rows, rad/s.

    ẑ = ω̂_eb_b = w̄_ib − C_bn ω_ie (rad/s), ``δẑ = δω_ib − C_bn[ω_ie×]δψ − C_bn ∂ω_ie/∂N δN``.
    """
    zt = ctx[_p.CTX_ZT]
    if not zt > 0.0:
        return _p.NO_UPDATE
    gidx, gax = gyro_states(lay)
    wm = np.empty(3)
    D = np.empty((3, H.shape[1]))
    for i in range(3):
        wm[i] = ctx[_p.CTX_ZW + i] / zt
    w_ie = np.empty(3)
    dW = np.empty(3)
    _k.earth_terms(pos[0], pos[2], ctx[_p.CTX_OMEGA], w_ie, dW)
    omega_rows(D, gidx, gax, lay[LAY_SG0], wm)
    H[0:3, :] = 0.0
    for i in range(3):
        zhat[i] = wm[i] - (C[0, i] * w_ie[0] + C[1, i] * w_ie[1] + C[2, i] * w_ie[2])
        # −C_bn [ω_ie×]: row i = −Σ_k C[k, i] [ω_ie×][k, :]
        H[i, 6] = -(C[1, i] * w_ie[2] - C[2, i] * w_ie[1])
        H[i, 7] = -(-C[0, i] * w_ie[2] + C[2, i] * w_ie[0])
        H[i, 8] = -(C[0, i] * w_ie[1] - C[1, i] * w_ie[0])
        H[i, 0] = -(C[0, i] * dW[0] + C[1, i] * dW[1] + C[2, i] * dW[2])
        for jj in range(9, H.shape[1]):
            H[i, jj] = D[i, jj]
    for i in range(3):
        r[i] = zhat[i]
        R[i] = par[1 + i] / zt + par[0] ** 2
    return 3


def params(gyro_psd: Any, sigma: float = 1e-12) -> np.ndarray:
    """The unit's parameter vector: the extra 1σ (rad/s, > 0) and the gyro white PSD N_g² of
    x, y, z (rad²/s)."""
    return np.concatenate([[max(float(sigma), 1e-12)], vec3("gyro_psd", gyro_psd)])


def prepare(ctx: _p.RunContext) -> _p.UnitData | None:
    """Parameters of a run (None with ``zupt=False``)."""
    cfg = ctx.config
    if not cfg.zupt:
        return None
    return _p.UnitData(params(ctx.layout.qg, cfg.zaru_sigma),
                       every=max(1, round(ctx.rate / cfg.zupt_rate_hz)))


UNIT = _p.MeasurementUnit(
    name="zaru", predict=predict, prepare=prepare, max_rows=3, dof=3,
    schedule=_p.Schedule(by="epochs", when="static", consumes_window=True), order=40,
    config=("zupt", "zupt_rate_hz", "zaru_sigma"),
    description="zero mean angular rate w.r.t. the Earth over the static window, rad/s")


def zaru(state: NavState, layout: StateLayout,
         earth_rotation: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Zero angular rate w.r.t. the Earth: ẑ = ω̂_eb_b (rad/s, ``state.omega_ib_b`` as the
    window mean) and H (3, n) (the unit itself)."""
    ctx = _p.epoch_context(state, earth_rotation=earth_rotation)
    inn = _p.evaluate(UNIT, state, layout, params(layout.qg), ctx=ctx)
    return inn.zhat, inn.H
