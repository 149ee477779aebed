"""Exports that their consumers accept: Kalibr's imu.yaml and KF-GINS's noise block.

Each consumer's own acceptance rules are encoded here as a checker that reads the output the
way that program does (PyYAML ``safe_load`` as Kalibr, a YAML parser and the key/shape rules of
KF-GINS's yaml-cpp reads), and every bundled datasheet and analyses of resolved and unresolved
random walks are fed through it:

* Kalibr — ``aslam_offline_calibration/kalibr/python/kalibr_common/ConfigReader.py``
  (ethz-asl/kalibr, commit 0b8b9e8), class ``ImuParameters``: ``readYaml`` uses
  ``yaml.safe_load``; ``checkRosTopic`` needs ``rostopic`` to be a ``str``;
  ``checkUpdateRate`` refuses ``update_rate <= 0.0``; ``checkAccelerometerStatistics`` and
  ``checkGyroStatistics`` refuse ``noise_density <= 0.0`` and ``random_walk <= 0.0``;
  ``getAccelerometerStatistics``/``getGyroStatistics`` divide the density by
  ``math.sqrt(1.0/update_rate)`` (so the values must be numbers); a missing key is
  "Field ... missing" (``catch_keyerror``).
* KF-GINS — ``loadConfig`` in ``src/kf_gins.cpp`` (i2Nav-WHU/KF-GINS, commit 079e59c): reads
  ``config["imunoise"]["arw" | "vrw" | "gbstd" | "abstd" | "gsstd" | "asstd"]`` with
  ``.as<std::vector<double>>()`` and then elements ``[0..2]`` (a scalar throws
  ``YAML::Exception`` → "Failed when loading configuration. Please check IMU noise!"; fewer
  than three elements is out of bounds) and ``["corrtime"].as<double>()``; units deg/√h,
  m/s/√h, deg/h, mGal, ppm, ppm and h (converted there with D2R/60, 1/60, D2R/3600, 1e-5,
  1e-6, 1e-6, 3600).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
import yaml

from imunoise import exports
from imunoise import pipeline as analysis
from imunoise.constants import DEG, HOUR
from imunoise.nav import error_model
from imunoise.noise.models import AxisNoise, GaussMarkov, NoiseModel
from imunoise.specs import datasheet, sources


def kalibr_accepts(text: str | bytes) -> dict[str, Any]:
    """Read an imu.yaml as Kalibr's ImuParameters does; AssertionError where it would stop."""
    data = yaml.safe_load(text)  # ParametersBase.readYaml
    assert isinstance(data, dict), "not a YAML mapping"
    assert isinstance(data["rostopic"], str), "rostopic has to be a string"  # checkRosTopic
    rate = data["update_rate"]
    assert isinstance(rate, (int, float)) and not isinstance(rate, bool) and rate > 0.0, \
        "invalid update_rate"  # checkUpdateRate
    for key in ("accelerometer_noise_density", "accelerometer_random_walk",
                "gyroscope_noise_density", "gyroscope_random_walk"):
        v = data[key]  # catch_keyerror: "Field ... missing"
        assert isinstance(v, float) and math.isfinite(v), f"{key}: not a number: {v!r}"
        assert v > 0.0, f"invalid {key}"  # check{Accelerometer,Gyro}Statistics
        _ = v / math.sqrt(1.0 / rate)  # get*Statistics: the discrete σ
    return data


def kfgins_accepts(text: str) -> dict[str, Any]:
    """Read a noise block as KF-GINS's loadConfig does; AssertionError where it would stop."""
    data = yaml.safe_load(text)
    noise = data["imunoise"]
    for key in ("arw", "vrw", "gbstd", "abstd", "gsstd", "asstd"):
        v = noise[key]  # as<std::vector<double>>(): a sequence, or YAML::Exception
        assert isinstance(v, list), f"imunoise.{key}: a scalar; KF-GINS needs [x, y, z]"
        assert len(v) == 3, f"imunoise.{key}: {len(v)} elements; KF-GINS reads [0..2]"
        assert all(isinstance(x, (int, float)) and not isinstance(x, bool)
                   and math.isfinite(x) and x > 0 for x in v), f"imunoise.{key}: {v}"
    c = noise["corrtime"]  # as<double>()
    assert isinstance(c, (int, float)) and not isinstance(c, bool) and c > 0, "corrtime"
    return dict(noise)


# --------------------------------------------------------------------- the checkers themselves

