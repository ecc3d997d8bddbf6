"""Genetic algorithm of the expert (numba kernels + a thin Python driver).

Chromosome: a permutation of the targets (the giant tour) and Q-1 breakpoints, stored as the Q route
sizes (zero = an unused UAV). Children come from tournament selection and order crossover (OX);
their breakpoints are chosen by an optimal split of the giant tour (dynamic programming over the
breakpoints, Prins 2004) and then mutated with probability ``p_mutation`` (inversion, swap, slide of
the permutation, or a breakpoint move); every child is educated by the local search with probability
``p_ls`` and the elite is polished every generation (memetic GA). Survivors: the best distinct
individuals of parents + children (elitist (mu + lambda) replacement).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from pipeline.expert.localsearch import local_search, neighbours
from pipeline.expert.objective import P_CAP, P_MODE, route_term, total


@njit(cache=True)
def seed_numba(seed):
    np.random.seed(seed)


@njit(cache=True)
def split(perm, Q, D, C, par):
    """Optimal breakpoints of a giant tour into at most Q consecutive routes; returns route sizes."""
    N = perm.shape[0]
    mode = int(par[P_MODE])
    cap = int(par[P_CAP])
    INF = 1e300
    f = np.full((Q + 1, N + 1), INF)       # f[k, j]: best value covering the first j targets with k routes
    g = np.full((Q + 1, N + 1), INF)       # minmax: running sum for the tie-break
    arg = np.zeros((Q + 1, N + 1), np.int64)
    f[0, 0] = 0.0
    g[0, 0] = 0.0
    for k in range(1, Q + 1):
        for i in range(N + 1):
            if f[k - 1, i] >= INF:
                continue
            # empty route k
            if mode == 2:
                val, sv = f[k - 1, i], g[k - 1, i]
                if val < f[k, i] or (val == f[k, i] and sv < g[k, i]):
                    f[k, i] = val
                    g[k, i] = sv
                    arg[k, i] = i
            elif f[k - 1, i] < f[k, i]:
                f[k, i] = f[k - 1, i]
                arg[k, i] = i
            ld = 0.0
            lc = 0.0
            for j in range(i + 1, N + 1):
                n = j - i
                if cap > 0 and n > cap:
                    break
                node = perm[j - 1]
                if j == i + 1:
                    ld = D[0, node]
                    lc = C[0, node]
                else:
                    prev = perm[j - 2]
                    ld += D[prev, node]
                    lc += C[prev, node]
                rd = ld + D[node, 0]
                rc = lc + C[node, 0]
                if mode == 2:
                    val = max(f[k - 1, i], rc)
                    sv = g[k - 1, i] + rc
                    if val < f[k, j] or (val == f[k, j] and sv < g[k, j]):
                        f[k, j] = val
                        g[k, j] = sv
                        arg[k, j] = i
                else:
                    val = f[k - 1, i] + route_term(rd, rc, n, par)
                    if val < f[k, j]:
                        f[k, j] = val
                        arg[k, j] = i
    sizes = np.zeros(Q, np.int64)
    j = N
    for k in range(Q, 0, -1):
        i = arg[k, j]
        sizes[k - 1] = j - i
        j = i
    if f[Q, N] >= INF:  # infeasible under capacity: fall back to equal sizes (penalised by the objective)
        base = N // Q
        for k in range(Q):
            sizes[k] = base + (1 if k < N - base * Q else 0)
    return sizes


@njit(cache=True)
def to_routes(perm, sizes, R, cnt):
    p = 0
    for q in range(sizes.shape[0]):
        for t in range(sizes[q]):
            R[q, t] = perm[p]
            p += 1
        cnt[q] = sizes[q]


@njit(cache=True)
def from_routes(R, cnt, perm, sizes):
    p = 0
    for q in range(cnt.shape[0]):
        for t in range(cnt[q]):
            perm[p] = R[q, t]
            p += 1
        sizes[q] = cnt[q]


@njit(cache=True)
def evaluate(perm, sizes, D, C, par, R, cnt):
    to_routes(perm, sizes, R, cnt)
    Q = sizes.shape[0]
    Ld = np.zeros(Q)
    Lc = np.zeros(Q)
    for q in range(Q):
        prev = 0
        sd = 0.0
        sc = 0.0
        for t in range(cnt[q]):
            node = R[q, t]
            sd += D[prev, node]
            sc += C[prev, node]
            prev = node
        Ld[q] = sd + D[prev, 0]
        Lc[q] = sc + C[prev, 0]
    return total(Ld, Lc, cnt, par)


@njit(cache=True)
def order_crossover(p1, p2, child):
    N = p1.shape[0]
    if N < 2:
        child[:] = p1
        return
    a = np.random.randint(0, N)
    b = np.random.randint(0, N)
    if a > b:
        a, b = b, a
    used = np.zeros(N + 1, np.bool_)
    for t in range(a, b + 1):
        child[t] = p1[t]
        used[p1[t]] = True
    pos = (b + 1) % N
    for t in range(N):
        g = p2[(b + 1 + t) % N]
        if not used[g]:
            child[pos] = g
            used[g] = True
            pos = (pos + 1) % N


@njit(cache=True)
def mutate(perm, sizes):
    N = perm.shape[0]
    Q = sizes.shape[0]
    r = np.random.randint(0, 4)
    if N < 2:
        r = 3
    if r == 0:  # inversion
        a = np.random.randint(0, N)
        b = np.random.randint(0, N)
        if a > b:
            a, b = b, a
        while a < b:
            t = perm[a]
            perm[a] = perm[b]
            perm[b] = t
            a += 1
            b -= 1
    elif r == 1:  # swap
        a = np.random.randint(0, N)
        b = np.random.randint(0, N)
        t = perm[a]
        perm[a] = perm[b]
        perm[b] = t
    elif r == 2:  # slide: move one gene elsewhere
        a = np.random.randint(0, N)
        b = np.random.randint(0, N)
        g = perm[a]
        if a < b:
            for t in range(a, b):
                perm[t] = perm[t + 1]
        else:
            for t in range(a, b, -1):
                perm[t] = perm[t - 1]
        perm[b] = g
    elif Q > 1:  # breakpoint move: shift targets between two adjacent routes
        q = np.random.randint(0, Q - 1)
        step = np.random.randint(1, 4)
        if np.random.random() < 0.5:
            m = min(step, sizes[q])
            sizes[q] -= m
            sizes[q + 1] += m
        else:
            m = min(step, sizes[q + 1])
            sizes[q] += m
            sizes[q + 1] -= m


@njit(cache=True)
def tournament(fit, k):
    best = np.random.randint(0, fit.shape[0])
    for _ in range(k - 1):
        c = np.random.randint(0, fit.shape[0])
        if fit[c] < fit[best]:
            best = c
    return best


@njit(cache=True)
def educate(perm, sizes, D, C, neigh, par, R, cnt):
    to_routes(perm, sizes, R, cnt)
    local_search(R, cnt, D, C, neigh, par, 50)
    from_routes(R, cnt, perm, sizes)
    return evaluate(perm, sizes, D, C, par, R, cnt)


@njit(cache=True)
def make_children(pop, sizes, fit, n_child, D, C, neigh, par, tour_k, p_mut, p_ls):
    N = pop.shape[1]
    Q = sizes.shape[1]
    cp = np.zeros((n_child, N), pop.dtype)
    cs = np.zeros((n_child, Q), np.int64)
    cf = np.zeros(n_child)
    R = np.zeros((Q, N + 1), pop.dtype)
    cnt = np.zeros(Q, np.int64)
    for c in range(n_child):
        a = tournament(fit, tour_k)
        b = tournament(fit, tour_k)
        order_crossover(pop[a], pop[b], cp[c])
        cs[c] = split(cp[c], Q, D, C, par)
        if np.random.random() < p_mut:
            mutate(cp[c], cs[c])
        if np.random.random() < p_ls:
            cf[c] = educate(cp[c], cs[c], D, C, neigh, par, R, cnt)
        else:
            cf[c] = evaluate(cp[c], cs[c], D, C, par, R, cnt)
    return cp, cs, cf


@njit(cache=True)
def initial_population(n, perm0, D, C, neigh, par, Q, p_ls):
    N = perm0.shape[0]
    pop = np.zeros((n, N), perm0.dtype)
    sizes = np.zeros((n, Q), np.int64)
    fit = np.zeros(n)
    R = np.zeros((Q, N + 1), perm0.dtype)
    cnt = np.zeros(Q, np.int64)
    for c in range(n):
        if c == 0:
            pop[c] = perm0           # sweep order about the depot (a classic constructive seed)
        else:
            pop[c] = np.random.permutation(perm0)
        sizes[c] = split(pop[c], Q, D, C, par)
        if c == 0 or np.random.random() < p_ls:
            fit[c] = educate(pop[c], sizes[c], D, C, neigh, par, R, cnt)
        else:
            fit[c] = evaluate(pop[c], sizes[c], D, C, par, R, cnt)
    return pop, sizes, fit


@dataclass
class GAResult:
    perms: np.ndarray         # (k, N) best distinct individuals, best first
    sizes: np.ndarray         # (k, Q)
    fitness: np.ndarray       # (k,)
    generations: int
    budget_hit: bool
    history: np.ndarray       # best fitness per generation


def _select_distinct(pop, sizes, fit, n):
    order = np.argsort(fit, kind="stable")
    keep: list[int] = []
    last = None
    for i in order:
        f = fit[i]
        if last is not None and abs(f - last) <= 1e-9 * max(1.0, abs(f)):
            continue
        keep.append(int(i))
        last = f
        if len(keep) == n:
            break
    # refill with duplicates if too few distinct
    if len(keep) < n:
        for i in order:
            if int(i) not in keep:
                keep.append(int(i))
            if len(keep) == n:
                break
    idx = np.array(keep)
    return pop[idx], sizes[idx], fit[idx]


_COMPILED: set[int] = set()


def _ensure_compiled(par: np.ndarray) -> None:
    """Compile (or load from cache) every GA kernel once per process and objective mode."""
    mode = int(par[P_MODE])
    if mode in _COMPILED:
        return
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 100, (6, 2))
    D = np.sqrt(((xy[:, None] - xy[None]) ** 2).sum(-1))
    neigh = neighbours(D, 3)
    perm0 = np.arange(1, 6, dtype=np.int64)
    pop, sizes, fit = initial_population(4, perm0, D, D, neigh, par.copy(), 2, 1.0)
    make_children(pop, sizes, fit, 2, D, D, neigh, par.copy(), 2, 0.5, 1.0)
    _COMPILED.add(mode)


def run_ga(D: np.ndarray, C: np.ndarray, Q: int, par: np.ndarray, seed: int, *, pop_size: int, n_offspring: int,
           generations: int, patience: int, time_budget_s: float, tournament_k: int, p_mutation: float,
           p_ls: float, n_elite: int, n_return: int, perm0: np.ndarray, granular: int = 12) -> GAResult:
    """Run the memetic GA on distance matrix ``D`` and cost matrix ``C`` (node 0 = depot).

    The wall-clock budget starts after the kernels are compiled (``_ensure_compiled``), so that the first
    mission a process solves is not cut short by numba's JIT (which would make results depend on the
    state of the on-disk cache)."""
    _ensure_compiled(par)
    t0 = time.perf_counter()
    N = D.shape[0] - 1
    seed_numba(np.int64(seed))
    neigh = neighbours(D, granular)
    perm0 = np.asarray(perm0, dtype=np.int64)
    pop, sizes, fit = initial_population(pop_size, perm0, D, C, neigh, par, Q, p_ls)
    best = float(fit.min())
    history = [best]
    stall = 0
    gen = 0
    budget_hit = False
    R = np.zeros((Q, N + 1), np.int64)
    cnt = np.zeros(Q, np.int64)
    if N <= 1:
        generations = 0
    for gen in range(1, generations + 1):  # noqa: B007 -- gen is read after the loop (generations run)
        cp, cs, cf = make_children(pop, sizes, fit, n_offspring, D, C, neigh, par, tournament_k, p_mutation, p_ls)
        pop = np.vstack([pop, cp])
        sizes = np.vstack([sizes, cs])
        fit = np.concatenate([fit, cf])
        pop, sizes, fit = _select_distinct(pop, sizes, fit, pop_size)
        if p_ls < 1.0:
            for e in range(min(n_elite, pop_size)):
                fit[e] = educate(pop[e], sizes[e], D, C, neigh, par, R, cnt)
        nb = float(fit.min())
        if nb < best - 1e-9 * max(1.0, abs(best)):
            best = nb
            stall = 0
        else:
            stall += 1
        history.append(best)
        if stall >= patience:
            break
        if time.perf_counter() - t0 > time_budget_s:
            budget_hit = True
            break
    P, S, F = _select_distinct(pop, sizes, fit, min(n_return, len(fit)))
    return GAResult(P, S, F, gen, budget_hit, np.array(history))

