"""The recording loader: formats, units, time handling, checks and messages."""

from __future__ import annotations

import gzip
import io
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from imunoise import recording
from imunoise.constants import (
    DEG,
    DEG_PER_HOUR,
    HOUR,
    MICRO_G,
    MILLI_DEG_PER_S,
    MILLI_G,
    STANDARD_GRAVITY,
)
from imunoise.errors import InputError, InsufficientDataError, RecordingError
from imunoise.recording import Recording, RecordingWarning, from_array, load, parse_unit
from imunoise.recording import text as _textio

HEADER = "t [s],gyro_x [deg/s],gyro_y [deg/s],gyro_z [deg/s],ax [g],ay [g],az [g]"


def _table(n: int = 50, rate: float = 100.0, seed: int = 0) -> np.ndarray:
    """(n, 7): time in s, three gyro channels, three accel channels."""
    rng = np.random.default_rng(seed)
    out = np.empty((n, 7))
    out[:, 0] = np.arange(n) / rate
    out[:, 1:] = rng.standard_normal((n, 6))
    return out


def _text(table: np.ndarray, header: str | None = HEADER, sep: str = ",") -> str:
    lines = [header] if header is not None else []
    lines += [sep.join(repr(float(v)) for v in row) for row in table]
    return "\n".join(lines) + "\n"


def _write(tmp_path: Path, name: str, text: str | bytes) -> Path:
    path = tmp_path / name
    if isinstance(text, str):
        path.write_text(text, encoding="utf-8")
    else:
        path.write_bytes(text)
    return path


def _check_si(rec: Recording, table: np.ndarray) -> None:
    assert rec.names == ("gyro_x", "gyro_y", "gyro_z", "ax", "ay", "az")
    assert rec.kinds == ("gyro",) * 3 + ("accel",) * 3
    assert rec.units == ("rad/s",) * 3 + ("m/s^2",) * 3
    np.testing.assert_array_equal(rec.data[:, :3], table[:, 1:4] * DEG)
    np.testing.assert_array_equal(rec.data[:, 3:], table[:, 4:] * STANDARD_GRAVITY)
    assert rec.rate_hz == pytest.approx(100.0, rel=1e-9)
    assert rec.time is not None
    np.testing.assert_allclose(rec.time, table[:, 0] - table[0, 0], atol=1e-12)
    assert rec.segments == ((0, table.shape[0]),)


# ---------------------------------------------------------------------------------- formats


@pytest.mark.parametrize("sep,name", [(",", "rec.csv"), ("\t", "rec.tsv"), (" ", "rec.txt"),
                                      (";", "rec.dat"), ("  ", "rec.log")])
def test_delimited_text_round_trip(tmp_path: Path, sep: str, name: str) -> None:
    table = _table()
    header = HEADER.replace(",", sep)
    rec = load(_write(tmp_path, name, _text(table, header, sep)))
    _check_si(rec, table)
    assert rec.source == name and rec.warnings == ()
    assert rec.data.dtype == np.float64 and rec.data.flags.c_contiguous
    assert not rec.data.flags.writeable


def test_gzip_round_trip(tmp_path: Path) -> None:
    table = _table()
    path = tmp_path / "rec.csv.gz"
    path.write_bytes(gzip.compress(_text(table).encode()))
    _check_si(load(path), table)


def test_no_header_columns_by_index(tmp_path: Path) -> None:
    table = _table()
    path = _write(tmp_path, "raw.csv", _text(table, header=None))
    rec = load(path, time_column=0, columns=[1, 2, 3, 4, 5, 6],
               kinds={f"c{j}": "gyro" if j < 4 else "accel" for j in range(1, 7)},
               gyro_unit="deg/s", accel_unit="g")
    assert rec.names == ("c1", "c2", "c3", "c4", "c5", "c6")
    np.testing.assert_array_equal(rec.data[:, 0], table[:, 1] * DEG)
    np.testing.assert_array_equal(rec.data[:, 5], table[:, 6] * STANDARD_GRAVITY)
    # no header and no rate: the time column must be named
    with pytest.raises(RecordingError, match="no time column found and no rate"):
        load(path, kinds={"c1": "other"})
    # a rate without a time column: every column is a channel, time is None
    rec = load(path, rate=50.0)
    assert rec.n_channels == 7 and rec.time is None and rec.rate_hz == 50.0
    assert rec.kinds == ("other",) * 7 and rec.units == ("1",) * 7


