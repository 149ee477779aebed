"""Tests of imunoise.stats.edf: Greenhall EDF, TOTDEV EDF, chi-square intervals.

Independent references: allantools.edf_greenhall (LGPL, called only), the Stable32 1.60
tables of PHASE.DAT, brute-force sums, high-precision decimal arithmetic and Monte Carlo.
"""

from __future__ import annotations

import itertools
import math
import warnings
from decimal import Decimal, localcontext

import numpy as np
import pytest
from scipy import integrate, stats

from imunoise.errors import InputError, InsufficientDataError
from imunoise.stats import edf as conf
from imunoise.stats.edf import (
    DeviationInterval,
    chi2_interval,
    greenhall_edf,
    totdev_edf,
)
from tests.conftest import REFERENCE

PHASE_DAT_DIR = REFERENCE / "phase_dat"

#: name -> (d, overlapping, modified)
FLAGS = {
    "avar": (False, False),
    "oavar": (True, False),
    "mvar": (True, True),
}
MS = (1, 2, 3, 8, 33, 64, 128, 1000, 10**5)
NS = (1001, 10**4, 10**7)


def _sum_geometry(d: int, m: int, n: int, overlapping: bool, modified: bool) -> tuple[int, int]:
    """(M, J) of Greenhall's algorithm."""
    f = 1.0 if modified else float(m)
    s = m if overlapping else 1
    n_sum = 1 + math.floor(s * (n - (m / f + m * d)) / m)
    return n_sum, min(n_sum, (d + 1) * s)


def _exact_sum_edf(alpha: int, d: int, m: int, n: int, overlapping: bool, modified: bool) -> float:
    """EDF from the full BasicSum, no J_max, with Greenhall's filter factor choice.

    F = 1 if modified; unmodified: F = m for flicker PM or m (d + 1) <= J_max, else F = inf
    (Greenhall's switch; F = m and F = inf differ by O(1/m) in sz(0)).
    """
    if modified:
        f = 1.0
    elif alpha == 1 or m * (d + 1) <= conf._JMAX:
        f = float(m)
    else:
        f = math.inf
    s = m if overlapping else 1
    n_sum, j = _sum_geometry(d, m, n, overlapping, modified)
    inv = conf._basic_sum(j, n_sum, s, f, alpha, d) / (n_sum * conf._sz0(f, alpha, d) ** 2)
    return 1.0 / inv


def _grid() -> list[tuple[int, int, str, int, int]]:
    out = []
    for d in (2, 3):
        for name in FLAGS:
            for alpha in range(2, -5, -1):
                if alpha + 2 * d <= 1:
                    continue
                for m in MS:
                    for n in NS:
                        if n >= _min_points(d, m, *FLAGS[name]):
                            out.append((alpha, d, name, m, n))
    return out


def _min_points(d: int, m: int, overlapping: bool, modified: bool) -> float:
    return (m if modified else 1) + m * d


# ---------------------------------------------------------------- allantools cross-check


@pytest.fixture(scope="module")
def allantools_edf():  # type: ignore[no-untyped-def]
    at = pytest.importorskip("allantools")
    return at.edf_greenhall


def test_greenhall_vs_allantools(allantools_edf) -> None:  # type: ignore[no-untyped-def]
    """Every alpha, d in (2, 3), AVAR/OAVAR/MVAR(+d=3 'MHVAR'), the m and n grid of the brief.

    Measured: worst 9.5e-7 where the exact sum is used (that one is allantools' own
    cancellation at F = 1e5, see test_sx_large_f_matches_decimal), worst 1.67e-3 in the
    large-J regime (Greenhall's rounded tables and his coarse-grid trick for r < d + 1, which
    our truncated exact integrals replace; see test_limit_close_to_exact_sum).
    """
    worst_exact = 0.0
    worst_limit = 0.0
    skipped = 0
    for alpha, d, name, m, n in _grid():
        ov, mod = FLAGS[name]
        mine = greenhall_edf(alpha, d, m, n, overlapping=ov, modified=mod)
        assert math.isfinite(mine) and mine > 0.0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                ref = float(allantools_edf(alpha, d, m, n, overlapping=ov, modified=mod))
            except Exception:  # allantools lacks table entries (d=3, alpha=-4, overlapped)
                ref = math.nan
        if not math.isfinite(ref):
            skipped += 1
            continue
        rel = abs(mine / ref - 1.0)
        _, j = _sum_geometry(d, m, n, ov, mod)
        exact_path = j <= conf._JMAX or (alpha == 2 and not mod)
        if exact_path:
            worst_exact = max(worst_exact, rel)
            assert rel < 1.5e-6, (alpha, d, name, m, n, mine, ref)
        else:
            worst_limit = max(worst_limit, rel)
            assert rel < 2e-3, (alpha, d, name, m, n, mine, ref)
    assert worst_exact < 1.5e-6 and worst_limit < 2e-3
    assert skipped <= 12  # only d = 3, alpha = -4, OHVAR with J > 100


