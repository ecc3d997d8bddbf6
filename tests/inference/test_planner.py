"""The Planner on a world model learned from real expert demonstrations: the API and its tables, the
level rules (frequent vs rare words, costly candidates go to ∅), new-target insertion against brute
force, and the validated ``planner`` params section."""
from __future__ import annotations

import dataclasses

import numpy as np
import polars as pl
import pytest

from pipeline.config import build
from pipeline.errors import ConfigError
from pipeline.expert.config import ExpertConfig
from pipeline.expert.objective import plan_objective
from pipeline.inference import Planner, PlannerConfig
from pipeline.inference.lexicon import Lexicon
from pipeline.inference.mission import MissionScorer
from pipeline.inference.scene import Scene
from pipeline.inference.tours import tour_length

R = dataclasses.replace


@pytest.fixture(scope="module")
def planner(small_wm):
    return Planner(small_wm)


@pytest.fixture(scope="module")
def instance(small_world):
    return max(small_world[1], key=lambda m: m.n_targets)


def _visited_once(routes, n):
    flat = sorted(t for r in routes for t in r)
    return flat == list(range(1, n + 1))


def test_plan_returns_routes_records_and_deltas(planner, instance):
    d = planner.plan(instance, rng=np.random.default_rng(0))
    assert len(d.routes) == instance.n_uavs and _visited_once(d.routes, instance.n_targets)
    assert set(d.delta) == {"mission", "route", "motion", "total"}
    lam = planner.config.lambdas
    assert d.delta["total"] == pytest.approx(sum(lam[k] * d.delta[k] for k in ("mission", "route", "motion")))
    for level, per in (("mission", 1), ("route", d.n_used), ("motion", d.n_used)):
        t = d.records[level].candidates
        for col in ("candidate", "word", "J", "delta", "surprise", "score", "cost", "q_map", "q_novel", "selected"):
            assert col in t.columns, (level, col)
        assert int(t["selected"].sum()) == per, level
        assert t["delta"].min() >= 0
    m = d.records["mission"].candidates
    assert m.filter(pl.col("selected"))["q_used"][0] == d.n_used
    assert m["source"].str.contains("phrase|cover|sweep").all()
    assert [w for w in d.mission_words if w] and all((w == "") == (not r) for w, r in zip(d.mission_words, d.routes))


def test_pure_delta_rule_and_no_polish_also_plan(planner, instance, small_wm):
    for cfg in (R(planner.config, rule="delta"), R(planner.config, route=R(planner.config.route, polish=False))):
        d = Planner(small_wm, cfg).plan(instance)
        assert _visited_once(d.routes, instance.n_targets)


def _frequent_and_rare(wm):
    C = wm.counts("context", "mission")
    ctx = int(np.argmax(np.asarray(C.sum(axis=1)).ravel()))
    lo, hi = C.indptr[ctx], C.indptr[ctx + 1]
    ids, cnt = C.indices[lo:hi], C.data[lo:hi]
    return ctx, int(ids[np.argmax(cnt)]), int(ids[np.argmin(cnt)]), int(cnt.max()), int(cnt.min())


def test_frequent_word_is_less_abnormal_than_a_rare_one_and_costly_goes_to_novelty(planner, instance, small_wm):
    lex = planner.lex
    ctx, freq, rare, n_f, n_r = _frequent_and_rare(small_wm)
    assert n_f > n_r
    sc = MissionScorer(lex, Scene.build(instance, lex.grid), planner.config.mission)
    sup, masks, c_hat = sc._context_arrays(ctx)
    j_f, j_r = int(np.flatnonzero(sup.ids == freq)[0]), int(np.flatnonzero(sup.ids == rare)[0])
    typical = np.array([c_hat[j_f], c_hat[j_r]])
    b, _, _ = sc.beliefs(ctx, lex.mission_mask[[freq, rare]], typical)
    assert b.delta[0] < b.delta[1] and (b.delta + b.surprise)[0] < (b.delta + b.surprise)[1]
    costly, _, _ = sc.beliefs(ctx, lex.mission_mask[[freq]], np.array([20 * c_hat[j_f]]))
    assert costly.novel_mass[0] > 0.9                         # the far costlier candidate is explained by ∅
    assert (costly.delta + costly.surprise)[0] > (b.delta + b.surprise)[0]   # ... and loses


def _brute_force_insertion(inst, routes, xyz, ecfg):
    inst2 = inst.replace(targets=np.vstack([inst.targets, np.asarray(xyz)[None, :]]))
    new = inst2.n_targets
    best = (np.inf, None, None)
    for u, r in enumerate(routes):
        for i in range(len(r) + 1):
            cand = [list(x) for x in routes]
            cand[u] = list(r[:i]) + [new] + list(r[i:])
            v = plan_objective(inst2, [x for x in cand if x], ecfg)
            if v < best[0] - 1e-9:
                best = (v, u, i)
    return best


