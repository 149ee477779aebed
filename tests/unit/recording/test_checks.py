"""Recording loader checks: time, gaps, bad content, limits (split from test_recording)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from imunoise.constants import (
    DEG,
)
from imunoise.errors import InsufficientDataError, RecordingError
from imunoise.recording import RecordingWarning, load
from tests.unit.recording.test_loader import HEADER, _table, _text, _write


def test_non_monotonic_timestamps(tmp_path: Path) -> None:
    table = _table(40)
    table[20, 0] = table[19, 0]
    table[30, 0] = table[28, 0]
    path = _write(tmp_path, "m.csv", "# comment\n" + _text(table))
    with pytest.raises(RecordingError, match=r"m.csv line 23: timestamp.*not after.*line 22.*"
                                             r"2 interval\(s\).*1 duplicate, 1 backwards"):
        load(path)


# ---------------------------------------------------------------------------------- gaps


def _gappy(tmp_path: Path) -> tuple[Path, np.ndarray]:
    table = _table(100)
    keep = np.ones(100, bool)
    keep[[40, 41, 42]] = False
    keep[70] = False
    table = table[keep]
    return _write(tmp_path, "g.csv", _text(table)), table


def test_gaps_refused(tmp_path: Path) -> None:
    path, _ = _gappy(tmp_path)
    with pytest.raises(RecordingError) as info:
        load(path)
    msg = str(info.value)
    assert "2 gap(s)" in msg and "largest 0.04 s before line 42" in msg
    assert "t=0.43 s" in msg and "gaps='split'" in msg and "--gaps fill" in msg


def test_gaps_split(tmp_path: Path) -> None:
    path, table = _gappy(tmp_path)
    with pytest.warns(RecordingWarning, match="split into 3 segments"):
        rec = load(path, gaps="split")
    assert rec.n_samples == 96 and rec.segments == ((0, 40), (40, 67), (67, 96))
    np.testing.assert_array_equal(rec.data[:, 0], table[:, 1] * DEG)
    assert rec.to_dict()["segments"] == [[0, 40], [40, 67], [67, 96]]


def test_gaps_fill(tmp_path: Path) -> None:
    path, table = _gappy(tmp_path)
    with pytest.warns(RecordingWarning, match=r"inserted 4 linearly interpolated"):
        rec = load(path, gaps="fill")
    assert rec.n_samples == 100 and rec.segments == ((0, 100),)
    assert rec.time is not None
    np.testing.assert_allclose(rec.time, np.arange(100) / 100.0, atol=1e-12)
    g = table[:, 1] * DEG
    np.testing.assert_allclose(rec.data[40:43, 0], g[39] + (g[40] - g[39]) * np.arange(1, 4) / 4)
    np.testing.assert_array_equal(rec.data[:40, 0], g[:40])


def test_gap_fill_refuses_huge_jump(tmp_path: Path) -> None:
    table = _table(50)
    table[25:, 0] += 1000.0
    with pytest.raises(RecordingError, match="filling would insert"):
        load(_write(tmp_path, "j.csv", _text(table)), gaps="fill")


# ---------------------------------------------------------------------------------- checks


def test_bad_number_names_line_and_column(tmp_path: Path) -> None:
    lines = _text(_table()).splitlines()
    fields = lines[30].split(",")
    fields[5] = "abc"
    lines[30] = ",".join(fields)
    path = _write(tmp_path, "rec.csv", "\n".join(lines))
    with pytest.raises(RecordingError,
                       match=r"rec.csv line 31, column 'ay': expected a number, got 'abc'"):
        load(path)


def test_wrong_column_count(tmp_path: Path) -> None:
    lines = _text(_table()).splitlines()
    lines[12] = lines[12].rsplit(",", 1)[0]
    path = _write(tmp_path, "rec.csv", "\n".join(lines))
    with pytest.raises(RecordingError, match=r"rec.csv line 13: expected 7 columns \(as in the "
                                             r"header on line 1\), got 6"):
        load(path)


def test_decimal_comma_hint(tmp_path: Path) -> None:
    text = "t;gx [rad/s]\n" + "".join(f"{i / 10};0,5\n" for i in range(20))
    with pytest.raises(RecordingError, match="decimal commas are not supported"):
        load(_write(tmp_path, "eu.csv", text))


def test_nan_and_inf(tmp_path: Path) -> None:
    table = _table()
    table[7, 2] = np.nan
    table[9, 2] = np.inf
    path = _write(tmp_path, "nan.csv", "# c\n" + _text(table))
    with pytest.raises(RecordingError, match=r"channel 'gyro_y' has 2 non-finite value\(s\) "
                                             r"\(NaN/inf\), the first at line 10"):
        load(path)
    np.save(tmp_path / "nan.npy", table)
    with pytest.raises(RecordingError, match=r"channel 'c2' has 2 .* first at row 7"):
        load(tmp_path / "nan.npy", time_column=0, gyro_unit="rad/s", accel_unit="g")


def test_constant_and_saturated(tmp_path: Path) -> None:
    table = _table(200)
    table[:, 2] = 0.25
    table[50:62, 4] = table[:, 4].max() + 1.0
    path = _write(tmp_path, "s.csv", _text(table))
    with pytest.warns(RecordingWarning) as record:
        rec = load(path)
    text = " | ".join(rec.warnings)
    assert f"channel 'gyro_y' is constant ({0.25 * DEG:g})" in text
    assert "channel 'ax' looks saturated: 12 consecutive samples at its maximum" in text
    assert len(record) == 2 == len(rec.warnings)


def test_too_few_samples(tmp_path: Path) -> None:
    path = _write(tmp_path, "short.csv", _text(_table(10)))
    with pytest.raises(InsufficientDataError, match=r"10 sample.*min_samples=16"):
        load(path)
    assert load(path, min_samples=10).n_samples == 10
    one = _write(tmp_path, "one.csv", _text(_table(1)))
    with pytest.raises(InsufficientDataError, match="1 sample"):
        load(one)
    with pytest.raises(RecordingError, match="one sample cannot give a rate"):
        load(one, min_samples=1)


@pytest.mark.parametrize("content,match", [
    (b"", "is empty"),
    (b"\n\n  \n", "is empty"),
    (b"# only a comment\n", "no data lines"),
    (HEADER.encode() + b"\n", "has a header but no data rows"),
    (b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4, "is a PNG image, not a text recording"),
    (bytes(range(256)) * 8, "not a text file: binary byte 0x00 at offset 0"),
    (b"PK\x03\x04garbage", "not a readable .npy/.npz file"),
])
def test_bad_files(tmp_path: Path, content: bytes, match: str) -> None:
    with pytest.raises(RecordingError, match=match):
        load(_write(tmp_path, "x.csv", content), rate=1.0)


def test_missing_file_and_bad_npy(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="no such file"):
        load(tmp_path / "nope.csv")
    with pytest.raises(RecordingError, match="not a NumPy"):
        load(_write(tmp_path, "fake.npy", "1,2\n3,4\n"), rate=1.0)


def test_unknown_column(tmp_path: Path) -> None:
    path = _write(tmp_path, "r.csv", _text(_table()))
    with pytest.raises(RecordingError, match=r"unknown column 'gyro_q'; available columns: 't', "
                                             r"'gyro_x'"):
        load(path, columns=["gyro_q"])
    with pytest.raises(RecordingError, match="column index 9 out of range: 7 columns"):
        load(path, columns=[9])
    with pytest.raises(RecordingError, match="is the time column"):
        load(path, columns=["t", "gyro_x"])
    with pytest.raises(RecordingError, match="unknown channel in kinds 'zz'"):
        load(path, kinds={"zz": "gyro"})
    assert load(path, columns=["GYRO_X", "gyro_y [deg/s]"]).names == ("gyro_x", "gyro_y")


def test_bad_gaps_and_min_samples(tmp_path: Path) -> None:
    path = _write(tmp_path, "r.csv", _text(_table()))
    with pytest.raises(RecordingError, match="gaps must be"):
        load(path, gaps="ignore")
    with pytest.raises(RecordingError, match="min_samples"):
        load(path, min_samples=0)


# ---------------------------------------------------------------------------------- Recording
