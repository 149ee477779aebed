"""Attitude: rotation matrices, roll-pitch-yaw, quaternions, rotation vectors, frames, leveling.

Conventions (Groves 2013 §2.2; stated for the package in :mod:`imunoise`). Rotations are active and
right-handed: ``rot_z(a)`` turns a vector
by +a about z. A direction cosine matrix ``C`` (called ``C_nb`` in the navigation code) maps body
vectors to the reference frame, ``v_n = C v_b``. Roll-pitch-yaw ``rpy = [roll, pitch, yaw]`` (rad)
means ``C = Rz(yaw) Ry(pitch) Rx(roll)`` (eqs. 2-4): rotations about the fixed reference axes x, y,
z in that order (equivalently z, y, x about the moving body axes). Quaternions are scalar-first
``[w, x, y, z]``, Hamilton product, and ``C(q)`` maps body vectors to the reference frame
(``v_n = q ⊗ v_b ⊗ q*``), so ``C(p ⊗ q) = C(p) C(q)``. Rotation vectors ``phi`` (rad) are axis ×
angle: ``C = exp([phi×])`` (eq. 19).

The numbers of an rpy triple depend on the frames (never say only "roll, pitch, yaw"). In the
notes' frames, ENU reference and FLU body (x forward, y left, z up), yaw is counter-clockwise from
East, positive pitch is nose *down* and positive roll is right side down. In NED/FRD (x forward,
y right, z down; Groves) yaw is clockwise from North, positive pitch nose *up*, positive roll
right side down. Hence ``roll_ned = roll_enu``, ``pitch_ned = −pitch_enu``,
``yaw_ned = π/2 − yaw_enu`` (:func:`rpy_enu_flu_to_ned_frd`). A vehicle facing North with its
nose 10° up reports ENU/FLU ``[0, −10°, 90°]`` and NED/FRD ``[0, 10°, 0]``.

All functions broadcast over leading dimensions (vectors (..., 3), quaternions (..., 4),
matrices (..., 3, 3)), return float64 ndarrays and raise :class:`~imunoise.errors.InputError`
naming the parameter for non-finite input, bad shapes, a zero quaternion, a quaternion whose norm
is off 1 by more than 1e-6 or a matrix off orthonormal by more than 1e-6 (max |CᵀC − I|) or with
det < 0 (normalise with :func:`quat_normalize` / re-orthonormalise first).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from imunoise import constants as _c
from imunoise.errors import InputError
from imunoise.serialize import JsonMixin
from imunoise.validate import nonneg as _nonneg
from imunoise.validate import real as _real
from imunoise.validate import rotation_matrix as _dcm
from imunoise.validate import unit_quat as _unit_quat
from imunoise.validate import vec as _vec

__all__ = [
    "C_FRD_FLU", "C_NED_ENU", "GyrocompassResult", "dcm_to_quat", "dcm_to_rotvec", "dcm_to_rpy",
    "enu_flu_to_ned_frd", "euler_rate_matrix_b_inv", "euler_rate_matrix_n",
    "euler_rate_matrix_n_inv", "gyrocompass", "level", "level_frd", "ned_frd_to_enu_flu",
    "quat_conjugate", "quat_multiply", "quat_normalize", "quat_to_dcm", "quat_to_rotvec",
    "quat_to_rpy", "rot_x", "rot_y", "rot_z", "rotvec_to_dcm", "rotvec_to_quat",
    "rpy_enu_flu_to_ned_frd", "rpy_ned_frd_to_enu_flu", "rpy_to_dcm", "rpy_to_quat", "skew",
    "vee",
]

Array = NDArray[np.float64]

#: Maps ENU vectors to NED: ``v_ned = C_NED_ENU v_enu`` (its own inverse).
C_NED_ENU: Array = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: Maps FLU body vectors (x forward, y left, z up) to FRD (x forward, y right, z down).
C_FRD_FLU: Array = np.diag([1.0, -1.0, -1.0])
C_NED_ENU.flags.writeable = False
C_FRD_FLU.flags.writeable = False

_SERIES = 1e-4  # |angle| below which the small-angle series are used (truncation < 1e-19)
_LOCK = 1e-15  # |cos pitch| at or below which dcm_to_rpy declares gimbal lock (rounding level)
_SINGULAR = 1e-12  # |cos pitch| below which the Euler-rate inverses refuse


def _mat(rows: tuple[tuple[ArrayLike, ...], ...]) -> Array:
    return np.stack([np.stack(np.broadcast_arrays(*r), axis=-1) for r in rows], axis=-2)


# --------------------------------------------------------------------------- elementary


def _rot(a: ArrayLike, axis: int) -> Array:
    t = _real("a", a)
    c, s, o, z = np.cos(t), np.sin(t), np.ones_like(t), np.zeros_like(t)
    rows = (((o, z, z), (z, c, -s), (z, s, c)), ((c, z, s), (z, o, z), (-s, z, c)),
            ((c, -s, z), (s, c, z), (z, z, o)))
    return _mat(rows[axis])


def rot_x(a: ArrayLike) -> Array:
    """Active right-handed rotation by ``a`` (rad) about x: (..., 3, 3)."""
    return _rot(a, 0)


def rot_y(a: ArrayLike) -> Array:
    """Active right-handed rotation by ``a`` (rad) about y: (..., 3, 3)."""
    return _rot(a, 1)


def rot_z(a: ArrayLike) -> Array:
    """Active right-handed rotation by ``a`` (rad) about z: (..., 3, 3)."""
    return _rot(a, 2)


def skew(v: ArrayLike) -> Array:
    """Skew-symmetric matrix ``[v×]`` (..., 3, 3) of ``v`` (..., 3): ``[v×] u = v × u``."""
    x, y, z = np.moveaxis(_vec("v", v), -1, 0)
    o = np.zeros_like(x)
    return _mat(((o, -z, y), (z, o, -x), (-y, x, o)))


def vee(S: ArrayLike) -> Array:
    """Vector (..., 3) of the skew-symmetric part of ``S`` (..., 3, 3): inverse of :func:`skew`."""
    a = _real("S", S)
    if a.ndim < 2 or a.shape[-2:] != (3, 3):
        raise InputError(f"S: expected trailing axes (3, 3), got shape {a.shape}")
    return 0.5 * np.stack([a[..., 2, 1] - a[..., 1, 2], a[..., 0, 2] - a[..., 2, 0],
                           a[..., 1, 0] - a[..., 0, 1]], axis=-1)


# --------------------------------------------------------------------------- roll-pitch-yaw


def rpy_to_dcm(rpy: ArrayLike) -> Array:
    """``C = Rz(yaw) Ry(pitch) Rx(roll)`` (..., 3, 3) of ``rpy`` (..., 3) rad (eqs. 2-4)."""
    r = _vec("rpy", rpy)
    cx, cy, cz = np.moveaxis(np.cos(r), -1, 0)
    sx, sy, sz = np.moveaxis(np.sin(r), -1, 0)
    return _mat(((cy * cz, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx),
                 (cy * sz, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx),
                 (-sy, cy * sx, cy * cx)))


def _rpy(C: Array) -> Array:
    ch = np.hypot(C[..., 2, 1], C[..., 2, 2])  # |cos pitch|
    pitch = np.arctan2(-C[..., 2, 0], ch)
    roll = np.where(ch > _LOCK, np.arctan2(C[..., 2, 1], C[..., 2, 2]), 0.0)
    # yaw from M = C Rx(roll)ᵀ Ry(pitch)ᵀ = Rz(yaw): compensates the roll error near lock
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    m00 = (C[..., 0, 0] * cp + (C[..., 0, 1] * sr + C[..., 0, 2] * cr) * sp)
    m10 = (C[..., 1, 0] * cp + (C[..., 1, 1] * sr + C[..., 1, 2] * cr) * sp)
    return np.stack([roll, pitch, np.arctan2(m10, m00)], axis=-1)


def dcm_to_rpy(C: ArrayLike) -> Array:
    """``[roll, pitch, yaw]`` (..., 3) rad of ``C`` (..., 3, 3) = Rz(yaw) Ry(pitch) Rx(roll).

    Ranges: roll, yaw in (−π, π], pitch in [−π/2, π/2]. Gimbal lock (|cos pitch| ≤ 1e-15): only
    yaw − roll (pitch = +π/2) or yaw + roll (pitch = −π/2) is defined; the documented choice is
    roll = 0 with the whole rotation about the vertical given to yaw. Near the lock roll and yaw
    each lose accuracy like eps/|cos pitch|, but yaw is computed from the recovered roll and
    pitch, so ``rpy_to_dcm(dcm_to_rpy(C))`` reproduces C to rounding (≤ 16 eps) everywhere.
    """
    return _rpy(_dcm("C", C))


# --------------------------------------------------------------------------- quaternions


def quat_normalize(q: ArrayLike) -> Array:
    """``q / |q|`` (..., 4); a zero quaternion raises."""
    a = _vec("q", q, 4)
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    if np.any(n == 0.0):
        raise InputError("q: a zero quaternion has no direction to normalise")
    return np.asarray(a / n)


def quat_conjugate(q: ArrayLike) -> Array:
    """Conjugate ``[w, −x, −y, −z]`` (..., 4): the inverse rotation of a unit quaternion."""
    return np.asarray(_vec("q", q, 4) * np.array([1.0, -1.0, -1.0, -1.0]))


def quat_multiply(p: ArrayLike, q: ArrayLike) -> Array:
    """Hamilton product ``p ⊗ q`` (..., 4), scalar first; ``C(p ⊗ q) = C(p) C(q)``."""
    pw, px, py, pz = np.moveaxis(_vec("p", p, 4), -1, 0)
    qw, qx, qy, qz = np.moveaxis(_vec("q", q, 4), -1, 0)
    return np.stack(np.broadcast_arrays(pw * qw - px * qx - py * qy - pz * qz,
                                        pw * qx + px * qw + py * qz - pz * qy,
                                        pw * qy - px * qz + py * qw + pz * qx,
                                        pw * qz + px * qy - py * qx + pz * qw), axis=-1)


def _q2c(q: Array) -> Array:
    w, x, y, z = np.moveaxis(q, -1, 0)
    return _mat(((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
                 (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
                 (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))))


def quat_to_dcm(q: ArrayLike) -> Array:
    """DCM (..., 3, 3) of the unit quaternion ``q`` (..., 4): maps body vectors to reference."""
    return _q2c(_unit_quat("q", q))


def _c2q(C: Array) -> Array:
    # Shepperd (1978): build from the largest of 4w², 4x², 4y², 4z² (no cancellation)
    c00, c11, c22 = C[..., 0, 0], C[..., 1, 1], C[..., 2, 2]
    d = np.stack([c00 + c11 + c22, c00 - c11 - c22, c11 - c00 - c22, c22 - c00 - c11], -1)
    i = np.argmax(d, axis=-1)
    big = np.sqrt(np.maximum(1.0 + np.take_along_axis(d, i[..., None], -1)[..., 0], 0.0))
    a, b, e = (C[..., 2, 1] - C[..., 1, 2], C[..., 0, 2] - C[..., 2, 0],
               C[..., 1, 0] - C[..., 0, 1])  # 4wx, 4wy, 4wz
    f, g, h = (C[..., 0, 1] + C[..., 1, 0], C[..., 0, 2] + C[..., 2, 0],
               C[..., 1, 2] + C[..., 2, 1])  # 4xy, 4xz, 4yz
    cand = np.stack([np.stack([big * big, a, b, e], -1), np.stack([a, big * big, f, g], -1),
                     np.stack([b, f, big * big, h], -1), np.stack([e, g, h, big * big], -1)], -2)
    q = np.take_along_axis(cand, i[..., None, None], -2)[..., 0, :] / (2.0 * big[..., None])
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.asarray(np.where(q[..., :1] < 0.0, -q, q), np.float64)


def dcm_to_quat(C: ArrayLike) -> Array:
    """Unit quaternion (..., 4) of the DCM ``C`` (..., 3, 3) by Shepperd's method; w ≥ 0."""
    return _c2q(_dcm("C", C))


