"""The GA–RF expert: memetic GA on the route level, then joint selection with the RF simulator."""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from pipeline.expert.config import ExpertConfig
from pipeline.expert.ga import run_ga
from pipeline.expert.objective import objective_params
from pipeline.expert.rf import RFResult, simulate_rf
from pipeline.geometry import leg_costs, tour_lengths
from pipeline.scenarios import MissionInstance

FLAG_PENALTY = 1e7  # added to J_GA–RF per UAV that did not complete its route in simulation

# The repair ladder (docs/design.md, "Separation is a guarantee"): when the chosen flight keeps a pair closer than
# d_min, enters an obstacle inflated by d_min_obs or leaves a UAV unfinished, every elite plan is flown again under
# each variant (name, field gains multiplied, launch spacing in d_min / v) and the lowest-J safe flight wins; with
# no safe flight the plan is rejected (no demonstration). Ordered from the mildest change to the strongest.
REPAIR_LADDER: tuple[tuple[str, dict[str, float], float], ...] = (
    ("spacing 3", {}, 3.0),
    ("spacing 4", {}, 4.0),
    ("spacing 6", {}, 6.0),
    ("buffer x2", {"d_buffer": 2.0}, 2.0),
    ("buffer x2, spacing 4", {"d_buffer": 2.0}, 4.0),
    ("repulsion x3", {"eta_obs": 3.0, "eta_uav": 3.0, "d_buffer": 2.0}, 2.0),
    ("repulsion x3, spacing 4", {"eta_obs": 3.0, "eta_uav": 3.0, "d_buffer": 2.0}, 4.0),
    ("repulsion x3, spacing 6", {"eta_obs": 3.0, "eta_uav": 3.0, "d_buffer": 2.0}, 6.0),
)
LAUNCH_SPACING = 2.0   # default launch spacing of the RF flight [d_min / v]


@dataclass(frozen=True)
class PlanCosts:
    """The objective terms and flight figures of one expert plan (the `costs` table's row)."""

    j_dist: float                 # total route length [m]
    j_bal: float                  # balance term sum(W_q^2) / l_ref [m]
    j_obs: float                  # RF obstacle penalty, Eq. obstacle_penalty [m^2 s]
    j_uav: float                  # RF separation penalty, Eq. uav_penalty [m^2 s]
    j_total: float                # J_GA-RF of the chosen plan
    makespan: float               # time the last UAV is back [s]
    n_uavs_used: int
    max_route: float              # longest route [m]
    obs_len: float                # route length inside inflated obstacles [m]
    min_sep: float                # minimum inter-UAV distance in the RF flight [m] (inf without RF)
    min_obs_clear: float          # minimum obstacle clearance in the RF flight [m] (inf without RF)
    n_flagged: int                # UAVs that did not complete their route in simulation
    safety: str = "ok"            # ok | repaired (a REPAIR_LADDER flight) | rejected (no safe flight found)
    repair: str = ""              # the ladder variant that was flown ("" unrepaired; "elite" another elite plan)
    j_before: float | None = None         # repaired: J_GA-RF of the unsafe flight first chosen (None otherwise)
    makespan_before: float | None = None  # ... and its makespan [s]

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class Plan:
    routes: list                  # one list of target ids per UAV (possibly empty); depot implicit
    costs: PlanCosts
    trajectories: list | None     # per UAV dict of arrays (None for an unused UAV); None if rf=False
    solve_s: float
    fitness: float                # GA objective of the chosen plan
    generations: int
    budget_hit: bool
    flagged: list = field(default_factory=list)


def _canonical(routes: list[list[int]], instance: MissionInstance) -> list[list[int]]:
    """Used routes first, ordered by the polar angle of their centroid about the depot."""
    used = [r for r in routes if r]
    empty = [r for r in routes if not r]

    def angle(r):
        c = instance.targets[np.array(r) - 1, :2].mean(0) - instance.depot[:2]
        return float(np.arctan2(c[1], c[0]))

    return sorted(used, key=angle) + empty


def _routes_from(perm: np.ndarray, sizes: np.ndarray) -> list[list[int]]:
    out, p = [], 0
    for s in sizes:
        out.append([int(x) for x in perm[p:p + s]])
        p += s
    return out


