"""Noise-term fits against closed forms and simulated noise with known parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from imunoise import pipeline as analysis
from imunoise.errors import InputError
from imunoise.noise import fit
from imunoise.stats import deviations as allan
from imunoise.stats.deviations import AllanResult

LN = 2.0 * math.log(2.0) / math.pi


def _exact_result(taus: np.ndarray, adev: np.ndarray, edf: np.ndarray,
                  stat: str = "oadev") -> AllanResult:
    """An AllanResult holding an exact model curve with chi-square intervals of the given EDF."""
    lo = adev * np.sqrt(edf / stats.chi2.ppf(0.8415, edf))
    hi = adev * np.sqrt(edf / stats.chi2.ppf(0.1585, edf))
    n = taus.size
    col = lambda a: np.asarray(a, float).reshape(n, 1)  # noqa: E731
    return AllanResult(stat=stat, taus=taus, m=np.arange(1, n + 1), deviation=col(adev),
                       ci_low=col(lo), ci_high=col(hi), edf=col(edf),
                       alpha=np.zeros((n, 1), np.int64), n_terms=np.full(n, 100),
                       rate_hz=100.0, data_type="rate", confidence=0.683)


def _five_term_adev(t: np.ndarray, Q: float, N: float, B: float, K: float,
                    R: float) -> np.ndarray:
    return np.sqrt(3 * Q**2 / t**2 + N**2 / t + LN * B**2 + K**2 * t / 3 + R**2 * t**2 / 2)


def test_five_term_recovers_exact_coefficients() -> None:
    taus = np.logspace(-2, 4, 40)
    truth = dict(Q=2e-6, N=1e-4, B=3e-5, K=2e-7, R=1e-10)
    adev = _five_term_adev(taus, **truth)
    res = _exact_result(taus, adev, 1.5 * 1e6 / (taus * 100.0))
    ft = fit.fit_five_term(res)
    for name, value in truth.items():
        assert getattr(ft, name) == pytest.approx(value, rel=1e-9), name  # measured 6.6e-11
    assert ft.quality.fraction_inside_ci == 1.0
    assert ft.quality.max_log10_error < 1e-9


def test_five_term_absent_terms_are_zero_with_bounds() -> None:
    taus = np.logspace(-2, 3, 30)
    adev = _five_term_adev(taus, 0.0, 1e-3, 0.0, 0.0, 0.0)
    ft = fit.fit_five_term(_exact_result(taus, adev, 1e4 / taus))
    assert ft.N == pytest.approx(1e-3, rel=1e-9)
    for name in ("Q", "B", "K", "R"):  # absent: zero up to round-off, far below the bound
        assert getattr(ft, name) < 1e-3 * getattr(ft, f"{name}_std"), name
    assert ft.K_std > 0.0 and np.isfinite(ft.K_std)


@pytest.mark.parametrize(("term", "value", "attr"), [
    ("N", 3e-4, "N"), ("K", 5e-6, "K"), ("B", 2e-5, "B"), ("Q", 1e-6, "Q"), ("R", 1e-8, "R")])
def test_readout_exact_on_single_term_curves(term: str, value: float, attr: str) -> None:
    taus = np.logspace(-2, 3, 26)
    kw = dict(Q=0.0, N=0.0, B=0.0, K=0.0, R=0.0)
    kw[term] = value
    res = _exact_result(taus, _five_term_adev(taus, **kw), np.full(taus.size, 50.0))
    ro = fit.readout(res)
    assert getattr(ro, attr) == pytest.approx(value, rel=1e-9)


def test_readout_on_white_plus_random_walk_reads_both_lines() -> None:
    taus = np.logspace(-2, 5, 36)
    N, K = 1e-3, 1e-6
    res = _exact_result(taus, _five_term_adev(taus, 0.0, N, 0.0, K, 0.0), np.full(36, 50.0))
    ro = fit.readout(res)
    # the -1/2 line through the point of slope closest to -1/2 (far from the corner): the other
    # term's share of the variance there; measured N 1.7e-11, K 1.5e-4
    assert ro.N == pytest.approx(N, rel=1e-9)
    assert ro.K == pytest.approx(K, rel=1e-3)
    assert ro.B is not None and ro.tau_B is not None


def test_simulated_white_plus_random_walk_within_reported_uncertainty() -> None:
    """N and K of simulated noise: the error is within 4 reported standard errors (calibrated
    by Monte Carlo in tests/integration/test_fit_calibration.py), and those show the precision
    2²¹ samples give."""
    rate, n = 100.0, 2**21
    N, K = 2e-3, 4e-5  # U/sqrt(Hz), U/sqrt(s)
    failures = 0
    for seed in range(3):
        rng = np.random.default_rng(100 + seed)
        white = N * math.sqrt(rate) * rng.normal(size=n)
        walk = np.cumsum(K / math.sqrt(rate) * rng.normal(size=n))
        res = allan.deviation(white + walk, rate, "oadev")
        ft = fit.fit_five_term(res)
        # measured |z|: N 1.39, 0.21, 0.76; K 0.14, 0.82, 0.01
        assert abs(ft.N - N) < 4 * ft.N_std
        failures += int(abs(ft.K - K) > 4 * ft.K_std)
        # measured σ_N/N 8.6e-4, σ_K/K 0.092
        assert ft.N_std < 3e-3 * N and ft.K_std < 0.3 * K
    assert failures == 0


def test_filter_model_reproduces_gm_curve() -> None:
    taus = np.logspace(-2, 4, 40)
    N, K, sig, tc = 1e-4, 1e-7, 5e-5, 30.0
    avar = N**2 / taus + K**2 * taus / 3 + fit.gm_avar(taus, sig, tc)
    # tight intervals everywhere (EDF 200): every term is significant
    res = _exact_result(taus, np.sqrt(avar), np.full(taus.size, 200.0))
    fm = fit.fit_filter_model(res)
    # an exact curve: the least squares (xtol 1e-8) converge onto it; measured errors
    # 2.8e-14 (log10 ADEV), N 2.7e-15, K 5.6e-16, GM σ 3e-15 and τ_c 4e-15
    assert fm.quality.fraction_inside_ci == 1.0
    assert fm.quality.max_log10_error < 1e-7
    assert fm.white == pytest.approx(N, rel=1e-7)
    assert fm.random_walk == pytest.approx(K, rel=1e-7)
    assert len(fm.gauss_markov) == 1
    assert fm.gauss_markov[0][0] == pytest.approx(sig, rel=1e-7)
    assert fm.gauss_markov[0][1] == pytest.approx(tc, rel=1e-7)


def test_gm_avar_limits() -> None:
    tc, sig = 10.0, 0.2
    short = np.array([1e-4, 1e-3]) * tc
    long = np.array([1e3, 1e4]) * tc
    q = 2 * sig**2 / tc
    # τ ≪ T_c: a random walk of PSD q (AVAR qτ/3); τ ≫ T_c: white of PSD q T_c² (AVAR qT_c²/τ)
    np.testing.assert_allclose(fit.gm_avar(short, sig, tc), q * short / 3, rtol=1e-3)
    np.testing.assert_allclose(fit.gm_avar(long, sig, tc), q * tc**2 / long, rtol=2e-3)


def test_analyze_example_document_schema(example_analysis: analysis.Analysis) -> None:
    an = example_analysis
    doc = an.to_dict()
    g = doc["channels"]["gyro_x"]
    assert "oadev" in g["stats"]
    noise = g["noise"]
    for key in ("N", "B", "K", "Q", "R", "N_std", "B_std", "K_std", "Q_std", "R_std"):
        assert np.isfinite(noise[key]) and noise[key] >= 0
    assert set(noise["readout"]) >= {"N", "B", "K"}
    assert set(noise["model"]) >= {"white", "gauss_markov", "random_walk", "quantization"}
    # the example's generator: ARW 0.3 deg/sqrt(h) -> N = 0.3 * (pi/180) / 60 rad/s/sqrt(Hz)
    # within 4 of the fit's standard errors (measured z −1.77; σ_N/N = 0.65 %, 400 s of data)
    assert abs(noise["N"] - 0.3 * math.pi / 180 / 60) < 4 * noise["N_std"]
    yaml = analysis.kalibr_yaml(an)
    assert "gyroscope_noise_density" in yaml and "update_rate: 100" in yaml
    # the spectrum block: one-sided, log-binned, its flat-part N next to the Allan N
    sp = g["spectrum"]
    assert sp["sidedness"] == "one-sided" and sp["window"] == "hann"
    assert sp["enbw_hz"] == pytest.approx(1.5 * doc["rate_hz"] / sp["segment"])
    assert len(sp["f_hz"]) == len(sp["psd"]) == len(sp["asd"]) == len(sp["dof"]) <= 300
    np.testing.assert_allclose(sp["asd"], np.sqrt(sp["psd"]))
    nd = sp["noise_density"]
    assert nd["interval"][0] < nd["N"] < nd["interval"][1]
    assert nd["asd_one_sided"] == pytest.approx(math.sqrt(2) * nd["N"])
    assert "two-sided" in nd["convention"] and 0 < nd["band_hz"][0] < nd["band_hz"][1]
    # the generator's N again, within 4 of the ASD interval's half-widths (measured z 0)
    half = 0.5 * (nd["interval"][1] - nd["interval"][0])
    assert abs(nd["N"] - 0.3 * math.pi / 180 / 60) < 4 * half


def test_bad_inputs() -> None:
    y = np.random.default_rng(0).normal(size=1000)
    with pytest.raises(InputError, match="Allan deviation"):
        fit.fit_five_term(allan.deviation(y, 10.0, "mdev"))
    with pytest.raises(InputError, match="channel"):
        fit.readout(allan.deviation(y, 10.0, "oadev"), channel=3)
    with pytest.raises(InputError, match="max_gm"):
        fit.fit_filter_model(allan.deviation(y, 10.0, "oadev"), max_gm=5)


def test_fallback_weighting_is_reported_and_warned(example_analysis: analysis.Analysis) -> None:
    """OADEV of one record gets the covariance-weighted fit; TOTDEV falls back to independent
    points, and the pipeline says so (its standard errors are too small)."""
    from imunoise import pipeline, recording

    an = example_analysis
    rec = an.recording
    assert all(ch.five_term.weighting == "gls" for ch in an.channels)
    assert not any("independent" in w for ch in an.channels for w in ch.warnings)
    # one gyro and one accel channel suffice (the fallback is per channel)
    two = recording.from_array(rec.data[:, [0, 3]], rec.rate_hz,
                               names=[rec.names[0], rec.names[3]],
                               kinds=[rec.kinds[0], rec.kinds[3]],
                               units=[rec.units[0], rec.units[3]])
    tot = pipeline.analyze(two, fit_stat="totdev", spectrum=False)
    assert len(tot.channels) == 2
    for ch in tot.channels:
        assert ch.five_term.weighting == "independent"
        assert any("treats the averaging times as independent" in w for w in ch.warnings)


@pytest.mark.parametrize(("n_gm", "use_rw", "use_q"),
                         [(0, False, False), (1, True, True), (2, False, True), (3, True, False)])
def test_filter_model_jacobian_is_the_derivative_of_the_model(n_gm: int, use_rw: bool,
                                                              use_q: bool) -> None:
    """The exact Jacobian the structure fits use equals central differences of the model AVAR
    (measured max relative difference ~1e-10; bound 1e-6), and the AVAR equals the sum of the
    IEEE-952 terms (:func:`fit._model_avar`, gauss_markov_avar for the GM terms) exactly."""
    taus = np.geomspace(1e-2, 1e4, 31)  # u = τ/T_c spans the series and the closed form
    n_par = 1 + 2 * n_gm + int(use_rw) + int(use_q)
    rng = np.random.default_rng(n_par)
    p = rng.normal(-3.0, 1.0, n_par)
    for i in range(n_gm):  # correlation times between 0.1 s and 1000 s
        p[1 + int(use_q) + int(use_rw) + 2 * i + 1] = np.log(10.0 ** rng.uniform(-1, 3))
    v, jac = fit.model_avar_jacobian(taus, p, n_gm, use_rw, use_q)
    k = 1 + int(use_q) + int(use_rw)
    gms = tuple((float(np.exp(p[k + 2 * i])), float(np.exp(p[k + 2 * i + 1])))
                for i in range(n_gm))
    ref = fit._model_avar(taus, float(np.exp(p[1])) if use_q else 0.0, float(np.exp(p[0])),
                          float(np.exp(p[k - 1])) if use_rw else 0.0, gms)
    np.testing.assert_allclose(v, ref, rtol=1e-12)
    h = 1e-6
    for i in range(n_par):
        e = np.zeros(n_par)
        e[i] = h
        fd = (fit.model_avar_jacobian(taus, p + e, n_gm, use_rw, use_q)[0]
              - fit.model_avar_jacobian(taus, p - e, n_gm, use_rw, use_q)[0]) / (2 * h)
        np.testing.assert_allclose(jac[:, i], fd, rtol=1e-6, atol=1e-6 * np.max(np.abs(v)))
