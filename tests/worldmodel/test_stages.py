"""The `features` and `worldmodel` stage recipes on hand-written tables in a scratch working directory."""
from __future__ import annotations

import json
import shutil

import numpy as np
import polars as pl

from pipeline.io import TableParts, read_table, write_table
from pipeline.reports.figures import WORLDMODEL_FIGURES
from pipeline.worldmodel import WorldModel
from tests.conftest import ROOT
from tests.worldmodel.test_worldmodel import PLANS, _tables


def _trajectories(targets: pl.DataFrame, speed=10.0, rate=2.0) -> pl.DataFrame:
    parts = []
    for m, uavs in PLANS.items():
        xy = {int(r["target_id"]): (r["x"], r["y"])
              for r in targets.filter(pl.col("mission_id") == m).iter_rows(named=True)}
        for u, order in uavs.items():
            pts = [(0.0, 0.0)] + [xy[t] for t in order] + [(0.0, 0.0)]
            t0 = 0.0
            for leg, (a, b) in enumerate(zip(pts[:-1], pts[1:]), start=1):
                d = np.subtract(b, a)
                dur = np.hypot(*d) / speed
                t = t0 + np.arange(0, dur, 1 / rate)
                f = (t - t0)[:, None] / dur
                p = np.asarray(a) + f * d
                v = np.broadcast_to(d / dur, p.shape)
                parts.append(pl.DataFrame({
                    "mission_id": m, "planner": "expert", "uav_id": u, "t": t, "x": p[:, 0], "y": p[:, 1],
                    "z": 200.0, "vx": v[:, 0], "vy": v[:, 1], "vz": 0.0, "leg": leg, "u_att": 1.0, "u_rep": 0.0}))
                t0 = t[-1] + 1 / rate
    return pl.concat(parts)


def test_features_then_worldmodel_stage(tmp_path, monkeypatch):
    missions, targets, plans, _ = _tables()
    obstacles = pl.DataFrame({"mission_id": [0], "obstacle_id": [0], "kind": ["static"], "cx": [0.0], "cy": [15.0],
                              "r": [2.0], "vx": [0.0], "vy": [0.0]})
    write_table(missions, tmp_path / "data/scenarios/missions.parquet", "missions")
    write_table(targets, tmp_path / "data/scenarios/targets.parquet", "targets")
    write_table(obstacles, tmp_path / "data/scenarios/obstacles.parquet", "obstacles")
    for name, table in (("plans", plans), ("trajectories", _trajectories(targets))):   # partitioned, 2 parts
        with TableParts(tmp_path / "data/demos" / name, name) as parts:
            for mission in table.partition_by("mission_id", maintain_order=True):
                parts.write(mission)
    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    monkeypatch.chdir(tmp_path)

    from pipeline.stages import features as features_stage
    from pipeline.stages import worldmodel as worldmodel_stage

    features_stage.main("sim")
    features_stage.main("real")
    sim = read_table("data/features/sim.parquet", "segments")
    from pipeline.params import load_params  # part by part = the whole table at once
    from pipeline.symbols.features import sim_features

    p = load_params("params.yaml", sections=("features", "scenarios", "expert"))
    cfg = p.features.resolved(p.scenarios, p.expert.planner)
    whole = sim_features(read_table("data/demos/trajectories", "trajectories"),
                         missions.filter(pl.col("split") == cfg.split), obstacles, cfg)
    assert sim.equals(whole) and len(list((tmp_path / "data/demos/trajectories").iterdir())) > 1
    real = read_table("data/features/real.parquet", "segments")
    assert real.height == 0                                          # no flights ingested
    n_legs = sum(len(order) + 1 for uavs in PLANS.values() for order in uavs.values())
    assert sim.select("mission_or_flight_id", "uav_id", "leg").unique().height == n_legs
    assert sim["d_obs_min"].min() < 50.0 and sim["d_uav_min"].min() < 60.0
    # stand-in for the `gng` stage (another stage): a deterministic letter per window
    letters = sim.with_columns(letter=((pl.col("t0") * 7).cast(pl.Int64) % 3).cast(pl.Int32))
    write_table(letters, "data/symbols/segments_sim.parquet", "segments")
    worldmodel_stage.main()
    wm = WorldModel.load("models/worldmodel")
    assert wm.meta["n_missions"] == 3 and wm.meta["n_tours"] == 5 and wm.meta["n_legs"] == n_legs
    assert wm.dictionary("mission")["word"].to_list()[0] == "∅"
    for name, *_ in WORLDMODEL_FIGURES.values():
        assert (tmp_path / "reports/figures" / name).stat().st_size > 5000
    metrics = json.loads((tmp_path / "reports/worldmodel.json").read_text())
    headline = json.loads((tmp_path / "reports/metrics/worldmodel.json").read_text())
    assert headline["route_words"] == wm.size("route") and len(headline) <= 12
    assert set(metrics["transitions"]) >= {"mission->route", "route->motion", "nbucket->q_used", "context->mission"}
    assert metrics["dictionary_sizes"]["motion"] == wm.size("motion")
    before = {p: p.read_bytes() for p in (tmp_path / "models/worldmodel").iterdir()}
    worldmodel_stage.main()
    assert all(p.read_bytes() == b for p, b in before.items())       # deterministic
