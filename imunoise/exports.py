"""Writers of noise parameters in other tools' formats (pure: they return text).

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
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from imunoise.constants import DEG, HOUR
from imunoise.errors import InputError

__all__ = [
    "KALIBR_K_BOUND_SIGMAS",
    "KFGINS_DEFAULT_CORRTIME_H",
    "KFGINS_DEFAULT_SCALE_PPM",
    "Export",
    "ExportError",
    "Rendered",
    "SensorDensities",
    "check_rostopic",
    "dumps_compact",
    "kalibr_from_analysis",
    "kalibr_from_model",
    "kfgins",
    "matlab",
    "q_arrays",
    "q_csv",
    "q_document",
    "render_q",
    "to_yaml",
]

#: One milligal, m/s² (KF-GINS's accelerometer bias unit).
MILLI_GAL: float = 1e-5
#: One part per million.
PPM: float = 1e-6


@dataclass(frozen=True)
class SensorDensities:
    """Continuous white-noise and random-walk densities of one sensor's axes.

    Attributes
    ----------
    white : sequence of float
        N per axis: rad/s/√Hz (gyro) or m/s²/√Hz (accel).
    random_walk : sequence of float
        K per axis: rad/s²/√Hz (gyro) or m/s³/√Hz (accel).
    """

    white: Sequence[float]
    random_walk: Sequence[float]


def _fmt(v: float) -> str:
    return f"{v:.6e}"


class ExportError(InputError):
    """A model cannot be written in a form the target program accepts (names the figure)."""


@dataclass(frozen=True)
class Export:
    """A document for another program and what had to be assumed to write it.

    Attributes
    ----------
    text : str
        The document (UTF-8 text; the warnings are in it as comments too).
    warnings : tuple of str
        Each assumption or substitution, in words (also printed by the CLI).
    """

    text: str
    warnings: tuple[str, ...] = ()


#: A random walk the data do not resolve (five-term fit K = 0) is written to Kalibr as this many
#: standard errors of the fit, K_std: its one-sided ~97.7 % upper bound (Kalibr refuses 0).
KALIBR_K_BOUND_SIGMAS: float = 2.0
#: Scale-factor σ written to KF-GINS when the source states none, ppm. KF-GINS's example
#: configuration uses 300 ppm for a tactical-grade IMU; MEMS datasheets state 0.1 % to a few %,
#: so 1000 ppm is a deliberately loose prior (the filter can still estimate the scale factor).
KFGINS_DEFAULT_SCALE_PPM: float = 1000.0
#: KF-GINS's single correlation time when the model has no Gauss-Markov term, h (the value of
#: its example configuration); a random walk K is then written as the GM of the same driving
#: PSD, σ = K·√(τ/2).
KFGINS_DEFAULT_CORRTIME_H: float = 4.0

_ROSTOPIC = re.compile(r"^[~/]?[A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z][A-Za-z0-9_]*)*$")


def check_rostopic(topic: str, what: str = "rostopic") -> str:
    """A ROS graph resource name (``/imu0``, ``imu/data``), else :class:`ExportError`."""
    if not isinstance(topic, str) or len(topic) > 200 or not _ROSTOPIC.match(topic):
        raise ExportError(f"{what}: {topic!r} is not a ROS topic name (letters, digits, '_' "
                          "and '/' separators, each part starting with a letter, e.g. "
                          "/imu0 or /imu/data)")
    return topic


def _check_rate(rate_hz: float, what: str = "update_rate") -> float:
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ExportError(f"{what}: the IMU rate must be a finite number of Hz > 0 (Kalibr "
                          f"refuses update_rate <= 0), got {rate_hz!r}")
    return float(rate_hz)


def _kalibr_text(gyro: SensorDensities, accel: SensorDensities, rate_hz: float, rostopic: str,
                 source: str, warnings: Sequence[str]) -> str:
    """The imu.yaml text; every written figure is checked against Kalibr's reader first."""
    values = {
        "accelerometer_noise_density": max(accel.white, default=0.0),
        "accelerometer_random_walk": max(accel.random_walk, default=0.0),
        "gyroscope_noise_density": max(gyro.white, default=0.0),
        "gyroscope_random_walk": max(gyro.random_walk, default=0.0),
    }
    for key, v in values.items():
        if not (math.isfinite(v) and v > 0.0):
            raise ExportError(f"kalibr: {key} would be {v!r}; Kalibr refuses values <= 0 "
                              "(kalibr_common/ConfigReader.py, ImuParameters) and the model "
                              "gives no figure for it")
    units = {"accelerometer_noise_density": "m/s^2/sqrt(Hz)",
             "accelerometer_random_walk": "m/s^3/sqrt(Hz)",
             "gyroscope_noise_density": "rad/s/sqrt(Hz)",
             "gyroscope_random_walk": "rad/s^2/sqrt(Hz)"}
    lines = ["# Kalibr IMU noise model (continuous time), written by imunoise"]
    if source:
        lines.append(f"# source: {source}")
    for label, sens in (("gyroscope", gyro), ("accelerometer", accel)):
        lines.append(f"# {label} per axis: noise density {[_fmt(v) for v in sens.white]}, "
                     f"random walk {[_fmt(v) for v in sens.random_walk]}")
    lines += [f"# note: {w}" for w in warnings]
    lines += [f"{key}: {_fmt(v)}  # [{units[key]}]" for key, v in values.items()]
    lines += [f"rostopic: {json.dumps(check_rostopic(rostopic))}",
              f"update_rate: {_check_rate(rate_hz)!r}  # [Hz]"]
    return "\n".join(lines) + "\n"


