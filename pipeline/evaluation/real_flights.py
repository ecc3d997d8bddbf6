"""The proposed planner on every real experiment (DESIGN §5.6): each experiment's targets scaled into the world
model's frame, the plan scored at the division and route levels against the pilots' plan and the order flown,
flown in closed loop (completion) and on an unseen layout; local path prediction from the motion letters.
:func:`score_experiments` is what the ``success_rate`` stage runs."""
from __future__ import annotations

import dataclasses
import zlib

import numpy as np
import polars as pl

from pipeline.control.simulator import simulate
from pipeline.evaluation.path_prediction import letter_prototypes, path_scores, predict_path
from pipeline.evaluation.result_cache import ResultCache
from pipeline.evaluation.success import (
    completion_success,
    experiment_instance,
    experiment_levels,
    flown_routes,
    pilot_routes,
    target_source,
    unseen_layout,
)
from pipeline.schemas import polars_schema

__all__ = ["LEVELS", "ExperimentScores", "experiment_seed", "score_experiments", "path_predictions", "headline",
           "metrics_row"]

LEVELS = ("division", "route", "motion", "completion")


@dataclasses.dataclass(frozen=True)
class ExperimentScores:
    table: pl.DataFrame     # one row per experiment (schema ``success``)
    layouts: list           # (experiment, instance, moved instance, routes on the moved layout) per scored experiment


def experiment_seed(experiment_id: str) -> int:
    """An experiment's own number (CRC-32 of its id): its closed-loop seeds and mission id do not depend on which
    other experiments are there, so adding one leaves every other experiment's flights as they were."""
    return zlib.crc32(experiment_id.encode("utf-8"))


def score_experiments(flights, exp_targets, pilots, visits, belief, samples, frame, planner, sim_config,
                      filter_config, config, cache: ResultCache | None = None) -> ExperimentScores:
    """Every experiment of the accepted ``flights``: its levels (n/a where the data is missing), its closed-loop
    completion and its completion on an unseen layout (``config``: the ``success_rate`` section). ``cache``: the
    plan and the two closed-loop flights of an experiment whose instances and seeds it already holds are taken from
    it (:mod:`pipeline.evaluation.result_cache`; its salt must name the planner, the configs and the world model)."""
    cfg, fc = config, filter_config
    rows, layouts = [], []
    for exp in sorted(flights["experiment_id"].unique().to_list()):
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
        n = experiment_seed(exp)
        inst, scale = experiment_instance(depot, xy, row["n_flights"], frame, cfg, mission_id=n, name=exp)
        moved = unseen_layout(inst, cfg)
        seeds = (cfg.seed + n, cfg.seed + n + 1_000_003)
        key = cache.key(inst, moved, seeds) if cache is not None else None
        flown = cache.get(key) if cache is not None else None
        if flown is None:
            flown = _fly(inst, moved, seeds, planner, sim_config, fc)
            if cache is not None:
                cache.put(key, flown)
        levels = experiment_levels(flown["routes"], pilot_routes(plan, ids) if plan.height else None,
                                   flown_routes(visits.filter(pl.col("experiment_id") == exp), ids), len(ids),
                                   row["n_flights"])
        rows.append({**row, "scale": scale, "division": levels.get("division"), "route": levels.get("route"),
                     "division_ari": levels.get("division_ari"), "order_tau": levels.get("order_tau"),
                     "route_flown": levels.get("route_flown"), "completion": flown["completion"],
                     "unseen_completion": flown["unseen_completion"], "delta_mission": flown["delta_mission"],
                     "unseen_delta_mission": flown["unseen_delta_mission"],
                     "n_uavs_planned": sum(1 for r in flown["routes"] if r), "makespan_s": flown["makespan_s"]})
        layouts.append((exp, inst, moved, flown["unseen_routes"]))
    return ExperimentScores(_table(rows), layouts)


def _fly(inst, moved, seeds, planner, sim_config, fc) -> dict:
    """The experiment's plan and its two closed-loop flights (the layout and the unseen one), as plain values."""
    d = planner.plan(inst)
    res = simulate(inst, planner, sim_config, fc, np.random.default_rng(seeds[0]))
    res_u = simulate(moved, planner, sim_config, fc, np.random.default_rng(seeds[1]))
    return {"routes": [[int(t) for t in r] for r in d.routes], "delta_mission": float(d.delta["mission"]),
            "completion": float(completion_success(res, inst.n_targets)),
            "unseen_completion": float(completion_success(res_u, moved.n_targets)),
            "unseen_delta_mission": float(res_u.decision.delta["mission"]),
            "unseen_routes": [[int(t) for t in r] for r in res_u.decision.routes], "makespan_s": float(res.makespan)}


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


def path_predictions(samples: pl.DataFrame, belief: pl.DataFrame, model) -> tuple[dict, dict]:
    """Local path prediction of every flight with lettered windows under the real GNG ``model`` (forecast letters;
    constant-velocity anchor): (paths, scores) per flight."""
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


def headline(table: pl.DataFrame, scores: dict) -> dict:
    out = {"n_experiments": table.height}
    out.update({f"{k}_success": _mean(table, k) for k in LEVELS})
    out["not_applicable"] = int(sum(table[k].null_count() for k in LEVELS))
    out["unseen_completion"] = _mean(table, "unseen_completion")
    out["layout_scale"] = _mean(table, "scale")
    out.update(path_rmse_m=_pooled(scores, "rmse"), path_rmse_cv_m=_pooled(scores, "rmse_cv"),
               path_dtw_m=_pooled(scores, "dtw"), path_dtw_cv_m=_pooled(scores, "dtw_cv"))
    return out


def metrics_row(head: dict, belief: dict) -> dict:
    """The row of `dvc metrics show` for the real flights: nine short keys (the full headline is in
    reports/eval/real.json; the sim rows' keys are different, so every key here widens the table)."""
    return {"division": head["division_success"], "route": head["route_success"], "motion": head["motion_success"],
            "completion": head["completion_success"], "unseen": head["unseen_completion"],
            "err_prior": belief.get("prior_error"), "err_corr_truth": belief.get("truth_corrected_error"),
            "path_rmse_m": head["path_rmse_m"], "path_cv_m": head["path_rmse_cv_m"]}
