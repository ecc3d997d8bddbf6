"""The attribution (stage `ablations`): variants are config changes, the learning curve's subsets are nested, and
the decision shares count what decided each level of real plans of the real planner on a small world model."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.evaluation import ablations as A
from pipeline.expert.config import ExpertConfig
from pipeline.inference import Planner, PlannerConfig

ECFG = ExpertConfig(generations=25, patience=6, time_budget_s=2.0)


def test_apply_changes_reaches_every_level_and_refuses_unknown_keys():
    base = PlannerConfig()
    c = A.apply_changes(base, {"rule": "free_energy", "*.delta_tie": 0.3, "mission.n_sweeps": 0})
    assert c.rule == "free_energy" and c.mission.n_sweeps == 0
    assert (c.mission.delta_tie, c.route.delta_tie, c.motion.delta_tie) == (0.3, 0.3, 0.3)
    assert base.mission.n_sweeps == 8                                    # frozen: the base is untouched
    with pytest.raises(KeyError, match="colour"):
        A.apply_changes(base, {"route.colour": 1})


def test_nested_subsets_are_prefixes_of_one_permutation():
    ids = np.arange(1000, 1400)
    s = A.nested_subsets(ids, (0.01, 0.05, 0.2), seed=3)
    assert [len(s[f]) for f in (0.01, 0.05, 0.2)] == [4, 20, 80]
    assert set(s[0.01]) <= set(s[0.05]) <= set(s[0.2]) <= set(ids.tolist())
    assert np.array_equal(A.nested_subsets(ids, (0.05,), seed=3)[0.05], s[0.05])       # same seed, same subset
    assert not np.array_equal(A.nested_subsets(ids, (0.05,), seed=4)[0.05], s[0.05])
    assert len(A.nested_subsets(ids[:10], (0.01,), seed=0)[0.01]) == 1                  # at least one mission


def test_variants_equal_to_the_default_are_planned_once():
    variants = A.default_variants((0.05,))
    runs = A.unique_runs(variants, PlannerConfig())
    assert PlannerConfig().rule == "delta" and runs["paper_rule"] == "default" and runs["calib_route"] == "default"
    assert runs["free_energy"] == "free_energy" and runs["share_0.05"] == "share_0.05"
    names = [v.name for v in variants]
    assert len(set(names)) == len(names)
    # with a band rule as the default, the paper's rule is a row of its own
    band = A.apply_changes(PlannerConfig(), {"rule": "free_energy", "mission.delta_tie": 1.0})
    assert A.unique_runs(variants, band)["paper_rule"] == "paper_rule"


@pytest.fixture(scope="module")
def planned(small_world, small_paths):
    wm, missions, out = small_world
    wm_dir, _, routes = small_paths
    from pipeline.expert.objective import plan_objective

    ms = missions[:8]
    expert = {m.mission_id: plan_objective(m, routes[m.mission_id], ECFG) for m in ms}
    variants = {v.name: v for v in A.default_variants(())}
    spec = A.AblationSpec({"full": str(wm_dir)}, PlannerConfig(), ECFG, expert, variants, 0.05)
    res = {name: A.run_chunk([(name, m) for m in ms], spec)[0]
           for name in ("default", "cost_band", "model_only", "generic_only")}
    return res, ms


def test_decision_shares_count_what_decided(planned):
    res, ms = planned
    for _name, rows in res.items():
        for r, m in zip(rows, ms):
            assert r["mission_id"] == m.mission_id and r["mission_n"] == 1
            assert r["route_n"] == r["n_uavs"] and r["motion_n"] == r["n_uavs"]
            assert r["cost_vs_expert"] > 0.95 and np.isfinite(r["objective"])
    d = res["default"]
    # the paper's rule with a 0.05-nat tolerance: the executed candidate always holds the least Δ
    assert all(r["mission_argmin"] == 1 and r["route_argmin"] == r["route_n"] for r in d)
    assert all(r["mission_model"] == 1 for r in res["model_only"])            # no sweeps: every allocation learned
    assert all(r["mission_model"] == 0 for r in res["generic_only"])          # no phrases or covers: sweeps only
    # the cost band (Δ + surprise, 1-nat mission band broken by cost) lets cost pick inside the band
    band = res["cost_band"]
    assert sum(r["mission_tie"] for r in band) > sum(r["mission_tie"] for r in d)


def test_decision_stats_on_a_hand_made_decision():
    """Two route decisions: UAV 0 executes its least-Δ candidate, UAV 1 a candidate 0.5 nats above it that the
    cost tie-break picked; the mission decision's Δ is flat (all within 0.05 nats)."""
    from pipeline.control.decision import LevelRecord

    mission = {"delta": np.array([1.0, 1.02, 1.04]), "score": np.array([1.0, 1.02, 1.04]),
               "selected": np.array([False, True, False]), "source": ["sweep:0", "phrase:3@1", "cover:0@0"]}
    route = [{"delta": np.array([2.0, 3.0]), "score": np.array([2.0, 3.0]), "selected": np.array([True, False])},
             {"delta": np.array([1.0, 1.5]), "score": np.array([1.0, 1.5]), "selected": np.array([False, True])}]
    d = type("D", (), {})()
    d.records = {"mission": LevelRecord("mission", mission, 1.02, 0.0), "route": LevelRecord("route", route, 0.0, 0.0),
                 "motion": LevelRecord("motion", [], float("nan"), float("nan"))}
    st = A.decision_stats(d, 0.05)
    assert (st["mission_n"], st["mission_argmin"], st["mission_tie"], st["mission_flat"]) == (1, 1, 1, 1)
    assert (st["route_n"], st["route_argmin"], st["route_tie"], st["route_flat"]) == (2, 1, 1, 0)
    assert st["mission_model"] == 1 and st["motion_n"] == 0


def test_flat_world_model_plans_without_the_frequencies(small_wm, small_world):
    """The no-learning floor plans every target once; its candidate words are not the fitted model's most
    frequent ones (the ids were renumbered in word order)."""
    flat = Planner(small_wm.flattened("dictionary"), PlannerConfig())
    full = Planner(small_wm, PlannerConfig())
    m = small_world[1][0]
    a, b = flat.plan(m), full.plan(m)
    for d in (a, b):
        assert sorted(t for r in d.routes for t in r) == list(range(1, m.n_targets + 1))
    src = lambda d: set(d.records["mission"].candidates["source"].to_list())   # noqa: E731
    assert src(a) != src(b)
    assert dataclasses.replace(PlannerConfig()).rule_text().startswith("argmin Δ (the paper's rule)")


def test_model_only_falls_back_to_one_sweep_where_the_model_has_no_allocation(small_wm):
    """A context no demonstration covers (the small model saw N ≤ 22; this mission has 48 targets) offers no phrase
    or cover: with the sweeps off, one sweep per swarm size still gives a plan — counted as a sweep, not the model."""
    from pipeline.scenarios import ScenarioConfig, generate_missions

    m = generate_missions(ScenarioConfig(n_train=1, n_test=0, n_min=48, n_max=48, n_uavs=4),
                          np.random.default_rng(3))[0]
    cfg = A.apply_changes(PlannerConfig(), A.MODEL_ONLY)
    d = Planner(small_wm, cfg).plan(m)
    assert sorted(t for r in d.routes for t in r) == list(range(1, m.n_targets + 1))
    src = d.records["mission"].candidates["source"].to_list()
    assert set(src) == {"sweep:0"} and A.decision_stats(d, 0.05)["mission_model"] == 0