def rpy_to_quat(rpy: ArrayLike) -> Array:
    """Unit quaternion (..., 4), w ≥ 0, of ``rpy`` (..., 3): qz(yaw) ⊗ qy(pitch) ⊗ qx(roll)."""
    h = 0.5 * _vec("rpy", rpy)
    cx, cy, cz = np.moveaxis(np.cos(h), -1, 0)
    sx, sy, sz = np.moveaxis(np.sin(h), -1, 0)
    q = np.stack([cz * cy * cx + sz * sy * sx, cz * cy * sx - sz * sy * cx,
                  cz * sy * cx + sz * cy * sx, sz * cy * cx - cz * sy * sx], axis=-1)
    return np.where(q[..., :1] < 0.0, -q, q)


def quat_to_rpy(q: ArrayLike) -> Array:
    """``[roll, pitch, yaw]`` (..., 3) rad of the unit quaternion ``q`` (see :func:`dcm_to_rpy`)."""
    return _rpy(_q2c(_unit_quat("q", q)))


# --------------------------------------------------------------------------- rotation vectors


def rotvec_to_quat(phi: ArrayLike) -> Array:
    """Unit quaternion (..., 4) ``[cos(θ/2), sin(θ/2) phi/θ]`` of the rotation vector ``phi``."""
    p = _vec("phi", phi)
    t = np.linalg.norm(p, axis=-1)
    ts = np.where(t < _SERIES, 1.0, t)
    k = np.where(t < _SERIES, 0.5 - t * t / 48.0, np.sin(0.5 * ts) / ts)  # sin(θ/2)/θ
    return np.concatenate([np.cos(0.5 * t)[..., None], k[..., None] * p], axis=-1)


