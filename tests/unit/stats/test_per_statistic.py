"""Each statistic pays only for itself: per-statistic kernels against the pinned fused engine.

``tests/data/allan_reference.npz`` holds the output of the engine as it was before the per-statistic
kernels and the tabulated noise identification (every statistic computed in one fused pass,
the lag-1 ACF on the strided phase), generated from the data of :func:`_data` at octave and 10
per decade taus, plus the noise identification at every m for dmax = 1, 2, 3. Any subset of
statistics must reproduce it to 1e-12 relative (measured ≤ 2.5e-13: the phase is now built in
compensated blocks, :mod:`tests.unit.stats.test_phase`, and OAVAR alone sums in cache blocks;
both only reorder round-off), with the identified noise, the EDF and the method unchanged
(``mode="stable32"``: the reference predates the IMU interval model).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from imunoise.stats import deviations as allan
from imunoise.stats import kernels as K
from imunoise.stats import noise_id as NI

_REF = Path(__file__).resolve().parents[2] / "data" / "allan_reference.npz"
_METHODS = ("acf", "b1", "b1+rn", "carried")
_RATE = 100.0
_GRIDS: tuple[str | int, ...] = ("octave", 10)


def _data() -> np.ndarray:
    """(5000, 3) rate samples: white + random walk, plus 0, 1 and 10 x a random-run drift."""
    rng = np.random.default_rng(20261225)
    n = 5000
    w = rng.normal(size=(n, 3))
    rw = np.cumsum(1e-2 * rng.normal(size=(n, 3)), axis=0)
    fl = np.cumsum(np.cumsum(1e-4 * rng.normal(size=(n, 3)), axis=0), axis=0)
    return np.asarray(0.3 + w + rw + np.array([0.0, 1.0, 10.0]) * fl)


@pytest.fixture(scope="module")
def ref() -> dict[str, np.ndarray]:
    with np.load(_REF) as z:
        return {key: z[key] for key in z.files}


@pytest.fixture(scope="module")
def data() -> np.ndarray:
    return _data()


def _check(res: allan.AllanResult, ref: dict[str, np.ndarray], grid: str | int,
           exact: bool) -> None:
    key = f"{grid}_{res.stat}"
    np.testing.assert_array_equal(res.m, ref[f"{key}_m"])
    if exact:
        np.testing.assert_array_equal(res.deviation, ref[f"{key}_deviation"])
    else:
        np.testing.assert_allclose(res.deviation, ref[f"{key}_deviation"], rtol=1e-12, atol=0)
    np.testing.assert_array_equal(res.alpha, ref[f"{key}_alpha"])
    np.testing.assert_array_equal(res.edf, ref[f"{key}_edf"])


@pytest.mark.parametrize("grid", _GRIDS)
def test_all_statistics_fused_match_the_reference(
        data: np.ndarray, ref: dict[str, np.ndarray], grid: str | int) -> None:
    # the pinned reference predates the "imu" default: it is the Stable32 model
    for res in allan.deviations(data, _RATE, allan.STATS, taus=grid, mode="stable32"):
        # the reference's phase was one serial compensated sum; the blocked one differs by
        # round-off only (measured ≤ 2.5e-13 on these drift-laden channels)
        _check(res, ref, grid, exact=False)


@pytest.mark.parametrize("grid", _GRIDS)
@pytest.mark.parametrize("stat", allan.STATS)
def test_each_statistic_alone_matches_the_reference(
        data: np.ndarray, ref: dict[str, np.ndarray], grid: str | int, stat: str) -> None:
    _check(allan.deviation(data, _RATE, stat, taus=grid, mode="stable32"), ref, grid,
           exact=False)


def test_every_pair_and_the_benchmark_set_match_the_reference(
        data: np.ndarray, ref: dict[str, np.ndarray]) -> None:
    sets = [*itertools.combinations(allan.STATS, 2), ("oadev", "mdev", "tdev", "ohdev", "totdev")]
    for names in sets:
        for res in allan.deviations(data, _RATE, names, taus="octave", mode="stable32"):
            _check(res, ref, "octave", exact=False)


@pytest.mark.parametrize(("flags", "columns"), [
    (K.F_AVAR, {0}),
    (K.F_OAVAR, {1}),
    (K.F_TOTVAR, {1, 5}),  # TOTVAR's interior terms are the OAVAR sum
    (K.F_OAVAR | K.F_TOTVAR, {1, 5}),
    (K.F_MVAR, {2}),
    (K.F_HVAR, {3}),
    (K.F_OHVAR, {4}),
    (K.F_AVAR | K.F_HVAR, {0, 3}),
    (K.F_MVAR | K.F_OHVAR, {1, 2, 4, 5}),  # both third-difference sums: the fused pass
    (K.F_OAVAR | K.F_MVAR, {1, 2, 4, 5}),  # second and third differences: the fused pass
])
def test_kernel_computes_only_the_requested_sums(data: np.ndarray, flags: int,
                                                 columns: set[int]) -> None:
    """Columns not asked for stay NaN (not computed); the asked ones equal the fused pass."""
    x = K.phase_from_rate(np.ascontiguousarray(data[:, 1]), 1.0 / _RATE)
    ms = np.array([1000, 64, 7, 2, 1], dtype=np.int64)
    full = K.sums_for_m(x, ms, 63)
    part = K.sums_for_m(x, ms, flags)
    for c in range(K.N_SUMS):
        if c in columns:
            np.testing.assert_allclose(part[:, c], full[:, c], rtol=1e-12, atol=0)
        else:
            assert np.all(np.isnan(part[:, c])), f"column {c} computed for flags {flags}"


def test_kernels_return_nan_where_a_statistic_has_no_term() -> None:
    x = np.cumsum(np.random.default_rng(3).normal(size=10))
    ms = np.array([3, 4, 5], dtype=np.int64)  # n = 10 phase points
    # terms: OAVAR/TOTVAR n - 2m > 0, MVAR n - 3m + 1 > 0, OHVAR n - 3m > 0
    full = K.sums_for_m(x, ms, 63)
    for flags, col, defined in [(K.F_OAVAR, 1, [True, True, False]),
                                (K.F_MVAR, 2, [True, False, False]),
                                (K.F_OHVAR, 4, [True, False, False]),
                                (K.F_TOTVAR, 5, [True, True, False])]:
        got = K.sums_for_m(x, ms, flags)[:, col]
        assert list(np.isfinite(got)) == defined, (flags, got)
        assert list(np.isfinite(full[:, col])) == defined


@pytest.mark.parametrize("channel", [0, 1, 2])
def test_noise_identification_matches_the_reference_at_every_m(
        data: np.ndarray, ref: dict[str, np.ndarray], channel: int) -> None:
    x = K.phase_from_rate(np.ascontiguousarray(data[:, channel]), 1.0 / _RATE)
    ms = np.arange(1, (x.size - 1) // 2 + 1)
    shared: NI.Lag1Cache = {}
    for dmax in (1, 2, 3):
        for cache in (None, shared):  # alone, and sharing the lag-1 table across dmax
            nid = NI.identify_noise(x, ms, dmax, cache=cache)
            np.testing.assert_array_equal(nid.alpha, ref[f"nid_{channel}_{dmax}_alpha"])
            codes = np.array([_METHODS.index(q) for q in nid.method])
            np.testing.assert_array_equal(codes, ref[f"nid_{channel}_{dmax}_method"])


def test_lag1_table_equals_the_strided_definition(data: np.ndarray) -> None:
    """The decimated-copy table against the strided per-(m, d) kernel, 1e-12."""
    x = K.phase_from_rate(np.ascontiguousarray(data[:, 2]), 1.0 / _RATE)
    ms = np.array([1, 2, 3, 5, 16, 100, 166], dtype=np.int64)
    table = NI._lag1_table(x, ms, 3)
    for t, m in enumerate(ms):
        for d in range(4):
            r1, var = NI._lag1(x, int(m), d)
            assert table[t, d, 0] == pytest.approx(r1, rel=1e-12, abs=1e-12)
            assert table[t, d, 1] == pytest.approx(var, rel=1e-12)
