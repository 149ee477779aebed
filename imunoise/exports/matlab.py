"""MATLAB ``imuSensor`` parameters (``gyroparams``/``accelparams``) as a script."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from imunoise.exports.common import Export, _check_rate, _comment

#: The ``NoiseType`` written for MATLAB: imuSensor's noise bandwidth is SampleRate for
#: "single-sided" and SampleRate/2 for "double-sided" (its default); see :func:`matlab_export`.
MATLAB_NOISE_TYPE: str = "single-sided"


def _matlab_vec(vals: Sequence[float]) -> str:
    return "[" + " ".join(f"{v:.9g}" for v in vals) + "]"


def _matlab_bias(axes: Sequence[Any], rate: float, name: str,
                 warnings: list[str]) -> tuple[list[float], float] | None:
    """(BiasInstability per axis, φ) realising each axis's largest GM term as imuSensor's
    bias-instability filter 1/(1 − φ z⁻¹), or None when no axis has a GM term."""
    tops = [max(ax.gauss_markov, key=lambda g: g.sigma) if ax.gauss_markov else None
            for ax in axes]
    ref = max((g for g in tops if g is not None), key=lambda g: g.sigma, default=None)
    if ref is None:
        return None
    tau = float(ref.tau_c)
    phi = math.exp(-1.0 / (rate * tau))
    drive = math.sqrt(-math.expm1(-2.0 / (rate * tau)))  # √(1 − φ²)
    values = []
    for i, (ax, g) in enumerate(zip(axes, tops, strict=True)):
        label = f"BiasInstability ({name} {'xyz'[i]})"
        if g is None:
            values.append(0.0)
            continue
        values.append(g.sigma * drive)
        if not math.isclose(g.tau_c, tau, rel_tol=1e-9):
            warnings.append(f"{label}: imuSensor has one bias filter per sensor; this axis's "
                            f"Gauss-Markov tau {g.tau_c:.6g} s is written at the {tau:.6g} s "
                            "of the largest term (its sigma is kept)")
        if len(ax.gauss_markov) > 1:
            warnings.append(f"{label}: imuSensor has one bias filter; {len(ax.gauss_markov) - 1}"
                            " smaller Gauss-Markov term(s) of this axis are not generated")
    return values, phi


def matlab_export(esm: Any, *, rate_hz: float | None = None,
                  rate_note: str | None = None) -> Export:
    """MATLAB ``gyroparams`` / ``accelparams`` / ``imuSensor`` calls that generate the model's
    noise (SI units), with every convention stated in the script's comments.

    imuSensor's documented model (mathworks.com/help/nav/ref/gyroparams.html and
    accelparams.html, properties ``NoiseDensity``, ``RandomWalk``, ``NoiseType``,
    ``BiasInstability``, ``BiasInstabilityCoefficients``; imusensor-system-object.html,
    Algorithms) draws, per axis and sample,

    * white noise of std ``NoiseDensity·√B`` and random-walk steps of std ``RandomWalk/√B``,
      with the noise bandwidth B = SampleRate for ``NoiseType`` "single-sided" and
      SampleRate/2 for "double-sided" (the default);
    * a bias-instability term: white noise of std ``BiasInstability`` filtered by
      ``BiasInstabilityCoefficients`` (default ``fractalcoef()``, a 1/f filter; older releases
      a low-pass of denominator [1 −0.5]).

    imunoise's densities are two-sided (package docstring): the per-sample white std is
    N/√Δt = N·√SampleRate and the bias step std K·√Δt, so ``NoiseType`` is written as
    :data:`MATLAB_NOISE_TYPE` and NoiseDensity = N, RandomWalk = K unchanged (with the default
    "double-sided" MATLAB would generate N/√2 and √2·K). ``BiasInstability`` is not a
    Gauss-Markov σ: it is the std of the filter's input. Each axis's largest GM bias term
    (σ, τ) — the bias instability as the filter models it — is written as the AR(1) filter
    ``Denominator [1 −φ]``, φ = exp(−1/(SampleRate·τ)), driven by ``BiasInstability`` =
    σ·√(1 − φ²): a GM of stationary σ and correlation time τ. ``ConstantBias`` is one draw of
    the 1-σ turn-on bias, ``σ .* randn(1, 3)`` (MATLAB adds ConstantBias as a fixed offset).
    ``SampleRate`` = the IMU's output rate. Temperature, misalignment, resolution and range
    are not written (the model has no figures for them; imuSensor's defaults are ideal).

    Parameters
    ----------
    esm : ErrorStateModel
        The built model (its per-axis figures ``esm.sensors``, SI).
    rate_hz : float, optional
        The IMU's output rate (imuSensor's SampleRate), Hz; default 1/dt.
    rate_note : str, optional
        A warning about where the rate came from.
    """
    rate = _check_rate(1.0 / esm.dt if rate_hz is None else rate_hz, "SampleRate")
    warnings: list[str] = [rate_note] if rate_note else []
    s = esm.sensors
    out = [f"% imunoise q: MATLAB imuSensor parameters (SI units) of {_comment(esm.source)}",
           "% Needs gyroparams/accelparams with NoiseType and BiasInstabilityCoefficients (an "
           "older",
           "% release refuses the names rather than generating other noise).",
           f"% NoiseType '{MATLAB_NOISE_TYPE}': white-noise std NoiseDensity*sqrt(SampleRate), "
           "random-walk",
           "%   step std RandomWalk/sqrt(SampleRate) (the default 'double-sided' uses "
           "SampleRate/2)",
           "%   [mathworks.com/help/nav/ref/gyroparams.html, NoiseType]. imunoise's densities "
           "are",
           "%   two-sided (per-sample std N*sqrt(fs), bias step std K/sqrt(fs)): written as "
           "they are.",
           "% BiasInstability is not a Gauss-Markov sigma: imuSensor filters white noise of std",
           "%   BiasInstability by BiasInstabilityCoefficients (default fractalcoef(), a 1/f "
           "filter)",
           "%   [gyroparams, BiasInstabilityCoefficients; imuSensor, Algorithms]. Written: the "
           "model's",
           "%   Gauss-Markov bias (sigma, tau) as Denominator [1 -phi], phi = "
           "exp(-1/(fs*tau)), and",
           "%   BiasInstability = sigma*sqrt(1-phi^2), the per-sample std that drives it.",
           "% ConstantBias: one draw of the 1-sigma turn-on bias (imuSensor adds it as a fixed "
           "offset).",
           "% Not written (no figures in the model): temperature terms, AxesMisalignment, "
           "Resolution,",
           "%   MeasurementRange, AccelerationBias."]
    body = [f"fs = {rate!r};  % Hz, SampleRate: the IMU's output rate"]
    for var, cls, axes, unit, name in (("gyro", "gyroparams", s.gyro, "rad/s", "gyro"),
                                       ("accel", "accelparams", s.accel, "m/s^2", "accel")):
        props = [("NoiseDensity", _matlab_vec([a.white for a in axes])),
                 ("RandomWalk", _matlab_vec([a.random_walk for a in axes])),
                 ("NoiseType", f"'{MATLAB_NOISE_TYPE}'")]
        units = [f"NoiseDensity ({unit})/sqrt(Hz)", f"RandomWalk ({unit})*sqrt(Hz)"]
        bias = _matlab_bias(axes, rate, name, warnings)
        if bias is not None:
            values, phi = bias
            props += [("BiasInstability", _matlab_vec(values)),
                      ("BiasInstabilityCoefficients",
                       f"struct('Numerator', 1, 'Denominator', [1 {-phi!r}])")]
            units.append(f"BiasInstability {unit} (driving std)")
        if any(a.turn_on_bias for a in axes):
            props.append(("ConstantBias",
                          _matlab_vec([a.turn_on_bias or 0.0 for a in axes]) + " .* randn(1, 3)"))
            units.append(f"ConstantBias {unit}")
        body.append(f"% {var}: " + ", ".join(units))
        call = ", ...\n    ".join(f"'{k}', {v}" for k, v in props)
        body.append(f"{var} = {cls}({call});")
    body.append("imu = imuSensor('accel-gyro', 'SampleRate', fs, 'Gyroscope', gyro, "
                "'Accelerometer', accel);")
    out += [f"% note: {_comment(w)}" for w in dict.fromkeys(warnings)]
    return Export("\n".join(out + body) + "\n", tuple(dict.fromkeys(warnings)))


def matlab(esm: Any, rate_hz: float | None = None) -> str:
    """The text of :func:`matlab_export` (its warnings are comments in it)."""
    return matlab_export(esm, rate_hz=rate_hz).text
