"""Sensor readings of a simulated drive: IMU, GNSS fixes, wheel speeds and steering angle.

Pure computation on a :class:`~imunoise.simulate.trajectory.Truth` (any object with the same
attributes works, e.g. a synthetic one in a test). Randomness only through the ``rng`` given.

IMU (:func:`imu_from_truth`)
    A sample is the average of the continuous signal over its interval (eq. 122 of the INS/GNSS
    notes), so the true signal of sample k is ``Δθ_k / τ_s`` and ``Δv_k / τ_s`` (the truth's
    ``delta_theta_b``, ``delta_v_b`` integrated over (t_k − τ_s, t_k], computed as
    ``delta · rate_hz``). The output of each axis is, as in
    :mod:`imunoise.simulate.static` (IEEE Std 952-1997 Annex C)::

        y_k = Quantizer[(1 + s)·x_k + b_0 + ν_k]

    with s the scale-factor error drawn once (1σ = ``AxisNoise.scale_factor``), b_0 the turn-on
    bias drawn once (1σ = ``AxisNoise.turn_on_bias``), ν the additive noise of
    :class:`~imunoise.simulate.noise.NoiseGenerator` (white, flicker, Gauss-Markov, random walk,
    ramp) and the integrating quantizer of quantum S = Q·√12 on the total rate. ``output =
    "increment"`` gives ``y_k · τ_s`` (rad, m/s). The drawn b_0 and s are kept in
    :attr:`ImuData.constants`.

    Installation effects, in this order: an engine/road vibration (:mod:`imunoise.simulate.
    vibration`, exact interval means, body axes) is added to x_k; a mounting rotates x_k into
    the IMU's own axes, ``x_s = C_bsᵀ x_b`` (``C_bs = R(rpy) P(axes)``, the convention of
    :mod:`imunoise.nav.mounting`), before the sensor errors, which belong to those axes; a
    stamp delay d writes the sample of true time t_k with the stamp ``t_k + d``.
    ``ImuOptions.mounting()`` is the :class:`~imunoise.nav.mounting.Mounting` that undoes the
    rotation and the delay (``imu_time_offset_s = −d``).

GNSS (:func:`gnss_from_truth`)
    Fixes at the IMU epochs t = j / rate_hz, except in the outage windows. The antenna sits at
    ``r_A = r_P + C_eb r_b`` (``r_b`` the lever arm in the body frame, ``C_eb = C_e0 C_0b``) and
    moves with ``v_A = v_P + C_0b (ω_0b_b × r_b)`` (ω_0b_b: the body rate relative to the
    Earth-fixed frame 0, i.e. ω_eb_b), expressed in the local ENU frame at the antenna. Errors are
    drawn in that local ENU frame (m) and added in ECEF (``r_e + C_e_enu n``), so the
    conversion to lat/lon/h uses the exact radii through :func:`~imunoise.geo.earth.ecef_to_lla`.
    An optimistic receiver reports ``reported_sigma_scale`` × the true σ; in the
    ``outlier_windows`` every fix gets an extra horizontal error of ``outlier_m`` in a random
    direction (uniform azimuth per fix).

Wheels (:func:`wheels_from_truth`)
    A wheel speed sample is the average wheel-centre speed over its interval (t_{j−1}, t_j],
    computed exactly from differences of the truth's cumulative rolled distance. With a true
    rolling radius ``R = (1 + ε) R_0`` and a sensor that assumes R_0, the wheel turns by
    ``φ = d / R`` for a rolled distance d and the sensor reports ``φ R_0 = d / (1 + ε)``: speeds
    are scaled by ``1/(1 + ε)``. With N encoder teeth (``ticks_per_rev``) the counter holds
    ``floor(φ N / 2π)`` (the residual angle is carried to the next interval), and the speed is
    ``Δticks · 2π R_0 / N / Δt``, the tick-frequency formula ``v = (2π/N) R_P f_T / 60``
    (f_T in ticks per minute). Many cars' wheel-speed sensors are not direction
    aware: ``signed=False`` reports the speed magnitude (ticks counted on the absolute rolled
    distance). The steering-angle sensor reads the virtual centre wheel angle θ_S (eq. 32).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np
from scipy.signal import lfilter

from imunoise.errors import InputError
from imunoise.geo import earth
from imunoise.noise import models
from imunoise.simulate import noise as _noise
from imunoise.simulate import vibration as _vib
from imunoise.simulate.options import (
    WHEEL_NAMES,
    GnssOptions,
    ImuOptions,
    WheelOptions,
)

__all__ = ["IMU_AXES", "WHEEL_NAMES", "GnssData", "GnssOptions", "ImuConstants", "ImuData",
           "ImuOptions", "TruthLike", "WheelData", "WheelOptions", "gnss_from_truth",
           "imu_from_truth", "sub_rate", "wheels_from_truth"]

#: IMU channel names, in column order (gyro x y z, accel x y z).
IMU_AXES: tuple[str, ...] = ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")


class TruthLike(Protocol):
    """The attributes of a :class:`~imunoise.simulate.trajectory.Truth` used here."""

    @property
    def time(self) -> np.ndarray: ...
    @property
    def rate_hz(self) -> float: ...
    @property
    def scenario(self) -> Any: ...
    @property
    def r_e(self) -> np.ndarray: ...
    @property
    def v_enu(self) -> np.ndarray: ...
    @property
    def C_0b(self) -> np.ndarray: ...
    @property
    def omega_0b_b(self) -> np.ndarray: ...
    @property
    def delta_theta_b(self) -> np.ndarray: ...
    @property
    def delta_v_b(self) -> np.ndarray: ...
    @property
    def steer(self) -> np.ndarray: ...
    @property
    def wheel_distance(self) -> np.ndarray: ...


def _ro(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.flags.writeable = False


def _spawn(rng: np.random.Generator, n: int) -> list[np.random.Generator]:
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    return rng.spawn(n)


def sub_rate(truth: TruthLike, rate_hz: float, name: str = "rate_hz") -> int:
    """IMU epochs per output sample, ``m = truth.rate_hz / rate_hz``, which must be an integer.

    Raises
    ------
    InputError
        ``rate_hz`` does not divide the IMU rate (the message names ``name``).
    """
    imu = float(truth.rate_hz)
    ratio = imu / rate_hz
    m = round(ratio)
    if m < 1 or abs(ratio - m) > 1e-9 * ratio:
        raise InputError(f"{name}: {rate_hz:g} Hz must divide the IMU rate {imu:g} Hz (the IMU "
                         f"rate / {name} must be an integer), got a ratio of {ratio:.6g}")
    return int(m)


# ------------------------------------------------------------------------------------- IMU

@dataclass(frozen=True)
class ImuConstants:
    """Random constants drawn once per simulated IMU (SI), per channel of :data:`IMU_AXES`.

    Attributes
    ----------
    turn_on_bias : ndarray, (6,)
        Turn-on biases b_0 (rad/s for the gyros, m/s² for the accelerometers).
    scale_factor : ndarray, (6,)
        Scale-factor errors s (dimensionless; the sensor reads (1 + s) × the truth).
    """

    turn_on_bias: np.ndarray
    scale_factor: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary ``{"turn_on_bias": {"gyro_x": ...}, "scale_factor": {...}}``."""
        return {k: dict(zip(IMU_AXES, getattr(self, k).tolist(), strict=True))
                for k in ("turn_on_bias", "scale_factor")}


