"""Shared helpers of the navigation tests (unit and integration)."""

from __future__ import annotations

import math

import numpy as np

from imunoise.constants import OMEGA_EARTH
from imunoise.geo import earth
from imunoise.nav.inputs import ImuInput


def static_imu(C_nb: np.ndarray, lla: np.ndarray, b_a: np.ndarray, b_g: np.ndarray,
               seconds: float = 30.0, rate: float = 100.0) -> ImuInput:
    """Noise-free static IMU (FRD) with constant biases: f = C_bn(0, 0, −g), ω = C_bn ω_ie."""
    t = np.arange(round(seconds * rate) + 1) / rate
    g = float(earth.normal_gravity(lla[0], lla[2]))
    f = C_nb.T @ np.array([0.0, 0.0, -g]) + b_a
    w = C_nb.T @ (OMEGA_EARTH * np.array([math.cos(lla[0]), 0.0, -math.sin(lla[0])])) + b_g
    return ImuInput(t, np.tile(w, (t.size, 1)), np.tile(f, (t.size, 1)))
