"""Stages `features_sim` and `features_real`: motion features of the expert demonstration legs, and of the
real flights. Two stages so that a dropped-in flight log re-runs only the flight side (DESIGN §3).

    python -m pipeline.stages.features sim    # data/demos/trajectories/, data/scenarios/{missions,obstacles}
                                              #   -> data/features/sim.parquet
    python -m pipeline.stages.features real   # data/flights/samples/, flights.parquet (absent or empty -> an
                                              #   empty table) -> data/features/real.parquet
"""
from __future__ import annotations

import logging
import sys
from pathlib import Path

import polars as pl

from pipeline.batches import TableWriter
from pipeline.io import iter_parts, read_table, write_table
from pipeline.stages.common import setup, source_arg, stage_io
from pipeline.symbols.features import flight_features, sim_features


def _optional(path: Path, name: str) -> pl.DataFrame | None:
    return read_table(path, name) if path.exists() else None


def main(source: str = "sim") -> None:
    io = stage_io(f"features_{source}")
    if source == "sim":
        p = setup("features_sim", ("features", "scenarios", "expert"))
        cfg = p.features.resolved(p.scenarios, p.expert.planner)  # distance clips = the RF influence distances
        missions = read_table(io.dep("missions.parquet"), "missions").filter(pl.col("split") == cfg.split)
        obstacles = read_table(io.dep("obstacles.parquet"), "obstacles")
        # part by part (every part holds whole missions, in mission order): one part of trajectories and its
        # windows in memory, written as they come
        n_missions = 0
        with TableWriter(io.out("sim.parquet"), "segments") as out:
            for part in iter_parts(io.dep("demos/trajectories"), "trajectories"):
                sim = sim_features(part, missions, obstacles, cfg)
                out.write(sim)
                n_missions += sim["mission_or_flight_id"].n_unique()
        logging.info("sim: %d windows of %d missions", out.n_rows, n_missions)
        return
    cfg = setup("features_real", ("features",)).features
    samples = _optional(io.dep("flights/samples"), "samples")
    flights = _optional(io.dep("flights.parquet"), "flights")
    if flights is not None:  # rejected files have no samples; keep the accepted ones' uav ids
        flights = flights.filter(pl.col("status") == "ok")
    real = flight_features(samples, cfg, flights)
    write_table(real, io.out("real.parquet"), "segments")
    logging.info("real: %d windows of %d flights%s", real.height, real["mission_or_flight_id"].n_unique(),
                 "" if samples is not None else " (no samples table)")


if __name__ == "__main__":
    main(source_arg(sys.argv))