def quat_to_rotvec(q: ArrayLike) -> Array:
    """Rotation vector (..., 3), rad, of the unit quaternion ``q``; angle in [0, π]."""
    a = _unit_quat("q", q)
    a = np.where(a[..., :1] < 0.0, -a, a)  # q and −q: the same rotation; take θ ≤ π
    s = np.linalg.norm(a[..., 1:], axis=-1)  # sin(θ/2)
    t = 2.0 * np.arctan2(s, a[..., 0])
    ss = np.where(s == 0.0, 1.0, s)
    k = np.where(t < _SERIES, 2.0 + t * t / 12.0, t / ss)  # θ / sin(θ/2)
    return np.asarray(k[..., None] * a[..., 1:])


def rotvec_to_dcm(phi: ArrayLike) -> Array:
    """Rodrigues' formula ``exp([phi×])`` (..., 3, 3) of the rotation vector ``phi`` (rad).

    ``I + (sin θ/θ)[phi×] + ((1 − cos θ)/θ²)[phi×]²``, θ = |phi|, which equals eq. 19
    (``I cos θ + (1 − cos θ) phi phiᵀ/θ² + [phi×] sin θ/θ``); below θ = 1e-4 the coefficients
    are their Taylor series (1 − θ²/6 + θ⁴/120 and 1/2 − θ²/24 + θ⁴/720).
    """
    p = _vec("phi", phi)
    t = np.linalg.norm(p, axis=-1)
    small, ts = t < _SERIES, np.where(t < _SERIES, 1.0, t)
    t2 = t * t
    a = np.where(small, 1.0 - t2 / 6.0 + t2 * t2 / 120.0, np.sin(ts) / ts)
    b = np.where(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0, 2.0 * (np.sin(0.5 * ts) / ts) ** 2)
    K = skew(p)
    return np.asarray(np.eye(3) + a[..., None, None] * K + b[..., None, None] * (K @ K))


