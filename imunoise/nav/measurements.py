"""Measurement models of the navigation filter and its error-state layout (Python side).

The filter (:mod:`imunoise.nav.filter.ekf`) runs its measurement models compiled (:mod:`._meas`);
this module exposes the same kernels on ordinary arrays, for tests and for anyone who wants to
evaluate a prediction or a Jacobian, plus the state layout shared by both.

Frames and error conventions (those of :mod:`imunoise.nav.error_model`): navigation frame NED,
body FRD; errors are estimated − true (δr in NED metres, δv, the φ-angle δψ with
``Ĉ_nb = (I + [δψ×]) C_nb``); accel/gyro error states are residual errors of the corrected
measurements (``ω̂_ib = ω_ib + δb_g + diag(ω_ib)δs_g + Σδgm``); the wheel tyre-radius scale
state is ``δε = ε̂ − ε`` (a wheel of radius (1 + ε)R₀ read with R₀ reports ``v/(1 + ε)``, as
in :mod:`imunoise.simulate.sensors`); the optional GNSS position-error states (``eg_n``,
``eg_e``, ``eg_d``, last) are ``δe_g = ê_g − e_g``, e_g the time-correlated part of the
receiver's position error (fix − true antenna, NED m). Every model returns the predicted
measurement ``ẑ`` and ``H = ∂ẑ/∂δx``.

Models (eq. numbers of the notes, seed digest §6/§8)
-----------------------------------------------------
* :func:`gnss_position`: antenna at ``r + C_nb l_b`` (plus ê_g with the GNSS error states);
  ẑ geodetic, H per metre NED.
* :func:`gnss_velocity`: ``v_n + C_nb(ω_eb_b × l_b)``, ``ω_eb = ω_ib − C_bn ω_ie``.
* :func:`wheel_speed`: eq. 43, ``v_W = u_Wᵀ(C_bn v_n + ω_eb_b × r_PW)/(1 + ε_W)``, u_W from the
  Ackermann angles (:func:`ackermann_angles`, eq. 35) for a front wheel, ``[1, 0, 0]`` rear.
* :func:`nhc`: lateral and vertical body velocity of a vehicle point (the same expression with
  u = body y, z).
* :func:`zupt` (``v_n = 0``) and :func:`zaru` (``ω_eb_b = 0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from imunoise.constants import OMEGA_EARTH
from imunoise.errors import InputError
from imunoise.nav.error_model import _structure
from imunoise.nav.filter import kernels as _meas
from imunoise.noise.models import NoiseModel

__all__ = ["WHEEL_NAMES", "WHEEL_SCALE_MODES", "NavState", "StateLayout", "ackermann_angles",
           "gnss_position", "gnss_velocity", "inject", "nhc", "state_layout", "wheel_direction",
           "wheel_speed", "zaru", "zupt"]

#: Wheel order of every (4, ...) array: front-left, front-right, back-left, back-right.
WHEEL_NAMES: tuple[str, ...] = ("FL", "FR", "BL", "BR")
#: Tyre-radius scale states: none, one per wheel used, one common to all wheels.
WHEEL_SCALE_MODES: tuple[str, ...] = ("none", "per_wheel", "common")


def _ro(a: Any, dtype: Any = np.float64) -> np.ndarray:
    out = np.array(a, dtype=dtype)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class StateLayout:
    """Error-state layout of the filter: process_noise states, wheel scales, GNSS errors.

    Attributes
    ----------
    layout : str
        ``"ins15"`` or ``"ins21"`` (core of :mod:`imunoise.nav.error_model`).
    states : tuple of str
        Names of the n states (process_noise names, then ``eps_fl`` ... or ``eps_wheels``,
        then ``eg_n``, ``eg_e``, ``eg_d`` with GNSS error states).
    n, n_pn : int
        Total states; states from process_noise.
    aidx, aax, gidx, gax : ndarray of int
        States adding to the accel / gyro error and their axes (bias, GM).
    sa0, sg0 : int
        First accel / gyro scale-factor state (−1 for ins15).
    dec : ndarray, (n − 9,)
        −1/τ_c of every sensor state (0: not Gauss-Markov), 1/s.
    skind, sax : ndarray of int, (n − 9,)
        Kind (0 accel, 1 gyro, 2 wheel scale, 3 GNSS position error) and axis of every
        sensor state (GNSS errors: 0 N, 1 E, 2 D).
    qs : ndarray, (n − 9,)
        Driving PSD of every sensor state (unit²/s; 0 for random constants).
    qa, qg : ndarray, (3,)
        White-noise PSDs of the accel (m²/s³) and gyro (rad²/s) axes (two-sided, N²).
    p0 : ndarray, (n,)
        Initial variances of the sensor states (navigation entries 0: set by the filter).
    wst : ndarray of int, (4,)
        Scale state of each wheel FL, FR, BL, BR (−1: none).
    warnings : tuple of str
        Notes of process_noise (P0 left 0, approximations).
    g0 : int
        First GNSS position-error state (N, E, D follow; the last three states), −1: none.
    gnss_tau : float
        Their correlation time τ, s (0: none).
    """

    layout: str
    states: tuple[str, ...]
    n: int
    n_pn: int
    aidx: np.ndarray
    aax: np.ndarray
    gidx: np.ndarray
    gax: np.ndarray
    sa0: int
    sg0: int
    dec: np.ndarray
    skind: np.ndarray
    sax: np.ndarray
    qs: np.ndarray
    qa: np.ndarray
    qg: np.ndarray
    p0: np.ndarray
    wst: np.ndarray
    warnings: tuple[str, ...] = field(default=())
    g0: int = -1
    gnss_tau: float = 0.0

    def index(self, name: str) -> int:
        """Position of state ``name`` (InputError if unknown)."""
        try:
            return self.states.index(name)
        except ValueError:
            raise InputError(f"state: unknown name {name!r}") from None


def state_layout(model: NoiseModel, layout: str = "ins15", sample_rate: float | None = None,
                 *, ramp: str = "error", wheel_scale: str = "none",
                 wheels: tuple[str, ...] = (), wheel_scale_sigma: float = 0.01,
                 wheel_scale_rw: float = 0.0, gnss_error_tau: float = 0.0,
                 gnss_error_sigma: Any = (0.0, 0.0, 0.0)) -> StateLayout:
    """The filter's state layout for ``model`` (process_noise rules + wheel scale states).

    Parameters
    ----------
    model : NoiseModel
        IMU error model.
    layout : {"ins15", "ins21"}
        Core layout.
    sample_rate : float, optional
        IMU rate, Hz (quantization as white noise).
    ramp : {"error", "ignore"}
        Ramp terms (see :meth:`imunoise.noise.models.AxisNoise.filter_terms`).
    wheel_scale : {"none", "per_wheel", "common"}
        Tyre-radius scale states appended after the process_noise states.
    wheels : tuple of str
        Wheels used (names of :data:`WHEEL_NAMES`).
    wheel_scale_sigma : float
        1σ of the initial scale error (dimensionless).
    wheel_scale_rw : float
        Random-walk density of the scale states, 1/√s (0: random constants).
    gnss_error_tau : float
        > 0: append three first-order Gauss-Markov GNSS position-error states ``eg_n``,
        ``eg_e``, ``eg_d`` (m) with this correlation time τ, s: ``ė = −e/τ + w``
        (``dec = −1/τ``, driving PSD ``qs = 2σ²/τ``, ``p0 = σ²``). 0: none.
    gnss_error_sigma : (3,) m
        Their stationary 1σ (N, E, D), ≥ 0.
    """
    if not isinstance(model, NoiseModel):
        raise InputError(f"model: expected a NoiseModel, got {type(model).__name__}")
    if wheel_scale not in WHEEL_SCALE_MODES:
        raise InputError(f"wheel_scale: expected one of {WHEEL_SCALE_MODES}, got {wheel_scale!r}")
    st = _structure(model, layout, sample_rate, ramp)
    n_pn = len(st.states)
    ns_pn = n_pn - 9
    dec = np.zeros(ns_pn)
    dec[np.asarray(st.decay_idx, dtype=int) - 9] = st.decay
    skind = np.zeros(ns_pn, dtype=np.int64)
    sax = np.zeros(ns_pn, dtype=np.int64)
    for idx, ax, kind in ((st.accel_idx, st.accel_ax, 0), (st.gyro_idx, st.gyro_ax, 1)):
        skind[np.asarray(idx) - 9] = kind
        sax[np.asarray(idx) - 9] = ax
    sa0 = sg0 = -1
    if st.n_core == 21:
        sa0, sg0 = 15, 18
        skind[6:9], sax[6:9] = 0, (0, 1, 2)
        skind[9:12], sax[9:12] = 1, (0, 1, 2)
    qs = list(np.asarray(st.qc)[6:])
    p0 = list(st.p0)
    states = list(st.states)
    wst = np.full(4, -1, dtype=np.int64)
    extra = []
    used = [w for w in WHEEL_NAMES if w in wheels]
    if wheel_scale == "per_wheel":
        extra = [f"eps_{w.lower()}" for w in used]
        for i, w in enumerate(used):
            wst[WHEEL_NAMES.index(w)] = n_pn + i
    elif wheel_scale == "common" and used:
        extra = ["eps_wheels"]
        for w in used:
            wst[WHEEL_NAMES.index(w)] = n_pn
    for name in extra:
        states.append(name)
        qs.append(wheel_scale_rw**2)
        p0.append(wheel_scale_sigma**2)
    ne = len(extra)
    dec = np.concatenate([dec, np.zeros(ne)])
    skind = np.concatenate([skind, np.full(ne, 2, dtype=np.int64)])
    sax = np.concatenate([sax, np.zeros(ne, dtype=np.int64)])
    ok = isinstance(gnss_error_tau, int | float | np.integer | np.floating) and not isinstance(
        gnss_error_tau, bool)
    tau_g = float(gnss_error_tau) if ok else math.nan
    if not (math.isfinite(tau_g) and tau_g >= 0.0):
        raise InputError(f"gnss_error_tau: must be a finite number >= 0 s, got "
                         f"{gnss_error_tau!r}")
    g0 = -1
    if tau_g > 0.0:
        sig = _vec3("gnss_error_sigma", gnss_error_sigma)
        if np.any(sig < 0.0):
            raise InputError(f"gnss_error_sigma: 1-sigma values must be >= 0 m, got {sig}")
        g0 = len(states)
        states += ["eg_n", "eg_e", "eg_d"]
        qs += list(2.0 * sig**2 / tau_g)
        p0 += list(sig**2)
        dec = np.concatenate([dec, np.full(3, -1.0 / tau_g)])
        skind = np.concatenate([skind, np.full(3, 3, dtype=np.int64)])
        sax = np.concatenate([sax, np.arange(3, dtype=np.int64)])
    qc = np.asarray(st.qc)
    return StateLayout(layout, tuple(states), len(states), n_pn,
                       _ro(st.accel_idx, np.int64), _ro(st.accel_ax, np.int64),
                       _ro(st.gyro_idx, np.int64), _ro(st.gyro_ax, np.int64), sa0, sg0,
                       _ro(dec), _ro(skind, np.int64), _ro(sax, np.int64), _ro(qs),
                       _ro(qc[0:3]), _ro(qc[3:6]), _ro(p0), _ro(wst, np.int64), st.warnings,
                       g0, tau_g if g0 >= 0 else 0.0)


@dataclass(frozen=True)
class NavState:
    """A nominal (estimated) navigation state in the filter's frames (SI).

    Attributes
    ----------
    lla : (3,)
        [lat rad, lon rad, h m] of the IMU point.
    v_ned : (3,)
        Velocity w.r.t. the Earth, NED, m/s.
    q_nb : (4,)
        Scalar-first unit quaternion of C_nb (body FRD → NED).
    sens : (n − 9,)
        Estimates of the sensor-error states (biases, scale factors, GM values, wheel scales).
    omega_ib_b : (3,)
        Corrected gyro rate ω̂_ib, body FRD, rad/s (enters the lever-arm terms).
    """

    lla: Any
    v_ned: Any
    q_nb: Any
    sens: Any
    omega_ib_b: Any = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name, size in (("lla", 3), ("v_ned", 3), ("q_nb", 4), ("omega_ib_b", 3)):
            a = np.array(getattr(self, name), dtype=np.float64)
            if a.shape != (size,) or not np.all(np.isfinite(a)):
                raise InputError(f"NavState.{name}: expected {size} finite numbers, got "
                                 f"{getattr(self, name)!r}")
            a.flags.writeable = False
            object.__setattr__(self, name, a)
        s = np.array(self.sens, dtype=np.float64)
        if s.ndim != 1 or not np.all(np.isfinite(s)):
            raise InputError("NavState.sens: expected a 1-D array of finite numbers")
        s.flags.writeable = False
        object.__setattr__(self, "sens", s)
        nq = float(np.linalg.norm(self.q_nb))
        if abs(nq - 1.0) > 1e-9:
            raise InputError(f"NavState.q_nb: must be a unit quaternion, |q| = {nq!r}")

    @property
    def C_nb(self) -> np.ndarray:
        """Body → NED rotation, (3, 3)."""
        C = np.empty((3, 3))
        _meas.quat_to_dcm(np.array(self.q_nb), C)
        return C


def _check(state: NavState, lay: StateLayout) -> None:
    if not isinstance(state, NavState):
        raise InputError(f"state: expected a NavState, got {type(state).__name__}")
    if not isinstance(lay, StateLayout):
        raise InputError(f"layout: expected a StateLayout, got {type(lay).__name__}")
    if state.sens.shape != (lay.n - 9,):
        raise InputError(f"state.sens: expected {lay.n - 9} values for this layout, got "
                         f"{state.sens.shape[0]}")


def _vec3(name: str, x: Any) -> np.ndarray:
    a = np.array(x, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InputError(f"{name}: expected 3 finite numbers, got {x!r}")
    return a


def _omega(earth_rotation: bool) -> float:
    return OMEGA_EARTH if earth_rotation else 0.0


def gnss_position(state: NavState, layout: StateLayout,
                  lever_arm_b: Any) -> tuple[np.ndarray, np.ndarray]:
    """Predicted antenna fix [lat, lon, h] (rad, rad, m) and H (3, n) per metre of NED error.

    ``lever_arm_b``: antenna relative to the IMU, body FRD, m. With GNSS error states
    (``layout.g0 >= 0``) the prediction is the antenna moved by their estimate ê_g (NED m,
    ``state.sens``) and H has +I in their columns.
    """
    _check(state, layout)
    z, H = np.zeros(3), np.zeros((3, layout.n))
    _meas.gnss_pos(np.array(state.lla), state.C_nb, _vec3("lever_arm_b", lever_arm_b),
                   np.array(state.sens), layout.g0, z, H)
    return z, H


def gnss_velocity(state: NavState, layout: StateLayout, lever_arm_b: Any,
                  earth_rotation: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Predicted antenna velocity w.r.t. the Earth (NED, m/s) and H (3, n)."""
    _check(state, layout)
    z, H, D = np.zeros(3), np.zeros((3, layout.n)), np.zeros((3, layout.n))
    _meas.gnss_vel(np.array(state.lla), np.array(state.v_ned), state.C_nb,
                   np.array(state.omega_ib_b), _vec3("lever_arm_b", lever_arm_b),
                   _omega(earth_rotation), layout.gidx, layout.gax, layout.sg0, z, H, D)
    return z, H


