"""The bundled navigation filter: loosely coupled INS/GNSS with wheel odometry (error-state EKF).

:func:`run` takes IMU samples, a :class:`~imunoise.noise.models.NoiseModel`, a :class:`NavConfig`
and
optionally GNSS fixes, wheel speeds and an initial state, and returns a :class:`NavResult`.

Frames and error states
-----------------------
Inside, everything follows :mod:`imunoise.nav.error_model`: navigation frame NED, body FRD
(x forward, y right, z down). Inputs are given in ``config.body_frame`` (default ``"flu"``,
x forward / y left / z up, the simulator's and the notes' vehicle frame; ``"frd"`` also
accepted) with GNSS in ENU, and are converted at the entry (``C_FRD_FLU = diag(1, −1, −1)`` on
gyro, accel and every lever arm). Outputs are NED/FRD (``rpy``: ``C_nb = Rz(yaw) Ry(pitch)
Rx(roll)``, yaw clockwise from North); estimated sensor errors are reported in the input body
frame so that they compare directly with the sensor's own axes.

Error states (estimated − true): δr (NED metres, δN = (R_M+h)δL, δE = (R_N+h)cos L δλ,
δD = −δh), δv (NED), the φ-angle δψ with ``Ĉ_nb = (I + [δψ×]) C_nb``, then the sensor-error
states of ``process_noise._structure`` for ``config.layout`` ("ins15": b_a, b_g; "ins21": + s_a,
s_g; then one state per Gauss-Markov term, by the rules of the process_noise docstring, which
this module does not repeat). These are residual errors of the corrected measurements:
``f̂ = f + δb_a + diag(f)δs_a + Σδgm_a``. With ``estimate_wheel_scale`` the tyre-radius scale
errors follow (one per wheel used, or one common; ``δε = ε̂ − ε``; random constants with 1σ
``wheel_scale_sigma`` and optional random walk ``wheel_scale_rw``). With
``gnss_error_tau_s > 0`` three GNSS position-error states come last (see below).

GNSS position-error states
--------------------------
A receiver's position solution has errors correlated over tens of seconds (multipath,
atmosphere, satellite geometry); treating each fix as independent makes the filter
overconfident: on ``urban_block`` (τ = 30 s, ADIS16465-1, seeds 0-7) the 8-run average
position NEES has a mean of ≈ 57 instead of 3; with the states, 3.1, inside the 95 % band at
every epoch (``tests/integration/test_nav_gnss_error.py``).
With ``gnss_error_tau_s = τ > 0`` the fix is modelled as ``z = p_antenna + e_g + v``: e_g
(NED, m; states ``eg_n``, ``eg_e``, ``eg_d``) is a first-order Gauss-Markov process per axis,
``ė_g = −e_g/τ + w`` (first-order Gauss-Markov, Gelb 1974 ch. 3), with stationary variance
``gnss_error_fraction · σ²_fix``, and v is white with ``R = max(1 − fraction, 1e-4) · Σ_fix``
(the floor keeps S positive definite for fraction = 1). σ_fix are the fix's own 1σ (ENU →
NED): the stationary variance follows the most recent fix (the driving PSD
``2·fraction·σ²/τ`` is updated at every fix; the initial P_gg uses the fix that initialises the
position, or with a given initial state the first fix after it), so for a constant reported σ
the total fix error variance is exactly σ². Error state ``δe_g = ê_g − e_g`` (estimated − true
like every other state); ``H = ∂ẑ/∂δe_g = +I``; reset ``ê_g ← ê_g − δê_g``; between updates
the nominal ê_g decays by ``e^(−Δt/τ)`` every IMU step, and in the covariance step the block
is discretised exactly, ``Φ = e^(−Δt/τ)``, ``Qd = fraction·σ²(1 − e^(−2Δt/τ))`` (it has no
coupling with the other states' dynamics, so this is the exact block of e^(FΔt)). After a
static alignment the initial position error is the fix's error: P0 carries ``P_rg = −P_gg``
(decayed by the time between that fix and the initial epoch), ``P_rr = P_gg + R``; likewise
at the GNSS-course heading reset. The GNSS velocity (Doppler) is not affected. ``NavResult``
gives ``gnss_error`` (ê_g, NED m: the estimated fix − true antenna), ``sigma_gnss_error`` and
``P_gnss_error``. τ should be the receiver's: measured on the same drives (30 s errors), τ =
100 s gives a mean GNSS NIS of 12 (3 expected) and gate rejections, τ = 10 s a position NEES
of ≈ 5.5, and ``fraction`` = 0.5 (half of these purely correlated errors taken as white)
≈ 5 (means of the 6-run average NEES).

Nominal state and propagation
-----------------------------
Nominal: position (lat, lon, h), v_n, q_nb and the sensor-error estimates. Raw increments are
corrected before the mechanization: ``Δv_c = (Δv − (b_a + Σgm_a)Δt)/(1 + s_a)``, ``Δθ_c``
likewise; the nominal Gauss-Markov (and GM-only bias) estimates decay by ``e^(−Δt/τ_c)`` every
IMU step, as the filter model says. The strapdown step is
:func:`imunoise.nav.mechanization.mech_step` (two-sample coning/sculling) at every IMU epoch. The
covariance is propagated every ``cov_every`` IMU epochs (default: the integer nearest to
0.02 s, i.e. 4 at 200 Hz) and always right before a measurement update, with F and G of
:func:`imunoise.nav.error_model.error_dynamics` evaluated at the current nominal (the same
compiled kernels, :func:`imunoise.nav.error_model.nav_block` and ``fill_fns``) using the mean
corrected f_b and ω_ib_b over the covariance step, and discretised by the trapezoidal rule of
:func:`imunoise.nav.error_model.discretize`: ``Φ = I + FΔt + ½(FΔt)²``, ``Qd = ½(ΦQΦᵀ + Q)Δt``
with ``Q = G Qc Gᵀ``. It agrees with the exact Van Loan discretisation to O(Δt³): measured
at the default 0.02 s step for an ADIS16465-class model while driving
(``tests/unit/nav/test_ekf.py``) ``ΦPΦᵀ + Qd`` differs by ≤ 8e-8 of √(P_ii P_jj) and Qd alone
by 3e-4 of its largest entry.

Updates
-------
``r = ẑ − z``, ``S = HPHᵀ + R``, gate ``NIS = rᵀS⁻¹r ≤ χ²_m(1 − gating_alpha)`` (m the
rows of this update, which may vary from one update to the next; rejected updates are counted
per kind, never silently dropped), then ``K = PHᵀS⁻¹``, ``δx̂ = K r`` and the Joseph form
``P ← (I − KH)P(I − KH)ᵀ + KRKᵀ``. Closed loop: δx̂ is injected into the nominal at once
(:func:`imunoise.nav.filter.kernels.inject`: ``L −= δN/(R_M+h)``, ``λ −= δE/((R_N+h) cos L)``,
``h += δD``, ``v −= δv``, ``C ← exp(−[δψ×])Ĉ`` exactly through the rotation vector,
``b ← b + (1 + ŝ)δb``, ``s ← s + (1 + ŝ)δs``, GM likewise, ``ε ← ε − δε``) and reset to 0. The
reset Jacobian is taken as the identity (first order: the exact one differs from I by terms
of the order of δψ, ~1e-3 or less, which are neglected, as is usual).
Robust updates
--------------
The loop's generic update path (every kind, driven by its :class:`~imunoise.nav.measurements.
protocol.MeasurementUnit` flags and ``NavConfig``; :mod:`imunoise.nav.filter.loop`):

* Robust weighting (kinds with ``robust``: GNSS position and velocity). Between the Huber
  point ``h = χ²_m(1 − huber_alpha)`` and the gate the innovation is not rejected but applied
  with ``R ← R·NIS/h`` (status 2 in the update log, the factor in ``update_scale``): when R
  dominates S the down-weighted innovation then sits at the Huber point, so a moderately
  large innovation moves the state no more than one at h would. This is a Huber-type
  M-estimator weight (Huber 1981, *Robust Statistics*; for Kalman filters e.g. Zhang et al.
  on robust KF, and the innovation filtering of Groves 2013, *Principles of GNSS, Inertial,
  and Multisensor Integrated Navigation Systems*, 2nd ed., §17.3) applied to the squared
  Mahalanobis distance rather than to its root (a classical Huber weight k/d on d = √NIS would
  inflate R by √(NIS/h) only): stronger down-weighting, meant for receivers whose σ are
  optimistic. ``huber_alpha = 0`` gives the hard gate alone (the behaviour before).
* Recovery from rejection streaks (kinds with ``recovery`` states; GNSS position: δr, δv;
  GNSS velocity: δv). After ``reject_streak`` consecutive gate rejections of one kind the
  filter's estimate, not the measurement, is taken to be wrong: the covariance rows and
  columns of those states are scaled by √λ (``P ← D P D``, PSD and correlations kept) with λ
  raised until the rejected innovation's NIS equals its expectation m
  (:func:`imunoise.nav.filter.dynamics.inflate_for`), and the innovation is applied — a
  covariance reset in the sense of Groves 2013 §17.3 (a drifted filter with an innovation gate
  otherwise rejects every later good measurement) and of the noise-level adjustment of
  Bar-Shalom, Li & Kirubarajan 2001, ch. 11. With R small against λP this re-initialises
  position (and, through the kept correlations, velocity) from the measurement. Each recovery
  is logged (status 3, λ in ``update_scale``), counted (``MeasurementStats.n_recoveries``) and
  named with its time in ``NavResult.warnings``. A burst of outliers shorter than the streak
  is rejected and changes nothing.

Consistency and the verdict
---------------------------
``NavResult.valid`` (per output epoch) is False before the heading is known, while a
monitored kind (GNSS position) has the median of ``NIS/med χ²_m`` over the last
``consistency_window_s`` above ``consistency_nis_ratio`` (its innovations far outside their
predicted spread; a median, so a short burst of outliers does not trip it), while such a
kind is in a streak of ≥ 3 rejections, or where the horizontal position 1σ exceeds
``sigma_pos_limit``. ``NavResult.consistent`` is False (and ``failure_reason`` names the
kind, the factor and the time) when the median test ever failed, or when one monitored kind
needed 3 recoveries within 5 windows (a solution that keeps leaving its covariance, e.g. a
wrong IMU axis that diverges in every turn); ``imunoise navigate`` then
exits with status 3 (:func:`imunoise.nav.filter.result.consistency`).

Measurements: every kind is a unit of :mod:`imunoise.nav.measurements` (one module each under
``measurements/kinds``, the protocol in :mod:`imunoise.nav.measurements.protocol`); the loop
calls the registered units by index and knows none of them, and a kind registered with
:func:`imunoise.nav.measurements.register` runs with the built-ins (its statistics follow
those of :data:`KINDS` in ``NavResult.stats``). The built-in kinds:

1. GNSS antenna position (lever arm ``gnss_lever_arm_b``) with the fix's own σ (ENU → NED;
   with GNSS error states: its white part, and ê_g added to the prediction), the prediction
   extrapolated by v·(t_fix − t_k) to the fix time; optional GNSS velocity with the
   ω_eb × l lever-arm term.
2. Wheel speeds, eq. 43: ``v_W = u_Wᵀ(C_bn v_n + ω_eb_b × r_PW)/(1 + ε_W)``, with u_W of the
   front wheels from θ_S by the exact Ackermann relation (eq. 35) — ``"four_steer"`` takes θ_S
   from the steering sensor, ``"four"`` from the nominal yaw rate and rear-axle speed
   (``tan θ_S = d_FB ω_z/v_B``, 0 below 0.5 m/s; its dependence on the state is not in H),
   ``"rear"`` uses BL and BR only. A wheel sample is the mean over (t − Δt, t]: the filter
   accumulates the interval means of C_bn v_n (trapezoidal over the IMU epochs) and of ω̂_eb
   (exact from the increments) and predicts the mean; H is evaluated at the end epoch (the
   error state changes negligibly over one interval). Samples whose interval starts before the
   filter does are skipped (counted).
3. Non-holonomic constraint: lateral and vertical velocity of the point ``nhc_lever_arm_b``
   (default: the rear-axle centre from the wheel lever arms, else the IMU) ≈ 0 in the body
   frame (IMU axes assumed aligned with the vehicle), σ ``nhc_sigma``, at ``nhc_rate_hz`` when
   not static.
4. ZUPT (v_n = 0, σ ``zupt_sigma``) and ZARU (mean ω̂_eb over the static window = 0, σ² = the
   gyro white PSD / window length + ``zaru_sigma``²; the correlation of this noise with the
   process noise is neglected) at ``zupt_rate_hz`` when static. Static detection: with wheel
   speeds, every finite wheel reading over the last ``static_window_s`` (and the next two
   samples: tick counters read 0 during the first instants of a pull-away) below
   ``static_speed_threshold``; without, an IMU window test: over ``static_window_s`` every
   gyro and accel channel's sample variance below its white-noise variance ``N²/τ_s`` (from the
   noise model) times ``χ²_{W−1}(1 − static_alpha)/(W − 1)`` (real vibration makes this
   conservative: it then rarely declares static). Either way the filter also requires its
   nominal speed to be consistent with standstill (``|v̂| ≤ static_speed_threshold + 3σ_v``):
   a variance test cannot tell a constant velocity from rest, nor a slow creep (a constant
   0.02 m/s² deceleration looks like a 2 mrad tilt), so IMU-only detection may still ZUPT a
   vehicle creeping at a few cm/s.

Initialization
--------------
(a) :class:`InitialState` (state and 9 × 9 covariance; sensor-error states from the model's
P0). (b) Static coarse alignment over the first ``align_s`` seconds (the vehicle must stand
still; a warning says if the detector disagrees): leveling (:func:`attitude.level_frd`) on the
mean specific force; heading by gyro-compassing (:func:`attitude.gyrocompass`) only when the
predicted heading σ (gyro turn-on bias σ, else B, over Ω cos L, combined with the accelerometer
term tan L·σ_a/g) is below ``gyrocompass_max_error``; otherwise the heading is unknown: its row
and column of P are held at zero, ZUPT/ZARU run while standing, GNSS updates wait, and at the
first GNSS velocity with horizontal speed ≥ ``heading_speed_min`` (while moving) the attitude
and velocity are turned so that the predicted antenna course equals the GNSS course, position
and velocity are reset from that fix, and P's yaw variance is set to ``σ_v²/|v|² + (1°)²``
(yaw, position and velocity cross-covariances zeroed). That initialisation is the ``init`` hook
of the GNSS position unit (it consumes the same fixes), not a measurement update and not code
of the loop. Roll/pitch and heading errors after the static alignment are correlated with the
sensor errors (they absorb the accelerometer and gyro biases); P0 carries that correlation
(``_align``). Position from the last GNSS fix at or before the end of the alignment (else the
first one after).
(c) In-motion alignment (``align_mode = "motion"``, or "auto" when the first ``align_s`` are
not static; :func:`imunoise.nav.filter.align.motion_align`): the filter *waits* (no
propagation) until the first GNSS epoch with horizontal course speed ≥
``motion_align_speed_min`` and starts there: position and velocity from that fix (lever arm
removed), yaw from the course (+180° when reversing: signed wheel speeds when given, else the
forward specific force against the GNSS acceleration along the course), roll and pitch from
the specific force with the GNSS-derived acceleration removed (the IMU mean over the
neighbouring fix interval, rotated to the alignment epoch); without a usable acceleration,
pitch from the climb ``atan2(−v_D, |v_h|)`` and roll 0 with 5° σ. P0: heading σ² =
σ_v²/|v_h|² + (2°)², tilt σ from the acceleration σ plus 1°. No heading is pending
afterwards; the fix used is not applied again as an update.

Measurements at or before the initial epoch are not used; a measurement is processed at the
IMU epoch nearest to its time (several of one kind within one IMU interval: the first is used,
the others counted as skipped).

Speed: the loop is one numba function (:func:`imunoise.nav.filter.loop.run`) calling the units
through first-class function pointers; ``benchmarks/nav_bench.py`` (1 h at 200 Hz, 1 Hz GNSS,
10 Hz wheels) prints the IMU epochs/s against its target and against the figures of the loop
with inline measurements (≈ 4.8e5 "ins15", 3.7e5 "ins21" on the 2-core development machine),
after a one-off compilation of ≈ 30-60 s (cached on disk). The three GNSS error states cost
≈ 13 % (CPU time, measured with the inline loop).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from imunoise.constants import DEG
from imunoise.errors import InputError
from imunoise.geo import attitude, earth
from imunoise.nav.filter import align as _align
from imunoise.nav.filter import loop as _filter
from imunoise.nav.filter.dynamics import gate_thresholds
from imunoise.nav.filter.result import KINDS, MeasurementStats, NavResult, build_result, nees
from imunoise.nav.inputs import (
    GnssInput,
    GnssSigmaFloor,
    ImuInput,
    InitialState,
    WheelInput,
    _array,
    _bool,
    _number,
    _vec_tuple,
    sigma_floor,
)
from imunoise.nav.measurements import protocol as _p
from imunoise.nav.measurements import registry
from imunoise.nav.measurements.kinds.gnss_position import HEADING_RESET_MARGIN
from imunoise.nav.measurements.kinds.wheel_speed import STEER_SPEED_MIN, WHEEL_CONFIGS
from imunoise.nav.measurements.layout import (
    WHEEL_NAMES,
    WHEEL_SCALE_MODES,
    pack_layout,
    state_layout,
)
from imunoise.noise.models import NoiseModel
from imunoise.serialize import jsonable

__all__ = ["ALIGN_MODES", "BODY_FRAMES", "HEADING_RESET_MARGIN", "KINDS", "STEER_SPEED_MIN",
           "WHEEL_CONFIGS",
           "GnssInput", "ImuInput", "InitialState", "MeasurementStats", "NavConfig",
           "NavResult", "WheelInput", "nees", "run"]

#: Initialisation modes without a given initial state (``NavConfig.align_mode``).
ALIGN_MODES: tuple[str, ...] = ("auto", "static", "motion")
#: Body frames of the inputs.
BODY_FRAMES: tuple[str, ...] = ("flu", "frd")
#: Target covariance step of the default ``cov_every``, s.
COV_STEP_S = 0.02
#: Default output rate, Hz.
OUT_RATE_HZ = 10.0

# --------------------------------------------------------------------------- configuration


@dataclass(frozen=True)
class NavConfig:
    """Filter configuration (SI; lever arms in the input ``body_frame``, from the IMU point).

    Parameters
    ----------
    layout : {"ins15", "ins21"}
        Core error-state layout (process_noise); GM states follow by its rules.
    cov_every : int, optional
        IMU epochs per covariance step (always also before an update); default ≈ 0.02 s.
    gating_alpha : float
        False-rejection probability of the χ² innovation gate, in (0, 1); default 1e-4.
    gnss_lever_arm_b : (3,) m
        GNSS antenna relative to the IMU.
    use_gnss_velocity : bool
        Use the fixes' velocity (when they have one).
    gnss_error_tau_s : float
        Correlation time τ, s, of the GNSS position-error states (first-order Gauss-Markov per
        NED axis, module docstring); 0 (default): no such states, each fix independent.
    gnss_error_fraction : float
        In (0, 1]: fraction of each fix's variance σ²_fix carried by the correlated part (its
        stationary variance); the rest, ``max(1 − fraction, 1e-4)·σ²_fix``, stays white in R.
        Used only with ``gnss_error_tau_s > 0``; default 1 (all of it correlated, as the
        simulator's Gauss-Markov errors).
    wheel_lever_arms_b : (4, 3) m, optional
        Wheel centres FL, FR, BL, BR relative to the IMU (required with wheels).
    wheelbase, track : float, optional
        d_FB and d_LR, m, for the Ackermann angles; default from the wheel lever arms.
    wheel_config : {"none", "rear", "four", "four_steer"}
        Wheel-speed measurements used.
    wheel_sigma : float
        1σ of one wheel-speed sample, m/s (tick quantization, slip, suspension motion).
    estimate_wheel_scale : bool or {"none", "per_wheel", "common"}
        Tyre-radius scale states (True = "per_wheel").
    wheel_scale_sigma : float
        1σ of their initial value (dimensionless).
    wheel_scale_rw : float
        Their random-walk density, 1/√s (0: random constants).
    nhc : bool
        Non-holonomic constraint when moving.
    nhc_sigma : (2,) m/s
        1σ of the lateral and vertical velocity constraint. Default (0.05, 0.3): the body
        pitches on its suspension under braking (≈ 2.5°/g × 0.4 g ≈ 1°), which at 12.5 m/s
        is 0.2 m/s of vertical body velocity, systematic over seconds.
    nhc_lever_arm_b : (3,) m, optional
        Constrained vehicle point (default: rear-axle centre, else the IMU).
    nhc_rate_hz : float
        Constraint rate, Hz.
    zupt : bool
        ZUPT and ZARU when static.
    zupt_rate_hz, zupt_sigma, zaru_sigma : float
        Rate (Hz), ZUPT 1σ (m/s), extra ZARU 1σ on top of the gyro white noise (rad/s).
    static_speed_threshold, static_window_s, static_alpha : float
        Static detection: wheel-speed limit (m/s), window (s), IMU-test false alarm.
    align_s : float
        Static alignment window, s (used without ``initial``).
    gyrocompass_max_error : float
        Largest predicted heading 1σ, rad, for which gyro-compassing is used (default 5°).
    heading_speed_min : float
        Horizontal GNSS speed, m/s, from which the course sets the heading (default 3).
    align_mode : {"auto", "static", "motion"}
        Initialisation without ``initial``: "static" levels over the first ``align_s``
        (module docstring, (b)); "motion" aligns in motion at the first GNSS epoch with a
        horizontal speed ≥ ``motion_align_speed_min`` (module docstring, (c)); "auto"
        (default) uses the static alignment unless the vehicle moves during ``align_s`` (the
        static detector flags less than half of it as static, or a GNSS velocity shows
        motion), and says which in ``NavResult.init_method`` and the warnings.
    motion_align_speed_min : float
        Horizontal GNSS speed, m/s, from which the in-motion alignment starts (default 1).
    earth_rotation : bool
        Include the Earth rate (False for data simulated without it).
    out_every : int, optional
        IMU epochs per output epoch (default: 10 Hz); the last epoch is always output.
    body_frame : {"flu", "frd"}
        Body frame of the IMU samples and the lever arms.
    ramp : {"error", "ignore"}
        Noise-model ramp terms (process_noise).
    reject_streak : int
        Consecutive χ² gate rejections of one kind after which the filter recovers (module
        docstring, "Robust updates"): the covariance of the states the kind names
        (``MeasurementUnit.recovery``; GNSS position: δr and δv, GNSS velocity: δv) is inflated
        until the rejected innovation is at its expectation and the innovation is applied.
        Default 10 (10 s of 1 Hz fixes: longer than a typical multipath burst); 0: never.
    huber_alpha : float
        Huber point of the robust weighting of the kinds marked ``robust`` (GNSS position and
        velocity): ``h = χ²_m(1 − huber_alpha)``; an innovation with h < NIS ≤ gate is applied
        with R × NIS/h. Default 0.01; 0: off (the hard gate alone). Must be > ``gating_alpha``.
    gnss_sigma_scale : float
        Factor on every GNSS fix's σ (position and velocity), > 0; default 1. Receivers'
        σ are usually optimistic (innovations ≈ 2× their predicted spread: use 2).
    consistency_window_s : float
        Window, s, of the consistency monitor (median NIS of the monitored kinds); default 60.
    consistency_nis_ratio : float
        The solution is inconsistent while the window median NIS of a monitored kind exceeds
        this multiple of its χ²_m median (> 1; default 10).
    sigma_pos_limit : float
        Horizontal position 1σ, m, above which an epoch is flagged invalid (default 100).
    gnss_sigma_floor_m : GnssSigmaFloor or mapping
        Lower bounds of the GNSS fix σ per fix quality (``GnssInput.quality``, RTKLIB ``Q``):
        ``σ = max(σ_reported · gnss_sigma_scale, floor[quality])`` per axis (horizontal for
        N and E, vertical for D); velocity σ ≥ ``velocity`` (0.05 m/s) for the qualities 2 … 6.
        Defaults (h, v m): fix 0.02/0.04, float 0.3/0.6, SBAS and DGPS 1/2, single 2.5/5, PPP
        0.1/0.2; unknown quality (0, or no quality column): no floor; dead reckoning (7): the
        fix is skipped (counted). See :class:`~imunoise.nav.inputs.GnssSigmaFloor`.
    """

    layout: str = "ins15"
    cov_every: int | None = None
    gating_alpha: float = 1e-4
    gnss_lever_arm_b: Any = (0.0, 0.0, 0.0)
    use_gnss_velocity: bool = True
    wheel_lever_arms_b: Any = None
    wheelbase: float | None = None
    track: float | None = None
    wheel_config: str = "none"
    wheel_sigma: float = 0.1
    estimate_wheel_scale: bool | str = False
    wheel_scale_sigma: float = 0.01
    wheel_scale_rw: float = 0.0
    nhc: bool = True
    nhc_sigma: Any = (0.05, 0.3)
    nhc_lever_arm_b: Any = None
    nhc_rate_hz: float = 10.0
    zupt: bool = True
    zupt_rate_hz: float = 10.0
    zupt_sigma: float = 0.02
    zaru_sigma: float = 0.0
    static_speed_threshold: float = 0.05
    static_window_s: float = 1.0
    static_alpha: float = 1e-3
    align_s: float = 20.0
    gyrocompass_max_error: float = 5.0 * DEG
    heading_speed_min: float = 3.0
    align_mode: str = "auto"
    motion_align_speed_min: float = 1.0
    earth_rotation: bool = True
    out_every: int | None = None
    body_frame: str = "flu"
    ramp: str = "error"
    gnss_error_tau_s: float = 0.0
    gnss_error_fraction: float = 1.0
    reject_streak: int = 10
    huber_alpha: float = 0.01
    gnss_sigma_scale: float = 1.0
    consistency_window_s: float = 60.0
    consistency_nis_ratio: float = 10.0
    sigma_pos_limit: float = 100.0
    gnss_sigma_floor_m: Any = dataclasses.field(default_factory=GnssSigmaFloor)

    def __post_init__(self) -> None:
        p = "NavConfig."
        if self.layout not in ("ins15", "ins21"):
            raise InputError(f"{p}layout: expected 'ins15' or 'ins21', got {self.layout!r}")
        for name in ("cov_every", "out_every"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int | np.integer)
                                  or v < 1):
                raise InputError(f"{p}{name}: expected an integer >= 1 or None, got {v!r}")
        _number(p + "gating_alpha", self.gating_alpha, lo=0.0, open_lo=True, hi=1.0,
                open_hi=True)
        _number(p + "static_alpha", self.static_alpha, lo=0.0, open_lo=True, hi=1.0,
                open_hi=True)
        object.__setattr__(self, "gnss_lever_arm_b",
                           _vec_tuple(p + "gnss_lever_arm_b", self.gnss_lever_arm_b))
        for name in ("use_gnss_velocity", "nhc", "zupt", "earth_rotation"):
            _bool(p + name, getattr(self, name))
        if self.wheel_lever_arms_b is not None:
            a = _array(p + "wheel_lever_arms_b", self.wheel_lever_arms_b, (4, 3))
            object.__setattr__(self, "wheel_lever_arms_b",
                               tuple(tuple(float(x) for x in row) for row in a))
        for name in ("wheelbase", "track"):
            if getattr(self, name) is not None:
                _number(p + name, getattr(self, name), lo=0.0, open_lo=True)
        if self.wheel_config not in WHEEL_CONFIGS:
            raise InputError(f"{p}wheel_config: expected one of {WHEEL_CONFIGS}, got "
                             f"{self.wheel_config!r}")
        if self.wheel_config != "none" and self.wheel_lever_arms_b is None:
            raise InputError(f"{p}wheel_lever_arms_b: required for wheel_config="
                             f"{self.wheel_config!r} (4 x 3 m, FL FR BL BR from the IMU)")
        ews = self.estimate_wheel_scale
        if isinstance(ews, bool | np.bool_):
            ews = "per_wheel" if ews else "none"
        if ews not in WHEEL_SCALE_MODES:
            raise InputError(f"{p}estimate_wheel_scale: expected a bool or one of "
                             f"{WHEEL_SCALE_MODES}, got {self.estimate_wheel_scale!r}")
        object.__setattr__(self, "estimate_wheel_scale", ews)
        for name in ("wheel_sigma", "zupt_sigma", "nhc_rate_hz", "zupt_rate_hz",
                     "static_window_s", "heading_speed_min", "gyrocompass_max_error",
                     "wheel_scale_sigma"):
            _number(p + name, getattr(self, name), lo=0.0, open_lo=True)
        for name in ("wheel_scale_rw", "zaru_sigma", "static_speed_threshold", "align_s"):
            _number(p + name, getattr(self, name), lo=0.0)
        if self.align_mode not in ALIGN_MODES:
            raise InputError(f"{p}align_mode: expected one of {ALIGN_MODES}, got "
                             f"{self.align_mode!r}")
        _number(p + "motion_align_speed_min", self.motion_align_speed_min, lo=0.0,
                open_lo=True)
        ns = _vec_tuple(p + "nhc_sigma", self.nhc_sigma, 2)
        if min(ns) <= 0.0:
            raise InputError(f"{p}nhc_sigma: both 1-sigma values must be > 0 m/s, got {ns}")
        object.__setattr__(self, "nhc_sigma", ns)
        if self.nhc_lever_arm_b is not None:
            object.__setattr__(self, "nhc_lever_arm_b",
                               _vec_tuple(p + "nhc_lever_arm_b", self.nhc_lever_arm_b))
        if self.body_frame not in BODY_FRAMES:
            raise InputError(f"{p}body_frame: expected one of {BODY_FRAMES}, got "
                             f"{self.body_frame!r}")
        if self.ramp not in ("error", "ignore"):
            raise InputError(f"{p}ramp: expected 'error' or 'ignore', got {self.ramp!r}")
        _number(p + "gnss_error_tau_s", self.gnss_error_tau_s, lo=0.0)
        _number(p + "gnss_error_fraction", self.gnss_error_fraction, lo=0.0, open_lo=True,
                hi=1.0)
        rs = self.reject_streak
        if isinstance(rs, bool) or not isinstance(rs, int | np.integer) or rs < 0:
            raise InputError(f"{p}reject_streak: expected an integer >= 0 (0: no recovery), "
                             f"got {rs!r}")
        ha = _number(p + "huber_alpha", self.huber_alpha, lo=0.0, hi=1.0, open_hi=True)
        if ha != 0.0 and ha <= self.gating_alpha:
            raise InputError(f"{p}huber_alpha: expected 0 (off) or a value > gating_alpha "
                             f"({self.gating_alpha:g}: the Huber point lies inside the gate), "
                             f"got {ha!r}")
        for name in ("gnss_sigma_scale", "consistency_window_s", "sigma_pos_limit"):
            _number(p + name, getattr(self, name), lo=0.0, open_lo=True)
        _number(p + "consistency_nis_ratio", self.consistency_nis_ratio, lo=1.0, open_lo=True)
        object.__setattr__(self, "gnss_sigma_floor_m",
                           sigma_floor(p + "gnss_sigma_floor_m", self.gnss_sigma_floor_m))

    @property
    def wheels_used(self) -> tuple[str, ...]:
        """Wheels whose speeds are measurements ("rear": BL, BR; "four*": all)."""
        return {"none": (), "rear": ("BL", "BR")}.get(self.wheel_config, WHEEL_NAMES)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI)."""
        d: dict[str, Any] = jsonable(self)
        return d


# --------------------------------------------------------------------------- run


def _wheel_arrays(wheels: WheelInput | None, cfg: NavConfig) -> tuple[np.ndarray, ...]:
    used = cfg.wheels_used
    if wheels is None:
        if used:
            raise InputError(f"wheels: wheel_config={cfg.wheel_config!r} needs wheel speeds")
        z = np.zeros(0)
        return z, z, np.zeros((0, 4)), z, np.zeros(4, dtype=np.int64)
    spd = np.asarray(wheels.speed)
    mask = np.zeros(4, dtype=np.int64)
    for w in used:
        j = WHEEL_NAMES.index(w)
        col = spd[:, j]
        if np.all(np.isnan(col)):
            raise InputError(f"wheels.speed: wheel {w} (column {j}) is not measured but "
                             f"wheel_config={cfg.wheel_config!r} uses it")
        if np.any(np.isnan(col)):
            raise InputError(f"wheels.speed: wheel {w} (column {j}) has NaN values at rows "
                             f"{np.flatnonzero(np.isnan(col))[:5].tolist()}")
        mask[j] = 1
    if cfg.wheel_config == "four_steer" and wheels.steer is None:
        raise InputError("wheels.steer: wheel_config='four_steer' needs the steering angle")
    wt = np.asarray(wheels.time)
    wdt = np.diff(wt, prepend=wt[0] - (wt[1] - wt[0]) if wt.size > 1 else wt[0] - 1.0)
    steer = np.zeros(wt.size) if wheels.steer is None else np.asarray(wheels.steer)
    return wt, wdt, np.nan_to_num(spd), steer, mask


def _geometry(cfg: NavConfig, Tb: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Wheel lever arms (4, 3) and the NHC point (3,) in FRD, wheelbase and track (m)."""
    if cfg.wheel_lever_arms_b is None:
        arms = np.zeros((4, 3))
        nhc = np.zeros(3) if cfg.nhc_lever_arm_b is None else Tb @ np.array(cfg.nhc_lever_arm_b)
        wb = 1.0 if cfg.wheelbase is None else float(cfg.wheelbase)
        tr = 1.0 if cfg.track is None else float(cfg.track)
        return arms, nhc, wb, tr
    arms = np.array(cfg.wheel_lever_arms_b) @ Tb.T
    nhc = (0.5 * (arms[2] + arms[3]) if cfg.nhc_lever_arm_b is None
           else Tb @ np.array(cfg.nhc_lever_arm_b))
    wb = (float(cfg.wheelbase) if cfg.wheelbase is not None
          else 0.5 * float(arms[0, 0] + arms[1, 0] - arms[2, 0] - arms[3, 0]))
    tr = (float(cfg.track) if cfg.track is not None
          else 0.5 * float(abs(arms[0, 1] - arms[1, 1]) + abs(arms[2, 1] - arms[3, 1])))
    if not (wb > 0.0 and tr > 0.0):
        raise InputError(f"NavConfig.wheel_lever_arms_b: front wheels must be ahead of the rear "
                         f"ones and left/right apart (wheelbase {wb:g} m, track {tr:g} m)")
    return arms, nhc, wb, tr


def _course_velocity(g_t: np.ndarray, g_lla: np.ndarray,
                     g_var: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """NED velocity (M, 3) and its variance from central differences of the fixes."""
    ned = earth.lla_to_ned(g_lla[:, 0], g_lla[:, 1], g_lla[:, 2], g_lla[0, 0], g_lla[0, 1],
                           g_lla[0, 2])
    v = np.zeros_like(ned)
    var = np.full_like(ned, 1e6)
    dt = g_t[2:] - g_t[:-2]
    v[1:-1] = (ned[2:] - ned[:-2]) / dt[:, None]
    var[1:-1] = (g_var[2:] + g_var[:-2]) / dt[:, None] ** 2
    return np.ascontiguousarray(v), np.ascontiguousarray(var)


def run(imu: ImuInput, noise_model: NoiseModel, config: NavConfig | None = None,
        gnss: GnssInput | None = None, wheels: WheelInput | None = None,
        initial: InitialState | None = None) -> NavResult:
    """Run the navigation filter over the whole IMU record (see the module docstring).

    Parameters
    ----------
    imu : ImuInput
        IMU samples (input body frame).
    noise_model : NoiseModel
        IMU error model (the filter's Qc and P0; :mod:`imunoise.nav.error_model`).
    config : NavConfig, optional
        Default ``NavConfig()``.
    gnss : GnssInput, optional
        Antenna fixes (needed for the static alignment).
    wheels : WheelInput, optional
        Wheel speeds (and steering angle).
    initial : InitialState, optional
        Given initial state; default: static alignment over ``config.align_s``.
    """
    cfg = NavConfig() if config is None else config
    required: list[tuple[str, object, type]] = [
        ("imu", imu, ImuInput), ("noise_model", noise_model, NoiseModel),
        ("config", cfg, NavConfig)]
    for name, obj, typ in required:
        if not isinstance(obj, typ):
            raise InputError(f"{name}: expected {typ.__name__}, got {type(obj).__name__}")
    optional: list[tuple[str, object, type]] = [
        ("gnss", gnss, GnssInput), ("wheels", wheels, WheelInput),
        ("initial", initial, InitialState)]
    for name, obj, typ in optional:
        if obj is not None and not isinstance(obj, typ):
            raise InputError(f"{name}: expected {typ.__name__} or None, got "
                             f"{type(obj).__name__}")
    Tb = attitude.C_FRD_FLU if cfg.body_frame == "flu" else np.eye(3)
    t = np.ascontiguousarray(imu.time)
    d = np.diff(t)
    dts = np.concatenate([[d[0]], d])
    tau = float(np.median(d))
    k_in = dts[:, None] if imu.kind == "rate" else 1.0
    dth = np.ascontiguousarray((np.asarray(imu.gyro) * k_in) @ Tb.T)
    dvl = np.ascontiguousarray((np.asarray(imu.accel) * k_in) @ Tb.T)
    wt, wdt, wspd, wsteer, wmask = _wheel_arrays(wheels, cfg)
    used = cfg.wheels_used
    g_tau, g_sig, g_ref = 0.0, np.zeros(3), -1
    if cfg.gnss_error_tau_s > 0.0 and gnss is not None:
        g_ref = _align.reference_fix(t, dts, np.asarray(gnss.time), cfg, initial)
        g_tau = float(cfg.gnss_error_tau_s)
        g_sig = (math.sqrt(cfg.gnss_error_fraction) * cfg.gnss_sigma_scale
                 * np.asarray(gnss.sigma_enu)[g_ref, [1, 0, 2]])
    lay = state_layout(noise_model, cfg.layout, 1.0 / tau, ramp=cfg.ramp,
                       wheel_scale=str(cfg.estimate_wheel_scale) if used else "none",
                       wheels=used, wheel_scale_sigma=cfg.wheel_scale_sigma,
                       wheel_scale_rw=cfg.wheel_scale_rw, gnss_error_tau=g_tau,
                       gnss_error_sigma=g_sig)
    notes = [f"model: {w}" for w in lay.warnings]
    if cfg.gnss_error_tau_s > 0.0 and gnss is None:
        notes.append("gnss_error_tau_s: no GNSS fixes given; the GNSS error states are not used")
    lev_g = Tb @ np.array(cfg.gnss_lever_arm_b)
    lev_w, lev_nhc, wheelbase, track = _geometry(cfg, Tb)
    if wheels is not None and not used:
        notes.append("wheels: given but wheel_config='none': used for static detection only")
    static, detector = _align.static_flags(t, dth, dvl, dts, wheels, lay,
                                           cfg.static_speed_threshold, cfg.static_window_s,
                                           cfg.static_alpha)
    if gnss is not None:
        g_t = np.ascontiguousarray(gnss.time)
        g_lla = np.ascontiguousarray(gnss.lla)
        g_scale2 = float(cfg.gnss_sigma_scale) ** 2
        g_var = np.ascontiguousarray(np.asarray(gnss.sigma_enu)[:, [1, 0, 2]] ** 2 * g_scale2)
        has_v = gnss.v_enu is not None
        flip = np.array([1.0, 1.0, -1.0])
        g_v = (np.ascontiguousarray(np.asarray(gnss.v_enu)[:, [1, 0, 2]] * flip) if has_v
               else np.zeros_like(g_lla))
        g_vvar = (np.ascontiguousarray(np.asarray(gnss.sigma_v)[:, [1, 0, 2]] ** 2 * g_scale2)
                  if has_v else np.ones_like(g_lla))
    else:
        g_t, g_lla, g_var, g_v, g_vvar = (np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)),
                                          np.zeros((0, 3)), np.zeros((0, 3)))
        has_v = False
    c_v, c_vvar, has_course = g_v, g_vvar, has_v
    if gnss is not None and not has_v and g_t.size >= 3:
        c_v, c_vvar = _course_velocity(g_t, g_lla, g_var)
        has_course = True
    init = _align.initialize(t, dth, dvl, dts, static, gnss, cfg, lay, noise_model, initial,
                             lev_g, g_var, (c_v, c_vvar) if has_course else None, wheels)
    notes += list(init.notes)
    gdata = None
    if gnss is not None:
        if not has_v and has_course and (init.pending or init.method == "motion_gnss"):
            notes.append(f"heading: the GNSS fixes have no velocity; the "
                         f"{'in-motion alignment' if not init.pending else 'heading reset'} "
                         f"uses central differences of the fix positions (coarse: σ_v = "
                         f"σ_pos/(√2 Δt))")
        elif not init.pending:
            c_v, c_vvar, has_course = g_v, g_vvar, has_v
        gdata = _p.GnssData(g_t, g_lla, g_var, g_v, g_vvar, has_v, c_v, c_vvar, has_course,
                            quality=gnss.quality)
    wdata = None if wheels is None else _p.WheelData(wt, wdt, wspd, wsteer, wmask)
    k0 = init.k0
    rate = 1.0 / tau
    cov_every = cfg.cov_every or max(1, round(COV_STEP_S * rate))
    out_every = cfg.out_every or max(1, round(rate / OUT_RATE_HZ))
    out_k = np.arange(k0, t.size, out_every, dtype=np.int64)
    if out_k[-1] != t.size - 1:
        out_k = np.append(out_k, t.size - 1)
    omega = earth.earth_rate_ecef()[2] if cfg.earth_rotation else 0.0
    rc = _p.RunContext(cfg, lay, t, k0, 0.5 * tau, rate, init.pending, omega, gdata, wdata,
                       lev_g, lev_w, lev_nhc, wheelbase, track)
    plan = _plan(registry.units(), rc, t.size - k0)
    pos, v, q = init.pos.copy(), init.v.copy(), np.array(init.q, dtype=np.float64)
    sens = np.zeros(lay.n - 9)
    P = np.ascontiguousarray(init.P, dtype=np.float64)
    with _p.quiet_first_class():
        out = _filter.run(t, dth, dvl, k0, pos, v, q, sens, P, pack_layout(lay),
                          np.array(lay.dec), np.array(lay.qs), np.array(lay.qa),
                          np.array(lay.qg), static, plan.units, plan.inits, plan.tables,
                          plan.params, plan.sched, plan.order, plan.thr, plan.hub,
                          plan.rec, cov_every,
                          init.pending, cfg.earth_rotation, omega, cfg.static_speed_threshold,
                          out_k, plan.n_log)
    if out[-1] >= 0:
        name, mr = plan.kinds[out[-1]][0], int(plan.sched[out[-1], _filter.S_MAX_ROWS])
        raise InputError(f"measurement unit {name!r}: predict returned more rows than its "
                         f"max_rows ({mr})")
    return build_result(out[:-1], lay, cfg, Tb, init, detector, notes, plan.kinds,
                        plan.monitor)


@dataclass(frozen=True)
class _Plan:
    """The registered units of one run, as the compiled loop takes them."""

    kinds: tuple[tuple[str, int], ...]
    units: tuple[Any, ...]
    inits: tuple[Any, ...]
    tables: tuple[np.ndarray, ...]
    params: tuple[np.ndarray, ...]
    sched: np.ndarray
    order: np.ndarray
    thr: np.ndarray
    hub: np.ndarray
    rec: np.ndarray
    monitor: tuple[bool, ...]
    n_log: int


def _plan(units: Sequence[_p.MeasurementUnit], rc: _p.RunContext, n_steps: int) -> _Plan:
    """Prepare every unit for the run: schedule rows, tables, parameters, gate thresholds."""
    nu = len(units)
    pad = _p.MAX_UNITS - nu
    empty = np.zeros((0, 1))
    sched = np.zeros((nu, _filter.N_SCHED), dtype=np.int64)
    tables: list[np.ndarray] = []
    params: list[np.ndarray] = []
    n_log = 8
    for i, u in enumerate(units):
        d = u.prepare(rc)
        if d is not None and not isinstance(d, _p.UnitData):
            raise InputError(f"measurement unit {u.name!r}: prepare returned "
                             f"{type(d).__name__}, expected UnitData or None")
        by_table = u.schedule.by == "table"
        if d is not None and by_table and d.table is None:
            raise InputError(f"measurement unit {u.name!r}: UnitData.table is required for "
                             f"Schedule(by='table')")
        tab = empty if d is None or d.table is None else d.table
        tables.append(tab)
        params.append(np.zeros(1) if d is None else d.params)
        if d is None:
            continue
        row = sched[i]
        row[_filter.S_ACTIVE] = 1
        row[_filter.S_BY_EPOCHS] = 0 if by_table else 1
        row[_filter.S_EVERY] = d.every
        row[_filter.S_WHEN] = ("always", "static", "moving").index(u.schedule.when)
        row[_filter.S_START] = ((d.start if d.start is not None
                                 else _p.first_row(tab[:, 0], rc)) if by_table else 0)
        row[_filter.S_HEADING] = int(u.schedule.needs_heading)
        row[_filter.S_INIT] = int(u.init is not None)
        row[_filter.S_INTERVAL] = int(u.schedule.consumes_interval)
        row[_filter.S_WINDOW] = int(u.schedule.consumes_window)
        row[_filter.S_MAX_ROWS] = u.max_rows
        row[_filter.S_STREAK] = rc.config.reject_streak if u.recovery else 0
        n_log += tab.shape[0] if by_table else n_steps // d.every + 1
    mmax = max(u.max_rows for u in units)
    thr = np.zeros((nu, mmax + 1))
    hub = np.zeros((nu, mmax + 1))
    rec = np.zeros((nu, rc.layout.n))
    ha = float(rc.config.huber_alpha)
    for i, u in enumerate(units):
        alpha = rc.config.gating_alpha if u.gating_alpha is None else u.gating_alpha
        thr[i] = gate_thresholds(alpha, mmax)
        # the Huber point: inside the gate, or the gate itself (off)
        hub[i] = (np.minimum(gate_thresholds(ha, mmax), thr[i]) if u.robust and ha > 0.0
                  else thr[i])
        rec[i] = _p.recovery_mask(u, rc.layout)
    order = np.array(sorted(range(nu), key=lambda i: (units[i].order, i)), dtype=np.int64)
    return _Plan(tuple((u.name, u.dof) for u in units),
                 tuple(u.predict for u in units) + (_filter.noop_predict,) * pad,
                 tuple(u.init or _filter.noop_init for u in units) + (_filter.noop_init,) * pad,
                 tuple(tables) + (empty,) * pad, tuple(params) + (np.zeros(1),) * pad,
                 sched, order, thr, hub, rec, tuple(u.monitor for u in units), n_log)