def test_the_checkers_refuse_what_the_programs_refuse() -> None:
    good = ("accelerometer_noise_density: 1.0e-3\naccelerometer_random_walk: 1.0e-4\n"
            "gyroscope_noise_density: 1.0e-4\ngyroscope_random_walk: 1.0e-5\n"
            "rostopic: /imu0\nupdate_rate: 200\n")
    kalibr_accepts(good)
    for bad in (good.replace("random_walk: 1.0e-5", "random_walk: 0.000000e+00"),
                good.replace("update_rate: 200", "update_rate: 0"),
                good.replace("rostopic: /imu0", "rostopic: 7"),
                good.replace("gyroscope_random_walk: 1.0e-5\n", "")):
        with pytest.raises((AssertionError, KeyError)):
            kalibr_accepts(bad)
    block = ("imunoise:\n  arw: [0.1, 0.1, 0.1]\n  vrw: [0.1, 0.1, 0.1]\n"
             "  gbstd: [1, 1, 1]\n  abstd: [10, 10, 10]\n  gsstd: [300, 300, 300]\n"
             "  asstd: [300, 300, 300]\n  corrtime: 1\n")
    kfgins_accepts(block)
    for bad in (block.replace("arw: [0.1, 0.1, 0.1]", "arw: 0.1"),  # the old export
                block.replace("  asstd: [300, 300, 300]\n", "  # asstd: none\n"),
                block.replace("gbstd: [1, 1, 1]", "gbstd: [1, 1]")):
        with pytest.raises((AssertionError, KeyError)):
            kfgins_accepts(bad)


# ------------------------------------------------------------------------------- datasheets

def missing_figures(model: NoiseModel) -> list[tuple[str, str]]:
    """(Kalibr key, KF-GINS key) of each figure the model lacks, judged from its axes
    directly (not by the exporter): a sensor axis without white noise (nor quantization), or
    without any bias term (random walk, bias instability, Gauss-Markov)."""
    out = []
    for sensor, axes in (("gyroscope", model.gyro), ("accelerometer", model.accel)):
        if any(a.white == 0.0 and a.quantization == 0.0 for a in axes):
            out.append((f"{sensor}_noise_density", "arw" if sensor == "gyroscope" else "vrw"))
        if any(a.random_walk == 0.0 and a.bias_instability == 0.0 and not a.gauss_markov
               for a in axes):
            out.append((f"{sensor}_random_walk", "gbstd" if sensor == "gyroscope" else "abstd"))
    return out


@pytest.mark.parametrize("name", datasheet.names())
def test_every_datasheet_exports_what_kalibr_and_kfgins_accept(name: str) -> None:
    """Each datasheet gives a file its consumer accepts, or — when the datasheet lacks a
    figure the consumer needs (no random walk nor bias instability, no noise density) — a
    refusal naming that figure; never a file the consumer refuses, never an invented value."""
    model = sources.from_datasheet(name)
    esm = error_model.build(model, layout="ins15", dt=0.005)
    missing = missing_figures(model)
    if missing:
        with pytest.raises(exports.ExportError) as kal_err:
            exports.render_q(esm, "kalibr", model=model, imu_rate=200.0)
        assert any(k in str(kal_err.value) for k, _ in missing), (missing, kal_err.value)
        with pytest.raises(exports.ExportError) as kf_err:
            exports.render_q(esm, "kfgins")
        assert any(f"{k} (" in str(kf_err.value) for _, k in missing), (missing, kf_err.value)
        return
    out = exports.render_q(esm, "kalibr", model=model, imu_rate=200.0, rostopic="/imu/data")
    kal = kalibr_accepts(out.payload)
    assert kal["rostopic"] == "/imu/data" and kal["update_rate"] == 200.0
    # the densities are the model's (largest axis; N with the quantization equivalent at
    # the IMU rate), to the 7 digits written
    acc, gyr = (tuple(a.filter_terms(200.0, ramp="ignore") for a in axes)
                for axes in (model.accel, model.gyro))
    assert kal["gyroscope_noise_density"] == pytest.approx(max(t.white for t in gyr), rel=1e-6)
    assert kal["accelerometer_noise_density"] == pytest.approx(max(t.white for t in acc),
                                                               rel=1e-6)
    kf = kfgins_accepts(exports.render_q(esm, "kfgins").payload.decode())
    n_g = [ax.white for ax in esm.sensors.gyro]
    assert kf["arw"] == pytest.approx([n * 60.0 / DEG for n in n_g], rel=1e-5)  # deg/√h
    assert kf["vrw"] == pytest.approx([ax.white * 60.0 for ax in esm.sensors.accel], rel=1e-5)