def _gm_random_walk(gms: Sequence[Any]) -> float:
    """The random-walk density of the same driving PSD as GM terms, √(Σ 2σ²/τ_c), unit/√s.

    A bias random walk of this density bounds the variance growth of the GM bias at every
    horizon t (σ²(1 − e^(−2t/τ)) ≤ (2σ²/τ)·t), so a filter using it is never overconfident
    about the bias drift.
    """
    return math.sqrt(sum(2.0 * g.sigma**2 / g.tau_c for g in gms))


def kalibr_from_model(model: Any, rate_hz: float, *, rostopic: str = "/imu0",
                      rate_note: str | None = None) -> Export:
    """Kalibr ``imu.yaml`` of a noise model (a datasheet or a spec).

    Parameters
    ----------
    model : imunoise.noise.models.NoiseModel
        The sensors' per-axis figures (SI).
    rate_hz : float
        The IMU's output rate (Kalibr's ``update_rate``), Hz; also the rate at which a
        quantization term is folded into the white noise.
    rostopic : str
        The IMU topic Kalibr reads.
    rate_note : str, optional
        A warning about where ``rate_hz`` came from (written with the others).

    Returns
    -------
    Export
        noise density = the filter's white density (N with the quantization equivalent);
        random walk = K where given, else the random-walk equivalent of the Gauss-Markov bias
        terms (:func:`_gm_random_walk`, which include the bias instability's), with a warning.

    Raises
    ------
    ExportError
        A sensor without a white-noise figure, or with neither a random walk nor any bias
        term (bias instability or Gauss-Markov): Kalibr refuses 0.
    """
    from imunoise.noise.discrete import sensor_terms

    check_rostopic(rostopic)
    rate = _check_rate(rate_hz)
    accel_terms, gyro_terms = sensor_terms(model, rate, "ignore")
    warnings: list[str] = [rate_note] if rate_note else []
    sens: dict[str, SensorDensities] = {}
    for name, key, terms in (("gyro", "gyroscope", gyro_terms),
                             ("accel", "accelerometer", accel_terms)):
        white, walk = [], []
        for ax, t in enumerate(terms):
            white.append(t.white)
            if t.random_walk > 0:
                walk.append(t.random_walk)
            elif t.gauss_markov:
                k = _gm_random_walk(t.gauss_markov)
                walk.append(k)
                warnings.append(f"{key}_random_walk ({name} {'xyz'[ax]}): no random-walk "
                                f"figure; written as the random walk of the same driving PSD "
                                f"as its Gauss-Markov bias terms, sqrt(sum 2 sigma^2/tau) = "
                                f"{_fmt(k)} (bounds the bias drift at every horizon)")
            else:
                raise ExportError(f"kalibr: {key}_random_walk: the {name} {'xyz'[ax]} axis has "
                                  "no random walk, bias instability or Gauss-Markov term; "
                                  "Kalibr refuses 0 — give the bias figures in the source")
            warnings += [f"{name} {'xyz'[ax]}: {n}" for n in t.notes]
        sens[name] = SensorDensities(white, walk)
    text = _kalibr_text(sens["gyro"], sens["accel"], rate, rostopic, model.source,
                        list(dict.fromkeys(warnings)))
    return Export(text, tuple(dict.fromkeys(warnings)))


