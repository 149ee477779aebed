"""Kalibr ``imu.yaml``, OpenVINS ``kalibr_imu_chain.yaml`` and VINS-Fusion/VINS-Mono configs
(continuous densities per sensor: :class:`ImuDensities`); see :mod:`imunoise.exports`."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from imunoise.errors import InputError
from imunoise.exports.common import (
    KALIBR_K_BOUND_SIGMAS,
    Export,
    ExportError,
    SensorDensities,
    _check_rate,
    _comment,
    _fmt,
    check_rostopic,
)


@dataclass(frozen=True)
class _Target:
    """A consumer of the white + random-walk figures: its name in messages and its keys."""

    name: str
    program: str
    keys: dict[str, str]
    zero: str

    def key(self, kalibr_key: str) -> str:
        """The consumer's name for a Kalibr key (with the Kalibr name when it differs)."""
        own = self.keys.get(kalibr_key, kalibr_key)
        return own if own == kalibr_key else f"{own} ({kalibr_key})"


_KALIBR = _Target("kalibr", "Kalibr", {}, "Kalibr refuses 0")
_OPENVINS = _Target("openvins", "OpenVINS", {},
                    "OpenVINS takes Kalibr's values and imunoise writes none <= 0")
_VINS = _Target("vins", "VINS", {"accelerometer_noise_density": "acc_n",
                                 "accelerometer_random_walk": "acc_w",
                                 "gyroscope_noise_density": "gyr_n",
                                 "gyroscope_random_walk": "gyr_w"},
                "VINS would take the bias for a constant")
_TARGETS = {t.name: t for t in (_KALIBR, _OPENVINS, _VINS)}


def _target(name: str) -> _Target:
    if name not in _TARGETS:
        raise InputError(f"target: expected one of {', '.join(_TARGETS)}, got {name!r}")
    return _TARGETS[name]

#: Kalibr's four keys, in the order written, and their units.
KALIBR_UNITS: dict[str, str] = {"accelerometer_noise_density": "m/s^2/sqrt(Hz)",
                                "accelerometer_random_walk": "m/s^3/sqrt(Hz)",
                                "gyroscope_noise_density": "rad/s/sqrt(Hz)",
                                "gyroscope_random_walk": "rad/s^2/sqrt(Hz)"}


@dataclass(frozen=True)
class ImuDensities:
    """The white-noise and random-walk densities of one IMU, as Kalibr-style consumers take
    them (Kalibr, OpenVINS, VINS): one document per noise model or recording analysis.

    Attributes
    ----------
    gyro, accel : SensorDensities
        Per-axis N (rad/s/√Hz, m/s²/√Hz) and K (rad/s²/√Hz, m/s³/√Hz), continuous time,
        two-sided (the package convention; = Kalibr's).
    rate_hz : float
        The IMU's output rate, Hz.
    rostopic : str
        The IMU's ROS topic (checked by :func:`check_rostopic`).
    source : str
        Where the figures come from (a comment line).
    warnings : tuple of str
        What had to be assumed to give every figure.
    """

    gyro: SensorDensities
    accel: SensorDensities
    rate_hz: float
    rostopic: str
    source: str
    warnings: tuple[str, ...] = ()

    def values(self, target: str = "kalibr") -> dict[str, float]:
        """The four Kalibr values (the largest axis of each sensor: conservative), each
        checked finite and > 0; else :class:`ExportError` naming the key of ``target``."""
        t = _target(target)
        values = {
            "accelerometer_noise_density": max(self.accel.white, default=0.0),
            "accelerometer_random_walk": max(self.accel.random_walk, default=0.0),
            "gyroscope_noise_density": max(self.gyro.white, default=0.0),
            "gyroscope_random_walk": max(self.gyro.random_walk, default=0.0),
        }
        for key, v in values.items():
            if not (math.isfinite(v) and v > 0.0):
                why = ("Kalibr refuses values <= 0 (kalibr_common/ConfigReader.py, "
                       "ImuParameters)" if t is _KALIBR else t.zero)
                raise ExportError(f"{t.name}: {t.key(key)} would be {v!r}; {why} and the "
                                  "model gives no figure for it")
        return values


