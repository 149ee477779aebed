"""Measurement unit ``zupt``: zero velocity update while static.

Model: ``ẑ = v_n`` (NED m/s), z = 0, ``r = ẑ``, ``H = [0, I, 0 …]``, ``R = σ²_zupt I`` (3 rows).

Schedule: every ``round(rate / zupt_rate_hz)`` IMU epochs while static (order 30). NavConfig:
``zupt``, ``zupt_rate_hz``, ``zupt_sigma``. Parameters ``par``: σ (m/s). No table.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from imunoise.nav.measurements import protocol as _p
from imunoise.nav.measurements.layout import NavState, StateLayout

__all__ = ["UNIT", "params", "predict", "prepare", "zupt"]


@njit(_p.PREDICT_SIG, cache=True)
def predict(pos: np.ndarray, v: np.ndarray, C: np.ndarray, sens: np.ndarray, qs: np.ndarray,
            ctx: np.ndarray, lay: np.ndarray, par: np.ndarray, data: np.ndarray, j: int,
            zhat: np.ndarray, r: np.ndarray, H: np.ndarray,
            R: np.ndarray) -> int:  # pragma: no cover - compiled
    """The protocol function (module docstring): 3 rows, m/s; ẑ = v_n, H = [0, I, 0 ...]."""
    H[0:3, :] = 0.0
    for i in range(3):
        zhat[i] = v[i]
        H[i, 3 + i] = 1.0
    for i in range(3):
        r[i] = zhat[i]
        R[i] = par[0] ** 2
    return 3


def params(sigma: float = 0.02) -> np.ndarray:
    """The unit's parameter vector: the 1σ of the zero velocity, m/s."""
    return np.array([float(sigma)])


def prepare(ctx: _p.RunContext) -> _p.UnitData | None:
    """Parameters of a run (None with ``zupt=False``)."""
    cfg = ctx.config
    if not cfg.zupt:
        return None
    return _p.UnitData(params(cfg.zupt_sigma), every=max(1, round(ctx.rate / cfg.zupt_rate_hz)))


UNIT = _p.MeasurementUnit(
    name="zupt", predict=predict, prepare=prepare, max_rows=3, dof=3,
    schedule=_p.Schedule(by="epochs", when="static"), order=30,
    config=("zupt", "zupt_rate_hz", "zupt_sigma"),
    description="zero velocity while static, NED m/s")


def zupt(state: NavState, layout: StateLayout) -> tuple[np.ndarray, np.ndarray]:
    """Zero-velocity prediction ẑ = v_n (m/s) and H (3, n) (the unit itself)."""
    inn = _p.evaluate(UNIT, state, layout, params())
    return inn.zhat, inn.H
