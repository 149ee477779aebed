"""Rauch-Tung-Striebel smoother over the closed-loop error-state filter (private, :mod:`.session`).

Model (Rauch, Tung & Striebel 1965, *AIAA J.* 3(8); in the error-state, feedback form of
Groves 2013, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation Systems*,
2nd ed., §3.4.2, and Brown & Hwang 2012, *Introduction to Random Signals and Applied Kalman
Filtering*, 4th ed., §6.2):

* The forward filter stores a **node** at every epoch with an update and, in between, at
  covariance steps at least ``NavConfig.smooth_node_s`` apart: the nominal after the
  updates, the summed injected correction δx̂ᵢ, the covariance before (P⁻ᵢ) and after (P⁺ᵢ)
  the updates, and Φᵢ, the product of the covariance steps' transitions since the previous
  node (so P⁻ᵢ = Φᵢ P⁺ᵢ₋₁ Φᵢᵀ + Q, exactly as the filter propagated it).
* With closed-loop feedback the forward error estimate after every update is 0, and the
  error of the nominal before node i's update is eᵢ⁻ = eᵢ⁺ + δx̂ᵢ (error = estimated − true,
  the reset taken as the identity like the filter's). The backward recursion, from the last
  node (x̂ˢ = 0, Pˢ = P⁺):

      Aᵢ = P⁺ᵢ Φᵢ₊₁ᵀ (P⁻ᵢ₊₁)⁻¹,   x̂ˢ⁺ᵢ = Aᵢ (x̂ˢ⁺ᵢ₊₁ + δx̂ᵢ₊₁),
      Pˢᵢ = P⁺ᵢ + Aᵢ (Pˢᵢ₊₁ − P⁻ᵢ₊₁) Aᵢᵀ,

  and the smoothed state at node i is the forward nominal corrected by x̂ˢ⁺ᵢ (the filter's
  :func:`~imunoise.nav.filter.kernels.inject`, vectorised below).
* Between nodes (≤ ``smooth_node_s`` apart, or at most one measurement interval) the error
  of the forward nominal goes from eᵢ⁺ to eᵢ₊₁⁻: the correction is interpolated linearly in
  time from x̂ˢ⁺ᵢ to x̂ˢ⁺ᵢ₊₁ + δx̂ᵢ₊₁, and the smoothed covariance likewise (an
  approximation of the order of the error growth over one node interval).
* Before the heading is known (heading from the GNSS course) the covariance is singular in
  yaw: nodes start at the heading initialisation (an unlinked node), and nothing is smoothed
  across it. A covariance recovery (rejection streak) enters as an inflated P⁻ (A smaller:
  less of the later information flows back, conservative).

Memory is bounded: the nodes (P⁻ and P⁺ as upper triangles, Φ, the nominal and δx̂, about
7.6 kB each for 21 states) and the forward outputs go to temporary files, the backward pass
reads the nodes in blocks from the end, and the smoothed outputs are produced chunk by
chunk in time order.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Iterator
from typing import Any

import numpy as np

from imunoise.geo import earth
from imunoise.nav.filter.result import NavResult, build_result

__all__ = ["NodeStore", "OutputStore", "backward", "smoothed"]

#: Nodes read per block of the backward pass; output epochs per smoothed chunk.
BLOCK = 4096
OUT_CHUNK = 32768


class _Spool:
    """Fixed-width float64 records appended to a temporary file, read back in blocks."""

    def __init__(self, width: int, tmp_dir: str | None, tag: str) -> None:
        self.width = width
        fd, self.path = tempfile.mkstemp(prefix=f"imunoise-{tag}-", suffix=".f64",
                                         dir=tmp_dir)
        self._fh: Any = os.fdopen(fd, "wb")
        self.n = 0

    def append(self, rows: np.ndarray) -> None:
        rows = np.ascontiguousarray(rows, dtype=np.float64).reshape(-1, self.width)
        self._fh.write(rows.tobytes())
        self.n += rows.shape[0]

    def view(self) -> np.ndarray:
        """The records (N, width), memory-mapped read-only."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if self.n == 0:
            return np.zeros((0, self.width))
        return np.memmap(self.path, dtype=np.float64, mode="r", shape=(self.n, self.width))

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        try:
            os.unlink(self.path)
        except OSError:
            pass

    def __del__(self) -> None:
        self.close()


