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
* :func:`motion_align`: the in-motion alignment (no static start; ``NavConfig.align_mode``):
  at the first GNSS epoch with horizontal course speed ≥ ``motion_align_speed_min``, position
  and velocity from the fix, yaw from the course (+180° when reversing), roll and pitch from
  the mean specific force over the neighbouring fix interval (rotated to the alignment epoch
  with the gyro increments) against ``a − g``, ``a`` the GNSS-derived acceleration; without a
  usable acceleration pitch from the climb and roll 0 (σ 5°). Forward or reverse: the sign of
  the wheel speeds when given and decisive, else the forward specific force against the
  component of ``a − g`` along the velocity (``f_x = ±(a − g)·v̂``), else forward (a warning).
  :func:`window_moving` decides "auto": the alignment window is not static when the detector
  flags less than half of it as static or a GNSS velocity in it exceeds max(0.5 m/s, 5σ).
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

from imunoise.constants import OMEGA_EARTH
from imunoise.errors import InputError
from imunoise.geo import attitude, earth
from imunoise.nav.measurements.kinds.gnss_position import GNSS_WHITE_FLOOR
from imunoise.nav.measurements.layout import StateLayout
from imunoise.noise.models import NoiseModel
from imunoise.stats import chi2

__all__ = ["GNSS_WHITE_FLOOR", "MOTION_HEADING_MARGIN", "MOTION_TILT_MARGIN", "Init",
           "StaticDetector",
           "initialize", "motion_align", "reference_fix", "sensor_p0", "static_flags",
           "window_moving"]

#: Initial 1σ used for a bias/scale state whose figure the model lacks (accel m/s², gyro
#: rad/s, scale factor): a conservative consumer-MEMS level.
DEFAULT_SIGMA = {"accel": 0.05, "gyro": 0.01, "scale": 1e-3}
#: In-motion alignment: extra heading 1σ (sideslip, lever arm, course noise model), rad.
MOTION_HEADING_MARGIN = math.radians(2.0)
#: In-motion alignment: extra roll/pitch 1σ (GNSS vs IMU timing, antenna acceleration), rad.
MOTION_TILT_MARGIN = math.radians(1.0)
#: Roll 1σ when it cannot be derived (no usable GNSS acceleration), rad.
MOTION_ROLL_SIGMA = math.radians(5.0)
#: Smallest |(a − g)·v̂| (m/s²) that tells forward from reverse with the IMU.
REVERSE_ACCEL_MIN = 0.2


def static_flags(t: np.ndarray, dth: np.ndarray, dv: np.ndarray, dts: np.ndarray,
                 wheels: Any, lay: StateLayout, threshold: float, window: float,
                 alpha: float) -> tuple[np.ndarray, str]:
    """Static flag (N,) int8 at every IMU epoch and the detector used ("wheels" or "imu"):
    :class:`StaticDetector` over the whole record (rate: 1 / median interval)."""
    det = StaticDetector(wheels, lay, threshold, window, alpha, 1.0 / float(np.median(dts)))
    return det(t, dth, dv, dts), det.kind