def _kalibr_text(d: ImuDensities) -> str:
    """The imu.yaml text; every written figure is checked against Kalibr's reader first."""
    values = d.values("kalibr")
    lines = ["# Kalibr IMU noise model (continuous time), written by imunoise"]
    lines += _source_lines(d)
    lines += [f"{key}: {_fmt(v)}  # [{KALIBR_UNITS[key]}]" for key, v in values.items()]
    lines += [f"rostopic: {json.dumps(check_rostopic(d.rostopic))}",
              f"update_rate: {_check_rate(d.rate_hz)!r}  # [Hz]"]
    return "\n".join(lines) + "\n"


def _source_lines(d: ImuDensities, prefix: str = "# ") -> list[str]:
    lines = [f"{prefix}source: {_comment(d.source)}"] if d.source else []
    for label, sens in (("gyroscope", d.gyro), ("accelerometer", d.accel)):
        lines.append(f"{prefix}{label} per axis: noise density "
                     f"{[_fmt(v) for v in sens.white]}, random walk "
                     f"{[_fmt(v) for v in sens.random_walk]}")
    return lines + [f"{prefix}note: {_comment(w)}" for w in d.warnings]


def _gm_random_walk(gms: Sequence[Any]) -> float:
    """The random-walk density of the same driving PSD as GM terms, √(Σ 2σ²/τ_c), unit/√s.

    A bias random walk of this density bounds the variance growth of the GM bias at every
    horizon t (σ²(1 − e^(−2t/τ)) ≤ (2σ²/τ)·t), so a filter using it is never overconfident
    about the bias drift.
    """
    return math.sqrt(sum(2.0 * g.sigma**2 / g.tau_c for g in gms))


def imu_densities_from_model(model: Any, rate_hz: float, *, rostopic: str = "/imu0",
                             rate_note: str | None = None,
                             target: str = "kalibr") -> ImuDensities:
    """The Kalibr-style densities of a noise model (a datasheet or a spec).

    Parameters
    ----------
    model : imunoise.noise.models.NoiseModel
        The sensors' per-axis figures (SI).
    rate_hz : float
        The IMU's output rate, Hz; also the rate at which a quantization term is folded into
        the white noise.
    rostopic : str
        The IMU topic.
    rate_note : str, optional
        A warning about where ``rate_hz`` came from (written with the others).
    target : {"kalibr", "openvins", "vins"}
        The consumer named in error messages.

    Returns
    -------
    ImuDensities
        white = the filter's white density (N with the quantization equivalent); random walk
        = K where given, else the random-walk equivalent of the Gauss-Markov bias terms
        (:func:`_gm_random_walk`, which include the bias instability's), with a warning.

    Raises
    ------
    ExportError
        A sensor with neither a random walk nor any bias term (bias instability or
        Gauss-Markov): the consumers take no zero random walk.
    """
    from imunoise.noise.discrete import sensor_terms

    t = _target(target)
    check_rostopic(rostopic)
    rate = _check_rate(rate_hz)
    accel_terms, gyro_terms = sensor_terms(model, rate, "ignore")
    warnings: list[str] = [rate_note] if rate_note else []
    sens: dict[str, SensorDensities] = {}
    for name, key, terms in (("gyro", "gyroscope", gyro_terms),
                             ("accel", "accelerometer", accel_terms)):
        white, walk = [], []
        for ax, term in enumerate(terms):
            white.append(term.white)
            if term.random_walk > 0:
                walk.append(term.random_walk)
            elif term.gauss_markov:
                k = _gm_random_walk(term.gauss_markov)
                walk.append(k)
                warnings.append(f"{key}_random_walk ({name} {'xyz'[ax]}): no random-walk "
                                f"figure; written as the random walk of the same driving PSD "
                                f"as its Gauss-Markov bias terms, sqrt(sum 2 sigma^2/tau) = "
                                f"{_fmt(k)} (bounds the bias drift at every horizon)")
            else:
                raise ExportError(f"{t.name}: {t.key(key + '_random_walk')}: the {name} "
                                  f"{'xyz'[ax]} axis has no random walk, bias instability or "
                                  f"Gauss-Markov term; {t.zero} — give the bias figures in "
                                  "the source")
            warnings += [f"{name} {'xyz'[ax]}: {n}" for n in term.notes]
        sens[name] = SensorDensities(white, walk)
    return ImuDensities(sens["gyro"], sens["accel"], rate, rostopic, model.source,
                        tuple(dict.fromkeys(warnings)))


