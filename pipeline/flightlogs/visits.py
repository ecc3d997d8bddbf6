"""Target visits: arrival within a radius of known targets, or dwell detection + clustering across flights."""
from __future__ import annotations

import numpy as np
import polars as pl
import pyarrow as pa

from pipeline.flightlogs.config import VisitConfig

__all__ = ["radius_visits", "dwell_points", "cluster_dwells", "cluster_means", "VisitInput", "VISIT_COLUMNS"]

VISIT_COLUMNS = ("flight_id", "experiment_id", "uav_id", "target_id", "t_arrive", "t_leave", "x", "y")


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


def _np(col: pa.ChunkedArray, null) -> np.ndarray:
    """A column as numpy, nulls as ``null`` (NaN for floats: what polars' ``to_numpy`` gives)."""
    return (col.fill_null(null) if col.null_count else col).to_numpy()


class VisitInput:
    """What visits and dwells read of one flight: t, x, y of its valid samples and whether each is slow
    (horizontal speed below ``v_dwell``), once with a null velocity counting as slow (``radius_visits``) and once
    as fast (``dwell_points``). Filled a block at a time (``add``; ``clear`` starts again), so a flight read
    block by block never needs its samples frame: 26 bytes a valid sample (a 10 M-sample flight: ~265 MB),
    assembled into contiguous arrays one block at a time (``arrays``)."""

    COLUMNS = ("t", "x", "y", "vx", "vy", "valid")   # the samples columns ``add`` reads

    def __init__(self, v_dwell: float):
        self.v_dwell = float(v_dwell)
        self._parts: list[tuple[np.ndarray, ...]] = []
        self._arrays = None

    @classmethod
    def of(cls, samples: pl.DataFrame, v_dwell: float) -> VisitInput:
        vi = cls(v_dwell)
        for s0 in range(0, samples.height, _SLICE):   # a slice at a time: no copy of the five columns read
            vi.add(samples.slice(s0, _SLICE))
        return vi

    def add(self, block: pl.DataFrame | pa.Table) -> None:
        tab = block.to_arrow() if isinstance(block, pl.DataFrame) else block
        valid = _np(tab.column("valid"), False)

        def col(name, fill=np.nan):
            return _np(tab.column(name), fill)[valid]

        vx_inf, vy_inf, vx_0, vy_0 = col("vx", np.inf), col("vy", np.inf), col("vx", 0.0), col("vy", 0.0)
        self._parts.append((col("t"), col("x"), col("y"), np.hypot(vx_inf, vy_inf) < self.v_dwell,
                            np.hypot(vx_0, vy_0) < self.v_dwell))
        self._arrays = None

    def clear(self) -> None:
        self._parts.clear()
        self._arrays = None

    def arrays(self) -> tuple[np.ndarray, ...]:
        """(t, x, y, slow, slow_if_null) as contiguous arrays (built once; the parts are released as copied)."""
        if self._arrays is None:
            n = sum(len(p[0]) for p in self._parts)
            out = (np.empty(n), np.empty(n), np.empty(n), np.empty(n, bool), np.empty(n, bool))
            k = 0
            self._parts.reverse()
            while self._parts:
                part = self._parts.pop()
                for o, a in zip(out, part):
                    o[k:k + len(a)] = a
                k += len(part[0])
            self._parts = [out]
            self._arrays = out
        return self._arrays


def _visit_input(samples: pl.DataFrame | VisitInput, v_dwell: float) -> tuple[np.ndarray, ...]:
    if isinstance(samples, VisitInput):
        if samples.v_dwell != float(v_dwell):
            raise ValueError(f"VisitInput built for v_dwell={samples.v_dwell}, used with {v_dwell}")
        return samples.arrays()
    return VisitInput.of(samples, v_dwell).arrays()


def radius_visits(samples: pl.DataFrame | VisitInput, targets: np.ndarray, target_ids: np.ndarray, config: VisitConfig,
                  min_stay_s: float = 0.0) -> pl.DataFrame:
    """Visits of one flight to known targets: stays within ``visit_radius`` (horizontal) with at least
    ``min_stay_s`` of speed below ``v_dwell``; stays separated by less than ``t_dwell`` (an overshoot and
    return) are one visit. Columns: target_id, t_arrive, t_leave, x, y."""
    t, x, y, _, slow = _visit_input(samples, config.v_dwell)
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


def dwell_points(samples: pl.DataFrame | VisitInput, config: VisitConfig) -> pl.DataFrame:
    """Dwells of one flight: horizontal speed below ``v_dwell`` for at least ``t_dwell``, away from take-off."""
    t, x, y, slow, _ = _visit_input(samples, config.v_dwell)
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
    from scipy.cluster.hierarchy import fcluster, linkage  # here: scipy.cluster costs ~0.5 s a process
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


def cluster_means(points: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sorted labels, mean point of each): each mean is numpy's pairwise sum over the cluster's points in their
    order, divided by the count -- the same bytes on every run (polars' parallel group-by mean is not: on 37,885
    dwells it gave 19 different last bits in 20 runs)."""
    order = np.argsort(labels, kind="stable")
    ids, start = np.unique(labels[order], return_index=True)
    stop = np.append(start[1:], len(order))
    x, y = points[order, 0], points[order, 1]   # contiguous columns: np.add.reduce sums pairwise
    return ids, np.array([(np.add.reduce(x[a:b]) / (b - a), np.add.reduce(y[a:b]) / (b - a))
                          for a, b in zip(start, stop)]).reshape(-1, 2)
