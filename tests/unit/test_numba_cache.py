"""numba's on-disk cache never serves stale code: the cache directory is keyed by the package
source (:mod:`imunoise._numba_cache`).

numba checks only the time stamp of the file that defines a cached function, so a kernel that
calls a changed kernel of another module is loaded stale from ``__pycache__`` — the control
case below shows this on the installed numba, and the keyed directory fixes it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import imunoise
from imunoise import _numba_cache

ROOT = Path(imunoise.__file__).resolve().parent


def _tree(tmp_path: Path) -> Path:
    pkg = tmp_path / "pkgx"
    pkg.mkdir()
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "b.py").write_text("y = 2\n")
    return pkg


def test_hash_changes_with_any_source_byte_or_name(tmp_path: Path) -> None:
    pkg = _tree(tmp_path)
    h0 = _numba_cache.source_hash(pkg)
    assert _numba_cache.source_hash(pkg) == h0  # deterministic
    (pkg / "b.py").write_text("y = 3\n")
    h1 = _numba_cache.source_hash(pkg)
    (pkg / "b.py").rename(pkg / "c.py")
    h2 = _numba_cache.source_hash(pkg)
    (pkg / "d.txt").write_text("not source")
    assert len({h0, h1, h2}) == 3 and _numba_cache.source_hash(pkg) == h2


def test_the_package_uses_the_directory_of_its_source(tmp_path: Path) -> None:
    """In a fresh process without NUMBA_CACHE_DIR, importing imunoise points numba (imported
    before or after) at the directory of this very source tree."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    code = ("import numba.core.config as c, imunoise; "
            "print(imunoise.NUMBA_CACHE_DIR); print(c.CACHE_DIR)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=120, check=True).stdout.split()
    expected = tmp_path / "imunoise" / "numba" / (
        f"{imunoise.__version__}-{_numba_cache.source_hash(ROOT)}")
    assert out == [str(expected), str(expected)]
    assert expected.is_dir()


def test_a_user_cache_dir_is_left_alone(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert _numba_cache.configure(ROOT, "x") == str(tmp_path / "mine")


_KERNELS = {
    "b.py": """
        from numba import njit

        @njit(cache=True)
        def f():
            return {value}
    """,
    "a.py": """
        from numba import njit

        from pkgx import b

        @njit(cache=True)
        def g():
            return b.f() + 10
    """,
}


def _run_pair(tmp_path: Path, value: int, keyed: bool) -> int:
    pkg = tmp_path / "pkgx"
    pkg.mkdir(exist_ok=True)
    init = ""
    if keyed:
        # the policy module alone (importing imunoise would key the cache by imunoise's source)
        POLICY = str(ROOT / "_numba_cache.py")
        init = textwrap.dedent(f"""
            import importlib.util
            from pathlib import Path
            spec = importlib.util.spec_from_file_location("policy", {POLICY!r})
            policy = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(policy)
            policy.configure(Path(__file__).resolve().parent, "test")
        """)
    (pkg / "__init__.py").write_text(init)
    for name, src in _KERNELS.items():
        path = pkg / name
        if name == "a.py" and path.exists():
            continue  # a.py stays untouched: only b.py (the callee) changes
        path.write_text(textwrap.dedent(src.format(value=value)))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    env["PYTHONPATH"] = str(tmp_path)
    out = subprocess.run([sys.executable, "-c", "from pkgx import a; print(a.g())"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
                         check=True)
    return int(out.stdout.split()[-1])


@pytest.mark.parametrize("keyed", [False, True])
def test_a_changed_callee_in_another_module_recompiles_the_caller(tmp_path: Path,
                                                                   keyed: bool) -> None:
    assert _run_pair(tmp_path, 1, keyed) == 11
    got = _run_pair(tmp_path, 2, keyed)
    if keyed:
        assert got == 12  # the keyed directory: the caller is compiled anew
    else:
        # control: numba's own cache serves the stale caller (the hazard the policy removes);
        # if a numba release fixes this, the control turns to 12 and this test says so
        assert got == 11, "numba now recompiles stale callers itself; revisit _numba_cache"
