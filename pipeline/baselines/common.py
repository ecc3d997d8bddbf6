"""The planner protocol for route baselines (:class:`pipeline.control.simulator.OnlinePlanner`).

A baseline is a route planner ``solve(instance, rng) -> routes``; :class:`RouteBaseline` turns it into the
protocol the simulator and the evaluation use: ``plan`` (timed), ``on_new_target`` (by default re-solve
the instance plus the new target from scratch — the simulator keeps what each UAV has already visited),
``motion_step`` (None: the simulator flies the expert's field, ``simulation.fallback``) and
``field_params`` (the expert's RF gains).
"""

from __future__ import annotations

import time

import numpy as np

from pipeline.control.decision import Decision
from pipeline.control.field import field_params
from pipeline.expert.config import ExpertConfig
from pipeline.scenarios import MissionInstance

__all__ = ["RouteBaseline", "pad_fleet", "dispatch", "swarm_size_mode"]


def dispatch(instance: MissionInstance, old_routes, visited: list[int], new_routes) -> list[list[int]]:
    """Assign re-solved routes to UAVs (Hungarian method): UAV q, last seen at its last visited target (or
    the depot), takes the route whose first target not yet visited by anyone is nearest."""
    from scipy.optimize import linear_sum_assignment

    done = {t for r, k in zip(old_routes, visited) for t in r[:k]}
    nodes = instance.nodes[:, :2]
    pos = [nodes[r[k - 1]] if k > 0 else nodes[0] for r, k in zip(old_routes, visited)]
    rest = [[t for t in r if t not in done] for r in new_routes]
    cost = np.zeros((len(old_routes), len(new_routes)))
    for q, p in enumerate(pos):
        for j, r in enumerate(rest):
            cost[q, j] = float(np.hypot(*(nodes[r[0]] - p))) if r else 0.0
    qi, ri = linear_sum_assignment(cost)
    out = [[] for _ in old_routes]
    for q, j in zip(qi, ri):
        out[q] = list(new_routes[j])
    return out


def pad_fleet(routes, n_uavs: int) -> list[list[int]]:
    """Non-empty routes first (their order kept), padded with empty ones to the fleet size."""
    used = [list(map(int, r)) for r in routes if len(r)]
    if len(used) > n_uavs:
        raise ValueError(f"plan flies {len(used)} UAVs, the fleet has {n_uavs}")
    return used + [[] for _ in range(n_uavs - len(used))]


class RouteBaseline:
    """Adapter from ``solve`` to the planner protocol; subclasses set ``name`` and implement ``solve``."""

    name = "baseline"
    motion = None   # no motion level: the simulator flies its fallback control (the expert's field)

    def __init__(self, field_config: ExpertConfig | None = None):
        self.field_config = field_config or ExpertConfig()

    def solve(self, instance: MissionInstance, rng: np.random.Generator) -> list[list[int]]:  # pragma: no cover
        raise NotImplementedError

    def _rng(self, instance: MissionInstance, rng: np.random.Generator | None) -> np.random.Generator:
        return rng if rng is not None else np.random.default_rng(int(instance.mission_id))

    def plan(self, instance: MissionInstance, rng: np.random.Generator | None = None) -> Decision:
        t0 = time.perf_counter()
        routes = pad_fleet(self.solve(instance, self._rng(instance, rng)), instance.n_uavs)
        return Decision(routes, instance, time.perf_counter() - t0, self.name)

    def on_new_target(
        self, decision: Decision, instance: MissionInstance, target_xyz, visited: list[int] | None = None
    ) -> Decision:
        """Re-solve the instance plus the new target (id N+1) from scratch, then dispatch the new routes to
        the UAVs (:func:`dispatch`): a UAV keeps what it has visited, the simulator drops visited targets."""
        t0 = time.perf_counter()
        inst2 = instance.add_target(target_xyz)
        routes = pad_fleet(self.solve(inst2, self._rng(inst2, None)), inst2.n_uavs)
        routes = dispatch(inst2, decision.routes, visited or [0] * len(decision.routes), routes)
        return Decision(routes, inst2, time.perf_counter() - t0, self.name)

    def motion_step(self, ctx):
        return None

    def field_params(self, instance: MissionInstance) -> np.ndarray:
        return field_params(instance, self.field_config)


def swarm_size_mode(wm) -> dict[int, int]:
    """N bucket -> the swarm size the demonstrations use most for that mission size (argmax of
    P(Q_used | N bucket)): the swarm size given to the baselines that need one."""
    words = wm.dictionary("q_used")["word"].to_list()
    out = {}
    for nb in (10, 20, 30, 40, 50):
        p = wm.p_ref("q_used", parent=f"N{nb}")
        order = [int(i) for i in np.argsort(-p, kind="stable") if i != 0]
        out[nb] = int(words[order[0]]) if order else max(1, nb // 10)
    return out
