"""Belief updating and KL abnormality (paper: *Online Belief Updating and Abnormality Minimization*).

Everything is in log space and vectorised over a matrix of mismatches ``J`` of shape (candidates, symbols):
row ``i`` holds J_ℓ(o, w, a_i) for every symbol ``w`` of the level's (parent-conditioned) dictionary.

- likelihood (Eq. likelihood_model):  L(w | a) = softmax_w(−β_ℓ · J_ℓ(o, w, a))
- posterior  (Eq. belief_update):     q(w | a) ∝ L(w | a) · p_ref(w)
- abnormality (Eqs. abnormality, kl_expanded):  Δ_ℓ(a) = KL(q ‖ p_ref) = Σ_w q(w) [log q(w) − log p_ref(w)]
- surprise:  S_ℓ(a) = −log Σ_w L(w | a) p_ref(w)  (the variational free energy of the exact posterior)
- total abnormality (Eq. total_abnormality):  Δ = Σ_ℓ λ_ℓ Δ_ℓ

Zero probabilities are exact: a symbol with p_ref = 0 (log p = −inf) gets q = 0 and contributes 0 to the
KL (0 · log 0 = 0); no ε is added anywhere.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit
from scipy.special import logsumexp

if TYPE_CHECKING:
    pass

__all__ = ["log_likelihood", "log_posterior", "kl_divergence", "surprise", "Belief", "score", "total_abnormality",
           "select"]


def log_likelihood(J: np.ndarray, beta: float) -> np.ndarray:
    """log L = log softmax(−β J) along the last axis (Eq. likelihood_model). ``J`` may hold +inf (L = 0)."""
    a = -float(beta) * np.asarray(J, dtype=np.float64)
    return a - logsumexp(a, axis=-1, keepdims=True)


def log_posterior(log_lik: np.ndarray, log_pref: np.ndarray) -> np.ndarray:
    """log q ∝ log L + log p_ref, normalised along the last axis (Eq. belief_update)."""
    a = np.asarray(log_lik, dtype=np.float64) + np.asarray(log_pref, dtype=np.float64)
    return a - logsumexp(a, axis=-1, keepdims=True)


def kl_divergence(log_q: np.ndarray, log_p: np.ndarray) -> np.ndarray:
    """KL(q ‖ p) = Σ q (log q − log p) along the last axis (Eq. kl_expanded); 0 · log 0 = 0."""
    log_q = np.asarray(log_q, dtype=np.float64)
    log_p = np.broadcast_to(np.asarray(log_p, dtype=np.float64), log_q.shape)
    q = np.exp(log_q)
    with np.errstate(invalid="ignore"):
        terms = np.where(q > 0, q * (log_q - log_p), 0.0)
    return np.maximum(terms.sum(axis=-1), 0.0)   # clip −1e-17 rounding


def surprise(log_lik: np.ndarray, log_pref: np.ndarray) -> np.ndarray:
    """S = −log Σ_w L(w) p_ref(w): how unexpected the candidate's evidence is under the reference."""
    return -logsumexp(np.asarray(log_lik, dtype=np.float64) + np.asarray(log_pref, dtype=np.float64), axis=-1)


@dataclass(frozen=True)
class Belief:
    """Posterior beliefs of a set of candidates over one dictionary (rows = candidates)."""

    delta: np.ndarray      # (n,) KL(q ‖ p_ref)
    surprise: np.ndarray   # (n,) −log Σ L p_ref
    map_index: np.ndarray  # (n,) column of the most probable symbol under q
    map_mass: np.ndarray   # (n,) its posterior mass
    novel_mass: np.ndarray  # (n,) posterior mass of column 0 (the novelty symbol ∅ by convention)

    def mass(self, column: int) -> np.ndarray:
        """Posterior mass of the novelty column (the only one kept: ``column`` must be 0)."""
        if column != 0:
            raise ValueError("Belief keeps the posterior mass of column 0 (∅) only; use log_posterior for others")
        return self.novel_mass


