"""Integer timestamps without a unit (ROS-style ``1700000000123456789``): the loader infers the
unit from their magnitude and spacing, warns naming its choice, refuses ambiguous or implausible
stamps, and an explicit unit always wins."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from imunoise.errors import RecordingError
from imunoise.recording import Recording, RecordingWarning, integer_time_unit, load

T0_S = 1_700_000_000  # 2023-11-14 22:13:20 UTC


def write(path: Path, stamps: list[int], header: str = "t,gx [rad/s]",
          comment: bool = False) -> Path:
    rng = np.random.default_rng(len(stamps))
    values = rng.standard_normal(len(stamps)).tolist()
    lines = [header] + [f"{t},{v!r}" for t, v in zip(stamps, values, strict=True)]
    if comment:  # a comment line: the block goes through the line-by-line parser
        lines.insert(5, "# operator note")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def quiet(path: Path, **kw: object) -> Recording:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RecordingWarning)
        return load(path, min_samples=2, **kw)  # type: ignore[arg-type]


def stamp_warnings(rec: Recording) -> list[str]:
    return [w for w in rec.warnings if "integer stamps" in w]


@pytest.mark.parametrize(("unit", "word", "ticks", "step", "rate", "comment"), [
    ("ns", "nanoseconds", 10**9, 5_000_000, 200.0, False),
    ("ns", "nanoseconds", 10**9, 5_000_000, 200.0, True),
    ("us", "microseconds", 10**6, 1_000, 1000.0, False),
    ("ms", "milliseconds", 10**3, 4, 250.0, False),
    ("s", "seconds", 1, 1, 1.0, False),
])
def test_unix_epoch_stamps_are_detected_with_the_exact_rate(
        tmp_path: Path, unit: str, word: str, ticks: int, step: int, rate: float,
        comment: bool) -> None:
    first = T0_S * ticks + 123_456_789 % ticks
    n = 200
    path = write(tmp_path / "t.csv", [first + i * step for i in range(n)], comment=comment)
    with pytest.warns(RecordingWarning, match=re.escape(
            f"t.csv: time column 't' holds integer stamps; read as {word} (median interval "
            f"{step} {unit} = {rate:g} Hz; Unix time in {word}); pass time_unit= to override")):
        rec = load(path, min_samples=2)
    assert rec.rate_hz == rate  # exact: integer differences / ticks
    assert rec.time is not None
    np.testing.assert_array_equal(rec.time, np.arange(n) * step / ticks)
    assert not [w for w in rec.warnings if "implausible" in w]


def test_stamps_since_boot_take_the_only_plausible_unit(tmp_path: Path) -> None:
    # µs since boot at 400 Hz: s 4e-4 Hz, ms 0.4 Hz, us 400 Hz, ns 400 kHz -> only us
    rec = quiet(write(tmp_path / "boot.csv", [123_456_789 + 2_500 * i for i in range(100)]))
    assert rec.rate_hz == 400.0
    (w,) = stamp_warnings(rec)
    assert "read as microseconds (median interval 2500 us = 400 Hz; the only unit" in w
    # ns since boot at 100 Hz: only ns
    rec = quiet(write(tmp_path / "nsboot.csv", [7 * 10**12 + 10**7 * i for i in range(100)]))
    assert rec.rate_hz == 100.0 and "read as nanoseconds" in stamp_warnings(rec)[0]


@pytest.mark.parametrize(("stamps", "what"), [
    ([20 * i for i in range(50)], r"ambiguous: more than one unit gives a plausible IMU rate "
                                  r"\(median interval 20 -> ms: 50 Hz, us: 50000 Hz\)"),
    (list(range(50)), r"ambiguous.*\(median interval 1 -> s: 1 Hz, ms: 1000 Hz\)"),
    ([10**12 * i for i in range(50)], r"no unit gives a plausible IMU rate \(1 Hz \.\. 100000 "
                                      r"Hz\) \(median interval 1000000000000 -> s: 1e-12 Hz"),
    ([T0_S * 10**9 + 5 * i for i in range(50)],
     r"they look like Unix time in nanoseconds \(first 1700000000000000000\), but the median "
     r"interval 5 ns would be 2e\+08 Hz, outside 1 Hz \.\. 100000 Hz"),
    ([(T0_S + 2 * i) for i in range(50)], r"Unix time in seconds .*interval 2 s would be 0.5 Hz"),
])
def test_ambiguous_or_implausible_stamps_are_refused(tmp_path: Path, stamps: list[int],
                                                     what: str) -> None:
    path = write(tmp_path / "amb.csv", stamps)
    with pytest.raises(RecordingError, match=r"^amb.csv: time column 't' holds integer stamps "
                                             rf"without a unit.*{what}.*pass time_unit= \(s, ms, "
                                             r"us or ns; CLI --time-unit\)"):
        load(path, min_samples=2)
    rec = quiet(path, time_unit="ms")  # the option settles it
    assert not stamp_warnings(rec)
    assert rec.rate_hz == pytest.approx(1e3 / (stamps[1] - stamps[0]))


def test_an_explicit_unit_always_wins(tmp_path: Path) -> None:
    ns = [T0_S * 10**9 + 5_000_000 * i for i in range(100)]
    # header unit: ns stamps declared as us are read as us (0.2 Hz), no inference
    rec = quiet(write(tmp_path / "h.csv", ns, header="t [us],gx [rad/s]"))
    assert rec.rate_hz == pytest.approx(0.2) and not stamp_warnings(rec)
    # time_unit and units= options
    for kw in ({"time_unit": "ns"}, {"units": {"t": "ns"}}):
        rec = quiet(write(tmp_path / "o.csv", ns), **kw)
        assert rec.rate_hz == 200.0 and not stamp_warnings(rec)
    rec = quiet(write(tmp_path / "s.csv", ns), time_unit="s")  # as asked: the old warning
    # (seconds are read as float64: 1.7e18 has a 256 ns resolution, measured error 1.3e-5)
    assert rec.rate_hz == pytest.approx(2e-7, rel=1e-4) and not stamp_warnings(rec)
    assert any("implausible for an IMU" in w for w in rec.warnings)
    # a unit suffix in the name (time_ns) is a header unit too
    rec = quiet(write(tmp_path / "n.csv", ns, header="time_ns,gx [rad/s]"))
    assert rec.rate_hz == 200.0 and not stamp_warnings(rec)


def test_fractional_seconds_are_unchanged(tmp_path: Path) -> None:
    lines = ["t,gx [rad/s]"] + [f"{i / 100:.2f},{float(np.sin(i))!r}" for i in range(100)]
    path = tmp_path / "f.csv"
    path.write_text("\n".join(lines) + "\n")
    rec = quiet(path)
    assert rec.rate_hz == pytest.approx(100.0) and not stamp_warnings(rec)


def test_integer_npy_time_column(tmp_path: Path) -> None:
    arr = np.zeros(100, dtype=[("t", "<i8"), ("gx", "<f8")])
    arr["t"] = T0_S * 10**6 + 2_000 * np.arange(100)
    arr["gx"] = np.cos(np.arange(100))
    np.save(tmp_path / "a.npy", arr)
    rec = quiet(tmp_path / "a.npy", gyro_unit="rad/s")
    assert rec.rate_hz == 500.0
    assert "read as microseconds (median interval 2000 us = 500 Hz" in stamp_warnings(rec)[0]


def test_integer_time_unit_directly() -> None:
    stamps = np.array([T0_S * 10**9 + 10**7 * i for i in range(10)], dtype=np.int64)
    unit, message = integer_time_unit(stamps, "x.csv", "stamp") or ("", "")
    assert unit == "ns" and message.startswith("x.csv: time column 'stamp' holds integer")
    assert integer_time_unit(np.array([0.0, 0.5, 1.0]), "x.csv", "t") is None  # not integers
    assert integer_time_unit(np.array([5, 5, 5]), "x.csv", "t") is None  # no positive step