@dataclass(frozen=True)
class ImuData:
    """Simulated IMU samples (read-only arrays).

    Attributes
    ----------
    time : ndarray, (N,)
        Sample times t_k, s (each sample covers (t_k − τ_s, t_k]).
    gyro : ndarray, (N, 3)
        Mean angular rate ω_ib_b over the interval, rad/s (``output="rate"``), or the angle
        increment, rad (``"increment"``); body frame x fwd, y left, z up.
    accel : ndarray, (N, 3)
        Mean specific force f_b, m/s², or the velocity increment, m/s.
    output : str
        ``"rate"`` or ``"increment"``.
    rate_hz : float
        Sample rate 1/τ_s, Hz.
    units : tuple of 2 str
        Units of ``gyro`` and ``accel``.
    source : str
        The noise model's source (``"ideal"`` without a model).
    constants : ImuConstants or None
        The drawn turn-on biases and scale factors (None for an ideal sensor).
    options : ImuOptions
        The options used (mounting, stamp delay, vibration included).
    vibration : dict or None
        The drawn vibration phases and road frequencies (None without vibration).

    With a mounting (``options.mounting_axes`` / ``mounting_rpy``) ``gyro`` and ``accel`` are
    in the IMU's own axes s, ``v_s = C_bsᵀ v_b``; with ``options.stamp_delay`` the ``time``
    stamps are ``t_true + stamp_delay``. ``options.mounting()`` is the
    :class:`~imunoise.nav.mounting.Mounting` that undoes both.
    """

    time: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    output: str
    rate_hz: float
    units: tuple[str, str]
    source: str
    constants: ImuConstants | None = None
    options: ImuOptions = field(default_factory=ImuOptions)
    vibration: dict[str, Any] | None = None

    @property
    def columns(self) -> tuple[str, ...]:
        """Column names (without units) of the six channels, as written to ``imu.csv``."""
        if self.output == "rate":
            return IMU_AXES
        return ("dtheta_x", "dtheta_y", "dtheta_z", "dv_x", "dv_y", "dv_z")

    def to_dict(self) -> dict[str, Any]:
        """Metadata (no samples), JSON-ready."""
        return {"output": self.output, "rate_hz": self.rate_hz, "n_samples": int(self.time.size),
                "units": {"gyro": self.units[0], "accel": self.units[1]}, "source": self.source,
                "constants": None if self.constants is None else self.constants.to_dict(),
                "options": self.options.to_dict(), "vibration_drawn": self.vibration}


