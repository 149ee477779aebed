"""New measurement kinds written here, registered and run through the public filter API
(imunoise.nav.filter.ekf.run) with no edit to the compiled loop: a barometric height that must
pull the state, a probe of the χ² gate at 0.99 and 1.01 of its threshold for 1, 3 and 7 rows
(a variable-size measurement), and a unit that breaks the protocol."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from imunoise.constants import OMEGA_EARTH
from imunoise.errors import InputError
from imunoise.geo import attitude, earth
from imunoise.nav import measurements as M
from imunoise.nav.filter import dynamics, ekf
from imunoise.nav.filter import loop as _loop
from imunoise.nav.measurements import protocol as P
from imunoise.noise.models import AxisNoise, NoiseModel

LLA = np.array([0.8, 0.2, 250.0])


@njit(P.PREDICT_SIG)
def baro_predict(pos: np.ndarray, v: np.ndarray, C: np.ndarray, sens: np.ndarray,
                 qs: np.ndarray, ctx: np.ndarray, lay: np.ndarray, par: np.ndarray,
                 data: np.ndarray, j: int, zhat: np.ndarray, r: np.ndarray, H: np.ndarray,
                 R: np.ndarray) -> int:  # pragma: no cover - compiled
    """Barometric height: ẑ = ĥ (m); ĥ = h − δD, so H = −1 at δD; R = σ² (par[0] m)."""
    zhat[0] = pos[2]
    r[0] = pos[2] - data[j, 1]
    H[0, :] = 0.0
    H[0, 2] = -1.0
    R[0] = par[0] ** 2
    return 1


@njit(P.PREDICT_SIG)
def probe_predict(pos: np.ndarray, v: np.ndarray, C: np.ndarray, sens: np.ndarray,
                  qs: np.ndarray, ctx: np.ndarray, lay: np.ndarray, par: np.ndarray,
                  data: np.ndarray, j: int, zhat: np.ndarray, r: np.ndarray, H: np.ndarray,
                  R: np.ndarray) -> int:  # pragma: no cover - compiled
    """m = data[j, 1] rows (varies per row), r = data[j, 2:2 + m], H = 0, R = 1: NIS = Σr²."""
    m = int(data[j, 1])
    for i in range(m):
        zhat[i] = data[j, 2 + i]
        r[i] = data[j, 2 + i]
        H[i, :] = 0.0
        R[i] = 1.0
    return m


def _model() -> NoiseModel:
    return NoiseModel.isotropic(AxisNoise("gyro", white=1e-6, turn_on_bias=1e-5),
                                AxisNoise("accel", white=1e-4, turn_on_bias=1e-3))


def _static_run(extra: tuple[M.MeasurementUnit, ...] = (), seconds: float = 20.0,
                alpha: float = 1e-4) -> ekf.NavResult:
    """A noise-free static IMU (FRD) from a given initial state, no GNSS, no ZUPT/NHC."""
    rate = 100.0
    t = np.arange(round(seconds * rate) + 1) / rate
    C = attitude.rpy_to_dcm([0.01, -0.02, 0.7])
    g = float(earth.normal_gravity(LLA[0], LLA[2]))
    f = C.T @ np.array([0.0, 0.0, -g])
    w = C.T @ (OMEGA_EARTH * np.array([math.cos(LLA[0]), 0.0, -math.sin(LLA[0])]))
    imu = ekf.ImuInput(t, np.tile(w, (t.size, 1)), np.tile(f, (t.size, 1)))
    init = ekf.InitialState(0.0, LLA, [0.0, 0.0, 0.0], attitude.dcm_to_rpy(C),
                            sigma_nav=[1.0] * 3 + [0.1] * 3 + [0.01] * 3)
    cfg = ekf.NavConfig(body_frame="frd", zupt=False, nhc=False, gating_alpha=alpha)
    with M.registered(*extra):
        return ekf.run(imu, _model(), cfg, initial=init)


def _baro(offset: float) -> M.MeasurementUnit:
    times = np.arange(1.0, 20.0, 0.2)
    table = np.column_stack([times, np.full(times.size, LLA[2] + offset)])

    def prepare(ctx: P.RunContext) -> P.UnitData:
        return P.UnitData([0.05], table)

    return M.MeasurementUnit("baro", baro_predict, prepare, max_rows=1, dof=1, order=70,
                             description="barometric height, m")


def test_a_new_kind_registered_from_a_test_pulls_the_state() -> None:
    plain = _static_run()
    n_sig = len(_loop.run.signatures)
    res = _static_run((_baro(3.0),))
    assert len(_loop.run.signatures) == n_sig  # the compiled loop was not even recompiled
    st = res.stat("baro")
    assert [s.kind for s in res.stats] == [*ekf.KINDS, "baro"]
    assert st.dof == 1 and st.n_accepted == 95 and st.n_rejected == 0
    sel = res.update_kind == len(ekf.KINDS)
    assert sel.sum() == 95 and np.all(res.update_dof[sel] == 1)
    # the height follows the barometer (3 m above the start), the plain run stays put
    assert abs(plain.lla[-1, 2] - LLA[2]) < 1e-3
    assert res.lla[-1, 2] == pytest.approx(LLA[2] + 3.0, abs=0.05)
    assert res.sigma_pos[-1, 2] < 0.05 < plain.sigma_pos[-1, 2]
    assert "baro" not in [u.name for u in M.units()]  # registered() cleaned up


@pytest.mark.parametrize("gating_alpha", [None, 0.01])
def test_the_gate_at_099_and_101_of_its_threshold_for_1_3_and_7_rows(
        gating_alpha: float | None) -> None:
    """The loop gates each update with χ²_m of the rows it returned: NIS = 0.99 threshold
    accepted, 1.01 rejected, for m = 1, 3, 7 in one unit; the unit's own gating_alpha, else
    NavConfig.gating_alpha."""
    alpha = 1e-4 if gating_alpha is None else gating_alpha
    thr = dynamics.gate_thresholds(alpha, 7)
    rows, want = [], []
    for i, (m, c) in enumerate((m, c) for m in (1, 3, 7) for c in (0.99, 1.01)):
        rows.append([2.0 + 2.0 * i, m] + [math.sqrt(c * thr[m] / m)] * m + [0.0] * (7 - m))
        want.append((m, c))
    table = np.array(rows)
    unit = M.MeasurementUnit("probe", probe_predict, lambda ctx: P.UnitData([0.0], table),
                             max_rows=7, gating_alpha=gating_alpha)
    res = _static_run((unit,))
    sel = res.update_kind == len(ekf.KINDS)
    assert sel.sum() == 6
    for (m, c), nis, dof, status in zip(want, res.update_nis[sel], res.update_dof[sel],
                                        res.update_status[sel], strict=True):
        assert dof == m and nis == pytest.approx(c * thr[m], rel=1e-12)
        assert status == (1 if c < 1.0 else 0), (m, c, nis, thr[m])
    st = res.stat("probe")
    assert (st.n_accepted, st.n_rejected, st.dof) == (3, 3, 1)


def test_a_unit_that_returns_more_rows_than_declared_is_named() -> None:
    table = np.array([[2.0, 3.0, 0.1, 0.1, 0.1]])
    liar = M.MeasurementUnit("liar", probe_predict, lambda ctx: P.UnitData([0.0], table),
                             max_rows=2)
    with pytest.raises(InputError, match=r"'liar'.*max_rows \(2\)"):
        _static_run((liar,), seconds=3.0)


def test_prepare_must_return_unit_data() -> None:
    bad = M.MeasurementUnit("bad", probe_predict, lambda ctx: {"table": None},  # type: ignore
                            max_rows=1)
    with pytest.raises(InputError, match=r"'bad'.*UnitData"):
        _static_run((bad,), seconds=1.0)