def test_comments_blank_lines_bom_quotes(tmp_path: Path) -> None:
    table = _table(30)
    lines = _text(table).splitlines()
    body = ["# recorded on a table", "", lines[0]] + lines[1:10] + ["# pause", "   ", ""] + [
        ln + "  # trailing" for ln in lines[10:20]] + [f'"{ln}"'.replace(",", '","')
                                                       for ln in lines[20:]]
    path = _write(tmp_path, "c.csv", "\ufeff" + "\n".join(body) + "\n")
    _check_si(load(path), table)


def test_commented_header_like_savetxt(tmp_path: Path) -> None:
    table = _table()
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", header=HEADER, fmt="%.17g")
    assert buf.getvalue().startswith("# t [s]")
    _check_si(load(_write(tmp_path, "s.csv", buf.getvalue())), table)


def test_whitespace_header_with_spaced_units(tmp_path: Path) -> None:
    table = _table()
    header = "time (s)  wx [deg/s]  wy [deg/s]  wz [deg/s]  fx [g]  fy [g]  fz [g]"
    rec = load(_write(tmp_path, "w.txt", _text(table, header, "   ")))
    assert rec.names == ("wx", "wy", "wz", "fx", "fy", "fz")
    assert rec.kinds == ("gyro",) * 3 + ("accel",) * 3


def test_name_suffix_units(tmp_path: Path) -> None:
    table = _table()
    header = "time_s,wx_dps,wy_dps,wz_dps,acc_x_mg,acc_y_mg,acc_z_mg"
    rec = load(_write(tmp_path, "s.csv", _text(table, header)))
    assert rec.names == ("wx", "wy", "wz", "acc_x", "acc_y", "acc_z")
    np.testing.assert_array_equal(rec.data[:, 3], table[:, 4] * MILLI_G)
    np.testing.assert_array_equal(rec.data[:, 0], table[:, 1] * DEG)


def test_npy_round_trip(tmp_path: Path) -> None:
    table = _table()
    path = tmp_path / "rec.npy"
    np.save(path, table)
    rec = load(path, time_column=0, units={"c1": "deg/s", "c2": "deg/s", "c3": "deg/s",
                                           "c4": "g", "c5": "g", "c6": "g"})
    assert rec.kinds == ("gyro",) * 3 + ("accel",) * 3  # kind from the unit
    np.testing.assert_array_equal(rec.data[:, :3], table[:, 1:4] * DEG)
    np.testing.assert_array_equal(rec.data[:, 3:], table[:, 4:] * STANDARD_GRAVITY)


def test_npy_structured(tmp_path: Path) -> None:
    table = _table()
    names = ["t", "gyro_x", "gyro_y", "gyro_z", "ax", "ay", "az"]
    arr = np.zeros(table.shape[0], dtype=[(n, "f8") for n in names])
    for j, n in enumerate(names):
        arr[n] = table[:, j]
    path = tmp_path / "s.npy"
    np.save(path, arr)
    rec = load(path, gyro_unit="deg/s", accel_unit="g")
    _check_si(rec, table)


def test_npz_layouts(tmp_path: Path) -> None:
    table = _table()
    names = np.array(["t", "gyro_x", "gyro_y", "gyro_z", "ax", "ay", "az"])
    units = np.array(["s", "deg/s", "deg/s", "deg/s", "g", "g", "g"])
    a = tmp_path / "a.npz"
    np.savez(a, data=table, names=names, units=units)
    _check_si(load(a), table)
    b = tmp_path / "b.npz"
    columns: dict[str, Any] = {f"{n} [{u}]": table[:, j]
                               for j, (n, u) in enumerate(zip(names, units, strict=True))}
    np.savez(b, **columns)
    _check_si(load(b), table)
    c = tmp_path / "c.npz"
    np.savez(c, table)
    rec = load(c, time_column=0, columns=[1], units={"c1": "rad/h"})
    np.testing.assert_array_equal(rec.data[:, 0], table[:, 1] * (1.0 / HOUR))
    d = tmp_path / "d.npz"
    np.savez(d, x=table, y=table)
    with pytest.raises(RecordingError, match="accepted layouts"):
        load(d)
    e = tmp_path / "e.npz"
    np.savez(e, data=table, names=names[:3])
    with pytest.raises(RecordingError, match="'names' must be a 1-D string array of 7"):
        load(e)