def is_safe(res: RFResult, instance: MissionInstance) -> bool:
    """An RF flight keeps every airborne pair at least d_min apart, every UAV at least d_min_obs from every obstacle
    boundary (over every step: :func:`~pipeline.expert.rf.swept_safety`) and completes."""
    return res.min_sep >= instance.d_min and res.min_obs_clear >= instance.d_min_obs and not res.flagged


@dataclass
class _Flight:
    j: float                      # J_GA-RF of the flight
    elite: int                    # index of the elite plan
    routes: list
    res: RFResult
    repair: str = ""


def _check_instance(instance: MissionInstance, config: ExpertConfig, Q: int) -> None:
    N = instance.n_targets
    if N == 0:
        raise ValueError("mission has no targets: nothing to plan")
    if config.objective == "minsum" and config.capacity is not None and config.capacity * Q < N:
        raise ValueError(f"capacity {config.capacity} x {Q} UAVs < {N} targets: infeasible")
    so = instance.static_obstacles
    if len(so):
        d = np.hypot(instance.targets[:, None, 0] - so[None, :, 0], instance.targets[:, None, 1] - so[None, :, 1])
        inside = d < so[None, :, 2] + instance.d_min_obs
        if inside.any():
            t, o = map(int, np.argwhere(inside)[0])
            raise ValueError(f"target {t + 1} at ({instance.targets[t, 0]:.1f}, {instance.targets[t, 1]:.1f}) lies "
                             f"within obstacle {o} inflated by d_min_obs={instance.d_min_obs} m "
                             f"(distance to centre {d[t, o]:.1f} m, radius {so[o, 2]:.1f} m): unreachable")
    dd = np.hypot(*(instance.depot[:2] - so[:, :2]).T) if len(so) else np.array([np.inf])
    if len(so) and np.any(dd < so[:, 2]):
        raise ValueError("the depot lies inside a static obstacle")


