"""Stage `success_rate`: the planner on every real experiment, scaled into the world model's frame; success at
the mission-division, route, motion and completion levels; an unseen layout per experiment; local path
prediction from the motion primitives (DESIGN §5.6; the logic: :mod:`pipeline.evaluation.real_flights`).

Reads  data/flights/{flights,exp_targets,pilot_plans,visits}.parquet, data/flights/samples/ (partitioned),
       data/eval/belief.parquet,
       reports/eval/belief.json (its headline letter errors go into the metrics row),
       models/gng/real.npz, models/worldmodel, data/scenarios/{missions,targets}.parquet (the model frame)
Writes data/eval/success.parquet (one row per experiment), reports/metrics/real.json (the `dvc metrics` row),
       reports/eval/real.json (per experiment and per flight), reports/figures/fig23..25
"""
from __future__ import annotations

import dataclasses
import json
import logging

import polars as pl

from pipeline.evaluation import real_flights as R
from pipeline.evaluation.result_cache import ResultCache, salt_of, tree_digest
from pipeline.evaluation.success import model_frame
from pipeline.inference import Planner
from pipeline.io import read_table, write_json, write_table
from pipeline.reports.real_figures import success_figures
from pipeline.stages.common import setup, stage_io
from pipeline.symbols.gng import load_gng
from pipeline.worldmodel import WorldModel

FIG = {"layout": "fig23_unseen_layout.png", "paths": "fig24_path_prediction.png",   # file names of dvc.yaml's outs
       "success": "fig25_success_rates.png"}


def main() -> None:
    p = setup("success_rate", ("success_rate", "planner", "simulation", "expert"))
    cfg = p.success_rate
    io = stage_io("success_rate")
    tables = {n: read_table(io.dep(f"{n}.parquet"), n) for n in ("exp_targets", "pilot_plans", "visits", "belief")}
    flights = read_table(io.dep("flights.parquet"), "flights").filter(pl.col("status") == "ok")
    samples = read_table(io.dep("flights/samples"), "samples")
    missions = read_table(io.dep("missions.parquet"), "missions").filter(pl.col("split") == "train")
    frame = model_frame(missions, read_table(io.dep("targets.parquet"), "targets"))
    planner = Planner(WorldModel.load(io.dep("models/worldmodel")), p.planner, p.expert.planner)
    fc = dataclasses.replace(p.planner.filter, kind=cfg.filter)
    cache = None if not cfg.cache_dir else ResultCache(cfg.cache_dir, salt_of(   # what a flight depends on besides
        tree_digest(io.dep("models/worldmodel")), p.planner, p.expert.planner,   # its instances and seeds
        p.simulation, fc, dataclasses.replace(cfg, cache_dir=None)))
    scored = R.score_experiments(flights, tables["exp_targets"], tables["pilot_plans"], tables["visits"],
                                 tables["belief"], samples, frame, planner, p.simulation, fc, cfg, cache)
    write_table(scored.table, io.out("success.parquet"), "success")
    paths, scores = R.path_predictions(samples, tables["belief"], load_gng(io.dep("gng/real.npz")))
    head = R.headline(scored.table, scores)
    write_json(R.metrics_row(head, json.loads(io.dep("belief.json").read_text())["headline"]),
               io.out("metrics/real.json"))
    write_json({"headline": head, "experiments": scored.table.to_dicts(), "paths": scores, "frame": {
        "depot": frame.depot.tolist(), "r_median": frame.r_median, "r_max": frame.r_max,
        "scale_rule": cfg.scale_rule}}, io.out("eval/real.json"))
    success_figures(scored.table, scored.layouts, paths, scores, cfg, {k: io.out(v) for k, v in FIG.items()})
    if cache is not None:
        cache.save()
        logging.info("closed-loop flights: %d experiments from the cache, %d flown", cache.hits, cache.misses)
    logging.info("success rates: %s", {k: head[f"{k}_success"] for k in R.LEVELS})


if __name__ == "__main__":
    main()
