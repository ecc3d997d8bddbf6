"""Mission level: which UAVs fly and which targets each one visits (DESIGN §5.3).

Candidates come from the world model, never from an optimiser:

- swarm sizes Q: the most probable under P(Q_used | N bucket) (``q_top``, ``q_min_prob``);
- for each Q, the most probable mission *phrases* of the context (N bucket, Q) — an expert's whole
  allocation written in spatial letters — and allocations *covered greedily by the most probable
  mission words* of the context (start from the k-th most probable word, add the most probable word
  disjoint from those taken, until Q words); targets are mapped through their letters (a letter shared
  by several words goes to the word whose letters are angularly nearest the target; a letter no word
  covers goes to the angularly nearest word); each is also rotated by every whole sector;
- angular sweep partitions (Q groups of consecutive targets by polar angle, equal counts, several
  start angles).

Scoring of an allocation a with flying UAV groups g (Eqs. likelihood_model … kl_expanded):

- per UAV: J(o, w, a_g) = d_J(σ(a_g), w) + κ · max(0, c(a_g) − ĉ(o, w)) / ĉ(o, w) over the mission words w
  observed in the context (plus ∅ with J = τ), with σ the UAV's letter set, d_J the Jaccard distance,
  c = ω_d J_dist + ω_b J_bal + ω_s J_safe (Eq. mission_cost): J_dist the length of the UAV's tour
  estimated by nearest neighbour + 2-opt on D + ω_s O, J_bal = W²/l_ref with the workload
  W = J_dist + v·service·n (flight plus hover, in metres: the expert's balance term), J_safe the
  tour's length inside obstacles inflated by d_min_obs;
  ĉ(o, w) is the same cost from the expert's statistics of w scaled to this instance: the word's mean
  tour length and its mean share of the mission's targets times this instance's N;
- swarm size and mission cost: J(a, q) = |Q_a − q| + κ_plan · (C(a) − C_min) / C_min over the Q values q
  observed for the N bucket, with C(a) = Σ_g c + μ_launch Q_a the candidate's mission cost and C_min the
  cheapest candidate's (the mission cost scaled to what this instance admits);
- Δ_Msn(a) = Δ_Q(a) + mean over UAVs of Δ_g, the same for the surprise; cost(a) = C(a).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numba import njit

from pipeline.inference.belief import Belief, score, score_row, select
from pipeline.inference.config import MissionLevelConfig
from pipeline.inference.lexicon import Lexicon, Support, _popcount64
from pipeline.inference.scene import Scene
from pipeline.inference.tours import insertion_deltas, nn_order, tour_length, two_opt
from pipeline.reduce import np_sum
from pipeline.symbols.mission import context_key
from pipeline.worldmodel import NOVELTY_ID

__all__ = ["Allocation", "Allocations", "MissionResult", "mission_candidates", "score_allocations", "q_candidates",
           "MissionScorer", "fleet_insertions", "first_equal_rows", "first_rows"]


@dataclass(frozen=True, eq=False)
class Allocation:
    """UAV slot (0..q−1, numbered by first appearance) of every target (target id = index + 1)."""

    assign: np.ndarray
    source: str

    @property
    def q(self) -> int:
        return int(self.assign.max()) + 1 if len(self.assign) else 0

    @property
    def groups(self) -> tuple[np.ndarray, ...]:
        ids = np.arange(1, len(self.assign) + 1, dtype=np.int64)
        return tuple(ids[self.assign == j] for j in range(self.q))


@dataclass(frozen=True, eq=False)
class Allocations:
    """The candidate allocations of one instance: row i of ``assign`` is candidate i's UAV slot of every target
    (numbered by first appearance); ``blocks`` name where each row came from, as (first row, label, separator):
    row i of a block starting at row s is ``f"{label}{separator}{i - s}"`` (before deduplication; ``row`` maps
    a candidate to its row then)."""

    assign: np.ndarray          # (k, N) int64
    row: np.ndarray             # (k,) row of each candidate before deduplication
    blocks: tuple[tuple[int, str, str], ...]

    def __len__(self) -> int:
        return len(self.assign)

    @property
    def q(self) -> np.ndarray:
        """Swarm size of every candidate."""
        return self.assign.max(axis=1) + 1 if self.assign.shape[1] else np.zeros(len(self.assign), dtype=np.int64)

    def source(self, i: int) -> str:
        r = int(self.row[i])
        start, label, sep = next(b for b in reversed(self.blocks) if b[0] <= r)
        return f"{label}{sep}{r - start}"

    @property
    def sources(self) -> list[str]:
        return [self.source(i) for i in range(len(self))]

    def __getitem__(self, i: int) -> Allocation:
        return Allocation(self.assign[i], self.source(i))


@njit(cache=True)
def _canon_rows(A):
    """Relabel every row's slots by first appearance (so equal partitions give equal rows)."""
    out = np.empty_like(A)
    for r in range(A.shape[0]):
        remap = np.full(A.shape[1] + 1, -1, np.int64)
        nxt = 0
        for i in range(A.shape[1]):
            v = A[r, i]
            if remap[v] < 0:
                remap[v] = nxt
                nxt += 1
            out[r, i] = remap[v]
    return out


