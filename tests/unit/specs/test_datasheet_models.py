"""Every bundled datasheet → noise model → filter realisation reproduces its printed figures.

Issue 3 §5: the theoretical ADEV of the model reproduces the datasheet figures it came from:
N on the −½ line at τ = 1 s, the flat floor ≈ 0.664·B (the printed in-run stability) within
5 % at the floor's τ, K on the +½ line at τ = 3 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from imunoise.nav import error_model as process_noise
from imunoise.noise.models import FLICKER_FLOOR, gauss_markov_avar
from imunoise.specs import datasheet

NAMES = datasheet.names()


@pytest.mark.parametrize("name", NAMES)
def test_filter_realisation_reproduces_datasheet(name: str) -> None:
    ds = datasheet.load(name)
    model = datasheet.to_noise_model(ds)
    for sensor in ("gyro", "accel"):
        for axis in getattr(model, sensor):
            ft = axis.filter_terms()
            # white: the -1/2 line of the realised white term at tau = 1 s is N itself
            assert math.sqrt(ft.white**2 / 1.0) == pytest.approx(axis.white, rel=1e-12)
            # random walk: the +1/2 line sqrt(K^2 tau/3) at tau = 3 s is K
            assert math.sqrt(ft.random_walk**2 * 3.0 / 3.0) == pytest.approx(axis.random_walk,
                                                                           rel=1e-12)
            if axis.bias_instability > 0 and not axis.gauss_markov:
                # the GM realisation peaks on the IEEE flat level 0.664 B at the floor's tau
                tau_floor = axis.bias_instability_tau or 100.0
                taus = tau_floor * np.logspace(-0.3, 0.3, 61)
                avar = sum(gauss_markov_avar(g.sigma, g.tau_c, taus) for g in ft.gauss_markov)
                peak = math.sqrt(float(np.max(avar)))
                assert peak == pytest.approx(FLICKER_FLOOR * axis.bias_instability, rel=0.05)


def test_printed_in_run_stability_is_the_floor() -> None:
    """ADIS16470 prints 8 °/h in-run stability: the model's floor 0.664·B is 8 °/h."""
    model = datasheet.to_noise_model(datasheet.load("adis16470"))
    g = model.gyro[0]
    assert FLICKER_FLOOR * g.bias_instability == pytest.approx(8 * math.pi / 180 / 3600,
                                                               rel=1e-9)
    esm = process_noise.build(model, "ins15", 0.01)
    assert esm.sensors.gyro[0].white == pytest.approx(0.34 * math.pi / 180 / 60, rel=1e-12)
