"""Tests of imunoise.noise.models: closed-form AVAR vs the PSD integral, GM mapping of B,
validation."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from imunoise.constants import DEG, DEG_PER_HOUR, MICRO_G
from imunoise.errors import InputError
from imunoise.noise.models import (
    DEFAULT_BIAS_INSTABILITY_TAU,
    FLICKER_FLOOR,
    GM_PEAK_ADEV,
    GM_PEAK_TAU,
    AxisNoise,
    GaussMarkov,
    NoiseModel,
    bias_instability_gm,
    gauss_markov_avar,
)

_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)


def avar_from_psd(S: Callable[[np.ndarray], np.ndarray], tau: float, x_max: float,
                  white_tail: float = 0.0) -> float:
    """IEEE Std 952-1997 eq. C.2, ``4∫₀^∞ S(f) sin⁴(πfτ)/(πfτ)² df``, by Gauss-Legendre panels.

    With x = πfτ the integral is ``4/(πτ) ∫ S(x/(πτ)) sin⁴x/x² dx``, integrated on panels of
    π/2 up to ``x_max`` (band-limited terms are cut exactly there); ``white_tail`` adds the
    analytic tail ``white_tail·3/(8 x_max)`` of a white level beyond ``x_max``.
    """
    n_pan = max(round(x_max / (math.pi / 2)), 1)
    edges = np.linspace(0.0, x_max, n_pan + 1)
    a, b = edges[:-1, None], edges[1:, None]
    x = 0.5 * (b - a) * _GL_X[None, :] + 0.5 * (a + b)
    w = 0.5 * (b - a) * _GL_W[None, :]
    vals = S(x / (math.pi * tau)) * np.sin(x) ** 4 / x**2
    integral = float(np.sum(w * vals)) + white_tail * 3.0 / (8.0 * x_max)
    return 4.0 / (math.pi * tau) * integral


TAUS = [0.05, 1.0, 37.0, 1000.0]


class TestGaussMarkovConstants:
    def test_peak_constants_match_dense_grid(self) -> None:
        u = np.geomspace(0.5, 5.0, 200001)
        adev = np.sqrt(gauss_markov_avar(1.0, 1.0, u) / 2.0)  # sqrt(AVAR/(q T_c)), q T_c = 2
        k = int(np.argmax(adev))
        assert GM_PEAK_TAU == pytest.approx(u[k], rel=1e-4)
        assert GM_PEAK_TAU == pytest.approx(1.8926, abs=1e-4)
        assert GM_PEAK_ADEV == pytest.approx(adev[k], rel=1e-9)
        assert GM_PEAK_ADEV == pytest.approx(0.43654, abs=1e-5)

    def test_peak_tau_matches_brentq(self) -> None:
        # the module solves it by its own bisection (no scipy.optimize at import): an
        # independent root finder must agree to its tolerance (measured: < 1e-15)
        from scipy.optimize import brentq

        from imunoise.noise.gauss_markov import _gm_dg

        ref = brentq(_gm_dg, 1.0, 3.0, xtol=1e-15, rtol=8.9e-16)
        assert abs(GM_PEAK_TAU - ref) <= 4e-15
        assert abs(_gm_dg(GM_PEAK_TAU)) < 1e-14

    def test_limits(self) -> None:
        gm = GaussMarkov(2.0, 10.0)
        # τ ≪ T: random walk with K² = q; τ ≫ T: white with N² = q T².
        # next-order terms −0.75 τ/T = −7.5e-6 and −1.5 T/τ = −1.5e-5 (measured exactly those)
        assert gauss_markov_avar(2.0, 10.0, [1e-4])[0] == pytest.approx(gm.q * 1e-4 / 3, 1e-5)
        assert gauss_markov_avar(2.0, 10.0, [1e6])[0] == pytest.approx(gm.q * 100 / 1e6, 2e-5)
        # the small-u series and the direct formula agree at the switch point
        u = np.array([0.0099999, 0.0100001])
        g = gauss_markov_avar(1.0, 1.0, u) / u
        assert g[0] == pytest.approx(g[1], rel=1e-6)  # measured 1.5e-7

    def test_q(self) -> None:
        assert GaussMarkov(3.0, 2.0).q == pytest.approx(9.0)


class TestAvarPsdIdentity:
    """AVAR(τ) = 4∫ S sin⁴(πfτ)/(πfτ)² df for every term (two-sided PSD convention)."""

    @pytest.mark.parametrize("tau", TAUS)
    def test_white(self, tau: float) -> None:
        ax = AxisNoise("gyro", white=3e-4)
        num = avar_from_psd(lambda f: ax.psd(f), tau, 4000 * math.pi, white_tail=3e-4**2)
        assert num == pytest.approx(ax.avar([tau])[0], rel=1e-6)

    @pytest.mark.parametrize("tau", TAUS)
    def test_random_walk(self, tau: float) -> None:
        ax = AxisNoise("accel", random_walk=2e-5)
        num = avar_from_psd(lambda f: ax.psd(f), tau, 4000 * math.pi)
        assert num == pytest.approx(ax.avar([tau])[0], rel=1e-6)

    @pytest.mark.parametrize("tau", TAUS)
    @pytest.mark.parametrize("tau_c", [0.3, 50.0])
    def test_gauss_markov(self, tau: float, tau_c: float) -> None:
        ax = AxisNoise("gyro", gauss_markov=(GaussMarkov(1e-4, tau_c),))
        num = avar_from_psd(lambda f: ax.psd(f), tau, 20000 * math.pi)
        assert num == pytest.approx(ax.avar([tau])[0], rel=1e-5)

    @pytest.mark.parametrize("m", [1, 2, 7, 100])
    def test_quantization_exact_at_whole_samples(self, m: int) -> None:
        fs = 200.0
        tau = m / fs
        ax = AxisNoise("gyro", quantization=1e-6)
        x_h = math.pi * (fs / 2) * tau  # band edge 1/(2τ_s)
        num = avar_from_psd(lambda f: ax.psd(f, sample_rate=fs), tau, x_h)
        assert num == pytest.approx(ax.avar([tau])[0], rel=1e-9)

    @pytest.mark.parametrize("tau", [0.01, 0.3, 10.0])
    def test_flicker_with_cutoff_matches_ieee_closed_form(self, tau: float) -> None:
        f0 = 5.0
        ax = AxisNoise("gyro", bias_instability=1e-5)
        num = avar_from_psd(lambda f: ax.psd(f, flicker_cutoff=f0), tau, math.pi * f0 * tau)
        assert num == pytest.approx(ax.avar([tau], flicker_cutoff=f0)[0], rel=1e-7)

    def test_flicker_floor_when_cutoff_far_above(self) -> None:
        # eq. 141 with f0 ≫ 1/τ: the flat floor (2 ln2/π) B², IEEE level 0.664 B
        B, tau, f0 = 1e-5, 10.0, 1e3
        ax = AxisNoise("gyro", bias_instability=B)
        num = avar_from_psd(lambda f: ax.psd(f, flicker_cutoff=f0), tau, math.pi * f0 * tau)
        # the cut-off changes it by O(1/(π f0 τ)²) ≈ 1e-9: measured 2.7e-10
        assert num == pytest.approx(2 * math.log(2) / math.pi * B**2, rel=1e-8)
        assert math.sqrt(num) == pytest.approx(0.6643 * B, rel=8e-5)  # 4 digits; measured 3.4e-5
        assert ax.adev([tau])[0] == pytest.approx(FLICKER_FLOOR * B, rel=1e-12)
        assert ax.avar([tau], flicker_cutoff=f0)[0] == pytest.approx(num, rel=1e-6)

    def test_combined_model(self) -> None:
        ax = AxisNoise("gyro", white=1e-4, random_walk=1e-6,
                       gauss_markov=(GaussMarkov(2e-5, 30.0), GaussMarkov(1e-5, 3.0)))
        for tau in (0.1, 10.0, 300.0):
            num = avar_from_psd(lambda f: ax.psd(f), tau, 20000 * math.pi, white_tail=1e-8)
            assert num == pytest.approx(ax.avar([tau])[0], rel=1e-7)  # measured 8e-9

    def test_ramp_time_domain(self) -> None:
        # The ramp PSD is formal (the integral diverges at f → 0); check R²τ²/2 directly: a
        # rate ramp R t averaged over adjacent τ windows differs by Rτ, AVAR = (Rτ)²/2.
        R, fs = 3e-6, 100.0
        ax = AxisNoise("gyro", ramp=R)
        t = np.arange(200000) / fs
        y = R * t
        for m in (10, 1000, 50000):
            ybar = y[: (len(y) // m) * m].reshape(-1, m).mean(axis=1)
            avar = 0.5 * np.mean(np.diff(ybar) ** 2)
            assert avar == pytest.approx(ax.avar([m / fs])[0], rel=1e-9)

    def test_white_psd_sidedness_gives_per_sample_variance(self) -> None:
        # two-sided S = N² over ±fs/2 integrates to N² fs = (N/√Δt)², seed digest §1.1, §1.3
        N, fs = 0.2 * 1e-3 * 9.80665, 100.0
        ax = AxisNoise("accel", white=N)
        f = np.linspace(1e-3, fs / 2, 1001)
        var = 2 * np.trapezoid(ax.psd(f), f)
        # the band [0, 1 mHz] left out: −1e-5 (measured −1.0e-5)
        assert math.sqrt(var) == pytest.approx(N * math.sqrt(fs), rel=2e-5)
        assert math.sqrt(var) == pytest.approx(0.0196, abs=1e-4)


class TestReadout:
    def test_figures(self) -> None:
        assert AxisNoise("gyro", white=7e-5).adev([1.0])[0] == pytest.approx(7e-5)
        assert AxisNoise("gyro", random_walk=4e-7).adev([3.0])[0] == pytest.approx(4e-7)
        flat = AxisNoise("gyro", bias_instability=2e-5).adev([0.1, 10.0, 1e4])
        np.testing.assert_allclose(flat, FLICKER_FLOOR * 2e-5)
        assert AxisNoise("gyro", quantization=1e-6).adev([1.0])[0] == pytest.approx(
            math.sqrt(3) * 1e-6)

    def test_term_curves(self) -> None:
        ax = AxisNoise("gyro", quantization=1e-7, white=1e-4, bias_instability=1e-5,
                       random_walk=1e-6, ramp=1e-8, gauss_markov=(GaussMarkov(1e-5, 5.0),))
        tc = ax.term_avar([1.0, 10.0])
        parts = (tc.quantization + tc.white + tc.bias_instability + tc.random_walk + tc.ramp
                 + tc.gauss_markov[0])
        np.testing.assert_allclose(tc.total, parts)
        np.testing.assert_allclose(ax.adev([1.0, 10.0]) ** 2, parts)
        d = tc.to_dict()
        json.dumps(d)
        assert set(d) >= {"taus", "white", "gauss_markov", "total"}


class TestBiasInstabilityGM:
    def test_single_term_touches_floor_at_tau_floor(self) -> None:
        B, tf = 3 * DEG_PER_HOUR, 250.0
        (gm,) = bias_instability_gm(B, tf)
        assert gm.tau_c == pytest.approx(tf / GM_PEAK_TAU)
        assert gm.sigma == pytest.approx(FLICKER_FLOOR * B / (math.sqrt(2) * GM_PEAK_ADEV))
        assert gm.sigma == pytest.approx(1.0760 * B, rel=5e-5)  # 5 digits; measured 2.3e-6
        taus = np.geomspace(1.0, 1e5, 20001)
        adev = np.sqrt(gauss_markov_avar(gm.sigma, gm.tau_c, taus))
        k = int(np.argmax(adev))
        assert taus[k] == pytest.approx(tf, rel=3e-4)  # half grid step 2.9e-4; measured 1.4e-4
        assert adev[k] == pytest.approx(0.6643 * B, rel=8e-5)  # 4 digits; measured 2.6e-5
        assert np.all(adev <= FLICKER_FLOOR * B * (1 + 1e-12))

    def test_default_tau_floor(self) -> None:
        (gm,) = bias_instability_gm(1e-5)
        assert gm.tau_c * GM_PEAK_TAU == pytest.approx(DEFAULT_BIAS_INSTABILITY_TAU)

    @pytest.mark.parametrize(("n", "rng", "tol"), [
        (2, (10.0, 100.0), 0.025), (3, (10.0, 1000.0), 0.015), (4, (1.0, 1000.0), 0.025)])
    def test_multi_term_flat_within_tolerance(self, n: int, rng: tuple[float, float],
                                              tol: float) -> None:
        B = 1e-5
        gms = bias_instability_gm(B, n_terms=n, tau_range=rng)
        assert len(gms) == n
        taus = np.geomspace(*rng, 500)
        ax = AxisNoise("gyro", gauss_markov=gms)
        err = np.abs(ax.adev(taus) / (FLICKER_FLOOR * B) - 1)
        assert err.max() <= tol

    def test_multi_term_default_range_centred_on_floor(self) -> None:
        gms = bias_instability_gm(1e-5, 100.0, n_terms=3)
        peaks = sorted(g.tau_c * GM_PEAK_TAU for g in gms)
        np.testing.assert_allclose(peaks, [10.0, 100.0, 1000.0])

    def test_errors(self) -> None:
        assert bias_instability_gm(0.0) == ()
        with pytest.raises(InputError, match="tolerance"):
            bias_instability_gm(1e-5, n_terms=2, tau_range=(1.0, 1e5))
        with pytest.raises(InputError, match="n_terms"):
            bias_instability_gm(1e-5, n_terms=0)
        with pytest.raises(InputError, match="tau_range"):
            bias_instability_gm(1e-5, tau_range=(1.0, 10.0))
        with pytest.raises(InputError, match="tau_range"):
            bias_instability_gm(1e-5, n_terms=2, tau_range=(10.0, 1.0))
        with pytest.raises(InputError, match="B"):
            bias_instability_gm(-1.0)
        with pytest.raises(InputError, match="tau_floor"):
            bias_instability_gm(1e-5, 0.0)


class TestFilterTerms:
    def test_mapping(self) -> None:
        ax = AxisNoise("gyro", white=1e-4, bias_instability=1e-5, random_walk=1e-6,
                       bias_instability_tau=300.0, turn_on_bias=1e-3)
        ft = ax.filter_terms()
        assert ft.white == 1e-4
        assert ft.random_walk == 1e-6  # K, never B
        assert ft.gauss_markov == bias_instability_gm(1e-5, 300.0)
        assert ft.turn_on_bias == 1e-3
        assert any("bias instability" in n for n in ft.notes)
        assert ax.filter_terms(tau_floor=50.0).gauss_markov == bias_instability_gm(1e-5, 50.0)
        assert len(ax.filter_terms(n_terms=3).gauss_markov) == 3
        json.dumps(ft.to_dict())

    def test_given_gm_not_remapped(self) -> None:
        gm = (GaussMarkov(1e-5, 20.0),)
        ft = AxisNoise("gyro", bias_instability=1e-5, gauss_markov=gm).filter_terms()
        assert ft.gauss_markov == gm

    def test_quantization_equivalent_white(self) -> None:
        ax = AxisNoise("gyro", white=1e-4, quantization=1e-6)
        ft = ax.filter_terms(sample_rate=400.0)
        assert ft.white == pytest.approx(math.sqrt(1e-8 + 2 * 1e-12 * 400.0))
        with pytest.raises(InputError, match="sample_rate"):
            ax.filter_terms()
        with pytest.raises(InputError, match="sample_rate"):
            ax.psd([1.0])

    def test_ramp(self) -> None:
        ax = AxisNoise("gyro", white=1e-4, ramp=1e-9)
        with pytest.raises(InputError, match="ramp"):
            ax.filter_terms()
        ft = ax.filter_terms(ramp="ignore")
        assert ft.white == 1e-4 and any("ramp" in n for n in ft.notes)


class TestValidation:
    @pytest.mark.parametrize("name", ["quantization", "white", "bias_instability",
                                      "random_walk", "ramp", "turn_on_bias", "scale_factor",
                                      "bias_instability_tau"])
    @pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
    def test_bad_field_named(self, name: str, bad: float) -> None:
        kwargs: dict[str, Any] = {name: bad}
        with pytest.raises(InputError, match=re.escape(f"AxisNoise.{name}")):
            AxisNoise("gyro", **kwargs)

    def test_other_errors(self) -> None:
        with pytest.raises(InputError, match="kind"):
            AxisNoise("magnetometer")
        with pytest.raises(InputError, match="tau_c"):
            GaussMarkov(1.0, 0.0)
        with pytest.raises(InputError, match="sigma"):
            GaussMarkov(-1.0, 1.0)
        with pytest.raises(InputError, match="gauss_markov"):
            AxisNoise("gyro", gauss_markov=((1.0, 2.0),))  # type: ignore[arg-type]
        with pytest.raises(InputError, match="taus"):
            AxisNoise("gyro").avar([0.0, 1.0])
        with pytest.raises(InputError, match=r"AxisNoise\.white"):
            AxisNoise("gyro", white="0.1")  # type: ignore[arg-type]
        g, a = AxisNoise("gyro"), AxisNoise("accel")
        with pytest.raises(InputError, match=r"gyro\[1\]"):
            NoiseModel((g, a, g), (a, a, a))
        with pytest.raises(InputError, match="accel"):
            NoiseModel((g, g, g), (a, a))  # type: ignore[arg-type]


class TestNoiseModel:
    def test_isotropic_and_round_trip(self) -> None:
        g = AxisNoise("gyro", white=0.15 * DEG / 60, bias_instability=2 * DEG_PER_HOUR,
                      gauss_markov=(GaussMarkov(1e-5, 10.0),), turn_on_bias=0.2 * DEG)
        a = AxisNoise("accel", white=60 * MICRO_G, random_walk=1e-5, scale_factor=1e-3)
        m = NoiseModel.isotropic(g, a, source="datasheet test")
        assert m.is_isotropic and m.gyro == (g, g, g)
        d = m.to_dict()
        back = NoiseModel.from_dict(json.loads(json.dumps(d)))
        assert back == m
        assert d["gyro"][0]["unit"] == "rad/s" and d["accel"][0]["unit"] == "m/s^2"
        m2 = NoiseModel((g, g, AxisNoise("gyro")), (a, a, a))
        assert not m2.is_isotropic
        with pytest.raises(InputError, match="NoiseModel"):
            NoiseModel.from_dict({"gyro": []})

    def test_hashable_and_frozen(self) -> None:
        m = NoiseModel.isotropic(AxisNoise("gyro", white=1e-4), AxisNoise("accel", white=1e-3))
        assert hash(m) == hash(NoiseModel.from_dict(m.to_dict()))
        with pytest.raises(AttributeError):
            m.source = "x"  # type: ignore[misc]
