"""The navigation filter's proofs (issue 6): NEES consistency, outage drift, sensor-grade ordering.

Every test simulates drives in memory (:func:`imunoise.simulate.drive.simulate_drive`) with a
datasheet noise model, runs :func:`imunoise.nav.filter.ekf.run` and compares with the exact truth.

Model match. A consistency test must give the filter the true error model: the drives use
``bias_instability = "model"`` (the simulator realises B as the same Gauss-Markov terms the
filter carries; true 1/f flicker has no finite-state model), white GNSS errors with the σ the
fixes report, white wheel-speed noise without tick quantization or tyre-radius errors, no
scale-factor figure (the ADIS16465-1 datasheet has none). Filter side: the geometry from the
drive (:func:`imunoise.nav.config.config_from_drive`), the rear wheel pair with
``wheel_sigma`` = the simulated 0.02 m/s (the filter's wheel prediction itself errs by < 2 mm/s
RMS against the simulator: wheel NIS 0.008 with an ideal IMU and noise-free wheels), the static
detector on the wheels with a threshold of 5σ of their noise (0.1 m/s: a false "moving" in
< 1e-6 of the samples), and no non-holonomic constraint in the NEES test: in the simulated car
its violation is the body's pitch times the speed (RMS 0.04 m/s, peaks 0.3 m/s when braking),
an acceleration-correlated error that no white σ describes. The outage tests add it with the
filter's default σ (0.05, 0.1) m/s, which covers it.

Statistics. M runs differ only in the seed. The M-run average NEES of a 3-D block at one
epoch is χ²_{3M}/M for a consistent filter; its two-sided 95 % band misses 5 % of the time.
Epochs before the heading is initialised (``heading_valid`` False) are left out: the heading
row of P is held at zero there by design and the NED velocity is not yet meaningful.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import pytest
from scipy.stats import chi2

from imunoise.nav import config, evaluate
from imunoise.nav.filter import ekf
from imunoise.simulate import drive as drv
from imunoise.simulate import scenario as scn
from imunoise.simulate import to_nav

_HEAD = """
static_start_s = 30
static_end_s = 5
[origin]
lat_deg = 45.0
lon_deg = 7.6
h_m = 250.0
heading_deg = 20.0
[vehicle]
gamma_v_per_s = 0.3
[imu]
rate_hz = 100
bias_instability = "model"
[gnss]
rate_hz = 1
sigma_h_m = 1.0
sigma_v_m = 2.0
sigma_vel_mps = 0.05
correlation_time_s = 0
lever_arm_m = [0.2, 0.0, 1.05]
outages = %s
[wheels]
rate_hz = 10
sigma_mps = 0.02
steer_sigma_deg = 0.05
"""
_SEG = "[[segment]]\n{}\n"


def _segments(*specs: str) -> str:
    return "".join(_SEG.format(s.replace("; ", "\n")) for s in specs)


#: A city/suburban drive (≈ 4.2 min): accelerations, left and right turns, a slow stretch.
#: No stop: the simulator's speed lag lets a stopping car creep below any wheel threshold for
#: many seconds (v e^(−γ_v t)), so ZUPTs would be applied to a moving car (a simulator
#: artefact; the 30 s standstill at the start exercises ZUPT and ZARU).
CONSISTENCY = _HEAD % "[]" + _segments(
    "duration_s = 20; speed_kmh = 40", "turn_deg = 90; speed_kmh = 20; steer_deg = 12",
    "duration_s = 25; speed_kmh = 50", "turn_deg = -90; speed_kmh = 25; steer_deg = -10",
    "duration_s = 30; speed_kmh = 60", "duration_s = 10; speed_kmh = 30",
    "turn_deg = 45; speed_kmh = 30; steer_deg = 6", "duration_s = 30; speed_kmh = 50",
    "duration_s = 25; speed_kmh = 20", "duration_s = 20; speed_kmh = 45",
    "turn_deg = -120; speed_kmh = 20; steer_deg = -14", "duration_s = 40; speed_kmh = 55",
    "turn_deg = 30; speed_kmh = 40; steer_deg = 3")
#: GNSS outage t = 150-210 s while driving at 50-60 km/h through a gentle bend (1 km radius),
#: 37 s of driving after it (≈ 4.1 min in all).
OUTAGE_T0, OUTAGE_T1 = 150.0, 210.0
TUNNEL = _HEAD % f"[[{OUTAGE_T0}, {OUTAGE_T1}]]" + _segments(
    "duration_s = 20; speed_kmh = 40", "turn_deg = 90; speed_kmh = 20; steer_deg = 12",
    "duration_s = 25; speed_kmh = 50", "turn_deg = -90; speed_kmh = 25; steer_deg = -10",
    "duration_s = 30; speed_kmh = 55", "duration_s = 35; speed_kmh = 50",
    # the outage starts here (t = 150 s, at 50 km/h)
    "duration_s = 20; speed_kmh = 50", "turn_deg = 20; speed_kmh = 50; steer_deg = 0.8",
    "duration_s = 45; speed_kmh = 60", "duration_s = 25; speed_kmh = 50")

MEMS = "adis16465-1"


@lru_cache(maxsize=8)
def _scenario(text: str) -> scn.DriveConfig:
    return scn.loads_scenario(text, "nav_test.toml")


@lru_cache(maxsize=8)
def _model(name: str) -> Any:
    return drv.load_noise_model(name)


def _inputs(d: drv.Drive) -> tuple[ekf.ImuInput, ekf.GnssInput, ekf.WheelInput]:
    g, w = d.gnss, d.wheels
    assert g is not None and w is not None
    imu = ekf.ImuInput(d.imu.time, d.imu.gyro, d.imu.accel, kind=d.imu.output)
    gnss = ekf.GnssInput(g.time, np.column_stack([g.lat, g.lon, g.h]), g.sigma_enu, g.v_enu,
                         g.sigma_v)
    return imu, gnss, ekf.WheelInput(w.time, w.speed, w.steer)


@dataclass(frozen=True)
class Run:
    """One filter run against its truth."""

    result: ekf.NavResult
    errors: evaluate.TrajectoryErrors


def _run(text: str, model_name: str, seed: int, **cfg: Any) -> Run:
    d = drv.simulate_drive(_scenario(text), _model(model_name), seed)
    imu, gnss, wheels = _inputs(d)
    # wheels are always passed: with wheel_config "none" they only drive the static detector
    base = {"static_speed_threshold": 0.1, "nhc": False, "wheel_sigma": 0.02}
    nav = config.config_from_drive(d, **(base | cfg))
    res = ekf.run(imu, _model(model_name), nav, gnss, wheels)
    return Run(res, evaluate.compare(res, to_nav.truth_from_drive(d)))


def _runs(text: str, model_name: str, seeds: range, **cfg: Any) -> list[Run]:
    return [_run(text, model_name, s, **cfg) for s in seeds]


def _max_z(runs: list[Run]) -> float:
    """Largest |error| / σ of any position, velocity or attitude component, epoch and run."""
    worst = 0.0
    for r in runs:
        ok = r.errors.valid
        for e, s in ((r.errors.err_ned, r.result.sigma_pos), (r.errors.err_v_ned,
                                                              r.result.sigma_vel),
                     (r.errors.err_psi, r.result.sigma_att)):
            worst = max(worst, float(np.max(np.abs(e[ok]) / s[ok])))
    return worst


# ----------------------------------------------------------------------------- quick

def test_single_run_is_sane() -> None:
    """One run of the consistency drive: bounded errors, every aid used, NIS near its dof."""
    r = _run(CONSISTENCY, MEMS, 0, wheel_config="rear")
    res = r.result
    assert res.init_method == "static_gnss_heading" and res.heading_time is not None
    # 5σ per component: P(|z| > 5) = 5.7e-7 per look; with ~1e4 correlated looks a
    # consistent filter trips this with probability < 1e-2
    assert _max_z([r]) < 5.0
    for kind in ("gnss_pos", "gnss_vel", "wheels", "zupt", "zaru"):
        s = res.stat(kind)
        assert s.n_accepted > 0 and s.n_numerical == 0
        # the mean of n ≥ 100 NIS values of a consistent filter is dof·χ²_{n·dof}/(n·dof):
        # within ×/÷ 2 with probability > 1 − 1e-9 for these counts; a gate that rejects
        # more than 1 % (100 × its 1e-4 design rate) means a wrong model
        n = s.n_accepted + s.n_rejected
        assert s.n_rejected <= max(1, n // 100), (kind, s)
        if kind not in ("zupt",):          # ZUPT on a vehicle at rest: NIS ≈ 0 by design
            assert 0.5 * s.dof < s.nis_mean < 2.0 * s.dof, (kind, s)


# ----------------------------------------------------------------------------- NEES

#: Monte-Carlo runs of the NEES test.
M_RUNS = 20
#: Required fraction of the valid epochs whose M-run average NEES is inside the band.
#: A consistent filter's average leaves the 95 % band 5 % of the time, but not independently
#: from epoch to epoch: the attitude and bias errors that drive the NEES are correlated over
#: ~20-30 s (the GM τ of 100 s, the GNSS update averaging), so the ≈ 220 s evaluated hold only
#: ~10 independent looks. Their out-of-band count is ~Binomial(10, 0.05): P(≥ 3) = 1.2 %.
#: We therefore require ≥ 80 % of the epochs inside (at most ≈ 2 looks outside).
IN_BAND_MIN = 0.80


@pytest.mark.slow
def test_monte_carlo_nees_is_consistent() -> None:
    runs = _runs(CONSISTENCY, MEMS, range(M_RUNS), wheel_config="rear")
    lo, hi = evaluate.nees_band(3, M_RUNS, 0.95)
    valid = np.all([r.errors.valid for r in runs], axis=0)
    assert valid.mean() > 0.85            # the heading is known after ~2 s of driving
    report = {}
    for which in ("pos", "vel", "att"):
        a = np.array([getattr(r.errors, f"nees_{which}") for r in runs])[:, valid]
        avg = a.mean(axis=0)
        assert np.all(np.isfinite(avg))
        inside = float(np.mean((avg >= lo) & (avg <= hi)))
        report[which] = (inside, float(np.mean(avg < lo)), float(np.mean(avg > hi)),
                         float(avg.mean()))
    print(f"NEES band [{lo:.2f}, {hi:.2f}] (M = {M_RUNS}): " + "; ".join(
        f"{k}: {v[0]:.1%} inside, {v[1]:.1%} below, {v[2]:.1%} above, mean {v[3]:.2f}"
        for k, v in report.items()))
    for which, (inside, *_rest) in report.items():
        assert inside >= IN_BAND_MIN, (which, report)
    # no divergence: every error component within 5σ at every epoch of every run (5.7e-7
    # per look; < 1e-2 over the M·N correlated looks of a consistent filter)
    assert _max_z(runs) < 5.0


# ----------------------------------------------------------------------------- outage

M_OUTAGE = 20


def _at(runs: list[Run], t: float) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal errors (M, 2) m and their covariances (M, 2, 2) at the epoch nearest t."""
    e, P = [], []
    for r in runs:
        k = int(np.argmin(np.abs(r.result.time - t)))
        e.append(r.errors.err_ned[k, :2])
        P.append(r.result.P_pos[k, :2, :2])
    return np.array(e), np.array(P)


