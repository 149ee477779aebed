"""Writers of noise parameters in other tools' formats (pure: they return text), one module per
consumer: :mod:`~imunoise.exports.vio` (Kalibr, OpenVINS, VINS), :mod:`~imunoise.exports.kfgins`,
:mod:`~imunoise.exports.matlab`, :mod:`~imunoise.exports.qdoc` (``imunoise q`` documents),
:mod:`~imunoise.exports.render` (every format by name) and :mod:`~imunoise.exports.common`.

Every writer for another program writes only what that program's own reader accepts, and says
what it had to assume (:class:`Export` carries the text and its warnings; the warnings are in
the text as comments too). A model that cannot be written in an acceptable form raises
:class:`ExportError` naming the figure.

* Kalibr ``imu.yaml`` (:func:`kalibr_from_model`, :func:`kalibr_from_analysis`):
  continuous-time densities as Kalibr defines them (github.com/ethz-asl/kalibr/wiki/IMU-Noise-
  Model): ``gyroscope_noise_density`` σ_g in rad/s/√Hz (= our N), ``gyroscope_random_walk``
  σ_bg in rad/s²/√Hz (= our K), ``accelerometer_noise_density`` in m/s²/√Hz,
  ``accelerometer_random_walk`` in m/s³/√Hz, ``update_rate`` in Hz (the IMU's output rate),
  ``rostopic``. Kalibr's reader (``kalibr_common/ConfigReader.py``, ``ImuParameters``) refuses
  any of the four densities ≤ 0 and an ``update_rate`` ≤ 0, and needs ``rostopic`` as a string.
  Kalibr takes one number per sensor: the largest of the three axes is written (conservative)
  and the per-axis values go in a comment. A recording's document is always made from its
  analysis by :func:`kalibr_from_analysis`, whatever the route (``imunoise analyze --kalibr``,
  ``imunoise q --analysis``, ``GET /recordings/{id}/kalibr.yaml``, ``POST /process-noise``).
* KF-GINS (:func:`kfgins`): the ``imunoise:`` block of its configuration, as its
  ``loadConfig`` (``src/kf_gins.cpp``) reads it: six 3-element lists (``arw, vrw, gbstd, abstd,
  gsstd, asstd``) and the scalar ``corrtime``, in its units (deg/√h, m/s/√h, deg/h, mGal, ppm,
  h). Missing any of them, KF-GINS stops with "Please check IMU noise!".
* OpenVINS (:func:`openvins`): its ``kalibr_imu_chain.yaml``, read by OpenCV's
  ``cv::FileStorage`` (``%YAML:1.0`` first line): the ``imu0`` map with Kalibr's four
  densities (the same values, from the same :class:`ImuDensities`, as the Kalibr file),
  ``rostopic`` and the intrinsics newer ``ov_msckf`` versions require (``model``, ``Tw``,
  ``Ta``, ``R_IMUtoGYRO``, ``R_IMUtoACC``, ``Tg``; identity / zero).
* VINS-Fusion / VINS-Mono (:func:`vins`): ``acc_n, gyr_n, acc_w, gyr_w, g_norm`` of its
  OpenCV-YAML config. VINS takes per-sample standard deviations (its preintegration scales
  them by dt, never by √dt), so the continuous densities are converted at the IMU rate:
  ``n = N·√(2·rate)``, ``w = K·√rate`` (derivation in :func:`vins`).
* MATLAB ``imuSensor`` (:func:`matlab_export`): ``gyroparams``/``accelparams`` with
  ``NoiseType`` written explicitly ("single-sided", which generates imunoise's two-sided
  densities unchanged), the Gauss-Markov bias as an explicit bias-instability filter and the
  IMU's ``SampleRate``.
"""

from __future__ import annotations

from imunoise.exports.common import (
    KALIBR_K_BOUND_SIGMAS,
    KFGINS_DEFAULT_CORRTIME_H,
    KFGINS_DEFAULT_SCALE_PPM,
    MILLI_GAL,
    PPM,
    Export,
    ExportError,
    SensorDensities,
    check_rostopic,
)
from imunoise.exports.kfgins import kfgins
from imunoise.exports.matlab import MATLAB_NOISE_TYPE, matlab, matlab_export
from imunoise.exports.qdoc import q_arrays, q_csv, q_document, to_yaml
from imunoise.exports.render import Q_FORMATS, RATE_FORMATS, Rendered, dumps_compact, render_q
from imunoise.exports.vio import (
    KALIBR_UNITS,
    OPENCV_YAML_HEADER,
    VINS_WHITE_SCALE,
    ImuDensities,
    imu_densities_from_analysis,
    imu_densities_from_model,
    kalibr,
    kalibr_from_analysis,
    kalibr_from_model,
    openvins,
    vins,
)

__all__ = [
    "KALIBR_K_BOUND_SIGMAS",
    "KALIBR_UNITS",
    "KFGINS_DEFAULT_CORRTIME_H",
    "KFGINS_DEFAULT_SCALE_PPM",
    "MATLAB_NOISE_TYPE",
    "MILLI_GAL",
    "OPENCV_YAML_HEADER",
    "PPM",
    "Q_FORMATS",
    "RATE_FORMATS",
    "VINS_WHITE_SCALE",
    "Export",
    "ExportError",
    "ImuDensities",
    "Rendered",
    "SensorDensities",
    "check_rostopic",
    "dumps_compact",
    "imu_densities_from_analysis",
    "imu_densities_from_model",
    "kalibr",
    "kalibr_from_analysis",
    "kalibr_from_model",
    "kfgins",
    "matlab",
    "matlab_export",
    "openvins",
    "q_arrays",
    "q_csv",
    "q_document",
    "render_q",
    "to_yaml",
    "vins",
]
