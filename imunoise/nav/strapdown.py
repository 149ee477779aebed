"""Strapdown INS mechanization in the local-level NED frame (pure inertial navigation).

Conventions (as :mod:`imunoise.nav.error_model`): navigation frame n = North-East-Down at the
current position; body frame b = x forward, y right, z down (FRD); ``C_nb`` maps body vectors to
NED and ``q_nb`` is its scalar-first Hamilton quaternion; ``rpy`` = (roll, pitch, yaw) with
``C_nb = Rz(yaw) Ry(pitch) Rx(roll)`` (conventions of :mod:`imunoise`, in NED/FRD: yaw
clockwise from North); velocity w.r.t. the Earth in NED; position geodetic
``[lat rad, lon rad, h m]`` (WGS84).
Increment row k is the integral over (t_{k−1}, t_k] of ω_ib_b (``dtheta_b``, rad) and of the
specific force f_b (``dv_b``, m/s), body FRD. The simulator (:mod:`imunoise.simulate`) works in
ENU / body FLU: :func:`frd_from_flu` converts (and
:func:`imunoise.simulate.to_nav.initial_from_truth` for a simulated truth).

Algorithm of one step (:func:`imunoise.nav.mechanization.mech_step`; Savage 1998, "Strapdown
inertial
navigation integration algorithm design", JGCD 21(1) 19-28 and 21(2) 208-221; Groves 2013 §5.4
-5.5 for the equations of motion), from the increments α, υ of the interval
and α_p, υ_p of the previous one:

* attitude: body rotation vector ``φ = α + (1/12) α_p × α`` (two-sample coning, exact for a
  linearly varying rate), n-frame rotation ``ζ = ω_in dt`` with ``ω_in = ω_ie + ω_en`` at the
  mid-interval state; ``C_nb(k) = exp(−[ζ×]) C_nb(k−1) exp([φ×])`` (unit quaternions,
  renormalized);
* velocity: ``Δv_b = υ + ((1 − cos α)/α²) α×υ + ((1 − sin α/α)/α²) α×(α×υ) + (1/12)(α_p×υ +
  υ_p×α)`` (rotation compensation, exact for constant rates, plus two-sample sculling);
  with ``u = C_nb(k−1) Δv_b``, ``v(k) = v(k−1) + u − ½ ζ×u + (g − (2ω_ie + ω_en) × v) dt``
  (normal gravity ``g = (0, 0, g(L, h))``, Coriolis/transport term at the mid-interval state;
  a predictor pass with the start values gives the mid-interval position and velocity), plus
  the second-order n-frame terms ``(1/6) ζ×(ζ×u) − (1/12) ζ×(C_nb α × u)`` that match the
  body side's exact second order (a body at rest in n then gets exactly ``u = −g dt``);
* position: trapezoidal velocity, ``h −= ½(v_D0 + v_D1) dt``, ``L += ½(v_N0/(R_M+h)_0 +
  v_N1/(R_M+h)_1) dt``, ``λ += ½(v_E0/((R_N+h) cos L)_0 + v_E1/((R_N+h) cos L)_1) dt``.

``earth_rotation=False`` sets ω_ie = 0 everywhere (no Earth rate on the n frame, no Coriolis);
gravity stays normal gravity, as in the simulator's option of the same name.

Accuracy (``tests/test_nav_strapdown.py``). The two-sample coning term leaves a per-step
rotation-vector error ``(dt⁴/24) ω × ω̈`` (exact for linear rates; the leading term for
quadratic ones), so the attitude error is third order in dt globally. On the test's 10-minute
simulated drive (turns up to 0.5 rad of steer, braking, reverse, suspension, Earth rotation) that
term, accumulated along the truth, predicts the attitude error to 4 % and, through the tilt
acting on the specific force, the velocity and position errors to ≈ 10 %. Largest errors over
the drive at 100 / 200 / 400 Hz: position 100 / 16.5 / 2.3 mm, velocity 3.6e-4 / 6.2e-5 /
8.8e-6 m/s, attitude 5.5e-7 / 7.1e-8 / 9.1e-9 rad (with ``breaks``); Earth rotation on or off
changes them by ≈ 1 %. The simulator's reference changes (``Truth.breaks``) make the rates'
derivatives jump; two-sample terms taken across such a jump err by ``(1/12) ω × Δf dt²`` in
velocity and ``(1/24) ω × Δω̇ dt³`` in attitude. :func:`integrate` takes ``breaks`` and then
takes the two-sample terms of the first interval after a break from the next interval instead.
The two error sources add with arbitrary signs: on the test drive ignoring the breaks gives
7.7 mm at 200 Hz (they partly cancel), on ``tests/test_simulate_trajectory.py``'s drive 8.6 mm
instead of 3.5 mm. A level body at rest at 45° N stays within 1.2 µm (rounding amplified by the
unstable vertical channel) over 1 h. Speed: 0.2-0.4 µs per step (numba, development machine).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from imunoise.errors import InputError
from imunoise.geo import attitude
from imunoise.nav import mechanization as _mech
from imunoise.validate import shaped as _array

__all__ = ["Increments", "NavState", "Trajectory", "frd_from_flu", "from_rates",
           "integrate"]

Array = np.ndarray
_ORTHO_TOL = 1e-9  # orthonormality tolerance of a given C_nb




def _readonly(a: Array) -> Array:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.flags.writeable = False
    return a


def _rotation(name: str, C: Any) -> Array:
    R = _array(name, C, (3, 3))
    if np.max(np.abs(R.T @ R - np.eye(3))) > _ORTHO_TOL or np.linalg.det(R) <= 0.0:
        raise InputError(f"{name}: must be a rotation matrix (orthonormal to {_ORTHO_TOL:g}, "
                         "det +1)")
    return R


@dataclass(frozen=True)
class NavState:
    """Navigation state at one epoch (read-only arrays).

    Parameters
    ----------
    time : float
        Epoch, s.
    lla : array_like, (3,)
        Geodetic [lat rad, lon rad, h m] (WGS84), |lat| < π/2.
    v_ned : array_like, (3,)
        Velocity w.r.t. the Earth, NED, m/s.
    C_nb : array_like, (3, 3)
        Body FRD → NED rotation (orthonormal to 1e-9, det +1).
    """

    time: float
    lla: Array
    v_ned: Array
    C_nb: Array

    def __post_init__(self) -> None:
        t = _array("NavState.time", self.time, ())
        lla = _array("NavState.lla", self.lla, (3,))
        if not abs(lla[0]) < math.pi / 2:
            raise InputError(f"NavState.lla: latitude must lie in (-pi/2, pi/2) rad, got "
                             f"{lla[0]!r}")
        object.__setattr__(self, "time", float(t))
        object.__setattr__(self, "lla", _readonly(lla))
        object.__setattr__(self, "v_ned", _readonly(_array("NavState.v_ned", self.v_ned, (3,))))
        object.__setattr__(self, "C_nb", _readonly(_rotation("NavState.C_nb", self.C_nb)))

    @classmethod
    def from_rpy(cls, time: float, lla: ArrayLike, v_ned: ArrayLike,
                 rpy: ArrayLike) -> NavState:
        """State from roll, pitch, yaw (rad, (3,), ``C_nb = Rz Ry Rx``, NED/FRD)."""
        C = attitude.rpy_to_dcm(_array("rpy", rpy, (3,)))
        return cls(time, np.asarray(lla), np.asarray(v_ned), C)

    @property
    def q_nb(self) -> Array:
        """Scalar-first quaternion of C_nb (4,), scalar part ≥ 0."""
        return attitude.dcm_to_quat(self.C_nb)

    @property
    def rpy(self) -> Array:
        """(roll, pitch, yaw), rad, (3,): C_nb = Rz(yaw) Ry(pitch) Rx(roll); yaw from North."""
        return attitude.dcm_to_rpy(self.C_nb)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI: rad, m, m/s)."""
        return {"time": self.time, "lla": self.lla.tolist(), "v_ned": self.v_ned.tolist(),
                "C_nb": self.C_nb.tolist(), "rpy": self.rpy.tolist()}


