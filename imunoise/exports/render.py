"""``imunoise q --format`` / ``POST /process-noise``: one entry point for every output format."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from imunoise.constants import DEG
from imunoise.errors import InputError
from imunoise.exports.common import ExportError
from imunoise.exports.kfgins import kfgins
from imunoise.exports.matlab import matlab_export
from imunoise.exports.qdoc import q_arrays, q_csv, q_document, to_yaml
from imunoise.exports.vio import (
    ImuDensities,
    imu_densities_from_analysis,
    imu_densities_from_model,
    kalibr,
    openvins,
    vins,
)

#: Output formats of ``imunoise q`` / ``POST /process-noise`` and their media types.
Q_FORMATS: dict[str, str] = {
    "json": "application/json", "yaml": "application/yaml", "csv": "text/csv",
    "kalibr": "application/yaml", "openvins": "application/yaml", "vins": "application/yaml",
    "kfgins": "application/yaml", "matlab": "text/plain", "npz": "application/octet-stream",
}
#: The formats that need the IMU's output rate (default: the recording's, else 1/dt).
RATE_FORMATS: tuple[str, ...] = ("kalibr", "openvins", "vins", "matlab")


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
        What the target format made the writer assume (Kalibr, OpenVINS, VINS, KF-GINS,
        MATLAB), in words.
    """

    payload: bytes
    media_type: str
    warnings: tuple[str, ...] = ()


def _rate_note(rate: float, what: str) -> str:
    return (f"{what}: no IMU rate given; written as 1/dt = {rate:.6g} Hz (the filter step); "
            "pass the IMU's output rate (--imu-rate, imu_rate)")


def _densities(esm: Any, fmt: str, model: Any, analysis: Any, imu_rate: float | None,
               rostopic: str) -> ImuDensities:
    """The one set of Kalibr-style densities of the source, whatever the format."""
    if analysis is not None:
        return imu_densities_from_analysis(analysis, rate_hz=imu_rate, rostopic=rostopic,
                                           label=esm.source or "analysis", target=fmt)
    if model is None:
        raise ExportError(f"{fmt}: the noise model is needed (render_q(model=...))")
    note = None
    rate = imu_rate
    if rate is None:
        rate = 1.0 / esm.dt
        note = _rate_note(rate, "update_rate" if fmt != "vins" else "IMU rate")
    return imu_densities_from_model(model, rate, rostopic=rostopic, rate_note=note,
                                    target=fmt)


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
        The noise model ``esm`` was built from (needed for ``kalibr``, ``openvins`` and
        ``vins`` without ``analysis``).
    analysis : mapping, optional
        The ``imunoise analyze --json`` document when the source is a recording: ``kalibr``,
        ``openvins`` and ``vins`` then take the densities of
        :func:`imu_densities_from_analysis` (the same figures as every other route).
    imu_rate : float, optional
        The IMU's output rate, Hz (Kalibr's ``update_rate``, the rate VINS's values are for,
        imuSensor's ``SampleRate``); default the recording's rate, else 1/dt with a warning.
    rostopic : str
        The IMU topic (Kalibr, OpenVINS).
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
    elif fmt in ("kalibr", "openvins", "vins"):
        d = _densities(esm, fmt, model, analysis, imu_rate, rostopic)
        if fmt == "kalibr":
            out = kalibr(d)
        elif fmt == "openvins":
            out = openvins(d)
        else:
            lat = esm.nominal.latitude / DEG
            out = vins(d, g_norm=esm.nominal.gravity,
                       g_note=f"WGS84 normal gravity at the model's nominal latitude "
                              f"{lat:.4g} deg, h = {esm.nominal.height:g} m: put your site's")
        text, warnings = out.text, out.warnings
    elif fmt == "kfgins":
        out = kfgins(esm)
        text, warnings = out.text, out.warnings
    elif fmt == "matlab":
        note = None
        rate = imu_rate
        if rate is None and isinstance(analysis, dict):
            rate = analysis.get("rate_hz")
        if rate is None:
            rate = 1.0 / esm.dt
            note = _rate_note(rate, "SampleRate")
        out = matlab_export(esm, rate_hz=rate, rate_note=note)
        text, warnings = out.text, out.warnings
    else:
        raise InputError(f"format: expected one of {', '.join(Q_FORMATS)}, got {fmt!r}")
    return Rendered(text.encode("utf-8"), Q_FORMATS[fmt], warnings)


_INNER_LIST = re.compile(r"\[\s+([^\[\]{}]*?)\s+\]")


def dumps_compact(doc: Any) -> str:
    """JSON text, indented, with innermost lists of numbers on one line (compact matrices)."""
    text = json.dumps(doc, indent=1, allow_nan=False, ensure_ascii=False)
    return _INNER_LIST.sub(lambda m: "[" + " ".join(m.group(1).split()) + "]", text)
