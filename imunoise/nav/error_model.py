"""Error-state model of a strapdown INS in NED and its discretisation (F, G, Qc → Φ, Qd).

Conventions (all SI)
--------------------
* Navigation frame n: local-level North-East-Down at the nominal position; body frame b:
  x forward, y right, z down (Groves 2013); ``C_nb`` maps body vectors to NED.
* Errors are *estimated minus true*: ``δr`` (position error, metres along N, E, D: δN =
  (R_M + h)δL, δE = (R_N + h) cos L δλ, δD = −δh), ``δv`` (NED velocity, m/s) and the attitude
  error ``δψ`` (rad, NED) with ``Ĉ_nb = (I + [δψ×]) C_nb``: the φ-angle model (attitude error
  resolved in the true n frame at the true position, so δω_in couples δr and δv into δψ;
  Groves 2013 §14.2 δψ^n_nb). Filters writing ``Ĉ = (I − [φ×])C`` have φ = −δψ.
* Sensor-error states are the *residual errors of the corrected measurements*:
  ``f̂_b = f_b + δb_a + diag(f_b)δs_a + Σ x_a,gm + w_a``, ``ω̂_ib = ω_ib + δb_g + diag(ω_ib)δs_g +
  Σ x_g,gm + w_g``.
* State order. ``ins15``: dr_n dr_e dr_d, dv_n dv_e dv_d, dpsi_n dpsi_e dpsi_d, ba_x ba_y ba_z,
  bg_x bg_y bg_z. ``ins21`` appends sa_x sa_y sa_z, sg_x sg_y sg_z (accel then gyro
  scale-factor errors, dimensionless). Extra GM states follow, accel before gyro, by GM index
  then axis (only axes that have that term): ``ba_gm2_x``, ``bg_gm1_z``, ...
* Bias-state rule per axis, from :meth:`imunoise.noise.models.AxisNoise.filter_terms`:
  - K > 0, or a turn-on figure, or no GM term: the bias state is a random walk
    ``ḃ = w_b`` with PSD K² (K = 0: a random constant); every GM term i adds a state
    ``b*_gm{i}``; P0 = turn_on_bias² (0 plus a warning when no figure is given).
  - K = 0, no turn-on figure, GM terms present: the bias state *is* GM 1
    (``ḃ = −b/T_1 + w``, PSD q_1, P0 = σ_1²) and GM 2, 3, ... add ``b*_gm2``, ...
  - every extra GM state has PSD q_i and P0 = σ_i² (stationary).
  - scale factors: random constants (driver PSD 0), P0 = scale_factor² (0 plus a warning).
  - position, velocity and attitude P0 blocks are 0: the filter sets them from its initial fix.
* Noise vector (columns of G, diagonal of Qc): w_a (x, y, z; PSD N_a²), w_g (N_g²), bias drivers
  of ba (x, y, z) and bg (K² or q_1 or 0), then for ``ins21`` scale-factor drivers (0), then one
  driver per extra GM state (q_i), in state order. All PSDs are two-sided (see
  :mod:`imunoise.noise.models`).
* Gravity: WGS84 normal gravity (Somigliana with the NIMA TR8350.2 height series), down only;
  ``Nominal.gravity`` overrides its magnitude (hook for ``nav/earth.py``), gradients always come
  from the normal-gravity model.

References: Groves 2013 ch. 5.4, 14.2; Farrell 2008 ch. 11; Van Loan 1978 (IEEE TAC 23(3)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from numba import njit

from imunoise.constants import (
    DEG,
    OMEGA_EARTH,
    WGS84_E2,
)
from imunoise.errors import InputError
from imunoise.geo import kernels as _kernels
from imunoise.geo.kernels import gravity_and_gradient, radii
from imunoise.noise.discrete import (
    AxisDiscrete,
    DiscreteGM,
    SensorDiscrete,
    SensorTerms,
    check_dt,
    discrete,
    sensor_discrete,
    sensor_terms,
)
from imunoise.noise.discretize import discretize, van_loan
from imunoise.noise.models import GaussMarkov, NoiseModel
from imunoise.serialize import JsonMixin

__all__ = [
    "DEFAULT_LATITUDE", "LAYOUTS", "MAX_GM_TERMS_PER_AXIS", "MAX_STATES", "AxisDiscrete",
    "DiscreteGM", "ErrorStateModel", "Nominal", "SensorDiscrete", "build", "check_model_size",
    "discrete", "discretize", "error_dynamics", "fill_fns", "nav_block", "normal_gravity",
    "van_loan",
]

#: Default nominal latitude, rad (45°).
DEFAULT_LATITUDE: float = 45.0 * DEG

#: Error-state layouts and their core dimension.
LAYOUTS: dict[str, int] = {"ins15": 15, "ins21": 21}

#: Most Gauss-Markov terms on one sensor axis. A datasheet or an Allan fit gives one to three
#: (a bias-instability floor and a correlated drift or two); eight is generous, and it bounds
#: the states a request can ask for (each term is a state, every matrix grows with n²).
MAX_GM_TERMS_PER_AXIS: int = 8

#: Most error states in all. ``ins21`` plus a few GM terms per axis is ~40-60 states; with the
#: per-axis bound (21 + 6 x 8 = 69) this is never reached today, it caps any future layout. The
#: Van Loan step works on (2n)² matrices: 128 states are ~2 MB each, 2415 states ~190 MB.
MAX_STATES: int = 128

_CORE15 = tuple(f"{p}_{a}" for p in ("dr", "dv", "dpsi") for a in "ned") + tuple(
    f"{p}_{a}" for p in ("ba", "bg") for a in "xyz")
_SF = tuple(f"{p}_{a}" for p in ("sa", "sg") for a in "xyz")


def _gravity_and_gradient(lat: float, h: float) -> tuple[float, float, float]:
    """Normal gravity g (m/s²), ∂g/∂L (m/s²/rad) and ∂g/∂h (1/s²) (Somigliana + NIMA 4-3).

    The compiled :func:`imunoise.geo.kernels.gravity_and_gradient`, on plain floats.
    """
    g, dg_dlat, dg_dh = _kernels.gravity_and_gradient(float(lat), float(h))
    return float(g), float(dg_dlat), float(dg_dh)


def normal_gravity(latitude: float, height: float) -> float:
    """WGS84 normal gravity magnitude, m/s² (Somigliana, NIMA TR8350.2 eq. 4-3 height series).

    Parameters
    ----------
    latitude : float
        Geodetic latitude, rad.
    height : float
        Ellipsoidal height, m.
    """
    return _gravity_and_gradient(float(latitude), float(height))[0]


def _vec3(name: str, v: Any) -> np.ndarray:
    a = np.array(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InputError(f"Nominal.{name}: expected 3 finite numbers, got {v!r}")
    a.flags.writeable = False
    return a


def _earth(lat: float, h: float) -> tuple[float, float, float, float, float, float, float]:
    """sin L, cos L, R_M, R_N, R_M + h, R_N + h and 1 − e² sin²L (WGS84, eq. 183, 187)."""
    s, c = math.sin(lat), math.cos(lat)
    d = 1.0 - WGS84_E2 * s * s
    rm, rn = _kernels.radii(lat)
    return s, c, rm, rn, rm + h, rn + h, d


@dataclass(frozen=True)
class Nominal(JsonMixin):
    """Linearisation point of the error dynamics (defaults: static, level, at 45° N, h = 0).

    Parameters
    ----------
    latitude : float
        Geodetic latitude L, rad, |L| < π/2.
    height : float
        Ellipsoidal height h, m.
    v_n : array_like, optional
        Velocity w.r.t. Earth in NED, m/s, (3,); default 0.
    C_nb : array_like, optional
        Body (x fwd, y right, z down) → NED rotation, (3, 3); default identity (level, north).
    f_b : array_like, optional
        Specific force in body axes, m/s², (3,); default the one that keeps v_n constant,
        ``C_nbᵀ((2ω_ie + ω_en) × v_n − g_n)`` — (0, 0, −g) when static and level.
    omega_ib_b : array_like, optional
        Body inertial angular rate in body axes, rad/s, (3,); default ``C_nbᵀ(ω_ie + ω_en)``
        (body fixed in the n frame).
    gravity : float, optional
        Gravity magnitude, m/s²; default :func:`normal_gravity` (hook for a later earth model).
    """

    latitude: float = DEFAULT_LATITUDE
    height: float = 0.0
    v_n: Any = None
    C_nb: Any = None
    f_b: Any = None
    omega_ib_b: Any = None
    gravity: float | None = None

    def __post_init__(self) -> None:
        lat, h = float(self.latitude), float(self.height)
        if not (math.isfinite(lat) and abs(lat) < math.pi / 2):
            raise InputError(f"Nominal.latitude: need |latitude| < pi/2 rad, got {lat!r}")
        if not math.isfinite(h) or h <= -1e6:
            raise InputError(f"Nominal.height: need a finite height > -1e6 m, got {h!r}")
        object.__setattr__(self, "latitude", lat)
        object.__setattr__(self, "height", h)
        v = _vec3("v_n", np.zeros(3) if self.v_n is None else self.v_n)
        C = np.eye(3) if self.C_nb is None else np.array(self.C_nb, dtype=float)
        if C.shape != (3, 3) or not np.all(np.isfinite(C)):
            raise InputError("Nominal.C_nb: expected a finite 3x3 matrix")
        if np.max(np.abs(C.T @ C - np.eye(3))) > 1e-6 or np.linalg.det(C) < 0.0:
            raise InputError("Nominal.C_nb: not a rotation matrix (orthonormal, det +1)")
        C.flags.writeable = False
        if self.gravity is None:
            g = normal_gravity(lat, h)
        else:
            g = float(self.gravity)
            if not (math.isfinite(g) and g > 0.0):
                raise InputError(f"Nominal.gravity: need a finite value > 0 m/s^2, got {g!r}")
        object.__setattr__(self, "gravity", g)
        s, c, _, _, rmh, rnh, _ = _earth(lat, h)
        w_ie = OMEGA_EARTH * np.array([c, 0.0, -s])
        w_en = np.array([v[1] / rnh, -v[0] / rmh, -v[1] * s / c / rnh])
        f_n = np.cross(2.0 * w_ie + w_en, v) - np.array([0.0, 0.0, g])
        f = C.T @ f_n if self.f_b is None else self.f_b
        w = C.T @ (w_ie + w_en) if self.omega_ib_b is None else self.omega_ib_b
        object.__setattr__(self, "v_n", v)
        object.__setattr__(self, "C_nb", C)
        object.__setattr__(self, "f_b", _vec3("f_b", f))
        object.__setattr__(self, "omega_ib_b", _vec3("omega_ib_b", w))


_default_nominal = lru_cache(maxsize=1)(Nominal)


@dataclass(frozen=True)
class _Structure:
    n_core: int
    states: tuple[str, ...]
    noises: tuple[str, ...]
    accel_idx: np.ndarray  # states adding to the accel error, and their axes
    accel_ax: np.ndarray
    gyro_idx: np.ndarray
    gyro_ax: np.ndarray
    decay_idx: np.ndarray  # GM states and their −1/T_c
    decay: np.ndarray
    G0: np.ndarray  # G without the C_nb blocks
    qc: np.ndarray
    p0: np.ndarray
    terms: SensorTerms  # accel, gyro
    warnings: tuple[str, ...]


def _ro(x: Any, dtype: Any = float) -> np.ndarray:
    a = np.array(x, dtype=dtype)
    a.flags.writeable = False
    return a


def check_model_size(terms: SensorTerms, layout: str) -> int:
    """Refuse a model with too many Gauss-Markov terms or error states, before any matrix.

    Parameters
    ----------
    terms : SensorTerms
        Filter terms (accel, gyro) of every axis (:func:`imunoise.noise.discrete.sensor_terms`).
    layout : {"ins15", "ins21"}
        Core layout.

    Returns
    -------
    int
        The number of error states the model gives.

    Raises
    ------
    InputError
        More than :data:`MAX_GM_TERMS_PER_AXIS` GM terms on an axis, or more than
        :data:`MAX_STATES` states in all; the message names the sensor, the count and the
        limit.
    """
    if layout not in LAYOUTS:
        raise InputError(f"layout: expected one of {sorted(LAYOUTS)}, got {layout!r}")
    n = LAYOUTS[layout]
    for ts in terms:
        for ax, t in enumerate(ts):
            gms = t.gauss_markov
            if len(gms) > MAX_GM_TERMS_PER_AXIS:
                raise InputError(f"{t.kind}.gauss_markov: {len(gms)} Gauss-Markov terms on "
                                 f"axis {'xyz'[ax]}, at most {MAX_GM_TERMS_PER_AXIS} per axis")
            first = int(t.random_walk == 0.0 and t.turn_on_bias is None and bool(gms))
            n += len(gms) - first
    if n > MAX_STATES:
        raise InputError(f"model: {n} error states ({layout} with its Gauss-Markov terms), at "
                         f"most {MAX_STATES}")
    return n


@lru_cache(maxsize=64)
def _structure(model: NoiseModel, layout: str, sample_rate: float | None,
               ramp: str) -> _Structure:
    """State/noise layout, Qc, P0 and the constant part of G (module docstring rules)."""
    if layout not in LAYOUTS:
        raise InputError(f"layout: expected one of {sorted(LAYOUTS)}, got {layout!r}")
    terms = sensor_terms(model, sample_rate, ramp)
    check_model_size(terms, layout)  # before any matrix: n² memory
    n_core = LAYOUTS[layout]
    states = [*_CORE15, *(_SF if n_core == 21 else ())]
    qc = [t.white**2 for ts in terms for t in ts]
    p0 = [0.0] * n_core
    warnings: list[str] = []
    cpl: tuple[list[tuple[int, int]], list[tuple[int, int]]] = ([], [])  # (state, axis)
    decay: list[tuple[int, float]] = []  # (GM state, −1/τ_c)
    extra: list[tuple[int, int, int, GaussMarkov]] = []  # (sensor, GM index, axis, GM)
    for si, ts in enumerate(terms):
        for ax, t in enumerate(ts):
            k = 9 + 3 * si + ax
            cpl[si].append((k, ax))
            gms = t.gauss_markov
            first = int(t.random_walk == 0.0 and t.turn_on_bias is None and bool(gms))
            if first:  # the bias state is GM 1
                qc.append(gms[0].q)
                p0[k] = gms[0].sigma**2
                decay.append((k, -1.0 / gms[0].tau_c))
            else:  # random walk (K = 0: random constant)
                qc.append(t.random_walk**2)
                p0[k] = 0.0 if t.turn_on_bias is None else t.turn_on_bias**2
                if t.turn_on_bias is None:
                    what = "random-walk" if t.random_walk > 0.0 else "constant, unexcited"
                    warnings.append(f"{states[k]}: no turn-on bias figure; P0 = 0 ({what} bias "
                                    "state, the filter must set its initial variance)")
            extra += [(si, i, ax, g) for i, g in enumerate(gms) if i >= first]
            warnings += [f"{t.kind} {'xyz'[ax]}: {note}" for note in t.notes]
            if n_core == 21:
                sf = t.scale_factor
                p0[15 + 3 * si + ax] = 0.0 if sf is None else sf**2
                if sf is None:
                    warnings.append(f"{_SF[3 * si + ax]}: no scale-factor figure; P0 = 0")
    qc += [0.0] * (n_core - 15)
    for si, i, ax, g in sorted(extra, key=lambda e: e[:3]):
        k = len(states)
        states.append(f"b{'ag'[si]}_gm{i + 1}_{'xyz'[ax]}")
        qc.append(g.q)
        p0.append(g.sigma**2)
        cpl[si].append((k, ax))
        decay.append((k, -1.0 / g.tau_c))
    n = len(states)
    noises = [f"w{s}_{a}" for s in "ag" for a in "xyz"] + [f"w{s}" for s in states[9:]]
    G0 = np.zeros((n, n - 3))
    G0[9:, 6:] = np.eye(n - 9)  # bias, scale-factor and GM drivers enter their own state
    G0.flags.writeable = False
    (ai, aa), (gi, ga), (di, dv) = (zip(*cpl[0], strict=True), zip(*cpl[1], strict=True),
                                    zip(*decay, strict=True) if decay else ((), ()))
    return _Structure(n_core, tuple(states), tuple(noises), _ro(ai, int), _ro(aa, int),
                      _ro(gi, int), _ro(ga, int), _ro(di, int), _ro(dv), G0, _ro(qc), _ro(p0),
                      terms, tuple(warnings))


def error_dynamics(
    model: NoiseModel,
    layout: str = "ins15",
    nominal: Nominal | None = None,
    *,
    sample_rate: float | None = None,
    ramp: str = "error",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous error dynamics ``δẋ = F δx + G w``, ``E[w(t)w(s)ᵀ] = Qc δ(t − s)``.

    First-order (Groves 2013 §14.2 in NED with metres of position error; Farrell 2008 ch. 11 in
    local-level form): Earth rate, transport rate, Coriolis, specific-force and gravity (incl.
    its latitude and height gradients) couplings. The state and noise layouts are in the module
    docstring; the structure depends only on (model, layout) and is cached, so this is cheap
    enough to call every filter step.

    Parameters
    ----------
    model : NoiseModel
        Sensor error model.
    layout : {"ins15", "ins21"}
        Core state layout.
    nominal : Nominal, optional
        Linearisation point; default ``Nominal()``.
    sample_rate : float, optional
        IMU sample rate, Hz, needed when a quantization term is present.
    ramp : {"error", "ignore"}
        Handling of ramp terms (see :meth:`imunoise.noise.models.AxisNoise.filter_terms`).

    Returns
    -------
    F : numpy.ndarray
        (n, n), 1/s (mixed units per block).
    G : numpy.ndarray
        (n, p).
    Qc : numpy.ndarray
        (p, p) diagonal two-sided PSDs (unit²/Hz of each driver).
    """
    st = _structure(model, layout, sample_rate, ramp)
    F, G = _nav_matrices(st, _default_nominal() if nominal is None else nominal)
    return F, G, np.diag(st.qc)


