"""Stage `ablations`: what decides the plan — the proposed planner on every test mission (plan level, no closed
loop) under named variants (rule, candidate generators, polish, cost term, flat world models, calibration steps)
and a learning curve over world models fitted on nested shares of the training demonstrations; and the
Q-learning baseline with exactly the proposed planner's swarm size (the comparison at equal fleet size).

Reads  the deps dvc.yaml declares: data/scenarios/*, data/demos/plans/ (the expert's plans: its test-split
       demonstrations are the yardstick, its training ones the learning curve's), data/symbols/segments_sim.parquet
       (the letters the curve's models learn from), models/worldmodel, models/qlearning/qtable.npz
Writes models/worldmodel_curve/share_<f>/, data/eval/ablations.parquet (per mission and variant),
       data/eval/equal_fleet.parquet, reports/eval/ablations.json, reports/figures/fig_learning_curve.png
       (byte-reproducible); the plan latencies per variant go to the untracked reports/timings/ablations.json
"""

from __future__ import annotations

import logging

import polars as pl

from pipeline.evaluation import ablations as A
from pipeline.io import read_table, write_json, write_table
from pipeline.parallel import map_chunks
from pipeline.reports.ablation_figures import learning_curve_figure
from pipeline.scenarios import missions_from_tables
from pipeline.stages.common import TIMINGS, progress_disabled, setup, stage_io
from pipeline.worldmodel import Demonstrations


def main() -> None:
    p = setup("ablations", ("ablations", "planner", "expert", "worldmodel"))
    cfg, io = p.ablations, stage_io("ablations")
    tabs = {n: read_table(io.dep(f"{n}.parquet"), n) for n in ("missions", "targets", "obstacles")}
    plans = read_table(io.dep("demos/plans"), "plans").filter(pl.col("planner") == "expert")
    test = missions_from_tables(tabs["missions"], tabs["targets"], tabs["obstacles"], split="test")[: cfg.n_missions]
    expert = A.expert_objectives(test, plans, p.expert.planner)
    curve = A.fit_curve_models(Demonstrations(tabs["missions"], tabs["targets"], plans), io.dep("segments_sim.parquet"),
                               p.worldmodel, cfg.fractions, cfg.seed, io.out("models/worldmodel_curve"))
    variants = A.default_variants(cfg.fractions)
    runs = A.unique_runs(variants, p.planner)
    spec = A.AblationSpec({"full": str(io.dep("models/worldmodel")), **{k: d for k, (d, _) in curve.items()}},
                          p.planner, p.expert.planner, expert, {v.name: v for v in variants}, cfg.tol)
    todo = [v.name for v in variants if runs[v.name] == v.name]
    chunks = [[(name, m) for m in test[i: i + cfg.chunk_size]] for name in todo
              for i in range(0, len(test), cfg.chunk_size)]
    res = map_chunks(A.run_chunk, chunks, spec, n_jobs=cfg.n_jobs, desc="ablations", progress=not progress_disabled())
    table = A.with_copies(pl.DataFrame([r for rows, _ in res for r in rows], schema=A.ABLATION_COLUMNS), runs)
    write_table(table, io.out("ablations.parquet"), "ablations")
    fleet = dict(table.filter(pl.col("variant") == "default").select("mission_id", "n_uavs").iter_rows())
    equal = A.equal_fleet(table, test, io.dep("qtable.npz"), io.dep("models/worldmodel"), fleet, p.expert.planner)
    write_table(equal, io.out("equal_fleet.parquet"), "equal_fleet")
    n_train = tabs["missions"].filter(pl.col("split") == p.worldmodel.split).height
    summary = A.report(table, equal, variants, runs, {k: n for k, (_, n) in curve.items()}, n_train, p.planner)
    write_json(summary, io.out("eval/ablations.json"))
    learning_curve_figure({"default planner": summary["learning_curve"],
                           "model only (no sweeps, generic orders, polish)": summary["learning_curve_model_only"]},
                          {r["label"]: r for r in summary["floors"]}, io.out("fig_learning_curve.png"), summary["rule"])
    write_json(A.latency_summary([t for _, lat in res for t in lat], runs), TIMINGS / "ablations.json")
    logging.info("ablations: %s", {r["variant"]: r["cost_vs_expert"] for r in summary["variants"]})


if __name__ == "__main__":
    main()
