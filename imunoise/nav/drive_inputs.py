"""Filter inputs of an in-memory simulated drive (no files): :func:`inputs_from_drive`.

Re-exported by :mod:`imunoise.nav.io` next to :func:`~imunoise.nav.io.truth_from_drive`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from imunoise.nav.ekf import GnssInput, ImuInput, WheelInput

__all__ = ["DriveInputs", "inputs_from_drive"]


@dataclass(frozen=True)
class DriveInputs:
    """The filter inputs of an in-memory simulated drive (see :func:`inputs_from_drive`).

    Attributes
    ----------
    imu : ImuInput
        IMU samples in the simulator's body frame (FLU; ``NavConfig.body_frame = "flu"``).
    gnss : GnssInput or None
        Fixes (antenna lat/lon rad, h m; σ ENU m; velocity ENU m/s when simulated).
    wheels : WheelInput or None
        Wheel speeds (FL, FR, BL, BR; NaN columns for wheels not simulated) and steering.
    """

    imu: ImuInput
    gnss: GnssInput | None
    wheels: WheelInput | None


def inputs_from_drive(drive: Any) -> DriveInputs:
    """The :func:`imunoise.nav.ekf.run` inputs of a :class:`~imunoise.simulate.drive.Drive`.

    The same data :func:`read_imu`, :func:`read_gnss` and :func:`read_wheels` return for the
    drive's files, without writing them (and without the files' 12-digit rounding).
    """
    from imunoise.nav.ekf import GnssInput, ImuInput, WheelInput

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