def test_d1_vs_allantools(allantools_edf) -> None:  # type: ignore[no-untyped-def]
    for name, (ov, mod) in FLAGS.items():
        for alpha in (2, 1, 0):
            for m in (1, 4, 33, 200):
                mine = greenhall_edf(alpha, 1, m, 10**4, overlapping=ov, modified=mod)
                ref = float(allantools_edf(alpha, 1, m, 10**4, overlapping=ov, modified=mod))
                assert mine == pytest.approx(ref, rel=2e-3), (name, alpha, m)


# ---------------------------------------------------------------- internal consistency


@pytest.mark.parametrize(
    ("alpha", "d", "m", "n", "ov", "mod", "tol"),
    [
        (0, 2, 64, 10**6, True, False, 5e-4),  # measured 3.1e-4 (Riemann error at S = 64)
        (0, 2, 34, 10**6, True, False, 2e-3),  # measured 1.1e-3, S = 34 just above J_max
        (-1, 2, 128, 10**6, True, False, 2e-4),
        (-2, 2, 1000, 10**6, True, False, 1e-6),
        (-3, 3, 64, 10**6, True, False, 1e-4),
        (-4, 3, 64, 10**6, True, False, 1e-4),
        (0, 2, 128, 10**6, True, True, 1e-4),
        (-1, 2, 1000, 10**6, True, True, 1e-4),
        (2, 3, 128, 1001, True, True, 2e-4),  # r = 3.83 in (d, d + 1)
        (0, 2, 128, 600, True, False, 2e-4),  # r = 2.69 < d + 1
        (0, 2, 128, 500, True, True, 1e-4),  # r = 0.91
        (1, 2, 128, 10**6, True, False, 8e-3),  # flicker PM: Greenhall's own approximation
        (1, 2, 128, 400, True, False, 8e-3),
    ],
)
def test_limit_close_to_exact_sum(
    alpha: int, d: int, m: int, n: int, ov: bool, mod: bool, tol: float
) -> None:
    """Large-J Riemann limit vs the full BasicSum evaluated without J_max."""
    _, j = _sum_geometry(d, m, n, ov, mod)
    assert j > conf._JMAX
    limit = greenhall_edf(alpha, d, m, n, overlapping=ov, modified=mod)
    exact = _exact_sum_edf(alpha, d, m, n, ov, mod)
    assert limit == pytest.approx(exact, rel=tol)


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
@pytest.mark.parametrize("modified", [True, False])
@pytest.mark.parametrize("d", [1, 2, 3])
def test_riemann_coefficients_vs_quad(d: int, modified: bool) -> None:
    """tanh-sinh integrals vs scipy's adaptive quadrature, full and truncated ranges."""
    f = 1.0 if modified else math.inf
    for alpha in range(2, -5, -1):
        if alpha + 2 * d <= 1 or (alpha == 2 and not modified):
            continue

        def sq(t: float, alpha: int = alpha) -> float:
            return float(conf._sz(np.array([t]), f, alpha, d)[0] ** 2)

        for r_max in (float(d + 1), 0.7, 2.5):
            upper = min(r_max, d + 1.0)
            edges = [*np.arange(0.0, upper, 1.0), upper]
            scale = sq(0.5)
            q0 = q1 = 0.0
            for a, b in itertools.pairwise(edges):
                q0 += integrate.quad(sq, a, b, epsabs=1e-15 * scale, epsrel=1e-13, limit=500)[0]
                q1 += integrate.quad(
                    lambda t: t * sq(t), a, b, epsabs=1e-15 * scale, epsrel=1e-13, limit=500
                )[0]
            a0, a1 = conf._riemann_coefficients(alpha, d, modified, r_max)
            assert a0 == pytest.approx(2 * q0, rel=1e-11)
            assert a1 == pytest.approx(2 * q1, rel=1e-11)


