"""Tests of the geoid undulation models (imunoise.geo.geoid): constant N, a user grid file read
and interpolated bilinearly (exact on a plane, wrapping around 360° of longitude), h = H + N,
and errors naming the file, line and point."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from imunoise.errors import InputError
from imunoise.geo.geoid import Geoid, Heights, read_geoid_grid

D = math.pi / 180.0


def _grid_file(path: Path, lat: np.ndarray, lon: np.ndarray, f: object) -> Path:
    rows = [f"{float(a)!r}, {float(b)!r}, {float(f(a, b))!r}"   # type: ignore[operator]
            for b in lon for a in lat]
    path.write_text("# a test grid\nlat [deg], lon [deg], N [m]\n" + "\n".join(rows) + "\n",
                    encoding="utf-8")
    return path


def test_constant_and_datum_conversion() -> None:
    g = Geoid(constant_m=47.3)
    np.testing.assert_array_equal(g.undulation([0.1, 0.2], 0.3), [47.3, 47.3])
    assert g.to_ellipsoidal(0.7, 0.1, 100.0) == pytest.approx(147.3, abs=1e-12)
    assert g.to_msl(0.7, 0.1, 147.3) == pytest.approx(100.0, abs=1e-12)
    assert "47.3" in g.source
    with pytest.raises(InputError, match="constant_m"):
        Geoid(constant_m=math.nan)
    with pytest.raises(InputError, match=r"Heights\.geoid: gnss, output heights are MSL"):
        Heights(gnss="msl", output="msl")
    with pytest.raises(InputError, match=r"Heights\.truth"):
        Heights(truth="geoid")


def test_grid_is_bilinear_and_exact_on_a_plane(tmp_path: Path) -> None:
    lat, lon = np.arange(40.0, 50.5, 2.5), np.arange(0.0, 15.5, 5.0)
    plane = lambda a, b: 40.0 + 0.5 * a - 0.25 * b          # noqa: E731
    g = read_geoid_grid(_grid_file(tmp_path / "g.csv", lat, lon, plane))
    assert g.source == "g.csv" and not g.wraps
    q_lat, q_lon = np.array([41.3, 45.0, 49.99, 40.0]), np.array([0.2, 7.7, 14.9, 15.0])
    np.testing.assert_allclose(g.undulation(q_lat * D, q_lon * D), plane(q_lat, q_lon),
                               rtol=0, atol=1e-9)
    with pytest.raises(InputError, match=r"g\.csv.*lat 51\.0.*outside the grid"):
        g.undulation(51.0 * D, 5.0 * D)


def test_global_grid_wraps_in_longitude(tmp_path: Path) -> None:
    lat, lon = np.arange(-90.0, 90.1, 30.0), np.arange(-180.0, 180.0, 30.0)
    f = lambda a, b: 10.0 * math.cos(math.radians(b)) + a / 10.0   # noqa: E731
    g = read_geoid_grid(_grid_file(tmp_path / "w.txt", lat, lon, f))
    assert g.wraps
    # between the last column (150°) and the first (−180° = 180°): linear in between
    want = 0.5 * (f(0.0, 150.0) + f(0.0, 180.0))
    assert float(g.undulation(0.0, 165.0 * D)) == pytest.approx(want, abs=1e-12)
    assert float(g.undulation(0.0, -195.0 * D)) == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize(("text", "match"), [
    ("lat,lon,N\n0,0,1\n0,1,2\n1,0,3\n", r"bad\.csv: 3 rows do not form a full grid"),
    ("0,0,1\n0,1,2\n1,0,3\n1,1,x\n", r"bad\.csv line 4: expected"),
    ("0,0,1\n0,1,2\n1,0,3\n1,1\n", r"bad\.csv line 4: expected 3 finite numbers"),
    ("0,0,1\n0,1,2\n1,0,3\n1,3,4\n", r"bad\.csv"),
    ("# nothing\n", r"bad\.csv: no grid rows"),
])
def test_bad_grid_files_name_file_and_line(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "bad.csv"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(InputError, match=match):
        read_geoid_grid(p)
