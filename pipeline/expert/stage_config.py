"""params.yaml section ``expert``: the planner's config plus how the stage runs it."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pipeline.config import check, param
from pipeline.expert.config import ExpertConfig


@dataclass(frozen=True)
class ExpertStageConfig:
    planner: ExpertConfig = param(ExpertConfig(), doc="GA–RF planner configuration")
    seed: int = param(7, ge=0, doc="root seed; mission i is solved with a seed derived from (seed, mission_id)")
    n_jobs: int = param(2, doc="worker processes for joblib (-1 = all cores)")
    backend: Literal["joblib", "dask"] = param("joblib", doc="parallel backend")
    dask_scheduler: str | None = param(None, doc="dask: scheduler address (null = a LocalCluster)")
    chunk_size: int = param(25, ge=1, doc="missions per task")
    part_missions: int = param(1000, ge=1, doc="missions per part of the partitioned demos tables (whole "
                               "chunks): the stage holds about one part in memory")
    traj_rate_hz: float = param(2.0, gt=0, doc="trajectories table sampling rate [Hz]")
    solve_test: bool = param(True, doc="also solve the test split (the expert baseline)")

    def __post_init__(self):
        check(self)