def _nav_matrices(st: _Structure, nom: Nominal) -> tuple[np.ndarray, np.ndarray]:
    """F and G at ``nom``: F from the compiled :func:`nav_block` and :func:`fill_fns` (the
    same kernels the navigation filter evaluates every covariance step), G from the cached
    structure."""
    n = len(st.states)
    C = np.array(nom.C_nb, dtype=np.float64)
    f_b = np.array(nom.f_b, dtype=np.float64)
    w_b = np.array(nom.omega_ib_b, dtype=np.float64)
    F9 = np.empty((9, 9))
    nav_block(nom.latitude, nom.height, np.array(nom.v_n, dtype=np.float64), C, f_b,
              OMEGA_EARTH, F9)
    Fns = np.empty((9, n - 9))
    s0 = 15 if st.n_core == 21 else -1
    fill_fns(C, f_b, w_b, np.array(st.accel_idx, dtype=np.int64),
             np.array(st.accel_ax, dtype=np.int64), np.array(st.gyro_idx, dtype=np.int64),
             np.array(st.gyro_ax, dtype=np.int64), s0, s0 + 3 if s0 >= 0 else -1, Fns)
    F = np.zeros((n, n))
    F[:9, :9] = F9
    F[:9, 9:] = Fns
    F[st.decay_idx, st.decay_idx] = st.decay
    G = st.G0.copy()
    G[3:6, 0:3] = C
    G[6:9, 3:6] = C
    return F, G


