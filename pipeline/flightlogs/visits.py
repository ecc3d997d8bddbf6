"""Target visits: arrival within a radius of known targets, or dwell detection + clustering across flights."""
from __future__ import annotations

import numpy as np
import polars as pl
from scipy.cluster.hierarchy import fcluster, linkage

from pipeline.flightlogs.config import VisitConfig

__all__ = ["radius_visits", "dwell_points", "cluster_dwells", "VISIT_COLUMNS", "VISIT_INPUT"]

VISIT_COLUMNS = ("flight_id", "experiment_id", "uav_id", "target_id", "t_arrive", "t_leave", "x", "y")
VISIT_INPUT = ("t", "x", "y", "vx", "vy", "valid")   # the samples columns visits and dwells read


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def _merge(starts, ends, t, max_gap):
    """Merge runs separated by less than ``max_gap`` seconds (a pilot overshooting and coming back)."""
    if starts.size == 0:
        return starts, ends
    gap = t[starts[1:]] - t[ends[:-1] - 1]
    cut = np.concatenate(([True], gap >= max_gap))
    return starts[cut], np.concatenate((ends[:-1][cut[1:]], ends[-1:]))


_SLICE = 1 << 20


def _valid_xy(samples: pl.DataFrame, v_dwell: float, null_is_slow: bool):
    """t, x, y of the valid samples and whether each is slow (horizontal speed below ``v_dwell``; a null velocity
    counts as slow when ``null_is_slow``). Built a slice at a time: the extra memory is three float columns and a
    mask of the valid rows, not copies of the five columns read (a 10 M-sample flight: ~250 MB, not ~750 MB)."""
    fill = 0.0 if null_is_slow else np.inf
    n = int(samples["valid"].sum() or 0)
    t, x, y, slow = np.empty(n), np.empty(n), np.empty(n), np.empty(n, bool)
    k = 0
    for s0 in range(0, samples.height, _SLICE):
        s = samples.slice(s0, _SLICE).select(VISIT_INPUT).filter(pl.col("valid"))
        m = s.height
        t[k:k + m], x[k:k + m], y[k:k + m] = s["t"].to_numpy(), s["x"].to_numpy(), s["y"].to_numpy()
        slow[k:k + m] = np.hypot(s["vx"].fill_null(fill).to_numpy(), s["vy"].fill_null(fill).to_numpy()) < v_dwell
        k += m
    return t, x, y, slow


def radius_visits(samples: pl.DataFrame, targets: np.ndarray, target_ids: np.ndarray, config: VisitConfig,
                  min_stay_s: float = 0.0) -> pl.DataFrame:
    """Visits of one flight to known targets: stays within ``visit_radius`` (horizontal) with at least
    ``min_stay_s`` of speed below ``v_dwell``; stays separated by less than ``t_dwell`` (an overshoot and
    return) are one visit. Columns: target_id, t_arrive, t_leave, x, y."""
    t, x, y, slow = _valid_xy(samples, config.v_dwell, null_is_slow=True)
    rows = []
    if t.size == 0:
        return pl.DataFrame(schema={"target_id": pl.Int32, "t_arrive": pl.Float64, "t_leave": pl.Float64,
                                    "x": pl.Float64, "y": pl.Float64})
    dt = float(np.median(np.diff(t), overwrite_input=True)) if t.size > 1 else 0.0
    for k, tid in enumerate(target_ids):
        inside = np.hypot(x - targets[k, 0], y - targets[k, 1]) <= config.visit_radius
        st, en = _runs(inside)
        st, en = _merge(st, en, t, config.t_dwell)
        for a, b in zip(st, en):
            # a visit is a stop: at least min_stay_s of slow flight inside the radius (fly-throughs do not count)
            if slow[a:b].sum() * dt >= min_stay_s:
                rows.append((int(tid), float(t[a]), float(t[b - 1]), float(x[a:b].mean()), float(y[a:b].mean())))
    rows.sort(key=lambda r: (r[1], r[0]))
    return pl.DataFrame(rows, schema={"target_id": pl.Int32, "t_arrive": pl.Float64, "t_leave": pl.Float64,
                                      "x": pl.Float64, "y": pl.Float64}, orient="row")


