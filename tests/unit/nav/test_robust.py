"""Robust updates of the filter loop (issue 11): Huber-type weighting, recovery from rejection
streaks, the covariance inflation, the consistency monitor and the new NavConfig checks.

The loop-level tests register a barometric-height unit (H = −1 on δD) on the noise-free static
IMU of :mod:`tests.unit.nav.test_measurement_kinds`, flagged ``robust`` or with ``recovery``
states: the generic update path, not a unit, does the work.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from imunoise.errors import InputError
from imunoise.nav import measurements as M
from imunoise.nav.filter import dynamics, ekf, result
from imunoise.nav.measurements import protocol as P
from tests.unit.nav.test_measurement_kinds import LLA, _static_run, baro_predict

SIG = 0.5  # baro 1σ, m


def _baro(times: np.ndarray, heights: np.ndarray, **kw: object) -> M.MeasurementUnit:
    table = np.column_stack([times, heights])
    return M.MeasurementUnit("baro", baro_predict, lambda ctx: P.UnitData([SIG], table),
                             max_rows=1, dof=1, order=70, **kw)  # type: ignore[arg-type]


def _at(res: ekf.NavResult, t: float) -> int:
    i = int(np.argmin(np.abs(res.time - t)))
    assert abs(res.time[i] - t) < 1e-9
    return i


def test_huber_weighting_inflates_r_by_nis_over_the_huber_point() -> None:
    """An innovation with h < NIS ≤ gate is applied with R × NIS/h (status 2, the factor in
    update_scale), and the posterior variance is that of the update with the inflated R."""
    t_u = 2.0
    # the prior variance of δD at t_u: a run whose only baro sample is rejected changes nothing
    probe = _static_run((_baro(np.array([t_u]), np.array([LLA[2] + 1e3]), robust=True),))
    p = float(probe.P_diag[_at(probe, t_u), 2])
    R = SIG ** 2
    thr = dynamics.gate_thresholds(1e-4, 1)[1]
    h = dynamics.gate_thresholds(ekf.NavConfig().huber_alpha, 1)[1]
    nis = 0.5 * (h + thr)
    dz = math.sqrt(nis * (p + R))
    res = _static_run((_baro(np.array([t_u]), np.array([LLA[2] + dz]), robust=True),))
    sel = res.update_kind == len(ekf.KINDS)
    assert res.update_status[sel][0] == dynamics.S_DOWNWEIGHTED
    assert res.update_nis[sel][0] == pytest.approx(nis, rel=1e-9)
    w = nis / h
    assert res.update_scale[sel][0] == pytest.approx(w, rel=1e-12)
    i = _at(res, t_u)
    assert res.P_diag[i, 2] == pytest.approx(p * R * w / (p + R * w), rel=1e-9)
    # the height moved by K r with the inflated R
    assert res.lla[i, 2] - LLA[2] == pytest.approx(dz * p / (p + R * w), rel=1e-6)
    st = res.stat("baro")
    assert (st.n_accepted, st.n_downweighted, st.n_rejected) == (1, 1, 0)
    # not robust (or huber_alpha = 0): the same innovation inside the gate is a plain update
    plain = _static_run((_baro(np.array([t_u]), np.array([LLA[2] + dz])),))
    sp = plain.update_kind == len(ekf.KINDS)
    assert plain.update_status[sp][0] == dynamics.S_ACCEPTED and plain.update_scale[sp][0] == 1
    assert plain.P_diag[i, 2] == pytest.approx(p * R / (p + R), rel=1e-9)


def test_robust_unit_keeps_the_hard_gate_at_its_threshold() -> None:
    """With robust weighting the gate itself is unchanged: 1.01 × threshold is rejected."""
    t_u = 2.0
    probe = _static_run((_baro(np.array([t_u]), np.array([LLA[2] + 1e3]), robust=True),))
    p = float(probe.P_diag[_at(probe, t_u), 2])
    thr = dynamics.gate_thresholds(1e-4, 1)[1]
    res = _static_run((_baro(np.array([t_u]), np.array([LLA[2] + math.sqrt(
        1.01 * thr * (p + SIG ** 2))]), robust=True),))
    sel = res.update_kind == len(ekf.KINDS)
    assert res.update_status[sel][0] == dynamics.S_REJECTED


def test_recovery_after_a_rejection_streak() -> None:
    """A barometer 8 m off (σ 0.5 m, P_DD ≈ 1 m²): every sample is rejected; with recovery
    states the 10th rejection inflates P_DD and applies the innovation, and the height follows
    the barometer from then on; without recovery states the rejections go on (until the free
    vertical channel's P has grown to the offset)."""
    times = np.arange(1.0, 20.0, 0.5)
    z = np.full(times.size, LLA[2] + 8.0)
    res = _static_run((_baro(times, z, recovery=("pos",)),))
    sel = res.update_kind == len(ekf.KINDS)
    st = res.update_status[sel]
    n = ekf.NavConfig().reject_streak
    assert np.all(st[:n - 1] == dynamics.S_REJECTED) and st[n - 1] == dynamics.S_RECOVERED
    assert np.all(st[n:] == dynamics.S_ACCEPTED)
    assert res.update_scale[sel][n - 1] > 1.0
    s = res.stat("baro")
    assert (s.n_recoveries, s.n_rejected, s.n_accepted) == (1, n - 1, times.size - n)
    t_rec = res.update_time[sel][n - 1]
    assert any(f"baro: recovery at t = {t_rec:.2f} s" in w for w in res.warnings)
    assert res.lla[-1, 2] == pytest.approx(LLA[2] + 8.0, abs=0.3)
    never = _static_run((_baro(times, z),))
    assert never.stat("baro").n_recoveries == 0
    sn = never.update_status[never.update_kind == len(ekf.KINDS)]
    assert np.all(sn[:n + 5] == dynamics.S_REJECTED)   # only the free vertical drift ends it


def test_recovery_states_must_exist() -> None:
    times = np.arange(1.0, 3.0, 0.5)
    bad = _baro(times, np.full(times.size, LLA[2]), recovery=("nope",))
    with pytest.raises(InputError, match=r"recovery: 'nope'"):
        _static_run((bad,), seconds=3.0)
    with pytest.raises(InputError, match="recovery"):
        _baro(times, times, recovery="pos")


def test_inflate_for_reaches_the_expected_nis_on_the_named_states_only() -> None:
    rng = np.random.default_rng(3)
    n, m = 12, 3
    A = rng.normal(size=(n, n))
    Pm = 0.01 * (A @ A.T) + 1e-3 * np.eye(n)
    H = np.zeros((m, n))
    H[:, 0:3] = np.eye(3)
    H[:, 6:9] = 0.1 * rng.normal(size=(3, 3))
    Rd = np.full(m, 0.25)
    r = np.array([30.0, -12.0, 4.0])
    mask = np.zeros(n)
    mask[0:6] = 1.0
    P2 = Pm.copy()
    w = (np.zeros((n, m)), np.zeros((m, m)), np.zeros((m, m)))
    lam = dynamics.inflate_for(P2, H, r, Rd, m, mask, float(m), *w)
    assert lam > 1.0
    nis = float(r @ np.linalg.solve(H @ P2 @ H.T + np.diag(Rd), r))
    assert nis <= m * (1 + 1e-9)
    np.testing.assert_array_equal(P2[6:, 6:], Pm[6:, 6:])           # unnamed states kept
    np.testing.assert_allclose(P2[:6, :6], lam * Pm[:6, :6], rtol=1e-12)
    np.testing.assert_allclose(P2[:6, 6:], math.sqrt(lam) * Pm[:6, 6:], rtol=1e-12)
    assert np.min(np.linalg.eigvalsh(P2)) > 0.0
    # states that do not explain the innovation: no runaway inflation
    P3 = Pm.copy()
    P3[9:, :9] = 0.0
    P3[:9, 9:] = 0.0
    off = np.zeros(n)
    off[9:] = 1.0
    assert dynamics.inflate_for(P3, H, r, Rd, m, off, float(m), *w) <= 2.0


def test_consistency_monitor_names_kind_factor_and_time() -> None:
    kinds = (("gnss_pos", 3),)
    t = np.arange(0.0, 300.0, 1.0)
    med = 2.365973884375338  # χ²₃ median
    rng = np.random.default_rng(0)
    nis = rng.chisquare(3, t.size)
    nis[t >= 151] = 40.0 * med
    st = np.where(nis > 21.1, 0, 1).astype(np.int8)
    out_t = np.arange(0.0, 300.0, 0.1)
    ok, why = result.consistency(out_t, t, np.zeros(t.size, np.int8), nis,
                                 np.full(t.size, 3, np.int8), st, kinds, (True,), 60.0, 10.0)
    assert why is not None and "GNSS position innovations 40x" in why
    assert "last 60 s" in why and "diverged" in why
    t_trip = float(why.split("from t = ")[1].split(" s")[0])
    assert 151 < t_trip < 151 + 35              # the median of the window flips halfway
    assert ok[out_t < 150].all() and not ok[out_t > 190].any()
    # a burst of 5 outliers in a consistent run: no verdict, invalid only during the streak
    nis2 = rng.chisquare(3, t.size)
    nis2[100:105] = 1e4
    st2 = np.where(nis2 > 21.1, 0, 1).astype(np.int8)
    ok2, why2 = result.consistency(out_t, t, np.zeros(t.size, np.int8), nis2,
                                   np.full(t.size, 3, np.int8), st2, kinds, (True,), 60.0, 10.0)
    assert why2 is None
    assert not ok2[(out_t >= 102) & (out_t < 105)].any() and ok2[out_t >= 106].all()
    # not monitored: never judged
    ok3, why3 = result.consistency(out_t, t, np.zeros(t.size, np.int8), nis,
                                   np.full(t.size, 3, np.int8), st, kinds, (False,), 60.0, 10.0)
    assert why3 is None and ok3.all()


def test_repeated_recoveries_fail_the_verdict() -> None:
    kinds = (("gnss_pos", 3),)
    t = np.arange(0.0, 300.0, 1.0)
    nis = np.full(t.size, 3.0)
    st = np.ones(t.size, np.int8)
    for tr in (60, 90, 130):
        st[tr], nis[tr] = dynamics.S_RECOVERED, 1e5
    _, why = result.consistency(t, t, np.zeros(t.size, np.int8), nis,
                                np.full(t.size, 3, np.int8), st, kinds, (True,), 60.0, 10.0)
    assert why is not None and "GNSS position innovations" in why and "60, 90, 130" in why
    st[130] = 1
    _, why = result.consistency(t, t, np.zeros(t.size, np.int8), nis,
                                np.full(t.size, 3, np.int8), st, kinds, (True,), 60.0, 10.0)
    assert why is None


@pytest.mark.parametrize(("kw", "match"), [
    ({"reject_streak": -1}, "reject_streak"), ({"reject_streak": 2.5}, "reject_streak"),
    ({"huber_alpha": 1e-5}, "huber_alpha"), ({"huber_alpha": 1.0}, "huber_alpha"),
    ({"gnss_sigma_scale": 0.0}, "gnss_sigma_scale"),
    ({"consistency_nis_ratio": 1.0}, "consistency_nis_ratio"),
    ({"consistency_window_s": -1.0}, "consistency_window_s"),
    ({"sigma_pos_limit": 0.0}, "sigma_pos_limit")])
def test_navconfig_checks_name_the_parameter(kw: dict[str, float], match: str) -> None:
    with pytest.raises(InputError, match=f"NavConfig.{match}"):
        ekf.NavConfig(**kw)  # type: ignore[arg-type]
    assert ekf.NavConfig(huber_alpha=0.0).huber_alpha == 0.0
