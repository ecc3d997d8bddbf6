"""Small numba kernels on single tours (depot = node 0 at both ends, targets 1..N).

Used by the online planner to cost candidates (length, turning, crossings, insertion deltas) and by the
optional 2-opt polish. Routes are int64 arrays of target ids; ``D`` is the (N+1, N+1) distance matrix
and ``xy`` the (N+1, 2) node coordinates.
"""
from __future__ import annotations

import itertools

import numpy as np
from numba import njit

__all__ = ["tour_length", "nn_order", "two_opt", "turn_total", "self_crossings", "insertion_deltas",
           "letter_order", "word_orders", "segments_cross", "crossings_between", "route_symbols", "route_costs", "pad",
           "insertions"]


@njit(cache=True)
def tour_length(D, route):
    prev = 0
    s = 0.0
    for t in route:
        s += D[prev, t]
        prev = t
    return s + D[prev, 0]


@njit(cache=True)
def nn_order(D, nodes, start):
    """Nearest-neighbour order of ``nodes`` starting from node ``start``."""
    n = nodes.shape[0]
    out = nodes.copy()
    used = np.zeros(n, np.bool_)
    cur = start
    for k in range(n):
        best, bi = np.inf, -1
        for i in range(n):
            if not used[i] and D[cur, nodes[i]] < best:
                best, bi = D[cur, nodes[i]], i
        used[bi] = True
        out[k] = nodes[bi]
        cur = nodes[bi]
    return out


@njit(cache=True)
def two_opt(D, route):
    """First-improvement 2-opt on the closed tour depot → route → depot until no move improves."""
    n = route.shape[0]
    p = np.zeros(n + 2, np.int64)
    p[1:n + 1] = route
    improved = True
    while improved:
        improved = False
        for i in range(1, n):
            for j in range(i + 1, n + 1):
                d = D[p[i - 1], p[j]] + D[p[i], p[j + 1]] - D[p[i - 1], p[i]] - D[p[j], p[j + 1]]
                if d < -1e-9:
                    a, b = i, j
                    while a < b:
                        p[a], p[b] = p[b], p[a]
                        a += 1
                        b -= 1
                    improved = True
    return p[1:n + 1].copy()


@njit(cache=True)
def turn_total(xy, route):
    """Σ |heading change| at every target of depot → route → depot [rad] (the world model's `turn`)."""
    n = route.shape[0]
    s = 0.0
    for k in range(n):
        a = 0 if k == 0 else route[k - 1]
        c = 0 if k == n - 1 else route[k + 1]
        s += _heading_change(xy, a, route[k], c)
    return s


@njit(cache=True)
def _heading_change(xy, a, b, c):
    """|heading change| at b between legs a -> b and b -> c, wrapped to [0, π]."""
    h1 = np.arctan2(xy[b, 1] - xy[a, 1], xy[b, 0] - xy[a, 0])
    h2 = np.arctan2(xy[c, 1] - xy[b, 1], xy[c, 0] - xy[b, 0])
    d = h2 - h1
    return abs(np.arctan2(np.sin(d), np.cos(d)))


@njit(cache=True)
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True)
def segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
    """Proper intersection of segments ab and cd (touching endpoints do not count). Segments whose bounding boxes
    are apart cannot cross: they are rejected before the orientation tests."""
    if max(ax, bx) < min(cx, dx) or max(cx, dx) < min(ax, bx) or max(ay, by) < min(cy, dy) or max(cy, dy) < min(ay, by):
        return False
    o1 = _orient(ax, ay, bx, by, cx, cy)
    o2 = _orient(ax, ay, bx, by, dx, dy)
    o3 = _orient(cx, cy, dx, dy, ax, ay)
    o4 = _orient(cx, cy, dx, dy, bx, by)
    return (o1 * o2 < 0) and (o3 * o4 < 0)


@njit(cache=True)
def self_crossings(xy, route):
    """Number of pairs of non-adjacent legs of the closed tour that cross."""
    n = route.shape[0]
    m = n + 1                       # legs
    p = np.zeros(n + 2, np.int64)
    p[1:n + 1] = route
    c = 0
    for i in range(m):
        for j in range(i + 2, m):
            if i == 0 and j == m - 1:
                continue            # both legs touch the depot
            a, b, cc, d = p[i], p[i + 1], p[j], p[j + 1]
            if segments_cross(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], xy[cc, 0], xy[cc, 1], xy[d, 0], xy[d, 1]):
                c += 1
    return c


