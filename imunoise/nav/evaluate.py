"""Filter output against the truth: errors, NEES, and their summary statistics (pure).

:func:`compare` evaluates a :class:`~imunoise.nav.filter.ekf.NavResult` against a
:class:`~imunoise.nav.io.TruthTable` at the result's epochs; :func:`summarize` reduces the
errors to the numbers ``imunoise navigate --truth`` prints; :func:`nees_band` is the two-sided
χ² band of an average NEES.

Errors are estimate − truth: position in NED metres (exact, through ECEF,
:func:`imunoise.geo.earth.lla_to_ned` at the true position), NED velocity, roll/pitch/yaw
differences (NED/FRD, wrapped to (−π, π]) and the attitude error rotation vector δψ of
``Ĉ Cᵀ`` (the filter's φ-angle error, whose covariance is ``NavResult.P_att``), all from
:func:`errors`. NEES are :func:`nees` (χ²₃ for a consistent filter), the one implementation:
:func:`imunoise.nav.filter.ekf.nees` is :func:`errors` then :func:`nees` too. Epochs before the
heading is initialised (``NavResult.heading_valid`` False: the heading row of P is held at zero
and the NED velocity is not yet meaningful) are flagged invalid and left out of the statistics.

A truth without velocity or attitude (an RTK position file, :attr:`TruthTable.present
<imunoise.nav.io.TruthTable.present>`) gives position errors and position NEES only: the
velocity / attitude errors and NEES are NaN, :attr:`TrajectoryErrors.has_velocity` /
``has_attitude`` are False, their summary statistics NaN, and :func:`format_summary` prints
"not in the truth file" for them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from imunoise.errors import InputError
from imunoise.geo import attitude, earth
from imunoise.nav.inputs import _array
from imunoise.stats import chi2

__all__ = ["NOT_IN_TRUTH", "ErrorSummary", "TrajectoryErrors", "compare", "concat", "errors",
           "format_summary", "nees", "nees_band", "summarize"]

#: What :func:`format_summary` prints for a quantity the truth file does not carry.
NOT_IN_TRUTH = "not in the truth file"


def nees_band(dof: int = 3, runs: int = 1, level: float = 0.95) -> tuple[float, float]:
    """Two-sided ``level`` band of the average of ``runs`` independent χ²_dof NEES values.

    ``runs`` · mean ~ χ²_{dof·runs}, so the band is ``χ²_{dof·runs}((1 ∓ level)/2) / runs``
    (Bar-Shalom, Li & Kirubarajan 2001, §5.4.2).
    """
    if not (isinstance(dof, int) and dof >= 1 and isinstance(runs, int) and runs >= 1):
        raise InputError(f"dof, runs: expected integers >= 1, got {dof!r}, {runs!r}")
    if not 0.0 < level < 1.0:
        raise InputError(f"level: must be in (0, 1), got {level!r}")
    a = 0.5 * (1.0 - level)
    lo, hi = chi2.ppf([a, 1.0 - a], dof * runs) / runs
    return float(lo), float(hi)


def _ro(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.flags.writeable = False


@dataclass(frozen=True)
class TrajectoryErrors:
    """Errors of a filter run at its N output epochs (estimate − truth; read-only arrays).

    Attributes
    ----------
    time : (N,) s
    err_ned : (N, 3) m
        Position error N, E, D.
    err_v_ned : (N, 3) m/s
    err_rpy : (N, 3) rad
        Roll, pitch, yaw differences (NED/FRD), wrapped.
    err_psi : (N, 3) rad
        Attitude error rotation vector δψ (NED axes: tilt about N, tilt about E, heading).
    nees_pos, nees_vel, nees_att : (N,)
        NEES of the three 3-D blocks (NaN where the block is not positive definite).
    valid : (N,) bool
        Heading initialised (statistics use these epochs only).
    has_velocity, has_attitude : bool
        The truth carried velocity / attitude; when False ``err_v_ned``, ``nees_vel`` /
        ``err_rpy``, ``err_psi``, ``nees_att`` are all NaN.
    """

    time: np.ndarray
    err_ned: np.ndarray
    err_v_ned: np.ndarray
    err_rpy: np.ndarray
    err_psi: np.ndarray
    nees_pos: np.ndarray
    nees_vel: np.ndarray
    nees_att: np.ndarray
    valid: np.ndarray
    has_velocity: bool = True
    has_attitude: bool = True

    def __post_init__(self) -> None:
        _ro(self.time, self.err_ned, self.err_v_ned, self.err_rpy, self.err_psi, self.nees_pos,
            self.nees_vel, self.nees_att, self.valid)


def compare(result: Any, truth: Any) -> TrajectoryErrors:
    """Errors and NEES of ``result`` (NavResult) against ``truth`` (TruthTable), see the module doc.

    The truth is taken at the result's epochs (:meth:`TruthTable.at`: exact rows or linear
    interpolation).
    """
    from imunoise.nav.filter.ekf import NavResult
    from imunoise.nav.io import TruthTable

    if not isinstance(result, NavResult):
        raise InputError(f"result: expected a NavResult, got {type(result).__name__}")
    if not isinstance(truth, TruthTable):
        raise InputError(f"truth: expected a TruthTable, got {type(truth).__name__}")
    tr = truth.at(result.time)
    has_v, has_a = truth.has_velocity, truth.has_attitude
    e = errors(result, tr.lla, tr.v_ned if has_v else None, tr.rpy_ned if has_a else None)
    nan3 = np.full((int(np.asarray(result.time).size), 3), np.nan)
    for k in ("vel", "rpy", "att"):
        e.setdefault(k, nan3.copy())
    n = [nees(e[k], P) for k, P in (("pos", result.P_pos), ("vel", result.P_vel),
                                    ("att", result.P_att))]
    return TrajectoryErrors(np.array(result.time), e["pos"], e["vel"], e["rpy"], e["att"],
                            n[0], n[1], n[2], np.array(result.heading_valid, dtype=bool),
                            has_v, has_a)


def concat(parts: Any) -> TrajectoryErrors:
    """One TrajectoryErrors of consecutive chunks' (e.g. of a streamed run, in time order)."""
    parts = list(parts)
    if not parts or not all(isinstance(p, TrajectoryErrors) for p in parts):
        raise InputError("parts: expected one or more TrajectoryErrors")
    if len(parts) == 1:
        one: TrajectoryErrors = parts[0]
        return one
    names = ("time", "err_ned", "err_v_ned", "err_rpy", "err_psi", "nees_pos", "nees_vel",
             "nees_att", "valid")
    a = {n: np.concatenate([getattr(p, n) for p in parts]) for n in names}
    out: TrajectoryErrors = TrajectoryErrors(**a, has_velocity=parts[0].has_velocity,
                                             has_attitude=parts[0].has_attitude)
    return out