@njit(cache=True)
def first_equal_rows(keys):
    """Index of the first row equal to each row of ``keys`` (n, W) uint64 (an open-addressing hash table)."""
    rows, W = keys.shape
    size = 1
    while size < 2 * rows:
        size *= 2
    table = np.full(size, -1, np.int64)
    rep = np.empty(rows, np.int64)
    for r in range(rows):
        h = np.uint64(0)
        for w in range(W):
            h = (h ^ keys[r, w]) * np.uint64(0x9E3779B97F4A7C15)
        k = np.int64(h >> np.uint64(40)) & (size - 1)
        while True:
            j = table[k]
            if j < 0:
                table[k] = r
                rep[r] = r
                break
            same = True
            for w in range(W):
                if keys[j, w] != keys[r, w]:
                    same = False
                    break
            if same:
                rep[r] = j
                break
            k = (k + 1) & (size - 1)
    return rep


def first_rows(A: np.ndarray) -> np.ndarray:
    """Indices of the distinct rows of the int64 matrix ``A``, each at its first occurrence, in order."""
    A = np.ascontiguousarray(A, dtype=np.int64)
    rep = first_equal_rows(A.view(np.uint64))
    return np.flatnonzero(rep == np.arange(len(A)))


@njit(cache=True)
def _same_groups(A, qmax):
    """Row a·qmax + g of every (allocation a, slot g): the first such row with the same set of targets (−1 for an
    empty slot), the sets as bitsets of target ids."""
    na, n = A.shape
    bits = np.zeros((na * qmax, n // 64 + 1), np.uint64)
    for a in range(na):
        for i in range(n):
            t = i + 1
            bits[a * qmax + A[a, i], t >> 6] |= np.uint64(1) << np.uint64(t & 63)
    rep = first_equal_rows(bits)
    for r in range(na * qmax):
        empty = True
        for w in range(bits.shape[1]):
            if bits[r, w]:
                empty = False
                break
        if empty:
            rep[r] = -1
    return rep


@njit(cache=True)
def alloc_stats(C, D, O, letters, A, qmax):
    """Per allocation row of ``A`` and slot: tour length (D), length inside obstacles (O), target count and
    letter bitmask, the tour being nearest neighbour + 2-opt on C (the cost estimate of the mission level).
    A group several candidates share is toured once."""
    na, n = A.shape
    L = np.zeros((na, qmax))
    Ob = np.zeros((na, qmax))
    cnt = np.zeros((na, qmax))
    masks = np.zeros((na, qmax), np.uint64)
    rep = _same_groups(A, qmax)
    buf = np.empty(n, np.int64)
    for a in range(na):
        for g in range(qmax):
            r = rep[a * qmax + g]
            if r < 0:
                continue
            if r != a * qmax + g:
                ra, rg = r // qmax, r % qmax
                L[a, g], Ob[a, g], cnt[a, g], masks[a, g] = L[ra, rg], Ob[ra, rg], cnt[ra, rg], masks[ra, rg]
                continue
            k = 0
            for i in range(n):
                if A[a, i] == g:
                    buf[k] = i + 1
                    k += 1
            tour = two_opt(C, nn_order(C, buf[:k].copy(), 0))
            L[a, g] = tour_length(D, tour)
            Ob[a, g] = tour_length(O, tour)
            cnt[a, g] = k
            m = np.uint64(0)
            for i in range(k):
                m |= np.uint64(1) << np.uint64(letters[tour[i]])
            masks[a, g] = m
    return L, Ob, cnt, masks


@dataclass(frozen=True, eq=False)
class MissionResult:
    allocation: Allocation
    masks: np.ndarray           # (Q,) letter bitmask of every UAV's word
    word_ids: np.ndarray        # (Q,) world-model mission-word id (0 = unseen)
    delta: float
    surprise: float
    score: float
    cost: float
    context: int
    table: dict                 # one entry per candidate (columns of the mission LevelRecord)
    uav_delta: np.ndarray       # (Q,) Δ of each UAV's word
    uav_surprise: np.ndarray


@njit(cache=True)
def _group_cost(L, O, n, service_m, w_dist, w_bal, l_ref, w_safe):
    """c = ω_d J_dist + ω_b J_bal + ω_s J_safe (Eq. mission_cost) of one UAV group: tour length L, length O inside
    obstacles, n targets (the workload W = L + v·service·n)."""
    W = L + service_m * n
    return w_dist * L + w_bal * W * W / l_ref + w_safe * O


@njit(cache=True)
def _group_costs(L, O, n, service_m, w_dist, w_bal, l_ref, w_safe):
    out = np.empty(L.size)
    Lf, Of, nf = L.ravel(), O.ravel(), n.ravel()
    for i in range(L.size):
        out[i] = _group_cost(Lf[i], Of[i], nf[i], service_m, w_dist, w_bal, l_ref, w_safe)
    return out.reshape(L.shape)


@njit(cache=True)
def _group_row(mask, cost, wmasks, c_hat, log_p, tau, kappa, beta, a):
    """One UAV group (letter mask, cost) against a context's mission words: J = d_J + κ max(0, c − ĉ)/ĉ per word
    (a[0] = ∅, J = τ; ``a`` is scratch of k + 1) scored by :func:`~pipeline.inference.belief.score_row` ->
    (Δ, surprise, MAP column, MAP mass, novelty mass, min J)."""
    a[0] = -beta * tau
    lo = tau
    for j in range(wmasks.shape[0]):
        u = _popcount64(mask | wmasks[j])
        d = 0.0 if u == 0 else 1.0 - _popcount64(mask & wmasks[j]) / u
        ex = cost - c_hat[j]
        J = d + (kappa * ex / c_hat[j] if ex > 0 else 0.0)
        if J < lo:
            lo = J
        a[j + 1] = -beta * J
    delta, surpr, mapi, mapm, novel = score_row(a, log_p)
    return delta, surpr, mapi, mapm, novel, lo


@njit(cache=True)
def _mission_rows(masks, cost, wmasks, c_hat, log_p, tau, kappa, beta):
    """:func:`_group_row` of every group row (letter masks, costs) -> the Belief arrays and min J. Rows of equal
    (mask, cost) are scored once (at N = 50 a plan has ~660 groups, ~270 distinct)."""
    n = masks.shape[0]
    keys = np.empty((n, 2), np.uint64)
    keys[:, 0] = masks
    keys[:, 1] = cost.view(np.uint64)
    rep = first_equal_rows(keys)
    delta = np.empty(n)
    surpr = np.empty(n)
    mapi = np.empty(n, np.int64)
    mapm = np.empty(n)
    novel = np.empty(n)
    jmin = np.empty(n)
    a = np.empty(wmasks.shape[0] + 1)
    for i in range(n):
        r = rep[i]
        if r != i:
            delta[i], surpr[i], mapi[i], mapm[i], novel[i], jmin[i] = (delta[r], surpr[r], mapi[r], mapm[r],
                                                                       novel[r], jmin[r])
            continue
        delta[i], surpr[i], mapi[i], mapm[i], novel[i], jmin[i] = _group_row(masks[i], cost[i], wmasks, c_hat,
                                                                             log_p, tau, kappa, beta, a)
    return delta, surpr, mapi, mapm, novel, jmin


@njit(cache=True)
def _assign_rows(masks, rots, letters, theta, centre_ang, k_theta, k_r):
    """Word index of every target for every rotation r of the words ``masks`` (Q,) -> (R, N): a word
    containing the target's letter (angularly nearest if several), else the angularly nearest word; the
    angle of a word is the circular mean of its letters' sector centres. (A target whose letter one word
    alone contains needs no angle: an angular distance is at most π, the penalty of a word without the
    letter 2π.)"""
    Q, R, N = masks.shape[0], rots.shape[0], letters.shape[0]
    L = k_theta * k_r
    out = np.empty((R, N), np.int64)
    rm = np.empty(Q, np.uint64)
    wa = np.empty(Q)
    cc = np.empty(L)
    ss = np.empty(L)
    for b in range(L):
        cc[b] = np.cos(centre_ang[b])
        ss[b] = np.sin(centre_ang[b])
    full = (np.uint64(1) << np.uint64(k_theta)) - np.uint64(1)
    for ri in range(R):
        r = np.uint64(rots[ri])
        for q in range(Q):
            m = np.uint64(0)
            for ring in range(k_r):
                sh = np.uint64(ring * k_theta)
                block = (masks[q] >> sh) & full
                if r > 0:
                    block = ((block << r) | (block >> (np.uint64(k_theta) - r))) & full
                m |= block << sh
            rm[q] = m
            sx, sy = 0.0, 0.0
            for b in range(L):
                if (m >> np.uint64(b)) & np.uint64(1):
                    sx += cc[b]
                    sy += ss[b]
            wa[q] = np.arctan2(sy, sx)
        for i in range(N):
            bit = np.uint64(letters[i])
            n_in, only = 0, 0
            for q in range(Q):
                if (rm[q] >> bit) & np.uint64(1):
                    n_in += 1
                    only = q
            if n_in == 1:
                out[ri, i] = only
                continue
            best, bq = np.inf, 0
            for q in range(Q):
                if n_in > 1 and not ((rm[q] >> bit) & np.uint64(1)):
                    continue
                d = theta[i] - wa[q]
                v = abs(np.arctan2(np.sin(d), np.cos(d)))
                if n_in == 0:
                    v += 2 * np.pi
                if v < best:
                    best, bq = v, q
            out[ri, i] = bq
    return out


@njit(cache=True)
def fleet_insertions(D, O, routes, lens, visited, new, w_safe, masks, bit):
    """The fleet after each candidate UAV takes the new target ``new`` (the mission level of a new target).

    Candidates: every flying UAV (``lens`` > 0), then the first unused one (unused UAVs are interchangeable). A
    candidate inserts ``new`` where D + w_safe · O grows least, after its first ``visited`` targets. ``routes``
    are padded rows (lengths ``lens``), ``masks`` the fleet's mission-word bitmasks and ``bit`` the new target's
    letter bit. Returns the candidates, the insertion index per fleet UAV, and per candidate row the fleet's
    flying flags, tour lengths on D and inside obstacles (O), target counts and bitmasks after the insertion."""
    n_fleet = lens.shape[0]
    n_fly, unused = 0, -1
    for q in range(n_fleet):
        if lens[q] > 0:
            n_fly += 1
        elif unused < 0:
            unused = q
    n_cand = n_fly + (1 if unused >= 0 else 0)
    cand = np.empty(n_cand, np.int64)
    j = 0
    for q in range(n_fleet):
        if lens[q] > 0:
            cand[j] = q
            j += 1
    if unused >= 0:
        cand[j] = unused
    length = np.zeros(n_fleet)
    inside = np.zeros(n_fleet)
    count = np.zeros(n_fleet)
    for q in range(n_fleet):
        if lens[q] > 0:
            length[q] = tour_length(D, routes[q, : lens[q]])
            inside[q] = tour_length(O, routes[q, : lens[q]])
            count[q] = lens[q]
    insert_at = np.zeros(n_fleet, np.int64)
    fly = np.empty((n_cand, n_fleet), np.bool_)
    len_after = np.empty((n_cand, n_fleet))
    in_after = np.empty((n_cand, n_fleet))
    count_after = np.empty((n_cand, n_fleet))
    masks_after = np.empty((n_cand, n_fleet), np.uint64)
    for j in range(n_cand):
        q = cand[j]
        r = routes[q, : lens[q]]
        lo = min(visited[q], lens[q])
        dl = insertion_deltas(D, r, new)
        di = insertion_deltas(O, r, new)
        best, k = np.inf, lo
        for i in range(lo, lens[q] + 1):
            v = dl[i] + w_safe * di[i]
            if v < best or v != v:
                best, k = v, i
                if v != v:
                    break
        insert_at[q] = k
        for p in range(n_fleet):
            fly[j, p] = lens[p] > 0
            len_after[j, p] = length[p]
            in_after[j, p] = inside[p]
            count_after[j, p] = count[p]
            masks_after[j, p] = masks[p]
        fly[j, q] = True
        len_after[j, q] += dl[k]
        in_after[j, q] += di[k]
        count_after[j, q] += 1
        masks_after[j, q] |= bit
    return cand, insert_at, fly, len_after, in_after, count_after, masks_after


@njit(cache=True)
def _insertion_beliefs(D, O, routes, lens, visited, new, masks, bit, gc, ctx_fly, ctx_new, q_values, q_log_p, tau,
                       kappa, beta, kappa_plan, w_launch):
    """The mission level of a new target in one pass: :func:`fleet_insertions`, every candidate fleet's groups
    scored against the context of its swarm size (``ctx_fly``: the flying UAVs' count, ``ctx_new``: one more; each
    (mask words, ĉ, log p)), the swarm-size belief and Δ = Δ_Q + mean of the groups' Δ — the same arithmetic, in
    the same order, as :func:`score_allocations` (numpy's row sums by :func:`pipeline.reduce.np_sum`). A fleet row
    differs from the unchanged fleet in the candidate's group only, so each unchanged group is scored once per
    context. ``gc``: the group-cost weights (service_m, ω_d, ω_b, l_ref, ω_s). Returns per fleet UAV (unused UAVs
    share the first unused one's values): swarm size, Δ, surprise, mission cost, insertion index."""
    service_m, w_dist, w_bal, l_ref, w_safe = gc
    cand, insert_at, fly, len_after, in_after, count_after, masks_after = fleet_insertions(
        D, O, routes, lens, visited, new, w_safe, masks, bit)
    n_cand, n_fleet = fly.shape
    q_fleet = np.empty(n_fleet, np.int64)
    delta = np.empty(n_fleet)
    surpr = np.empty(n_fleet)
    cost = np.empty(n_fleet)
    if n_cand == 0:
        return q_fleet, delta, surpr, cost, insert_at
    a_fly = np.empty(ctx_fly[0].shape[0] + 1)
    a_new = np.empty(ctx_new[0].shape[0] + 1)
    # every group of the unchanged fleet, scored under both contexts: read from a candidate row that leaves it
    # unchanged (the unused candidate's, else the first other flying UAV's)
    base = np.zeros((2, 2, n_fleet))
    base_cost = np.zeros(n_fleet)
    has_unused = lens[cand[n_cand - 1]] == 0
    for p in range(n_fleet):
        if lens[p] > 0:
            j = n_cand - 1 if has_unused else (1 if cand[0] == p and n_cand > 1 else 0)
            c = _group_cost(len_after[j, p], in_after[j, p], count_after[j, p], service_m, w_dist, w_bal, l_ref,
                            w_safe)
            base_cost[p] = c
            r = _group_row(masks_after[j, p], c, ctx_fly[0], ctx_fly[1], ctx_fly[2], tau, kappa, beta, a_fly)
            base[0, 0, p], base[0, 1, p] = r[0], r[1]
            if has_unused:
                r = _group_row(masks_after[j, p], c, ctx_new[0], ctx_new[1], ctx_new[2], tau, kappa, beta, a_new)
                base[1, 0, p], base[1, 1, p] = r[0], r[1]
    qs = np.empty(n_cand, np.int64)
    cost_m = np.empty(n_cand)
    d_mean = np.empty(n_cand)
    s_mean = np.empty(n_cand)
    row_c = np.empty(n_fleet)
    row_d = np.empty(n_fleet)
    row_s = np.empty(n_fleet)
    for j in range(n_cand):
        q = cand[j]
        k = 0 if lens[q] > 0 else 1
        n_q = 0
        for p in range(n_fleet):
            if fly[j, p]:
                n_q += 1
                row_c[p], row_d[p], row_s[p] = base_cost[p], base[k, 0, p], base[k, 1, p]
            else:
                row_c[p], row_d[p], row_s[p] = 0.0, 0.0, 0.0
        c = _group_cost(len_after[j, q], in_after[j, q], count_after[j, q], service_m, w_dist, w_bal, l_ref, w_safe)
        ctx = ctx_fly if k == 0 else ctx_new
        r = _group_row(masks_after[j, q], c, ctx[0], ctx[1], ctx[2], tau, kappa, beta, a_fly if k == 0 else a_new)
        row_c[q], row_d[q], row_s[q] = c, r[0], r[1]
        qs[j] = n_q
        cost_m[j] = np_sum(row_c) + w_launch * n_q
        d_mean[j] = np_sum(row_d) / n_q
        s_mean[j] = np_sum(row_s) / n_q
    lo = cost_m.min()
    a = np.empty(q_values.shape[0] + 1)
    bq_d = np.empty(n_cand)
    bq_s = np.empty(n_cand)
    for j in range(n_cand):
        e = ((cost_m[j] - lo) / lo if lo > 0 else 0.0)
        a[0] = -beta * tau
        for t in range(q_values.shape[0]):
            J = np.abs(float(qs[j]) - q_values[t])
            if kappa_plan > 0:
                J = J + kappa_plan * e
            a[t + 1] = -beta * J
        bq_d[j], bq_s[j], _, _, _ = score_row(a, q_log_p)
    for q in range(n_fleet):
        j = n_cand - 1
        if lens[q] > 0:
            for i in range(n_cand):
                if cand[i] == q:
                    j = i
        else:
            insert_at[q] = 0
        q_fleet[q] = qs[j]
        delta[q] = bq_d[j] + d_mean[j]
        surpr[q] = bq_s[j] + s_mean[j]
        cost[q] = cost_m[j]
    return q_fleet, delta, surpr, cost, insert_at


def _wrap(a):
    return np.arctan2(np.sin(a), np.cos(a))


def q_candidates(lex: Lexicon, n_targets: int, config: MissionLevelConfig, n_fleet: int) -> list[int]:
    """Most probable swarm sizes for the N bucket (at most the fleet)."""
    sup = lex.support("nbucket", "q_used", lex.wm.symbol_id("nbucket", n_targets))
    p = np.exp(sup.log_p[1:])
    qs = lex.q_values[sup.ids]
    order = np.argsort(-p, kind="stable")
    out = []
    for i in order:
        q = int(qs[i])
        if q < 1 or q > n_fleet or q > n_targets:
            continue
        if out and (len(out) >= config.q_top or p[i] < config.q_min_prob):
            break
        out.append(q)
    if not out:
        out = [max(1, min(n_fleet, n_targets, int(round(np.sqrt(n_targets) / 1.5))))]
    return out


@njit(cache=True)
def _greedy_covers(masks, q, n):
    """Rows of ``q`` disjoint words: start from word s (s < n), then add each next word (in order) disjoint
    from those taken; only complete covers are kept (a partial one is another swarm size)."""
    out = np.zeros((min(n, masks.shape[0]), q), np.uint64)
    k = 0
    for s in range(min(n, masks.shape[0])):
        out[k, 0] = masks[s]
        used = masks[s]
        t = 1
        for m in masks:
            if t >= q:
                break
            if (m & used) == 0:
                out[k, t] = m
                used |= m
                t += 1
        if t == q:
            k += 1
    return out[:k]


def _covers(lex: Lexicon, ctx: int, q: int, n: int, present: int) -> np.ndarray:
    """Greedy covers by the most probable mission words of the context: start from the i-th word (i < n)
    whose letters lie among the present letters, add the most probable word disjoint from the taken ones."""
    ranked = lex.ranked_masks("context", "mission", ctx)
    masks = ranked[(ranked & ~np.uint64(present)) == 0]
    return _greedy_covers(masks, q, n)


def mission_candidates(lex: Lexicon, scene: Scene, config: MissionLevelConfig, qs: list[int],
                       centres: np.ndarray) -> Allocations:
    """Candidate allocations of the instance's targets (deduplicated, first occurrence kept)."""
    wm = lex.wm
    n = scene.n
    present = lex.mask_of_letters(scene.letters[1:])
    rots = np.arange(lex.k_theta if config.rotations else 1)
    centre_ang = np.arctan2(centres[:, 1], centres[:, 0])
    rows: list[np.ndarray] = []
    blocks: list[tuple[int, str, str]] = []
    n_rows = [0]

    def add(block: np.ndarray, label: str, sep: str) -> None:
        blocks.append((n_rows[0], label, sep))
        rows.append(block)
        n_rows[0] += len(block)

    for q in qs:
        ctx = wm.symbol_id("context", context_key(n, q))
        word_sets: list[tuple[str, np.ndarray]] = []
        if ctx != NOVELTY_ID and config.n_phrases:
            sup = lex.support("context", "phrase", ctx)
            order = np.argsort(-sup.log_p[1:], kind="stable")[: config.n_phrases]
            for pid in sup.ids[order]:
                word_sets.append((f"phrase:{int(pid)}", lex.phrase_masks(int(pid))))
        if ctx != NOVELTY_ID and config.n_covers:
            for i, m in enumerate(_covers(lex, ctx, q, config.n_covers, present)):
                word_sets.append((f"cover:{i}", m))
        for src, masks in word_sets:
            add(_assign_rows(masks, rots, scene.letters[1:], scene.theta[1:], centre_ang, lex.k_theta, lex.grid.k_r),
                src, "@")
        if config.n_sweeps:
            add(_sweeps(scene, n, q, config.n_sweeps), "sweep", ":")
    if not rows:
        # the model offers no allocation for any swarm size (a context no demonstration covers) and sweeps are off:
        # one sweep per size, so that a plan still exists (as the route level falls back to its generic orders)
        for q in qs:
            add(_sweeps(scene, n, q, 1), "sweep", ":")
    if not rows:
        return Allocations(np.zeros((0, n), np.int64), np.zeros(0, np.int64), ())
    A = _canon_rows(np.ascontiguousarray(np.vstack(rows).astype(np.int64)))
    keep = first_rows(A)
    return Allocations(A[keep], keep, tuple(blocks))


def _sweeps(scene: Scene, n: int, q: int, k: int) -> np.ndarray:
    """``k`` angular sweep partitions: Q groups of consecutive targets by polar angle (equal counts), the start
    rotated by n / (q k) targets each time."""
    order = np.argsort(scene.theta[1:], kind="stable")
    step = max(1, n // max(1, q * k))
    part = np.repeat(np.arange(q), [len(c) for c in np.array_split(np.arange(n), q)])
    sw = np.empty((k, n), dtype=np.int64)
    idx = np.arange(n)
    for s in range(k):
        sw[s, order[(idx + s * step) % n]] = part          # np.roll(order, -s·step)
    return sw


# --------------------------------------------------------------------------------------------- scoring

class MissionScorer:
    """Costs and mismatches of UAV groups against the context's mission words, for one instance. ``contexts``: a
    dict kept across scorers of one planner (a context's words and typical costs depend on N and the cruise speed
    besides the world model and the config)."""

    def __init__(self, lex: Lexicon, scene: Scene, config: MissionLevelConfig, contexts: dict | None = None):
        self.lex, self.scene, self.cfg = lex, scene, config
        inst = scene.instance
        self.service_m = config.service_s * inst.cruise_speed
        self._ctx: dict[tuple, tuple] = {} if contexts is None else contexts
        key = ("q_used", scene.n)
        if key not in self._ctx:
            sup = lex.support("nbucket", "q_used", lex.wm.symbol_id("nbucket", scene.n))
            self._ctx[key] = (sup, np.ascontiguousarray(lex.q_values[sup.ids], dtype=np.float64))
        self._q, self._q_values = self._ctx[key]

    @functools.cached_property
    def C(self) -> np.ndarray:
        """Leg cost of the tour estimates: D + ω_s O (they avoid obstacle-crossing legs)."""
        return self.scene.D + self.cfg.w_safe * self.scene.O

    def context(self, q: int) -> int:
        """World-model id of the context (N bucket, Q = ``q``) of this scene (cached with the context arrays)."""
        key = ("context", self.scene.n, int(q))
        hit = self._ctx.get(key)
        if hit is None:
            hit = self._ctx[key] = self.lex.wm.symbol_id("context", context_key(self.scene.n, q))
        return hit

    def _context_arrays(self, ctx: int):
        key = (ctx, self.scene.n, self.service_m)
        hit = self._ctx.get(key)
        if hit is None:
            sup = self.lex.support("context", "mission", ctx)
            L = self.lex.stat("mission", "length")[sup.ids]
            share = self.lex.stat("mission", "target_share")[sup.ids]
            W = L + self.service_m * share * self.scene.n
            c_hat = self.cfg.w_dist * L + self.cfg.w_bal * W * W / self.cfg.l_ref
            hit = (sup, self.lex.mission_mask[sup.ids], c_hat)
            self._ctx[key] = hit
        return hit

    @property
    def _weights(self) -> tuple[float, float, float, float, float]:
        c = self.cfg
        return float(self.service_m), float(c.w_dist), float(c.w_bal), float(c.l_ref), float(c.w_safe)

    def group_cost(self, L: np.ndarray, O: np.ndarray, n: np.ndarray) -> np.ndarray:
        """c = ω_d J_dist + ω_b J_bal + ω_s J_safe (Eq. mission_cost) per UAV group (:func:`_group_cost`)."""
        return _group_costs(*(np.asarray(v, dtype=np.float64) for v in (L, O, n)), *self._weights)

    def beliefs(self, ctx: int, masks: np.ndarray, cost: np.ndarray) -> tuple[Belief, np.ndarray, Support]:
        """Belief of every UAV group (rows: letter mask, cost) over the context's mission words ->
        (Belief, the best-matching word's J per row, the support); J is formed inside the kernel, never stored."""
        sup, wmasks, c_hat = self._context_arrays(ctx)
        out = _mission_rows(np.ascontiguousarray(masks, dtype=np.uint64), np.ascontiguousarray(cost, dtype=np.float64),
                            wmasks, c_hat, sup.log_p, self.cfg.tau, self.cfg.kappa, self.cfg.beta)
        return Belief(*out[:5]), out[5], sup

    def insertions(self, routes: np.ndarray, lens: np.ndarray, visited: np.ndarray, masks: np.ndarray,
                   bit: np.uint64) -> tuple[np.ndarray, ...]:
        """The mission level of a new target (the scene's last node) for a fleet flying padded ``routes`` (lengths
        ``lens``, ``visited`` targets each, word bitmasks ``masks``): "UAV q takes it" for every UAV, each at its
        cheapest insertion (:func:`_insertion_beliefs`). Returns per UAV: swarm size, Δ, surprise, cost, insertion
        index."""
        n_fly = int(np.count_nonzero(lens))
        c = self.cfg
        ctx_fly = self._context_arrays(self.context(max(n_fly, 1)))
        ctx_new = self._context_arrays(self.context(n_fly + 1)) if n_fly < len(lens) else ctx_fly
        return _insertion_beliefs(self.scene.D, self.scene.O, routes, lens, visited, self.scene.n, masks, bit,
                                  self._weights, ctx_fly[1:] + (ctx_fly[0].log_p,),
                                  ctx_new[1:] + (ctx_new[0].log_p,), self._q_values, self._q.log_p, float(c.tau),
                                  float(c.kappa), float(c.beta), float(c.kappa_plan), float(c.w_launch))

    def swarm_belief(self, qs: np.ndarray, cost: np.ndarray | None = None):
        """Belief over the swarm sizes of the N bucket of every candidate: J(a, q) = |Q_a − q| + κ_plan · e(a)
        with e(a) = (C(a) − min C) / min C the relative excess of the candidate's mission cost (Eq. mission_cost,
        launches included) over the cheapest candidate's — what this instance admits — and J(∅) = τ. With
        ``cost`` None (or κ_plan = 0) the excess is 0 and the rows depend on Q_a only."""
        sup = self._q
        J = np.empty((len(qs), len(sup.ids) + 1))
        J[:, 0] = self.cfg.tau
        J[:, 1:] = np.abs(np.asarray(qs, dtype=float)[:, None] - self._q_values[None, :])
        if cost is not None and self.cfg.kappa_plan > 0:
            c = np.asarray(cost, dtype=float)
            lo = float(c.min())
            J[:, 1:] += self.cfg.kappa_plan * ((c - lo) / lo if lo > 0 else np.zeros_like(c))[:, None]
        return score(J, sup.log_p, self.cfg.beta)


def score_allocations(lex: Lexicon, scene: Scene, allocs: Allocations, config: MissionLevelConfig,
                      rule: str, contexts: dict | None = None) -> MissionResult:
    """Δ, surprise, score and cost of every candidate allocation; the selected one (DESIGN §5.3). ``contexts``:
    the planner's cache of context arrays (:class:`MissionScorer`)."""
    if not len(allocs):
        raise ValueError("mission level: no candidate allocation")
    sc = MissionScorer(lex, scene, config, contexts)
    A = allocs.assign
    qs = allocs.q
    qmax = int(qs.max())
    L, Ob, cnt, masks = alloc_stats(sc.C, scene.D, scene.O, scene.letters, A, qmax)
    used = cnt > 0                                              # (k, qmax); slots 0..q−1 are used
    cost_g = np.where(used, sc.group_cost(L, Ob, cnt), 0.0)
    k = len(allocs)
    d_g = np.zeros((k, qmax))
    s_g = np.zeros((k, qmax))
    j_g = np.zeros((k, qmax))
    nov_g = np.zeros((k, qmax))
    map_g = np.zeros((k, qmax))
    ctx_of = {}
    for q in np.unique(qs):
        ctx = sc.context(int(q))
        ctx_of[int(q)] = ctx
        sel = (qs == q)[:, None] & used
        b, jmin, _ = sc.beliefs(ctx, masks[sel], cost_g[sel])
        d_g[sel], s_g[sel], j_g[sel], nov_g[sel], map_g[sel] = b.delta, b.surprise, jmin, b.novel_mass, b.map_mass
    cost = cost_g.sum(axis=1) + config.w_launch * qs
    bq = sc.swarm_belief(qs, cost)
    mean = lambda v: v.sum(axis=1) / qs  # noqa: E731
    delta = bq.delta + mean(d_g)
    surpr = bq.surprise + mean(s_g)
    sc_v = delta + surpr if rule == "free_energy" else delta
    i = select(sc_v, cost, config.delta_tie)
    qi = int(qs[i])
    word_ids = np.array([lex.mission_id(int(m)) for m in masks[i, :qi]], dtype=np.int64)
    table = {
        "candidate": np.arange(k, dtype=np.int32),
        "source": lambda: allocs.sources,
        "word": lambda: ["|".join(sorted(lex.mission_word(int(m)) for m in masks[j, : qs[j]])) for j in range(k)],
        "q_used": qs.astype(np.int32),
        "J": mean(j_g), "delta": delta, "surprise": surpr, "score": sc_v, "cost": cost,
        "q_map": mean(map_g), "q_novel": mean(nov_g),
        "selected": np.arange(k) == i}
    return MissionResult(allocs[i], masks[i, :qi].copy(), word_ids, float(delta[i]), float(surpr[i]), float(sc_v[i]),
                         float(cost[i]), ctx_of[qi], table, d_g[i, :qi].copy(), s_g[i, :qi].copy())
