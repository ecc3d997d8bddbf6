"""Every claim's verdict is computed from its data: on inputs where all hold, changing one claim's input flips
that claim (and only that one's verdict changes); taking the input away makes it "not measurable"."""
from __future__ import annotations

import copy

import pytest

from pipeline.evaluation.claims import CLAIMS, N_PAPER, ClaimInputs, claims


def ci(m, h=0.01, n=100):
    return {"mean": m, "ci_lo": m - h, "ci_hi": m + h, "n": n}


def good() -> dict:
    """Inputs on which every claim holds."""
    P = {"proposed": {"division_ari": ci(0.8), "order_tau_undirected": ci(0.8), "distance": ci(5600.0, 50),
                      "n_uavs": ci(3.4), "objective_ratio": ci(1.02, 0.002)},
         "qlearning": {"division_ari": ci(0.3), "order_tau_undirected": ci(0.2), "distance": ci(6000.0, 50),
                       "n_uavs": ci(2.3), "objective_ratio": ci(1.39)},
         "insertion": {"objective_ratio": ci(1.07)}, "pyvrp": {"objective_ratio": ci(1.03, 0.002)},
         "ortools": {"objective_ratio": ci(1.38)},
         "proposed/ekf": {"heading_rate": ci(0.05, 0.002), "jerk": ci(0.5, 0.02), "makespan": ci(260.0, 5),
                          "rmse_est": ci(1.10, 0.01), "rmse_raw": ci(3.4)},
         "proposed/pf": {"rmse_est": ci(1.00, 0.01)},
         "qlearning/ekf": {"heading_rate": ci(0.09, 0.002), "jerk": ci(0.9, 0.02), "makespan": ci(420.0, 5)}}
    new = {"decision_before": ci(5.0), "decision_after": ci(6.0), "decision_rise": ci(1.0, 0.2),
           "flight_pre": ci(2.0), "flight_post": ci(3.0), "flight_late": ci(2.0), "flight_rise": ci(1.0, 0.2),
           "flight_settled": ci(0.0, 0.2)}
    by_n = [{"N": n, "proposed": q, "proposed_lo": q - 0.1, "proposed_hi": q + 0.1} for n, q in
            ((10, 2.0), (20, 2.8), (30, 3.5), (40, 4.1), (50, 4.6))]
    exps = [{"experiment_id": f"e{i}", "synthetic": True, "division": 1.0, "completion": 1.0, "route": r, "motion": m}
            for i, (r, m) in enumerate(((0.8, 0.3), (0.9, 0.35), (1.0, 0.4)))]
    return {
        "compare": {"planners": P, "new_target": new},
        "summary": {"swarm_size": {"by_n": by_n}},
        "headline": {"violation_free_share": 1.0, "min_separation_m": 21.0, "min_obstacle_clearance_m": 3.0},
        "ablations": {"rule": "argmin Δ", "equal_fleet": {
            "missions": 1000, "uavs_proposed": 3.4, "uavs_qlearning": 3.4, "completion_proposed": ci(210.0, 2),
            "completion_qlearning": ci(340.0, 5), "distance_proposed": ci(5600.0, 50),
            "distance_qlearning": ci(6700.0, 80)}},
        "belief": {"order": ["e0", "e1", "e2"], "headline": {"corrected_better_share": 1.0, "n_experiments_truth": 3,
                                                             "truth_corrected_error": 0.1, "truth_observed_error": 0.2,
                                                             "prior_error": 0.6, "forecast_error": 0.5}},
        "real": {"experiments": exps, "headline": {"unseen_completion": 1.0, "path_rmse_m": 0.2,
                                                   "path_rmse_cv_m": 0.3}},
        "latency": {"proposed_new_target_ms": 1.0, "ga_rf_new_target_ms": 70.0},
    }


def setp(d, path, value):
    *head, last = path
    for k in head:
        d = d[k]
    d[last] = value