def test_riemann_coefficients_match_greenhall_table_values() -> None:
    """Normalised a0, a1 against a few of Greenhall's published (rounded) values."""
    # modified, white PM: exact rationals 7/9, 1/2 (d=2) and 22/25, 2/3 (d=3)
    for d, (e0, e1) in {2: (7 / 9, 0.5), 3: (22 / 25, 2 / 3), 1: (2 / 3, 1 / 3)}.items():
        a0, a1 = conf._riemann_coefficients(2, d, True, float(d + 1))
        s0 = conf._sz0(1.0, 2, d) ** 2
        assert a0 / s0 == pytest.approx(e0, rel=1e-12)
        assert a1 / s0 == pytest.approx(e1, rel=1e-12)
    a0, a1 = conf._riemann_coefficients(0, 2, True, 3.0)
    s0 = conf._sz0(1.0, 0, 2) ** 2
    assert a0 / s0 == pytest.approx(1.033, abs=6e-4)
    assert a1 / s0 == pytest.approx(0.607, abs=6e-4)


@pytest.mark.parametrize("alpha", [1, 0, -1, -2, -3, -4])
def test_sx_large_f_matches_decimal(alpha: int) -> None:
    """The cancellation-free sx at F = 1e5 vs a 60-digit decimal evaluation of the definition."""
    f = 1e5
    ts = [0.0, 1.5e-5, 3e-5, 0.25, 1.0, 2.0, 3.0 - 1e-5, 3.5]

    def sw_dec(t: Decimal) -> Decimal:
        at = abs(t)
        lg = at.ln() if at != 0 else Decimal(0)
        table = {
            1: t**2 * lg,
            0: at**3,
            -1: -(t**4) * lg,
            -2: -(at**5),
            -3: t**6 * lg,
            -4: at**7,
        }
        return table[alpha]

    mine = conf._sx(np.array(ts), f, alpha)
    with localcontext() as ctx:
        ctx.prec = 60
        h = Decimal(1) / Decimal(int(f))
        for t, got in zip(ts, mine, strict=True):
            td = Decimal(repr(t))
            ref = Decimal(int(f)) ** 2 * (2 * sw_dec(td) - sw_dec(td - h) - sw_dec(td + h))
            assert got == pytest.approx(float(ref), rel=1e-12, abs=1e-12), t


def test_white_pm_closed_form_equals_basic_sum() -> None:
    """Case 4 closed form == BasicSum with F = m (phase samples independent)."""
    for d in (1, 2, 3):
        for ov in (True, False):
            for m in (1, 2, 5, 16):
                for n in (60, 200, 5000):
                    if n < 1 + m * d:
                        continue
                    closed = greenhall_edf(2, d, m, n, overlapping=ov, modified=False)
                    assert closed == pytest.approx(
                        _exact_sum_edf(2, d, m, n, ov, False), rel=1e-9
                    ), (d, ov, m, n)


def test_summand_counts() -> None:
    """M equals the number of terms of each estimator."""
    n, m = 1001, 8
    assert _sum_geometry(2, m, n, True, False)[0] == n - 2 * m
    assert _sum_geometry(2, m, n, False, False)[0] == (n - 1) // m - 1
    assert _sum_geometry(2, m, n, True, True)[0] == n - 3 * m + 1
    assert _sum_geometry(3, m, n, False, False)[0] == (n - 1) // m - 2