@njit(cache=True)
def insertion_deltas(D, route, node):
    """Length increase of inserting ``node`` at every index 0..len(route) of the closed tour."""
    n = route.shape[0]
    out = np.empty(n + 1)
    for i in range(n + 1):
        a = 0 if i == 0 else route[i - 1]
        b = 0 if i == n else route[i]
        out[i] = D[a, node] + D[node, b] - D[a, b]
    return out


@njit(cache=True)
def letter_order(D, xy, targets, t_letter, seq, centre, mode):
    """Order ``targets`` following the letter sequence ``seq`` of a route word.

    Letters are visited in ``seq`` order; a target whose letter is absent from ``seq`` joins the
    occurrence of the letter whose centre is nearest. A letter occurring several times in ``seq`` has
    its targets split between its occurrences by the nearest occurrence position (the previous and
    next letters' centres). Within an occurrence targets are ordered by nearest neighbour from the
    current point (``mode`` 0), by their projection on the direction from the previous to the next
    letter centre (1), by nearest neighbour backwards from the next letter's centre (2: the occurrence
    ends next to where the route goes on), or by nearest neighbour forwards with the target nearest the
    next letter's centre kept for last (3)."""
    return _order_occurrences(D, xy, targets, _occurrences(xy, targets, t_letter, seq, centre), seq, centre, mode)


@njit(cache=True)
def _occurrences(xy, targets, t_letter, seq, centre):
    """The occurrence of a letter of ``seq`` each target joins (see :func:`letter_order`)."""
    n = targets.shape[0]
    L = seq.shape[0]
    occ = np.empty(n, np.int64)
    for k in range(n):
        tl = t_letter[k]
        best, bi = np.inf, -1
        for j in range(L):
            if seq[j] == tl:
                # several occurrences: the one whose neighbours' centres are nearest the target
                pj = 0 if j == 0 else seq[j - 1]
                nj = 0 if j == L - 1 else seq[j + 1]
                px = centre[pj, 0] if j > 0 else 0.0
                py = centre[pj, 1] if j > 0 else 0.0
                nx = centre[nj, 0] if j < L - 1 else 0.0
                ny = centre[nj, 1] if j < L - 1 else 0.0
                tx = xy[targets[k], 0]
                ty = xy[targets[k], 1]
                d = np.hypot(tx - px, ty - py) + np.hypot(tx - nx, ty - ny)
                if d < best:
                    best, bi = d, j
        if bi < 0:
            for j in range(L):
                d = np.hypot(xy[targets[k], 0] - centre[seq[j], 0], xy[targets[k], 1] - centre[seq[j], 1])
                if d < best:
                    best, bi = d, j
        occ[k] = bi
    return occ


@njit(cache=True)
def _order_occurrences(D, xy, targets, occ, seq, centre, mode):
    """Targets ordered occurrence by occurrence in ``mode`` (see :func:`letter_order`)."""
    n = targets.shape[0]
    L = seq.shape[0]
    out = np.empty(n, np.int64)
    pos = 0
    cur = 0
    used = np.zeros(n, np.bool_)
    for j in range(L):
        # direction of flow through this occurrence
        ax = 0.0 if j == 0 else centre[seq[j - 1], 0]
        ay = 0.0 if j == 0 else centre[seq[j - 1], 1]
        bx = 0.0 if j == L - 1 else centre[seq[j + 1], 0]
        by = 0.0 if j == L - 1 else centre[seq[j + 1], 1]
        fx, fy = bx - ax, by - ay
        start = pos
        px, py = bx, by                 # mode 2: walk backwards from the exit point
        ex = -1                         # mode 3: the target nearest the exit point goes last
        if mode == 3:
            be = np.inf
            for k in range(n):
                if not used[k] and occ[k] == j:
                    v = np.hypot(xy[targets[k], 0] - bx, xy[targets[k], 1] - by)
                    if v < be:
                        be, ex = v, k
        while True:
            best, bi = np.inf, -1
            for k in range(n):
                if used[k] or occ[k] != j or k == ex:
                    continue
                if mode == 1:
                    v = xy[targets[k], 0] * fx + xy[targets[k], 1] * fy
                elif mode == 2:
                    v = np.hypot(xy[targets[k], 0] - px, xy[targets[k], 1] - py)
                else:
                    v = D[cur, targets[k]]
                if v < best:
                    best, bi = v, k
            if bi < 0:
                break
            used[bi] = True
            out[pos] = targets[bi]
            pos += 1
            cur = targets[bi]
            px, py = xy[targets[bi], 0], xy[targets[bi], 1]
        if ex >= 0:
            used[ex] = True
            out[pos] = targets[ex]
            pos += 1
            cur = targets[ex]
        if mode == 2:
            a, b = start, pos - 1
            while a < b:
                out[a], out[b] = out[b], out[a]
                a += 1
                b -= 1
        if pos > start:
            cur = out[pos - 1]
    return out