def test_pickle_bearing_files_refused(tmp_path: Path) -> None:
    obj = np.empty(3, dtype=object)
    obj[:] = [{"a": 1}, [2], "x"]
    path = tmp_path / "evil.npy"
    np.save(path, obj, allow_pickle=True)
    with pytest.raises(RecordingError, match="pickled"):
        load(path, rate=1.0)
    path = tmp_path / "evil.npz"
    np.savez(path, data=obj)
    with pytest.raises(RecordingError, match="pickled"):
        load(path, rate=1.0)


def test_text_column_skipped_with_columns(tmp_path: Path) -> None:
    text = "%time,field.header.frame_id,field.angular_velocity.x\n" + "".join(
        f"{i * 10_000_000},imu_link,{0.1 * i}\n" for i in range(20))
    path = _write(tmp_path, "ros.csv", text)
    with pytest.raises(RecordingError, match=r"line 2, column 'field.header.frame_id'.*'imu_link'"):
        load(path, time_unit="ns", gyro_unit="rad/s")
    rec = load(path, columns=["field.angular_velocity.x"], time_unit="ns", gyro_unit="rad/s")
    assert rec.kinds == ("gyro",) and rec.rate_hz == pytest.approx(100.0)
    np.testing.assert_allclose(rec.data[:, 0], 0.1 * np.arange(20))