# --------------------------------------------------------------------------- compiled F


@njit(cache=True)
def nav_block(lat: float, h: float, v: np.ndarray, C: np.ndarray, f_b: np.ndarray, W: float,
              F9: np.ndarray) -> None:  # pragma: no cover - compiled
    """Fill F9 (9, 9) with the navigation block of F (δr, δv, δψ rows and columns).

    Parameters
    ----------
    lat, h : float
        Nominal geodetic latitude (rad) and ellipsoidal height (m).
    v : (3,) m/s
        Nominal velocity w.r.t. the Earth, NED.
    C : (3, 3)
        Nominal C_nb (body FRD → NED).
    f_b : (3,) m/s²
        Specific force, body FRD.
    W : float
        Earth rate, rad/s (0: no Earth rotation).
    F9 : (9, 9)
        Output, 1/s (mixed units per block: δr in m, δv in m/s, δψ in rad).

    Derivation (first order, errors estimated − true): with δN = (R_M+h)δL, δE = (R_N+h)cosL δλ,
    δD = −δh, differentiating L̇ = v_N/(R_M+h), λ̇ = v_E/((R_N+h)cos L), ḣ = −v_D gives F_rr
    (the dR_M/dL terms cancel, dR_N/dL ones remain); ``v̇ = C f − (2ω_ie + ω_en) × v + g`` gives
    ``δv̇ = −[(C f)×]δψ + C δf + v × (2δω_ie + δω_en) − (2ω_ie + ω_en) × δv + δg``, and
    ``Ĉ = (I + [δψ×])C`` with ``Ċ = C[ω_ib×] − [ω_in×]C`` gives
    ``δψ̇ = −ω_in × δψ + C δω_ib − δω_in`` (cf. Groves 2013 §14.2, there with curvilinear
    position). Radii and the normal-gravity gradients are :mod:`imunoise.geo.kernels`'s.
    ``tests/unit/nav/test_error_model.py`` checks every entry against a finite-difference
    Jacobian of the nonlinear mechanisation.
    """
    vn, ve, vd = v[0], v[1], v[2]
    s, c = math.sin(lat), math.cos(lat)
    d = 1.0 - WGS84_E2 * s * s
    rm, rn = radii(lat)
    rmh, rnh = rm + h, rn + h
    t = s / c
    drn = rn * WGS84_E2 * s * c / d  # dR_N/dL
    drm = 3.0 * rm * WGS84_E2 * s * c / d  # dR_M/dL
    _, dg_dlat, dg_dh = gravity_and_gradient(lat, h)
    # ∂ω/∂δr (metres: δL = δN/(R_M+h), δh = −δD); only the δN and δD columns are non-zero.
    ie0, ie2 = -W * s / rmh, -W * c / rmh  # ω_ie: N and D components of the δN column
    x0 = -ve * drn / (rnh * rnh * rmh)  # ω_en, δN column
    y0 = vn * drm / rmh**3
    z0 = -ve * (1.0 / (c * c * rnh) - t * drn / (rnh * rnh)) / rmh
    x2, y2, z2 = ve / rnh**2, -vn / rmh**2, -ve * t / rnh**2  # ω_en, δD column
    a0, a1, a2 = 2.0 * ie0 + x0, y0, 2.0 * ie2 + z0  # 2δω_ie + δω_en, δN column
    # rows 3-5 hold v × (a0, a1, a2), v × (x2, y2, z2) and [v×]∂ω_en/∂v − [(2ω_ie + ω_en)×]
    wx, wy, wz = 2.0 * W * c + ve / rnh, -vn / rmh, -2.0 * W * s - ve * t / rnh  # 2ω_ie + ω_en
    ix, iy, iz = W * c + ve / rnh, -vn / rmh, -W * s - ve * t / rnh  # ω_in
    f0 = C[0, 0] * f_b[0] + C[0, 1] * f_b[1] + C[0, 2] * f_b[2]
    f1 = C[1, 0] * f_b[0] + C[1, 1] * f_b[1] + C[1, 2] * f_b[2]
    f2 = C[2, 0] * f_b[0] + C[2, 1] * f_b[1] + C[2, 2] * f_b[2]
    k = drn / (rnh * rmh)
    F9[:, :] = 0.0
    F9[0, 0], F9[0, 2], F9[0, 3] = -vd / rmh, vn / rmh, 1.0
    F9[1, 0] = t * ve / rmh - k * ve
    F9[1, 1] = -vd / rnh - t * vn / rmh + k * vn
    F9[1, 2], F9[1, 4] = ve / rnh, 1.0
    F9[2, 5] = 1.0
    F9[3, 0], F9[3, 2] = ve * a2 - vd * a1, ve * z2 - vd * y2
    F9[3, 3], F9[3, 4], F9[3, 5] = vd / rmh, -ve * t / rnh + wz, -wy
    F9[3, 7], F9[3, 8] = f2, -f1
    F9[4, 0], F9[4, 2] = vd * a0 - vn * a2, vd * x2 - vn * z2
    F9[4, 3], F9[4, 4], F9[4, 5] = -wz, (vd + vn * t) / rnh, wx
    F9[4, 6], F9[4, 8] = -f2, f0
    F9[5, 0], F9[5, 2] = vn * a1 - ve * a0 + dg_dlat / rmh, vn * y2 - ve * x2 - dg_dh
    F9[5, 3], F9[5, 4] = -vn / rmh + wy, -ve / rnh - wx
    F9[5, 6], F9[5, 7] = f1, -f0
    F9[6, 0], F9[6, 2], F9[6, 4], F9[6, 7], F9[6, 8] = -(ie0 + x0), -x2, -1.0 / rnh, iz, -iy
    F9[7, 0], F9[7, 2], F9[7, 3], F9[7, 6], F9[7, 8] = -y0, -y2, 1.0 / rmh, -iz, ix
    F9[8, 0], F9[8, 2], F9[8, 4], F9[8, 6], F9[8, 7] = -(ie2 + z0), -z2, t / rnh, iy, -ix


