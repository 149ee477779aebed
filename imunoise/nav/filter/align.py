"""Static detection and filter initialization of :mod:`imunoise.nav.filter.ekf` (private).

* :func:`static_flags`: per IMU epoch, standing still or not (wheel speeds, else an IMU
  variance test with thresholds from the noise model).
* :func:`initialize`: the initial nominal state and covariance, from a given
  :class:`~imunoise.nav.filter.ekf.InitialState` or by static coarse alignment (leveling, optional
  gyro-compassing). The static alignment's attitude error is a linear function of the sensor
  errors at that time (leveling zeroes the horizontal corrected specific force, gyro-compassing
  the east corrected rate); P0 keeps that correlation, derived from the error model of
  :mod:`imunoise.nav.error_model` (``δv̇ = −[(Cf)×]δψ + C δf`` and
  ``δ(Ĉω̂)_E = (δψ × ω_ie)_E + (C δω)_E``):
  ``δψ_N = −(C δf)_E/g``, ``δψ_E = (C δf)_N/g``,
  ``δψ_D = −((C δω)_E + Ω sin L δψ_N)/(Ω cos L)``.
* :func:`reference_fix`: the fix whose σ sets the initial covariance of the optional GNSS
  position-error states. After a static alignment the initial position is that fix, so its
  error is the fix's: ``δr = e_g + v = −δe_g + v`` (ê_g = 0), and P0 carries
  ``P_rg = −φ P_gg`` (φ = e^(−|t_0 − t_fix|/τ): the fix may precede the initial epoch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import chi2

from imunoise.constants import OMEGA_EARTH
from imunoise.errors import InputError
from imunoise.geo import attitude, earth
from imunoise.nav.measurements.kinds.gnss_position import GNSS_WHITE_FLOOR
from imunoise.nav.measurements.layout import StateLayout
from imunoise.noise.models import NoiseModel

__all__ = ["GNSS_WHITE_FLOOR", "Init", "initialize", "reference_fix", "sensor_p0",
           "static_flags"]

#: Initial 1σ used for a bias/scale state whose figure the model lacks (accel m/s², gyro
#: rad/s, scale factor): a conservative consumer-MEMS level.
DEFAULT_SIGMA = {"accel": 0.05, "gyro": 0.01, "scale": 1e-3}


def static_flags(t: np.ndarray, dth: np.ndarray, dv: np.ndarray, dts: np.ndarray,
                 wheels: Any, lay: StateLayout, threshold: float, window: float,
                 alpha: float) -> tuple[np.ndarray, str]:
    """Static flag (N,) int8 at every IMU epoch and the detector used ("wheels" or "imu").

    Wheels: every finite reading below ``threshold`` in the samples whose intervals meet
    (t − window, t], in the sample whose interval contains t and in the next one (a look-ahead
    of at most two wheel intervals, so that the start of a motion is not declared static
    while tick counters still read 0). IMU: over the last W = window·rate samples every
    channel's sample variance ≤ σ_d² χ²_{W−1}(1 − alpha)/(W − 1), σ_d² = N²/τ_s (white PSD of
    the model).
    """
    n = t.size
    if wheels is not None:
        spd = np.asarray(wheels.speed)
        cols = [j for j in range(4) if not np.all(np.isnan(spd[:, j]))]
        if cols:
            s = spd[:, cols]
            moving = np.any(~(np.abs(s) < threshold), axis=1)  # NaN counts as moving
            cm = np.concatenate([[0], np.cumsum(moving)])
            wt = np.asarray(wheels.time)
            start = np.concatenate([[wt[0] - (wt[1] - wt[0]) if wt.size > 1 else -np.inf],
                                    wt[:-1]])
            # samples whose interval (start, t_j] meets (t − window, t], the one covering t
            # and the next one (a look-ahead of at most two wheel intervals: with tick
            # counters the first interval of a pull-away often holds no tick yet)
            lo = np.searchsorted(wt, t - window, side="right")
            hi = np.searchsorted(start, t, side="left") + 1
            covered = hi <= wt.size
            hi = np.minimum(hi, wt.size)
            ok = covered & (hi > lo) & (cm[hi] - cm[lo] == 0)
            return ok.astype(np.int8), "wheels"
    rate = 1.0 / float(np.median(dts))
    w = max(2, round(window * rate))
    flags = np.zeros(n, dtype=np.int8)
    var_d = np.concatenate([lay.qg, lay.qa]) * rate
    if n < w or np.any(var_d <= 0.0):
        return flags, "imu"
    x = np.column_stack([dth / dts[:, None], dv / dts[:, None]])
    x = x - x[0]
    c1 = np.concatenate([np.zeros((1, 6)), np.cumsum(x, axis=0)])
    c2 = np.concatenate([np.zeros((1, 6)), np.cumsum(x * x, axis=0)])
    s1 = c1[w:] - c1[:-w]
    s2 = c2[w:] - c2[:-w]
    var = (s2 - s1 * s1 / w) / (w - 1)
    lim = var_d * float(chi2.ppf(1.0 - alpha, w - 1)) / (w - 1)
    flags[w - 1:] = np.all(var <= lim, axis=1)
    return flags, "imu"


def sensor_p0(lay: StateLayout) -> tuple[np.ndarray, list[str]]:
    """Initial variances of the sensor states (n − 9,), with defaults where the model has none."""
    p0 = np.array(lay.p0[9:], dtype=np.float64)
    notes = []
    for k in range(p0.size):
        name = lay.states[9 + k]
        if p0[k] > 0.0 or lay.skind[k] >= 2 or "_gm" in name:
            continue
        scale = name.startswith(("sa_", "sg_"))
        key = "scale" if scale else ("accel" if lay.skind[k] == 0 else "gyro")
        p0[k] = DEFAULT_SIGMA[key] ** 2
        notes.append(f"{name}: the noise model gives no initial figure; P0 = "
                     f"({DEFAULT_SIGMA[key]:g})^2 assumed")
    return p0, notes


@dataclass(frozen=True)
class Init:
    """Initial epoch index, nominal state, covariance and how they were obtained."""

    k0: int
    pos: np.ndarray
    v: np.ndarray
    q: np.ndarray
    P: np.ndarray
    pending: bool
    method: str
    notes: tuple[str, ...]


def reference_fix(t: np.ndarray, dts: np.ndarray, gnss_time: np.ndarray, config: Any,
                  initial: Any) -> int:
    """Index of the fix that initialises the position (static alignment: the last fix at or
    before the end of the alignment, else the first one) or, with a given initial state, the
    first fix after the initial epoch (else the last one); −1 without fixes."""
    if gnss_time.size == 0:
        return -1
    half = 0.5 * float(np.median(dts))
    if initial is not None:
        k0 = int(np.searchsorted(t, initial.time - half))
        j = int(np.searchsorted(gnss_time, t[min(k0, t.size - 1)] + half, side="right"))
        return min(j, gnss_time.size - 1)
    k0 = int(np.searchsorted(t, t[0] + config.align_s - half))
    j = int(np.searchsorted(gnss_time, t[min(k0, t.size - 1)] + half, side="right")) - 1
    return max(j, 0)


def _lever_to_imu(fix: np.ndarray, C: np.ndarray, lever: np.ndarray) -> np.ndarray:
    """IMU position [lat, lon, h] of an antenna fix: ``r − C l`` with the radii at the fix."""
    lat = float(fix[0])
    rm = float(earth.meridian_radius(lat)) + float(fix[2])
    rn = float(earth.prime_vertical_radius(lat)) + float(fix[2])
    ln = C @ lever
    return np.array([lat - ln[0] / rm, fix[1] - ln[1] / (rn * math.cos(lat)), fix[2] + ln[2]])


def _tilt_rows(lay: StateLayout, C: np.ndarray, f_b: np.ndarray, w_b: np.ndarray,
               lat: float, g: float, heading: bool) -> np.ndarray:
    """J (3, n): the static-alignment attitude error as a function of the sensor errors."""
    n = lay.n
    Ma = np.zeros((3, n))
    Mg = np.zeros((3, n))
    for k, ax in zip(lay.aidx, lay.aax, strict=True):
        Ma[:, k] += C[:, ax]
    for k, ax in zip(lay.gidx, lay.gax, strict=True):
        Mg[:, k] += C[:, ax]
    if lay.sa0 >= 0:
        for ax in range(3):
            Ma[:, lay.sa0 + ax] = C[:, ax] * f_b[ax]
            Mg[:, lay.sg0 + ax] = C[:, ax] * w_b[ax]
    J = np.zeros((3, n))
    J[0] = -Ma[1] / g
    J[1] = Ma[0] / g
    if heading:
        J[2] = -(Mg[1] + OMEGA_EARTH * math.sin(lat) * J[0]) / (OMEGA_EARTH * math.cos(lat))
    return J


def initialize(t: np.ndarray, dth: np.ndarray, dv: np.ndarray, dts: np.ndarray,
               static: np.ndarray, gnss: Any, config: Any, lay: StateLayout,
               model: NoiseModel, initial: Any, lever_g: np.ndarray,
               g_var: np.ndarray | None) -> Init:
    """The initial nominal and covariance (see the module docstring and :mod:`.ekf`)."""
    half = 0.5 * float(np.median(dts))
    p0s, notes = sensor_p0(lay)
    n = lay.n
    if initial is not None:
        k0 = int(np.searchsorted(t, initial.time - half))
        if k0 >= t.size - 1:
            raise InputError(f"initial.time: {initial.time!r} s is at or after the last IMU "
                             f"sample ({t[-1]!r} s)")
        P = np.zeros((n, n))
        P[:9, :9] = initial.P0
        P[9:, 9:] = np.diag(p0s)
        q = attitude.rpy_to_quat(initial.rpy_ned_frd)
        return Init(k0, np.array(initial.lla), np.array(initial.v_ned), q, P, False, "given",
                    tuple(notes))
    if gnss is None:
        raise InputError("gnss: the static alignment needs GNSS fixes for the position (or "
                         "give initial=InitialState(...))")
    k0 = int(np.searchsorted(t, t[0] + config.align_s - half))
    if k0 >= t.size - 1:
        raise InputError(f"NavConfig.align_s: {config.align_s!r} s is not shorter than the IMU "
                         f"record ({t[-1] - t[0]!r} s)")
    T = float(np.sum(dts[: k0 + 1]))
    f_b = np.sum(dv[: k0 + 1], axis=0) / T
    w_b = np.sum(dth[: k0 + 1], axis=0) / T
    sel = t[: k0 + 1] >= t[0] + config.static_window_s  # the detector needs one window
    if np.any(sel) and not np.all(static[: k0 + 1][sel] != 0):
        frac = float(np.mean(static[: k0 + 1][sel] != 0))
        notes.append(f"alignment: the static detector flags only {100 * frac:.0f} % of the "
                     f"first {config.align_s:g} s as static; the alignment assumes standstill")
    gt = np.asarray(gnss.time)
    j = int(np.searchsorted(gt, t[k0] + half, side="right")) - 1
    if j < 0:
        j = 0
        notes.append(f"alignment: no GNSS fix before {t[k0]:.3f} s; the first one, at "
                     f"{gt[0]:.3f} s, gives the initial position")
    fix = np.asarray(gnss.lla)[j]
    lat = float(fix[0])
    sg = max((a.turn_on_bias if a.turn_on_bias is not None else a.bias_instability)
             for a in model.gyro)
    sa = max((a.turn_on_bias if a.turn_on_bias is not None else a.bias_instability)
             for a in model.accel)
    gc = attitude.gyrocompass(f_b, w_b, gyro_bias_sigma=float(sg), accel_bias_sigma=float(sa),
                              lat=lat, frame="ned_frd",
                              max_yaw_sigma=float(config.gyrocompass_max_error))
    heading = bool(gc.usable) and config.earth_rotation
    if heading:
        rpy = np.array(gc.rpy)
        method = "static_gyrocompass"
    else:
        rp = attitude.level_frd(f_b)
        rpy = np.array([rp[0], rp[1], 0.0])
        method = "static_gnss_heading"
        notes.append(f"alignment: gyro-compassing would give a heading 1-sigma of "
                     f"{math.degrees(float(gc.yaw_sigma)):.3g} deg (> "
                     f"{math.degrees(config.gyrocompass_max_error):.3g} deg): heading from the "
                     f"GNSS course above {config.heading_speed_min:g} m/s")
    C = attitude.rpy_to_dcm(rpy)
    g = float(np.linalg.norm(f_b))
    J = _tilt_rows(lay, C, f_b, w_b, lat, g, heading)
    Ps = np.zeros((n, n))
    Ps[9:, 9:] = np.diag(p0s)
    Tm = np.eye(n)
    Tm[6:9] = J
    P = Tm @ Ps @ Tm.T
    P[6, 6] += float(np.mean(lay.qa)) / T / g**2
    P[7, 7] += float(np.mean(lay.qa)) / T / g**2
    if heading:
        P[8, 8] += float(np.mean(lay.qg)) / T / (OMEGA_EARTH * math.cos(lat)) ** 2
    else:
        P[8, :] = 0.0
        P[:, 8] = 0.0
    assert g_var is not None
    P[0:3, 0:3] = np.diag(g_var[j])
    if not heading:
        lh2 = float(lever_g[0] ** 2 + lever_g[1] ** 2)
        P[0, 0] += lh2
        P[1, 1] += lh2
    if lay.g0 >= 0:  # the initial position error is the fix's (module docstring)
        gs = slice(lay.g0, lay.g0 + 3)
        phi = math.exp(-abs(float(t[k0] - gt[j])) / lay.gnss_tau)
        w = max(1.0 - float(config.gnss_error_fraction), GNSS_WHITE_FLOOR)
        lever_term = P[0:3, 0:3] - np.diag(g_var[j])  # heading unknown: l_h² (else 0)
        P[0:3, 0:3] = lever_term + P[gs, gs] + w * np.diag(g_var[j])
        P[0:3, gs] = -phi * P[gs, gs]
        P[gs, 0:3] = P[0:3, gs].T
    P[3:6, 3:6] = np.eye(3) * config.zupt_sigma**2
    pos = _lever_to_imu(fix, C, lever_g)
    return Init(k0, pos, np.zeros(3), attitude.rpy_to_quat(rpy), 0.5 * (P + P.T), not heading,
                method, tuple(notes))
