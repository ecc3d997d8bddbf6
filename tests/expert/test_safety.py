"""Separation as a guarantee: the exact (swept) minimum over every step, and the expert's repair-or-reject."""
import dataclasses

import numpy as np
import pytest

from pipeline.expert import ExpertConfig, ExpertPlanner
from pipeline.expert.demonstrations import plan_tables
from pipeline.expert.rf import REC, swept_safety
from pipeline.geometry import swept_clearance, swept_distance, swept_separation
from pipeline.scenarios import MissionInstance


def _dense(r0, r1, n=20001):
    s = np.linspace(0.0, 1.0, n)[:, None]
    return np.sqrt((((1 - s) * r0 + s * r1) ** 2).sum(axis=1)).min()


def test_swept_distance_is_the_closest_approach_not_the_ends():
    # a pass 3 m apart in the middle of the step: both ends are ~10.4 m away
    assert swept_distance(np.array([-10.0, 3.0]), np.array([10.0, 3.0])) == pytest.approx(3.0, abs=1e-12)
    # closest at an end, and a point that does not move
    assert swept_distance(np.array([4.0, 3.0]), np.array([8.0, 6.0])) == pytest.approx(5.0)
    assert swept_distance(np.array([4.0, 3.0]), np.array([4.0, 3.0])) == pytest.approx(5.0)
    rng = np.random.default_rng(0)
    r0, r1 = rng.normal(0, 10, (300, 3)), rng.normal(0, 10, (300, 3))
    got = swept_distance(r0, r1)
    want = np.array([_dense(a, b) for a, b in zip(r0, r1)])
    assert np.all(got <= want + 1e-12) and np.allclose(got, want, atol=1e-5)


def test_swept_clearance_of_a_moving_obstacle():
    # a UAV still at (0, 0) while an obstacle of radius 5 moves from x = -20 to x = +20 along y = 8 over the step
    dyn = np.array([[-20.0, 8.0, 5.0, 40.0, 0.0]])
    c = swept_clearance(np.zeros((1, 3)), np.zeros((1, 3)), 0.0, 1.0, np.zeros((0, 3)), dyn)
    assert c[0] == pytest.approx(3.0)
    # a static circle: the leg from (-20, 0) to (20, 0) passes 8 m from the centre (0, 8), radius 5
    c = swept_clearance(np.array([[-20.0, 0.0, 0.0]]), np.array([[20.0, 0.0, 0.0]]), 0.0, 1.0,
                        np.array([[0.0, 8.0, 5.0]]), np.zeros((0, 5)))
    assert c[0] == pytest.approx(3.0)
    assert swept_clearance(np.zeros((2, 3)), np.zeros((2, 3)), 0.0, 1.0, np.zeros((0, 3)), np.zeros((0, 5))
                           ).tolist() == [np.inf, np.inf]


def test_swept_separation_of_a_head_on_pass():
    p0 = np.array([[-10.0, 1.0, 0.0], [10.0, -1.0, 0.0]])
    p1 = np.array([[10.0, 1.0, 0.0], [-10.0, -1.0, 0.0]])
    d = swept_separation(p0, p1)
    assert d[0, 1] == d[1, 0] == pytest.approx(2.0) and np.isinf(d[0, 0])


def _rec(paths, status):
    """A recorded RF flight: positions (steps, Q, 3) and statuses (steps, Q)."""
    rec = np.zeros(paths.shape[:2] + (REC,))
    rec[:, :, 0:3] = paths
    rec[:, :, 9] = status
    return rec