@pytest.mark.parametrize(
    ("kind", "alpha"), [("avar", 0), ("mvar", 0), ("oavar", 2), ("mvar", 2), ("oavar", -2)]
)
def test_edf_monte_carlo(kind: str, alpha: int) -> None:
    """edf = 2 E[V]^2 / Var[V] of simulated variance estimates, within sampling error.

    3000 records of 1001 phase points, m = 8; the relative standard error of the Monte Carlo
    edf is ~3-4 %. (OAVAR of white FM is left out on purpose: see
    test_unmodified_white_fm_model.)
    """
    rng = np.random.default_rng(12345)
    n_phase, m, reps = 1001, 8, 3000
    ov, mod = FLAGS[kind]
    edf = greenhall_edf(alpha, 2, m, n_phase, overlapping=ov, modified=mod)
    w = rng.standard_normal((reps, n_phase - 1))
    if alpha == 2:
        x = rng.standard_normal((reps, n_phase))
    else:
        y = w if alpha == 0 else np.cumsum(w, axis=1)
        x = np.concatenate([np.zeros((reps, 1)), np.cumsum(y, axis=1)], axis=1)
    if mod:
        c = np.concatenate([np.zeros((reps, 1)), np.cumsum(x, axis=1)], axis=1)
        sums = c[:, m:] - c[:, :-m]  # sums of m consecutive phases
        dd = (sums[:, 2 * m :] - 2 * sums[:, m:-m] + sums[:, : -2 * m]) / m
    else:
        dd = x[:, 2 * m :] - 2 * x[:, m:-m] + x[:, : -2 * m]
        if not ov:
            dd = dd[:, ::m]
    v = np.mean(dd**2, axis=1)
    edf_mc = 2.0 * np.mean(v) ** 2 / np.var(v, ddof=1)
    assert edf_mc == pytest.approx(edf, rel=0.1)


def test_unmodified_white_fm_model() -> None:
    """Documented finding: Greenhall's F = m sum is not the EDF of sampled random-walk phase.

    For phase that is the running sum of white rate samples (IMU angle random walk) the
    OAVAR summands are differences of two adjacent m-sums of independent samples, whose exact
    EDF is the F = inf BasicSum. Greenhall's algorithm (and so Stable32 and allantools) uses
    F = m for m (d+1) <= 100, modelling phase samples that are themselves tau0-averages: its
    EDF is 17 % high at m = 1 and 9 % low at m = 8 (Monte Carlo confirms 664 and 183), and it
    jumps by 3 % between m = 33 and 34 where it switches to F = inf. We keep Greenhall's
    values (they are what Stable32 prints).
    """

    def exact(m: int, n: int) -> float:
        h = np.r_[-np.ones(m), np.ones(m)]
        ac = np.correlate(h, h, "full")[2 * m - 1 :]
        rho = ac / ac[0]
        n_sum = n - 2 * m
        j = np.arange(rho.size)
        wgt = np.where(j < n_sum, 1.0 - j / n_sum, 0.0)
        return float(n_sum / (rho[0] ** 2 + 2.0 * np.sum(wgt[1:] * rho[1:] ** 2)))

    for m, ratio in ((1, 1.174), (8, 0.913)):
        n_sum, j = _sum_geometry(2, m, 1001, True, False)
        f_inf = 1.0 / (
            conf._basic_sum(j, n_sum, m, math.inf, 0, 2) / (n_sum * conf._sz0(math.inf, 0, 2) ** 2)
        )
        assert f_inf == pytest.approx(exact(m, 1001), rel=1e-12)
        g = greenhall_edf(0, 2, m, 1001, overlapping=True, modified=False)
        assert g / exact(m, 1001) == pytest.approx(ratio, abs=2e-3)
    low = greenhall_edf(0, 2, 33, 10**6, overlapping=True, modified=False) * 33
    high = greenhall_edf(0, 2, 34, 10**6, overlapping=True, modified=False) * 34
    assert high / low == pytest.approx(1.030, abs=2e-3)


def test_edf_is_cached() -> None:
    # Speed is a benchmark matter (benchmarks/allan_bench.py); here: repeated calls hit the cache.
    conf._greenhall_edf_cached.cache_clear()
    for _ in range(2):
        for alpha in (2, 1, 0, -1, -2):
            for k in range(25):
                greenhall_edf(alpha, 2, 2**k, 10**8, overlapping=True, modified=False)
    info = conf._greenhall_edf_cached.cache_info()
    assert info.misses == 125 and info.hits >= 125


# ---------------------------------------------------------------- parameter errors


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"alpha": -3, "d": 2}, "alpha"),
        ({"alpha": -1, "d": 1}, "alpha"),
        ({"alpha": 3}, "alpha"),
        ({"alpha": 0.5}, "alpha"),
        ({"d": 4}, "d"),
        ({"d": 0}, "d"),
        ({"m": 0}, "m"),
        ({"m": 2.0}, "m"),
        ({"n_phase": 0}, "n_phase"),
    ],
)
def test_greenhall_bad_parameters(kwargs: dict[str, object], word: str) -> None:
    args: dict[str, object] = {"alpha": 0, "d": 2, "m": 4, "n_phase": 1000}
    args.update(kwargs)
    with pytest.raises(InputError, match=word):
        greenhall_edf(**args, overlapping=True, modified=False)  # type: ignore[arg-type]


