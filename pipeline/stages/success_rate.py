"""Stage `success_rate`: the planner on every real experiment, scaled into the world model's frame; success at
the mission-division, route, motion and completion levels; an unseen layout per experiment; local path
prediction from the motion primitives (DESIGN §5.6).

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
from pathlib import Path

import numpy as np
import polars as pl

from pipeline.control.simulator import simulate
from pipeline.evaluation.path_prediction import letter_prototypes, path_scores, predict_path
from pipeline.evaluation.success import (
    completion_success,
    experiment_instance,
    experiment_levels,
    flown_routes,
    model_frame,
    pilot_routes,
    target_source,
    unseen_layout,
)
from pipeline.inference import Planner
from pipeline.io import read_table, write_json, write_table
from pipeline.reports import real_figures as F
from pipeline.schemas import polars_schema
from pipeline.stages.common import setup, stage_io
from pipeline.symbols.gng import load_gng
from pipeline.worldmodel import WorldModel

FIG = {"layout": "fig23_unseen_layout.png", "paths": "fig24_path_prediction.png",   # file names of dvc.yaml's outs
       "success": "fig25_success_rates.png"}
LEVELS = ("division", "route", "motion", "completion")


def main() -> None:
    p = setup("success_rate", ("success_rate", "planner", "simulation", "expert"))
    cfg = p.success_rate
    io = stage_io("success_rate")
    fig = {k: io.out(v) for k, v in FIG.items()}
    flights = read_table(io.dep("flights.parquet"), "flights").filter(pl.col("status") == "ok")
    exp_targets = read_table(io.dep("exp_targets.parquet"), "exp_targets")
    pilots = read_table(io.dep("pilot_plans.parquet"), "pilot_plans")
    visits = read_table(io.dep("visits.parquet"), "visits")
    belief = read_table(io.dep("belief.parquet"), "belief")
    samples = read_table(io.dep("flights/samples"), "samples")
    missions = read_table(io.dep("missions.parquet"), "missions").filter(pl.col("split") == "train")
    frame = model_frame(missions, read_table(io.dep("targets.parquet"), "targets"))
    planner = Planner(WorldModel.load(io.dep("models/worldmodel")), p.planner, p.expert.planner)
    fc = dataclasses.replace(p.planner.filter, kind=cfg.filter)
    rows, layouts = [], []
    for i, exp in enumerate(sorted(flights["experiment_id"].unique().to_list())):
        ef = flights.filter(pl.col("experiment_id") == exp)
        row = {"experiment_id": exp, "n_flights": ef.height, "synthetic": bool(ef["synthetic"].all())}
        e = exp_targets.filter(pl.col("experiment_id") == exp)
        plan = pilots.filter(pl.col("experiment_id") == exp)
        b = belief.filter((pl.col("experiment_id") == exp) & (pl.col("prior") >= 0))
        row["motion"] = float((b["forecast"] == b["observed"]).mean()) if b.height else None
        tg = e.filter(pl.col("target_id") > 0)
        ids = sorted(plan["target_id"].unique().to_list()) if plan.height else sorted(tg["target_id"].to_list())
        row.update(targets=target_source(tg), pilot_allocation=plan.height > 0, n_targets=len(ids),
                   formats=",".join(sorted(set(ef["format"].drop_nulls().to_list()))),
                   duration_s=float(ef["duration_s"].max()) if ef["duration_s"].drop_nulls().len() else None)
        depot = _depot(e, ef, samples)
        if not ids or depot is None:
            rows.append({**row, **{k: None for k in ("division", "route", "completion")}})
            continue
        xy = tg.filter(pl.col("target_id").is_in(ids)).sort("target_id").select("x", "y").to_numpy()
        inst, scale = experiment_instance(depot, xy, row["n_flights"], frame, cfg, mission_id=i, name=exp)
        d = planner.plan(inst)
        levels = experiment_levels(d.routes, pilot_routes(plan, ids) if plan.height else None,
                                   flown_routes(visits.filter(pl.col("experiment_id") == exp), ids), len(ids),
                                   row["n_flights"])
        res = simulate(inst, planner, p.simulation, fc, np.random.default_rng(cfg.seed + i))
        moved = unseen_layout(inst, cfg)
        res_u = simulate(moved, planner, p.simulation, fc, np.random.default_rng(cfg.seed + 1000 + i))
        du = res_u.decision
        rows.append({**row, "scale": scale, "division": levels.get("division"), "route": levels.get("route"),
                     "division_ari": levels.get("division_ari"), "order_tau": levels.get("order_tau"),
                     "route_flown": levels.get("route_flown"),
                     "completion": float(completion_success(res, inst.n_targets)),
                     "unseen_completion": float(completion_success(res_u, moved.n_targets)),
                     "delta_mission": d.delta["mission"], "unseen_delta_mission": du.delta["mission"],
                     "n_uavs_planned": sum(1 for r in d.routes if r), "makespan_s": res.makespan})
        layouts.append((exp, inst, moved, du.routes))
    table = _table(rows)
    write_table(table, io.out("success.parquet"), "success")
    paths, scores = _paths(samples, belief, io.dep("gng/real.npz"))
    belief_head = json.loads(io.dep("belief.json").read_text())["headline"]
    head = _headline(table, scores)
    write_json(_metrics(head, belief_head), io.out("metrics/real.json"))
    write_json({"headline": head, "experiments": table.to_dicts(), "paths": scores, "frame": {
        "depot": frame.depot.tolist(), "r_median": frame.r_median, "r_max": frame.r_max,
        "scale_rule": cfg.scale_rule}}, io.out("eval/real.json"))
    _figures(table, layouts, paths, scores, cfg, fig)
    logging.info("success rates: %s", {k: _mean(table, k) for k in LEVELS})


def _table(rows: list[dict]) -> pl.DataFrame:
    cols = polars_schema("success")     # the one declaration: pipeline/schemas.py
    return pl.DataFrame([{c: r.get(c) for c in cols} for r in rows], schema=cols)


def _depot(exp_targets: pl.DataFrame, flights: pl.DataFrame, samples: pl.DataFrame) -> np.ndarray | None:
    """The experiment's depot: target 0 of its manifest, else the take-off point (the first valid sample of
    its first flight, DESIGN §5.6); None when neither exists."""
    row = exp_targets.filter(pl.col("target_id") == 0)
    if row.height:
        return row.select("x", "y").to_numpy()[0]
    first = (samples.filter(pl.col("flight_id").is_in(sorted(flights["flight_id"].to_list())[:1]) & pl.col("valid"))
             .sort("t").head(1))
    return first.select("x", "y").to_numpy()[0] if first.height else None


def _paths(samples: pl.DataFrame, belief: pl.DataFrame, gng: Path) -> tuple[dict, dict]:
    """Local path prediction of every flight with lettered windows (forecast letters; constant-velocity
    anchor)."""
    model = load_gng(gng)
    if not hasattr(model, "cluster_centers_") or belief.height == 0:
        return {}, {}
    protos = letter_prototypes(model)
    paths, scores = {}, {}
    for fid in sorted(belief["flight_id"].unique().to_list()):
        path = predict_path(samples.filter(pl.col("flight_id") == fid), belief.filter(pl.col("flight_id") == fid),
                            protos, "forecast")
        paths[fid] = path
        scores[fid] = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in path_scores(path).items()}
    return paths, scores


def _mean(table: pl.DataFrame, col: str) -> float | None:
    v = table[col].drop_nulls()
    return round(float(v.mean()), 4) if len(v) else None


def _pooled(scores: dict, key: str) -> float | None:
    vals = [(s[key], s["n_samples"]) for s in scores.values() if s.get(key) is not None]
    n = sum(w for _, w in vals)
    return round(sum(v * w for v, w in vals) / n, 4) if n else None


def _headline(table: pl.DataFrame, scores: dict) -> dict:
    out = {"n_experiments": table.height}
    out.update({f"{k}_success": _mean(table, k) for k in LEVELS})
    out["not_applicable"] = int(sum(table[k].null_count() for k in LEVELS))
    out["unseen_completion"] = _mean(table, "unseen_completion")
    out["layout_scale"] = _mean(table, "scale")
    out.update(path_rmse_m=_pooled(scores, "rmse"), path_rmse_cv_m=_pooled(scores, "rmse_cv"),
               path_dtw_m=_pooled(scores, "dtw"), path_dtw_cv_m=_pooled(scores, "dtw_cv"))
    return out


def _metrics(head: dict, belief: dict) -> dict:
    """The row of `dvc metrics show` for the real flights: nine short keys (the full headline is in
    reports/eval/real.json; the sim rows' keys are different, so every key here widens the table)."""
    return {"division": head["division_success"], "route": head["route_success"], "motion": head["motion_success"],
            "completion": head["completion_success"], "unseen": head["unseen_completion"],
            "err_prior": belief.get("prior_error"), "err_corr_truth": belief.get("truth_corrected_error"),
            "path_rmse_m": head["path_rmse_m"], "path_cv_m": head["path_rmse_cv_m"]}


def _figures(table, layouts, paths, scores, config, fig: dict) -> None:
    if layouts:
        exp, inst, moved, routes = layouts[0]
        F.layout_figure(inst.depot, inst.targets, moved.targets, routes,
                        f"{exp}: targets rotated {config.rotation_deg:g}°, "
                        f"radius ×{config.radial_scale:g} (model frame)",
                        fig["layout"])
    else:
        F.note_figure(fig["layout"], "no experiment with targets")
    if paths:
        F.path_figure(paths, scores, fig["paths"])
    else:
        F.note_figure(fig["paths"], "no lettered real flights")
    if table.height:
        F.success_figure(table, fig["success"])
    else:
        F.note_figure(fig["success"], "no real experiments")


if __name__ == "__main__":
    main()
