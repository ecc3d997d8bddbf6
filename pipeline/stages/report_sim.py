"""Stage `report_sim`: the simulated half of the report, drawn once per simulated result — one PNG per paper figure
of the simulated evaluation and the ablations (paper figure numbers, in their order of appearance) and their tables
and captions as ``reports/sections/sim.json`` (:func:`pipeline.reports.sim_report.sim_part`), which the `report` stage
assembles with the real flights. A dropped-in flight log does not re-run this stage.

Reads  the deps dvc.yaml declares for it: data/eval/{sim_runs,sim_flights,sim_logs}.parquet,
       reports/eval/{headline,summary,compare,ablations}.json, data/scenarios/*, data/demos/{plans,trajectories,costs}/,
       models/worldmodel (Figs. 4, 5–8 are decisions of the planner on a logged mission)
Writes its declared outs reports/figures/fig*.png and reports/sections/sim.json (byte-reproducible)
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import polars as pl

from pipeline.evaluation.summary import Headline
from pipeline.inference import Planner
from pipeline.io import read_table, scan_table, write_json
from pipeline.reports.report import input_hashes
from pipeline.reports.sim_report import SimReportInputs, metric_rows, sim_part
from pipeline.scenarios import missions_from_tables
from pipeline.stages.common import setup, stage_io
from pipeline.worldmodel import WorldModel


def main() -> None:
    p = setup("report_sim", ("evaluate_sim", "planner", "expert"))
    io = stage_io("report_sim")
    tabs = {n: read_table(io.dep(f"{n}.parquet"), n) for n in ("missions", "targets", "obstacles")}
    js = {k: json.loads(io.dep(f"eval/{k}.json").read_text()) for k in ("headline", "summary", "compare", "ablations")}
    demo = {n: read_table(io.dep(f"demos/{n}"), n) for n in ("plans", "costs")}   # small; trajectories: scanned
    ev, head = p.evaluate_sim, Headline.from_json(js["headline"], str(io.dep("eval/headline.json")))
    sim = SimReportInputs(
        params=p, missions={m.mission_id: m for m in missions_from_tables(tabs["missions"], tabs["targets"],
                                                                          tabs["obstacles"])},
        flights=read_table(io.dep("sim_flights.parquet"), "sim_flights").filter(pl.col("shared")),
        logs=read_table(io.dep("sim_logs.parquet"), "sim_log"), headline=head, summary=js["summary"],
        compare=js["compare"], demo_plans=demo["plans"], demo_costs=demo["costs"],
        trajectories=lambda mid: scan_table(io.dep("demos/trajectories"), "trajectories")
        .filter(pl.col("mission_id") == mid).collect(),
        metric_rows=metric_rows(ev.planners, ev.filters, lambda path: io.dep(path).read_text()),
        planner=lambda: Planner(WorldModel.load(io.dep("models/worldmodel")), p.planner, p.expert.planner),
        fig_dir=io.out("fig02_ga_rf_solution.png").parent)
    inputs = input_hashes(Path.cwd(), [d for d in io.deps if not d.startswith("pipeline/")])
    sec = sim_part(sim, js["ablations"], inputs)
    write_json(sec.to_json(), io.out("sections/sim.json"))
    logging.info("report_sim: %d figures, %d tables", len(sec.figures), len(sec.tables) + len(sec.ablation_tables))


if __name__ == "__main__":
    main()
