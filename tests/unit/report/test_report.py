"""Structure of the HTML report: the embedded figure JSON holds the expected traces."""

from __future__ import annotations

import dataclasses
import functools
import json
import re

import numpy as np

from imunoise import pipeline as analysis
from imunoise import recording, report

SPEC = re.compile(r'<script type="application/json" class="imunoise-figure" '
                  r'data-kind="(\w+)" id="fig\d+-spec">(.*?)</script>', re.S)


def _analysis(source: str = "<array>") -> analysis.Analysis:
    base = _base_analysis()
    return dataclasses.replace(base, recording=dataclasses.replace(base.recording,
                                                                   source=source))


@functools.lru_cache(maxsize=1)
def _base_analysis() -> analysis.Analysis:
    """Analysed once per run (frozen: the tests only read it); :func:`_analysis` renames it."""
    rng = np.random.default_rng(4)
    n, rate = 20000, 100.0
    data = np.column_stack([1e-3 * rng.normal(size=n), 2e-3 * rng.normal(size=n),
                            9.80665 + 0.01 * rng.normal(size=n)])
    rec = recording.from_array(data, rate, names=["gyro_x", "gyro_y", "accel_z"],
                               kinds=["gyro", "gyro", "accel"],
                               units=["rad/s", "rad/s", "m/s^2"])
    return analysis.analyze(rec)


def test_figures_hold_expected_traces() -> None:
    an = _analysis()
    overlay = report.Overlay("test sheet", {"gyro": {"N": 1e-3 / 10.0, "B": None, "K": None}})
    text = report.render(an, overlay=overlay)
    figs = {kind: json.loads(spec) for kind, spec in SPEC.findall(text)}
    assert set(figs) == {"gyro", "accel"}
    gyro = figs["gyro"]
    metas = [t.get("meta") for t in gyro["data"]]
    for name in ("gyro_x", "gyro_y"):
        mine = [t for t in gyro["data"] if t["name"].startswith(name)]
        kinds = {t["meta"] for t in mine}
        assert {"ci", "measured", "model", "five_term", "term"} <= kinds
        measured = next(t for t in mine if t["meta"] == "measured")
        j = an.recording.names.index(name)
        np.testing.assert_allclose(measured["y"], an.allan["oadev"].deviation[:, j])
        np.testing.assert_allclose(measured["x"], an.allan["oadev"].taus)
    assert metas.count("overlay") == 1
    assert "overlay" not in [t.get("meta") for t in figs["accel"]["data"]]
    assert gyro["layout"]["xaxis"]["type"] == "log" and gyro["layout"]["yaxis"]["type"] == "log"
    # self-contained: plotly.js is embedded, nothing is fetched
    assert "Plotly.newPlot" in text and "<script src=" not in text
    # the parameter table has the SI and datasheet-unit columns
    assert "°/√h" in text and "m/s/√h" in text


def test_user_strings_are_escaped() -> None:
    text = report.render(_analysis(source="<script>alert('x')</script>.csv"))
    assert "<script>alert" not in text
    assert "&lt;script&gt;alert" in text
