"""Belief updating and KL abnormality against hand values, the numpy reference against the fused kernel,
and the selection rule: the degenerate flat-likelihood case and ties broken by cost."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.inference.belief import (
    kl_divergence,
    log_likelihood,
    log_posterior,
    score,
    select,
    surprise,
    total_abnormality,
)


def test_delta_on_three_symbols_equals_the_hand_value():
    # J = (0, 1, 2), β = 1, p_ref = (0.5, 0.3, 0.2)
    L = [math.exp(-j) for j in (0, 1, 2)]
    L = [v / sum(L) for v in L]
    p = [0.5, 0.3, 0.2]
    q = [a * b for a, b in zip(L, p)]
    z = sum(q)
    q = [v / z for v in q]
    hand = sum(qi * math.log(qi / pi) for qi, pi in zip(q, p))
    b = score(np.array([[0.0, 1.0, 2.0]]), np.log(p), beta=1.0)
    assert b.delta[0] == pytest.approx(hand, abs=1e-12)
    assert b.surprise[0] == pytest.approx(-math.log(z), abs=1e-12)
    assert b.map_index[0] == 0 and b.map_mass[0] == pytest.approx(max(q), abs=1e-12)
    assert b.novel_mass[0] == pytest.approx(q[0], abs=1e-12)


def test_fused_kernel_equals_the_numpy_reference_with_zero_probabilities():
    rng = np.random.default_rng(0)
    J = rng.random((7, 9)) * 3
    J[2, 4] = np.inf                                   # a symbol the candidate cannot be
    p = rng.random(9)
    p[3] = 0.0                                          # a symbol of zero reference probability
    p /= p.sum()
    with np.errstate(divide="ignore"):
        lp = np.log(p)
    for beta in (0.5, 3.0, 20.0):
        ll = log_likelihood(J, beta)
        lq = log_posterior(ll, lp)
        b = score(J, lp, beta)
        np.testing.assert_allclose(b.delta, kl_divergence(lq, lp), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(b.surprise, surprise(ll, lp), rtol=1e-12, atol=1e-12)
        assert np.all(np.isfinite(b.delta)) and np.all(b.delta >= 0)
        assert np.all(np.exp(lq[:, 3]) == 0.0)


def test_peaked_likelihood_gives_the_surprise_of_the_matched_symbol():
    p = np.array([0.01, 0.6, 0.3, 0.09])
    J = np.array([[5.0, 0.0, 5.0, 5.0], [5.0, 5.0, 5.0, 0.0]])     # matches the frequent / the rare symbol
    b = score(J, np.log(p), beta=20.0)
    assert b.delta[0] == pytest.approx(-math.log(0.6), rel=1e-6)
    assert b.delta[1] == pytest.approx(-math.log(0.09), rel=1e-6)
    assert b.delta[0] < b.delta[1]


def test_flat_likelihood_is_the_degenerate_case_only_of_the_pure_delta_rule():
    p = np.array([0.001, 0.7, 0.2, 0.099])
    J = np.array([[1.0, 0.0, 0.9, 0.9],         # expert-like: matches the most frequent symbol
                  [0.5, 0.5, 0.5, 0.5]])        # flat: uninformative, q = p_ref
    b = score(J, np.log(p), beta=6.0)
    assert b.delta[1] == pytest.approx(0.0, abs=1e-12)       # flat -> Δ = 0 exactly
    cost = np.array([1.0, 1.0])
    assert select(b.delta, cost, 0.0) == 1                   # the paper's argmin Δ falls for it
    assert select(b.delta + b.surprise, cost, 0.0) == 0      # free energy (Δ + surprise, the ablation) does not


def test_the_novelty_symbol_guards_the_paper_rule_against_a_flat_mismatch():
    """The planner's convention (DESIGN §5.3): ∅ has the fixed mismatch J(∅) = τ. A candidate equally far from
    every word by more than τ + log(p_max / p_∅) / β puts its belief on ∅, so its Δ ≈ −log p(∅) is the largest,
    and the paper's argmin Δ prefers the expert-like candidate; one equally near every word (within τ) is the
    degenerate case the guard does not reach — candidates built from the model's words are never that."""
    p = np.array([0.001, 0.7, 0.2, 0.099])
    tau, beta = 0.5, 12.0
    far = tau + np.log(0.7 / 0.001) / beta + 0.3
    J = np.array([[tau, 0.0, 0.9, 0.9],                  # expert-like
                  [tau, far, far, far],                  # flat and far: novel
                  [tau, 0.2, 0.2, 0.2]])                 # flat and near: degenerate
    b = score(J, np.log(p), beta=beta)
    assert b.novel_mass[1] > 0.9 and b.delta[1] > b.delta[0] > b.delta[2]
    assert b.delta[1] == pytest.approx(-np.log(0.001), rel=0.1)
    assert select(b.delta[:2], np.ones(2), 0.05) == 0


def test_ties_within_delta_are_broken_by_cost():
    s = np.array([1.00, 1.05, 1.30, 0.99])
    c = np.array([50.0, 10.0, 1.0, 40.0])
    assert select(s, c, 0.1) == 1      # 1.05 is within 0.1 of 0.99 and cheapest among those
    assert select(s, c, 0.0) == 3      # no tolerance: the argmin
    assert select(s, c, 1.0) == 2      # all within: the cheapest
    with pytest.raises(ValueError):
        select(np.array([]), np.array([]), 0.1)


def test_total_abnormality_weights_levels():
    assert total_abnormality({"mission": 1.0, "route": 2.0}, {"mission": 0.5, "route": 2.0, "motion": 9.0}) == 4.5
    with pytest.raises(KeyError, match="motion"):
        total_abnormality({"motion": 1.0}, {"mission": 1.0})