class StaticDetector:
    """The static detector, fed chunk by chunk (the flags do not depend on the chunking).

    Wheels: every finite reading below ``threshold`` in the samples whose intervals meet
    (t − window, t], in the sample whose interval contains t and in the next one (a look-ahead
    of at most two wheel intervals, so that the start of a motion is not declared static
    while tick counters still read 0). IMU: over the last W = window·rate samples every
    channel's sample variance ≤ σ_d² χ²_{W−1}(1 − alpha)/(W − 1), σ_d² = N²/τ_s (white PSD of
    the model); the running sums are carried from chunk to chunk (the same float64 sums as
    over the whole record).

    Parameters
    ----------
    wheels : WheelInput or None
    lay : StateLayout
        For the white-noise PSDs ``qg``, ``qa``.
    threshold : float
        Static speed threshold, m/s.
    window : float
        Window length, s.
    alpha : float
        False-alarm level of the variance test.
    rate : float
        Nominal IMU rate, Hz.
    """

    def __init__(self, wheels: Any, lay: StateLayout, threshold: float, window: float,
                 alpha: float, rate: float) -> None:
        self.kind = "imu"
        self._wheel: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.window = float(window)
        if wheels is not None:
            spd = np.asarray(wheels.speed)
            cols = [j for j in range(4) if not np.all(np.isnan(spd[:, j]))]
            if cols:
                moving = np.any(~(np.abs(spd[:, cols]) < threshold), axis=1)  # NaN: moving
                cm = np.concatenate([[0], np.cumsum(moving)])
                wt = np.asarray(wheels.time)
                start = np.concatenate([[wt[0] - (wt[1] - wt[0]) if wt.size > 1 else -np.inf],
                                        wt[:-1]])
                self._wheel = (cm, wt, start)
                self.kind = "wheels"
        self.w = max(2, round(window * rate))
        self.var_d = np.concatenate([lay.qg, lay.qa]) * rate
        self.off = bool(np.any(self.var_d <= 0.0))
        self.lim = self.var_d * float(chi2.ppf(1.0 - alpha, self.w - 1)) / (self.w - 1)
        self._x0: np.ndarray | None = None
        self._c1 = np.zeros((1, 6))  # the last ≤ w prefix sums (the first one is 0)
        self._c2 = np.zeros((1, 6))

    def __call__(self, t: np.ndarray, dth: np.ndarray, dv: np.ndarray,
                 dts: np.ndarray) -> np.ndarray:
        """Flags (N,) int8 of the next chunk (times ``t``, increments, intervals ``dts``)."""
        n = t.size
        if self._wheel is not None:
            cm, wt, start = self._wheel
            # samples whose interval (start, t_j] meets (t − window, t], the one covering t
            # and the next one (a look-ahead of at most two wheel intervals: with tick
            # counters the first interval of a pull-away often holds no tick yet)
            lo = np.searchsorted(wt, t - self.window, side="right")
            hi = np.searchsorted(start, t, side="left") + 1
            covered = hi <= wt.size
            hi = np.minimum(hi, wt.size)
            ok = covered & (hi > lo) & (cm[hi] - cm[lo] == 0)
            out: np.ndarray = ok.astype(np.int8)
            return out
        flags = np.zeros(n, dtype=np.int8)
        if self.off or n == 0:
            return flags
        w = self.w
        x = np.column_stack([dth / dts[:, None], dv / dts[:, None]])
        if self._x0 is None:
            self._x0 = x[0].copy()
        x = x - self._x0
        m = self._c1.shape[0]  # carried prefix sums (ending with the previous sample's)
        c1 = np.cumsum(np.concatenate([self._c1[-1:], x]), axis=0)
        c2 = np.cumsum(np.concatenate([self._c2[-1:], x * x]), axis=0)
        c1 = np.concatenate([self._c1[:-1], c1])
        c2 = np.concatenate([self._c2[:-1], c2])
        # c1[i] is the prefix sum over the first (total − len(c1) + i) samples; window ends
        # at chunk sample j ↔ c1 index m + j; the window starts w samples earlier
        j0 = max(0, w - m)
        if j0 < n:
            e = np.arange(m + j0, m + n)
            s1 = c1[e] - c1[e - w]
            s2 = c2[e] - c2[e - w]
            var = (s2 - s1 * s1 / w) / (w - 1)
            flags[j0:] = np.all(var <= self.lim, axis=1)
        self._c1 = c1[-w:]
        self._c2 = c2[-w:]
        return flags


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
               g_var: np.ndarray | None,
               course: tuple[np.ndarray, np.ndarray] | None = None,
               wheels: Any = None) -> Init:
    """The initial nominal and covariance (see the module docstring and :mod:`.ekf`).

    ``course``: the GNSS course velocity (M, 3) NED m/s and its variance (None: not usable);
    ``wheels``: the wheel input (forward/reverse of the in-motion alignment).
    """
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
    mode = str(getattr(config, "align_mode", "static"))
    if mode != "static":
        moving, why = window_moving(t, static, k0, np.asarray(gnss.time), course, config)
        if mode == "motion" or moving:
            assert g_var is not None
            got = motion_align(t, dth, dv, dts, gnss, course, config, lay, model, lever_g,
                               g_var, wheels, p0s)
            if got is not None:
                lead = ("align_mode='motion'" if mode == "motion" else
                        f"the first {config.align_s:g} s are not static ({why})")
                return Init(got.k0, got.pos, got.v, got.q, got.P, False, got.method,
                            (*notes, f"alignment: {lead}: in-motion alignment",
                             *got.notes))
            need = (f"no GNSS epoch with a horizontal speed >= "
                    f"{config.motion_align_speed_min:g} m/s" if course is not None else
                    "the GNSS fixes give no course velocity (no v_enu, fewer than 3 fixes)")
            if mode == "motion":
                raise InputError(f"NavConfig.align_mode: the in-motion alignment needs a GNSS "
                                 f"course: {need}")
            notes.append(f"alignment: the first {config.align_s:g} s are not static ({why}) "
                         f"but the in-motion alignment is impossible ({need}): static "
                         f"alignment used anyway")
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


