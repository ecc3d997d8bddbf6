"""Success rates of the planner on real experiments at four levels, and unseen layouts (DESIGN §5.6; paper:
*Success-Rate Analysis*, *Testing Under Unseen Target Layouts*).

An experiment's layout (depot, targets; metres across indoors) is mapped into the world model's frame by
one scale about the depot, ``s = r_ref / max_i |p_i − depot|``: the farthest target lands on the training
missions' median target radius (``scale_rule = "median_radius"``) or on their largest one (``"max_radius"``).
A similarity about the depot keeps every bearing and every distance ratio, which is all the polar spatial
letters (sector, ring) and the route words (rotation sense, ring order) depend on; the absolute size only
enters through the ring radii, and the median radius puts the layout where the expert's demonstrations are
densest. The planner then plans the experiment as a simulated mission of the same fleet size.

Levels, each a rate in [0, 1], ``None`` (not applicable) when the experiment lacks what it needs:

- division: share of the mission's targets the planner gives to the UAV the pilots gave them to, after the
  best (Hungarian) matching of UAVs — 1 exactly when the partitions agree up to relabelling. Needs the
  pilots' allocation (a manifest).
- route: per matched UAV, the share of target pairs flown in the pilots' order (a tour flown backwards is the
  same path, so the better direction counts): (τ_undirected + 1) / 2, weighted by shared targets. Needs the
  pilots' allocation.
- motion: one-step letter accuracy of the filter's forecast (``belief_correction``). Needs lettered windows.
- completion: the planner's plan flown in the closed-loop simulator visits every target exactly once, brings
  every UAV back to the depot and never breaks the separation d_min. Needs targets.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import polars as pl

from pipeline.config import check, param
from pipeline.evaluation.metrics import division_similarity, match_uavs, order_similarity
from pipeline.scenarios import MissionInstance

__all__ = ["SuccessConfig", "ModelFrame", "model_frame", "experiment_instance", "pilot_routes", "flown_routes",
           "experiment_levels", "target_source", "plan_levels", "completion_success", "unseen_layout"]


@dataclass(frozen=True)
class SuccessConfig:
    """params.yaml section ``success_rate``."""

    scale_rule: Literal["median_radius", "max_radius"] = param(
        "median_radius", choices=("median_radius", "max_radius"),
        doc="the farthest target is scaled onto the training missions' median (or largest) target radius")
    rotation_deg: float = param(30.0, ge=-180, le=180, doc="unseen layout: targets rotated about the depot [deg]")
    radial_scale: float = param(0.8, gt=0, doc="unseen layout: every target's distance to the depot times this")
    filter: Literal["ekf", "pf"] = param("ekf", choices=("ekf", "pf"), doc="motion filter of the completion runs")
    seed: int = param(0, ge=0, doc="seed of the closed-loop completion runs (plus each experiment's own number)")
    cache_dir: str | None = param(None, doc="cache of each experiment's plan and closed-loop flights (null = none): "
                                  "an experiment whose instance, seeds, configs, world model and code are unchanged "
                                  "is not flown again (pipeline/evaluation/result_cache.py)")

    def __post_init__(self):
        check(self)


@dataclass(frozen=True)
class ModelFrame:
    """Where the world model's demonstrations live: the typical depot, target radii and fleet parameters."""

    depot: np.ndarray
    r_median: float
    r_max: float
    area: tuple[float, float]
    altitude: float
    cruise_speed: float
    d_min: float
    d_min_obs: float


def model_frame(missions: pl.DataFrame, targets: pl.DataFrame) -> ModelFrame:
    """The frame of the (training) missions: median depot and parameters, median and largest target radius."""
    r = (targets.join(missions.select("mission_id", "depot_x", "depot_y"), on="mission_id")
         .select(((pl.col("x") - pl.col("depot_x")) ** 2 + (pl.col("y") - pl.col("depot_y")) ** 2).sqrt())
         .to_series().to_numpy())
    med = {c: float(missions[c].median()) for c in ("depot_x", "depot_y", "depot_z", "area_w", "area_h",
                                                      "altitude", "cruise_speed", "d_min", "d_min_obs")}
    return ModelFrame(depot=np.array([med["depot_x"], med["depot_y"], med["depot_z"]]), r_median=float(np.median(r)),
                      r_max=float(r.max()), area=(med["area_w"], med["area_h"]), altitude=med["altitude"],
                      cruise_speed=med["cruise_speed"], d_min=med["d_min"], d_min_obs=med["d_min_obs"])