def test_swept_safety_sees_what_the_samples_miss_and_keeps_the_pad():
    depot = np.zeros(3)
    # two UAVs far from the depot cross head-on between two samples: 40 m apart at both samples, 2 m in between
    a = np.array([[100.0, 1.0, 0.0], [100.0, 1.0, 0.0], [120.0, 1.0, 0.0]])
    b = np.array([[140.0, -1.0, 0.0], [140.0, -1.0, 0.0], [100.0, -1.0, 0.0]])
    status = np.ones((3, 2))
    status[0] = 0                                   # waiting at step 0 (the depot is where a first step starts)
    rec = _rec(np.stack([a, b], axis=1), status)
    sep, clear = swept_safety(rec, depot, np.zeros((0, 3)), np.zeros((0, 5)), 0.25, 30.0)
    assert sep == pytest.approx(2.0) and np.isinf(clear)
    # the same crossing inside the depot pad is exempt
    sep, _ = swept_safety(rec, depot, np.zeros((0, 3)), np.zeros((0, 5)), 0.25, 500.0)
    assert np.isinf(sep)
    # ... and a UAV that does not fly in a step (status != 1) does not count
    rec[:, 1, 9] = 2
    sep, _ = swept_safety(rec, depot, np.zeros((0, 3)), np.zeros((0, 5)), 0.25, 30.0)
    assert np.isinf(sep)


# Mission 98 of the default run (train split, 11 targets): the expert's chosen RF flight came within 9.33 m of the
# moving obstacle's boundary (d_min_obs = 10 m). The GA's plan is sensitive to the last bits: full precision.
M98 = MissionInstance(
    depot=[500.0, 500.0, 200.0], n_uavs=8, altitude=200.0, mission_id=98,
    targets=[[810.6653742675832, 532.5496268777212], [347.87694337223894, 162.65817862512046],
             [866.4189415497314, 416.92489343844244], [220.70863167915923, 519.7484331259791],
             [736.0330559337704, 60.51182654410114], [346.93344880538245, 365.25221576140666],
             [391.22703924014036, 717.0148036919962], [470.89823055099765, 561.1935987070815],
             [173.9926423921271, 756.3048331645905], [601.342518602594, 646.5426792355253],
             [785.6040394692021, 506.15695435945327]],
    static_obstacles=[[806.7591852918456, 128.8243844175709, 56.08519279580647],
                      [469.63915825360795, 810.0675112376923, 56.53254777846024],
                      [320.09590415343285, 442.05911315900835, 56.67083958851338]],
    dynamic_obstacles=[[891.2856425695749, 147.36634347005796, 15.0, -2.343638897692455, -1.8727938266725719]])
SEED = 2007560480      # mission_seed(expert.seed = 7, 98): the stage's rng of this mission


def test_an_unsafe_flight_is_repaired_and_the_repair_is_recorded():
    cfg = ExpertConfig()
    raw = ExpertPlanner(dataclasses.replace(cfg, repair=False)).solve(M98, np.random.default_rng(SEED))
    assert raw.costs.min_obs_clear < M98.d_min_obs and raw.costs.safety == "ok"    # unchecked: the old behaviour
    plan = ExpertPlanner(cfg).solve(M98, np.random.default_rng(SEED))
    c = plan.costs
    assert c.safety == "repaired" and c.repair != ""
    assert c.min_obs_clear >= M98.d_min_obs and c.min_sep >= M98.d_min and c.n_flagged == 0
    # the same flight, recorded: every table row is there, with the repair in the costs row
    t = plan_tables(98, plan, 2.0)
    assert t["plans"].height == M98.n_targets and t["trajectories"].height > 0
    assert t["costs"].select("safety", "repair").row(0) == ("repaired", c.repair)


def test_a_mission_without_a_safe_flight_is_rejected_and_is_no_demonstration():
    # an obstacle of radius 2 km sweeps the whole area at 30 m/s: no flight keeps 10 m of clearance
    inst = MissionInstance(depot=[0, 0, 50], targets=[[400, 0, 50], [-400, 0, 50], [0, 400, 50]], n_uavs=2,
                           altitude=50, dynamic_obstacles=[[-3000.0, 0.0, 2000.0, 30.0, 0.0]])
    cfg = ExpertConfig(generations=10, patience=3)
    plan = ExpertPlanner(cfg).solve(inst, np.random.default_rng(0))
    assert plan.costs.safety == "rejected" and plan.costs.min_obs_clear < inst.d_min_obs
    t = plan_tables(0, plan, 2.0)
    assert t["plans"].height == 0 and t["trajectories"].height == 0 and t["costs"]["safety"].to_list() == ["rejected"]
    kept = plan_tables(0, plan, 2.0, keep_rejected=True)           # a test mission: the baseline, as it flew
    assert kept["plans"].height == 3 and kept["trajectories"].height > 0
