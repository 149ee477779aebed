"""IMU mounting rotation and sensor clock offsets, applied to the inputs before the filter.

A real IMU is rarely mounted with its axes along the vehicle body axes, and its clock (and the
GNSS receiver's) is rarely the common time base. A :class:`Mounting` declares both; the
filter (:func:`imunoise.nav.filter.ekf.run`) never sees it: :func:`apply_mounting` rotates
the IMU samples into the body frame the filter uses (``NavConfig.body_frame``) and shifts
their time stamps, :func:`apply_gnss_offset` shifts the GNSS stamps.

Rotation
--------
``C_bs`` (3 × 3) maps IMU (sensor) axes to body axes, ``v_b = C_bs v_s``; its columns are the
IMU x, y, z axes resolved in the body frame. Give it as one of

* ``rpy`` — roll, pitch, yaw (rad) of the IMU case w.r.t. the body,
  ``C_bs = Rz(yaw) Ry(pitch) Rx(roll)`` (the ``C_nb`` convention of :mod:`imunoise`);
* ``matrix`` — ``C_bs`` itself (orthonormal within 1e-6, det +1; re-orthonormalised to the
  nearest rotation when it deviates by more than 1e-12);
* ``axes`` — where each IMU axis points in the vehicle: ``"x-back,y-right,z-up"`` (any order,
  each axis once; directions ``forward``/``front``/``f``, ``back``/``rear``/``b``,
  ``left``/``l``, ``right``/``r``, ``up``/``u``, ``down``/``d``) or the three letters of x, y, z
  (``"bru"``). A left-handed set of axes (det −1, e.g. ``"x-forward,y-left,z-down"``) cannot
  be a rotation and is refused with a message naming it (a sensor with a left-handed
  output needs one axis negated in the file).

``axes`` and ``rpy`` may be given together: ``C_bs = R(rpy) P(axes)``, i.e. the IMU is first
mounted with the axis permutation and then tilted by ``rpy`` about the body axes (the
"x-back, y-right, z-up, tilted 6.6° in pitch" of a real installation is
``Mounting(axes="x-back,y-right,z-up", rpy=(0, 6.6°, 0))``).

All three are w.r.t. ``body_frame`` (``"flu"``: x forward, y left, z up, the simulator's and
the :class:`~imunoise.nav.filter.ekf.NavConfig` default; or ``"frd"``), which must be the
``NavConfig.body_frame`` of the run (the lever arms are in that frame, from the IMU point;
a rotation does not move the IMU point, so they are unchanged). :meth:`Mounting.matrix`
gives ``C_bs`` towards either frame.

Clocks
------
``imu_time_offset_s`` and ``gnss_time_offset_s`` are ADDED to the files' stamps:
``t_true = t_file + offset``. Example: an IMU whose stamps are 0.125 s late (a sample taken at
true t = 100.000 s is stamped 100.125 s) has ``imu_time_offset_s = -0.125``; a receiver that
stamps fixes 0.2 s early has ``gnss_time_offset_s = +0.2``. Only the difference of the two
matters to the filter; the output epochs follow the (corrected) IMU time. The shift is one
float64 addition: it is exact when the offset is a multiple of the stamps' ulp (e.g. 0.125 s on
GPS seconds of week ≥ 2¹⁷ s), else it rounds by ≤ ½ ulp of the stamp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from imunoise.errors import InputError
from imunoise.geo import attitude
from imunoise.nav.inputs import GnssInput, ImuInput

__all__ = ["Mounting", "apply_gnss_offset", "apply_mounting", "axes_matrix"]

BODY_FRAMES = ("flu", "frd")

_DIRS: dict[str, str] = {
    "forward": "f", "front": "f", "fwd": "f", "f": "f", "back": "b", "backward": "b",
    "rear": "b", "b": "b", "left": "l", "l": "l", "right": "r", "r": "r", "up": "u", "u": "u",
    "down": "d", "d": "d"}
# unit vectors of the vehicle directions in each body frame
_VEC: dict[str, dict[str, tuple[float, float, float]]] = {
    "flu": {"f": (1, 0, 0), "b": (-1, 0, 0), "l": (0, 1, 0), "r": (0, -1, 0), "u": (0, 0, 1),
            "d": (0, 0, -1)},
    "frd": {"f": (1, 0, 0), "b": (-1, 0, 0), "l": (0, -1, 0), "r": (0, 1, 0), "u": (0, 0, -1),
            "d": (0, 0, 1)},
}
_NAMES = {"f": "forward", "b": "back", "l": "left", "r": "right", "u": "up", "d": "down"}


def _frame(name: str, value: Any) -> str:
    if value not in BODY_FRAMES:
        raise InputError(f"{name}: expected one of {', '.join(map(repr, BODY_FRAMES))}, got "
                         f"{value!r}")
    return str(value)


def _parse_axes(axes: str) -> tuple[str, str, str]:
    """Direction letters of the IMU x, y, z axes from an axes string (see the module doc)."""
    if not isinstance(axes, str) or not axes.strip():
        raise InputError(f"axes: expected a string such as 'x-back,y-right,z-up' or 'bru', "
                         f"got {axes!r}")
    s = axes.strip().lower()
    if "," not in s and "-" not in s and "=" not in s and ":" not in s:
        if len(s) != 3 or any(c not in _NAMES for c in s):
            raise InputError(f"axes {axes!r}: expected three letters of f, b, l, r, u, d "
                             "(the directions of the IMU x, y, z axes), e.g. 'bru'")
        return s[0], s[1], s[2]
    got: dict[str, str] = {}
    for part in s.split(","):
        p = part.strip().replace("=", "-").replace(":", "-")
        ax, _, d = p.partition("-")
        ax, d = ax.strip(), d.strip()
        if ax not in ("x", "y", "z") or d not in _DIRS:
            raise InputError(f"axes {axes!r}: cannot read {part.strip()!r}; expected "
                             "'<x|y|z>-<forward|back|left|right|up|down>'")
        if ax in got:
            raise InputError(f"axes {axes!r}: IMU axis {ax} is given twice")
        got[ax] = _DIRS[d]
    missing = [a for a in ("x", "y", "z") if a not in got]
    if missing:
        raise InputError(f"axes {axes!r}: IMU axis {', '.join(missing)} is not given (give "
                         "x, y and z)")
    return got["x"], got["y"], got["z"]


def axes_matrix(axes: str, body_frame: str = "flu") -> np.ndarray:
    """``C_bs`` (3, 3) of an axis description such as ``"x-back,y-right,z-up"`` or ``"bru"``.

    Column j is the body-frame (``body_frame``) unit vector of the direction IMU axis j points
    to. Raises InputError for an unreadable string, two axes along one vehicle axis, or a
    left-handed set (det −1), naming the string.
    """
    frame = _frame("body_frame", body_frame)
    letters = _parse_axes(axes)
    C = np.array([_VEC[frame][c] for c in letters], dtype=np.float64).T
    pretty = ",".join(f"{a}-{_NAMES[c]}" for a, c in zip("xyz", letters, strict=True))
    if abs(abs(np.linalg.det(C)) - 1.0) > 1e-12:
        raise InputError(f"axes {axes!r} ({pretty}): two IMU axes point along the same vehicle "
                         "axis; the three must be mutually perpendicular")
    if np.linalg.det(C) < 0.0:
        raise InputError(f"axes {axes!r} ({pretty}) is a left-handed axis set (det −1): no "
                         "rotation maps it onto the body axes; negate one IMU axis in the "
                         "file (e.g. the z samples) or correct the description")
    C.flags.writeable = False
    return C


def _rotation_matrix(name: str, value: Any) -> np.ndarray:
    try:
        C = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a 3 x 3 matrix of numbers, got {value!r}") from None
    if C.shape != (3, 3) or not np.all(np.isfinite(C)):
        raise InputError(f"{name}: expected a finite 3 x 3 matrix, got shape {C.shape}")
    dev = float(np.max(np.abs(C @ C.T - np.eye(3))))
    if dev > 1e-6:
        raise InputError(f"{name}: not orthonormal (max |C Cᵀ − I| = {dev:.3g} > 1e-6)")
    det = float(np.linalg.det(C))
    if det < 0.0:
        raise InputError(f"{name}: det = {det:.6g}: a reflection (left-handed axes), not a "
                         "rotation")
    if dev > 1e-12:                     # nearest rotation (polar decomposition)
        u, _, vt = np.linalg.svd(C)
        C = u @ vt
    return C


@dataclass(frozen=True)
class Mounting:
    """IMU-to-body rotation and the IMU / GNSS clock offsets (see the module docstring).

    Parameters
    ----------
    rpy : (3,) rad, optional
        Roll, pitch, yaw of the IMU w.r.t. the body (``C_bs = Rz Ry Rx``); with ``axes``: the
        tilt after the permutation.
    matrix : (3, 3), optional
        ``C_bs`` (IMU → body); not with ``rpy`` or ``axes``.
    axes : str, optional
        Axis permutation, e.g. ``"x-back,y-right,z-up"`` or ``"bru"``.
    imu_time_offset_s, gnss_time_offset_s : float
        Added to the file stamps: ``t_true = t_file + offset`` (s).
    body_frame : {"flu", "frd"}
        Body frame the rotation maps into (the run's ``NavConfig.body_frame``).

    Attributes
    ----------
    C_bs : ndarray (3, 3), read-only
        The rotation IMU → ``body_frame`` (identity when none is given).
    """

    rpy: Any = None
    matrix: Any = None
    axes: str | None = None
    imu_time_offset_s: float = 0.0
    gnss_time_offset_s: float = 0.0
    body_frame: str = "flu"
    C_bs: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        frame = _frame("Mounting.body_frame", self.body_frame)
        for name in ("imu_time_offset_s", "gnss_time_offset_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating) \
                    or not math.isfinite(float(v)):
                raise InputError(f"Mounting.{name}: expected a finite number of seconds, got "
                                 f"{v!r}")
            object.__setattr__(self, name, float(v))
        if self.matrix is not None and (self.rpy is not None or self.axes is not None):
            raise InputError("Mounting.matrix: give matrix alone, or axes and/or rpy, not both")
        C = np.eye(3)
        if self.matrix is not None:
            C = _rotation_matrix("Mounting.matrix", self.matrix)
            object.__setattr__(self, "matrix", tuple(tuple(float(x) for x in r) for r in C))
        if self.axes is not None:
            try:
                C = axes_matrix(self.axes, frame)
            except InputError as exc:
                raise InputError(f"Mounting.axes: {exc}") from None
        if self.rpy is not None:
            r = np.array(self.rpy, dtype=np.float64) if not isinstance(self.rpy, str) else None
            if r is None or r.shape != (3,) or not np.all(np.isfinite(r)):
                raise InputError(f"Mounting.rpy: expected 3 finite angles (rad), got "
                                 f"{self.rpy!r}")
            object.__setattr__(self, "rpy", tuple(float(x) for x in r))
            C = np.asarray(attitude.rpy_to_dcm(r)) @ C
        C = np.ascontiguousarray(C, dtype=np.float64)
        C.flags.writeable = False
        object.__setattr__(self, "C_bs", C)

    @property
    def is_identity(self) -> bool:
        """True when the rotation is the identity and both offsets are zero."""
        return (bool(np.array_equal(self.C_bs, np.eye(3))) and self.imu_time_offset_s == 0.0
                and self.gnss_time_offset_s == 0.0)

    def matrix_to(self, body_frame: str) -> np.ndarray:
        """``C_bs`` (3, 3) towards ``body_frame`` ("flu" or "frd"): ``C_FRD_FLU`` applied when it
        differs from :attr:`body_frame`."""
        frame = _frame("body_frame", body_frame)
        if frame == self.body_frame:
            return np.array(self.C_bs)
        return np.asarray(attitude.C_FRD_FLU @ self.C_bs)

    def describe(self) -> str:
        """One line for file headers and logs."""
        rpy = np.degrees(attitude.dcm_to_rpy(self.C_bs))
        parts = []
        if self.axes is not None:
            parts.append(f"axes {self.axes}")
        if self.rpy is not None:
            parts.append("rpy " + ", ".join(f"{math.degrees(x):.6g}" for x in self.rpy)
                         + " deg")
        if self.matrix is not None:
            parts.append("matrix")
        how = " + ".join(parts) or "identity"
        return (f"IMU mounting {how} (C_bs roll/pitch/yaw {rpy[0]:.4f}, {rpy[1]:.4f}, "
                f"{rpy[2]:.4f} deg w.r.t. {self.body_frame.upper()}); time offsets IMU "
                f"{self.imu_time_offset_s:+.9g} s, GNSS {self.gnss_time_offset_s:+.9g} s "
                "(t_true = t_file + offset)")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (the matrix in ``body_frame``, offsets in s)."""
        return {"C_bs": [[float(x) for x in r] for r in self.C_bs], "axes": self.axes,
                "rpy_rad": None if self.rpy is None else list(self.rpy),
                "body_frame": self.body_frame, "imu_time_offset_s": self.imu_time_offset_s,
                "gnss_time_offset_s": self.gnss_time_offset_s}


def apply_mounting(imu: ImuInput, mounting: Mounting,
                   body_frame: str | None = None) -> ImuInput:
    """The IMU samples in the body frame, on the true time base.

    Parameters
    ----------
    imu : ImuInput
        Samples in the IMU axes as the file gives them: ``gyro`` (N, 3) rad/s or rad,
        ``accel`` (N, 3) m/s² or m/s (rates or increments: a constant rotation maps both
        exactly), ``time`` (N,) s on the IMU clock.
    mounting : Mounting
    body_frame : {"flu", "frd"}, optional
        The run's ``NavConfig.body_frame`` (default: ``mounting.body_frame``).

    Returns
    -------
    ImuInput
        ``gyro_b = C_bs gyro_s``, ``accel_b = C_bs accel_s`` per row, ``time + imu_time_offset_s``,
        same ``kind``. With the identity mounting the input itself is returned.
    """
    if not isinstance(imu, ImuInput):
        raise InputError(f"imu: expected an ImuInput, got {type(imu).__name__}")
    if not isinstance(mounting, Mounting):
        raise InputError(f"mounting: expected a Mounting, got {type(mounting).__name__}")
    C = mounting.matrix_to(body_frame if body_frame is not None else mounting.body_frame)
    rotate = not np.array_equal(C, np.eye(3))
    if not rotate and mounting.imu_time_offset_s == 0.0:
        return imu
    gyro = np.asarray(imu.gyro) @ C.T if rotate else imu.gyro
    accel = np.asarray(imu.accel) @ C.T if rotate else imu.accel
    time = np.asarray(imu.time) + mounting.imu_time_offset_s
    return ImuInput(time, gyro, accel, kind=imu.kind)


def apply_gnss_offset(gnss: GnssInput | None, mounting: Mounting) -> GnssInput | None:
    """``gnss`` with ``time + gnss_time_offset_s`` (None passes through; offset 0 returns it)."""
    if gnss is None:
        return None
    if not isinstance(gnss, GnssInput):
        raise InputError(f"gnss: expected a GnssInput, got {type(gnss).__name__}")
    if not isinstance(mounting, Mounting):
        raise InputError(f"mounting: expected a Mounting, got {type(mounting).__name__}")
    if mounting.gnss_time_offset_s == 0.0:
        return gnss
    return GnssInput(np.asarray(gnss.time) + mounting.gnss_time_offset_s, gnss.lla,
                     gnss.sigma_enu, gnss.v_enu, gnss.sigma_v)
