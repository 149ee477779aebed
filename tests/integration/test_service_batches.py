"""POST /batches on a real server: one job analyses every recording, with the same options.

Three recordings are uploaded with a list of averaging times: two long enough, one too short
for any of them (its analysis fails, with the library's message). Each member's analysis must
be, number for number, what ``imunoise analyze FILE --json`` gives with the same options; the
member is an ordinary stored recording (its report, Kalibr file and metadata are served by
the ``/recordings`` routes); the batch's summary holds each member's N, B, K as in its
analysis; the comparison report draws each recording once per axis and names the failure. On
the dask executor (a local cluster of two worker processes: one task per member) the documents
are the same, and so are those of ``imunoise analyze A B --dask-scheduler`` on that cluster.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from imunoise.cli.main import main
from imunoise.exports import ExportError, kalibr_from_analysis
from tests.service_helpers import Server, running_server, wait_job

SPEC = re.compile(r'<script type="application/json" class="imunoise-figure" '
                  r'data-kind="(\w+)" id="fig\d+-spec">(.*?)</script>', re.S)
#: The shared options: averaging times the short recording cannot reach.
TAUS = "0.5,1,2,4,8"
CONFIDENCE = "0.9"
#: (explicit: the command line's and the library's defaults are being reconciled)
EDF = "greenhall"


def _csv(n: int, seed: int, scale: float) -> bytes:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 100.0
    gx = scale * 1e-3 * rng.normal(size=n)
    az = 9.80665 + scale * 0.01 * rng.normal(size=n)
    rows = "\n".join(",".join(f"{v:.17g}" for v in r) for r in zip(t, gx, az, strict=True))
    return ("t [s],gyro_x [rad/s],accel_z [m/s^2]\n" + rows + "\n").encode()


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("rack")
    out = {}
    for name, body in (("imu1.csv", _csv(4000, 2, 3.0)), ("imu2.csv", _csv(4000, 5, 1.0)),
                       ("short.csv", _csv(30, 7, 1.0))):
        out[name] = tmp / name
        out[name].write_bytes(body)
    return out


@pytest.fixture(scope="module")
def reference(files: dict[str, Path], tmp_path_factory: pytest.TempPathFactory
              ) -> dict[str, dict[str, Any]]:
    """``imunoise analyze FILE --json`` of each good file, with the batch's options."""
    tmp = tmp_path_factory.mktemp("ref")
    docs = {}
    for name in ("imu1.csv", "imu2.csv"):
        out = tmp / f"{name}.json"
        assert main(["analyze", str(files[name]), "--json", str(out), "--taus", TAUS,
                     "--confidence", CONFIDENCE, "--edf", EDF]) == 0
        docs[name] = json.loads(out.read_text())
    return docs


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with running_server(tmp_path_factory.mktemp("batchsrv")) as srv:
        yield srv


def _same_analysis(got: dict[str, Any], ref: dict[str, Any]) -> None:
    """The same analysis (the source name aside: the server names it after the upload)."""
    assert {k: v for k, v in got.items() if k != "source"} == \
        {k: v for k, v in ref.items() if k != "source"}


def _body(yaml: str) -> list[str]:
    return [ln for ln in yaml.splitlines() if not ln.startswith("#")]


def _post(c: httpx.Client, files: dict[str, Path], **data: str) -> httpx.Response:
    return c.post("/batches", files=[("file", (name, files[name].read_bytes(), "text/csv"))
                                     for name in ("imu1.csv", "imu2.csv", "short.csv")],
                  data={"taus": TAUS, "confidence": CONFIDENCE, "edf": EDF, **data})