def imu_from_truth(truth: TruthLike, model: models.NoiseModel | None,
                   rng: np.random.Generator, *, output: str = "rate", quantize: bool = True,
                   scale_factor: bool = True,
                   bias_instability: Literal["auto", "flicker", "model"] = "auto",
                   stamp_delay: float = 0.0, mounting_axes: str | None = None,
                   mounting_rpy: Any = None,
                   vibration: _vib.Vibration | None = None) -> ImuData:
    """IMU samples of a drive (see the module docstring for the error model).

    Parameters
    ----------
    truth : Truth
        The trajectory truth (``delta_theta_b``, ``delta_v_b`` (N, 3), ``time``, ``rate_hz``).
    model : NoiseModel or None
        Error model of the six axes; None: an ideal sensor (the interval means exactly).
    rng : numpy.random.Generator
        Source of every random number (four child generators are spawned: turn-on biases,
        scale factors, noise, vibration).
    output : {"rate", "increment"}
        Mean rates (rad/s, m/s²) or increments (rad, m/s). Ideal increments are the truth's
        ``delta_theta_b``, ``delta_v_b`` themselves.
    quantize : bool
        Apply the model's quantization Q as a real quantizer (quantum Q·√12).
    scale_factor : bool
        Draw and apply the scale-factor errors.
    bias_instability : {"auto", "flicker", "model"}
        How B is realised (see :class:`~imunoise.simulate.noise.NoiseGenerator`).
    stamp_delay : float
        Stamps ``t + stamp_delay`` on the sample of true time t, s.
    mounting_axes, mounting_rpy : optional
        IMU axes w.r.t. the body (:class:`~imunoise.simulate.options.ImuOptions`): the
        samples are written in the IMU axes, ``v_s = C_bsᵀ v_b``, before the sensor errors
        (which belong to the IMU's own axes).
    vibration : Vibration, optional
        Engine/road vibration (:mod:`imunoise.simulate.vibration`), added to the body-frame
        interval means before the rotation.
    """
    opts = ImuOptions(output, quantize, scale_factor, bias_instability, stamp_delay,
                      mounting_axes, mounting_rpy, vibration)
    if model is not None and not isinstance(model, models.NoiseModel):
        raise InputError(f"model: expected a NoiseModel or None, got {type(model).__name__}")
    rate = float(truth.rate_hz)
    t_true = np.asarray(truth.time, dtype=np.float64)
    time = t_true + opts.stamp_delay if opts.stamp_delay != 0.0 else t_true.copy()
    dtheta = np.asarray(truth.delta_theta_b, dtype=np.float64)
    dv = np.asarray(truth.delta_v_b, dtype=np.float64)
    units = ("rad/s", "m/s^2") if opts.output == "rate" else ("rad", "m/s")
    C_bs = opts.C_bs
    rotate = not np.array_equal(C_bs, np.eye(3))
    r_bias, r_scale, r_noise, r_vib = _spawn(rng, 4)
    drawn = None
    if model is None and opts.vibration is None and not rotate:
        if opts.output == "rate":
            gyro, accel = dtheta * rate, dv * rate
        else:
            gyro, accel = dtheta.copy(), dv.copy()
        _ro(time, gyro, accel)
        return ImuData(time, gyro, accel, opts.output, rate, units, "ideal", None, opts)
    x = np.empty((time.size, 6))
    x[:, :3] = dtheta * rate
    x[:, 3:] = dv * rate
    if opts.vibration is not None:
        vg, va, drawn = _vib.vibration_means(opts.vibration, t_true, rate, r_vib)
        x[:, :3] += vg
        x[:, 3:] += va
    if rotate:                               # body → IMU axes: v_s = C_bsᵀ v_b (row form v C_bs)
        x[:, :3] = x[:, :3] @ C_bs
        x[:, 3:] = x[:, 3:] @ C_bs
    if model is None:
        if opts.output == "increment":
            x /= rate
        gyro, accel = np.ascontiguousarray(x[:, :3]), np.ascontiguousarray(x[:, 3:])
        _ro(time, gyro, accel)
        return ImuData(time, gyro, accel, opts.output, rate, units, "ideal", None, opts, drawn)
    axes = (*model.gyro, *model.accel)
    b0 = np.array([a.turn_on_bias or 0.0 for a in axes]) * r_bias.standard_normal(6)
    sf = np.array([a.scale_factor or 0.0 for a in axes]) if opts.scale_factor else np.zeros(6)
    s = sf * r_scale.standard_normal(6)
    x *= 1.0 + s
    x += b0
    gen = _noise.NoiseGenerator(axes, rate, r_noise, bias_instability=opts.bias_instability,
                                turn_on=False)
    x += gen.take(time.size)
    q = np.array([a.quantization for a in axes]) if opts.quantize else np.zeros(6)
    if np.any(q > 0.0):
        x = _noise.Quantizer(q * math.sqrt(12.0), rate).apply(x)
    if opts.output == "increment":
        x /= rate
    gyro, accel = np.ascontiguousarray(x[:, :3]), np.ascontiguousarray(x[:, 3:])
    _ro(time, gyro, accel, b0, s)
    return ImuData(time, gyro, accel, opts.output, rate, units, model.source or "model",
                   ImuConstants(b0, s), opts, drawn)