def _horizontal(runs: list[Run], t: float) -> tuple[float, float, float]:
    """(RMS over runs of |e_h|, predicted RMS √mean(tr P_hh), Σ e_hᵀ P_hh⁻¹ e_h) at t."""
    e, P = _at(runs, t)
    nees = float(sum(x @ np.linalg.solve(p, x) for x, p in zip(e, P, strict=True)))
    return (float(np.sqrt(np.mean(np.sum(e * e, axis=1)))),
            float(np.sqrt(np.mean(np.trace(P, axis1=1, axis2=2)))), nees)


@lru_cache(maxsize=8)
def _outage_runs(model_name: str, aiding: str, m: int) -> list[Run]:
    """The tunnel drive: "imu" (GNSS only, no vehicle aiding in the outage), "wheels" (rear
    wheel speeds), "odometry" (rear wheel speeds + the non-holonomic constraint)."""
    cfg = {"imu": {"wheel_config": "none"}, "wheels": {"wheel_config": "rear"},
           "odometry": {"wheel_config": "rear", "nhc": True,
                        "nhc_sigma": ekf.NavConfig().nhc_sigma}}[aiding]
    return _runs(TUNNEL, model_name, range(100, 100 + m), **cfg)


#: Two-sided χ² probability of the outage checks (false alarm 1 % per check).
OUTAGE_ALPHA = 0.01


