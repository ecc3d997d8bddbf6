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

import logging

import polars as pl

from pipeline.evaluation.belief_correction import BELIEF_COLUMNS, correct_flights
from pipeline.io import read_table, write_json, write_table
from pipeline.reports import real_figures as F
from pipeline.stages.common import setup, stage_io
from pipeline.symbols.gng import load_gng

FIG = {"transitions": "fig19_velocity_transitions.png", "errors": "fig20_belief_errors.png",   # file names of
       "trajectory": "fig21_belief_trajectory.png", "labels": "fig22_belief_labels.png"}     # dvc.yaml's outs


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
        for key, path in fig.items():
            F.note_figure(path, f"{key}: no real flights with letters")
        logging.warning("no lettered real windows: nothing to correct")
        return
    samples = read_table(io.dep("flights/samples"), "samples")
    truth_file = io.dep("interim/pilot_truth.parquet")   # read only to score, never to fit
    truth = read_table(truth_file, "pilot_truth") if truth_file.exists() else None
    res = correct_flights(seg, flights, samples, model, truth, cfg, p.features)
    write_table(res.table, TABLE, "belief")
    head = res.headline
    write_json({"headline": head, "protocol": cfg.protocol, "online_update": cfg.online_update,
                "order": res.order,
                "experiments": res.summary.to_dicts(), "ablation_online_update": res.ablation.to_dicts()}, DETAILS)
    F.belief_figures(seg, res.table, model, samples, fig)
    logging.info("belief correction over %d experiments (%d with truth): prior error %s, forecast %s; vs truth: "
                 "observed %s, corrected %s", res.summary.height, head["n_experiments_truth"], head["prior_error"],
                 head["forecast_error"], head["truth_observed_error"], head["truth_corrected_error"])


if __name__ == "__main__":
    main()