# ------------------------------------------------------------------------------------ GNSS

@dataclass(frozen=True)
class GnssData:
    """Simulated GNSS fixes (read-only arrays; M fixes).

    Attributes
    ----------
    time : ndarray, (M,)
        Fix times, s.
    lat, lon, h : ndarray, (M,)
        Measured antenna position: geodetic latitude and longitude, rad; ellipsoidal height, m.
    sigma_enu : ndarray, (M, 3)
        1-σ of the position error along East, North, Up, m, as the receiver reports it (the
        fix's own covariance: ``options.reported_sigma_scale`` × the true σ).
    v_enu : ndarray (M, 3) or None
        Measured antenna velocity w.r.t. the Earth in the local ENU frame at the antenna, m/s.
    sigma_v : ndarray (M, 3) or None
        1-σ of the velocity error, m/s, as reported (scaled like ``sigma_enu``).
    index : ndarray of int, (M,)
        IMU epoch index of each fix.
    true_lla, true_r_e : ndarray, (M, 3)
        Error-free antenna position: [lat rad, lon rad, h m] and ECEF, m.
    true_v_enu : ndarray, (M, 3)
        Error-free antenna velocity, local ENU at the antenna, m/s.
    error_enu : ndarray, (M, 3)
        The drawn position errors, local ENU at the antenna, m (outliers included).
    options : GnssOptions
        The options used.
    outlier : ndarray of bool, (M,)
        The fix lies in an outlier window (its error includes the ``outlier_m`` offset).
    """

    time: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    sigma_enu: np.ndarray
    v_enu: np.ndarray | None
    sigma_v: np.ndarray | None
    index: np.ndarray
    true_lla: np.ndarray
    true_r_e: np.ndarray
    true_v_enu: np.ndarray
    error_enu: np.ndarray
    options: GnssOptions = field(default_factory=GnssOptions)
    outlier: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    def to_dict(self) -> dict[str, Any]:
        """Metadata (no samples), JSON-ready."""
        return {"n_fixes": int(self.time.size), "n_outliers": int(np.sum(self.outlier)),
                **self.options.to_dict()}


