"""Streaming the filter (issue 11, item 7): chunked runs, chunked reading and writing.

The claim under test is exact: filtering a record chunk by chunk (any chunk size, any input
chunking, update-log and smoother-node buffers that fill up and make the loop resume) gives
bit for bit the trajectory, covariance, update log, statistics and verdict of one call over
the whole record (:mod:`imunoise.nav.filter.session`). Closed-form reference: equality.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from imunoise.errors import InputError
from imunoise.nav import config, evaluate, io
from imunoise.nav.filter import align, ekf, session
from imunoise.nav.filter.result import ConsistencyMonitor, consistency
from imunoise.nav.inputs import ImuInput
from imunoise.simulate import drive as drv
from imunoise.simulate import scenario as scn
from imunoise.simulate import to_nav

ARRAYS = ("time", "lla", "v_ned", "rpy", "sigma_pos", "sigma_vel", "P_att", "b_a", "b_g",
          "P_diag", "valid", "heading_valid", "static")


@pytest.fixture(scope="module")
def parking() -> dict[str, Any]:
    model = drv.load_noise_model("adis16465-1")
    d = drv.simulate_drive(scn.load_scenario("parking"), model, seed=3)
    return {"model": model, "inputs": to_nav.inputs_from_drive(d),
            "cfg": config.config_from_drive(d), "drive": d}


def _pieces(imu: ImuInput, step: int) -> Iterator[ImuInput]:
    for a in range(0, imu.time.size, step):
        yield ImuInput(imu.time[a:a + step], imu.gyro[a:a + step], imu.accel[a:a + step],
                       kind=imu.kind)


def _same(whole: Any, parts: list[Any]) -> None:
    for name in ARRAYS:
        a = getattr(whole, name)
        b = np.concatenate([getattr(p, name) for p in parts])
        assert a.shape == b.shape, name
        assert np.array_equal(a, b, equal_nan=True), name
    last = parts[-1]
    assert last.stats == whole.stats
    assert last.warnings == whole.warnings
    assert last.consistent == whole.consistent and last.failure_reason == whole.failure_reason
    for name in ("update_time", "update_nis", "update_status", "update_scale"):
        assert np.array_equal(getattr(last, name), getattr(whole, name)), name
    assert last.init_time == whole.init_time and last.heading_time == whole.heading_time


@pytest.mark.parametrize(("chunk", "step", "log_cap"), [(997, 1234, 40), (50_000, 333, 4096)])
def test_chunked_run_is_bit_identical(parking: dict[str, Any], chunk: int, step: int,
                                      log_cap: int) -> None:
    inp, cfg = parking["inputs"], parking["cfg"]
    whole = ekf.run(inp.imu, parking["model"], cfg, inp.gnss, inp.wheels)
    parts = list(session.run_chunks(_pieces(inp.imu, step), parking["model"], cfg, inp.gnss,
                                    inp.wheels, None, chunk=chunk, log_capacity=log_cap))
    k0 = int(np.searchsorted(inp.imu.time, whole.init_time))  # chunks of the epochs after k0
    assert len(parts) == -(-(inp.imu.time.size - 1 - k0) // chunk)
    _same(whole, parts)


def test_chunked_run_without_wheels_uses_the_imu_static_detector(
        parking: dict[str, Any]) -> None:
    """The IMU variance detector carries its window sums across chunks exactly."""
    inp = parking["inputs"]
    cfg = dataclasses.replace(parking["cfg"], wheel_config="none")
    whole = ekf.run(inp.imu, parking["model"], cfg, inp.gnss, None)
    assert whole.static_detector == "imu" and whole.static.any()
    parts = list(ekf.run_stream(_pieces(inp.imu, 777), parking["model"], cfg, inp.gnss,
                                chunk=1500))
    _same(whole, parts)


def test_static_detector_chunks_match_whole_record(parking: dict[str, Any]) -> None:
    inp = parking["inputs"]
    t = inp.imu.time
    dts = np.diff(t, prepend=t[0] - (t[1] - t[0]))
    lay = type("L", (), {"qg": np.full(3, 1e-8), "qa": np.full(3, 1e-5)})()
    det = align.StaticDetector(None, lay, 0.05, 0.5, 1e-3, 1.0 / float(np.median(dts)))
    whole = det(t, inp.imu.gyro * dts[:, None], inp.imu.accel * dts[:, None], dts)
    det2 = align.StaticDetector(None, lay, 0.05, 0.5, 1e-3, 1.0 / float(np.median(dts)))
    cuts = [0, 3, 4, 60, 61, 900, t.size]  # pieces shorter than the window included
    got = np.concatenate([det2(t[a:b], inp.imu.gyro[a:b] * dts[a:b, None],
                               inp.imu.accel[a:b] * dts[a:b, None], dts[a:b])
                          for a, b in itertools.pairwise(cuts)])
    assert whole.any() and not whole.all()
    assert np.array_equal(whole, got)


def test_consistency_monitor_in_pieces_equals_whole() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(400.0)
    nis = rng.chisquare(3, t.size)
    nis[150:260] *= 30.0  # an inconsistent stretch
    st = np.ones(t.size, dtype=np.int8)
    st[200:215] = 0  # a rejection streak
    st[[230, 240, 250]] = 3  # repeated recoveries
    kind = np.zeros(t.size, dtype=np.int8)
    dof = np.full(t.size, 3, dtype=np.int8)
    kinds, mon = (("gnss_pos", 3),), (True,)
    ok, why = consistency(t, t, kind, nis, dof, st, kinds, mon, 60.0, 10.0)
    m = ConsistencyMonitor(kinds, mon, 60.0, 10.0)
    oks = []
    for a in range(0, t.size, 37):
        s = slice(a, a + 37)
        m.add(t[s], kind[s], nis[s], dof[s], st[s])
        oks.append(m.ok_at(t[s]))
    assert why is not None and m.reason == why
    assert np.array_equal(np.concatenate(oks), ok) and not ok.all()


def test_iter_imu_matches_read_imu_and_names_lines(tmp_path: Path,
                                                   parking: dict[str, Any]) -> None:
    path = drv.write_drive(parking["drive"], tmp_path / "drive")["imu.csv"]
    whole = io.read_imu(path)
    parts = list(io.iter_imu(path, rows=1000))
    assert len(parts) > 1 and all(p.time.size >= 2 for p in parts)
    for name in ("time", "gyro", "accel"):
        assert np.array_equal(np.concatenate([getattr(p, name) for p in parts]),
                              getattr(whole, name))
    # a time that goes back across a block boundary: the error names the line
    lines = path.read_text().splitlines(keepends=True)
    first = next(i for i, ln in enumerate(lines) if ln[:1].isdigit())
    bad = [*lines[:first + 1500], lines[first + 10], *lines[first + 1500:]]
    p2 = tmp_path / "bad.csv"
    p2.write_text("".join(bad))
    with pytest.raises(io.NavFileError, match=rf"bad.csv line {first + 1501}.*not after"):
        for _ in io.iter_imu(p2, rows=1000):
            pass


def test_writer_in_chunks_equals_whole_file(tmp_path: Path, parking: dict[str, Any]) -> None:
    inp, cfg = parking["inputs"], parking["cfg"]
    truth = to_nav.truth_from_drive(parking["drive"])
    whole = ekf.run(inp.imu, parking["model"], cfg, inp.gnss, inp.wheels)
    a = io.write_trajectory(tmp_path / "a.csv", whole, truth)
    w = io.TrajectoryWriter(tmp_path / "b.csv", truth)
    for part in ekf.run_stream(_pieces(inp.imu, 2000), parking["model"], cfg, inp.gnss,
                               inp.wheels, chunk=1111):
        w.write(part, evaluate.compare(part, truth))
    b = w.close()
    assert a.read_bytes() == b.read_bytes()
    assert not (tmp_path / "b.csv.part").exists()


def test_stream_input_errors(parking: dict[str, Any]) -> None:
    inp, cfg = parking["inputs"], parking["cfg"]
    pieces = list(_pieces(inp.imu, 5000))
    back = [pieces[1], pieces[0]]
    with pytest.raises(InputError, match="not after the previous chunk"):
        list(ekf.run_stream(back, parking["model"], cfg, inp.gnss, inp.wheels))
    with pytest.raises(InputError, match="chunk: expected a positive"):
        list(ekf.run_stream(pieces, parking["model"], cfg, inp.gnss, inp.wheels, chunk=0))


def test_navigate_error_mid_stream_leaves_no_file(tmp_path: Path, parking: dict[str, Any],
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """A bad sample deep in imu.csv (read in the filter's worker thread): exit 2, the message
    names the file and line, and neither traj.csv nor traj.csv.part is left behind."""
    from imunoise.cli import main

    files = drv.write_drive(parking["drive"], tmp_path / "d")
    lines = files["imu.csv"].read_text().splitlines(keepends=True)
    first = next(i for i, ln in enumerate(lines) if ln[:1].isdigit())
    k = first + 20000
    lines[k] = lines[k].replace(",", ",abc,", 1).replace(",abc,", ",x", 1)
    files["imu.csv"].write_text("".join(lines))
    out = tmp_path / "traj.csv"
    code = main(["navigate", "--imu", str(files["imu.csv"]), "--gnss", str(files["gnss.csv"]),
                 "--wheels", str(files["wheels.csv"]), "--datasheet", "adis16465-1",
                 "--drive-json", str(files["drive.json"]), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert f"imu.csv line {k + 1}" in err and "expected a number" in err
    assert not out.exists() and not (tmp_path / "traj.csv.part").exists()
