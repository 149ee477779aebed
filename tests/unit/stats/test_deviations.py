"""The Allan engine against published reference values, allantools and the theory."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from imunoise.errors import ImunoiseError, InputError, InsufficientDataError
from imunoise.stats import deviations as allan
from imunoise.stats import kernels as K
from tests.conftest import read_column, read_stable32, reference_dir

STAT_NAMES = {"ADEV": "adev", "OADEV": "oadev", "MDEV": "mdev", "TOTDEV": "totdev",
              "HDEV": "hdev", "TDEV": "tdev", "OHDEV": "ohdev"}


# ---------------------------------------------------------------------------------- NBS14


def _nbs14_1000_refs() -> list[tuple[str, list[float], list[float]]]:
    path = reference_dir("nbs14", "nbs14_1000_reference_devs.csv")
    out = []
    for line in path.read_text().splitlines():
        if line.startswith("#") or line.startswith("statistic"):
            continue
        parts = line.split(",")
        if parts[0] in STAT_NAMES:
            out.append((STAT_NAMES[parts[0]], [float(v) for v in parts[1:4]],
                        [float(v) for v in parts[4:7]]))
    return out


def test_nbs14_1000_point_every_statistic() -> None:
    y = read_column(reference_dir("nbs14", "nbs14_1000_freq.txt"))
    assert y.size == 1000
    refs = _nbs14_1000_refs()
    assert {r[0] for r in refs} == set(allan.STATS)
    for stat, taus, devs in refs:
        res = allan.deviation(y, 1.0, stat, taus=np.array(taus), data_type="rate")
        np.testing.assert_allclose(res.taus, taus)
        np.testing.assert_allclose(res.deviation[:, 0], devs, rtol=1e-4, err_msg=stat)


@pytest.mark.parametrize("source", ["freq", "phase"])
def test_nbs14_10_point(source: str) -> None:
    ref = reference_dir("nbs14")
    if source == "freq":
        data = read_column(ref / "nbs14_10_freq.txt")
        kw = {"data_type": "rate"}
    else:
        data = read_column(ref / "nbs14_10_phase.txt")
        kw = {"data_type": "phase"}
    for line in (ref / "nbs14_10_reference_devs.csv").read_text().splitlines():
        parts = line.split(",")
        if parts[0] not in STAT_NAMES:
            continue
        stat = STAT_NAMES[parts[0]]
        res = allan.deviation(data, 1.0, stat, taus=np.array([1.0, 2.0]), **kw)
        np.testing.assert_allclose(res.deviation[:, 0], [float(parts[1]), float(parts[2])],
                                   rtol=1e-4, err_msg=f"{stat} from {source}")


# ------------------------------------------------------------------------------ PHASE.DAT

PHASE_TABLES = ["adev", "oadev", "mdev", "tdev", "hdev", "ohdev", "totdev"]


def _phase_dat() -> np.ndarray:
    x = read_column(reference_dir("phase_dat", "PHASE.DAT"))
    assert x.size == 1001
    return x


@pytest.mark.parametrize("stat", PHASE_TABLES)
def test_phase_dat_all_tau_sigma(stat: str) -> None:
    path = reference_dir("phase_dat", f"phase_dat_{stat}.txt")
    table = read_stable32(path)
    res = allan.deviation(_phase_dat(), 1.0, stat, taus=table[:, 1], data_type="phase")
    np.testing.assert_array_equal(res.m, table[:, 0].astype(int))
    np.testing.assert_array_equal(res.n_terms, table[:, 2].astype(int))
    np.testing.assert_allclose(res.deviation[:, 0], table[:, 5], rtol=1e-4)


@pytest.mark.parametrize("stat", PHASE_TABLES)
def test_phase_dat_octave_sigma_and_interval(stat: str) -> None:
    path = reference_dir("phase_dat", f"phase_dat_{stat}_octave.txt")
    table = read_stable32(path)
    res = allan.deviation(_phase_dat(), 1.0, stat, taus="octave", data_type="phase",
                          confidence=0.683, mode="stable32")  # Stable32's identification
    # our octave grid goes as far as the statistic is defined; Stable32 stops earlier
    idx = np.searchsorted(res.m, table[:, 0].astype(int))
    np.testing.assert_array_equal(res.m[idx], table[:, 0].astype(int))
    np.testing.assert_array_equal(res.n_terms[idx], table[:, 2].astype(int))
    np.testing.assert_allclose(res.deviation[idx, 0], table[:, 5], rtol=1e-4)
    # the noise identification agrees with Stable32's at every tau
    np.testing.assert_array_equal(res.alpha[idx, 0], table[:, 3].astype(int))
    # Greenhall's EDF reproduces Stable32's intervals; 0.5 % is the issue's bound
    np.testing.assert_allclose(res.ci_low[idx, 0], table[:, 4], rtol=5e-3)
    np.testing.assert_allclose(res.ci_high[idx, 0], table[:, 6], rtol=5e-3)


# ------------------------------------------------------------------------------ allantools


def _allantools_fn(stat: str):  # type: ignore[no-untyped-def]
    at = pytest.importorskip("allantools")
    return getattr(at, stat)


@pytest.mark.parametrize("stat", allan.STATS)
@pytest.mark.parametrize("n,seed", [(257, 1), (1000, 2), (4099, 3), (20000, 4)])
def test_cross_check_allantools(stat: str, n: int, seed: int) -> None:
    fn = _allantools_fn(stat)
    rng = np.random.default_rng(seed)
    # white + random-walk rate noise with an offset, like an IMU channel
    y = 3.0 + rng.normal(size=n) + 0.05 * np.cumsum(rng.normal(size=n))
    rate = 50.0
    ours = allan.deviation(y, rate, stat, taus="all" if n < 2000 else 7)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t_ref, d_ref, _, n_ref = fn(y, rate=rate, data_type="freq", taus=ours.taus)
    common, i_ours, i_ref = np.intersect1d(np.round(ours.taus * rate).astype(int),
                                           np.round(np.asarray(t_ref) * rate).astype(int),
                                           return_indices=True)
    assert common.size >= min(5, ours.taus.size - 1)
    np.testing.assert_allclose(ours.deviation[i_ours, 0], np.asarray(d_ref)[i_ref], rtol=1e-9)
    np.testing.assert_array_equal(ours.n_terms[i_ours], np.asarray(n_ref)[i_ref].astype(int))


def test_long_record_across_the_mvar_resync_matches_allantools() -> None:
    """200 000 samples: the fused kernel re-synchronises its running MVAR inner sum every
    max(_RESYNC_MVAR, 16m) steps. At m ≤ 10 526 the pass crosses at least one re-sync (m ≤ 4096
    two, at steps 65 536 and 131 072; m = 10 526 one, 6 steps before the end); above, up to
    m = N/3, none. Every statistic of the fused pass against allantools at 1e-9 relative."""
    fn = {stat: _allantools_fn(stat) for stat in allan.STATS}
    n = 200_000
    rng = np.random.default_rng(11)
    y = 3.0 + rng.normal(size=n) + 0.05 * np.cumsum(rng.normal(size=n))
    ms = np.array([1, 2, 3, 7, 64, 1000, 4095, 4096, 4097, 8191, 8192, 10000, 10526, 10527,
                   16000, 21844, 21845, 21846, 30000, 50000, 66000, 66666])
    period = np.maximum(K._RESYNC_MVAR, 16 * ms)
    crossing = (n + 1) - 3 * ms > period  # the MVAR pass runs over n_phase - 3m steps
    assert np.count_nonzero(crossing) >= 10 and np.count_nonzero(~crossing) >= 8
    for stat in allan.STATS:
        ours = allan.deviation(y, 1.0, stat, taus=ms.astype(float))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t_ref, d_ref, _, n_ref = fn[stat](y, rate=1.0, data_type="freq", taus=ours.taus)
        common, i_ours, i_ref = np.intersect1d(ours.m, np.round(t_ref).astype(int),
                                               return_indices=True)
        # allantools drops the m with a single non-overlapping term (adev, hdev); ours keeps it
        assert np.all(ours.n_terms[~np.isin(ours.m, common)] == 1), stat
        assert common.size >= ours.m.size - 2, stat
        if stat in ("mdev", "tdev"):
            assert common.tolist() == ms.tolist()  # every m compared, up to N/3
        # measured max relative difference 4.6e-12 (mdev/tdev), 2.5e-13 (others)
        np.testing.assert_allclose(ours.deviation[i_ours, 0], np.asarray(d_ref)[i_ref],
                                   rtol=1e-9, err_msg=stat)
        np.testing.assert_array_equal(ours.n_terms[i_ours], np.asarray(n_ref)[i_ref].astype(int))


# ------------------------------------------------------------------------------ properties

_finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(20, 600),
       c=st.floats(min_value=-1e6, max_value=1e6).filter(lambda v: abs(v) > 1e-6),
       offset=_finite, stat=st.sampled_from(allan.STATS))
def test_scaling_and_offset(seed: int, n: int, c: float, offset: float, stat: str) -> None:
    rng = np.random.default_rng(seed)
    y = rng.normal(size=(n, 2))
    base = allan.deviation(y, 10.0, stat)
    scaled = allan.deviation(c * y, 10.0, stat)
    shifted = allan.deviation(y + offset, 10.0, stat)
    np.testing.assert_allclose(scaled.deviation, abs(c) * base.deviation, rtol=1e-9)
    np.testing.assert_allclose(shifted.deviation, base.deviation, rtol=1e-7, atol=1e-12)
    # the interval scales with the deviation; alpha and EDF do not change
    np.testing.assert_array_equal(scaled.alpha, base.alpha)
    np.testing.assert_allclose(scaled.ci_high, abs(c) * base.ci_high, rtol=1e-9)


def test_white_noise_interval_coverage() -> None:
    """White rate noise of std σ: oadev(τ) = σ/√m; the 68.3 % interval covers it ~68 % of
    the time. One τ per independent record, so the hits are Bernoulli trials."""
    sigma, n, trials = 0.7, 2048, 360
    ms = [1, 4, 16, 64]
    hits = 0
    total = 0
    for t in range(trials):
        rng = np.random.default_rng(1000 + t)
        m = ms[t % len(ms)]
        res = allan.deviation(sigma * rng.normal(size=n), 100.0, "oadev",
                              taus=np.array([m / 100.0]))
        truth = sigma / np.sqrt(m)
        hits += int(res.ci_low[0, 0] <= truth <= res.ci_high[0, 0])
        total += 1
    frac = hits / total
    sd = np.sqrt(0.683 * 0.317 / total)
    assert abs(frac - 0.683) < 4 * sd, f"coverage {frac:.3f} outside 0.683 ± {4 * sd:.3f}"


# ---------------------------------------------------------------------------- structure


def test_shapes_and_finite_intervals_everywhere() -> None:
    rng = np.random.default_rng(5)
    y = rng.normal(size=5000)
    for stat in allan.STATS:
        res = allan.deviation(y, 100.0, stat, taus="octave")
        n = res.taus.size
        for arr in (res.deviation, res.ci_low, res.ci_high, res.edf, res.alpha):
            assert arr.shape == (n, 1)
        assert np.all(np.isfinite(res.ci_low)) and np.all(np.isfinite(res.ci_high))
        assert np.all(res.ci_low <= res.deviation) and np.all(res.deviation <= res.ci_high)
        assert np.all(res.edf > 0)
        assert res.n_terms.shape == (n,) and np.all(res.n_terms >= 1)
        np.testing.assert_allclose(res.taus, res.m / 100.0)


def test_multichannel_equals_per_channel() -> None:
    rng = np.random.default_rng(6)
    y = rng.normal(size=(3000, 6)) * np.array([1, 2, 3, 1e-3, 1e-2, 9.8])
    aset = allan.deviations(y, 200.0, allan.STATS)
    for j in range(6):
        single = allan.deviations(y[:, j], 200.0, allan.STATS)
        for stat in allan.STATS:
            np.testing.assert_allclose(aset[stat].deviation[:, j],
                                       single[stat].deviation[:, 0], rtol=1e-12)
            np.testing.assert_array_equal(aset[stat].alpha[:, j], single[stat].alpha[:, 0])


def test_tau_grids() -> None:
    y = np.random.default_rng(7).normal(size=10000)
    assert allan.deviation(y, 1.0, "oadev", taus="octave").m.tolist() == [
        2**i for i in range(13)]
    dec = allan.deviation(y, 1.0, "oadev", taus="decade").m.tolist()
    assert dec == [1, 2, 4, 10, 20, 40, 100, 200, 400, 1000, 2000, 4000]
    per = allan.deviation(y, 1.0, "oadev", taus=5).m
    assert per[0] == 1 and np.all(np.diff(per) > 0)
    np.testing.assert_allclose(np.diff(np.log10(per[per >= 10])), 0.2, atol=0.05)
    explicit = allan.deviation(y, 10.0, "oadev", taus=[0.1, 0.12, 0.5, 0.5, 1e9])
    assert explicit.m.tolist() == [1, 5]  # rounded, de-duplicated, undefined tau dropped
    assert allan.deviation(y[:40], 1.0, "mdev", taus="all").m.max() == 41 // 3


def test_segments_pool_sums() -> None:
    rng = np.random.default_rng(8)
    a = rng.normal(size=3000)
    b = rng.normal(size=2000) + 50.0  # a step across the gap must not matter
    y = np.concatenate([a, b])
    pooled = allan.deviations(y, 1.0, ("oadev", "mdev"), taus=np.array([1.0, 4.0, 16.0]),
                              segments=[(0, 3000), (3000, 5000)])
    ra = allan.deviations(a, 1.0, ("oadev", "mdev"), taus=np.array([1.0, 4.0, 16.0]))
    rb = allan.deviations(b, 1.0, ("oadev", "mdev"), taus=np.array([1.0, 4.0, 16.0]))
    for stat in ("oadev", "mdev"):
        na, nb = ra[stat].n_terms, rb[stat].n_terms
        var = (ra[stat].deviation[:, 0] ** 2 * na + rb[stat].deviation[:, 0] ** 2 * nb) / (na + nb)
        np.testing.assert_allclose(pooled[stat].deviation[:, 0], np.sqrt(var), rtol=1e-12)
        np.testing.assert_array_equal(pooled[stat].n_terms, na + nb)
        assert np.all(pooled[stat].edf[:, 0] > ra[stat].edf[:, 0])


# ---------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("kwargs", "exc", "word"),
    [
        ({"data": []}, InsufficientDataError, "data"),
        ({"data": [1.0]}, InsufficientDataError, "data"),
        ({"data": [1.0, np.nan, 2.0, 3.0]}, InputError, "NaN"),
        ({"data": ["a", "b", "c"]}, InputError, "dtype"),
        ({"data": np.ones((3, 3, 3))}, InputError, "shape"),
        ({"rate": 0.0}, InputError, "rate"),
        ({"rate": float("nan")}, InputError, "rate"),
        ({"stat": "foo"}, InputError, "stat"),
        ({"taus": "weekly"}, InputError, "taus"),
        ({"taus": [-1.0]}, InputError, "taus"),
        ({"taus": [1e-9]}, InputError, "taus"),
        ({"taus": [1e9]}, InsufficientDataError, "taus"),
        ({"taus": 0}, InputError, "taus"),
        ({"data_type": "voltage"}, InputError, "data_type"),
        ({"confidence": 1.5}, InputError, "confidence"),
    ],
)
def test_bad_input_names_parameter(kwargs: dict, exc: type, word: str) -> None:
    args = {"data": np.random.default_rng(0).normal(size=100), "rate": 10.0}
    args.update(kwargs)
    with pytest.raises(exc) as info:
        allan.deviation(**args)
    assert word in str(info.value)
    assert isinstance(info.value, ImunoiseError) and isinstance(info.value, ValueError)


def test_sampled_edf_is_the_empirical_edf_of_rate_data() -> None:
    """For white rate noise the OAVAR estimate at m = 1 has EDF 2E[v]²/Var(v) ≈ 664 (N = 1000):
    the "sampled" model gives that; Greenhall's τ0-filtered model (Stable32) says 782."""
    n, records = 1000, 12000
    rng = np.random.default_rng(77)
    y = rng.normal(size=(records, n))
    d = np.diff(y, axis=1)  # m = 1: second phase difference = first rate difference
    v = 0.5 * np.mean(d**2, axis=1)
    empirical = 2.0 * np.mean(v) ** 2 / np.var(v, ddof=1)
    sampled = allan.deviation(y[0], 1.0, "oadev", taus=[1.0], edf="sampled").edf[0, 0]
    greenhall = allan.deviation(y[0], 1.0, "oadev", taus=[1.0], mode="stable32").edf[0, 0]
    tol = 4.0 * np.sqrt(2.0 / (records - 1))  # 4 σ of a variance estimate from R records
    assert abs(empirical / sampled - 1.0) < tol
    assert greenhall / sampled - 1.0 > 2 * tol  # the two models are told apart here
    with pytest.raises(InputError, match="edf"):
        allan.deviation(y[0], 1.0, "oadev", edf="fancy")