def test_greenhall_insufficient_data() -> None:
    with pytest.raises(InsufficientDataError, match="n_phase"):
        greenhall_edf(0, 2, 100, 200, overlapping=True, modified=False)
    with pytest.raises(InsufficientDataError):
        greenhall_edf(0, 2, 100, 299, overlapping=True, modified=True)
    assert greenhall_edf(0, 2, 100, 201, overlapping=True, modified=False) > 0
    assert greenhall_edf(0, 2, 100, 300, overlapping=True, modified=True) > 0


# ---------------------------------------------------------------- TOTDEV


def test_totdev_edf_formula() -> None:
    assert totdev_edf(0, 1, 1001) == pytest.approx(1500.0)
    assert totdev_edf(-1, 10, 1001) == pytest.approx(1.17 * 100 - 0.22)
    assert totdev_edf(-2, 10, 1001) == pytest.approx(0.93 * 100 - 0.36)
    assert totdev_edf(-4, 10, 1001) == totdev_edf(-2, 10, 1001)
    assert totdev_edf(-3, 10, 1001) == totdev_edf(-2, 10, 1001)
    for alpha in (1, 2):
        assert totdev_edf(alpha, 8, 1001) == greenhall_edf(
            alpha, 2, 8, 1001, overlapping=True, modified=False
        )


def test_totdev_edf_floor_and_finite() -> None:
    for alpha in range(-4, 3):
        for m in (1, 500, 999, 1000, 5000):
            e = totdev_edf(alpha, m, 1001)
            assert math.isfinite(e) and e >= 1.0
    assert totdev_edf(-2, 1000, 1001) == 1.0
    with pytest.raises(InputError, match="n_phase"):
        totdev_edf(0, 1, 1)
    with pytest.raises(InputError, match="alpha"):
        totdev_edf(5, 1, 100)
    with pytest.raises(InputError, match="m"):
        totdev_edf(0, 0, 100)


# ---------------------------------------------------------------- chi-square interval


def test_chi2_interval_values_and_broadcast() -> None:
    dev = np.array([[1.0, 2.0, 3.0]])
    edf = np.array([[5.0], [50.0]])
    iv = chi2_interval(dev, edf, 0.683)
    assert isinstance(iv, DeviationInterval)
    assert iv.low.shape == iv.high.shape == (2, 3)
    assert np.all(iv.low < dev) and np.all(iv.high > dev)
    expect_low = 2.0 * math.sqrt(5.0 / stats.chi2.ppf(0.8415, 5.0))
    assert iv.low[0, 1] == pytest.approx(expect_low, rel=1e-12)
    # wider interval for fewer degrees of freedom
    assert iv.high[0, 0] - iv.low[0, 0] > iv.high[1, 0] - iv.low[1, 0]
    scalar = chi2_interval(1.0, 7.3, 0.9)
    assert scalar.low.shape == ()
    nan = chi2_interval(np.array([np.nan, 1.0]), 3.0, 0.683)
    assert np.isnan(nan.low[0]) and np.isfinite(nan.low[1])


def test_chi2_interval_large_edf_collapses() -> None:
    iv = chi2_interval(1.0, 1e7, 0.683)
    assert iv.low == pytest.approx(1.0, abs=1e-3) and iv.high == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize(
    ("dev", "edf", "c", "word"),
    [
        (1.0, 5.0, 0.0, "confidence"),
        (1.0, 5.0, 1.0, "confidence"),
        (1.0, 5.0, 1.5, "confidence"),
        (-1.0, 5.0, 0.5, "dev"),
        (np.inf, 5.0, 0.5, "dev"),
        (1.0, 0.0, 0.5, "edf"),
        (1.0, -2.0, 0.5, "edf"),
        (np.ones(3), np.ones(2), 0.5, "broadcast"),
    ],
)
def test_chi2_interval_bad(dev: object, edf: object, c: float, word: str) -> None:
    with pytest.raises(InputError, match=word):
        chi2_interval(dev, edf, c)  # type: ignore[arg-type]


# ---------------------------------------------------------------- Stable32 tables

