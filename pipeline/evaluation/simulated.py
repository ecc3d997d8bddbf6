"""The simulated evaluation (paper *Results*): every planner on the same unseen test missions.

Plan level (every mission): each planner's plan is costed and compared with the expert's demonstration
(division and order similarity); in ``new_target_share`` of the missions a target then appears and each
planner's ``on_new_target`` is costed too. Closed loop (a subset spread over N): each planner's decision
is flown by :func:`pipeline.control.simulator.simulate` with the same noise seed per mission (the new
target appears at ``new_target_time_frac`` of the expert's nominal completion time), the proposed
planner once per filter. Missions are independent, so the work is a parallel map over chunks of
missions (joblib processes or Dask, as the expert stage); each worker builds the planners once; every
random draw comes from the mission's own seed, so the tables do not depend on the number of workers.
Latencies go to a separate table (they vary run to run).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
import polars as pl

from pipeline.config import check, param
from pipeline.evaluation.metrics import (
    division_similarity,
    nominal_completion_time,
    order_similarity,
    smoothness,
    total_distance,
)
from pipeline.geometry import path_length
from pipeline.parallel import map_chunks
from pipeline.scenarios import MissionInstance, n_bucket
from pipeline.schemas import polars_schema, schema

if TYPE_CHECKING:
    from pipeline.baselines.solvers import KnownPlan
    from pipeline.control.simulator import SimConfig
    from pipeline.expert.config import ExpertConfig
    from pipeline.inference.config import PlannerConfig

__all__ = [
    "EvaluationConfig",
    "PLANNERS",
    "evaluate",
    "PlannerSet",
    "pick_closed_loop",
    "logged_missions",
    "new_target_for",
    "mission_seed",
]

log = logging.getLogger(__name__)
PLANNERS = ("proposed", "ga_rf", "qlearning", "insertion", "pyvrp", "ortools")


@dataclass(frozen=True)
class EvaluationConfig:
    n_missions: int | None = param(None, ge=1, doc="test missions evaluated at mission/route level (null = all)")
    closed_loop: int = param(50, ge=0, doc="missions flown in closed loop by every planner (spread over N)")
    closed_loop_proposed: int = param(200, ge=0, doc="missions flown in closed loop by the proposed planner with every "
                                                     "filter (the safety sample; it contains the shared ones)")
    new_target_share: float = param(0.3, ge=0, le=1, doc="share of missions in which a target appears mid-mission")
    new_target_time_frac: float = param(
        0.35, gt=0, lt=1, doc="... at this fraction of the expert's nominal completion time"
    )
    planners: tuple[str, ...] = param(
        PLANNERS, doc="planners compared (proposed, ga_rf, qlearning, insertion, pyvrp, ortools)"
    )
    filters: tuple[str, ...] = param(("ekf", "pf"), doc="the proposed planner is flown once per filter")
    pyvrp_iterations: int = param(1000, ge=1, doc="PyVRP budget: iterations per solve (deterministic stop)")
    ortools_solutions: int = param(50, ge=1, doc="OR-Tools budget: solutions per solve (deterministic stop)")
    log_missions: int = param(4, ge=0, doc="closed-loop missions whose per-tick logs are kept (for the figures)")
    seed: int = param(11, ge=0, doc="root seed of the new targets and the simulations (per mission)")
    n_jobs: int = param(2, doc="worker processes (-1 = all cores)")
    backend: Literal["joblib", "dask"] = param("joblib", doc="parallel backend")
    dask_scheduler: str | None = param(None, doc="address of a running dask scheduler (null = a LocalCluster)")
    chunk_size: int = param(25, ge=1, doc="missions per parallel task")

    def __post_init__(self):
        check(self)
        unknown = [p for p in self.planners if p not in PLANNERS]
        if unknown:
            from pipeline.errors import ConfigError

            raise ConfigError(f"planners: unknown planner {unknown[0]!r} (known: {', '.join(PLANNERS)})")


def mission_seed(root: int, mission_id: int) -> int:
    return int(np.random.SeedSequence([int(root), int(mission_id), 77]).generate_state(1, dtype=np.uint32)[0])


def new_target_for(m: MissionInstance, rng: np.random.Generator) -> np.ndarray:
    """A new target inside the area, clear of the (inflated) static obstacles and their margin."""
    so = m.static_obstacles
    for _ in range(1000):
        p = rng.uniform([0.05 * m.area[0], 0.05 * m.area[1]], [0.95 * m.area[0], 0.95 * m.area[1]])
        if not len(so) or np.all(np.hypot(p[0] - so[:, 0], p[1] - so[:, 1]) > so[:, 2] + m.d_min_obs + 5.0):
            return np.r_[p, m.altitude]
    raise ValueError(f"mission {m.mission_id}: no free position for a new target")


def logged_missions(missions: Sequence[MissionInstance], closed: set, k: int) -> list[int]:
    """The closed-loop missions whose logs are kept: the ones nearest N = 50, 40, 30, 20, 10 in turn."""
    n_of = {m.mission_id: m.n_targets for m in missions if m.mission_id in closed}
    out: list[int] = []
    for target in (50, 40, 30, 20, 10) * 3:
        rest = [i for i in sorted(n_of) if i not in out]
        if len(out) >= k or not rest:
            break
        out.append(min(rest, key=lambda i: (abs(n_of[i] - target), i)))
    return out


def pick_closed_loop(missions: Sequence[MissionInstance], k: int) -> list[int]:
    """Mission ids of ``k`` missions spread evenly over the N buckets (first ones of each bucket)."""
    by: dict[int, list[int]] = {}
    for m in missions:
        by.setdefault(int(n_bucket(m.n_targets)), []).append(m.mission_id)
    out, i = [], 0
    buckets = sorted(by)
    while len(out) < k and any(i < len(by[b]) for b in buckets):
        for b in buckets:
            if i < len(by[b]) and len(out) < k:
                out.append(by[b][i])
        i += 1
    return sorted(out)


@dataclass(eq=False)
class PlannerSet:
    """Everything a worker needs to build the planners (picklable: paths and configs, no models)."""

    world_model: str
    qlearning: str | None
    planner_config: PlannerConfig
    expert_config: ExpertConfig
    sim_config: SimConfig
    expert_seed: int
    known: dict[int, KnownPlan]  # mission id -> the expert stage's plan
    budgets: dict = dataclasses.field(default_factory=dict)  # pyvrp iterations, ortools solutions

    def build(self, names: Sequence[str]) -> dict:
        from pipeline.baselines.common import swarm_size_mode
        from pipeline.baselines.insertion import InsertionPlanner
        from pipeline.baselines.qlearning import QLearningModel, QLearningPlanner
        from pipeline.baselines.solvers import ExpertReplanner, SolverPlanner
        from pipeline.expert.demonstrations import mission_seed as expert_seed
        from pipeline.inference import Planner
        from pipeline.worldmodel import WorldModel

        wm = WorldModel.load(self.world_model)
        mode = swarm_size_mode(wm)

        def q_of(inst):
            return mode[int(n_bucket(inst.n_targets))]

        out = {}
        for name in names:
            if name == "proposed":
                out[name] = Planner(wm, self.planner_config, self.expert_config)
            elif name == "ga_rf":
                out[name] = ExpertReplanner(
                    self.expert_config, lambda i: expert_seed(self.expert_seed, i.mission_id), self.known
                )
            elif name == "qlearning":
                out[name] = QLearningPlanner(QLearningModel.load(self.qlearning), wm, self.expert_config)
            elif name == "insertion":
                out[name] = InsertionPlanner(q_of, self.expert_config)
            elif name == "pyvrp":
                out[name] = SolverPlanner("pyvrp", q_of, self.budgets["pyvrp"], self.expert_config)
            elif name == "ortools":
                out[name] = SolverPlanner("ortools", q_of, self.budgets["ortools"], self.expert_config)
        return out


def _plan_row(m, name, d, expert_routes, phase, ecfg) -> dict:
    from pipeline.expert.objective import plan_objective

    routes = [r for r in d.routes if r]
    inst = d.instance
    row = {
        "mission_id": m.mission_id,
        "n_targets": inst.n_targets,
        "planner": name,
        "phase": phase,
        "n_uavs": len(routes),
        "distance": total_distance(inst, routes),
        "completion_s": nominal_completion_time(inst, routes, ecfg.service_s),
        "objective": plan_objective(inst, routes, ecfg),
    }
    if expert_routes is not None and phase == "plan":
        row["division_ari"] = division_similarity(routes, expert_routes, inst.n_targets)
        row["order_tau"], row["order_ned"] = order_similarity(routes, expert_routes)
        row["order_tau_undirected"], _ = order_similarity(routes, expert_routes, directed=False)
    for k, v in d.delta.items():      # NaN for a baseline (it scores no abnormality)
        row[f"delta_{k}"] = float(v)
    return row


def _flight_row(m, name, filt, res, event, shared: bool = True, service_s: float = 8.0) -> dict:
    lg = res.log
    rates, jerks = [], []
    for q in lg["uav_id"].unique().to_list():
        u = lg.filter(pl.col("uav_id") == q).sort("t")
        r, j = smoothness(u["t"].to_numpy(), u["vx"].to_numpy(), u["vy"].to_numpy())
        rates.append(r)
        jerks.append(j)
    flown = 0.0
    for q in lg["uav_id"].unique().to_list():
        u = lg.filter(pl.col("uav_id") == q).sort("t").select("x", "y").to_numpy()
        flown += path_length(u)
    return {
        "mission_id": m.mission_id,
        "n_targets": m.n_targets,
        "planner": name,
        "filter": filt,
        "new_target": event,
        "shared": shared,
        "sep_violated": bool(res.min_sep < m.d_min),
        "obs_entered": bool(res.min_obs_clear < m.d_min_obs),
        "makespan": res.makespan,
        "flown_distance": flown,
        "min_sep": res.min_sep,
        "sep_violation_s": res.sep_violation_s,
        "min_obs_clear": res.min_obs_clear,
        "inside_obstacle_s": res.inside_obstacle_s,
        "n_flagged": len(res.flagged),
        "rmse_est": res.rmse_est,
        "rmse_raw": res.rmse_raw,
        "heading_rate": float(np.nanmean(rates)) if rates else np.nan,
        "jerk": float(np.nanmean(jerks)) if jerks else np.nan,
        "motion_delta": res.motion_delta,
        "n_decisions": res.n_decisions,
        "motion_flat_share": res.n_delta_flat / res.n_delta_scored if res.n_delta_scored else None,
        "motion_argmin_share": res.n_delta_argmin / res.n_delta_scored if res.n_delta_scored else None,
        "delta_pre": res.delta_pre,
        "delta_post": res.delta_post,
        "delta_late": res.delta_late,
        "n_uavs": sum(1 for r in res.routes if r),
        "nominal_s": nominal_completion_time(res.instance, res.routes, service_s),
        **{f"t_{k}": v for k, v in res.phase_s.items()},
        "v_cruise": res.cruise_speed,
    }


def _evaluate_chunk(missions, pset: PlannerSet, config: EvaluationConfig, closed: set, logged: set, with_event: set,
                    closed_proposed: frozenset = frozenset()):
    """Plan rows of every mission and planner; closed-loop flights of every planner on ``closed`` and of the proposed
    planner also on ``closed_proposed``."""
    from pipeline.control.simulator import NewTarget, simulate

    planners = pset.build(config.planners)
    ecfg = pset.expert_config
    if missions:  # compile every kernel before anything is timed
        m0 = missions[0]
        xyz0 = new_target_for(m0, np.random.default_rng(0))
        for p in planners.values():
            p.on_new_target(p.plan(m0, np.random.default_rng(0)), m0, xyz0)
    plans, flights, timings, logs = [], [], [], []
    for m in missions:
        expert_routes = pset.known[m.mission_id].routes if m.mission_id in pset.known else None
        rng = np.random.default_rng(mission_seed(config.seed, m.mission_id))
        xyz = new_target_for(m, rng)
        event = m.mission_id in with_event
        for name, p in planners.items():
            d = p.plan(m, np.random.default_rng(mission_seed(config.seed + 1, m.mission_id)))
            plans.append(_plan_row(m, name, d, expert_routes, "plan", ecfg))
            timings.append({"mission_id": m.mission_id, "planner": name, "phase": "plan", "latency_s": d.latency_s})
            if event:
                d2 = p.on_new_target(d, m, xyz)
                plans.append(_plan_row(m, name, d2, None, "new_target", ecfg))
                timings.append(
                    {"mission_id": m.mission_id, "planner": name, "phase": "new_target", "latency_s": d2.latency_s}
                )
        shared = m.mission_id in closed
        if not shared and m.mission_id not in closed_proposed:
            continue
        t_event = config.new_target_time_frac * nominal_completion_time(
            m, expert_routes or planners[next(iter(planners))].plan(m).routes, ecfg.service_s
        )
        events = [NewTarget(t_event, tuple(xyz))] if event else []
        for name, p in planners.items():
            if not shared and name != "proposed":
                continue
            for filt in config.filters if name == "proposed" else config.filters[:1]:
                fc = dataclasses.replace(pset.planner_config.filter, kind=filt)
                res = simulate(
                    m,
                    p,
                    pset.sim_config,
                    fc,
                    np.random.default_rng(mission_seed(config.seed + 2, m.mission_id)),
                    events=events,
                )
                flights.append(_flight_row(m, name, filt, res, event, shared, ecfg.service_s))
                if m.mission_id in logged:
                    logs.append(res.log_table(m.mission_id, f"{name}/{filt}"))
    return plans, flights, timings, logs


def known_plans(plans: pl.DataFrame, missions: list[MissionInstance], solve_s: dict[int, float]
                ) -> dict[int, KnownPlan]:
    """The expert stage's plans of ``missions`` (``plans``: its ``plans`` table), with their solve times where the
    expert stage measured them (else NaN): what the GA–RF re-run replays at plan time."""
    from pipeline.baselines.solvers import KnownPlan

    n_of = {m.mission_id: m.n_targets for m in missions}
    return {
        mid: KnownPlan(
            [g["target_id"].to_list() for _, g in grp.sort("uav_id", "seq").group_by("uav_id", maintain_order=True)],
            n_of[mid],
            float(solve_s.get(mid, float("nan"))),
        )
        for (mid,), grp in plans.filter(pl.col("mission_id").is_in(list(n_of))).group_by("mission_id")
    }


@dataclass(frozen=True, eq=False)
class EvaluationResult:
    """The evaluation's tables: ``plans`` (one row per mission × planner × phase), ``flights`` (closed loop),
    ``timings`` (measured latencies) and ``logs`` (per-tick logs of the first ``log_missions`` closed-loop missions;
    an empty ``sim_log`` table when none is logged)."""

    plans: pl.DataFrame
    flights: pl.DataFrame
    timings: pl.DataFrame
    logs: pl.DataFrame


def evaluate(
    missions: list[MissionInstance], pset: PlannerSet, config: EvaluationConfig, progress: bool = False
) -> EvaluationResult:
    """Every planner of ``config`` on ``missions`` (:class:`EvaluationResult`)."""
    if config.n_missions is not None:
        missions = missions[: config.n_missions]
    closed = set(pick_closed_loop(missions, config.closed_loop))
    closed_proposed = frozenset(pick_closed_loop(missions, config.closed_loop_proposed)) - closed
    logged = set(logged_missions(missions, closed, config.log_missions))
    k = int(round(config.new_target_share * len(missions)))
    pick = np.random.default_rng(config.seed).permutation(len(missions))[:k]
    with_event = {missions[i].mission_id for i in pick}
    pset = dataclasses.replace(pset, budgets={"pyvrp": config.pyvrp_iterations, "ortools": config.ortools_solutions})
    chunks = [missions[i : i + config.chunk_size] for i in range(0, len(missions), config.chunk_size)]
    results = map_chunks(_evaluate_chunk, chunks, pset, config, closed, logged, with_event, closed_proposed,
                         n_jobs=config.n_jobs,
                         backend=config.backend, dask_scheduler=config.dask_scheduler, desc="evaluate_sim",
                         progress=progress)
    plans = [r for res in results for r in res[0]]
    flights = [r for res in results for r in res[1]]
    timings = [r for res in results for r in res[2]]
    logs = [r for res in results for r in res[3]]
    return EvaluationResult(
        plans=_frame(plans, PLAN_COLUMNS).sort("mission_id", "planner", "phase"),
        flights=_frame(flights, FLIGHT_COLUMNS).sort("mission_id", "planner", "filter"),
        timings=_frame(timings, TIMING_COLUMNS).sort("mission_id", "planner", "phase"),
        logs=(pl.concat(logs).sort("mission_id", "planner", "uav_id", "t") if logs
              else pl.from_arrow(schema("sim_log").empty_table())),
    )


# the tables' columns and types: one declaration, in pipeline/schemas.py
PLAN_COLUMNS = polars_schema("sim_runs")
FLIGHT_COLUMNS = polars_schema("sim_flights")
TIMING_COLUMNS = polars_schema("sim_timings")


def _frame(rows: list[dict], schema: dict) -> pl.DataFrame:
    if not rows:
        return pl.DataFrame(schema=schema)
    cols = {k: [r.get(k) for r in rows] for k in schema}
    return pl.DataFrame(cols, schema=schema, strict=False)