@pytest.mark.parametrize("columns", [None, ["gyro_x", "az"]])
def test_many_chunks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                     columns: list[str] | None) -> None:
    monkeypatch.setattr(_textio, "CHUNK_BYTES", 200)
    table = _table(300)
    lines = _text(table).splitlines()
    lines[150:150] = ["# a comment in the middle", ""]
    path = _write(tmp_path, "big.csv", "\n".join(lines) + "\n")
    rec = load(path, columns=columns)
    cols = [1, 2, 3, 4, 5, 6] if columns is None else [1, 6]
    factors = np.array([DEG] * 3 + [STANDARD_GRAVITY] * 3)[np.array(cols) - 1]
    np.testing.assert_array_equal(rec.data, table[:, cols] * factors)
    lines[280] = lines[280].replace(",", ",abc,", 1)
    bad = _write(tmp_path, "bad.csv", "\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match=r"bad.csv line 281: expected 7 columns"):
        load(bad, columns=columns)


def test_chunked_line_numbers_and_exact_time(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_textio, "CHUNK_BYTES", 256)
    start = 1_700_000_000_000_000_000
    lines = ["# header comment", "stamp [ns],gx [deg/s]"]
    lines += [f"{start + i * 5_000_000},{i % 7}" for i in range(200)]
    lines[120:120] = ["", "# pause", "   "]  # blank, comment, whitespace-only (slow path)
    rec = load(_write(tmp_path, "c.csv", "\n".join(lines) + "\n"))
    assert rec.rate_hz == 200.0 and rec.n_samples == 200
    assert rec.time is not None
    np.testing.assert_array_equal(rec.time, np.arange(200) * 5_000_000 / 1e9)
    lines[180] = lines[180].split(",")[0] + ",nan"
    with pytest.raises(RecordingError, match=r"'gx' has 1 non-finite value\(s\).*line 181"):
        load(_write(tmp_path, "n.csv", "\n".join(lines) + "\n"))
    lines[180] = lines[181]
    with pytest.raises(RecordingError, match=r"c2.csv line 182: timestamp.*\(line 181"):
        load(_write(tmp_path, "c2.csv", "\n".join(lines) + "\n"))


def test_bad_row_among_first_lines(tmp_path: Path) -> None:
    text = "t,a [rad/s]\n" + "".join(f"{i / 10},{i}\n" if i != 3 else "0.3\n"
                                       for i in range(20))
    with pytest.raises(RecordingError, match=r"line 5: expected 2 columns"):
        load(_write(tmp_path, "b.csv", text))


def test_npy_gz_and_duplicate_names(tmp_path: Path) -> None:
    table = _table()
    buf = io.BytesIO()
    np.save(buf, table)
    path = tmp_path / "rec.npy.gz"
    path.write_bytes(gzip.compress(buf.getvalue()))
    rec = load(path, time_column=0, columns=[1], units={"c1": "deg/s"})
    np.testing.assert_array_equal(rec.data[:, 0], table[:, 1] * DEG)
    header = "t [s],gx [deg/s],gx [deg/s],gz [deg/s],ax [g],ay [g],az [g]"
    rec = load(_write(tmp_path, "d.csv", _text(table, header)))
    assert rec.names[:3] == ("gx", "gx_2", "gz")


def test_warnings_point_at_the_caller(tmp_path: Path) -> None:
    table = _table()
    table[:, 1] = 1.0
    with pytest.warns(RecordingWarning, match="constant") as record:
        load(_write(tmp_path, "w.csv", _text(table)))
    assert record[0].filename == __file__
    with pytest.warns(RecordingWarning, match="constant") as record:
        from_array(np.ones(20), 1.0)
    assert record[0].filename == __file__


# ---------------------------------------------------------------------------------- units


@pytest.mark.parametrize("unit,kind,si,factor", [
    ("rad/s", "gyro", "rad/s", 1.0), ("deg/s", "gyro", "rad/s", DEG), ("°/s", "gyro", "rad/s", DEG),
    ("dps", "gyro", "rad/s", DEG), ("mdps", "gyro", "rad/s", MILLI_DEG_PER_S),
    ("deg/h", "gyro", "rad/s", DEG_PER_HOUR), ("°/h", "gyro", "rad/s", DEG_PER_HOUR),
    ("dph", "gyro", "rad/s", DEG_PER_HOUR), ("rad/h", "gyro", "rad/s", 1.0 / HOUR),
    ("degrees/sec", "gyro", "rad/s", DEG),
    ("m/s^2", "accel", "m/s^2", 1.0), ("m/s²", "accel", "m/s^2", 1.0),
    ("m/s2", "accel", "m/s^2", 1.0), ("g", "accel", "m/s^2", STANDARD_GRAVITY),
    ("mg", "accel", "m/s^2", 9.80665e-3), ("µg", "accel", "m/s^2", MICRO_G),
    ("ug", "accel", "m/s^2", MICRO_G), ("micro-g", "accel", "m/s^2", MICRO_G),
    ("ns", "time", "s", 1e-9), ("degC", "other", "degC", 1.0), ("", "other", "1", 1.0),
])
def test_parse_unit(unit: str, kind: str, si: str, factor: float) -> None:
    assert parse_unit(unit, kind) == (si, factor)


def test_parse_unit_errors() -> None:
    with pytest.raises(InputError, match=r"'deg/s' is an angular rate.*not valid for an accel "
                                         r"channel: it would fit a gyro channel.*m/s\^2"):
        parse_unit("deg/s", "accel")
    with pytest.raises(InputError, match=r"unknown gyro unit 'furlong/s' \(unknown unit "
                                         r"'furlong'.*supported: any angular rate, e.g. rad/s"):
        parse_unit("furlong/s", "gyro")


def test_unit_conversion_exact(tmp_path: Path) -> None:
    table = _table()
    header = "t [ms],gx [mdps],gy [deg/h],gz [°/s],ax [mg],ay [µg],az [m/s²]"
    t = table.copy()
    t[:, 0] = np.arange(table.shape[0]) * 10
    rec = load(_write(tmp_path, "u.csv", _text(t, header)))
    expect = t[:, 1:] * np.array([MILLI_DEG_PER_S, DEG_PER_HOUR, DEG, 9.80665e-3, MICRO_G, 1.0])
    np.testing.assert_array_equal(rec.data, expect)
    assert rec.rate_hz == pytest.approx(100.0)


def test_unit_errors(tmp_path: Path) -> None:
    table = _table()
    no_units = "t,gyro_x,gyro_y,gyro_z,ax,ay,az"
    path = _write(tmp_path, "n.csv", _text(table, no_units))
    with pytest.raises(RecordingError,
                       match=r"channel 'gyro_x' \(kind gyro\) has no unit.*gyro_unit"):
        load(path)
    with pytest.raises(RecordingError,
                       match=r"channel 'ax' \(kind accel\) has no unit.*accel_unit"):
        load(path, gyro_unit="deg/s")
    rec = load(path, gyro_unit="deg/s", accel_unit="m/s^2", units={"gyro_z": "rad/s"})
    np.testing.assert_array_equal(rec.data[:, 2], table[:, 3])
    with pytest.raises(RecordingError, match=r"channel 'ax': unit 'deg/s' is an angular rate"):
        load(path, gyro_unit="deg/s", units={"ax": "deg/s"})
    with pytest.raises(RecordingError, match=r"gyro_unit: unknown gyro unit 'furlong/s'.*suppo"):
        load(path, gyro_unit="furlong/s")
    bad = _write(tmp_path, "b.csv", _text(table, HEADER.replace("ax [g]", "ax [deg/s]")))
    with pytest.raises(RecordingError, match=r"b.csv: channel 'ax' \(unit from the file's "
                                             r"header\): unit 'deg/s' is an angular rate"):
        load(bad)
    with pytest.raises(RecordingError, match=r"kinds\['ax'\] = 'magnet'"):
        load(path, kinds={"ax": "magnet"})


def test_kind_rules() -> None:
    for name in ("gyro_x", "gyr_y", "GyroZ", "gx", "wx", "omega_x", "rate_x",
                 "angular_velocity_x", "field.angular_velocity.z", "imu_gyro", "w_z"):
        assert recording.infer_kind(name) == "gyro", name
    for name in ("accel_x", "acc_x", "AccY", "ax", "fx", "a_x", "linear_acceleration_x",
                 "field.linear_acceleration.y", "acc"):
        assert recording.infer_kind(name) == "accel", name
    for name in ("temp", "max", "raw_x", "flux", "mag_x", "rate", "a", "g", "counter"):
        assert recording.infer_kind(name) == "other", name


# ---------------------------------------------------------------------------------- time


def test_integer_ns_timestamps_exact(tmp_path: Path) -> None:
    start = 1_700_000_000_123_456_789
    n = 40
    lines = ["timestamp [ns],gx [rad/s]"] + [f"{start + i * 10_000_000},{i}" for i in range(n)]
    rec = load(_write(tmp_path, "ns.csv", "\n".join(lines)), min_samples=2)
    assert rec.rate_hz == 100.0
    assert rec.time is not None
    np.testing.assert_array_equal(rec.time, np.arange(n) * 10_000_000 / 1e9)
    # the same through time_unit and a header without unit
    lines[0] = "time,gx [rad/s]"
    rec = load(_write(tmp_path, "ns2.csv", "\n".join(lines)), time_unit="ns", min_samples=2)
    assert rec.rate_hz == 100.0
    np.save(tmp_path / "ns.npy", np.array([[start + i * 10_000_000, i] for i in range(n)]))
    rec = load(tmp_path / "ns.npy", time_column=0, time_unit="ns", min_samples=2)
    assert rec.rate_hz == 100.0


def test_time_unit_conflicts(tmp_path: Path) -> None:
    path = _write(tmp_path, "t.csv", _text(_table()))
    with pytest.raises(RecordingError, match=r"t.csv: column 't': the option time_unit='ms' "
                                             r"\(--time-unit ms\) contradicts the unit 's'"):
        load(path, time_unit="ms")
    assert load(path, time_unit="s").rate_hz == pytest.approx(100.0)  # agrees: fine
    noheader = _write(tmp_path, "t2.csv", _text(_table(), HEADER.replace("t [s]", "t")))
    with pytest.raises(RecordingError, match=r"time column 't': unknown time unit 'fortnight'"):
        load(noheader, units={"t": "fortnight"})
    with pytest.raises(RecordingError, match=r"the option time_unit='s' .*contradicts the unit "
                                             r"'ms' in units=\{'t': 'ms'\}"):
        load(noheader, units={"t": "ms"}, time_unit="s")
    raw = _write(tmp_path, "r.csv", _text(_table(), None))
    with pytest.raises(RecordingError, match="time_unit: time unit 'minutes' is not supported "
                                             "for a time column: only s, ms, us"):
        load(raw, rate=1.0, time_unit="minutes")
    # units= for a time column with a header unit must agree with it (no silent override)
    with pytest.raises(RecordingError, match=r"units=\{'t': 'ms'\}.*contradicts the unit 's'"):
        load(path, units={"t": "ms"}, rate=100_000.0)
    rec = load(noheader, units={"t": "ms"}, rate=100_000.0)
    assert rec.time is not None and rec.time[1] == pytest.approx(1e-5)


def test_rate_from_timestamps_and_disagreement(tmp_path: Path) -> None:
    table = _table(100, rate=250.0)
    path = _write(tmp_path, "r.csv", _text(table))
    assert load(path).rate_hz == pytest.approx(250.0)
    with pytest.warns(RecordingWarning, match=r"rate=200 Hz disagrees with the timestamps"):
        rec = load(path, rate=200.0)
    assert rec.rate_hz == 200.0 and len(rec.warnings) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load(path, rate=251.0).rate_hz == 251.0  # within 1 %


@pytest.mark.parametrize("rate", [0.0, -5.0, math.nan, math.inf])
def test_bad_rate(tmp_path: Path, rate: float) -> None:
    path = _write(tmp_path, "r.csv", _text(_table()))
    with pytest.raises(RecordingError, match="rate must be a finite number > 0"):
        load(path, rate=rate)


def test_recording_object() -> None:
    with pytest.warns(RecordingWarning, match="constant"):
        rec = from_array(np.ones((20, 2)) * [[1.0, 2.0]], 10.0, names=["gx", "temp"],
                         units=["deg/s", "degC"])
    assert rec.kinds == ("gyro", "other") and rec.units == ("rad/s", "degC")
    np.testing.assert_array_equal(rec.data[:, 0], DEG)
    assert rec.n_samples == 20 and rec.n_channels == 2 and rec.time is None
    d = rec.to_dict()
    assert d == {"rate_hz": 10.0, "n_samples": 20, "names": ["gx", "temp"],
                 "kinds": ["gyro", "other"], "units": ["rad/s", "degC"],
                 "warnings": list(rec.warnings), "segments": [[0, 20]], "source": "<array>"}
    with pytest.raises(AttributeError):
        rec.rate_hz = 5.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        rec.data[0, 0] = 1.0
    assert "n_samples=20" in repr(rec)


def test_from_array_validation() -> None:
    data = np.zeros((30, 2))
    data[:, 0] = np.arange(30)
    data[:, 1] = np.sin(np.arange(30))
    source = data.copy()
    rec = from_array(source, 100.0)
    source[0, 0] = 99.0
    assert rec.data[0, 0] == 0.0  # copied
    data[5, 1] = np.nan
    with pytest.raises(InputError, match=r"channel 'c1' has 1 non-finite.*row 5"):
        from_array(data, 100.0)
    with pytest.raises(InsufficientDataError):
        from_array(np.arange(5.0), 100.0)
    with pytest.raises(InputError, match="shape"):
        from_array(np.zeros((4, 4, 4)), 100.0)
    with pytest.raises(InputError, match="rate"):
        from_array(np.arange(50.0), -1.0)
    with pytest.raises(InputError, match="names must be 2 unique"):
        from_array(np.zeros((50, 2)), 1.0, names=["a", "a"])
    with pytest.raises(InputError, match="not valid for a gyro channel"):
        from_array(np.zeros((50, 1)) + np.arange(50)[:, None], 1.0, kinds=["gyro"], units=["g"])
    with pytest.raises(InputError, match="numeric"):
        from_array([["a", "b"]], 1.0)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="segments"):
        Recording(1.0, ("a",), ("other",), ("1",), np.zeros((5, 1)), segments=((0, 3), (2, 5)))
    with pytest.raises(InputError, match="kinds"):
        Recording(1.0, ("a",), ("magnet",), ("1",), np.zeros((5, 1)))
    one = from_array(np.arange(50.0), 1.0, names=["acc_z"])
    assert one.kinds == ("accel",) and one.units == ("m/s^2",)