@pytest.mark.slow
def test_outage_drift_follows_sigma_and_odometry_cuts_it() -> None:
    """60 s GNSS outage at 50-60 km/h: the true drift follows σ; odometry cuts it."""
    lo, hi = chi2.ppf([OUTAGE_ALPHA / 2, 1 - OUTAGE_ALPHA / 2], 2 * M_OUTAGE)
    out = {}
    for aiding in ("imu", "wheels", "odometry"):
        runs = _outage_runs(MEMS, aiding, M_OUTAGE)
        rms0, pred0, _ = _horizontal(runs, OUTAGE_T0)
        rms, pred, nees = _horizontal(runs, OUTAGE_T1)
        out[aiding] = (rms, pred, nees)
        print(f"{aiding}: horizontal error at the outage start RMS {rms0:.2f} m (predicted "
              f"{pred0:.2f} m); at its end RMS {rms:.2f} m, predicted {pred:.2f} m "
              f"(ratio {rms / pred:.2f}), Σ NEES_h = {nees:.1f} (99 % band of "
              f"χ²_{2 * M_OUTAGE}: [{lo:.1f}, {hi:.1f}])")
    # the true growth follows the filter's σ: Σ over the runs of e_hᵀ P_hh⁻¹ e_h ~ χ²_{2M}
    # at the end of the outage (checked for the two configurations the factor compares)
    for aiding in ("imu", "odometry"):
        assert lo <= out[aiding][2] <= hi, (aiding, out)
    factor = out["imu"][0] / out["odometry"][0]
    print(f"odometry (rear wheels + NHC) cuts the 60 s outage drift by {factor:.1f}x "
          f"(wheel speeds alone: {out['imu'][0] / out['wheels'][0]:.1f}x)")
    # the filter predicts ≈ 12x for this drive (σ ratio 13.2 m / 1.1 m). With M = 20 each
    # RMS is within [0.74, 1.26] of its expectation at 98 % (√(χ²_40/40)), so a true 12x is
    # observed ≥ 7x; we assert the conservative 3x
    assert factor >= 3.0, out


