"""ROS bag uploads to a real server (``imunoise serve`` in a subprocess): a bag gives the same
analysis as the CSV of the same samples; the topic is a form field or a query parameter; a bag
with several IMU topics and no topic is a 422 listing them."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

from imunoise.cli.main import main
from tests.service_helpers import running_server, wait_job
from tests.unit.recording.test_rosbag import simulate, storage_file, write_bag, write_csv


def _analysis(c: object, rec_id: str, job_id: str) -> dict[str, object]:
    job = wait_job(c, job_id)  # type: ignore[arg-type]
    assert job["status"] == "succeeded", job
    doc: dict[str, object] = c.get(f"/recordings/{rec_id}/analysis").json()  # type: ignore[attr-defined]
    return doc


def test_bag_upload_gives_the_csv_analysis(tmp_path: Path) -> None:
    stamps, data = simulate(6_000, seed=7)
    csv = write_csv(tmp_path / "static.csv", stamps, data)
    ros1 = write_bag(tmp_path / "static.bag", "ros1", {"/imu/data": (stamps, data)},
                     {"/status": 2})
    s2, d2 = simulate(400, seed=8)
    two = storage_file(write_bag(tmp_path / "two", "mcap",
                                 {"/imu/a": (stamps[:500], data[:500]), "/imu/b": (s2, d2)}))
    db3 = storage_file(write_bag(tmp_path / "two_db3", "sqlite3",
                                 {"/imu/a": (stamps[:500], data[:500]), "/imu/b": (s2, d2)}))
    with running_server(tmp_path / "data") as srv, srv.client() as c:
        ids = {}
        with csv.open("rb") as fh:
            r = c.post("/recordings", files={"file": ("static.csv", fh, "text/csv")})
        assert r.status_code == 201, r.text
        ids["csv"] = r.json()
        with ros1.open("rb") as fh:  # multipart, topic as a form field
            r = c.post("/recordings", files={"file": ("static.bag", fh,
                                                      "application/octet-stream")},
                       data={"topic": "/imu/data", "name": "ros1 bag"})
        assert r.status_code == 201, r.text
        ids["ros1"] = r.json()

        # an MCAP file with several Imu topics and no topic: 422 listing them with their counts
        with two.open("rb") as fh:
            r = c.post("/recordings", files={"file": ("two.mcap", fh, "application/x-mcap")})
        assert r.status_code == 422, r.text
        detail = r.json()["detail"]
        assert "'/imu/a' (sensor_msgs/msg/Imu, 500 messages)" in detail
        assert "'/imu/b' (sensor_msgs/msg/Imu, 400 messages)" in detail
        assert detail.startswith("upload: 2 sensor_msgs/msg/Imu topics: ")  # not the stored name
        assert detail.endswith("pick one with topic= (CLI --topic)")
        with db3.open("rb") as fh:  # the same for a ROS2 sqlite3 file
            r = c.post("/recordings", files={"file": ("two.db3", fh, "application/octet-stream")})
        assert r.status_code == 422 and "'/imu/b' (sensor_msgs/msg/Imu, 400 messages)" in \
            r.json()["detail"], r.text
        # raw body: the format and the topic as query parameters
        r = c.post("/recordings?format=mcap&topic=/imu/nope", content=two.read_bytes())
        assert r.status_code == 422 and "no topic '/imu/nope'" in r.json()["detail"], r.text
        r = c.post("/recordings?format=mcap&topic=/imu/b", content=two.read_bytes(),
                   headers={"content-type": "application/octet-stream"})
        assert r.status_code == 201, r.text
        small = r.json()
        meta = c.get(f"/recordings/{small['id']}").json()
        assert meta["n_samples"] == 400 and meta["rate_hz"] == pytest.approx(100.0, rel=1e-3)

        # a compressed bag is refused at the door; a topic for a CSV is an error
        r = c.post("/recordings", files={"file": ("static.bag.gz",
                                                  gzip.compress(ros1.read_bytes()[:4096]))})
        assert r.status_code == 415 and "uncompressed" in r.json()["detail"], r.text
        with csv.open("rb") as fh:
            r = c.post("/recordings", files={"file": ("static.csv", fh, "text/csv")},
                       data={"topic": "/imu/data"})
        assert r.status_code == 422 and "applies only to ROS bags" in r.json()["detail"]

        docs = {k: _analysis(c, v["id"], v["job_id"]) for k, v in ids.items()}
        assert _analysis(c, small["id"], small["job_id"])["n_samples"] == 400
        ref = docs["csv"]
        for kind in ("ros1",):
            got = docs[kind]
            assert got["n_samples"] == ref["n_samples"] == 6_000
            assert got["rate_hz"] == ref["rate_hz"]
            channels, ref_channels = got["channels"], ref["channels"]
            assert isinstance(channels, dict) and isinstance(ref_channels, dict)
            assert list(channels) == list(ref_channels) == ["gyro_x", "gyro_y", "gyro_z",
                                                            "accel_x", "accel_y", "accel_z"]
            for name, ch in ref_channels.items():
                np.testing.assert_allclose(channels[name]["stats"]["oadev"]["deviation"],
                                           ch["stats"]["oadev"]["deviation"], rtol=1e-12,
                                           atol=0)
                for term in ("N", "B", "K", "Q", "R"):
                    assert channels[name]["noise"][term] == pytest.approx(
                        ch["noise"][term], rel=1e-12, abs=0), (kind, name, term)
        assert c.get(f"/recordings/{ids['ros1']['id']}").json()["name"] == "ros1 bag"
    log = (tmp_path / "data" / "server.log").read_text()
    assert "Traceback" not in log, log


def test_cli_analyze_bag_with_topic(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``imunoise analyze rec.bag --topic /imu/b`` gives the JSON of the same samples' CSV."""
    s1, d1 = simulate(300, seed=1)
    s2, d2 = simulate(400, rate=200.0, seed=2)
    bag = write_bag(tmp_path / "rec.bag", "ros1", {"/imu/a": (s1, d1), "/imu/b": (s2, d2)})
    csv = write_csv(tmp_path / "b.csv", s2, d2)
    assert main(["analyze", str(bag), "--json", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "2 sensor_msgs/msg/Imu topics" in err and "--topic" in err
    assert main(["analyze", str(bag), "--topic", "/imu/b", "--json",
                 str(tmp_path / "bag.json")]) == 0
    assert main(["analyze", str(csv), "--json", str(tmp_path / "csv.json")]) == 0
    out = capsys.readouterr().out
    assert "# rec.bag: 400 samples x 6 channels at " in out
    got, ref = (json.loads((tmp_path / f"{k}.json").read_text()) for k in ("bag", "csv"))
    assert got["source"] == "rec.bag" and ref["source"] == "b.csv"
    assert got["channels"] == ref["channels"]  # the same samples: the same document, exactly