def _gm_or_white(n: int, dt: float, sigma: np.ndarray, tau_c: float,
                 rng: np.random.Generator) -> np.ndarray:
    """(n, 3) white (tau_c = 0) or stationary first-order GM errors of 1-σ ``sigma`` (3,)."""
    w = rng.standard_normal((n, 3))
    if tau_c > 0.0 and n > 1:
        phi = math.exp(-dt / tau_c)
        w[1:] *= math.sqrt(-math.expm1(-2.0 * dt / tau_c))  # √(1 − φ²), exact discretization
        w = lfilter([1.0], [1.0, -phi], w, axis=0)  # x_k = φ x_{k−1} + √(1−φ²) w_k, x_0 = w_0
    out: np.ndarray = w * sigma
    return out


def gnss_from_truth(truth: TruthLike, rng: np.random.Generator, *, rate_hz: float = 1.0,
                    sigma_horizontal: float = 0.5, sigma_vertical: float = 1.0,
                    sigma_velocity: float = 0.05, correlation_time: float = 0.0,
                    lever_arm_b: Any = (0.0, 0.0, 0.0), outages: Any = (),
                    velocity: bool = True, reported_sigma_scale: float = 1.0,
                    outlier_windows: Any = (), outlier_m: float = 0.0) -> GnssData:
    """Loosely-coupled GNSS fixes (position and velocity solutions) of a drive.

    Parameters
    ----------
    truth : Truth
        The trajectory truth.
    rng : numpy.random.Generator
        Source of the errors (two child generators: position, velocity).
    rate_hz : float
        Fix rate, Hz; fixes at t = j / rate_hz. The IMU rate / rate_hz must be an integer.
    sigma_horizontal : float
        1-σ position error of each horizontal axis (East and North), m.
    sigma_vertical : float
        1-σ position error Up, m.
    sigma_velocity : float
        1-σ velocity error per ENU axis (white), m/s.
    correlation_time : float
        0: white position errors; > 0: stationary first-order Gauss-Markov errors per axis
        with this correlation time, s (marginal σ as configured; the process runs through
        the outages, which only remove fixes).
    lever_arm_b : array_like, (3,)
        Antenna relative to the IMU point P, body frame (x fwd, y left, z up), m.
    outages : sequence of (t0, t1)
        Closed windows [t0, t1], s, with no fix.
    velocity : bool
        Also output the velocity solution (else ``v_enu`` and ``sigma_v`` are None).
    reported_sigma_scale : float
        The reported σ (``sigma_enu``, ``sigma_v``) are this factor × the true σ above (0.5:
        an optimistic receiver, errors 2× the reported σ).
    outlier_windows : sequence of (t0, t1)
        Closed windows [t0, t1], s: each fix inside gets an extra horizontal error of
        ``outlier_m`` metres in a random direction (azimuth uniform on [0, 2π), drawn per
        fix, from a third child generator: the other errors do not change).
    outlier_m : float
        Magnitude of the outlier error, m.
    """
    o = GnssOptions(True, rate_hz, sigma_horizontal, sigma_vertical, sigma_velocity,
                    correlation_time, lever_arm_b, outages, velocity, reported_sigma_scale,
                    outlier_windows, outlier_m)
    m = sub_rate(truth, o.rate_hz)
    r_pos, r_vel, r_out = _spawn(rng, 3)
    t_all = np.asarray(truth.time, dtype=np.float64)
    idx_all = np.arange(0, t_all.size, m)
    sig = np.array([o.sigma_horizontal, o.sigma_horizontal, o.sigma_vertical])
    err_all = _gm_or_white(idx_all.size, m / float(truth.rate_hz), sig, o.correlation_time,
                           r_pos)
    verr_all = r_vel.standard_normal((idx_all.size, 3)) * o.sigma_velocity
    out_all = np.zeros(idx_all.size, dtype=bool)
    for t0, t1 in o.outlier_windows:
        out_all |= (t_all[idx_all] >= t0) & (t_all[idx_all] <= t1)
    if o.outlier_m > 0.0 and np.any(out_all):
        az = r_out.uniform(0.0, 2.0 * math.pi, size=idx_all.size)   # one draw per epoch
        err_all[out_all, 0] += o.outlier_m * np.cos(az[out_all])
        err_all[out_all, 1] += o.outlier_m * np.sin(az[out_all])
    else:
        out_all[:] = False
    keep = np.ones(idx_all.size, dtype=bool)
    for t0, t1 in o.outages:
        keep &= ~((t_all[idx_all] >= t0) & (t_all[idx_all] <= t1))
    idx = idx_all[keep]
    err, verr = err_all[keep], verr_all[keep]
    lat0, lon0, _ = truth.scenario.origin_lla
    c_e0 = earth.rot_enu_to_ecef(lat0, lon0)
    c_0b = np.asarray(truth.C_0b, dtype=np.float64)[idx]
    arm = np.array(o.lever_arm_b)
    arm_0 = c_0b @ arm                                    # C_0b r_b, (M, 3)
    r_true = np.asarray(truth.r_e, dtype=np.float64)[idx] + arm_0 @ c_e0.T
    lla_true = earth.ecef_to_lla(r_true)
    c_ea = earth.rot_enu_to_ecef(lla_true[:, 0], lla_true[:, 1])  # (M, 3, 3)
    omega = np.asarray(truth.omega_0b_b, dtype=np.float64)[idx]  # ω_eb_b (frame 0 Earth-fixed)
    v_0 = np.asarray(truth.v_enu, dtype=np.float64)[idx] + np.einsum(
        "kij,kj->ki", c_0b, np.cross(omega, arm))
    v_true = np.einsum("kji,kj->ki", c_ea, v_0 @ c_e0.T)     # C_enu,e C_e0 v_0
    r_meas = r_true + np.einsum("kij,kj->ki", c_ea, err)
    lla = earth.ecef_to_lla(r_meas)
    n = idx.size
    sigma_enu = np.broadcast_to(sig * o.reported_sigma_scale, (n, 3)).copy()
    v_meas = sigma_v = None
    if o.velocity:
        v_meas = v_true + verr
        sigma_v = np.full((n, 3), o.sigma_velocity * o.reported_sigma_scale)
        _ro(v_meas, sigma_v)
    time = t_all[idx].copy()
    lat, lon, h = (np.ascontiguousarray(lla[:, i]) for i in range(3))
    outlier = out_all[keep].copy()
    _ro(time, lat, lon, h, sigma_enu, idx, lla_true, r_true, v_true, err, outlier)
    return GnssData(time, lat, lon, h, sigma_enu, v_meas, sigma_v, idx, lla_true, r_true,
                    v_true, err, o, outlier)


