"""Reference solvers re-solved from scratch with a stated budget: PyVRP (HGS/ILS) and OR-Tools routing
with guided local search, and the GA–RF expert re-run, each also behind the planner protocol. Distances
are scaled to integers (``scale`` units per metre) because both solvers work on integer arc costs;
reported lengths are recomputed in floating point."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pipeline.baselines.common import RouteBaseline, pad_fleet
from pipeline.control.decision import Decision
from pipeline.expert.config import ExpertConfig
from pipeline.geometry import leg_costs
from pipeline.scenarios import MissionInstance


class KnownPlan(NamedTuple):
    """The expert stage's plan of one mission: what :class:`ExpertReplanner` replays instead of re-solving."""

    routes: list[list[int]]
    n_targets: int
    solve_s: float     # its solve time as the expert stage measured it (NaN: not measured here)


def solve_pyvrp(instance: MissionInstance, n_uavs: int, capacity: int | None, time_s: float | None = None,
                seed: int = 0, scale: float = 1000.0, iterations: int | None = None,
                matrix: np.ndarray | None = None) -> list[list[int]]:
    """Min-sum routes with PyVRP (a CVRP with unit demands when ``capacity`` is set). Stops after ``time_s``
    seconds or, deterministically, after ``iterations``; arc costs from ``matrix`` (default: distances)."""
    from pyvrp import Model
    from pyvrp.stop import MaxIterations, MaxRuntime

    N = instance.n_targets
    cap = capacity if capacity is not None else N
    m = Model()
    nodes = instance.nodes
    locs = [m.add_location(x=float(nodes[i, 0]), y=float(nodes[i, 1])) for i in range(N + 1)]
    m.add_depot(locs[0])
    m.add_vehicle_type(num_available=n_uavs, capacity=[cap])
    for i in range(1, N + 1):
        m.add_client(locs[i], delivery=[1])
    D = np.rint((instance.distance_matrix() if matrix is None else matrix) * scale).astype(np.int64)
    for i in range(N + 1):
        for j in range(N + 1):
            if i != j:
                m.add_edge(locs[i], locs[j], distance=int(D[i, j]))
    if (time_s is None) == (iterations is None):
        raise ValueError("solve_pyvrp: give exactly one of time_s and iterations")
    stop = MaxRuntime(time_s) if time_s is not None else MaxIterations(int(iterations))
    res = m.solve(stop=stop, seed=seed, display=False)
    # a client activity's idx is the client's 0-based index in the order added -> target id idx + 1
    routes = [[int(a.idx) + 1 for a in r.schedule() if a.is_client()] for r in res.best.routes()]
    return routes + [[] for _ in range(n_uavs - len(routes))]


def solve_ortools(instance: MissionInstance, n_uavs: int, time_s: float | None = None, objective: str = "minmax",
                  scale: float = 1000.0, solutions: int | None = None,
                  matrix: np.ndarray | None = None) -> list[list[int]]:
    """OR-Tools routing + guided local search. ``minmax``: a global span cost on the distance dimension
    (the usual way to minimise the longest tour with OR-Tools); ``minsum``: arc costs only. Stops after
    ``time_s`` seconds or, deterministically, after ``solutions`` improving solutions; arc costs from
    ``matrix`` (default: distances)."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    N = instance.n_targets
    D = np.rint((instance.distance_matrix() if matrix is None else matrix) * scale).astype(np.int64)
    manager = pywrapcp.RoutingIndexManager(N + 1, n_uavs, 0)
    routing = pywrapcp.RoutingModel(manager)

    def dist(i, j):
        return int(D[manager.IndexToNode(i), manager.IndexToNode(j)])

    cb = routing.RegisterTransitCallback(dist)
    routing.SetArcCostEvaluatorOfAllVehicles(cb)
    if objective == "minmax":
        routing.AddDimension(cb, 0, int(D.sum()) + 1, True, "dist")
        routing.GetDimensionOrDie("dist").SetGlobalSpanCostCoefficient(100)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    if (time_s is None) == (solutions is None):
        raise ValueError("solve_ortools: give exactly one of time_s and solutions")
    if time_s is not None:
        params.time_limit.FromMilliseconds(int(time_s * 1000))
    else:
        params.solution_limit = int(solutions)
    sol = routing.SolveWithParameters(params)
    if sol is None:
        raise RuntimeError("OR-Tools found no solution")
    routes = []
    for v in range(n_uavs):
        idx = routing.Start(v)
        r = []
        while not routing.IsEnd(idx):
            node = manager.IndexToNode(idx)
            if node != 0:
                r.append(int(node))
            idx = sol.Value(routing.NextVar(idx))
        routes.append(r)
    return routes


# --------------------------------------------------------------------------------------------- protocol
class SolverPlanner(RouteBaseline):
    """PyVRP or OR-Tools behind the planner protocol: re-solved from scratch on every decision, on the
    expert's obstacle-aware leg costs D + mu_obs·O, with ``q_of(instance)`` UAVs and a deterministic stop
    (PyVRP ``iterations``, OR-Tools ``solutions``: the stated budget, and byte-identical re-runs)."""

    def __init__(self, solver: str, q_of, budget: int, field_config: ExpertConfig | None = None,
                 balance: float = 1.25):
        super().__init__(field_config)
        if solver not in ("pyvrp", "ortools"):
            raise ValueError(f"solver {solver!r}: expected 'pyvrp' or 'ortools'")
        self.name, self.solver, self.q_of, self.budget, self.balance = solver, solver, q_of, int(budget), balance

    def _matrix(self, instance: MissionInstance) -> np.ndarray:
        return leg_costs(instance, self.field_config.mu_obs)[1]

    def solve(self, instance: MissionInstance, rng: np.random.Generator) -> list[list[int]]:
        q = max(1, min(int(self.q_of(instance)), instance.n_targets, instance.n_uavs))
        M = self._matrix(instance)
        if self.solver == "pyvrp":
            cap = int(np.ceil(self.balance * instance.n_targets / q))   # unit demands: a balance constraint
            return solve_pyvrp(instance, q, cap, iterations=self.budget, seed=int(rng.integers(0, 2**31 - 1)),
                               matrix=M)
        return solve_ortools(instance, q, solutions=self.budget, objective="minmax", matrix=M)


class ExpertReplanner(RouteBaseline):
    """The GA–RF expert re-run on the full instance (plus the new target when one appears). ``known``:
    plans already solved by the expert stage (mission id -> routes), used for the first decision."""

    name = "ga_rf"

    def __init__(self, config: ExpertConfig | None = None, seed_of=None, known: dict[int, KnownPlan] | None = None):
        super().__init__(config)
        from pipeline.expert.planner import ExpertPlanner

        self.expert = ExpertPlanner(self.field_config)
        self.seed_of = seed_of
        self.known = known or {}

    def _rng(self, instance, rng):
        if rng is not None:
            return rng
        seed = self.seed_of(instance) if self.seed_of else int(instance.mission_id)
        return np.random.default_rng(seed)

    def plan(self, instance: MissionInstance, rng: np.random.Generator | None = None) -> Decision:
        hit = self.known.get(instance.mission_id)
        if hit is not None and instance.n_targets == hit.n_targets:
            routes, solve_s = hit.routes, hit.solve_s
            return Decision(pad_fleet(routes, instance.n_uavs), instance, solve_s, self.name)
        return super().plan(instance, rng)

    def solve(self, instance: MissionInstance, rng: np.random.Generator) -> list[list[int]]:
        return self.expert.solve(instance, rng).routes