class ExpertPlanner:
    """Offline GA–RF expert. ``solve(instance, rng)`` returns a :class:`Plan`."""

    def __init__(self, config: ExpertConfig | None = None):
        self.config = config or ExpertConfig()

    def matrices(self, instance: MissionInstance) -> tuple[np.ndarray, np.ndarray]:
        return leg_costs(instance, self.config.mu_obs)

    def solve(self, instance: MissionInstance, rng: np.random.Generator) -> Plan:
        """GA–RF plan of ``instance``. ``rng`` is required (the GA's result depends on it; one rng policy with
        :func:`simulate_rf`: nothing random happens on a silently chosen seed)."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"ExpertPlanner.solve: rng must be a numpy.random.Generator (e.g. "
                            f"numpy.random.default_rng(seed)), got {type(rng).__name__}")
        cfg = self.config
        t0 = time.perf_counter()
        Q = cfg.n_uavs or instance.n_uavs
        _check_instance(instance, cfg, Q)
        D, C = self.matrices(instance)
        par = objective_params(cfg.objective, cfg.mu_bal, cfg.l_ref, cfg.mu_launch, cfg.capacity,
                               service_m=cfg.service_s * instance.cruise_speed)
        rel = instance.targets[:, :2] - instance.depot[:2]
        perm0 = np.argsort(np.arctan2(rel[:, 1], rel[:, 0]), kind="stable") + 1
        ga = run_ga(D, C, Q, par, int(rng.integers(0, 2**31 - 1)), pop_size=cfg.pop_size,
                    n_offspring=cfg.n_offspring, generations=cfg.generations, patience=cfg.patience,
                    time_budget_s=cfg.time_budget_s, tournament_k=cfg.tournament, p_mutation=cfg.p_mutation,
                    p_ls=cfg.p_ls, n_elite=cfg.n_elite, n_return=cfg.rf_k if cfg.rf else 1, perm0=perm0,
                    granular=cfg.granular)
        safety = "ok"
        if cfg.rf:
            elites = [_canonical(_routes_from(ga.perms[i], ga.sizes[i]), instance) for i in range(len(ga.fitness))]
            flights = [self._fly(instance, ga.fitness[i], i, r, cfg, LAUNCH_SPACING, rng, "")
                       for i, r in enumerate(elites)]
            best = first = min(flights, key=lambda f: f.j)          # the first of equal J (the GA's order)
            if cfg.repair and not is_safe(best.res, instance):
                best, safety = self._repair(instance, ga.fitness, elites, flights, rng)
            best_i, routes, res, best_j = best.elite, best.routes, best.res, best.j
        else:
            best_i, routes, res = 0, _canonical(_routes_from(ga.perms[0], ga.sizes[0]), instance), None
            best_j = float(ga.fitness[0])
        costs = self.costs(instance, routes, D, C, res, float(best_j))
        if res is not None:
            costs = dataclasses.replace(costs, safety=safety, repair=best.repair)
            if safety == "repaired":
                costs = dataclasses.replace(costs, j_before=float(first.j), makespan_before=float(first.res.makespan))
        return Plan(routes=routes, costs=costs, trajectories=res.trajectories if res else None,
                    solve_s=time.perf_counter() - t0, fitness=float(ga.fitness[best_i]), generations=ga.generations,
                    budget_hit=ga.budget_hit, flagged=list(res.flagged) if res else [])

    def _fly(self, instance: MissionInstance, fitness: float, i: int, routes: list, cfg: ExpertConfig,
             spacing: float, rng: np.random.Generator, repair: str) -> _Flight:
        res = simulate_rf(instance, routes, cfg, rng, launch_spacing=spacing)
        j = fitness + self.config.mu_uav * res.j_uav + self.config.mu_obs_rf * res.j_obs + FLAG_PENALTY * len(
            res.flagged)
        return _Flight(float(j), i, routes, res, repair)

    def _repair(self, instance: MissionInstance, fitness: np.ndarray, elites: list, flights: list[_Flight],
                rng: np.random.Generator) -> tuple[_Flight, str]:
        """The lowest-J safe flight among the elite plans flown as they are and under every :data:`REPAIR_LADDER`
        variant ("repaired"), or the unsafe best flight ("rejected") when none is safe."""
        cfg = self.config
        safe = [dataclasses.replace(f, repair="elite") for f in flights if is_safe(f.res, instance)]
        for name, gains, spacing in REPAIR_LADDER:
            vcfg = dataclasses.replace(cfg, **{k: getattr(cfg, k) * g for k, g in gains.items()})
            for i, r in enumerate(elites):
                f = self._fly(instance, fitness[i], i, r, vcfg, spacing, rng, name)
                if is_safe(f.res, instance):
                    safe.append(f)
        if not safe:
            return min(flights, key=lambda f: f.j), "rejected"
        return min(safe, key=lambda f: f.j), "repaired"

    def costs(self, instance: MissionInstance, routes: list[list[int]], D: np.ndarray, C: np.ndarray,
              res: RFResult | None, j_total: float) -> PlanCosts:
        cfg = self.config
        used = [r for r in routes if r]
        L = tour_lengths(D, used)
        obs_len = float((tour_lengths(C, used) - L).sum() / cfg.mu_obs) if cfg.mu_obs > 0 else 0.0
        n = np.array([len(r) for r in used], dtype=float)
        W = L + cfg.service_s * instance.cruise_speed * n
        makespan = res.makespan if res is not None else (
            float((L / instance.cruise_speed + cfg.service_s * n).max()) if len(L) else 0.0)
        return PlanCosts(
            j_dist=float(L.sum()),
            j_bal=float((W ** 2).sum() / cfg.l_ref),
            j_obs=float(res.j_obs) if res else 0.0,
            j_uav=float(res.j_uav) if res else 0.0,
            j_total=float(j_total),
            makespan=float(makespan),
            n_uavs_used=int(len(L)),
            max_route=float(L.max()) if len(L) else 0.0,
            obs_len=float(obs_len),
            min_sep=float(res.min_sep) if res else float("inf"),
            min_obs_clear=float(res.min_obs_clear) if res else float("inf"),
            n_flagged=int(len(res.flagged)) if res else 0,
        )
