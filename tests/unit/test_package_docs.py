"""The README's module map matches the tree, and the documented old import paths still work
(deprecated re-export shims)."""

from __future__ import annotations

import importlib
import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"

#: old path -> (new module, a public name both must share)
SHIMS = {
    "imunoise.allan": ("imunoise.stats.deviations", "deviation"),
    "imunoise.analysis": ("imunoise.pipeline", "analyze"),
    "imunoise.sources": ("imunoise.specs.sources", "from_datasheet"),
    "imunoise.process_noise": ("imunoise.nav.error_model", "build"),
    "imunoise.nav.ekf": ("imunoise.nav.filter.ekf", "run"),
    "imunoise.nav.earth": ("imunoise.geo.earth", "lla_to_ecef"),
    "imunoise.nav.time": ("imunoise.geo.time", "gps_to_utc"),
    "imunoise.nav.attitude": ("imunoise.geo.attitude", "dcm_to_rpy"),
}


def _layout_section() -> str:
    text = README.read_text(encoding="utf-8")
    return text[text.index("## Layout and design"):]


def test_every_path_in_the_module_map_exists() -> None:
    section = _layout_section()
    paths = set(re.findall(r"`(imunoise/[\w/]+(?:\.py)?)`", section))
    assert len(paths) >= 10, paths
    missing = sorted(p for p in paths if not (REPO / p).exists())
    assert not missing, f"README names modules that do not exist: {missing}"
    # module file names listed after a package path ("`imunoise/geo/` | `earth.py` ...")
    for row in section.splitlines():
        m = re.match(r"\|[^|]*\| `(imunoise/[\w/]+/)` \| (.*)\|", row)
        if not m:
            continue
        for name in re.findall(r"`(\w+\.py)`", m.group(2)):
            hits = list((REPO / m.group(1)).rglob(name))
            assert hits, f"README: {m.group(1)}{name} does not exist"


def test_every_package_is_in_the_module_map() -> None:
    section = _layout_section()
    packages = sorted(str(p.parent.relative_to(REPO)) + "/"
                      for p in (REPO / "imunoise").glob("*/__init__.py"))
    absent = [p for p in packages if f"`{p}`" not in section]
    assert not absent, f"packages missing from the README's module map: {absent}"
    old = {m.rsplit(".", 1)[-1] + ".py" for m in SHIMS}
    modules = sorted(p.name for p in (REPO / "imunoise").glob("*.py")
                     if not p.name.startswith("_") and p.name not in old)
    unmapped = [m for m in modules if m not in section]
    assert not unmapped, f"top-level modules missing from the README's module map: {unmapped}"


@pytest.mark.parametrize("old", sorted(SHIMS))
def test_old_import_path_warns_and_re_exports(old: str) -> None:
    new, name = SHIMS[old]
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=re.escape(new)):
        shim = importlib.import_module(old)
    target = importlib.import_module(new)
    assert getattr(shim, name) is getattr(target, name)
    assert set(target.__all__) <= set(dir(shim))


def test_the_library_never_imports_a_shim() -> None:
    """Importing every library module pulls in no deprecated path (see also test_layers)."""
    import subprocess

    code = ("import pkgutil, importlib, sys, imunoise\n"
            "for m in pkgutil.walk_packages(imunoise.__path__, 'imunoise.'):\n"
            f"    if m.name.endswith('__main__') or m.name in {sorted(SHIMS)!r}: continue\n"
            "    importlib.import_module(m.name)\n"
            f"print(sorted(set({sorted(SHIMS)!r}) & set(sys.modules)))\n")
    out = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", code],
                         capture_output=True, text=True, timeout=300, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_every_package_is_installed() -> None:
    """pyproject lists every package of the tree (an unlisted one is missing from a wheel)."""
    import tomllib

    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
                 ["tool"]["setuptools"]["packages"])
    tree = {".".join(p.parent.relative_to(REPO).parts)
            for p in (REPO / "imunoise").rglob("__init__.py")}
    assert tree - listed == set(), f"add to [tool.setuptools] packages: {sorted(tree - listed)}"
