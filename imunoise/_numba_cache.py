"""Where numba keeps the compiled kernels: a cache directory keyed by the package's source.

numba's own cache (``cache=True``) checks only the time stamp of the file that defines a
function, so a kernel that calls a changed kernel of *another* module would be loaded stale
from ``__pycache__``. Before numba is used, :func:`configure` points ``NUMBA_CACHE_DIR`` at
``$XDG_CACHE_HOME/imunoise/numba/<version>-<hash>`` (default ``~/.cache/...``), where the
hash covers the bytes of every ``.py`` file of the package: any change anywhere compiles every
kernel anew, and a clean clone always compiles what is there. A ``NUMBA_CACHE_DIR`` set by the
user is left alone. Old cache directories beyond the newest four are removed.
Clear it by hand with ``rm -rf ~/.cache/imunoise/numba``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import tempfile
from pathlib import Path

__all__ = ["cache_dir", "configure", "source_hash"]

_KEEP = 4


def source_hash(root: Path) -> str:
    """SHA-256 (first 16 hex digits) of the relative paths and bytes of every ``.py`` file
    under ``root``, in sorted order."""
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def cache_dir(root: Path, version: str) -> Path:
    """The cache directory for the package source under ``root`` (not created)."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "imunoise" / "numba" / f"{version}-{source_hash(root)}"


def _prune(parent: Path, keep: Path) -> None:
    try:
        dirs = [d for d in parent.iterdir() if d.is_dir() and d != keep]
        dirs.sort(key=lambda d: d.stat().st_mtime, reverse=True)
        for d in dirs[_KEEP - 1:]:
            shutil.rmtree(d, ignore_errors=True)
    except OSError:
        pass


def configure(root: Path, version: str) -> str:
    """Set ``NUMBA_CACHE_DIR`` (unless the user did) and return the directory in use."""
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        return given
    try:
        target = cache_dir(root, version)
        fresh = not target.exists()
        target.mkdir(parents=True, exist_ok=True)
        if fresh:
            _prune(target.parent, target)
    except OSError:  # no writable home: a private temporary cache for this process
        target = Path(tempfile.mkdtemp(prefix="imunoise-numba-"))
    os.environ["NUMBA_CACHE_DIR"] = str(target)
    numba_config = sys.modules.get("numba.core.config")
    if numba_config is not None:  # numba imported before imunoise: it reads this at cache time
        numba_config.CACHE_DIR = str(target)  # type: ignore[attr-defined]
    return str(target)