def test_most_datasheets_are_complete_enough_to_export() -> None:
    """(So the parametrized test above is not satisfied by refusals alone.)"""
    models = [sources.from_datasheet(n) for n in datasheet.names()]
    complete = [m for m in models if not missing_figures(m)]
    assert len(complete) >= 16, len(complete)  # 16 of 32 today


def test_random_walk_from_gauss_markov_terms_is_their_driving_psd() -> None:
    """K missing: Kalibr gets √(Σ 2σ²/τ) (closed form), and a warning says so."""
    gms = (GaussMarkov(2e-5, 50.0), GaussMarkov(1e-5, 800.0))
    gyro = AxisNoise("gyro", white=1e-4, gauss_markov=gms)
    accel = AxisNoise("accel", white=1e-3, random_walk=3e-5)
    model = NoiseModel.isotropic(gyro, accel, source="test")
    out = exports.kalibr_from_model(model, 100.0)
    kal = kalibr_accepts(out.text)
    want = math.sqrt(2 * 2e-5**2 / 50.0 + 2 * 1e-5**2 / 800.0)
    assert kal["gyroscope_random_walk"] == pytest.approx(want, rel=1e-6)  # %.6e: 5e-7
    assert kal["accelerometer_random_walk"] == pytest.approx(3e-5, rel=1e-6)
    assert any("gyroscope_random_walk" in w and "Gauss-Markov" in w for w in out.warnings)
    assert not any("accelerometer_random_walk" in w for w in out.warnings)
    # the bound holds: GM variance growth <= random walk's at every horizon
    for t in np.geomspace(0.1, 1e5, 30):
        gm_var = sum(g.sigma**2 * (1 - math.exp(-2 * t / g.tau_c)) for g in gms)
        assert gm_var <= want**2 * t * (1 + 1e-12)


def test_a_sensor_without_any_bias_figure_is_refused_by_name() -> None:
    model = NoiseModel.isotropic(AxisNoise("gyro", white=1e-4),
                                 AxisNoise("accel", white=1e-3, random_walk=1e-5))
    with pytest.raises(exports.ExportError, match=r"gyroscope_random_walk.*refuses 0"):
        exports.kalibr_from_model(model, 100.0)
    esm = error_model.build(model, layout="ins15", dt=0.01)
    with pytest.raises(exports.ExportError, match=r"gbstd \(gyro x\).*no bias figure"):
        exports.kfgins(esm)


def test_kfgins_units_corrtime_and_random_walk_only_axes() -> None:
    gyro = AxisNoise("gyro", white=0.1 * DEG / 60.0, gauss_markov=(GaussMarkov(
        1.0 * DEG / HOUR, 2.0 * HOUR),), scale_factor=200e-6)
    accel = AxisNoise("accel", white=0.05 / 60.0, random_walk=2e-6)  # no GM, no scale factor
    esm = error_model.build(NoiseModel.isotropic(gyro, accel, "t"), layout="ins21", dt=0.01)
    out = exports.kfgins(esm)
    kf = kfgins_accepts(out.text)
    assert kf["arw"] == pytest.approx([0.1] * 3, rel=1e-6)
    assert kf["vrw"] == pytest.approx([0.05] * 3, rel=1e-6)
    assert kf["gbstd"] == pytest.approx([1.0] * 3, rel=1e-6)  # deg/h
    assert kf["corrtime"] == pytest.approx(2.0, rel=1e-6)  # h, the gyro GM's
    # the accel random walk as the GM of the same driving PSD at corrtime: σ = K √(τ/2)
    assert kf["abstd"] == pytest.approx([2e-6 * math.sqrt(2.0 * HOUR / 2) / 1e-5] * 3,
                                        rel=1e-6)
    assert kf["gsstd"] == pytest.approx([200.0] * 3, rel=1e-6)
    assert kf["asstd"] == [exports.KFGINS_DEFAULT_SCALE_PPM] * 3
    assert any(w.startswith("asstd:") for w in out.warnings)
    assert any(w.startswith("abstd (accel x)") for w in out.warnings)
    assert not any(w.startswith("gsstd:") for w in out.warnings)
    assert all(f"# note: {w}" in out.text for w in out.warnings)


# -------------------------------------------------------------------------------- analyses

@pytest.fixture(scope="module")
def example(example_analysis: analysis.Analysis) -> analysis.Analysis:
    return example_analysis


