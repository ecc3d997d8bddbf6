"""Stage `expert`: solve every train mission (demonstrations) and test mission (expert baseline) into the
partitioned tables data/demos/{plans,trajectories,costs}/ (``expert.part_missions`` missions per part, written as
they are solved: memory holds about one part)."""
from __future__ import annotations

import contextlib
import logging

import polars as pl

from pipeline.expert.demonstrations import merge_results, solve_parts
from pipeline.io import TableParts, read_table, write_table
from pipeline.reports.expert import demonstrations_figure
from pipeline.scenarios import missions_from_tables
from pipeline.stages.common import TIMINGS, progress_disabled, setup, stage_io


def main() -> None:
    cfg = setup("expert", ("expert",)).expert
    io = stage_io("expert")
    tables = {n: read_table(io.dep(f"scenarios/{n}.parquet"), n) for n in ("missions", "targets", "obstacles")}
    train = missions_from_tables(tables["missions"], tables["targets"], tables["obstacles"], split="train")
    test = missions_from_tables(tables["missions"], tables["targets"], tables["obstacles"], split="test")
    missions = train + (test if cfg.solve_test else [])
    logging.info("solving %d missions (n_jobs=%d, backend=%s)", len(missions), cfg.n_jobs, cfg.backend)
    # three training missions of increasing size: the figure of the README / report
    examples = [min(train, key=lambda m: abs(m.n_targets - n)) for n in (15, 30, 48)] if train else []
    ex_ids = sorted({m.mission_id for m in examples})
    names = ("plans", "trajectories", "costs")
    kept: dict[str, list] = {n: [] for n in (*names, "timings")}   # small: the examples' rows, costs, timings
    with contextlib.ExitStack() as stack:   # partitioned outputs, a part (part_missions missions) at a time
        parts = {n: stack.enter_context(TableParts(io.out(f"demos/{n}"), n)) for n in names}
        for out in solve_parts(missions, cfg.planner, cfg.seed, part_missions=cfg.part_missions,
                               rate_hz=cfg.traj_rate_hz, n_jobs=cfg.n_jobs, backend=cfg.backend,
                               dask_scheduler=cfg.dask_scheduler, chunk_size=cfg.chunk_size,
                               progress=not progress_disabled(), baselines=[m.mission_id for m in test]):
            for n in names:
                parts[n].write(out[n])
                kept[n].append(out[n] if n == "costs" else out[n].filter(pl.col("mission_id").is_in(ex_ids)))
            kept["timings"].append(out["timings"])
    ex = merge_results([{n: v[i] for n, v in kept.items()} for i in range(len(kept["costs"]))])
    write_table(ex["timings"], TIMINGS / "expert_solve.parquet", "timings")  # wall clock: untracked
    c = ex["costs"]
    demonstrations_figure(examples, ex["plans"], ex["trajectories"], c, io.out("expert_demonstrations.png"))
    logging.info("mean UAVs used %.2f, flagged UAVs %d, min separation %.1f m; plans repaired %d, rejected %d",
                 c["n_uavs_used"].mean(), c["n_flagged"].sum(), c["min_sep"].min(),
                 (c["safety"] == "repaired").sum(), (c["safety"] == "rejected").sum())

if __name__ == "__main__":
    main()
