"""Compile the filter loop in a second process while this one compiles the rest (private).

On a cold numba cache (a fresh install, or any change of the package's sources: see
:mod:`imunoise._numba_cache`) the first run compiles about 30 s of kernels on one core. The
biggest single piece is the filter loop (:func:`imunoise.nav.filter.loop.run`) with the
kernels it calls; it depends on the measurement units only through their signature
(``PREDICT_SIG``/``INIT_SIG``), so it can be compiled with an explicit signature
(:func:`loop_signature`) without them. :func:`start` launches ``python -m
imunoise.nav.filter.warm`` when the cache holds no loop yet; the caller goes on (reading
files, compiling the kernels the loop calls last (:func:`compile_late_callees`, which the
second process then loads from the cache), the units, the static detector, the writer) and
calls :func:`wait` before
its first call of the loop, which then loads the loop from the cache. On the 2-core machine
this runs the two halves of the compilation side by side. Nothing changes the compiled
code: the subprocess compiles exactly what the caller would (the test
``tests/unit/nav/test_warm.py`` checks that the signature is the one a run uses), and when it
fails or is not done within :data:`TIMEOUT_S` the caller compiles as before.
``IMUNOISE_NO_WARM=1`` turns it off.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

__all__ = ["TIMEOUT_S", "cached", "compile_late_callees", "late_callees", "loop_signature",
           "start", "wait"]

#: Longest wait for the background compilation, s.
TIMEOUT_S = 180.0

_proc: subprocess.Popen[bytes] | None = None
_started = False
_lock = threading.Lock()


def loop_signature() -> tuple[Any, ...]:
    """The argument types of :func:`imunoise.nav.filter.loop.run` as the filter calls it."""
    from numba import types

    from imunoise.nav.measurements import protocol as _p

    f1, f2, f4 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, :, ::1]
    i1, i2 = types.int64[::1], types.int64[:, ::1]
    b1 = types.int8[::1]
    i64, f64, bo = types.int64, types.float64, types.boolean
    m = _p.MAX_UNITS
    units = types.UniTuple(types.FunctionType(_p.PREDICT_SIG), m)
    inits = types.UniTuple(types.FunctionType(_p.INIT_SIG), m)
    tables = types.UniTuple(f2, m)
    params = types.UniTuple(f1, m)
    return (f1, f2, f2, b1, i64, i64, f1, f1, f1, f1, f2, i1, f1, f1, f1, f1, units, inits,
            tables, params, i2, i1, f2, f2, f2, i64, bo, f64, f64, f1, i1, f2, f1, f1, i1, i1,
            i1, i1, f1, i1, i1, i64, f1, f2, f2, f2, f4, f2, b1, f1, b1, f1, b1, b1, f1, bo,
            f64, f2, f2, i2, f4)


def late_callees() -> list[tuple[Any, tuple[Any, ...]]]:
    """The kernels the loop calls last in its source, with the signatures it calls them with:
    this process compiles them (:func:`compile_late_callees`) while the second one compiles the
    loop from the top, which then finds them in the cache."""
    from numba import types

    from imunoise.nav.filter import dynamics, loop

    f1, f2 = types.float64[::1], types.float64[:, ::1]
    i1 = types.int64[::1]
    i64, f64 = types.int64, types.float64
    return [
        (loop._inject_keep_means, (f1, f1, f1, f1, f1, i1, i1, i64, i64, i1, i1, f1)),
        (dynamics.inflate_for, (f2, f2, f1, f1, i64, f1, f64, f2, f2, f2)),
        (dynamics.kf_update, (f2, f2, f1, f1, i64, f64, f1, f2, f2, f2, f2, f2)),
        (loop._phi_step, (f2, f2, f2, f1, f2)),
        (dynamics.propagate_gm, (f2, f2, f2, f1, f64, f2, f2, f1, f2, f2, f2, i64, f1, f1)),
    ]


def compile_late_callees() -> None:
    """Compile :func:`late_callees` here when :func:`start` launched the second process (no-op
    otherwise: with a warm cache there is nothing to compile)."""
    if not _started:
        return
    for fn, sig in late_callees():
        fn.compile(sig)


def _cache_dir() -> Path | None:
    d = os.environ.get("NUMBA_CACHE_DIR")
    return Path(d) if d else None


def cached() -> bool:
    """Does the numba cache already hold a compiled filter loop?"""
    d = _cache_dir()
    if d is None or not d.is_dir():
        return False
    return any(d.rglob("loop.run-*.nbi"))


def start() -> None:
    """Launch the background compilation unless the loop is cached (or one is running)."""
    global _proc, _started
    if os.environ.get("IMUNOISE_NO_WARM") or (os.cpu_count() or 1) < 2:
        return
    with _lock:
        if _proc is not None or cached():
            return
        try:
            _started = True
            _proc = subprocess.Popen([sys.executable, "-m", "imunoise.nav.filter.warm"],
                                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, env=dict(os.environ))
        except OSError:
            _proc = None
            _started = False


def wait() -> None:
    """Wait for a running background compilation (at most :data:`TIMEOUT_S`)."""
    global _proc
    with _lock:
        p, _proc = _proc, None
    if p is None:
        return
    try:
        p.wait(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()


def _main() -> None:
    import warnings

    from numba.core.errors import NumbaExperimentalFeatureWarning

    from imunoise.nav.filter import loop

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)
        loop.run.compile(loop_signature())


if __name__ == "__main__":
    _main()