@njit(cache=True)
def fill_fns(C: np.ndarray, f_b: np.ndarray, w_ib: np.ndarray, aidx: np.ndarray,
             aax: np.ndarray, gidx: np.ndarray, gax: np.ndarray, sa0: int, sg0: int,
             Fns: np.ndarray) -> None:  # pragma: no cover - compiled
    """Fill Fns (9, n − 9): δv̇ = C δf, δψ̇ = C δω through the sensor-error states.

    ``aidx``/``aax`` (``gidx``/``gax``): the states adding to the accel (gyro) error and their
    body axes; ``sa0``/``sg0``: the first accel/gyro scale-factor state (−1: none), whose
    columns are ``C diag(f_b)`` and ``C diag(ω_ib)`` (``f_b`` m/s², ``w_ib`` rad/s, body FRD).
    """
    Fns[:, :] = 0.0
    for j in range(aidx.shape[0]):
        for i in range(3):
            Fns[3 + i, aidx[j] - 9] += C[i, aax[j]]
    for j in range(gidx.shape[0]):
        for i in range(3):
            Fns[6 + i, gidx[j] - 9] += C[i, gax[j]]
    if sa0 >= 0:
        for i in range(3):
            for a in range(3):
                Fns[3 + i, sa0 - 9 + a] = C[i, a] * f_b[a]
    if sg0 >= 0:
        for i in range(3):
            for a in range(3):
                Fns[6 + i, sg0 - 9 + a] = C[i, a] * w_ib[a]