def test_mode_and_edf_resolution() -> None:
    y = np.random.default_rng(5).normal(size=4000)
    imu = allan.deviation(y, 10.0, "oadev")
    s32 = allan.deviation(y, 10.0, "oadev", mode="stable32")
    assert (imu.mode, imu.edf_model) == ("imu", "spectral")
    assert (s32.mode, s32.edf_model) == ("stable32", "greenhall")
    assert imu.to_dict()["mode"] == "imu" and s32.to_dict()["mode"] == "stable32"
    # an explicit edf overrides the mode's default; phase data keep Greenhall's model
    assert allan.deviation(y, 10.0, "oadev", edf="sampled").edf_model == "sampled"
    ph = allan.deviation(np.cumsum(y), 10.0, "oadev", data_type="phase")
    assert (ph.mode, ph.edf_model) == ("imu", "greenhall")
    # stable32 = Greenhall's EDF at Stable32's identification, bit for bit
    ref = allan.deviation(y, 10.0, "oadev", edf="greenhall", mode="stable32")
    np.testing.assert_array_equal(s32.edf, ref.edf)
    np.testing.assert_array_equal(s32.ci_low, ref.ci_low)
    # the robust identification: no lag-1 ACF below 256 points (Stable32: 30)
    m_acf = [int(m) for m, meth in zip(imu.m, imu.noise_id, strict=True) if meth[0] == "acf"]
    assert max(m_acf) <= 4000 // 255 and s32.noise_id[list(s32.m).index(64)] == ("acf",)
    for bad, word in [({"mode": "matlab"}, "mode"), ({"edf": "fancy"}, "edf"),
                      ({"mode": None}, "mode")]:
        with pytest.raises(InputError, match=word):
            allan.deviation(y, 10.0, "oadev", **bad)  # type: ignore[arg-type]
