"""Input checks shared by the nav modules and the simulator's reference strapdown (private).

Each check converts to a float64 (or int64) ndarray and raises
:class:`~imunoise.errors.InputError` whose message starts with the parameter's name.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from imunoise.errors import InputError

__all__ = ["ORTHO_TOL", "check_float", "check_number", "check_taus", "nonneg", "number_tuple",
           "real", "rotation_matrix", "shaped", "unit_quat", "vec", "whole"]

Array = NDArray[np.float64]

#: Largest accepted max |CᵀC − I| of a rotation matrix and | |q| − 1 | of a unit quaternion.
ORTHO_TOL = 1e-6


def real(name: str, x: ArrayLike) -> Array:
    """Finite real numbers (bool, str, complex and object input refused)."""
    a = np.asarray(x)
    if a.dtype.kind not in "iuf":
        raise InputError(f"{name}: expected real numbers, got {x!r}")
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        raise InputError(f"{name}: must be finite, got {float(a[~np.isfinite(a)].ravel()[0])!r}")
    return a


def whole(name: str, x: ArrayLike, lo: int = 0, hi: int | None = None) -> NDArray[np.int64]:
    """Whole numbers in [lo, hi] (integers, or floats with integral values)."""
    a = np.asarray(x)
    if a.dtype.kind == "f":
        bad = ~np.isfinite(a) | (a != np.round(a))
        if bad.any():
            raise InputError(f"{name}: must be a whole number, got {float(a[bad].ravel()[0])!r}")
    elif a.dtype.kind not in "iu":
        raise InputError(f"{name}: expected integers, got {x!r}")
    out = a.astype(np.int64)
    bad = (out < lo) | (out > hi if hi is not None else False)
    if np.any(bad):
        rng = f"in [{lo}, {hi}]" if hi is not None else f">= {lo}"
        raise InputError(f"{name}: must be {rng}, got {int(out[bad].ravel()[0])}")
    return out


def nonneg(name: str, v: object) -> float:
    """One finite real number ≥ 0."""
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating) \
            or not np.isfinite(v) or v < 0:
        raise InputError(f"{name}: must be a finite number >= 0, got {v!r}")
    return float(v)


def vec(name: str, x: ArrayLike, n: int = 3) -> Array:
    """Finite reals with a trailing axis of length ``n``."""
    a = real(name, x)
    if a.ndim == 0 or a.shape[-1] != n:
        raise InputError(f"{name}: expected a trailing axis of length {n}, got shape {a.shape}")
    return a


def rotation_matrix(name: str, x: ArrayLike) -> Array:
    """(..., 3, 3) proper rotation matrices: orthonormal to :data:`ORTHO_TOL`, det > 0."""
    a = real(name, x)
    if a.ndim < 2 or a.shape[-2:] != (3, 3):
        raise InputError(f"{name}: expected trailing axes (3, 3), got shape {a.shape}")
    err = np.abs(np.swapaxes(a, -1, -2) @ a - np.eye(3)).max(axis=(-2, -1))
    if np.any(err > ORTHO_TOL):
        raise InputError(f"{name}: not a rotation matrix (max |CᵀC − I| = {float(err.max()):.3g} "
                         f"> {ORTHO_TOL:g})")
    if np.any(np.linalg.det(a) < 0.0):
        raise InputError(f"{name}: not a rotation matrix (det < 0: a reflection)")
    return a


def unit_quat(name: str, x: ArrayLike) -> Array:
    """(..., 4) quaternions with | |q| − 1 | ≤ :data:`ORTHO_TOL`, returned exactly normalised."""
    q = vec(name, x, 4)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(np.abs(n - 1.0) > ORTHO_TOL):
        raise InputError(f"{name}: must be a unit quaternion [w, x, y, z] (|q| off 1 by "
                         f"{float(np.abs(n - 1.0).max()):.3g}); use quat_normalize first")
    return np.asarray(q / n)


def shaped(name: str, x: object, shape: tuple[int, ...]) -> Array:
    """Finite float64 copy of ``x`` with the given shape (−1: any length ≥ 1)."""
    try:
        a = np.array(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an array of numbers, got {type(x).__name__}") from None
    if a.ndim != len(shape) or any(s not in (-1, d) for s, d in zip(shape, a.shape, strict=True)):
        want = "(" + ", ".join("N" if s == -1 else str(s) for s in shape) + ")"
        raise InputError(f"{name}: expected shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name}: must be finite")
    return a


def check_float(name: str, value: Any, *, positive: bool = False) -> float:
    """A finite real >= 0 (> 0 with ``positive``) as float, else InputError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise InputError(f"{name}: expected a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{name}: must be finite, got {v!r}")
    if v < 0.0 or (positive and v == 0.0):
        raise InputError(f"{name}: must be {'> 0' if positive else '>= 0'}, got {v!r}")
    return v



def check_number(name: str, value: Any, *, positive: bool = False,
                 nonnegative: bool = False) -> float:
    """``value`` as a finite float (bools refused), optionally > 0 or >= 0; InputError names it."""
    if isinstance(value, bool) or (not isinstance(value, int | float)
                                   and not hasattr(value, "__float__")):
        raise InputError(f"{name}: expected a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name}: must be a finite number, got {value!r}")
    if positive and v <= 0.0:
        raise InputError(f"{name}: must be > 0, got {value!r}")
    if nonnegative and v < 0.0:
        raise InputError(f"{name}: must be >= 0, got {value!r}")
    return v


def number_tuple(name: str, value: Any, n: int, *,
                 nonnegative: bool = False) -> tuple[float, ...]:
    """``value`` as a tuple of ``n`` finite floats (:func:`check_number` each, named
    ``name[i]``); InputError for a string, a scalar or the wrong length."""
    if isinstance(value, str | bytes):
        raise InputError(f"{name}: expected {n} numbers, got {value!r}")
    try:
        items = tuple(value)
    except TypeError:
        raise InputError(f"{name}: expected {n} numbers, got {value!r}") from None
    if len(items) != n:
        raise InputError(f"{name}: expected {n} numbers, got {len(items)}: {value!r}")
    return tuple(check_number(f"{name}[{i}]", v, nonnegative=nonnegative)
                 for i, v in enumerate(items))


def check_taus(taus: Any, name: str = "taus", any_shape: bool = False) -> np.ndarray:
    """Averaging times: a non-empty 1-D (or any-shape) array of finite values > 0, s."""
    try:
        t = np.atleast_1d(np.asarray(taus, dtype=float))
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an array of positive numbers, got {taus!r}") from None
    bad_shape = t.size == 0 or (t.ndim != 1 and not any_shape)
    if bad_shape or not np.all(np.isfinite(t)) or np.any(t <= 0.0):
        raise InputError(f"{name}: expected a non-empty 1-D array of finite values > 0")
    return t

