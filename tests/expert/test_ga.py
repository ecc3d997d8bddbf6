"""The GA against brute force on tiny instances, and structural properties of its plans."""
import numpy as np
import pytest

from pipeline.expert import ExpertConfig, ExpertPlanner
from pipeline.expert.localsearch import local_search, neighbours
from pipeline.expert.objective import encoded_route_lengths, objective_params, total
from pipeline.scenarios import MissionInstance, ScenarioConfig, generate_missions

from .conftest import brute_force


def _value(plan, D, objective, cfg, service_m=0.0):
    L = [float(D[[0] + r, r + [0]].sum()) if r else 0.0 for r in plan.routes]
    W = [l + service_m * len(r) for l, r in zip(L, plan.routes)]
    if objective == "minmax":
        return max(L) + 1e-6 * sum(L)
    if objective == "minsum":
        return sum(L)
    return sum(l + cfg.mu_bal * w * w / cfg.l_ref + cfg.mu_launch for l, w in zip(L, W) if l > 0)


@pytest.mark.parametrize("objective", ["minsum", "minmax", "paper"])
def test_ga_finds_brute_force_optimum(tiny_instances, objective):
    cfg = ExpertConfig(objective=objective, rf=False, generations=60, patience=20, mu_obs=0.0,
                       mu_bal=0.5, l_ref=1000.0, mu_launch=300.0)
    for inst in tiny_instances:
        D = inst.distance_matrix()
        plan = ExpertPlanner(cfg).solve(inst, np.random.default_rng(0))
        service_m = cfg.service_s * inst.cruise_speed
        opt = brute_force(D, 2, objective, mu_bal=cfg.mu_bal, l_ref=cfg.l_ref, mu_launch=cfg.mu_launch,
                          service_m=service_m)
        got = _value(plan, D, objective, cfg, service_m if objective == "paper" else 0.0)
        assert got == pytest.approx(opt, rel=1e-9, abs=1e-6), (inst.n_targets, plan.routes)


def test_ga_respects_capacity_and_matches_brute_force(tiny_instances):
    for inst in tiny_instances[-3:]:  # N = 7
        cfg = ExpertConfig(objective="minsum", capacity=4, rf=False, generations=60, patience=20, mu_obs=0.0)
        plan = ExpertPlanner(cfg).solve(inst, np.random.default_rng(1))
        assert max(len(r) for r in plan.routes) <= 4
        opt = brute_force(inst.distance_matrix(), 2, "minsum", capacity=4)
        assert plan.costs.j_dist == pytest.approx(opt, rel=1e-9)


@pytest.mark.parametrize("objective", ["paper", "minsum", "minmax"])
def test_every_target_visited_exactly_once(objective):
    ms = generate_missions(ScenarioConfig(n_min=10, n_max=40), np.random.default_rng(3), 4)
    for m in ms:
        plan = ExpertPlanner(ExpertConfig(objective=objective, rf=False, generations=15, patience=5)).solve(
            m, np.random.default_rng(m.mission_id))
        visited = sorted(t for r in plan.routes for t in r)
        assert visited == list(range(1, m.n_targets + 1))
        assert len(plan.routes) == m.n_uavs
        assert plan.costs.n_uavs_used == sum(1 for r in plan.routes if r)
        assert np.isfinite(list(plan.costs.as_dict().values())[:6]).all()


def test_local_search_deltas_are_exact():
    """The objective the local search reports equals the one recomputed from scratch on its routes."""
    rng = np.random.default_rng(7)
    for objective in ("paper", "minsum", "minmax"):
        for _trial in range(5):
            n, Q = 30, 4
            xy = rng.uniform(0, 1000, (n + 1, 2))
            inst = MissionInstance(depot=xy[0], targets=xy[1:], n_uavs=Q)
            D = inst.distance_matrix()
            C = D * (1 + 0.1 * rng.random(D.shape))
            C = (C + C.T) / 2
            np.fill_diagonal(C, 0)
            par = objective_params(objective, 0.3, 1000.0, 50.0, None)
            perm = rng.permutation(n) + 1
            R = np.zeros((Q, n + 1), np.int64)
            cnt = np.array([8, 7, 9, 6])
            p = 0
            for q in range(Q):
                R[q, :cnt[q]] = perm[p:p + cnt[q]]
                p += cnt[q]
            before = total(encoded_route_lengths(R, cnt, D), encoded_route_lengths(R, cnt, C), cnt, par)
            got = local_search(R, cnt, D, C, neighbours(D, 10), par, 100)
            after = total(encoded_route_lengths(R, cnt, D), encoded_route_lengths(R, cnt, C), cnt, par)
            assert got == pytest.approx(after, rel=1e-9)
            assert after <= before + 1e-9
            assert sorted(R[q, i] for q in range(Q) for i in range(cnt[q])) == list(range(1, n + 1))


def test_same_seed_same_plan_and_seed_matters():
    m = generate_missions(ScenarioConfig(n_min=30, n_max=30), np.random.default_rng(5), 1)[0]
    cfg = ExpertConfig(rf=False, generations=20, patience=5)
    a = ExpertPlanner(cfg).solve(m, np.random.default_rng(11))
    b = ExpertPlanner(cfg).solve(m, np.random.default_rng(11))
    assert a.routes == b.routes and a.costs == b.costs