def _point(state: NavState, layout: StateLayout, r: np.ndarray, u: np.ndarray, eps_idx: int,
           earth_rotation: bool, H: np.ndarray, row: int) -> float:
    C = state.C_nb
    w_ie, dW = np.zeros(3), np.zeros(3)
    W = _omega(earth_rotation)
    _meas.earth_terms(float(state.lla[0]), float(state.lla[2]), W, w_ie, dW)
    w_ib = np.array(state.omega_ib_b)
    w_eb = w_ib - C.T @ w_ie
    cv = C.T @ np.array(state.v_ned)
    eps = float(state.sens[eps_idx - 9]) if eps_idx >= 0 else 0.0
    D = np.zeros((3, layout.n))
    return float(_meas.wheel_row(np.array(state.lla), np.array(state.v_ned), C, w_ib, w_eb, cv,
                                 r, u, W, layout.gidx, layout.gax, layout.sg0, eps_idx, eps, H,
                                 row, D))


def wheel_speed(state: NavState, layout: StateLayout, lever_arm_b: Any, u_b: Any,
                wheel: str | None = None,
                earth_rotation: bool = True) -> tuple[float, np.ndarray]:
    """Predicted speed of one wheel (eq. 43, m/s) and its H row (n,), at one instant.

    Parameters
    ----------
    lever_arm_b : (3,)
        Wheel centre relative to the IMU, body FRD, m.
    u_b : (3,)
        Rolling direction of the wheel, body FRD (unit; :func:`wheel_direction`).
    wheel : str, optional
        Wheel name (FL, FR, BL, BR) whose scale state applies (None: no scale state).
    """
    _check(state, layout)
    idx = -1
    if wheel is not None:
        if wheel not in WHEEL_NAMES:
            raise InputError(f"wheel: expected one of {WHEEL_NAMES}, got {wheel!r}")
        idx = int(layout.wst[WHEEL_NAMES.index(wheel)])
    H = np.zeros((1, layout.n))
    z = _point(state, layout, _vec3("lever_arm_b", lever_arm_b), _vec3("u_b", u_b), idx,
               earth_rotation, H, 0)
    return z, H[0]