def kalibr_from_analysis(doc: Any, *, rate_hz: float | None = None,
                         rostopic: str = "/imu0", label: str = "analysis") -> Export:
    """Kalibr ``imu.yaml`` of a recording, from its ``imunoise analyze --json`` document.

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
        Kalibr's ``update_rate``, Hz; default the recording's rate.
    rostopic : str
        The IMU topic Kalibr reads.
    label : str
        The document's name in error messages.

    Raises
    ------
    ExportError
        No gyro or accel channel, a channel without N, or a K that nothing bounds.
    """
    check_rostopic(rostopic)
    chans = doc.get("channels") if isinstance(doc, dict) else None
    if not isinstance(chans, dict):
        raise ExportError(f"{label}: not an imunoise analyze document (no 'channels')")
    rate = _check_rate(doc.get("rate_hz") if rate_hz is None else rate_hz,
                       "update_rate (the recording's rate_hz)" if rate_hz is None else
                       "update_rate")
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
                              "Kalibr refuses a noise density <= 0")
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
                raise ExportError(f"{label}: channel {name!r}: {key}: the analysis resolves "
                                  "no random walk and gives no bound for it; Kalibr refuses 0")
        sens[kind][0].append(float(n))
        sens[kind][1].append(walk)
    if not sens["gyro"][0] or not sens["accel"][0]:
        missing = [s for s in ("gyro", "accel") if not sens[s][0]]
        raise ExportError(f"{label}: no {' or '.join(missing)} channel; Kalibr needs both "
                          "the gyroscope and the accelerometer figures")
    text = _kalibr_text(SensorDensities(*sens["gyro"]), SensorDensities(*sens["accel"]), rate,
                        rostopic, f"imunoise analyze {doc.get('source', label)}", warnings)
    return Export(text, tuple(warnings))


# --------------------------------------------------------------------------------------------
# process-noise documents (imunoise q)


def _axis_dict(ax: Any) -> dict[str, Any]:
    return {
        "N": ax.white, "B": ax.bias_instability, "K": ax.random_walk,
        "turn_on_bias": ax.turn_on_bias, "scale_factor": ax.scale_factor,
        "sigma_d": ax.sigma_d, "sigma_bd": ax.sigma_bd,
        "gauss_markov": [{"sigma": g.sigma, "tau_c": g.tau_c, "phi": g.phi, "q_d": g.q_d}
                         for g in ax.gauss_markov],
    }


