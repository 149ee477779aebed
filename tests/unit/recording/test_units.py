"""Channel units of the recording loader: one unit table (the datasheet parser's), checked by
dimension, and a unit given by option that contradicts the file's header is an error."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from imunoise.constants import DEG, HOUR, STANDARD_GRAVITY
from imunoise.errors import InputError, RecordingError
from imunoise.recording import RecordingWarning, from_array, load, parse_unit
from imunoise.recording.options import parse_pairs
from imunoise.specs import units as spec_units

G0 = 9.80665  # standard gravity, m/s², by definition (never grams)


def _csv(tmp_path: Path, header: str, n: int = 40, name: str = "u.csv",
         seed: int = 0) -> tuple[Path, np.ndarray]:
    """``header`` over n rows: a time column at 100 Hz, then random values."""
    k = header.count(",")
    rng = np.random.default_rng(seed)
    table = np.column_stack([np.arange(n) / 100.0, rng.standard_normal((n, k))])
    lines = [header] + [",".join(repr(float(v)) for v in row) for row in table]
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path, table


# ------------------------------------------------------------------------------ one table

#: Everything the loader read before it used the datasheet table, with hand factors to SI.
OLD_SPELLINGS = [
    ("rad/s", "gyro", 1.0), ("deg/s", "gyro", DEG), ("°/s", "gyro", DEG), ("dps", "gyro", DEG),
    ("mdps", "gyro", 1e-3 * DEG), ("mdeg/s", "gyro", 1e-3 * DEG), ("deg/h", "gyro", DEG / 3600),
    ("°/h", "gyro", DEG / 3600), ("dph", "gyro", DEG / 3600), ("rad/h", "gyro", 1 / 3600),
    ("degrees/sec", "gyro", DEG), ("°/sec", "gyro", DEG), ("deg/hr", "gyro", DEG / 3600),
    ("degps", "gyro", DEG), ("degph", "gyro", DEG / 3600), ("radps", "gyro", 1.0),
    ("DEG/S", "gyro", DEG), ("MDPS", "gyro", 1e-3 * DEG), ("deg / s", "gyro", DEG),
    ("m/s^2", "accel", 1.0), ("m/s²", "accel", 1.0), ("m/s2", "accel", 1.0),
    ("ms^-2", "accel", 1.0), ("ms-2", "accel", 1.0), ("m*s^-2", "accel", 1.0),
    ("m·s^-2", "accel", 1.0), ("m/s/s", "accel", 1.0), ("mps2", "accel", 1.0),
    ("m/s**2", "accel", 1.0), ("g", "accel", G0), ("mg", "accel", 1e-3 * G0),
    ("µg", "accel", 1e-6 * G0), ("μg", "accel", 1e-6 * G0), ("ug", "accel", 1e-6 * G0),
    ("micro-g", "accel", 1e-6 * G0), ("milli-g", "accel", 1e-3 * G0), ("MG", "accel", 1e-3 * G0),
]
#: What the datasheet table adds.
NEW_SPELLINGS = [
    ("mrad/s", "gyro", 1e-3), ("µrad/s", "gyro", 1e-6), ("urad/s", "gyro", 1e-6),
    ("rpm", "gyro", 2 * math.pi / 60), ("deg/min", "gyro", DEG / 60), ("rad/sec", "gyro", 1.0),
    ("Gal", "accel", 1e-2), ("mGal", "accel", 1e-5), ("µGal", "accel", 1e-8),
    ("mm/s^2", "accel", 1e-3), ("ft/s²", "accel", 0.3048), ("g_n", "accel", G0),
    ("m/sec²", "accel", 1.0),
]


@pytest.mark.parametrize(("unit", "kind", "factor"), OLD_SPELLINGS + NEW_SPELLINGS)
def test_channel_unit_factors(unit: str, kind: str, factor: float) -> None:
    si, got = parse_unit(unit, kind)
    assert si == {"gyro": "rad/s", "accel": "m/s^2"}[kind]
    assert got == pytest.approx(factor, rel=1e-14)


@pytest.mark.parametrize(("unit", "kind", "factor"), [
    *NEW_SPELLINGS, ("deg/s", "gyro", DEG), ("mdps", "gyro", 1e-3 * DEG),
    ("mg", "accel", 1e-3 * G0)])
def test_the_loader_and_the_datasheet_parser_share_one_table(unit: str, kind: str,
                                                             factor: float) -> None:
    """A unit the datasheet parser reads is read by the loader too, to the same factor."""
    spec_kind = {"gyro": "gyro_noise", "accel": "accel_noise"}[kind]
    assert parse_unit(unit, kind)[1] == spec_units.to_si(f"1 {unit}", spec_kind)
    assert spec_units.read_unit(unit).factor == parse_unit(unit, kind)[1]


def test_g_is_standard_gravity_exactly() -> None:
    assert parse_unit("g", "accel")[1] == STANDARD_GRAVITY == 9.80665
    assert parse_unit("G", "accel")[1] == 9.80665
    assert parse_unit("mg", "accel")[1] == 9.80665e-3
    assert parse_unit("µg", "accel")[1] == pytest.approx(9.80665e-6, rel=1e-15)


def test_new_units_load_from_a_header(tmp_path: Path) -> None:
    path, table = _csv(tmp_path, "t [s],wx [mrad/s],wy [µrad/s],wz [rpm],ax [Gal],ay [mGal],"
                                 "az [g]")
    rec = load(path)
    assert rec.kinds == ("gyro",) * 3 + ("accel",) * 3
    assert rec.units == ("rad/s",) * 3 + ("m/s^2",) * 3
    factors = [1e-3, 1e-6, 2 * math.pi / 60, 1e-2, 1e-5, 9.80665]
    np.testing.assert_allclose(rec.data, table[:, 1:] * factors, rtol=1e-15, atol=0)
    # by option and per channel too, and from_array
    bare, table = _csv(tmp_path, "t,gx,gy,ax", name="bare.csv")
    rec = load(bare, gyro_unit="mrad/s", accel_unit="mGal", units={"gy": "µrad/s"})
    np.testing.assert_allclose(rec.data, table[:, 1:] * [1e-3, 1e-6, 1e-5], rtol=1e-15)
    arr = from_array(table[:, 1:], 100.0, names=["gx", "gy", "ax"],
                     units=["mrad/s", "mrad/s", "Gal"])
    np.testing.assert_allclose(arr.data, table[:, 1:] * [1e-3, 1e-3, 1e-2], rtol=1e-15)


def test_old_header_spellings_and_suffixes_still_load(tmp_path: Path) -> None:
    header = ("time_ms,wx_dps,wy_mdps,wz_dph,acc_x_mg,acc_y_ug,acc_z_g")
    path, table = _csv(tmp_path, header)
    table[:, 0] = np.arange(table.shape[0]) * 10.0
    path.write_text("\n".join([header] + [",".join(repr(float(v)) for v in r) for r in table])
                    + "\n")
    rec = load(path)
    assert rec.names == ("wx", "wy", "wz", "acc_x", "acc_y", "acc_z")
    assert rec.rate_hz == pytest.approx(100.0)
    factors = [DEG, 1e-3 * DEG, DEG / HOUR, 1e-3 * G0, 1e-6 * G0, G0]
    np.testing.assert_allclose(rec.data, table[:, 1:] * factors, rtol=1e-15)


@pytest.mark.parametrize(("header", "words"), [
    ("t [s],gx [mg]", ("u.csv", "'gx'", "'mg'", "an acceleration",
                       "not valid for a gyro channel", "would fit an accel channel")),
    ("t [s],ax [mrad/s]", ("'ax'", "'mrad/s'", "an angular rate", "not valid for an accel",
                           "would fit a gyro channel")),
    ("t [s],gx [m/s]", ("'gx'", "'m/s'", "a velocity", "fits no channel kind", "other")),
    ("t [s],gx [ms]", ("'gx'", "'ms'", "a time", "would fit a time column")),
    ("t [s],gx [furlong/s]", ("'gx'", "unknown gyro unit 'furlong/s'", "'furlong'")),
    ("t [s],gx [deg/s rms]", ("'gx'", "qualifier", "rms")),
    ("t [min],gx [deg/s]", ("time column 't'", "'min'", "only s, ms, us")),
])
def test_wrong_dimension_names_column_unit_and_fitting_kinds(tmp_path: Path, header: str,
                                                             words: tuple[str, ...]) -> None:
    path, _ = _csv(tmp_path, header)
    with pytest.raises(RecordingError) as err:
        load(path)
    assert all(w in str(err.value) for w in words), str(err.value)


def test_a_hostile_header_unit_is_refused_cleanly(tmp_path: Path) -> None:
    """A long unit (here 10 000 parentheses) is an error, not a RecursionError."""
    path, _ = _csv(tmp_path, "t [s],gx [" + "(" * 10_000 + "]")
    with pytest.raises(RecordingError, match=r"column 1 \(0-based\), 'gx \[\(.*10005 "
                                             r"characters.*max_field_chars=256"):
        load(path)


def test_other_channels_keep_any_unit(tmp_path: Path) -> None:
    path, table = _csv(tmp_path, "t [s],temp [degC],mag [uT],speed [m/s]")
    rec = load(path)
    assert rec.kinds == ("other",) * 3 and rec.units == ("degC", "uT", "m/s")
    np.testing.assert_array_equal(rec.data, table[:, 1:])


# ------------------------------------------------------------------------------- conflicts


def test_gyro_unit_contradicting_the_header_is_an_error(tmp_path: Path) -> None:
    path, _ = _csv(tmp_path, "t [s],gyro_x [rad/s],ax [m/s^2]", name="imu.csv")
    with pytest.raises(RecordingError) as err:
        load(path, gyro_unit="deg/s")
    msg = str(err.value)
    for word in ("imu.csv", "'gyro_x'", "'rad/s'", "'deg/s'", "gyro_unit", "--gyro-unit",
                 "contradicts", "header"):
        assert word in msg, msg
    assert isinstance(err.value, ValueError)


def test_accel_unit_and_units_contradicting_the_header_are_errors(tmp_path: Path) -> None:
    path, _ = _csv(tmp_path, "t [s],gyro_x [rad/s],ax [g]", name="imu.csv")
    with pytest.raises(RecordingError, match=r"imu.csv: column 'ax': the option "
                                             r"accel_unit='m/s\^2' \(--accel-unit m/s\^2\) "
                                             r"contradicts the unit 'g'"):
        load(path, accel_unit="m/s^2")
    with pytest.raises(RecordingError, match=r"imu.csv: column 'gyro_x': the option "
                                             r"units=\{'gyro_x': 'deg/s'\} \(--units "
                                             r"gyro_x=deg/s\) contradicts the unit 'rad/s'"):
        load(path, units={"gyro_x": "deg/s"})
    with pytest.raises(RecordingError, match=r"column 'ax'.*units=\{'ax': 'mg'\}.*'g'"):
        load(path, units={"ax": "mg"})


@pytest.mark.parametrize(("header", "kw"), [
    ("gx [rad/s]", {"gyro_unit": "rad/s"}),
    ("gx [dps]", {"gyro_unit": "deg/s"}),  # other spelling, same factor
    ("gx [°/s]", {"gyro_unit": "dps"}),
    ("gx [deg/h]", {"units": {"gx": "dph"}}),
    ("gx [mrad/s]", {"units": {"gx": "mrad/sec"}}),
    ("gx [g]", {"kinds": {"gx": "accel"}, "accel_unit": "G"}),
    ("gx [µg]", {"kinds": {"gx": "accel"}, "units": {"gx": "ug"}}),
    ("gx [deg/s]", {"accel_unit": "g"}),  # no accel channel: nothing to contradict
])
def test_agreeing_options_are_fine(tmp_path: Path, header: str, kw: dict[str, object]) -> None:
    path, table = _csv(tmp_path, f"t [s],{header}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RecordingWarning)  # "accel_unit given, no accel channel"
        rec = load(path, **kw)  # type: ignore[arg-type]
    expected = parse_unit(header.split("[")[1].rstrip("]"), rec.kinds[0])[1]
    np.testing.assert_array_equal(rec.data[:, 0], table[:, 1] * expected)


def test_options_apply_where_the_header_has_no_unit(tmp_path: Path) -> None:
    path, table = _csv(tmp_path, "t,gyro_x,gyro_y,ax,ay")
    rec = load(path, gyro_unit="deg/s", accel_unit="mg", units={"ay": "Gal"})
    np.testing.assert_allclose(rec.data, table[:, 1:] * [DEG, DEG, 1e-3 * G0, 1e-2], rtol=1e-15)
    mixed, table = _csv(tmp_path, "t [s],gyro_x [rad/s],gyro_y,ax [g],ay", name="mixed.csv")
    # a kind-wide option agreeing with the header units fills the channels without one
    rec = load(mixed, gyro_unit="rad/s", accel_unit="g")
    np.testing.assert_array_equal(rec.data, table[:, 1:] * [1.0, 1.0, G0, G0])
    # ... but one that contradicts any header unit is an error; units= is the way
    with pytest.raises(RecordingError, match=r"column 'gyro_x'.*gyro_unit='deg/s'.*use units="):
        load(mixed, gyro_unit="deg/s")
    rec = load(mixed, units={"gyro_y": "mdps", "ay": "Gal"})
    np.testing.assert_allclose(rec.data, table[:, 1:] * [1.0, 1e-3 * DEG, G0, 1e-2],
                               rtol=1e-15)


def test_npz_units_count_as_header_units(tmp_path: Path) -> None:
    path = tmp_path / "a.npz"
    data = np.column_stack([np.arange(40) / 100.0, np.ones(40), np.arange(40.0)])
    np.savez(path, data=data, names=np.array(["t", "gx", "ax"]),
             units=np.array(["s", "deg/s", "g"]))
    with pytest.raises(RecordingError, match=r"a.npz: column 'gx'.*gyro_unit='rad/s'.*'deg/s'"):
        load(path, gyro_unit="rad/s")


def test_bad_options_are_value_errors() -> None:
    with pytest.raises(ValueError, match="units"):
        parse_pairs("gx", "units")
    with pytest.raises(InputError):
        parse_unit("deg/s", "magnet")
