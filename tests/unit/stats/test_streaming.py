"""The Allan family and the Welch spectrum of chunked data equal the in-memory path.

The references are the in-memory implementation itself (:func:`imunoise.stats.deviations.
deviations`, :func:`imunoise.stats.spectrum.welch`): every statistic to 1e-12 relative, the
identified noise exponent α, the EDF and the number of terms identical; and, for the phase the
streamed path builds, its exact value (prefix sums in rational arithmetic): within one ulp of
the phase's magnitude, as a compensated running sum is, also for a drift-dominated channel and
chunks of one row, which a running sum that drops its carried compensation term (or plain
summation) is not."""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from imunoise import pipeline
from imunoise.errors import InputError
from imunoise.recording import chunked as ck
from imunoise.recording import from_array
from imunoise.stats.deviations import STATS, AllanSet, deviations
from imunoise.stats.spectrum import welch, welch_chunks
from imunoise.stats.streaming import deviations_chunked, phase_files

RATE = 100.0
RTOL = 1e-12


def _data(n: int = 3001, seed: int = 0, drift: bool = False) -> np.ndarray:
    """Gravity + white noise, white + random walk, and (``drift``) a ramp: its phase is a
    parabola far larger than its differences, so statistics of it amplify the phase's
    round-off ~1e9 times (two correct phase algorithms then differ beyond 1e-12)."""
    rng = np.random.default_rng(seed)
    cols = [9.80665 + 1e-3 * rng.standard_normal(n),
            1e-2 * rng.standard_normal(n) + np.cumsum(rng.standard_normal(n)) * 1e-3,
            1e-4 * rng.standard_normal(n) - 0.5]
    if drift:
        cols[2] = 50.0 * (np.arange(n) / n - 0.3) + 1e-6 * rng.standard_normal(n)
    return np.column_stack(cols)


def _source(data: np.ndarray, rows: int):  # type: ignore[no-untyped-def]
    def chunks() -> Iterator[np.ndarray]:
        for a in range(0, data.shape[0], rows):
            yield data[a:a + rows]
    return chunks


def _assert_same(ref: AllanSet, got: AllanSet) -> None:
    assert ref.stats == got.stats
    for r, g in zip(ref, got, strict=True):
        np.testing.assert_array_equal(g.m, r.m)
        np.testing.assert_array_equal(g.n_terms, r.n_terms)
        np.testing.assert_array_equal(g.alpha, r.alpha, err_msg=r.stat)
        np.testing.assert_array_equal(g.edf, r.edf, err_msg=r.stat)
        assert g.noise_id == r.noise_id
        for attr in ("deviation", "ci_low", "ci_high"):
            np.testing.assert_allclose(getattr(g, attr), getattr(r, attr), rtol=RTOL, atol=0,
                                       err_msg=f"{r.stat} {attr}")


#: The EDF model of most tests: constant cost in N (the library default may do more work per
#: τ; :func:`test_default_edf_model` covers it).
EDF = "greenhall"


@pytest.mark.parametrize("rows", [1, 7, 1000, 5000])
def test_every_statistic_equals_in_memory(rows: int) -> None:
    data = _data()
    taus: str | int = 10 if rows == 7 else "octave"
    ref = deviations(data, RATE, STATS, taus=taus, edf=EDF)
    got = deviations_chunked(_source(data, rows), data.shape[0], 3, RATE, STATS, taus=taus,
                             edf=EDF)
    _assert_same(ref, got)


def test_default_edf_model() -> None:
    data = _data(1200)
    ref = deviations(data, RATE, ("oadev", "mdev"))
    got = deviations_chunked(_source(data, 77), 1200, 3, RATE, ("oadev", "mdev"))
    _assert_same(ref, got)


@pytest.mark.parametrize("rows", [1, 7, 1000])
def test_phase_is_the_compensated_running_sum(tmp_path: Path, rows: int) -> None:
    data = _data(2001, 3, drift=True)
    n = data.shape[0]
    paths = phase_files(_source(data, rows), n, 3, RATE, tmp_path)
    for j, path in enumerate(paths):
        x = np.fromfile(path)
        mean = Fraction(math.fsum(data[:, j])) / n  # the exact mean (to 1 ulp: the kernel's)
        s, ref = Fraction(0), [0.0]
        for v in data[:, j]:
            s += (Fraction(float(v)) - Fraction(float(mean))) * Fraction(1.0 / RATE)
            ref.append(float(s))
        exact = np.asarray(ref)
        err = float(np.max(np.abs(x - exact))) / float(np.spacing(np.max(np.abs(exact))))
        assert x.shape == (n + 1,) and x[0] == 0.0
        assert err <= 2.0, f"channel {j}: {err:.1f} ulp from the exact phase"