@dataclass(frozen=True)
class ErrorStateModel(JsonMixin):
    """Continuous and discrete error-state model (see the module docstring for conventions).

    Attributes
    ----------
    layout, dt : str, float
        ``"ins15"`` or ``"ins21"``; discretisation step, s.
    states, noises : tuple of str
        Names of the n states and the p noise drivers.
    F, G, Qc : numpy.ndarray
        (n, n), (n, p), (p, p) continuous model (SI; Qc two-sided PSDs).
    Phi, Qd, P0 : numpy.ndarray
        (n, n) transition, process-noise covariance over dt, diagonal initial covariance.
    sensors, nominal : SensorDiscrete, Nominal
        Per-axis discrete noise figures at dt; linearisation point.
    method, warnings, source : str, tuple of str, str
        Discretisation (:func:`discretize`); P0 entries left 0 and approximations made;
        ``NoiseModel.source``.
    """

    layout: str
    dt: float
    states: tuple[str, ...]
    noises: tuple[str, ...]
    F: np.ndarray
    G: np.ndarray
    Qc: np.ndarray
    Phi: np.ndarray
    Qd: np.ndarray
    P0: np.ndarray
    sensors: SensorDiscrete
    nominal: Nominal
    method: str = "van_loan"
    warnings: tuple[str, ...] = field(default=())
    source: str = ""

    def index(self, name: str) -> int:
        """Position of state ``name`` (InputError if unknown)."""
        try:
            return self.states.index(name)
        except ValueError:
            raise InputError(f"state: unknown name {name!r}") from None


