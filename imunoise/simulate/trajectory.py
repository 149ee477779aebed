"""Tricycle test-trajectory generator with exact truth (kinematic single-track vehicle model,
Rajamani 2012 §2.2, with the additions listed below).

A car is driven by piecewise-constant speed and steering references (eq. 52); the
:func:`simulate_trajectory` result :class:`Truth` holds, at every IMU epoch ``t_k = k τ_s``, the
pose, velocity and acceleration of the IMU point P, the ideal (noise-free) IMU readings, and the
wheel/steering quantities that odometry sensors measure.

Frames
------
* **Frame 0** is the local ENU tangent frame at the scenario origin ``origin_lla`` = (lat0,
  lon0, h0), fixed to the Earth (it rotates with it). It is the "fixed local frame" of the notes'
  generator. ``Truth.p_enu``/``v_enu`` are in frame 0; ``lla``, ``r_e``, ``v_enu_local`` and
  ``rpy`` refer to the true geodetic position of P.
* **Flat road.** The wheel centres move in the plane z_0 = 0 of frame 0 (the plane at the wheel
  axle height; h0 is the ellipsoidal height of that plane at the origin, where the front-axle
  centre F starts). The plane is tangent to the ellipsoid-parallel surface at the origin, so at a
  horizontal distance d it lies d²/(2R) above it and is tilted by d/R with respect to the local
  vertical (R ≈ 6.37e6 m: 7.8 m and 1.6 mrad at 10 km). The IMU sees this geometry exactly
  (gravity is taken at P's true geodetic position); keep drives within a few km if that matters.
* **Body frame b** (the notes' convention): x forward, y left, z up. ``C_0b = Rz(ψ) Ry(θ) Rx(φ)``
  (eqs. 2-4). The axles and wheels (unsprung) stay in the road plane: the **road frame** is
  ``Rz(ψ)`` (heading only). The body (sprung mass, carrying the IMU) rolls φ and pitches θ
  relative to the road frame on its suspension, pivoting about F.
  Sign conventions: ψ counter-clockwise from East; positive roll φ lifts the left side (outward
  roll in a left turn); positive pitch θ lowers the nose (Ry about y-left turns x towards −z),
  which is the braking dive.

Model (state: x_F, y_F, ψ, v_S, θ_S, h, φ, φ̇, θ, θ̇)
--------------------------------------------------------
* eq. 53: ``v̇_S = γ_v (v̄_S − v_S)``, ``θ̇_S = γ_θ (θ̄_S − θ_S)``, starting from 0.
* eq. 55 in the road plane: ``ṙ_F = (1 − c_m) Rz(ψ) u_S v_S + c_m h``, u_S = [cos θ_S, sin θ_S];
  eq. 54: ``ḣ = γ_h (ṙ_F − h)``.
* eq. 57, yaw part: ``ψ̇ = (Rz(ψ)ᵀ ṙ_F)_y / d_FB`` (no lateral slip of the rear axle, α_B = 0).
  Without slip this is ``ψ̇ = v_S sin θ_S / d_FB = v_B tan θ_S / d_FB`` with the rear-axle speed
  ``v_B = v_S cos θ_S`` (v_S is the speed of the virtual steered centre wheel at F, eq. 55; the
  familiar ``v tan θ_S / d_FB`` holds for the rear-axle speed, not for v_S).
* Suspension: ``φ̈ = −γ_ω (φ − k_roll a_lat) − 2ζ√γ_ω φ̇``,
  ``θ̈ = −γ_ω (θ + k_pitch a_long) − 2ζ√γ_ω θ̇``, with (a_long, a_lat) = ``Rz(ψ)ᵀ r̈_F`` the
  road-frame acceleration of F, computed explicitly from the state (no algebraic loop).
* Truth kinematics, exact and analytic (eqs. 60-65): ``r_P = r_F + C_0b r_FP``,
  ``ṙ_P = ṙ_F + ω × C_0b r_FP``, ``r̈_P = r̈_F + ω̇ × C_0b r_FP + ω × (ω × C_0b r_FP)`` with
  ``ω = ω_0b = nG(Θ) Θ̇`` in frame 0 (eqs. 5-6), r̈_F from eq. 62 and ω̇ from ψ̈, φ̈, θ̈.
* IMU (Earth-fixed frame 0, consistent with eq. 181):
  ``f_b = C_0bᵀ [r̈_P + 2 ω_ie × ṙ_P − g_0(r_P)]`` and ``ω_ib_b = C_0bᵀ (ω_0b + ω_ie)``, with
  ``ω_ie = earth_rate_enu(lat0)`` (zero in both when ``earth_rotation=False``; gravity is kept)
  and ``g_0`` the normal-gravity vector (gravitation + centrifugal,
  :func:`imunoise.geo.earth.gravity_ecef`) at P's true geodetic position, rotated into frame 0.
* Wheels (eqs. 25-44): wheel centres relative to F in the road frame FL [0, +d_LR/2],
  FR [0, −d_LR/2], BL [−d_FB, +d_LR/2], BR [−d_FB, −d_LR/2]; front wheel angles θ_L, θ_R from θ_S
  by the exact Ackermann relation (eq. 35/39, atan2 form); rear directions [1, 0]. Wheel speed
  ``v_W = u_Wᵀ k_W`` with ``k_W = w + ψ̇ ẑ × r_FW`` the road-frame wheel-centre velocity
  (eq. 43 evaluated in the axle frame); slip ``α_W = atan2(u_W × k_W, u_Wᵀ k_W)`` (eqs. 45-50).
* Integration: fixed-step RK4 at τ_s = 1/imu_rate_hz (optionally ``substeps`` per step),
  compiled with numba; the integrals of ω_ib_b and f_b over each step and the wheel distances
  are extra ODE states of the same RK4, so ``delta_theta_b``/``delta_v_b`` are 4th-order
  consistent with the pose. Segment boundaries fall on IMU epochs.

Deviations from the notes (and why)
-----------------------------------
1. The notes' eq. 57 roll/pitch part (an undamped restoring term towards the vertical plus a
   γ_c term in the lateral velocity) is replaced by a damped second-order suspension driven by
   the road-frame acceleration: the undamped form oscillates forever, and the acceleration
   input gives the physical steady state (roll gradient in rad per m/s², outward in turns,
   nose-down when braking).
2. Roll and pitch are relative to the road frame (flat road, see above), not to the local
   vertical; rear slip α_B = 0.
3. The accelerometer output includes gravity (specific force), which eq. 66 omits.
4. Wheel speeds use the unsprung (road-frame) wheel-centre velocity. The notes' eq. 43, written
   with the body lever arm from P, also sees the suspension motion of the body; that difference
   is a genuine model error of a filter that uses eq. 43.
5. When a wheel rolls backwards (v_W < 0) the slip angle is measured from −u_W, so that a
   non-slipping wheel has α_W = 0 in reverse too (eqs. 45-50 would give π).
6. Durations (segments, static_start, static_end) must be whole numbers of IMU steps (to 1e-6
   of a step); otherwise :class:`~imunoise.errors.InputError` names the segment — the generator
   does not silently move a manoeuvre.
7. The suspension responds to the kinematic acceleration of F only (not to the 1.6 mrad/10 km
   tilt of gravity relative to the flat road).
8. "Static" periods are periods with zero references: after motion, the speed decays as
   ``v e^(−γ_v t)`` (eq. 53) and never reaches exactly 0 (1e-6 of the previous speed after
   ≈ 28 s with the default γ_v). ``static_start`` is exactly at rest.
9. A moving start (``Scenario.initial_speed`` ≠ 0, ``static_start`` = 0) begins in the steady
   state of straight driving at that speed (θ_S = 0, ``h = ṙ_F``, body level): the car is
   taken to have driven so before t_0.

Discontinuities: the first-order lags make v̇_S, θ̇_S — hence r̈_P, ω̇, φ̈, θ̈ and f_b — jump
where a reference changes (``Truth.breaks``; ω_ib_b and the pose stay continuous).
Instantaneous outputs at such an epoch are right limits (the segment starting there, eq. 52's
half-open intervals); the last epoch uses the last segment. A high-order strapdown
integrator must not reconstruct the rates across a break
(:func:`imunoise.simulate.reference.integrate_strapdown` takes ``breaks``): across them, the
10-minute test drive is reproduced to 1.5 cm instead of 0.6 mm.

Numerics: 1 h at 200 Hz takes ≈ 4 s on the 2-core development machine (after the one-off
numba compilation). The truth pose and the IMU increments come from the same RK4 steps; their
mutual consistency is 4th order in τ_s (≈ 0.6 mm of strapdown position error after 10 min of
brisk driving at 200 Hz with one substep, 30 µm with ``substeps=2``). ψ is kept in [−π, π) and
the kinematics are evaluated in road axes first, so rounding does not grow with the number of
turns driven.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from imunoise.constants import DEG, STANDARD_GRAVITY
from imunoise.errors import InputError
from imunoise.geo import earth
from imunoise.serialize import jsonable
from imunoise.simulate import tricycle as _k

__all__ = ["Scenario", "Segment", "Truth", "Vehicle", "simulate_trajectory"]

Array = np.ndarray

#: Default origin: Politecnico di Torino (45.0628° N, 7.6624° E, ≈ 290 m ellipsoidal height).
DEFAULT_ORIGIN: tuple[float, float, float] = (45.0628 * DEG, 7.6624 * DEG, 290.0)
#: Largest |λ| τ of the fastest mode per RK4 step accepted (RK4 relative local error (λτ)⁵/120).
_MAX_LAMBDA_TAU = 0.5
#: Tolerance on "a whole number of IMU steps", in steps.
_STEP_TOL = 1e-6


def _num(name: str, value: Any, *, lo: float | None = None, lo_open: bool = False,
         hi: float | None = None, hi_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{name}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{name}: must be a finite number, got {v!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise InputError(f"{name}: must be {'>' if lo_open else '>='} {lo}, got {v!r}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise InputError(f"{name}: must be {'<' if hi_open else '<='} {hi}, got {v!r}")
    return v


@dataclass(frozen=True)
class Vehicle:
    """Passenger-car parameters of the tricycle model (SI units).

    Parameters
    ----------
    wheelbase : float
        d_FB, front-to-rear axle distance, m (> 0). Default 2.7 m (mid-size car: Golf 2.64 m,
        Passat 2.79 m).
    track : float
        d_LR, left-to-right wheel distance, m (> 0). Default 1.6 m (typical 1.55-1.60 m).
    wheel_radius : float
        Rolling radius of the tyres, m (> 0). Default 0.31 m (205/55 R16: 0.203 m rim radius +
        0.113 m sidewall, slightly compressed). Not used by the kinematics; for wheel ticks.
    gamma_v : float
        γ_v, rate of the first-order speed lag (eq. 53), 1/s (> 0). Default 0.5 1/s (2 s time
        constant: a 10 m/s speed step starts with 5 m/s² ≈ 0.5 g, firm but ordinary braking).
    gamma_theta : float
        γ_θ, rate of the steering lag (eq. 53), 1/s (> 0). Default 2 1/s (0.5 s time constant).
    gamma_h : float
        γ_h, rate of the velocity memory (eq. 54), 1/s (> 0); only matters when c_m > 0.
        Default 2 1/s.
    c_m : float
        Slip (inertia) weight of eq. 55, dimensionless, 0 ≤ c_m < 1. Default 0 (no slip).
    gamma_omega : float
        γ_ω = (2π f_n)², squared natural angular frequency of body roll and pitch on the
        suspension, 1/s² (> 0). Default (2π · 1.3 Hz)² ≈ 66.7 1/s² (sprung-mass modes of
        passenger cars lie at 1-1.5 Hz).
    zeta : float
        ζ, damping ratio of roll and pitch, dimensionless (≥ 0). Default 0.6 (shock absorbers
        are tuned to ζ ≈ 0.3-0.7; roll/pitch modes sit at the upper end).
    roll_gradient : float
        k_roll, steady body roll per lateral acceleration, rad per m/s² (≥ 0). Default
        5 °/g (passenger cars 3-7 °/g; Milliken & Milliken, Race Car Vehicle Dynamics).
    pitch_gradient : float
        k_pitch, steady body pitch (nose down positive) per deceleration, rad per m/s² (≥ 0).
        Default 2.5 °/g (typical dive/squat gradient 2-3 °/g).
    lever_arm_b : tuple of 3 floats
        r_FP, IMU position relative to the front-axle centre F in body axes, m, (3,). Default
        (−1.2, 0.0, 0.3): under the front seats, 0.3 m above the axle line.
    max_steer : float
        Largest |θ_S| (centre-wheel steering angle) a segment may ask for, rad, in (0, π/2)
        with the inner Ackermann angle below 90° (d_LR tan(max_steer) < 2 d_FB). Default 35°
        (turning circle ≈ 10.6 m between kerbs for the default car).
    """

    wheelbase: float = 2.7
    track: float = 1.6
    wheel_radius: float = 0.31
    gamma_v: float = 0.5
    gamma_theta: float = 2.0
    gamma_h: float = 2.0
    c_m: float = 0.0
    gamma_omega: float = (2.0 * math.pi * 1.3) ** 2
    zeta: float = 0.6
    roll_gradient: float = 5.0 * DEG / STANDARD_GRAVITY
    pitch_gradient: float = 2.5 * DEG / STANDARD_GRAVITY
    lever_arm_b: tuple[float, float, float] = (-1.2, 0.0, 0.3)
    max_steer: float = 35.0 * DEG

    def __post_init__(self) -> None:
        for name in ("wheelbase", "track", "wheel_radius", "gamma_v", "gamma_theta", "gamma_h",
                     "gamma_omega"):
            _num(f"Vehicle.{name}", getattr(self, name), lo=0.0, lo_open=True)
        for name in ("zeta", "roll_gradient", "pitch_gradient"):
            _num(f"Vehicle.{name}", getattr(self, name), lo=0.0)
        _num("Vehicle.c_m", self.c_m, lo=0.0, hi=1.0, hi_open=True)
        ms = _num("Vehicle.max_steer", self.max_steer, lo=0.0, lo_open=True, hi=math.pi / 2,
                  hi_open=True)
        if self.track * math.tan(ms) >= 2.0 * self.wheelbase:
            raise InputError(f"Vehicle.max_steer: {ms!r} rad turns the inner front wheel beyond "
                             f"90° (need track·tan(max_steer) < 2·wheelbase)")
        try:
            arm = np.asarray(self.lever_arm_b, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"Vehicle.lever_arm_b: expected 3 numbers, got "
                             f"{self.lever_arm_b!r}") from None
        if arm.shape != (3,) or not np.all(np.isfinite(arm)):
            raise InputError(f"Vehicle.lever_arm_b: expected 3 finite numbers (m), got "
                             f"{self.lever_arm_b!r}")
        object.__setattr__(self, "lever_arm_b", (float(arm[0]), float(arm[1]), float(arm[2])))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI)."""
        d: dict[str, Any] = jsonable(self)
        return d


