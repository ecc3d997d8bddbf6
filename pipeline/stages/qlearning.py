"""Stage `qlearning`: the modified Q-learning baseline trained on the expert demonstrations (DESIGN §5.5).

Reads  data/scenarios/{missions,targets,obstacles}.parquet, data/demos/{plans,trajectories}/ (partitioned),
       data/symbols/segments_sim.parquet (motion letters), models/worldmodel (grid, P(Q_used | N), letters)
Writes models/qlearning/qtable.npz (no pickle), reports/qlearning.json (training summary)
"""

from __future__ import annotations

import logging

import numpy as np
import polars as pl

from pipeline.baselines.qlearning import SEGMENT_COLUMNS, batched_motion_windows, train
from pipeline.batches import key_batches
from pipeline.io import read_table, scan_table, write_json
from pipeline.scenarios import missions_from_tables
from pipeline.stages.common import setup, stage_io
from pipeline.worldmodel import WorldModel


def main() -> None:
    p = setup("qlearning", ("qlearning", "expert", "worldmodel"))
    io = stage_io("qlearning")
    tabs = {n: read_table(io.dep(f"{n}.parquet"), n) for n in ("missions", "targets", "obstacles")}
    plans = read_table(io.dep("demos/plans"), "plans").filter(pl.col("planner") == "expert")
    wm = WorldModel.load(io.dep("models/worldmodel"))
    split = p.worldmodel.split
    train_ms = missions_from_tables(tabs["missions"], tabs["targets"], tabs["obstacles"], split=split)
    routes_of = {
        mid: [g["target_id"].to_list() for _, g in grp.sort("uav_id", "seq").group_by("uav_id", maintain_order=True)]
        for (mid,), grp in plans.group_by("mission_id")
    }
    train_ms = [m for m in train_ms if m.mission_id in routes_of]   # a rejected plan (costs.safety) is no demonstration
    windows = batched_motion_windows(
        key_batches(io.dep("segments_sim.parquet"), "segments", "mission_or_flight_id", columns=SEGMENT_COLUMNS),
        scan_table(io.dep("demos/trajectories"), "trajectories"), plans, tabs["targets"],
        tabs["missions"].filter(pl.col("split") == split))
    model = train(
        train_ms, routes_of, windows, wm, p.qlearning, p.expert.planner, np.random.default_rng(p.qlearning.seed)
    )
    model.save(io.out("qtable.npz"))
    write_json(model.summary, io.out("qlearning.json"))
    logging.info("Q-learning: %s", model.summary)


if __name__ == "__main__":
    main()