def dwell_points(samples: pl.DataFrame, config: VisitConfig) -> pl.DataFrame:
    """Dwells of one flight: horizontal speed below ``v_dwell`` for at least ``t_dwell``, away from take-off."""
    t, x, y, slow = _valid_xy(samples, config.v_dwell, null_is_slow=False)
    schema = {"t_arrive": pl.Float64, "t_leave": pl.Float64, "x": pl.Float64, "y": pl.Float64}
    if t.size == 0:
        return pl.DataFrame(schema=schema)
    # a grid gap (missing samples) splits a dwell: a new segment starts at every sample more than 1.5 typical
    # steps after the previous one, when both are in the same slow run
    st, en = _runs(slow)
    if t.size > 1:
        d = np.diff(t)
        cut = np.flatnonzero(d > 1.5 * np.median(d)) + 1
        del d
        cut = cut[slow[cut] & slow[cut - 1]]
    else:
        cut = np.empty(0, np.int64)
    c0 = np.sort(np.concatenate((st, cut)))   # segment starts (run starts and cuts) ...
    c1 = np.sort(np.concatenate((en, cut)))   # ... and ends, pairwise
    long = np.flatnonzero(t[c1 - 1] - t[c0] >= config.t_dwell)
    add = np.add.reduce   # x[a:b].mean() bit for bit (the same pairwise sum, then / n), without its overhead
    keep = [(float(t[a]), float(t[b - 1]), float(add(x[a:b])) / (b - a), float(add(y[a:b])) / (b - a))
            for a, b in zip(c0[long].tolist(), c1[long].tolist())]
    df = pl.DataFrame(keep, schema=schema, orient="row")
    x0, y0 = x[0], y[0]
    return df.filter(((pl.col("x") - x0) ** 2 + (pl.col("y") - y0) ** 2).sqrt() > config.depot_radius)


def cluster_dwells(points: np.ndarray, config: VisitConfig) -> np.ndarray:
    """Cluster dwell points (n, 2) across an experiment's flights: complete linkage, clusters no wider than
    ``cluster_radius``. Returns labels 0..K-1 numbered by first appearance in ``points``.

    A cluster no wider than r lies inside one connected component of the "closer than r" graph, and complete
    linkage cut at r never merges across components (every cross pair is farther than r), so linkage runs per
    component: the same partition as one global linkage, without its n^2 distance matrix."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = points.shape[0]
    if n <= 1:
        return np.zeros(n, np.int64)
    uniq, inv = np.unique(points, axis=0, return_inverse=True)
    if uniq.shape[0] < n:  # exact repeats are one point to complete linkage (distance 0, diameters unchanged)
        lab = cluster_dwells(uniq, config)[inv.reshape(-1)]
        _, first = np.unique(lab, return_index=True)
        remap = np.empty(lab.max() + 1, np.int64)
        remap[np.unique(lab)[np.argsort(first)]] = np.arange(first.size)
        return remap[lab]
    r = config.cluster_radius
    pairs = cKDTree(points).query_pairs(r, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    lab = np.empty(n, np.int64)
    nxt = 0
    order = np.argsort(comp, kind="stable")
    for idx in np.split(order, np.flatnonzero(np.diff(comp[order])) + 1):
        sub = np.ones(1, np.int64) if idx.size == 1 else \
            fcluster(linkage(points[idx], method="complete"), t=r, criterion="distance")
        lab[idx] = sub + nxt
        nxt += int(sub.max()) + 1
    _, first = np.unique(lab, return_index=True)
    order = np.argsort(first)
    remap = np.empty(lab.max() + 1, np.int64)
    remap[np.unique(lab)[order]] = np.arange(order.size)
    return remap[lab]
