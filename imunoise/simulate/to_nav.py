"""Adapters from a simulated drive to the navigation layer's types (no files).

:func:`inputs_from_drive` gives the filter inputs (:class:`~imunoise.nav.inputs.ImuInput`,
:class:`~imunoise.nav.inputs.GnssInput`, :class:`~imunoise.nav.inputs.WheelInput`),
:func:`truth_from_drive` the :class:`~imunoise.nav.io.TruthTable`, and
:func:`initial_from_truth` the NED/FRD :class:`~imunoise.nav.strapdown.NavState` at an epoch,
and :func:`mounting_from_drive` the :class:`~imunoise.nav.mounting.Mounting` that undoes a
drive's IMU mounting rotation and stamp delay.
The simulation layer imports the navigation layer's input types; never the reverse.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from imunoise.errors import InputError
from imunoise.geo import attitude
from imunoise.nav.inputs import GnssInput, ImuInput, WheelInput
from imunoise.nav.io import TruthTable
from imunoise.nav.mounting import Mounting
from imunoise.nav.strapdown import NavState

if TYPE_CHECKING:
    from imunoise.simulate.trajectory import Truth

_T_NE = attitude.C_NED_ENU   # v_ned = C_NED_ENU v_enu

__all__ = ["DriveInputs", "initial_from_truth", "inputs_from_drive", "mounting_from_drive",
           "truth_from_drive"]


@dataclass(frozen=True)
class DriveInputs:
    """The filter inputs of an in-memory simulated drive (see :func:`inputs_from_drive`).

    Attributes
    ----------
    imu : ImuInput
        IMU samples as the drive's ``imu.csv`` holds them: in the simulator's body frame (FLU;
        ``NavConfig.body_frame = "flu"``) on the true time base unless the scenario declares a
        mounting or a stamp delay (then in the IMU axes with late stamps:
        :func:`imunoise.nav.mounting.apply_mounting` with :func:`mounting_from_drive` undoes
        both).
    gnss : GnssInput or None
        Fixes (antenna lat/lon rad, h m; σ ENU m; velocity ENU m/s when simulated).
    wheels : WheelInput or None
        Wheel speeds (FL, FR, BL, BR; NaN columns for wheels not simulated) and steering.
    """

    imu: ImuInput
    gnss: GnssInput | None
    wheels: WheelInput | None


def inputs_from_drive(drive: Any) -> DriveInputs:
    """The :func:`imunoise.nav.filter.ekf.run` inputs of a :class:`~imunoise.simulate.drive.Drive`.

    The same data :func:`read_imu`, :func:`read_gnss` and :func:`read_wheels` return for the
    drive's files, without writing them (and without the files' 12-digit rounding).
    """
    imu = ImuInput(drive.imu.time, drive.imu.gyro, drive.imu.accel, kind=drive.imu.output)
    g, w = drive.gnss, drive.wheels
    gnss = None if g is None else GnssInput(g.time, np.column_stack([g.lat, g.lon, g.h]),
                                            g.sigma_enu, g.v_enu, g.sigma_v)
    wheels = None
    if w is not None:
        order = ("FL", "FR", "BL", "BR")
        speed = np.full((len(w.time), 4), np.nan)
        for j, name in enumerate(w.wheels):
            speed[:, order.index(name)] = w.speed[:, j]
        wheels = WheelInput(w.time, speed, w.steer)
    return DriveInputs(imu, gnss, wheels)


def mounting_from_drive(drive: Any) -> Mounting:
    """The :class:`~imunoise.nav.mounting.Mounting` of a :class:`~imunoise.simulate.drive.Drive`
    (its ``[imu]`` mounting_axes / mounting_rpy_deg and ``imu_time_offset_s = −stamp_delay``):
    ``apply_mounting(inputs_from_drive(drive).imu, mounting_from_drive(drive))`` gives the
    body-frame samples on the true time base (the identity mounting without declarations)."""
    m: Mounting = drive.config.imu.mounting()
    return m


def truth_from_drive(drive: Any) -> TruthTable:
    """A :class:`TruthTable` of an in-memory :class:`~imunoise.simulate.drive.Drive` (no file)."""
    tr = drive.truth
    lla = np.array(tr.lla, dtype=np.float64)
    v_enu = np.array(tr.v_enu_local, dtype=np.float64)
    rpy_enu = np.array(tr.rpy, dtype=np.float64)
    p_enu = np.array(tr.p_enu, dtype=np.float64)
    origin = np.array(drive.config.scenario.origin_lla, dtype=np.float64)
    return TruthTable(np.array(tr.time, dtype=np.float64), lla, v_enu, rpy_enu,
                      v_enu @ _T_NE.T, attitude.rpy_enu_flu_to_ned_frd(rpy_enu), p_enu, origin,
                      np.array(tr.speed, dtype=np.float64),
                      np.array(tr.steer, dtype=np.float64), f"drive {drive.config.name}")


def initial_from_truth(truth: Truth, k: int = 0) -> NavState:
    """NED/FRD :class:`NavState` of a simulated drive (:class:`~imunoise.simulate.trajectory.
    Truth`) at epoch k.

    Uses the true geodetic position ``truth.lla[k]``, the velocity in the *local* ENU frame at P
    ``truth.v_enu_local[k]`` → NED, and ``truth.C_nb[k]`` (body FLU → local ENU at P):
    ``C_nb(NED ← FRD) = C_NED_ENU · C_nb · C_FRD_FLUᵀ``.
    """
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 0 <= k < truth.n:
        raise InputError(f"k: expected an epoch index in [0, {truth.n - 1}], got {k!r}")
    C = attitude.enu_flu_to_ned_frd(truth.C_nb[k])
    return NavState(float(truth.time[k]), truth.lla[k],
                    attitude.C_NED_ENU @ truth.v_enu_local[k], C)