def dcm_to_rotvec(C: ArrayLike) -> Array:
    """Rotation vector (..., 3), rad, angle in [0, π], of ``C`` (via Shepperd's quaternion)."""
    return quat_to_rotvec(_c2q(_dcm("C", C)))


# --------------------------------------------------------------------------- Euler rates


def euler_rate_matrix_n(rpy: ArrayLike) -> Array:
    """``nG(Θ)`` (..., 3, 3) with ``ω_nb^n = nG Θ̇`` (eqs. 5-6); singular where cos(pitch) = 0."""
    r = _vec("rpy", rpy)
    _, cy, cz = np.moveaxis(np.cos(r), -1, 0)
    _, sy, sz = np.moveaxis(np.sin(r), -1, 0)
    o, z = np.ones_like(cy), np.zeros_like(cy)
    return _mat(((cy * cz, -sz, z), (cy * sz, cz, z), (-sy, z, o)))


def _cos_pitch(r: Array) -> Array:
    cy = np.cos(r[..., 1])
    if np.any(np.abs(cy) < _SINGULAR):
        raise InputError("rpy: pitch = ±π/2 (|cos pitch| < 1e-12) is singular for Euler rates")
    return cy


def euler_rate_matrix_n_inv(rpy: ArrayLike) -> Array:
    """``nG⁻¹(Θ)`` (..., 3, 3) with ``Θ̇ = nG⁻¹ ω_nb^n`` (eq. 58); |cos pitch| < 1e-12 raises."""
    r = _vec("rpy", rpy)
    cy = _cos_pitch(r)
    sy, cz, sz = np.sin(r[..., 1]), np.cos(r[..., 2]), np.sin(r[..., 2])
    o, z = np.ones_like(cy), np.zeros_like(cy)
    return _mat(((cz / cy, sz / cy, z), (-sz, cz, z), (cz * sy / cy, sz * sy / cy, o)))