def imu_densities_from_analysis(doc: Any, *, rate_hz: float | None = None,
                                rostopic: str = "/imu0", label: str = "analysis",
                                target: str = "kalibr") -> ImuDensities:
    """The Kalibr-style densities of a recording, from its ``imunoise analyze --json``
    document.

    N and K per axis come from the five-term fit (the white + random-walk model Kalibr uses);
    where the data do not resolve K (K = 0) the fit's upper bound
    ``KALIBR_K_BOUND_SIGMAS · K_std`` is written, with a warning; a channel whose K has no
    standard error either falls back on its filter model (random walk, else the random-walk
    equivalent of its Gauss-Markov terms).

    Parameters
    ----------
    doc : mapping
        The analysis document (``channels`` with ``kind`` and ``noise``, ``rate_hz``).
    rate_hz : float, optional
        The IMU's output rate, Hz; default the recording's rate.
    rostopic : str
        The IMU topic.
    label : str
        The document's name in error messages.
    target : {"kalibr", "openvins", "vins"}
        The consumer named in error messages.

    Raises
    ------
    ExportError
        No gyro or accel channel, a channel without N, or a K that nothing bounds.
    """
    t = _target(target)
    check_rostopic(rostopic)
    chans = doc.get("channels") if isinstance(doc, dict) else None
    if not isinstance(chans, dict):
        raise ExportError(f"{label}: not an imunoise analyze document (no 'channels')")
    rate = _check_rate(doc.get("rate_hz") if rate_hz is None else rate_hz,
                       "update_rate (the recording's rate_hz)" if rate_hz is None else
                       "update_rate")
    refuses = "Kalibr refuses" if t is _KALIBR else f"{t.program} takes no"
    warnings: list[str] = []
    sens: dict[str, tuple[list[float], list[float]]] = {"gyro": ([], []), "accel": ([], [])}
    for name, ch in chans.items():
        kind = ch.get("kind") if isinstance(ch, dict) else None
        if kind not in sens:
            continue
        noise = ch.get("noise") or {}
        n, k, k_std = (noise.get(x) for x in ("N", "K", "K_std"))
        key = f"{'gyroscope' if kind == 'gyro' else 'accelerometer'}_random_walk"
        if not (isinstance(n, (int, float)) and n > 0):
            raise ExportError(f"{label}: channel {name!r}: no white-noise figure N (got {n!r}); "
                              f"{refuses} a noise density <= 0")
        if isinstance(k, (int, float)) and k > 0:
            walk = float(k)
        elif isinstance(k_std, (int, float)) and k_std > 0:
            walk = KALIBR_K_BOUND_SIGMAS * float(k_std)
            warnings.append(f"{key} ({name}): the recording does not resolve the random walk "
                            f"(K = 0 +/- {_fmt(float(k_std))}); written as its upper bound "
                            f"{KALIBR_K_BOUND_SIGMAS:g} K_std = {_fmt(walk)}")
        else:
            model = noise.get("model") or {}
            rw = model.get("random_walk", 0.0)
            gms = [g for g in model.get("gauss_markov", [])
                   if isinstance(g, dict) and g.get("sigma", 0) > 0 and g.get("tau_c", 0) > 0]
            if isinstance(rw, (int, float)) and rw > 0:
                walk = float(rw)
            elif gms:
                walk = math.sqrt(sum(2.0 * g["sigma"]**2 / g["tau_c"] for g in gms))
                warnings.append(f"{key} ({name}): no random walk resolved; written as the "
                                f"random walk of its Gauss-Markov terms = {_fmt(walk)}")
            else:
                raise ExportError(f"{label}: channel {name!r}: {t.key(key)}: the analysis "
                                  f"resolves no random walk and gives no bound for it; "
                                  f"{refuses} 0")
        sens[kind][0].append(float(n))
        sens[kind][1].append(walk)
    if not sens["gyro"][0] or not sens["accel"][0]:
        missing = [s for s in ("gyro", "accel") if not sens[s][0]]
        raise ExportError(f"{label}: no {' or '.join(missing)} channel; {t.program} needs both "
                          "the gyroscope and the accelerometer figures")
    return ImuDensities(SensorDensities(*sens["gyro"]), SensorDensities(*sens["accel"]), rate,
                        rostopic, f"imunoise analyze {doc.get('source', label)}",
                        tuple(warnings))


def kalibr(d: ImuDensities) -> Export:
    """Kalibr ``imu.yaml`` of the densities ``d`` (see the module docstring)."""
    return Export(_kalibr_text(d), d.warnings)