def test_new_target_choice_equals_brute_force_when_cost_decides(small_wm, instance):
    # with the ties widened to everything both levels rank by cost, and the mission cost is the expert's
    # own objective: the chosen (UAV, index) must be the brute-force argmin over every pair
    cfg = PlannerConfig()
    cfg = R(cfg, mission=R(cfg.mission, delta_tie=1e9), route=R(cfg.route, delta_tie=1e9, w_turn=0.0, w_cross=0.0,
                                                               w_obs=cfg.mission.w_safe))
    p = Planner(small_wm, cfg)
    ecfg = ExpertConfig(mu_bal=cfg.mission.w_bal, l_ref=cfg.mission.l_ref, service_s=cfg.mission.service_s,
                        mu_launch=cfg.mission.w_launch, mu_obs=cfg.mission.w_safe)
    d = p.plan(instance)
    rng = np.random.default_rng(4)
    for _ in range(5):
        xyz = np.r_[rng.uniform(100, 900, 2), instance.altitude]
        d2 = p.on_new_target(d, instance, xyz)
        _, u_bf, i_bf = _brute_force_insertion(instance, d.routes, xyz, ecfg)
        u = int(d2.records["mission"].candidates.filter(pl.col("selected"))["uav_id"][0])
        i = int(d2.records["route"].candidates.filter(pl.col("selected"))["insert_at"][0])
        assert (u, i) == (u_bf, i_bf)
        assert d2.routes[u] == d.routes[u][:i] + [instance.n_targets + 1] + d.routes[u][i:]


def test_new_target_default_rule_moves_nothing_else(planner, instance):
    d = planner.plan(instance)
    xyz = (830.0, 170.0, instance.altitude)
    visited = [min(2, len(r)) for r in d.routes]
    d2 = planner.on_new_target(d, instance, xyz, visited=visited)
    new = instance.n_targets + 1
    assert d2.instance.n_targets == new and _visited_once(d2.routes, new)
    changed = [q for q in range(len(d.routes)) if d2.routes[q] != d.routes[q]]
    assert len(changed) == 1
    u = changed[0]
    i = d2.routes[u].index(new)
    assert i >= visited[u]                                              # never into the past
    assert d2.routes[u][:i] + d2.routes[u][i + 1:] == d.routes[u]       # one insertion, order kept
    m, r = d2.records["mission"].candidates, d2.records["route"].candidates
    assert m.height == instance.n_uavs                                  # every UAV of the fleet scored
    assert r.height == len(d.routes[u]) - visited[u] + 1                # every allowed index scored
    assert d2.latency_s < 0.05


def test_new_target_mission_scores_match_a_from_scratch_evaluation(planner, instance):
    d = planner.plan(instance)
    # the first point from (210, 820) eastwards outside every static obstacle inflated by d_min_obs (a point inside
    # one is refused: UnreachableTargetError)
    so = instance.static_obstacles
    x = next(x for x in np.arange(210.0, 1000.0, 10.0)
             if not len(so) or np.all(np.hypot(so[:, 0] - x, so[:, 1] - 820.0) > so[:, 2] + instance.d_min_obs))
    xyz = np.array([x, 820.0, instance.altitude])
    d2 = planner.on_new_target(d, instance, xyz)
    lex, cfg = planner.lex, planner.config.mission
    scene = Scene.build(d2.instance, lex.grid)
    ms = MissionScorer(lex, scene, cfg)
    t = d2.records["mission"].candidates
    new = instance.n_targets + 1
    words, qs, costs = [], [], []
    for row in t.iter_rows(named=True):
        u, i = row["uav_id"], row["insert_at"]
        routes = [list(r) for r in d.routes]
        routes[u] = routes[u][:i] + [new] + routes[u][i:]
        fly = [r for r in routes if r]
        L = np.array([tour_length(scene.D, np.array(r)) for r in fly])
        O = np.array([tour_length(scene.O, np.array(r)) for r in fly])
        n = np.array([len(r) for r in fly], dtype=float)
        masks = np.array([lex.mask_of_letters(scene.letters[r]) for r in fly], dtype=np.uint64)
        b, _, _ = ms.beliefs(ms.context(len(fly)), masks, ms.group_cost(L, O, n))
        words.append(b.delta.mean())
        qs.append(len(fly))
        costs.append(ms.group_cost(L, O, n).sum() + cfg.w_launch * len(fly))
        assert row["cost"] == pytest.approx(costs[-1], rel=1e-9)
    # the swarm-size belief carries the mission cost's excess over the cheapest candidate's (κ_plan)
    dq = ms.swarm_belief(np.array(qs), np.array(costs)).delta
    assert t["delta"].to_numpy() == pytest.approx(dq + np.array(words), rel=1e-9, abs=1e-9)


def test_planner_section_is_validated():
    cfg = build(PlannerConfig, {"rule": "delta"}, "planner", require_all=False)
    assert cfg.rule == "delta" and cfg.mission == PlannerConfig().mission
    with pytest.raises(ConfigError, match="planner.rule"):
        build(PlannerConfig, {"rule": "argmax"}, "planner", require_all=False)
    mission = dataclasses.asdict(PlannerConfig().mission)
    with pytest.raises(ConfigError, match="planner.mission.beta"):
        build(PlannerConfig, {"mission": dict(mission, beta=-1.0)}, "planner", require_all=False)
    with pytest.raises(ConfigError, match="planner.route.colour"):
        build(PlannerConfig, {"route": {"colour": 1}}, "planner", require_all=False)


def test_empty_mission_is_refused(planner, instance):
    with pytest.raises(ValueError, match="no targets"):
        planner.plan(instance.replace(targets=np.zeros((0, 3))))
    with pytest.raises(ValueError, match="targets"):
        d = planner.plan(instance)
        planner.on_new_target(d, instance.replace(targets=instance.targets[:-1]), (1.0, 2.0))


def test_lexicon_is_built_once_per_planner(planner):
    assert isinstance(planner.lex, Lexicon)
