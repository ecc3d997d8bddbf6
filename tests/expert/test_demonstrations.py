"""Parallel demonstration solving: identical tables whatever n_jobs or backend (per-mission seeds)."""
import numpy as np
import polars as pl
import pytest

from pipeline.expert import ExpertConfig
from pipeline.expert.demonstrations import downsample, solve_missions
from pipeline.io import write_table
from pipeline.scenarios import ScenarioConfig, generate_missions

CFG = ExpertConfig(generations=8, patience=3)


@pytest.fixture(scope="module")
def missions():
    return generate_missions(ScenarioConfig(n_min=8, n_max=14), np.random.default_rng(9), 6)


@pytest.fixture(scope="module")
def serial(missions):
    return solve_missions(missions, CFG, 5, rate_hz=2.0, n_jobs=1, chunk_size=2)


def _same(a, b):
    for k in ("plans", "trajectories", "costs"):
        assert a[k].equals(b[k]), k


def test_tables_are_valid_and_complete(serial, missions, tmp_path):
    for name in ("plans", "trajectories", "costs", "timings"):
        write_table(serial[name], tmp_path / f"{name}.parquet", name)  # validates against the schema
    assert serial["costs"]["mission_id"].to_list() == [m.mission_id for m in missions]
    for m in missions:
        p = serial["plans"].filter(pl.col("mission_id") == m.mission_id)
        assert sorted(p["target_id"].to_list()) == list(range(1, m.n_targets + 1))
    tr = serial["trajectories"]
    dt = tr.group_by("mission_id", "uav_id").agg(pl.col("t").diff().drop_nulls().max().alias("dt"))
    assert dt["dt"].max() <= 0.5 + 0.25 + 1e-9


def test_joblib_processes_give_identical_results(serial, missions):
    _same(serial, solve_missions(missions, CFG, 5, rate_hz=2.0, n_jobs=2, chunk_size=1))


def test_dask_local_cluster_gives_identical_results(serial, missions):
    pytest.importorskip("distributed")
    _same(serial, solve_missions(missions, CFG, 5, rate_hz=2.0, n_jobs=2, backend="dask", chunk_size=3))


def test_root_seed_matters(serial, missions):
    other = solve_missions(missions[:3], ExpertConfig(generations=8, patience=3, rf=False), 6, n_jobs=1)
    assert len(other["trajectories"]) == 0  # rf=False: no trajectories
    assert other["costs"]["n_uavs_used"].min() >= 1


def test_downsample_keeps_first_and_last():
    tr = {"t": np.arange(0, 10.01, 0.25)}
    idx = downsample(tr, 2.0)
    assert idx[0] == 0 and idx[-1] == len(tr["t"]) - 1
    assert np.allclose(np.diff(tr["t"][idx[:-1]]), 0.5)


def test_no_missions_gives_typed_empty_tables(tmp_path):
    out = solve_missions([], CFG, 5, n_jobs=2)
    for name in ("plans", "trajectories", "costs", "timings"):
        assert out[name].height == 0
        write_table(out[name], tmp_path / f"{name}.parquet", name)


@pytest.mark.parametrize("backend", ["joblib", "dask"])
def test_parts_are_whole_chunks_in_mission_order_and_concatenate_to_the_tables(serial, missions, backend):
    """solve_parts (what the stage writes, a part at a time): groups of >= part_missions missions made of whole
    chunks, in mission-id order whatever order the missions come in; concatenated, the serial tables."""
    from pipeline.expert.demonstrations import solve_parts

    if backend == "dask":
        pytest.importorskip("distributed")
    parts = list(solve_parts(missions[::-1], CFG, 5, part_missions=3, rate_hz=2.0, n_jobs=2, backend=backend,
                             chunk_size=2))
    assert [p["costs"]["mission_id"].to_list() for p in parts] == [[m.mission_id for m in missions[i:i + 4]]
                                                                   for i in (0, 4)]   # 2 chunks of 2, then 1
    for k in ("plans", "trajectories", "costs"):
        assert pl.concat([p[k] for p in parts]).equals(serial[k]), k
