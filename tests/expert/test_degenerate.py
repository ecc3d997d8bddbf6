"""Degenerate instances give a valid plan or a clear ValueError, never NaN or a crash."""
import numpy as np
import pytest

from pipeline.expert import ExpertConfig, ExpertPlanner
from pipeline.scenarios import MissionInstance

CFG = ExpertConfig(generations=10, patience=3)


def _valid(plan, n):
    assert sorted(t for r in plan.routes for t in r) == list(range(1, n + 1))
    vals = [v for v in plan.costs.as_dict().values() if isinstance(v, float)]
    assert not any(np.isnan(v) for v in vals)
    assert not plan.flagged


def test_fewer_targets_than_uavs():
    inst = MissionInstance(depot=[0, 0, 50], targets=[[300, 0, 50], [0, 300, 50]], n_uavs=5, altitude=50)
    for objective in ("paper", "minsum", "minmax"):
        plan = ExpertPlanner(CFG.__class__(**{**CFG.__dict__, "objective": objective})).solve(
            inst, np.random.default_rng(0))
        _valid(plan, 2)
        assert len(plan.routes) == 5


def test_single_target():
    inst = MissionInstance(depot=[0, 0, 50], targets=[[200, 100, 50]], n_uavs=3, altitude=50)
    plan = ExpertPlanner(CFG).solve(inst, np.random.default_rng(0))
    _valid(plan, 1)
    assert plan.costs.j_dist == pytest.approx(2 * np.hypot(200, 100))


def test_target_on_the_depot():
    inst = MissionInstance(depot=[0, 0, 50], targets=[[0, 0, 50], [250, 0, 50], [0, 250, 50]], n_uavs=2, altitude=50)
    plan = ExpertPlanner(CFG).solve(inst, np.random.default_rng(0))
    _valid(plan, 3)


def test_target_inside_obstacle_is_a_clear_error():
    inst = MissionInstance(depot=[0, 0, 50], targets=[[300, 0, 50], [0, 300, 50]],
                           static_obstacles=[[300, 10, 40]], n_uavs=2, altitude=50)
    with pytest.raises(ValueError, match=r"target 1 .* obstacle 0"):
        ExpertPlanner(CFG).solve(inst, np.random.default_rng(0))


def test_no_targets_is_a_clear_error():
    inst = MissionInstance(depot=[0, 0, 50], targets=np.zeros((0, 3)), n_uavs=2)
    with pytest.raises(ValueError, match="no targets"):
        ExpertPlanner(CFG).solve(inst, np.random.default_rng(0))


def test_infeasible_capacity_is_a_clear_error():
    inst = MissionInstance(depot=[0, 0, 0], targets=np.random.default_rng(0).uniform(0, 100, (7, 3)), n_uavs=2)
    with pytest.raises(ValueError, match="capacity"):
        ExpertPlanner(ExpertConfig(objective="minsum", capacity=3, rf=False)).solve(inst, np.random.default_rng(0))


def test_nan_coordinates_rejected():
    with pytest.raises(ValueError, match="NaN"):
        MissionInstance(depot=[0, 0, 0], targets=[[np.nan, 0, 0]], n_uavs=1)
