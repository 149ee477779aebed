"""Streamed recordings (:mod:`imunoise.recording.chunked`): the same checks, messages and SI
samples as the in-memory loader (:func:`imunoise.recording.load`, the reference), read in
chunks of sizes that do not divide N."""

from __future__ import annotations

import gzip
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from imunoise import recording
from imunoise.errors import InsufficientDataError, RecordingError, UnsupportedFormatError
from imunoise.recording import chunked as ck
from imunoise.recording.chunked import ChunkedRecording, open_chunked

HEADER = "t [s],gyro_x [deg/s],gyro_y [deg/s],az [g]"


def _quiet(fn: Any, *a: Any, **kw: Any) -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **kw)


def _table(n: int = 203, rate: float = 100.0, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = np.empty((n, 4))
    out[:, 0] = np.arange(n) / rate
    out[:, 1:] = rng.standard_normal((n, 3))
    return out


def _csv(path: Path, table: np.ndarray, header: str = HEADER) -> Path:
    lines = [header] + [",".join(repr(float(v)) for v in row) for row in table]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _same(rec: recording.Recording, chk: ChunkedRecording, rows: int = 7) -> None:
    """Metadata, samples and times of the streamed recording equal the in-memory one."""
    assert chk.to_dict() == rec.to_dict()
    assert (chk.n_samples, chk.n_channels) == rec.data.shape
    data = np.concatenate(list(chk.chunks(rows)))
    np.testing.assert_array_equal(data, rec.data)
    if rec.time is not None:
        np.testing.assert_array_equal(np.concatenate(list(chk.time_chunks(rows))), rec.time)
    else:
        assert not chk.has_time


def _errors(path: Path, **kw: Any) -> tuple[str, str]:
    """The message of load and of open_chunked (both must raise RecordingError)."""
    with pytest.raises(RecordingError) as a:
        _quiet(recording.load, path, **kw)
    with pytest.raises(RecordingError) as b:
        _quiet(open_chunked, path, chunk_rows=7, **kw)
    return str(a.value), str(b.value)


@pytest.mark.parametrize("rows", [1, 7, 64, 10_000])
def test_npy_chunks_equal_load(tmp_path: Path, rows: int) -> None:
    data = np.random.default_rng(1).standard_normal((203, 3))
    path = tmp_path / "r.npy"
    np.save(path, data)
    kw: dict[str, Any] = {"rate": 100.0, "kinds": {"c0": "gyro", "c2": "accel"},
                          "gyro_unit": "deg/s", "accel_unit": "g"}
    rec = _quiet(recording.load, path, **kw)
    chk = _quiet(open_chunked, path, chunk_rows=rows, **kw)
    _same(rec, chk, rows)
    blocks = list(chk.chunks(rows))
    assert [b.shape[0] for b in blocks] == [min(rows, 203 - a) for a in range(0, 203, rows)]
    assert all(not b.flags.writeable and b.flags.c_contiguous for b in blocks)
    np.testing.assert_array_equal(np.concatenate(list(chk.chunks(rows))), rec.data)  # again
    chk.close()


def test_npy_fortran_and_structured_with_integer_stamps(tmp_path: Path) -> None:
    data = np.random.default_rng(2).standard_normal((120, 2))
    f_path = tmp_path / "f.npy"
    np.save(f_path, np.asfortranarray(data))
    rec = _quiet(recording.load, f_path, rate=50.0, columns=[1])
    _same(rec, _quiet(open_chunked, f_path, rate=50.0, columns=[1], chunk_rows=11))
    # structured: exact int64 ns Unix stamps (beyond 2**53) with one gap, split
    stamps = 1_700_000_000 * 10**9 + np.arange(120, dtype=np.int64) * 10_000_000
    stamps[70:] += 30_000_000
    s = np.zeros(120, dtype=[("time_ns", "<i8"), ("gx [rad/s]", "<f8"), ("ay [m/s^2]", "<f4")])
    s["time_ns"], s["gx [rad/s]"], s["ay [m/s^2]"] = stamps, data[:, 0], data[:, 1]
    s_path = tmp_path / "s.npy"
    np.save(s_path, s)
    rec = _quiet(recording.load, s_path, gaps="split")
    chk = _quiet(open_chunked, s_path, gaps="split", chunk_rows=9)
    _same(rec, chk, 9)
    assert chk.segments == ((0, 70), (70, 120)) and chk.rate_hz == 100.0


@pytest.mark.parametrize("rows", [1, 7, 500])
def test_text_gaps_split_equal_load(tmp_path: Path, rows: int) -> None:
    table = _table()
    table[100:, 0] += 0.05
    table[140:, 0] += 0.03  # row 140 starts a chunk of 7 rows: a gap across a chunk border
    table[150:, 0] += 0.02
    path = _csv(tmp_path / "g.csv", table)
    rec = _quiet(recording.load, path, gaps="split")
    chk = _quiet(open_chunked, path, gaps="split", chunk_rows=rows)
    _same(rec, chk, rows)
    assert chk.segments == ((0, 100), (100, 140), (140, 150), (150, 203))
    a, b = _errors(path)
    assert a == b and "line 102" in b  # the largest gap, before line 102 (header = line 1)


def test_gzip_text_with_comments_and_integer_stamps(tmp_path: Path) -> None:
    table = _table(300)
    lines = ["# a comment", "stamp,gyro_x [deg/s],gyro_y [deg/s],az [g]"]
    for i, row in enumerate(table):
        lines.append(f"{i * 5_000_000}," + ",".join(repr(float(v)) for v in row[1:]))
        if i % 37 == 0:
            lines.append("# interleaved comment")
    path = tmp_path / "s.csv.gz"
    path.write_bytes(gzip.compress(("\n".join(lines) + "\n").encode()))
    rec = _quiet(recording.load, path)
    chk = _quiet(open_chunked, path, chunk_rows=13)
    _same(rec, chk, 13)
    assert chk.rate_hz == 200.0 and any("read as nanoseconds" in w for w in chk.warnings)


def test_nan_in_chunk_3_names_its_row_and_line(tmp_path: Path) -> None:
    data = np.random.default_rng(3).standard_normal((100, 2))
    data[2 * 7 + 3, 1] = np.nan  # chunk 3 of 7 rows
    path = tmp_path / "n.npy"
    np.save(path, data)
    a, b = _errors(path, rate=10.0)
    assert a == b and "channel 'c1'" in b and "row 17" in b
    table = _table()
    table[17, 2] = np.inf
    a, b = _errors(_csv(tmp_path / "n.csv", table))
    assert a == b and "line 19" in b and "gyro_y" in b


def test_text_errors_name_the_line(tmp_path: Path) -> None:
    path = _csv(tmp_path / "bad.csv", _table())
    lines = path.read_text().splitlines()
    lines[40] = "0.39,1.0,abc,2.0"
    path.write_text("\n".join(lines) + "\n")
    a, b = _errors(path)
    assert a == b and "line 41" in b and "'abc'" in b
    table = _table()
    table[60, 0] = table[58, 0]  # backwards
    a, b = _errors(_csv(tmp_path / "back.csv", table))
    assert a == b and "line 62" in b and "not after" in b
    lines = _csv(tmp_path / "cols.csv", _table()).read_text().splitlines()
    lines[90] += ",7"
    (tmp_path / "cols.csv").write_text("\n".join(lines) + "\n")
    a, b = _errors(tmp_path / "cols.csv")
    assert a == b and "line 91" in b


def test_option_and_unit_errors_are_the_loaders(tmp_path: Path) -> None:
    path = _csv(tmp_path / "u.csv", _table(), "t [s],gyro_x,gyro_y [deg/s],az [g]")
    a, b = _errors(path)  # gyro_x has no unit
    assert a == b and "'gyro_x'" in b
    a, b = _errors(_csv(tmp_path / "v.csv", _table()), gyro_unit="rad/s")  # disagrees
    assert a == b
    a, b = _errors(_csv(tmp_path / "w.csv", _table()), columns=["nope"])
    assert a == b
    with pytest.raises(InsufficientDataError):
        _quiet(open_chunked, _csv(tmp_path / "few.csv", _table(10)))


def test_warnings_constant_and_saturated_equal_load(tmp_path: Path) -> None:
    data = np.random.default_rng(4).standard_normal((400, 3))
    data[:, 0] = 0.25  # constant
    data[100:112, 1] = data[:, 1].max() + 1.0  # a run of 12 at the maximum across chunks
    data[300:303, 1] = data[100, 1]  # and 3 more at it elsewhere
    data[50:52, 2] = data[:, 2].min() - 1.0  # 2 at the minimum: below the run needed (4)
    path = tmp_path / "w.npy"
    np.save(path, data)
    rec = _quiet(recording.load, path, rate=100.0)
    with pytest.warns(recording.RecordingWarning):
        chk = open_chunked(path, rate=100.0, chunk_rows=7)
    assert chk.warnings == rec.warnings and len(rec.warnings) == 2
    assert "12 consecutive" in rec.warnings[1] and "(15 in total)" in rec.warnings[1]


def test_unstreamable_formats_are_refused_clearly(tmp_path: Path) -> None:
    bag = tmp_path / "x.bag"
    bag.write_bytes(b"#ROSBAG V2.0\n" + b"\0" * 64)
    with pytest.raises(UnsupportedFormatError, match="ROS bags are loaded whole"):
        open_chunked(bag)
    npz = tmp_path / "x.npz"
    np.savez(npz, data=np.zeros((20, 2)))
    with pytest.raises(UnsupportedFormatError, match="read whole"):
        open_chunked(npz, rate=1.0)
    assert not ck.streamable(npz) and not ck.streamable(bag)
    with pytest.raises(RecordingError, match="gaps='fill'"):
        open_chunked(_csv(tmp_path / "f.csv", _table()), gaps="fill")


def test_load_stream_option(tmp_path: Path) -> None:
    path = _csv(tmp_path / "s.csv", _table())
    assert isinstance(_quiet(recording.load, path, stream=True), ChunkedRecording)
    small = _quiet(recording.load, path, stream="auto")
    assert isinstance(small, recording.Recording)
    big = _quiet(recording.load, path, stream="auto", memory_limit=1000)
    assert isinstance(big, ChunkedRecording)
    _same(small, big)
    npz = tmp_path / "x.npz"
    np.savez(npz, data=np.zeros((20, 2)) + np.arange(20)[:, None])
    assert isinstance(_quiet(recording.load, npz, rate=1.0, stream="auto", memory_limit=1),
                      recording.Recording)  # read whole: auto stays in memory
    with pytest.raises(RecordingError, match="stream must be"):
        recording.load(path, stream="yes")


def test_spool_removed_on_close_and_on_error(tmp_path: Path) -> None:
    spool = tmp_path / "spool"
    spool.mkdir()
    path = _csv(tmp_path / "s.csv", _table())
    with _quiet(open_chunked, path, spool_dir=spool) as chk:
        assert len(list(spool.iterdir())) == 1
        assert sum(1 for _ in chk.chunks(50)) == 5
    assert list(spool.iterdir()) == []
    table = _table()
    table[150, 3] = np.nan
    with pytest.raises(RecordingError):
        _quiet(open_chunked, _csv(tmp_path / "e.csv", table), spool_dir=spool)
    assert list(spool.iterdir()) == []


def test_write_npy_round_trip(tmp_path: Path) -> None:
    path = _csv(tmp_path / "s.csv", _table())
    chk = _quiet(open_chunked, path)
    out = tmp_path / "out.npy"
    ck.write_npy(chk, out, rows=17)
    rec = _quiet(recording.load, path)
    np.testing.assert_array_equal(np.load(out), rec.data)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    back = ck.from_npy(out, **chk.to_dict())  # the service's store: .npy + its metadata
    assert back.to_dict() == rec.to_dict()
    np.testing.assert_array_equal(np.concatenate(list(back.chunks(50))), rec.data)
    with pytest.raises(RecordingError, match="metadata say"):
        ck.from_npy(out, **{**chk.to_dict(), "n_samples": 5})


@pytest.mark.parametrize("cap", [10**9, 5])
def test_exact_order_statistic(monkeypatch: pytest.MonkeyPatch, cap: int) -> None:
    """The streamed median equals np.median (collect path, and bisection when the bracket
    holds more than the cap), for values with ties and a skewed sample."""
    monkeypatch.setattr(ck, "_MEDIAN_CAP", cap)
    rng = np.random.default_rng(5)
    for vals in (rng.standard_normal(1001), np.round(rng.standard_normal(2000), 1),
                 np.r_[np.full(500, 0.01), np.full(499, 0.02), [5.0]]):
        blocks = [vals[a:a + 37] for a in range(0, vals.size, 37)]

        def chunks(b: list[np.ndarray] = blocks) -> Iterator[np.ndarray]:
            return iter(b)

        got = ck._median(chunks, vals.size, vals[::50])
        assert got == float(np.median(vals))
