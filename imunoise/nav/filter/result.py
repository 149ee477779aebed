"""Result containers of the navigation filter and its NEES helper (see :mod:`.ekf`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from imunoise.errors import InputError
from imunoise.geo import attitude
from imunoise.nav import evaluate as _evaluate
from imunoise.nav.filter.dynamics import (
    S_ACCEPTED,
    S_DOWNWEIGHTED,
    S_NUMERICAL,
    S_RECOVERED,
    S_REJECTED,
)
from imunoise.nav.measurements.registry import BUILTIN
from imunoise.serialize import jsonable

__all__ = ["KINDS", "MONITOR_MIN_SAMPLES", "RECOVERY_LIMIT", "RECOVERY_SPAN", "STREAK_INVALID",
           "ConsistencyMonitor", "MeasurementStats", "NavResult", "build_result", "consistency",
           "nees"]

#: The built-in measurement kinds, in the order of their codes in the update log (units
#: registered with :func:`imunoise.nav.measurements.register` follow them in ``stats``).
KINDS: tuple[str, ...] = tuple(u.name for u in BUILTIN)


@dataclass(frozen=True)
class MeasurementStats:
    """Update statistics of one measurement kind.

    ``nis_mean`` is the mean NIS of all gated updates (accepted and rejected); for a consistent
    filter its expectation is ``dof``. ``n_accepted`` counts the updates applied after the
    gate, ``n_downweighted`` of them with R inflated by the robust weighting;
    ``n_recoveries`` the covariance recoveries after a rejection streak (each applied its
    innovation, not counted as accepted nor as rejected).
    """

    kind: str
    dof: int
    n_accepted: int
    n_rejected: int
    n_numerical: int
    n_skipped: int
    nis_mean: float
    n_downweighted: int = 0
    n_recoveries: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        d: dict[str, Any] = jsonable(self)
        if not math.isfinite(self.nis_mean):
            d["nis_mean"] = None
        return d


def _ro(a: Any) -> Any:
    if isinstance(a, np.ndarray):
        a.flags.writeable = False
    return a


@dataclass(frozen=True)
class NavResult:
    """Filter output at the N_out output epochs (read-only arrays; NED/FRD unless stated).

    Attributes
    ----------
    time : (N_out,) s
    lla : (N_out, 3)
        IMU point [lat rad, lon rad, h m].
    v_ned : (N_out, 3) m/s
    rpy : (N_out, 3) rad
        NED/FRD roll, pitch, yaw, ``C_nb = Rz(yaw) Ry(pitch) Rx(roll)``.
    sigma_pos, sigma_vel, sigma_att : (N_out, 3)
        1σ of δr (N, E, D m), δv (m/s), δψ (N, E, D rad: tilts and heading).
    P_pos, P_vel, P_att : (N_out, 3, 3)
        The covariance blocks of δr, δv, δψ (for NEES, :func:`nees`).
    b_a, b_g : (N_out, 3)
        Estimated total accel (m/s²) and gyro (rad/s) bias removed from the raw samples (bias
        state plus GM states), INPUT body frame; ``sigma_b_a``, ``sigma_b_g`` their 1σ.
    s_a, s_g : (N_out, 3) or None
        Scale-factor estimates ("ins21"), ``sigma_s_a``, ``sigma_s_g`` their 1σ.
    wheel_scale : (N_out, k) or None
        Tyre-radius scale estimates ε of ``wheel_scale_states``; ``sigma_wheel_scale``.
    heading_valid, static : (N_out,) bool
        Heading initialised; static detected at the epoch.
    P_diag : (N_out, n)
        Diagonal of P (all states, names in ``states``).
    states : tuple of str
    stats : tuple of MeasurementStats
        One per registered measurement kind: those of :data:`KINDS`, then any registered
        with :func:`imunoise.nav.measurements.register`.
    update_time, update_kind, update_nis, update_dof, update_status : (U,)
        The log of every gated update: time (s), kind (index into ``stats``; for the
        built-ins into :data:`KINDS`), NIS (of the innovation as predicted, before any
        weighting), dimension (rows), status (1 accepted, 0 rejected by the gate, −1 S not
        positive definite, 2 accepted with R inflated by the robust weighting, 3 a covariance
        recovery after a rejection streak, the innovation then applied).
    update_scale : (U,)
        The R factor NIS/h of a down-weighted update (status 2), the covariance inflation
        factor λ of a recovery (status 3), 1 otherwise.
    valid : (N_out,) bool
        The solution is consistent with its covariance at the epoch: the heading is
        initialised, no monitored kind (GNSS position) has its window median NIS above
        ``NavConfig.consistency_nis_ratio`` times its expectation, none is in a streak of
        ≥ :data:`STREAK_INVALID` rejections, and the horizontal 1σ is at most
        ``NavConfig.sigma_pos_limit`` (module docstring of :mod:`.ekf`).
    consistent : bool
        The verdict of the run: False when the window median NIS of a monitored kind ever
        exceeded the limit, or when it needed :data:`RECOVERY_LIMIT` recoveries within
        ``RECOVERY_SPAN`` windows (the solution diverged from its covariance).
    failure_reason : str or None
        Why the verdict is False (kind, factor, window, time), None when consistent.
    init_method : str
        "given", "static_gyrocompass" or "static_gnss_heading".
    init_time : float
        Time of the initial epoch, s.
    heading_time : float or None
        Time of the GNSS-course heading reset, s (None: not needed or never reached).
    static_detector : str
        "wheels" or "imu".
    warnings : tuple of str
    layout, body_frame : str
    gnss_error, sigma_gnss_error : (N_out, 3) or None
        With ``NavConfig.gnss_error_tau_s > 0``: the estimated time-correlated GNSS position
        error ê_g (fix − true antenna, NED m; states ``eg_n``, ``eg_e``, ``eg_d``) and its 1σ;
        ``P_gnss_error`` (N_out, 3, 3) its covariance block. None without the states.
    """

    time: np.ndarray
    lla: np.ndarray
    v_ned: np.ndarray
    rpy: np.ndarray
    sigma_pos: np.ndarray
    sigma_vel: np.ndarray
    sigma_att: np.ndarray
    P_pos: np.ndarray
    P_vel: np.ndarray
    P_att: np.ndarray
    b_a: np.ndarray
    b_g: np.ndarray
    sigma_b_a: np.ndarray
    sigma_b_g: np.ndarray
    s_a: np.ndarray | None
    s_g: np.ndarray | None
    sigma_s_a: np.ndarray | None
    sigma_s_g: np.ndarray | None
    wheel_scale: np.ndarray | None
    sigma_wheel_scale: np.ndarray | None
    wheel_scale_states: tuple[str, ...]
    heading_valid: np.ndarray
    static: np.ndarray
    P_diag: np.ndarray
    states: tuple[str, ...]
    stats: tuple[MeasurementStats, ...]
    update_time: np.ndarray
    update_kind: np.ndarray
    update_nis: np.ndarray
    update_dof: np.ndarray
    update_status: np.ndarray
    init_method: str
    init_time: float
    heading_time: float | None
    static_detector: str
    warnings: tuple[str, ...] = field(default=())
    layout: str = "ins15"
    body_frame: str = "flu"
    gnss_error: np.ndarray | None = None
    sigma_gnss_error: np.ndarray | None = None
    P_gnss_error: np.ndarray | None = None
    update_scale: np.ndarray | None = None
    valid: np.ndarray | None = None
    consistent: bool = True
    failure_reason: str | None = None

    def __post_init__(self) -> None:
        for f in self.__dataclass_fields__:
            _ro(getattr(self, f))

    @property
    def n(self) -> int:
        """Number of output epochs."""
        return int(self.time.size)

    def stat(self, kind: str) -> MeasurementStats:
        """The statistics of one measurement kind (InputError if unknown)."""
        for s in self.stats:
            if s.kind == kind:
                return s
        raise InputError(f"kind: expected one of {tuple(s.kind for s in self.stats)}, got "
                         f"{kind!r}")

    def to_dict(self) -> dict[str, Any]:
        """Summary (no time series), JSON-ready: init, statistics, final state and σ."""
        last = -1
        final: dict[str, Any] = {
            "lla": self.lla[last].tolist(), "v_ned": self.v_ned[last].tolist(),
            "rpy": self.rpy[last].tolist(), "sigma_pos": self.sigma_pos[last].tolist(),
            "sigma_vel": self.sigma_vel[last].tolist(),
            "sigma_att": self.sigma_att[last].tolist(), "b_a": self.b_a[last].tolist(),
            "b_g": self.b_g[last].tolist()}
        if self.gnss_error is not None and self.sigma_gnss_error is not None:
            final["gnss_error"] = self.gnss_error[last].tolist()
            final["sigma_gnss_error"] = self.sigma_gnss_error[last].tolist()
        return {
            "n_epochs": self.n, "t0_s": float(self.time[0]), "t1_s": float(self.time[last]),
            "layout": self.layout, "body_frame": self.body_frame, "states": list(self.states),
            "init_method": self.init_method, "init_time_s": self.init_time,
            "heading_time_s": self.heading_time, "static_detector": self.static_detector,
            "stats": [s.to_dict() for s in self.stats], "warnings": list(self.warnings),
            "final": final, "consistent": self.consistent,
            "failure_reason": self.failure_reason,
            "valid_fraction": (None if self.valid is None or not self.valid.size
                               else float(np.mean(self.valid))),
        }



#: Consecutive gate rejections of a monitored kind from which its epochs are invalid.
STREAK_INVALID = 3
#: Fewest samples of a monitored kind in the window for the NIS test to judge.
MONITOR_MIN_SAMPLES = 10
#: Recoveries of one monitored kind within ``RECOVERY_SPAN`` windows that fail the verdict.
RECOVERY_LIMIT = 3
#: The span of that count, in units of ``NavConfig.consistency_window_s``.
RECOVERY_SPAN = 5.0
#: Names of the monitored built-in kinds in the verdict.
_LABELS = {"gnss_pos": "GNSS position", "gnss_vel": "GNSS velocity"}
#: Most recovery lines in ``NavResult.warnings`` (a summary line follows).
_MAX_RECOVERY_NOTES = 10


def consistency(out_t: np.ndarray, l_t: np.ndarray, l_kind: np.ndarray, l_nis: np.ndarray,
                l_dof: np.ndarray, l_st: np.ndarray, kinds: tuple[tuple[str, int], ...],
                monitor: tuple[bool, ...], window_s: float,
                ratio_limit: float) -> tuple[np.ndarray, str | None]:
    """Per-epoch NIS consistency of the monitored kinds, and the first failure.

    For every update j of a monitored kind, the window statistic is the median over its
    updates in ``(t_j − window_s, t_j]`` of ``NIS / med χ²_m`` (the innovations' variance in
    units of their predicted variance S; 1 for a consistent filter, robust to a burst of
    outliers shorter than half the window), judged when the window holds at least
    :data:`MONITOR_MIN_SAMPLES` updates; an output epoch (``out_t``, s) takes the state of the
    latest update at or before it (not older than the window), and is also flagged while a
    streak of :data:`STREAK_INVALID` or more rejections is in progress. The run also fails
    when one monitored kind needed :data:`RECOVERY_LIMIT` covariance recoveries within
    ``RECOVERY_SPAN × window_s`` (a consistent filter needs none; one may be a disturbance,
    repeated ones mean the solution keeps leaving its covariance, e.g. a wrong IMU axis that
    diverges in every turn while the window median stays moderate).
    The whole log at once through :class:`ConsistencyMonitor` (which the filter feeds chunk
    by chunk).

    Returns
    -------
    ok : (N_out,) bool
        False where a monitored kind fails either test.
    reason : str or None
        The first NIS failure (kind, factor, window, time), None if the statistic never
        exceeded ``ratio_limit``.
    """
    mon = ConsistencyMonitor(kinds, monitor, window_s, ratio_limit)
    mon.add(l_t, l_kind, l_nis, l_dof, l_st)
    return mon.ok_at(out_t), mon.reason


class _KindTrack:
    """What :class:`ConsistencyMonitor` keeps of one monitored kind."""

    def __init__(self) -> None:
        self.t = np.empty(0)
        self.ratio = np.empty(0)
        self.bad = np.empty(0, dtype=bool)
        self.run = np.empty(0, dtype=np.int64)
        self.nis = np.empty(0)
        self.streak = 0
        self.t_rec: list[float] = []
        self.nis_rec: list[float] = []
        self.first_bad: tuple[float, float] | None = None  # (time, worst so far)
        self.worst = 0.0


class ConsistencyMonitor:
    """The consistency test of :func:`consistency`, fed with the update log chunk by chunk.

    :meth:`add` takes the next log entries (in time order), :meth:`ok_at` the validity of
    output epochs up to the last entry added (causal: it uses only updates at or before
    each epoch), :attr:`reason` the first failure so far. It keeps the window statistic of
    every monitored update (small: one entry per measurement).
    """

    def __init__(self, kinds: tuple[tuple[str, int], ...], monitor: tuple[bool, ...],
                 window_s: float, ratio_limit: float) -> None:
        self.kinds = kinds
        self.window_s = float(window_s)
        self.ratio_limit = float(ratio_limit)
        self.tracks = {u: _KindTrack() for u in range(len(kinds))
                       if u < len(monitor) and monitor[u]}
        self._nis_first: dict[int, tuple[float, str]] = {}
        self._rec_first: dict[int, tuple[float, str]] = {}

    def add(self, l_t: np.ndarray, l_kind: np.ndarray, l_nis: np.ndarray, l_dof: np.ndarray,
            l_st: np.ndarray, *_: Any) -> None:
        """Add the next update-log entries (time, kind, NIS, rows, status)."""
        from imunoise.stats import chi2

        for u, tr in self.tracks.items():
            sel = (l_kind == u) & (l_st != S_NUMERICAL)
            if not np.any(sel):
                continue
            t_new, st = l_t[sel], l_st[sel]
            r_new = l_nis[sel] / chi2.median(l_dof[sel].astype(float))
            n_old = tr.t.size
            tr.t = np.concatenate([tr.t, t_new])
            tr.ratio = np.concatenate([tr.ratio, r_new])
            tr.nis = np.concatenate([tr.nis, l_nis[sel]])
            t, ratio = tr.t, tr.ratio
            idx = np.arange(n_old, t.size)
            lo = np.searchsorted(t, t_new - self.window_s, side="right")
            wmed = np.array([np.median(ratio[a:i + 1]) for a, i in zip(lo, idx, strict=True)])
            bad = (wmed > self.ratio_limit) & (idx + 1 - lo >= MONITOR_MIN_SAMPLES)
            run = np.zeros(t_new.size, dtype=np.int64)
            c = tr.streak
            for i, s_ in enumerate(st):
                c = c + 1 if s_ == S_REJECTED else 0
                run[i] = c
            tr.streak = c
            tr.bad = np.concatenate([tr.bad, bad])
            tr.run = np.concatenate([tr.run, run])
            label = _LABELS.get(self.kinds[u][0], self.kinds[u][0])
            if np.any(bad):
                worst = float(np.max(wmed[bad]))
                if tr.first_bad is None:
                    tr.first_bad = (float(t_new[int(np.argmax(bad))]), worst)
                tr.worst = max(tr.worst, worst)
                t0 = tr.first_bad[0]
                self._nis_first[u] = (t0, f"{label} innovations {tr.worst:.0f}x their predicted "
                                          f"variance (median NIS over the last "
                                          f"{self.window_s:g} s, limit {self.ratio_limit:g}x; "
                                          f"from t = {t0:.0f} s): the solution diverged")
            rec = st == S_RECOVERED
            if u not in self._rec_first and np.any(rec):
                tr.t_rec += t_new[rec].tolist()
                tr.nis_rec += l_nis[sel][rec].tolist()
                nr = RECOVERY_LIMIT
                tt = np.array(tr.t_rec)
                if tt.size >= nr:
                    hit = np.flatnonzero(tt[nr - 1:] - tt[:tt.size - nr + 1]
                                         <= RECOVERY_SPAN * self.window_s)
                    if hit.size:
                        a = int(hit[0])
                        nmax = float(np.max(tr.nis_rec[a:a + nr]))
                        msg = (f"{label} innovations left their predicted variance {nr} times "
                               f"within {tt[a + nr - 1] - tt[a]:.0f} s (covariance recoveries "
                               f"at t = " + ", ".join(f"{x:.0f}" for x in tt[a:a + nr])
                               + f" s, NIS up to {nmax:.3g}): the solution diverged "
                               f"repeatedly")
                        self._rec_first[u] = (float(tt[a + nr - 1]), msg)

    def ok_at(self, out_t: np.ndarray) -> np.ndarray:
        """(N_out,) bool: the output epochs ``out_t`` (s) that no monitored kind flags."""
        ok = np.ones(out_t.size, dtype=bool)
        for tr in self.tracks.values():
            if tr.t.size == 0:
                continue
            idx = np.searchsorted(tr.t, out_t, side="right") - 1
            fresh = (idx >= 0) & (out_t - tr.t[np.maximum(idx, 0)] <= self.window_s)
            ii = np.maximum(idx, 0)
            ok &= ~(fresh & (tr.bad[ii] | (tr.run[ii] >= STREAK_INVALID)))
        return ok

    @property
    def reason(self) -> str | None:
        """The earliest failure so far (NIS window or repeated recoveries), None if none."""
        cands = [*self._nis_first.values(), *self._rec_first.values()]
        return min(cands, key=lambda c: c[0])[1] if cands else None


def build_result(out: tuple[Any, ...], lay: Any, cfg: Any, Tb: np.ndarray, init: Any,
                 detector: str, notes: list[str], kinds: tuple[tuple[str, int], ...],
                 monitor: ConsistencyMonitor, t_init: float | None = None,
                 before: tuple[int, int] = (0, 0)) -> NavResult:
    """The NavResult of the compiled loop's output ``out`` (private to
    :mod:`.session`): output epochs of one chunk, the update log of the run so far.

    ``kinds``: (name, nominal dof) of every registered unit, in kind-code order; ``monitor``:
    the consistency test, fed with the log up to the end of the chunk; ``t_init`` the
    initial epoch (s); ``before``: invalid and all output epochs of the earlier chunks (for
    the run's note).
    """
    (o_t, o_nav, o_sens, o_pd, o_blk, o_bvar, o_flag, l_t, l_kind, l_nis, l_dof, l_st, l_w,
     skipped, t_head) = out
    stats = []
    rec_notes: list[str] = []
    n_rec_total = 0
    for i, (kind, dof0) in enumerate(kinds):
        sel = l_kind == i
        nis = l_nis[sel & (l_st != S_NUMERICAL)]
        dof = int(l_dof[sel][0]) if np.any(sel) else dof0
        n_dw = int(np.sum(l_st[sel] == S_DOWNWEIGHTED))
        rec = np.flatnonzero(sel & (l_st == S_RECOVERED))
        stats.append(MeasurementStats(
            kind, dof, int(np.sum(l_st[sel] == S_ACCEPTED)) + n_dw,
            int(np.sum(l_st[sel] == S_REJECTED)), int(np.sum(l_st[sel] == S_NUMERICAL)),
            int(skipped[i]), float(np.mean(nis)) if nis.size else math.nan, n_dw, rec.size))
        if stats[-1].n_rejected:
            notes.append(f"{kind}: {stats[-1].n_rejected} of {int(np.sum(sel))} updates "
                         f"rejected by the chi-square gate (alpha {cfg.gating_alpha:g})")
        if n_dw:
            notes.append(f"{kind}: {n_dw} updates down-weighted (R x NIS/h, Huber point alpha "
                         f"{cfg.huber_alpha:g})")
        for j in rec:
            n_rec_total += 1
            if len(rec_notes) < _MAX_RECOVERY_NOTES:
                rec_notes.append(f"{kind}: recovery at t = {l_t[j]:.2f} s after "
                                 f"{cfg.reject_streak} consecutive rejections (NIS "
                                 f"{l_nis[j]:.3g}; covariance inflated x{l_w[j]:.3g})")
    notes += rec_notes
    if n_rec_total > len(rec_notes):
        notes.append(f"recoveries: {n_rec_total} in all ({n_rec_total - len(rec_notes)} more "
                     f"not listed)")
    q = o_nav[:, 6:10] / np.linalg.norm(o_nav[:, 6:10], axis=1, keepdims=True)
    ns = lay.n - 9
    ba = np.zeros((o_t.size, 3))
    bg = np.zeros((o_t.size, 3))
    for k, ax in zip(lay.aidx, lay.aax, strict=True):
        ba[:, ax] += o_sens[:, k - 9]
    for k, ax in zip(lay.gidx, lay.gax, strict=True):
        bg[:, ax] += o_sens[:, k - 9]
    sd = np.sqrt(np.maximum(o_pd, 0.0))
    sa = sg = ssa = ssg = None
    if lay.sa0 >= 0:
        sa, sg = o_sens[:, lay.sa0 - 9:lay.sa0 - 6], o_sens[:, lay.sg0 - 9:lay.sg0 - 6]
        ssa, ssg = sd[:, lay.sa0:lay.sa0 + 3], sd[:, lay.sg0:lay.sg0 + 3]
    widx = [k for k in range(ns) if lay.skind[k] == 2]
    ws = o_sens[:, widx] if widx else None
    sws = sd[:, [9 + k for k in widx]] if widx else None
    sb = np.sqrt(np.maximum(o_bvar, 0.0))
    ge = sge = pge = None
    if lay.g0 >= 0:
        ge, sge = o_sens[:, lay.g0 - 9:lay.g0 - 6], sd[:, lay.g0:lay.g0 + 3]
        pge = o_blk[:, 3]
    heading_valid = (o_flag & 1) != 0
    ok, reason = monitor.ok_at(o_t), monitor.reason
    sig_h = np.hypot(sd[:, 0], sd[:, 1])
    valid = heading_valid & ok & (sig_h <= cfg.sigma_pos_limit)
    n_bad, n_all = before[0] + int(np.sum(~valid)), before[1] + valid.size
    if n_bad:
        notes.append(f"valid: {n_bad} of {n_all} output epochs flagged "
                     f"invalid (heading unknown, inconsistent GNSS innovations, a rejection "
                     f"streak or horizontal sigma > {cfg.sigma_pos_limit:g} m)")
    if reason is not None:
        notes.append(f"inconsistent: {reason}")
    return NavResult(
        time=o_t, lla=o_nav[:, 0:3], v_ned=o_nav[:, 3:6], rpy=attitude.quat_to_rpy(q),
        sigma_pos=sd[:, 0:3], sigma_vel=sd[:, 3:6], sigma_att=sd[:, 6:9],
        P_pos=o_blk[:, 0], P_vel=o_blk[:, 1], P_att=o_blk[:, 2],
        b_a=ba @ Tb.T, b_g=bg @ Tb.T, sigma_b_a=sb[:, 0:3], sigma_b_g=sb[:, 3:6],
        s_a=sa, s_g=sg, sigma_s_a=ssa, sigma_s_g=ssg, wheel_scale=ws, sigma_wheel_scale=sws,
        wheel_scale_states=tuple(lay.states[9 + k] for k in widx),
        heading_valid=heading_valid, static=(o_flag & 2) != 0, P_diag=o_pd,
        states=lay.states, stats=tuple(stats), update_time=l_t, update_kind=l_kind,
        update_nis=l_nis, update_dof=l_dof, update_status=l_st, init_method=init.method,
        init_time=float(o_t[0] if t_init is None else t_init),
        heading_time=None if math.isnan(t_head) else float(t_head),
        static_detector=detector, warnings=tuple(notes), layout=cfg.layout,
        body_frame=cfg.body_frame, gnss_error=ge, sigma_gnss_error=sge, P_gnss_error=pge,
        update_scale=l_w, valid=valid, consistent=reason is None, failure_reason=reason)


def nees(result: NavResult, truth_lla: Any, truth_v_ned: Any, truth_rpy: Any,
         which: str = "pos") -> np.ndarray:
    """Normalised estimation error squared ``eᵀ P⁻¹ e`` (N_out,) of one 3-D error block.

    Parameters
    ----------
    result : NavResult
    truth_lla, truth_v_ned, truth_rpy : (N_out, 3)
        The truth of the IMU point at ``result.time``: [lat rad, lon rad, h m], NED velocity
        (m/s), NED/FRD roll-pitch-yaw (rad). Only the one ``which`` needs is used.
    which : {"pos", "vel", "att"}
        e = δr (NED m, exact through ECEF), δv, or δψ = rotation vector of Ĉ Cᵀ.

    Returns
    -------
    ndarray, (N_out,)
        χ²₃-distributed for a consistent filter; NaN where the block is not positive definite
        (e.g. the heading before it is initialised). The errors and the quadratic form are
        those of :func:`imunoise.nav.evaluate.compare` (:func:`imunoise.nav.evaluate.nees`).
    """
    if not isinstance(result, NavResult):
        raise InputError(f"result: expected a NavResult, got {type(result).__name__}")
    if which not in ("pos", "vel", "att"):
        raise InputError(f"which: expected 'pos', 'vel' or 'att', got {which!r}")
    e = _evaluate.errors(result, truth_lla if which == "pos" else None,
                         truth_v_ned if which == "vel" else None,
                         truth_rpy if which == "att" else None)[which]
    P = {"pos": result.P_pos, "vel": result.P_vel, "att": result.P_att}[which]
    return _evaluate.nees(e, P)
