"""Writers of noise parameters in other tools' formats (pure: they return text).

* :func:`to_kalibr` — Kalibr's ``imu.yaml``: continuous-time densities as Kalibr defines them
  (github.com/ethz-asl/kalibr/wiki/IMU-Noise-Model): ``gyroscope_noise_density`` σ_g in
  rad/s/√Hz (= our N), ``gyroscope_random_walk`` σ_bg in rad/s²/√Hz (= our K),
  ``accelerometer_noise_density`` in m/s²/√Hz, ``accelerometer_random_walk`` in m/s³/√Hz,
  ``update_rate`` in Hz. Kalibr takes one number per sensor: the largest of the three axes is
  written (conservative), and the per-axis values go in a comment.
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

__all__ = [
    "SensorDensities",
    "dumps_compact",
    "kfgins",
    "matlab",
    "q_arrays",
    "q_csv",
    "q_document",
    "q_kalibr",
    "render_q",
    "to_kalibr",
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


def to_kalibr(gyro: SensorDensities, accel: SensorDensities, rate_hz: float,
              rostopic: str = "/imu0", source: str = "") -> str:
    """Kalibr ``imu.yaml`` text.

    Parameters
    ----------
    gyro, accel : SensorDensities
        Per-axis densities (SI); missing axes may be empty (the key is then 0 with a comment).
    rate_hz : float
        IMU update rate, Hz.
    rostopic : str
        The topic Kalibr reads.
    source : str
        Where the values come from (written as a comment).
    """
    lines = ["# Kalibr IMU noise model (continuous time), written by imunoise"]
    if source:
        lines.append(f"# source: {source}")
    for label, sens in (("gyroscope", gyro), ("accelerometer", accel)):
        lines.append(f"# {label} per axis: noise density {[_fmt(v) for v in sens.white]}, "
                     f"random walk {[_fmt(v) for v in sens.random_walk]}")
    lines += [
        f"accelerometer_noise_density: {_fmt(max(accel.white, default=0.0))}  # [m/s^2/sqrt(Hz)]",
        f"accelerometer_random_walk: {_fmt(max(accel.random_walk, default=0.0))}  "
        f"# [m/s^3/sqrt(Hz)]",
        f"gyroscope_noise_density: {_fmt(max(gyro.white, default=0.0))}  # [rad/s/sqrt(Hz)]",
        f"gyroscope_random_walk: {_fmt(max(gyro.random_walk, default=0.0))}  "
        f"# [rad/s^2/sqrt(Hz)]",
        f"rostopic: {rostopic}",
        f"update_rate: {rate_hz:.6g}  # [Hz]",
    ]
    return "\n".join(lines) + "\n"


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


def q_kalibr(esm: Any, rate_hz: float | None = None) -> str:
    """Kalibr imu.yaml from an error-state model's sensors (continuous N and K)."""
    s = esm.sensors
    return to_kalibr(SensorDensities([a.white for a in s.gyro], [a.random_walk for a in s.gyro]),
                     SensorDensities([a.white for a in s.accel],
                                     [a.random_walk for a in s.accel]),
                     rate_hz if rate_hz is not None else 1.0 / esm.dt, source=esm.source)


def kfgins(esm: Any) -> str:
    """The ``imunoise:`` block of KF-GINS's YAML configuration, in KF-GINS's units.

    KF-GINS models each bias and scale factor as a first-order GM process of std ``gbstd`` /
    ``abstd`` / ``gsstd`` / ``asstd`` and one correlation time ``corrtime``: we write the ARW
    (°/√h) and VRW (m/s/√h), the stationary σ of the largest GM bias term (°/h, mGal) with its
    correlation time (h), and the scale-factor σ (ppm). A quantity the model lacks is written
    as a comment, never as an invented number.
    """
    s = esm.sensors
    g = max(s.gyro, key=lambda a: a.white)
    a = max(s.accel, key=lambda a: a.white)
    lines = ["imunoise:", f"    arw: {g.white * math.sqrt(HOUR) / DEG:.6g}      # [deg/sqrt(h)]",
             f"    vrw: {a.white * math.sqrt(HOUR):.6g}      # [m/s/sqrt(h)]"]
    gms_g = [m for ax in s.gyro for m in ax.gauss_markov]
    gms_a = [m for ax in s.accel for m in ax.gauss_markov]
    taus = []
    if gms_g:
        top = max(gms_g, key=lambda m: m.sigma)
        lines.append(f"    gbstd: {top.sigma * HOUR / DEG:.6g}      # [deg/h]")
        taus.append(top.tau_c)
    else:
        lines.append("    # gbstd: the model has no Gauss-Markov gyro bias")
    if gms_a:
        top = max(gms_a, key=lambda m: m.sigma)
        lines.append(f"    abstd: {top.sigma / MILLI_GAL:.6g}      # [mGal]")
        taus.append(top.tau_c)
    else:
        lines.append("    # abstd: the model has no Gauss-Markov accel bias")
    for label, axes in (("gsstd", s.gyro), ("asstd", s.accel)):
        sf = [ax.scale_factor for ax in axes if ax.scale_factor is not None]
        if sf:
            lines.append(f"    {label}: {max(sf) / PPM:.6g}      # [ppm]")
        else:
            lines.append(f"    # {label}: no scale-factor figure in the source")
    if taus:
        lines.append(f"    corrtime: {max(taus) / HOUR:.6g}      # [h]")
    return "\n".join(lines) + "\n"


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


def render_q(esm: Any, fmt: str) -> bytes:
    """An error-state model in one of :data:`Q_FORMATS` (UTF-8 text, or npz bytes)."""
    if fmt == "npz":
        import io

        buf = io.BytesIO()
        np.savez(buf, **q_arrays(esm))  # type: ignore[arg-type]
        return buf.getvalue()
    if fmt == "json":
        text = dumps_compact(q_document(esm)) + "\n"
    elif fmt == "yaml":
        text = to_yaml(q_document(esm))
    elif fmt == "csv":
        text = q_csv(esm)
    elif fmt == "kalibr":
        text = q_kalibr(esm)
    elif fmt == "kfgins":
        text = kfgins(esm)
    elif fmt == "matlab":
        text = matlab(esm)
    else:
        from imunoise.errors import InputError

        raise InputError(f"format: expected one of {', '.join(Q_FORMATS)}, got {fmt!r}")
    return text.encode("utf-8")


_INNER_LIST = re.compile(r"\[\s+([^\[\]{}]*?)\s+\]")


def dumps_compact(doc: Any) -> str:
    """JSON text, indented, with innermost lists of numbers on one line (compact matrices)."""
    text = json.dumps(doc, indent=1, allow_nan=False, ensure_ascii=False)
    return _INNER_LIST.sub(lambda m: "[" + " ".join(m.group(1).split()) + "]", text)
