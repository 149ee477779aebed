"""The nav TOML keys of the robust updates and the verdict reach NavConfig; bad values are
refused with the file and key named."""

from __future__ import annotations

import pytest

from imunoise.nav import config


def test_robust_and_verdict_keys() -> None:
    text = ("reject_streak = 0\nhuber_alpha = 0.0\ngnss_sigma_scale = 2.5\n"
            "consistency_window_s = 30\nconsistency_nis_ratio = 4.0\nsigma_pos_limit_m = 25\n")
    cfg, _ = config.loads_config(text, "nav.toml")
    assert (cfg.reject_streak, cfg.huber_alpha, cfg.gnss_sigma_scale) == (0, 0.0, 2.5)
    assert (cfg.consistency_window_s, cfg.consistency_nis_ratio, cfg.sigma_pos_limit) == (
        30.0, 4.0, 25.0)
    moving, _ = config.loads_config('align_mode = "motion"\nmotion_align_speed_min_mps = 2.0',
                                    "nav.toml")
    assert (moving.align_mode, moving.motion_align_speed_min) == ("motion", 2.0)
    default, _ = config.loads_config("", "nav.toml")
    assert (default.reject_streak, default.huber_alpha, default.gnss_sigma_scale) == (
        10, 0.01, 1.0)


@pytest.mark.parametrize(("text", "match"), [
    ("reject_streak = -1", r"nav\.toml.*reject_streak.*>= 0"),
    ("reject_streak = 2.5", r"nav\.toml.*reject_streak.*integer"),
    ("huber_alpha = 1.0", r"nav\.toml.*huber_alpha.*\[0, 1\)"),
    ("gnss_sigma_scale = 0", r"nav\.toml.*gnss_sigma_scale"),
    ("sigma_pos_limit_m = -3", r"nav\.toml.*sigma_pos_limit_m"),
    ('align_mode = "moving"', r"nav\.toml.*align_mode"),
])
def test_bad_values_name_file_and_key(text: str, match: str) -> None:
    with pytest.raises(config.ConfigError, match=match):
        config.loads_config(text, "nav.toml")
