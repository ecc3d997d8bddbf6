"""Objective of the GA–RF expert on the route level (numba kernels).

A plan is ``Q`` routes over target nodes 1..N with the depot (node 0) implicit at both ends. Each route
has a distance ``Ld`` (metres, matrix ``D``), a cost ``Lc`` (matrix ``C = D + mu_obs * O`` where ``O`` is
the length of each leg inside the obstacles inflated by ``d_min_obs``) and a count ``n`` of targets.

Objective modes (``par[P_MODE]``):
- 0 ``paper``  : sum over used routes of Lc + mu_bal * W^2 / l_ref + mu_launch, with the workload
                 W = Ld + service_m * n (flight plus hover time at the targets, in metres of flight)
- 1 ``minsum`` : sum of Lc
- 2 ``minmax`` : max of Lc + eps * sum of Lc   (longest tour, ties by total)
and, in every mode, a capacity penalty BIG * sum(max(0, n - cap)) when ``cap > 0``.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from pipeline.geometry import leg_costs, tour_lengths

MODES = {"paper": 0, "minsum": 1, "minmax": 2}
# layout of the parameter vector passed to the kernels
P_MODE, P_MU_BAL, P_L_REF, P_MU_LAUNCH, P_CAP, P_EPS, P_SERVICE = range(7)
BIG = 1e9


def objective_params(objective: str, mu_bal: float, l_ref: float, mu_launch: float, capacity: int | None,
                     eps: float = 1e-6, service_m: float = 0.0) -> np.ndarray:
    """Kernel parameter vector. ``service_m``: hover time per target expressed in metres of flight
    (cruise speed x service time); it enters the workload W = L + service_m * n of the balance term."""
    par = np.zeros(7)
    par[P_MODE] = MODES[objective]
    par[P_MU_BAL] = mu_bal
    par[P_L_REF] = l_ref
    par[P_MU_LAUNCH] = mu_launch
    par[P_CAP] = 0 if capacity is None else capacity
    par[P_EPS] = eps
    par[P_SERVICE] = service_m
    return par


@njit(cache=True)
def route_term(Ld, Lc, n, par):
    """Separable part of the objective for one route (modes paper/minsum) plus capacity penalty."""
    mode = int(par[P_MODE])
    v = 0.0
    cap = par[P_CAP]
    if cap > 0 and n > cap:
        v += BIG * (n - cap)
    if n == 0:
        return v
    if mode == 0:
        w = Ld + par[P_SERVICE] * n
        v += Lc + par[P_MU_BAL] * w * w / par[P_L_REF] + par[P_MU_LAUNCH]
    else:
        v += Lc
    return v


@njit(cache=True)
def total(Ld, Lc, cnt, par):
    """Objective of a whole plan from its per-route arrays."""
    mode = int(par[P_MODE])
    Q = Ld.shape[0]
    if mode == 2:
        mx = 0.0
        s = 0.0
        pen = 0.0
        cap = par[P_CAP]
        for q in range(Q):
            if Lc[q] > mx:
                mx = Lc[q]
            s += Lc[q]
            if cap > 0 and cnt[q] > cap:
                pen += BIG * (cnt[q] - cap)
        return mx + par[P_EPS] * s + pen
    v = 0.0
    for q in range(Q):
        v += route_term(Ld[q], Lc[q], cnt[q], par)
    return v


@njit(cache=True)
def delta(Ld, Lc, cnt, par, cur, a, ad, ac, an, b, bd, bc, bn):
    """Change of the objective (current value ``cur``) if route ``a`` (and ``b``; -1 = none) took the
    given distance/cost/count. O(1) for separable modes, O(Q) for minmax."""
    mode = int(par[P_MODE])
    if mode != 2:
        d = route_term(ad, ac, an, par) - route_term(Ld[a], Lc[a], cnt[a], par)
        if b >= 0:
            d += route_term(bd, bc, bn, par) - route_term(Ld[b], Lc[b], cnt[b], par)
        return d
    Q = Ld.shape[0]
    mx = 0.0
    s = 0.0
    pen = 0.0
    cap = par[P_CAP]
    for q in range(Q):
        if q == a:
            lc, n = ac, an
        elif q == b:
            lc, n = bc, bn
        else:
            lc, n = Lc[q], cnt[q]
        if lc > mx:
            mx = lc
        s += lc
        if cap > 0 and n > cap:
            pen += BIG * (n - cap)
    return mx + par[P_EPS] * s + pen - cur


@njit(cache=True)
def encoded_route_lengths(R, cnt, M):
    """Length of every route under matrix M (depot 0 at both ends)."""
    Q = R.shape[0]
    out = np.zeros(Q)
    for q in range(Q):
        prev = 0
        s = 0.0
        for i in range(cnt[q]):
            node = R[q, i]
            s += M[prev, node]
            prev = node
        s += M[prev, 0]
        out[q] = s
    return out


def plan_objective(instance, routes: list[list[int]], config) -> float:
    """The expert's GA objective (``cfg.objective`` mode, DESIGN §5.1) of ``routes`` on ``instance`` —
    the yardstick every planner's plan is costed with (``cfg``: an :class:`ExpertConfig`)."""
    D, C = leg_costs(instance, config.mu_obs)
    par = objective_params(config.objective, config.mu_bal, config.l_ref, config.mu_launch, config.capacity,
                           service_m=config.service_s * instance.cruise_speed)
    Ld, Lc = tour_lengths(D, routes), tour_lengths(C, routes)
    cnt = np.array([len(r) for r in routes], dtype=np.int64)
    return float(total(Ld, Lc, cnt, par))