def build(
    model: NoiseModel,
    layout: str = "ins15",
    dt: float = 0.01,
    nominal: Nominal | None = None,
    *,
    sample_rate: float | None = None,
    method: str = "van_loan",
    ramp: str = "error",
) -> ErrorStateModel:
    """Error-state model of ``model`` in ``layout``, discretised over ``dt`` seconds.

    Parameters
    ----------
    model : NoiseModel
        Sensor error model (SI).
    layout : {"ins15", "ins21"}
        Core layout; GM states are appended (module docstring).
    dt : float
        Discretisation step, s (default 0.01).
    nominal : Nominal, optional
        Linearisation point (default static, level, 45° N, h = 0).
    sample_rate : float, optional
        IMU sample rate for the quantization equivalent, Hz; default 1/dt.
    method : {"van_loan", "first_order", "trapezoidal"}
        Discretisation (:func:`discretize`).
    ramp : {"error", "ignore"}
        Handling of ramp terms.
    """
    if not isinstance(model, NoiseModel):
        raise InputError(f"model: expected a NoiseModel, got {type(model).__name__}")
    dtf = check_dt(dt)
    st = _structure(model, layout, 1.0 / dtf if sample_rate is None else sample_rate, ramp)
    nom = _default_nominal() if nominal is None else nominal
    F, G = _nav_matrices(st, nom)
    Qc = np.diag(st.qc)
    Phi, Qd = discretize(F, G, Qc, dtf, method)
    P0 = np.diag(st.p0)
    for a in (F, G, Qc, Phi, Qd, P0):
        a.flags.writeable = False
    return ErrorStateModel(layout, dtf, st.states, st.noises, F, G, Qc, Phi, Qd, P0,
                           sensors=sensor_discrete(model, st.terms, dtf), nominal=nom,
                           method=method,
                           warnings=st.warnings, source=model.source)