def euler_rate_matrix_b_inv(rpy: ArrayLike) -> Array:
    """``bG⁻¹(Θ)`` (..., 3, 3) with ``Θ̇ = bG⁻¹ ω_nb^b`` (eq. 7); |cos pitch| < 1e-12 raises."""
    r = _vec("rpy", rpy)
    cy = _cos_pitch(r)
    sx, cx, ty = np.sin(r[..., 0]), np.cos(r[..., 0]), np.tan(r[..., 1])
    o, z = np.ones_like(cy), np.zeros_like(cy)
    return _mat(((o, ty * sx, ty * cx), (z, cx, -sx), (z, sx / cy, cx / cy)))


# --------------------------------------------------------------------------- frames


def enu_flu_to_ned_frd(C_enu_flu: ArrayLike) -> Array:
    """``C_ned_frd = C_NED_ENU C_enu_flu C_FRD_FLUᵀ`` (..., 3, 3) of an FLU-body → ENU DCM."""
    return np.asarray(C_NED_ENU @ _dcm("C_enu_flu", C_enu_flu) @ C_FRD_FLU.T)


def ned_frd_to_enu_flu(C_ned_frd: ArrayLike) -> Array:
    """``C_enu_flu = C_NED_ENUᵀ C_ned_frd C_FRD_FLU`` (..., 3, 3): inverse of the above."""
    return np.asarray(C_NED_ENU.T @ _dcm("C_ned_frd", C_ned_frd) @ C_FRD_FLU)


def _swap_rpy(rpy: ArrayLike) -> Array:
    r = _vec("rpy", rpy)  # the map is its own inverse; yaw wrapped to (−π, π]
    yaw = np.pi - np.mod(0.5 * np.pi + r[..., 2], 2.0 * np.pi)
    return np.stack([r[..., 0], -r[..., 1], yaw], axis=-1)


def rpy_enu_flu_to_ned_frd(rpy: ArrayLike) -> Array:
    """NED/FRD ``[roll, pitch, yaw]`` (..., 3) of ENU/FLU ``rpy`` (rad): ``[roll, −pitch,
    π/2 − yaw]``, yaw wrapped to (−π, π]; exactly the rpy of :func:`enu_flu_to_ned_frd`.

    ENU yaw is counter-clockwise from East, NED yaw clockwise from North; FLU pitch is positive
    nose down, FRD nose up; roll (positive right side down) agrees.
    """
    return _swap_rpy(rpy)