@njit(cache=True)
def score_row(a, log_pref):
    """One candidate from a = −β J (overwritten): (Δ, surprise, MAP column, MAP mass, mass of column 0) —
    softmax likelihood → posterior → KL(q ‖ p_ref) and −log Σ L p_ref in one pass."""
    k = a.shape[0]
    m = -np.inf
    for j in range(k):
        if a[j] > m:
            m = a[j]
    z = 0.0
    for j in range(k):
        z += np.exp(a[j] - m)
    lz = m + np.log(z)                      # log Σ exp(−βJ): log L = a − lz
    mq = -np.inf
    for j in range(k):
        a[j] = a[j] - lz + log_pref[j]      # log L + log p (unnormalised log q)
        if a[j] > mq:
            mq = a[j]
    zq = 0.0
    for j in range(k):
        zq += np.exp(a[j] - mq)
    lzq = mq + np.log(zq)                   # log Σ L p  = −surprise
    kl = 0.0
    best, bj = -np.inf, 0
    for j in range(k):
        lq = a[j] - lzq
        q = np.exp(lq)
        if q > 0.0:
            kl += q * (lq - log_pref[j])
        if lq > best:
            best, bj = lq, j
    return (kl if kl > 0.0 else 0.0), -lzq, bj, np.exp(best), np.exp(a[0] - lzq)


@njit(cache=True)
def _score_rows(J, log_pref, beta):
    """Fused likelihood → posterior → KL / surprise per row (the kernel behind :func:`score`)."""
    n, k = J.shape
    delta = np.empty(n)
    surpr = np.empty(n)
    mapi = np.empty(n, np.int64)
    mapm = np.empty(n)
    novel = np.empty(n)
    a = np.empty(k)
    for i in range(n):
        for j in range(k):
            a[j] = -beta * J[i, j]
        delta[i], surpr[i], mapi[i], mapm[i], novel[i] = score_row(a, log_pref)
    return delta, surpr, mapi, mapm, novel


def score(J: np.ndarray, log_pref: np.ndarray, beta: float) -> Belief:
    """Likelihood, posterior, abnormality and surprise of every row of ``J`` against ``log_pref``
    (equal to :func:`log_likelihood` → :func:`log_posterior` → :func:`kl_divergence` / :func:`surprise`,
    fused in one numba pass; a test checks the two agree)."""
    J = np.ascontiguousarray(np.atleast_2d(np.asarray(J, dtype=np.float64)))
    log_pref = np.ascontiguousarray(np.asarray(log_pref, dtype=np.float64))
    if log_pref.shape[-1] != J.shape[-1]:
        raise ValueError(f"J has {J.shape[-1]} symbol columns, p_ref has {log_pref.shape[-1]}")
    if J.shape[0] == 0:
        e = np.zeros(0)
        return Belief(e, e, np.zeros(0, np.int64), e, e)
    return Belief(*_score_rows(J, log_pref, float(beta)))


def total_abnormality(deltas: Mapping[str, float], lambdas: Mapping[str, float]) -> float:
    """Σ_ℓ λ_ℓ Δ_ℓ over the levels present in ``deltas`` (Eq. total_abnormality)."""
    missing = [k for k in deltas if k not in lambdas]
    if missing:
        raise KeyError(f"no weight λ for level {missing[0]!r}")
    return float(sum(float(lambdas[k]) * float(v) for k, v in deltas.items()))


@njit(cache=True)
def _select(score, cost, delta_tie):
    lo = np.inf
    for v in score:
        if v != v:
            return -2                       # NaN
        if v < lo:
            lo = v
    best = -1
    for i in range(score.shape[0]):
        if score[i] <= lo + delta_tie:
            if best < 0 or cost[i] < cost[best] or (cost[i] == cost[best] and score[i] < score[best]):
                best = i
    return best


def select(score: np.ndarray, cost: np.ndarray, delta_tie: float) -> int:
    """Index of the chosen candidate: among those whose score is within ``delta_tie`` of the lowest, the
    one of lowest cost (then lowest score, then first) — DESIGN §5.3's argmin with ties broken by cost."""
    score = np.asarray(score, dtype=np.float64)
    if score.size == 0:
        raise ValueError("select: no candidates")
    i = int(_select(score, np.asarray(cost, dtype=np.float64), float(delta_tie)))
    if i == -2:
        raise ValueError("select: NaN score")
    return i
