"""Closed loop (DESIGN §5.4) on a world model learned from real expert demonstrations: the motion level
keeps separation in a head-on conflict (and without it the UAVs come closer), avoids a moving obstacle
crossing a leg, never enters a static obstacle; the whole swarm mission completes with every target
visited once; the per-tick log is a valid ``sim_log`` table."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.control.simulator import NewTarget, SimConfig, simulate
from pipeline.evaluation.stress import FixedRoutes
from pipeline.inference import Planner
from pipeline.io import read_table, write_table
from pipeline.scenarios import MissionInstance

DEPOT = np.array([500.0, 500.0, 200.0])


@pytest.fixture(scope="module")
def planner(small_wm):
    return Planner(small_wm)


def _fly(planner, inst, routes, motion, seed):
    # motion level off = straight pursuit of the waypoints (no avoidance at all)
    return simulate(inst, FixedRoutes(planner, routes, motion), SimConfig(fallback="pursuit"), planner.config.filter,
                    np.random.default_rng(seed))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_head_on_pair_keeps_separation_only_with_the_motion_level(planner, seed):
    # UAV 0 flies A -> B along y = 700, UAV 1 flies B' -> A' along y = 705: head-on, 5 m apart laterally
    inst = MissionInstance(depot=DEPOT, targets=np.array([[200, 700, 200], [800, 700, 200], [800, 705, 200],
                                                          [200, 705, 200.0]]), n_uavs=2)
    on = _fly(planner, inst, [[1, 2], [3, 4]], True, seed)
    off = _fly(planner, inst, [[1, 2], [3, 4]], False, seed)
    print(f"head-on seed {seed}: min separation {on.min_sep:.1f} m with the motion level, {off.min_sep:.1f} m without")
    assert on.min_sep >= inst.d_min
    assert off.min_sep < on.min_sep and off.min_sep < inst.d_min
    assert not on.flagged and not off.flagged


@pytest.mark.parametrize("y0", [300.0, 340.0])
def test_moving_obstacle_crossing_a_leg_is_avoided(planner, y0):
    # the obstacle moves north across the leg depot -> (950, 500) and would meet the UAV near x = 700
    inst = MissionInstance(depot=DEPOT, targets=np.array([[950, 500, 200.0]]),
                           dynamic_obstacles=np.array([[700.0, y0, 15.0, 0.0, 3.0]]), n_uavs=1)
    on = _fly(planner, inst, [[1]], True, 2)
    off = _fly(planner, inst, [[1]], False, 2)
    print(f"moving obstacle y0={y0}: clearance {on.min_obs_clear:.1f} m with, {off.min_obs_clear:.1f} m without")
    assert on.inside_obstacle_s == 0.0 and on.min_obs_clear > inst.d_min_obs / 2
    assert on.min_obs_clear > off.min_obs_clear


def test_never_enters_a_static_obstacle_on_the_leg(planner):
    inst = MissionInstance(depot=DEPOT, targets=np.array([[900, 510, 200.0]]),
                           static_obstacles=np.array([[700.0, 500.0, 40.0]]), n_uavs=1)
    on = _fly(planner, inst, [[1]], True, 3)
    off = _fly(planner, inst, [[1]], False, 3)
    assert on.inside_obstacle_s == 0.0 and on.min_obs_clear > 0
    assert off.inside_obstacle_s > 0          # straight pursuit goes through it
    assert on.visited == [[1]] and not on.flagged


def test_swarm_mission_with_a_new_target_completes(planner, small_world, tmp_path):
    _, missions, _ = small_world
    inst = max(missions, key=lambda m: m.n_targets)
    res = simulate(inst, planner, SimConfig(), planner.config.filter, np.random.default_rng(0),
                   events=[NewTarget(40.0, (850.0, 150.0))])
    assert not res.flagged
    visited = sorted(t for v in res.visited for t in v)
    assert visited == list(range(1, inst.n_targets + 2))        # every target, the new one too, exactly once
    assert res.instance.n_targets == inst.n_targets + 1
    assert res.inside_obstacle_s == 0.0
    assert res.n_decisions > 0 and np.isfinite(res.motion_delta)
    assert res.rmse_est < res.rmse_raw                           # the filter beats the raw sensor
    path = write_table(res.log_table(inst.mission_id, "active_inference"), tmp_path / "log.parquet", "sim_log")
    log = read_table(path, "sim_log")
    assert log.height == res.log.height and set(log["uav_id"].unique()) == {q for q, r in enumerate(res.routes) if r}