# ---------------------------------------------------------------------------------- wheels

@dataclass(frozen=True)
class WheelData:
    """Simulated wheel-speed and steering-angle readings (read-only arrays; M samples).

    Attributes
    ----------
    time : ndarray, (M,)
        Sample times t_j, s; sample j covers (t_j − 1/rate_hz, t_j].
    speed : ndarray, (M, k)
        Reported wheel-centre speeds of ``wheels``, m/s (mean over the interval; signed
        unless ``options.signed`` is False).
    steer : ndarray, (M,)
        Steering-angle sensor reading of θ_S at t_j, rad (positive left).
    wheels : tuple of str
        The wheel of each ``speed`` column ("FL", "FR", "BL", "BR").
    true_speed : ndarray, (M, k)
        Error-free interval-mean wheel-centre speeds (true radius, no ticks, no noise), m/s.
    true_steer : ndarray, (M,)
        θ_S at t_j, rad.
    ticks : ndarray of int (M, k) or None
        Encoder counter at t_j (None without tick quantization).
    wheel_radius : float
        Nominal rolling radius R_0 assumed by the sensor, m.
    options : WheelOptions
        The options used.
    """

    time: np.ndarray
    speed: np.ndarray
    steer: np.ndarray
    wheels: tuple[str, ...]
    true_speed: np.ndarray
    true_steer: np.ndarray
    ticks: np.ndarray | None
    wheel_radius: float
    options: WheelOptions = field(default_factory=WheelOptions)

    def to_dict(self) -> dict[str, Any]:
        """Metadata (no samples), JSON-ready."""
        return {"n_samples": int(self.time.size), "wheel_radius": self.wheel_radius,
                **self.options.to_dict()}


