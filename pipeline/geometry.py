"""Geometry of a mission, defined once: the length of legs inside inflated obstacles, the obstacle-aware leg cost
``C = D + w · O`` every planner orders targets by, tour lengths (depot 0 at both ends), and the clearance of points
to obstacle boundaries."""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["segment_inside_length", "obstacle_matrix", "inflated", "leg_costs", "tour_lengths", "path_length",
           "clearance", "swept_distance", "swept_clearance", "swept_separation"]


def clearance(x, y, cx, cy, r) -> np.ndarray:
    """Distance of points (x, y) to the boundaries of circles centred (cx, cy) with radius r [m], negative inside;
    numpy broadcasting decides the shape (points along one axis, obstacles along another)."""
    return np.hypot(x - cx, y - cy) - r


def swept_distance(r0: np.ndarray, r1: np.ndarray) -> np.ndarray:
    """min over s in [0, 1] of |r0 + s (r1 - r0)| along the last axis: the closest approach, over one step, of two
    points that move linearly between the step's ends (r0, r1: their relative position at the start and the end)."""
    d = r1 - r0
    dd = (d * d).sum(axis=-1)
    moving = dd > 0.0
    s = np.where(moving, np.clip(-(r0 * d).sum(axis=-1) / np.where(moving, dd, 1.0), 0.0, 1.0), 0.0)
    p = r0 + s[..., None] * d
    return np.sqrt((p * p).sum(axis=-1))


def swept_clearance(p0: np.ndarray, p1: np.ndarray, t0, t1, static: np.ndarray, dynamic: np.ndarray) -> np.ndarray:
    """Minimum clearance to any obstacle boundary of UAVs moving linearly from p0 at time t0 to p1 at t1 (arrays
    ``(..., >= 2)``; t0, t1 broadcast against ``p0[..., 0]``), static circles (cx, cy, r) fixed and dynamic ones
    (cx, cy, r, vx, vy) moving at constant velocity from their position at t = 0: the exact minimum over each
    step, not only at its ends (``inf`` without obstacles; negative: inside)."""
    out = np.full(p0.shape[:-1], np.inf)
    static = np.asarray(static, dtype=np.float64).reshape(-1, 3)
    dynamic = np.asarray(dynamic, dtype=np.float64).reshape(-1, 5)
    xy0, xy1 = p0[..., None, :2], p1[..., None, :2]          # every obstacle at once along a new axis (the same
    if len(static):                                          # element-wise arithmetic as one obstacle at a time)
        c = static[:, :2]
        out = np.minimum(out, (swept_distance(xy0 - c, xy1 - c) - static[:, 2]).min(axis=-1))
    if len(dynamic):
        t0, t1 = np.broadcast_to(t0, out.shape)[..., None, None], np.broadcast_to(t1, out.shape)[..., None, None]
        c0 = dynamic[:, :2] + dynamic[:, 3:5] * t0
        c1 = dynamic[:, :2] + dynamic[:, 3:5] * t1
        out = np.minimum(out, (swept_distance(xy0 - c0, xy1 - c1) - dynamic[:, 2]).min(axis=-1))
    return out


def swept_separation(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Closest approach of every pair of UAVs over one step (p0, p1: ``(..., Q, 3)`` positions at the step's ends,
    linear in between): ``(..., Q, Q)``, symmetric, ``inf`` on the diagonal."""
    r0 = p0[..., :, None, :] - p0[..., None, :, :]
    r1 = p1[..., :, None, :] - p1[..., None, :, :]
    d = swept_distance(r0, r1)
    Q = p0.shape[-2]
    d[..., np.arange(Q), np.arange(Q)] = np.inf
    return d


def path_length(points: np.ndarray) -> float:
    """Horizontal length of the polyline through ``points`` (n, >= 2) [m] (0 for fewer than two points): a route
    measured through its nodes, or a flown trajectory."""
    if len(points) < 2:
        return 0.0
    return float(np.hypot(*np.diff(points[:, :2], axis=0).T).sum())


def tour_lengths(M: np.ndarray, routes: list[list[int]]) -> np.ndarray:
    """Length under matrix M of every route (a list of target ids, depot 0 implicit at both ends): the planners'
    cost (M = D or C); the evaluation measures a route through its nodes (:func:`path_length`)."""
    out = np.zeros(len(routes))
    for q, r in enumerate(routes):
        if r:
            path = [0] + list(r) + [0]
            out[q] = float(M[path[:-1], path[1:]].sum())
    return out


@njit(cache=True)
def _inside_lengths(p, q, circles):
    out = np.zeros(p.shape[0])
    for i in range(p.shape[0]):
        dx, dy = q[i, 0] - p[i, 0], q[i, 1] - p[i, 1]
        L = np.hypot(dx, dy)
        a = dx * dx + dy * dy
        for c in range(circles.shape[0]):
            fx, fy = p[i, 0] - circles[c, 0], p[i, 1] - circles[c, 1]
            r = circles[c, 2]
            b = 2 * (fx * dx + fy * dy)
            cc = (fx * fx + fy * fy) - r * r
            disc = b * b - 4 * a * cc
            if disc > 0 and a > 0:
                sq = np.sqrt(disc)
                t1 = (-b - sq) / (2 * a)
                t2 = (-b + sq) / (2 * a)
                t1 = t1 if t1 > 0.0 else 0.0
                t1 = t1 if t1 < 1.0 else 1.0
                t2 = t2 if t2 > 0.0 else 0.0
                t2 = t2 if t2 < 1.0 else 1.0
                out[i] += (t2 - t1) * L
    return out


def segment_inside_length(p: np.ndarray, q: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """Length of segments p[i] -> q[i] (k, 2) lying inside each circle (cx, cy, r), summed over circles: the chord
    between the roots t1 <= t2 of |p + t (q − p) − c|² = r², both clipped to [0, 1]."""
    p = np.ascontiguousarray(p, dtype=np.float64)
    q = np.ascontiguousarray(q, dtype=np.float64)
    circles = np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
    return _inside_lengths(p[:, :2], q[:, :2], circles)


def inflated(static: np.ndarray, margin: float) -> np.ndarray:
    """Static obstacles (S, 3: cx, cy, r) with their radii grown by ``margin`` (a new float64 array)."""
    circles = np.array(static, dtype=np.float64).reshape(-1, 3)
    circles[:, 2] = circles[:, 2] + margin
    return circles


def obstacle_matrix(nodes_xy: np.ndarray, static: np.ndarray, margin: float) -> np.ndarray:
    """O[i, j]: length of leg i -> j inside the static obstacles inflated by ``margin`` (symmetric)."""
    n = len(nodes_xy)
    if len(static) == 0:
        return np.zeros((n, n))
    circles = inflated(static, margin)
    ii, jj = np.triu_indices(n, 1)
    vals = segment_inside_length(nodes_xy[ii], nodes_xy[jj], circles)
    O = np.zeros((n, n))
    O[ii, jj] = vals
    O[jj, ii] = vals
    return O


def leg_costs(instance, w_obs: float) -> tuple[np.ndarray, np.ndarray]:
    """(D, C) of ``instance``: horizontal leg lengths and the obstacle-aware leg cost ``C = D + w_obs · O``, O the
    length of each leg inside the static obstacles inflated by the instance's ``d_min_obs``
    (:func:`obstacle_matrix`). The expert's objective, the baselines and the planner's scene use it."""
    D = instance.distance_matrix()
    return D, D + w_obs * obstacle_matrix(instance.nodes[:, :2], instance.static_obstacles, instance.d_min_obs)