def _check_batch(c: httpx.Client, files: dict[str, Path], reference: dict[str, Any],
                 data_dir: Path) -> tuple[str, list[str]]:
    r = _post(c, files, name="rack 7")
    assert r.status_code == 201, r.text
    created = r.json()
    batch_id, members = created["id"], [m["id"] for m in created["recordings"]]
    job = wait_job(c, created["job_id"], timeout=900)
    assert job["status"] == "succeeded", job
    assert job["kind"] == "batch" and job["batch_id"] == batch_id and job["progress"] == 1.0
    info = c.get(f"/batches/{batch_id}").json()
    assert info["name"] == "rack 7" and info["n_recordings"] == 3
    assert info["options"]["analysis"]["confidence"] == 0.9
    assert [m["name"] for m in info["recordings"]] == ["imu1.csv", "imu2.csv", "short.csv"]
    assert [m["id"] for m in info["recordings"]] == members
    assert [m["status"] for m in info["recordings"]] == ["succeeded", "succeeded", "failed"]
    short = info["recordings"][2]
    assert "no requested averaging time is defined" in short["error"]
    assert short["summary"] is None and short["job"]["status"] == "failed"
    for m in info["recordings"][:2]:
        # an ordinary stored recording: its own job, metadata, analysis, report, Kalibr file
        assert c.get(f"/jobs/{m['job']['id']}").json()["status"] == "succeeded"
        meta = c.get(f"/recordings/{m['id']}").json()
        assert meta["batch_id"] == batch_id and meta["name"] == m["name"]
        doc = c.get(f"/recordings/{m['id']}/analysis").json()
        _same_analysis(doc, reference[m["name"]])
        for ch, s in m["summary"].items():
            noise = doc["channels"][ch]["noise"]
            assert (s["N"], s["B"], s["K"]) == (noise["N"], noise["B"], noise["K"])
            assert s["N_std"] == noise["N_std"]
        assert c.get(f"/recordings/{m['id']}/report").status_code == 200
        kal = c.get(f"/recordings/{m['id']}/kalibr.yaml")
        try:  # the file the library makes of the reference analysis, or none
            want = kalibr_from_analysis(reference[m["name"]], label=m["name"]).text
        except ExportError:
            assert kal.status_code == 404, kal.text
        else:
            assert kal.status_code == 200 and _body(kal.text) == _body(want)
    assert c.get(f"/recordings/{short['id']}/analysis").status_code == 409
    # the comparison report
    rep = c.get(f"/batches/{batch_id}/report")
    assert rep.status_code == 200 and rep.headers["content-type"].startswith("text/html")
    figs = {k: json.loads(v) for k, v in SPEC.findall(rep.text)}
    assert set(figs) == {"gyro_axis1", "accel_axis1"}
    for kind, fig in figs.items():
        measured = [t for t in fig["data"] if t["meta"] == "measured"]
        assert [t["legendgroup"] for t in measured] == ["imu1.csv", "imu2.csv"]
        ch = "gyro_x" if kind == "gyro_axis1" else "accel_z"
        np.testing.assert_allclose(
            measured[0]["y"], reference["imu1.csv"]["channels"][ch]["stats"]["oadev"]
            ["deviation"], rtol=1e-12)
    assert "short.csv" in rep.text and "no requested averaging time" in rep.text
    for text in (json.dumps(info), rep.text):
        assert str(data_dir) not in text
    assert c.get("/batches").json()[0]["id"] == batch_id
    return batch_id, members


def test_batch_on_the_local_executor(server: Server, files: dict[str, Path],
                                     reference: dict[str, Any]) -> None:
    with server.client() as c:
        batch_id, members = _check_batch(c, files, reference, server.data_dir)
        # a member can be deleted alone; the batch then shows it as deleted
        assert c.delete(f"/recordings/{members[1]}").status_code == 204
        info = c.get(f"/batches/{batch_id}").json()
        assert [m["status"] for m in info["recordings"]] == ["succeeded", "deleted", "failed"]
        # deleting the batch deletes its recordings
        assert c.delete(f"/batches/{batch_id}").status_code == 204
        assert c.get(f"/batches/{batch_id}").status_code == 404
        assert c.get(f"/recordings/{members[0]}").status_code == 404
        assert not (server.data_dir / "results" / batch_id).exists()


def test_batch_errors_name_the_file(server: Server, files: dict[str, Path]) -> None:
    with server.client() as c:
        r = c.post("/batches", files=[("file", ("ok.csv", files["imu1.csv"].read_bytes(),
                                                "text/csv")),
                                      ("file", ("broken.csv", b"t [s],gyro_x [rad/s]\n0,x\n",
                                                "text/csv"))])
        assert r.status_code == 422 and r.json()["detail"].startswith("file 'broken.csv': ")
        r = _post(c, files, fit_stat="mdev")
        assert r.status_code == 422 and r.json()["detail"].startswith("fit_stat: ")
        r = _post(c, files, columns="nope")
        assert r.status_code == 422 and "nope" in r.json()["detail"]
        # a batch whose every recording fails is failed, naming each
        r = c.post("/batches", files=[("file", ("s1.csv", files["short.csv"].read_bytes(),
                                                "text/csv"))], data={"taus": TAUS})
        assert r.status_code == 201, r.text
        job = wait_job(c, r.json()["job_id"], timeout=300)
        assert job["status"] == "failed"
        assert "every recording of the batch failed: s1.csv: " in str(job["error"])
        rep = c.get(f"/batches/{r.json()['id']}/report")
        assert rep.status_code == 409 and "failed" in rep.json()["detail"]
        assert c.get("/recordings").status_code == 200


@pytest.mark.slow
def test_batch_on_the_dask_executor_and_the_cli(files: dict[str, Path],
                                                reference: dict[str, Any], tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with running_server(tmp_path / "data", args=["--dask", cluster.scheduler_address]) \
                as srv, srv.client() as c:
            assert c.get("/health").json()["executor"] == "dask"
            _check_batch(c, files, reference, srv.data_dir)
        assert "Traceback" not in (tmp_path / "data" / "server.log").read_text()
        # the command line on the same cluster, with the same job function
        out = tmp_path / "out"
        argv = ["analyze", str(files["imu1.csv"]), str(files["imu2.csv"]),
                str(files["short.csv"]), "--out-dir", str(out), "--taus", TAUS,
                "--confidence", CONFIDENCE, "--edf", EDF,
                "--dask-scheduler", cluster.scheduler_address]
        assert main(argv) == 1
    captured = capsys.readouterr()
    assert f"imunoise: error: {files['short.csv']}: " in captured.err
    for name in ("imu1", "imu2"):
        _same_analysis(json.loads((out / f"{name}.json").read_text()),
                       reference[f"{name}.csv"])
    assert sorted(p.name for p in out.iterdir()) == ["imu1.json", "imu2.json"]