class NodeStore:
    """Smoother nodes of the forward pass (module docstring), on disk.

    Record: ``[t, k, linked, pos(3), v(3), q(4), sens(ns), δx̂(n), triu(P⁻), triu(P⁺),
    Φ(n²)]``.
    """

    def __init__(self, n: int, tmp_dir: str | None = None) -> None:
        self.n = n
        self.iu = np.triu_indices(n)
        self.nt = self.iu[0].size
        self.nf = 11 + (n - 9) + n  # node_f columns of the loop
        self.spool = _Spool(2 + self.nf + 2 * self.nt + n * n, tmp_dir, "nodes")

    def append(self, node_f: np.ndarray, node_i: np.ndarray, node_P: np.ndarray) -> None:
        """Append the loop's node buffers (``node_f`` (m, nf), ``node_i`` (m, 2),
        ``node_P`` (m, 3, n, n): P⁻, P⁺, Φ)."""
        m = node_f.shape[0]
        iu0, iu1 = self.iu
        rec = np.concatenate([node_f[:, :1], node_i.astype(np.float64), node_f[:, 1:],
                              node_P[:, 0][:, iu0, iu1], node_P[:, 1][:, iu0, iu1],
                              node_P[:, 2].reshape(m, -1)], axis=1)
        self.spool.append(rec)

    @property
    def size(self) -> int:
        return self.spool.n

    def unpack(self, rec: np.ndarray) -> dict[str, np.ndarray]:
        """Fields of records ``rec`` (m, width)."""
        n, nt, ns = self.n, self.nt, self.n - 9
        m = rec.shape[0]
        o = 3
        out = {"t": rec[:, 0], "linked": rec[:, 2] != 0.0,
               "nav": rec[:, o:o + 10], "sens": rec[:, o + 10:o + 10 + ns],
               "dx": rec[:, o + 10 + ns:o + 10 + ns + n]}
        o += 10 + ns + n
        Pm = np.zeros((m, n, n))
        Pp = np.zeros((m, n, n))
        iu0, iu1 = self.iu
        Pm[:, iu0, iu1] = rec[:, o:o + nt]
        Pp[:, iu0, iu1] = rec[:, o + nt:o + 2 * nt]
        Pm = Pm + np.triu(Pm, 1).transpose(0, 2, 1)
        Pp = Pp + np.triu(Pp, 1).transpose(0, 2, 1)
        out["Pm"], out["Pp"] = Pm, Pp
        out["Phi"] = rec[:, o + 2 * nt:].reshape(m, n, n)
        return out

    def close(self) -> None:
        self.spool.close()


class OutputStore:
    """The forward pass's raw outputs (the loop's output buffers), on disk."""

    def __init__(self, n: int, tmp_dir: str | None = None) -> None:
        self.n = n
        self.ns = n - 9
        self.spool = _Spool(1 + 10 + self.ns + n + 36 + 6 + 1, tmp_dir, "forward")

    def append(self, out: tuple[np.ndarray, ...], valid: np.ndarray) -> None:
        o_t, o_nav, o_sens, o_pd, o_blk, o_bvar, o_flag = out
        m = o_t.size
        self.spool.append(np.concatenate([o_t[:, None], o_nav, o_sens, o_pd,
                                          o_blk.reshape(m, 36), o_bvar,
                                          o_flag[:, None].astype(np.float64)], axis=1))

    def blocks(self, size: int) -> Iterator[tuple[np.ndarray, ...]]:
        v = self.spool.view()
        n, ns = self.n, self.ns
        for a in range(0, v.shape[0], size):
            r = np.array(v[a:a + size])
            m = r.shape[0]
            o = 11 + ns
            yield (r[:, 0].copy(), r[:, 1:11].copy(), r[:, 11:o].copy(),
                   r[:, o:o + n].copy(), r[:, o + n:o + n + 36].reshape(m, 4, 3, 3).copy(),
                   r[:, o + n + 36:o + n + 42].copy(),
                   r[:, o + n + 42].astype(np.int8))

    def close(self) -> None:
        self.spool.close()


