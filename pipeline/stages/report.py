"""Stage `report`: one PNG per paper figure, `reports/REPORT.md` and `reports/index.html`, from the
evaluation tables and metrics (paper figure numbers, in their order of appearance; the sections:
:mod:`pipeline.reports.sim_report`, :mod:`~pipeline.reports.ablation_report`, :mod:`~pipeline.reports.real_report`,
assembled by :func:`pipeline.reports.build.build_report`).

Reads  the deps dvc.yaml declares for it: data/eval/{sim_runs,sim_flights,sim_logs}.parquet,
       reports/eval/{headline,summary,compare,ablations}.json, data/scenarios/*, data/demos/{plans,trajectories,costs}/,
       models/worldmodel (Figs. 4, 5–8 are decisions of the planner on a logged mission),
       reports/eval/{belief,real}.json and their figures (Figs. 19-25, drawn by the real-flight stages)
Writes its declared outs reports/figures/fig*.png, reports/REPORT.md, reports/index.html (byte-reproducible),
       and, untracked, reports/timings/latency.md: the measured latencies and the commit of this run
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import polars as pl

from pipeline.evaluation.summary import Headline
from pipeline.inference import Planner
from pipeline.io import read_table, scan_table
from pipeline.reports.build import ReportInputs, build_report
from pipeline.reports.report import run_info, write_latency_page, write_page, write_report
from pipeline.reports.sim_report import SimReportInputs, metric_rows
from pipeline.scenarios import missions_from_tables
from pipeline.stages.common import TIMINGS, setup, stage_io
from pipeline.worldmodel import WorldModel


def main() -> None:
    p = setup("report", ("evaluate_sim", "planner", "expert"))
    io = stage_io("report")
    tabs = {n: read_table(io.dep(f"{n}.parquet"), n) for n in ("missions", "targets", "obstacles")}
    js = {k: json.loads(io.dep(f"eval/{k}.json").read_text())
          for k in ("headline", "summary", "compare", "ablations", "belief", "real")}
    timed = {k: json.loads((TIMINGS / f).read_text()) if (TIMINGS / f).exists() else {}   # measured here, untracked;
             for k, f in (("latency", "latency.json"), ("ablations", "ablations.json"))}    # absent = not measured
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
    rep = build_report(ReportInputs(sim, js["ablations"], js["belief"], js["real"], timed["latency"]))
    info = run_info(Path.cwd(), [d for d in io.deps if not d.startswith("pipeline/")])
    write_report(io.out("REPORT.md"), info, rep.tables, rep.figures, rep.claims)
    write_page(io.out("index.html"), rep.tables, rep.figures, rep.claims)
    write_latency_page(TIMINGS / "latency.md", info, timed["latency"], timed["ablations"])
    logging.info("report: %d figures, %d claims (%d did not hold)", len(rep.figures), len(rep.claims),
                 sum(1 for c in rep.claims if c.held is False))


if __name__ == "__main__":
    main()