def kalibr_from_model(model: Any, rate_hz: float, *, rostopic: str = "/imu0",
                      rate_note: str | None = None) -> Export:
    """Kalibr ``imu.yaml`` of a noise model (a datasheet or a spec).

    :func:`imu_densities_from_model` then :func:`kalibr` (parameters and errors there).
    """
    return kalibr(imu_densities_from_model(model, rate_hz, rostopic=rostopic,
                                           rate_note=rate_note))


def kalibr_from_analysis(doc: Any, *, rate_hz: float | None = None,
                         rostopic: str = "/imu0", label: str = "analysis") -> Export:
    """Kalibr ``imu.yaml`` of a recording, from its ``imunoise analyze --json`` document.

    :func:`imu_densities_from_analysis` then :func:`kalibr` (parameters and errors there).
    """
    return kalibr(imu_densities_from_analysis(doc, rate_hz=rate_hz, rostopic=rostopic,
                                              label=label))


# --------------------------------------------------------------------------------------------
# OpenCV-YAML consumers: OpenVINS and VINS

#: The first line of a file OpenCV's ``cv::FileStorage`` reads as YAML whatever its name.
OPENCV_YAML_HEADER: str = "%YAML:1.0"


def _matrix_lines(key: str, rows: Sequence[Sequence[float]], indent: str = "  ") -> list[str]:
    return [f"{indent}{key}:"] + [f"{indent}  - [{', '.join(repr(float(v)) for v in row)}]"
                                  for row in rows]


def openvins(d: ImuDensities) -> Export:
    """OpenVINS's ``kalibr_imu_chain.yaml`` (``relative_config_imu`` of ``ov_msckf``).

    OpenVINS reads it with OpenCV's ``cv::FileStorage`` (``ov_core/src/utils/
    opencv_yaml_parse.h``): the ``%YAML:1.0`` first line, then the ``imu0`` mapping. Written:
    the four Kalibr densities, continuous time, exactly as :func:`kalibr` writes them (OpenVINS
    divides the white PSDs by dt and multiplies the random-walk PSDs by dt in its propagator:
    the same convention), ``rostopic``, ``time_offset`` 0 and ``update_rate`` (Kalibr's chain
    keys; OpenVINS does not read them), and the intrinsics its newer versions read as
    *required* (a missing one fails ``parser->successful()`` and ``ov_msckf`` exits): ``model``
    ``"kalibr"``, ``Tw`` = ``Ta`` = ``R_IMUtoGYRO`` = ``R_IMUtoACC`` = identity and ``Tg`` = 0,
    i.e. an IMU whose scale, misalignment and g-sensitivity are calibrated out (imunoise does
    not estimate them; OpenVINS can, ``calib_imu_intrinsics``). ``T_i_b`` is the identity
    (this IMU is the body frame).

    Raises
    ------
    ExportError
        A figure the model does not give (:meth:`ImuDensities.values`).
    """
    values = d.values("openvins")
    eye = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    lines = [OPENCV_YAML_HEADER,
             "# OpenVINS kalibr_imu_chain.yaml (the relative_config_imu of your estimator "
             "config),",
             "# written by imunoise: Kalibr's noise model (continuous time); identity "
             "intrinsics"]
    lines += _source_lines(d)
    lines += ["imu0:"]
    lines += _matrix_lines("T_i_b", [[float(i == j) for j in range(4)] for i in range(4)])
    lines += [f"  {key}: {_fmt(v)}  # [{KALIBR_UNITS[key]}]" for key, v in values.items()]
    lines += [f"  rostopic: {json.dumps(check_rostopic(d.rostopic))}",
              "  time_offset: 0.0",
              f"  update_rate: {_check_rate(d.rate_hz)!r}  # [Hz]",
              '  model: "kalibr"']
    for key in ("Tw", "R_IMUtoGYRO", "Ta", "R_IMUtoACC"):
        lines += _matrix_lines(key, eye)
    lines += _matrix_lines("Tg", [[0.0] * 3] * 3)
    return Export("\n".join(lines) + "\n", d.warnings)


#: VINS's per-step variance of the white noise is (dt/2)²·2·acc_n² (two end samples, each
#: weighted dt/2, taken as independent): acc_n = N·√(VINS_WHITE_SCALE·rate) gives the
#: continuous model's N²·dt per step.
VINS_WHITE_SCALE: float = 2.0


