"""The ``[heights]`` table of the nav TOML (imunoise.nav.config.load_run_config): datums of the
GNSS and truth files and of traj.csv, a constant N or a grid file relative to the TOML file;
unknown keys and MSL without a geoid refused, naming file and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from imunoise.nav import config


def test_heights_table(tmp_path: Path) -> None:
    rc = config.loads_run_config('[heights]\ngnss = "msl"\ngeoid_undulation_m = 47.3\n',
                                 "nav.toml")
    assert (rc.heights.gnss, rc.heights.truth, rc.heights.output) == ("msl", "ellipsoidal",
                                                                      "ellipsoidal")
    assert rc.heights.geoid is not None and rc.heights.geoid.constant_m == 47.3
    (tmp_path / "geo").mkdir()
    (tmp_path / "geo" / "n.csv").write_text("0,0,40\n0,10,42\n60,0,44\n60,10,46\n",
                                            encoding="utf-8")
    p = tmp_path / "nav.toml"
    p.write_text('[heights]\ntruth = "msl"\noutput = "msl"\ngeoid_grid = "geo/n.csv"\n',
                 encoding="utf-8")
    g = config.load_run_config(p).heights
    assert g.truth == "msl" and g.output == "msl" and g.geoid is not None
    assert float(g.geoid.undulation(0.0, 0.0)) == 40.0
    assert config.loads_run_config("align_s = 2\n").heights.to_dict()["gnss"] == "ellipsoidal"


@pytest.mark.parametrize(("text", "match"), [
    ('[heights]\ngnss = "msl"\n', r"x\.toml: heights\.geoid_undulation_m: gnss heights are "
                                  "MSL"),
    ('[heights]\ngnss = "orthometric"\n', r"x\.toml: heights\.gnss: expected one of"),
    ("[heights]\ngeoid_undulation_m = 300\n", r"heights\.geoid_undulation_m: must be within"),
    ("[heights]\nundulation_m = 3\n", r"x\.toml: heights\.undulation_m: unknown key"),
    ('[heights]\ngeoid_grid = "missing.csv"\n', r"x\.toml: heights\.geoid_grid: .*missing"),
    ('[heights]\ngeoid_grid = "a"\ngeoid_undulation_m = 1\n', r"heights\.geoid_grid: give"),
])
def test_heights_errors_name_file_and_key(text: str, match: str) -> None:
    with pytest.raises(config.ConfigError, match=match):
        config.loads_run_config(text, "x.toml")