def test_analysis_export_is_one_document_whatever_the_route(
        example: analysis.Analysis) -> None:
    import json

    doc = json.loads(json.dumps(example.to_dict()))  # as stored, as read back
    model = sources.from_analysis(doc)
    esm = error_model.build(model, layout="ins15", dt=0.02)  # dt ≠ the IMU period
    via_q = exports.render_q(esm, "kalibr", model=model, analysis=doc)
    assert via_q.payload.decode() == analysis.kalibr_yaml(example)  # GET .../kalibr.yaml
    kal = kalibr_accepts(via_q.payload)
    assert kal["update_rate"] == pytest.approx(example.recording.rate_hz, rel=1e-15)
    for key, kind in (("gyroscope", "gyro"), ("accelerometer", "accel")):
        chans = [c for c in doc["channels"].values() if c["kind"] == kind]
        n = max(c["noise"]["N"] for c in chans)
        k = max(c["noise"]["K"] if c["noise"]["K"] > 0
                else exports.KALIBR_K_BOUND_SIGMAS * c["noise"]["K_std"] for c in chans)
        assert kal[f"{key}_noise_density"] == pytest.approx(n, rel=1e-6)
        assert kal[f"{key}_random_walk"] == pytest.approx(k, rel=1e-6)


def _doc(ks: list[tuple[float, float]], model_rw: float = 0.0) -> dict[str, Any]:
    """An analysis document: six channels with N = 1e-4/1e-3, the given (K, K_std)."""
    names = ["gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"]
    return {"source": "synthetic.csv", "rate_hz": 100.0, "channels": {
        n: {"kind": n.split("_")[0], "noise": {
            "N": 1e-4 if n.startswith("gyro") else 1e-3, "K": k, "K_std": k_std,
            "model": {"white": 1e-4, "random_walk": model_rw, "gauss_markov": []}}}
        for n, (k, k_std) in zip(names, ks, strict=True)}}


def test_unresolved_random_walk_is_written_as_its_upper_bound() -> None:
    ks = [(0.0, 3e-6), (1e-6, 2e-7), (0.0, 1e-7), (5e-5, 1e-5), (0.0, 4e-5), (0.0, 1e-6)]
    out = exports.kalibr_from_analysis(_doc(ks))
    kal = kalibr_accepts(out.text)
    assert kal["gyroscope_random_walk"] == pytest.approx(2.0 * 3e-6, rel=1e-6)  # 2 K_std
    assert kal["accelerometer_random_walk"] == pytest.approx(2.0 * 4e-5, rel=1e-6)
    assert sum("upper bound" in w for w in out.warnings) == 4  # the four K = 0 channels
    # nothing bounds K (no K_std, no model random walk or GM): refused by name
    with pytest.raises(exports.ExportError, match=r"gyro_x.*gyroscope_random_walk"):
        exports.kalibr_from_analysis(_doc([(0.0, 0.0), *ks[1:]]))
    # the filter model's random walk is the fallback when the fit gives no standard error
    kal = kalibr_accepts(exports.kalibr_from_analysis(_doc([(0.0, 0.0), *ks[1:]],
                                                           model_rw=7e-6)).text)
    assert kal["gyroscope_random_walk"] == pytest.approx(7e-6, rel=1e-6)


def test_a_recording_without_accelerometers_is_refused() -> None:
    doc = _doc([(1e-6, 1e-7)] * 6)
    doc["channels"] = {k: v for k, v in doc["channels"].items() if k.startswith("gyro")}
    with pytest.raises(exports.ExportError, match="no accel channel"):
        exports.kalibr_from_analysis(doc)


@pytest.mark.parametrize("topic", ["", "imu 0", "/imu0\nupdate_rate: 1", "/0imu", "//x"])
def test_rostopic_must_be_a_ros_name(topic: str, example: analysis.Analysis) -> None:
    with pytest.raises(exports.ExportError, match="rostopic"):
        exports.kalibr_from_analysis(example.to_dict(), rostopic=topic)


def test_imu_rate_overrides_and_must_be_positive(example: analysis.Analysis) -> None:
    kal = kalibr_accepts(exports.kalibr_from_analysis(example.to_dict(), rate_hz=400.0).text)
    assert kal["update_rate"] == 400.0
    with pytest.raises(exports.ExportError, match="update_rate"):
        exports.kalibr_from_analysis(example.to_dict(), rate_hz=0.0)
