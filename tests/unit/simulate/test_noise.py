"""Tests of imunoise.simulate.noise: closed forms, exact AVAR/EDF statistics, streaming flicker.

Statistical tests and their false-alarm rates
---------------------------------------------
Every OADEV check compares the estimate at each τ with the theoretical AVAR through the
chi-square law of the estimator, with an EDF computed here *exactly* for Gaussian data (not
from the noise identification of imunoise.stats.deviations, which at long τ sometimes picks a
power law whose EDF is ten times too large): the Allan differences D_i of the rate samples are
a stationary sequence whose autocovariance follows from the semivariogram γ(l) of the
simulated sequence (derived independently below for every term), so
E[OAVAR] = R_D(0)/2 and EDF = M² R_D(0)² / Σ_(|l|<M) (M − |l|) R_D(l)² (Satterthwaite).
Each point is accepted inside the two-sided 1 − P_POINT interval, P_POINT = 2e-5. An OADEV
test instance checks at most 7 points, so by Bonferroni its false-alarm rate is
≤ 7 × 2e-5 = 1.4e-4; the file runs 8 cases (7 generator cases and the quantizer) × 4 seeds
(3 of them slow) plus the "model"-mode check = 33 instances, hence ≤ 33 × 1.4e-4 = 4.6e-3 for
the whole file (≤ 1.1e-3 for the default run without the slow seeds). The other statistical
checks use z ≤ 5 (two-sided 5.7e-7 each; the Welch one ≤ 7e-6, see there) or chi-square
quantiles at 1e-6; there are 14 of them, adding < 3e-5. A Monte Carlo calibration of the
OADEV intervals (1200 channel-runs per case at a 1 % + 1 % level) gave 0.6–1.4 % in each tail.
The seeds are fixed, so a run is reproducible: these rates are the chance that a correct
implementation fails for the chosen seeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from fractions import Fraction

import numpy as np
import pytest
from scipy import integrate, signal, stats
from scipy.signal import fftconvolve

from imunoise.errors import InputError
from imunoise.noise.models import AxisNoise, GaussMarkov
from imunoise.simulate import flicker as _flicker
from imunoise.simulate import noise as N
from imunoise.stats import deviations as allan

P_POINT = 2e-5
Z_MAX = 5.0
RATE = 100.0
TAU_S = 1.0 / RATE


# ------------------------------------------------------------------- independent theory

def odd_harmonic(n: np.ndarray) -> np.ndarray:
    """f(n) = Σ_(i=1)^n 1/(2i − 1) by a running sum (f(0) = 0)."""
    n = np.asarray(n, dtype=np.int64)
    top = int(n.max()) if n.size else 0
    cums = np.concatenate(([0.0], np.cumsum(1.0 / (2.0 * np.arange(1, top + 1) - 1.0))))
    out: np.ndarray = cums[n]
    return out


def gamma_white(nd: float) -> Callable[[np.ndarray], np.ndarray]:
    """Semivariogram of i.i.d. samples of variance N²/τ_s."""
    return lambda lag: np.where(lag == 0, 0.0, nd**2 / TAU_S)


def gamma_flicker(b: float) -> Callable[[np.ndarray], np.ndarray]:
    """Kasdin sequence: ½E[(x_(n+l) − x_n)²] = (1/2)(4B²/π)∫₀^(π/2) sin²(lu)/sin u du.

    sin²(lu)/sin u = Σ_(k=1)^l sin((2k−1)u) integrates to the odd harmonic sum f(l).
    """
    return lambda lag: 2.0 * b**2 / math.pi * odd_harmonic(lag)


def gamma_random_walk(k: float) -> Callable[[np.ndarray], np.ndarray]:
    """τ_s-averages of a Wiener process: Var(ȳ_(k+l) − ȳ_k) = K²τ_s(l − 1/3) for l ≥ 1."""
    return lambda lag: np.where(lag == 0, 0.0, 0.5 * k**2 * TAU_S * (lag - 1.0 / 3.0))


def gamma_gm(sigma: float, tau_c: float) -> Callable[[np.ndarray], np.ndarray]:
    """τ_s-averages of the OU process R(t) = σ² e^(−|t|/τ_c), closed forms of the double
    integrals: C(0) = 2σ²(u − 1 + e^(−u))/u², C(l ≥ 1) = σ²(1 − e^(−u))² e^(−(l−1)u)/u²."""
    u = TAU_S / tau_c
    c0 = 2.0 * sigma**2 * (u - 1.0 + math.exp(-u)) / u**2

    def g(lag: np.ndarray) -> np.ndarray:
        cl = sigma**2 * (-math.expm1(-u)) ** 2 * np.exp(-(np.maximum(lag, 1) - 1.0) * u) / u**2
        return np.where(lag == 0, 0.0, c0 - cl)

    return g


def gamma_white_pm(q: float) -> Callable[[np.ndarray], np.ndarray]:
    """Rate of a white phase error of variance Q²: C(0) = 2Q²/τ_s², C(1) = −Q²/τ_s²."""
    return lambda lag: np.where(lag == 0, 0.0, np.where(lag == 1, 3.0, 2.0) * q**2 / TAU_S**2)


def oavar_law(gammas: list[Callable[[np.ndarray], np.ndarray]], m: int,
              n: int) -> tuple[float, float]:
    """Mean and exact Gaussian EDF of the OAVAR of n rate samples at m (module docstring).

    D_i = Σ_a c_a y_(i+a), c = (−1/m ×m, +1/m ×m), Σc = 0, so Cov(D_i, D_(i+l)) =
    −Σ_j K(j) γ(l + j) with K the autocorrelation of c.
    """
    big_m = n - 2 * m + 1
    c = np.concatenate((-np.ones(m), np.ones(m))) / m
    kc = np.convolve(c, c[::-1]) if m <= 256 else fftconvolve(c, c[::-1])
    lags = np.abs(np.arange(-(2 * m - 1), big_m + 2 * m - 1))
    gam = sum(g(lags) for g in gammas)
    r = -fftconvolve(gam, kc, mode="valid")
    r0 = r[0]
    denom = big_m * r0**2 + 2.0 * np.sum((big_m - np.arange(1, big_m)) * r[1:] ** 2)
    return 0.5 * r0, big_m**2 * r0**2 / denom


def check_oadev(y: np.ndarray, gammas: list[Callable[[np.ndarray], np.ndarray]],
                ms: list[int], theory: np.ndarray | None = None) -> None:
    """OADEV of y (imunoise.stats.deviations, rate data) inside the 1 − P_POINT chi-square
    interval."""
    n = y.shape[0]
    res = allan.deviation(y, RATE, "oadev", taus=np.array(ms) / RATE, data_type="rate",
                          edf="sampled")
    assert list(res.m) == ms
    for i, m in enumerate(ms):
        mean, edf = oavar_law(gammas, m, n)
        if theory is not None:  # the generator's closed forms agree with the semivariogram route
            assert theory[i] == pytest.approx(mean, rel=1e-8)
        lo, hi = stats.chi2.ppf([P_POINT / 2, 1 - P_POINT / 2], edf)
        stat = edf * res.deviation[i, 0] ** 2 / mean
        assert lo <= stat <= hi, (m, edf, res.deviation[i, 0] ** 2 / mean)


# --------------------------------------------------------------------- OADEV statistics

MS = [1, 2, 4, 16, 64, 256, 1024]
N_SAMPLES = 1 << 17
SEEDS = [0, pytest.param(1, marks=pytest.mark.slow), pytest.param(2, marks=pytest.mark.slow),
         pytest.param(3, marks=pytest.mark.slow)]
CASES: dict[str, tuple[AxisNoise, list[Callable[[np.ndarray], np.ndarray]]]] = {
    "white": (AxisNoise("gyro", white=2e-3), [gamma_white(2e-3)]),
    "flicker": (AxisNoise("gyro", bias_instability=1e-4), [gamma_flicker(1e-4)]),
    "random_walk": (AxisNoise("gyro", random_walk=3e-5), [gamma_random_walk(3e-5)]),
    "gauss_markov": (AxisNoise("accel", gauss_markov=(GaussMarkov(1e-3, 0.5),)),
                     [gamma_gm(1e-3, 0.5)]),
    "mems_N_B_K": (AxisNoise("gyro", white=1e-3, bias_instability=2e-4, random_walk=2e-5),
                   [gamma_white(1e-3), gamma_flicker(2e-4), gamma_random_walk(2e-5)]),
    "N_GM": (AxisNoise("accel", white=1e-3, gauss_markov=(GaussMarkov(5e-4, 3.0),)),
             [gamma_white(1e-3), gamma_gm(5e-4, 3.0)]),
    "N_2GM": (AxisNoise("accel", white=5e-4, gauss_markov=(GaussMarkov(5e-4, 0.2),
                                                           GaussMarkov(2e-4, 20.0))),
              [gamma_white(5e-4), gamma_gm(5e-4, 0.2), gamma_gm(2e-4, 20.0)]),
}


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("case", sorted(CASES))
def test_oadev_matches_theory(case: str, seed: int) -> None:
    axis, gammas = CASES[case]
    gen = N.NoiseGenerator([axis], RATE, np.random.default_rng([seed, 11]))
    y = gen.take(N_SAMPLES)
    theory = gen.theoretical_avar(np.array(MS) / RATE)[:, 0]
    check_oadev(y, gammas, MS, theory)


@pytest.mark.parametrize("seed", SEEDS)
def test_oadev_quantizer_with_white_dither(seed: int) -> None:
    # True rate 0.05 rad/s plus white noise whose per-sample angle σ = N√τ_s = 2 S: the phase
    # error of the real quantizer is then uniform, white, independent of the noise (the
    # characteristic function of the Gaussian angle increment at 2π/S is e^(−8π²) ≈ 1e-34),
    # variance S²/12 = Q². Uniform errors have a smaller fourth moment than Gaussian ones, so
    # the Gaussian EDF is conservative.
    nd, step = 2e-3, 2e-3 * math.sqrt(TAU_S) / 2.0
    q = step / math.sqrt(12.0)
    y = 0.05 + N.white(N_SAMPLES, RATE, nd, np.random.default_rng([seed, 12]))
    yq = N.Quantizer([step], RATE, residual=[0.3]).apply(y[:, None])
    theory = AxisNoise("gyro", white=nd, quantization=q).avar(np.array(MS) / RATE)
    check_oadev(yq, [gamma_white(nd), gamma_white_pm(q)], MS, theory)


def test_model_mode_and_mapping() -> None:
    a = AxisNoise("gyro", white=1e-3, bias_instability=1e-4, bias_instability_tau=50.0)
    gm = a.filter_terms(sample_rate=RATE).gauss_markov
    rng = np.random.default_rng(5)
    g_model = N.NoiseGenerator([a], RATE, rng, bias_instability="model")
    assert g_model.simulated_axes[0].gauss_markov == gm
    assert g_model.simulated_axes[0].bias_instability == 0.0
    both = AxisNoise("gyro", bias_instability=1e-4, gauss_markov=(GaussMarkov(1e-4, 10.0),))
    assert N.NoiseGenerator([both], RATE, rng).simulated_axes[0].bias_instability == 0.0
    g_fl = N.NoiseGenerator([both], RATE, rng, bias_instability="flicker")
    assert g_fl.simulated_axes[0].bias_instability == 1e-4
    assert N.NoiseGenerator([a], RATE, rng).simulated_axes[0].gauss_markov == ()
    y = g_model.take(N_SAMPLES)
    check_oadev(y, [gamma_white(1e-3), gamma_gm(gm[0].sigma, gm[0].tau_c)], MS[2:],
                g_model.theoretical_avar(np.array(MS[2:]) / RATE)[:, 0])


# -------------------------------------------------------------------- closed-form checks

def test_white_sample_variance() -> None:
    n, nd = 400_000, 3e-3
    y = N.white(n, RATE, nd, np.random.default_rng(1))
    s2 = float(np.sum(y**2))  # zero mean known: n s²/σ² ~ χ²_n
    lo, hi = stats.chi2.ppf([5e-7, 1 - 5e-7], n)
    assert lo <= s2 / (nd**2 * RATE) <= hi
    assert np.array_equal(N.white(5, RATE, 0.0, np.random.default_rng(1)), np.zeros(5))


def _var_bound(x: np.ndarray, sigma2: float) -> None:
    r = x.size
    lo, hi = stats.chi2.ppf([5e-7, 1 - 5e-7], r)
    assert lo <= float(np.sum(x**2)) / sigma2 <= hi


def test_random_walk_exact_moments() -> None:
    k, reps, n = 2e-4, 20_000, 40
    rng = np.random.default_rng(2)
    y = np.stack([N.random_walk(n, RATE, k, rng) for _ in range(reps)])
    q = k**2 * TAU_S
    _var_bound(y[:, 0], q / 3.0)  # b_0 = 0: y_0 is the interval average, K²τ/3
    _var_bound(y[:, n - 1], q * (n - 1 + 1.0 / 3.0))  # b_k ~ N(0, K²kτ) plus the average
    _var_bound(y[:, 1] - y[:, 0], 2.0 * q / 3.0)  # Δ + ā_1 − ā_0: τ + τ/3 + τ/3 − 2(τ/2)
    # increment Δ_0 = b_1 and the average ā_0 = y_0: Cov = K²τ/2 (Var of a sample covariance
    # of a Gaussian pair: (σ_x²σ_y² + c²)/R); y_1 = Δ_0 + ā_1 with ā_1 independent of y_0
    c = float(np.mean(y[:, 0] * y[:, 1]))
    sd = math.sqrt((q / 3.0 * q * 4.0 / 3.0 + (q / 2.0) ** 2) / reps)
    assert abs(c - q / 2.0) <= Z_MAX * sd


def _gm_integrals(sigma: float, tau_c: float) -> np.ndarray:
    """Itô covariances of (state noise, average noise) by numerical quadrature."""
    beta, q = 1.0 / tau_c, 2.0 * sigma**2 / tau_c

    def ee(r: float) -> float:
        return math.exp(-2.0 * beta * r)

    def ev(r: float) -> float:
        return math.exp(-beta * r) * (1.0 - math.exp(-beta * r)) / (beta * TAU_S)

    def vv(r: float) -> float:
        return ((1.0 - math.exp(-beta * r)) / (beta * TAU_S)) ** 2

    vals = [integrate.quad(f, 0.0, TAU_S, epsabs=0, epsrel=1e-13)[0] for f in (ee, ev, vv)]
    return q * np.array([[vals[0], vals[1]], [vals[1], vals[2]]])


@pytest.mark.parametrize("tau_c", [1e3, 10.0, 0.02, 0.01, 1e-4])
def test_gauss_markov_discretization(tau_c: float) -> None:
    sigma = 2e-3
    st = N.gauss_markov_discrete(sigma, tau_c, RATE)
    assert np.allclose(st.cov, _gm_integrals(sigma, tau_c), rtol=1e-9, atol=0.0)
    u = TAU_S / tau_c
    assert st.phi == pytest.approx(math.exp(-u), rel=1e-15)
    # stationary variance and lag-1 autocovariance of the average, by direct double integrals
    # of R(t) = σ² e^(−|t|/τ_c) over one / two adjacent intervals
    # of R(t) = σ² e^(−|t|/τ_c) over one / two adjacent intervals, reduced to the lag r = t − s
    # (weights 2(τ_s − r) on [0, τ_s]; the triangle r, 2τ_s − r on [0, 2τ_s])
    def r(lag: float) -> float:
        return sigma**2 * math.exp(-lag / tau_c)

    v0 = integrate.quad(lambda x: 2.0 * (TAU_S - x) * r(x), 0, TAU_S, epsabs=0,
                        epsrel=1e-12, limit=200)[0] / TAU_S**2
    v1 = integrate.quad(lambda x: min(x, 2 * TAU_S - x) * r(x), 0, 2 * TAU_S, points=[TAU_S],
                        epsabs=0, epsrel=1e-12, limit=200)[0] / TAU_S**2
    assert st.average_variance == pytest.approx(v0, rel=1e-8)
    lag1 = st.gain * (st.phi * st.gain * sigma**2 + st.cov[0, 1])
    assert lag1 == pytest.approx(v1, rel=1e-8)


def test_gauss_markov_sequence_moments() -> None:
    sigma, tau_c, n = 1e-3, 0.05, 400_000
    st = N.gauss_markov_discrete(sigma, tau_c, RATE)
    y = N.gauss_markov(n, RATE, sigma, tau_c, np.random.default_rng(3))
    u = TAU_S / tau_c
    c = np.empty(200)
    c[0] = st.average_variance
    c[1:] = sigma**2 * (1 - math.exp(-u)) ** 2 * np.exp(-np.arange(199) * u) / u**2
    lag1 = float(np.mean(y[1:] * y[:-1]))
    # Bartlett: Var(sample autocov at lag 1) ≈ (1/n) Σ_l (C_l² + C_(l+1) C_(l−1))
    cc = np.concatenate((c[:0:-1], c))
    mid = c.size - 1
    var = sum(cc[mid + j] ** 2 + cc[mid + j + 1] * cc[mid + j - 1]
              for j in range(-c.size + 2, c.size - 1)) / n
    assert abs(lag1 - c[1]) <= Z_MAX * math.sqrt(var)
    starts = np.array([N.gauss_markov(1, RATE, sigma, tau_c, np.random.default_rng([4, i]))[0]
                       for i in range(4000)])
    _var_bound(starts, st.average_variance)  # stationary start


def test_ramp_and_turn_on() -> None:
    y = N.ramp(4, 10.0, 2.0, t0=1.0)
    assert np.allclose(y, 2.0 * (1.0 + np.array([0.05, 0.15, 0.25, 0.35])), rtol=1e-15)
    assert N.ramp(0, 10.0, 1.0).shape == (0,)
    b = N.turn_on_bias(np.array([1.0, 0.0, 2.0]), np.random.default_rng(9))
    assert b.shape == (3,) and b[1] == 0.0
    draws = N.turn_on_bias(np.full(50_000, 3e-3), np.random.default_rng(9))
    _var_bound(draws, 9e-6)
    a = AxisNoise("gyro", turn_on_bias=0.01, ramp=1e-3)
    g = N.NoiseGenerator([a], 10.0, np.random.default_rng(3))
    y = g.take(5)
    assert np.allclose(y[:, 0] - g.turn_on_biases[0], N.ramp(5, 10.0, 1e-3), rtol=1e-12)
    g2 = N.NoiseGenerator([a], 10.0, np.random.default_rng(3), turn_on=False)
    assert g2.turn_on_biases[0] == 0.0 and g.turn_on_biases[0] != 0.0


# --------------------------------------------------------------------------- quantizer

def test_quantizer_defining_properties() -> None:
    rng = np.random.default_rng(6)
    n, step = 20_000, np.array([1e-4, 3e-3, 0.0])
    x = np.column_stack([0.3 + 0.02 * rng.standard_normal(n),
                         -0.1 * np.sin(np.arange(n) / 300.0), rng.standard_normal(n)])
    qz = N.Quantizer(step, RATE)
    y = qz.apply(x)
    counts = y[:, :2] * TAU_S / step[:2]
    assert np.allclose(counts, np.round(counts), rtol=0, atol=1e-6)
    assert np.array_equal(y[:, 2], x[:, 2])  # quantum 0: pass through
    # quantized accumulated angle − true accumulated angle ∈ (−S, 0] (residual starts at 0)
    err = np.cumsum(np.round(counts), axis=0) * step[:2] - np.cumsum(x[:, :2], axis=0) * TAU_S
    assert np.all(err > -step[:2]) and np.all(err <= 1e-12)
    # residual carried across apply() calls
    qz2 = N.Quantizer(step, RATE)
    parts = [qz2.apply(x[a:b]) for a, b in ((0, 1), (1, 777), (777, 5000), (5000, n))]
    assert np.array_equal(np.concatenate(parts), y)
    assert np.array_equal(qz2.residual, qz.residual)
    assert np.all((qz.residual >= 0.0) & (qz.residual < 1.0))


def test_round_to_lsb() -> None:
    x = np.array([[0.26, 1.04], [-0.24, 2.5]])
    out = N.round_to_lsb(x, np.array([0.5, 0.0]))
    assert np.array_equal(out, np.array([[0.5, 1.04], [0.0, 2.5]]))
    with pytest.raises(InputError, match="lsb"):
        N.round_to_lsb(x, -1.0)


# --------------------------------------------------------------------- flicker engine

def test_kasdin_kernel_and_in_memory_flicker() -> None:
    # exact values h_k = Γ(k+½)/(√π k!) = C(2k, k)/4^k (rational, correctly rounded): the
    # running product accumulates at most k roundings of 1.1e-16
    k = np.arange(3000)
    h = np.array([float(Fraction(math.comb(2 * i, i), 4**i)) for i in range(3000)])
    assert np.all(np.abs(_flicker.kasdin_kernel(3000) / h - 1.0) <= np.maximum(k, 1) * 1.2e-16)
    # the 6-term asymptotic series is < 3e-16 off for k >= 100
    for kk in (100, 1000, _flicker.SEGMENT, 100_000):
        exact = float(Fraction(math.comb(2 * kk, kk), 4**kk))
        assert float(_flicker.kernel_asymptotic(np.array([kk]))[0]) == pytest.approx(
            exact, rel=1e-15)
    rng = np.random.default_rng(8)
    y = N.flicker(3000, RATE, 2.0, rng)
    z = np.random.default_rng(8).standard_normal(3000)
    # FFT convolution rounding: |error| ≲ ε log2(n_fft) ‖x‖₂ ‖h‖₂ (n_fft ≈ 6000)
    bound = 1.1e-16 * 13 * np.linalg.norm(2.0 * z) * np.linalg.norm(h)
    assert np.max(np.abs(y - 2.0 * np.convolve(z, h)[:3000])) <= bound


def test_soe_kernel_relative_error() -> None:
    m = _flicker.SEGMENT
    k = np.unique(np.concatenate((np.arange(m, m + 2000),
                                  np.round(np.geomspace(m, 1e13, 20_000)))))
    err = np.abs(_flicker.soe_kernel(k) / _flicker.kernel_asymptotic(k) - 1.0)
    assert err.max() <= _flicker.SOE_RELATIVE_ERROR


@pytest.mark.parametrize("n", [1, 5000, _flicker.SEGMENT, _flicker.SEGMENT + 1,
                               5 * _flicker.SEGMENT + 123, 300_001])
def test_streaming_flicker_matches_direct_convolution(n: int) -> None:
    # same innovations (Generator.standard_normal draws concatenate across calls)
    ref = N.flicker(n, RATE, 1.0, np.random.default_rng([n, 1]))
    st = _flicker.FlickerStream(np.random.default_rng([n, 1]).standard_normal, 1.0)
    y = np.concatenate([st.take(n // 3), st.take(1), st.take(n - n // 3 - 1)])
    rel = math.sqrt(np.mean((y - ref) ** 2) / np.mean(ref**2))
    # module docstring: |δ_k| <= ε h_k for the far lags bounds the rms error by ε × rms
    assert rel <= _flicker.SOE_RELATIVE_ERROR


def test_generator_slot_layout() -> None:
    # documented determinism: rng.spawn(k), then per channel spawn(4 + n_gm) slots
    # (turn-on, white, flicker, random walk, GM 0, ...); terms summed in this order
    gm = GaussMarkov(3e-4, 2.0)
    a = AxisNoise("gyro", white=1e-3, bias_instability=1e-4, random_walk=1e-5,
                  gauss_markov=(gm,), turn_on_bias=2e-3)
    n = 20_000
    y = N.NoiseGenerator([a], RATE, np.random.default_rng(4), bias_instability="flicker",
                         block=3000).take(n)[:, 0]
    slots = np.random.default_rng(4).spawn(1)[0].spawn(5)
    expect = np.full(n, float(N.turn_on_bias(2e-3, slots[0])))
    expect += N.white(n, RATE, 1e-3, slots[1])
    expect += _flicker.FlickerStream(slots[2].standard_normal, 1e-4).take(n)
    expect += N.random_walk(n, RATE, 1e-5, slots[3])
    expect += N.gauss_markov(n, RATE, gm.sigma, gm.tau_c, slots[4])
    assert np.array_equal(y, expect)


def test_flicker_avar_closed_form() -> None:
    b = 3e-4
    ms = np.array([1, 2, 3, 5, 10, 37, 100])
    got = N.flicker_avar(ms / RATE, RATE, b)
    for m, v in zip(ms, got, strict=True):
        quad = integrate.quad(lambda u, m=m: np.sin(m * u) ** 4 / np.sin(u) ** 3, 0.0,
                              math.pi / 2, limit=2000, epsabs=0, epsrel=1e-12)[0]
        assert v == pytest.approx(2.0 * b**2 * quad / (math.pi * m**2), rel=1e-10)
    assert got[0] == pytest.approx(2.0 * b**2 / math.pi, rel=1e-14)  # Σ g² of (1−z⁻¹)^½ = 4/π
    assert got[1] == pytest.approx(1.6 * b**2 / math.pi, rel=1e-14)  # I(2) = 16/5
    floor = 2.0 * math.log(2.0) / math.pi * b**2
    big = N.flicker_avar(np.array([1e3, 1e4, 1e6]) / RATE, RATE, b)
    assert np.all(np.diff(np.concatenate((got, big))) < 0) and np.all(big > floor)
    assert big[-1] / floor - 1.0 < 1e-10
    with pytest.raises(InputError, match="taus"):
        N.flicker_avar([0.015], RATE, b)


def test_flicker_psd_welch() -> None:
    # Welch, Hann (periodic), no overlap, K = 512 segments of 4096. Per bin P̂/S ≈ χ²₂/2 mean
    # of K segments (variance 1/K); adjacent Hann bins have power correlation (2/3)² and
    # (1/6)² at distance 1, 2, so the band mean of J bins has variance ≈ 1.944/(K J). The
    # Hann smoothing bias for S ∝ 1/f is ≈ 1/(3 j²) at bin j (≤ 3e-4 for j ≥ 32), negligible.
    # (Monte Carlo over 100 seeds: mean z ≈ 0, sd(z) = 1.06 … 1.10, i.e. the slope inside the
    # band adds ~10 % to this variance: the 5σ bound is still >= 4.5 true σ, p <= 7e-6.)
    b, nseg, k = 2e-4, 4096, 512
    y = N.flicker(nseg * k, RATE, b, np.random.default_rng(10))
    f, p = signal.welch(y, fs=RATE, window="hann", nperseg=nseg, noverlap=0)
    # exact discrete two-sided PSD B²τ_s/(2 sin(πfτ_s)) → B²/(2πf); one-sided = 2×
    for j0, j1 in ((32, 128), (128, 512)):
        sel = slice(j0, j1)
        expect = 2.0 * b**2 * TAU_S / (2.0 * np.sin(math.pi * f[sel] * TAU_S))
        ratio = p[sel] / expect
        sd = math.sqrt(1.944 / (k * ratio.size))
        assert abs(ratio.mean() - 1.0) <= Z_MAX * sd
    low = slice(32, 64)  # in the low band the plain B²/(2πf) holds to 1e-3
    plain = 2.0 * b**2 / (2.0 * math.pi * f[low])
    assert abs(np.mean(p[low] / plain) - 1.0) <= Z_MAX * math.sqrt(1.944 / (k * 32)) + 1e-3


# --------------------------------------------------------------------------- generator

AXES = [AxisNoise("gyro", white=1e-3, bias_instability=1e-4, random_walk=1e-5,
                  gauss_markov=(GaussMarkov(2e-4, 3.0),), ramp=1e-6, turn_on_bias=1e-3),
        AxisNoise("accel", white=2e-3, bias_instability=3e-4)]


def _run(chunks: list[int], block: int = 65536, mode: str = "flicker") -> np.ndarray:
    g = N.NoiseGenerator(AXES, 200.0, np.random.default_rng(42), block=block,
                         bias_instability=mode)  # type: ignore[arg-type]
    out = np.concatenate([g.take(c) for c in chunks])
    assert g.samples_emitted == sum(chunks)
    return out


def test_generator_chunk_invariance() -> None:
    total = 150_001
    ref = _run([total], block=65536)
    assert ref.shape == (total, 2)
    assert np.array_equal(ref, _run([1, 0, 2, 65533, 65536, 18929], block=65536))
    assert np.array_equal(ref, _run([70_000, 80_001], block=65536))
    assert np.array_equal(ref, _run([total], block=7001))  # documented: independent of block
    rng = np.random.default_rng(1)
    cuts = np.sort(rng.choice(total, 40, replace=False))
    assert np.array_equal(ref, _run(list(np.diff(np.concatenate(([0], cuts, [total]))))))


def test_generator_bounded_memory() -> None:
    g = N.NoiseGenerator(AXES, 200.0, np.random.default_rng(1), block=8192)
    g.take(10 * 8192)
    before = g.state_nbytes
    g.take(100 * 8192)
    assert g.state_nbytes == before
    assert before < 2_000_000


def test_generator_channels_independent_and_spawned() -> None:
    a = AxisNoise("gyro", white=1.0)
    g = N.NoiseGenerator([a, a], RATE, np.random.default_rng(3))
    y = g.take(200_000)
    assert g.n_channels == 2
    r = float(np.corrcoef(y.T)[0, 1])
    assert abs(r) <= Z_MAX / math.sqrt(200_000)


def test_validation_names_parameter() -> None:
    rng = np.random.default_rng(0)
    a = AxisNoise("gyro", white=1.0)
    cases: list[tuple[str, Callable[[], object]]] = [
        ("rate_hz", lambda: N.white(3, 0.0, 1.0, rng)),
        ("rate_hz", lambda: N.NoiseGenerator([a], -1.0, rng)),
        ("n", lambda: N.random_walk(-1, RATE, 1.0, rng)),
        ("n", lambda: N.NoiseGenerator([a], RATE, rng).take(-2)),
        ("axes", lambda: N.NoiseGenerator(a, RATE, rng)),  # type: ignore[arg-type]
        ("axes", lambda: N.NoiseGenerator([], RATE, rng)),
        (r"axes\[1\]", lambda: N.NoiseGenerator([a, 3], RATE, rng)),  # type: ignore[list-item]
        ("quantum", lambda: N.Quantizer([-1.0], RATE)),
        ("residual", lambda: N.Quantizer([1.0], RATE, residual=[1.0])),
        ("x", lambda: N.Quantizer([1.0, 1.0], RATE).apply(np.zeros((3, 1)))),
        ("block", lambda: N.NoiseGenerator([a], RATE, rng, block=0)),
        ("bias_instability", lambda: N.NoiseGenerator(
            [a], RATE, rng, bias_instability="gm")),  # type: ignore[arg-type]
        ("rng", lambda: N.flicker(3, RATE, 1.0, 5)),  # type: ignore[arg-type]
        ("tau_c", lambda: N.gauss_markov(3, RATE, 1.0, 0.0, rng)),
        ("sigma", lambda: N.turn_on_bias([-1.0], rng)),
        ("coefficient", lambda: N.flicker(3, RATE, -1.0, rng)),
    ]
    for name, fn in cases:
        with pytest.raises(InputError, match=name):
            fn()