@dataclass(frozen=True)
class Trajectory:
    """INS solution at the N input epochs (read-only arrays; row 0 = the initial state).

    Attributes
    ----------
    time : (N,) s
    lla : (N, 3)
        Geodetic [lat rad, lon rad, h m].
    v_ned : (N, 3) m/s
        Velocity w.r.t. the Earth, NED.
    q_nb : (N, 4)
        Scalar-first quaternion of C_nb (body FRD → NED), scalar part ≥ 0.
    rpy : (N, 3) rad
        Roll, pitch, yaw (C_nb = Rz Ry Rx; yaw clockwise from North, in (−π, π]).
    """

    time: Array
    lla: Array
    v_ned: Array
    q_nb: Array
    rpy: Array

    def __post_init__(self) -> None:
        for name in ("time", "lla", "v_ned", "q_nb", "rpy"):
            object.__setattr__(self, name, _readonly(getattr(self, name)))

    @property
    def n(self) -> int:
        """Number of epochs N."""
        return int(self.time.shape[0])

    @property
    def C_nb(self) -> Array:
        """Body FRD → NED rotations (N, 3, 3)."""
        return attitude.quat_to_dcm(self.q_nb)

    def state(self, k: int) -> NavState:
        """The :class:`NavState` at epoch k."""
        return NavState(float(self.time[k]), self.lla[k], self.v_ned[k],
                        attitude.quat_to_dcm(self.q_nb[k]))

    def to_dict(self) -> dict[str, Any]:
        """Metadata (no arrays): epochs, time span, first and last state."""
        return {"n_epochs": self.n, "t0": float(self.time[0]), "t1": float(self.time[-1]),
                "first": self.state(0).to_dict(), "last": self.state(self.n - 1).to_dict()}