def _blocks_of(P: np.ndarray, lay: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Diagonal (m, n), the 3 × 3 blocks (m, 4, 3, 3) and the bias-variance sums (m, 6) of
    covariances P (m, n, n), as the loop's ``_record`` stores them."""
    m = P.shape[0]
    pd = np.diagonal(P, axis1=1, axis2=2).copy()
    blk = np.zeros((m, 4, 3, 3))
    for b in range(3):
        blk[:, b] = P[:, 3 * b:3 * b + 3, 3 * b:3 * b + 3]
    if lay.g0 >= 0:
        blk[:, 3] = P[:, lay.g0:lay.g0 + 3, lay.g0:lay.g0 + 3]
    bvar = np.zeros((m, 6))
    for idx, ax, off in ((lay.aidx, lay.aax, 0), (lay.gidx, lay.gax, 3)):
        for j, aj in zip(idx, ax, strict=True):
            for k, ak in zip(idx, ax, strict=True):
                if aj == ak:
                    bvar[:, off + aj] += P[:, j, k]
    return pd, blk, bvar


def _solve_A(Pp: np.ndarray, Phi: np.ndarray, Pm: np.ndarray) -> np.ndarray:
    """Aᵢ = P⁺ᵢ Φᵢ₊₁ᵀ (P⁻ᵢ₊₁)⁻¹ for stacks (m, n, n); pseudo-inverse where P⁻ is singular."""
    B = Phi @ Pp  # (P⁻)⁻¹ Φ P⁺ = Aᵀ
    try:
        At = np.linalg.solve(Pm, B)
        if np.all(np.isfinite(At)):
            return np.transpose(At, (0, 2, 1))
    except np.linalg.LinAlgError:
        pass
    At = np.empty_like(B)
    for i in range(B.shape[0]):
        At[i] = np.linalg.pinv(Pm[i], hermitian=True) @ B[i]
    return np.transpose(At, (0, 2, 1))


def backward(nodes: NodeStore, lay: Any, tmp_dir: str | None = None) -> _Spool:
    """The backward pass (module docstring) over the stored nodes, last to first.

    Returns a spool of records ``[t, x̂ˢ⁺(n), x̂ˢ⁺ + δx̂ (n), diag Pˢ (n), blocks (36),
    bias variances (6)]`` in node order (written back to front, then read reversed)."""
    n = nodes.n
    v = nodes.spool.view()
    K = v.shape[0]
    width = 1 + 3 * n + 42
    sp = _Spool(width, tmp_dir, "smoothed")
    sp._fh.close()
    sp._fh = None
    sp.n = K
    out = np.memmap(sp.path, dtype=np.float64, mode="w+", shape=(max(K, 1), width))
    xs = np.zeros(n)
    Ps = np.zeros((n, n))
    nxt: dict[str, np.ndarray] | None = None  # node i + 1 (first of the later block)
    hi = K
    while hi > 0:
        lo = max(0, hi - BLOCK)
        f = nodes.unpack(np.array(v[lo:hi]))
        m = hi - lo
        # A for every node of the block whose successor is linked (successor of the block's
        # last node: the first node of the later block)
        Pm_next = np.concatenate([f["Pm"][1:], nxt["Pm"][:1]]) if nxt else f["Pm"][1:]
        Phi_next = np.concatenate([f["Phi"][1:], nxt["Phi"][:1]]) if nxt else f["Phi"][1:]
        lk_next = (np.concatenate([f["linked"][1:], nxt["linked"][:1]]) if nxt
                   else f["linked"][1:])
        dx_next = np.concatenate([f["dx"][1:], nxt["dx"][:1]]) if nxt else f["dx"][1:]
        mm = Pm_next.shape[0]  # m, or m − 1 for the very last block
        A = _solve_A(f["Pp"][:mm], Phi_next, Pm_next) if mm else np.zeros((0, n, n))
        Pss = np.empty((m, n, n))
        xss = np.empty((m, n))
        for j in range(m - 1, -1, -1):
            if j >= mm:  # the last node of the run
                xs = np.zeros(n)
                Ps = f["Pp"][j].copy()
            elif lk_next[j]:
                xs = A[j] @ (xs + dx_next[j])
                Ps = f["Pp"][j] + A[j] @ (Ps - Pm_next[j]) @ A[j].T
                Ps = 0.5 * (Ps + Ps.T)
            else:  # the successor starts anew (heading initialisation): nothing flows back
                xs = np.zeros(n)
                Ps = f["Pp"][j].copy()
            xss[j] = xs
            Pss[j] = Ps
        pd, blk, bvar = _blocks_of(Pss, lay)
        out[lo:hi] = np.concatenate([f["t"][:, None], xss, xss + f["dx"], pd,
                                     blk.reshape(m, 36), bvar], axis=1)
        nxt = {k: f[k][:1] for k in ("Pm", "Phi", "linked", "dx")}
        hi = lo
    out.flush()
    del out
    return sp


def _correct(nav: np.ndarray, sens: np.ndarray, dx: np.ndarray, lay: Any) -> None:
    """The filter's closed-loop reset (:func:`imunoise.nav.filter.kernels.inject`) for many
    epochs at once, in place: ``nav`` (m, 10) [lat, lon, h, v_n(3), q(4)], ``sens``
    (m, ns), ``dx`` (m, n) the estimated errors."""
    lat, h = nav[:, 0], nav[:, 2]
    rmh = earth.meridian_radius(lat) + h
    rnh = earth.prime_vertical_radius(lat) + h
    nav[:, 0] = lat - dx[:, 0] / rmh
    nav[:, 1] = nav[:, 1] - dx[:, 1] / (rnh * np.cos(lat))
    nav[:, 2] = h + dx[:, 2]
    nav[:, 3:6] -= dx[:, 3:6]
    r = -dx[:, 6:9]
    ang = np.linalg.norm(r, axis=1)
    half = 0.5 * ang
    s = np.where(ang > 1e-12, np.sin(half) / np.where(ang > 0, ang, 1.0), 0.5)
    p0, p1, p2, p3 = np.cos(half), s * r[:, 0], s * r[:, 1], s * r[:, 2]
    q = nav[:, 6:10]
    a0 = p0 * q[:, 0] - p1 * q[:, 1] - p2 * q[:, 2] - p3 * q[:, 3]
    a1 = p0 * q[:, 1] + p1 * q[:, 0] + p2 * q[:, 3] - p3 * q[:, 2]
    a2 = p0 * q[:, 2] - p1 * q[:, 3] + p2 * q[:, 0] + p3 * q[:, 1]
    a3 = p0 * q[:, 3] + p1 * q[:, 2] - p2 * q[:, 1] + p3 * q[:, 0]
    nq = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3) * np.where(a0 < 0.0, -1.0, 1.0)
    nav[:, 6], nav[:, 7], nav[:, 8], nav[:, 9] = a0 / nq, a1 / nq, a2 / nq, a3 / nq
    ns = sens.shape[1]
    fa = 1.0 + sens[:, lay.sa0 - 9:lay.sa0 - 6] if lay.sa0 >= 0 else np.ones((sens.shape[0], 3))
    fg = 1.0 + sens[:, lay.sg0 - 9:lay.sg0 - 6] if lay.sg0 >= 0 else np.ones((sens.shape[0], 3))
    for k in range(ns):
        d = dx[:, 9 + k]
        kind, ax = int(lay.skind[k]), int(lay.sax[k])
        if kind == 0:
            sens[:, k] += fa[:, ax] * d
        elif kind == 1:
            sens[:, k] += fg[:, ax] * d
        else:
            sens[:, k] -= d