def _largest(axes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One value per key: the largest over the axes (None stays None if all are None)."""
    out: dict[str, Any] = {}
    for key in ("N", "B", "K", "turn_on_bias", "scale_factor", "sigma_d", "sigma_bd"):
        vals = [a[key] for a in axes if a[key] is not None]
        out[key] = max(vals) if vals else None
    out["gauss_markov"] = max((a["gauss_markov"] for a in axes),
                              key=lambda g: sum(x["sigma"] for x in g))
    return out


def q_document(esm: Any) -> dict[str, Any]:
    """The ``imunoise q`` JSON document of an :class:`~imunoise.nav.error_model.ErrorStateModel`.

    ``sensors.gyro`` / ``sensors.accel`` hold N, B, K, turn_on_bias (None where the source
    gives none), sigma_d = N/√dt, sigma_bd = K·√dt and the GM list (sigma, tau_c, phi, q_d),
    SI; for a sensor whose axes differ they are the largest over the axes, and ``axes`` holds
    the three per-axis blocks.
    """
    doc = {k: v for k, v in esm.to_dict().items() if k != "sensors"}
    sensors: dict[str, Any] = {}
    for name in ("gyro", "accel"):
        axes = [_axis_dict(a) for a in getattr(esm.sensors, name)]
        block = _largest(axes)
        block["isotropic"] = bool(getattr(esm.sensors, f"{name}_isotropic"))
        block["axes"] = axes
        sensors[name] = block
    doc["sensors"] = sensors
    return doc


def _yaml_scalar(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else (".nan" if v != v else
                                                 (".inf" if v > 0 else "-.inf"))
    if isinstance(v, int):
        return str(v)
    s = str(v)
    return json.dumps(s, ensure_ascii=False)


def to_yaml(doc: Any, indent: int = 0) -> str:
    """A small YAML emitter for JSON-like documents (dicts, lists, numbers, strings, None).

    Lists of scalars are written in flow style (``[1.0, 2.0]``) so that matrices stay compact.
    """
    pad = " " * indent
    lines: list[str] = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            key = json.dumps(str(k), ensure_ascii=False) if not str(k).isidentifier() else k
            if isinstance(v, (dict, list)) and v and not _flat(v):
                lines.append(f"{pad}{key}:")
                lines.append(to_yaml(v, indent + 2).rstrip("\n"))
            else:
                lines.append(f"{pad}{key}: {_flow(v)}")
    elif isinstance(doc, list):
        for v in doc:
            if isinstance(v, (dict, list)) and v and not _flat(v):
                inner = to_yaml(v, indent + 2).lstrip()
                lines.append(f"{pad}- {inner.rstrip()}")
            else:
                lines.append(f"{pad}- {_flow(v)}")
    else:
        lines.append(pad + _yaml_scalar(doc))
    return "\n".join(lines) + "\n"


def _flat(v: Any) -> bool:
    return isinstance(v, list) and all(not isinstance(x, (dict, list)) or _flat(x) for x in v)


def _flow(v: Any) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_flow(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_flow(x)}" for k, x in v.items()) + "}"
    return _yaml_scalar(v)


def q_csv(esm: Any) -> str:
    """The matrices of an error-state model as CSV sections (``# NAME`` then rows)."""
    out = [f"# imunoise q: layout {esm.layout}, dt {esm.dt!r} s",
           "# states," + ",".join(esm.states)]
    for name in ("F", "G", "Qc", "Phi", "Qd", "P0"):
        mat = np.asarray(getattr(esm, name))
        out.append(f"# {name} {mat.shape[0]}x{mat.shape[1]}")
        out += [",".join(repr(float(v)) for v in row) for row in mat]
    return "\n".join(out) + "\n"


def q_arrays(esm: Any) -> dict[str, np.ndarray]:
    """Arrays for ``numpy.savez`` (no object arrays: states as a unicode array)."""
    arrays = {name: np.asarray(getattr(esm, name)) for name in ("F", "G", "Qc", "Phi", "Qd",
                                                                 "P0")}
    arrays["states"] = np.asarray(esm.states, dtype=str)
    arrays["dt"] = np.asarray(esm.dt)
    return arrays


def kfgins(esm: Any) -> Export:
    """The ``imunoise:`` block of KF-GINS's YAML configuration, in KF-GINS's units.

    KF-GINS (``loadConfig`` in ``src/kf_gins.cpp``) reads ``arw, vrw, gbstd, abstd, gsstd,
    asstd`` each as a list of three numbers (x, y, z) and ``corrtime`` as one number; it models
    every bias and scale factor as a first-order GM process of that σ and that one correlation
    time. Written per axis: ARW (deg/√h) and VRW (m/s/√h); the stationary σ of the largest GM
    bias term (deg/h, mGal), or — for an axis whose bias is a random walk K only — the GM of
    the same driving PSD, σ = K·√(τ/2); the scale-factor σ (ppm); ``corrtime`` (h) = the
    correlation time of the largest gyro GM term (else the accel's, else
    :data:`KFGINS_DEFAULT_CORRTIME_H`). An unknown scale factor is written as
    :data:`KFGINS_DEFAULT_SCALE_PPM` with a warning.

    Raises
    ------
    ExportError
        An axis with no white noise, or whose bias has no figure at all (no GM term, bias
        instability or random walk): KF-GINS would need an invented number.
    """
    s = esm.sensors
    warnings: list[str] = []
    gms = {name: [max(ax.gauss_markov, key=lambda m: m.sigma) if ax.gauss_markov else None
                  for ax in getattr(s, name)] for name in ("gyro", "accel")}
    tops = {name: max((g for g in gms[name] if g is not None), key=lambda m: m.sigma,
                      default=None) for name in ("gyro", "accel")}
    if tops["gyro"] is not None:
        tau = tops["gyro"].tau_c
    elif tops["accel"] is not None:
        tau = tops["accel"].tau_c
    else:
        tau = KFGINS_DEFAULT_CORRTIME_H * HOUR
        warnings.append(f"corrtime: the model has no Gauss-Markov bias term; written as "
                        f"{KFGINS_DEFAULT_CORRTIME_H:g} h (KF-GINS's example configuration)")
    if tops["gyro"] is not None and tops["accel"] is not None \
            and not 0.5 <= tops["accel"].tau_c / tops["gyro"].tau_c <= 2.0:
        warnings.append(f"corrtime: KF-GINS has one correlation time; the gyro's "
                        f"{tops['gyro'].tau_c / HOUR:.4g} h is written, the accel's is "
                        f"{tops['accel'].tau_c / HOUR:.4g} h")
    rows: dict[str, list[float]] = {}
    for name, bias_key, bias_unit, sf_key in (("gyro", "gbstd", HOUR / DEG, "gsstd"),
                                              ("accel", "abstd", 1.0 / MILLI_GAL, "asstd")):
        axes = getattr(s, name)
        noise_key = "arw" if name == "gyro" else "vrw"
        scale = math.sqrt(HOUR) / (DEG if name == "gyro" else 1.0)
        rows[noise_key] = [ax.white * scale for ax in axes]
        bias, sf = [], []
        for i, ax in enumerate(axes):
            label = f"{bias_key} ({name} {'xyz'[i]})"
            if not ax.white > 0:
                raise ExportError(f"kfgins: {noise_key} ({name} {'xyz'[i]}): the model has no "
                                  "white-noise figure")
            g = gms[name][i]
            if g is not None:
                bias.append(g.sigma * bias_unit)
            elif ax.random_walk > 0:
                bias.append(ax.random_walk * math.sqrt(tau / 2.0) * bias_unit)
                warnings.append(f"{label}: a random-walk bias; written as the GM of the same "
                                f"driving PSD at corrtime, sigma = K sqrt(tau/2)")
            else:
                raise ExportError(f"kfgins: {label}: the model has no bias figure (bias "
                                  "instability, random walk or Gauss-Markov term); KF-GINS "
                                  "needs one")
            if ax.scale_factor is not None and ax.scale_factor > 0:
                sf.append(ax.scale_factor / PPM)
            else:
                sf.append(KFGINS_DEFAULT_SCALE_PPM)
        if any(ax.scale_factor is None or not ax.scale_factor > 0 for ax in axes):
            warnings.append(f"{sf_key}: no {name} scale-factor figure in the source; written "
                            f"as {KFGINS_DEFAULT_SCALE_PPM:g} ppm (a loose prior: replace it "
                            "with the datasheet's figure)")
        rows[bias_key], rows[sf_key] = bias, sf
    units = {"arw": "deg/sqrt(h)", "vrw": "m/s/sqrt(h)", "gbstd": "deg/h", "abstd": "mGal",
             "gsstd": "ppm", "asstd": "ppm"}
    lines = [f"# KF-GINS IMU noise block (x, y, z), written by imunoise from {esm.source}"]
    lines += [f"# note: {w}" for w in warnings]
    lines.append("imunoise:")
    for key in ("arw", "vrw", "gbstd", "abstd", "gsstd", "asstd"):
        vals = rows[key]
        if len(vals) != 3 or not all(math.isfinite(v) and v > 0 for v in vals):
            raise ExportError(f"kfgins: {key}: expected three finite values > 0, got {vals}")
        lines.append(f"  {key}: [{', '.join(f'{v:.6g}' for v in vals)}]      # [{units[key]}]")
    lines.append(f"  corrtime: {tau / HOUR:.6g}      # [h]")
    return Export("\n".join(lines) + "\n", tuple(warnings))


def matlab(esm: Any) -> str:
    """MATLAB ``gyroparams`` / ``accelparams`` constructor calls for imuSensor (SI units).

    NoiseDensity = N, BiasInstability = B, RandomWalk = K (per axis), ConstantBias = the
    turn-on bias where known (MATLAB adds it as a fixed offset: use it for simulation).
    """
    s = esm.sensors

    def vec(vals: Sequence[float | None]) -> str:
        return "[" + " ".join(f"{(v or 0.0):.6g}" for v in vals) + "]"

    out = []
    for var, cls, axes in (("gyro", "gyroparams", s.gyro), ("accel", "accelparams", s.accel)):
        out.append(
            f"{var} = {cls}('NoiseDensity', {vec([a.white for a in axes])}, "
            f"'BiasInstability', {vec([a.bias_instability for a in axes])}, "
            f"'RandomWalk', {vec([a.random_walk for a in axes])}, "
            f"'ConstantBias', {vec([a.turn_on_bias for a in axes])});")
    out.append("imu = imuSensor('accel-gyro', 'Gyroscope', gyro, 'Accelerometer', accel);")
    return "% imunoise q: MATLAB Navigation Toolbox imuSensor parameters (SI)\n" + \
        "\n".join(out) + "\n"


#: Output formats of ``imunoise q`` / ``POST /process-noise`` and their media types.
Q_FORMATS: dict[str, str] = {
    "json": "application/json", "yaml": "application/yaml", "csv": "text/csv",
    "kalibr": "application/yaml", "kfgins": "application/yaml", "matlab": "text/plain",
    "npz": "application/octet-stream",
}


@dataclass(frozen=True)
class Rendered:
    """``imunoise q`` output in one format.

    Attributes
    ----------
    payload : bytes
        The document (UTF-8 text, or npz bytes).
    media_type : str
        Its media type (:data:`Q_FORMATS`).
    warnings : tuple of str
        What the target format made the writer assume (Kalibr, KF-GINS), in words.
    """

    payload: bytes
    media_type: str
    warnings: tuple[str, ...] = ()


def render_q(esm: Any, fmt: str, *, model: Any = None, analysis: Any = None,
             imu_rate: float | None = None, rostopic: str = "/imu0") -> Rendered:
    """An error-state model in one of :data:`Q_FORMATS`.

    Parameters
    ----------
    esm : ErrorStateModel
        The built model.
    fmt : str
        One of :data:`Q_FORMATS`.
    model : NoiseModel, optional
        The noise model ``esm`` was built from (needed for ``kalibr`` without ``analysis``).
    analysis : mapping, optional
        The ``imunoise analyze --json`` document when the source is a recording: ``kalibr``
        is then :func:`kalibr_from_analysis` (the same document as every other route).
    imu_rate : float, optional
        The IMU's output rate, Hz (Kalibr's ``update_rate``); default the recording's rate,
        else 1/dt with a warning.
    rostopic : str
        Kalibr's IMU topic.
    """
    warnings: tuple[str, ...] = ()
    if fmt == "npz":
        import io

        buf = io.BytesIO()
        np.savez(buf, **q_arrays(esm))  # type: ignore[arg-type]
        return Rendered(buf.getvalue(), Q_FORMATS[fmt])
    if fmt == "json":
        text = dumps_compact(q_document(esm)) + "\n"
    elif fmt == "yaml":
        text = to_yaml(q_document(esm))
    elif fmt == "csv":
        text = q_csv(esm)
    elif fmt == "kalibr":
        if analysis is not None:
            out = kalibr_from_analysis(analysis, rate_hz=imu_rate, rostopic=rostopic,
                                       label=esm.source or "analysis")
        else:
            if model is None:
                raise ExportError("kalibr: the noise model is needed (render_q(model=...))")
            note = None
            rate = imu_rate
            if rate is None:
                rate = 1.0 / esm.dt
                note = (f"update_rate: no IMU rate given; written as 1/dt = {rate:.6g} Hz (the "
                        "filter step); pass the IMU's output rate (--imu-rate, imu_rate)")
            out = kalibr_from_model(model, rate, rostopic=rostopic, rate_note=note)
        text, warnings = out.text, out.warnings
    elif fmt == "kfgins":
        out = kfgins(esm)
        text, warnings = out.text, out.warnings
    elif fmt == "matlab":
        text = matlab(esm)
    else:
        raise InputError(f"format: expected one of {', '.join(Q_FORMATS)}, got {fmt!r}")
    return Rendered(text.encode("utf-8"), Q_FORMATS[fmt], warnings)


_INNER_LIST = re.compile(r"\[\s+([^\[\]{}]*?)\s+\]")


def dumps_compact(doc: Any) -> str:
    """JSON text, indented, with innermost lists of numbers on one line (compact matrices)."""
    text = json.dumps(doc, indent=1, allow_nan=False, ensure_ascii=False)
    return _INNER_LIST.sub(lambda m: "[" + " ".join(m.group(1).split()) + "]", text)