@dataclass(frozen=True)
class Increments:
    """IMU increments per interval (read-only), body axes: ``dtheta_b`` (N, 3) rad, ``dv_b``
    (N, 3) m/s."""

    dtheta_b: Array
    dv_b: Array

    def __post_init__(self) -> None:
        object.__setattr__(self, "dtheta_b", _readonly(self.dtheta_b))
        object.__setattr__(self, "dv_b", _readonly(self.dv_b))


def from_rates(gyro_b: ArrayLike, accel_b: ArrayLike, dt: ArrayLike) -> Increments:
    """Increments from rate samples: ``dtheta_b = gyro_b · dt``, ``dv_b = accel_b · dt``.

    Parameters
    ----------
    gyro_b : array_like, (N, 3)
        Angular rate ω_ib_b, rad/s.
    accel_b : array_like, (N, 3)
        Specific force f_b, m/s².
    dt : float or array_like (N,)
        Length of each sample's interval, s (> 0).

    Notes
    -----
    When the samples are interval means (the output of an IMU that integrates internally, and
    of :mod:`imunoise.simulate`: sample k = mean over (t_k − τ, t_k], NIST SP1065 §1 rate data) the
    increment is exactly mean × dt. For instantaneous (point) samples it is the rectangle rule,
    with an error of the order of the rate change over one interval.
    """
    g = _array("gyro_b", gyro_b, (-1, 3))
    a = _array("accel_b", accel_b, (-1, 3))
    if a.shape != g.shape:
        raise InputError(f"accel_b: shape {a.shape} differs from gyro_b {g.shape}")
    d = np.broadcast_to(_array("dt", dt, ()) if np.ndim(dt) == 0 else
                        _array("dt", dt, (g.shape[0],)), (g.shape[0],))
    if np.any(d <= 0.0):
        raise InputError("dt: must be > 0")
    return Increments(g * d[:, None], a * d[:, None])


def frd_from_flu(x_flu: ArrayLike) -> Array:
    """Body FLU (x forward, y left, z up) vectors, (N, 3) or (3,), → FRD: (x, −y, −z).

    ``x_frd = C_FRD_FLU x_flu`` (:data:`imunoise.geo.attitude.C_FRD_FLU`), e.g. for the
    simulator's ``delta_theta_b``, ``delta_v_b``, ``omega_ib_b``, ``f_b``.
    """
    x = _array("x_flu", x_flu, (-1, 3)) if np.ndim(x_flu) == 2 else _array("x_flu", x_flu, (3,))
    return np.asarray(x @ attitude.C_FRD_FLU.T)