def rpy_ned_frd_to_enu_flu(rpy: ArrayLike) -> Array:
    """ENU/FLU ``[roll, pitch, yaw]`` (..., 3) of NED/FRD ``rpy``: ``[roll, −pitch, π/2 − yaw]``."""
    return _swap_rpy(rpy)


# --------------------------------------------------------------------------- leveling


def _specific_force(f_b: ArrayLike) -> Array:
    f = _vec("f_b", f_b)
    if np.any(np.linalg.norm(f, axis=-1) < 1e-6):
        raise InputError("f_b: the specific force is zero (free fall?): leveling needs gravity")
    return f


def level(f_b: ArrayLike) -> Array:
    """``[roll, pitch]`` (..., 2), rad, ENU/FLU (z up), from a static accelerometer ``f_b``.

    ``f_b`` (..., 3) m/s² in FLU body axes; at rest it reads ``g·[−s_pitch, c_pitch s_roll,
    c_pitch c_roll]`` (+g on z when level, eqs. 12-13), so ``roll = atan2(f_y, f_z)``, ``pitch =
    atan2(−f_x, sqrt(f_y² + f_z²))`` (eq. 14). Exact for a pure gravity reading; the angles do
    not depend on the magnitude. Yaw is unobservable from f_b (see :func:`gyrocompass`).
    """
    f = _specific_force(f_b)
    return np.stack([np.arctan2(f[..., 1], f[..., 2]),
                     np.arctan2(-f[..., 0], np.hypot(f[..., 1], f[..., 2]))], axis=-1)


def level_frd(f_b: ArrayLike) -> Array:
    """``[roll, pitch]`` (..., 2), rad, NED/FRD (z down), from ``f_b`` (..., 3) m/s² in FRD.

    At rest ``f_b = [g s_pitch, −g c_pitch s_roll, −g c_pitch c_roll]`` (``[0, 0, −g]`` level), so
    ``roll = atan2(−f_y, −f_z)``, ``pitch = atan2(f_x, sqrt(f_y² + f_z²))``: eq. 14 in FRD axes.
    """
    f = _specific_force(f_b)
    return np.stack([np.arctan2(-f[..., 1], -f[..., 2]),
                     np.arctan2(f[..., 0], np.hypot(f[..., 1], f[..., 2]))], axis=-1)


@dataclass(frozen=True, eq=False)
class GyrocompassResult(JsonMixin):
    """Static alignment: attitude, its heading accuracy and the gyro-compassing verdict.

    ``rpy`` (..., 3) rad: ``[roll, pitch, yaw]`` in the convention of ``frame`` ("enu_flu" or
    "ned_frd"); ``yaw_sigma`` (...) rad: predicted 1σ heading error (unbounded towards the
    poles); ``omega_h`` (...) rad/s: measured horizontal Earth rate Ω cos L; ``lat`` (...) rad:
    latitude implied by the rates, atan2(ω_up, ω_h) (a consistency check); ``usable`` (...)
    bool: ``yaw_sigma <= max_yaw_sigma``.
    """

    rpy: Array
    yaw_sigma: Array
    omega_h: Array
    lat: Array
    usable: NDArray[np.bool_]
    frame: str

    def __post_init__(self) -> None:
        for name in ("rpy", "yaw_sigma", "omega_h", "lat", "usable"):
            a = np.array(getattr(self, name))
            a.flags.writeable = False
            object.__setattr__(self, name, a)


