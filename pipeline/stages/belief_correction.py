"""Stage `belief_correction`: HMM belief correction of the real-flight motion letters (DESIGN §5.6).

Reads  data/symbols/segments_real.parquet (lettered real windows), models/gng/real.npz (the real alphabet),
       data/flights/flights.parquet, data/flights/samples/ (partitioned), data/interim/pilot_truth.parquet (the
       synthetic pilots' noise-free flights: read only to score, never to fit)
Writes data/eval/belief.parquet (per scored window: observed, prior, forecast, corrected letters and, where the
       log has one, the ground-truth letter),
       reports/eval/belief.json (headline, per experiment, the online-update ablation; its headline letter
       errors reach `dvc metrics show` through reports/metrics/real.json), reports/figures/fig19..22
       (transition matrix, label errors, trajectory, label strips)
No real windows or an unfitted real GNG: empty table, ``n_experiments: 0``, and the figure files are small
placeholders saying so.
"""
from __future__ import annotations

import dataclasses
import logging

import polars as pl

from pipeline.evaluation.belief_correction import (
    BELIEF_COLUMNS,
    LETTERS,
    chronological_order,
    evaluate_experiments,
    experiment_summary,
    sequences,
    transition_counts,
    transition_matrix,
    truth_letters,
    with_truth,
)
from pipeline.evaluation.path_prediction import letter_prototypes, predict_path
from pipeline.io import read_table, write_json, write_table
from pipeline.reports import real_figures as F
from pipeline.stages.common import setup, stage_io
from pipeline.symbols.features import REAL_FEATURES
from pipeline.symbols.gng import load_gng

FIG = {"transitions": "fig19_velocity_transitions.png", "errors": "fig20_belief_errors.png",   # file names of
       "trajectory": "fig21_belief_trajectory.png", "labels": "fig22_belief_labels.png"}     # dvc.yaml's outs


def _pooled(summary: pl.DataFrame, col: str) -> float | None:
    n = summary["n_windows"].sum()
    return round(float((summary[col] * summary["n_windows"]).sum() / n), 4) if n else None


def _rate(df: pl.DataFrame, col: str, ref: str = "observed") -> float | None:
    scored = df.filter((pl.col("prior") >= 0) & pl.col(ref).is_not_null())
    return round(float((scored[col] != scored[ref]).mean()), 4) if scored.height else None


def headline(table: pl.DataFrame, summary: pl.DataFrame, ablation: pl.DataFrame, k: int) -> dict:
    """The pooled numbers of the report: predictions (prior, forecast) against the observed letter on every
    experiment; every letter against the truth where there is one (the corrected belief only there)."""
    truth = summary.filter(pl.col("n_truth") > 0)
    better = truth.filter(pl.col("truth_corrected_error") < pl.col("truth_observed_error")).height
    out = {"n_experiments": summary.height, "n_windows": int(summary["n_windows"].sum()), "n_letters": k,
           "n_experiments_truth": truth.height, "n_windows_truth": int(truth["n_truth"].sum()) if truth.height else 0,
           "prior_error": _rate(table, "prior"), "forecast_error": _rate(table, "forecast"),
           **{f"truth_{c}_error": _rate(table, c, "truth") for c in LETTERS},
           "corrected_better_share": round(better / truth.height, 4) if truth.height else None,
           "forecast_better_share": round(summary.filter(pl.col("forecast_error") < pl.col("prior_error")).height
                                          / summary.height, 4) if summary.height else None,
           "loglik_per_window": round(float(table["loglik"].mean()), 4),
           "forecast_error_ablation": _pooled(ablation, "forecast_error")}
    if truth.height:
        out["truth_corrected_error_ablation"] = _pooled_truth(ablation, "truth_corrected_error")
    return out


def _pooled_truth(summary: pl.DataFrame, col: str) -> float | None:
    s = summary.filter(pl.col("n_truth") > 0)
    n = s["n_truth"].sum()
    return round(float((s[col] * s["n_truth"]).sum() / n), 4) if n else None