def window_moving(t: np.ndarray, static: np.ndarray, k0: int, gnss_time: np.ndarray,
                  course: tuple[np.ndarray, np.ndarray] | None,
                  config: Any) -> tuple[bool, str]:
    """Is the static alignment window (up to epoch ``k0``) not static, and why.

    Not static: the detector flags less than half of the window (after its first
    ``static_window_s``) as static, or a GNSS course velocity in the window has a horizontal
    speed above max(0.5 m/s, 5σ).
    """
    kk = min(k0, t.size - 1)
    sel = t[: kk + 1] >= t[0] + config.static_window_s
    if np.any(sel):
        frac = float(np.mean(static[: kk + 1][sel] != 0))
        if frac < 0.5:
            return True, f"the static detector flags only {100 * frac:.0f} % as static"
    if course is not None:
        cv, cvv = course
        inw = gnss_time <= t[kk] + 0.5 * float(t[1] - t[0] if t.size > 1 else 0.0)
        vh = np.hypot(cv[inw, 0], cv[inw, 1])
        sh = np.sqrt(0.5 * (cvv[inw, 0] + cvv[inw, 1]))
        mv = vh > np.maximum(0.5, 5.0 * sh)
        if np.any(mv):
            return True, (f"the GNSS speed is {vh[mv][0]:.2g} m/s at "
                          f"{gnss_time[inw][mv][0]:.2f} s")
    return False, ""


def _bias_sigma(axes: Any) -> float:
    """Largest turn-on (else in-run) bias 1σ of a sensor triad (0 when the model has none)."""
    out = 0.0
    for a in axes:
        b = a.turn_on_bias if a.turn_on_bias is not None else a.bias_instability
        out = max(out, float(b or 0.0))
    return out


def _mean_force(t: np.ndarray, dth: np.ndarray, dv: np.ndarray, ka: int, kb: int,
                k0: int) -> np.ndarray:
    """Mean specific force over (t_ka, t_kb], m/s², in the body frame of epoch ``k0``.

    The increments are rotated with the gyro increments (C_{b0 b_k} by composition, each
    increment at its interval's midpoint; Earth and transport rate neglected over the few
    seconds)."""
    R = np.eye(3)
    acc = np.zeros(3)
    for k in range(k0 + 1, kb + 1):  # forward from k0
        h = attitude.rotvec_to_dcm(0.5 * dth[k])
        if k > ka:
            acc += (R @ h) @ dv[k]
        R = R @ h @ h
    R = np.eye(3)
    for k in range(k0, ka, -1):  # backward: C_{b0 b_(k−1)} = C_{b0 b_k} exp(−dθ_k)
        h = attitude.rotvec_to_dcm(-0.5 * dth[k])
        if k <= kb:
            acc += (R @ h) @ dv[k]
        R = R @ h @ h
    return acc / float(t[kb] - t[ka])


def _tilt_from_force(f_b: np.ndarray, f_n: np.ndarray, yaw: float,
                     pitch_hint: float) -> tuple[float, float]:
    """Roll and pitch (rad) with ``Rz(yaw) Ry(θ) Rx(φ) f_b = f_n`` in direction (the pitch
    root nearest ``pitch_hint``)."""
    u = attitude.rot_z(yaw).T @ f_n
    u = u * (np.linalg.norm(f_b) / max(float(np.linalg.norm(u)), 1e-9))
    r = math.hypot(u[0], u[2])
    alpha = math.atan2(u[2], u[0])
    c = math.acos(max(-1.0, min(1.0, float(f_b[0]) / max(r, 1e-9))))
    cands = [c - alpha, -c - alpha]
    pitch = min((math.remainder(x, 2 * math.pi) for x in cands),
                key=lambda x: abs(math.remainder(x - pitch_hint, 2 * math.pi)))
    u2 = attitude.rot_y(pitch).T @ u
    roll = math.remainder(math.atan2(u2[2], u2[1]) - math.atan2(f_b[2], f_b[1]), 2 * math.pi)
    return roll, pitch


