"""Exact expectations of the Allan-family estimators for linearly filtered white noise.

Shared by ``tests/unit/stats/test_coverage_truth.py`` (checks against closed forms and a brute
force covariance matrix) and ``tests/integration/test_interval_coverage.py`` (Monte Carlo
coverage of the confidence intervals).

Model (τ0 = 1 s): rate samples ``y = Σ_src h_src ∗ w_src`` with independent unit white
sequences ``w_src`` that start at sample 0 (no history), phase ``x[0] = 0``,
``x[t] = Σ_{k<t} y[k]`` (:func:`imunoise.stats.kernels.phase_from_rate` with τ0 = 1). Then
``x = P ∗ w`` with ``P[t] = Σ_{u<t} h[u]``, and a phase stencil ``z_i = Σ_q c[q] x[i + q]`` has
``z_i = Σ_l w_l G[i − l]`` with ``G[s] = Σ_q c[q] P[q + s]`` (the cross-correlation of the
stencil with P). Hence ``E[z_i²] = Σ_{s ≤ i} G[s]²``: one cumulative sum per m gives every
term's expectation, and the estimator's expectation is the mean over its index set. Stationary
processes started in their stationary state (Gauss-Markov) use the rate autocovariance instead:
``E[z²] = Σ_lag R_y(lag) (b ⋆ b)(lag)`` with ``b`` the stencil on the rate samples.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.signal import fftconvolve

#: Statistics whose exact expectation is available here.
TRUTH_STATS = ("adev", "oadev", "mdev", "hdev", "ohdev")


@dataclass(frozen=True)
class Process:
    """A rate process: causal filters of unit white sequences, or a stationary autocovariance.

    Attributes
    ----------
    name : str
        Label.
    filters : tuple of callables n -> ndarray
        Impulse responses h (length n) of the independent sources (empty for ``acov``).
    acov : callable lags -> ndarray, optional
        Rate autocovariance R_y(lag) of a stationary process started in its stationary state.
    """

    name: str
    filters: tuple[Callable[[int], np.ndarray], ...] = ()
    acov: Callable[[np.ndarray], np.ndarray] | None = None


def kasdin_h(n: int) -> np.ndarray:
    """Kasdin-Walter flicker filter h_0 = 1, h_k = h_(k−1) (k − ½)/k, (n,)."""
    k = np.arange(1, n, dtype=float)
    return np.concatenate(([1.0], np.cumprod((k - 0.5) / k)))


def white_process() -> Process:
    """White rate noise of unit variance (white FM: ARW / VRW)."""
    return Process("white", (lambda n: np.eye(1, n)[0],))


def flicker_process() -> Process:
    """Kasdin flicker rate noise (flicker FM: bias instability), unit innovations, no history."""
    return Process("flicker", (kasdin_h,))


def random_walk_process() -> Process:
    """Rate random walk as IMU data see it: interval averages of a Wiener process (K = 1/√s).

    ``y_k = W(k) + ΔW_k / 2 + b_k``: the average over [k, k+1] of a Wiener process from W(0) = 0
    is the start value plus half the increment plus an independent bridge term of variance
    1/12 (the exact joint Gaussian, as :func:`imunoise.simulate.noise.random_walk`). Two
    sources: h1 = (½, 1, 1, ...) on the increments, h2 = δ/√12 on the bridge terms.
    """
    def h1(n: int) -> np.ndarray:
        h = np.ones(n)
        h[0] = 0.5
        return h

    return Process("averaged_random_walk", (h1, lambda n: np.eye(1, n)[0] / np.sqrt(12.0)))


def discrete_random_walk_process() -> Process:
    """Discrete rate random walk ``y_k = Σ_{l<=k} w_l`` (h = ones), unit steps."""
    return Process("random_walk", (lambda n: np.ones(n),))


def gauss_markov_process(phi: float) -> Process:
    """Stationary AR(1) rate noise ``y_k = φ y_(k−1) + √(1−φ²) w_k``, unit variance."""
    def acov(lags: np.ndarray) -> np.ndarray:
        return np.asarray(phi ** np.abs(lags), dtype=float)

    return Process(f"gauss_markov(phi={phi:g})", acov=acov)


def simulate(proc: Process, n: int, k: int, rng: np.random.Generator,
             phi: float | None = None) -> np.ndarray:
    """k independent records of n rate samples of ``proc``, shape (n, k) (Fortran order).

    Gauss-Markov needs ``phi`` (the same as in :func:`gauss_markov_process`).
    """
    if proc.acov is not None:
        if phi is None:
            raise ValueError("phi is needed for the Gauss-Markov process")
        from scipy.signal import lfilter
        w = rng.standard_normal((n, k))
        zi = (phi * rng.standard_normal(k))[None, :]  # y_(-1) ~ N(0, 1): stationary start
        y: np.ndarray = lfilter([np.sqrt(1.0 - phi**2)], [1.0, -phi], w, axis=0, zi=zi)[0]
        return np.asfortranarray(y)
    out = np.zeros((n, k))
    for hf in proc.filters:
        h = hf(n)
        w = rng.standard_normal((n, k))
        if np.count_nonzero(h) == 1 and h[0] != 0.0:
            out += h[0] * w
        elif np.all(h[1:] == h[1]):  # h0, c, c, c, ...: a running sum
            out += (h[0] - h[1]) * w + h[1] * np.cumsum(w, axis=0)
        else:
            out += fftconvolve(w, h[:, None], axes=0)[:n]
    return np.asfortranarray(out)


# ------------------------------------------------------------------------------------ stencils


def _stencil(stat: str, m: int) -> tuple[np.ndarray, int, int]:
    """(phase stencil c of one term, term index step, normalisation) for ``stat`` at m.

    The step is m for the non-overlapping statistics and 1 otherwise; the estimate is
    var = mean(z²) / norm (τ = m τ0, τ0 = 1).
    """
    if stat in ("adev", "oadev"):
        c = np.zeros(2 * m + 1)
        c[[0, m, 2 * m]] = (1.0, -2.0, 1.0)
        return c, (m if stat == "adev" else 1), 2 * m * m
    if stat in ("hdev", "ohdev"):
        c = np.zeros(3 * m + 1)
        c[[0, m, 2 * m, 3 * m]] = (-1.0, 3.0, -3.0, 1.0)
        return c, (m if stat == "hdev" else 1), 6 * m * m
    if stat == "mdev":
        base = np.zeros(2 * m + 1)
        base[[0, m, 2 * m]] = (1.0, -2.0, 1.0)
        c = np.convolve(base, np.ones(m))  # Σ_{i=j}^{j+m−1} Δ²x_i, length 3m
        return c, 1, 2 * m**4
    raise ValueError(f"no exact truth for {stat!r}")


def n_terms(stat: str, n_phase: int, m: int) -> int:
    """Number of terms of ``stat`` at m for n_phase phase points (as imunoise counts them)."""
    c, step, _ = _stencil(stat, m)
    return (n_phase - len(c)) // step + 1


def expected_variance(proc: Process, stat: str, n_rate: int, ms: Sequence[int]) -> np.ndarray:
    """E[σ̂²(m)] of ``stat`` for records of n_rate samples of ``proc``, exact, (len(ms),)."""
    n_phase = n_rate + 1
    out = np.empty(len(ms))
    ps: list[np.ndarray] = []
    if proc.acov is None:
        for hf in proc.filters:
            h = hf(n_rate)
            ps.append(np.concatenate(([0.0], np.cumsum(h))))  # P[t] = Σ_{u<t} h[u], (n_phase,)
    for i, m in enumerate(ms):
        c, step, norm = _stencil(stat, int(m))
        big_l = len(c)
        idx = np.arange(0, n_phase - big_l + 1, step)
        if proc.acov is not None:
            # on the rate samples: z = Σ_k y[k] Σ_{q>k} c[q] = −Σ_k y[k] Σ_{q<=k} c[q]
            b = -np.cumsum(c)[:-1]
            bb = fftconvolve(b, b[::-1]) if len(b) > 64 else np.convolve(b, b[::-1])
            lags = np.arange(-(len(b) - 1), len(b))
            ez2 = np.full(idx.size, float(np.sum(proc.acov(lags) * bb)))
        else:
            ez2 = np.zeros(idx.size)
            for p in ps:
                # G[s] for s = −(L−1) ... n_phase − L: correlation of c with P (P = 0 before 0)
                g = fftconvolve(p, c[::-1]) if big_l > 64 else np.convolve(p, c[::-1])
                # np.convolve(p, c[::-1])[j] = Σ_q c[q] p[j − (L−1) + q]  ⇒  s = j − (L − 1)
                cum = np.cumsum(g**2)
                ez2 += cum[idx + big_l - 1]
        out[i] = float(np.mean(ez2)) / norm
    return out


def brute_force_variance(proc: Process, stat: str, n_rate: int, ms: Sequence[int]) -> np.ndarray:
    """The same expectation from the full (n_rate × n_rate) rate covariance (small n only)."""
    t = np.arange(n_rate)
    if proc.acov is not None:
        cov = proc.acov(t[:, None] - t[None, :])
    else:
        cov = np.zeros((n_rate, n_rate))
        for hf in proc.filters:
            h = hf(n_rate)
            # y = T w with T[k, l] = h[k − l] (k >= l)
            lag = t[:, None] - t[None, :]
            tm = np.where(lag >= 0, h[np.clip(lag, 0, None)], 0.0)
            cov += tm @ tm.T
    # x = S y, S[t, k] = 1 for k < t
    s = np.tril(np.ones((n_rate + 1, n_rate)), -1)
    cx = s @ cov @ s.T
    out = np.empty(len(ms))
    for i, m in enumerate(ms):
        c, step, norm = _stencil(stat, int(m))
        vals = []
        for start in range(0, n_rate + 1 - len(c) + 1, step):
            a = np.zeros(n_rate + 1)
            a[start:start + len(c)] = c
            vals.append(a @ cx @ a)
        out[i] = float(np.mean(vals)) / norm
    return out