STABLE32_TABLES = {
    "adev": (2, False, False),
    "oadev": (2, True, False),
    "mdev": (2, True, True),
    "tdev": (2, True, True),  # TDEV uses MVAR's EDF
    "hdev": (3, False, False),
    "ohdev": (3, True, False),
    "totdev": None,
}


def _read_table(name: str) -> list[list[float]]:
    path = PHASE_DAT_DIR / f"phase_dat_{name}_octave.txt"
    if not path.is_file():
        pytest.skip(f"Stable32 reference table {path} is absent")
    rows = []
    for line in path.read_text().splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            rows.append([float(v) for v in line.split()])
    return rows


@pytest.mark.parametrize("name", list(STABLE32_TABLES))
def test_stable32_octave_intervals(name: str) -> None:
    """Min/Max Sigma of Stable32 from Sigma + our EDF + chi-square, 1001 points, alpha = 0.

    Worst relative difference measured: 5.6e-4 (HDEV, AF = 128, Max). Finding: for
    EDF > 100 Stable32 uses the quantiles 0.84 / 0.16 instead of 0.8415 / 0.1585 (a rounded
    confidence); with those the large-EDF rows agree to <= 8e-5 (checked below), so the
    residual there is Stable32's, not the EDF's.
    """
    spec = STABLE32_TABLES[name]
    worst = 0.0
    for af, _tau, _count, alpha, lo, sigma, hi in _read_table(name):
        m = int(af)
        assert alpha == 0
        if spec is None:
            edf = totdev_edf(0, m, 1001)
        else:
            d, ov, mod = spec
            edf = greenhall_edf(0, d, m, 1001, overlapping=ov, modified=mod)
        iv = chi2_interval(sigma, edf, 0.683)
        rel = max(abs(float(iv.low) / lo - 1.0), abs(float(iv.high) / hi - 1.0))
        worst = max(worst, rel)
        assert rel < 6e-4, (name, m, edf)
        if edf > 100.0:
            low84 = sigma * math.sqrt(edf / stats.chi2.ppf(0.84, edf))
            high16 = sigma * math.sqrt(edf / stats.chi2.ppf(0.16, edf))
            assert low84 == pytest.approx(lo, rel=1e-4)
            assert high16 == pytest.approx(hi, rel=1e-4)
    assert worst < 5e-3  # the brief's 0.5 % bound, with a wide margin


# ------------------------------------------------------------------ spectral (profile) EDF

def _exact_edf_from_covariance(cov_y: np.ndarray, stat: str, m: int) -> float:
    """EDF = tr(AΣ)² / tr((AΣ)²) of the quadratic form of ``stat`` (brute force, small N)."""
    n = cov_y.shape[0]
    b, step = conf._rate_stencil(stat, m)
    rows = []
    for start in range(0, n - len(b) + 1, step):
        row = np.zeros(n)
        row[start:start + len(b)] = b
        rows.append(row)
    bm = np.array(rows)
    c = bm @ cov_y @ bm.T  # covariance of the terms
    return float(np.trace(c) ** 2 / np.sum(c * c))


def test_spectral_edf_white_fm_closed_form_and_greenhall() -> None:
    # OAVAR at m = 1 of N = 1000 white rate samples: M = 999 terms z_i = y_(i+1) − y_i,
    # ρ(1) = −1/2: 1/edf = (M + 2(M − 1)/4)/M² → edf = 2M²/(3M − 1) = 666.2
    exact = 2 * 999**2 / (3 * 999 - 1)
    got = conf.spectral_edf("oadev", 1, 1001, (1,), (0,))
    assert got == pytest.approx(exact, rel=1e-6)
    # Greenhall's τ0-filtered model (Stable32) says 782; his sampled (F = inf) sum 664
    assert greenhall_edf(0, 2, 1, 1001, overlapping=True, modified=False) == pytest.approx(
        782, abs=1)
    assert greenhall_edf(0, 2, 1, 1001, overlapping=True, modified=False,
                         sampled=True) == pytest.approx(exact, rel=5e-3)


