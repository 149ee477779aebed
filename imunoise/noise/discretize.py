"""Discretisation of a continuous linear stochastic system ``ẋ = F x + G w`` (E[w wᵀ] = Qc δ):
the exact transition and process-noise matrices of Van Loan (1978), and the first-order and
trapezoidal approximations a filter's hot path uses.

Van Loan, C. F. (1978), "Computing integrals involving the matrix exponential", IEEE Trans.
Automatic Control 23(3), 395-404. ``Qc`` is the (two-sided) PSD matrix of the white noise w
(conventions: :mod:`imunoise`). Pure numpy/scipy; F in 1/s, dt in s.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg import expm

from imunoise.errors import InputError
from imunoise.noise.discrete import check_dt

__all__ = ["discretize", "van_loan"]


def _qc_matrix(Qc: Any, p: int) -> np.ndarray:
    q = np.asarray(Qc, dtype=float)
    if q.ndim == 1:
        q = np.diag(q)
    if q.shape != (p, p):
        raise InputError(f"Qc: expected shape ({p},) or ({p}, {p}), got {np.shape(Qc)}")
    return q


def _check_system(F: Any, G: Any, Qc: Any, dt: Any) -> tuple[np.ndarray, np.ndarray, float]:
    Fm, Gm = np.asarray(F, dtype=float), np.asarray(G, dtype=float)
    if Fm.ndim != 2 or Fm.shape[0] != Fm.shape[1]:
        raise InputError(f"F: expected a square matrix, got shape {Fm.shape}")
    if Gm.ndim != 2 or Gm.shape[0] != Fm.shape[0]:
        raise InputError(f"G: expected shape ({Fm.shape[0]}, p), got {Gm.shape}")
    q = _qc_matrix(Qc, Gm.shape[1])
    return Fm, Gm @ q @ Gm.T, check_dt(dt)


def van_loan(F: Any, G: Any, Qc: Any, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation of ``ẋ = Fx + Gw`` (Van Loan 1978) over ``dt`` seconds.

    ``expm([[−F, G Qc Gᵀ], [0, Fᵀ]] dt) = [[·, Φ⁻¹Qd], [0, Φᵀ]]`` gives ``Φ = e^(F dt)`` and
    ``Qd = ∫₀^dt e^(Fs) G Qc Gᵀ e^(Fᵀs) ds`` (symmetrised).

    Parameters
    ----------
    F : array_like
        (n, n) dynamics matrix, 1/s.
    G : array_like
        (n, p) noise input matrix.
    Qc : array_like
        (p,) or (p, p) two-sided PSD of w.
    dt : float
        Step, s.

    Returns
    -------
    Phi, Qd : numpy.ndarray
        (n, n) each.
    """
    Fm, Q, dtf = _check_system(F, G, Qc, dt)
    n = Fm.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -Fm * dtf
    M[:n, n:] = Q * dtf
    M[n:, n:] = Fm.T * dtf
    E = expm(M)
    Phi = E[n:, n:].T.copy()
    Qd = Phi @ E[:n, n:]
    return Phi, 0.5 * (Qd + Qd.T)


def discretize(F: Any, G: Any, Qc: Any, dt: float,
               method: str = "van_loan") -> tuple[np.ndarray, np.ndarray]:
    """Discretise ``(F, G, Qc)`` over ``dt`` (s) by ``method``; returns ``(Phi, Qd)``.

    * ``"van_loan"``: exact (:func:`van_loan`).
    * ``"first_order"``: ``Φ ≈ I + F dt``, ``Qd ≈ Φ G Qc Gᵀ Φᵀ dt``; errors O(dt²).
    * ``"trapezoidal"``: ``Φ ≈ I + F dt + (F dt)²/2``, ``Qd ≈ (Φ Q Φᵀ + Q) dt/2`` with
      ``Q = G Qc Gᵀ``; errors O(dt³). Both are for a filter's hot path.
    """
    if method == "van_loan":
        return van_loan(F, G, Qc, dt)
    Fm, Q, dtf = _check_system(F, G, Qc, dt)
    A = Fm * dtf
    if method == "first_order":
        Phi = np.eye(Fm.shape[0]) + A
        Qd = Phi @ Q @ Phi.T * dtf
    elif method == "trapezoidal":
        Phi = np.eye(Fm.shape[0]) + A + 0.5 * (A @ A)
        Qd = 0.5 * (Phi @ Q @ Phi.T + Q) * dtf
    else:
        raise InputError(f"method: expected 'van_loan', 'first_order' or 'trapezoidal', "
                         f"got {method!r}")
    return Phi, 0.5 * (Qd + Qd.T)