def wheels_from_truth(truth: TruthLike, rng: np.random.Generator, *, rate_hz: float = 10.0,
                      sigma: float = 0.02, ticks_per_rev: int = 0,
                      radius_scale_error: Any = (0.0, 0.0, 0.0, 0.0), steer_sigma: float = 0.0,
                      steer_lsb: float = 0.0, signed: bool = True,
                      wheels: Any = WHEEL_NAMES) -> WheelData:
    """Wheel-speed and steering-angle sensor readings of a drive (see the module docstring).

    Parameters
    ----------
    truth : Truth
        The trajectory truth (``wheel_distance`` (N, 4) cumulative signed rolled distance, m,
        ``steer`` (N,), ``scenario.vehicle.wheel_radius``).
    rng : numpy.random.Generator
        Source of the errors (two child generators: speeds, steering).
    rate_hz : float
        Output rate, Hz; the first sample is at t = 1 / rate_hz. IMU rate / rate_hz must be an
        integer.
    sigma : float
        1-σ white noise added to each speed sample, m/s (on top of the tick quantization; 0
        for pure tick quantization).
    ticks_per_rev : int
        Encoder teeth N per revolution; 0: no tick quantization.
    radius_scale_error : array_like, (4,)
        ε per wheel (FL, FR, BL, BR): true radius (1 + ε) R_0; speeds scale by 1/(1 + ε).
    steer_sigma : float
        1-σ white noise of the steering reading, rad.
    steer_lsb : float
        Resolution of the steering reading, rad (rounded to a multiple; 0: none).
    signed : bool
        True: direction-aware sensors (negative when reversing). False: magnitude only (the
        absolute rolled distance is accumulated at the IMU rate; exact unless a wheel reverses
        inside one IMU interval, where its speed is ~0 anyway).
    wheels : sequence of str
        Wheels to output, from ("FL", "FR", "BL", "BR").
    """
    o = WheelOptions(True, rate_hz, sigma, ticks_per_rev, radius_scale_error, steer_sigma,
                     steer_lsb, signed, wheels)
    m = sub_rate(truth, o.rate_hz)
    r_speed, r_steer = _spawn(rng, 2)
    cols = [WHEEL_NAMES.index(w) for w in o.wheels]
    dist = np.asarray(truth.wheel_distance, dtype=np.float64)[:, cols]
    if not o.signed:
        step = np.abs(np.diff(dist, axis=0))
        dist = np.concatenate([np.zeros((1, len(cols))), np.cumsum(step, axis=0)])
    t_all = np.asarray(truth.time, dtype=np.float64)
    idx = np.arange(0, t_all.size, m)
    dt = m / float(truth.rate_hz)
    d = dist[idx]
    true_speed = np.diff(d, axis=0) / dt
    radius = float(truth.scenario.vehicle.wheel_radius)
    eps = np.array(o.radius_scale_error)[cols]
    ticks = None
    if o.ticks_per_rev > 0:
        n_t = o.ticks_per_rev
        angle = d / (radius * (1.0 + eps))                    # φ = d / R, R = (1 + ε) R_0
        ticks = np.floor(angle * (n_t / (2.0 * math.pi))).astype(np.int64)
        speed = np.diff(ticks, axis=0) * (2.0 * math.pi * radius / n_t) / dt
        ticks = np.ascontiguousarray(ticks[1:])
    else:
        speed = true_speed / (1.0 + eps)                       # v / (1 + ε)
    n = speed.shape[0]
    if o.sigma > 0.0:
        speed += o.sigma * r_speed.standard_normal(speed.shape)
    true_steer = np.asarray(truth.steer, dtype=np.float64)[idx[1:]].copy()
    steer = true_steer.copy()
    if o.steer_sigma > 0.0:
        steer += o.steer_sigma * r_steer.standard_normal(n)
    if o.steer_lsb > 0.0:
        steer = np.asarray(_noise.round_to_lsb(steer, o.steer_lsb), dtype=np.float64)
    time = t_all[idx[1:]].copy()
    arrays = [time, speed, steer, true_speed, true_steer] + ([ticks] if ticks is not None else [])
    _ro(*arrays)
    return WheelData(time, speed, steer, o.wheels, true_speed, true_steer, ticks, radius, o)