@pytest.mark.parametrize("stat", ["adev", "oadev", "mdev", "hdev", "ohdev"])
@pytest.mark.parametrize("alpha", [0, -2])
def test_spectral_edf_equals_brute_force_for_discrete_power_laws(stat: str, alpha: int) -> None:
    """White (α = 0) and the discrete random walk (α = −2, |2 sin πf|^−2 exactly): the EDF from
    the full (N × N) covariance of the rate samples."""
    n = 160
    t = np.arange(n)
    if alpha == 0:
        cov = np.eye(n)
    else:
        cov = np.minimum(t[:, None], t[None, :]) + 1.0  # Σ_{l<=k} w_l from w_0
    for m in (1, 2, 5, 16):
        got = conf.spectral_edf(stat, m, n + 1, (1, 2, 4, 8, 16), (alpha,) * 5)
        assert got == pytest.approx(_exact_edf_from_covariance(cov, stat, m), rel=2e-3), m


def test_spectral_edf_profile_lowers_the_dof_of_a_gauss_markov_corner() -> None:
    """AR(1) rate noise (φ = e^(−1/32)) at m = 128 and 256: the exact EDF is 15-25 % below the
    white-FM EDF that its α = 0 at those τ would give; the profile (RRW below m = 64) brings
    the model to within 12 % of the exact value, a single power law is 17-35 % high."""
    n = 2048
    phi = math.exp(-1.0 / 32.0)
    t = np.arange(n)
    cov = phi ** np.abs(t[:, None] - t[None, :])
    ms = tuple(2**j for j in range(11))
    prof = (-2,) * 6 + (0,) * 5
    for m in (64, 128):
        exact = _exact_edf_from_covariance(cov, "oadev", m)
        single = conf.spectral_edf("oadev", m, n + 1, (m,), (0,))
        profiled = conf.spectral_edf("oadev", m, n + 1, ms, prof)
        assert single / exact - 1 > 0.15
        assert abs(profiled / exact - 1) < 0.12


def test_spectral_quantiles_one_term_is_chi2_1_and_equal_weights_chi2() -> None:
    ms = tuple(2**j for j in range(10))
    lo, hi = conf.spectral_quantiles("oadev", 512, (1025,), ms, (0,) * 10, 0.95)
    assert (lo, hi) == pytest.approx(tuple(stats.chi2.ppf([0.025, 0.975], 1)), rel=1e-9)
    # the saddle-point quantiles against Imhof's exact inversion and the chi-square
    lam = np.array([0.37, 0.29, 0.13, 0.06, 0.03, 0.12])
    lam = lam / lam.sum()
    nu = np.ones(lam.size)
    for p in (0.025, 0.1585, 0.8415, 0.975):
        sp = conf._weighted_chi2_ppf(p, lam, nu)
        ex = conf._weighted_chi2_ppf(p, lam, nu, exact=True)
        assert sp == pytest.approx(ex, rel=1.5e-2), p
    four = np.full(4, 0.25)
    assert conf._weighted_chi2_ppf(0.1585, four, np.ones(4), exact=True) == pytest.approx(
        stats.chi2.ppf(0.1585, 4) / 4, rel=1e-7)


def test_spectral_quantiles_exact_coverage_at_few_terms() -> None:
    """White FM OAVAR at m = N/4 (N = 2048): the probability that σ̂²/σ² falls inside the
    interval's quantiles is the nominal one under the exact distribution (Monte Carlo of the
    quadratic form itself, 20 000 records), whereas chi-square(edf) over-covers."""
    n, m, reps = 2048, 512, 20000
    ms = tuple(2**j for j in range(11))
    rng = np.random.default_rng(2)
    y = rng.standard_normal((reps, n))
    cs = np.concatenate((np.zeros((reps, 1)), np.cumsum(y, axis=1)), axis=1)
    z = cs[:, 2 * m:] - 2 * cs[:, m:-m] + cs[:, : -2 * m]
    ratio = np.mean(z**2, axis=1) / (2.0 * m)  # E = 2m (white FM, unit variance)
    edf = conf.spectral_edf("oadev", m, n + 1, ms, (0,) * 11)
    lo, hi = conf.spectral_quantiles("oadev", m, (n + 1,), ms, (0,) * 11, 0.683)
    inside = np.mean((ratio >= lo) & (ratio <= hi))
    chi_lo, chi_hi = stats.chi2.ppf([0.1585, 0.8415], edf) / edf
    inside_chi2 = np.mean((ratio >= chi_lo) & (ratio <= chi_hi))
    se = math.sqrt(0.683 * 0.317 / reps)
    assert abs(inside - 0.683) < 4 * se
    assert inside_chi2 - 0.683 > 6 * se  # measured +0.045