def integrate(time: ArrayLike, dtheta_b: ArrayLike, dv_b: ArrayLike, initial: NavState, *,
              earth_rotation: bool = True, breaks: ArrayLike | None = None) -> Trajectory:
    """Pure inertial navigation from body FRD increments (NED mechanization, module doc).

    Parameters
    ----------
    time : array_like, (N,)
        Epochs t_k, s, strictly increasing; ``initial`` is the state at time[0].
    dtheta_b : array_like, (N, 3)
        Gyro increments ∫ω_ib_b dt over (t_{k−1}, t_k], rad, body FRD. Row 0 (the interval
        ending at time[0], as in ``Truth``) is not integrated: it only serves as the previous
        interval of row 1 in the two-sample terms; zeros there switch them off for row 1.
    dv_b : array_like, (N, 3)
        Accelerometer increments ∫f_b dt over (t_{k−1}, t_k], m/s, body FRD; row 0 as above.
    initial : NavState
        State at time[0] (its ``time`` must equal time[0] to 1e-9 s).
    earth_rotation : bool
        False: ω_ie = 0 everywhere (gravity kept). Default True.
    breaks : array_like of int, optional
        Epoch indices b after which the rates may change abruptly (``Truth.breaks``): the
        first interval after b (row b + 1) takes its two-sample coning/sculling terms from the
        next interval (previous increments ``2 row[b+1] − row[b+2]``) instead of across the
        jump. Default none: the previous interval is always used, as a real-time filter must.

    Returns
    -------
    Trajectory
        The solution at the N epochs.
    """
    t = _array("time", time, (-1,))
    dth = _array("dtheta_b", dtheta_b, (-1, 3))
    dv = _array("dv_b", dv_b, (-1, 3))
    n = t.shape[0]
    if dth.shape[0] != n or dv.shape[0] != n:
        raise InputError(f"dtheta_b, dv_b: need {n} rows (one per epoch of time), got "
                         f"{dth.shape[0]} and {dv.shape[0]}")
    dts = np.diff(t, prepend=t[0])
    if n > 1 and not np.all(dts[1:] > 0.0):
        raise InputError("time: must be strictly increasing")
    if not isinstance(initial, NavState):
        raise InputError(f"initial: expected a NavState, got {type(initial).__name__}")
    if abs(initial.time - t[0]) > 1e-9 * max(1.0, abs(t[0])):
        raise InputError(f"initial: its time {initial.time!r} s differs from time[0] = "
                         f"{t[0]!r} s")
    if not isinstance(earth_rotation, bool | np.bool_):
        raise InputError(f"earth_rotation: expected True or False, got {earth_rotation!r}")
    pth, pdv = np.zeros_like(dth), np.zeros_like(dv)
    pth[1:], pdv[1:] = dth[:-1], dv[:-1]
    if breaks is not None:
        b = np.asarray(breaks)
        if b.ndim > 1 or (b.size and b.dtype.kind not in "iu"):
            raise InputError("breaks: expected a 1-D array of integer epoch indices")
        b = b.astype(np.int64).ravel()
        if b.size and (b.min() < 0 or b.max() >= n):
            raise InputError(f"breaks: indices must lie in [0, {n - 1}]")
        b = b[b + 2 < n]
        pth[b + 1], pdv[b + 1] = 2.0 * dth[b + 1] - dth[b + 2], 2.0 * dv[b + 1] - dv[b + 2]
    out = _mech.run(initial.lla.copy(), initial.v_ned.copy(), initial.q_nb, dth, dv, pth, pdv,
                    dts, bool(earth_rotation))
    q = out[:, 6:10]
    return Trajectory(time=t, lla=out[:, 0:3], v_ned=out[:, 3:6], q_nb=q,
                      rpy=attitude.quat_to_rpy(q))
