"""The ``imunoise:`` block of a KF-GINS configuration (its ``loadConfig`` keys and units)."""

from __future__ import annotations

import math
from typing import Any

from imunoise.constants import DEG, HOUR
from imunoise.exports.common import (
    KFGINS_DEFAULT_CORRTIME_H,
    KFGINS_DEFAULT_SCALE_PPM,
    MILLI_GAL,
    PPM,
    Export,
    ExportError,
)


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
