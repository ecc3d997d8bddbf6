"""Inner loop of Growing Neural Gas (Fritzke 1995): the numba kernel (its pure-numpy test oracle is
``tests/symbols/gng_reference.py``).

Both functions process the signals ``X[order]`` one by one and update the network state in place:

- ``nodes``  (max_nodes, dim) float64 — reference vectors, rows ``0..n-1`` are live;
- ``error``  (max_nodes,) float64 — accumulated local errors;
- ``ages``   (max_nodes, max_nodes) int64 — symmetric edge-age matrix, ``-1`` = no edge;
- ``state``  (2,) int64 — ``[n_nodes, signals_seen]`` (the signal counter drives insertion every ``lam``).

One step (Fritzke's numbering): (2) nearest ``s1`` and second-nearest ``s2`` (ties to the lower index); (3) age
every edge of ``s1``; (4) ``E_s1 += ||x - w_s1||^2``; (5) move ``s1`` by ``eps_b`` and its topological
neighbours by ``eps_n``; (6) refresh or create the edge ``s1-s2`` at age 0; (7) remove edges of ``s1``
older than ``a_max`` and the nodes this leaves isolated (the last node is moved into the hole); (8) every
``lam`` signals, while ``n < max_nodes``, insert a node halfway between the node ``q`` of largest error and
its neighbour ``f`` of largest error, replace edge q-f by q-r and r-f, scale ``E_q``, ``E_f`` by ``alpha``
and set ``E_r = E_q``; (9) multiply every error by ``d``.

``eps_b`` and ``eps_n`` move linearly from their ``*0`` to their ``*1`` value over the pass (constant when
equal; the fine-tuning passes anneal them). The kernel and the reference perform the same floating-point
operations in the same order, so they agree to rounding (tests compare them).

Returns the sum over the pass of ``||x - w_s1||^2`` measured before adaptation (the online quantisation
error of the pass, used by the tolerance stop).
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["gng_pass", "nearest_node", "squared_distances", "two_nearest",
           "assign_and_sum"]


_GATHER = 1024  # signals X[order[...]] gathered into a contiguous buffer at a time (the reads are then sequential)


@numba.njit(cache=True, nogil=True, fastmath={"nnan", "nsz"}, inline="always")
def _min_of(a, n):
    """min(a[:n]) of non-NaN values as a vectorised reduction (the flags let LLVM reorder the compares; with no
    NaN and no -0.0 among squared distances the result is the value a sequential scan returns)."""
    b = np.inf
    for j in range(n):
        v = a[j]
        b = v if v < b else b
    return b


@numba.njit(cache=True, nogil=True)
def gng_pass(X, order, nodes, error, ages, state, max_nodes, lam, eps_b0, eps_b1, eps_n0, eps_n1,
             a_max, alpha, d, allow_insert):
    n = state[0]
    counter = state[1]
    dim = X.shape[1]
    m = order.shape[0]
    total = 0.0
    # the nodes transposed, kept in step with every write to ``nodes``: the winner search runs over nodes in
    # the inner loop (vectorised), with the same operations per node as the row-wise loop (bit-identical)
    nT = np.empty((dim, max_nodes))
    for j in range(n):
        for k in range(dim):
            nT[k, j] = nodes[j, k]
    dist = np.empty(max_nodes)
    nb = np.empty(max_nodes, dtype=np.int64)
    xb = np.empty((_GATHER, dim))
    for it in range(m):
        frac = it / m
        eps_b = eps_b0 + (eps_b1 - eps_b0) * frac
        eps_n = eps_n0 + (eps_n1 - eps_n0) * frac
        if it % _GATHER == 0:
            for i in range(min(_GATHER, m - it)):
                for k in range(dim):
                    xb[i, k] = X[order[it + i], k]
        x = xb[it % _GATHER]
        # (2) winner and second winner: s1 = the first node at the least distance, s2 = the first other node at
        # the least distance among the rest (what a sequential scan with strict < returns; n >= 2 always)
        for j in range(n):  # 0.0 + t*t == t*t exactly, so the first coordinate initialises
            t = x[0] - nT[0, j]
            dist[j] = t * t
        for k in range(1, dim):
            xk = x[k]
            for j in range(n):
                t = xk - nT[k, j]
                dist[j] += t * t
        b1 = _min_of(dist, n)
        s1 = 0
        while dist[s1] != b1:
            s1 += 1
        dist[s1] = np.inf
        b2 = _min_of(dist, n)
        s2 = 0
        while dist[s2] != b2 or s2 == s1:
            s2 += 1
        total += b1
        # (3) age edges of s1, (5) move neighbours; the neighbours are listed first without a branch per node
        # (each neighbour's update depends only on itself, so their order does not matter)
        c = 0
        for j in range(n):
            nb[c] = j
            c += ages[s1, j] >= 0
        old_edge = False
        for i in range(c):
            j = nb[i]
            ages[s1, j] += 1
            ages[j, s1] += 1
            old_edge |= ages[s1, j] > a_max
            for k in range(dim):
                nodes[j, k] += eps_n * (x[k] - nodes[j, k])
                nT[k, j] = nodes[j, k]
        # (4) error, (5) move winner
        error[s1] += b1
        for k in range(dim):
            nodes[s1, k] += eps_b * (x[k] - nodes[s1, k])
            nT[k, s1] = nodes[s1, k]
        # (6) refresh / create edge s1-s2
        ages[s1, s2] = 0
        ages[s2, s1] = 0
        # (7) remove old edges of s1 (descending, so moving the last node never skips a candidate); only edges
        # aged in (3) can be older than a_max, so the scan is skipped when none is
        for j in range(n - 1, -1, -1) if old_edge else range(0):
            if ages[s1, j] > a_max:
                ages[s1, j] = -1
                ages[j, s1] = -1
                isolated = True
                for k in range(n):
                    if ages[j, k] >= 0:
                        isolated = False
                        break
                if isolated:
                    last = n - 1
                    if j != last:
                        for k in range(dim):
                            nodes[j, k] = nodes[last, k]
                            nT[k, j] = nodes[j, k]
                        error[j] = error[last]
                        for k in range(n):
                            ages[j, k] = ages[last, k]
                        for k in range(n):
                            ages[k, j] = ages[k, last]
                        ages[j, j] = -1
                        if s1 == last:
                            s1 = j
                    for k in range(n):
                        ages[last, k] = -1
                        ages[k, last] = -1
                    error[last] = 0.0
                    n -= 1
        # (8) insertion
        counter += 1
        if allow_insert and n < max_nodes and counter % lam == 0:
            q = 0
            for j in range(1, n):
                if error[j] > error[q]:
                    q = j
            f = -1
            for j in range(n):
                if ages[q, j] >= 0 and (f < 0 or error[j] > error[f]):
                    f = j
            if f >= 0:
                r = n
                for k in range(dim):
                    nodes[r, k] = 0.5 * (nodes[q, k] + nodes[f, k])
                    nT[k, r] = nodes[r, k]
                ages[q, f] = -1
                ages[f, q] = -1
                ages[q, r] = 0
                ages[r, q] = 0
                ages[f, r] = 0
                ages[r, f] = 0
                error[q] *= alpha
                error[f] *= alpha
                error[r] = error[q]
                n += 1
        # (9) global error decay
        for j in range(n):
            error[j] *= d
    state[0] = n
    state[1] = counter
    return total


_ROWS = 128  # rows per block of the batch kernels (the block's distances stay in L1/L2)


@numba.njit(cache=True, nogil=True)
def _block_d2(X, a, b, nT, out):
    """out[r, j] = ||X[a + r] - node j||^2 for the rows a..b-1, with ``nT`` the nodes transposed (dim, n).
    Per (r, j) the same operations in the same order as the row-wise loop (0.0, then += t*t for k = 0..dim-1),
    so the distances are bit-identical to it; the inner loop runs over nodes (contiguous: vectorised)."""
    dim, n = nT.shape
    for r in range(b - a):
        for j in range(n):
            out[r, j] = 0.0
        for k in range(dim):
            xk = X[a + r, k]
            for j in range(n):
                t = xk - nT[k, j]
                out[r, j] += t * t


@numba.njit(cache=True, nogil=True, parallel=True)
def nearest_node(X, nodes):
    """Index of the nearest node (ties to the lower index) and the squared distance to it, for every row."""
    m = X.shape[0]
    n = nodes.shape[0]
    nT = np.ascontiguousarray(nodes.T)
    idx = np.empty(m, dtype=np.int64)
    d2 = np.empty(m, dtype=np.float64)
    for blk in numba.prange((m + _ROWS - 1) // _ROWS):
        a = blk * _ROWS
        b = min(m, a + _ROWS)
        dist = np.empty((b - a, n))
        _block_d2(X, a, b, nT, dist)
        for r in range(b - a):
            best = np.inf
            bj = 0
            for j in range(n):
                if dist[r, j] < best:
                    best = dist[r, j]
                    bj = j
            idx[a + r] = bj
            d2[a + r] = best
    return idx, d2


@numba.njit(cache=True, nogil=True)
def squared_distances(X, nodes):
    """(n_samples, n_nodes) squared Euclidean distances, computed exactly (no expansion trick)."""
    m, dim = X.shape
    n = nodes.shape[0]
    out = np.empty((m, n), dtype=np.float64)
    for i in range(m):
        for j in range(n):
            dist = 0.0
            for k in range(dim):
                t = X[i, k] - nodes[j, k]
                dist += t * t
            out[i, j] = dist
    return out


@numba.njit(cache=True, nogil=True)
def _block_d2_by_node(X, a, b, nodes, xT, out):
    """out[j, r] = ||X[a + r] - node j||^2 for the rows a..b-1 (node-major: the inner loop runs over rows),
    ``xT`` scratch for the block transposed. The same operations per (r, j) as :func:`_block_d2`."""
    dim = X.shape[1]
    for r in range(b - a):
        for k in range(dim):
            xT[k, r] = X[a + r, k]
    for j in range(nodes.shape[0]):
        for r in range(b - a):
            out[j, r] = 0.0
        for k in range(dim):
            c = nodes[j, k]
            for r in range(b - a):
                t = xT[k, r] - c
                out[j, r] += t * t


@numba.njit(cache=True, nogil=True, parallel=True)
def two_nearest(X, nodes):
    """Nearest and second-nearest node of every row of ``X`` (ties to the lower index, as in the GNG step)
    and the two squared distances. Per row the comparisons run over the nodes in index order, as in the GNG
    step; they are written as selects over a block of rows so that the loop vectorises."""
    m, dim = X.shape
    n = nodes.shape[0]
    s1 = np.empty(m, dtype=np.int64)
    s2 = np.empty(m, dtype=np.int64)
    d1 = np.empty(m, dtype=np.float64)
    d2 = np.empty(m, dtype=np.float64)
    for blk in numba.prange((m + _ROWS - 1) // _ROWS):  # rows are independent: same result on any thread count
        a = blk * _ROWS
        b = min(m, a + _ROWS)
        dist = np.empty((n, _ROWS))
        xT = np.empty((dim, _ROWS))
        _block_d2_by_node(X, a, b, nodes, xT, dist)
        b1 = np.full(_ROWS, np.inf)
        b2 = np.full(_ROWS, np.inf)
        j1 = np.full(_ROWS, -1, np.int64)
        j2 = np.full(_ROWS, -1, np.int64)
        for j in range(n):
            for r in range(b - a):
                dj = dist[j, r]
                lt1 = dj < b1[r]
                lt2 = dj < b2[r]
                nb2 = b1[r] if lt1 else (dj if lt2 else b2[r])
                nj2 = j1[r] if lt1 else (j if lt2 else j2[r])
                b1[r] = dj if lt1 else b1[r]
                j1[r] = j if lt1 else j1[r]
                b2[r] = nb2
                j2[r] = nj2
        for r in range(b - a):
            s1[a + r] = j1[r]
            s2[a + r] = j2[r]
            d1[a + r] = b1[r]
            d2[a + r] = b2[r]
    return s1, s2, d1, d2


_SAFE = 1e-9  # relative margin on the bounds: a row is skipped only when the bound clears it by this much


@numba.njit(cache=True, nogil=True, parallel=True)
def assign_and_sum(X, nodes, prev_nodes, idx, upper, lower, first):
    """One Lloyd assignment -- nearest node (ties to the lower index) and squared distance of every row -- and
    per-node sample sums/counts, with Hamerly's bounds (2010): ``upper[i]`` bounds the distance of row i to its
    node ``idx[i]``, ``lower[i]`` its distance to every other node; after the nodes moved from ``prev_nodes``
    the bounds grow / shrink by the moves, and a row whose upper bound stays below max(lower bound, half the
    distance from its node to the nearest other node) keeps its node without a search (its squared distance is
    recomputed exactly). ``first``: no bounds yet, search every row. Rows that tie or come within ``_SAFE`` of
    a tie are searched, so the assignment and the distances are exactly those of a full search; the sums are
    added in row order, so the result does not depend on the number of threads. Returns (squared distances,
    sums, counts, number of rows whose node changed)."""
    m, dim = X.shape
    n = nodes.shape[0]
    nT = np.ascontiguousarray(nodes.T)
    d2 = np.empty(m, dtype=np.float64)
    drift = np.zeros(n)
    half = np.full(n, np.inf)   # half the distance from each node to its nearest other node
    max_drift = 0.0
    if not first:
        for j in range(n):
            s = 0.0
            for k in range(dim):
                t = nodes[j, k] - prev_nodes[j, k]
                s += t * t
            drift[j] = np.sqrt(s)
            max_drift = max(max_drift, drift[j])
        for j in range(n):
            for q in range(j + 1, n):
                s = 0.0
                for k in range(dim):
                    t = nodes[j, k] - nodes[q, k]
                    s += t * t
                h = 0.5 * np.sqrt(s)
                if h < half[j]:
                    half[j] = h
                if h < half[q]:
                    half[q] = h
    n_blocks = (m + _ROWS - 1) // _ROWS
    changed = np.zeros(n_blocks, dtype=np.int64)
    for blk in numba.prange(n_blocks):
        a = blk * _ROWS
        b = min(m, a + _ROWS)
        dist = np.empty(n)
        moved = 0
        for i in range(a, b):
            if not first:
                c = idx[i]
                u = upper[i] + drift[c]
                lo = lower[i] - max_drift
                z = max(lo, half[c])
                s = 0.0
                for k in range(dim):
                    t = X[i, k] - nodes[c, k]
                    s += t * t
                u = np.sqrt(s)  # tightened: the exact distance to the current node
                if u < z * (1.0 - _SAFE):
                    d2[i] = s
                    upper[i] = u
                    lower[i] = lo
                    continue
            # full search (the same operations as nearest_node)
            for j in range(n):
                dist[j] = 0.0
            for k in range(dim):
                xk = X[i, k]
                for j in range(n):
                    t = xk - nT[k, j]
                    dist[j] += t * t
            b1 = np.inf
            b2 = np.inf
            j1 = 0
            for j in range(n):
                dj = dist[j]
                if dj < b1:
                    b2 = b1
                    b1 = dj
                    j1 = j
                elif dj < b2:
                    b2 = dj
            moved += j1 != idx[i]
            idx[i] = j1
            d2[i] = b1
            upper[i] = np.sqrt(b1)
            lower[i] = np.sqrt(b2)
        changed[blk] = moved
    sums = np.zeros((n, dim), dtype=np.float64)
    counts = np.zeros(n, dtype=np.int64)
    for i in range(m):
        bj = idx[i]
        counts[bj] += 1
        for k in range(dim):
            sums[bj, k] += X[i, k]
    return d2, sums, counts, changed.sum()
