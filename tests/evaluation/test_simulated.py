"""The simulated evaluation on missions the expert solved: every planner, plan level, new targets and the
closed loop; tables valid and identical whatever the number of workers; headline and per-N summaries."""

from __future__ import annotations

import dataclasses

import numpy as np
import polars as pl
import pytest

from pipeline.baselines.solvers import KnownPlan
from pipeline.control.simulator import SimConfig
from pipeline.errors import SchemaError
from pipeline.evaluation.simulated import EvaluationConfig, PlannerSet, evaluate, logged_missions, pick_closed_loop
from pipeline.evaluation.summary import (
    PLOT_METRICS,
    ROW_KEYS,
    Headline,
    by_n,
    efficiency,
    headline,
    latency_summary,
    metric_files,
    planner_row,
    plot_tables,
    safety,
    upper_bound,
    with_ratios,
)
from pipeline.expert.config import ExpertConfig
from pipeline.inference import PlannerConfig
from pipeline.schemas import validate

ECFG = ExpertConfig(generations=25, patience=6, time_budget_s=2.0)


@pytest.fixture(scope="module")
def evaluated(small_world, small_paths):
    wm_dir, q_path, routes = small_paths
    missions = small_world[1][:6]
    known = {m.mission_id: KnownPlan(routes[m.mission_id], m.n_targets, 0.1) for m in missions}
    pset = PlannerSet(str(wm_dir), str(q_path), PlannerConfig(), ECFG, SimConfig(), 5, known)
    cfg = EvaluationConfig(
        n_missions=6,
        closed_loop=2,
        closed_loop_proposed=3,
        new_target_share=0.5,
        pyvrp_iterations=100,
        ortools_solutions=5,
        n_jobs=1,
        log_missions=1,
        chunk_size=3,
    )
    return evaluate(missions, pset, cfg), pset, cfg, missions


def test_tables_are_complete_and_valid(evaluated):
    out, _, cfg, missions = evaluated
    plans, flights = out.plans, out.flights
    validate(plans.to_arrow(), "sim_runs")
    validate(flights.to_arrow(), "sim_flights")
    validate(out.timings.to_arrow(), "sim_timings")
    validate(out.logs.to_arrow(), "sim_log")
    assert plans.filter(pl.col("phase") == "plan").height == 6 * len(cfg.planners)
    assert plans.filter(pl.col("phase") == "new_target").height == 3 * len(cfg.planners)
    shared = flights.filter(pl.col("shared"))
    assert shared.height == 2 * (len(cfg.planners) + len(cfg.filters) - 1)
    # the proposed planner's safety sample: one more mission, with every filter, and no baseline on it
    extra = flights.filter(~pl.col("shared"))
    assert extra["planner"].unique().to_list() == ["proposed"] and extra.height == len(cfg.filters)
    assert extra["mission_id"].n_unique() == 1 and extra["mission_id"][0] not in shared["mission_id"].to_list()
    assert (flights["sep_violated"] == (flights["min_sep"] < 20.0)).all()
    assert (flights["obs_entered"] == (flights["min_obs_clear"] < 10.0)).all()
    eff = efficiency(shared)
    g = shared.filter(pl.col("planner") == "ga_rf")
    assert eff["planners"]["ga_rf/ekf"]["ratio"] == pytest.approx((g["makespan"] / g["nominal_s"]).mean())
    assert set(eff["by_n"]) <= {"10", "20", "30", "40", "50"}
    # the phases partition the airborne time; a UAV hovers service_s (8 s) at each target it visits
    n_vis = shared["n_targets"] + shared["new_target"].cast(pl.Int32)
    assert ((shared["t_hover"] - 8.0 * n_vis).abs() <= 0.5 * n_vis).all()
    assert (shared["t_cruise"] > 0).all() and (shared["v_cruise"] > 5.0).all()
    sf = safety(flights)
    assert sf["proposed/ekf"]["flights"] == 3 and sf["ga_rf/ekf"]["flights"] == 2
    assert sf["proposed/ekf"]["separation_violation_ub95"] == pytest.approx(
        upper_bound(sf["proposed/ekf"]["separation_violations"], 3))
    exp = plans.filter((pl.col("planner") == "ga_rf") & (pl.col("phase") == "plan"))
    assert np.allclose(exp["division_ari"], 1.0) and np.allclose(exp["order_tau"], 1.0)  # the expert vs itself
    assert (flights["n_flagged"] == 0).all() and (flights["inside_obstacle_s"] == 0).all()
    new = plans.filter(pl.col("phase") == "new_target")
    assert (
        new["n_targets"]
        == new["mission_id"].map_elements(
            lambda i: next(m.n_targets for m in missions if m.mission_id == i), return_dtype=pl.Int64
        )
        + 1
    ).all()


def test_results_do_not_depend_on_the_number_of_workers(evaluated):
    out, pset, cfg, missions = evaluated
    out2 = evaluate(missions, pset, dataclasses.replace(cfg, n_jobs=2), progress=False)
    assert out2.plans.equals(out.plans) and out2.flights.equals(out.flights)
    assert out2.logs.equals(out.logs)


