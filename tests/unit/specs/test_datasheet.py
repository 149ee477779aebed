"""The datasheet library: bundled files, schema validation, consistency checks, noise models."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Callable
from importlib import resources
from pathlib import Path

import pytest

from imunoise.constants import DEG, MICRO_G, MILLI_G
from imunoise.errors import InputError
from imunoise.noise.models import FLICKER_FLOOR, NoiseModel
from imunoise.specs import datasheet, datasheet_text, units
from imunoise.specs.datasheet import QUANTITY_KINDS, DatasheetError

DEG_PER_SQRT_H = DEG / 60.0  # 1 °/√h in rad/√s (eqs. 133-134)


def _one(name: str, sensor: str, quantity: str) -> datasheet.PrintedValue:
    ds = datasheet.load(name)
    values = (ds.gyro if sensor == "gyro" else ds.accel).get(quantity)
    assert len(values) >= 1, (name, sensor, quantity)
    return values[0]


# ------------------------------------------------------------------------ bundled library

def test_every_bundled_file_loads_and_at_least_20_models() -> None:
    files = [e for e in resources.files("imunoise.datasheets").iterdir()
             if e.name.endswith(".toml")]
    assert len(files) >= 20
    for entry in files:
        sheets = datasheet._parse_document(entry.read_text(encoding="utf-8"), entry.name)
        assert sheets
    models = {d.family for d in datasheet.all_datasheets()}
    assert len(models) >= 20
    assert len(datasheet.names()) == len(datasheet.all_datasheets()) >= 20
    assert {"adis16465-1", "adis16465-2", "adis16465-3", "stim300-10g", "hg4930-c"} <= set(
        datasheet.names())


def test_library_is_read_through_importlib_resources(tmp_path: Path) -> None:
    names_from_files = set()
    for entry in resources.files("imunoise.datasheets").iterdir():
        if entry.name.endswith(".toml"):
            names_from_files |= {d.name for d in datasheet._parse_document(
                entry.read_text(encoding="utf-8"), entry.name)}
    assert names_from_files == set(datasheet.names())
    assert all(d.file.startswith("datasheets/") for d in datasheet.all_datasheets())
    code = "from imunoise.specs import datasheet; print(len(datasheet.names()))"
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, check=True)  # not relying on the working directory
    assert int(out.stdout) == len(datasheet.names())


def test_grades_statuses_metadata_and_completeness() -> None:
    grades = set()
    for ds in datasheet.all_datasheets():
        assert ds.grade in datasheet.GRADES and ds.status in datasheet.STATUSES
        grades.add(ds.grade)
        for key in ("manufacturer", "model", "document", "revision", "source"):
            assert getattr(ds, key).strip(), (ds.name, key)
        assert ds.name == ds.model.lower()
        for sheet in (ds.gyro, ds.accel):
            given = {v.quantity for v in sheet.values}
            listed = [*sheet.missing, *sheet.unread]
            assert len(listed) == len(set(listed)) and not given & set(listed)
            assert given | set(listed) == set(QUANTITY_KINDS[sheet.sensor])
            for v in sheet.values:
                assert v.column in datasheet.COLUMNS and v.status in datasheet.STATUSES
                assert v.label.strip() and v.printed.strip()
    assert grades == set(datasheet.GRADES)


def test_every_printed_value_parses_to_its_kind() -> None:
    count = 0
    for ds in datasheet.all_datasheets():
        for sheet in (ds.gyro, ds.accel):
            for v in sheet.values:
                assert v.kind == QUANTITY_KINDS[sheet.sensor][v.quantity]
                q = units.parse(v.parse_as or v.printed, v.kind)
                assert q.value_si == v.value_si
                assert v.si_unit == units.KINDS[v.kind].si_unit
                assert math.isfinite(v.value_si) and v.value_si > 0.0, (ds.name, v)
                count += 1
    assert count > 200


# ----------------------------------------------------------------- spot values (reference)

def test_adis16470_values_against_reference() -> None:
    arw = _one("adis16470", "gyro", "arw")
    assert (arw.printed, arw.label, arw.column) == ("0.34 °/√hr", "Angular Random Walk", "typ")
    assert arw.value_si == pytest.approx(0.34 * (math.pi / 180) / 60, rel=1e-12)
    nd = _one("adis16470", "gyro", "noise_density")
    assert nd.printed == "0.008 °/sec/√Hz rms" and "rms" in nd.qualifiers
    assert nd.value_si == pytest.approx(0.008 * DEG, rel=1e-12)
    assert _one("adis16470", "gyro", "bias_instability").value_si == pytest.approx(
        8 * DEG / 3600, rel=1e-12)
    assert _one("adis16470", "accel", "vrw").value_si == pytest.approx(0.037 / 60, rel=1e-12)
    assert _one("adis16470", "accel", "bias_instability").value_si == pytest.approx(
        13 * MICRO_G, rel=1e-12)
    assert _one("adis16470", "accel", "noise_density").value_si == pytest.approx(
        100 * MICRO_G, rel=1e-12)
    ds = datasheet.load("ADIS16470")
    assert "rrw" in ds.gyro.missing and "turn_on_bias" in ds.accel.missing


def test_stim300_values_against_reference() -> None:
    ds = datasheet.load("stim300-10g")
    assert ds.gyro.get("arw")[0].value_si == pytest.approx(0.15 * DEG_PER_SQRT_H, rel=1e-12)
    bi = ds.gyro.get("bias_instability")
    assert [v.printed for v in bi] == ["0.3 °/h", "0.5 °/h"]
    assert {v.column for v in bi} == {"nom"}
    assert bi[0].value_si == pytest.approx(0.3 * DEG / 3600, rel=1e-12)
    assert ds.gyro.get("turn_on_bias")[0].value_si == pytest.approx(4 * DEG / 3600, rel=1e-12)
    assert ds.accel.get("vrw")[0].value_si == pytest.approx(0.024 / 60, rel=1e-12)
    for name, minimum, vrw in (("stim300-5g", 0.005, 0.024), ("stim300-30g", 0.01, 0.04),
                               ("stim300-80g", 0.03, 0.15)):
        sheet = datasheet.load(name).accel
        assert sheet.get("bias_instability")[0].value_si == pytest.approx(minimum * MILLI_G)
        assert sheet.get("vrw")[0].value_si == pytest.approx(vrw / 60, rel=1e-12)


@pytest.mark.parametrize(("cls", "arw", "bias", "abias", "vrw", "rep"), [
    ("c", 0.04, 0.25, 0.025, 0.03, 7), ("b", 0.05, 0.35, 0.05, 0.04, 10),
    ("a", 0.06, 0.45, 0.075, 0.06, 20)])
def test_hg4930_variants(cls: str, arw: float, bias: float, abias: float, vrw: float,
                         rep: float) -> None:
    ds = datasheet.load(f"hg4930-{cls}")
    assert ds.family == "HG4930" and ds.model == f"HG4930-{cls.upper()}"
    assert ds.gyro.get("arw")[0].value_si == pytest.approx(arw * DEG_PER_SQRT_H, rel=1e-12)
    first = ds.gyro.get("bias_instability")[0]
    assert first.printed == f"{bias:g}" and first.parse_as == f"{bias:g} °/hr"
    assert first.value_si == pytest.approx(bias * DEG / 3600, rel=1e-12)
    assert ds.gyro.get("turn_on_bias")[0].value_si == pytest.approx(rep * DEG / 3600, rel=1e-12)
    assert ds.accel.get("bias_instability")[0].value_si == pytest.approx(abias * MILLI_G, rel=1e-12)
    assert ds.accel.get("vrw")[0].value_si == pytest.approx(vrw / 60, rel=1e-12)
    assert ds.gyro.get("range")[0].printed == "±400 °/sec"  # inherited from the family


# ----------------------------------------------------------------------- consistency checks

def test_adis16470_noise_density_vs_arw_warning() -> None:
    warnings = datasheet.load("adis16470").warnings
    assert ("ADIS16470 gyro: rate noise density 0.008 °/s/√Hz × 60 = 0.48 °/√h vs printed ARW "
            "0.34 °/√h (41 % higher)") in warnings
    assert any("ADIS16470 accel" in w and "0.0588 m/s/√h" in w and "0.037 m/s/√h" in w
               and "59 % higher" in w for w in warnings)


def test_other_reported_inconsistencies() -> None:
    def has(name: str, *parts: str) -> bool:
        return any(all(p in w for p in parts) for w in datasheet.load(name).warnings)

    assert has("adis16465-3", "0.42 °/√h", "0.3 °/√h", "40 % higher")
    assert has("adis16448", "0.81 °/√h", "0.66 °/√h", "23 % higher")
    assert has("sch16t-k01", "0.036 °/√h", "0.015 °/√h", "140 % higher")
    assert has("icm-42688-p", "two figures for noise density", "'65 µg/√Hz'", "'70 µg/√Hz'")
    assert has("stim300-10g", "two figures for bias instability", "'0.3 °/h'", "'0.5 °/h'",
               "67 % higher")
    assert has("hg4930-c", "'>0.5 °/hour'", "100 % higher")
    assert has("mti-630", "bias instability '8'", "implausible")
    assert has("mpu-9250", "output noise 8 mg", "[max]", "k = 7.57")
    # figures that agree produce no warning
    assert datasheet.load("bmi088").warnings == ()
    assert datasheet.load("icm-20948").warnings == ()
    assert not any("output noise" in w for w in datasheet.load("icm-42688-p").warnings)


# ------------------------------------------------------------------------------ noise model

def test_noise_model_from_arw_and_bias_instability() -> None:
    ds = datasheet.load("adis16470")
    model = datasheet.to_noise_model(ds)
    assert isinstance(model, NoiseModel) and model.is_isotropic
    g, a = model.gyro[0], model.accel[0]
    assert g.white == pytest.approx(0.34 * DEG_PER_SQRT_H, rel=1e-12)
    assert g.bias_instability == pytest.approx(8 * DEG / 3600 / FLICKER_FLOOR, rel=1e-12)
    assert g.random_walk == 0.0 and g.turn_on_bias is None and g.scale_factor is None
    assert a.white == pytest.approx(0.037 / 60, rel=1e-12)
    assert "N arw '0.34 °/√hr' [typ]" in model.source and "adis16470" in model.source


def test_noise_model_from_noise_density_sigma_levels_and_axes() -> None:
    mpu = datasheet.to_noise_model(datasheet.load("mpu-6050"))
    assert mpu.gyro[0].white == pytest.approx(0.005 * DEG, rel=1e-12)
    assert "N noise_density" in mpu.source
    assert mpu.gyro[0].turn_on_bias == pytest.approx(20 * DEG, rel=1e-12)
    assert mpu.accel[0].turn_on_bias == pytest.approx(50 * MILLI_G, rel=1e-12)
    assert mpu.accel[2].turn_on_bias == pytest.approx(80 * MILLI_G, rel=1e-12)
    sch = datasheet.to_noise_model(datasheet.load("sch16t-k01"))
    assert sch.gyro[0].bias_instability == pytest.approx(0.5 * DEG / 3600)  # psd-coefficient
    assert sch.gyro[0].turn_on_bias == pytest.approx(0.6 * DEG / 3, rel=1e-12)  # ±3σ bound
    assert sch.gyro[2].scale_factor == pytest.approx(0.002 / 3, rel=1e-12)
    icm = datasheet.to_noise_model(datasheet.load("icm-42688-p"))
    assert icm.accel[0].white == pytest.approx(65 * MICRO_G)  # Table 2 (typ), not first page
    assert icm.accel[2].white == pytest.approx(70 * MICRO_G, rel=1e-12)
    assert not icm.is_isotropic


def test_column_preference() -> None:
    ds = datasheet.load("hg4930-c")
    default = datasheet.to_noise_model(ds)
    assert default.gyro[0].bias_instability == pytest.approx(0.25 * DEG / 3600 / FLICKER_FLOOR)
    bound = datasheet.to_noise_model(ds, column_preference=("unspecified",))
    assert bound.gyro[0].bias_instability == pytest.approx(0.5 * DEG / 3600 / FLICKER_FLOOR)
    with pytest.raises(InputError, match="column_preference"):
        datasheet.to_noise_model(ds, column_preference=("typical",))


# ------------------------------------------------------------------------- load and names

def test_load_names_families_and_suggestions() -> None:
    assert datasheet.load("adis16495").name == "adis16495-1"  # single-variant family
    with pytest.raises(DatasheetError, match="adis16465-1, adis16465-2, adis16465-3"):
        datasheet.load("adis16465")
    with pytest.raises(DatasheetError, match="did you mean"):
        datasheet.load("adis1647")


def _minimal(**over: str) -> str:
    meta = {"manufacturer": "Acme", "model": "X-1", "grade": "industrial", "document": "X-1 DS",
            "revision": "Rev. 0", "status": "primary", "source": "test"} | over
    head = "[datasheet]\n" + "".join(f'{k} = "{v}"\n' for k, v in meta.items())
    gyro = [q for q in QUANTITY_KINDS["gyro"] if q != "arw"]
    accel = list(QUANTITY_KINDS["accel"])
    return (head + f"\n[gyro]\nmissing = {json.dumps(gyro)}\n"
            f"\n[accel]\nunread = {json.dumps(accel)}\n"
            '\n[gyro.arw]\nvalue = "0.2 °/√h"\nlabel = "ARW"\ncolumn = "typ"\n')


def test_load_user_path(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text(_minimal(), encoding="utf-8")
    for arg in (path, str(path)):
        ds = datasheet.load(arg)
        assert ds.name == "x-1" and ds.file == str(path)
        assert ds.gyro.get("arw")[0].value_si == pytest.approx(0.2 * DEG_PER_SQRT_H, rel=1e-12)
    text = _minimal() + '\n[[variant]]\nname = "X-1a"\n[[variant]]\nname = "X-1b"\n' \
        '[variant.gyro.arw]\nvalue = "0.3 °/√h"\nlabel = "ARW"\ncolumn = "typ"\n'
    path.write_text(text, encoding="utf-8")
    with pytest.raises(DatasheetError, match="x-1a, x-1b"):
        datasheet.load(path)
    b = datasheet.load(path, variant="X-1b")
    assert b.gyro.get("arw")[0].value_si == pytest.approx(0.3 * DEG_PER_SQRT_H, rel=1e-12)
    assert datasheet.load(path, variant="x-1a").gyro.get("arw")[0].printed == "0.2 °/√h"
    # a variant can also withdraw a family figure: it becomes missing (or unread) for it alone
    path.write_text(_minimal() + '\n[[variant]]\nname = "X-1c"\n[variant.gyro]\n'
                    'unread = ["arw"]\n', encoding="utf-8")
    c = datasheet.load(path)
    assert c.gyro.get("arw") == () and "arw" in c.gyro.unread and "arw" not in c.gyro.missing
    assert datasheet.to_noise_model(c).gyro[0].white == 0.0


@pytest.mark.parametrize(("edit", "field", "message"), [
    (lambda t: t.replace('column = "typ"', 'column = "typ"\ncolour = "red"'),
     "[gyro].arw", "unknown key(s) 'colour'"),
    (lambda t: t.replace('"0.2 °/√h"', '"0.2 furlongs"'), "[gyro].arw", "unknown unit"),
    (lambda t: t.replace('"0.2 °/√h"', '"8 °/hr"'), "[gyro].arw", "is an angular rate"),
    (lambda t: t.replace('"0.2 °/√h"', "0.2"), "[gyro].arw.value", "as printed"),
    (lambda t: t.replace('revision = "Rev. 0"\n', ""), "[datasheet]", "'revision'"),
    (lambda t: t.replace('"industrial"', '"military"'), "[datasheet].grade", "not one of"),
    (lambda t: t.replace('missing = ["rrw", ', 'missing = ['), "[gyro]",
     "'rrw' neither given nor listed"),
    (lambda t: t.replace('missing = ["rrw", ', 'missing = ["arw", "rrw", '), "[gyro]",
     "'arw' given and listed"),
    (lambda t: t.replace('unread = ["vrw"', 'unread = ["arw"'), "[accel].unread",
     "not one of the accel quantities"),
    (lambda t: t.replace('column = "typ"', 'column = "typ"\nbandwidth = "10 Hz"'),
     "[gyro].arw", "output_noise only"),
])
def test_schema_errors_name_file_and_field(tmp_path: Path, edit: Callable[[str], str],
                                           field: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(edit(_minimal()), encoding="utf-8")
    with pytest.raises(DatasheetError) as info:
        datasheet.load(path)
    text = str(info.value)
    assert text.startswith(f"{path}: {field}"), text
    assert message in text, text
    assert isinstance(info.value, InputError) and isinstance(info.value, ValueError)


def test_toml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text(_minimal() + '\n[gyro.arw\nvalue = "x"\n', encoding="utf-8")
    with pytest.raises(DatasheetError, match=r"broken\.toml: TOML syntax error: .*line 2[0-9]"):
        datasheet.load(path)
    with pytest.raises(DatasheetError, match="cannot read"):
        datasheet.load(tmp_path / "absent.toml")


# ----------------------------------------------------------------------------- formatting

def test_format_list_show_and_json() -> None:
    sheets = datasheet.all_datasheets()
    listing = datasheet_text.format_list(sheets)
    assert listing.splitlines()[0].split() == ["NAME", "MANUFACTURER", "MODEL", "GRADE",
                                               "STATUS", "WARNINGS"]
    assert len(listing.splitlines()) == len(sheets) + 1
    ds = datasheet.load("adis16470")
    page = datasheet_text.format_show(ds)
    for part in ("0.34 °/√hr", "9.8902e-05", "Angular Random Walk", "missing: rrw",
                 "41 %", "noise model"):
        assert part in page
    summary = ds.summary_dict()
    assert {"name", "manufacturer", "model", "grade", "status"} <= set(summary)
    rows = datasheet_text.summary_rows(ds)
    assert {"printed", "value_si", "si_unit", "kind"} <= set(rows[0])
    for d in sheets:
        json.dumps(d.to_dict())
        json.dumps(d.summary_dict())
        datasheet_text.format_show(d)
