"""Stage `expert`: solve every train mission (demonstrations) and test mission (expert baseline)."""
from __future__ import annotations

import logging

from pipeline.expert.demonstrations import solve_missions
from pipeline.io import read_table, write_table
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
    out = solve_missions(missions, cfg.planner, cfg.seed, rate_hz=cfg.traj_rate_hz, n_jobs=cfg.n_jobs,
                         backend=cfg.backend, dask_scheduler=cfg.dask_scheduler, chunk_size=cfg.chunk_size,
                         progress=not progress_disabled())
    for name in ("plans", "trajectories", "costs"):
        write_table(out[name], io.out(f"demos/{name}.parquet"), name)
    write_table(out["timings"], TIMINGS / "expert_solve.parquet", "timings")  # wall clock: untracked
    c = out["costs"]
    # three training missions of increasing size: the figure of the README / report
    examples = [min(train, key=lambda m: abs(m.n_targets - n)) for n in (15, 30, 48)] if train else []
    demonstrations_figure(examples, out["plans"], out["trajectories"], out["costs"], io.out("expert_demonstrations.png"))
    logging.info("mean UAVs used %.2f, flagged UAVs %d, min separation %.1f m", c["n_uavs_used"].mean(),
                 c["n_flagged"].sum(), c["min_sep"].min())


if __name__ == "__main__":
    main()