def test_results_do_not_depend_on_the_dask_backend(evaluated):
    """issue 11 §2: the Dask backend (a LocalCluster) gives the serial run's tables exactly."""
    pytest.importorskip("distributed")
    out, pset, cfg, missions = evaluated
    out2 = evaluate(missions, pset, dataclasses.replace(cfg, n_jobs=2, backend="dask", chunk_size=3), progress=False)
    assert out2.plans.equals(out.plans) and out2.flights.equals(out.flights)
    assert out2.logs.equals(out.logs)


def test_summaries(evaluated):
    out, _, cfg, _ = evaluated
    head = headline(out.plans, out.flights)
    assert head.missions == 6 and 0.5 < head.cost_vs_ga_rf < 2.0
    js = head.to_json()
    assert all(np.isfinite(v) for v in js.values()) and list(js) == sorted(js)
    assert Headline.from_json(js) == head                 # what the report reads back is what was written
    with pytest.raises(SchemaError, match="headline.json: unknown headline key 'cost_vs_expert'"):
        Headline.from_json({**js, "cost_vs_expert": 1.0})
    lat = latency_summary(out.timings)
    assert set(lat) == {f"{p}_{ph}_ms" for p in cfg.planners for ph in ("plan", "new_target")}
    r = with_ratios(out.plans.filter(pl.col("phase") == "plan"))
    assert np.allclose(r.filter(pl.col("planner") == "ga_rf")["objective_ratio"].to_numpy(), 1.0)
    tables = plot_tables(out.plans, out.flights, out.timings, cfg.filters[0])
    assert tables["timings"]["n_targets"].null_count() == 0 and tables["timings"].height == 6 * len(cfg.planners)
    for name, (table, col, _) in PLOT_METRICS.items():
        t = by_n(tables[table], col, cfg.planners)
        assert t.height >= 1 and set(cfg.planners) <= set(t.columns)
        assert all(t[p].null_count() == 0 for p in cfg.planners), name
    # one metrics row per planner (and per extra filter), the same keys in every row
    files = metric_files(cfg.planners, cfg.filters)
    assert len({f for _, f, _ in files}) == len(cfg.planners) + len(cfg.filters) - 1
    rows = [planner_row(out.plans, out.flights, p, f) for p, _, f in files]
    assert all(tuple(r) == ROW_KEYS for r in rows)
    expert = rows[[p for p, _, _ in files].index("ga_rf")]
    assert expert["cost_vs_expert"] == 1.0 and expert["division_ari"] == 1.0
    assert not any(k.endswith("_ms") for k in ROW_KEYS)  # declared metrics carry no wall-clock numbers


def test_closed_loop_subset_spreads_over_n(small_world):
    ms = small_world[1]
    picked = pick_closed_loop(ms, 6)
    assert len(picked) == 6 and len(set(picked)) == 6
    ns = {m.mission_id: m.n_targets for m in ms}
    logged = logged_missions(ms, set(picked), 2)
    assert ns[logged[0]] == max(ns[i] for i in picked)


def test_the_reports_closest_approach_decision_has_its_candidates_built(evaluated, small_paths):
    """Fig. 4's motion panel: the decision rebuilt from a flight log, its candidate table with every column built
    (the words and posterior masses are computed on first read)."""
    from pipeline.inference import Planner
    from pipeline.reports.sim_report import closest_approach_decision
    from pipeline.worldmodel import WorldModel

    out, _, _, missions = evaluated
    planner = Planner(WorldModel.load(small_paths[0]), PlannerConfig(), ExpertConfig())
    flown = out.logs.filter(pl.col("planner").str.starts_with("proposed"))
    m = next(m for m in missions if m.mission_id in set(flown["mission_id"].to_list()) and
             len(m.static_obstacles) + len(m.dynamic_obstacles))
    table, title = closest_approach_decision(planner, planner.plan(m), m,
                                             flown.filter(pl.col("mission_id") == m.mission_id))
    assert table is not None and table.height and "from an obstacle" in title
    assert table["word"].dtype == pl.Utf8 and set(table["word"]) <= set(planner.motion.words)
    assert table["q_map"].dtype == pl.Float64 and table["q_map"].is_between(0, 1).all()


def test_upper_bound_is_clopper_pearson():
    assert upper_bound(0, 200) == pytest.approx(1 - 0.05 ** (1 / 200))          # 1.49 %: the "rule of three" / n
    assert upper_bound(0, 400) == pytest.approx(1 - 0.05 ** (1 / 400))
    assert upper_bound(5, 5) == 1.0 and upper_bound(0, 0) is None
    # k events: the rate p at which P(X <= k) = 5 %, X ~ Binomial(n, p)
    from scipy.stats import binom
    ub = upper_bound(3, 100)
    assert binom.cdf(3, 100, ub) == pytest.approx(0.05, abs=1e-9)
