"""Cheapest insertion + 2-opt: the planner a practitioner writes in an afternoon, with no model at all.

For a given swarm size Q: the targets are split by polar angle about the depot into Q sectors of equal
count and each route is seeded with the farthest target of its sector; then, repeatedly, the unrouted
target whose best insertion (any route, any position) increases the expert's objective least is inserted
there (the objective of DESIGN §5.1 in ``paper`` mode: distance, obstacle legs, workload balance — so the
insertion balances the UAVs); finally every route is improved by 2-opt on the obstacle-aware cost matrix.
Numba-compiled; O(N² · Q) per insertion step.
"""
from __future__ import annotations

import time

import numpy as np
from numba import njit

from pipeline.baselines.common import RouteBaseline
from pipeline.control.decision import Decision
from pipeline.expert.config import ExpertConfig
from pipeline.expert.objective import plan_objective
from pipeline.geometry import leg_costs
from pipeline.inference.tours import two_opt
from pipeline.scenarios import MissionInstance

__all__ = ["cheapest_insertion", "InsertionPlanner"]


@njit(cache=True)
def _route_term(L, Lc, n, mu_bal, l_ref, service_m):
    if n == 0:
        return 0.0
    w = L + service_m * n
    return Lc + mu_bal * w * w / l_ref


@njit(cache=True)
def _insert_all(D, C, seeds, Q, mu_bal, l_ref, service_m):
    n_nodes = D.shape[0]
    N = n_nodes - 1
    R = np.zeros((Q, N), np.int64)
    cnt = np.zeros(Q, np.int64)
    L = np.zeros(Q)
    Lc = np.zeros(Q)
    routed = np.zeros(n_nodes, np.bool_)
    routed[0] = True
    for q in range(Q):
        s = seeds[q]
        R[q, 0] = s
        cnt[q] = 1
        L[q] = 2 * D[0, s]
        Lc[q] = 2 * C[0, s]
        routed[s] = True
    left = N - Q
    while left > 0:
        best = np.inf
        bt, bq, bi = -1, -1, -1
        for t in range(1, n_nodes):
            if routed[t]:
                continue
            for q in range(Q):
                base = _route_term(L[q], Lc[q], cnt[q], mu_bal, l_ref, service_m)
                for i in range(cnt[q] + 1):
                    a = 0 if i == 0 else R[q, i - 1]
                    b = 0 if i == cnt[q] else R[q, i]
                    dl = D[a, t] + D[t, b] - D[a, b]
                    dc = C[a, t] + C[t, b] - C[a, b]
                    v = _route_term(L[q] + dl, Lc[q] + dc, cnt[q] + 1, mu_bal, l_ref, service_m) - base
                    if v < best:
                        best, bt, bq, bi = v, t, q, i
        a = 0 if bi == 0 else R[bq, bi - 1]
        b = 0 if bi == cnt[bq] else R[bq, bi]
        L[bq] += D[a, bt] + D[bt, b] - D[a, b]
        Lc[bq] += C[a, bt] + C[bt, b] - C[a, b]
        for k in range(cnt[bq], bi, -1):
            R[bq, k] = R[bq, k - 1]
        R[bq, bi] = bt
        cnt[bq] += 1
        routed[bt] = True
        left -= 1
    return R, cnt


def cheapest_insertion(instance: MissionInstance, n_uavs: int, config: ExpertConfig | None = None,
                       polish: bool = True) -> list[list[int]]:
    """Routes (one per UAV, all ``n_uavs`` used when there are enough targets) by cheapest insertion under
    the expert's ``paper`` objective, then 2-opt per route."""
    cfg = config or ExpertConfig()
    N = instance.n_targets
    if N == 0:
        raise ValueError("mission has no targets: nothing to plan")
    Q = max(1, min(int(n_uavs), N))
    D, C = leg_costs(instance, cfg.mu_obs)
    rel = instance.targets[:, :2] - instance.depot[:2]
    order = np.argsort(np.arctan2(rel[:, 1], rel[:, 0]), kind="stable")
    r = np.hypot(rel[:, 0], rel[:, 1])
    seeds = np.array([int(s[np.argmax(r[s])]) + 1 for s in np.array_split(order, Q)], dtype=np.int64)
    R, cnt = _insert_all(D, C, seeds, Q, cfg.mu_bal, cfg.l_ref, cfg.service_s * instance.cruise_speed)
    routes = []
    for q in range(Q):
        route = R[q, : cnt[q]].copy()
        if polish and len(route) > 3:
            route = two_opt(C, route)
        routes.append([int(t) for t in route])
    return routes


class InsertionPlanner(RouteBaseline):
    """Cheapest insertion + 2-opt behind the planner protocol, with ``q_of(instance)`` UAVs. A new target
    is inserted where it raises the expert's objective least (any UAV, any index after the targets it has
    visited): the practitioner's incremental heuristic, no model."""

    name = "insertion"

    def __init__(self, q_of, config: ExpertConfig | None = None):
        super().__init__(config)
        self.q_of = q_of

    def solve(self, instance: MissionInstance, rng: np.random.Generator) -> list[list[int]]:
        return cheapest_insertion(instance, self.q_of(instance), self.field_config)

    def on_new_target(self, decision: Decision, instance: MissionInstance, target_xyz,
                      visited: list[int] | None = None) -> Decision:
        t0 = time.perf_counter()
        inst2 = instance.add_target(target_xyz)
        new = inst2.n_targets
        routes = [list(r) for r in decision.routes]
        visited = visited or [0] * len(routes)
        best, choice = np.inf, None
        for u, r in enumerate(routes):
            for i in range(min(visited[u], len(r)), len(r) + 1):
                cand = [list(x) for x in routes]
                cand[u] = r[:i] + [new] + r[i:]
                v = plan_objective(inst2, [x for x in cand if x], self.field_config)
                if v < best:
                    best, choice = v, cand
        return Decision(choice, inst2, time.perf_counter() - t0, self.name)
