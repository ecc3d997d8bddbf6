"""Stage `pilot_sim`: synthetic human-piloted indoor flights (AirData CSV + manifest.yaml), labelled synthetic,
and their ground truth (data/interim/pilot_truth.parquet: the noise-free flown state, read only for scoring)."""
from __future__ import annotations

import logging
import shutil

import numpy as np

from pipeline.flightlogs.pilot_sim import generate
from pipeline.io import write_table
from pipeline.stages.common import setup, stage_io


def main() -> None:
    cfg = setup("pilot_sim", ("pilot_sim",)).pilot_sim
    io = stage_io("pilot_sim")
    OUT = io.out("interim/pilot_sim")
    if OUT.exists():  # DVC removes outs before running; this keeps a manual run from leaving stale experiments
        shutil.rmtree(OUT)
    folders, truth = generate(cfg, OUT, np.random.default_rng(cfg.seed))
    write_table(truth, io.out("pilot_truth.parquet"), "pilot_truth")
    logging.info("wrote %d synthetic experiments under %s", len(folders), OUT)


if __name__ == "__main__":
    main()
