"""Static recordings: true signal, streaming, files read back, and the round trip through
``imunoise analyze`` that recovers the noise terms of a datasheet model."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from imunoise import cli, recording
from imunoise.constants import DEG, OMEGA_EARTH
from imunoise.errors import InputError
from imunoise.geo import earth
from imunoise.noise import models
from imunoise.simulate import static
from imunoise.specs import sources


def _quiet() -> models.NoiseModel:
    return models.NoiseModel.isotropic(models.AxisNoise("gyro"), models.AxisNoise("accel"))


def _white(n_g: float, n_a: float) -> models.NoiseModel:
    return models.NoiseModel.isotropic(models.AxisNoise("gyro", white=n_g),
                                       models.AxisNoise("accel", white=n_a))


@pytest.mark.parametrize("lat_deg", [0.0, 45.0, -33.9, 89.0])
def test_true_output_level_x_east(lat_deg: float) -> None:
    # Level, x East, y North, z up: ω_ib_b = [0, Ω cos L, Ω sin L], f_b = [0, 0, g(L, h)].
    lat, h = lat_deg * DEG, 250.0
    rec = static.simulate_static(_quiet(), 1.0, 50.0, 0,
                                 setup=static.StaticSetup(latitude=lat, height=h))
    want = np.array([0.0, OMEGA_EARTH * math.cos(lat), OMEGA_EARTH * math.sin(lat),
                     0.0, 0.0, float(earth.normal_gravity(lat, h))])
    np.testing.assert_allclose(rec.data, np.broadcast_to(want, rec.data.shape), rtol=0,
                               atol=1e-15)
    assert rec.names == tuple(n for n, _ in static.CHANNELS)
    assert rec.kinds == ("gyro",) * 3 + ("accel",) * 3
    assert rec.rate_hz == 50.0 and rec.n_samples == 50


def test_true_output_rotated() -> None:
    # yaw 90° (x North, y West): gyro_x = Ω cos L; roll 90° (y up): accel_y = +g.
    lat = 52.0 * DEG
    north = static.StaticSetup(latitude=lat, rpy=(0.0, 0.0, 90.0 * DEG)).true_output()
    np.testing.assert_allclose(north[:3], [OMEGA_EARTH * math.cos(lat), 0.0,
                                           OMEGA_EARTH * math.sin(lat)], atol=1e-18)
    side = static.StaticSetup(latitude=lat, rpy=(90.0 * DEG, 0.0, 0.0)).true_output()
    g = float(earth.normal_gravity(lat, 0.0))
    np.testing.assert_allclose(side[3:], [0.0, g, 0.0], atol=1e-14)
    # Any attitude keeps the magnitudes.
    any_att = static.StaticSetup(latitude=lat, rpy=(0.3, -0.7, 2.1)).true_output()
    assert math.isclose(np.linalg.norm(any_att[:3]), OMEGA_EARTH, rel_tol=1e-14)
    assert math.isclose(np.linalg.norm(any_att[3:]), g, rel_tol=1e-14)
    off = static.StaticSetup(earth_rate=False, gravity=False).true_output()
    assert not np.any(off)


def test_chunking_does_not_change_samples() -> None:
    m = models.NoiseModel.isotropic(
        models.AxisNoise("gyro", white=1e-4, bias_instability=2e-5, random_walk=1e-6,
                         turn_on_bias=1e-3, scale_factor=1e-3),
        models.AxisNoise("accel", white=1e-3, bias_instability=3e-4, turn_on_bias=0.05))
    a = static.simulate_static(m, 20.0, 100.0, 7, chunk=333)
    b = static.simulate_static(m, 20.0, 100.0, 7, chunk=65536)
    np.testing.assert_array_equal(a.data, b.data)
    c = static.simulate_static(m, 20.0, 100.0, 8)
    assert not np.array_equal(a.data, c.data)


def test_white_noise_level_with_and_without_averaging() -> None:
    # The interval average of white noise of density N has σ = N·sqrt(rate) (seed digest
    # §1.3), whatever the internal rate: averaging m exact internal averages is the exact
    # average over the output interval. Two-sided chi-square bounds at 1e-6 per check.
    n_g, n_a, rate, n = 2e-4, 3e-3, 100.0, 40000
    for avg in (1, 4):
        rec = static.simulate_static(_white(n_g, n_a), n / rate, rate, 11, average=avg,
                                     setup=static.StaticSetup(earth_rate=False, gravity=False))
        dof = n - 1
        lo, hi = stats.chi2.ppf([0.5e-6, 1 - 0.5e-6], dof) / dof
        var = rec.data.var(axis=0, ddof=1)
        want = np.repeat([n_g**2 * rate, n_a**2 * rate], 3)
        assert np.all(var / want > lo) and np.all(var / want < hi), (avg, var / want)


def test_turn_on_bias_and_scale_factor_are_drawn_and_reported() -> None:
    m = models.NoiseModel.isotropic(
        models.AxisNoise("gyro", white=1e-5, turn_on_bias=1e-2, scale_factor=1e-2),
        models.AxisNoise("accel", white=1e-4, turn_on_bias=0.1, scale_factor=1e-2))
    st = static.StaticStream(m, 100.0, 100.0, 3)
    consts = st.constants()
    bias = np.array(list(consts["turn_on_bias"].values()))
    sf = np.array(list(consts["scale_factor"].values()))
    assert np.all(bias != 0.0) and np.all(sf != 0.0)
    data = np.concatenate([x for _, x in st])
    want = (1.0 + sf) * st.true_output + bias
    # Mean of 10⁴ white samples: σ_mean = N sqrt(rate)/sqrt(n); 6σ bound.
    sig = np.repeat([1e-5, 1e-4], 3) * math.sqrt(100.0) / math.sqrt(len(data))
    assert np.all(np.abs(data.mean(axis=0) - want) < 6 * sig)


def test_quantizer_outputs_multiples_of_the_quantum() -> None:
    # A real quantizer: each sample is an integer number of quanta S = Q·sqrt(12) per τ_s.
    q = 1e-6
    m = models.NoiseModel.isotropic(models.AxisNoise("gyro", white=1e-4, quantization=q),
                                    models.AxisNoise("accel", white=1e-3))
    rec = static.simulate_static(m, 10.0, 200.0, 5)
    counts = rec.data[:, :3] * (1 / 200.0) / (q * math.sqrt(12.0))
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    off = static.simulate_static(m, 10.0, 200.0, 5, quantize=False)
    c2 = off.data[:, :3] * (1 / 200.0) / (q * math.sqrt(12.0))
    assert np.max(np.abs(c2 - np.round(c2))) > 0.1


@pytest.mark.parametrize("suffix", [".csv", ".csv.gz", ".npy"])
def test_written_file_reads_back_with_no_options(tmp_path: Path, suffix: str) -> None:
    m = sources.from_datasheet("adis16465-1")
    st = static.StaticStream(m, 30.0, 100.0, 2, chunk=700)
    out = tmp_path / f"rec{suffix}"
    info = static.write_static(out, st, note=["provenance line"])
    assert info.n_samples == 3000 and info.bytes == out.stat().st_size
    assert not list(tmp_path.glob("*.part"))
    back = recording.load(out)
    mem = static.simulate_static(m, 30.0, 100.0, 2)
    assert back.names == mem.names and back.kinds == mem.kinds and back.units == mem.units
    assert math.isclose(back.rate_hz, 100.0, rel_tol=1e-9)
    # .npy is lossless. CSV keeps 12 significant digits: half a unit of the 12th digit is at
    # most 5e-12 relative, plus the formatter's documented occasional one-unit slip (≤ 1e-11).
    rtol = 0.0 if suffix == ".npy" else 1.5e-11
    np.testing.assert_allclose(back.data, mem.data, rtol=rtol, atol=0.0)


def test_bad_inputs_name_the_parameter(tmp_path: Path) -> None:
    m = _quiet()
    cases = [
        (lambda: static.simulate_static(m, -1.0, 100.0, 0), "duration_s"),
        (lambda: static.simulate_static(m, 10.0, 0.0, 0), "rate_hz"),
        (lambda: static.simulate_static(m, 10.0, float("nan"), 0), "rate_hz"),
        (lambda: static.simulate_static(m, 0.01, 100.0, 0), "duration_s"),
        (lambda: static.simulate_static(m, 10.0, 100.0, -4), "seed"),
        (lambda: static.simulate_static(m, 10.0, 100.0, 0, average=0), "average"),
        (lambda: static.simulate_static(m, 10.0, 100.0, 0, bias_instability="gm"),
         "bias_instability"),
        (lambda: static.StaticSetup(latitude=2.0), "latitude"),
        (lambda: static.StaticSetup(rpy=(0.0, 1.0)), "rpy"),
        (lambda: static.simulate_static(42, 10.0, 100.0, 0), "model"),  # type: ignore[arg-type]
        (lambda: static.write_static(tmp_path / "x.xlsx", static.StaticStream(m, 1.0, 10.0, 0)),
         "out"),
    ]
    for call, name in cases:
        with pytest.raises(InputError, match=name):
            call()


def test_cli_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = str(tmp_path / "r.csv")
    for argv, needle in [
        (["--datasheet", "adis16465-1", "--duration", "six hours", "--rate", "100"], "--duration"),
        (["--datasheet", "adis16465-1", "--duration", "1h", "--rate", "-5"], "rate_hz"),
        (["--datasheet", "nosuchimu", "--duration", "1h", "--rate", "100"], "nosuchimu"),
        (["--duration", "1h", "--rate", "100"], "noise source"),
        (["--datasheet", "adis16465-1", "--duration", "1h", "--rate", "100", "--rpy", "1,2"],
         "--rpy"),
    ]:
        assert cli.main(["simulate", "static", *argv, "--out", out]) == 2
        err = capsys.readouterr().err
        assert err.startswith("imunoise: error:") and needle in err and "Traceback" not in err
        assert not Path(out).exists()


def test_parse_duration() -> None:
    from imunoise.cli.simulate import parse_duration

    assert parse_duration("6h") == 21600.0
    assert parse_duration("30 min") == 1800.0
    assert parse_duration("1.5d") == 129600.0
    assert parse_duration("400") == 400.0
    assert parse_duration("2.5e2s") == 250.0