@njit(cache=True)
def word_orders(D, xy, targets, t_letter, words, wlen, centre):
    """:func:`letter_order` of ``targets`` for every route word (padded rows of ``words``, lengths ``wlen``) in
    each of its four modes -> (4 · len(words), len(targets)) orders, word-major (row 4w + mode)."""
    k = words.shape[0]
    out = np.empty((4 * k, targets.shape[0]), np.int64)
    for w in range(k):
        seq = words[w, : wlen[w]].copy()
        occ = _occurrences(xy, targets, t_letter, seq, centre)      # the same in every mode
        for mode in range(4):
            out[4 * w + mode] = _order_occurrences(D, xy, targets, occ, seq, centre, mode)
    return out


@njit(cache=True)
def crossings_between(xy, a, b):
    """Number of crossing leg pairs between the closed tours ``a`` and ``b`` (legs touching the shared
    depot do not cross each other there)."""
    na = a.shape[0]
    c = 0
    for i in range(na + 1):
        c += _leg_crossings(xy, 0 if i == 0 else a[i - 1], 0 if i == na else a[i], b)
    return c


@njit(cache=True)
def _leg_crossings(xy, u, v, b):
    """Legs of the closed tour ``b`` that leg u -> v crosses."""
    nb = b.shape[0]
    c = 0
    for j in range(nb + 1):
        w = 0 if j == 0 else b[j - 1]
        z = 0 if j == nb else b[j]
        if segments_cross(xy[u, 0], xy[u, 1], xy[v, 0], xy[v, 1], xy[w, 0], xy[w, 1], xy[z, 0], xy[z, 1]):
            c += 1
    return c


@njit(cache=True)
def route_symbols(letters, xy, orders, lens, eps):
    """Route word of every padded order row: collapsed letter sequence (padded with -1), its length and
    the rotation-sense code (0 ccw, 1 cw, 2 col; :func:`pipeline.symbols.route.rotation_sense`)."""
    n, w = orders.shape
    seq = np.full((n, w), -1, np.int64)
    slen = np.zeros(n, np.int64)
    sense = np.zeros(n, np.int64)
    for i in range(n):
        k = 0
        a2 = 0.0
        sc = 0.0
        for j in range(lens[i]):
            t = orders[i, j]
            lt = letters[t]
            if k == 0 or seq[i, k - 1] != lt:
                seq[i, k] = lt
                k += 1
            sc += xy[t, 0] * xy[t, 0] + xy[t, 1] * xy[t, 1]
            if j + 1 < lens[i]:
                u = orders[i, j + 1]
                a2 += xy[t, 0] * xy[u, 1] - xy[u, 0] * xy[t, 1]
        slen[i] = k
        if abs(a2) <= eps * sc or sc == 0.0:
            sense[i] = 2
        elif a2 > 0:
            sense[i] = 0
        else:
            sense[i] = 1
    return seq, slen, sense


@njit(cache=True)
def route_costs(C, xy, orders, lens, others, olens, w_len, w_turn, w_cross):
    """c = w_len·L_C + w_turn·Σ|heading change| + w_cross·crossings (self and with each other route) per row. A leg's
    crossings with the other routes are counted once per call (candidate orders share most of their legs)."""
    n = orders.shape[0]
    out = np.empty(n)
    memo = np.full((xy.shape[0], xy.shape[0]), -1, np.int64)
    for i in range(n):
        o = orders[i, : lens[i]]
        cross = self_crossings(xy, o)
        for k in range(lens[i] + 1):
            u = 0 if k == 0 else o[k - 1]
            v = 0 if k == lens[i] else o[k]
            c = memo[u, v]
            if c < 0:
                c = 0
                for j in range(others.shape[0]):
                    if olens[j] > 0:
                        c += _leg_crossings(xy, u, v, others[j, : olens[j]])
                memo[u, v] = c
            cross += c
        out[i] = w_len * tour_length(C, o) + w_turn * turn_total(xy, o) + w_cross * cross
    return out


@njit(cache=True)
def _cross(xy, a, b, c, d):
    return segments_cross(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], xy[c, 0], xy[c, 1], xy[d, 0], xy[d, 1])