def smoothed(last: NavResult, nodes: NodeStore, fwd: OutputStore, lay: Any, cfg: Any,
             Tb: np.ndarray, init: Any, detector: str, notes: list[str],
             kinds: tuple[tuple[str, int], ...], monitor: Any, t_init: float,
             whole: bool) -> Iterator[NavResult]:
    """The smoothed results, chunk by chunk in time order (one result when ``whole``)."""
    n = lay.n
    la = (last.update_time, last.update_kind, last.update_nis, last.update_dof,
          last.update_status, last.update_scale)
    skipped = np.array([s.n_skipped for s in last.stats], dtype=np.int64)
    t_head = math.nan if last.heading_time is None else float(last.heading_time)
    sm = backward(nodes, lay) if nodes.size else None
    n_nodes = nodes.size
    nodes.close()
    sv = sm.view() if sm is not None else np.zeros((0, 1 + 3 * n + 42))
    t_nodes = np.array(sv[:, 0]) if sv.shape[0] else np.zeros(0)
    size = 1 << 62 if whole else OUT_CHUNK
    n_flagged = (0, 0)
    extra = [f"smoother: Rauch-Tung-Striebel over {n_nodes} nodes "
             f"(every update and at least every {float(cfg.smooth_node_s):g} s)"]
    try:
        for o_t, o_nav, o_sens, o_pd, o_blk, o_bvar, o_flag in fwd.blocks(size):
            if t_nodes.size >= 2:
                i = np.searchsorted(t_nodes, o_t, side="right") - 1
                inside = (i >= 0) & (i < t_nodes.size - 1)
                at = (i >= 0) & (t_nodes[np.maximum(i, 0)] == o_t)
                ii = np.clip(i, 0, t_nodes.size - 2)
                t0, t1 = t_nodes[ii], t_nodes[ii + 1]
                w = np.where(inside, (o_t - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)
                w = np.where(at, 0.0, w)[:, None]
                a = np.array(sv[ii])
                b = np.array(sv[ii + 1])
                xa = a[:, 1:1 + n]
                xb = b[:, 1 + n:1 + 2 * n]
                use = (inside | at)[:, None]
                dx = np.where(use, (1.0 - w) * xa + w * xb, 0.0)
                _correct(o_nav, o_sens, dx, lay)
                ca = a[:, 1 + 2 * n:]
                cb = b[:, 1 + 2 * n:]
                cov = (1.0 - w) * ca + w * cb
                fwd_cov = np.concatenate([o_pd, o_blk.reshape(-1, 36), o_bvar], axis=1)
                cov = np.where(use, cov, fwd_cov)
                o_pd = cov[:, :n].copy()
                o_blk = cov[:, n:n + 36].reshape(-1, 4, 3, 3).copy()
                o_bvar = cov[:, n + 36:].copy()
            out = (o_t, o_nav, o_sens, o_pd, o_blk, o_bvar, o_flag)
            res = build_result((*out, *la, skipped, t_head), lay, cfg, Tb, init, detector,
                               list(notes) + extra, kinds, monitor, t_init, n_flagged)
            assert res.valid is not None
            n_flagged = (n_flagged[0] + int(np.sum(~res.valid)),
                         n_flagged[1] + res.time.size)
            yield res
    finally:
        fwd.close()
        if sm is not None:
            del sv
            sm.close()
