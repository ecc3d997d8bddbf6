"""Held-out coverage of the world model's dictionaries, and plan quality, for the default symbolisation and
coarser ones (issue: "measure the held-out coverage and, if inference needs it, coarsen").

    python benchmarks/bench_coverage.py [--missions 200]

Needs the default pipeline outputs (`make repro`). For every grid variant the world model is refitted on the
training demonstrations (same GNG letters); coverage is the share of the expert's *test-split* occurrences
whose word is in the train dictionary (mission, route, route given its mission word, motion, motion given
its route word — the test legs are featurised and lettered with the trained GNG); plan quality is the
default planner's cost under the expert's objective over the expert's, on the first --missions test missions.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
import polars as pl

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.config import load_params  # noqa: E402
from pipeline.expert.config import ExpertConfig  # noqa: E402
from pipeline.expert.objective import plan_objective  # noqa: E402
from pipeline.inference import Planner, PlannerConfig  # noqa: E402
from pipeline.io import read_table  # noqa: E402
from pipeline.scenarios import missions_from_tables  # noqa: E402
from pipeline.symbols.features import sim_features  # noqa: E402
from pipeline.symbols.gng import load_gng  # noqa: E402
from pipeline.worldmodel import Demonstrations, WorldModel, coverage, symbolise  # noqa: E402

SIM = ("v", "psi_dot", "kappa", "rho", "d_obs_min", "d_uav_min")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", type=int, default=200)
    a = ap.parse_args()
    params = load_params(ROOT / "params.yaml", sections=("features", "worldmodel"))
    tabs = {k: read_table(ROOT / f"data/scenarios/{k}.parquet", k) for k in ("missions", "targets", "obstacles")}
    plans = read_table(ROOT / "data/demos/plans", "plans")
    demos = Demonstrations(tabs["missions"], tabs["targets"], plans)
    train_letters = read_table(ROOT / "data/symbols/segments_sim.parquet", "segments")
    gng = load_gng(ROOT / "models/gng/sim.npz")
    test_m = tabs["missions"].filter(pl.col("split") == "test")
    seg = sim_features(read_table(ROOT / "data/demos/trajectories", "trajectories"), test_m, tabs["obstacles"],
                       params.features)
    test_letters = seg.with_columns(letter=pl.Series(gng.predict(seg.select(SIM).to_numpy()).astype(np.int32)))
    ms = missions_from_tables(tabs["missions"], tabs["targets"], tabs["obstacles"], split="test")[: a.missions]
    ecfg = ExpertConfig()
    exp = {}
    for (mid,), g in plans.filter(pl.col("mission_id").is_in([m.mission_id for m in ms])).group_by("mission_id"):
        exp[mid] = [x["target_id"].to_list()
                    for _, x in g.sort("uav_id", "seq").group_by("uav_id", maintain_order=True)]
    base = params.worldmodel
    variants = {"8x2 (default)": base, "8x1": dataclasses.replace(base, k_r=1),
                "4x2": dataclasses.replace(base, k_theta=4),
                "8x2, motion words <= 2": dataclasses.replace(base, motion_max_len=2)}
    print(f"{'grid':24s} {'K_msn':>6s} {'K_rte':>6s} {'K_mot':>6s} | coverage: {'mission':>7s} {'route':>6s} "
          f"{'rte|msn':>7s} {'motion':>6s} {'mot|rte':>7s} | plan cost /expert (polish on, off)")
    for name, cfg in variants.items():
        t0 = time.perf_counter()
        wm = WorldModel.fit(demos, train_letters, cfg)
        cov = coverage(wm, symbolise(demos, test_letters, dataclasses.replace(cfg, split="test")))
        costs = []
        for polish in (True, False):
            pc = PlannerConfig()
            p = Planner(wm, dataclasses.replace(pc, route=dataclasses.replace(pc.route, polish=polish)))
            r = [plan_objective(m, [x for x in p.plan(m).routes if x], ecfg)
                 / plan_objective(m, exp[m.mission_id], ecfg) for m in ms]
            costs.append(float(np.mean(r)))
        print(f"{name:24s} {wm.size('mission'):6d} {wm.size('route'):6d} {wm.size('motion'):6d} | {'':9s} "
              f"{cov['mission']:7.3f} {cov['route']:6.3f} {cov['route_given_mission']:7.3f} {cov['motion']:6.3f} "
              f"{cov['motion_given_route']:7.3f} | {costs[0]:.4f}, {costs[1]:.4f}   ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