def test_example_recording() -> None:
    path = recording.example_path()
    assert path.is_file() and path.stat().st_size <= 3_000_000
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec = load(path)
    assert rec.n_channels == 6 and rec.rate_hz == pytest.approx(100.0, rel=1e-9)
    assert rec.kinds == ("gyro",) * 3 + ("accel",) * 3
    assert rec.units == ("rad/s",) * 3 + ("m/s^2",) * 3
    assert rec.warnings == () and rec.segments == ((0, rec.n_samples),)
    assert rec.data[:, 5].mean() == pytest.approx(STANDARD_GRAVITY, abs=0.05)
    assert abs(rec.data[:, :3].mean()) < 0.01  # rad/s, i.e. converted from deg/s


# ---------------------------------------------------------------------------------- property


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=2, max_dims=2, min_side=1, max_side=12),
                  elements=st.floats(allow_nan=False, allow_infinity=False)),
       st.sampled_from([",", "\t", " "]), st.booleans())
def test_csv_round_trip_property(tmp_path: Path, matrix: np.ndarray, sep: str,
                                 header: bool) -> None:
    names = [f"col{j}" for j in range(matrix.shape[1])]
    text = _text(matrix, sep.join(names) if header else None, sep)
    path = tmp_path / "p.csv"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RecordingWarning)
        rec = load(path, rate=1.0, min_samples=1)
    np.testing.assert_array_equal(rec.data, matrix)
    assert rec.names == tuple(names if header else [f"c{j}" for j in range(matrix.shape[1])])
