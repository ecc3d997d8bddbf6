"""Stage `scenarios`: draw the train and test missions and write the scenario tables."""
from __future__ import annotations

import logging

import numpy as np
import polars as pl

from pipeline.io import write_table
from pipeline.scenarios import generate_missions, missions_to_tables
from pipeline.stages.common import setup, stage_io


def main() -> None:
    cfg = setup("scenarios", ("scenarios",)).scenarios
    io = stage_io("scenarios")
    train = generate_missions(cfg, np.random.default_rng(cfg.seed_train), cfg.n_train, id_offset=0)
    test = generate_missions(cfg, np.random.default_rng(cfg.seed_test), cfg.n_test, id_offset=cfg.n_train)
    t_train, t_test = missions_to_tables(train, "train"), missions_to_tables(test, "test")
    for name in ("missions", "targets", "obstacles"):
        write_table(pl.concat([t_train[name], t_test[name]]), io.out(f"scenarios/{name}.parquet"), name)
    logging.info("wrote %d train and %d test missions", len(train), len(test))


if __name__ == "__main__":
    main()