def _wheel_sign(wheels: Any, t_fix: float, threshold: float) -> float:
    """+1 / −1: the mean signed wheel speed within ±0.5 s of ``t_fix`` is beyond
    ``threshold``; 0: no decisive reading."""
    if wheels is None:
        return 0.0
    wt = np.asarray(wheels.time)
    sel = np.abs(wt - t_fix) <= 0.5
    if not np.any(sel):
        return 0.0
    s = np.asarray(wheels.speed)[sel]
    s = s[np.isfinite(s)]
    if s.size == 0:
        return 0.0
    m = float(np.mean(s))
    return 0.0 if abs(m) <= threshold else math.copysign(1.0, m)


def motion_align(t: np.ndarray, dth: np.ndarray, dv: np.ndarray, dts: np.ndarray, gnss: Any,
                 course: tuple[np.ndarray, np.ndarray] | None, config: Any,
                 lay: StateLayout, model: NoiseModel, lever_g: np.ndarray,
                 g_var: np.ndarray, wheels: Any, p0s: np.ndarray) -> Init | None:
    """The in-motion alignment (module docstring); None without a usable GNSS epoch."""
    if course is None:
        return None
    cv, cvv = course
    gt = np.asarray(gnss.time)
    half = 0.5 * float(np.median(dts))
    vh_all = np.hypot(cv[:, 0], cv[:, 1])
    usable = np.all(cvv < 1e5, axis=1) & np.all(np.isfinite(cv), axis=1)
    cand = np.flatnonzero(usable & (vh_all >= config.motion_align_speed_min)
                          & (gt > t[0] + half) & (gt < t[-2] - half))
    if cand.size == 0:
        return None
    j = int(cand[0])
    k0 = int(np.searchsorted(t, gt[j] - half))
    notes: list[str] = []
    fix = np.asarray(gnss.lla)[j]
    lat, hgt = float(fix[0]), float(fix[2])
    g = float(earth.normal_gravity(lat, hgt))
    # the neighbouring fix interval for the GNSS acceleration (≤ 2.5 s each side)
    a_i = j - 1 if j >= 1 and usable[j - 1] and gt[j] - gt[j - 1] <= 2.5 else j
    b_i = j + 1 if j + 1 < gt.size and usable[j + 1] and gt[j + 1] - gt[j] <= 2.5 else j
    acc_n = None
    f_b = None
    var_a = math.inf
    if b_i != a_i:
        dtf = float(gt[b_i] - gt[a_i])
        ka = int(np.searchsorted(t, gt[a_i] - half))
        kb = min(int(np.searchsorted(t, gt[b_i] - half)), t.size - 1)
        if kb > ka:
            acc_n = (cv[b_i] - cv[a_i]) / dtf
            var_a = float(np.mean(cvv[a_i, :2] + cvv[b_i, :2])) / dtf**2
            f_b = _mean_force(t, dth, dv, ka, kb, k0)
    if acc_n is not None and math.sqrt(var_a) / g > MOTION_ROLL_SIGMA:
        acc_n = None  # too noisy (course from position differences): not used
    # body rate near the fix (lever-arm velocity)
    lo, hi = max(k0 - 5, 1), min(k0 + 5, t.size - 1)
    w_b = np.sum(dth[lo:hi + 1], axis=0) / float(np.sum(dts[lo:hi + 1]))
    f_n = None if acc_n is None else acc_n - earth.gravity_ned(lat, hgt)
    # forward or reverse
    sgn = _wheel_sign(wheels, float(gt[j]), float(config.static_speed_threshold))
    how = "wheel speeds"
    if sgn == 0.0 and f_n is not None and f_b is not None:
        along = float(f_n @ cv[j]) / float(np.linalg.norm(cv[j]))
        if abs(along) >= REVERSE_ACCEL_MIN:
            sgn = 1.0 if float(f_b[0]) * along > 0.0 else -1.0
            how = "forward specific force vs the GNSS acceleration along the course"
    if sgn == 0.0:
        sgn = 1.0
        how = "undecided (no wheel speed, no acceleration or slope): forward assumed"
        notes.append("alignment: forward or reverse cannot be told at the in-motion "
                     "alignment; forward assumed")
    v_ant = np.array(cv[j], dtype=np.float64)
    v = v_ant.copy()
    rpy = np.zeros(3)
    sig_roll = sig_pitch = MOTION_ROLL_SIGMA
    for _ in range(2):  # the lever-arm velocity needs the attitude: one refinement
        vhh = math.hypot(v[0], v[1])
        yaw = math.atan2(v[1], v[0]) + (math.pi if sgn < 0 else 0.0)
        climb = math.atan2(-v[2], vhh)
        pitch_c = climb if sgn > 0 else -climb
        if f_n is not None and f_b is not None:
            roll, pitch = _tilt_from_force(f_b, f_n, yaw, pitch_c)
            sig_roll = sig_pitch = math.hypot(math.sqrt(var_a) / g, MOTION_TILT_MARGIN,
                                              _bias_sigma(model.accel) / g)
        else:
            roll, pitch = 0.0, pitch_c
            sig_roll = MOTION_ROLL_SIGMA
            sig_pitch = math.hypot(math.sqrt(float(cvv[j, 2])) / max(vhh, 1e-3),
                                   2.0 * MOTION_TILT_MARGIN)
        rpy = np.array([roll, pitch, math.remainder(yaw, 2 * math.pi)])
        C = attitude.rpy_to_dcm(rpy)
        v = v_ant - C @ np.cross(w_b, lever_g)
    C = attitude.rpy_to_dcm(rpy)
    vh = math.hypot(v[0], v[1])
    sv2 = 0.5 * float(cvv[j, 0] + cvv[j, 1])
    sig_yaw = math.sqrt(sv2 / vh**2 + MOTION_HEADING_MARGIN**2)
    n = lay.n
    P = np.zeros((n, n))
    P[9:, 9:] = np.diag(p0s)
    cy, sy = math.cos(rpy[2]), math.sin(rpy[2])
    Rz = np.array([[cy, -sy], [sy, cy]])
    P[6:8, 6:8] = Rz @ np.diag([sig_roll**2, sig_pitch**2]) @ Rz.T
    P[8, 8] = sig_yaw**2
    satt2 = max(sig_roll, sig_pitch, sig_yaw) ** 2
    lev2 = float(lever_g @ lever_g) * satt2  # the lever arm turned by the attitude error
    P[0:3, 0:3] = np.diag(g_var[j]) + lev2 * np.eye(3)
    if acc_n is not None:
        ext = float(np.linalg.norm(acc_n)) * half
    else:
        ext = 0.0
    P[3:6, 3:6] = np.diag(cvv[j]) + (lev2 * float(w_b @ w_b) + ext**2) * np.eye(3)
    if lay.g0 >= 0:  # the initial position error is the fix's (module docstring)
        gs = slice(lay.g0, lay.g0 + 3)
        w = max(1.0 - float(config.gnss_error_fraction), GNSS_WHITE_FLOOR)
        P[0:3, 0:3] = lev2 * np.eye(3) + P[gs, gs] + w * np.diag(g_var[j])
        P[0:3, gs] = -P[gs, gs]
        P[gs, 0:3] = P[0:3, gs].T
    pos = _lever_to_imu(fix, C, lever_g)
    dtk = float(t[k0] - gt[j])  # the fix time to the initial epoch (≤ half an interval)
    rm = float(earth.meridian_radius(lat)) + hgt
    rn = float(earth.prime_vertical_radius(lat)) + hgt
    pos = pos + np.array([v[0] * dtk / rm, v[1] * dtk / (rn * math.cos(lat)), -v[2] * dtk])
    if acc_n is not None:
        v = v + acc_n * dtk
    tilt = ("roll and pitch from the specific force minus the GNSS acceleration"
            if f_n is not None else "pitch from the climb, roll 0 (no usable GNSS "
            "acceleration)")
    notes.append(f"alignment: in motion at {t[k0]:.3f} s (GNSS speed {vh:.3g} m/s), heading "
                 f"from the GNSS course ({'reverse' if sgn < 0 else 'forward'}: {how}), "
                 f"{tilt}; 1-sigma roll {math.degrees(sig_roll):.2g} deg, pitch "
                 f"{math.degrees(sig_pitch):.2g} deg, heading {math.degrees(sig_yaw):.2g} deg")
    return Init(k0, pos, v, attitude.rpy_to_quat(rpy), 0.5 * (P + P.T), False, "motion_gnss",
                tuple(notes))
