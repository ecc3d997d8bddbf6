"""The safety shield (pipeline.control.shield): the stopping-distance bound, commands it leaves alone, and the
closed loop it protects."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pipeline.control.shield import RETREAT_S, allowed_approach, shield
from pipeline.control.simulator import SimConfig, simulate
from pipeline.inference import Planner
from pipeline.scenarios import MissionInstance

NO3, NO5 = np.zeros((0, 3)), np.zeros((0, 5))
DEPOT = np.array([0.0, 0.0, 100.0])
KW = dict(d_min=20.0, d_min_obs=10.0, depot_r=30.0, v_max=18.0, tau=0.8, brake=2.0, margin=2.0, k_sigma=3.0)


def _shield(u, p, sigma=0.0, t=0.0, static=NO3, dynamic=NO5, others=None, others_v=None, others_sigma=None,
            landing=False, **kw):
    k = {**KW, **kw}
    others = np.zeros((0, 3)) if others is None else np.asarray(others, float)
    others_v = np.zeros_like(others) if others_v is None else np.asarray(others_v, float)
    others_sigma = np.zeros(len(others)) if others_sigma is None else np.asarray(others_sigma, float)
    return shield(np.asarray(u, float), np.asarray(p, float), sigma, t, np.asarray(static, float).reshape(-1, 3),
                  np.asarray(dynamic, float).reshape(-1, 5), others, others_v, others_sigma, DEPOT, k["d_min"],
                  k["d_min_obs"], k["depot_r"], k["v_max"], k["tau"], k["brake"], k["margin"], k["k_sigma"], landing)


@pytest.mark.parametrize("gap", [0.5, 3.0, 12.0, 80.0])
def test_allowed_approach_stops_within_the_gap(gap):
    v = allowed_approach(gap, 0.8, 2.0)
    assert v > 0 and v * 0.8 + v * v / (2 * 2.0) == pytest.approx(gap)
    assert allowed_approach(-3.0, 0.8, 2.0) == pytest.approx(-3.0 / RETREAT_S)


def test_a_command_far_from_everything_is_returned_bit_for_bit():
    u = np.array([12.3456789, -4.25, 0.1])
    out = _shield(u, [400.0, 0.0, 100.0], static=[[400.0, 300.0, 30.0]], others=[[400.0, -300.0, 100.0]])
    assert out.tobytes() == u.tobytes()


def test_approach_to_an_obstacle_is_limited_and_the_slide_kept():
    # obstacle boundary 30 m ahead (east): gap = 30 - d_min_obs - margin = 18 m
    p = np.array([400.0, 0.0, 100.0])
    static = [[470.0, 0.0, 40.0]]
    out = _shield([15.0, 5.0, 0.0], p, static=static)
    assert out[0] == pytest.approx(allowed_approach(18.0, 0.8, 2.0)) and out[1] == 5.0
    # the margin grows with the estimate's uncertainty
    out_s = _shield([15.0, 5.0, 0.0], p, sigma=2.0, static=static)
    assert out_s[0] == pytest.approx(allowed_approach(12.0, 0.8, 2.0))
    # moving away is never limited; inside the inflated obstacle the UAV is sent back out
    assert _shield([-15.0, 5.0, 0.0], p, static=static).tolist() == [-15.0, 5.0, 0.0]
    inside = _shield([15.0, 0.0, 0.0], p, static=[[445.0, 0.0, 40.0]])   # 5 m from the boundary
    assert inside[0] == pytest.approx(allowed_approach(5.0 - 10.0 - 2.0, 0.8, 2.0)) and inside[0] < 0


def test_a_moving_obstacle_counts_its_velocity_at_time_t():
    p = np.array([400.0, 0.0, 100.0])
    # at t = 10 s the obstacle (r 15) is at (400, 60), coming south at 5 m/s: gap 60 - 15 - 12 = 33 m
    dyn = [[400.0, 110.0, 15.0, 0.0, -5.0]]
    out = _shield([0.0, 0.0, 0.0], p, t=10.0, dynamic=dyn)
    v = allowed_approach(33.0, 0.8, 2.0)
    if v < 5.0:          # the obstacle alone closes faster than allowed: the UAV backs off
        assert out[1] == pytest.approx(-(5.0 - v))
    else:
        assert out.tolist() == [0.0, 0.0, 0.0]
    assert _shield([0.0, 0.0, 0.0], p, t=10.0, dynamic=[[400.0, 110.0, 15.0, 0.0, 0.0]]).tolist() == [0.0, 0.0, 0.0]


def test_a_pair_is_limited_relative_to_the_other_and_not_in_the_depot_pad():
    p = np.array([400.0, 0.0, 100.0])
    other = [[440.0, 0.0, 100.0]]              # 40 m east, flying west at 10 m/s: gap = 40 - 20 - 2 = 18 m
    out = _shield([10.0, 0.0, 0.0], p, others=other, others_v=[[-10.0, 0.0, 0.0]])
    assert -out[0] + (-10.0) == pytest.approx(-allowed_approach(18.0, 0.8, 2.0))
    # the other's uncertainty reduces the gap too
    out2 = _shield([10.0, 0.0, 0.0], p, others=other, others_v=[[-10.0, 0.0, 0.0]], others_sigma=[1.0])
    assert out2[0] < out[0]
    # on the depot pad only a landing UAV ignores the others on it; one taking off keeps its distance to one ahead
    kw = dict(others=[[25.0, 0.0, 100.0]], others_v=[[-10.0, 0.0, 0.0]])
    assert _shield([10.0, 0.0, 0.0], [5.0, 0.0, 100.0], landing=True, **kw).tolist() == [10.0, 0.0, 0.0]
    assert _shield([10.0, 0.0, 0.0], [5.0, 0.0, 100.0], landing=False, **kw)[0] < 0.0
    # ... and a landing UAV on the pad still keeps off one outside it
    out_far = _shield([10.0, 0.0, 0.0], [5.0, 0.0, 100.0], landing=True, others=[[40.0, 0.0, 100.0]],
                      others_v=[[-10.0, 0.0, 0.0]])
    assert out_far[0] < 10.0


def test_the_speed_limit_holds_after_a_correction():
    out = _shield([17.0, 0.0, 0.0], [400.0, 0.0, 100.0], static=[[430.0, 0.0, 25.0]], v_max=18.0)
    assert math.sqrt(out @ out) <= 18.0 + 1e-12


@pytest.fixture(scope="module")
def planner(small_wm):
    return Planner(small_wm)


def _fly(planner: Planner, inst, shielded: bool, seed: int):
    """The proposed planner with every letter's repulsion gain set to 0 (a motion level that would fly straight
    into an obstacle), shielded or not: what the shield alone guarantees."""
    cfg = dataclasses.replace(planner.config, motion=dataclasses.replace(planner.config.motion, shield=shielded))
    lvl = planner.motion
    old_cfg, old_gain = lvl.cfg, lvl.gain.copy()
    try:
        lvl.cfg = cfg.motion
        lvl.gain[:] = 0.0                      # no repulsion in any letter
        return simulate(inst, planner, SimConfig(), planner.config.filter, np.random.default_rng(seed))
    finally:
        lvl.cfg, lvl.gain[:] = old_cfg, old_gain


@pytest.mark.parametrize("seed", [1, 2])
def test_the_shield_alone_keeps_a_motion_level_without_repulsion_out_of_an_obstacle(planner, seed):
    # a target behind a static obstacle: the leg runs through it, 8 m off its centre (a shield removes the approach
    # only; head-on at the centre the UAV would stop in front of it: safe, not live)
    inst = MissionInstance(depot=[500.0, 500.0, 200.0], targets=[[500.0, 800.0, 200.0]], n_uavs=1,
                           static_obstacles=[[508.0, 650.0, 40.0]])
    off = _fly(planner, inst, False, seed)
    on = _fly(planner, inst, True, seed)
    print(f"seed {seed}: clearance {off.min_obs_clear:.1f} m unshielded, {on.min_obs_clear:.1f} m shielded")
    assert off.min_obs_clear < inst.d_min_obs
    assert on.min_obs_clear >= inst.d_min_obs and not on.flagged