def main() -> None:
    p = setup("belief_correction", ("belief_correction", "features"))
    cfg = p.belief_correction
    io = stage_io("belief_correction")
    fig = {k: io.out(v) for k, v in FIG.items()}
    TABLE, DETAILS = io.out("belief.parquet"), io.out("belief.json")
    flights = read_table(io.dep("flights.parquet"), "flights").filter(pl.col("status") == "ok")
    model = load_gng(io.dep("gng/real.npz"))
    seg = (read_table(io.dep("segments_real.parquet"), "segments").drop_nulls("letter")
           .join(flights.select(pl.col("flight_id").alias("mission_or_flight_id"), "experiment_id"),
                 on="mission_or_flight_id", how="inner"))
    fitted = hasattr(model, "cluster_centers_")
    if not fitted or seg.height == 0:
        write_table(pl.DataFrame(schema=BELIEF_COLUMNS), TABLE, "belief")
        write_json({"headline": {"n_experiments": 0, "n_windows": 0, "n_experiments_truth": 0},
                    "protocol": cfg.protocol, "online_update": cfg.online_update, "order": [], "experiments": [],
                    "ablation_online_update": []}, DETAILS)
        for key, p in fig.items():
            F.note_figure(p, f"{key}: no real flights with letters")
        logging.warning("no lettered real windows: nothing to correct")
        return
    order = chronological_order(flights)
    Z = model.to_model_space(seg.select(REAL_FEATURES).to_numpy())
    centers = model.cluster_centers_
    samples = read_table(io.dep("flights/samples"), "samples")
    # the ground truth (synthetic pilots only) is joined after the correction: the filter never sees it
    truth_file = io.dep("interim/pilot_truth.parquet")
    truth = truth_letters(seg, samples, flights, read_table(truth_file, "pilot_truth") if truth_file.exists() else None,
                          model, p.features)
    table = with_truth(evaluate_experiments(seg, Z, centers, order, cfg, samples), truth)
    write_table(table, TABLE, "belief")
    summary = experiment_summary(table)
    ablation = experiment_summary(with_truth(evaluate_experiments(
        seg, Z, centers, order, dataclasses.replace(cfg, online_update=not cfg.online_update)), truth))
    head = headline(table, summary, ablation, int(len(centers)))
    write_json({"headline": head, "protocol": cfg.protocol, "online_update": cfg.online_update, "order": order,
                "experiments": summary.to_dicts(), "ablation_online_update": ablation.to_dicts()}, DETAILS)
    _figures(seg, table, model, samples, fig)
    logging.info("belief correction over %d experiments (%d with truth): prior error %s, forecast %s; vs truth: "
                 "observed %s, corrected %s", summary.height, head["n_experiments_truth"], head["prior_error"],
                 head["forecast_error"], head["truth_observed_error"], head["truth_corrected_error"])


def _figures(seg: pl.DataFrame, table: pl.DataFrame, model, samples: pl.DataFrame, fig: dict) -> None:
    protos = letter_prototypes(model)
    k = len(protos)
    seqs = [s["letter"].to_numpy() for s in sequences(seg)]          # runs of consecutive windows
    F.transitions_figure(transition_matrix(transition_counts(seqs, k), 1e-9), protos, seg.height,
                         fig["transitions"])
    # the flight shown: the most windows (ties: first id), its experiment for the label strips
    counts = (table.group_by("flight_id").agg(pl.len(), truth=pl.col("truth").is_not_null().any())
              .sort(["truth", "len", "flight_id"], descending=[True, True, False]))   # a flight with a truth first
    fid = counts["flight_id"][0]
    exp = table.filter(pl.col("flight_id") == fid)["experiment_id"][0]
    F.label_errors_figure(table, fid, fig["errors"])
    F.labels_figure(table, exp, fig["labels"], k)
    path = predict_path(samples.filter(pl.col("flight_id") == fid), table.filter(pl.col("flight_id") == fid), protos,
                        "forecast")
    F.trajectory_figure(path, table, fid, fig["trajectory"])


if __name__ == "__main__":
    main()