def errors(result: Any, truth_lla: Any = None, truth_v_ned: Any = None,
           truth_rpy: Any = None) -> dict[str, np.ndarray]:
    """Errors (estimate − truth) of a NavResult at its N epochs, for the truths given.

    Parameters
    ----------
    result : NavResult
    truth_lla : (N, 3), optional
        True IMU position [lat rad, lon rad, h m] → ``"pos"``: δr (N, 3), NED m, exact
        through ECEF at the true position.
    truth_v_ned : (N, 3), optional
        True NED velocity, m/s → ``"vel"``: δv (N, 3).
    truth_rpy : (N, 3), optional
        True NED/FRD roll, pitch, yaw, rad → ``"att"``: δψ (N, 3), the rotation vector of
        ``Ĉ Cᵀ`` (the φ-angle error), and ``"rpy"``: the wrapped angle differences.
    """
    n = int(np.asarray(result.time).size)
    out: dict[str, np.ndarray] = {}
    if truth_lla is not None:
        tr = _array("truth_lla", truth_lla, (n, 3))
        out["pos"] = np.asarray(earth.lla_to_ned(result.lla[:, 0], result.lla[:, 1],
                                                 result.lla[:, 2], tr[:, 0], tr[:, 1],
                                                 tr[:, 2]), dtype=np.float64)
    if truth_v_ned is not None:
        out["vel"] = np.asarray(result.v_ned) - _array("truth_v_ned", truth_v_ned, (n, 3))
    if truth_rpy is not None:
        rpy = _array("truth_rpy", truth_rpy, (n, 3))
        d = np.asarray(result.rpy) - rpy
        out["rpy"] = np.pi - np.mod(np.pi - d, 2.0 * np.pi)
        c_hat = attitude.rpy_to_dcm(result.rpy)
        c_true = attitude.rpy_to_dcm(rpy)
        out["att"] = np.asarray(attitude.dcm_to_rotvec(c_hat @ np.swapaxes(c_true, -1, -2)),
                                dtype=np.float64)
    return out