def gyrocompass(f_b: ArrayLike, omega_ib_b: ArrayLike, gyro_bias_sigma: float = 0.0,
                accel_bias_sigma: float = 0.0, lat: ArrayLike | None = None,
                frame: str = "enu_flu", max_yaw_sigma: float = 10.0 * _c.DEG,
                ) -> GyrocompassResult:
    """Static alignment: level from ``f_b``, then yaw from the horizontal Earth rate.

    Parameters
    ----------
    f_b, omega_ib_b : array_like, (..., 3)
        Averaged static specific force (m/s²) and inertial angular rate (rad/s) in body axes
        (FLU for ``frame="enu_flu"``, FRD for ``"ned_frd"``). The vehicle must be still: any
        motion rate adds to the Earth rate.
    gyro_bias_sigma : float
        1σ residual gyro bias per axis, rad/s (after averaging).
    accel_bias_sigma : float
        1σ accelerometer bias per axis, m/s²: it tilts the leveling by ``b/g`` and leaks the
        vertical Earth rate into the horizontal.
    lat : array_like, optional
        Known latitude, rad, for the accuracy estimate; default: the measured one.
    frame : {"enu_flu", "ned_frd"}
    max_yaw_sigma : float
        Heading 1σ, rad, up to which ``usable`` is True (default 10°).

    Notes
    -----
    After leveling, the Earth rate in the level frame is ``Ω [cos L sin ψ, cos L cos ψ, sin L]``
    (ENU/FLU), so ``ψ = atan2(ω_x, ω_y)``. An east gyro error δω turns the heading by
    ``δψ ≈ δω/(Ω cos L)``, an east accelerometer error δf by ``δψ ≈ tan L · δf/g``; the
    prediction is ``yaw_sigma = sqrt((σ_g/(Ω cos L))² + (tan L σ_a/g)²)`` (first order, valid for
    yaw_sigma ≪ 1 rad). Include the averaging error of the white rate noise, N/√T, in σ_g.
    Rule: gyro-compassing needs ``σ_g ≪ Ω cos L`` (15.04 deg/h × cos L): at 45° navigation grade
    (0.01 deg/h) gives 0.05°, tactical (0.1-1 deg/h) 0.5-5°; consumer MEMS (10-1000 deg/h) exceed
    1 rad and must take heading from elsewhere (magnetometer, GNSS course).
    """
    if frame not in ("enu_flu", "ned_frd"):
        raise InputError(f"frame: expected 'enu_flu' or 'ned_frd', got {frame!r}")
    s_g, s_a = _nonneg("gyro_bias_sigma", gyro_bias_sigma), _nonneg("accel_bias_sigma",
                                                                   accel_bias_sigma)
    s_max = _nonneg("max_yaw_sigma", max_yaw_sigma)
    f, w = np.broadcast_arrays(_specific_force(f_b), _vec("omega_ib_b", omega_ib_b))
    if frame == "ned_frd":
        f, w = f @ C_FRD_FLU, w @ C_FRD_FLU  # FRD → FLU (C_FRD_FLU is symmetric)
    rp = level(f)
    C_lb = rot_y(rp[..., 1]) @ rot_x(rp[..., 0])  # body → level (yaw-free) ENU frame
    w_l = (C_lb @ w[..., None])[..., 0]
    omega_h = np.hypot(w_l[..., 0], w_l[..., 1])
    lat_m = np.arctan2(w_l[..., 2], omega_h)
    la = lat_m if lat is None else _real("lat", lat)
    if np.any(np.abs(la) > 0.5 * np.pi) or np.broadcast_shapes(la.shape, lat_m.shape) \
            != lat_m.shape:
        raise InputError(f"lat: must be within [-pi/2, pi/2] rad and broadcast to the "
                         f"measurements' shape {lat_m.shape}, got shape {la.shape}")
    # cos and tan stay finite and nonzero for |lat| ≤ π/2 in float64 (cos(π/2) = 6e-17)
    sigma = np.hypot(s_g / (_c.OMEGA_EARTH * np.cos(la)),
                     np.tan(la) * s_a / _c.STANDARD_GRAVITY)
    rpy = np.concatenate([rp, np.arctan2(w_l[..., 0], w_l[..., 1])[..., None]], axis=-1)
    if frame == "ned_frd":
        rpy = rpy_enu_flu_to_ned_frd(rpy)
    return GyrocompassResult(rpy=rpy, yaw_sigma=np.asarray(sigma), omega_h=np.asarray(omega_h),
                             lat=np.asarray(lat_m), usable=np.asarray(sigma <= s_max),
                             frame=frame)
