"""The ``imunoise simulate`` commands end to end (static → analyze, drive files, scenarios)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from imunoise import cli, recording
from imunoise.noise import models
from imunoise.simulate import scenario, static
from imunoise.specs import sources


def test_simulate_static_then_analyze_with_no_options(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rec.csv"
    assert cli.main(["simulate", "static", "--datasheet", "adis16465-1", "--duration", "2min",
                     "--rate", "100", "--seed", "1", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["file"]["n_samples"] == 12000 and doc["seed"] == 1
    assert cli.main(["analyze", str(out), "--json", str(tmp_path / "an.json")]) == 0
    an = json.loads((tmp_path / "an.json").read_text())
    assert sorted(an["channels"]) == sorted(f"{s}_{a}" for s in ("gyro", "accel") for a in "xyz")
    # N of the datasheet (0.15 °/√h → 4.36e-5 rad/s/√Hz): 2 min suffice for a 5 % check on the
    # white-noise term (≈ 12 000 samples; the fit's own std is < 1 %).
    n_true = doc["model"]["gyro"][0]["white"]
    assert abs(an["channels"]["gyro_x"]["noise"]["N"] / n_true - 1) < 0.05


def test_simulate_drive_writes_the_documented_files(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "drive"
    assert cli.main(["simulate", "drive", "--scenario", "parking", "--datasheet", "bmi088",
                     "--seed", "2", "--out", str(out), "--truth-rate", "10"]) == 0
    err = capsys.readouterr().err
    assert "simulated parking" in err and "bmi088" in err.lower()
    for name in ("imu.csv", "gnss.csv", "wheels.csv", "truth.csv", "drive.json"):
        assert (out / name).stat().st_size > 0, name
    rec = recording.load(out / "imu.csv")
    assert rec.kinds == ("gyro",) * 3 + ("accel",) * 3 and abs(rec.rate_hz - 200.0) < 1e-6
    meta = json.loads((out / "drive.json").read_text())
    assert meta["seed"] == 2


def test_simulate_scenarios_lists_the_bundled_ones(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["simulate", "scenarios", "--json"]) == 0
    names = json.loads(capsys.readouterr().out)
    assert set(names) == set(scenario.scenario_names())
    assert {"urban_block", "highway_tunnel", "parking"} <= set(names)


def test_simulate_drive_errors_are_one_line(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('[origin]\nlat_deg = 45.0\nlon_deg = 7.0\n[[segment]]\nduration_s = 10\n'
                   'speed_kmh = "fast"\n')
    for argv, needle in [
        (["--scenario", str(bad), "--ideal"], "speed_kmh"),
        (["--scenario", "no_such_scenario", "--ideal"], "no_such_scenario"),
        (["--scenario", "parking", "--datasheet", "nosuchimu"], "nosuchimu"),
    ]:
        assert cli.main(["simulate", "drive", *argv, "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert err.startswith("imunoise: error:") and needle in err and "Traceback" not in err


#: The round-trip model: ADIS16465-1 as its datasheet prints it (ARW, in-run bias stability),
#: plus a rate random walk that the datasheet does not print (none of the bundled datasheets
#: does). K is set so that the +½ slope crosses the flicker floor at τ_x = 300 s, as it does for
#: many MEMS IMUs: K²τ_x/3 = (2 ln2/π) B² ⇒ K = B·sqrt(3·(2 ln2/π)/τ_x) (gyro ≈ 12 °/h/√h).
_TAU_CROSS = 300.0


def _rrw(b: float) -> float:
    return b * math.sqrt(3.0 * models.FLICKER_FLOOR**2 / _TAU_CROSS)


def _round_trip_model() -> models.NoiseModel:
    base = sources.from_datasheet("adis16465-1")
    g = base.gyro[0]
    a = base.accel[0]
    gyro = models.AxisNoise("gyro", white=g.white, bias_instability=g.bias_instability,
                            random_walk=_rrw(g.bias_instability))
    accel = models.AxisNoise("accel", white=a.white, bias_instability=a.bias_instability,
                             random_walk=_rrw(a.bias_instability))
    return models.NoiseModel.isotropic(gyro, accel, source="adis16465-1 + RRW")


def test_round_trip_simulate_analyze_recovers_n_b_k(tmp_path: Path) -> None:
    # Issue 5 acceptance: 6 h at 100 Hz; `imunoise analyze rec.csv` with no options recovers the
    # model's N, B and K on every one of the six channels (independent draws) within 4 of the
    # fit's standard errors. Those are calibrated by Monte Carlo
    # (tests/integration/test_fit_calibration.py: spread of the normalised errors ≈ 1), so
    # 18 checks at 4σ fail by chance with P ≈ 18 · 6e-5 ≈ 1e-3. The standard errors themselves
    # must show the precision a 6 h record gives (bounds ≈ 3× the measured ones).
    model = _round_trip_model()
    out = tmp_path / "rec.csv"
    st = static.StaticStream(model, 6 * 3600.0, 100.0, 1)
    static.write_static(out, st)
    doc_path = tmp_path / "an.json"
    assert cli.main(["analyze", str(out), "--json", str(doc_path)]) == 0
    doc = json.loads(doc_path.read_text())
    assert doc["rate_hz"] == pytest.approx(100.0) and doc["n_samples"] == 6 * 3600 * 100
    z, rel_std = {}, {}
    for name, ch in doc["channels"].items():
        assert ch["kind"] == ("gyro" if name.startswith("gyro") else "accel")
        truth = model.gyro[0] if ch["kind"] == "gyro" else model.accel[0]
        nz = ch["noise"]
        for term, value in (("N", truth.white), ("B", truth.bias_instability),
                            ("K", truth.random_walk)):
            z[name, term] = (nz[term] - value) / nz[f"{term}_std"]
            rel_std[name, term] = nz[f"{term}_std"] / value
    assert len(z) == 18
    print(json.dumps({f"{k[0]} {k[1]}": (round(v, 2), rel_std[k]) for k, v in z.items()},
                     indent=1))
    # measured max |z|: N 1.81, B 1.83, K 0.94
    for key, value in z.items():
        assert abs(value) < 4.0, (key, value)
    # measured σ/value: N 0.085-0.086 %, B 3.0-4.3 %, K 15.7-16.4 %
    caps = {"N": 2.5e-3, "B": 0.12, "K": 0.5}
    for (name, term), value in rel_std.items():
        assert value < caps[term], (name, term, value)