def experiment_instance(depot_xy: np.ndarray, targets_xy: np.ndarray, n_uavs: int, frame: ModelFrame,
                        config: SuccessConfig, mission_id: int = 0, name: str = "") -> tuple[MissionInstance, float]:
    """The experiment as a mission in the model frame (targets 1..N in the given order) and the scale used."""
    rel = np.asarray(targets_xy, dtype=np.float64)[:, :2] - np.asarray(depot_xy, dtype=np.float64)[:2]
    far = float(np.hypot(rel[:, 0], rel[:, 1]).max()) if len(rel) else 0.0
    ref = frame.r_median if config.scale_rule == "median_radius" else frame.r_max
    scale = ref / far if far > 0 else 1.0
    xy = frame.depot[:2] + scale * rel
    inst = MissionInstance(depot=np.r_[frame.depot[:2], frame.altitude],
                           targets=np.column_stack([xy, np.full(len(xy), frame.altitude)]), n_uavs=max(int(n_uavs), 1),
                           area=frame.area, d_min=frame.d_min, d_min_obs=frame.d_min_obs,
                           cruise_speed=frame.cruise_speed, altitude=frame.altitude, mission_id=mission_id, name=name)
    return inst, scale


def pilot_routes(pilot_plan: pl.DataFrame, ids: list[int]) -> list[list[int]]:
    """The pilots' routes (one experiment's `pilot_plans` rows) in instance target numbers (1 + index in ids)."""
    pos = {t: i + 1 for i, t in enumerate(ids)}
    return [[pos[t] for t in g.sort("seq")["target_id"].to_list() if t in pos]
            for _, g in pilot_plan.sort("uav_id").group_by("uav_id", maintain_order=True)]


def flown_routes(visits: pl.DataFrame, ids: list[int]) -> list[list[int]]:
    """The order each UAV actually flew (one experiment's `visits`): its first visit of each target, in time order,
    in instance target numbers (1 + index in ids); a UAV without visits gives an empty route."""
    pos = {t: i + 1 for i, t in enumerate(ids)}
    out = []
    for _, g in visits.sort("uav_id", "t_arrive").group_by("uav_id", maintain_order=True):
        seq = [pos[t] for t in g.unique("target_id", keep="first", maintain_order=True)["target_id"].to_list()
               if t in pos]
        out.append(seq)
    return out


def target_source(targets: pl.DataFrame) -> str:
    """Where an experiment's targets came from: manifest, mission (the log's own), dwell (detected), or none."""
    if targets.height == 0:
        return "none"
    src = set(targets["source"].to_list())
    return next((s for s in ("manifest", "mission", "dwell") if s in src), sorted(src)[0])


def plan_levels(planned: list[list[int]], pilots: list[list[int]], n_targets: int) -> dict:
    """Division and route success (module docstring) and the raw ARI / undirected Kendall τ behind them."""
    pairs = match_uavs(planned, pilots)
    division = sum(s for _, _, s in pairs) / n_targets if n_targets else float("nan")
    tau, _ = order_similarity(planned, pilots, directed=False)
    return {"division": float(division), "route": float((tau + 1.0) / 2.0) if np.isfinite(tau) else None,
            "division_ari": division_similarity(planned, pilots, n_targets), "order_tau": tau}


def experiment_levels(planned: list[list[int]], pilots: list[list[int]] | None,
                      flown: list[list[int]] | None, n_targets: int, n_vehicles: int) -> dict:
    """One experiment's division and route levels (DESIGN §5.6). ``route`` compares the planned order with the
    pilots' planned one (a manifest's or the log's uploaded mission), ``route_flown`` with the order the vehicles
    actually flew (first visits). The division compares the planner's allocation with the pilots' when there is
    one, else with which vehicle visited which target (a multi-vehicle experiment without a pilot plan); with one
    vehicle there is nothing to divide. A level the experiment lacks the data for is None (n/a)."""
    out: dict = {}
    if pilots:
        out.update(plan_levels(planned, pilots, n_targets))
    if flown and any(flown):
        fl = plan_levels(planned, flown, n_targets)
        out["route_flown"] = fl["route"]
        if not pilots:
            out.update(division=fl["division"], division_ari=fl["division_ari"])
    if n_vehicles < 2:
        out.update(division=None, division_ari=None)
    return out


def completion_success(result, n_targets: int) -> bool:
    """Every target visited exactly once, every used UAV home (none flagged, finite makespan), no pair of UAVs
    ever closer than d_min."""
    seen = [t for v in result.visited for t in v]
    return bool(sorted(seen) == list(range(1, n_targets + 1)) and not result.flagged
                and np.isfinite(result.makespan) and result.sep_violation_s == 0.0)


def unseen_layout(inst: MissionInstance, config: SuccessConfig) -> MissionInstance:
    """The layout moved: every target rotated by ``rotation_deg`` about the depot and its distance scaled by
    ``radial_scale`` (an arrangement the pilots never flew)."""
    a = np.radians(config.rotation_deg)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    rel = (inst.targets[:, :2] - inst.depot[:2]) @ R.T * config.radial_scale
    return inst.replace(targets=np.column_stack([inst.depot[:2] + rel, inst.targets[:, 2]]))