def nhc(state: NavState, layout: StateLayout, lever_arm_b: Any,
        earth_rotation: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Lateral and vertical body velocity (FRD y, z; m/s) of a vehicle point and H (2, n)."""
    _check(state, layout)
    r = _vec3("lever_arm_b", lever_arm_b)
    H = np.zeros((2, layout.n))
    z = np.array([_point(state, layout, r, np.array([0.0, 1.0, 0.0]), -1, earth_rotation, H, 0),
                  _point(state, layout, r, np.array([0.0, 0.0, 1.0]), -1, earth_rotation, H, 1)])
    return z, H


def zupt(state: NavState, layout: StateLayout) -> tuple[np.ndarray, np.ndarray]:
    """Zero-velocity prediction ẑ = v_n (m/s) and H (3, n)."""
    _check(state, layout)
    z, H = np.zeros(3), np.zeros((3, layout.n))
    _meas.zupt(np.array(state.v_ned), z, H)
    return z, H


def zaru(state: NavState, layout: StateLayout,
         earth_rotation: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Zero angular rate w.r.t. the Earth: ẑ = ω̂_eb_b (rad/s) and H (3, n)."""
    _check(state, layout)
    z, H, D = np.zeros(3), np.zeros((3, layout.n)), np.zeros((3, layout.n))
    _meas.zaru(np.array(state.lla), state.C_nb, np.array(state.omega_ib_b),
               _omega(earth_rotation), layout.gidx, layout.gax, layout.sg0, z, H, D)
    return z, H


def inject(state: NavState, layout: StateLayout, dx: Any) -> NavState:
    """The nominal moved by the estimated error ``dx`` (n,) (closed-loop reset, see _meas)."""
    _check(state, layout)
    d = np.array(dx, dtype=np.float64)
    if d.shape != (layout.n,) or not np.all(np.isfinite(d)):
        raise InputError(f"dx: expected {layout.n} finite numbers, got shape {d.shape}")
    pos, v, q, s = (np.array(state.lla), np.array(state.v_ned), np.array(state.q_nb),
                    np.array(state.sens))
    _meas.inject(pos, v, q, s, d, layout.skind, layout.sax, layout.sa0, layout.sg0)
    return NavState(pos, v, q, s, state.omega_ib_b)


def ackermann_angles(theta_s: Any, wheelbase: float, track: float) -> tuple[Any, Any]:
    """Front-wheel angles (θ_L, θ_R), rad, of the centre angle θ_S (exact eq. 35, atan2 form).

    ``theta_s`` rad (positive left, any shape); ``wheelbase`` d_FB and ``track`` d_LR in m.
    """
    th = np.asarray(theta_s, dtype=np.float64)
    for name, val in (("wheelbase", wheelbase), ("track", track)):
        if not (isinstance(val, int | float) and math.isfinite(val) and val > 0):
            raise InputError(f"{name}: must be a finite number > 0 m, got {val!r}")
    k = track / (2.0 * wheelbase)
    s, c = np.sin(th), np.cos(th)
    return np.arctan2(s, c - k * s), np.arctan2(s, c + k * s)


def wheel_direction(wheel: str, theta_s: float, wheelbase: float,
                    track: float) -> np.ndarray:
    """Rolling direction u_W (3,) of ``wheel`` in body FRD for the centre angle θ_S (rad).

    Front wheels ``[cos θ, −sin θ, 0]`` (θ_L, θ_R of :func:`ackermann_angles`; the notes' FLU
    ``[cos θ, sin θ, 0]``, eq. 36), rear wheels ``[1, 0, 0]`` (eq. 44).
    """
    if wheel not in WHEEL_NAMES:
        raise InputError(f"wheel: expected one of {WHEEL_NAMES}, got {wheel!r}")
    if wheel in ("BL", "BR"):
        return np.array([1.0, 0.0, 0.0])
    th_l, th_r = ackermann_angles(theta_s, wheelbase, track)
    th = float(th_l if wheel == "FL" else th_r)
    return np.array([math.cos(th), -math.sin(th), 0.0])