# per claim: a change of its input that turns its verdict to "did not hold"
FLIPS = {
    "closer_to_expert": (("compare", "planners", "qlearning", "division_ari"), ci(0.85)),
    "smoother": (("compare", "planners", "qlearning/ekf", "jerk"), ci(0.4, 0.02)),
    "faster_shorter": (("compare", "planners", "qlearning/ekf", "makespan"), ci(250.0, 5)),
    "equal_fleet": (("ablations", "equal_fleet", "distance_qlearning"), ci(5650.0, 50)),
    "pf_better": (("compare", "planners", "proposed/pf", "rmse_est"), ci(1.2, 0.01)),
    "swarm_adapts": (("summary", "swarm_size", "by_n", 2, "proposed"), 1.5),
    "real_division_completion": (("real", "experiments", 1, "division"), 0.5),
    "real_improve": (("real", "experiments", 2, "motion"), 0.2),
    "delta_rises_settles": (("compare", "new_target", "decision_rise"), ci(-0.5, 0.1)),
    "belief_corrects": (("belief", "headline", "corrected_better_share"), 0.0),
    "forecast_beats_prior": (("belief", "headline", "forecast_error"), 0.7),
    "unseen_layouts": (("real", "headline", "unseen_completion"), 0.5),
    "path_prediction": (("real", "headline", "path_rmse_m"), 0.4),
    "cost_within": (("compare", "planners", "proposed", "objective_ratio"), ci(1.06)),
    "collision_free": (("headline", "violation_free_share"), 0.98),
    "new_target_fast": (("latency", "proposed_new_target_ms"), 90.0),
    "cheaper_than_insertion": (("compare", "planners", "insertion", "objective_ratio"), ci(1.0, 0.002)),
    "cheaper_than_pyvrp": (("compare", "planners", "pyvrp", "objective_ratio"), ci(1.01, 0.002)),
    "cheaper_than_ortools": (("compare", "planners", "ortools", "objective_ratio"), ci(1.0, 0.002)),
}
# a second flip for the claims with two parts (each part alone must flip it)
SECOND = {
    "closer_to_expert": (("compare", "planners", "qlearning", "order_tau_undirected"), ci(0.9)),
    "smoother": (("compare", "planners", "qlearning/ekf", "heading_rate"), ci(0.01, 0.002)),
    "faster_shorter": (("compare", "planners", "qlearning", "distance"), ci(5000.0, 50)),
    "equal_fleet": (("ablations", "equal_fleet", "completion_qlearning"), ci(200.0, 5)),
    "real_division_completion": (("real", "experiments", 0, "completion"), 0.0),
    "real_improve": (("real", "experiments", 1, "route"), 0.7),
    "delta_rises_settles": (("compare", "new_target", "flight_settled"), ci(1.0, 0.2)),
    "swarm_adapts": (("summary", "swarm_size", "by_n", 4, "proposed_lo"), 1.5),
}
# what taking the input away does: the claim becomes "not measurable"
REMOVE = {
    "closer_to_expert": ("compare", "planners", "qlearning"), "smoother": ("compare", "planners", "qlearning/ekf"),
    "faster_shorter": ("compare", "planners", "qlearning/ekf"), "equal_fleet": ("ablations", "equal_fleet"),
    "pf_better": ("compare", "planners", "proposed/pf"), "swarm_adapts": ("summary", "swarm_size"),
    "real_division_completion": ("real", "experiments"), "real_improve": ("real", "experiments"),
    "delta_rises_settles": ("compare", "new_target"), "belief_corrects": ("belief", "headline"),
    "forecast_beats_prior": ("belief", "headline"), "unseen_layouts": ("real", "headline"),
    "path_prediction": ("real", "headline"), "cost_within": ("compare", "planners", "proposed"),
    "collision_free": ("headline",), "new_target_fast": ("latency",),
    "cheaper_than_insertion": ("compare", "planners", "insertion"), "cheaper_than_pyvrp": ("compare", "planners",
                                                                                           "pyvrp"),
    "cheaper_than_ortools": ("compare", "planners", "ortools"),
}
NAMES = [c.__name__ for c in CLAIMS]
SHARED = [{"cost_within", "cheaper_than_insertion", "cheaper_than_pyvrp", "cheaper_than_ortools"}]


def verdicts(d: dict) -> dict:
    return {n: c.held for n, c in zip(NAMES, claims(ClaimInputs(**d)))}


def test_every_claim_is_tested_and_holds_on_good_inputs():
    assert set(NAMES) == set(FLIPS) == set(REMOVE)
    v = verdicts(good())
    assert all(v.values()), {k: x for k, x in v.items() if not x}
    cs = claims(ClaimInputs(**good()))
    assert [c.beyond for c in cs] == [False] * N_PAPER + [True] * (len(cs) - N_PAPER)


@pytest.mark.parametrize("name", NAMES)
def test_flipping_a_claims_input_flips_only_its_verdict(name):
    for table in (FLIPS, SECOND):
        if name not in table:
            continue
        d = good()
        path, value = table[name]
        setp(d, path, copy.deepcopy(value))
        v = verdicts(d)
        assert v[name] is False, (name, path)
        others = {k for k, x in v.items() if k != name and x is not True}
        # claims that read the same number may move together; nothing else does
        shared = next((g for g in SHARED if name in g), set())
        assert others <= shared, others


@pytest.mark.parametrize("name", NAMES)
def test_a_claim_without_its_data_is_not_measurable(name):
    d = good()
    *head, last = REMOVE[name]
    node = d
    for k in head:
        node = node[k]
    node.pop(last)
    assert verdicts(d)[name] is None
