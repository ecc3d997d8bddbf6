"""Solve many missions with the expert, in parallel, into the `plans`, `trajectories`, `costs` and
`timings` tables (DESIGN §4). Results do not depend on the number of workers or the backend:
mission *i* is solved with its own seed derived from (root seed, mission_id)."""
from __future__ import annotations

import logging
from collections.abc import Collection, Iterable, Iterator, Sequence
from typing import Literal

import numpy as np
import polars as pl

from pipeline.expert.config import ExpertConfig
from pipeline.expert.planner import ExpertPlanner, Plan
from pipeline.parallel import imap_chunks
from pipeline.scenarios import MissionInstance
from pipeline.schemas import polars_schema, schema

log = logging.getLogger(__name__)
PLANNER = "expert"


def mission_seed(root: int, mission_id: int) -> int:
    return int(np.random.SeedSequence([int(root), int(mission_id)]).generate_state(1, dtype=np.uint32)[0])


def downsample(tr: dict, rate_hz: float) -> np.ndarray:
    """Indices of a trajectory sampled every 1/rate seconds from launch (first and last kept)."""
    t = tr["t"]
    if len(t) == 0:
        return np.zeros(0, dtype=np.int64)
    grid = np.arange(t[0], t[-1], 1.0 / rate_hz)
    idx = np.unique(np.concatenate([np.searchsorted(t, grid - 1e-9), [len(t) - 1]]))
    return idx


def plan_tables(mission_id: int, plan: Plan, rate_hz: float, planner: str = PLANNER, *,
                keep_rejected: bool = False) -> dict[str, pl.DataFrame]:
    """The rows of one plan in the four expert tables. A rejected plan (no safe flight: ``costs.safety``) is no
    demonstration: only its costs and timings rows are written, unless ``keep_rejected`` (a test mission, whose
    expert plan is the baseline the evaluation compares, as it flew)."""
    shown = keep_rejected or plan.costs.safety != "rejected"
    p_rows = [(mission_id, planner, q, s, t) for q, r in enumerate(plan.routes) for s, t in enumerate(r)] if shown \
        else []
    plans = pl.DataFrame(p_rows, schema=polars_schema("plans"), orient="row")
    parts = []
    for q, tr in enumerate((plan.trajectories or []) if shown else []):
        if tr is None:
            continue
        idx = downsample(tr, rate_hz)
        cols = {k: tr[k][idx] for k in ("t", "x", "y", "z", "vx", "vy", "vz", "leg", "u_att", "u_rep")}
        parts.append(pl.DataFrame({"mission_id": np.full(len(idx), mission_id, np.int64),
                                   "planner": [planner] * len(idx), "uav_id": np.full(len(idx), q, np.int32),
                                   **cols}))
    traj = pl.concat(parts) if parts else empty_table("trajectories")
    c = plan.costs
    costs = pl.DataFrame({"mission_id": [mission_id], "planner": [planner],
                          **{k: [float(getattr(c, k))] for k in ("j_dist", "j_bal", "j_obs", "j_uav", "j_total",
                                                                  "makespan", "min_sep", "min_obs_clear")},
                          **{k: pl.Series(k, [getattr(c, k)], dtype=pl.Float64)
                             for k in ("j_before", "makespan_before")},
                          "n_uavs_used": [c.n_uavs_used], "n_flagged": [c.n_flagged], "safety": [c.safety],
                          "repair": [c.repair]})
    timings = pl.DataFrame({"mission_id": [mission_id], "planner": [planner], "solve_s": [plan.solve_s]})
    return {"plans": plans, "trajectories": traj.with_columns(pl.col("leg").cast(pl.Int32)), "costs": costs,
            "timings": timings}


def empty_table(name: str) -> pl.DataFrame:
    """A typed empty table in the schema of ``name`` (pipeline/schemas.py)."""
    return pl.from_arrow(schema(name).empty_table())


def solve_chunk(missions: Sequence[MissionInstance], config: ExpertConfig, root_seed: int,
                rate_hz: float, baselines: Collection[int] = ()) -> dict[str, pl.DataFrame]:
    """Solve a chunk of missions sequentially (the unit of parallel work); ``baselines``: the mission ids whose
    rejected plan is kept (:func:`plan_tables`)."""
    planner = ExpertPlanner(config)
    out: dict[str, list] = {"plans": [], "trajectories": [], "costs": [], "timings": []}
    for m in missions:
        plan = planner.solve(m, np.random.default_rng(mission_seed(root_seed, m.mission_id)))
        for k, v in plan_tables(m.mission_id, plan, rate_hz, keep_rejected=m.mission_id in baselines).items():
            out[k].append(v)
    return {k: pl.concat(v) for k, v in out.items()}


def _chunks(missions: Sequence[MissionInstance], size: int) -> list[Sequence[MissionInstance]]:
    return [missions[i:i + size] for i in range(0, len(missions), size)]


def solve_missions(missions: Sequence[MissionInstance], config: ExpertConfig, root_seed: int, *, rate_hz: float = 2.0,
                   n_jobs: int = 1, backend: Literal["joblib", "dask"] = "joblib", dask_scheduler: str | None = None,
                   chunk_size: int = 25, progress: bool = False,
                   baselines: Collection[int] = ()) -> dict[str, pl.DataFrame]:
    """Solve every mission; returns the concatenated tables sorted by mission (deterministic)."""
    return merge_results(solve_parts(missions, config, root_seed, part_missions=max(1, len(missions)),
                                     rate_hz=rate_hz, n_jobs=n_jobs, backend=backend, dask_scheduler=dask_scheduler,
                                     chunk_size=chunk_size, progress=progress, baselines=baselines))


def solve_parts(missions: Sequence[MissionInstance], config: ExpertConfig, root_seed: int, *, part_missions: int,
                rate_hz: float = 2.0, n_jobs: int = 1, backend: Literal["joblib", "dask"] = "joblib",
                dask_scheduler: str | None = None, chunk_size: int = 25, progress: bool = False,
                baselines: Collection[int] = ()) -> Iterator[dict[str, pl.DataFrame]]:
    """Solve every mission, yielding the tables of consecutive groups of at least ``part_missions`` missions
    (whole chunks; the last group may be smaller) in mission-id order as soon as a group is solved, each sorted as
    :func:`merge_results` sorts: their concatenation is :func:`solve_missions`' tables, and memory holds one group
    (plus the chunks the workers run ahead), not all of them. ``baselines``: the mission ids (the test split) whose
    rejected plan is kept in every table (:func:`plan_tables`)."""
    baselines = frozenset(int(b) for b in baselines)
    chunks = _chunks(sorted(missions, key=lambda m: m.mission_id), chunk_size)
    group, n = [], 0
    for ch, res in zip(chunks, imap_chunks(solve_chunk, chunks, config, root_seed, rate_hz, baselines, n_jobs=n_jobs,
                                           backend=backend, dask_scheduler=dask_scheduler, desc="expert",
                                           progress=progress)):
        group.append(res)
        n += len(ch)
        if n >= part_missions:
            yield merge_results(group)
            group, n = [], 0
    if group:
        yield merge_results(group)


def merge_results(results: Iterable[dict[str, pl.DataFrame]]) -> dict[str, pl.DataFrame]:
    results = list(results)
    keys = {"plans": ["mission_id", "uav_id", "seq"], "trajectories": ["mission_id", "uav_id", "t"],
            "costs": ["mission_id"], "timings": ["mission_id"]}
    out = {}
    for k, sort in keys.items():
        frames = [r[k] for r in results if len(r[k])]
        out[k] = pl.concat(frames).sort(sort) if frames else empty_table(k)
    return out
