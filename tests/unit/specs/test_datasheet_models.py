"""Every bundled datasheet → noise model: the model's Allan deviation, computed by an independent
numerical integral of its PSD, reproduces the printed figures it came from.

IEEE Std 952-1997 eq. C.2 (two-sided PSD, :mod:`imunoise.noise.models`):
σ²(τ) = 4 ∫₀^∞ S(f) sin⁴(πfτ)/(πfτ)² df. The printed ARW/VRW (or noise density) is the −½ line
at τ = 1 s; the printed in-run bias stability is the flat floor sqrt(2 ln2/π)·B ≈ 0.664·B (or B
itself for sheets that print the PSD coefficient, ``definition = "psd-coefficient"``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache

import numpy as np
import pytest

from imunoise.nav import error_model as process_noise
from imunoise.noise.models import AxisNoise, GaussMarkov, gauss_markov_avar
from imunoise.specs import datasheet

NAMES = datasheet.names()
COLUMNS = ("typ", "nom", "max", "unspecified")  # to_noise_model's default preference
#: sqrt(2 ln 2 / π), by hand: the IEEE flicker floor per unit B (IEEE 952 C.1.3).
FLOOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
#: Relative accuracy of the quadrature below, measured against the closed forms N²/τ,
#: (2 ln2/π)B², K²τ/3 and the GM formula: ≤ 1.6e-11 (test_quadrature_against_closed_forms).
QUAD_TOL = 1e-9


def _avar_numeric(psd: Callable[[np.ndarray], np.ndarray], tau: float) -> float:
    """σ²(τ) = 4∫₀^∞ S(f) sin⁴(πfτ)/(πfτ)² df, with x = πfτ: (4/(πτ)) ∫₀^∞ S(x/πτ) sin⁴x/x² dx.

    [0, X = 2000π]: 20-point Gauss-Legendre on [0, π] split geometrically down to 2⁻⁴⁰π, then
    on every period [kπ, (k+1)π] of sin⁴ (the integrand is analytic there for white, flicker,
    random-walk and GM spectra: S·sin⁴x/x² ~ x²S near 0).
    [X, ∞): sin⁴x = 3/8 − cos(2x)/2 + cos(4x)/8; the smooth part (3/8)∫ S/x² by Gauss-Legendre
    in u = ln(x/X); the oscillating parts integrate by parts to O(g′(X)) ≈ 1e-12 relative
    (sin 2X = sin 4X = 0) and are dropped."""
    nodes, weights = np.polynomial.legendre.leggauss(20)
    # panels: [0, π] split geometrically (resolves a GM corner at x ≪ 1), then every period
    edges = math.pi * np.concatenate([[0.0], 2.0 ** np.arange(-40.0, 1.0), np.arange(2, 2001)])
    a, h = edges[:-1, None], np.diff(edges)[:, None]
    x = a + 0.5 * h * (nodes + 1.0)
    wx = 0.5 * h * weights
    head = np.sum(wx * psd(x.ravel() / (math.pi * tau)).reshape(x.shape)
                  * np.sin(x) ** 4 / x**2)
    big = 2000 * math.pi
    u = (np.arange(40)[:, None] + 0.5 * (nodes + 1.0)).ravel()  # u in [0, 40]
    wu = np.tile(0.5 * weights, 40)
    xt = big * np.exp(u)
    tail = 0.375 * np.sum(wu * psd(xt / (math.pi * tau)) / xt)  # dx/x² = du/x
    return float(4.0 / (math.pi * tau) * (head + tail))


@cache
def _adev(axis: AxisNoise, tau: float) -> float:
    return math.sqrt(_avar_numeric(axis.psd, tau))


def test_quadrature_against_closed_forms() -> None:
    """The integral itself on single terms with known AVAR (IEEE 952 C.1): white N²/τ, flicker
    (2 ln2/π)B² at every τ, random walk K²τ/3, Gauss-Markov (models.gauss_markov_avar)."""
    worst = 0.0
    for tau in (0.3, 1.0, 100.0):
        for axis, want in [
            (AxisNoise("gyro", white=2e-4), 4e-8 / tau),
            (AxisNoise("gyro", bias_instability=3e-5), FLOOR**2 * 9e-10),
            (AxisNoise("gyro", random_walk=5e-6), 25e-12 * tau / 3.0),
        ]:
            worst = max(worst, abs(_avar_numeric(axis.psd, tau) / want - 1.0))
    for tau in (0.01, 0.3, 10.0, 300.0):
        axis = AxisNoise("gyro", gauss_markov=(GaussMarkov(1e-4, 20.0),))
        want = float(gauss_markov_avar(1e-4, 20.0, np.array([tau]))[0])
        worst = max(worst, abs(_avar_numeric(axis.psd, tau) / want - 1.0))
    assert worst < QUAD_TOL, worst  # measured 1.6e-11 (GM, τ = 0.3 s); white 1.2e-12


def _printed(sheet: datasheet.SensorSheet, quantity: str, axis: str) -> datasheet.PrintedValue:
    v = sheet.pick(quantity, axis, COLUMNS)
    assert v is not None
    return v


@pytest.mark.parametrize("name", NAMES)
def test_model_adev_reproduces_printed_figures(name: str) -> None:
    ds = datasheet.load(name)
    model = datasheet.to_noise_model(ds)
    checked = 0
    for sensor, white_q, rw_q in (("gyro", "arw", "rrw"), ("accel", "vrw", "accel_random_walk")):
        sheet = getattr(ds, sensor)
        for axis_name, axis in zip("xyz", getattr(model, sensor), strict=True):
            if axis.quantization or axis.ramp or axis.gauss_markov:  # none of the bundled sheets
                pytest.fail(f"{name} {sensor}: a term this test does not cover")
            pw = sheet.pick(white_q, axis_name, COLUMNS) or sheet.pick("noise_density",
                                                                       axis_name, COLUMNS)
            pb = sheet.pick("bias_instability", axis_name, COLUMNS)
            pk = sheet.pick(rw_q, axis_name, COLUMNS)
            n_pr = 0.0 if pw is None else pw.one_sigma_si
            floor_pr = 0.0 if pb is None else pb.one_sigma_si * (
                FLOOR if pb.definition == "psd-coefficient" else 1.0)
            k_pr = 0.0 if pk is None else pk.one_sigma_si
            if n_pr == 0.0 and floor_pr == 0.0:
                continue
            # the −½ line at τ = 1 s: ADEV of the white part of the model (numerical) = printed N
            if n_pr:
                white = AxisNoise(sensor, white=axis.white)
                assert _adev(white, 1.0) == pytest.approx(n_pr, rel=QUAD_TOL)  # measured 6e-13
            # the floor: ADEV of the flicker part (numerical, any τ) = printed in-run stability
            if floor_pr:
                flick = AxisNoise(sensor, bias_instability=axis.bias_instability)
                for tau in (10.0, 1000.0):
                    # measured 2.2e-16
                    assert _adev(flick, tau) == pytest.approx(floor_pr, rel=QUAD_TOL)
            # the whole model at τ = 1 s: the printed terms add in variance (IEEE 952 C.1)
            want1 = math.sqrt(n_pr**2 + floor_pr**2 + k_pr**2 / 3.0)
            assert _adev(axis, 1.0) == pytest.approx(want1, rel=QUAD_TOL)  # measured 6e-13
            # ... and, where white noise has averaged down to 1e-4 of the floor variance (and no
            # random walk is printed: none of the bundled sheets prints one), the total ADEV is
            # the printed floor times sqrt(1 + 1e-4) = 1 + 5.0e-5 (measured 4.99988e-5)
            if floor_pr and n_pr and not k_pr:
                tau_f = 1e4 * (n_pr / floor_pr) ** 2
                assert _adev(axis, tau_f) / floor_pr - 1.0 == pytest.approx(
                    math.sqrt(1.0 + 1e-4) - 1.0, rel=1e-6)
            checked += 1
    assert checked >= 1  # every bundled sheet prints a white-noise figure or a floor


@pytest.mark.parametrize("name", NAMES)
def test_filter_realisation_reproduces_datasheet(name: str) -> None:
    """The filter's GM realisation of B peaks on the IEEE floor 0.664·B at the floor's τ."""
    model = datasheet.to_noise_model(datasheet.load(name))
    for sensor in ("gyro", "accel"):
        for axis in getattr(model, sensor):
            ft = axis.filter_terms()
            assert ft.white == axis.white and ft.random_walk == axis.random_walk
            if axis.bias_instability > 0 and not axis.gauss_markov:
                tau_floor = axis.bias_instability_tau or 100.0
                taus = tau_floor * np.logspace(-0.3, 0.3, 61)  # the middle point is tau_floor
                avar = sum(gauss_markov_avar(g.sigma, g.tau_c, taus) for g in ft.gauss_markov)
                assert int(np.argmax(avar)) == 30
                peak = math.sqrt(float(np.max(avar)))
                # measured 2.2e-16
                assert peak == pytest.approx(FLOOR * axis.bias_instability, rel=1e-12)


def test_printed_in_run_stability_is_the_floor() -> None:
    """ADIS16470 prints 8 °/h in-run stability: the model's floor 0.664·B is 8 °/h."""
    model = datasheet.to_noise_model(datasheet.load("adis16470"))
    g = model.gyro[0]
    assert FLOOR * g.bias_instability == pytest.approx(8 * math.pi / 180 / 3600, rel=1e-12)
    assert _adev(AxisNoise("gyro", bias_instability=g.bias_instability), 100.0) == \
        pytest.approx(8 * math.pi / 180 / 3600, rel=QUAD_TOL)
    esm = process_noise.build(model, "ins15", 0.01)
    # 0.34 °/√h printed: N = 0.34 (π/180)/60 rad/s/√Hz
    assert esm.sensors.gyro[0].white == pytest.approx(0.34 * math.pi / 180 / 60, rel=1e-12)