@dataclass(frozen=True)
class Segment:
    """One piece of the piecewise-constant references (eq. 52).

    Parameters
    ----------
    duration : float
        Length of the segment, s (> 0, a whole number of IMU steps).
    speed : float
        Speed reference v̄_S of the steered centre wheel, m/s (0 = stop, < 0 = reverse).
    steer : float
        Steering reference θ̄_S of the virtual centre wheel, rad (positive = left), |steer| ≤
        the vehicle's max_steer.
    """

    duration: float
    speed: float = 0.0
    steer: float = 0.0

    def __post_init__(self) -> None:
        _num("Segment.duration", self.duration, lo=0.0, lo_open=True)
        _num("Segment.speed", self.speed)
        _num("Segment.steer", self.steer, lo=-math.pi / 2, lo_open=True, hi=math.pi / 2,
             hi_open=True)


@dataclass(frozen=True)
class Scenario:
    """A drive: segments, vehicle, origin, initial heading, IMU rate and static periods.

    Parameters
    ----------
    segments : tuple of Segment
        The manoeuvres in order (a list is accepted and stored as a tuple).
    vehicle : Vehicle
        Car parameters.
    origin_lla : tuple of 3 floats
        (lat0 rad, lon0 rad, h0 m): origin of frame 0 and start position of F (|lat0| < π/2).
        Default: Politecnico di Torino.
    heading : float
        Initial yaw ψ0 of body x, rad, counter-clockwise from East (frame 0). Default 0 (East).
    imu_rate_hz : float
        IMU rate 1/τ_s, Hz (> 0). Default 200.
    earth_rotation : bool
        Include ω_ie in the gyro and Coriolis in the specific force. Default True.
    static_start, static_end : float
        Standstill prepended / appended (speed and steering references 0), s (≥ 0, whole
        number of IMU steps). Defaults 60 s and 10 s.
    initial_speed : float
        v_S at t_0, m/s (default 0: the drive starts at rest). Non-zero: a moving start — the
        car drives straight ahead at this constant speed before t_0 (body level, lags
        settled, ``h = ṙ_F``) and ``static_start`` must be 0.
    """

    segments: tuple[Segment, ...]
    vehicle: Vehicle = field(default_factory=Vehicle)
    origin_lla: tuple[float, float, float] = DEFAULT_ORIGIN
    heading: float = 0.0
    imu_rate_hz: float = 200.0
    earth_rotation: bool = True
    static_start: float = 60.0
    static_end: float = 10.0
    initial_speed: float = 0.0

    def __post_init__(self) -> None:
        segs = self.segments
        if isinstance(segs, Segment) or not isinstance(segs, tuple | list):
            raise InputError(f"Scenario.segments: expected a sequence of Segment, got {segs!r}")
        for i, s in enumerate(segs):
            if not isinstance(s, Segment):
                raise InputError(f"Scenario.segments[{i}]: expected a Segment, got {s!r}")
        object.__setattr__(self, "segments", tuple(segs))
        if not isinstance(self.vehicle, Vehicle):
            raise InputError(f"Scenario.vehicle: expected a Vehicle, got {self.vehicle!r}")
        if not isinstance(self.earth_rotation, bool):
            raise InputError(f"Scenario.earth_rotation: expected True or False, got "
                             f"{self.earth_rotation!r}")
        o = self.origin_lla
        if not isinstance(o, tuple | list | np.ndarray) or len(o) != 3:
            raise InputError(f"Scenario.origin_lla: expected (lat rad, lon rad, h m), got {o!r}")
        lat = _num("Scenario.origin_lla[0] (latitude)", o[0], lo=-math.pi / 2, lo_open=True,
                   hi=math.pi / 2, hi_open=True)
        lon = _num("Scenario.origin_lla[1] (longitude)", o[1])
        h = _num("Scenario.origin_lla[2] (height)", o[2], lo=-1e4, hi=1e5)
        object.__setattr__(self, "origin_lla", (lat, lon, h))
        _num("Scenario.heading", self.heading)
        rate = _num("Scenario.imu_rate_hz", self.imu_rate_hz, lo=0.0, lo_open=True)
        ms = self.vehicle.max_steer
        for i, s in enumerate(self.segments):
            _steps(f"Scenario.segments[{i}].duration", s.duration, rate)
            if abs(s.steer) > ms:
                raise InputError(f"Scenario.segments[{i}].steer: |{s.steer!r}| rad exceeds "
                                 f"vehicle.max_steer = {ms!r} rad")
        _steps("Scenario.static_start", self.static_start, rate, zero_ok=True)
        _steps("Scenario.static_end", self.static_end, rate, zero_ok=True)
        v0 = _num("Scenario.initial_speed", self.initial_speed)
        object.__setattr__(self, "initial_speed", v0)
        if v0 != 0.0 and self.static_start != 0.0:
            raise InputError(f"Scenario.initial_speed: a moving start ({v0!r} m/s) needs "
                             f"static_start = 0, got {self.static_start!r} s")
        if self.n_steps == 0:
            raise InputError("Scenario.segments: the scenario has zero duration (no segments "
                             "and no static periods)")

    @property
    def n_steps(self) -> int:
        """Number of IMU steps M; the truth has M + 1 epochs t_k = k/imu_rate_hz."""
        r = self.imu_rate_hz
        return (round(self.static_start * r) + round(self.static_end * r)
                + sum(round(s.duration * r) for s in self.segments))

    @property
    def duration(self) -> float:
        """Total duration, s (static periods included)."""
        return self.n_steps / self.imu_rate_hz

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI: angles rad, lengths m, times s)."""
        d: dict[str, Any] = jsonable(self)
        return d


def _steps(name: str, duration: Any, rate: float, zero_ok: bool = False) -> int:
    d = _num(name, duration, lo=0.0, lo_open=not zero_ok)
    n = d * rate
    k = round(n)
    if abs(n - k) > _STEP_TOL:
        raise InputError(f"{name}: {d!r} s is not a whole number of IMU steps (1/{rate:g} s); "
                         f"use e.g. {k / rate!r} s")
    return int(k)


_ARRAYS = (
    "time", "p_enu", "r_e", "lla", "v_enu", "v_enu_local", "a_enu", "C_0b", "C_nb", "rpy",
    "rpy_0", "omega_ib_b", "f_b", "omega_0b_b", "delta_theta_b", "delta_v_b", "p_F_enu",
    "speed", "steer", "steer_lr", "yaw_rate", "accel_road", "wheel_speed", "wheel_distance",
    "slip", "breaks",
)


@dataclass(frozen=True)
class Truth:
    """Exact truth of a simulated drive at the N IMU epochs ``t_k = k τ_s`` (read-only arrays).

    Attributes
    ----------
    time : (N,) s
        t_k = k / rate_hz, t_0 = 0 at the start of static_start.
    p_enu : (N, 3) m
        Position of the IMU point P in frame 0 (ENU at the origin, Earth-fixed).
    r_e : (N, 3) m
        ECEF position of P.
    lla : (N, 3)
        Geodetic [lat rad, lon rad, h m] of P (WGS84).
    v_enu : (N, 3) m/s
        Velocity of P relative to the Earth, frame-0 axes.
    v_enu_local : (N, 3) m/s
        The same velocity in the local ENU frame at P (what a GNSS receiver reports).
    a_enu : (N, 3) m/s²
        r̈_P, acceleration of P relative to frame 0, frame-0 axes.
    C_0b : (N, 3, 3)
        Body → frame 0 rotation, ``Rz(ψ) Ry(θ) Rx(φ)``.
    C_nb : (N, 3, 3)
        Body → local ENU at P rotation.
    rpy : (N, 3) rad
        Roll, pitch, yaw of the body relative to the local ENU frame at P (C_nb = Rz Ry Rx;
        yaw counter-clockwise from East, wrapped to (−π, π]).
    rpy_0 : (N, 3) rad
        Roll, pitch, yaw relative to frame 0: [φ, θ] are the suspension roll and pitch relative
        to the road frame and the yaw is the heading ψ (wrapped; ``np.unwrap`` for the
        continuous heading).
    omega_ib_b : (N, 3) rad/s
        Inertial angular rate of the body, body axes, at t_k (ideal gyro).
    f_b : (N, 3) m/s²
        Specific force at P, body axes, at t_k (ideal accelerometer; +g on z when level at rest).
    omega_0b_b : (N, 3) rad/s
        Angular rate of the body relative to the Earth (frame 0), body axes (b ω_0b of eq. 43).
    delta_theta_b : (N, 3) rad
        ∫ ω_ib_b dt over (t_k − τ_s, t_k] (ideal gyro increments). Row 0 covers the interval
        before t_0, with the vehicle at rest (or, with ``Scenario.initial_speed``, driving
        straight at that constant speed).
    delta_v_b : (N, 3) m/s
        ∫ f_b dt over (t_k − τ_s, t_k] (ideal accelerometer increments); row 0 as above.
    p_F_enu : (N, 3) m
        Position of the front-axle centre F in frame 0 (z = 0: the road plane).
    speed : (N,) m/s
        v_S, speed of the virtual steered centre wheel at F.
    steer : (N,) rad
        θ_S, steering angle of the virtual centre wheel (what a steering-angle sensor reports).
    steer_lr : (N, 2) rad
        Ackermann front-wheel angles [θ_L, θ_R] (eq. 35).
    yaw_rate : (N,) rad/s
        ψ̇, counter-clockwise positive.
    accel_road : (N, 2) m/s²
        [a_long, a_lat], acceleration of F in the road frame (the suspension input).
    wheel_speed : (N, 4) m/s
        Wheel-centre speeds along the wheel directions [FL, FR, BL, BR] (signed).
    wheel_distance : (N, 4) m
        Cumulative signed rolled distance of each wheel since t_0 (divide by the wheel radius
        for the wheel angle).
    slip : (N, 4) rad
        Slip angles [FL, FR, BL, BR] (eqs. 45-50; from the rolling direction when reversing).
    breaks : (K,) int
        Epoch indices k at which the references change, so that the rates may jump at t_k
        (index 0 when the first segment starts at t_0 with references other than those before
        t_0: rest, or the initial speed straight ahead); pass it to
        :func:`imunoise.simulate.reference.integrate_strapdown`.
    scenario : Scenario
        The input.
    rate_hz : float
        IMU rate, Hz.
    """

    time: Array
    p_enu: Array
    r_e: Array
    lla: Array
    v_enu: Array
    v_enu_local: Array
    a_enu: Array
    C_0b: Array
    C_nb: Array
    rpy: Array
    rpy_0: Array
    omega_ib_b: Array
    f_b: Array
    omega_0b_b: Array
    delta_theta_b: Array
    delta_v_b: Array
    p_F_enu: Array
    speed: Array
    steer: Array
    steer_lr: Array
    yaw_rate: Array
    accel_road: Array
    wheel_speed: Array
    wheel_distance: Array
    slip: Array
    breaks: Array
    scenario: Scenario
    rate_hz: float

    def __post_init__(self) -> None:
        for name in _ARRAYS:
            a = np.ascontiguousarray(getattr(self, name))
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    @property
    def n(self) -> int:
        """Number of epochs N."""
        return int(self.time.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """Metadata (no arrays): rate, epochs, duration, breaks and the scenario."""
        return {
            "rate_hz": float(self.rate_hz),
            "n_epochs": self.n,
            "duration": float(self.time[-1]),
            "breaks": [int(b) for b in self.breaks],
            "scenario": self.scenario.to_dict(),
            "arrays": {f.name: list(getattr(self, f.name).shape) for f in fields(self)
                       if f.name in _ARRAYS},
        }


def _references(sc: Scenario) -> tuple[Array, Array, Array]:
    """Per-step references (M,) and the break epochs."""
    r = sc.imu_rate_hz
    pieces = [(round(sc.static_start * r), 0.0, 0.0)]
    pieces += [(round(s.duration * r), float(s.speed), float(s.steer)) for s in sc.segments]
    pieces.append((round(sc.static_end * r), 0.0, 0.0))
    pieces = [p for p in pieces if p[0] > 0]
    counts = np.array([p[0] for p in pieces], dtype=np.int64)
    vbar = np.repeat(np.array([p[1] for p in pieces]), counts)
    sbar = np.repeat(np.array([p[2] for p in pieces]), counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    # before t_0: at rest, or straight ahead at the initial speed (a moving start)
    prev = [(float(sc.initial_speed), 0.0)] + [(p[1], p[2]) for p in pieces[:-1]]
    breaks = [int(k) for k, p, q in zip(starts, pieces, prev, strict=True) if (p[1], p[2]) != q]
    return vbar, sbar, np.array(breaks, dtype=np.int64)


def _params(sc: Scenario) -> tuple[Array, Array, Array, Array]:
    """Kernel parameters, ECEF origin, C_e0 and ω_ie in frame 0."""
    v = sc.vehicle
    lat0, lon0, h0 = sc.origin_lla
    w_ie = earth.earth_rate_enu(lat0) if sc.earth_rotation else np.zeros(3)
    r_e0 = earth.lla_to_ecef(lat0, lon0, h0)
    C_e0 = earth.rot_enu_to_ecef(lat0, lon0)
    p = np.concatenate([
        [v.wheelbase, v.track, v.gamma_v, v.gamma_theta, v.gamma_h, v.c_m, v.gamma_omega,
         v.zeta, v.roll_gradient, v.pitch_gradient], v.lever_arm_b, w_ie, r_e0, C_e0.ravel()])
    assert p.shape == (_k.NP,)
    return p, r_e0, C_e0, w_ie


def simulate_trajectory(scenario: Scenario, *, substeps: int = 1) -> Truth:
    """Simulate a drive with the tricycle model and return its exact truth (see module doc).

    Parameters
    ----------
    scenario : Scenario
        The drive.
    substeps : int, optional
        RK4 substeps per IMU step (≥ 1). Default 1: at 200 Hz the fastest default mode (the
        suspension, √γ_ω ≈ 8 rad/s) has λτ_s ≈ 0.04, far inside RK4's accuracy range.

    Returns
    -------
    Truth
        N = scenario.n_steps + 1 epochs.

    Raises
    ------
    InputError
        A bad scenario, or an IMU step too long for the vehicle's fastest mode
        (λ τ_s / substeps > 0.5 with λ = max(γ_v, γ_θ, γ_h, √γ_ω (1 + ζ))).
    """
    if not isinstance(scenario, Scenario):
        raise InputError(f"scenario: expected a Scenario, got {type(scenario).__name__}")
    if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer) or substeps < 1:
        raise InputError(f"substeps: expected an integer >= 1, got {substeps!r}")
    v = scenario.vehicle
    tau = 1.0 / scenario.imu_rate_hz
    lam = max(v.gamma_v, v.gamma_theta, v.gamma_h, math.sqrt(v.gamma_omega) * (1.0 + v.zeta))
    if lam * tau / substeps > _MAX_LAMBDA_TAU:
        raise InputError(
            f"imu_rate_hz: {scenario.imu_rate_hz!r} Hz with substeps={substeps} is too coarse "
            f"for the vehicle's fastest mode ({lam:.3g} 1/s); need imu_rate_hz*substeps >= "
            f"{lam / _MAX_LAMBDA_TAU:.3g}")
    vbar, sbar, breaks = _references(scenario)
    p, r_e0, C_e0, w_ie = _params(scenario)
    x0 = np.zeros(_k.NDYN)
    x0[_k.X["psi"]] = float(scenario.heading)
    v0 = float(scenario.initial_speed)         # moving start: straight, lags settled, h = ṙ_F
    x0[_k.X["v_S"]] = v0
    x0[_k.X["h_x"]] = v0 * math.cos(scenario.heading)
    x0[_k.X["h_y"]] = v0 * math.sin(scenario.heading)
    states, inc, dist, aux = _k.run(x0, vbar, sbar, p, tau, int(substeps))
    return _assemble(scenario, states, inc, dist, aux, breaks, r_e0, C_e0, w_ie, tau)


def _assemble(sc: Scenario, states: Array, inc: Array, dist: Array, aux: Array, breaks: Array,
              r_e0: Array, C_e0: Array, w_ie: Array, tau: float) -> Truth:
    X, A = _k.X, _k.AUX
    n = states.shape[0]
    phi, theta, psi = states[:, X["phi"]], states[:, X["theta"]], states[:, X["psi"]]
    C_0b = _k.euler_to_C(phi, theta, psi)
    p_enu = aux[:, A["r_P"]:A["r_P"] + 3]
    v_enu = aux[:, A["v_P"]:A["v_P"] + 3]
    r_e = r_e0 + p_enu @ C_e0.T
    lla = earth.ecef_to_lla(r_e)
    C_el = earth.rot_enu_to_ecef(lla[:, 0], lla[:, 1])  # local ENU at P → ECEF
    C_l0 = np.swapaxes(C_el, 1, 2) @ C_e0  # frame 0 → local ENU at P
    C_nb = C_l0 @ C_0b
    f_b = aux[:, A["f_b"]:A["f_b"] + 3]
    w_b = aux[:, A["omega_ib_b"]:A["omega_ib_b"] + 3]
    dth, dv = inc[:, 0:3].copy(), inc[:, 3:6].copy()
    # row 0: the interval before t_0, at rest or at the constant initial speed (r̈_P = 0; the
    # Coriolis term of a moving start is in f_b[0] already)
    a0 = aux[0, A["a_P"]:A["a_P"] + 3]
    dth[0] = tau * (C_0b[0].T @ w_ie)
    dv[0] = tau * (f_b[0] - C_0b[0].T @ a0)
    p_F = np.zeros((n, 3))
    p_F[:, 0], p_F[:, 1] = states[:, X["x_F"]], states[:, X["y_F"]]
    rpy_0 = np.stack([phi, theta, np.angle(np.exp(1j * psi))], axis=-1)
    return Truth(
        time=np.arange(n) * tau,
        p_enu=p_enu, r_e=r_e, lla=lla, v_enu=v_enu,
        v_enu_local=(C_l0 @ v_enu[:, :, None])[:, :, 0],
        a_enu=aux[:, A["a_P"]:A["a_P"] + 3],
        C_0b=C_0b, C_nb=C_nb, rpy=_k.rpy_of(C_nb), rpy_0=rpy_0,
        omega_ib_b=w_b, f_b=f_b,
        omega_0b_b=aux[:, A["omega_0b_b"]:A["omega_0b_b"] + 3],
        delta_theta_b=dth, delta_v_b=dv, p_F_enu=p_F,
        speed=states[:, X["v_S"]], steer=states[:, X["theta_S"]],
        steer_lr=aux[:, A["theta_L"]:A["theta_R"] + 1],
        yaw_rate=aux[:, A["psi_dot"]],
        accel_road=aux[:, A["a_long"]:A["a_lat"] + 1],
        wheel_speed=aux[:, A["wheel_speed"]:A["wheel_speed"] + 4],
        wheel_distance=dist, slip=aux[:, A["slip"]:A["slip"] + 4],
        breaks=breaks, scenario=sc, rate_hz=float(sc.imu_rate_hz),
    )
