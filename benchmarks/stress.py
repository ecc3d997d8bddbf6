"""Issue 24 §4: the closed-loop stress table. Every case of `pipeline.evaluation.stress` flown by the proposed planner
(the default run's world model, EKF and PF) and by the expert's RF flight (the anchor).

    python benchmarks/stress.py [--world-model models/worldmodel] [--seed 0]

Prints one row per case, planner and filter: minimum separation and clearance [m], violations, completion,
refusals, makespan [s], and the mean position NEES of the fault-free ticks with its 95 % band."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import polars as pl  # noqa: E402

from pipeline.baselines.solvers import ExpertReplanner  # noqa: E402
from pipeline.evaluation.stress import FixedRoutes, cases, run_case  # noqa: E402
from pipeline.inference import Planner  # noqa: E402
from pipeline.params import load_params  # noqa: E402
from pipeline.worldmodel import WorldModel  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world-model", default="models/worldmodel")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    p = load_params(args.params, sections=("planner", "expert", "simulation"))
    proposed = Planner(WorldModel.load(args.world_model), p.planner, p.expert.planner)
    expert = ExpertReplanner(p.expert.planner, lambda inst: args.seed)

    def anchor(case):
        return FixedRoutes(expert, case.routes, motion=False) if case.routes else expert

    rows = []
    for case in cases():
        t0 = time.perf_counter()
        rows += run_case(case, proposed, anchor, p.planner.filter, p.simulation, seed=args.seed)
        print(f"{case.name}: {time.perf_counter() - t0:.1f} s  ({case.note})", file=sys.stderr)
    df = pl.DataFrame(rows)
    pl.Config.set_tbl_rows(100)
    pl.Config.set_tbl_cols(20)
    pl.Config.set_tbl_width_chars(200)
    pl.Config.set_float_precision(2)
    print(df)
    bad = df.filter((pl.col("planner") == "proposed") & (pl.col("sep_violated") | pl.col("obs_entered")
                                                          | ~pl.col("completed")))
    print(f"proposed planner: {bad.height} of {df.filter(pl.col('planner') == 'proposed').height} flights broke a "
          "guarantee (separation, clearance or completion)")
    return 1 if bad.height else 0


if __name__ == "__main__":
    raise SystemExit(main())
