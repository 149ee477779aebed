"""Model-size limits of ``imunoise q`` and of the library function it calls.

``imunoise.nav.error_model.build`` (used by ``imunoise q`` and ``POST /process-noise``) refuses
a model with more than ``MAX_GM_TERMS_PER_AXIS`` Gauss-Markov terms on an axis or more than
``MAX_STATES`` error states, naming the field, the count and the limit, before any matrix is
built (each matrix grows with the square of the states).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from imunoise.cli.main import main
from imunoise.errors import InputError
from imunoise.nav import error_model
from imunoise.nav.error_model import MAX_GM_TERMS_PER_AXIS, MAX_STATES, build
from imunoise.specs import sources


def spec_toml(n_gyro: int, n_accel: int = 0) -> str:
    """A spec TOML with ``n_gyro`` / ``n_accel`` GM terms on each gyro / accel axis."""
    def gms(unit: str, n: int) -> str:
        items = ", ".join(f'{{ sigma = "1 {unit}", tau_c = "{10 + i} s" }}' for i in range(n))
        return f"gauss_markov = [{items}]\n" if n else ""

    return ('[gyro]\narw = "0.3 deg/sqrt(h)"\n' + gms("deg/h", n_gyro)
            + '[accel]\nvrw = "0.01 m/s/sqrt(h)"\n' + gms("mg", n_accel))


def run_q(tmp_path: Path, text: str, capsys: pytest.CaptureFixture[str],
          *extra: str) -> tuple[int, str, str]:
    path = tmp_path / "spec.toml"
    path.write_text(text, encoding="utf-8")
    code = main(["q", "--spec", str(path), "--dt", "0.01", *extra])
    out, err = capsys.readouterr()
    return code, out, err


def test_q_refuses_too_many_gauss_markov_terms(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    n = MAX_GM_TERMS_PER_AXIS + 1
    code, out, err = run_q(tmp_path, spec_toml(n), capsys)
    assert code == 2 and out == ""
    assert err.startswith("imunoise: error: ")
    for word in ("gyro.gauss_markov", f"{n} Gauss-Markov terms",
                 f"at most {MAX_GM_TERMS_PER_AXIS}"):
        assert word in err, err


def test_q_accepts_the_limit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    n = MAX_GM_TERMS_PER_AXIS
    code, out, err = run_q(tmp_path, spec_toml(n, n), capsys, "--layout", "ins21")
    assert code == 0, err
    # no random walk and no turn-on figure: the bias state is GM 1, the others add a state each
    assert len(json.loads(out)["states"]) == 21 + 6 * (n - 1)


def model(n_gyro: int, n_accel: int = 0) -> Any:
    import tomllib

    return sources.from_spec(tomllib.loads(spec_toml(n_gyro, n_accel)))


def test_checked_before_any_matrix(monkeypatch: pytest.MonkeyPatch) -> None:
    def no_matrix(*args: object, **kw: object) -> None:
        raise AssertionError("a matrix was built")

    monkeypatch.setattr(error_model, "_nav_matrices", no_matrix)
    monkeypatch.setattr(error_model, "discretize", no_matrix)
    monkeypatch.setattr(error_model.np, "zeros", no_matrix)
    with pytest.raises(InputError, match="400 Gauss-Markov terms on axis x, at most"):
        build(model(0, 400), "ins21", 0.01)
    with pytest.raises(InputError, match=r"gyro\.gauss_markov"):
        error_model.error_dynamics(model(400), "ins15")


def test_the_total_state_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    m = model(4, 4)
    terms = error_model.sensor_terms(m, 100.0, "error")
    assert error_model.check_model_size(terms, "ins15") == 15 + 6 * 3
    monkeypatch.setattr(error_model, "MAX_STATES", 32)
    with pytest.raises(InputError, match=r"model: 33 error states \(ins15 .*\), at most 32"):
        error_model.check_model_size(terms, "ins15")
    assert MAX_STATES >= 21 + 6 * MAX_GM_TERMS_PER_AXIS  # the per-axis bound binds first


def test_bad_layout_is_named() -> None:
    with pytest.raises(InputError, match="layout"):
        error_model.check_model_size(error_model.sensor_terms(model(1), 100.0, "error"), "x")
