"""The process-noise documents of ``imunoise q``: the JSON/YAML document, CSV and arrays."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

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
