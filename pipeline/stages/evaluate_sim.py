"""Stage `evaluate_sim`: every planner on the same unseen test missions (plan level, new targets, closed loop).

Reads  the deps dvc.yaml declares for it: data/scenarios/*, data/demos/plans/ (the expert's test-split
       plans), models/worldmodel, models/qlearning/qtable.npz
Writes its declared outs: data/eval/{sim_runs,sim_flights,sim_logs}.parquet, reports/metrics/sim.json +
       sim_<planner>.json (one row per planner in `dvc metrics show`, the same keys),
       reports/eval/headline.json (the proposed planner against each baseline), reports/plots/<metric>.csv
       (per-N tables), reports/eval/summary.json (every metric by N and planner) -- all byte-reproducible;
       and, untracked, the measured latencies in reports/timings/ (eval_timings.parquet, latency.json,
       latency.csv; the GA-RF re-run latency is the expert stage's solve time from expert_solve.parquet)
"""

from __future__ import annotations

import dataclasses
import logging

import polars as pl

from pipeline.evaluation.simulated import PlannerSet, evaluate, known_plans
from pipeline.evaluation.summary import (
    LATENCY_PLOT,
    PLOT_METRICS,
    by_n,
    compare,
    efficiency,
    headline,
    latency_summary,
    metric_files,
    new_target_delta,
    planner_row,
    plot_tables,
    safety,
)
from pipeline.io import read_table, write_json, write_table, write_text
from pipeline.scenarios import missions_from_tables
from pipeline.stages.common import TIMINGS, progress_disabled, setup, stage_io


def main() -> None:
    p = setup("evaluate_sim", ("evaluate_sim", "planner", "simulation", "expert"))
    cfg = p.evaluate_sim
    io = stage_io("evaluate_sim")
    tabs = {n: read_table(io.dep(f"{n}.parquet"), n) for n in ("missions", "targets", "obstacles")}
    test = missions_from_tables(tabs["missions"], tabs["targets"], tabs["obstacles"], split="test")
    plans = read_table(io.dep("demos/plans"), "plans").filter(pl.col("planner") == "expert")
    solved = TIMINGS / "expert_solve.parquet"  # measured by the expert stage when it ran here (else NaN)
    solve = dict(read_table(solved, "timings").select("mission_id", "solve_s").iter_rows()) if solved.exists() else {}
    pset = PlannerSet(io.dep("models/worldmodel"), io.dep("qtable.npz"), p.planner, p.expert.planner, p.simulation,
                      p.expert.seed, known_plans(plans, test, solve))
    out = evaluate(test, pset, cfg, progress=not progress_disabled())
    write_table(out.plans, io.out("sim_runs.parquet"), "sim_runs")
    write_table(out.flights, io.out("sim_flights.parquet"), "sim_flights")
    every = out.flights                                   # with the proposed planner's larger safety sample
    out = dataclasses.replace(out, flights=every.filter(pl.col("shared")))   # the comparisons: same missions
    write_table(out.logs, io.out("sim_logs.parquet"), "sim_log")
    for name, path, filt in metric_files(cfg.planners, cfg.filters):
        write_json(planner_row(out.plans, out.flights, name, filt), io.out(path))
    write_json(headline(out.plans, out.flights).to_json(), io.out("eval/headline.json"))
    write_json({"planners": compare(out.plans, out.flights), "new_target": new_target_delta(out.plans, out.flights),
                "safety": safety(every), "efficiency": efficiency(out.flights)}, io.out("eval/compare.json"))
    tables = plot_tables(out.plans, out.flights, out.timings, cfg.filters[0])
    summary = {}
    for name, (table, column, label) in PLOT_METRICS.items():
        t = by_n(tables[table], column, cfg.planners)
        write_text(t.select("N", *cfg.planners).write_csv(), io.out(f"plots/{name}.csv"))
        summary[name] = {"label": label, "by_n": t.to_dicts()}
    write_json(summary, io.out("eval/summary.json"))
    # measured latencies: untracked (see pipeline.stages.common.TIMINGS)
    write_table(out.timings, TIMINGS / "eval_timings.parquet", "sim_timings")
    table, column, label = LATENCY_PLOT
    lat = by_n(tables[table], column, cfg.planners)
    write_json({**latency_summary(out.timings), "by_n": {"label": label, "by_n": lat.to_dicts()}},
               TIMINGS / "latency.json")
    write_text(lat.select("N", *cfg.planners).write_csv(), TIMINGS / "latency.csv")
    logging.info("headline: %s", headline(out.plans, out.flights))


if __name__ == "__main__":
    main()
