"""Evaluation metrics of plans and flights (paper *Evaluation Metrics*), pure functions on routes and logs.

- plan: total length, nominal completion time (flight at cruise speed + hover), swarm size;
- similarity to the expert: **division** = adjusted Rand index of the target → UAV labels (invariant to
  relabelling the UAVs); **order** = after matching the UAVs of the two plans by the Hungarian method on
  shared targets, Kendall τ of the common targets' visiting positions and the normalised edit distance of
  the two sequences, averaged over matched pairs weighted by the shared targets; ``directed=False`` takes
  each route in the better of its two directions (a closed tour from the depot flown backwards is the same
  path, and the world model's route words make cw and ccw equally valid);
- flight: RMSE of estimates or measurements, smoothness = mean |heading change| rate and RMS jerk;
- aggregation: mean and 95 % interval (Student t) of a sample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from pipeline.geometry import path_length

__all__ = [
    "route_lengths",
    "total_distance",
    "nominal_completion_time",
    "division_similarity",
    "match_uavs",
    "order_similarity",
    "edit_distance",
    "rmse",
    "smoothness",
    "mean_ci",
]


def _used(routes) -> list[list[int]]:
    return [list(map(int, r)) for r in routes if len(r)]


def route_lengths(instance, routes) -> np.ndarray:
    """Horizontal length of each non-empty route, depot → targets → depot [m]."""
    nodes = instance.nodes[:, :2]
    return np.asarray([path_length(nodes[[0, *r, 0]]) for r in _used(routes)])


def total_distance(instance, routes) -> float:
    return float(route_lengths(instance, routes).sum())


def nominal_completion_time(instance, routes, service_s: float, stagger: bool = True) -> float:
    """Time the last UAV is back when every UAV flies its route at cruise speed and hovers ``service_s`` at
    each target, launches staggered by 2 d_min / v (as the simulators do)."""
    L = route_lengths(instance, routes)
    n = np.array([len(r) for r in _used(routes)])
    if not len(L):
        return 0.0
    t = L / instance.cruise_speed + service_s * n
    if stagger:
        t = t + np.arange(len(L)) * 2.0 * instance.d_min / instance.cruise_speed
    return float(t.max())


def _labels(routes, n_targets: int) -> np.ndarray:
    lab = np.full(n_targets, -1, dtype=np.int64)
    for q, r in enumerate(_used(routes)):
        lab[np.asarray(r) - 1] = q
    if (lab < 0).any():
        raise ValueError(f"plan leaves target {int(np.flatnonzero(lab < 0)[0]) + 1} unvisited")
    return lab


def division_similarity(routes_a, routes_b, n_targets: int) -> float:
    """Adjusted Rand index between the two plans' target → UAV assignments (1 = the same division)."""
    from sklearn.metrics import adjusted_rand_score  # here: sklearn and scipy.stats cost ~1 s a process

    return float(adjusted_rand_score(_labels(routes_a, n_targets), _labels(routes_b, n_targets)))


def match_uavs(routes_a, routes_b) -> list[tuple[int, int, int]]:
    """Hungarian matching of the non-empty routes of a and b maximising shared targets:
    (index in a, index in b, shared targets) for every matched pair."""
    a, b = _used(routes_a), _used(routes_b)
    if not a or not b:
        return []
    shared = np.array([[len(set(x) & set(y)) for y in b] for x in a])
    from scipy.optimize import linear_sum_assignment

    ri, ci = linear_sum_assignment(-shared)
    return [(int(i), int(j), int(shared[i, j])) for i, j in zip(ri, ci)]


def edit_distance(a: Sequence, b: Sequence) -> int:
    d = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        prev, d[0] = d[0], i
        for j, y in enumerate(b, 1):
            prev, d[j] = d[j], min(d[j] + 1, d[j - 1] + 1, prev + (x != y))
    return d[-1]


def order_similarity(routes_a, routes_b, directed: bool = True) -> tuple[float, float]:
    """(Kendall τ, normalised edit distance) of the visiting orders after matching the UAVs; τ over the
    targets a matched pair shares (pairs sharing < 2 targets count as τ = 0), the edit distance of the full
    sequences divided by the longer one; both weighted by the shared targets. NaN if nothing matches."""
    from scipy import stats

    a, b = _used(routes_a), _used(routes_b)
    pairs = match_uavs(a, b)
    w = np.array([s for _, _, s in pairs], dtype=float)
    if not pairs or w.sum() == 0:
        return float("nan"), float("nan")
    taus, eds = [], []
    for i, j, _s in pairs:
        best_tau, best_ed = -np.inf, np.inf
        for bj in (b[j],) if directed else (b[j], b[j][::-1]):  # undirected: a tour flown backwards is the same path
            common = [t for t in a[i] if t in set(bj)]
            if len(common) >= 2:
                pos_b = {t: k for k, t in enumerate(bj)}
                tau = stats.kendalltau(np.arange(len(common)), [pos_b[t] for t in common]).statistic
                tau = 0.0 if np.isnan(tau) else float(tau)
            else:
                tau = 0.0
            best_tau = max(best_tau, tau)
            best_ed = min(best_ed, edit_distance(a[i], bj) / max(len(a[i]), len(bj)))
        taus.append(best_tau)
        eds.append(best_ed)
    return float(np.average(taus, weights=w)), float(np.average(eds, weights=w))


def rmse(estimate: np.ndarray, truth: np.ndarray) -> float:
    """Root mean square of the Euclidean error between rows of ``estimate`` and ``truth``."""
    e = np.asarray(estimate, dtype=float) - np.asarray(truth, dtype=float)
    e = e.reshape(len(e), -1)
    return float(math.sqrt(np.mean((e * e).sum(axis=1)))) if len(e) else float("nan")


def smoothness(t: np.ndarray, vx: np.ndarray, vy: np.ndarray, v_eps: float = 0.5) -> tuple[float, float]:
    """(mean |heading change| rate [rad/s] over samples faster than ``v_eps``, RMS jerk [m/s³]) of one
    UAV's sampled velocity — the paper's "oscillatory" as two numbers."""
    t, vx, vy = (np.asarray(x, dtype=float) for x in (t, vx, vy))
    if len(t) < 4:
        return float("nan"), float("nan")
    dt = np.diff(t)
    psi = np.arctan2(vy, vx)
    dpsi = np.abs(np.arctan2(np.sin(np.diff(psi)), np.cos(np.diff(psi))))
    fast = (np.hypot(vx, vy)[1:] > v_eps) & (np.hypot(vx, vy)[:-1] > v_eps) & (dt > 0)
    rate = float((dpsi[fast] / dt[fast]).mean()) if fast.any() else 0.0
    ax, ay = np.diff(vx) / dt, np.diff(vy) / dt
    tm = 0.5 * (t[1:] + t[:-1])
    jx, jy = np.diff(ax) / np.diff(tm), np.diff(ay) / np.diff(tm)
    return rate, float(math.sqrt(np.mean(jx * jx + jy * jy)))


def mean_ci(values) -> tuple[float, float, float, int]:
    """(mean, lower, upper, n) of the finite values: 95 % Student-t interval of the mean (NaN if n < 1;
    the interval collapses to the mean for n = 1)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    n = len(v)
    if n == 0:
        return float("nan"), float("nan"), float("nan"), 0
    m = float(v.mean())
    if n == 1:
        return m, m, m, 1
    from scipy import stats

    h = float(stats.t.ppf(0.975, n - 1) * v.std(ddof=1) / math.sqrt(n))
    return m, m - h, m + h, n
