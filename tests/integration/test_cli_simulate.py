"""The ``imunoise simulate`` commands end to end (static → analyze, drive files, scenarios)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from imunoise import cli, recording
from imunoise.simulate import scenario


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