def nees(e: Any, P: Any) -> np.ndarray:
    """Normalised estimation error squared ``eᵀ P⁻¹ e`` per epoch, (N,).

    Parameters
    ----------
    e : (N, k)
        Errors (estimate − truth) in the units of the covariance.
    P : (N, k, k)
        Their covariance blocks (symmetric).

    Returns
    -------
    ndarray, (N,)
        χ²_k-distributed for a consistent filter; NaN where P is not positive definite (its
        Cholesky factorisation fails, e.g. the heading row held at zero before the heading
        is initialised) or e is not finite. Computed as ``|L⁻¹e|²``, ``P = L Lᵀ``.
    """
    ea = np.asarray(e, dtype=np.float64)
    pa = np.asarray(P, dtype=np.float64)
    if ea.ndim != 2 or pa.shape != (ea.shape[0], ea.shape[1], ea.shape[1]):
        raise InputError(f"e, P: expected shapes (N, k) and (N, k, k), got {ea.shape} and "
                         f"{pa.shape}")
    out = np.full(ea.shape[0], np.nan)
    ok = (np.all(np.isfinite(pa), axis=(1, 2)) & np.all(np.isfinite(ea), axis=1)
          & np.all(np.diagonal(pa, axis1=1, axis2=2) > 0.0, axis=1))
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return out
    try:
        L = np.linalg.cholesky(pa[idx])
    except np.linalg.LinAlgError:  # some blocks are not positive definite: one by one
        keep, Ls = [], []
        for k in idx:
            try:
                Ls.append(np.linalg.cholesky(pa[k]))
            except np.linalg.LinAlgError:
                continue
            keep.append(k)
        if not keep:
            return out
        idx, L = np.array(keep), np.array(Ls)
    y = np.linalg.solve(L, ea[idx][..., None])[..., 0]
    out[idx] = np.einsum("ki,ki->k", y, y)
    return out


def _rms(x: np.ndarray) -> float:
    return float(math.sqrt(np.mean(x * x))) if x.size else math.nan