@pytest.mark.parametrize("data_type", ["rate", "phase"])
def test_segments_and_phase_data(data_type: str) -> None:
    data = _data(2500, 1)
    segs = [(0, 1200), (1200, 1250), (1300, 2500)]  # rows 1250..1300 left out
    ref = deviations(data, RATE, STATS, segments=segs, data_type=data_type, edf=EDF)
    got = deviations_chunked(_source(data, 97), 2500, 3, RATE, STATS, segments=segs,
                             data_type=data_type, edf=EDF)
    _assert_same(ref, got)


def test_kwargs_pass_through_and_progress() -> None:
    data = _data(1500)
    seen: list[float] = []
    ref = deviations(data, RATE, ("oadev", "mdev"), edf="sampled")
    got = deviations_chunked(_source(data, 333), 1500, 3, RATE, ("oadev", "mdev"),
                             edf="sampled", progress=seen.append)
    _assert_same(ref, got)
    assert got["oadev"].edf_model == "sampled"
    assert seen == sorted(seen) and seen[-1] == pytest.approx(1.0) and len(seen) > 6


def test_nan_in_chunk_3_same_error_and_temporaries_removed(tmp_path: Path) -> None:
    data = _data(400)
    data[2 * 50 + 7, 2] = np.nan  # chunk 3 of 50 rows
    with pytest.raises(InputError) as ref:
        deviations(data, RATE, ("oadev",), edf=EDF)
    with pytest.raises(InputError) as got:
        deviations_chunked(_source(data, 50), 400, 3, RATE, ("oadev",), tmp_dir=tmp_path,
                           edf=EDF)
    assert str(got.value) == str(ref.value) and "sample 107" in str(got.value)
    assert list(tmp_path.iterdir()) == []
    deviations_chunked(_source(_data(400), 50), 400, 3, RATE, ("oadev",), tmp_dir=tmp_path,
                       edf=EDF)
    assert list(tmp_path.iterdir()) == []


def test_bad_chunks_are_refused() -> None:
    data = _data(300)
    with pytest.raises(InputError, match="300 rows delivered, 301 announced"):
        deviations_chunked(_source(data, 64), 301, 3, RATE)
    with pytest.raises(InputError, match="expected"):
        deviations_chunked(_source(data[:, :2], 64), 300, 3, RATE)


@pytest.mark.parametrize("rows", [1, 13, 4000])
@pytest.mark.parametrize("kw", [{}, {"segment": 500, "overlap": 0.75},
                                {"segment": 256, "overlap": 0.0},
                                {"segments": [(0, 1500), (1500, 1700), (1800, 3001)]}])
def test_welch_chunks_equals_welch(rows: int, kw: dict[str, object]) -> None:
    data = _data()
    ref = welch(data, RATE, **kw)  # type: ignore[arg-type]
    got = welch_chunks(_source(data, rows), data.shape[0], 3, RATE, **kw)  # type: ignore[arg-type]
    np.testing.assert_array_equal(got.psd, ref.psd)  # one group: the same operations
    np.testing.assert_array_equal(got.frequencies, ref.frequencies)
    np.testing.assert_array_equal(got.dof, ref.dof)
    assert (got.n_averaged, got.segment, got.enbw) == (ref.n_averaged, ref.segment, ref.enbw)
    # one channel at a time (a small buffer): the frame means are summed in another order
    one = welch_chunks(_source(data, rows), data.shape[0], 3, RATE, max_buffer_bytes=1, **kw)  # type: ignore[arg-type]
    np.testing.assert_allclose(one.psd[:, :2], ref.psd[:, :2], rtol=RTOL, atol=0)
    # the drift channel's spectrum spans ~14 decades: round-off of its largest value
    np.testing.assert_allclose(one.psd[:, 2], ref.psd[:, 2], rtol=0,
                               atol=RTOL * float(ref.psd[:, 2].max()))


def test_pipeline_on_a_chunked_recording_equals_in_memory() -> None:
    rng = np.random.default_rng(7)
    n = 4000
    data = np.column_stack([1e-3 * rng.standard_normal(n) + np.cumsum(rng.standard_normal(n))
                            * 1e-6, 9.8 + 1e-2 * rng.standard_normal(n)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = from_array(data, RATE, names=["gx", "az"], kinds=["gyro", "accel"])
    chk = ck.from_recording(rec)
    ref = pipeline.analyze(rec, stats=("oadev", "mdev"), edf=EDF)
    got = pipeline.analyze(chk, stats=("oadev", "mdev"), edf=EDF)
    _assert_same(ref.allan, got.allan)
    assert ref.spectrum is not None and got.spectrum is not None
    np.testing.assert_allclose(got.spectrum.psd, ref.spectrum.psd, rtol=RTOL, atol=0)
    for a, b in zip(ref.channels, got.channels, strict=True):
        assert b.five_term.N == pytest.approx(a.five_term.N, rel=1e-9)
    doc_a, doc_b = ref.to_dict(), got.to_dict()
    assert doc_a.keys() == doc_b.keys() and doc_a["n_samples"] == doc_b["n_samples"] == n
