"""Noise models from specs and analyses, and the process-noise documents and formats."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from imunoise import exports
from imunoise import pipeline as analysis
from imunoise.cli.main import main
from imunoise.constants import DEG, HOUR, MICRO_G, MILLI_G
from imunoise.errors import InputError
from imunoise.nav import error_model as process_noise
from imunoise.specs import sources

SPEC = {
    "name": "test imu",
    "gyro": {"arw": "0.15 °/√h", "bias_instability": "2 °/h", "rrw": "0.5 °/h/√h",
             "turn_on_bias": "0.2 °/s", "scale_factor": "300 ppm"},
    "accel": {"vrw": "0.012 m/s/√h", "bias_instability": "3.6 µg", "turn_on_bias": "4 mg",
              "gauss_markov": [{"sigma": "10 µg", "tau_c": "300 s"}]},
}


def test_spec_values_in_si() -> None:
    m = sources.from_spec(SPEC)
    g, a = m.gyro[0], m.accel[2]
    assert g.white == pytest.approx(0.15 * DEG / 60.0, rel=1e-12)  # eqs. 133-134
    assert g.bias_instability == pytest.approx(2 * DEG / HOUR, rel=1e-12)
    assert g.random_walk == pytest.approx(0.5 * DEG / HOUR / 60.0, rel=1e-12)
    assert g.turn_on_bias == pytest.approx(0.2 * DEG, rel=1e-12)
    assert g.scale_factor == pytest.approx(3e-4, rel=1e-12)
    assert a.white == pytest.approx(0.012 / 60.0, rel=1e-12)  # eqs. 136-138
    assert a.bias_instability == pytest.approx(3.6 * MICRO_G, rel=1e-12)
    assert a.turn_on_bias == pytest.approx(4 * MILLI_G, rel=1e-12)
    assert a.gauss_markov[0].sigma == pytest.approx(10 * MICRO_G, rel=1e-12)
    assert a.gauss_markov[0].tau_c == pytest.approx(300.0, rel=1e-12)


@pytest.mark.parametrize(("patch", "words"), [
    ({"gyro": {"arw": "8 °/h"}}, ["[gyro].arw", "gyro_bias_instability"]),
    ({"gyro": {"arv": "0.1 °/√h"}}, ["[gyro].arv", "unknown key"]),
    ({"accel": {"vrw": 0.012}}, ["[accel].vrw", "no unit"]),
    ({"imu": {}}, ["unknown top-level"]),
])
def test_spec_errors_name_the_field(patch: dict, words: list[str]) -> None:
    with pytest.raises(InputError) as info:
        sources.from_spec(patch, label="my.toml")
    for w in ["my.toml", *words]:
        assert w in str(info.value)


def test_q_document_discrete_values_and_matrices() -> None:
    dt = 0.005
    esm = process_noise.build(sources.from_spec(SPEC), "ins15", dt)
    doc = exports.q_document(esm)
    gy = doc["sensors"]["gyro"]
    n = 0.15 * DEG / 60.0
    assert gy["N"] == pytest.approx(n, rel=1e-12)
    assert gy["sigma_d"] == pytest.approx(n / math.sqrt(dt))  # seed digest §1.3: σ² = N²/Δt
    assert gy["sigma_bd"] == pytest.approx(gy["K"] * math.sqrt(dt), rel=1e-12)
    assert gy["turn_on_bias"] == pytest.approx(0.2 * DEG, rel=1e-12)
    assert doc["sensors"]["accel"]["gauss_markov"][0]["phi"] == pytest.approx(
        math.exp(-dt / 300.0))
    qd = np.array(doc["Qd"])
    assert qd.shape == (len(doc["states"]),) * 2
    np.testing.assert_allclose(qd, qd.T, atol=1e-30)
    assert np.min(np.linalg.eigvalsh(qd)) > -1e-18
    assert doc["states"][:15] == list(esm.states[:15])


def test_formats(tmp_path: Path) -> None:
    esm = process_noise.build(sources.from_spec(SPEC), "ins21", 0.01)
    doc = exports.q_document(esm)
    # YAML round-trips to the JSON document
    back = yaml.safe_load(exports.to_yaml(doc))
    assert back["states"] == doc["states"]
    np.testing.assert_allclose(back["Phi"], doc["Phi"], rtol=1e-15)
    assert back["sensors"]["gyro"]["N"] == doc["sensors"]["gyro"]["N"]
    assert back["sensors"]["accel"]["scale_factor"] is None
    model = sources.from_spec(SPEC)
    out = exports.render_q(esm, "kalibr", model=model)
    kal = yaml.safe_load(out.payload)
    assert kal["gyroscope_noise_density"] == pytest.approx(0.15 * DEG / 60.0, rel=1e-6)
    assert kal["update_rate"] == pytest.approx(100.0, rel=1e-12)  # 1/dt, and said so:
    assert any("1/dt" in w for w in out.warnings)
    kf = yaml.safe_load(exports.kfgins(esm).text)["imunoise"]  # (KF-GINS rules: test_exports)
    assert kf["arw"] == pytest.approx([0.15] * 3, rel=1e-6)
    assert kf["vrw"] == pytest.approx([0.012] * 3, rel=1e-6)
    assert kf["gsstd"] == pytest.approx([300.0] * 3, rel=1e-12)  # ppm
    # no accel scale-factor figure: the stated default, and a warning saying so
    assert kf["asstd"] == [exports.KFGINS_DEFAULT_SCALE_PPM] * 3
    assert any(w.startswith("asstd:") for w in exports.kfgins(esm).warnings)
    csv = exports.q_csv(esm)
    assert "# Qd 27x27" in csv or f"# Qd {len(esm.states)}x{len(esm.states)}" in csv
    arrays = exports.q_arrays(esm)
    np.savez(tmp_path / "q.npz", **arrays)
    with np.load(tmp_path / "q.npz", allow_pickle=False) as z:
        np.testing.assert_array_equal(z["Qd"], esm.Qd)
        assert list(z["states"]) == list(esm.states)
    assert "gyroparams('NoiseDensity'" in exports.matlab(esm)


def test_from_analysis_and_q_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                 example_analysis: analysis.Analysis) -> None:
    an = example_analysis
    path = tmp_path / "an.json"
    path.write_text(json.dumps(an.to_dict()))
    model = sources.from_analysis(json.loads(path.read_text()))
    for j, name in enumerate(("gyro_x", "gyro_y", "gyro_z")):
        assert model.gyro[j].white == pytest.approx(an.channels[j].model.white, rel=1e-12)
        assert an.channels[j].name == name
    assert main(["q", "--analysis", str(path), "--dt", "0.01", "--format", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["layout"] == "ins15" and doc["dt"] == 0.01
    assert doc["sensors"]["gyro"]["turn_on_bias"] is None
    spec = tmp_path / "spec.toml"
    spec.write_text('[gyro]\narw = "8 °/h"\n', encoding="utf-8")
    assert main(["q", "--spec", str(spec), "--dt", "0.01"]) == 2
    assert "[gyro].arw" in capsys.readouterr().err
    spec.write_text('[gyro]\narw = "0.1 °/√h"\n', encoding="utf-8")
    assert main(["q", "--spec", str(spec), "--dt", "0.01", "--format", "npz"]) == 2
    assert "--out" in capsys.readouterr().err
    out = tmp_path / "q.npz"
    assert main(["q", "--spec", str(spec), "--dt", "0.01", "--format", "npz", "--out",
                 str(out)]) == 0
    assert out.stat().st_size > 0
