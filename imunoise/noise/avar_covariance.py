"""Covariance matrix of overlapping Allan variance estimates at several τ, for a noise model.

For Gaussian noise the overlapping AVAR estimate at averaging factor m,
``v̂(m) = Σ_t d_m(t)² / (2τ² M)`` with the phase second difference
``d_m(t) = x(t + 2m) − 2x(t + m) + x(t)`` and ``M = n_phase − 2m`` terms, has

    Cov(v̂_i, v̂_j) = 2 Σ_t Σ_s R_ij(s − t)² / (4 τ_i² τ_j² M_i M_j),
    R_ij(ℓ) = E[d_i(t) d_j(t + ℓ)] = Σ_a Σ_b c_a c_b G(ℓ + b − a),

(Isserlis: Cov(d², d'²) = 2 Cov(d, d')²), where c = (1, −2, 1) at (0, m, 2m) and G is the
generalised autocovariance of the phase, which the second differences turn into true
covariances (Greenhall 1991, "Recipes for degrees of freedom of frequency stability estimators",
IEEE Trans. Instrum. Meas. 40(6), 994-999; Greenhall & Riley 2003, PTTI, whose EDF algorithm
is the diagonal of this matrix for a single power law). For the IEEE Std 952-1997 terms, with
the phase sampled exactly (IMU rate samples are interval averages, so the phase points are the
integral of the rate, exactly):

* quantization Q (white PM):  G(u) = Q² δ(u);
* white FM N (ARW/VRW):       G(u) = −(N²/2) |u τ0|;
* flicker FM B:                G(u) = (B²/2π) (u τ0)² ln|u τ0|;
* random-walk FM K:           G(u) = (K²/12) |u τ0|³;

each normalised so that E[d_m²]/(2τ²) is the IEEE AVAR term (3Q²/τ², N²/τ, (2 ln 2/π) B²,
K²τ/3). The rate ramp R is deterministic and adds no variance (its small cross term with the
noise is neglected). The double sum is Σ_ℓ n_ij(ℓ) R_ij(ℓ)² with n_ij(ℓ) the number of
(t, s) pairs at lag ℓ; it is summed exactly over the lags near the stencil, by Gauss-Legendre
quadrature (the Euler-Maclaurin limit of the sum, relative error O(1/m²)) where the stencil is
wider than :data:`_EXACT_LAGS`, and over the far tail of flicker FM (where R decays as ℓ⁻²)
by its asymptotic form R ≈ m_i² m_j² G''''(ℓ).

The matrix is what the generalised least-squares fit of :func:`imunoise.noise.fit.fit_five_term`
weights with (Guerrier, Skaloud, Stebler & Victoria-Feser 2013, "Wavelet-variance-based
estimation for composite stochastic processes", J. Am. Stat. Assoc. 108(503), 1021-1030: the
GMWM, whose Haar wavelet variance is AVAR/2; Percival 1995, "On estimation of the wavelet
variance", Biometrika 82(3), 619-631, for the covariance of the estimates across scales).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["OavarCovariance", "oavar_covariance"]

#: Stencils (|lags| around the kernel) up to this many lags are summed exactly.
_EXACT_LAGS = 4096
#: The flicker tail uses the asymptotic R beyond this multiple of the stencil width.
_TAIL_FACTOR = 16
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_OFFS = np.array([0.0, 1.0, 2.0])
_COEF = np.array([1.0, -2.0, 1.0])
_W33 = _COEF[:, None] * _COEF[None, :]


def _g_terms(u: np.ndarray, tau0: float) -> np.ndarray:
    """Generalised autocovariances of the phase at lags u (samples) for unit Q², N², B², K²,
    shape u.shape + (4,); the Q² column is the δ at u = 0."""
    a = np.abs(u) * tau0
    safe = np.where(a > 0.0, a, 1.0)
    flick = np.where(a > 0.0, a * a * np.log(safe), 0.0)
    return np.stack([(u == 0.0).astype(np.float64), -0.5 * a, flick / (2.0 * math.pi),
                     a**3 / 12.0], axis=-1)


def _r_terms(lags: np.ndarray, mi: int, mj: int, tau0: float) -> np.ndarray:
    """R_ij at the given lags for each unit term: Σ_a Σ_b c_a c_b G(ℓ + b − a), (n, 4)."""
    shift = (mj * _OFFS)[None, :] - (mi * _OFFS)[:, None]  # b − a, (3, 3)
    g = _g_terms(lags[:, None, None] + shift, tau0)  # (n, 3, 3, 4)
    return np.asarray(np.einsum("ab,nabp->np", _W33, g))


def _pairs(lags: np.ndarray, mi_terms: int, mj_terms: int) -> np.ndarray:
    """n_ij(ℓ): number of (t < M_i, s < M_j) with s − t = ℓ (continuous in ℓ)."""
    return np.asarray(np.maximum(0.0, np.minimum(mi_terms, mj_terms - lags)
                                 - np.maximum(0.0, -lags)))


def _gl_nodes(edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """16-point Gauss-Legendre nodes and weights on every interval between ``edges``."""
    a, half = edges[:-1, None], 0.5 * np.diff(edges)[:, None]
    return (a + half * (_GL_X + 1.0)).ravel(), (half * _GL_W).ravel()


def _double_sums(mi: int, mj: int, ni: int, nj: int, tau0: float) -> np.ndarray:
    """T_pq = Σ_ℓ n_ij(ℓ) R^p_ij(ℓ) R^q_ij(ℓ) over −M_i < ℓ < M_j for the unit terms p, q of
    [Q², N², B², K²], (4, 4): the double sum of the covariance is c²ᵀ T c²."""
    lo, hi = -(ni - 1), nj - 1
    width = 2 * (mi + mj)
    tail = _TAIL_FACTOR * width
    core_lo, core_hi = max(lo, -tail), min(hi, tail)
    if core_hi - core_lo <= 2 * _EXACT_LAGS:  # exact integer sum over the core
        lags = np.arange(core_lo, core_hi + 1, dtype=np.float64)
        r = _r_terms(lags, mi, mj, tau0)
        t = np.einsum("n,np,nq->pq", _pairs(lags, ni, nj), r, r)
    else:  # Gauss-Legendre between the kinks of R and n (Euler-Maclaurin limit of the sum)
        stencil = {float(a * mi - b * mj) for a in range(3) for b in range(3)}  # ℓ + b − a = 0
        extra = width * 2.0 ** np.arange(1, 5)  # geometric refinement of the flicker part
        pts = np.array(sorted({core_lo, core_hi, 0.0, float(nj - ni)} | stencil
                              | set(np.concatenate([-extra, extra]).tolist())))
        x, w = _gl_nodes(pts[(pts >= core_lo) & (pts <= core_hi)])
        r = _r_terms(x, mi, mj, tau0)
        r[:, 0] = 0.0  # the white-PM δ lives on integer lags only: added below
        t = np.einsum("n,np,nq->pq", w * _pairs(x, ni, nj), r, r)
        spikes = np.array(sorted(stencil))
        spikes = spikes[(spikes >= lo) & (spikes <= hi)]
        rs = _r_terms(spikes, mi, mj, tau0)
        wq = _pairs(spikes, ni, nj)
        t[0, :] = np.einsum("n,n,nq->q", wq, rs[:, 0], rs)
        t[:, 0] = t[0, :]
    # flicker FM tail: R ≈ m_i² m_j² G(ℓ), G = −2 τ0²/(2π ℓ²) per unit B²
    amp = -2.0 / (2.0 * math.pi) * tau0**2 * float(mi * mj) ** 2
    for sign, a, b in ((1.0, core_hi, hi), (-1.0, -core_lo, -lo)):
        if b <= a:
            continue
        edges = np.minimum(a * 2.0 ** np.arange(0, math.ceil(math.log2(b / a)) + 1), b)
        kink = sign * (nj - ni)
        edges = np.unique(np.concatenate([edges, [kink] if a < kink < b else []]))
        x, w = _gl_nodes(edges)
        t[2, 2] += float(np.sum(w * _pairs(sign * x, ni, nj) * (amp / x**2) ** 2))
    return np.asarray(t)


class OavarCovariance:
    """Covariance of the overlapping AVAR estimates of one record at averaging factors ``ms``,
    as a function of the model: the geometry (lag sums per pair of terms) is computed once,
    each evaluation is a contraction with the squared coefficients.

    Parameters
    ----------
    ms : array_like of int
        Averaging factors (each with at least one term: 2m < n_phase).
    n_phase : int
        Number of phase points (N rate samples: N + 1).
    tau0 : float
        Sample interval, s.
    """

    def __init__(self, ms: np.ndarray, n_phase: int, tau0: float) -> None:
        m = np.asarray(ms, dtype=np.int64)
        k = m.size
        terms = n_phase - 2 * m
        tau = m * tau0
        self.tensor = np.empty((k, k, 4, 4))
        for i in range(k):
            for j in range(i, k):
                t = _double_sums(int(m[i]), int(m[j]), int(terms[i]), int(terms[j]), tau0)
                t = t * (2.0 / (4.0 * tau[i] ** 2 * tau[j] ** 2 * terms[i] * terms[j]))
                self.tensor[i, j] = t
                self.tensor[j, i] = t.T

    def __call__(self, c2: np.ndarray) -> np.ndarray:
        """(k, k) covariance of the AVAR estimates, unit⁴, for the squared coefficients
        [Q², N², B², K², R²] (R² is ignored: a ramp is deterministic)."""
        c = np.asarray(c2, dtype=np.float64)[:4]
        cov = np.einsum("ijpq,p,q->ij", self.tensor, c, c)
        return np.asarray(0.5 * (cov + cov.T))


def oavar_covariance(ms: np.ndarray, n_phase: int, tau0: float, c2: np.ndarray) -> np.ndarray:
    """Covariance matrix of the overlapping AVAR estimates at averaging factors ``ms``.

    Parameters
    ----------
    ms : array_like of int
        Averaging factors (each with at least one term: 2m < n_phase).
    n_phase : int
        Number of phase points (N rate samples: N + 1).
    tau0 : float
        Sample interval, s.
    c2 : array_like
        Squared IEEE-952 coefficients [Q², N², B², K², R²] (R² is ignored: deterministic).

    Returns
    -------
    numpy.ndarray
        (k, k) symmetric covariance of the AVAR estimates, unit⁴.
    """
    return OavarCovariance(ms, n_phase, tau0)(c2)