def vins(d: ImuDensities, *, g_norm: float, g_note: str = "") -> Export:
    """The IMU block of a VINS-Fusion / VINS-Mono configuration (OpenCV YAML).

    VINS reads ``acc_n``, ``acc_w``, ``gyr_n``, ``gyr_w`` and ``g_norm`` as doubles with
    ``cv::FileStorage`` (``vins_estimator/src/estimator/parameters.cpp``, ``readParameters``:
    ``ACC_N = fsSettings["acc_n"]`` …; a missing key reads as 0 and a string as DBL_MAX,
    without an error). Its preintegration (``vins_estimator/src/factor/integration_base.h``)
    puts ``ACC_N²``, ``GYR_N²``, ``ACC_W²``, ``GYR_W²`` unscaled on the diagonal of its noise
    matrix and maps it with ``V`` blocks proportional to dt (``0.5·dt`` for the white noise of
    each of the two samples of a midpoint step, ``dt`` for the bias walks): the values are
    per-sample standard deviations, not densities — nothing multiplies them by √dt. Written so
    that VINS's covariance equals the continuous model's over a preintegration window:

    * ``acc_n = N·√(2·rate)``, ``gyr_n`` likewise (m/s², rad/s): per step VINS adds
      (dt/2)²·2·acc_n² = N²·dt; the √2 is there because its midpoint step weights each sample's
      noise dt/2 and takes consecutive steps' noise as independent;
    * ``acc_w = K·√rate``, ``gyr_w`` likewise (m/s³, rad/s²): per step dt²·acc_w² = K²·dt;
    * ``g_norm`` = ``g_norm`` (m/s²), the gravity magnitude VINS puts in its G vector.

    The values are the model's, not inflated: VINS's example configurations use several times
    the figures its datasets' IMUs state ("The more accurate parameters you provide, the better
    performance", yet EuRoC's ``acc_n: 0.1`` is 2.5 times N·√(2·200 Hz) = 0.04 of the ADIS16448's
    stated 2.0e-3 m/s²/√Hz); raise them yourself for vibration and unmodelled errors. The values
    hold for the IMU rate of ``d``: VINS scales nothing by its rate.

    Parameters
    ----------
    d : ImuDensities
        The densities (largest axis of each sensor) and the IMU rate, Hz.
    g_norm : float
        Local gravity magnitude, m/s².
    g_note : str
        Where ``g_norm`` comes from (a comment).

    Raises
    ------
    ExportError
        A figure the model does not give, or ``g_norm`` not finite > 0.
    """
    values = d.values("vins")
    rate = _check_rate(d.rate_hz, "IMU rate")
    if not (isinstance(g_norm, (int, float)) and math.isfinite(g_norm) and g_norm > 0):
        raise ExportError(f"vins: g_norm must be a finite gravity > 0 m/s^2, got {g_norm!r}")
    lines = [OPENCV_YAML_HEADER,
             "# VINS-Fusion / VINS-Mono IMU noise, written by imunoise: put these lines in "
             "place of",
             "# acc_n ... g_norm in your config (the %YAML:1.0 line only in a new file); the "
             "rest of",
             "# the config (imu: 1, imu_topic, cameras, extrinsics, ...) is yours.",
             f"# For an IMU at {rate:g} Hz: VINS takes per-sample standard deviations (it "
             "scales nothing",
             "# by dt), so n = N*sqrt(2*rate) and w = K*sqrt(rate) of the continuous "
             "densities N, K;",
             "# the values are the model's, not inflated."]
    lines += _source_lines(d)
    white = math.sqrt(VINS_WHITE_SCALE * rate)
    walk = math.sqrt(rate)
    rows = (("acc_n", "accelerometer_noise_density", white, "m/s^2", "sqrt(2*rate)"),
            ("gyr_n", "gyroscope_noise_density", white, "rad/s", "sqrt(2*rate)"),
            ("acc_w", "accelerometer_random_walk", walk, "m/s^3", "sqrt(rate)"),
            ("gyr_w", "gyroscope_random_walk", walk, "rad/s^2", "sqrt(rate)"))
    for key, kalibr_key, factor, unit, how in rows:
        lines.append(f"{key}: {_fmt(values[kalibr_key] * factor)}  # [{unit}] = {kalibr_key} "
                     f"{_fmt(values[kalibr_key])} * {how}")
    lines.append(f"g_norm: {g_norm:.8f}  # [m/s^2]{' ' + _comment(g_note) if g_note else ''}")
    return Export("\n".join(lines) + "\n", d.warnings)