def _max(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else math.nan


@dataclass(frozen=True)
class ErrorSummary:
    """Summary statistics over the valid epochs (SI: m, m/s, rad).

    Attributes
    ----------
    n_epochs : int
        Valid epochs used.
    horizontal_rms, horizontal_max, vertical_rms, vertical_max : float
        Of |e_N, e_E| and |e_D|, m.
    velocity_rms : float
        Of |e_v|, m/s.
    rpy_rms, rpy_max : tuple of 3 float
        Roll, pitch, yaw differences, rad.
    nees_mean : dict of str to float
        Average NEES of "pos", "vel", "att" (expected 3).
    nees_in_band : dict of str to float
        Fraction of the epochs whose NEES lies inside the two-sided 95 % band of χ²₃.
    band : tuple of 2 float
        That band.
    has_velocity, has_attitude : bool
        The truth carried velocity / attitude (else their statistics are NaN).
    """

    n_epochs: int
    horizontal_rms: float
    horizontal_max: float
    vertical_rms: float
    vertical_max: float
    velocity_rms: float
    rpy_rms: tuple[float, float, float]
    rpy_max: tuple[float, float, float]
    nees_mean: dict[str, float]
    nees_in_band: dict[str, float]
    band: tuple[float, float]
    has_velocity: bool = True
    has_attitude: bool = True

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI, rad), NaN as None."""
        def clean(v: Any) -> Any:
            if isinstance(v, float):
                return v if math.isfinite(v) else None
            if isinstance(v, tuple | list):
                return [clean(x) for x in v]
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            return v
        return {k: clean(getattr(self, k)) for k in self.__dataclass_fields__}


def summarize(errors: TrajectoryErrors, level: float = 0.95) -> ErrorSummary:
    """:class:`ErrorSummary` of ``errors`` over its valid epochs (band at ``level``)."""
    ok = errors.valid
    h = np.hypot(errors.err_ned[ok, 0], errors.err_ned[ok, 1])
    v = errors.err_ned[ok, 2]
    sp = np.linalg.norm(errors.err_v_ned[ok], axis=1)
    rpy = errors.err_rpy[ok]
    lo, hi = nees_band(3, 1, level)
    means, inside = {}, {}
    for k, a in (("pos", errors.nees_pos), ("vel", errors.nees_vel), ("att", errors.nees_att)):
        x = a[ok]
        x = x[np.isfinite(x)]
        means[k] = float(np.mean(x)) if x.size else math.nan
        inside[k] = float(np.mean((x >= lo) & (x <= hi))) if x.size else math.nan
    return ErrorSummary(int(np.count_nonzero(ok)), _rms(h), _max(h), _rms(v), _max(v),
                        _rms(sp), (_rms(rpy[:, 0]), _rms(rpy[:, 1]), _rms(rpy[:, 2])),
                        (_max(rpy[:, 0]), _max(rpy[:, 1]), _max(rpy[:, 2])), means, inside,
                        (lo, hi), errors.has_velocity, errors.has_attitude)


def format_summary(summary: ErrorSummary) -> list[str]:
    """Printable lines of an :class:`ErrorSummary` (m, m/s, deg), as ``imunoise navigate``
    prints them; quantities the truth does not carry read :data:`NOT_IN_TRUTH`, never 0."""
    d = 180.0 / math.pi
    lo, hi = summary.band
    out = [f"errors vs truth over {summary.n_epochs} epochs with a valid heading:",
           f"  horizontal  RMS {summary.horizontal_rms:8.3f} m   max "
           f"{summary.horizontal_max:8.3f} m",
           f"  vertical    RMS {summary.vertical_rms:8.3f} m   max {summary.vertical_max:8.3f} m"]
    out.append(f"  velocity    RMS {summary.velocity_rms:8.3f} m/s" if summary.has_velocity
               else f"  velocity    {NOT_IN_TRUTH}")
    for i, name in enumerate(("roll", "pitch", "yaw")):
        out.append(f"  {name:11s} RMS {summary.rpy_rms[i] * d:8.4f} deg max "
                   f"{summary.rpy_max[i] * d:8.4f} deg" if summary.has_attitude
                   else f"  {name:11s} {NOT_IN_TRUTH}")
    parts = []
    for k, have in (("pos", True), ("vel", summary.has_velocity),
                    ("att", summary.has_attitude)):
        parts.append(f"{k} mean {summary.nees_mean[k]:.2f}, "
                     f"{100 * summary.nees_in_band[k]:.1f} % in band" if have
                     else f"{k} {NOT_IN_TRUTH}")
    out.append(f"  NEES (3 dof, expected 3; 95 % band [{lo:.3f}, {hi:.3f}]): "
               + ", ".join(parts))
    return out