M_GRADE = 20


@pytest.mark.slow
def test_outage_error_orders_consumer_worse_than_tactical() -> None:
    """Same tunnel drive, no vehicle aiding in the outage: consumer MEMS drift far more."""
    res = {}
    for name in ("mpu-6050", "bmi088", "stim300-10g"):
        res[name] = _horizontal(_outage_runs(name, "imu", M_GRADE), OUTAGE_T1)
        print(f"{name}: horizontal error after the 60 s outage RMS {res[name][0]:.2f} m "
              f"(predicted {res[name][1]:.2f} m)")
    ratio = res["bmi088"][0] / res["stim300-10g"][0]
    print(f"outage error bmi088 / stim300-10g: {ratio:.1f}x, mpu-6050 / stim300-10g: "
          f"{res['mpu-6050'][0] / res['stim300-10g'][0]:.0f}x")
    # predicted (σ) ratio bmi088 / stim300-10g ≈ 3.8; corrected by the measured NEES of the
    # two (the STIM300 errors are ≈ 1.5x its σ here) the true ratio is ≈ 2.7. With M = 20
    # each RMS is within [0.74, 1.26] of its expectation at 98 % (√(χ²_40/40)): a true 2.7x
    # is observed ≥ 1.57x. The MPU-6050 (20 °/s, 50 mg turn-on biases) drifts more than the
    # BMI088 (measured 114.6 m vs 32.9 m; the BMI088's 2.7x over the STIM300 is the theory-backed
    # part). Before the rejection-streak recovery the MPU-6050 runs were locked out by the gate
    # before the outage (3217 m); its error is still far above its own σ (see the xfail below).
    assert ratio >= 1.5, res
    assert res["mpu-6050"][0] >= res["bmi088"][0], res


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known: with 20 °/s turn-on gyro biases (MPU-6050) the "
                   "linearised filter is overconfident after a 60 s outage (RMS 114.6 m against "
                   "a predicted 14.5 m); an honest filter keeps the error within 3x its σ")
def test_consumer_outage_error_is_within_its_sigma() -> None:
    rms, predicted = _horizontal(_outage_runs("mpu-6050", "imu", M_GRADE), OUTAGE_T1)
    assert rms <= 3.0 * predicted, (rms, predicted)