@njit(cache=True)
def insertion_costs(C, xy, route, node, lo, others, olens, skip, w_len, w_turn, w_cross):
    """:func:`route_costs` of every order of :func:`insertions` (``route`` with ``node`` at index lo..len) against
    the routes of ``others`` but row ``skip``, bit for bit, without recounting what an insertion leaves unchanged:
    inserting at index i replaces leg i of the closed tour by two legs, so the crossing counts (integers) are the
    route's own minus leg i's plus the two new legs', and the turn sum adds the same per-target terms in the same
    order with three of them new. Tour lengths are summed directly (as :func:`tour_length`)."""
    n = route.shape[0]
    m = n + 1                                   # legs of the closed tour depot -> route -> depot
    p = np.zeros(n + 2, np.int64)
    p[1:n + 1] = route
    # crossings of every leg of the route with its non-adjacent legs (as self_crossings pairs them) and with others
    own = np.zeros(m, np.int64)
    self_total = 0
    for i in range(m):
        for j in range(i + 2, m):
            if i == 0 and j == m - 1:
                continue
            if _cross(xy, p[i], p[i + 1], p[j], p[j + 1]):
                own[i] += 1
                own[j] += 1
                self_total += 1
    oth = np.zeros(m, np.int64)
    oth_total = 0
    for r in range(others.shape[0]):
        if r == skip or olens[r] <= 0:
            continue
        for i in range(m):
            c = _leg_crossings(xy, p[i], p[i + 1], others[r, : olens[r]])
            oth[i] += c
            oth_total += c
    turn = np.empty(n)                          # the route's per-target heading changes
    for k in range(n):
        turn[k] = _heading_change(xy, p[k], p[k + 1], p[k + 2])
    k_cand = n + 1 - lo
    out = np.empty(k_cand)
    q = np.zeros(n + 3, np.int64)
    for r_i in range(k_cand):
        i = lo + r_i                            # node between p[i] and p[i + 1]: leg i -> (p[i], node), (node, p[i+1])
        q[: i + 1] = p[: i + 1]
        q[i + 1] = node
        q[i + 2: n + 3] = p[i + 1: n + 2]
        m2 = m + 1
        cross = self_total - own[i]
        for a in (i, i + 1):                    # the two new legs against every non-adjacent leg of the new tour
            for j in range(m2):
                if j == i or j == i + 1 or j == a - 1 or j == a + 1:
                    continue
                if (a == 0 and j == m2 - 1) or (j == 0 and a == m2 - 1):
                    continue
                if _cross(xy, q[a], q[a + 1], q[j], q[j + 1]):
                    cross += 1
        cross += oth_total - oth[i]
        for r in range(others.shape[0]):
            if r == skip or olens[r] <= 0:
                continue
            for a in (i, i + 1):
                cross += _leg_crossings(xy, q[a], q[a + 1], others[r, : olens[r]])
        s = 0.0                                 # turn_total of the new order: targets q[1..n+1]
        for k in range(n + 1):
            if k < i - 1:
                t = turn[k]
            elif k <= i + 1:
                t = _heading_change(xy, q[k], q[k + 1], q[k + 2])
            else:
                t = turn[k - 1]
            s += t
        length = 0.0
        for k in range(m2):
            length += C[q[k], q[k + 1]]
        out[r_i] = w_len * length + w_turn * s + w_cross * cross
    return out


def pad(rows, fill: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """Ragged int sequences (lists or arrays; none at all gives a (0, 1) array) -> (padded (n, max_len) int64 array,
    lengths)."""
    lens = np.fromiter(map(len, rows), np.int64, len(rows))
    flat = np.fromiter(itertools.chain.from_iterable(rows), np.int64, int(lens.sum()))
    return _scatter(flat, lens, max(1, int(lens.max())) if len(rows) else 1, fill), lens


@njit(cache=True)
def _scatter(flat, lens, width, fill):
    out = np.full((lens.shape[0], width), fill, np.int64)
    k = 0
    for i in range(lens.shape[0]):
        for j in range(lens[i]):
            out[i, j] = flat[k]
            k += 1
    return out


@njit(cache=True)
def insertions(route, node, lo):
    """Every order of ``route`` with ``node`` inserted at index lo..len(route), as padded rows."""
    n = route.shape[0]
    k = n + 1 - lo
    out = np.empty((k, n + 1), np.int64)
    for r in range(k):
        i = lo + r
        for j in range(i):
            out[r, j] = route[j]
        out[r, i] = node
        for j in range(i, n):
            out[r, j + 1] = route[j]
    return out
